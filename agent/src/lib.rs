//! Flockmesh per-robot agent library.
//!
//! - [`law`]: the flocking control law, pure (no IO, no clock, no
//!   randomness).
//! - [`step`]: the control step every runner calls: law, limits, frames.
//! - [`runtime`]: the agent's runtime decisions (neighbour table, failsafe
//!   modes, robot command), pure cores the Zenoh shell feeds.
//! - [`kinematics`]: the omni-wheel UGV base, for wheel-speed commands.
//! - [`explain`]: the snapshot format and report behind
//!   `flockmesh-agent explain`.

pub mod config;
pub mod coupling;
pub mod explain;
pub mod kinematics;
pub mod law;
pub mod mesh;
pub mod runtime;
pub mod safety;
pub mod step;

pub use law::Vec3;
