//! End-to-end tests of the binaries as a user meets them: the README's main
//! command, scenario validation over the shipped files, and `explain` on the
//! documented example.

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::{command, describe, run, workspace_root};

const TIMEOUT: Duration = Duration::from_secs(120);

fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
}

/// The README's main command, `flockmesh-simbridge run
/// scenarios/6.1.5-uav-ugv.toml`, writes a complete run folder whose
/// expectation checks pass.
#[test]
fn main_command_writes_a_complete_report() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("run");
    let mut cmd = command("flockmesh-simbridge").unwrap();
    cmd.args(["run", "scenarios/6.1.5-uav-ugv.toml", "--out"])
        .arg(&dir);
    let output = run(cmd, TIMEOUT).unwrap();
    assert!(output.status.success(), "{}", describe(&output));

    for file in [
        "trajectory.csv",
        "clusters.csv",
        "resolved.json",
        "events.jsonl",
        "metrics.json",
        "paths.png",
        "distances.png",
        "goal_error.png",
        "ugv_cluster.png",
        "safety.png",
    ] {
        let path = dir.join(file);
        let len = std::fs::metadata(&path)
            .unwrap_or_else(|e| panic!("{} missing: {e}", path.display()))
            .len();
        assert!(len > 0, "{} is empty", path.display());
    }

    let metrics = read_json(&dir.join("metrics.json"));
    let checks = metrics["checks"].as_array().expect("checks array");
    assert!(
        !checks.is_empty(),
        "the default scenario states expectations"
    );
    for check in checks {
        assert_eq!(check["passed"], true, "failed check: {check}");
    }

    // The trajectory holds one row per tick and agent: 5 agents.
    let resolved = read_json(&dir.join("resolved.json"));
    let rows = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let agents = resolved["agents"].as_array().unwrap().len();
    assert_eq!(agents, 5);
    assert_eq!(rows % agents, 0);
    assert_eq!(rows / agents, metrics["ticks"].as_u64().unwrap() as usize);

    // The summary names the checks.
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("PASS"), "{stdout}");
}

/// Every shipped scenario file is valid.
#[test]
fn every_shipped_scenario_validates() {
    let mut files: Vec<_> = std::fs::read_dir(workspace_root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 19,
        "expected the thesis scenarios, found {files:?}"
    );
    let mut cmd = command("flockmesh-simbridge").unwrap();
    cmd.arg("validate").args(&files);
    let output = run(cmd, TIMEOUT).unwrap();
    assert!(output.status.success(), "{}", describe(&output));
}

/// A malformed scenario is refused before anything runs, naming the field
/// and the value, and no run folder is created.
#[test]
fn malformed_scenario_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let base =
        std::fs::read_to_string(workspace_root().join("scenarios/6.1.5-uav-ugv.toml")).unwrap();
    let bad = base.replacen("d_ugv = 0.5", "d_ugv = -0.5", 1);
    assert_ne!(bad, base, "the default scenario sets d_ugv");
    let file = dir.path().join("bad.toml");
    std::fs::write(&file, bad).unwrap();
    let out_dir = dir.path().join("run");

    let mut cmd = command("flockmesh-simbridge").unwrap();
    cmd.arg("run").arg(&file).arg("--out").arg(&out_dir);
    let output = run(cmd, TIMEOUT).unwrap();
    assert!(!output.status.success(), "{}", describe(&output));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("ugv.d_ugv"), "{stderr}");
    assert!(stderr.contains("-0.5"), "{stderr}");
    assert!(
        !out_dir.exists(),
        "nothing may be written for a refused scenario"
    );
}

/// `flockmesh-agent explain` on the documented example prints every term,
/// and the JSON total is the sum of the terms.
#[test]
fn explain_reports_terms_that_sum_to_the_total() {
    let mut cmd: Command = command("flockmesh-agent").unwrap();
    cmd.args(["explain", "agent/examples/snapshot.toml", "--json"]);
    let output = run(cmd, TIMEOUT).unwrap();
    assert!(output.status.success(), "{}", describe(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let terms = &json["terms"];
    for axis in ["x", "y", "z"] {
        let sum: f64 = ["grad", "cons", "int", "beta", "gamma", "delta"]
            .iter()
            .map(|t| {
                terms[t][axis]
                    .as_f64()
                    .unwrap_or_else(|| panic!("terms.{t}: {json}"))
            })
            .sum();
        let total = terms["total"][axis].as_f64().unwrap();
        assert!((sum - total).abs() < 1e-12, "axis {axis}: {sum} != {total}");
    }

    let mut cmd: Command = command("flockmesh-agent").unwrap();
    cmd.args(["explain", "agent/examples/snapshot.toml"]);
    let output = run(cmd, TIMEOUT).unwrap();
    assert!(output.status.success(), "{}", describe(&output));
    let table = String::from_utf8_lossy(&output.stdout);
    for term in ["grad", "cons", "int", "beta", "gamma", "delta", "total"] {
        assert!(table.contains(term), "table lacks {term}:\n{table}");
    }
}
