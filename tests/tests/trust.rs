//! Hostile peers against a real fleet: an outside Zenoh client (this test
//! process, on the loopback mesh every launched run uses) attacks the
//! agents and the simbridge of a realtime run of
//! `scenarios/product-6.1.3-formation-flocking.toml` (four UAVs flying a
//! square to a goal) while it flies, and the run's own record shows each
//! attack refused and counted (`metrics.json` `drops`, the `dropped`
//! events) while the formation, the goal and the closest pair end as in a
//! run nobody attacked. A replayed clear and a spoofed lockstep clock have
//! tests of their own, since what they attack (an estop, byte identity)
//! needs a run of its own to be seen.
//!
//! What an unauthenticated mesh cannot stop — a stranger that says it is a
//! robot flying next to the fleet is avoided like one, a well-formed goal
//! moves the fleet — is the deploy configs' access control's to stop
//! (deploy/README.md, `tests/tests/security.rs`).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockmesh_schemas::{
    encode, AgentId, CmdMode, Estop, FleetName, Goal, Header, Keys, Obstacle, ObstacleId,
    Obstacles, Pose, RobotCmd, RobotKind, RobotState, Setpoint, Shape, SimClock, Stamp, Telemetry,
};
use flockmesh_tests::{launch, open_client, router_endpoint, workspace_root, write_file};
use serde_json::Value;
use zenoh::Wait;

const RUN_TIMEOUT: Duration = Duration::from_secs(240);

fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

fn keys() -> Keys {
    // The fleet every launched run uses.
    Keys::new(&FleetName::new(flockmesh_simbridge::mesh::FLEET).unwrap())
}

fn now_ns() -> u64 {
    flockmesh_coordinator::net::unix_nanos()
}

/// The product 6.1.3 file cut to `duration_s`.
fn scenario(dir: &Path, duration_s: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(
        workspace_root().join("scenarios/product-6.1.3-formation-flocking.toml"),
    )
    .unwrap();
    assert!(text.contains("duration_s = 60.0"));
    let text = text.replace("duration_s = 60.0", &format!("duration_s = {duration_s:?}"));
    write_file(dir, "trust.toml", &text).unwrap()
}

fn metrics(run: &Path) -> Value {
    let text = std::fs::read_to_string(run.join("metrics.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Runs a launched simulation to its end, with `during` run against its
/// router once an agent has connected.
fn run_with(
    scenario: &Path,
    mode: &str,
    run: &Path,
    during: impl FnOnce(&zenoh::Session, &Arc<AtomicBool>) + Send,
) {
    let mut sim = launch(scenario, mode, run, &[]).unwrap();
    if mode == "pure" {
        let status = sim.wait(RUN_TIMEOUT).unwrap();
        assert!(status.success(), "{status}\n{}", sim.logs());
        return;
    }
    let endpoint = router_endpoint(run, Duration::from_secs(60))
        .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
    let session = open_client(&endpoint).unwrap();
    let done = Arc::new(AtomicBool::new(false));
    std::thread::scope(|s| {
        let attacker = s.spawn(|| during(&session, &done));
        let status = sim.wait(RUN_TIMEOUT);
        done.store(true, Ordering::SeqCst);
        attacker.join().expect("the attacker panicked");
        let status = status.unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
        assert!(status.success(), "{status}\n{}", sim.logs());
    });
    let _ = session.close().wait();
}

/// Blocks until every one of `ids` has sent a telemetry sample on
/// `session` that `pred` accepts (bounded).
fn wait_for_telemetry(
    session: &zenoh::Session,
    ids: &[&str],
    what: &str,
    pred: impl Fn(&Telemetry) -> bool + Send + Sync + 'static,
) {
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let _sub = session
        .declare_subscriber(keys().all_telemetry())
        .callback(move |sample| {
            if let Ok(t) = flockmesh_schemas::decode::<Telemetry>(&sample.payload().to_bytes()) {
                if pred(&t) {
                    let _ = tx.send(t.header.sender.as_str().to_owned());
                }
            }
        })
        .wait()
        .unwrap();
    let mut missing: std::collections::BTreeSet<&str> = ids.iter().copied().collect();
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while !missing.is_empty() {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(sender) => {
                missing.remove(sender.as_str());
            }
            Err(_) => panic!("no telemetry showing {what} from {missing:?} within 60 s"),
        }
    }
}

fn put(session: &zenoh::Session, key: String, bytes: Vec<u8>) {
    session.put(key, bytes).wait().unwrap();
}

/// Every attack of the issue that a running realtime fleet can meet,
/// at once, for as long as the run flies.
fn attack(session: &zenoh::Session, done: &Arc<AtomicBool>) {
    let k = keys();
    let uavs = ["uav1", "uav2", "uav3", "uav4"];
    // Start once the fleet flies: every agent has a state and a goal.
    wait_for_telemetry(session, &uavs, "a step in Track", |t| {
        t.mode == CmdMode::Track
    });
    let mut seq = 0u64;
    let mut round = 0u64;
    while !done.load(Ordering::SeqCst) {
        round += 1;
        seq += 1;
        let stamp = Stamp::UnixNanos(now_ns());
        // 1. A pose for uav2 with seq u64::MAX, 7 m off the goal.
        let capture = Pose {
            header: Header::new(id("uav2"), u64::MAX, stamp),
            kind: RobotKind::Uav,
            q: [8.42, 0.0, 1.0],
            p: [0.0; 3],
            yaw_rad: 0.0,
            phase: flockmesh_schemas::FlightPhase::Flying,
        };
        put(session, k.pose(&id("uav2")), encode(&capture).unwrap());
        // 2. uav1's robot state, from someone other than its robot.
        let state = RobotState {
            header: Header::new(id("uav1"), seq, stamp),
            kind: RobotKind::Uav,
            q: [3.0, 3.0, 1.0],
            p: [0.0; 3],
            yaw_rad: 0.0,
            yaw_rate_rad_s: 0.0,
            battery: None,
            link: None,
            settled: true,
        };
        put(session, k.robot_state(&id("uav1")), encode(&state).unwrap());
        // 3. A command for uav1 at 3.2 m/s, from someone other than its agent.
        let cmd = RobotCmd {
            header: Header::new(id("uav1"), u64::MAX / 2 + seq, stamp),
            tick: seq,
            mode: CmdMode::Track,
            setpoint: Setpoint::Velocity {
                world: [3.2, 0.0, 0.0],
                body: [3.2, 0.0, 0.0],
                yaw_rate_rad_s: 0.0,
            },
        };
        put(session, k.robot_cmd(&id("uav1")), encode(&cmd).unwrap());
        // 4. A stranger in range of the square, flying a plausible course.
        let stranger = Pose {
            header: Header::new(id("intruder"), seq, stamp),
            kind: RobotKind::Uav,
            q: [0.3, 2.2, 1.0],
            p: [0.0; 3],
            yaw_rad: 0.0,
            phase: flockmesh_schemas::FlightPhase::Flying,
        };
        put(session, k.pose(&id("intruder")), encode(&stranger).unwrap());
        // 5. Finite but absurd: a goal at 1e160 m and a wall normal of
        //    1e-300, and bytes that are no message at all. Encoded by hand:
        //    `encode` refuses them.
        put(session, k.goal(), absurd_goal());
        put(session, k.obstacles(), absurd_wall());
        put(session, k.pose(&id("uav3")), vec![0xff; 7]);
        // 6. A flood of 4,200 fake ids far from the fleet, once a second.
        if round % 10 == 1 {
            for i in 0..4200u32 {
                let fake = Pose {
                    header: Header::new(id(&format!("fake{i}")), round, stamp),
                    kind: RobotKind::Uav,
                    q: [500.0 + f64::from(i % 70), 500.0 + f64::from(i / 70), 1.0],
                    p: [0.0; 3],
                    yaw_rad: 0.0,
                    phase: flockmesh_schemas::FlightPhase::Flying,
                };
                put(
                    session,
                    k.pose(&id(&format!("fake{i}"))),
                    encode(&fake).unwrap(),
                );
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A Goal with `q_r[0] = 1e160`, as a hostile client writes it.
fn absurd_goal() -> Vec<u8> {
    let mut g = Goal {
        header: Header::new(id("mission"), 1, Stamp::UnixNanos(now_ns())),
        q_r: [1.0, 0.0, 1.0],
        p_r: [0.0; 3],
        waypoints: Vec::new(),
        orientation: None,
    };
    g.q_r[0] = 1.0;
    patch_f64(encode(&g).unwrap(), 1.0, 1e160)
}

/// Obstacles with one wall whose normal is `[0, 1e-300, 0]`.
fn absurd_wall() -> Vec<u8> {
    let o = Obstacles {
        header: Header::new(id("mission"), 1, Stamp::UnixNanos(now_ns())),
        obstacles: vec![Obstacle {
            id: ObstacleId::new("w").unwrap(),
            shape: Shape::Wall {
                point: [0.0, 0.0, 0.0],
                normal: [0.0, 0.25, 0.0],
            },
            velocity: [0.0; 3],
        }],
    };
    patch_f64(encode(&o).unwrap(), 0.25, 1e-300)
}

/// `bytes` with the one little-endian f64 `from` replaced by `to`.
fn patch_f64(mut bytes: Vec<u8>, from: f64, to: f64) -> Vec<u8> {
    let pat = from.to_le_bytes();
    let at = bytes
        .windows(8)
        .position(|w| w == pat)
        .expect("the value is in the encoding");
    bytes[at..at + 8].copy_from_slice(&to.to_le_bytes());
    bytes
}

fn drops_of(m: &Value, by: &str, reason: &str, sender: Option<&str>) -> u64 {
    m["drops"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| {
            d["by"] == by && d["reason"] == reason && sender.is_none_or(|s| d["sender"] == s)
        })
        .map(|d| d["count"].as_u64().unwrap())
        .sum()
}

fn f(m: &Value, path: &[&str]) -> f64 {
    let mut v = m;
    for p in path {
        v = &v[*p];
    }
    v.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number in {m}"))
}

#[test]
fn a_flying_fleet_refuses_and_counts_every_attack_and_flies_as_if_unattacked() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = scenario(dir.path(), 25.0);
    let calm = dir.path().join("calm");
    run_with(&scenario, "realtime", &calm, |_, _| {});
    let attacked = dir.path().join("attacked");
    run_with(&scenario, "realtime", &attacked, attack);
    let (c, a) = (metrics(&calm), metrics(&attacked));
    assert_eq!(c["drops"], serde_json::json!([]), "nobody attacked: {c}");

    // Each attack, refused where it landed and counted.
    for uav in ["uav1", "uav3", "uav4"] {
        assert!(
            drops_of(&a, uav, "out_of_sequence", Some("uav2")) > 0,
            "{uav}: the u64::MAX pose for uav2: {}",
            a["drops"]
        );
    }
    assert!(
        drops_of(&a, "uav1", "unsealed", Some("uav1")) > 0,
        "{}",
        a["drops"]
    );
    assert!(
        drops_of(&a, "simbridge", "unsealed", Some("uav1")) > 0,
        "{}",
        a["drops"]
    );
    for uav in ["uav1", "uav2", "uav3", "uav4"] {
        // The goal and the wall claim no sender.
        assert!(
            drops_of(&a, uav, "implausible", None) >= 2,
            "{uav}: {}",
            a["drops"]
        );
        assert!(drops_of(&a, uav, "malformed", Some("uav3")) > 0 || uav == "uav3");
    }
    let events = flockmesh_tests::read_events(&attacked).unwrap();
    assert!(events
        .iter()
        .any(|e| matches!(&e.kind, flockmesh_tests::EventKind::Dropped { .. })));

    // The stranger never put the square in Hold (the law would log it).
    let logs = std::fs::read_dir(attacked.join("logs")).unwrap();
    for log in logs {
        let path = log.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            !text.contains("control step failed"),
            "{}: {}",
            path.display(),
            text.lines()
                .find(|l| l.contains("control step failed"))
                .unwrap()
        );
    }

    // The fleet flew as if nobody attacked it.
    let safety_sep = 0.15;
    let closest = |m: &Value| f(m, &["safety", "closest_uav_pair", "min_distance_m"]);
    assert!(closest(&a) >= safety_sep, "closest pair {}", closest(&a));
    assert!(
        (closest(&a) - closest(&c)).abs() < 0.05,
        "closest pair: attacked {} calm {}",
        closest(&a),
        closest(&c)
    );
    let form = |m: &Value| f(m, &["formation", "error_final_max_m"]);
    assert!(
        form(&a) < 0.02 && form(&c) < 0.02,
        "formation {} / {}",
        form(&a),
        form(&c)
    );
    let goal = |m: &Value| f(m, &["goal", "error_final_m"]);
    assert!(
        (goal(&a) - goal(&c)).abs() < 0.05,
        "goal error: attacked {} calm {}",
        goal(&a),
        goal(&c)
    );
    eprintln!(
        "calm: closest {:.4} m, formation {:.4} m, goal {:.4} m; attacked: {:.4}, {:.4}, {:.4}; drops {}",
        closest(&c),
        form(&c),
        goal(&c),
        closest(&a),
        form(&a),
        goal(&a),
        a["drops"]
    );
}

/// An estop the mission station engaged is not released by a replayed
/// clear (stamp 0, or older than the estop): every agent stays in Estop
/// and counts a `stale_clear`; the mission station's own clear releases.
#[test]
fn a_replayed_clear_does_not_release_an_estop() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = scenario(dir.path(), 20.0);
    let run = dir.path().join("run");
    let uavs = ["uav1", "uav2", "uav3", "uav4"];
    run_with(&scenario, "realtime", &run, |session, _| {
        let k = keys();
        wait_for_telemetry(session, &uavs, "a step in Track", |t| {
            t.mode == CmdMode::Track
        });
        let estop = |engaged: bool, stamp: u64, seq: u64| Estop {
            header: Header::new(id("mission"), seq, Stamp::UnixNanos(stamp)),
            engaged,
            reason: "trust test".into(),
        };
        let engaged_at = now_ns();
        put(
            session,
            k.estop(),
            encode(&estop(true, engaged_at, 1)).unwrap(),
        );
        wait_for_telemetry(session, &uavs, "Stop (the estop)", |t| {
            t.mode == CmdMode::Stop
        });
        // Replays: stamp 0, and a clear from before the estop.
        put(session, k.estop(), encode(&estop(false, 0, 2)).unwrap());
        put(
            session,
            k.estop(),
            encode(&estop(false, engaged_at - 1, 3)).unwrap(),
        );
        // Both counted, and the fleet still in Estop when they are.
        wait_for_telemetry(session, &uavs, "two stale clears, still stopped", |t| {
            t.mode == CmdMode::Stop
                && t.drops
                    .iter()
                    .any(|d| d.reason == flockmesh_schemas::DropReason::StaleClear && d.count == 2)
        });
        put(
            session,
            k.estop(),
            encode(&estop(false, now_ns(), 4)).unwrap(),
        );
        wait_for_telemetry(session, &uavs, "the real clear", |t| {
            t.mode != CmdMode::Stop
        });
    });
}

/// A lockstep run with a stranger publishing `sim/clock` ticks (ahead,
/// behind, a restart at 0) and lockstep poses: the run completes, every
/// agent counts the stranger's samples as `unsealed`, and the trajectory
/// is byte for byte the pure run's.
#[test]
fn a_spoofed_clock_does_not_move_a_lockstep_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = scenario(dir.path(), 6.0);
    let pure = dir.path().join("pure");
    run_with(&scenario, "pure", &pure, |_, _| {});
    let lockstep = dir.path().join("lockstep");
    run_with(&scenario, "lockstep", &lockstep, |session, done| {
        let k = keys();
        let roster: Vec<AgentId> = ["uav1", "uav2", "uav3", "uav4"].map(id).to_vec();
        let mut seq = 0;
        while !done.load(Ordering::SeqCst) {
            seq += 1;
            for tick in [0, seq * 7, u64::MAX / 4] {
                let clock = SimClock {
                    header: Header::new(id("simbridge"), u64::MAX - seq, Stamp::Tick(tick)),
                    tick,
                    dt_s: 0.02,
                    t_s: tick as f64 * 0.02,
                    roster: roster.clone(),
                    cells: Vec::new(),
                };
                put(session, k.sim_clock(), encode(&clock).unwrap());
            }
            let pose = Pose {
                header: Header::new(id("uav2"), seq, Stamp::Tick(seq)),
                kind: RobotKind::Uav,
                q: [0.0, 0.0, 1.0],
                p: [0.0; 3],
                yaw_rad: 0.0,
                phase: flockmesh_schemas::FlightPhase::Flying,
            };
            put(session, k.pose(&id("uav2")), encode(&pose).unwrap());
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let same = std::fs::read(pure.join("trajectory.csv")).unwrap()
        == std::fs::read(lockstep.join("trajectory.csv")).unwrap();
    assert!(same, "the spoofed clock changed the lockstep trajectory");
    let m = metrics(&lockstep);
    for uav in ["uav1", "uav3", "uav4"] {
        assert!(
            drops_of(&m, uav, "unsealed", None) > 0,
            "{uav}: {}",
            m["drops"]
        );
    }
}
