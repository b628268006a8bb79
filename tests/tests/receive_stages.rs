//! The receive stages of network studies in real agent processes
//! (`agent/src/mesh/link.rs`): a realtime mesh run turns the scenario's
//! neighbour delay and loss into each agent's receive delay and loss.

use std::time::Duration;

use flockmesh_tests::{agent_log_field, launch, mesh_scenario, read_trajectory, write_file};

/// The receive stages in real agent processes: a scenario's
/// `neighbour_delay_ticks` becomes each realtime agent's receive delay (and
/// changes how the flock travels: 200 ms of delay moved the centroid about
/// 0.16 m at 15 s here, where two delay-free runs differ by about 0.03 m), and its
/// `neighbour_loss` makes each agent drop that share of what it receives.
#[test]
fn realtime_agents_delay_and_drop_what_other_robots_say() {
    let dir = tempfile::tempdir().unwrap();
    let base = mesh_scenario("stages", 3, 15.0, "")
        .replace("[goal]\nq = [0.0, 0.0, 1.0]", "[goal]\nq = [4.0, 0.0, 1.0]");
    let mut centroid_x = Vec::new();
    for (name, header) in [
        ("plain", "neighbour_delay_ticks = 0\n"),
        ("delayed", "neighbour_delay_ticks = 10\n"),
        ("lossy", "neighbour_delay_ticks = 0\nneighbour_loss = 0.5\n"),
    ] {
        let text = base.replace("neighbour_delay_ticks = 0\n", header);
        let scenario = write_file(dir.path(), &format!("{name}.toml"), &text).unwrap();
        let run = dir.path().join(name);
        let mut sim = launch(&scenario, "realtime", &run, &[]).unwrap();
        let status = sim.wait(Duration::from_secs(90)).unwrap();
        assert!(status.success(), "{name}: {status}\n{}", sim.logs());
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
        let last = rows.iter().map(|r| r.tick).max().unwrap();
        let x = rows
            .iter()
            .filter(|r| r.tick == last)
            .map(|r| r.q[0])
            .sum::<f64>()
            / 3.0;
        let file = std::fs::read_to_string(run.join("agents/uav1.toml")).unwrap();
        let log = std::fs::read_to_string(run.join("logs/uav1.log")).unwrap();
        match name {
            "delayed" => assert!(file.contains("receive_delay_ms = 200.0"), "{file}"),
            "lossy" => {
                assert!(file.contains("receive_loss = 0.5"), "{file}");
                let received = agent_log_field(&run, "uav1", "pose fan-in", "poses_received");
                let dropped: f64 = log
                    .lines()
                    .rev()
                    .find_map(|l| l.split("injected_drops: ").nth(1))
                    .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
                    .and_then(|n| n.parse().ok())
                    .unwrap_or_else(|| panic!("no injected_drops in the log"));
                let share = dropped / received;
                eprintln!("lossy: dropped {dropped} of {received} poses received ({share:.3})");
                // Poses and assignments are drawn from one stream; a UAV
                // receives only poses.
                assert!((0.45..0.55).contains(&share), "dropped share {share}");
            }
            _ => assert!(!file.contains("receive_"), "{file}"),
        }
        eprintln!("{name}: centroid x after 15 s {x:.3} m");
        centroid_x.push(x);
    }
    // 200 ms of neighbour delay changes the flight (mid-way it overshoots
    // the delay-free flock; at the end it is farther from the goal, see
    // docs/network-effects.md).
    assert!(
        (centroid_x[0] - centroid_x[1]).abs() > 0.08,
        "plain {} m, delayed {} m",
        centroid_x[0],
        centroid_x[1]
    );
}
