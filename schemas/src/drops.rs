//! Why a receiver dropped a sample, and how many it dropped: the rows an
//! agent reports in its [`Telemetry`](crate::Telemetry).
//!
//! Every receiver (agent, simbridge) drops what it cannot trust — a payload
//! that does not decode, a number beyond the physical bounds, a sequence
//! number that would take over another robot's slot, a replayed clear, a
//! sample on a sealed channel without the seal — and counts each drop per
//! reason and per sender, so an attack leaves a trace where a user looks
//! (telemetry, the run's metrics) instead of only in a debug log.

use serde::{Deserialize, Serialize};

use crate::AgentId;

/// Why a sample was dropped. (Text formats spell it in snake case; the wire
/// uses the variant index: append new reasons at the end.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// The payload does not decode, or its key does not parse.
    Malformed,
    /// A number beyond the physical bounds, or a pose that moved faster
    /// than any robot can.
    Implausible,
    /// A sequence number out of its sender's live sequence (a jump, or a
    /// number it already used) while that sequence is still being heard.
    OutOfSequence,
    /// A clear (estop release) older than the estop it would release.
    StaleClear,
    /// A sample on a channel the run seals (clock, robot state, robot
    /// command of a launched mesh) without the run's seal: not from the
    /// launcher or the robot's own agent.
    Unsealed,
    /// A new sender refused because the table of senders is full.
    TableFull,
}

impl DropReason {
    /// Every reason, in wire order.
    pub const ALL: [DropReason; 6] = [
        DropReason::Malformed,
        DropReason::Implausible,
        DropReason::OutOfSequence,
        DropReason::StaleClear,
        DropReason::Unsealed,
        DropReason::TableFull,
    ];

    /// The snake-case name (`out_of_sequence`), as text formats spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            DropReason::Malformed => "malformed",
            DropReason::Implausible => "implausible",
            DropReason::OutOfSequence => "out_of_sequence",
            DropReason::StaleClear => "stale_clear",
            DropReason::Unsealed => "unsealed",
            DropReason::TableFull => "table_full",
        }
    }
}

impl std::fmt::Display for DropReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Samples dropped for one reason from one sender.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DropCount {
    /// Why.
    pub reason: DropReason,
    /// The claimed sender (the id in the sample's key); `None` when the key
    /// names none, or for the row that sums the senders past the
    /// [`MAX_DROP_ROWS`](crate::limits::MAX_DROP_ROWS) bound.
    pub sender: Option<AgentId>,
    /// How many so far.
    pub count: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wire_index_is_the_order_of_all() {
        for (i, r) in DropReason::ALL.into_iter().enumerate() {
            assert_eq!(postcard::to_stdvec(&r).unwrap(), vec![i as u8], "{r}");
        }
    }
}
