//! Flockmesh per-robot agent library.
//!
//! - [`law`]: the flocking control law, pure (no IO, no clock, no
//!   randomness).
//! - [`step`]: the control step every runner calls: law, limits, frames;
//!   [`robot`] the kind and limits it takes, [`safety`] its filter.
//! - [`runtime`]: the agent as a pure node (neighbour table, failsafe
//!   modes, lockstep protocol, robot command); [`mesh`] the Zenoh shell
//!   that feeds it.
//! - [`kinematics`]: the omni-wheel UGV base, for wheel-speed commands.
//! - [`explain`]: the snapshot format and report behind
//!   `flockmesh-agent explain`.

pub mod config;
pub mod coupling;
pub mod explain;
pub mod flight;
pub mod host;
pub mod kinematics;
pub mod law;
pub mod mesh;
pub mod near;
pub mod robot;
pub mod runtime;
pub mod safety;
pub mod step;
pub mod transport;

pub use law::Vec3;
