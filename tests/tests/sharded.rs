//! Sharded pose keys over the real mesh: two groups of three UAVs 20 m
//! apart, run once with the flat layout and once with `--pose-cell-m 4`
//! (r = 3.5 m). Both layouts form both triangles; with the sharded layout
//! each agent receives only its own group's poses (2 per step instead of
//! 5), which is what keeps the fan-in flat as a fleet grows.

use std::path::Path;
use std::time::Duration;

use flockmesh_tests::{
    agent_log_field, lattice_error, launch, mesh_scenario, read_trajectory, write_file, MESH_D,
};

/// Poses received per control step, from the agent log's `pose fan-in`
/// line (written when the agent stops).
fn fan_in(run: &Path, id: &str) -> f64 {
    agent_log_field(run, id, "pose fan-in", "per_step")
}

fn two_groups() -> String {
    let mut text = mesh_scenario("two-groups", 0, 20.0, "")
        .replace("[goal]\nq = [0.0, 0.0, 1.0]\np = [0.0, 0.0, 0.0]\n\n", "");
    let starts = [[0.3, 0.35], [-0.3, 0.25], [0.05, -0.35]];
    for (g, x0) in [0.0, 20.0].iter().enumerate() {
        for (i, q) in starts.iter().enumerate() {
            text.push_str(&format!(
                "[[agents]]\nid = \"uav{}\"\nkind = \"uav\"\nq = [{:?}, {:?}, 1.0]\n\n",
                g * 3 + i + 1,
                x0 + q[0],
                q[1],
            ));
        }
    }
    text
}

#[test]
fn sharded_agents_receive_only_their_neighbourhood() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = write_file(dir.path(), "two-groups.toml", &two_groups()).unwrap();
    let ids = ["uav1", "uav2", "uav3", "uav4", "uav5", "uav6"];
    let mut fan = Vec::new();
    for (name, extra) in [("flat", &[][..]), ("sharded", &["--pose-cell-m", "4"][..])] {
        let run = dir.path().join(name);
        let mut sim = launch(&scenario, "realtime", &run, extra).unwrap();
        let status = sim.wait(Duration::from_secs(90)).unwrap();
        assert!(status.success(), "{name}: {status}\n{}", sim.logs());
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
        for group in [&ids[..3], &ids[3..]] {
            let err = lattice_error(&rows, group, MESH_D).unwrap();
            eprintln!("{name}: {group:?} lattice error {err:.4} m");
            assert!(err < 0.05, "{name}: {group:?} is {err} m off the lattice");
        }
        let per_agent: Vec<f64> = ids.iter().map(|id| fan_in(&run, id)).collect();
        eprintln!("{name}: poses received per step {per_agent:.2?}");
        fan.push(per_agent);
    }
    for (id, (flat, sharded)) in ids.iter().zip(fan[0].iter().zip(&fan[1])) {
        // Flat: the 5 others at 50 Hz; sharded: the 2 of its own group.
        assert!((4.5..5.5).contains(flat), "{id} flat: {flat}");
        assert!((1.7..2.3).contains(sharded), "{id} sharded: {sharded}");
    }
    let files = std::fs::read_to_string(dir.path().join("sharded/agents/uav1.toml")).unwrap();
    assert!(files.contains("pose_cell_m = 4.0"), "{files}");
}

/// A group flying 9 m along x crosses cells of 4 m: its agents move their
/// publishers and subscriptions as they go and keep the formation.
#[test]
fn a_sharded_group_keeps_its_formation_across_cells() {
    let dir = tempfile::tempdir().unwrap();
    let text = mesh_scenario("cross", 3, 30.0, "")
        .replace("[goal]\nq = [0.0, 0.0, 1.0]", "[goal]\nq = [9.0, 0.0, 1.0]");
    assert!(text.contains("q = [9.0, 0.0, 1.0]"));
    let scenario = write_file(dir.path(), "cross.toml", &text).unwrap();
    let run = dir.path().join("run");
    let mut sim = launch(&scenario, "realtime", &run, &["--pose-cell-m", "4"]).unwrap();
    let status = sim.wait(Duration::from_secs(90)).unwrap();
    assert!(status.success(), "{status}\n{}", sim.logs());
    let ids = ["uav1", "uav2", "uav3"];
    let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
    let err = lattice_error(&rows, &ids, MESH_D).unwrap();
    let last = rows.iter().map(|r| r.tick).max().unwrap();
    let x: f64 = rows
        .iter()
        .filter(|r| r.tick == last)
        .map(|r| r.q[0])
        .sum::<f64>()
        / 3.0;
    let moves: Vec<f64> = ids
        .iter()
        .map(|id| agent_log_field(&run, id, "pose fan-in", "cell_moves"))
        .collect();
    let fan: Vec<f64> = ids.iter().map(|id| fan_in(&run, id)).collect();
    eprintln!("cross: lattice error {err:.4} m, centroid x {x:.2} m, cell moves {moves:?}, fan-in {fan:.2?}");
    assert!(x > 8.0, "the group did not get across: x = {x}");
    assert!(moves.iter().all(|&m| m >= 2.0), "cell moves {moves:?}");
    assert!(
        err < 0.05,
        "the formation is {err} m off after crossing cells"
    );
    assert!(fan.iter().all(|f| (1.7..2.3).contains(f)), "fan-in {fan:?}");
}

/// Sharded lockstep: the clock names each UAV's cell, so an agent waits
/// only for the poses of its neighbourhood; the run is still the pure
/// runner's, byte for byte, and each agent hears its own group only (after
/// its first tick, which takes every pose while its cells come into force).
#[test]
fn sharded_lockstep_equals_pure_and_hears_only_its_group() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = write_file(dir.path(), "two-groups.toml", &two_groups()).unwrap();
    let (mesh, pure) = (dir.path().join("mesh"), dir.path().join("pure"));
    let mut sim = launch(
        &scenario,
        "lockstep",
        &mesh,
        &["--pose-cell-m", "4", "--duration", "4"],
    )
    .unwrap();
    let status = sim.wait(Duration::from_secs(300)).unwrap();
    assert!(status.success(), "{status}\n{}", sim.logs());
    let mut pure_run = launch(&scenario, "pure", &pure, &["--duration", "4"]).unwrap();
    assert!(pure_run.wait(Duration::from_secs(120)).unwrap().success());
    let (a, b) = (
        std::fs::read(mesh.join("trajectory.csv")).unwrap(),
        std::fs::read(pure.join("trajectory.csv")).unwrap(),
    );
    assert!(a == b, "the sharded lockstep run is not the pure run");
    for id in ["uav1", "uav2", "uav3", "uav4", "uav5", "uav6"] {
        // 200 steps: 2 poses each, plus the 5 of the first tick.
        let per_step = fan_in(&mesh, id);
        assert!(
            (1.9..2.2).contains(&per_step),
            "{id}: {per_step} poses per step"
        );
    }
}

#[test]
fn sharded_keys_below_r_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = write_file(dir.path(), "two-groups.toml", &two_groups()).unwrap();
    for mode in ["lockstep", "realtime"] {
        let want = "pose_cell_m = 1 (r = 3.5): must be at least the interaction range r";
        let cell = "1";
        let run = dir.path().join(format!("{mode}-{cell}"));
        let mut sim = launch(&scenario, mode, &run, &["--pose-cell-m", cell]).unwrap();
        // Refused before any agent starts.
        let status = sim.wait(Duration::from_secs(60)).unwrap();
        assert!(!status.success(), "{mode} with cell {cell} ran");
        let logs = sim.logs();
        assert!(logs.contains(want), "{mode} {cell}: {logs}");
        // Refused before any agent started: no run folder; a folder the run
        // had begun is marked incomplete and holds no agent log.
        if let Some(partial) = flockmesh_tests::partial_run_dir(&run) {
            assert!(partial.join("INCOMPLETE").is_file());
            assert!(
                !partial.join("logs/uav1.log").exists(),
                "an agent was started"
            );
        }
        assert!(!run.exists(), "a refused run left {}", run.display());
    }
}
