//! The motion-capture bridge (`clients/python/mocap_bridge.py`) on its
//! replay source, against a router and a subscriber in this process: the
//! mapped bodies come out as `mocap/<id>` with their position, velocity and
//! yaw; an unmapped body is ignored; a body the stream stops showing is
//! reported lost and its key stops; the capture rate is reported.
//!
//! Needs python3 with the `zenoh` module (no Rust binary); without it the
//! test says so and returns, which under `CI=true` fails.

use std::f64::consts::FRAC_PI_2;
use std::process::Command;
use std::time::Duration;

use flockmesh_schemas::{decode, AgentId, FleetName, Keys, RobotKind, RobotState};
use flockmesh_tests::{free_port, open_client, open_router, workspace_root, Process, Recorder};

/// 3 s at 100 Hz: cf1 flies along x at 0.5 m/s facing +y; cf2 hovers and
/// is gone from t = 1.0 s; rover is a UGV; wand is in no map.
fn replay() -> String {
    let (w, z) = ((FRAC_PI_2 / 2.0).cos(), (FRAC_PI_2 / 2.0).sin());
    let mut text = String::new();
    for k in 0..300 {
        let t = f64::from(k) * 0.01;
        let mut bodies = vec![
            format!(
                r#""cf1": {{"pos": [{:?}, 2.0, 1.0], "quat": [{w:?}, 0.0, 0.0, {z:?}]}}"#,
                0.5 * t
            ),
            r#""rover": {"pos": [-2.0, 0.0, 0.0], "quat": [1.0, 0.0, 0.0, 0.0]}"#.to_string(),
            r#""wand": {"pos": [0.0, 0.0, 1.5], "quat": [1.0, 0.0, 0.0, 0.0]}"#.to_string(),
        ];
        if k < 100 {
            bodies.push(
                r#""cf2": {"pos": [-1.0, 0.0, 0.5], "quat": [1.0, 0.0, 0.0, 0.0]}"#.to_string(),
            );
        }
        text.push_str(&format!(
            r#"{{"t": {t:?}, "bodies": {{{}}}}}"#,
            bodies.join(", ")
        ));
        text.push('\n');
    }
    text
}

#[test]
fn the_mocap_bridge_publishes_mapped_bodies_and_reports_a_lost_one() {
    if flockmesh_tests::python_zenoh_missing(
        "the_mocap_bridge_publishes_mapped_bodies_and_reports_a_lost_one",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = free_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let _router = open_router(port).unwrap();
    let observer = open_client(&endpoint).unwrap();
    let keys = Keys::new(&FleetName::new("lab").unwrap());
    let all = Recorder::new(&observer, &keys.fleet_wildcard()).unwrap();

    let replay_path = dir.path().join("stream.jsonl");
    std::fs::write(&replay_path, replay()).unwrap();
    let map_path = dir.path().join("bodies.toml");
    std::fs::write(
        &map_path,
        "cf1 = \"uav1\"\ncf2 = { id = \"uav2\" }\nrover = { id = \"ugv1\", kind = \"ugv\" }\n",
    )
    .unwrap();

    let mut cmd = Command::new("python3");
    cmd.arg(workspace_root().join("clients/python/mocap_bridge.py"))
        .arg("--replay")
        .arg(&replay_path)
        .arg("--map")
        .arg(&map_path)
        .args([
            "--fleet",
            "lab",
            "--connect",
            &endpoint,
            "--status-s",
            "0.5",
        ]);
    let mut bridge = Process::spawn(cmd, dir.path(), "mocap", None).unwrap();
    // The replay's end is the event; a minute bounds it on a busy machine.
    let status = bridge.wait(Duration::from_secs(60)).unwrap();
    assert!(status.success(), "{}", bridge.logs());

    let stdout = std::fs::read_to_string(&bridge.stdout).unwrap();
    let summary: serde_json::Value = serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("{e}: {stdout}\n{}", bridge.logs()));
    assert_eq!(summary["frames"], 300, "{summary}");
    assert_eq!(summary["ignored"]["wand"], 300, "{summary}");
    assert_eq!(summary["bodies"]["uav2"]["frames"], 100, "{summary}");
    assert_eq!(summary["bodies"]["uav2"]["lost"], true, "{summary}");
    assert_eq!(summary["bodies"]["uav1"]["lost"], false, "{summary}");
    let lost: Vec<&serde_json::Value> = summary["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["event"] == "lost")
        .collect();
    assert_eq!(lost.len(), 1, "only cf2 is lost, once: {summary}");
    assert_eq!(lost[0]["id"], "uav2", "{summary}");
    assert_eq!(lost[0]["body"], "cf2", "{summary}");

    // The capture rate: in the summary and in the status lines on stderr.
    let rate = summary["rate_hz"].as_f64().unwrap();
    assert!(
        (30.0..=150.0).contains(&rate),
        "100 Hz replay, rate {rate}: {summary}"
    );
    let stderr = std::fs::read_to_string(&bridge.stderr).unwrap();
    let statuses: Vec<serde_json::Value> = stderr
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v.get("status").is_some())
        .map(|v| v["status"].clone())
        .collect();
    assert!(
        statuses
            .iter()
            .any(|s| s["rate_hz"].as_f64().unwrap() > 30.0
                && s["body_rate_hz"]["uav1"].as_f64().unwrap() > 30.0),
        "no status line with the capture rate:\n{stderr}"
    );
    assert!(
        statuses
            .iter()
            .any(|s| s["lost"] == serde_json::json!(["uav2"])),
        "no status line lists uav2 as lost:\n{stderr}"
    );
    assert!(
        stderr.contains(r#""event": "lost""#),
        "no lost line:\n{stderr}"
    );

    // What went on the wire: mocap/<id> of the mapped bodies and nothing else.
    let samples = all.snapshot();
    let mocap = |id: &str| keys.mocap(&AgentId::new(id).unwrap());
    let of = |id: &str| -> Vec<(std::time::Instant, RobotState)> {
        let key = mocap(id);
        samples
            .iter()
            .filter(|(_, k, _)| *k == key)
            .map(|(t, _, b)| (*t, decode::<RobotState>(b).expect("a RobotState")))
            .collect()
    };
    let others: Vec<&String> = samples
        .iter()
        .map(|(_, k, _)| k)
        .filter(|k| ![mocap("uav1"), mocap("uav2"), mocap("ugv1")].contains(k))
        .collect();
    assert!(others.is_empty(), "unexpected keys: {others:?}");
    let uav1 = of("uav1");
    let uav2 = of("uav2");
    let ugv1 = of("ugv1");
    assert!(
        uav1.len() >= 280,
        "{} mocap/uav1 samples of 300",
        uav1.len()
    );
    assert!(
        (90..=100).contains(&uav2.len()),
        "{} mocap/uav2 samples of 100",
        uav2.len()
    );
    for (_, s) in uav1.iter().chain(&uav2).chain(&ugv1) {
        assert_eq!(s.header.sender.as_str(), "mocap");
        assert!(
            s.settled && s.battery.is_none() && s.link.is_none(),
            "{s:?}"
        );
    }
    assert!(ugv1.iter().all(|(_, s)| s.kind == RobotKind::Ugv));
    assert!(uav1.iter().all(|(_, s)| s.kind == RobotKind::Uav));
    let (_, last) = uav1.last().unwrap();
    assert!(
        (last.q[0] - 1.495).abs() < 1e-9 && last.q[1] == 2.0 && last.q[2] == 1.0,
        "{last:?}"
    );
    assert!((last.yaw_rad - FRAC_PI_2).abs() < 1e-6, "{last:?}");
    assert!(last.yaw_rate_rad_s.abs() < 1e-6, "{last:?}");
    assert!(
        (last.p[0] - 0.5).abs() < 0.02 && last.p[1].abs() < 1e-9 && last.p[2].abs() < 1e-9,
        "finite-difference velocity {:?}",
        last.p
    );
    let (_, hover) = uav2.last().unwrap();
    assert_eq!(hover.q, [-1.0, 0.0, 0.5]);
    // cf2's key stopped with it: no mocap/uav2 after cf1 had flown on
    // for 0.1 s past cf2's last frame (ordered by arrival, not by sleeps).
    let after = uav1
        .iter()
        .find(|(_, s)| s.q[0] >= 0.55)
        .map(|(t, _)| *t)
        .unwrap();
    assert!(
        uav2.iter().all(|(t, _)| *t < after),
        "mocap/uav2 went on after cf2 left the stream"
    );
}

/// An unknown field in the map, a bad id, or no source is refused up
/// front with the reason.
#[test]
fn the_mocap_bridge_refuses_a_bad_map_and_a_missing_source() {
    if flockmesh_tests::python_zenoh_missing(
        "the_mocap_bridge_refuses_a_bad_map_and_a_missing_source",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = workspace_root().join("clients/python/mocap_bridge.py");
    let run = |map: &str, extra: &[&str]| {
        let path = dir.path().join("map.json");
        std::fs::write(&path, map).unwrap();
        let out = Command::new("python3")
            .arg(&script)
            .arg("--map")
            .arg(&path)
            .args(["--connect", "tcp/127.0.0.1:1"])
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, err) = run(r#"{"cf1": "uav1"}"#, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--type") && err.contains("--replay"), "{err}");
    let (code, err) = run(r#"{"cf1": "not an id"}"#, &["--replay", "x"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("cf1") && err.contains("not a Flockmesh id"),
        "{err}"
    );
    let (code, err) = run(
        r#"{"cf1": {"id": "uav1", "colour": "red"}}"#,
        &["--replay", "x"],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("cf1"), "{err}");
    let (code, err) = run(r#"{"cf1": "uav1", "cf2": "uav1"}"#, &["--replay", "x"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("uav1"), "{err}");
}
