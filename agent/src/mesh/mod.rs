//! The mesh agent: the Zenoh shell around the pure node
//! ([`crate::runtime::node::Node`]).
//!
//! Why this shape: everything the agent *decides* lives in the node; this
//! module declares the Zenoh entities, selects over what arrives and the
//! node's next timeout, carries out the node's outputs in order, and tears
//! down. Zenoh callbacks never block and never call Zenoh: they copy the
//! sample into an unbounded queue, and one task (the loop in [`run`]) owns
//! the node, so there is no lock and no FIFO that could stall Zenoh's
//! receive thread. Two queues: a waking channel for what the node must act
//! on at once (lockstep poses, the estop, the goal, assignments,
//! liveliness, queries), and in realtime the [`inbox`] for the high-rate
//! poses and robot states, which the shell hands over at each wake-up
//! without being woken by every sample.
//!
//! [`run`] opens its own session; [`run_on`] runs an agent on a session it
//! is given, which is how a many-agent host (`crate::host`) runs K agents
//! on one: each still declares its own entities, and Zenoh hands a put of
//! one to the matching subscribers of the others in the same session
//! directly, without a round trip through the router (docs/hosts.md).

pub mod control;
pub mod driver;
mod fetch;
pub mod shard;

use std::future::Future;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use flockmesh_coordinator::election::StepDownReason;
use flockmesh_coordinator::net::{unix_nanos, zerr, ZenohArgs};
use flockmesh_coordinator::seal::Seal;
use flockmesh_schemas::{encode, parse_key, AgentId, Keys, Topic};
use tokio::sync::mpsc;
use tracing::{info, info_span, warn, Instrument as _};
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use crate::config::Timing;
use crate::runtime::node::{CoordEvent, Event, Input, Node, Now, Output, Reply, Served, Source};
use crate::step::RobotKind;
pub use crate::transport::bus::Bus;
use crate::transport::bus::Callback;
use crate::transport::clock;
use crate::transport::inbox;
use crate::transport::inbox::{Inbox, InboxSender};
use control::{Control, Controls, Paused, Tokens};
use driver::{RobotDriver, ZenohDriver};
use fetch::fetch_latest;
use shard::Shards;

pub use crate::config::AgentConfig;
pub use crate::runtime::node::RunReport;

/// What the Zenoh callbacks hand to the loop.
pub(crate) enum Arrival {
    /// An input for the node.
    Input(Input),
    /// A query, answered from the node's state.
    Query(Served, Query),
}

/// Where a subscriber's callback puts its samples.
#[derive(Clone)]
pub(crate) enum Sink {
    /// The waking channel: the loop handles the sample at once.
    Wake(mpsc::UnboundedSender<Arrival>),
    /// The realtime inbox: the sample waits for the next wake-up.
    Inbox(InboxSender<Arrival>),
}

impl Sink {
    /// Never blocks; a send fails only once the loop has ended.
    pub(crate) fn send(&self, arrival: Arrival) {
        match self {
            Sink::Wake(tx) => {
                let _ = tx.send(arrival);
            }
            Sink::Inbox(tx) => {
                tx.send(arrival);
            }
        }
    }
}

/// The publishers and the driver the node's outputs go to.
struct Shell<D: RobotDriver> {
    /// This agent (the key of its pose replies).
    id: AgentId,
    /// How long a lockstep tick waits before it warns (for the log).
    lockstep_timeout: Duration,
    keys: Keys,
    epoch: Instant,
    driver: D,
    pose_pub: zenoh::pubsub::Publisher<'static>,
    /// The sharded pose layout (`pose_cell_m`); `None`: flat, `pose_pub`.
    shards: Option<Shards>,
    telemetry_pub: zenoh::pubsub::Publisher<'static>,
    assignment_pub: Option<zenoh::pubsub::Publisher<'static>>,
    /// A launched run's seal: attached to the pose, telemetry and command.
    seal: Option<Seal>,
}

impl<D: RobotDriver> Shell<D> {
    /// The node's time for an input that arrived at `at`.
    fn at(&self, at: Instant) -> Now {
        Now {
            mono: at.saturating_duration_since(self.epoch),
            unix_nanos: unix_nanos(),
        }
    }

    fn now(&self) -> Now {
        self.at(Instant::now())
    }

    /// Carries out `outs` in order; `compute` is how long the node call
    /// that produced them took (stamped in the telemetry).
    async fn execute(&mut self, outs: Vec<Output>, compute: Duration) -> anyhow::Result<()> {
        for out in outs {
            match out {
                Output::Pose(pose) => {
                    let bytes = encode(&pose)?;
                    match &mut self.shards {
                        Some(shards) => shards.publish(pose.q, bytes).await?,
                        None => self
                            .pose_pub
                            .put(bytes)
                            .attachment(self.seal.as_ref().map(|s| s.as_bytes().to_vec()))
                            .await
                            .map_err(zerr("publishing the pose"))?,
                    }
                }
                Output::Telemetry(mut t) => {
                    t.compute_us = u32::try_from(compute.as_micros()).unwrap_or(u32::MAX);
                    match encode(&*t) {
                        Ok(bytes) => self
                            .telemetry_pub
                            .put(bytes)
                            .attachment(self.seal.as_ref().map(|s| s.as_bytes().to_vec()))
                            .await
                            .map_err(zerr("publishing telemetry"))?,
                        Err(e) => warn!(%e, "telemetry not encodable"),
                    }
                }
                Output::Assignment(a) => match (encode(&a), &self.assignment_pub) {
                    (Ok(bytes), Some(p)) => p
                        .put(bytes)
                        .await
                        .map_err(zerr("publishing the assignment"))?,
                    (Ok(_), None) => {}
                    (Err(e), _) => {
                        warn!(%e, "assignment not encodable (too many clusters or members?)")
                    }
                },
                Output::Command(cmd) => self.driver.send(&cmd, self.seal.as_ref()).await?,
                Output::Event(e) => self.log(&e),
            }
        }
        Ok(())
    }

    fn log(&self, e: &Event) {
        match e {
            Event::ModeChange(t) => {
                info!(from = %t.from, to = %t.to, reason = %t.reason, "mode change")
            }
            Event::NeighbourLeft(id) => {
                info!(neighbour = %id, "neighbour left (liveliness token gone)")
            }
            Event::Rejected {
                key,
                reason,
                error,
                sender_total,
                suppressed,
            } => warn!(
                key,
                %reason,
                %error,
                total = sender_total,
                suppressed,
                "dropping a sample"
            ),
            Event::Coord(CoordEvent::Elected { term }) => info!(term, "elected coordinator"),
            Event::Coord(CoordEvent::SteppedDown { term, why }) => {
                let why: &StepDownReason = why;
                info!(term, ?why, "stepped down as coordinator")
            }
            Event::Coord(CoordEvent::Refuted { seen, highest }) => {
                info!(%seen, %highest, "refuting a stale leader")
            }
            Event::LockstepWaiting {
                tick,
                poses_of_tick,
                missing,
                assignment,
            } => warn!(
                tick,
                poses_of_tick,
                ?missing,
                assignment,
                waited_s = self.lockstep_timeout.as_secs_f64(),
                "lockstep: still waiting"
            ),
            Event::SimulationRestarted { tick } => {
                info!(tick, "simulation restarted: forgetting buffered poses")
            }
            Event::SafetyInfeasible { constraints } => warn!(
                constraints,
                "safety_infeasible: no command keeps every robot and obstacle apart; braking"
            ),
            Event::StepFailed(e) => warn!(%e, "control step failed: holding"),
            Event::Phase { from, to, why } => {
                info!(from = from.as_str(), to = to.as_str(), ?why, "flight phase")
            }
            Event::FlightRefused { order, reason } => {
                warn!(order, %reason, "flight order refused")
            }
        }
    }

    /// Replies to a query from the node's state.
    async fn answer(&self, node: &Node, served: Served, query: Query) -> anyhow::Result<()> {
        let Some(reply) = node.answer(served, query.parameters().get("near")) else {
            return Ok(());
        };
        let (key, bytes) = match &reply {
            Reply::Pose(p) => (self.keys.pose(&self.id), encode(p)),
            Reply::Goal(g) => (self.keys.goal(), encode(g)),
            Reply::Obstacles(o) => (self.keys.obstacles(), encode(o)),
            Reply::Assignment(a) => (self.keys.assignment(), encode(a)),
            Reply::Flight(f) => (self.keys.flight(), encode(f)),
        };
        match bytes {
            Ok(bytes) => query
                .reply(key, bytes)
                .await
                .map_err(zerr("replying to a query"))?,
            Err(e) => warn!(%e, key, "reply not encodable"),
        }
        Ok(())
    }
}

/// Runs one agent until `shutdown` completes (or a fatal error): opens the
/// session from `zenoh`, runs the agent on it ([`run_on`]), closes it.
pub async fn run(
    config: AgentConfig,
    zenoh: &ZenohArgs,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<RunReport> {
    let span = info_span!("agent", agent = %config.id);
    async move {
        let session = zenoh.open().await.context("opening the Zenoh session")?;
        let bus = Bus::new(session.clone());
        let result = run_inner(&bus, config, shutdown, Controls::none()).await;
        let closed = session.close().await;
        closed.map_err(zerr("closing the Zenoh session"))?;
        result
    }
    .instrument(span)
    .await
}

/// Runs one agent on `session` until `shutdown` completes (or a fatal
/// error): declares everything, runs the control loop (paused and resumed
/// through `control`), then publishes a final Stop command and undeclares
/// everything; the session stays open. Dropping the future (aborting its
/// task) drops every entity, as a killed process's would go.
pub async fn run_on(
    bus: &Arc<Bus>,
    config: AgentConfig,
    shutdown: impl Future<Output = ()>,
    control: Controls,
) -> anyhow::Result<RunReport> {
    let span = info_span!("agent", agent = %config.id);
    run_inner(bus, config, shutdown, control)
        .instrument(span)
        .await
}

async fn run_inner(
    bus: &Arc<Bus>,
    config: AgentConfig,
    shutdown: impl Future<Output = ()>,
    mut control: Controls,
) -> anyhow::Result<RunReport> {
    let session = bus.session();
    // A launched run's processes seal what they say to each other.
    let seal = Seal::from_env()?;
    let keys = Keys::new(&config.fleet);
    let id = config.id.clone();
    let (tx, mut rx) = mpsc::unbounded_channel::<Arrival>();
    let (inbox_tx, mut inbox) = inbox::inbox::<Arrival>();
    let realtime = config.timing == Timing::Realtime;
    // Realtime poses and robot states wait in the inbox for the next
    // wake-up; everything else (and lockstep poses, which complete ticks)
    // wakes the loop.
    let sink = |source: Source| match source {
        Source::Pose | Source::State if realtime => Sink::Inbox(inbox_tx.clone()),
        _ => Sink::Wake(tx.clone()),
    };

    let driver = ZenohDriver::new(session, &keys, &id, config.driver).await?;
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
    // (`shard`) and to the flat key (the UGVs'); everyone else to every pose.
    let sharded_uav = config.pose_cell_m.is_some() && config.kind == RobotKind::Uav;
    let mut shards = config.pose_cell_m.filter(|_| sharded_uav).map(|size| {
        Shards::new(
            bus.clone(),
            keys.clone(),
            id.clone(),
            size,
            congestion,
            sink(Source::Pose),
        )
        .with_seal(seal.clone(), !realtime)
        .with_margin(if realtime {
            0.0
        } else {
            shard::lockstep_margin(&config, size)
        })
    });
    if let (Some(s), false) = (shards.as_mut(), realtime) {
        s.open_wide().await?;
    }
    let mut subscribers = Vec::new();
    for (source, key) in [
        (Source::State, driver.state_key().to_owned()),
        (Source::Pose, keys.all_poses()),
        (Source::Goal, keys.goal()),
        (Source::Obstacles, keys.obstacles()),
        (Source::Estop, keys.estop()),
        (Source::Flight, keys.flight()),
        (Source::Assignment, keys.assignment()),
        (Source::Clock, keys.sim_clock()),
    ] {
        let key = match source {
            Source::Pose if sharded_uav => keys.flat_poses(),
            _ => key,
        };
        let tx = sink(source);
        // Sealed: what only the launcher or a fellow agent of the run may
        // say (the clock, the robot's state, lockstep poses).
        let sealed = match source {
            Source::State | Source::Clock => seal.clone(),
            Source::Pose if !realtime => seal.clone(),
            _ => None,
        };
        let callback: Callback = Arc::new(move |sample: &zenoh::sample::Sample| {
            let key = sample.key_expr().as_str().to_owned();
            let attachment = sample.attachment().map(|a| a.to_bytes());
            let input = match &sealed {
                Some(s) if !s.opens(attachment.as_deref()) => Input::Unsealed { key },
                _ if source == Source::Clock => clock::input(key, &sample.payload().to_bytes()),
                _ => Input::Sample {
                    source,
                    key,
                    bytes: sample.payload().to_bytes().into_owned(),
                },
            };
            tx.send(Arrival::Input(input));
        });
        let sub = bus.subscribe(key, callback).await?;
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
                        let gone = Input::AliveGone(id.as_str().to_owned());
                        let _ = alive_tx.send(Arrival::Input(gone));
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
                    let input = Input::Candidate(id.as_str().to_owned(), up);
                    let _ = cand_tx.send(Arrival::Input(input));
                }
            }
        })
        .await
        .map_err(zerr("subscribing to the candidates"))?;
    let mut shell = Shell {
        keys: keys.clone(),
        epoch: Instant::now(),
        driver,
        pose_pub,
        shards,
        telemetry_pub,
        assignment_pub,
        id: id.clone(),
        lockstep_timeout: config.lockstep_timeout,
        seal: seal.clone(),
    };
    let mut node = Node::new(config, shell.now())?;

    // Late joiner: fetch the goal and the obstacles others hold. Our own
    // queryables come after this, so the gets do not wait for them.
    fetch_latest(session, &shell, &mut node).await;
    let mut queryables = Vec::new();
    let mut served_keys = vec![
        (Served::Pose, keys.pose(&id)),
        (Served::Goal, keys.goal()),
        (Served::Obstacles, keys.obstacles()),
        (Served::Flight, keys.flight()),
    ];
    if node.coordinates() {
        served_keys.push((Served::Assignment, keys.assignment()));
    }
    for (served, key) in served_keys {
        let tx = tx.clone();
        let q = session
            .declare_queryable(key.clone())
            .callback(move |query: Query| {
                let _ = tx.send(Arrival::Query(served, query));
            })
            .await
            .map_err(|e| anyhow::anyhow!("declaring the queryable {key}: {e}"))?;
        queryables.push(q);
    }

    let candidate = match &node.config().coordinator {
        Some(c) if c.candidate => Some(keys.candidate(&id)),
        _ => None,
    };
    let mut tokens = Tokens::declare(session, candidate, keys.alive(&id)).await?;
    info!(timing = ?node.config().timing, driver = ?node.config().driver, "agent running");

    tokio::pin!(shutdown);
    let result: anyhow::Result<()> = loop {
        let wake = node.poll_timeout().map(|t| shell.epoch + t);
        let step: anyhow::Result<()> = tokio::select! {
            _ = &mut shutdown => break Ok(()),
            arrival = rx.recv() => match arrival {
                None => break Ok(()),
                Some(Arrival::Query(served, query)) => shell.answer(&node, served, query).await,
                Some(Arrival::Input(input)) => {
                    let started = Instant::now();
                    let outs = node.handle(input, shell.at(started));
                    shell.execute(outs, started.elapsed()).await
                }
            },
            _ = sleep_until(wake), if wake.is_some() => {
                wake_up(&mut shell, &mut node, &mut inbox).await
            }
            Control::Pause = control.recv() => {
                match control::paused(&mut control, &mut tokens, &mut shutdown).await {
                    Ok(Paused::Shutdown) => break Ok(()),
                    Ok(Paused::Resumed { lapsed: true }) => {
                        control::discard(&mut rx, &mut inbox, &tx);
                        Ok(())
                    }
                    other => other.map(drop),
                }
            }
        };
        if let Err(e) = step {
            break Err(e);
        }
    };

    // Graceful end: a final Stop, then undeclare everything.
    let outs = node.shutdown(shell.now());
    if let Err(e) = shell.execute(outs, Duration::ZERO).await {
        warn!(%e, "final stop command not sent");
    }
    let mut report = node.report();
    report.cell_moves = shell.shards.as_ref().map_or(0, |s| s.moves);
    info!(
        steps = report.steps,
        poses_received = report.poses_received,
        per_step = report.poses_received as f64 / report.steps.max(1) as f64,
        cell_moves = report.cell_moves,
        "pose fan-in"
    );
    if report.injected_drops > 0 {
        info!(
            dropped = report.injected_drops,
            share = node.config().receive_loss,
            "receive-loss stage"
        );
    }
    let Shell {
        driver,
        pose_pub,
        shards,
        telemetry_pub,
        assignment_pub,
        ..
    } = shell;
    tokens.down().await;
    let _ = candidate_sub.undeclare().await;
    if let Some(p) = assignment_pub {
        let _ = p.undeclare().await;
    }
    let _ = alive_sub.undeclare().await;
    drop(subscribers);
    for q in queryables {
        let _ = q.undeclare().await;
    }
    let _ = pose_pub.undeclare().await;
    if let Some(s) = shards {
        s.close().await;
    }
    let _ = telemetry_pub.undeclare().await;
    let _ = driver.close().await;
    info!(?report, "agent stopped");
    result.map(|()| report)
}

/// The node's timeout: first what waited in the realtime inbox since the
/// last wake-up (in arrival order, with its arrival time), then whatever
/// is due now.
async fn wake_up<D: RobotDriver>(
    shell: &mut Shell<D>,
    node: &mut Node,
    inbox: &mut Inbox<Arrival>,
) -> anyhow::Result<()> {
    for (arrived, arrival) in inbox.drain() {
        match arrival {
            Arrival::Input(input) => {
                let started = Instant::now();
                let outs = node.handle(input, shell.at(arrived));
                shell.execute(outs, started.elapsed()).await?;
            }
            Arrival::Query(served, query) => shell.answer(node, served, query).await?,
        }
    }
    let started = Instant::now();
    let outs = node.handle_timeout(shell.at(started));
    shell.execute(outs, started.elapsed()).await
}

async fn sleep_until(deadline: Option<Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d.into()).await,
        None => std::future::pending().await,
    }
}
