//! Flockmesh coordinator: the decisions the UGVs take for the whole team.
//!
//! [`clustering`] splits the UAVs into one cluster per UGV and decides when
//! to reassign them (thesis §3.3, Algorithm 1, with a stable variant that
//! does not flip-flop). It is a pure state machine: positions and the time
//! are handed in, assignments come out; no clock, no IO, a seeded RNG.
//!
//! [`election`] decides which candidate (a UGV agent or a ground station)
//! computes the clusters: the live candidate of highest rank, with terms and
//! fencing so a stale leader is ignored. Also pure.
//!
//! [`service`] is the coordinator every UGV agent embeds (and a ground
//! station can run): election, clustering as leader, fencing; pure too, the
//! shells (the agent, `flockmesh-coordinator candidate`) do the IO.
//!
//! [`status`] builds the `status` / `watch` view of the fleet's
//! coordination.
//!
//! [`net`] holds the Zenoh session arguments every binary shares, and
//! admits a session only when [`exposure`] finds it secured or local (or
//! the user asked for lab mode).
//!
//! [`acl`] generates the fleet's Zenoh access control by role (mission
//! station, UGVs, UAVs, bridges, ground station).
//!
//! [`mission`] holds the pure parts of the mission-station commands of the
//! `flockmesh-coordinator` binary (goal, obstacles, estop).
//!
//! This package is a library only: the `flockmesh-coordinator` binary is
//! the `flockmesh-station` package (`station/`), so that its commands can
//! use the simbridge's library (run folders, metrics, plots), which
//! depends on this one.

pub mod acl;
pub mod cli;
pub mod clustering;
pub mod election;
pub mod exposure;
pub mod mission;
pub mod net;
pub mod seal;
pub mod service;
pub mod status;
