//! The agent as a pure node: every decision of a running `flockmesh-agent`,
//! with no socket, no clock and no task.
//!
//! Why this shape (quinn-proto's `Connection`, openraft's engine): the
//! shell (`crate::mesh`) owns the Zenoh session, the timers and the robot
//! driver; it hands the node what arrived with the time it arrived
//! ([`Node::handle`]), wakes it when [`Node::poll_timeout`] says
//! ([`Node::handle_timeout`]), and carries out the [`Output`]s that come
//! back, in order: publish a pose, telemetry or an assignment, send a robot
//! command, log an event. Query answers are a function of the state
//! ([`Node::answer`]). So every decision — the failsafe mode, the lockstep
//! protocol, the election's publish schedule, the control step, what a
//! query gets — is a function of the inputs and the times, asserted on
//! exact outputs in `tests.rs`, and the same node runs in realtime (the
//! shell's monotonic and wall clocks) and in lockstep (the simulation
//! clock's ticks, [`crate::runtime::lockstep`]).

mod control;
mod coord;
mod flight;
#[cfg(test)]
mod flight_tests;
mod io;
mod receive;
#[cfg(test)]
mod test_support;
#[cfg(test)]
mod tests;

use std::time::Duration;

use flockmesh_coordinator::service::Coord;
use flockmesh_schemas::{
    Assignment, DropReason, Estop, Flight as FlightMsg, Goal, Header, Obstacles, Pose, RobotCmd,
    RobotState, SimClock, Stamp,
};
use tracing::debug;

use crate::config::{AgentConfig, Timing};
use crate::flight::Flight;
use crate::law::Vec3;
use crate::runtime::command::{to_robot_cmd, CmdValues};
use crate::runtime::drops::Drops;
use crate::runtime::failsafe::{Decision, Mode, Supervisor, SupervisorConfig};
use crate::runtime::link::{DelayLine, LossStage};
use crate::runtime::lockstep::{Begin, Lockstep};
use crate::runtime::near::parse_near;
use crate::runtime::neighbours::{NeighbourConfig, NeighbourTable, PoseSample};
use crate::step::Controller;
use crate::step::RobotKind;

pub use coord::CoordEvent;
pub use io::{Event, Input, Now, Output, Reply, RunReport, Served, Source};

/// `(variant, value)`: stamps of one kind compare by value.
fn stamp_order(s: &Stamp) -> (u8, u64) {
    match *s {
        Stamp::Tick(t) => (0, t),
        Stamp::UnixNanos(n) => (1, n),
    }
}

/// `a` is later than `b` by `(stamp, seq)`.
fn newer(a: &Header, b: &Header) -> bool {
    (stamp_order(&a.stamp), a.seq) > (stamp_order(&b.stamp), b.seq)
}

/// One agent's state and decisions.
pub struct Node {
    config: AgentConfig,
    controller: Controller,
    supervisor: Supervisor,
    table: NeighbourTable,
    lockstep: Lockstep,
    /// Every sample refused, per reason and sender.
    drops: Drops,
    /// The stamp of the estop that latched (a clear must not be older).
    estop_stamp: Option<Stamp>,
    /// The last control-step failure logged, when, and how many since.
    step_failure: Option<(String, Duration, u64)>,
    /// `receive_loss`: drops received poses and assignments on purpose.
    loss: LossStage,
    /// `receive_delay_ms`: what other robots say, held before it is seen.
    delay: DelayLine<Input>,
    own: Option<RobotState>,
    /// The flight phases, from the first own state on (where the robot
    /// starts decides whether it is on the ground).
    flight: Option<Flight>,
    /// Orders received, applied at the next control step (so lockstep
    /// and pure apply them at the same tick, on the same state).
    orders: Vec<FlightMsg>,
    /// The newest order taken (orders older are ignored) and the newest
    /// fleet-wide one (what a late joiner is told).
    last_order: Option<Header>,
    fleet_order: Option<FlightMsg>,
    goal: Option<Goal>,
    obstacles: Option<Obstacles>,
    /// UGVs: the embedded coordinator (election, clustering, fencing).
    coord: Option<Coord>,
    last_pose: Option<Pose>,
    /// Realtime: when the next control step is due, and its period.
    next_step: Duration,
    period: Duration,
    last_step_at: Option<Duration>,
    seq_pose: u64,
    seq_cmd: u64,
    seq_telemetry: u64,
    loop_tick: u64,
    /// The last step's safety filter found no safe command.
    safety_infeasible: bool,
    report: RunReport,
    /// The time of the call being handled.
    now: Now,
    out: Vec<Output>,
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Node")
            .field("id", &self.config.id)
            .field("timing", &self.config.timing)
            .field("mode", &self.supervisor.mode())
            .field("tick", &self.current_tick())
            .field("report", &self.report)
            .finish_non_exhaustive()
    }
}

impl Node {
    /// The node a validated configuration describes, started at `now`
    /// (a realtime node's first step is due at once).
    pub fn new(config: AgentConfig, now: Now) -> anyhow::Result<Self> {
        let id = config.id.as_str().to_owned();
        Ok(Self {
            controller: config.controller()?,
            supervisor: Supervisor::new(SupervisorConfig {
                hold_after: config.hold_after,
                stop_after: config.stop_after,
            })?,
            table: NeighbourTable::new(
                &id,
                NeighbourConfig {
                    staleness: config.staleness,
                    gone_after: config.gone_after,
                    ..NeighbourConfig::default()
                },
            )?,
            lockstep: Lockstep::new(&id, config.neighbour_delay_ticks, config.lockstep_timeout)
                .by_cells(config.pose_cell_m.is_some() && config.kind == RobotKind::Uav),
            drops: Drops::new(),
            estop_stamp: None,
            step_failure: None,
            loss: LossStage::new(config.receive_loss, config.receive_loss_seed, &id),
            delay: DelayLine::new(
                config.receive_delay,
                config.receive_jitter,
                config.receive_loss_seed,
                &id,
            ),
            own: None,
            flight: None,
            orders: Vec::new(),
            last_order: None,
            fleet_order: None,
            goal: None,
            obstacles: None,
            coord: config
                .coordinator
                .as_ref()
                .map(|c| Coord::new(config.id.clone(), c, config.timing == Timing::Lockstep)),
            last_pose: None,
            next_step: now.mono,
            period: Duration::from_secs_f64(1.0 / config.rate_hz),
            last_step_at: None,
            seq_pose: 0,
            seq_cmd: 0,
            seq_telemetry: 0,
            loop_tick: 0,
            safety_infeasible: false,
            report: RunReport::default(),
            now,
            out: Vec::new(),
            config,
        })
    }

    /// The configuration it runs.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// What it did so far.
    pub fn report(&self) -> RunReport {
        let mut r = self.report.clone();
        r.dropped_samples = self.drops.total();
        r.injected_drops = self.loss.dropped();
        r
    }

    /// Whether this node carries the coordinator service (a UGV).
    pub fn coordinates(&self) -> bool {
        self.coord.is_some()
    }

    /// The goal it holds.
    pub fn goal(&self) -> Option<&Goal> {
        self.goal.as_ref()
    }

    /// The failsafe mode.
    pub fn mode(&self) -> Mode {
        self.supervisor.mode()
    }

    /// When the shell must call [`Node::handle_timeout`] next: the
    /// realtime step, a delayed input coming due, or a lockstep tick's
    /// warning.
    pub fn poll_timeout(&self) -> Option<Duration> {
        let step = (self.config.timing == Timing::Realtime).then_some(self.next_step);
        [step, self.delay.next_due(), self.lockstep.deadline()]
            .into_iter()
            .flatten()
            .min()
    }

    /// One input that arrived at `now`. What crosses the radio from
    /// another robot waits in the receive delay line first, if there is
    /// one.
    pub fn handle(&mut self, input: Input, now: Now) -> Vec<Output> {
        self.now = now;
        if self.delay.active() && self.crosses_the_radio(&input) {
            self.delay.push(now.mono, input);
        } else {
            self.handle_now(input, now);
        }
        std::mem::take(&mut self.out)
    }

    /// A reply to the start-up `get` of the goal, the obstacles or the
    /// assignment: kept only if newer than what the node holds (a UGV
    /// learns the term from an assignment; nothing is published).
    pub fn fetched(&mut self, source: Source, key: &str, bytes: &[u8], now: Now) -> Vec<Output> {
        self.now = now;
        match source {
            Source::Goal => {
                if let Some(g) = self.decode::<Goal>(key, bytes) {
                    if self
                        .goal
                        .as_ref()
                        .is_none_or(|c| newer(&g.header, &c.header))
                    {
                        self.goal = Some(g);
                    }
                }
            }
            Source::Obstacles => {
                if let Some(o) = self.decode::<Obstacles>(key, bytes) {
                    if self
                        .obstacles
                        .as_ref()
                        .is_none_or(|c| newer(&o.header, &c.header))
                    {
                        self.obstacles = Some(o);
                    }
                }
            }
            Source::Assignment => {
                if let Some(a) = self.decode::<Assignment>(key, bytes) {
                    if let Some(c) = self.coord.as_mut() {
                        // Only fencing runs here.
                        let _ = c.assignment(a);
                    }
                }
            }
            Source::Flight => self.flight_order(key, bytes),
            _ => {}
        }
        std::mem::take(&mut self.out)
    }

    /// Whatever is due at `now`: delayed inputs, the realtime step, a
    /// lockstep tick's warning.
    pub fn handle_timeout(&mut self, now: Now) -> Vec<Output> {
        self.now = now;
        while let Some(input) = self.delay.pop_due(now.mono) {
            self.handle_now(input, now);
        }
        if self.config.timing == Timing::Realtime && now.mono >= self.next_step {
            // As a timer that skips missed ticks: the next step is the
            // first multiple of the period after now.
            let behind = (now.mono - self.next_step).as_nanos() / self.period.as_nanos().max(1);
            let skipped = u32::try_from(behind).unwrap_or(u32::MAX);
            self.next_step += self.period * skipped.saturating_add(1);
            self.realtime_step(now);
        }
        if let Some(o) = self.lockstep.overdue(now.mono) {
            self.report.lockstep_timeouts += 1;
            let assignment = o.missing.is_empty() && self.awaiting_assignment();
            self.event(Event::LockstepWaiting {
                tick: o.tick,
                poses_of_tick: o.poses_of_tick,
                missing: o.missing,
                assignment,
            });
        }
        std::mem::take(&mut self.out)
    }

    /// The last command at the end of a run: Stop.
    pub fn shutdown(&mut self, now: Now) -> Vec<Output> {
        self.now = now;
        let stop = to_robot_cmd(Mode::Stop, self.config.kind, None);
        self.command(self.current_tick(), &stop, Stamp::UnixNanos(now.unix_nanos));
        std::mem::take(&mut self.out)
    }

    /// The answer to a query at `served`, `near` its `near` parameter.
    pub fn answer(&self, served: Served, near: Option<&str>) -> Option<Reply> {
        match served {
            Served::Assignment => self
                .coord
                .as_ref()
                .and_then(Coord::applied)
                .cloned()
                .map(Reply::Assignment),
            Served::Goal => self.goal.clone().map(Reply::Goal),
            Served::Flight => self.fleet_order.clone().map(Reply::Flight),
            Served::Obstacles => self.obstacles.clone().map(Reply::Obstacles),
            Served::Pose => {
                let pose = self.last_pose.as_ref()?;
                let within = match near.map(parse_near) {
                    None => true,
                    Some(Ok(n)) => (Vec3::from(pose.q) - n.point).norm() < n.r,
                    Some(Err(e)) => {
                        debug!(%e, "bad near parameter");
                        false
                    }
                };
                within.then(|| Reply::Pose(pose.clone()))
            }
        }
    }

    fn event(&mut self, e: Event) {
        self.out.push(Output::Event(e));
    }

    fn mode_decision(&mut self, d: Decision) {
        if let Some(t) = d.transition {
            self.report.mode_changes += 1;
            self.event(Event::ModeChange(t));
        }
    }

    /// What crosses the radio from another robot: poses, assignments and
    /// their liveliness (what the receive delay holds back).
    fn crosses_the_radio(&self, input: &Input) -> bool {
        match input {
            Input::Sample { source, .. } => matches!(source, Source::Pose | Source::Assignment),
            Input::AliveGone(id) | Input::Candidate(id, _) => id != self.config.id.as_str(),
            Input::Unsealed { .. } | Input::Clock(_) => false,
        }
    }

    /// One input, now; then (lockstep) the pending tick if a pose or an
    /// assignment may have completed it.
    fn handle_now(&mut self, input: Input, now: Now) {
        let completes = matches!(
            input,
            Input::Sample {
                source: Source::Pose | Source::Assignment,
                ..
            }
        );
        match input {
            Input::AliveGone(id) => {
                // The law forgets it now; the filter keeps its robot where
                // it was until the bound for gone. Lockstep: the clock's
                // roster says who counts, at a tick.
                if self.table.left(&id) {
                    self.event(Event::NeighbourLeft(id));
                }
            }
            Input::Candidate(id, up) => {
                // Lockstep takes its views from the clock's roster instead,
                // so every agent changes them at the same tick.
                if self.config.timing == Timing::Realtime {
                    if let Some(c) = self.coord.as_mut() {
                        let outs = c.candidate(&id, up);
                        self.coord_outs(outs);
                    }
                }
            }
            Input::Sample { source, key, bytes } => self.sample(source, &key, &bytes, now),
            Input::Clock(c) if self.config.timing == Timing::Lockstep => self.begin_tick(c, now),
            Input::Clock(_) => {}
            Input::Unsealed { key } => {
                self.drop_sample(DropReason::Unsealed, &key, &"without the run's seal");
            }
        }
        if completes && self.lockstep.pending().is_some() {
            self.try_finish_tick(now);
        }
    }

    fn sample(&mut self, source: Source, key: &str, bytes: &[u8], now: Now) {
        match source {
            Source::Pose => self.pose(key, bytes, now),
            Source::State => {
                let Some(state) = self.decode::<RobotState>(key, bytes) else {
                    return;
                };
                match (self.config.timing, state.header.stamp) {
                    // The state counts for the tick it is stamped with; the
                    // step tells the failsafe in simulated time.
                    (Timing::Lockstep, Stamp::Tick(t)) => self.lockstep.own_state(t),
                    (Timing::Lockstep, Stamp::UnixNanos(_)) => {
                        debug!("lockstep: own state without a tick stamp ignored");
                        return;
                    }
                    (Timing::Realtime, _) => {
                        let d = self.supervisor.own_state(now.mono);
                        self.mode_decision(d);
                    }
                }
                if self.flight.is_none() {
                    self.flight = Some(Flight::new(
                        self.config.kind,
                        self.config.flight.clone(),
                        Vec3::from(state.q),
                    ));
                }
                self.own = Some(state);
            }
            Source::Flight => self.flight_order(key, bytes),
            Source::Goal => {
                if let Some(g) = self.decode::<Goal>(key, bytes) {
                    self.goal = Some(g);
                }
            }
            Source::Obstacles => {
                if let Some(o) = self.decode::<Obstacles>(key, bytes) {
                    self.obstacles = Some(o);
                }
            }
            Source::Assignment => self.assignment(key, bytes),
            Source::Estop => {
                let Some(e) = self.decode::<Estop>(key, bytes) else {
                    return;
                };
                if !self.estop_accepts(&e) {
                    let latched = self.estop_stamp;
                    self.drop_sample(
                        DropReason::StaleClear,
                        key,
                        &format_args!(
                            "a clear stamped {:?} is older than the estop it would release ({latched:?})",
                            e.header.stamp
                        ),
                    );
                    return;
                }
                let d = self.supervisor.estop(e.engaged, self.control_clock(now));
                let changed = d.transition.is_some();
                self.mode_decision(d);
                if changed && d.mode == Mode::Estop {
                    // Stop at once, not at the next step.
                    let values = to_robot_cmd(Mode::Estop, self.config.kind, None);
                    self.command(
                        self.current_tick(),
                        &values,
                        Stamp::UnixNanos(now.unix_nanos),
                    );
                }
            }
            Source::Clock => {
                if self.config.timing != Timing::Lockstep {
                    return;
                }
                if let Some(clock) = self.decode::<SimClock>(key, bytes) {
                    self.begin_tick(std::sync::Arc::new(clock), now);
                }
            }
        }
    }

    fn current_tick(&self) -> u64 {
        match self.config.timing {
            Timing::Lockstep => self.lockstep.tick(),
            Timing::Realtime => self.loop_tick,
        }
    }

    /// Publishes the own pose from `state`, stamped `stamp`.
    fn publish_pose(&mut self, state: &RobotState, stamp: Stamp) {
        self.seq_pose += 1;
        let pose = Pose {
            header: Header::new(self.config.id.clone(), self.seq_pose, stamp),
            kind: self.config.kind,
            q: state.q,
            p: state.p,
            yaw_rad: state.yaw_rad,
            phase: self.phase(),
        };
        self.last_pose = Some(pose.clone());
        self.out.push(Output::Pose(pose));
    }

    fn command(&mut self, tick: u64, values: &CmdValues, stamp: Stamp) {
        self.seq_cmd += 1;
        let cmd = RobotCmd {
            header: Header::new(self.config.id.clone(), self.seq_cmd, stamp),
            tick,
            mode: values.mode,
            setpoint: values.setpoint(self.config.wheels.as_ref()),
        };
        self.report.commands += 1;
        self.out.push(Output::Command(cmd));
    }

    /// Lockstep a: a clock tick starts; publish the own pose stamped t.
    fn begin_tick(&mut self, clock: std::sync::Arc<SimClock>, now: Now) {
        let t = clock.tick;
        match self.lockstep.begin(clock, now.mono) {
            Begin::Duplicate | Begin::OffRoster => return,
            Begin::Started { restarted } => {
                if restarted {
                    self.event(Event::SimulationRestarted { tick: t });
                }
            }
        }
        if let Some(state) = self.own.clone() {
            self.publish_pose(&state, Stamp::Tick(t));
            let own = PoseSample {
                kind: self.config.kind,
                q: Vec3::from(state.q),
                p: Vec3::from(state.p),
                yaw_rad: state.yaw_rad,
                seq: self.seq_pose,
                stamp: Stamp::Tick(t),
                phase: self.phase(),
            };
            let me = self.config.id.as_str().to_owned();
            self.lockstep.insert(&me, t, own);
        }
        self.try_finish_tick(now);
    }

    /// Lockstep b–d: when every roster pose of the needed tick is here
    /// (and, for a following UGV on a clustering tick, the leader's
    /// assignment), step and publish.
    fn try_finish_tick(&mut self, now: Now) {
        if !self.lockstep.poses_in() {
            return;
        }
        let others = self.lockstep.others();
        if self.lockstep.pending().is_some_and(|p| !p.coord_done) {
            self.lockstep_coord(&others);
        }
        if self.awaiting_assignment() {
            return;
        }
        let Some(p) = self.lockstep.finish() else {
            return;
        };
        // Every pose of the tick is `t − needed` ticks old.
        let age_s = (p.clock.tick - p.needed) as f64 * p.clock.dt_s;
        let heard = control::Heard {
            ages: vec![age_s; others.len()],
            others,
            lost: Vec::new(),
        };
        self.control_step(
            p.clock.tick,
            p.clock.dt_s,
            &heard,
            Stamp::Tick(p.clock.tick),
            now,
        );
    }

    /// Realtime: one step of the loop.
    fn realtime_step(&mut self, now: Now) {
        self.loop_tick += 1;
        self.table.prune(now.mono);
        if let Some(state) = self.own.clone() {
            self.publish_pose(&state, Stamp::UnixNanos(now.unix_nanos));
        }
        let heard = self.heard(now);
        self.realtime_coord(&heard, now);
        let dt = 1.0 / self.config.rate_hz;
        self.control_step(
            self.loop_tick,
            dt,
            &heard,
            Stamp::UnixNanos(now.unix_nanos),
            now,
        );
    }
}
