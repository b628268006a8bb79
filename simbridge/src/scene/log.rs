//! [`SceneLog`]: the fleet's channels, and a tick as messages on them,
//! written to a [`SceneSink`] — the MCAP file of a run folder or the live
//! view's WebSocket server — so both carry the same topics, schemas and
//! messages.

use foxglove::messages::{FrameTransforms, Log, PoseInFrame, SceneUpdate};
use foxglove::Encode;

use super::convert::{self, timestamp};
use crate::record::{AgentInfo, Event, TickRecord};
use crate::scenario::{GoalPoint, ObstacleGeometry};

/// A vector of the robot-state message.
#[derive(Clone, Copy, Debug, Default, PartialEq, foxglove::Encode)]
pub struct Xyz {
    /// x (east).
    pub x: f64,
    /// y (north).
    pub y: f64,
    /// z (up).
    pub z: f64,
}

impl From<&crate::scenario::Vec3> for Xyz {
    fn from(v: &crate::scenario::Vec3) -> Self {
        Xyz {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

/// One robot at one tick (topic `/robot/<id>/state`): the columns of its
/// `trajectory.csv` row, for Foxglove's plot and raw-message panels.
#[derive(Clone, Debug, Default, PartialEq, foxglove::Encode)]
pub struct RobotState {
    /// Tick index.
    pub tick: u64,
    /// `tick · dt` (s).
    pub t: f64,
    /// `uav` or `ugv`.
    pub kind: String,
    /// True position (m).
    pub q: Xyz,
    /// True velocity (m/s).
    pub p: Xyz,
    /// Measured position the law used (m).
    pub mq: Xyz,
    /// Measured velocity (m/s).
    pub mp: Xyz,
    /// Formation gradient term.
    pub grad: Xyz,
    /// Velocity consensus term.
    pub cons: Xyz,
    /// Integral term.
    pub int: Xyz,
    /// Obstacle term.
    pub beta: Xyz,
    /// Navigation term.
    pub gamma: Xyz,
    /// Orientation term.
    pub delta: Xyz,
    /// Sum of the terms before limits.
    pub total: Xyz,
    /// The command after limits.
    pub u: Xyz,
    /// The safety filter's correction of the velocity setpoint (m/s).
    pub safe: Xyz,
    /// The filter found no feasible command and braked.
    pub infeasible: bool,
    /// The neighbours the law used, in id order.
    pub neighbours: Vec<String>,
}

/// One UGV's cluster (in `/clusters`).
#[derive(Clone, Debug, Default, PartialEq, foxglove::Encode)]
pub struct ClusterState {
    /// The UGV.
    pub ugv: String,
    /// Its member UAVs, in id order.
    pub members: Vec<String>,
    /// Whether `centre` is set (an empty cluster has none).
    pub has_centre: bool,
    /// The centre the UGV follows (m).
    pub centre: Xyz,
}

/// The UGV → UAV assignment at one tick (topic `/clusters`).
#[derive(Clone, Debug, Default, PartialEq, foxglove::Encode)]
pub struct Clusters {
    /// Tick index.
    pub tick: u64,
    /// One per UGV, in id order.
    pub clusters: Vec<ClusterState>,
}

/// Topic names, in one place for the writers, the docs and the tests.
pub mod topics {
    /// The moving scene: robots, links, clusters (`foxglove.SceneUpdate`).
    pub const SCENE: &str = "/scene";
    /// Obstacles and the goal (`foxglove.SceneUpdate`).
    pub const WORLD: &str = "/scene/world";
    /// `world → <id>` (`foxglove.FrameTransforms`).
    pub const TF: &str = "/tf";
    /// Clusters and assignments.
    pub const CLUSTERS: &str = "/clusters";
    /// Events, one `foxglove.Log` each (`name` = kind, `message` = JSON).
    pub const EVENTS: &str = "/events";

    /// `/robot/<id>/pose`: the true pose (`foxglove.PoseInFrame`).
    pub fn pose(id: &str) -> String {
        format!("/robot/{id}/pose")
    }
    /// `/robot/<id>/measured`: the pose the law used.
    pub fn measured(id: &str) -> String {
        format!("/robot/{id}/measured")
    }
    /// `/robot/<id>/state`: every column of the robot's row.
    pub fn state(id: &str) -> String {
        format!("/robot/{id}/state")
    }
}

/// A channel of the scene: its topic, message encoding and schema.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSpec {
    /// Its id, from 1, in the order [`SceneLog::new`] made them.
    pub id: u16,
    /// The topic (`/scene`, `/robot/uav1/pose`, ...).
    pub topic: String,
    /// `protobuf`.
    pub message_encoding: String,
    /// Schema name (`foxglove.SceneUpdate`, ...).
    pub schema_name: String,
    /// `protobuf`.
    pub schema_encoding: String,
    /// The schema (a serialised `FileDescriptorSet`).
    pub schema: Vec<u8>,
}

impl ChannelSpec {
    fn of<T: Encode>(id: u16, topic: String) -> ChannelSpec {
        let schema = T::get_schema();
        ChannelSpec {
            id,
            topic,
            message_encoding: T::get_message_encoding(),
            schema_name: schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
            schema_encoding: schema
                .as_ref()
                .map(|s| s.encoding.clone())
                .unwrap_or_default(),
            schema: schema.map(|s| s.data.into_owned()).unwrap_or_default(),
        }
    }
}

/// Where a scene goes: an MCAP file, a live view.
pub trait SceneSink {
    /// Takes the scene's channels (once, before any message).
    fn channels(&mut self, channels: &[ChannelSpec]) -> Result<(), String>;
    /// Takes one message of `channel`, logged at `log_time_ns`.
    fn message(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> Result<(), String>;
}

#[derive(Debug)]
struct RobotChannels {
    pose: u16,
    measured: u16,
    state: u16,
}

/// How often `/scene/world` is repeated when nothing in it changed (s).
const WORLD_EVERY_S: f64 = 1.0;

/// The fleet's channels, written to one sink.
#[derive(Debug)]
pub struct SceneLog<S> {
    sink: S,
    agents: Vec<AgentInfo>,
    channels: Vec<ChannelSpec>,
    robots: Vec<RobotChannels>,
    scene: u16,
    world: u16,
    tf: u16,
    clusters: u16,
    events: u16,
    /// Log times are `time_base_ns + t · 10⁹`.
    time_base_ns: u64,
    /// The obstacles and goal last sent, and when.
    last_world: Option<(f64, Vec<ObstacleGeometry>, Option<GoalPoint>)>,
    buf: Vec<u8>,
    /// `/scene` every this many ticks (1: every tick).
    scene_every: u64,
    /// The sink's first error (later messages are not written).
    error: Option<String>,
}

impl<S: SceneSink> SceneLog<S> {
    /// Channels for `agents` (id order), announced to `sink`. Simulations
    /// log at their own time (`time_base_ns` 0, so a file is
    /// reproducible); a live fleet at the Unix time its recording began.
    pub fn new(mut sink: S, agents: &[AgentInfo], time_base_ns: u64) -> Result<Self, String> {
        let mut channels = Vec::new();
        let mut add = |spec: fn(u16, String) -> ChannelSpec, topic: String| -> u16 {
            let id = channels.len() as u16 + 1;
            channels.push(spec(id, topic));
            id
        };
        let scene = add(ChannelSpec::of::<SceneUpdate>, topics::SCENE.into());
        let world = add(ChannelSpec::of::<SceneUpdate>, topics::WORLD.into());
        let tf = add(ChannelSpec::of::<FrameTransforms>, topics::TF.into());
        let clusters = add(ChannelSpec::of::<Clusters>, topics::CLUSTERS.into());
        let events = add(ChannelSpec::of::<Log>, topics::EVENTS.into());
        let robots = agents
            .iter()
            .map(|a| RobotChannels {
                pose: add(ChannelSpec::of::<PoseInFrame>, topics::pose(&a.id)),
                measured: add(ChannelSpec::of::<PoseInFrame>, topics::measured(&a.id)),
                state: add(ChannelSpec::of::<RobotState>, topics::state(&a.id)),
            })
            .collect();
        sink.channels(&channels)?;
        Ok(SceneLog {
            sink,
            agents: agents.to_vec(),
            channels,
            robots,
            scene,
            world,
            tf,
            clusters,
            events,
            time_base_ns,
            last_world: None,
            buf: Vec::with_capacity(4096),
            scene_every: 1,
            error: None,
        })
    }

    /// Writes `/scene` only every `n`-th tick (at least 1). The robots
    /// still move at every tick, locked to `/tf`; their colours, arrows and
    /// the links follow at the lower rate.
    pub fn with_scene_every(mut self, n: u64) -> Self {
        self.scene_every = n.max(1);
        self
    }

    /// The channels, in id order.
    pub fn channels(&self) -> &[ChannelSpec] {
        &self.channels
    }

    /// The agents, in id order.
    pub fn agents(&self) -> &[AgentInfo] {
        &self.agents
    }

    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// The sink's first error, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    /// Ends the log, giving back the sink (and the first error).
    pub fn into_sink(self) -> (S, Option<String>) {
        (self.sink, self.error)
    }

    fn ns(&self, t: f64) -> u64 {
        self.time_base_ns + (t.max(0.0) * 1e9).round() as u64
    }

    fn emit<T: Encode>(&mut self, channel: u16, t_ns: u64, msg: &T) {
        if self.error.is_some() {
            return;
        }
        self.buf.clear();
        if let Err(e) = msg.encode(&mut self.buf) {
            self.error = Some(format!("encoding a message: {e}"));
            return;
        }
        if let Err(e) = self.sink.message(channel, t_ns, &self.buf) {
            self.error = Some(e);
        }
    }

    /// Logs one tick on every channel.
    pub fn tick(&mut self, rec: &TickRecord) {
        let t_ns = self.ns(rec.t);
        for k in 0..self.agents.len() {
            let (a, ch) = (&rec.agents[k], &self.robots[k]);
            let (pose, measured, state_ch) = (ch.pose, ch.measured, ch.state);
            let state = RobotState {
                tick: rec.tick,
                t: rec.t,
                kind: self.agents[k].kind.as_str().to_string(),
                q: (&a.q).into(),
                p: (&a.p).into(),
                mq: (&a.mq).into(),
                mp: (&a.mp).into(),
                grad: (&a.terms.grad).into(),
                cons: (&a.terms.cons).into(),
                int: (&a.terms.int).into(),
                beta: (&a.terms.beta).into(),
                gamma: (&a.terms.gamma).into(),
                delta: (&a.terms.delta).into(),
                total: (&a.terms.total).into(),
                u: (&a.u).into(),
                safe: (&a.safe).into(),
                infeasible: a.infeasible,
                neighbours: a.neighbours.iter().map(|n| n.to_string()).collect(),
            };
            self.emit(pose, t_ns, &convert::pose_in_frame(t_ns, &a.q));
            self.emit(measured, t_ns, &convert::pose_in_frame(t_ns, &a.mq));
            self.emit(state_ch, t_ns, &state);
        }
        let tf = convert::transforms(t_ns, &self.agents, rec);
        self.emit(self.tf, t_ns, &tf);
        if rec.tick.is_multiple_of(self.scene_every) {
            let scene = convert::fleet_update(t_ns, &self.agents, rec);
            self.emit(self.scene, t_ns, &scene);
        }
        if !rec.clusters.is_empty() {
            let clusters = Clusters {
                tick: rec.tick,
                clusters: rec
                    .clusters
                    .iter()
                    .map(|c| ClusterState {
                        ugv: self.agents[c.ugv].id.clone(),
                        members: c
                            .members
                            .iter()
                            .map(|&m| self.agents[m].id.clone())
                            .collect(),
                        has_centre: c.centre.is_some(),
                        centre: c.centre.as_ref().map(Xyz::from).unwrap_or_default(),
                    })
                    .collect(),
            };
            self.emit(self.clusters, t_ns, &clusters);
        }
        // The world part only when it changed, or once a second.
        let due = match &self.last_world {
            None => true,
            Some((at, obstacles, goal)) => {
                *obstacles != rec.obstacles
                    || *goal != rec.goal
                    || rec.t - at >= WORLD_EVERY_S - 1e-9
            }
        };
        if due {
            let world = convert::world_update(t_ns, rec);
            self.emit(self.world, t_ns, &world);
            self.last_world = Some((rec.t, rec.obstacles.clone(), rec.goal));
        }
    }

    /// Logs events, each at its own time, as `foxglove.Log` (`name` the
    /// kind, `message` the `events.jsonl` line).
    pub fn events(&mut self, events: &[Event]) {
        for e in events {
            let t_ns = self.ns(e.t);
            let json = serde_json::to_string(e).unwrap_or_default();
            let kind = serde_json::to_value(&e.kind)
                .ok()
                .and_then(|v| v.get("kind").and_then(|k| k.as_str().map(str::to_string)))
                .unwrap_or_default();
            let level = match kind.as_str() {
                "safety_infeasible" | "dropped" | "battery_low" | "agent_left" | "fault" => {
                    foxglove::messages::log::Level::Warning
                }
                _ => foxglove::messages::log::Level::Info,
            };
            let log = Log {
                timestamp: Some(timestamp(t_ns)),
                level: level as i32,
                message: json,
                name: kind,
                file: String::new(),
                line: 0,
            };
            self.emit(self.events, t_ns, &log);
        }
    }
}
