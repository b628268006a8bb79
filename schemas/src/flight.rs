//! The flight phases on the wire (DESIGN §10): the phase a pose and a
//! telemetry sample carry, why an agent is not ready to take off, and the
//! mission station's flight order. Validation lives with the other
//! messages' (`messages.rs`).

use serde::{Deserialize, Serialize};

use crate::bounded;
use crate::common::Header;
use crate::id::AgentId;

/// Where a robot is in its flight (DESIGN §10). Text formats spell it
/// `ground`, `taking_off`, `flying`, `holding`, `landing`, `rendezvous`,
/// `landed`.
///
/// A UAV starts on the `ground` when it starts at floor height, else
/// `flying`; only a `flying` UAV runs the law and counts in the others'
/// lattice (the safety filter counts every robot whatever its phase). A UGV
/// is `flying` whenever its law runs (driving), `holding` when told to hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightPhase {
    /// On the floor, motors idle, waiting for a take-off.
    Ground,
    /// Climbing vertically to the take-off height.
    TakingOff,
    /// The law runs.
    Flying,
    /// Keeping its position (a UAV in the air, a UGV on the spot).
    Holding,
    /// Descending vertically to the floor.
    Landing,
    /// Low on battery: flying to a UGV and landing on its deck.
    Rendezvous,
    /// Down (on the floor or a UGV's deck), motors stopped.
    Landed,
}

impl FlightPhase {
    /// The text spelling (`taking_off`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            FlightPhase::Ground => "ground",
            FlightPhase::TakingOff => "taking_off",
            FlightPhase::Flying => "flying",
            FlightPhase::Holding => "holding",
            FlightPhase::Landing => "landing",
            FlightPhase::Rendezvous => "rendezvous",
            FlightPhase::Landed => "landed",
        }
    }

    /// On the floor or a deck: `ground` or `landed`.
    pub fn is_down(self) -> bool {
        matches!(self, FlightPhase::Ground | FlightPhase::Landed)
    }
}

/// Why an agent is not ready to take off (its telemetry's `not_ready`).
/// Text formats spell it `no_state`, `not_settled`, `battery_low`,
/// `link_poor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NotReady {
    /// No fresh state of its own robot.
    NoState,
    /// The robot's position estimate has not settled (its
    /// [`RobotState::settled`] is false).
    NotSettled,
    /// The battery is below the low fraction.
    BatteryLow,
    /// The link quality is below the agent's bound.
    LinkPoor,
}

impl NotReady {
    /// The text spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            NotReady::NoState => "no_state",
            NotReady::NotSettled => "not_settled",
            NotReady::BatteryLow => "battery_low",
            NotReady::LinkPoor => "link_poor",
        }
    }
}

/// What the mission station tells robots to do with their flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FlightOrder {
    /// Climb vertically to `height_m` (world z, metres), then fly.
    Takeoff {
        /// The take-off height, metres, `> 0`.
        height_m: f64,
    },
    /// Descend vertically to the floor and stop.
    Land,
    /// Keep the current position.
    Hold,
    /// Leave `holding` for the phase held from.
    Resume,
}

impl FlightOrder {
    /// `takeoff`, `land`, `hold` or `resume`.
    pub fn as_str(&self) -> &'static str {
        match self {
            FlightOrder::Takeoff { .. } => "takeoff",
            FlightOrder::Land => "land",
            FlightOrder::Hold => "hold",
            FlightOrder::Resume => "resume",
        }
    }
}

/// A flight order from the mission station. Key: `flight`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// What to do.
    pub order: FlightOrder,
    /// The robots it is for, ids strictly ascending, at most
    /// [`MAX_NEIGHBOURS`](crate::limits::MAX_NEIGHBOURS); empty: the whole
    /// fleet.
    #[serde(deserialize_with = "bounded::roster")]
    pub ids: Vec<AgentId>,
    /// Take off even when the agent is not ready (the station checked, or
    /// the operator overrode it).
    pub force: bool,
}

impl Flight {
    /// Whether it is for `id`.
    pub fn applies_to(&self, id: &str) -> bool {
        self.ids.is_empty() || self.ids.iter().any(|i| i.as_str() == id)
    }
}
