//! The scale scenario over the real mesh: `scenarios/scale-200uav-10ugv.toml`
//! (200 UAVs in 50 groups, 10 UGVs electing a coordinator) run in lockstep
//! with one agent process per robot, 210 in all, for its first 20 ticks.
//! A second run flies the same fleet in host processes of 30 agents with
//! sharded pose keys (`--agents-per-process 30 --pose-cell-m 5`).
//! Asserted: the run is the pure runner's, byte for byte (so every metric
//! the pure run checks over the full 60 s, in simbridge/tests/thesis.rs,
//! holds for the mesh too), and nobody comes within the scenario's
//! minimum distance. Not asserted: how long it takes (docs/benchmarks.md).
//!
//! The mesh runs starved (`flockmesh_tests::starve`): every process on one
//! core with a busy thread beside it, so ticks take seconds and the run
//! must still be the pure one (it used to diverge at tick 0 whenever the
//! machine was busy: the agents' failsafe aged their state on the wall
//! clock).

use std::time::Duration;

use flockmesh_tests::starve::Starvation;
use flockmesh_tests::{command, run, workspace_root};

#[test]
fn two_hundred_and_ten_agents_in_lockstep_equal_the_pure_run() {
    lockstep_equals_pure("0.4", 20, &[]);
}

/// The same fleet in seven host processes of 30 agents each, with sharded
/// pose keys (the clock names each UAV's cell; each waits for its
/// neighbourhood only): still the pure run, byte for byte, starved.
#[test]
fn two_hundred_and_ten_hosted_sharded_agents_in_lockstep_equal_the_pure_run() {
    lockstep_equals_pure(
        "1.0",
        50,
        &["--agents-per-process", "30", "--pose-cell-m", "5"],
    );
}

fn lockstep_equals_pure(duration: &str, ticks: usize, layout: &[&str]) {
    let scenario = workspace_root().join("scenarios/scale-200uav-10ugv.toml");
    let dir = tempfile::tempdir().unwrap();
    let (mesh, pure) = (dir.path().join("mesh"), dir.path().join("pure"));
    let starve = Starvation::start(1).expect("hog");
    let mut args = vec!["--duration", duration, "--ready-timeout", "600"];
    args.extend_from_slice(layout);
    let mut sim = starve.launch(&scenario, "lockstep", &mesh, &args).unwrap();
    assert!(starve.pinned(sim.id()).unwrap(), "the mesh is not starved");
    let status = sim.wait(Duration::from_secs(1200)).unwrap();
    drop(starve);
    assert!(status.success(), "{status}\n{}", sim.logs());
    let mut cmd = command("flockmesh-simbridge").unwrap();
    cmd.arg("run")
        .arg(&scenario)
        .args([
            "--mode",
            "pure",
            "--no-plots",
            "--duration",
            duration,
            "--out",
        ])
        .arg(&pure);
    let out = run(cmd, Duration::from_secs(120)).unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    let (tm, tp) = (read(&mesh, "trajectory.csv"), read(&pure, "trajectory.csv"));
    // ticks x 210 agents + the header.
    assert_eq!(tm.lines().count(), ticks * 210 + 1);
    if tm != tp {
        let first = tm.lines().zip(tp.lines()).find(|(a, b)| a != b);
        panic!("the 210-agent lockstep run {layout:?} differs from pure: {first:?}");
    }
    assert_eq!(read(&mesh, "clusters.csv"), read(&pure, "clusters.csv"));
    let metrics: serde_json::Value = serde_json::from_str(&read(&mesh, "metrics.json")).unwrap();
    let min = metrics["inter_agent"]["min_distance_m"].as_f64().unwrap();
    assert!(min >= 0.15, "two agents came within {min} m");
    let timing: serde_json::Value = serde_json::from_str(&read(&mesh, "timing.json")).unwrap();
    assert_eq!(timing["agents"], 210, "{timing}");
    eprintln!(
        "scale {layout:?}: 210 agents in lockstep, {} ticks at {:.1} ticks/s, min distance {min:.3} m",
        timing["ticks"],
        timing["ticks_per_s"].as_f64().unwrap_or(0.0)
    );
}
