//! `flockmesh-coordinator view` against a live fleet: a shipped scenario
//! flown in realtime by real agent processes, the real binary serving it,
//! and a real WebSocket client (Python `websockets`, speaking
//! `foxglove.websocket.v1` as Foxglove and Lichtblick do) subscribing to
//! every advertised channel and decoding what arrives with the advertised
//! protobuf schemas. Every wait is bounded by an event.

use std::collections::BTreeSet;
use std::io::{Read, Write};
use std::time::Duration;

use flockmesh_tests::tools::python_modules_missing;
use flockmesh_tests::{command, launch, router_endpoint, wait_until, workspace_root, Process};

const SCENARIO: &str = "scenarios/6.1.5-uav-ugv.toml";
const TIMEOUT: Duration = Duration::from_secs(180);

#[test]
fn a_viewer_receives_the_advertised_channels_of_a_live_fleet() {
    if python_modules_missing(
        "a_viewer_receives_the_advertised_channels",
        &["websockets", "google.protobuf"],
        "websockets protobuf",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = workspace_root().join(SCENARIO);
    let fleet_run = dir.path().join("fleet");
    let fleet = launch(&path, "realtime", &fleet_run, &["--duration", "60"]).unwrap();
    let endpoint = router_endpoint(&fleet_run, Duration::from_secs(60))
        .unwrap_or_else(|e| panic!("{e:#}\n{}", fleet.logs()));

    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.args([
        "--mode",
        "client",
        "--connect",
        &endpoint,
        "--no-multicast-scouting",
        "view",
        "--listen",
        "127.0.0.1:0",
        "--wait-s",
        "60",
        "--scenario",
    ])
    .arg(&path);
    let view = Process::spawn(cmd, dir.path(), "view", None).unwrap();
    let url = wait_until(TIMEOUT, "the view's address", || {
        let err = std::fs::read_to_string(&view.stderr).ok()?;
        let at = err.find("on ws://")? + 3;
        let addr: String = err[at..]
            .chars()
            .take_while(|c| !c.is_whitespace())
            .collect();
        Some(addr)
    })
    .unwrap_or_else(|e| panic!("{e:#}\n{}", view.logs()));
    wait_until(TIMEOUT, "the view hearing the fleet", || {
        std::fs::read_to_string(&view.stderr)
            .ok()
            .filter(|s| s.contains("the fleet is heard"))
    })
    .unwrap_or_else(|e| panic!("{e:#}\n{}\n{}", view.logs(), fleet.logs()));

    // A client that does not offer the subprotocol is refused.
    let hostport = url.trim_start_matches("ws://");
    let mut tcp = std::net::TcpStream::connect(hostport).unwrap();
    write!(
        tcp,
        "GET / HTTP/1.1\r\nHost: {hostport}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    .unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut buf = [0u8; 256];
    let n = tcp.read(&mut buf).unwrap();
    let status = String::from_utf8_lossy(&buf[..n]);
    assert!(status.starts_with("HTTP/1.1 400"), "{status}");

    // The viewer: every channel, until each pose, /scene and /tf has 25.
    let out = std::process::Command::new("python3")
        .arg(workspace_root().join("tests/python/foxglove_client.py"))
        .arg(&url)
        .arg("120")
        .args(["--min-per-topic", "25"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "client: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        view.logs()
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["subprotocol"], "foxglove.websocket.v1");
    assert_eq!(v["server"]["op"], "serverInfo");
    let ids = ["uav1", "uav2", "uav3", "ugv1", "ugv2"];
    let channels = v["channels"].as_object().unwrap();
    let mut want: BTreeSet<String> = ["/scene", "/scene/world", "/tf", "/clusters", "/events"]
        .map(String::from)
        .into();
    for id in ids {
        for ch in ["pose", "measured", "state"] {
            want.insert(format!("/robot/{id}/{ch}"));
        }
    }
    assert_eq!(channels.keys().cloned().collect::<BTreeSet<_>>(), want);
    assert_eq!(channels["/scene"]["schemaName"], "foxglove.SceneUpdate");
    assert_eq!(channels["/tf"]["schemaName"], "foxglove.FrameTransforms");
    assert_eq!(
        channels["/robot/uav1/pose"]["schemaName"],
        "foxglove.PoseInFrame"
    );
    for c in channels.values() {
        assert_eq!(c["encoding"], "protobuf");
    }
    let counts = &v["counts"];
    for id in ids {
        let n = counts[format!("/robot/{id}/pose")].as_u64().unwrap_or(0);
        assert!(n >= 25, "{id}: {n} poses: {counts}");
        // A real position: the UAVs fly at about 1 m, the UGVs on the floor.
        let p = &v["last_pose"][id];
        let z = p[3].as_f64().unwrap();
        match id.starts_with("uav") {
            true => assert!((0.3..3.0).contains(&z), "{id} z {z}"),
            false => assert!(z.abs() < 0.1, "{id} z {z}"),
        }
        // Logged at the wall clock.
        assert!(p[0].as_u64().unwrap() > 1_577_836_800_000_000_000);
    }
    for t in ["/scene", "/tf", "/robot/uav1/state", "/scene/world"] {
        assert!(counts[t].as_u64().unwrap_or(0) >= 1, "{t}: {counts}");
    }
    drop(view);
    drop(fleet);
}
