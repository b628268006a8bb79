//! An outside client: Python's `eclipse-zenoh` subscribes to a running
//! fleet and decodes poses and assignments with the documented wire format
//! (`clients/python/flockmesh_wire.py`, schemas/README.md).
//!
//! Needs python3 with the `zenoh` module (`pip install eclipse-zenoh`);
//! without it the test says so and returns. CI installs it.

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::{describe, launch, router_endpoint, run, workspace_root, write_file};

fn python_zenoh() -> Result<(), String> {
    let out = Command::new("python3")
        .args(["-c", "import zenoh"])
        .output()
        .map_err(|e| format!("python3: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "python3 has no zenoh module ({})",
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

#[test]
fn python_decodes_the_fleets_poses_and_assignments() {
    if let Err(why) = python_zenoh() {
        flockmesh_tests::skip(
            "python_decodes_the_fleets_poses_and_assignments",
            &format!("{why}; pip install eclipse-zenoh"),
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(workspace_root().join("scenarios/6.1.5-uav-ugv.toml"))
        .unwrap()
        .replace("duration_s = 90.0", "duration_s = 12.0");
    let scenario = write_file(dir.path(), "rt.toml", &text).unwrap();
    let run_dir = dir.path().join("run");
    let mut sim = launch(&scenario, "realtime", &run_dir, &[]).unwrap();
    let endpoint = router_endpoint(&run_dir, Duration::from_secs(30))
        .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
    std::thread::sleep(Duration::from_secs(2));

    let mut cmd = Command::new("python3");
    cmd.arg(workspace_root().join("clients/python/listen.py"))
        .args([endpoint.as_str(), "default", "3"]);
    let out = run(cmd, Duration::from_secs(60)).unwrap();
    assert!(out.status.success(), "{}", describe(&out));
    let summary: serde_json::Value =
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&out)));
    assert_eq!(summary["errors"], serde_json::json!([]), "{summary}");
    for id in ["uav1", "uav2", "uav3", "ugv1", "ugv2"] {
        let n = summary["poses"][id].as_u64().unwrap_or(0);
        // 50 Hz for 3 s: well over 100 each.
        assert!(n > 100, "{id}: {n} poses decoded: {summary}");
    }
    assert!(
        summary["assignment_count"].as_u64().unwrap() > 10,
        "{summary}"
    );
    let last = &summary["assignments"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    assert_eq!(last["leader"], "ugv1", "{summary}");
    let clusters = last["clusters"].as_array().unwrap();
    assert_eq!(clusters.len(), 2, "{summary}");
    let members: usize = clusters
        .iter()
        .map(|c| c["members"].as_array().unwrap().len())
        .sum();
    assert_eq!(members, 3, "every UAV in one cluster: {summary}");
    sim.interrupt().unwrap();
    let _ = sim.wait(Duration::from_secs(15));
}
