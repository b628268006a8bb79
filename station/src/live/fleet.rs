//! The live fleet as the mission station holds it: per agent of a
//! scenario, the latest pose and telemetry on the mesh, whether its
//! `alive/<id>` token is up, and the assignments the coordinator publishes;
//! a [`TickRecord`] of that state on demand ([`LiveFleet::frame`]) and the
//! events it gave rise to ([`LiveFleet::take_events`]).
//!
//! Pure: the Zenoh shell (`live/mod.rs`) hands in what the mesh said as
//! [`Heard`]; the caller decides when a frame is taken (a recorder every
//! `dt_s`, a view when it redraws). No clock, no IO, so the tests below
//! drive it sample by sample.
//!
//! What a frame holds, field by field, against the run-folder contract
//! (docs/run-folder.md, docs/recording.md):
//! - `q`, `p`: the agent's latest `Pose`. In the field the robot's own
//!   estimate is the only pose there is, so the "true" and the "measured"
//!   state are both that pose (`mq = q`, `mp = p`).
//! - the control terms, `u`, `safe`, `infeasible`, `neighbours`: its latest
//!   `Telemetry` (zero and empty before the first).
//! - `world_velocity` (in memory only, no file has it): zero; the robots'
//!   commands are not listened to.
//! - goal: the fleet's `goal` key (a live sample replaces the goal, a reply
//!   to the start-up `get` only an older one, as the agents do), else the
//!   scenario's goal at that tick.
//! - obstacles: the scenario's geometry at that tick.
//! - clusters: each UGV follows the assignment of the epoch its telemetry
//!   reports (the highest one heard until it reports one); the centre is
//!   the mean of the members' poses in the same frame. Each new assignment
//!   of the highest epoch is a clustering (`cluster_update`), its energies
//!   recomputed from the frame's poses, as the clusterer defines them.
//!
//! An agent is heard once it has sent a pose and, after it, telemetry (an
//! agent reports `ground` before its robot's first state). One that falls
//! silent keeps its last values; its token going gives an `agent_left`
//! event, its return `agent_joined` (the simbridge's roster rules).
//! Telemetry gives `phase` changes (from the first frame on: the phase
//! before it is where the record starts), `safety_infeasible`
//! episodes, the UGVs' `ugv_assignment` and `coordinator` events (the
//! simbridge's watch) and the agents' `dropped` counts; a sample that does
//! not decode is counted here, per topic, and is a `dropped` event of the
//! receiver named at [`LiveFleet::new`].

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

use flockmesh_agent::law::Terms;
use flockmesh_coordinator::election::Epoch;
use flockmesh_coordinator::mission;
use flockmesh_schemas::{Assignment, DropReason, Goal, Pose, Telemetry};
use flockmesh_simbridge::drops::DropWatch;
use flockmesh_simbridge::mesh::roster::Roster;
use flockmesh_simbridge::mesh::watch::CoordWatch;
use flockmesh_simbridge::record::{
    AgentInfo, AgentRecord, ClusterRecord, ClusterUpdateRecord, Event, EventAssignment, EventKind,
    TickRecord,
};
use flockmesh_simbridge::scenario::{AgentKind, GoalPoint, Scenario, Vec3};

/// How many epochs' assignments are kept (the newest): enough for every
/// UGV of a fleet in failover to be matched with the epoch it follows,
/// bounded against a flood of forged terms.
const MAX_EPOCHS: usize = 8;
/// How many ids of senders outside the scenario are kept for the report
/// (all of them are counted).
const MAX_STRANGER_IDS: usize = 16;

/// What the mesh said, as the shell hands it in.
#[derive(Debug, Clone, PartialEq)]
pub enum Heard {
    /// A pose on the key of agent `id` (either pose layout).
    Pose {
        /// The id in the key.
        id: String,
        /// The pose.
        pose: Pose,
    },
    /// Telemetry on the key of agent `id`.
    Telemetry {
        /// The id in the key.
        id: String,
        /// The telemetry.
        telemetry: Box<Telemetry>,
    },
    /// Agent `id`'s `alive/<id>` token came (`up`) or went.
    Alive {
        /// The agent.
        id: String,
        /// Whether the token is there.
        up: bool,
    },
    /// An assignment on `coord/assignment`, or a UGV's reply to the
    /// start-up `get` of it (the one it follows).
    Assignment(Box<Assignment>),
    /// A goal sample: the fleet's goal from now on.
    Goal(Box<Goal>),
    /// A reply to the start-up `get` of the goal: taken only if newer than
    /// the goal held (by stamp, then seq, as the agents choose).
    FetchedGoal(Box<Goal>),
    /// A sample that does not decode, or whose key does not parse, on
    /// `topic` (`pose`, `telemetry`, ...), claiming `sender`.
    Malformed {
        /// The topic.
        topic: &'static str,
        /// The id its key names, if any.
        sender: Option<String>,
    },
}

/// The latest of one agent.
#[derive(Clone, Debug, Default)]
struct Slot {
    pose: Option<Pose>,
    telemetry: Option<Telemetry>,
    /// A telemetry sample came after the first pose: from a control step
    /// with the robot's state (an agent reports before its first state
    /// too, as `ground`).
    heard: bool,
}

/// The live fleet of one scenario (see the module docs).
#[derive(Debug)]
pub struct LiveFleet {
    scenario: Scenario,
    receiver: String,
    agents: Vec<AgentInfo>,
    slots: Vec<Slot>,
    roster: Roster,
    goal: Option<Goal>,
    /// The newest assignment of each of the newest epochs.
    assignments: BTreeMap<Epoch, Assignment>,
    /// A new assignment of the highest epoch arrived since the last frame.
    update_due: bool,
    /// Per UGV (in agent order), the members of the last clustering.
    last_update: Option<Vec<Vec<usize>>>,
    coord: CoordWatch,
    drops: DropWatch,
    malformed: BTreeMap<&'static str, u64>,
    strangers: u64,
    stranger_ids: BTreeSet<String>,
    /// Events not yet given a tick (they get the next frame's).
    pending: Vec<EventKind>,
    /// Events with their tick, not yet taken.
    events: Vec<Event>,
    /// A frame has been taken: phase changes are events from now on.
    framed: bool,
}

fn v3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

fn centroid(points: impl Iterator<Item = Vec3>) -> Option<Vec3> {
    let (sum, n) = points.fold((Vec3::zeros(), 0usize), |(s, n), q| (s + q, n + 1));
    (n > 0).then(|| sum / n as f64)
}

impl LiveFleet {
    /// The fleet of `scenario`, nobody heard yet; `receiver` names this
    /// process in its own `dropped` events (`recorder`, `view`).
    pub fn new(scenario: &Scenario, receiver: &str) -> Self {
        let agents: Vec<AgentInfo> = scenario
            .agents()
            .iter()
            .map(|a| AgentInfo {
                id: a.id.clone(),
                kind: a.kind,
            })
            .collect();
        LiveFleet {
            scenario: scenario.clone(),
            receiver: receiver.to_owned(),
            slots: vec![Slot::default(); agents.len()],
            roster: Roster::new(agents.iter().map(|a| a.id.clone()).collect()),
            agents,
            goal: None,
            assignments: BTreeMap::new(),
            update_due: false,
            last_update: None,
            coord: CoordWatch::default(),
            drops: DropWatch::default(),
            malformed: BTreeMap::new(),
            strangers: 0,
            stranger_ids: BTreeSet::new(),
            pending: Vec::new(),
            events: Vec::new(),
            framed: false,
        }
    }

    /// The scenario's agents, in id order (the order of every frame).
    pub fn agents(&self) -> &[AgentInfo] {
        &self.agents
    }

    fn index(&self, id: &str) -> Option<usize> {
        self.agents.binary_search_by(|a| a.id.as_str().cmp(id)).ok()
    }

    fn stranger(&mut self, id: &str) {
        self.strangers += 1;
        if self.stranger_ids.len() < MAX_STRANGER_IDS {
            self.stranger_ids.insert(id.to_owned());
        }
    }

    /// Takes one thing the mesh said.
    pub fn handle(&mut self, heard: Heard) {
        match heard {
            Heard::Pose { id, pose } => match self.index(&id) {
                Some(i) => self.slots[i].pose = Some(pose),
                None => self.stranger(&id),
            },
            Heard::Telemetry { id, telemetry } => match self.index(&id) {
                Some(i) => self.telemetry(i, *telemetry),
                None => self.stranger(&id),
            },
            Heard::Alive { id, up } => {
                let event = match up {
                    true => self.roster.join(&id),
                    false => self.roster.leave(&id),
                };
                self.pending.extend(event);
            }
            Heard::Assignment(a) => self.assignment(*a),
            Heard::Goal(g) => self.goal = Some(*g),
            Heard::FetchedGoal(g) => {
                let newer = self
                    .goal
                    .as_ref()
                    .is_none_or(|c| mission::rank(&g.header) > mission::rank(&c.header));
                if newer {
                    self.goal = Some(*g);
                }
            }
            Heard::Malformed { topic, sender } => {
                *self.malformed.entry(topic).or_default() += 1;
                // Only a sender of the scenario is named: a flood of
                // made-up ids adds to one row, not to the memory.
                let sender = sender.filter(|s| self.index(s).is_some());
                let events =
                    self.drops
                        .dropped_by(&self.receiver, DropReason::Malformed, sender.as_deref());
                self.pending.extend(events);
            }
        }
    }

    fn telemetry(&mut self, i: usize, t: Telemetry) {
        let id = self.agents[i].id.clone();
        // Before the first frame the phase only sets where the record
        // starts: a change then is the agent's start-up, not the flight.
        if let Some(before) = self.slots[i].telemetry.as_ref().filter(|_| self.framed) {
            if before.phase != t.phase {
                self.pending.push(EventKind::Phase {
                    id: id.clone(),
                    from: before.phase,
                    phase: t.phase,
                });
            }
        }
        let was_infeasible = self.slots[i]
            .telemetry
            .as_ref()
            .is_some_and(|b| b.safety_infeasible);
        if t.safety_infeasible && !was_infeasible {
            self.pending
                .push(EventKind::SafetyInfeasible { agent: id.clone() });
        }
        self.pending.extend(self.coord.observe(&id, &t));
        self.pending.extend(self.drops.observe(&id, &t.drops));
        let slot = &mut self.slots[i];
        slot.heard |= slot.pose.is_some();
        slot.telemetry = Some(t);
    }

    fn assignment(&mut self, a: Assignment) {
        if !self.scenario.has_ugvs() {
            return;
        }
        let epoch = Epoch::new(a.term, a.leader.as_str());
        let new = self
            .assignments
            .get(&epoch)
            .is_none_or(|held| a.header.seq > held.header.seq);
        if !new {
            return;
        }
        let highest = self
            .assignments
            .keys()
            .next_back()
            .is_none_or(|h| epoch >= *h);
        self.assignments.insert(epoch, a);
        while self.assignments.len() > MAX_EPOCHS {
            self.assignments.pop_first();
        }
        self.update_due |= highest;
    }

    /// The agents not heard yet, each with what is missing
    /// (`uav2 (no pose, no telemetry)`); empty once every agent of the
    /// scenario has sent a pose and, after it, a telemetry sample.
    pub fn not_heard(&self) -> Vec<String> {
        self.agents
            .iter()
            .zip(&self.slots)
            .filter_map(|(a, s)| {
                let missing: Vec<&str> = [
                    s.pose.is_none().then_some("no pose"),
                    (!s.heard).then_some("no telemetry"),
                ]
                .into_iter()
                .flatten()
                .collect();
                (!missing.is_empty()).then(|| format!("{} ({})", a.id, missing.join(", ")))
            })
            .collect()
    }

    /// Samples that did not decode, per topic.
    pub fn malformed(&self) -> &BTreeMap<&'static str, u64> {
        &self.malformed
    }

    /// Samples from ids outside the scenario (ignored): how many, and the
    /// first few ids.
    pub fn strangers(&self) -> (u64, &BTreeSet<String>) {
        (self.strangers, &self.stranger_ids)
    }

    /// The fleet as held now, as tick `tick` (at `t = tick·dt_s`). The
    /// events heard since the last frame are given this tick.
    pub fn frame(&mut self, tick: u64) -> TickRecord {
        let t = self.scenario.time_of(tick);
        self.stamp(tick);
        self.framed = true;
        let agents: Vec<AgentRecord> = (0..self.agents.len()).map(|i| self.record_of(i)).collect();
        let goal = match &self.goal {
            Some(g) => Some(GoalPoint {
                q: v3(&g.q_r),
                p: v3(&g.p_r),
            }),
            None => self.scenario.goal().map(|g| g.at_tick(tick).1),
        };
        let obstacles = self
            .scenario
            .obstacles()
            .iter()
            .map(|o| o.geometry_at(tick, t))
            .collect();
        let ugvs: Vec<usize> = (0..self.agents.len())
            .filter(|&i| self.agents[i].kind == AgentKind::Ugv)
            .collect();
        let clusters = ugvs
            .iter()
            .map(|&u| {
                let members = self
                    .followed(u)
                    .map(|a| self.members_of(u, a))
                    .unwrap_or_default();
                ClusterRecord {
                    ugv: u,
                    centre: centroid(members.iter().map(|&m| agents[m].q)),
                    members,
                }
            })
            .collect();
        let cluster_update = self.cluster_update(tick, &ugvs, &agents);
        TickRecord {
            tick,
            t,
            agents,
            goal,
            obstacles,
            clusters,
            cluster_update,
        }
    }

    /// Gives the pending events `tick`.
    fn stamp(&mut self, tick: u64) {
        let t = self.scenario.time_of(tick);
        self.events
            .extend(self.pending.drain(..).map(|kind| Event { t, tick, kind }));
    }

    fn record_of(&self, i: usize) -> AgentRecord {
        let slot = &self.slots[i];
        let spec = &self.scenario.agents()[i];
        let (q, p) = slot
            .pose
            .as_ref()
            .map_or((spec.q, spec.p), |pose| (v3(&pose.q), v3(&pose.p)));
        let mut rec = AgentRecord {
            q,
            p,
            mq: q,
            mp: p,
            terms: Terms::default(),
            u: Vec3::zeros(),
            world_velocity: Vec3::zeros(),
            neighbours: Vec::new(),
            safe: Vec3::zeros(),
            infeasible: false,
        };
        if let Some(t) = &slot.telemetry {
            rec.terms = Terms {
                grad: v3(&t.grad),
                cons: v3(&t.cons),
                int: v3(&t.int),
                beta: v3(&t.beta),
                gamma: v3(&t.gamma),
                delta: v3(&t.delta),
                total: v3(&t.total),
            };
            rec.u = v3(&t.u);
            rec.safe = v3(&t.safe);
            rec.infeasible = t.safety_infeasible;
            rec.neighbours = t
                .neighbours
                .iter()
                .map(|n| Arc::<str>::from(n.as_str()))
                .collect();
        }
        rec
    }

    /// The assignment UGV `u` follows: the epoch its telemetry reports,
    /// else the highest one heard.
    fn followed(&self, u: usize) -> Option<&Assignment> {
        let reported = self.slots[u]
            .telemetry
            .as_ref()
            .and_then(|t| t.assignment.as_ref())
            .and_then(|r| self.assignments.get(&Epoch::new(r.term, r.leader.as_str())));
        reported.or_else(|| self.assignments.values().next_back())
    }

    /// UGV `u`'s members in `a`: UAVs of the scenario, ascending.
    fn members_of(&self, u: usize, a: &Assignment) -> Vec<usize> {
        let ugv = self.agents[u].id.as_str();
        let mut members: Vec<usize> = a
            .clusters
            .iter()
            .filter(|c| c.ugv.as_str() == ugv)
            .flat_map(|c| c.members.iter())
            .filter_map(|m| self.index(m.as_str()))
            .filter(|&m| self.agents[m].kind == AgentKind::Uav)
            .collect();
        members.sort_unstable();
        members.dedup();
        members
    }

    /// A clustering arrived since the last frame: its record, and a
    /// `cluster_reconfigured` event when the UGV → members map changed.
    fn cluster_update(
        &mut self,
        tick: u64,
        ugvs: &[usize],
        agents: &[AgentRecord],
    ) -> Option<ClusterUpdateRecord> {
        if !std::mem::take(&mut self.update_due) {
            return None;
        }
        let latest = self.assignments.values().next_back()?;
        let map: Vec<Vec<usize>> = ugvs.iter().map(|&u| self.members_of(u, latest)).collect();
        // E = Σ_n ‖c_n − q_ugv,n‖, an empty cluster centred on its UGV.
        let energy = |map: &[Vec<usize>]| -> f64 {
            ugvs.iter()
                .zip(map)
                .map(|(&u, members)| {
                    centroid(members.iter().map(|&m| agents[m].q))
                        .map_or(0.0, |c| (c - agents[u].q).norm())
                })
                .sum()
        };
        let first = self.last_update.is_none();
        let e_change = energy(&map);
        let e_maintain = self.last_update.as_deref().map_or(f64::INFINITY, energy);
        let reconfigured = self.last_update.as_ref() != Some(&map);
        if reconfigured {
            let assignments = ugvs
                .iter()
                .zip(&map)
                .map(|(&u, members)| EventAssignment {
                    ugv: self.agents[u].id.clone(),
                    members: members.iter().map(|&m| self.agents[m].id.clone()).collect(),
                })
                .collect();
            self.events.push(Event {
                t: self.scenario.time_of(tick),
                tick,
                kind: EventKind::ClusterReconfigured {
                    first,
                    e_maintain: e_maintain.is_finite().then_some(e_maintain),
                    e_change,
                    assignments,
                },
            });
        }
        self.last_update = Some(map);
        Some(ClusterUpdateRecord {
            reconfigured,
            first,
            e_maintain,
            e_change,
        })
    }

    /// The events with their ticks since the last call, in time order.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The end after `ticks` frames: the events not yet taken, those heard
    /// after the last frame and the final drop counts, at tick `ticks`.
    pub fn finish(&mut self, ticks: u64) -> Vec<Event> {
        let drops = self.drops.finish();
        self.pending.extend(drops);
        self.stamp(ticks);
        self.take_events()
    }
}

#[cfg(test)]
mod tests;
