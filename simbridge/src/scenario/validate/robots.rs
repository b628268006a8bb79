//! `[ugv]`, `[limits.*]` and `[models]`: what the robots are and may do.

use super::*;

pub(super) fn ugv(ctx: &Ctx, raw: &RawUgv, dt_s: f64) -> Result<UgvSpec, ScenarioError> {
    let d_ugv = ctx.length("ugv.d_ugv", raw.d_ugv)?;
    let angle_deg = ctx.finite("ugv.angle_deg", raw.angle_deg.unwrap_or(DEFAULT_ANGLE_DEG))?;
    let peer_radius = ctx.non_negative(
        "ugv.peer_radius",
        raw.peer_radius.unwrap_or(DEFAULT_PEER_RADIUS_M),
    )?;
    ctx.at_most(
        "ugv.peer_radius",
        peer_radius,
        MAX_LENGTH_M,
        "m (limits::MAX_LENGTH_M)",
    )?;
    let period_s = ctx.positive("ugv.cluster_period_s", raw.cluster_period_s.unwrap_or(dt_s))?;
    let period_ticks = (period_s / dt_s).round();
    if period_ticks < 1.0 || (period_ticks * dt_s - period_s).abs() > 1e-6 * period_s {
        return Err(ctx.invalid(
            "ugv.cluster_period_s",
            num(period_s),
            format!("must be a whole multiple (>= 1) of dt_s = {dt_s}"),
        ));
    }
    let max_iterations = raw.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS);
    if !(1..=MAX_MAX_ITERATIONS).contains(&max_iterations) {
        return Err(ctx.invalid(
            "ugv.max_iterations",
            max_iterations.to_string(),
            format!("must be between 1 and {MAX_MAX_ITERATIONS}"),
        ));
    }
    // [ugv.stable] is checked whatever the rule, so switching a scenario
    // between the rules needs only the one key changed.
    let stable = raw.stable.as_ref();
    let restarts = stable
        .and_then(|s| s.restarts)
        .unwrap_or(StableParams::default().restarts as i64);
    if !(1..=MAX_RESTARTS).contains(&restarts) {
        return Err(ctx.invalid(
            "ugv.stable.restarts",
            restarts.to_string(),
            format!("must be between 1 and {MAX_RESTARTS}"),
        ));
    }
    let margin_m = ctx.non_negative(
        "ugv.stable.margin_m",
        stable
            .and_then(|s| s.margin_m)
            .unwrap_or(StableParams::default().margin_m),
    )?;
    let hold_time_s = ctx.non_negative(
        "ugv.stable.hold_time_s",
        stable
            .and_then(|s| s.hold_time_s)
            .unwrap_or(StableParams::default().hold_time_s),
    )?;
    let rule = match raw.cluster_rule.unwrap_or(RawClusterRule::Stable) {
        RawClusterRule::Thesis => ClusterRuleSpec::Thesis,
        RawClusterRule::Stable => ClusterRuleSpec::Stable {
            restarts: restarts as usize,
            margin_m,
            hold_time_s,
        },
    };
    Ok(UgvSpec {
        d_ugv,
        angle_rad: angle_deg.to_radians(),
        angle_deg,
        peer_radius,
        rule,
        cluster_period_s: period_s,
        cluster_period_ticks: period_ticks as u64,
        max_iterations: max_iterations as usize,
        command: raw.command.unwrap_or_default(),
    })
}

pub(super) fn limits(ctx: &Ctx, prefix: &str, raw: &RawLimits) -> Result<RawLimits, ScenarioError> {
    if let Some(v) = raw.max_speed {
        let field = format!("{prefix}.max_speed");
        ctx.positive(&field, v)?;
        ctx.at_most(&field, v, MAX_SPEED_M_S, "m/s (limits::MAX_SPEED_M_S)")?;
    }
    if let Some(v) = raw.max_accel {
        ctx.positive(&format!("{prefix}.max_accel"), v)?;
    }
    if let Some(g) = &raw.geofence {
        let min = ctx.position(&format!("{prefix}.geofence.min"), &g.min)?;
        let max = ctx.position(&format!("{prefix}.geofence.max"), &g.max)?;
        if let Some(axis) = (0..3).find(|&k| min[k] >= max[k]) {
            return Err(ctx.invalid(
                format!("{prefix}.geofence.max"),
                vec_text(&g.max),
                format!(
                    "must exceed geofence.min = {} on every axis (axis {} does not)",
                    vec_text(&g.min),
                    ["x", "y", "z"][axis]
                ),
            ));
        }
    }
    Ok(raw.clone())
}

pub(super) fn models(
    ctx: &Ctx,
    raw: &RawModels,
    dt_s: f64,
    has_uavs: bool,
) -> Result<ModelsSpec, ScenarioError> {
    let uav = match raw.uav.unwrap_or(RawUavModel::Zoh) {
        RawUavModel::Zoh => UavModelKind::Zoh,
        RawUavModel::Euler => UavModelKind::Euler,
    };
    if has_uavs {
        let params = UavParams {
            discretisation: match uav {
                UavModelKind::Zoh => Discretisation::ZeroOrderHold,
                UavModelKind::Euler => Discretisation::ForwardEuler,
            },
            ..UavParams::crazyflie(dt_s)
        };
        params
            .validate()
            .map_err(|e| ctx.invalid("models.uav", quoted(uav_str(uav)), e.to_string()))?;
    }
    let ugv = match raw.ugv.unwrap_or(RawUgvModel::Integrator) {
        RawUgvModel::Integrator => UgvModelKind::Integrator,
        RawUgvModel::Omni => UgvModelKind::Omni,
    };
    Ok(ModelsSpec { uav, ugv })
}

fn uav_str(kind: UavModelKind) -> &'static str {
    match kind {
        UavModelKind::Zoh => "zoh",
        UavModelKind::Euler => "euler",
    }
}
