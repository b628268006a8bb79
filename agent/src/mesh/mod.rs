//! The mesh agent: the Zenoh shell around the pure cores.
//!
//! Why this shape: everything the agent *decides* lives in pure cores
//! ([`crate::step`], [`crate::runtime`], [`buffer`]); this module only moves
//! bytes and reads the clock. Zenoh callbacks never block and never call
//! Zenoh: they copy the sample into an unbounded queue, and one task (the
//! loop in [`run`]) owns all state, so there is no lock and no FIFO that
//! could stall Zenoh's receive thread. Two queues: a waking channel for
//! what the loop must act on at once (lockstep poses, the estop, the
//! goal, assignments, liveliness, queries), and in realtime the [`inbox`]
//! for the high-rate poses and robot states, which the loop drains at
//! each step without being woken by every sample.
//!
//! Per step the agent publishes Telemetry, then RobotCmd (the simbridge
//! holds the terms when the command arrives). The failsafe
//! [`Supervisor`] decides whether the step's command or a hold/stop command
//! goes out. ARCHITECTURE.md describes the lockstep protocol; the agent
//! README lists the keys and the lockstep steps a–d.

pub mod buffer;
pub mod driver;
pub mod inbox;
pub mod link;
pub mod near;
pub mod shard;

use std::collections::BTreeMap;
use std::future::Future;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context as _;
use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::reject::RejectCounter;
use flockmesh_schemas::{
    decode, encode, parse_key, AgentId, Assignment, Estop, Header, Keys, Message, Obstacles, Pose,
    RobotCmd, RobotState, Shape, SimClock, Stamp, Telemetry, Topic,
};
use tokio::sync::mpsc;
use tracing::{debug, info, info_span, trace, warn, Instrument as _};
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use crate::config::{AgentConfig, Timing};
use crate::coupling;
use crate::law::{self, Neighbour, Vec3};
use crate::runtime::command::{to_robot_cmd, CmdValues};
use crate::runtime::failsafe::{Decision, Mode, Supervisor, SupervisorConfig};
use crate::runtime::neighbours::{NeighbourConfig, NeighbourTable, PoseSample};
use crate::safety::{Other, SafetyReport, SafetyView};
use crate::step::{Controller, RobotKind, StepInput, StepOutput};
use buffer::PoseBuffer;
use driver::{RobotDriver, ZenohDriver};
use flockmesh_coordinator::service::{Coord, CoordOut};
use inbox::{Inbox, InboxSender};
use link::{DelayLine, LossStage};
use shard::Shards;

/// What a finished run did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunReport {
    /// Control steps computed (commands sent by the loop).
    pub steps: u64,
    /// Commands published, the final Stop included.
    pub commands: u64,
    /// Malformed samples dropped.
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

/// Where a received sample came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Source {
    Pose,
    State,
    Goal,
    Obstacles,
    Estop,
    Assignment,
    Clock,
}

/// Everything the Zenoh callbacks hand to the loop.
enum Input {
    Sample {
        source: Source,
        key: String,
        bytes: Vec<u8>,
    },
    AliveGone(String),
    /// A `coord/candidate/<id>` token appeared (`true`) or went.
    Candidate(String, bool),
    Query(Served, Query),
}

/// Where a subscriber's callback puts its samples.
#[derive(Clone)]
enum Sink {
    /// The waking channel: the loop handles the sample at once.
    Wake(mpsc::UnboundedSender<Input>),
    /// The realtime inbox: the sample waits for the next step.
    Inbox(InboxSender<Input>),
}

impl Sink {
    /// Never blocks; a send fails only once the loop has ended.
    fn send(&self, input: Input) {
        match self {
            Sink::Wake(tx) => {
                let _ = tx.send(input);
            }
            Sink::Inbox(tx) => {
                tx.send(input);
            }
        }
    }
}

/// Which queryable a query reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Served {
    Pose,
    Goal,
    Obstacles,
    /// `coord/assignment`: the assignment this UGV follows.
    Assignment,
}

/// A lockstep tick waiting for its neighbours' poses (and, for a UGV on a
/// clustering tick, for the leader's assignment of the tick).
struct Pending {
    clock: SimClock,
    needed: u64,
    /// Whose pose of `needed` the tick uses and waits for
    /// ([`PoseBuffer::required`]).
    required: Vec<String>,
    /// When to say (again) that the tick is still waiting: the wall clock
    /// only paces this warning, it never changes what the tick computes.
    deadline: Instant,
    /// The coordinator already ran for this tick.
    coord_done: bool,
}

/// What this agent hears of the others at one step.
struct Heard {
    /// Fresh poses, sorted by id.
    others: Vec<(String, PoseSample)>,
    /// The age of each one's state (s).
    ages: Vec<f64>,
    /// Robots of this kind lost but not yet gone: obstacles for the
    /// safety filter, not neighbours for the law.
    lost: Vec<Other>,
}

/// What a leader clusters: every UGV (itself included) and every UAV it
/// knows of, with the time and the stamp for the assignment.
struct ClusterInputs {
    now_s: f64,
    stamp: Stamp,
    ugvs: Vec<(String, Vec3)>,
    uavs: Vec<(String, Vec3)>,
}

/// `(variant, value)`: stamps of one kind compare by value.
fn stamp_order(s: &Stamp) -> (u8, u64) {
    match *s {
        Stamp::Tick(t) => (0, t),
        Stamp::UnixNanos(n) => (1, n),
    }
}

fn newer(a: &Header, b: &Header) -> bool {
    (stamp_order(&a.stamp), a.seq) > (stamp_order(&b.stamp), b.seq)
}

fn unix_nanos() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

fn micros(d: Duration) -> u32 {
    u32::try_from(d.as_micros()).unwrap_or(u32::MAX)
}

fn zerr(what: &'static str) -> impl FnOnce(zenoh::Error) -> anyhow::Error {
    move |e| anyhow::anyhow!("{what}: {e}")
}

/// The wire obstacle list as the law takes it (walls normalised).
fn law_obstacles(msg: Option<&Obstacles>) -> Vec<law::Obstacle> {
    let Some(msg) = msg else {
        return Vec::new();
    };
    msg.obstacles
        .iter()
        .map(|o| match &o.shape {
            Shape::Sphere { centre, radius } => law::Obstacle::Sphere {
                centre: Vec3::from(*centre),
                radius: *radius,
            },
            Shape::Wall { point, normal } => law::Obstacle::Wall {
                point: Vec3::from(*point),
                normal: Vec3::from(*normal).normalize(),
            },
        })
        .collect()
}

/// The state the loop owns.
struct Agent<D: RobotDriver> {
    config: AgentConfig,
    keys: Keys,
    epoch: Instant,
    controller: Controller,
    supervisor: Supervisor,
    table: NeighbourTable,
    buffer: PoseBuffer,
    rejects: RejectCounter,
    /// `receive_loss`: drops received poses and assignments on purpose.
    loss: LossStage,
    /// `receive_delay_ms`: what other robots say, held before it is seen.
    delay: DelayLine<Input>,
    /// Realtime: poses and robot states since the last step.
    inbox: Inbox<Input>,
    driver: D,
    pose_pub: zenoh::pubsub::Publisher<'static>,
    /// The sharded pose layout (`pose_cell_m`); `None`: flat, `pose_pub`.
    shards: Option<Shards>,
    telemetry_pub: zenoh::pubsub::Publisher<'static>,
    own: Option<RobotState>,
    goal: Option<flockmesh_schemas::Goal>,
    obstacles: Option<Obstacles>,
    /// UGVs: the embedded coordinator (election, clustering, fencing).
    coord: Option<Coord>,
    assignment_pub: Option<zenoh::pubsub::Publisher<'static>>,
    /// Elected since the last publish decision (lockstep publishes at once).
    elected_pending: bool,
    /// The election asked for an assignment with this term.
    publish_pending: Option<u64>,
    last_pose: Option<Pose>,
    pending: Option<Pending>,
    last_clock_tick: Option<u64>,
    /// Lockstep: the step of the simulation clock (s), from its last tick.
    clock_dt_s: f64,
    /// Lockstep: the tick stamp of the latest own state, and whether the
    /// supervisor has seen it.
    own_tick: Option<(u64, bool)>,
    last_step_start: Option<Instant>,
    seq_pose: u64,
    seq_cmd: u64,
    seq_telemetry: u64,
    loop_tick: u64,
    /// The last step's safety filter found no safe command.
    safety_infeasible: bool,
    report: RunReport,
}

impl<D: RobotDriver> Agent<D> {
    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }

    /// The clock the failsafe reads. Realtime: the wall clock since the
    /// epoch. Lockstep: simulated time, `tick × dt` of the current tick, so
    /// a state stamped for tick k is fresh at tick k however long the
    /// machine took to get there.
    fn control_clock(&self) -> Duration {
        match self.config.timing {
            Timing::Realtime => self.now(),
            Timing::Lockstep => sim_time(self.last_clock_tick.unwrap_or(0), self.clock_dt_s),
        }
    }

    fn mode_decision(&mut self, d: Decision) {
        if let Some(t) = d.transition {
            self.report.mode_changes += 1;
            info!(from = %t.from, to = %t.to, reason = %t.reason, "mode change");
        }
    }

    fn reject(&mut self, key: &str, error: &dyn std::fmt::Display) {
        let now = self.now();
        let verdict = self.rejects.record(key, now);
        self.report.dropped_samples = self.rejects.total();
        if verdict.log {
            warn!(
                key,
                %error,
                total = verdict.sender_total,
                suppressed = verdict.suppressed,
                "dropping a malformed sample"
            );
        }
    }

    fn decode<M: Message>(&mut self, key: &str, bytes: &[u8]) -> Option<M> {
        match decode::<M>(bytes) {
            Ok(m) => Some(m),
            Err(e) => {
                self.reject(key, &e);
                None
            }
        }
    }

    /// Handles one input that arrived at `at` (since the epoch); an
    /// engaged emergency stop sends a Stop at once.
    async fn handle(&mut self, input: Input, at: Duration) -> anyhow::Result<()> {
        match input {
            Input::AliveGone(id) => {
                // The law forgets it now; the filter keeps its robot where
                // it was until the bound for gone.
                if self.table.left(&id) {
                    info!(neighbour = %id, "neighbour left (liveliness token gone)");
                }
                // Lockstep: the clock's roster says who counts, at a tick;
                // a pose already received for a tick stays valid.
                Ok(())
            }
            Input::Candidate(id, up) => {
                // Lockstep takes its views from the clock's roster instead,
                // so every agent changes them at the same tick.
                if self.config.timing == Timing::Realtime {
                    if let Some(c) = self.coord.as_mut() {
                        let outs = c.candidate(&id, up);
                        self.coord_outs(outs).await?;
                    }
                }
                Ok(())
            }
            Input::Query(served, query) => self.answer(served, query).await,
            Input::Sample { source, key, bytes } => self.sample(source, &key, &bytes, at).await,
        }
    }

    /// One input that arrived at `at` (since the epoch), then (lockstep)
    /// the pending tick if a pose or an assignment may have completed it.
    async fn handle_input(&mut self, input: Input, at: Duration) -> anyhow::Result<()> {
        let is_pose = matches!(
            input,
            Input::Sample {
                source: Source::Pose | Source::Assignment,
                ..
            }
        );
        self.handle(input, at).await?;
        if is_pose && self.pending.is_some() {
            self.try_finish_tick().await?;
        }
        Ok(())
    }

    /// What crosses the radio from another robot: poses, assignments and
    /// their liveliness (what the receive delay holds back).
    fn crosses_the_radio(&self, input: &Input) -> bool {
        match input {
            Input::Sample { source, .. } => matches!(source, Source::Pose | Source::Assignment),
            Input::AliveGone(id) | Input::Candidate(id, _) => id != self.config.id.as_str(),
            Input::Query(..) => false,
        }
    }

    async fn sample(
        &mut self,
        source: Source,
        key: &str,
        bytes: &[u8],
        now: Duration,
    ) -> anyhow::Result<()> {
        match source {
            Source::Pose => {
                let id = match parse_key(key) {
                    Ok(p) => match p.topic {
                        Topic::Pose { id } | Topic::CellPose { id, .. } => id,
                        _ => return Ok(()),
                    },
                    Err(e) => {
                        self.reject(key, &e);
                        return Ok(());
                    }
                };
                if id == self.config.id {
                    return Ok(());
                }
                self.report.poses_received += 1;
                if self.loss.drop_next() {
                    return Ok(());
                }
                let Some(pose) = self.decode::<Pose>(key, bytes) else {
                    return Ok(());
                };
                let sample = PoseSample::from(&pose);
                if let Stamp::Tick(t) = pose.header.stamp {
                    self.buffer.insert(id.as_str(), t, sample);
                }
                if let Err(e) = self.table.upsert(id.as_str(), sample, now) {
                    debug!(%e, "neighbour refused");
                }
                Ok(())
            }
            Source::State => {
                if let Some(state) = self.decode::<RobotState>(key, bytes) {
                    match (self.config.timing, state.header.stamp) {
                        // Lockstep: the state counts for the tick it is
                        // stamped with; the step feeds it to the failsafe
                        // in simulated time.
                        (Timing::Lockstep, Stamp::Tick(t)) => self.own_tick = Some((t, false)),
                        (Timing::Lockstep, Stamp::UnixNanos(_)) => {
                            debug!("lockstep: own state without a tick stamp ignored");
                            return Ok(());
                        }
                        (Timing::Realtime, _) => {
                            let d = self.supervisor.own_state(now);
                            self.mode_decision(d);
                        }
                    }
                    self.own = Some(state);
                }
                Ok(())
            }
            Source::Goal => {
                if let Some(g) = self.decode::<flockmesh_schemas::Goal>(key, bytes) {
                    self.goal = Some(g);
                }
                Ok(())
            }
            Source::Obstacles => {
                if let Some(o) = self.decode::<Obstacles>(key, bytes) {
                    self.obstacles = Some(o);
                }
                Ok(())
            }
            Source::Assignment => {
                if self.coord.is_none() {
                    return Ok(()); // UAVs follow no assignment
                }
                if self.loss.drop_next() {
                    return Ok(());
                }
                if let Some(a) = self.decode::<Assignment>(key, bytes) {
                    if let Some(c) = self.coord.as_mut() {
                        let outs = c.assignment(a);
                        self.coord_outs(outs).await?;
                    }
                    // Lockstep: elected (after a refutation) once this
                    // tick's coordinator step ran: publish for this tick
                    // now, the followers are waiting for it.
                    let done = self.pending.as_ref().is_some_and(|p| p.coord_done);
                    if self.elected_pending && done {
                        self.lockstep_publish().await?;
                    }
                }
                Ok(())
            }
            Source::Estop => {
                if let Some(e) = self.decode::<Estop>(key, bytes) {
                    let at = match self.config.timing {
                        Timing::Realtime => now,
                        Timing::Lockstep => self.control_clock(),
                    };
                    let d = self.supervisor.estop(e.engaged, at);
                    let changed = d.transition.is_some();
                    self.mode_decision(d);
                    if changed && d.mode == Mode::Estop {
                        // Stop at once, not at the next step.
                        let tick = self.current_tick();
                        let values = to_robot_cmd(Mode::Estop, self.config.kind, None);
                        self.send_cmd(tick, &values, Stamp::UnixNanos(unix_nanos()))
                            .await?;
                    }
                }
                Ok(())
            }
            Source::Clock => {
                if self.config.timing != Timing::Lockstep {
                    return Ok(());
                }
                if let Some(clock) = self.decode::<SimClock>(key, bytes) {
                    self.begin_tick(clock).await?;
                }
                Ok(())
            }
        }
    }

    fn current_tick(&self) -> u64 {
        match self.config.timing {
            Timing::Lockstep => self.last_clock_tick.unwrap_or(0),
            Timing::Realtime => self.loop_tick,
        }
    }

    /// Carries out the coordinator's outputs; publishing a computed
    /// assignment is left to the caller (it has the positions).
    async fn coord_outs(&mut self, outs: Vec<CoordOut>) -> anyhow::Result<()> {
        for out in outs {
            match out {
                CoordOut::Elected { term } => {
                    info!(term, "elected coordinator");
                    self.elected_pending = true;
                }
                CoordOut::SteppedDown { term, why } => {
                    info!(term, ?why, "stepped down as coordinator");
                    self.elected_pending = false;
                    self.publish_pending = None;
                }
                CoordOut::PublishDue { term } => self.publish_pending = Some(term),
                CoordOut::Applied(epoch) => debug!(%epoch, "following a new assignment"),
                CoordOut::Stale {
                    seen,
                    highest,
                    refutation,
                } => {
                    debug!(%seen, %highest, "stale assignment dropped");
                    if let Some(a) = refutation {
                        info!(%seen, %highest, "refuting a stale leader");
                        self.publish_assignment(&a).await?;
                    }
                }
            }
        }
        Ok(())
    }

    async fn publish_assignment(&mut self, a: &Assignment) -> anyhow::Result<()> {
        let bytes = match encode(a) {
            Ok(b) => b,
            Err(e) => {
                warn!(%e, "assignment not encodable (too many clusters or members?)");
                return Ok(());
            }
        };
        if let Some(p) = &self.assignment_pub {
            p.put(bytes)
                .await
                .map_err(zerr("publishing the assignment"))?;
        }
        Ok(())
    }

    /// As leader: cluster `inputs` and publish (the pending flags clear).
    async fn publish_computed(&mut self, inputs: &ClusterInputs) -> anyhow::Result<()> {
        self.elected_pending = false;
        self.publish_pending = None;
        let Some(c) = self.coord.as_mut() else {
            return Ok(());
        };
        let Some(term) = c.highest().map(|h| h.term) else {
            return Ok(());
        };
        let Some(a) = c.compute(term, inputs.now_s, inputs.stamp, &inputs.ugvs, &inputs.uavs)
        else {
            return Ok(());
        };
        trace!(
            term,
            clusters = a.clusters.len(),
            "publishing an assignment"
        );
        self.publish_assignment(&a).await
    }

    /// The clustering inputs from `others` and the own position `own`.
    fn cluster_inputs(
        &self,
        others: &[(String, PoseSample)],
        own: Vec3,
        now_s: f64,
        stamp: Stamp,
    ) -> ClusterInputs {
        let mut ugvs = vec![(self.config.id.as_str().to_owned(), own)];
        let mut uavs = Vec::new();
        for (id, s) in others {
            match s.kind {
                RobotKind::Ugv => ugvs.push((id.clone(), s.q)),
                RobotKind::Uav => uavs.push((id.clone(), s.q)),
            }
        }
        ClusterInputs {
            now_s,
            stamp,
            ugvs,
            uavs,
        }
    }

    /// Replies to `pose/<id>` (with `near=x,y,z,r`), `goal` and `obstacles`.
    async fn answer(&mut self, served: Served, query: Query) -> anyhow::Result<()> {
        let reply: Option<(String, Vec<u8>)> = if served == Served::Assignment {
            self.coord
                .as_ref()
                .and_then(Coord::applied)
                .map(|a| encode(a).map(|b| (self.keys.assignment(), b)))
                .transpose()?
        } else if served == Served::Goal {
            self.goal
                .as_ref()
                .map(|g| encode(g).map(|b| (self.keys.goal(), b)))
                .transpose()?
        } else if served == Served::Obstacles {
            self.obstacles
                .as_ref()
                .map(|o| encode(o).map(|b| (self.keys.obstacles(), b)))
                .transpose()?
        } else {
            let within = match query.parameters().get("near") {
                None => Ok(true),
                Some(text) => near::parse_near(text).map(|n| match &self.last_pose {
                    Some(p) => (Vec3::from(p.q) - n.point).norm() < n.r,
                    None => false,
                }),
            };
            match within {
                Err(e) => {
                    debug!(%e, "bad near parameter");
                    None
                }
                Ok(false) => None,
                Ok(true) => self
                    .last_pose
                    .as_ref()
                    .map(|p| encode(p).map(|b| (self.keys.pose(&self.config.id), b)))
                    .transpose()?,
            }
        };
        if let Some((k, bytes)) = reply {
            query
                .reply(k, bytes)
                .await
                .map_err(zerr("replying to a query"))?;
        }
        Ok(())
    }

    async fn publish_pose(&mut self, state: &RobotState, stamp: Stamp) -> anyhow::Result<()> {
        self.seq_pose += 1;
        let pose = Pose {
            header: Header::new(self.config.id.clone(), self.seq_pose, stamp),
            kind: self.config.kind_wire(),
            q: state.q,
            p: state.p,
            yaw_rad: state.yaw_rad,
        };
        match &mut self.shards {
            Some(shards) => shards.publish(pose.q, encode(&pose)?).await?,
            None => self
                .pose_pub
                .put(encode(&pose)?)
                .await
                .map_err(zerr("publishing the pose"))?,
        }
        self.last_pose = Some(pose);
        Ok(())
    }

    async fn send_cmd(
        &mut self,
        tick: u64,
        values: &CmdValues,
        stamp: Stamp,
    ) -> anyhow::Result<()> {
        self.seq_cmd += 1;
        let cmd = RobotCmd {
            header: Header::new(self.config.id.clone(), self.seq_cmd, stamp),
            tick,
            mode: values.mode,
            setpoint: values.setpoint(self.config.wheels.as_ref()),
        };
        self.driver.send(&cmd).await?;
        self.report.commands += 1;
        Ok(())
    }

    /// Lockstep a: a clock tick starts; publish the own pose stamped t.
    async fn begin_tick(&mut self, clock: SimClock) -> anyhow::Result<()> {
        if self.last_clock_tick.is_some_and(|t| clock.tick < t) {
            info!(
                tick = clock.tick,
                "simulation restarted: forgetting buffered poses"
            );
            self.buffer.clear();
        }
        if self.last_clock_tick == Some(clock.tick) && self.pending.is_none() {
            return Ok(()); // duplicate clock sample of a finished tick
        }
        self.last_clock_tick = Some(clock.tick);
        self.clock_dt_s = clock.dt_s;
        let t = clock.tick;
        let roster: Vec<String> = clock
            .roster
            .iter()
            .map(|id| id.as_str().to_owned())
            .collect();
        self.buffer.record_roster(t, roster.clone());
        if !clock.roster.iter().any(|r| r == &self.config.id) {
            // Not in the simbridge's roster (paused, killed and restarted,
            // or a backlog of ticks it missed): nobody waits for us and we
            // compute nothing, so what we do when we rejoin does not depend
            // on how many ticks went by while we could not keep up.
            self.pending = None;
            return Ok(());
        }
        if let Some(state) = self.own.clone() {
            self.publish_pose(&state, Stamp::Tick(t)).await?;
            // Our own pose by tick too: a leader clusters every robot's
            // position of the same (possibly delayed) tick.
            let own = PoseSample {
                kind: self.config.kind,
                q: Vec3::from(state.q),
                p: Vec3::from(state.p),
                yaw_rad: state.yaw_rad,
                seq: self.seq_pose,
                stamp: Stamp::Tick(t),
            };
            let me = self.config.id.as_str().to_owned();
            self.buffer.insert(&me, t, own);
        }
        let needed = t.saturating_sub(self.config.neighbour_delay_ticks);
        let required = self
            .buffer
            .required(&roster, self.config.id.as_str(), needed);
        self.pending = Some(Pending {
            clock,
            needed,
            required,
            deadline: Instant::now() + self.config.lockstep_timeout,
            coord_done: false,
        });
        self.try_finish_tick().await
    }

    /// Lockstep: the pending tick has waited `lockstep_timeout` (again).
    /// Say who it waits for and keep waiting: a tick computed without
    /// them would be another simulation, not a slower one. The simbridge
    /// ends a run that stops making progress.
    fn lockstep_overdue(&mut self) {
        let Some(p) = self.pending.as_mut() else {
            return;
        };
        p.deadline = Instant::now() + self.config.lockstep_timeout;
        self.report.lockstep_timeouts += 1;
        let Some(p) = self.pending.as_ref() else {
            return;
        };
        let missing = self.buffer.missing(&p.required, p.needed);
        let assignment = missing.is_empty() && self.awaiting_assignment();
        warn!(
            tick = p.clock.tick,
            poses_of_tick = p.needed,
            ?missing,
            assignment,
            waited_s = self.config.lockstep_timeout.as_secs_f64(),
            "lockstep: still waiting"
        );
    }

    /// Lockstep b–d: when every roster pose of the needed tick is here,
    /// step and publish.
    async fn try_finish_tick(&mut self) -> anyhow::Result<()> {
        let Some(p) = &self.pending else {
            return Ok(());
        };
        if !self.buffer.missing(&p.required, p.needed).is_empty() {
            return Ok(());
        }
        let coord_done = p.coord_done;
        let others = self.lockstep_others();
        if !coord_done {
            self.lockstep_coord(&others).await?;
        }
        if self.awaiting_assignment() {
            return Ok(());
        }
        let Some(p) = self.pending.take() else {
            return Ok(());
        };
        let stamp = Stamp::Tick(p.clock.tick);
        // Every pose of the tick is `t − needed` ticks old.
        let age_s = (p.clock.tick - p.needed) as f64 * p.clock.dt_s;
        let heard = Heard {
            ages: vec![age_s; others.len()],
            others,
            lost: Vec::new(),
        };
        self.control_step(p.clock.tick, p.clock.dt_s, &heard, stamp)
            .await
    }

    /// Lockstep, once per tick when the poses are in: the election sees the
    /// roster's UGVs as the live candidates, and a leader publishes on
    /// every clustering tick (and at once when just elected), from the
    /// same positions and at the same ticks as the pure runner.
    async fn lockstep_coord(&mut self, others: &[(String, PoseSample)]) -> anyhow::Result<()> {
        let Some(p) = self.pending.as_mut() else {
            return Ok(());
        };
        p.coord_done = true;
        let (tick, t_s, dt_s) = (p.clock.tick, p.clock.t_s, p.clock.dt_s);
        let Some(c) = self.coord.as_mut() else {
            return Ok(());
        };
        let live: std::collections::BTreeSet<String> = others
            .iter()
            .filter(|(_, s)| s.kind == RobotKind::Ugv)
            .map(|(id, _)| id.clone())
            .collect();
        let mut outs = c.set_candidates(&live);
        outs.extend(c.tick(Duration::from_secs_f64(t_s.max(0.0))));
        self.coord_outs(outs).await?;
        let cluster_tick = tick % self.period_ticks(dt_s) == 0;
        let leading = self.coord.as_ref().is_some_and(Coord::is_leader);
        let due = leading && (cluster_tick || self.elected_pending);
        self.publish_pending = None;
        if due {
            self.lockstep_publish().await?;
        }
        Ok(())
    }

    /// Lockstep: the pending tick's required poses, in roster order.
    fn lockstep_others(&self) -> Vec<(String, PoseSample)> {
        let Some(p) = &self.pending else {
            return Vec::new();
        };
        p.required
            .iter()
            .filter_map(|id| self.buffer.get(id, p.needed).map(|s| (id.clone(), *s)))
            .collect()
    }

    /// Lockstep, as leader: cluster the pending tick's positions and
    /// publish stamped with that tick.
    async fn lockstep_publish(&mut self) -> anyhow::Result<()> {
        let Some(p) = &self.pending else {
            return Ok(());
        };
        let (tick, t_s, needed) = (p.clock.tick, p.clock.t_s, p.needed);
        let me = self.config.id.as_str().to_owned();
        let others = self.lockstep_others();
        let own = match (self.buffer.get(&me, needed), &self.own) {
            (Some(s), _) => s.q,
            (None, Some(state)) => Vec3::from(state.q),
            (None, None) => return Ok(()),
        };
        let inputs = self.cluster_inputs(&others, own, t_s, Stamp::Tick(tick));
        self.publish_computed(&inputs).await
    }

    /// The clustering period in ticks of `dt_s` (at least 1).
    fn period_ticks(&self, dt_s: f64) -> u64 {
        let period_s = self.config.coordinator.as_ref().map_or(1.0, |c| c.period_s);
        ((period_s / dt_s).round() as u64).max(1)
    }

    /// Lockstep: a following UGV on a clustering tick has not yet received
    /// the expected leader's assignment of this tick.
    fn awaiting_assignment(&self) -> bool {
        let (Some(p), Some(c)) = (&self.pending, &self.coord) else {
            return false;
        };
        if c.is_leader() || p.clock.tick % self.period_ticks(p.clock.dt_s) != 0 {
            return false;
        }
        let Some(leader) = c.expected_leader() else {
            return false;
        };
        if leader == self.config.id.as_str() {
            return false;
        }
        !c.applied().is_some_and(|a| {
            a.leader.as_str() == leader && a.header.stamp == Stamp::Tick(p.clock.tick)
        })
    }

    /// Realtime: everything the inbox holds, in arrival order (what
    /// crosses the radio into the delay line, with its arrival instant),
    /// then what the delay line has released by now.
    async fn drain_inbox(&mut self) -> anyhow::Result<()> {
        for (arrived, input) in self.inbox.drain() {
            if self.delay.active() && self.crosses_the_radio(&input) {
                self.delay.push(arrived, input);
                continue;
            }
            let at = arrived.saturating_duration_since(self.epoch);
            self.handle_input(input, at).await?;
        }
        while let Some(input) = self.delay.pop_due(Instant::now()) {
            let at = self.now();
            self.handle_input(input, at).await?;
        }
        Ok(())
    }

    /// Realtime: one timer period.
    async fn realtime_step(&mut self) -> anyhow::Result<()> {
        self.drain_inbox().await?;
        self.loop_tick += 1;
        let now = self.now();
        self.table.prune(now);
        if let Some(state) = self.own.clone() {
            self.publish_pose(&state, Stamp::UnixNanos(unix_nanos()))
                .await?;
        }
        let heard = self.heard(now);
        if let Some(c) = self.coord.as_mut() {
            let outs = c.tick(now);
            self.coord_outs(outs).await?;
            let leading = self.coord.as_ref().is_some_and(Coord::is_leader);
            if leading && (self.publish_pending.is_some() || self.elected_pending) {
                if let Some(state) = &self.own {
                    let own = Vec3::from(state.q);
                    let stamp = Stamp::UnixNanos(unix_nanos());
                    let inputs = self.cluster_inputs(&heard.others, own, now.as_secs_f64(), stamp);
                    self.publish_computed(&inputs).await?;
                }
            }
        }
        let dt = 1.0 / self.config.rate_hz;
        self.control_step(self.loop_tick, dt, &heard, Stamp::UnixNanos(unix_nanos()))
            .await
    }

    /// Realtime: the fresh neighbours with the age of their state (since
    /// the sender measured it, when its stamp is plausible, else since it
    /// arrived), and the robots of this kind lost but not yet gone.
    fn heard(&self, now: Duration) -> Heard {
        let unix_now = unix_nanos();
        let (others, ages) = self
            .table
            .fresh(now)
            .into_iter()
            .map(|(e, arrived)| {
                let sent = match e.pose.stamp {
                    Stamp::UnixNanos(n) if n <= unix_now => {
                        Duration::from_nanos(unix_now - n).min(Duration::from_secs(10))
                    }
                    _ => Duration::ZERO,
                };
                ((e.id.clone(), e.pose), arrived.max(sent).as_secs_f64())
            })
            .unzip();
        // Lost with the margin of the staleness bound: where it may have
        // got to by the time it was declared lost.
        let lost_age_s = self.table.config().staleness.as_secs_f64();
        let lost = self
            .table
            .lost(now)
            .into_iter()
            .filter(|e| e.pose.kind == self.config.kind)
            .map(|e| Other {
                q: e.pose.q,
                p: e.pose.p,
                age_s: lost_age_s,
                lost: true,
            })
            .collect();
        Heard { others, ages, lost }
    }

    /// c–d: the controller step on the given neighbour poses (sorted by
    /// id), the failsafe decision, Telemetry then RobotCmd.
    async fn control_step(
        &mut self,
        tick: u64,
        dt: f64,
        heard: &Heard,
        stamp: Stamp,
    ) -> anyhow::Result<()> {
        let started = Instant::now();
        let period = self
            .last_step_start
            .map(|s| started.duration_since(s))
            .unwrap_or_default();
        self.last_step_start = Some(started);
        if let Some((t, false)) = self.own_tick {
            // Lockstep: the own state of tick t, fresh at tick t.
            self.own_tick = Some((t, true));
            let d = self.supervisor.own_state(sim_time(t, self.clock_dt_s));
            self.mode_decision(d);
        }
        let d = self.supervisor.tick(self.control_clock());
        self.mode_decision(d);
        let output = match self.own.clone() {
            Some(state) => self.step_on(&state, dt, heard),
            None => None,
        };
        let values = to_robot_cmd(d.mode, self.config.kind, output.as_ref());
        let compute = started.elapsed();
        self.report.steps += 1;
        self.seq_telemetry += 1;
        let (terms, u, neighbours, safety) = match &output {
            Some(o) => (o.terms, o.u, o.neighbours_used.clone(), o.safety),
            None => (
                law::Terms::default(),
                Vec3::zeros(),
                Vec::new(),
                SafetyReport::default(),
            ),
        };
        if safety.infeasible && !self.safety_infeasible {
            warn!(
                constraints = safety.constraints,
                "safety_infeasible: no command keeps every robot and obstacle apart; braking"
            );
        }
        self.safety_infeasible = safety.infeasible;
        let telemetry = Telemetry {
            header: Header::new(self.config.id.clone(), self.seq_telemetry, stamp),
            mode: values.mode,
            grad: terms.grad.into(),
            cons: terms.cons.into(),
            int: terms.int.into(),
            beta: terms.beta.into(),
            gamma: terms.gamma.into(),
            delta: terms.delta.into(),
            total: terms.total.into(),
            u: u.into(),
            safe: safety.correction.into(),
            safety_infeasible: safety.infeasible,
            neighbours: neighbours
                .iter()
                .filter_map(|id| AgentId::new(&**id).ok())
                .collect(),
            loop_period_us: micros(period),
            compute_us: micros(compute),
            dropped_samples: self.rejects.total(),
            assignment: self.coord.as_ref().and_then(Coord::applied_ref),
        };
        match encode(&telemetry) {
            Ok(bytes) => self
                .telemetry_pub
                .put(bytes)
                .await
                .map_err(zerr("publishing telemetry"))?,
            Err(e) => warn!(%e, "telemetry not encodable"),
        }
        self.send_cmd(tick, &values, stamp).await?;
        trace!(tick, mode = ?values.mode, "step");
        Ok(())
    }

    /// The law's inputs from the own state and the other agents' poses.
    fn step_on(&mut self, state: &RobotState, dt: f64, heard: &Heard) -> Option<StepOutput> {
        let others = &heard.others;
        // The safety filter's robots: every robot of this kind we hear,
        // and those lost but not yet gone.
        let kind = self.config.kind;
        let safety_others: Vec<Other> = others
            .iter()
            .zip(heard.ages.iter().copied().chain(std::iter::repeat(0.0)))
            .filter(|((_, s), _)| s.kind == kind)
            .map(|((_, s), age_s)| Other {
                q: s.q,
                p: s.p,
                age_s,
                lost: false,
            })
            .chain(heard.lost.iter().copied())
            .collect();
        let real_obstacles = law_obstacles(self.obstacles.as_ref());
        let velocities: Vec<Vec3> = self
            .obstacles
            .as_ref()
            .map(|o| o.obstacles.iter().map(|o| Vec3::from(o.velocity)).collect())
            .unwrap_or_default();
        let q = Vec3::from(state.q);
        let p = Vec3::from(state.p);
        let mut obstacles = law_obstacles(self.obstacles.as_ref());
        let goal = self.goal.as_ref().map(|g| law::Goal {
            q_r: Vec3::from(g.q_r),
            p_r: Vec3::from(g.p_r),
        });
        let result = match (self.config.kind, &self.config.ugv) {
            (RobotKind::Ugv, Some(coupling_cfg)) => {
                let me = self.config.id.as_str();
                let members: Vec<(Vec3, Vec3)> = self
                    .coord
                    .as_ref()
                    .and_then(Coord::applied)
                    .and_then(|a| a.clusters.iter().find(|c| c.ugv.as_str() == me))
                    .map(|c| {
                        c.members
                            .iter()
                            .filter_map(|m| {
                                others
                                    .iter()
                                    .find(|(id, _)| id == m.as_str())
                                    .map(|(_, s)| (s.q, s.p))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                let peers: Vec<Vec3> = others
                    .iter()
                    .filter(|(_, s)| s.kind == RobotKind::Ugv)
                    .map(|(_, s)| s.q)
                    .collect();
                let coupled = coupling::ugv_step_inputs(me, q, &members, &peers, coupling_cfg)?;
                obstacles.extend(coupled.obstacles.iter().cloned());
                let input = StepInput {
                    id: me,
                    q,
                    p,
                    yaw_rad: state.yaw_rad,
                    neighbours: &coupled.neighbours,
                    obstacles: &obstacles,
                    goal: None,
                    orientation: Some(&coupled.orientation),
                    safety: SafetyView {
                        others: &safety_others,
                        obstacles: Some(&real_obstacles),
                        obstacle_velocities: &velocities,
                    },
                };
                self.controller.step(&input, dt)
            }
            _ => {
                let r = self.config.gains.r;
                let neighbours: Vec<Neighbour> = others
                    .iter()
                    .filter(|(_, s)| s.kind == RobotKind::Uav && (s.q - q).norm() < r)
                    .map(|(id, s)| Neighbour {
                        id: id.as_str().into(),
                        q: s.q,
                        p: s.p,
                    })
                    .collect();
                let orientation =
                    self.goal
                        .as_ref()
                        .and_then(|g| g.orientation.as_ref())
                        .map(|o| law::OrientationRef {
                            reference_rad: o.reference_rad,
                            agent: o.agent.as_str().to_owned(),
                        });
                let input = StepInput {
                    id: self.config.id.as_str(),
                    q,
                    p,
                    yaw_rad: state.yaw_rad,
                    neighbours: &neighbours,
                    obstacles: &obstacles,
                    goal: goal.as_ref(),
                    orientation: orientation.as_ref(),
                    safety: SafetyView {
                        others: &safety_others,
                        obstacles: None,
                        obstacle_velocities: &velocities,
                    },
                };
                self.controller.step(&input, dt)
            }
        };
        match result {
            Ok(out) => Some(out),
            Err(e) => {
                warn!(%e, "control step failed: holding");
                None
            }
        }
    }
}

impl AgentConfig {
    /// The wire form of the kind.
    pub fn kind_wire(&self) -> flockmesh_schemas::RobotKind {
        match self.kind {
            RobotKind::Uav => flockmesh_schemas::RobotKind::Uav,
            RobotKind::Ugv => flockmesh_schemas::RobotKind::Ugv,
        }
    }

    /// The controller this configuration describes (a UGV uses its pair
    /// formation with the virtual cluster agent).
    pub fn controller(&self) -> anyhow::Result<Controller> {
        let formation = match (&self.kind, &self.ugv) {
            (RobotKind::Ugv, Some(c)) => coupling::ugv_formation(self.id.as_str(), c)?,
            _ => self.formation.clone(),
        };
        Ok(Controller::new(
            self.kind,
            self.gains.clone(),
            formation,
            self.limits.clone(),
        )
        .with_safety(self.safety.clone()))
    }
}

/// Runs one agent until `shutdown` completes (or a fatal error): opens the
/// session from `zenoh`, declares everything, runs the control loop, then
/// publishes a final Stop command, undeclares and closes the session.
pub async fn run(
    config: AgentConfig,
    zenoh: &ZenohArgs,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<RunReport> {
    let span = info_span!("agent", agent = %config.id);
    run_inner(config, zenoh, shutdown).instrument(span).await
}

async fn run_inner(
    config: AgentConfig,
    zenoh: &ZenohArgs,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<RunReport> {
    let session = zenoh.open().await.context("opening the Zenoh session")?;
    let keys = Keys::new(&config.fleet);
    let id = config.id.clone();
    let (tx, mut rx) = mpsc::unbounded_channel::<Input>();
    let (inbox_tx, inbox) = inbox::inbox::<Input>();
    let realtime = config.timing == Timing::Realtime;
    // Realtime poses and robot states wait in the inbox for the next step;
    // everything else (and lockstep poses, which complete ticks) wakes the
    // loop.
    let sink = |source: Source| match source {
        Source::Pose | Source::State if realtime => Sink::Inbox(inbox_tx.clone()),
        _ => Sink::Wake(tx.clone()),
    };

    let driver = ZenohDriver::new(&session, &keys, &id, config.driver).await?;
    if config.timing == Timing::Lockstep && !driver.lockstep_capable() {
        anyhow::bail!("driver {:?} cannot run lockstep", config.driver);
    }
    let congestion = match config.timing {
        Timing::Lockstep => CongestionControl::Block,
        Timing::Realtime => CongestionControl::Drop,
    };
    let pose_pub = session
        .declare_publisher(keys.pose(&id))
        .congestion_control(congestion)
        .await
        .map_err(zerr("declaring the pose publisher"))?;
    let telemetry_pub = session
        .declare_publisher(keys.telemetry(&id))
        .congestion_control(congestion)
        .await
        .map_err(zerr("declaring the telemetry publisher"))?;

    let assignment_pub = match &config.coordinator {
        Some(_) => Some(
            session
                .declare_publisher(keys.assignment())
                .congestion_control(congestion)
                .await
                .map_err(zerr("declaring the assignment publisher"))?,
        ),
        None => None,
    };

    // Sharded UAVs subscribe to the cells around them as they move
    // (`shard`); everyone else to every pose.
    let sharded_uav = config.pose_cell_m.is_some() && config.kind == RobotKind::Uav;
    let shards = config.pose_cell_m.map(|size| {
        Shards::new(
            session.clone(),
            keys.clone(),
            id.clone(),
            size,
            congestion,
            sharded_uav,
            sink(Source::Pose),
        )
    });
    let mut subscribers = Vec::new();
    for (source, key) in [
        (Source::State, driver.state_key().to_owned()),
        (Source::Pose, keys.all_poses()),
        (Source::Goal, keys.goal()),
        (Source::Obstacles, keys.obstacles()),
        (Source::Estop, keys.estop()),
        (Source::Assignment, keys.assignment()),
        (Source::Clock, keys.sim_clock()),
    ] {
        if source == Source::Pose && sharded_uav {
            continue;
        }
        let tx = sink(source);
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample: zenoh::sample::Sample| {
                tx.send(Input::Sample {
                    source,
                    key: sample.key_expr().as_str().to_owned(),
                    bytes: sample.payload().to_bytes().into_owned(),
                });
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
        subscribers.push(sub);
    }
    let alive_tx = tx.clone();
    let alive_sub = session
        .liveliness()
        .declare_subscriber(keys.all_alive())
        .callback(move |sample: zenoh::sample::Sample| {
            if sample.kind() == SampleKind::Delete {
                if let Ok(parsed) = parse_key(sample.key_expr().as_str()) {
                    if let Topic::Alive { id } = parsed.topic {
                        let _ = alive_tx.send(Input::AliveGone(id.as_str().to_owned()));
                    }
                }
            }
        })
        .await
        .map_err(zerr("subscribing to liveliness"))?;
    let cand_tx = tx.clone();
    let candidate_sub = session
        .liveliness()
        .declare_subscriber(keys.all_candidates())
        .history(true)
        .callback(move |sample: zenoh::sample::Sample| {
            if let Ok(parsed) = parse_key(sample.key_expr().as_str()) {
                if let Topic::Candidate { id } = parsed.topic {
                    let up = sample.kind() == SampleKind::Put;
                    let _ = cand_tx.send(Input::Candidate(id.as_str().to_owned(), up));
                }
            }
        })
        .await
        .map_err(zerr("subscribing to the candidates"))?;
    let epoch = Instant::now();
    let mut agent = Agent {
        controller: config.controller()?,
        supervisor: Supervisor::new(SupervisorConfig {
            hold_after: config.hold_after,
            stop_after: config.stop_after,
        })?,
        table: NeighbourTable::new(
            id.as_str(),
            NeighbourConfig {
                staleness: config.staleness,
                gone_after: config.gone_after,
                ..NeighbourConfig::default()
            },
        )?,
        // A delay of k ticks reads poses k ticks old: keep them.
        buffer: PoseBuffer::new(
            buffer::DEFAULT_DEPTH + usize::try_from(config.neighbour_delay_ticks).unwrap_or(0),
        ),
        rejects: RejectCounter::new(),
        loss: LossStage::new(config.receive_loss, config.receive_loss_seed, id.as_str()),
        delay: DelayLine::new(
            config.receive_delay,
            config.receive_jitter,
            config.receive_loss_seed,
            id.as_str(),
        ),
        inbox,
        keys: keys.clone(),
        epoch,
        driver,
        pose_pub,
        shards,
        telemetry_pub,
        own: None,
        goal: None,
        obstacles: None,
        coord: config
            .coordinator
            .as_ref()
            .map(|c| Coord::new(id.clone(), c, config.timing == Timing::Lockstep)),
        assignment_pub,
        elected_pending: false,
        publish_pending: None,
        last_pose: None,
        pending: None,
        last_clock_tick: None,
        clock_dt_s: 0.0,
        own_tick: None,
        last_step_start: None,
        seq_pose: 0,
        seq_cmd: 0,
        seq_telemetry: 0,
        loop_tick: 0,
        safety_infeasible: false,
        report: RunReport::default(),
        config,
    };

    // Late joiner: fetch the goal and the obstacles others hold.
    // Our own queryables come after this, so the gets do not wait for
    // them.
    fetch_latest(&session, &keys, &mut agent).await;
    let mut queryables = Vec::new();
    let mut served_keys = vec![
        (Served::Pose, keys.pose(&id)),
        (Served::Goal, keys.goal()),
        (Served::Obstacles, keys.obstacles()),
    ];
    if agent.coord.is_some() {
        served_keys.push((Served::Assignment, keys.assignment()));
    }
    for (served, key) in served_keys {
        let tx = tx.clone();
        let q = session
            .declare_queryable(key.clone())
            .callback(move |query: Query| {
                let _ = tx.send(Input::Query(served, query));
            })
            .await
            .map_err(|e| anyhow::anyhow!("declaring the queryable {key}: {e}"))?;
        queryables.push(q);
    }

    // The candidate token first: whoever sees us alive can already see
    // whether we stand for election.
    let candidate_token = match &agent.config.coordinator {
        Some(c) if c.candidate => Some(
            session
                .liveliness()
                .declare_token(keys.candidate(&id))
                .await
                .map_err(zerr("declaring the candidate token"))?,
        ),
        _ => None,
    };
    let token = session
        .liveliness()
        .declare_token(keys.alive(&id))
        .await
        .map_err(zerr("declaring the liveliness token"))?;
    info!(timing = ?agent.config.timing, driver = ?agent.config.driver, "agent running");

    let period = Duration::from_secs_f64(1.0 / agent.config.rate_hz);
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    let result: anyhow::Result<()> = loop {
        let delayed_due = agent.delay.next_due();
        let deadline = agent.pending.as_ref().map(|p| p.deadline);
        tokio::select! {
            _ = &mut shutdown => break Ok(()),
            input = rx.recv() => {
                let Some(input) = input else { break Ok(()) };
                if agent.delay.active() && agent.crosses_the_radio(&input) {
                    agent.delay.push(Instant::now(), input);
                    continue;
                }
                let at = agent.now();
                if let Err(e) = agent.handle_input(input, at).await {
                    break Err(e);
                }
            }
            _ = sleep_until(delayed_due), if delayed_due.is_some() => {
                let mut failed = None;
                while let Some(input) = agent.delay.pop_due(Instant::now()) {
                    let at = agent.now();
                    if let Err(e) = agent.handle_input(input, at).await {
                        failed = Some(e);
                        break;
                    }
                }
                if let Some(e) = failed {
                    break Err(e);
                }
            }
            _ = interval.tick(), if realtime => {
                if let Err(e) = agent.realtime_step().await {
                    break Err(e);
                }
            }
            _ = sleep_until(deadline), if deadline.is_some() => agent.lockstep_overdue(),
        }
    };

    // Graceful end: a final Stop, then undeclare everything.
    let tick = agent.current_tick();
    let stop = to_robot_cmd(Mode::Stop, agent.config.kind, None);
    if let Err(e) = agent
        .send_cmd(tick, &stop, Stamp::UnixNanos(unix_nanos()))
        .await
    {
        warn!(%e, "final stop command not sent");
    }
    agent.report.dropped_samples = agent.rejects.total();
    agent.report.injected_drops = agent.loss.dropped();
    agent.report.cell_moves = agent.shards.as_ref().map_or(0, |s| s.moves);
    info!(
        steps = agent.report.steps,
        poses_received = agent.report.poses_received,
        per_step = agent.report.poses_received as f64 / agent.report.steps.max(1) as f64,
        cell_moves = agent.report.cell_moves,
        "pose fan-in"
    );
    if agent.report.injected_drops > 0 {
        info!(
            dropped = agent.report.injected_drops,
            share = agent.config.receive_loss,
            "receive-loss stage"
        );
    }
    let report = agent.report.clone();
    let Agent {
        driver,
        pose_pub,
        shards,
        telemetry_pub,
        assignment_pub,
        ..
    } = agent;
    let _ = token.undeclare().await;
    if let Some(t) = candidate_token {
        let _ = t.undeclare().await;
    }
    let _ = candidate_sub.undeclare().await;
    if let Some(p) = assignment_pub {
        let _ = p.undeclare().await;
    }
    let _ = alive_sub.undeclare().await;
    for s in subscribers {
        let _ = s.undeclare().await;
    }
    for q in queryables {
        let _ = q.undeclare().await;
    }
    let _ = pose_pub.undeclare().await;
    if let Some(s) = shards {
        s.close().await;
    }
    let _ = telemetry_pub.undeclare().await;
    let _ = driver.close().await;
    session
        .close()
        .await
        .map_err(zerr("closing the Zenoh session"))?;
    info!(?report, "agent stopped");
    result.map(|()| report)
}

/// Simulated time at `tick` with steps of `dt_s`.
fn sim_time(tick: u64, dt_s: f64) -> Duration {
    Duration::try_from_secs_f64(tick as f64 * dt_s).unwrap_or(Duration::ZERO)
}

async fn sleep_until(deadline: Option<Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d.into()).await,
        None => std::future::pending().await,
    }
}

/// `get`s `goal` and `obstacles` and keeps, of each, the
/// reply with the highest `(stamp, seq)`.
async fn fetch_latest<D: RobotDriver>(session: &zenoh::Session, keys: &Keys, agent: &mut Agent<D>) {
    // A get ends as soon as every queryable has answered; the timeout only
    // bounds a missing answer. In lockstep what a (re)started agent knows
    // must not depend on how busy the machine is, so it waits as long as
    // a tick may.
    let timeout = match agent.config.timing {
        Timing::Realtime => Duration::from_secs(1),
        Timing::Lockstep => agent.config.lockstep_timeout.max(Duration::from_secs(1)),
    };
    let mut best_goal: BTreeMap<(u8, u64, u64), flockmesh_schemas::Goal> = BTreeMap::new();
    let mut best_obstacles: BTreeMap<(u8, u64, u64), Obstacles> = BTreeMap::new();
    for key in [keys.goal(), keys.obstacles()] {
        let replies = match session.get(key.clone()).timeout(timeout).await {
            Ok(r) => r,
            Err(e) => {
                debug!(%e, key, "get failed");
                continue;
            }
        };
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let bytes = sample.payload().to_bytes();
            let k = sample.key_expr().as_str().to_owned();
            if key == keys.goal() {
                if let Some(g) = agent.decode::<flockmesh_schemas::Goal>(&k, &bytes) {
                    let (a, b) = stamp_order(&g.header.stamp);
                    best_goal.insert((a, b, g.header.seq), g);
                }
            } else if let Some(o) = agent.decode::<Obstacles>(&k, &bytes) {
                let (a, b) = stamp_order(&o.header.stamp);
                best_obstacles.insert((a, b, o.header.seq), o);
            }
        }
    }
    // A UGV (re)starting mid-mission learns the current term and clusters
    // from the UGVs that follow them, before it could elect itself with a
    // term the fleet has already passed.
    if agent.coord.is_some() {
        match session.get(keys.assignment()).timeout(timeout).await {
            Ok(replies) => {
                while let Ok(reply) = replies.recv_async().await {
                    let Ok(sample) = reply.result() else { continue };
                    let k = sample.key_expr().as_str().to_owned();
                    if let Some(a) = agent.decode::<Assignment>(&k, &sample.payload().to_bytes()) {
                        if let Some(c) = agent.coord.as_mut() {
                            // Only fencing runs here; nothing is published.
                            let _ = c.assignment(a);
                        }
                    }
                }
            }
            Err(e) => debug!(%e, "get coord/assignment failed"),
        }
    }
    if let Some((_, g)) = best_goal.pop_last() {
        if agent
            .goal
            .as_ref()
            .is_none_or(|cur| newer(&g.header, &cur.header))
        {
            agent.goal = Some(g);
        }
    }
    if let Some((_, o)) = best_obstacles.pop_last() {
        if agent
            .obstacles
            .as_ref()
            .is_none_or(|cur| newer(&o.header, &cur.header))
        {
            agent.obstacles = Some(o);
        }
    }
}
