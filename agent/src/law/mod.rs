//! The flocking control law of DESIGN.md §3 (Olfati-Saber 2006 Algorithm 2
//! with Saif 2019's integral term and the thesis's rotational potential).
//!
//! Everything here is pure: numbers in, numbers out. No IO, no clock, no
//! randomness, no allocation beyond the list of neighbours used, so the
//! same code runs in the pure simulator, in the mesh agent and on a robot,
//! and every term can be tested against a value worked by hand.
//!
//! Where each term lives:
//! - [`sigma`]: σ-norm, σ_ε, the bump ρ_h, σ1, φ, φ_α, φ_β;
//! - [`params`]: [`GainsConfig`] (raw TOML) → [`Gains`] (validated);
//! - [`formation`]: desired distances (lattice or shape template);
//! - [`obstacle`]: β-agents of spheres and walls;
//! - [`terms`]: [`compute_terms`], which sums grad, cons, int, beta, gamma
//!   and delta for one agent;
//! - [`lattice`]: the product law's α part (`law = "flockmesh"`), in the
//!   same term slots;
//! - [`route`]: the product law's navigation target around a sphere on
//!   the path.

pub mod formation;
pub mod lattice;
pub mod obstacle;
pub mod params;
pub mod report;
pub mod route;
pub mod shared_id;
pub mod sigma;
pub mod terms;

pub use formation::Formation;
pub use obstacle::{BetaAgent, Obstacle};
pub use params::{Gains, GainsConfig, Law, NavigationForm, ParamError};
pub use terms::{
    compute_terms, compute_terms_with_report, LawReport, NeighbourReport, NeighbourStatus,
    ObstacleReport, OrientationReport,
};

use std::sync::Arc;

use serde::{Deserialize, Serialize};

/// World-frame 3-vector (m, m/s or m/s²).
pub type Vec3 = nalgebra::Vector3<f64>;

/// Another agent as this agent sees it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Neighbour {
    /// The neighbour's id, shared: the law hands it back in
    /// `neighbours_used` without allocating (a pure run of 10,000 UAVs
    /// has over a million neighbour pairs per tick).
    #[serde(with = "shared_id")]
    pub id: Arc<str>,
    /// Position (m).
    pub q: Vec3,
    /// Velocity (m/s).
    pub p: Vec3,
}

/// Navigation goal (the γ-agent).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// Goal position q_r (m).
    pub q_r: Vec3,
    /// Goal velocity p_r (m/s).
    pub p_r: Vec3,
}

/// Orientation reference for the rotational potential (thesis §3.2.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationRef {
    /// Desired angle δ_ref (rad, about z) of the vector from the centroid to
    /// the orientation agent.
    pub reference_rad: f64,
    /// The orientation agent's id.
    pub agent: String,
}

/// Which integrator the command drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Dynamics {
    /// UGV: the law's output is a velocity; damping terms are left out.
    SingleIntegrator,
    /// UAV: the law's output is an acceleration.
    DoubleIntegrator,
}

/// State the law carries from one step to the next.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LawState {
    /// `I = ∫ e_i dt`, advanced by forward Euler.
    pub integral: Vec3,
}

/// Every term of the law for one agent at one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Terms {
    /// Formation gradient `c1α Σ φ_α n_ij`.
    pub grad: Vec3,
    /// Velocity consensus `c2α Σ a_ij (p_j − p_i)` (zero for a UGV).
    pub cons: Vec3,
    /// Integral `c3α I` (with `I` after this step's update).
    pub int: Vec3,
    /// Obstacle avoidance (repulsion, plus damping for a UAV).
    pub beta: Vec3,
    /// Navigation to the goal.
    pub gamma: Vec3,
    /// Orientation (rotational potential).
    pub delta: Vec3,
    /// Sum of the terms, before any limit.
    pub total: Vec3,
}

/// What the law needs about one agent and its surroundings.
#[derive(Clone, Copy, Debug)]
pub struct LawInput<'a> {
    /// This agent's id.
    pub id: &'a str,
    /// Position (m).
    pub q: Vec3,
    /// Velocity (m/s).
    pub p: Vec3,
    /// All candidates; the law keeps those with `‖q_j − q_i‖ < r`.
    pub neighbours: &'a [Neighbour],
    /// Obstacles; the law keeps those whose β-agent is within `r_obs`.
    pub obstacles: &'a [Obstacle],
    /// Navigation goal, if any.
    pub goal: Option<&'a Goal>,
    /// Orientation reference, if any.
    pub orientation: Option<&'a OrientationRef>,
}

/// Result of [`compute_terms`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LawOutput {
    /// The terms and their sum.
    pub terms: Terms,
    /// Ids of the neighbours within range, in the order summed.
    #[serde(serialize_with = "shared_id::serialize_all")]
    pub neighbours_used: Vec<Arc<str>>,
}

/// Why the law refused to produce a command.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LawError {
    /// A NaN or infinite input (or, as a last guard, output).
    #[error("non-finite value in {field}")]
    NonFinite {
        /// Where, e.g. `neighbours[b1].q`, `obstacles[0].radius`, `dt`.
        field: String,
    },
    /// A finite value outside its allowed range.
    #[error("{field} = {value}: {requirement}")]
    Invalid {
        /// Where, e.g. `dt`, `limits.max_speed`.
        field: String,
        /// The value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A shape formation has no template point for an agent that needs one.
    #[error("agent {id} has no point in the formation template")]
    NotInFormation {
        /// The missing id.
        id: String,
    },
    /// A formation that cannot be used.
    #[error("invalid formation: {reason}")]
    InvalidFormation {
        /// What is wrong.
        reason: String,
    },
    /// The same neighbour id twice in one step's input.
    #[error("neighbour {id} appears more than once")]
    DuplicateNeighbour {
        /// The repeated id.
        id: String,
    },
}
