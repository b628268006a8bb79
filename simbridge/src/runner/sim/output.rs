//! What one agent's control step produced at one tick: the record's
//! terms and the plant's input, whoever computed it (the pure runner's
//! controllers or a mesh agent).

use std::sync::Arc;

use flockmesh_agent::law::Terms;
use flockmesh_schemas::FlightPhase;

use crate::scenario::Vec3;

/// What one agent's control step produced at one tick, whoever ran it.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentOutput {
    /// Every control term.
    pub terms: Terms,
    /// The command after limits.
    pub u: Vec3,
    /// The world-frame velocity setpoint the plant takes (m/s).
    pub world_velocity: Vec3,
    /// Ids of the neighbours the law used.
    pub neighbours: Vec<Arc<str>>,
    /// The safety filter's correction of the velocity setpoint (m/s).
    pub safe: Vec3,
    /// The filter found no command meeting every constraint: the robot
    /// braked.
    pub infeasible: bool,
    /// Motors off (a Stop command: on the floor, on a deck, stopped):
    /// the battery does not drain.
    pub stopped: bool,
    /// The robot's flight phase after this step (`None`: not known, the
    /// telemetry did not arrive).
    pub phase: Option<FlightPhase>,
}

impl AgentOutput {
    /// No command: zero terms, zero velocity (an empty UGV cluster, or a
    /// mesh agent whose command did not arrive).
    pub fn hold() -> Self {
        AgentOutput {
            terms: Terms::default(),
            u: Vec3::zeros(),
            world_velocity: Vec3::zeros(),
            neighbours: Vec::new(),
            safe: Vec3::zeros(),
            infeasible: false,
            stopped: false,
            phase: None,
        }
    }

    /// Motors off: on the floor or a deck (a Stop command).
    pub fn idle() -> Self {
        AgentOutput {
            stopped: true,
            ..Self::hold()
        }
    }

    /// The output of one control step.
    pub fn of_step(out: flockmesh_agent::step::StepOutput) -> Self {
        AgentOutput {
            terms: out.terms,
            u: out.u,
            world_velocity: out.command.world_velocity,
            neighbours: out.neighbours_used,
            safe: out.safety.correction,
            infeasible: out.safety.infeasible,
            stopped: false,
            phase: None,
        }
    }
}
