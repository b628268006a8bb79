//! Flockmesh's wire: messages, their postcard encoding, key expressions.
//!
//! Every process of a Flockmesh fleet (agents, coordinator, simbridge,
//! tools, a Python client) meets the others only through the types and keys
//! defined here, so this crate is the protocol. It depends on serde,
//! postcard and thiserror and nothing else: no Zenoh, no async runtime, no
//! linear algebra, so any of them can use it and it can be reasoned about
//! alone.
//!
//! * Messages ([`Pose`], [`Goal`], [`Assignment`], ...): one type per payload, each starting with a
//!   [`Header`]; re-exported here.
//! * [`encode`] / [`decode`]: the one pair every sender and receiver uses.
//!   Decoding validates everything (finite floats, bounded lengths, valid
//!   ids, known enum tags, no trailing bytes) and reports the field path of
//!   the first problem, e.g. `Assignment.clusters[2].centre[1]: not finite
//!   (NaN)`. It never panics on hostile input.
//! * [`keys`]: the key expression of every topic, and their parser.
//! * [`reject`]: the counter that decides when a rejected sample is logged;
//!   [`DropReason`] and [`DropCount`], what a receiver reports of its drops.
//! * [`limits`]: the protocol's bounds.
//!
//! The byte layout, for non-Rust clients, is in this crate's `README.md`;
//! `tests/wire/golden.rs` pins it.
//!
//! ```
//! use flockmesh_schemas::{
//!     decode, encode, AgentId, FleetName, FlightPhase, Header, Keys, Pose, RobotKind, Stamp,
//! };
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let keys = Keys::new(&FleetName::new("lund")?);
//! let me = AgentId::new("uav-1")?;
//! let pose = Pose {
//!     header: Header::new(me.clone(), 42, Stamp::Tick(7)),
//!     kind: RobotKind::Uav,
//!     q: [1.0, -2.5, 0.75],
//!     p: [0.25, 0.0, -0.125],
//!     yaw_rad: 1.5,
//!     phase: FlightPhase::Flying,
//! };
//! let bytes = encode(&pose)?;
//! assert_eq!(keys.pose(&me), "flockmesh/v6/lund/pose/uav-1");
//! assert_eq!(decode::<Pose>(&bytes)?, pose);
//!
//! // A NaN never reaches the wire, and the error names the field.
//! let bad = Pose { yaw_rad: f64::NAN, ..pose };
//! assert_eq!(encode(&bad).unwrap_err().to_string(), "cannot encode: Pose.yaw_rad: not finite (NaN)");
//! # Ok(())
//! # }
//! ```

mod bounded;
mod common;
mod de;
mod drops;
mod error;
mod flight;
mod id;
mod messages;
mod telemetry;
mod validate;
mod wire;

pub mod keys;
pub mod reject;

pub use drops::{DropCount, DropReason};
pub use error::{DecodeError, DecodeErrorKind, EncodeError};
pub use id::{AgentId, FleetName, IdError, ObstacleId};
pub use keys::{parse_key, Cell, KeyError, Keys, ParsedKey, Topic};
pub use messages::{
    Assignment, AssignmentRef, ClusterMsg, CmdMode, Estop, Flight, FlightOrder, FlightPhase, Goal,
    Header, Message, NotReady, Obstacle, Obstacles, OrientationRef, Pose, RobotCmd, RobotKind,
    RobotState, Setpoint, Shape, SimClock, Stamp, Telemetry, Waypoint,
};
pub use validate::{ValidationError, Violation};
pub use wire::{decode, encode};

/// The protocol's bounds. Decoding refuses anything beyond them, and so
/// does encoding, so a sender learns about an over-long message before its
/// peers drop it.
pub mod limits {
    /// The largest payload [`decode`](crate::decode) reads and
    /// [`encode`](crate::encode) writes: 1 MiB.
    ///
    /// It is the binding limit for the largest messages: an
    /// [`Assignment`](crate::Assignment) at every per-field bound would be
    /// far larger, but 1 MiB still holds over 15 000 member ids of the
    /// maximum length. Bounding the payload also bounds the memory a
    /// hostile payload can make the decoder allocate.
    pub const MAX_PAYLOAD_BYTES: usize = 1 << 20;
    /// Free-text strings ([`Estop::reason`](crate::Estop::reason)), in bytes
    /// of UTF-8.
    pub const MAX_STRING_BYTES: usize = 256;
    /// Identifiers ([`AgentId`](crate::AgentId),
    /// [`FleetName`](crate::FleetName), [`ObstacleId`](crate::ObstacleId)),
    /// in bytes.
    pub const MAX_ID_LEN: usize = 64;
    /// [`Goal::waypoints`](crate::Goal::waypoints).
    pub const MAX_WAYPOINTS: usize = 1024;
    /// [`Obstacles::obstacles`](crate::Obstacles::obstacles).
    pub const MAX_OBSTACLES: usize = 1024;
    /// [`Assignment::clusters`](crate::Assignment::clusters).
    pub const MAX_CLUSTERS: usize = 1024;
    /// [`ClusterMsg::members`](crate::ClusterMsg::members), per cluster.
    pub const MAX_CLUSTER_MEMBERS: usize = 4096;
    /// [`Telemetry::neighbours`](crate::Telemetry::neighbours).
    pub const MAX_NEIGHBOURS: usize = 4096;
    /// [`Telemetry::drops`](crate::Telemetry::drops): rows of (reason,
    /// sender) drop counts; a receiver past it sums the rest per reason.
    pub const MAX_DROP_ROWS: usize = 64;
    /// [`Telemetry::not_ready`](crate::Telemetry::not_ready): each reason
    /// at most once.
    pub const MAX_NOT_READY: usize = 4;

    // Physical bounds: what a fleet's numbers can mean. A finite value
    // far beyond them (a goal at 1e160 m) is as wrong as a NaN and does as
    // much harm (the law's sums lose every other term), so the wire, the
    // scenario files, the agent configs and the mission commands refuse it
    // alike, naming the field.

    /// Any coordinate of a position (a pose, a robot state, a goal, a
    /// waypoint, an obstacle's centre, a wall's point, a geofence), in
    /// metres from the fleet's origin, per axis: 10 km, far past any radio
    /// range a fleet flies in.
    pub const MAX_POSITION_M: f64 = 10_000.0;
    /// Any component of a velocity, in m/s: 100 m/s, ten times what a
    /// Crazyflie or an omni-wheel UGV can do.
    pub const MAX_SPEED_M_S: f64 = 100.0;
    /// Any length (an obstacle's radius, a range, a distance), in metres:
    /// 10 km.
    pub const MAX_LENGTH_M: f64 = 10_000.0;
    /// The smallest norm a direction (a wall's normal) may have before it is
    /// normalised: below it the direction is noise, not a direction.
    pub const MIN_DIRECTION_NORM: f64 = 1e-6;
}
