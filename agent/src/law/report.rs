//! The numbers behind each term of one step (`explain`, the tests): what a
//! neighbour, an obstacle and the orientation contributed and why.

use serde::Serialize;

use super::*;

/// Why a candidate neighbour was or was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NeighbourStatus {
    /// Within `r`: it contributed to grad, cons and int.
    Used,
    /// At or beyond `r`.
    OutOfRange,
    /// It carries the agent's own id and was skipped.
    IsSelf,
}

/// The numbers behind one candidate neighbour.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NeighbourReport {
    /// Its id.
    pub id: String,
    /// `‖q_j − q_i‖` (m).
    pub distance: f64,
    /// `‖q_j − q_i‖σ` (the product law: `s = ‖q_j − q_i‖ / d_ij`).
    pub sigma_distance: f64,
    /// `d_ij` (m), `None` when a shape has no point for the pair.
    pub desired_distance: Option<f64>,
    /// `φ_α(‖q_j − q_i‖σ)` (0 when not used; the product law: its pair
    /// force `f(s)`).
    pub phi_alpha: f64,
    /// `a_ij` (0 when not used; the product law: the Metropolis weight
    /// `w_ij`).
    pub a_ij: f64,
    /// Used or why not.
    pub status: NeighbourStatus,
    /// The product law: whether the pair is a β-skeleton edge (only edges
    /// attract); `None` under the thesis's law and for unused candidates.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skeleton_edge: Option<bool>,
}

/// The numbers behind one obstacle.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObstacleReport {
    /// Index in the input list.
    pub index: usize,
    /// Its β-agent.
    pub beta_agent: BetaAgent,
    /// `‖q̂ − q_i‖` (m).
    pub distance: f64,
    /// `‖q̂ − q_i‖σ`.
    pub sigma_distance: f64,
    /// `‖q̂ − q_i‖ < r_obs`.
    pub in_range: bool,
    /// `φ_β` as used (0 when out of range; at the clamped mirror depth
    /// inside a sphere).
    pub phi_beta: f64,
    /// `b_ik` (0 when out of range).
    pub b_ik: f64,
}

/// The numbers behind the orientation term.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OrientationReport {
    /// Centroid q_c of the agent and its used neighbours.
    pub centroid: Vec3,
    /// Whether the orientation agent was visible (self or a used neighbour).
    pub agent_visible: bool,
    /// Current angle δ_c (rad), when defined.
    pub delta_c_rad: Option<f64>,
    /// `α = wrap(δ_ref − δ_c)` (rad), when defined.
    pub error_rad: Option<f64>,
    /// Tangent `t̂_i`.
    pub tangent: Vec3,
}

/// Everything [`compute_terms_with_report`] adds to [`LawOutput`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LawReport {
    /// `r_α = ‖r‖σ`.
    pub r_alpha: f64,
    /// `d_β = ‖d_obs‖σ`.
    pub d_beta: f64,
    /// The gradient gain used (c1α, or eq. 7.1's adapted value).
    pub c1_alpha_effective: f64,
    /// `e_i = Σ φ_α n_ij` this step.
    pub e_i: Vec3,
    /// The integral before the update.
    pub integral_before: Vec3,
    /// The integral after the update (the value `int` uses).
    pub integral_after: Vec3,
    /// One entry per candidate neighbour, in input order.
    pub neighbours: Vec<NeighbourReport>,
    /// One entry per obstacle, in input order.
    pub obstacles: Vec<ObstacleReport>,
    /// The orientation term's inputs, when a reference is given.
    pub orientation: Option<OrientationReport>,
    /// The product law: the sphere navigation was routed around and the
    /// waypoint it steered to instead of the goal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub route: Option<super::route::Route>,
}

impl NeighbourReport {
    /// A candidate that was not used: itself, or at or beyond `r`.
    pub(crate) fn unused(
        id: &str,
        distance: f64,
        sigma_distance: f64,
        desired_distance: Option<f64>,
        is_self: bool,
    ) -> Self {
        NeighbourReport {
            id: id.to_string(),
            distance,
            sigma_distance,
            desired_distance,
            phi_alpha: 0.0,
            a_ij: 0.0,
            status: if is_self {
                NeighbourStatus::IsSelf
            } else {
                NeighbourStatus::OutOfRange
            },
            skeleton_edge: None,
        }
    }
}
