//! The agent's runtime decisions as pure, synchronously testable cores.
//!
//! The `flockmesh-agent` process runs one Zenoh shell per robot. Everything
//! that shell has to *decide* lives here, so the shell only moves bytes and
//! reads the clock:
//!
//! - [`neighbours`]: the latest pose of every other agent, with sequence
//!   ordering, staleness and a bounded capacity; it produces the sorted
//!   neighbour candidates the control step takes and answers `near`
//!   queries.
//! - [`failsafe`]: the mode machine (`Track`, `Hold`, `Stop`, `Estop`) fed
//!   by own-state arrivals, the mission station's emergency stop and
//!   ticks.
//! - [`command`]: the robot command a failsafe mode and a control step
//!   produce.
//! - [`drops`]: what the agent dropped, per reason and sender (telemetry
//!   and the run's metrics), with bounded memory and rate-limited logging.
//! - [`node`]: the whole agent as one pure node (inputs in with the time,
//!   outputs out as a list, [`node::Node::poll_timeout`] for the next
//!   wake-up) built of the cores above; the Zenoh shell (`crate::mesh`)
//!   only declares, selects, executes outputs and tears down.
//! - [`lockstep`]: the lockstep protocol's state machine, and [`buffer`]
//!   the poses it keeps by tick.
//! - [`link`]: the receive delay and loss stages of the network studies.
//! - [`near`]: the `near=x,y,z,r` query parameter.
//!
//! Nothing here reads a clock, sleeps, spawns or does IO. Time is handed in
//! as a [`Duration`] "now" since an arbitrary epoch chosen by the caller
//! (the shell uses a monotonic clock; tests use literal values), so every
//! decision is a function of the inputs and can be asserted exactly.
//! A `now` earlier than a time already seen is tolerated: ages saturate at
//! zero rather than panic.

use std::time::Duration;

pub mod buffer;
pub mod cells;
pub mod command;
pub mod drops;
pub mod failsafe;
pub mod link;
pub mod lockstep;
pub mod near;
pub mod neighbours;
pub mod node;

/// A runtime configuration value that cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A duration outside its allowed range.
    #[error("{field} = {value:?} is invalid: {requirement}")]
    Duration {
        /// The configuration field, e.g. `failsafe.hold_after`.
        field: &'static str,
        /// The value given.
        value: Duration,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// A number outside its allowed range.
    #[error("{field} = {value} is invalid: {requirement}")]
    Number {
        /// The configuration field, e.g. `neighbours.max_speed_m_s`.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// A count outside its allowed range.
    #[error("{field} = {value} is invalid: {requirement}")]
    Count {
        /// The configuration field, e.g. `neighbours.capacity`.
        field: &'static str,
        /// The value given.
        value: usize,
        /// What the value must satisfy.
        requirement: &'static str,
    },
}

/// `now − then`, or zero if the caller's clock went backwards.
pub(crate) fn age(now: Duration, then: Duration) -> Duration {
    now.saturating_sub(then)
}
