//! The delay/loss study (docs/network-effects.md): the baseline row is the
//! plain run, the sweep is deterministic, and each effect goes the way the
//! doc says.

use flockmesh_simbridge::metrics;
use flockmesh_simbridge::network_effects::sweep;
use flockmesh_simbridge::{simulate, Scenario};

fn text(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn the_zero_row_is_the_plain_run_and_delay_slows_arrival() {
    let t = text("6.1.3-formation-flocking.toml");
    let cells = sweep(&t, "6.1.3", &[0.0, 200.0], &[0.0, 0.3]).unwrap();
    assert_eq!(cells.len(), 4);
    // 6.1.3 has no delay of its own: the (0 ms, 0 %) cell is the file's run.
    let plain = Scenario::from_toml_str(&t, "6.1.3").unwrap();
    assert_eq!(plain.neighbour_delay_ticks(), 0);
    let m = metrics::compute(&plain, &simulate(&plain).unwrap());
    let goal = |m: &metrics::Metrics| m.goal.as_ref().unwrap().error_final_m;
    assert_eq!(goal(&cells[0].metrics), goal(&m));
    // Same inputs, same numbers.
    let again = sweep(&t, "6.1.3", &[200.0], &[0.3]).unwrap();
    assert_eq!(goal(&again[0].metrics), goal(&cells[3].metrics));
    // Delay slows arrival a lot; loss adds a little; the shape holds.
    assert!(goal(&cells[2].metrics) > 100.0 * goal(&cells[0].metrics).max(1e-4));
    assert!(goal(&cells[1].metrics) > goal(&cells[0].metrics));
    assert!(goal(&cells[3].metrics) > goal(&cells[2].metrics));
    for c in &cells {
        let f = c
            .metrics
            .formation
            .as_ref()
            .unwrap()
            .error_final_mean_m
            .unwrap();
        assert!(
            f < 0.005,
            "{} ms {}: formation error {f}",
            c.delay_ms,
            c.loss
        );
        let d = c.metrics.inter_agent.as_ref().unwrap().min_distance_m;
        assert!(d > 0.15, "{} ms {}: min distance {d}", c.delay_ms, c.loss);
    }
}

#[test]
fn a_delay_that_is_not_whole_ticks_is_refused() {
    let t = text("6.1.3-formation-flocking.toml");
    let err = sweep(&t, "6.1.3", &[25.0], &[0.0]).unwrap_err().to_string();
    assert!(
        err.contains("25") && err.contains("multiple of dt"),
        "{err}"
    );
}

#[test]
fn the_three_dimensional_groups_collapse_under_one_tick_of_delay() {
    let t = text("coord-3ugv-12uav.toml");
    let cells = sweep(&t, "coord", &[0.0, 20.0], &[0.0]).unwrap();
    let min = |i: usize| {
        cells[i]
            .metrics
            .inter_agent
            .as_ref()
            .unwrap()
            .min_distance_m
    };
    assert!(min(0) > 0.3, "baseline min distance {}", min(0));
    assert!(min(1) < 0.05, "with 20 ms: min distance {}", min(1));
}
