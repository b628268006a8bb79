//! `flockmesh-coordinator takeoff|land` against fake agents played by a
//! Zenoh session in this process (alive tokens, telemetry, poses): a
//! take-off with a UAV not ready, or one that never reports, is refused
//! with who and why and publishes nothing; a ready subset, or `--force`,
//! publishes the `Flight` order; `land` publishes at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockmesh_schemas::{
    decode, encode, AgentId, CmdMode, FleetName, Flight, FlightOrder, FlightPhase, Header, Keys,
    NotReady, Pose, RobotKind, Stamp, Telemetry,
};
use flockmesh_tests::{
    command, describe, free_port, open_client, open_router, run, wait_until, Recorder,
};
use zenoh::Wait;

const TIMEOUT: Duration = Duration::from_secs(30);

fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

fn telemetry(sender: &str, seq: u64, battery: f64, not_ready: Vec<NotReady>) -> Telemetry {
    Telemetry {
        header: Header::new(id(sender), seq, Stamp::UnixNanos(0)),
        mode: CmdMode::Track,
        grad: [0.0; 3],
        cons: [0.0; 3],
        int: [0.0; 3],
        beta: [0.0; 3],
        gamma: [0.0; 3],
        delta: [0.0; 3],
        total: [0.0; 3],
        u: [0.0; 3],
        safe: [0.0; 3],
        safety_infeasible: false,
        neighbours: Vec::new(),
        loop_period_us: 0,
        compute_us: 0,
        dropped_samples: 0,
        drops: Vec::new(),
        assignment: None,
        phase: FlightPhase::Ground,
        battery: Some(battery),
        link: Some(0.9),
        not_ready,
    }
}

#[test]
fn takeoff_checks_readiness_and_flight_orders_are_published() {
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let session = open_client(&endpoint).unwrap();
    let keys = Keys::new(&FleetName::new("lab").unwrap());
    let flights = Recorder::new(&session, &keys.flight()).unwrap();

    // uav1 ready, uav2 low on battery, ugv1 a UGV (not ready, no matter).
    let fleet = [
        ("uav1", RobotKind::Uav, 0.9, vec![]),
        ("uav2", RobotKind::Uav, 0.12, vec![NotReady::BatteryLow]),
        ("ugv1", RobotKind::Ugv, 0.5, vec![NotReady::NoState]),
    ];
    let _tokens: Vec<_> = fleet
        .iter()
        .map(|(a, ..)| {
            session
                .liveliness()
                .declare_token(keys.alive(&id(a)))
                .wait()
                .unwrap()
        })
        .collect();
    let stop = Arc::new(AtomicBool::new(false));
    let agents = {
        let (session, keys, stop) = (session.clone(), keys.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut seq = 1;
            while !stop.load(Ordering::Relaxed) {
                for (a, kind, battery, not_ready) in &fleet {
                    let t = telemetry(a, seq, *battery, not_ready.clone());
                    let pose = Pose {
                        header: Header::new(id(a), seq, Stamp::UnixNanos(0)),
                        kind: *kind,
                        q: [0.0; 3],
                        p: [0.0; 3],
                        yaw_rad: 0.0,
                        phase: t.phase,
                    };
                    session
                        .put(keys.telemetry(&id(a)), encode(&t).unwrap())
                        .wait()
                        .unwrap();
                    session
                        .put(keys.pose(&id(a)), encode(&pose).unwrap())
                        .wait()
                        .unwrap();
                }
                seq += 1;
                std::thread::sleep(Duration::from_millis(50));
            }
        })
    };
    let coordinator = |args: &[&str]| {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        cmd.args(["--mode", "client", "--connect", &endpoint])
            .args(["--no-multicast-scouting", "--fleet", "lab"])
            .args(args);
        run(cmd, TIMEOUT).unwrap()
    };

    // The whole fleet: uav2 blocks, with its reason and value.
    let out = coordinator(&["takeoff", "--height", "1.0", "--wait-s", "10"]);
    assert!(!out.status.success(), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("uav2: battery_low (0.12)"), "{err}");
    assert!(
        !err.contains("ugv1: no_state"),
        "a UGV does not block: {err}"
    );
    // A robot that never reports blocks too.
    let out = coordinator(&[
        "takeoff",
        "--height",
        "1",
        "--ids",
        "uav1,uav7",
        "--wait-s",
        "3",
    ]);
    assert!(!out.status.success(), "{}", describe(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("uav7: no telemetry"));
    // Bad input is refused before any session, naming the field.
    for (args, field) in [
        (vec!["takeoff", "--height", "-1"], "--height"),
        (
            vec!["takeoff", "--height", "3", "--max-height", "2"],
            "--max-height",
        ),
        (vec!["land", "--ids", ""], "--ids"),
        (vec!["hold", "--ids", "uav 1"], "--ids"),
    ] {
        let out = coordinator(&args);
        assert!(!out.status.success(), "{args:?}: {}", describe(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(field), "{args:?}: {err}");
    }
    assert!(
        flights.snapshot().is_empty(),
        "nothing published on refusal"
    );

    // A ready subset (with a UGV) goes.
    let out = coordinator(&["takeoff", "--height", "1.0", "--ids", "ugv1,uav1"]);
    assert!(out.status.success(), "{}", describe(&out));
    let out = coordinator(&["takeoff", "--height", "0.8", "--force"]);
    assert!(out.status.success(), "{}", describe(&out));
    let out = coordinator(&["land", "--ids", "uav2"]);
    assert!(out.status.success(), "{}", describe(&out));
    let orders: Vec<Flight> = wait_until(TIMEOUT, "three flight orders", || {
        let s = flights.snapshot();
        (s.len() >= 3).then(|| s.iter().map(|(_, _, b)| decode(b).unwrap()).collect())
    })
    .unwrap();
    stop.store(true, Ordering::Relaxed);
    agents.join().unwrap();
    assert_eq!(orders[0].order, FlightOrder::Takeoff { height_m: 1.0 });
    assert_eq!(orders[0].ids, [id("uav1"), id("ugv1")]);
    assert!(!orders[0].force);
    assert_eq!(orders[1].order, FlightOrder::Takeoff { height_m: 0.8 });
    assert!(
        orders[1].force && orders[1].ids.is_empty(),
        "{:?}",
        orders[1]
    );
    assert_eq!(orders[2].order, FlightOrder::Land);
    assert_eq!(orders[2].ids, [id("uav2")]);
    assert!(matches!(orders[2].header.stamp, Stamp::UnixNanos(n) if n > 0));
}
