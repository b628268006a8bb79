//! What a run produces, in memory: one [`TickRecord`] per tick and the
//! [`Event`]s, gathered in a [`Run`].
//!
//! These are plain data. The output writers turn them into the run folder
//! and the metrics read them; tests build them by hand to check metrics
//! against worked answers.

use std::sync::Arc;

use flockmesh_agent::law::Terms;
use serde::{Deserialize, Serialize};

use crate::scenario::{AgentKind, GoalPoint, ObstacleGeometry, Vec3};

/// An agent of the run, in id order (the index used everywhere below).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentInfo {
    /// Agent id.
    pub id: String,
    /// UAV or UGV.
    pub kind: AgentKind,
}

/// One agent at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentRecord {
    /// True position at the tick (m).
    pub q: Vec3,
    /// True velocity (m/s).
    pub p: Vec3,
    /// Measured position the agent's law used (m).
    pub mq: Vec3,
    /// Measured velocity (m/s).
    pub mp: Vec3,
    /// Every control term (before limits).
    pub terms: Terms,
    /// The command after limits: an acceleration for a UAV (m/s²), a
    /// velocity for a UGV (m/s).
    pub u: Vec3,
    /// The world-frame velocity sent to the plant (m/s).
    pub world_velocity: Vec3,
    /// Ids of the neighbours the law used, in id order (a UGV's only
    /// possible neighbour is its virtual `cluster-<ugv>` agent).
    pub neighbours: Vec<Arc<str>>,
    /// The safety filter's correction of the velocity setpoint (m/s).
    pub safe: Vec3,
    /// The filter found the constraints infeasible and braked.
    pub infeasible: bool,
}

/// The cluster one UGV follows at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterRecord {
    /// Index of the UGV in [`Run::agents`].
    pub ugv: usize,
    /// Mean of the members' positions as the UGV saw them (measured, with
    /// the neighbour delay); `None` for an empty cluster.
    pub centre: Option<Vec3>,
    /// Indices of the member UAVs in [`Run::agents`], ascending.
    pub members: Vec<usize>,
}

/// The outcome of a clustering update at this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterUpdateRecord {
    /// Whether the UGV → members map changed (always true on the first).
    pub reconfigured: bool,
    /// Whether this is the run's first update.
    pub first: bool,
    /// `E_m` (m); infinite on the first update.
    pub e_maintain: f64,
    /// `E_c` (m).
    pub e_change: f64,
}

/// Everything recorded at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TickRecord {
    /// Tick index, from 0.
    pub tick: u64,
    /// Time `tick · dt_s` (s).
    pub t: f64,
    /// One record per agent, in [`Run::agents`] order.
    pub agents: Vec<AgentRecord>,
    /// The goal in force.
    pub goal: Option<GoalPoint>,
    /// Every obstacle's geometry, in scenario (id) order.
    pub obstacles: Vec<ObstacleGeometry>,
    /// One per UGV, in id order (empty without UGVs).
    pub clusters: Vec<ClusterRecord>,
    /// Set when the clusterer ran at this tick.
    pub cluster_update: Option<ClusterUpdateRecord>,
}

/// A UGV's assignment as reported in a `cluster_reconfigured` event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventAssignment {
    /// UGV id.
    pub ugv: String,
    /// Member UAV ids, sorted.
    pub members: Vec<String>,
}

/// Something that happened during a run (`events.jsonl`). Serialises with
/// `kind` as the tag, after the [`Event`]'s `t` and `tick`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EventKind {
    /// The run began.
    RunStarted {
        /// `scenario.name`.
        name: String,
        /// Seed.
        seed: u64,
        /// Number of agents.
        agents: usize,
        /// Ticks to simulate.
        ticks: u64,
        /// Control period (s).
        dt_s: f64,
    },
    /// A goal waypoint became the goal.
    Waypoint {
        /// Index in `goal.waypoints`.
        index: usize,
        /// Goal position (m).
        q: [f64; 3],
        /// Goal velocity (m/s).
        p: [f64; 3],
    },
    /// A moving obstacle reached one of its waypoints (interpolated) or
    /// jumped to it.
    ObstacleMoved {
        /// Obstacle id.
        id: String,
        /// Index in the obstacle's `waypoints`.
        index: usize,
        /// Centre from now on (m).
        centre: [f64; 3],
    },
    /// The clusterer adopted a new UGV → members map.
    ClusterReconfigured {
        /// The run's first clustering (not counted as a reconfiguration).
        first: bool,
        /// `E_m` (m); `null` when there was no current configuration.
        e_maintain: Option<f64>,
        /// `E_c` (m).
        e_change: f64,
        /// The adopted assignments, one per UGV in id order.
        assignments: Vec<EventAssignment>,
    },
    /// A UGV's cluster centre moved beyond the UGV's interaction range
    /// `gains.ugv.r`: the law ignores it and the UGV stops following.
    UgvClusterOutOfRange {
        /// UGV id.
        ugv: String,
        /// Horizontal distance to the centre (m).
        distance_m: f64,
        /// The UGV's interaction range (m).
        r_m: f64,
    },
    /// The cluster centre is back within range.
    UgvClusterInRange {
        /// UGV id.
        ugv: String,
        /// Horizontal distance to the centre (m).
        distance_m: f64,
    },
    /// A scenario `[[faults]]` entry was injected (mesh runs).
    Fault {
        /// `kill`, `restart`, `pause`, `resume`, `garbage`, `estop`, `clear`.
        fault: String,
        /// The agent it targets, if any.
        #[serde(skip_serializing_if = "Option::is_none")]
        agent: Option<String>,
        /// garbage: the flooded key (`pose`, `cmd`, `goal`).
        #[serde(skip_serializing_if = "Option::is_none")]
        key: Option<String>,
        /// garbage: samples published.
        #[serde(skip_serializing_if = "Option::is_none")]
        count: Option<u32>,
    },
    /// An agent's `alive/<id>` token went: it left the roster.
    AgentLeft {
        /// The agent.
        id: String,
    },
    /// A robot's flight phase changed (DESIGN §10).
    Phase {
        /// The robot.
        id: String,
        /// The phase before.
        from: flockmesh_schemas::FlightPhase,
        /// The phase now.
        phase: flockmesh_schemas::FlightPhase,
    },
    /// A simulated battery fell below `[battery] low_fraction`.
    BatteryLow {
        /// The robot.
        id: String,
        /// Its fraction now.
        fraction: f64,
    },
    /// The `[[mission]]` schedule gave a command.
    Mission {
        /// `takeoff`, `land`, `hold`, `resume`, `goal`, `estop`, `clear`.
        command: String,
        /// The robots it is for (empty: the fleet, or not a flight order).
        ids: Vec<String>,
    },
    /// The safety filter found no command meeting every constraint and
    /// braked the robot (the first tick of each such episode).
    SafetyInfeasible {
        /// The agent.
        agent: String,
    },
    /// An agent's `alive/<id>` token came back: it re-entered the roster.
    AgentJoined {
        /// The agent.
        id: String,
    },
    /// Mesh runs: a UGV follows a different assignment than before (from
    /// its telemetry): the election term and leader it came from.
    UgvAssignment {
        /// The UGV.
        ugv: String,
        /// The assignment's term.
        term: u64,
        /// The coordinator that computed it.
        leader: String,
    },
    /// Mesh runs: the highest epoch any UGV follows changed: a coordinator
    /// was elected (or a concurrent one won) and the fleet began to follow it.
    Coordinator {
        /// The leader.
        leader: String,
        /// Its term.
        term: u64,
    },
    /// A receiver (an agent, or `simbridge`) dropped samples of one reason
    /// claiming one sender: the first, then each time the count doubled,
    /// and the final count when the run ended (see `crate::drops`).
    Dropped {
        /// The receiver.
        by: String,
        /// Why (`malformed`, `implausible`, `out_of_sequence`,
        /// `stale_clear`, `unsealed`, `table_full`).
        reason: flockmesh_schemas::DropReason,
        /// The sender the samples claimed (`null`: none, or the senders
        /// past the receiver's bound).
        sender: Option<String>,
        /// Dropped so far.
        count: u64,
    },
    /// The run ended.
    RunFinished {
        /// Ticks simulated.
        ticks: u64,
    },
}

/// One event with its time: one line of `events.jsonl`, keys `t`, `tick`,
/// `kind`, then the event's fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Its time (s).
    pub t: f64,
    /// Tick at which it happened.
    pub tick: u64,
    /// What happened.
    #[serde(flatten)]
    pub kind: EventKind,
}

/// A finished run in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// The agents, in id order.
    pub agents: Vec<AgentInfo>,
    /// Control period (s).
    pub dt_s: f64,
    /// One record per tick.
    pub ticks: Vec<TickRecord>,
    /// Events in time order.
    pub events: Vec<Event>,
}

impl Run {
    /// Index of the agent with `id`.
    pub fn agent_index(&self, id: &str) -> Option<usize> {
        self.agents.binary_search_by(|a| a.id.as_str().cmp(id)).ok()
    }
}
