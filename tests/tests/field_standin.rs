//! Flight operations in realtime, as a field team runs them, with every
//! piece but the hardware real: twelve `flockmesh-agent` processes (ten
//! Crazyflies, two UGVs; the deploy configs' product law, a geofence whose
//! floor is 0.2 m), one Crazyflie bridge driving ten stand-in Crazyflies
//! over one stand-in radio, two UGV bridges with their stand-in bases, the
//! motion-capture bridge as the Crazyflies' positioning (fed by the
//! stand-in room through a named pipe, as cameras would see it), and the
//! real `flockmesh-coordinator takeoff`, `goal` and `land`.
//!
//! The ten take off from the floor (0.4 m apart), flock; uav10, started
//! at 30 % battery, leaves at 20 % and lands on the nearest UGV, which
//! holds still; the rest land on command. Checked from what the robots
//! published: no two UAVs ever closer than 0.15 m, every UAV landed,
//! uav10 on a UGV's deck before the others were told to land.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use flockmesh_schemas::{decode, parse_key, FlightPhase, RobotState, Telemetry, Topic};
use flockmesh_tests::{
    command, describe, free_port, open_client, open_router, run, workspace_root, Process, Recorder,
};

const N_UAV: usize = 10;

fn uav_config(id: &str) -> String {
    format!(
        "id = \"{id}\"\nkind = \"uav\"\nfleet = \"field\"\nrate_hz = 50.0\n\
         driver = \"external\"\ntiming = \"realtime\"\n\
         [gains]\nlaw = \"flockmesh\"\nc1_gamma = 0.25\nk = 7.0\nd = 0.8\n\
         [formation]\nkind = \"lattice\"\n\
         [limits]\nmax_speed = 1.0\n\
         geofence = {{ min = [-3.0, -3.0, 0.2], max = [3.0, 3.0, 2.0] }}\n"
    )
}

fn ugv_config(id: &str) -> String {
    let text = std::fs::read_to_string(workspace_root().join("deploy/agents/ugv.toml")).unwrap();
    text.replace("id = \"ugv1\"", &format!("id = \"{id}\""))
        .replace("fleet = \"lab\"", "fleet = \"field\"")
}

fn ids() -> Vec<String> {
    (1..=N_UAV).map(|i| format!("uav{i}")).collect()
}

/// The stand-ins' start: a 5 × 2 grid on the floor, 0.4 m apart.
fn start_of(i: usize) -> [f64; 3] {
    [
        -0.8 + 0.4 * (i % 5) as f64,
        -1.0 + 0.4 * (i / 5) as f64,
        0.0,
    ]
}

/// The newest phase, battery and not-ready list per agent, and every
/// UAV's state samples, from what the robots published.
struct Seen {
    phases: BTreeMap<String, (FlightPhase, Vec<String>)>,
    states: Vec<(Instant, String, RobotState)>,
}

fn seen(telemetry: &Recorder, states: &Recorder) -> Seen {
    let mut phases = BTreeMap::new();
    for (_, key, bytes) in telemetry.snapshot() {
        let (Ok(k), Ok(t)) = (parse_key(&key), decode::<Telemetry>(&bytes)) else {
            continue;
        };
        if let Topic::Telemetry { id } = k.topic {
            let reasons = t.not_ready.iter().map(|r| r.as_str().to_owned()).collect();
            phases.insert(id.as_str().to_owned(), (t.phase, reasons));
        }
    }
    let states = states
        .snapshot()
        .into_iter()
        .filter_map(|(at, key, bytes)| {
            let id = match parse_key(&key).ok()?.topic {
                Topic::RobotState { id } => id.as_str().to_owned(),
                _ => return None,
            };
            Some((at, id, decode::<RobotState>(&bytes).ok()?))
        })
        .collect();
    Seen { phases, states }
}

fn wait_for(
    what: &str,
    timeout: Duration,
    look: impl Fn() -> Seen,
    done: impl Fn(&Seen) -> bool,
) -> Seen {
    let deadline = Instant::now() + timeout;
    loop {
        let s = look();
        if done(&s) {
            return s;
        }
        assert!(
            Instant::now() < deadline,
            "{what}: not within {timeout:?}; phases {:?}",
            s.phases
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn coordinator(zenoh: &[&str], args: &[&str]) {
    let mut c = command("flockmesh-coordinator").unwrap();
    c.args(zenoh).args(["--fleet", "field"]).args(args);
    let out = run(c, Duration::from_secs(60)).unwrap();
    assert!(
        out.status.success(),
        "coordinator {args:?}: {}",
        describe(&out)
    );
}

fn python(dir: &Path, name: &str, script: &str, args: &[String]) -> Process {
    let mut cmd = Command::new("python3");
    cmd.arg(workspace_root().join("clients/python").join(script))
        .args(args);
    Process::spawn(cmd, dir, name, None).unwrap()
}

#[test]
fn ten_crazyflies_take_off_flock_and_land_one_on_its_ugv() {
    if flockmesh_tests::python_zenoh_missing(
        "ten_crazyflies_take_off_flock_and_land_one_on_its_ugv",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let zenoh = [
        "--mode",
        "client",
        "--connect",
        endpoint.as_str(),
        "--no-multicast-scouting",
    ];
    let listen = open_client(&endpoint).unwrap();
    let telemetry = Recorder::new(&listen, "flockmesh/v6/field/telemetry/*").unwrap();
    let states = Recorder::new(&listen, "flockmesh/v6/field/robot/*/state").unwrap();
    let look = || seen(&telemetry, &states);

    // The stand-in room: the Crazyflie bridge writes where each stand-in
    // is into a pipe; the mocap bridge reads it as its camera frames.
    let pipe = dir.path().join("room.jsonl");
    let made = Command::new("mkfifo").arg(&pipe).status().unwrap();
    assert!(made.success(), "mkfifo {}", pipe.display());
    let map: String = ids()
        .iter()
        .map(|id| format!("cf-{id} = \"{id}\"\n"))
        .collect();
    std::fs::write(dir.path().join("map.toml"), map).unwrap();
    let common = |extra: &[&str]| -> Vec<String> {
        ["--fleet", "field", "--connect", endpoint.as_str()]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let mut cf_args = common(&[
        "--sim-ids",
        &ids().join(","),
        "--sim-battery",
        "uav10=0.3",
        "--sim-endurance-s",
        "60",
        "--mocap",
        "--sim-truth-out",
        pipe.to_str().unwrap(),
    ]);
    for (i, id) in ids().iter().enumerate() {
        let q = start_of(i);
        cf_args.push(format!("--sim-start={id}={},{},{}", q[0], q[1], q[2]));
    }
    let _cf = python(dir.path(), "crazyflies", "crazyflie_bridge.py", &cf_args);
    let map_path = dir.path().join("map.toml");
    let _mocap = python(
        dir.path(),
        "mocap",
        "mocap_bridge.py",
        &common(&[
            "--replay",
            pipe.to_str().unwrap(),
            "--follow",
            "--map",
            map_path.to_str().unwrap(),
        ]),
    );
    let mut ugvs = Vec::new();
    for (id, start) in [("ugv1", "-1.6,1.2,0"), ("ugv2", "1.6,1.2,0")] {
        ugvs.push(python(
            dir.path(),
            id,
            "ugv_bridge.py",
            // `--start=` keeps a negative start from reading as a flag.
            &common(&["--id", id, "--sim", &format!("--start={start}")]),
        ));
    }
    let mut agents = Vec::new();
    for id in ids() {
        let file = dir.path().join(format!("{id}.toml"));
        std::fs::write(&file, uav_config(&id)).unwrap();
        let mut a = command("flockmesh-agent").unwrap();
        a.arg("run").arg(&file).args(zenoh);
        agents.push(Process::spawn(a, dir.path(), &id, None).unwrap());
    }
    for id in ["ugv1", "ugv2"] {
        let file = dir.path().join(format!("{id}.toml"));
        std::fs::write(&file, ugv_config(id)).unwrap();
        let mut a = command("flockmesh-agent").unwrap();
        a.arg("run").arg(&file).args(zenoh);
        agents.push(Process::spawn(a, dir.path(), id, None).unwrap());
    }

    // Every agent ready: its own state fresh and settled (the Crazyflies'
    // through the motion capture), battery and link fine; every UAV on
    // the ground.
    wait_for(
        "every agent ready on the ground",
        Duration::from_secs(90),
        look,
        |s| {
            s.phases.len() == N_UAV + 2
                && s.phases.iter().all(|(id, (p, r))| {
                    r.is_empty() && (id.starts_with("ugv") || *p == FlightPhase::Ground)
                })
        },
    );
    coordinator(&zenoh, &["takeoff", "--height", "1.0"]);
    wait_for("every UAV flying", Duration::from_secs(60), look, |s| {
        ids().iter().all(|id| {
            s.phases
                .get(id)
                .is_some_and(|(p, _)| *p == FlightPhase::Flying)
        })
    });
    coordinator(&zenoh, &["goal", "--position", "0.4,0.2,1.0"]);
    let before_land = wait_for(
        "uav10 landed on a deck",
        Duration::from_secs(120),
        look,
        |s| {
            s.phases
                .get("uav10")
                .is_some_and(|(p, _)| *p == FlightPhase::Landed)
        },
    );
    // Where uav10 came down: at its first landed telemetry, over a UGV.
    let landed_at = before_land
        .states
        .iter()
        .rev()
        .find(|(_, id, _)| id == "uav10")
        .map(|(at, _, s)| (*at, s.q))
        .unwrap();
    let near_ugv = ["ugv1", "ugv2"].iter().any(|u| {
        before_land
            .states
            .iter()
            .rev()
            .find(|(_, id, _)| id == u)
            .is_some_and(|(_, _, s)| {
                ((s.q[0] - landed_at.1[0]).powi(2) + (s.q[1] - landed_at.1[1]).powi(2)).sqrt()
                    < 0.25
            })
    });
    assert!(near_ugv, "uav10 landed at {:?}, not on a UGV", landed_at.1);
    for id in ids().iter().filter(|i| *i != "uav10") {
        assert_eq!(
            before_land.phases[id].0,
            FlightPhase::Flying,
            "{id} before the land order"
        );
    }

    coordinator(&zenoh, &["land"]);
    let end = wait_for("every UAV landed", Duration::from_secs(60), look, |s| {
        ids().iter().all(|id| {
            s.phases
                .get(id)
                .is_some_and(|(p, _)| *p == FlightPhase::Landed)
        })
    });

    // No two UAVs ever closer than 0.15 m: each state against the newest
    // state of every other UAV at that moment (at most one 20 ms period
    // apart, at most 2 cm at 1 m/s).
    let mut newest: BTreeMap<String, [f64; 3]> = BTreeMap::new();
    let mut closest = f64::INFINITY;
    for (_, id, s) in &end.states {
        if !id.starts_with("uav") {
            continue;
        }
        for (other, q) in &newest {
            if other != id {
                let d =
                    ((s.q[0] - q[0]).powi(2) + (s.q[1] - q[1]).powi(2) + (s.q[2] - q[2]).powi(2))
                        .sqrt();
                closest = closest.min(d);
            }
        }
        newest.insert(id.clone(), s.q);
    }
    assert!(
        closest >= 0.15,
        "two UAVs came {closest:.3} m close\n{}",
        agents.iter().map(|a| a.logs()).collect::<String>()
    );
    assert!(
        end.states.len() > 1000,
        "too few states: {}",
        end.states.len()
    );
    // The figures, for the record (cargo test -- --nocapture).
    let first = end.states.first().map(|s| s.0).unwrap();
    eprintln!(
        "closest UAV pair {closest:.3} m; uav10 landed at {:?}, {:.1} s after the first state; {} states",
        landed_at.1,
        landed_at.0.duration_since(first).as_secs_f64(),
        end.states.len()
    );
    drop(ugvs);
}
