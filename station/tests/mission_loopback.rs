//! The mission-station commands over a real loopback Zenoh session.
//!
//! The test is the router; it plays the fleet: a subscriber records every
//! sample on the fleet's keys, and a queryable answers `get obstacles`
//! with a known set (as the agents' replicas do), so `obstacles add` and
//! `remove` must edit that set. Each command is the real binary, run as a
//! client of the test's router.

use std::net::TcpListener;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flockmesh_coordinator::net::{SessionMode, ZenohArgs};
use flockmesh_schemas::{
    decode, encode, AgentId, Estop, FleetName, Goal, Header, Keys, Obstacle, ObstacleId, Obstacles,
    Shape, Stamp,
};
use zenoh::Wait;

const FLEET: &str = "loopback";

type Received = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

fn free_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("binding a free port");
    listener.local_addr().expect("local address").port()
}

fn run_cli(endpoint: &str, args: &[&str]) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_flockmesh-coordinator"))
        .args([
            "--mode",
            "client",
            "--connect",
            endpoint,
            "--no-multicast-scouting",
        ])
        .args(["--fleet", FLEET])
        .args(args)
        .output()
        .expect("running flockmesh-coordinator");
    child
}

/// Waits (at most 5 s) until `n` samples arrived on `key`; returns them.
fn samples_on(received: &Received, key: &str, n: usize) -> Vec<Vec<u8>> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let got: Vec<Vec<u8>> = received
            .lock()
            .expect("lock")
            .iter()
            .filter(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
            .collect();
        if got.len() >= n || Instant::now() > deadline {
            return got;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "status {}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn every_command_reaches_a_subscriber_and_decodes() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = ZenohArgs {
        mode: Some(SessionMode::Router),
        listen: vec![endpoint.clone()],
        no_multicast_scouting: true,
        ..ZenohArgs::default()
    };
    let session = zenoh::open(router.to_config().expect("config"))
        .wait()
        .expect("opening the router session");
    let keys = Keys::new(&FleetName::new(FLEET).expect("fleet"));

    let received: Received = Arc::default();
    let sink = received.clone();
    let _sub = session
        .declare_subscriber(keys.fleet_wildcard())
        .callback(move |s| {
            let bytes = s.payload().to_bytes().to_vec();
            if let Ok(mut v) = sink.lock() {
                v.push((s.key_expr().as_str().to_string(), bytes));
            }
        })
        .wait()
        .expect("subscriber");

    // The fleet's replica: one sphere "s0", seq 41.
    let held = Obstacles {
        header: Header::new(AgentId::new("uav1").expect("id"), 41, Stamp::UnixNanos(1)),
        obstacles: vec![Obstacle {
            id: ObstacleId::new("s0").expect("id"),
            shape: Shape::Sphere {
                centre: [9.0, 9.0, 1.0],
                radius: 0.3,
            },
            velocity: [0.0; 3],
        }],
    };
    let held_bytes = encode(&held).expect("encode");
    let queryable = session
        .declare_queryable(keys.obstacles())
        .wait()
        .expect("queryable");
    let obstacles_key = keys.obstacles();
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_flag = stop.clone();
    let answerer = std::thread::spawn(move || {
        while !stop_flag.load(std::sync::atomic::Ordering::Relaxed) {
            if let Ok(Some(query)) = queryable.recv_timeout(Duration::from_millis(50)) {
                let _ = query
                    .reply(obstacles_key.as_str(), held_bytes.clone())
                    .wait();
            }
        }
    });

    // goal --position with an orientation reference.
    ok(&run_cli(
        &endpoint,
        &[
            "goal",
            "--position",
            "1,-2,3",
            "--velocity",
            "0.1,0,0",
            "--orientation-deg",
            "90",
            "--orientation-agent",
            "ugv1",
        ],
    ));
    let goals = samples_on(&received, &keys.goal(), 1);
    assert_eq!(goals.len(), 1);
    let goal: Goal = decode(&goals[0]).expect("goal decodes");
    assert_eq!(goal.q_r, [1.0, -2.0, 3.0]);
    assert_eq!(goal.p_r, [0.1, 0.0, 0.0]);
    assert_eq!(goal.header.sender.as_str(), "mission");
    let o = goal.orientation.expect("orientation");
    assert!((o.reference_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);

    // obstacles add-sphere edits the fleet's set: s0 stays, s1 joins.
    ok(&run_cli(
        &endpoint,
        &[
            "obstacles",
            "add-sphere",
            "--id",
            "s1",
            "--centre",
            "0,1,0",
            "--radius",
            "0.5",
        ],
    ));
    let sets = samples_on(&received, &keys.obstacles(), 1);
    assert_eq!(sets.len(), 1);
    let set: Obstacles = decode(&sets[0]).expect("obstacles decode");
    let ids: Vec<&str> = set.obstacles.iter().map(|o| o.id.as_str()).collect();
    assert_eq!(ids, ["s0", "s1"]);
    assert!(
        set.header.seq > 41,
        "seq {} must outrank 41",
        set.header.seq
    );

    // obstacles remove drops s0 from the fleet's set.
    ok(&run_cli(&endpoint, &["obstacles", "remove", "--id", "s0"]));
    let sets = samples_on(&received, &keys.obstacles(), 2);
    assert_eq!(sets.len(), 2);
    let set: Obstacles = decode(&sets[1]).expect("obstacles decode");
    assert!(set.obstacles.is_empty(), "{set:?}");

    // estop, then clear.
    ok(&run_cli(&endpoint, &["estop", "--reason", "loopback test"]));
    ok(&run_cli(&endpoint, &["clear"]));
    let stops = samples_on(&received, &keys.estop(), 2);
    assert_eq!(stops.len(), 2);
    let first: Estop = decode(&stops[0]).expect("estop decodes");
    let second: Estop = decode(&stops[1]).expect("estop decodes");
    assert!(first.engaged);
    assert_eq!(first.reason, "loopback test");
    assert!(!second.engaged);
    assert!(second.header.seq >= first.header.seq);

    // A waypoint file: each waypoint published in time order, then exit.
    let dir = std::env::temp_dir().join(format!("flockmesh-mission-{port}"));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("wp.toml");
    std::fs::write(
        &file,
        "[[waypoints]]\nt_s = 0.0\nq = [0.0, 0.0, 1.0]\n\n[[waypoints]]\nt_s = 0.3\nq = [2.0, 0.0, 1.0]\np = [0.5, 0.0, 0.0]\n",
    )
    .expect("writing the waypoint file");
    let path = file.display().to_string();
    ok(&run_cli(&endpoint, &["goal", "--waypoints", &path]));
    let goals = samples_on(&received, &keys.goal(), 3);
    assert_eq!(goals.len(), 3);
    let a: Goal = decode(&goals[1]).expect("decodes");
    let b: Goal = decode(&goals[2]).expect("decodes");
    assert_eq!(a.q_r, [0.0, 0.0, 1.0]);
    assert_eq!(b.q_r, [2.0, 0.0, 1.0]);
    assert_eq!(b.p_r, [0.5, 0.0, 0.0]);
    assert!(b.header.seq > a.header.seq);
    let _ = std::fs::remove_dir_all(&dir);

    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = answerer.join();
}

#[test]
fn bad_input_is_refused_naming_the_argument_and_value() {
    // Nothing listens here: validation happens before the session opens.
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = run_cli(&endpoint, &["goal", "--position", "1,2"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--position") && err.contains("1,2"), "{err}");

    let out = run_cli(
        &endpoint,
        &[
            "obstacles",
            "add-sphere",
            "--id",
            "s",
            "--centre",
            "0,0,0",
            "--radius",
            "-2",
        ],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--radius") && err.contains("-2"), "{err}");

    let out = run_cli(
        &endpoint,
        &["obstacles", "load", "/nonexistent/obstacles.toml"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/obstacles.toml"), "{err}");
}
