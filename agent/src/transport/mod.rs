//! The receive plumbing an agent's Zenoh shell ([`crate::mesh`]) stands on,
//! kept apart from it so the shell stays the thin loop it is:
//!
//! - [`bus`]: subscriptions shared by the agents of one session (a host's
//!   agents declare one Zenoh subscriber per distinct key between them);
//! - [`clock`]: the lockstep clock, decoded once per process;
//! - [`inbox`]: the realtime inbox, where high-rate samples wait for the
//!   loop's next wake-up instead of waking it one by one.

pub mod bus;
pub(crate) mod clock;
pub mod inbox;
