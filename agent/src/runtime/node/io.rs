//! What crosses the node's boundary: the inputs the shell hands in with
//! their time, and the outputs it carries out.

use std::time::Duration;

use flockmesh_schemas::{
    Assignment, Flight, FlightPhase, Goal, Obstacles, Pose, RobotCmd, Telemetry,
};

use super::CoordEvent;
use crate::runtime::failsafe::Transition;

/// The time of an input or a wake-up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Now {
    /// Monotonic time since the shell's epoch (what ages, staleness and
    /// timers are measured in).
    pub mono: Duration,
    /// The wall clock, ns since the Unix epoch (realtime stamps, and the
    /// age of a neighbour's stamped state).
    pub unix_nanos: u64,
}

/// Where a received sample came from (which subscription).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// `pose/<id>` or a cell's `pose/<cell>/<id>`.
    Pose,
    /// The robot's own `robot/<id>/state`.
    State,
    /// `mission/goal`.
    Goal,
    /// `mission/obstacles`.
    Obstacles,
    /// `mission/estop`.
    Estop,
    /// `coord/assignment`.
    Assignment,
    /// `sim/clock`.
    Clock,
    /// `flight`: the mission station's flight orders.
    Flight,
}

/// What the shell hands the node.
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// A sample of a subscription.
    Sample {
        /// The subscription.
        source: Source,
        /// Its key.
        key: String,
        /// Its payload.
        bytes: Vec<u8>,
    },
    /// A lockstep clock the shell already decoded: a process decodes each
    /// clock once for all the agents it hosts (a roster of a thousand ids
    /// is most of a tick's decoding) and hands each the same one.
    Clock(std::sync::Arc<flockmesh_schemas::SimClock>),
    /// An `alive/<id>` liveliness token went.
    AliveGone(String),
    /// A `coord/candidate/<id>` token appeared (`true`) or went.
    Candidate(String, bool),
    /// A sample on a sealed subscription (a launched mesh's clock, robot
    /// state, lockstep poses) without the run's seal: the shell dropped it;
    /// the node counts it.
    Unsealed {
        /// Its key.
        key: String,
    },
}

/// Which queryable a query reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Served {
    /// `pose/<id>` (optionally `near=x,y,z,r`).
    Pose,
    /// `mission/goal`.
    Goal,
    /// `mission/obstacles`.
    Obstacles,
    /// `coord/assignment`: the assignment this UGV follows.
    Assignment,
    /// `flight`: the last fleet-wide flight order (late joiners).
    Flight,
}

/// An answer to a query (the shell replies on the message's key).
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    /// The own latest pose.
    Pose(Pose),
    /// The goal this agent holds.
    Goal(Goal),
    /// The obstacles this agent holds.
    Obstacles(Obstacles),
    /// The assignment this UGV follows.
    Assignment(Assignment),
    /// The last fleet-wide flight order this agent took.
    Flight(Flight),
}

/// What the shell must do, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// Publish the own pose (on `pose/<id>`, or its cell's key when the
    /// layout is sharded: the cell of `pose.q`).
    Pose(Pose),
    /// Publish telemetry. `compute_us` is 0: the shell, which has the
    /// clock, stamps how long the call that produced it took.
    Telemetry(Box<Telemetry>),
    /// Publish an assignment (as leader, or a refutation).
    Assignment(Assignment),
    /// Send a command to the robot.
    Command(RobotCmd),
    /// Log an event.
    Event(Event),
}

/// What the node reports for the log.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// The failsafe changed mode.
    ModeChange(Transition),
    /// A neighbour's liveliness token went: the law forgets it now.
    NeighbourLeft(String),
    /// A sample was dropped (it does not decode, is implausible, out of
    /// its sender's sequence, a stale clear, unsealed, or its sender did
    /// not fit the table); logged at most once a minute per sender key and
    /// once a second per reason.
    Rejected {
        /// Its key.
        key: String,
        /// Why it was dropped.
        reason: flockmesh_schemas::DropReason,
        /// Why.
        error: String,
        /// Samples dropped from this sender so far.
        sender_total: u64,
        /// Messages of this kind not logged since the last one.
        suppressed: u64,
    },
    /// The coordinator service's news.
    Coord(CoordEvent),
    /// The flight phase changed.
    Phase {
        /// Before.
        from: FlightPhase,
        /// Now.
        to: FlightPhase,
        /// Why.
        why: crate::flight::Why,
    },
    /// A flight order was refused (not ready and not forced, or a height
    /// outside the geofence).
    FlightRefused {
        /// The order (`takeoff`).
        order: &'static str,
        /// Why.
        reason: String,
    },
    /// Lockstep: the pending tick has waited `lockstep_timeout` (again).
    LockstepWaiting {
        /// The tick.
        tick: u64,
        /// The tick whose poses it waits for.
        poses_of_tick: u64,
        /// Who has not sent that pose.
        missing: Vec<String>,
        /// The poses are in; it waits for the leader's assignment.
        assignment: bool,
    },
    /// Lockstep: the clock went back; the buffered poses are forgotten.
    SimulationRestarted {
        /// The clock's tick.
        tick: u64,
    },
    /// The safety filter found no command that keeps every robot and
    /// obstacle apart (logged when it starts; the command brakes).
    SafetyInfeasible {
        /// The constraints it had.
        constraints: u32,
    },
    /// The control step failed; the robot holds.
    StepFailed(String),
}

/// What a run did (the shell adds what only it counts).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunReport {
    /// Control steps computed (commands sent by the loop).
    pub steps: u64,
    /// Commands published, the final Stop included.
    pub commands: u64,
    /// Samples dropped, for any reason.
    pub dropped_samples: u64,
    /// Lockstep waits that outlasted `lockstep_timeout` (each is logged
    /// with the ids still missing; the tick still waits for them).
    pub lockstep_timeouts: u64,
    /// Failsafe mode changes.
    pub mode_changes: u64,
    /// Poses and assignments dropped by the receive-loss stage.
    pub injected_drops: u64,
    /// Other agents' pose samples received (the fan-in).
    pub poses_received: u64,
    /// Sharded layout: times the agent moved to another cell.
    pub cell_moves: u64,
}
