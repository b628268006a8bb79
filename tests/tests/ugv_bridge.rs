//! The reference omni-wheel UGV bridge (`clients/python/ugv_bridge.py`)
//! over its serial protocol, against the pty stand-in motor controller
//! (`clients/python/ugv_motor_standin.py`), with a real Zenoh session in
//! this process playing the agent, other robots, an intruder and the
//! motion-capture bridge: the state moves as commanded (odometry through
//! the protocol), only its own agent's commands count, a stale command
//! stops the wheels, and the fused position converges to motion capture.
//!
//! Needs python3 with the `zenoh` module (pyserial optional: without it the
//! bridge uses raw tty IO); without zenoh the test says so and returns,
//! which under `CI=true` fails.

use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockmesh_schemas::{
    decode, encode, AgentId, CmdMode, FleetName, Header, Keys, RobotCmd, RobotKind, RobotState,
    Setpoint, Stamp,
};
use flockmesh_tests::{
    free_port, open_client, open_router, wait_until, workspace_root, Process, Recorder,
};
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(30);

fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

fn cmd(sender: &str, seq: u64, body: [f64; 3]) -> Vec<u8> {
    encode(&RobotCmd {
        header: Header::new(id(sender), seq, Stamp::UnixNanos(0)),
        tick: seq,
        mode: CmdMode::Track,
        setpoint: Setpoint::Velocity {
            world: body,
            body,
            yaw_rate_rad_s: 0.0,
        },
    })
    .unwrap()
}

/// Puts samples from a thread every 20 ms until dropped.
struct Feeder {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Feeder {
    fn start(
        session: &zenoh::Session,
        samples: impl Fn(u64) -> Vec<(String, Vec<u8>)> + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let session = session.clone();
        let thread = std::thread::spawn(move || {
            let mut n = 1;
            while !flag.load(Ordering::Relaxed) {
                for (key, bytes) in samples(n) {
                    session.put(key, bytes).wait().unwrap();
                }
                n += 1;
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Feeder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn the_ugv_bridge_drives_its_own_commands_stops_when_stale_and_fuses_mocap() {
    if flockmesh_tests::python_zenoh_missing(
        "the_ugv_bridge_drives_its_own_commands_stops_when_stale_and_fuses_mocap",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let session = open_client(&endpoint).unwrap();
    let keys = Keys::new(&FleetName::new("lab").unwrap());
    let python = workspace_root().join("clients/python");

    let link = dir.path().join("ugv1.tty");
    let mut standin = Command::new("python3");
    standin
        .arg(python.join("ugv_motor_standin.py"))
        .arg("--link")
        .arg(&link)
        .args(["--battery", "0.8"]);
    let standin = Process::spawn(standin, dir.path(), "standin", None).unwrap();
    wait_until(WAIT, "the stand-in's pty", || link.exists().then_some(()))
        .unwrap_or_else(|e| panic!("{e}\n{}", standin.logs()));

    let states = Recorder::new(&session, &keys.robot_state(&id("ugv1"))).unwrap();
    let latest = || -> Option<RobotState> {
        states
            .snapshot()
            .last()
            .map(|(_, _, b)| decode::<RobotState>(b).unwrap())
    };
    let mut bridge = Command::new("python3");
    bridge
        .arg(python.join("ugv_bridge.py"))
        .args(["--id", "ugv1", "--fleet", "lab", "--connect", &endpoint])
        .arg("--serial")
        .arg(&link);
    let mut bridge = Process::spawn(bridge, dir.path(), "bridge", None).unwrap();
    let logs = |b: &Process| format!("{}\n--- stand-in\n{}", b.logs(), standin.logs());

    let first = wait_until(WAIT, "a settled state from the bridge", || {
        latest().filter(|s| s.settled)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", logs(&bridge)));
    assert_eq!(first.kind, RobotKind::Ugv);
    assert_eq!(first.battery, Some(0.8), "the controller's B field");
    assert_eq!(first.link, Some(1.0), "a wired serial line");

    // Forward at 0.2 m/s from its agent; sideways from another robot's
    // agent on its own key, and from an intruder on this robot's key.
    let (own, other) = (keys.robot_cmd(&id("ugv1")), keys.robot_cmd(&id("ugv2")));
    let feeder = Feeder::start(&session, move |n| {
        vec![
            (own.clone(), cmd("ugv1", n, [0.2, 0.0, 0.0])),
            (other.clone(), cmd("ugv2", n, [0.0, 0.3, 0.0])),
            (
                own.clone(),
                cmd("intruder", 1_000_000 + n, [0.0, -0.3, 0.0]),
            ),
        ]
    });
    let moved = wait_until(WAIT, "the bridge to drive 0.3 m forward", || {
        latest().filter(|s| s.q[0] > 0.3)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", logs(&bridge)));
    assert!(
        moved.q[1].abs() < 0.02,
        "only its own agent counts: {moved:?}"
    );
    assert!(moved.yaw_rad.abs() < 0.02, "{moved:?}");
    assert!(
        (moved.p[0] - 0.2).abs() < 0.03,
        "at the commanded speed: {moved:?}"
    );

    // The agent goes silent: after --stale-s the wheels stop.
    drop(feeder);
    let stopped_at = wait_until(WAIT, "the wheels to stop on a stale command", || {
        latest()
            .filter(|s| s.p[0].abs() < 1e-3)
            .map(|_| states.snapshot().len())
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", logs(&bridge)));
    let x_stopped = latest().unwrap().q[0];
    wait_until(WAIT, "25 more states", || {
        (states.snapshot().len() > stopped_at + 25).then_some(())
    })
    .unwrap();
    let still = latest().unwrap();
    assert!(
        (still.q[0] - x_stopped).abs() < 5e-3,
        "it stays stopped: {x_stopped} then {still:?}"
    );

    // Motion capture says it is elsewhere: the estimate converges there.
    let mocap_key = keys.mocap(&id("ugv1"));
    let _mocap = Feeder::start(&session, move |n| {
        let state = RobotState {
            header: Header::new(id("mocap"), n, Stamp::UnixNanos(0)),
            kind: RobotKind::Ugv,
            q: [2.0, -1.0, 0.0],
            p: [0.0; 3],
            yaw_rad: 0.5,
            yaw_rate_rad_s: 0.0,
            battery: None,
            link: None,
            settled: true,
        };
        vec![(mocap_key.clone(), encode(&state).unwrap())]
    });
    wait_until(
        WAIT,
        "the fused estimate to converge to motion capture",
        || {
            latest().filter(|s| {
                (s.q[0] - 2.0).abs() < 0.01
                    && (s.q[1] + 1.0).abs() < 0.01
                    && (s.yaw_rad - 0.5).abs() < 0.01
            })
        },
    )
    .unwrap_or_else(|e| panic!("{e}: last {:?}\n{}", latest(), logs(&bridge)));

    bridge.interrupt().unwrap();
    let status = bridge.wait(WAIT).unwrap();
    assert!(status.success(), "{}", logs(&bridge));
    let stdout = std::fs::read_to_string(&bridge.stdout).unwrap();
    let summary: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", logs(&bridge)));
    assert!(
        summary["refused"]["not from this robot's agent"].as_u64() > Some(0),
        "{summary}"
    );
    assert!(summary["mocap_samples"].as_u64() > Some(0), "{summary}");
}
