//! The reference Crazyflie bridge (`clients/python/crazyflie_bridge.py`)
//! with its stand-in radio, driven by a real agent running the deploy
//! config `deploy/agents/uav.toml`: a goal from the mission station moves
//! the stand-in towards it; when the agent dies, the bridge's stale-command
//! safety lands it.
//!
//! Needs python3 with the `zenoh` module; without it the test says so and
//! returns. CI installs it.

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::{command, describe, free_port, open_router, run, workspace_root, Process};

#[test]
fn the_bridge_flies_the_agents_commands_and_lands_when_they_stop() {
    if flockmesh_tests::python_zenoh_missing(
        "the_bridge_flies_the_agents_commands_and_lands_when_they_stop",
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

    let mut bridge = Command::new("python3");
    bridge
        .arg(workspace_root().join("clients/python/crazyflie_bridge.py"))
        .args([
            "--id",
            "uav1",
            "--fleet",
            "lab",
            "--connect",
            &endpoint,
            "--sim",
        ])
        // Until it has landed (an event), bounded by a minute on a busy
        // machine, not a guess at how long the landing takes.
        .args(["--start", "0,0,1", "--seconds", "60", "--until-landed"]);
    let mut bridge = Process::spawn(bridge, dir.path(), "bridge", None).unwrap();

    let mut agent = command("flockmesh-agent").unwrap();
    agent
        .arg("run")
        .arg(workspace_root().join("deploy/agents/uav.toml"))
        .args(zenoh);
    let agent = Process::spawn(agent, dir.path(), "agent", None).unwrap();
    std::thread::sleep(Duration::from_secs(2));

    let mut goal = command("flockmesh-coordinator").unwrap();
    goal.args(zenoh)
        .args(["--fleet", "lab", "goal", "--position", "1.0,0.0,1.2"]);
    let out = run(goal, Duration::from_secs(20)).unwrap();
    assert!(out.status.success(), "{}", describe(&out));

    std::thread::sleep(Duration::from_secs(7));
    agent.kill().unwrap();
    let status = bridge.wait(Duration::from_secs(60)).unwrap();
    assert!(status.success(), "{}", bridge.logs());
    let stdout = std::fs::read_to_string(dir.path().join("bridge.stdout")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", bridge.logs()));
    let q: Vec<f64> = summary["final_q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        q[0] > 0.5,
        "the stand-in did not fly towards the goal: {summary}\n{}",
        agent.logs()
    );
    assert!(q[2] < 0.05, "the stand-in did not land: {summary}");
    let events = summary["events"].as_array().unwrap();
    assert_eq!(events[0]["event"], "landing", "{summary}");
    assert_eq!(events[0]["reason"], "stale commands", "{summary}");
    assert_eq!(events.last().unwrap()["event"], "landed", "{summary}");
    assert_eq!(summary["rejected"], 0, "{summary}");
}

/// A plain endpoint off loopback is refused before anything is opened,
/// naming the endpoint and the way out (TLS, or --lab).
#[test]
fn the_bridge_refuses_an_unauthenticated_endpoint_off_loopback() {
    if flockmesh_tests::python_zenoh_missing(
        "the_bridge_refuses_an_unauthenticated_endpoint_off_loopback",
    ) {
        return;
    }
    let script = workspace_root().join("clients/python/crazyflie_bridge.py");
    let mut cmd = Command::new("python3");
    cmd.arg(&script)
        .args(["--id", "uav1", "--sim", "--seconds", "1"])
        .args(["--connect", "tcp/192.0.2.1:7447"]);
    let out = run(cmd, Duration::from_secs(20)).unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("tcp/192.0.2.1:7447") && err.contains("--lab") && err.contains("--tls-ca"),
        "{err}"
    );
    // Half a TLS setup is named too.
    let mut cmd = Command::new("python3");
    cmd.arg(&script)
        .args(["--id", "uav1", "--sim", "--seconds", "1"])
        .args(["--connect", "tls/127.0.0.1:7447", "--tls-ca", "ca.pem"]);
    let out = run(cmd, Duration::from_secs(20)).unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", describe(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--tls-cert") && err.contains("--tls-key"),
        "{err}"
    );
}

/// The bridge's own defence, on its decision core: a command whose header
/// names another sender, or that replays the agent's live sequence, is
/// refused and counted; a restarted agent's new sequence is taken once the
/// old one is stale; a 3.2 m/s command flies at the robot's 1 m/s.
#[test]
fn the_bridge_takes_only_its_agents_commands_and_holds_to_its_speed_limit() {
    if flockmesh_tests::python_zenoh_missing(
        "the_bridge_takes_only_its_agents_commands_and_holds_to_its_speed_limit",
    ) {
        return;
    }
    let script = r#"
import importlib.util, sys
sys.path.insert(0, sys.argv[1])
spec = importlib.util.spec_from_file_location("cb", sys.argv[1] + "/crazyflie_bridge.py")
cb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cb)
b = cb.Bridge(0.5, own_id="uav1", max_speed=1.0)
def cmd(sender, seq, vx):
    return {"header": {"sender": sender, "seq": seq}, "mode": "Track",
            "setpoint": {"kind": "Velocity", "world": [vx, 0.0, 0.0],
                         "body": [vx, 0.0, 0.0], "yaw_rate_rad_s": 0.0}}
assert b.on_cmd(cmd("uav1", 5, 3.2), 0.0) is None
assert b.on_cmd(cmd("intruder", 6, 0.0), 0.01) == "not from this robot's agent"
assert b.on_cmd(cmd("uav1", 5, 0.0), 0.02) == "out of sequence"
vx, vy, _, _ = b.setpoint(1.0, 0.03, 0.02)
assert abs(vx - 1.0) < 1e-12 and vy == 0.0, (vx, vy)
assert b.on_cmd(cmd("uav1", 1, 0.5), 0.6) is None, "a restarted agent"
assert b.refused == {"not from this robot's agent": 1, "out of sequence": 1}, b.refused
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
