//! One Crazyflie bridge process (`clients/python/crazyflie_bridge.py`)
//! driving several stand-in Crazyflies over one stand-in radio, commanded
//! by this process over a router: each robot publishes its state with
//! battery and link at 50 Hz and obeys only its own agent's commands; a
//! Stop on the floor keeps it there, a climbing Track takes it off, a Stop
//! in the air lands it. And the motion-capture chain: `mocap_bridge.py`
//! replaying a stream, the bridge with `--mocap` publishing the mocap
//! position, and `settled=false` once the body is lost.
//!
//! Needs python3 with the `zenoh` module (no Rust binary); without it the
//! tests say so and return, which under `CI=true` fails.

use std::collections::BTreeMap;
use std::process::Command;
use std::time::{Duration, Instant};

use flockmesh_schemas::{
    decode, encode, AgentId, CmdMode, FleetName, Header, Keys, RobotCmd, RobotState, Setpoint,
    Stamp,
};
use flockmesh_tests::{
    describe, free_port, open_client, open_router, workspace_root, Process, Recorder,
};
use zenoh::Wait;

fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

/// The latest state of every robot seen so far, decoded.
fn latest(recorder: &Recorder) -> BTreeMap<String, RobotState> {
    let mut out = BTreeMap::new();
    for (_, _, bytes) in recorder.snapshot() {
        let s: RobotState = decode(&bytes).expect("a RobotState");
        out.insert(s.header.sender.as_str().to_string(), s);
    }
    out
}

/// A command from `sender` to robot `to`: Track with world vz, or another mode.
fn cmd(sender: &str, seq: u64, mode: CmdMode, vz: f64) -> Vec<u8> {
    encode(&RobotCmd {
        header: Header::new(id(sender), seq, Stamp::UnixNanos(seq)),
        tick: seq,
        mode,
        setpoint: Setpoint::Velocity {
            world: [0.0, 0.0, vz],
            body: [0.0, 0.0, vz],
            yaw_rate_rad_s: 0.0,
        },
    })
    .unwrap()
}

/// Sends `plan` (key, sender, mode, vz) every 20 ms, as an agent does at
/// 50 Hz, until `done` holds; fails after `timeout` naming `what`.
fn drive(
    session: &zenoh::Session,
    plan: &[(String, &str, CmdMode, f64)],
    seq: &mut u64,
    timeout: Duration,
    what: &str,
    mut done: impl FnMut() -> bool,
) {
    let deadline = Instant::now() + timeout;
    while !done() {
        assert!(
            Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        *seq += 1;
        for (key, sender, mode, vz) in plan {
            session
                .put(key.as_str(), cmd(sender, *seq, *mode, *vz))
                .wait()
                .unwrap();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn summary_of(process: &Process) -> serde_json::Value {
    let stdout = std::fs::read_to_string(&process.stdout).unwrap();
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", process.logs()))
}

fn events_of(summary: &serde_json::Value, robot: &str) -> Vec<String> {
    summary["robots"][robot]["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["event"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn one_bridge_flies_ten_stand_ins_each_on_its_own_commands() {
    if flockmesh_tests::python_zenoh_missing(
        "one_bridge_flies_ten_stand_ins_each_on_its_own_commands",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let session = open_client(&endpoint).unwrap();
    let keys = Keys::new(&FleetName::new("lab").unwrap());
    let states = Recorder::new(&session, &keys.all_robot_states()).unwrap();
    let ids: Vec<String> = (1..=10).map(|k| format!("uav{k}")).collect();

    let mut cmd_line = Command::new("python3");
    cmd_line
        .arg(workspace_root().join("clients/python/crazyflie_bridge.py"))
        .args(["--sim", "10", "--fleet", "lab", "--connect", &endpoint])
        .args(["--sim-battery", "uav3=0.5", "--sim-endurance-s", "60"])
        .args(["--seconds", "120"]);
    let mut bridge = Process::spawn(cmd_line, dir.path(), "bridge", None).unwrap();

    // Every robot reports, settled, with its battery and a perfect link,
    // on the floor of the default grid.
    let start = flockmesh_tests::wait_until(Duration::from_secs(30), "ten robot states", || {
        let l = latest(&states);
        (l.len() == 10).then_some(l)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", bridge.logs()));
    for (k, rid) in ids.iter().enumerate() {
        let s = &start[rid];
        let k = k as f64;
        assert_eq!(
            s.q,
            [0.5 * (k % 5.0), 0.5 * (k / 5.0).floor(), 0.0],
            "{rid}: {s:?}"
        );
        assert!(s.settled, "{rid}: {s:?}");
        assert_eq!(s.link, Some(1.0), "{rid}: {s:?}");
        let want = if rid == "uav3" { 0.5 } else { 1.0 };
        assert!((s.battery.unwrap() - want).abs() < 1e-9, "{rid}: {s:?}");
    }

    // uav1..uav5 climb on their own agents' orders; uav6..uav10 get Stop
    // from their agents, and uav6 a climb from uav1's agent on its key.
    let robot_cmd = |rid: &str| keys.robot_cmd(&id(rid));
    let mut plan: Vec<(String, &str, CmdMode, f64)> = Vec::new();
    for rid in &ids[..5] {
        plan.push((robot_cmd(rid), rid.as_str(), CmdMode::Track, 0.5));
    }
    for rid in &ids[5..] {
        plan.push((robot_cmd(rid), rid.as_str(), CmdMode::Stop, 0.0));
    }
    plan.push((robot_cmd("uav6"), "uav1", CmdMode::Track, 1.0));
    let mut seq = 0;
    drive(
        &session,
        &plan,
        &mut seq,
        Duration::from_secs(60),
        "uav1..uav5 at 0.6 m",
        || {
            let l = latest(&states);
            ids[..5].iter().all(|rid| l[rid].q[2] > 0.6)
        },
    );
    let flying = latest(&states);
    for rid in &ids[5..] {
        assert_eq!(
            flying[rid].q[2], 0.0,
            "{rid} left the floor: {:?}",
            flying[rid]
        );
        assert_eq!(
            flying[rid].battery, start[rid].battery,
            "{rid}'s motors ran"
        );
    }
    for rid in &ids[..5] {
        let (before, now) = (start[rid].battery.unwrap(), flying[rid].battery.unwrap());
        assert!(
            now < before - 1e-3,
            "{rid}: the battery did not drain: {before} -> {now}"
        );
    }

    // Each robot's state came from the bridge's one 50 Hz loop for all ten:
    // never faster than its schedule. (How close to 50 Hz a loaded machine
    // keeps it is a figure, not a test: a floor here would be a wall-clock
    // guess.)
    let samples = states.snapshot();
    let uav10_key = keys.robot_state(&id("uav10"));
    let times: Vec<Instant> = samples
        .iter()
        .filter(|(_, k, _)| *k == uav10_key)
        .map(|(t, _, _)| *t)
        .collect();
    let span = times.last().unwrap().duration_since(times[0]).as_secs_f64();
    let hz = (times.len() - 1) as f64 / span;
    assert!(times.len() > 10, "uav10: {} states", times.len());
    assert!(
        hz <= 60.0,
        "uav10 state at {hz:.1} Hz, past the 50 Hz schedule"
    );

    // A Stop in the air lands uav1..uav5; uav6..uav10 never moved.
    for entry in plan.iter_mut().take(5) {
        entry.2 = CmdMode::Stop;
    }
    drive(
        &session,
        &plan,
        &mut seq,
        Duration::from_secs(60),
        "uav1..uav5 landed",
        || {
            let l = latest(&states);
            ids[..5].iter().all(|rid| l[rid].q[2] < 0.05)
        },
    );
    // Landing ends in "landed"; waited for as an event, not a sleep.
    drive(
        &session,
        &plan,
        &mut seq,
        Duration::from_secs(20),
        "motors off",
        || {
            let l = latest(&states);
            ids[..5].iter().all(|rid| l[rid].p == [0.0; 3])
        },
    );
    bridge.interrupt().unwrap();
    let status = bridge.wait(Duration::from_secs(20)).unwrap();
    assert!(status.success(), "{}", bridge.logs());
    let summary = summary_of(&bridge);
    for rid in &ids[..5] {
        assert_eq!(
            events_of(&summary, rid),
            ["takeoff", "landing", "landed"],
            "{summary}"
        );
        assert_eq!(
            summary["robots"][rid]["events"][1]["reason"],
            "Stop command"
        );
    }
    for rid in &ids[5..] {
        assert!(events_of(&summary, rid).is_empty(), "{rid}: {summary}");
    }
    let refused = &summary["robots"]["uav6"]["refused"]["not from this robot's agent"];
    assert!(
        refused.as_u64().unwrap() > 10,
        "uav6 refused uav1's orders: {summary}"
    );
    assert!(summary["robots"]["uav7"]["refused"]
        .as_object()
        .unwrap()
        .is_empty());
}

/// The mocap chain: mocap_bridge.py replays cf1 (uav1) moving along x and
/// leaving the stream at t = 2 s, and cf2 (uav2) still; the Crazyflie
/// bridge with --mocap is unsettled before any mocap, then publishes the
/// mocap positions, settled, and marks uav1 unsettled once cf1 is lost
/// while uav2 stays settled.
#[test]
fn the_bridge_publishes_mocap_positions_and_unsettles_a_lost_body() {
    if flockmesh_tests::python_zenoh_missing(
        "the_bridge_publishes_mocap_positions_and_unsettles_a_lost_body",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let session = open_client(&endpoint).unwrap();
    let keys = Keys::new(&FleetName::new("lab").unwrap());
    let states = Recorder::new(&session, &keys.all_robot_states()).unwrap();

    let mut cf = Command::new("python3");
    cf.arg(workspace_root().join("clients/python/crazyflie_bridge.py"))
        .args(["--sim-ids", "uav1,uav2", "--mocap", "--fleet", "lab"])
        .args(["--connect", &endpoint, "--seconds", "120"]);
    let mut bridge = Process::spawn(cf, dir.path(), "bridge", None).unwrap();
    let before = flockmesh_tests::wait_until(Duration::from_secs(30), "both states", || {
        let l = latest(&states);
        (l.len() == 2).then_some(l)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}", bridge.logs()));
    assert!(
        !before["uav1"].settled && !before["uav2"].settled,
        "{before:?}"
    );

    // 4 s at 100 Hz; cf1 only for t < 2 s.
    let mut text = String::new();
    for k in 0..400 {
        let t = f64::from(k) * 0.01;
        let cf2 = r#""cf2": {"pos": [-1.0, -1.0, 0.0], "quat": [1.0, 0.0, 0.0, 0.0]}"#;
        let cf1 = format!(
            r#""cf1": {{"pos": [{:?}, 1.0, 0.0], "quat": [1.0, 0.0, 0.0, 0.0]}}, "#,
            2.0 + 0.2 * t
        );
        let cf1 = if k < 200 { cf1.as_str() } else { "" };
        text.push_str(&format!("{{\"t\": {t:?}, \"bodies\": {{{cf1}{cf2}}}}}\n"));
    }
    let replay = dir.path().join("stream.jsonl");
    std::fs::write(&replay, text).unwrap();
    let map = dir.path().join("bodies.toml");
    std::fs::write(&map, "cf1 = \"uav1\"\ncf2 = \"uav2\"\n").unwrap();
    let mut mc = Command::new("python3");
    mc.arg(workspace_root().join("clients/python/mocap_bridge.py"))
        .arg("--replay")
        .arg(&replay)
        .arg("--map")
        .arg(&map)
        .args(["--fleet", "lab", "--connect", &endpoint]);
    let mut mocap = Process::spawn(mc, dir.path(), "mocap", None).unwrap();

    // The published position follows the mocap one, settled.
    let tracked = flockmesh_tests::wait_until(Duration::from_secs(30), "uav1 at x >= 2.2", || {
        let l = latest(&states);
        (l["uav1"].settled && l["uav1"].q[0] >= 2.2).then_some(l)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}\n{}", bridge.logs(), mocap.logs()));
    let uav1 = &tracked["uav1"];
    assert!(
        uav1.q[0] < 2.4 && uav1.q[1] == 1.0 && uav1.q[2] == 0.0,
        "{uav1:?}"
    );
    let uav2 = &tracked["uav2"];
    assert!(uav2.settled && uav2.q == [-1.0, -1.0, 0.0], "{uav2:?}");

    // cf1 leaves the stream: uav1 unsettled, uav2 not.
    let lost = flockmesh_tests::wait_until(Duration::from_secs(30), "uav1 unsettled", || {
        let l = latest(&states);
        (!l["uav1"].settled).then_some(l)
    })
    .unwrap_or_else(|e| panic!("{e}\n{}\n{}", bridge.logs(), mocap.logs()));
    assert!(
        lost["uav2"].settled,
        "uav2 lost with uav1: {:?}",
        lost["uav2"]
    );
    // Where the estimate was last told (cf1's last frame at t = 1.99 s).
    assert!(
        (lost["uav1"].q[0] - 2.398).abs() < 1e-6,
        "{:?}",
        lost["uav1"]
    );

    let status = mocap.wait(Duration::from_secs(60)).unwrap();
    assert!(status.success(), "{}", mocap.logs());
    let mocap_summary = summary_of(&mocap);
    assert_eq!(
        mocap_summary["bodies"]["uav1"]["lost"], true,
        "{mocap_summary}"
    );
    bridge.interrupt().unwrap();
    let status = bridge.wait(Duration::from_secs(20)).unwrap();
    assert!(status.success(), "{}", bridge.logs());
    let summary = summary_of(&bridge);
    let events = events_of(&summary, "uav1");
    assert!(
        events.starts_with(&["mocap found".to_string(), "mocap lost".to_string()]),
        "{summary}"
    );
    // (cf2 is lost too once the replay ends, before the bridge stops.)
    assert_eq!(events_of(&summary, "uav2")[0], "mocap found", "{summary}");
    assert_eq!(summary["robots"]["uav1"]["mocap_refused"], 0, "{summary}");
}

/// The take-off and landing rules on the decision core, and the battery
/// curve, without a session: a Stop, a Hold or a descending Track on the
/// floor keeps the motors off; a climbing Track integrates the height from
/// the current one; a Stop in the air ramps down, lands and stops the
/// motors; a fresh Track before touch-down takes over; a landed robot
/// takes off again.
#[test]
fn the_bridge_takes_off_and_lands_by_the_rules() {
    if flockmesh_tests::python_zenoh_missing("the_bridge_takes_off_and_lands_by_the_rules") {
        return;
    }
    let script = r#"
import importlib.util, sys
sys.path.insert(0, sys.argv[1])
spec = importlib.util.spec_from_file_location("cb", sys.argv[1] + "/crazyflie_bridge.py")
cb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cb)
seq = [0]
def cmd(mode, vz=0.0, sender="uav1"):
    seq[0] += 1
    return {"header": {"sender": sender, "seq": seq[0]}, "mode": mode,
            "setpoint": {"kind": "Velocity", "world": [0.3, 0.0, vz],
                         "body": [0.3, 0.0, vz], "yaw_rate_rad_s": 0.0}}
b = cb.Bridge(0.5, own_id="uav1", max_speed=1.0)
assert b.setpoint(0.0, 0.0, 0.02) == cb.IDLE
for mode, vz in (("Stop", 0.0), ("Hold", 0.0), ("Track", -0.5), ("Track", 0.0)):
    b.on_cmd(cmd(mode, vz), 0.1)
    assert b.setpoint(0.0, 0.1, 0.02) is None, (mode, vz)
assert b.events == [], b.events
b.on_cmd(cmd("Track", 0.5), 0.2)
sp = b.setpoint(0.02, 0.2, 0.02)
assert abs(sp[3] - (0.02 + 0.5 * 0.02)) < 1e-12 and sp[0] == 0.3, sp
assert b.events == [{"event": "takeoff"}], b.events
t, z = 0.2, 0.03
for _ in range(50):
    t += 0.02
    b.on_cmd(cmd("Track", 0.5), t)
    z = b.setpoint(z, t, 0.02)[3]
assert abs(z - (0.03 + 50 * 0.01)) < 1e-9, z
b.on_cmd(cmd("Stop"), t)
sp = b.setpoint(z, t, 0.02)
assert sp[:3] == (0.0, 0.0, 0.0) and abs(sp[3] - (z - 0.3 * 0.02)) < 1e-12, sp
assert b.events[-1] == {"event": "landing", "reason": "Stop command"}, b.events
b.on_cmd(cmd("Track", 0.0), t)
assert b.setpoint(z, t, 0.02)[0] == 0.3 and b.events[-1] == {"event": "resumed"}
b.on_cmd(cmd("Stop"), t)
z_ref = z
while True:
    sp = b.setpoint(max(0.0, z_ref - 0.01), t, 0.02)
    if sp is None:
        break
    z_ref = sp[3]
assert b.landed and not b.airborne and b.events[-1] == {"event": "landed"}, b.events
assert b.setpoint(0.0, t, 0.02) is None
b.on_cmd(cmd("Track", 0.4), t)
assert b.setpoint(0.0, t, 0.02) is not None and b.events[-1] == {"event": "takeoff"}
# In the air at start (a stand-in started at 1 m): no take-off needed.
a = cb.Bridge(0.5, own_id="uav1")
a.on_cmd(cmd("Hold"), 0.0)
assert a.setpoint(1.0, 0.0, 0.02) == (0.0, 0.0, 0.0, 1.0) and a.events == []
# The LiPo curve: empty at 3.0 V, full at 4.2 V, monotone, and the
# stand-in's voltage is its inverse.
assert cb.battery_fraction(2.9) == 0.0 and cb.battery_fraction(3.0) == 0.0
assert cb.battery_fraction(4.2) == 1.0 and cb.battery_fraction(4.35) == 1.0
assert abs(cb.battery_fraction(3.75) - 0.5) < 1e-12
vs = [3.0 + 0.01 * k for k in range(121)]
fs = [cb.battery_fraction(v) for v in vs]
assert all(x < y for x, y in zip(fs, fs[1:])), fs
for f in (0.0, 0.07, 0.33, 0.5, 0.9, 1.0):
    assert abs(cb.battery_fraction(cb.battery_volts(f)) - f) < 1e-9, f
print("ok")
"#;
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(workspace_root().join("clients/python"))
        .output()
        .unwrap();
    assert!(
        out.status.success() && String::from_utf8_lossy(&out.stdout).trim() == "ok",
        "{}",
        describe(&out)
    );
}
