//! The scenario's `[expect]` bounds checked against the metrics.

use super::*;

fn check(
    name: &'static str,
    metric: &'static str,
    value: Option<f64>,
    comparison: &'static str,
    bound: f64,
) -> Check {
    let passed = match (value, comparison) {
        (Some(v), "<=") => v <= bound,
        (Some(v), ">=") => v >= bound,
        _ => false,
    };
    Check {
        name,
        metric,
        value,
        comparison,
        bound,
        passed,
    }
}

/// Evaluates `[expect]` against computed metrics; one [`Check`] per bound
/// given, in the contract's order.
pub fn evaluate(expect: &ExpectSpec, m: &Metrics) -> Vec<Check> {
    let mut checks = Vec::new();
    if let Some(bound) = expect.formation_error_final_mean_max_m {
        checks.push(check(
            "formation_error_final_mean_max_m",
            "formation.error_final_mean_m",
            m.formation.as_ref().and_then(|f| f.error_final_mean_m),
            "<=",
            bound,
        ));
    }
    let goal_error = m.goal.as_ref().map(|g| g.error_final_m);
    if let Some(bound) = expect.goal_error_final_max_m {
        checks.push(check(
            "goal_error_final_max_m",
            "goal.error_final_m",
            goal_error,
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.goal_error_final_min_m {
        checks.push(check(
            "goal_error_final_min_m",
            "goal.error_final_m",
            goal_error,
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.orientation_error_final_max_deg {
        checks.push(check(
            "orientation_error_final_max_deg",
            "orientation.error_final_abs_deg",
            m.orientation.as_ref().map(|o| o.error_final_abs_deg),
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.obstacle_clearance_min_m {
        checks.push(check(
            "obstacle_clearance_min_m",
            "obstacles.clearance_min_m",
            m.obstacles.as_ref().map(|o| o.clearance_min_m),
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.ugv_cluster_error_final_max_m {
        // The worst UGV; a UGV without a cluster at the end has no value,
        // which fails the check.
        let worst = m
            .ugvs
            .iter()
            .map(|u| u.final_error_m)
            .try_fold(None::<f64>, |acc, e| {
                e.map(|e| Some(acc.map_or(e, |a: f64| a.max(e))))
            })
            .flatten();
        checks.push(check(
            "ugv_cluster_error_final_max_m",
            "max(ugvs[].final_error_m)",
            worst,
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.min_inter_agent_distance_min_m {
        checks.push(check(
            "min_inter_agent_distance_min_m",
            "inter_agent.min_distance_m",
            m.inter_agent.as_ref().map(|i| i.min_distance_m),
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.same_kind_distance_min_m {
        let closest = [&m.safety.closest_uav_pair, &m.safety.closest_ugv_pair]
            .into_iter()
            .flatten()
            .map(|p| p.min_distance_m)
            .reduce(f64::min);
        checks.push(check(
            "same_kind_distance_min_m",
            "min(safety.closest_uav_pair, safety.closest_ugv_pair)",
            closest,
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.uavs_not_landed_final_max {
        // Without flight phases every UAV counts as in the air.
        let up = match &m.flight {
            Some(f) => f.uavs.iter().filter(|u| !u.final_phase.is_down()).count(),
            None => usize::MAX,
        };
        checks.push(check(
            "uavs_not_landed_final_max",
            "flight.uavs[] not down",
            (up != usize::MAX).then_some(up as f64),
            "<=",
            bound,
        ));
    }
    checks
}
