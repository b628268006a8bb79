//! The wire messages, one Rust type per Zenoh payload.
//!
//! The postcard layout of a type is its field order and its enum variant
//! order: reordering fields, inserting a variant before another or changing
//! a field's type is a protocol change and needs a new
//! [`WIRE_VERSION`](crate::keys::WIRE_VERSION) (the golden vectors in
//! `tests/wire/golden.rs` fail when that happens by accident). Appending a new
//! enum variant at the end is compatible for new readers only.
//!
//! Every message starts with a [`Header`]. Floats are `f64` and must be
//! finite; vectors are `[f64; 3]` in the world frame (x, y, z; metres,
//! metres per second) unless the field says otherwise. Lengths are bounded
//! by the constants in [`limits`](crate::limits).

use serde::{Deserialize, Serialize};

use crate::bounded;
pub use crate::common::{CmdMode, Header, Stamp};
pub use crate::flight::{Flight, FlightOrder, FlightPhase, NotReady};
use crate::id::{AgentId, ObstacleId};
use crate::keys::Cell;
use crate::limits;
pub use crate::telemetry::{AssignmentRef, Telemetry};
use crate::validate::Violation;
use crate::validate::{
    direction, finite, fraction, length, max_len, non_negative, position, positive, vec3, velocity,
    Check, Path, Unique, ValidationError,
};

/// The kind of robot. (Text formats such as TOML spell it `uav` / `ugv`;
/// the wire uses the variant index.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotKind {
    /// A quadcopter; its control output is an acceleration.
    Uav,
    /// A ground robot; its control output is a velocity.
    Ugv,
}

impl RobotKind {
    /// `"uav"` or `"ugv"`, as text formats spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            RobotKind::Uav => "uav",
            RobotKind::Ugv => "ugv",
        }
    }
}

/// An agent's published pose. Key: `pose/<id>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The robot kind, so receivers can keep UAV and UGV lattices apart.
    pub kind: RobotKind,
    /// Position, world frame, metres.
    pub q: [f64; 3],
    /// Velocity, world frame, metres per second.
    pub p: [f64; 3],
    /// Heading about world z, radians.
    pub yaw_rad: f64,
    /// Its flight phase: others form their lattice with `flying` UAVs only.
    pub phase: FlightPhase,
}

/// The measured state of one robot, from its driver or the simbridge.
/// Key: `robot/<id>/state`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The robot kind.
    pub kind: RobotKind,
    /// Measured position, world frame, metres.
    pub q: [f64; 3],
    /// Measured velocity, world frame, metres per second.
    pub p: [f64; 3],
    /// Measured heading about world z, radians.
    pub yaw_rad: f64,
    /// Measured yaw rate, radians per second.
    pub yaw_rate_rad_s: f64,
    /// Battery charge as a fraction of full, in `[0, 1]`; `None` when the
    /// driver cannot tell.
    pub battery: Option<f64>,
    /// Link quality to the robot, in `[0, 1]` (the Crazyflie radio's link
    /// quality, 1 for a wired or simulated robot); `None` when unknown.
    pub link: Option<f64>,
    /// The position estimate has settled (the Crazyflie's Kalman variance
    /// is small, the motion-capture body is tracked). An agent does not
    /// take off on an unsettled estimate.
    pub settled: bool,
}

/// The setpoint of a [`RobotCmd`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Setpoint {
    /// A velocity, given in both frames so a driver needs no yaw.
    Velocity {
        /// World frame, metres per second.
        world: [f64; 3],
        /// Body frame (x forward, y left, z up), metres per second:
        /// `R(yaw)ᵀ · world`.
        body: [f64; 3],
        /// Yaw rate, radians per second.
        yaw_rate_rad_s: f64,
    },
    /// Wheel speeds of a three-wheeled omni robot, radians per second.
    WheelSpeeds {
        /// One speed per wheel, in the driver's wheel order.
        rad_s: [f64; 3],
    },
}

/// A command from an agent to its robot. Key: `robot/<id>/cmd`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotCmd {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The sim tick (lockstep) or control-loop tick this command answers.
    pub tick: u64,
    /// What to do with the setpoint.
    pub mode: CmdMode,
    /// The setpoint.
    pub setpoint: Setpoint,
}

/// One point of a goal trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Seconds after the goal's header stamp; `>= 0`, strictly increasing
    /// along `Goal.waypoints`.
    pub t_s: f64,
    /// Reference position, world frame, metres.
    pub q: [f64; 3],
    /// Reference velocity, world frame, metres per second.
    pub p: [f64; 3],
}

/// The formation's orientation reference (DESIGN §3, rotational potential).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OrientationRef {
    /// The wanted angle about z of the vector from the centroid to
    /// `agent`, radians.
    pub reference_rad: f64,
    /// The orientation agent.
    pub agent: AgentId,
}

/// The mission goal. Key: `goal`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// Reference position for the formation centroid, metres.
    pub q_r: [f64; 3],
    /// Reference velocity, metres per second.
    pub p_r: [f64; 3],
    /// An optional trajectory, at most
    /// [`MAX_WAYPOINTS`](crate::limits::MAX_WAYPOINTS).
    #[serde(deserialize_with = "bounded::waypoints")]
    pub waypoints: Vec<Waypoint>,
    /// An optional orientation reference.
    pub orientation: Option<OrientationRef>,
}

/// The geometry of an obstacle (a β-agent).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// A sphere.
    Sphere {
        /// Centre, world frame, metres.
        centre: [f64; 3],
        /// Radius, metres, `> 0`.
        radius: f64,
    },
    /// An infinite plane.
    Wall {
        /// Any point on the plane, metres.
        point: [f64; 3],
        /// Normal; non-zero, need not be unit length (receivers normalise).
        normal: [f64; 3],
    },
}

/// One obstacle. Not a message on its own: it travels inside [`Obstacles`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// Unique within one [`Obstacles`] message.
    pub id: ObstacleId,
    /// Geometry.
    pub shape: Shape,
    /// Velocity of a moving obstacle, metres per second (zero if static).
    pub velocity: [f64; 3],
}

/// A set of obstacles. On key `obstacles` it is the full set (replacing any
/// earlier one); on key `obstacle/<id>` it holds exactly the one obstacle
/// with that id (an update of one obstacle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Obstacles {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The obstacles, ids unique, at most
    /// [`MAX_OBSTACLES`](crate::limits::MAX_OBSTACLES).
    #[serde(deserialize_with = "bounded::obstacles")]
    pub obstacles: Vec<Obstacle>,
}

/// One UGV's cluster of UAVs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClusterMsg {
    /// The UGV that serves this cluster.
    pub ugv: AgentId,
    /// The cluster centre, world frame, metres.
    pub centre: [f64; 3],
    /// The UAVs in the cluster, at most
    /// [`MAX_CLUSTER_MEMBERS`](crate::limits::MAX_CLUSTER_MEMBERS); a UAV is
    /// in at most one cluster of an assignment.
    #[serde(deserialize_with = "bounded::members")]
    pub members: Vec<AgentId>,
}

/// The elected coordinator's UAV-to-UGV assignment. Key: `coord/assignment`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The election term; receivers ignore terms lower than the highest
    /// seen (fencing).
    pub term: u64,
    /// The leader that computed this assignment.
    pub leader: AgentId,
    /// One cluster per live UGV, UGV ids unique, at most
    /// [`MAX_CLUSTERS`](crate::limits::MAX_CLUSTERS).
    #[serde(deserialize_with = "bounded::clusters")]
    pub clusters: Vec<ClusterMsg>,
}

/// Emergency stop. Key: `estop`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Estop {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// `true` engages the stop; `false` releases it.
    pub engaged: bool,
    /// Human-readable reason, at most
    /// [`MAX_STRING_BYTES`](crate::limits::MAX_STRING_BYTES) bytes of UTF-8.
    #[serde(deserialize_with = "bounded::text")]
    pub reason: String,
}

/// The simbridge's lockstep clock. Key: `sim/clock`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimClock {
    /// Sender, sequence, stamp.
    pub header: Header,
    /// The tick agents must answer (their [`RobotCmd::tick`]).
    pub tick: u64,
    /// Step length, seconds, `> 0`.
    pub dt_s: f64,
    /// Simulated time at this tick, seconds, `>= 0`.
    pub t_s: f64,
    /// The agents the simbridge waits for at this tick (their commands, and
    /// each other's poses in lockstep): ids strictly ascending (sorted,
    /// unique), at most [`MAX_NEIGHBOURS`](crate::limits::MAX_NEIGHBOURS).
    /// An agent that left (its `alive/<id>` token went) leaves the roster.
    #[serde(deserialize_with = "bounded::roster")]
    pub roster: Vec<AgentId>,
    /// Sharded lockstep: for each roster member, in roster order, the grid
    /// [`Cell`] its pose of this tick is published under (`None`: it
    /// publishes under the flat `pose/<id>`, as a UGV does, and everyone
    /// waits for it). An agent waits for the poses of the members in the
    /// cells around its own rather than for the whole roster. Empty: the
    /// flat layout, every agent waits for every roster pose. Either empty
    /// or as long as `roster`.
    #[serde(deserialize_with = "bounded::roster")]
    pub cells: Vec<Option<Cell>>,
}

pub(crate) mod sealed {
    /// Keeps the set of wire messages closed: only this crate's types can be
    /// encoded, so the decoder only ever meets the serde shapes it supports.
    pub trait Sealed {}
}

/// A wire message: one Zenoh payload type.
pub trait Message:
    Serialize + serde::de::DeserializeOwned + sealed::Sealed + std::fmt::Debug
{
    /// The type name, the first element of every error path.
    const NAME: &'static str;

    /// Checks the rules the type system cannot: finite floats, length
    /// bounds, positive radii, non-zero normals, unique ids, increasing
    /// waypoint times. [`encode`](crate::encode) refuses a message that fails
    /// and [`decode`](crate::decode) never returns one.
    fn validate(&self) -> Result<(), ValidationError>;

    /// The message header.
    fn header(&self) -> &Header;
}

fn vec3s(path: &Path<'_>, fields: &[(&'static str, &[f64; 3])]) -> Check {
    for (name, value) in fields {
        vec3(value, &path.field(name))?;
    }
    Ok(())
}

macro_rules! message {
    ($ty:ident, |$m:ident, $path:ident| $body:block) => {
        impl sealed::Sealed for $ty {}

        impl Message for $ty {
            const NAME: &'static str = stringify!($ty);

            fn validate(&self) -> Result<(), ValidationError> {
                let $m = self;
                let $path = Path::root(Self::NAME);
                $body
            }

            fn header(&self) -> &Header {
                &self.header
            }
        }
    };
}

message!(Pose, |m, path| {
    position(&m.q, &path.field("q"))?;
    velocity(&m.p, &path.field("p"))?;
    finite(m.yaw_rad, &path.field("yaw_rad"))
});

message!(RobotState, |m, path| {
    position(&m.q, &path.field("q"))?;
    velocity(&m.p, &path.field("p"))?;
    finite(m.yaw_rad, &path.field("yaw_rad"))?;
    finite(m.yaw_rate_rad_s, &path.field("yaw_rate_rad_s"))?;
    if let Some(b) = m.battery {
        fraction(b, &path.field("battery"))?;
    }
    if let Some(l) = m.link {
        fraction(l, &path.field("link"))?;
    }
    Ok(())
});

message!(RobotCmd, |m, path| {
    let setpoint = path.field("setpoint");
    match &m.setpoint {
        Setpoint::Velocity {
            world,
            body,
            yaw_rate_rad_s,
        } => {
            let v = setpoint.variant("Velocity");
            velocity(world, &v.field("world"))?;
            velocity(body, &v.field("body"))?;
            finite(*yaw_rate_rad_s, &v.field("yaw_rate_rad_s"))
        }
        Setpoint::WheelSpeeds { rad_s } => {
            vec3(rad_s, &setpoint.variant("WheelSpeeds").field("rad_s"))
        }
    }
});

message!(Goal, |m, path| {
    position(&m.q_r, &path.field("q_r"))?;
    velocity(&m.p_r, &path.field("p_r"))?;
    let waypoints = path.field("waypoints");
    max_len(m.waypoints.len(), limits::MAX_WAYPOINTS, &waypoints)?;
    let mut previous: Option<f64> = None;
    for (i, w) in m.waypoints.iter().enumerate() {
        let wp = waypoints.index(i);
        let t = wp.field("t_s");
        non_negative(w.t_s, &t)?;
        if let Some(prev) = previous {
            if w.t_s <= prev {
                return Err(t.error(Violation::NotIncreasing {
                    previous: prev,
                    value: w.t_s,
                }));
            }
        }
        previous = Some(w.t_s);
        position(&w.q, &wp.field("q"))?;
        velocity(&w.p, &wp.field("p"))?;
    }
    if let Some(o) = &m.orientation {
        finite(
            o.reference_rad,
            &path.field("orientation").field("reference_rad"),
        )?;
    }
    Ok(())
});

message!(Obstacles, |m, path| {
    let list = path.field("obstacles");
    max_len(m.obstacles.len(), limits::MAX_OBSTACLES, &list)?;
    let mut ids = Unique::default();
    for (i, o) in m.obstacles.iter().enumerate() {
        let ob = list.index(i);
        ids.insert(o.id.as_str(), &ob.field("id"))?;
        let shape = ob.field("shape");
        match &o.shape {
            Shape::Sphere { centre, radius } => {
                let s = shape.variant("Sphere");
                position(centre, &s.field("centre"))?;
                length(*radius, &s.field("radius"))?;
            }
            Shape::Wall { point, normal } => {
                let w = shape.variant("Wall");
                position(point, &w.field("point"))?;
                direction(normal, &w.field("normal"))?;
            }
        }
        velocity(&o.velocity, &ob.field("velocity"))?;
    }
    Ok(())
});

message!(Assignment, |m, path| {
    let list = path.field("clusters");
    max_len(m.clusters.len(), limits::MAX_CLUSTERS, &list)?;
    let mut ugvs = Unique::default();
    let mut uavs = Unique::default();
    for (i, c) in m.clusters.iter().enumerate() {
        let cl = list.index(i);
        ugvs.insert(c.ugv.as_str(), &cl.field("ugv"))?;
        position(&c.centre, &cl.field("centre"))?;
        let members = cl.field("members");
        max_len(c.members.len(), limits::MAX_CLUSTER_MEMBERS, &members)?;
        for (j, id) in c.members.iter().enumerate() {
            uavs.insert(id.as_str(), &members.index(j))?;
        }
    }
    Ok(())
});

message!(Estop, |m, path| {
    max_len(
        m.reason.len(),
        limits::MAX_STRING_BYTES,
        &path.field("reason"),
    )
});

message!(Telemetry, |m, path| {
    vec3s(
        &path,
        &[
            ("grad", &m.grad),
            ("cons", &m.cons),
            ("int", &m.int),
            ("beta", &m.beta),
            ("gamma", &m.gamma),
            ("delta", &m.delta),
            ("total", &m.total),
            ("u", &m.u),
            ("safe", &m.safe),
        ],
    )?;
    max_len(
        m.neighbours.len(),
        limits::MAX_NEIGHBOURS,
        &path.field("neighbours"),
    )?;
    max_len(m.drops.len(), limits::MAX_DROP_ROWS, &path.field("drops"))?;
    if let Some(b) = m.battery {
        fraction(b, &path.field("battery"))?;
    }
    if let Some(l) = m.link {
        fraction(l, &path.field("link"))?;
    }
    let reasons = path.field("not_ready");
    max_len(m.not_ready.len(), limits::MAX_NOT_READY, &reasons)?;
    for (i, pair) in m.not_ready.windows(2).enumerate() {
        if pair[1] <= pair[0] {
            return Err(reasons.index(i + 1).error(Violation::NotSorted {
                previous: pair[0].as_str().to_owned(),
                id: pair[1].as_str().to_owned(),
            }));
        }
    }
    Ok(())
});

message!(Flight, |m, path| {
    if let FlightOrder::Takeoff { height_m } = m.order {
        length(
            height_m,
            &path.field("order").variant("Takeoff").field("height_m"),
        )?;
    }
    let ids = path.field("ids");
    max_len(m.ids.len(), limits::MAX_NEIGHBOURS, &ids)?;
    sorted_ids(&m.ids, &ids)
});

message!(SimClock, |m, path| {
    positive(m.dt_s, &path.field("dt_s"))?;
    non_negative(m.t_s, &path.field("t_s"))?;
    let roster = path.field("roster");
    max_len(m.roster.len(), limits::MAX_NEIGHBOURS, &roster)?;
    sorted_ids(&m.roster, &roster)?;
    if !m.cells.is_empty() && m.cells.len() != m.roster.len() {
        return Err(path.field("cells").error(Violation::LengthMismatch {
            len: m.cells.len(),
            expected: m.roster.len(),
        }));
    }
    Ok(())
});

/// Ids strictly ascending: no repeat, no disorder.
fn sorted_ids(ids: &[AgentId], path: &Path<'_>) -> Check {
    for (i, pair) in ids.windows(2).enumerate() {
        if pair[1] == pair[0] {
            return Err(path.index(i + 1).error(Violation::Duplicate {
                id: pair[1].as_str().to_owned(),
            }));
        }
        if pair[1] < pair[0] {
            return Err(path.index(i + 1).error(Violation::NotSorted {
                previous: pair[0].as_str().to_owned(),
                id: pair[1].as_str().to_owned(),
            }));
        }
    }
    Ok(())
}
