//! What every message shares: the header and its stamp, and the command
//! mode a command and a telemetry sample both carry. A module of its own so
//! the message modules depend on it and not on each other.

use serde::{Deserialize, Serialize};

use crate::id::AgentId;

/// When a message was produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Stamp {
    /// A lockstep simulation tick (the `tick` of the [`SimClock`] it answers).
    Tick(u64),
    /// Wall time: nanoseconds since the Unix epoch.
    UnixNanos(u64),
}

/// The first field of every message: who sent it, in which order, and when.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Header {
    /// The sending agent (or tool: the mission station, the simbridge).
    pub sender: AgentId,
    /// The sender's sequence number for this key; it grows by one per
    /// sample, so a receiver can spot gaps and reordering.
    pub seq: u64,
    /// When the sample was produced.
    pub stamp: Stamp,
}

impl Header {
    /// A header from its three parts.
    pub fn new(sender: AgentId, seq: u64, stamp: Stamp) -> Self {
        Self { sender, seq, stamp }
    }
}

/// What a robot is told to do with a command. (Text formats spell it
/// `track` / `hold` / `stop`.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CmdMode {
    /// Follow the setpoint (normal formation control).
    Track,
    /// Keep the current position (e.g. no goal yet, or stale neighbours).
    Hold,
    /// Stop moving (emergency stop engaged, or shutting down).
    Stop,
}
