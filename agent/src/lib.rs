//! Flockmesh per-robot agent library.
//!
//! - [`law`]: the flocking control law, pure (no IO, no clock, no
//!   randomness).
//! - [`step`]: the control step every runner calls: law, limits, frames.
//! - [`explain`]: the snapshot format and report behind
//!   `flockmesh-agent explain`.

pub mod explain;
pub mod law;
pub mod step;

pub use law::Vec3;
