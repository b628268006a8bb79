//! The safety filter over the realtime mesh, with real agent processes
//! whose receive-delay stage holds every pose 200 ms and whose receive-loss
//! stage drops 30 % of them (`neighbour_delay_ticks = 10`,
//! `neighbour_loss = 0.3`): three groups of UAVs flocking to one goal
//! (`scenarios/safety-groups-merge.toml`, 20 s) keep every pair at least the
//! separation apart, and the same run with `--no-safety` collides, so the
//! test fails if the filter is bypassed on the mesh.

use std::path::Path;
use std::time::Duration;

use flockmesh_tests::{launch, workspace_root, write_file};

fn closest_uav_pair(run: &Path) -> f64 {
    let text = std::fs::read_to_string(run.join("metrics.json")).expect("metrics.json");
    let m: serde_json::Value = serde_json::from_str(&text).expect("json");
    m["safety"]["closest_uav_pair"]["min_distance_m"]
        .as_f64()
        .unwrap_or_else(|| panic!("no closest UAV pair in {text}"))
}

fn realtime(scenario: &Path, run: &Path, extra: &[&str]) {
    let mut sim = launch(scenario, "realtime", run, extra).expect("launching the simbridge");
    let status = sim.wait(Duration::from_secs(180)).expect("the run ends");
    assert!(status.success(), "{status}\n{}", sim.logs());
}

#[test]
fn delayed_lossy_groups_do_not_collide_over_the_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(workspace_root().join("scenarios/safety-groups-merge.toml"))
        .unwrap()
        .replace(
            "neighbour_delay_ticks = 0",
            "neighbour_delay_ticks = 10\nneighbour_loss = 0.3",
        )
        .replace("duration_s = 40.0", "duration_s = 20.0");
    let scenario = write_file(dir.path(), "merge.toml", &base).unwrap();
    let (on, off) = (dir.path().join("on"), dir.path().join("off"));
    realtime(&scenario, &on, &[]);
    // The agents ran the delay and loss stages.
    let file = std::fs::read_to_string(on.join("agents").join("uav1.toml")).unwrap();
    assert!(
        file.contains("receive_delay_ms = 200.0") && file.contains("receive_loss = 0.3"),
        "{file}"
    );
    let filtered = closest_uav_pair(&on);
    realtime(&scenario, &off, &["--no-safety"]);
    let bare = closest_uav_pair(&off);
    eprintln!("realtime, 200 ms and 30 %: closest pair {filtered:.3} m filtered, {bare:.4} m bare");
    assert!(
        filtered >= 0.15,
        "with the filter two UAVs came within {filtered} m"
    );
    assert!(
        bare < 0.15,
        "premise: the bare law collides here, closest {bare} m"
    );
}
