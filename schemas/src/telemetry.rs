//! What an agent reports of every control step (`telemetry/<id>`).
//! Validation lives with the other messages' (`messages.rs`).

use serde::{Deserialize, Serialize};

use crate::bounded;
use crate::common::{CmdMode, Header};
use crate::drops::DropCount;
use crate::flight::{FlightPhase, NotReady};
use crate::id::AgentId;

/// One control step of one agent, every term separately. Key:
/// `telemetry/<id>`.
///
/// The terms are accelerations for a UAV and velocities for a UGV (the
/// law's output), world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The mode of the command this step produced.
    pub mode: CmdMode,
    /// Formation gradient term `c1α Σ φ_α n_ij`.
    pub grad: [f64; 3],
    /// Velocity consensus term `c2α Σ a_ij (p_j − p_i)`.
    pub cons: [f64; 3],
    /// Integral term `c3α ∫ e_i dt`.
    pub int: [f64; 3],
    /// Obstacle (β) term.
    pub beta: [f64; 3],
    /// Navigation (γ) term.
    pub gamma: [f64; 3],
    /// Orientation (δ) term.
    pub delta: [f64; 3],
    /// Sum of the terms, before limits.
    pub total: [f64; 3],
    /// The output after limits (saturation, geofence).
    pub u: [f64; 3],
    /// The safety filter's correction of the velocity setpoint (m/s):
    /// what it changed of the law's command; zero when it did not act.
    pub safe: [f64; 3],
    /// The safety filter found no command meeting every constraint and
    /// braked the robot.
    pub safety_infeasible: bool,
    /// The neighbours used this step, at most
    /// [`MAX_NEIGHBOURS`](crate::limits::MAX_NEIGHBOURS).
    #[serde(deserialize_with = "bounded::neighbours")]
    pub neighbours: Vec<AgentId>,
    /// Time since the previous step started, microseconds.
    pub loop_period_us: u32,
    /// Time this step took to compute, microseconds.
    pub compute_us: u32,
    /// Samples dropped so far, for any reason: the sum of `drops`.
    pub dropped_samples: u64,
    /// UGVs: the assignment this step followed, by its epoch (fencing makes
    /// it non-decreasing); `None` for UAVs and before the first one.
    pub assignment: Option<AssignmentRef>,
    /// Every sample this agent dropped so far, per reason and claimed
    /// sender, at most [`MAX_DROP_ROWS`](crate::limits::MAX_DROP_ROWS) rows
    /// (the last rows sum the senders past the bound per reason).
    #[serde(deserialize_with = "bounded::drops")]
    pub drops: Vec<DropCount>,
    /// The flight phase after this step.
    pub phase: FlightPhase,
    /// The robot's battery fraction, `[0, 1]`, as its last state said.
    pub battery: Option<f64>,
    /// The robot's link quality, `[0, 1]`, as its last state said.
    pub link: Option<f64>,
    /// Why it could not take off now, sorted, each reason once; empty:
    /// ready.
    #[serde(deserialize_with = "bounded::not_ready")]
    pub not_ready: Vec<NotReady>,
}

/// Which assignment: its term and leader (the fencing epoch).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct AssignmentRef {
    /// The election term.
    pub term: u64,
    /// The leader that computed it.
    pub leader: AgentId,
}
