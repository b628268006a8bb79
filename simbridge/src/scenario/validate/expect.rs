//! `[expect]`: the checks a run is held to, and only those its scenario can measure.

use super::*;

/// What the fleet and tables offer, for checking that each expectation
/// has a metric to compare against.
pub(super) struct ExpectNeeds {
    pub(super) uavs: usize,
    pub(super) agents: usize,
    pub(super) goal: bool,
    pub(super) orientation: bool,
    pub(super) obstacles: bool,
    pub(super) ugvs: bool,
}

pub(super) fn expect(
    ctx: &Ctx,
    raw: &RawExpect,
    has: &ExpectNeeds,
) -> Result<ExpectSpec, ScenarioError> {
    let check = |name: &str,
                 value: Option<f64>,
                 signed: bool,
                 available: bool,
                 needs: &str|
     -> Result<Option<f64>, ScenarioError> {
        let Some(v) = value else { return Ok(None) };
        let field = format!("expect.{name}");
        if signed {
            ctx.finite(&field, v)?;
        } else {
            ctx.non_negative(&field, v)?;
        }
        if !available {
            return Err(ctx.invalid(field, num(v), format!("has nothing to check: {needs}")));
        }
        Ok(Some(v))
    };
    Ok(ExpectSpec {
        formation_error_final_mean_max_m: check(
            "formation_error_final_mean_max_m",
            raw.formation_error_final_mean_max_m,
            false,
            has.uavs >= 2,
            "needs at least 2 UAVs",
        )?,
        goal_error_final_max_m: check(
            "goal_error_final_max_m",
            raw.goal_error_final_max_m,
            false,
            has.goal && has.uavs >= 1,
            "needs a [goal] and at least one UAV",
        )?,
        goal_error_final_min_m: check(
            "goal_error_final_min_m",
            raw.goal_error_final_min_m,
            false,
            has.goal && has.uavs >= 1,
            "needs a [goal] and at least one UAV",
        )?,
        orientation_error_final_max_deg: check(
            "orientation_error_final_max_deg",
            raw.orientation_error_final_max_deg,
            false,
            has.orientation,
            "needs an [orientation] table",
        )?,
        obstacle_clearance_min_m: check(
            "obstacle_clearance_min_m",
            raw.obstacle_clearance_min_m,
            true,
            has.obstacles && has.uavs >= 1,
            "needs [[obstacles]] and at least one UAV",
        )?,
        ugv_cluster_error_final_max_m: check(
            "ugv_cluster_error_final_max_m",
            raw.ugv_cluster_error_final_max_m,
            false,
            has.ugvs,
            "needs UGVs in the fleet",
        )?,
        min_inter_agent_distance_min_m: check(
            "min_inter_agent_distance_min_m",
            raw.min_inter_agent_distance_min_m,
            false,
            has.agents >= 2,
            "needs at least 2 agents",
        )?,
        same_kind_distance_min_m: check(
            "same_kind_distance_min_m",
            raw.same_kind_distance_min_m,
            false,
            has.agents >= 2,
            "needs at least 2 agents",
        )?,
        uavs_not_landed_final_max: check(
            "uavs_not_landed_final_max",
            raw.uavs_not_landed_final_max,
            false,
            has.uavs >= 1,
            "needs at least one UAV",
        )?,
    })
}
