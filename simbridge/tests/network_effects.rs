//! The delay/loss study (docs/network-effects.md): the baseline row is the
//! plain run, the sweep is deterministic, and each effect goes the way the
//! doc says. That doc's tables are the bare law (`[safety] enabled =
//! false`); with the safety filter on the same cells do not collide
//! (docs/safety.md).

use flockmesh_simbridge::metrics;
use flockmesh_simbridge::network_effects::sweep;
use flockmesh_simbridge::{simulate, Scenario};

fn text(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The file with the safety filter off: the bare law the doc measures.
fn bare(name: &str) -> String {
    text(name) + "\n[safety]\nenabled = false\n"
}

#[test]
fn the_zero_row_is_the_plain_run_and_delay_slows_arrival() {
    let t = bare("6.1.3-formation-flocking.toml");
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
    let closest = |cells: &[flockmesh_simbridge::network_effects::Cell], i: usize| {
        cells[i]
            .metrics
            .safety
            .closest_uav_pair
            .as_ref()
            .unwrap()
            .min_distance_m
    };
    let cells = sweep(
        &bare("coord-3ugv-12uav.toml"),
        "coord",
        &[0.0, 20.0],
        &[0.0],
    )
    .unwrap();
    assert!(closest(&cells, 0) > 0.3, "baseline {}", closest(&cells, 0));
    assert!(
        closest(&cells, 1) < 0.05,
        "bare, 20 ms: {}",
        closest(&cells, 1)
    );
    // The same cells with the safety filter (the default): no collision.
    let text = text("coord-3ugv-12uav.toml");
    let safe = sweep(&text, "coord", &[20.0, 200.0], &[0.0, 0.3]).unwrap();
    for (i, c) in safe.iter().enumerate() {
        assert!(
            closest(&safe, i) >= 0.15,
            "filtered, {} ms {}: closest pair {}",
            c.delay_ms,
            c.loss,
            closest(&safe, i)
        );
    }
}
