//! Flight operations (DESIGN §10) through the real mesh: the shipped
//! scenario `ops-takeoff-rendezvous-land` (eight UAVs on the floor, two
//! UGVs; take off to 1 m, flock, land; uav8 low on battery lands on its
//! UGV first) in pure and lockstep, byte for byte, and what it must show.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_schemas::FlightPhase;
use flockmesh_tests::{launch, read_events, read_trajectory, workspace_root, EventKind};

const RUN_TIMEOUT: Duration = Duration::from_secs(300);

fn scenario() -> PathBuf {
    workspace_root().join("scenarios/ops-takeoff-rendezvous-land.toml")
}

fn run_to_end(dir: &Path, mode: &str) -> PathBuf {
    let run = dir.join(mode);
    let mut sim = launch(&scenario(), mode, &run, &[]).expect("launching the simbridge");
    let status = sim
        .wait(RUN_TIMEOUT)
        .unwrap_or_else(|e| panic!("{mode} run: {e:#}"));
    assert!(status.success(), "{mode} run: {status}\n{}", sim.logs());
    run
}

/// The events every runner records (the mesh adds what only it can see:
/// the election, the assignment each UGV follows).
fn common_events(run: &Path) -> Vec<String> {
    read_events(run)
        .unwrap()
        .into_iter()
        .filter(|e| {
            !matches!(
                e.kind,
                EventKind::Coordinator { .. } | EventKind::UgvAssignment { .. }
            )
        })
        .map(|e| serde_json::to_string(&e).unwrap())
        .collect()
}

#[test]
fn the_fleet_takes_off_flocks_and_lands_and_lockstep_equals_pure() {
    let dir = tempfile::tempdir().unwrap();
    let pure = run_to_end(dir.path(), "pure");
    let mesh = run_to_end(dir.path(), "lockstep");
    for file in [
        "trajectory.csv",
        "clusters.csv",
        "metrics.json",
        "series.csv",
    ] {
        let a = std::fs::read(pure.join(file)).unwrap();
        let b = std::fs::read(mesh.join(file)).unwrap();
        assert!(
            a == b,
            "{file}: the lockstep mesh differs from the pure run"
        );
    }
    assert_eq!(common_events(&pure), common_events(&mesh));

    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(pure.join("metrics.json")).unwrap()).unwrap();
    // No two robots of a kind closer than 0.15 m at any time.
    for kind in ["closest_uav_pair", "closest_ugv_pair"] {
        let d = metrics["safety"][kind]["min_distance_m"].as_f64().unwrap();
        assert!(d >= 0.15, "{kind}: {d} m");
    }
    // Every UAV landed; uav8 on a UGV's deck, before the others landed.
    let flight = &metrics["flight"];
    assert_eq!(flight["all_landed"], true, "{flight}");
    let uavs = flight["uavs"].as_array().unwrap();
    assert_eq!(uavs.len(), 8);
    let landed_at = |id: &str| -> f64 {
        uavs.iter().find(|u| u["id"] == id).unwrap()["landed_t_s"]
            .as_f64()
            .unwrap()
    };
    let deck = uavs.iter().find(|u| u["id"] == "uav8").unwrap()["on_ugv"]
        .as_str()
        .expect("uav8 landed on a UGV")
        .to_owned();
    for u in uavs.iter().filter(|u| u["id"] != "uav8") {
        assert!(u["on_ugv"].is_null(), "{u}");
        assert!(landed_at("uav8") < landed_at(u["id"].as_str().unwrap()));
    }

    let events = read_events(&pure).unwrap();
    // The UGV it landed on served its cluster when its battery ran low.
    let low_tick = events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::BatteryLow { id, .. } if id == "uav8" => Some(e.tick),
            _ => None,
        })
        .expect("a battery_low event for uav8");
    let clusters =
        flockmesh_simbridge::run_folder::read_clusters(&pure.join("clusters.csv")).unwrap();
    let serving = clusters
        .iter()
        .filter(|c| c.tick <= low_tick && c.members.iter().any(|m| m == "uav8"))
        .max_by_key(|c| c.tick)
        .expect("uav8 in a cluster");
    assert_eq!(serving.ugv, deck);

    // Before the take-off order every UAV is on the floor; during its
    // climb it stays on its vertical line; it joins the law once up.
    let rows = read_trajectory(&pure.join("trajectory.csv")).unwrap();
    let takeoff_tick = 50;
    let mut start: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    let mut flying_at: BTreeMap<String, u64> = BTreeMap::new();
    for e in &events {
        if let EventKind::Phase { id, phase, .. } = &e.kind {
            if *phase == FlightPhase::Flying {
                flying_at.entry(id.clone()).or_insert(e.tick);
            }
        }
    }
    assert_eq!(
        flying_at.len(),
        8,
        "every UAV reached flying: {flying_at:?}"
    );
    for r in rows.iter().filter(|r| r.id.starts_with("uav")) {
        if r.tick < takeoff_tick {
            assert!(
                r.q.z.abs() < 0.01,
                "{} off the floor at tick {}",
                r.id,
                r.tick
            );
            assert!(
                r.neighbours.is_empty(),
                "{} used neighbours on the floor",
                r.id
            );
        }
        let s = start.entry(r.id.clone()).or_insert((r.q.x, r.q.y));
        if r.tick < flying_at[&r.id] {
            let drift = ((r.q.x - s.0).powi(2) + (r.q.y - s.1).powi(2)).sqrt();
            assert!(drift < 0.05, "{} drifted {drift} m while taking off", r.id);
        }
    }
    // The lattice: once every UAV but uav8 flies, they use each other.
    let late = rows
        .iter()
        .filter(|r| r.tick == 1500 && r.id.starts_with("uav") && r.id != "uav8");
    for r in late {
        assert!(!r.neighbours.is_empty(), "{} flies alone", r.id);
        assert!(
            !r.neighbours.iter().any(|n| n == "uav8"),
            "uav8 left the lattice"
        );
    }
}
