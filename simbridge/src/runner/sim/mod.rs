//! The lockstep simulation: one call to [`Simulation::step`] is one control
//! tick for the whole fleet.
//!
//! Order within a tick `k` (time `t = k·dt`):
//! 1. events: the goal waypoint in force, moving obstacles' centres;
//! 2. measure: every robot's true state through its own [`NoiseSource`]
//!    (stream = agent index in id order);
//! 3. the neighbour view: the measured states `neighbour_delay_ticks` old
//!    (tick 0 with a delay of 1 uses tick 0's, there being no older);
//! 4. UAV candidates: a [`SpatialGrid`] over the view's UAV positions,
//!    queried at each UAV's own current measurement with radius `r`, so the
//!    candidates are exactly the UAVs the law will keep (the lattice is UAVs
//!    only, DESIGN §4);
//! 5. clustering every `cluster_period_ticks` on the view's positions;
//!    each UGV then sees one virtual α-neighbour, its cluster centre
//!    projected to the UGV's height (the thesis works in the plane), the
//!    other UGVs as spheres and the scenario obstacles;
//! 6. every controller steps in id order on the same instant's inputs;
//! 7. every plant advances by `dt` with its command.
//!
//! Nothing here reads a clock or the file system; the only randomness is
//! seeded from the scenario seed, so a scenario and a seed give the same
//! records bit for bit.

use std::sync::Arc;

use flockmesh_agent::coupling::{self, UgvCoupling, UgvStepInputs};
use flockmesh_agent::flight::{Flight, Guidance, Surroundings};
use flockmesh_agent::law::{Goal, Neighbour, Obstacle, OrientationRef};
use flockmesh_agent::safety::SafetyView;
use flockmesh_agent::step::{Controller, ControllerState, RobotKind, StepInput};
use flockmesh_coordinator::clustering::{
    ClusterConfig, ClusterRule, ClusterUpdate, Clusterer, StableParams,
};
use flockmesh_schemas::{FlightOrder, FlightPhase};

use super::RunError;
use crate::grid::SpatialGrid;
use crate::model::{
    Discretisation, MeasurementNoise, NoiseSource, OmniWheelGeometry, UavModel, UavParams, UgvModel,
};
use crate::record::{
    AgentInfo, AgentRecord, ClusterRecord, ClusterUpdateRecord, Event, EventAssignment, EventKind,
    TickRecord,
};
use crate::scenario::arr;
use crate::scenario::{
    AgentKind, ClusterRuleSpec, GoalPoint, ObstacleGeometry, Scenario, UavModelKind, UgvModelKind,
    UgvSpec, Vec3,
};

mod begin;
mod local;
mod output;

pub use output::AgentOutput;

/// The clustering configuration of `scenario` (`None` without `[ugv]`):
/// the pure runner's clusterer, and in mesh runs every UGV agent's, so an
/// elected UGV computes exactly what the pure runner does.
pub fn cluster_config(scenario: &Scenario) -> Option<ClusterConfig> {
    let spec = scenario.ugv()?;
    Some(ClusterConfig {
        rule: match spec.rule {
            ClusterRuleSpec::Thesis => ClusterRule::Thesis,
            ClusterRuleSpec::Stable {
                restarts,
                margin_m,
                hold_time_s,
            } => ClusterRule::Stable(StableParams {
                restarts,
                margin_m,
                hold_time_s,
            }),
        },
        max_iterations: spec.max_iterations,
        seed: scenario.seed() ^ CLUSTER_SEED_SALT,
    })
}

/// Mixed into the scenario seed for the neighbour-loss draws.
const LOSS_SEED_SALT: u64 = 0x6c6f_7373_7920_6e65; // "lossy ne"

/// Mixed into the scenario seed for the clusterer's RNG, so that its
/// k-means++ draws are not the same stream as any agent's noise.
const CLUSTER_SEED_SALT: u64 = 0x636c_7573_7465_7273; // "clusters"

// Most agents are UAVs, so boxing the large variant would add an
// indirection to the common case to save memory on the rare one.
#[allow(clippy::large_enum_variant)]
enum Plant {
    Uav(UavModel),
    Ugv(UgvModel),
}

impl Plant {
    fn position(&self) -> Vec3 {
        match self {
            Plant::Uav(m) => m.position(),
            Plant::Ugv(m) => m.position(),
        }
    }
    fn velocity(&self) -> Vec3 {
        match self {
            Plant::Uav(m) => m.velocity(),
            Plant::Ugv(m) => m.velocity(),
        }
    }
    fn yaw_rad(&self) -> f64 {
        match self {
            Plant::Uav(m) => m.yaw_rad(),
            Plant::Ugv(m) => m.yaw_rad(),
        }
    }
}

struct SimAgent {
    /// Shared with every neighbour list that holds it.
    id: Arc<str>,
    kind: AgentKind,
    plant: Plant,
    controller: Controller,
    noise: Option<NoiseSource>,
    /// The flight phases (pure runs), from the first measurement on.
    flight: Option<Flight>,
    /// The phase after the last step (every run: what the events compare).
    phase: Option<FlightPhase>,
    /// The simulated battery fraction (`[battery]`, UAVs).
    battery: Option<f64>,
    /// Flight orders due at this tick (pure runs).
    orders: Vec<(FlightOrder, bool)>,
}

/// One tick of the delayed view: every agent's measured `(q, p)` and the
/// phase its pose carried.
type ViewTick = (Vec<(Vec3, Vec3)>, Vec<FlightPhase>);

/// Per-UGV coupling state.
struct UgvState {
    /// Index of the UGV in the agent list.
    agent: usize,
    /// Member agent indices of the current cluster.
    members: Vec<usize>,
    /// Whether the centre was within range at the last tick.
    in_range: bool,
}

/// A running simulation of one scenario. Build it with
/// [`Simulation::new`], call [`Simulation::step`] until
/// [`Simulation::is_finished`], collect the events with
/// [`Simulation::take_events`] and close with [`Simulation::finish`].
pub struct Simulation<'s> {
    scenario: &'s Scenario,
    tick: u64,
    agents: Vec<SimAgent>,
    /// Agent indices of the UAVs, ascending.
    uavs: Vec<usize>,
    ugvs: Vec<UgvState>,
    clusterer: Option<Clusterer>,
    clustered_once: bool,
    /// Measured `(q, p)` of the last `neighbour_delay_ticks` ticks, oldest
    /// first (the delayed view), with the phases the poses carried.
    history: std::collections::VecDeque<ViewTick>,
    /// The mission schedule's next entry.
    mission_next: usize,
    /// A `[[mission]]` goal in force (replaces `[goal]`).
    mission_goal: Option<GoalPoint>,
    /// A `[[mission]]` estop is engaged (pure runs stop every robot).
    estopped: bool,
    /// The view each agent's state last reached the others with (lossy
    /// neighbour updates keep it).
    delivered: Option<Vec<(Vec3, Vec3)>>,
    /// Draws which updates are lost (`neighbour_loss`), id order per tick.
    loss_rng: rand_chacha::ChaCha8Rng,
    /// Per agent, ticks since its view was last refreshed (lossy updates).
    stale_ticks: Vec<u64>,
    /// Per agent, whether its last step found the safety constraints
    /// infeasible (for the `safety_infeasible` event on each new episode).
    infeasible: Vec<bool>,
    goal_index: Option<usize>,
    /// Per obstacle, the number of knots already announced.
    knots_reached: Vec<usize>,
    events: Vec<Event>,
    /// Mesh runs: what the receivers dropped (empty in a pure run).
    drops: crate::drops::DropWatch,
}

impl std::fmt::Debug for Simulation<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("scenario", &self.scenario.name())
            .field("tick", &self.tick)
            .field("agents", &self.agents.len())
            .finish_non_exhaustive()
    }
}

/// The coupling parameters of the scenario's `[ugv]`.
fn coupling_of(spec: &UgvSpec) -> UgvCoupling {
    UgvCoupling {
        d_ugv: spec.d_ugv,
        angle_rad: spec.angle_rad,
        peer_radius: spec.peer_radius,
    }
}

/// One tick's inputs, measured and planned by [`Simulation::begin_tick`]:
/// what every agent's control step reads, and what the record keeps.
#[derive(Clone, Debug)]
pub struct TickPlan {
    /// Tick index.
    pub tick: u64,
    /// Its time (s).
    pub t: f64,
    /// True `(q, p)` per agent, id order.
    pub truth: Vec<(Vec3, Vec3)>,
    /// Measured `(q, p)` per agent (noise applied), id order.
    pub measured: Vec<(Vec3, Vec3)>,
    /// True yaw per agent (rad); yaw is not noised.
    pub yaw_rad: Vec<f64>,
    /// The goal in force.
    pub goal: Option<GoalPoint>,
    /// Every obstacle's geometry, scenario order.
    pub obstacles: Vec<ObstacleGeometry>,
    /// The same as the law takes them.
    pub law_obstacles: Vec<Obstacle>,
    /// One per UGV, id order: its cluster (members, centre of the view).
    pub clusters: Vec<ClusterRecord>,
    /// Set when the clusterer ran at this tick.
    pub cluster_update: Option<ClusterUpdateRecord>,
    /// The neighbour view (measured states `neighbour_delay_ticks` old).
    view: Vec<(Vec3, Vec3)>,
    /// How old each agent's state in the view is (s).
    view_age_s: Vec<f64>,
    /// Each obstacle's velocity (m/s), scenario order.
    pub obstacle_velocities: Vec<Vec3>,
    /// Per UGV: its coupling inputs (`None`: empty cluster, hold).
    ugv_inputs: Vec<Option<UgvStepInputs>>,
    /// Each agent's battery fraction in its state of this tick.
    pub battery: Vec<Option<f64>>,
    /// The phases the view's poses carried (id order).
    view_phase: Vec<FlightPhase>,
    /// Flight orders the schedule gives at this tick (mesh runs publish
    /// them; the pure run applies them).
    pub flight_orders: Vec<crate::scenario::MissionAction>,
    /// `[[mission]]` estop (`Some(true)`) or clear at this tick.
    pub estop: Option<bool>,
}

impl<'s> Simulation<'s> {
    /// Builds every plant, controller and noise source at t = 0.
    pub fn new(scenario: &'s Scenario) -> Result<Self, RunError> {
        let dt = scenario.dt_s();
        let noise = scenario.noise().map(|n| MeasurementNoise {
            mean: n.mean,
            std_dev: n.std_dev,
        });
        let mut agents = Vec::with_capacity(scenario.agents().len());
        let mut uavs = Vec::new();
        let mut ugvs = Vec::new();
        for (index, spec) in scenario.agents().iter().enumerate() {
            let setup = |reason: String| RunError::Setup {
                agent: spec.id.clone(),
                reason,
            };
            let noise = noise
                .map(|n| NoiseSource::for_agent(scenario.seed(), index, n))
                .transpose()
                .map_err(|e| setup(e.to_string()))?;
            let (plant, controller) = match spec.kind {
                AgentKind::Uav => {
                    let params = UavParams {
                        discretisation: match scenario.models().uav {
                            UavModelKind::Zoh => Discretisation::ZeroOrderHold,
                            UavModelKind::Euler => Discretisation::ForwardEuler,
                        },
                        ..UavParams::crazyflie(dt)
                    };
                    let model = UavModel::with_params(params, spec.q, spec.p)
                        .map_err(|e| setup(e.to_string()))?
                        .with_yaw(spec.yaw_rad);
                    uavs.push(index);
                    // The velocity setpoint starts at the initial velocity,
                    // so a UAV that starts moving is not commanded to stop.
                    let controller = Controller::new(
                        RobotKind::Uav,
                        scenario.gains_uav().clone(),
                        scenario.formation().formation.clone(),
                        scenario.limits(AgentKind::Uav).limits(),
                    )
                    .with_safety(scenario.safety(AgentKind::Uav).clone())
                    .with_state(ControllerState {
                        velocity_setpoint: spec.p,
                        ..ControllerState::default()
                    });
                    (Plant::Uav(model), controller)
                }
                AgentKind::Ugv => {
                    let ugv_spec = scenario.ugv().ok_or_else(|| {
                        setup("the fleet has UGVs but the scenario has no [ugv]".into())
                    })?;
                    let model = match scenario.models().ugv {
                        UgvModelKind::Integrator => UgvModel::integrator(spec.q, spec.yaw_rad),
                        UgvModelKind::Omni => {
                            UgvModel::omni_wheel(OmniWheelGeometry::default(), spec.q, spec.yaw_rad)
                        }
                    }
                    .map_err(|e| setup(e.to_string()))?;
                    let formation = coupling::ugv_formation(&spec.id, &coupling_of(ugv_spec))
                        .map_err(|e| setup(e.to_string()))?;
                    let controller = Controller::new(
                        RobotKind::Ugv,
                        scenario.gains_ugv().clone(),
                        formation,
                        scenario.limits(AgentKind::Ugv).limits(),
                    )
                    .with_safety(scenario.safety(AgentKind::Ugv).clone());
                    ugvs.push(UgvState {
                        agent: index,
                        members: Vec::new(),
                        in_range: true,
                    });
                    (Plant::Ugv(model), controller)
                }
            };
            agents.push(SimAgent {
                id: spec.id.as_str().into(),
                kind: spec.kind,
                plant,
                controller,
                noise,
                flight: None,
                phase: None,
                battery: spec.battery,
                orders: Vec::new(),
            });
        }
        let clusterer = match ugvs.is_empty() {
            false => cluster_config(scenario).map(Clusterer::new),
            true => None,
        };
        let events = vec![Event {
            tick: 0,
            t: 0.0,
            kind: EventKind::RunStarted {
                name: scenario.name().to_string(),
                seed: scenario.seed(),
                agents: agents.len(),
                ticks: scenario.ticks(),
                dt_s: dt,
            },
        }];
        Ok(Simulation {
            scenario,
            tick: 0,
            agents,
            uavs,
            ugvs,
            clusterer,
            clustered_once: false,
            history: std::collections::VecDeque::new(),
            mission_next: 0,
            mission_goal: None,
            estopped: false,
            delivered: None,
            loss_rng: rand::SeedableRng::seed_from_u64(scenario.seed() ^ LOSS_SEED_SALT),
            stale_ticks: vec![0; scenario.agents().len()],
            infeasible: vec![false; scenario.agents().len()],
            goal_index: None,
            knots_reached: vec![1; scenario.obstacles().len()],
            drops: Default::default(),
            events,
        })
    }

    /// The agents in id order.
    pub fn agent_infos(&self) -> Vec<AgentInfo> {
        self.agents
            .iter()
            .map(|a| AgentInfo {
                id: a.id.to_string(),
                kind: a.kind,
            })
            .collect()
    }

    /// The next tick to simulate.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Whether every tick of the scenario has been simulated.
    pub fn is_finished(&self) -> bool {
        self.tick >= self.scenario.ticks()
    }

    /// Events since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Mesh runs: agent `by`'s telemetry reported these drop counts.
    pub fn observe_drops(&mut self, by: &str, rows: &[flockmesh_schemas::DropCount]) {
        for kind in self.drops.observe(by, rows) {
            self.push_external_event(kind);
        }
    }

    /// Mesh runs: the simbridge dropped a sample claiming `sender`.
    pub fn own_drop(&mut self, reason: flockmesh_schemas::DropReason, sender: Option<&str>) {
        for kind in self.drops.own(reason, sender) {
            self.push_external_event(kind);
        }
    }

    /// Ends the run: the final drop counts, the `run_finished` event and
    /// any events not yet taken.
    pub fn finish(mut self) -> Vec<Event> {
        for kind in self.drops.finish() {
            self.push_external_event(kind);
        }
        let ticks = self.tick;
        self.events.push(Event {
            tick: ticks,
            t: self.scenario.time_of(ticks),
            kind: EventKind::RunFinished { ticks },
        });
        self.events
    }

    fn push_event(&mut self, t: f64, kind: EventKind) {
        self.events.push(Event {
            tick: self.tick,
            t,
            kind,
        });
    }

    /// Simulates one tick (see the module docs) with the local controllers
    /// and returns its record: [`Simulation::begin_tick`],
    /// [`Simulation::local_outputs`], [`Simulation::end_tick`].
    /// Stepping past the end keeps going (the horizon is the caller's).
    /// After an error the simulation is left mid-tick: do not step it again.
    pub fn step(&mut self) -> Result<TickRecord, RunError> {
        let plan = self.begin_tick()?;
        let outputs = self.local_outputs(&plan)?;
        Ok(self.end_tick(plan, outputs))
    }

    /// Step 7 of a tick: every plant advances by `dt` with its output's
    /// world velocity (`outputs` in id order, one per agent; a missing one
    /// counts as [`AgentOutput::hold`]); returns the tick's record.
    pub fn end_tick(&mut self, plan: TickPlan, outputs: Vec<AgentOutput>) -> TickRecord {
        let dt = self.scenario.dt_s();
        let mut outputs = outputs.into_iter();
        let mut records = Vec::with_capacity(self.agents.len());
        let mut infeasible_events = Vec::new();
        let drain = self.scenario.battery().map(|b| dt / b.uav_endurance_s);
        // The phases this tick's poses carried (before its step): what the
        // delayed view of a later tick sees (kept only with a delay).
        let delay = self.scenario.neighbour_delay_ticks();
        let phases_before: Vec<FlightPhase> = match delay {
            0 => Vec::new(),
            _ => self
                .agents
                .iter()
                .map(|a| a.phase.unwrap_or(FlightPhase::Flying))
                .collect(),
        };
        let low = self.scenario.battery().map(|b| b.low_fraction);
        for (i, agent) in self.agents.iter_mut().enumerate() {
            let out = outputs.next().unwrap_or_else(AgentOutput::hold);
            if out.infeasible && !self.infeasible[i] {
                infeasible_events.push(EventKind::SafetyInfeasible {
                    agent: agent.id.to_string(),
                });
            }
            if let (Some(phase), Some(before)) = (out.phase, agent.phase) {
                if phase != before {
                    infeasible_events.push(EventKind::Phase {
                        id: agent.id.to_string(),
                        from: before,
                        phase,
                    });
                }
            }
            if out.phase.is_some() {
                agent.phase = out.phase;
            }
            agent.orders.clear();
            if let (Some(b), Some(drain), Some(low)) = (agent.battery.as_mut(), drain, low) {
                if !out.stopped {
                    let was = *b;
                    *b = (*b - drain).max(0.0);
                    if was >= low && *b < low {
                        infeasible_events.push(EventKind::BatteryLow {
                            id: agent.id.to_string(),
                            fraction: *b,
                        });
                    }
                }
            }
            self.infeasible[i] = out.infeasible;
            match &mut agent.plant {
                Plant::Uav(m) => m.step(out.world_velocity),
                Plant::Ugv(m) => m.step(out.world_velocity, dt),
            }
            let (q, p) = plan.truth[i];
            let (mq, mp) = plan.measured[i];
            records.push(AgentRecord {
                q,
                p,
                mq,
                mp,
                terms: out.terms,
                u: out.u,
                world_velocity: out.world_velocity,
                neighbours: out.neighbours,
                safe: out.safe,
                infeasible: out.infeasible,
            });
        }
        for kind in infeasible_events {
            self.push_event(plan.t, kind);
        }
        if delay > 0 {
            self.history.push_back((plan.measured, phases_before));
            while self.history.len() > delay {
                self.history.pop_front();
            }
        }
        self.tick += 1;
        TickRecord {
            tick: plan.tick,
            t: plan.t,
            agents: records,
            goal: plan.goal,
            obstacles: plan.obstacles,
            clusters: plan.clusters,
            cluster_update: plan.cluster_update,
        }
    }

    /// Pushes an event of the current tick (faults, roster changes: the
    /// mesh runner's events) into the run's event list.
    pub fn push_external_event(&mut self, kind: EventKind) {
        let t = self.scenario.time_of(self.tick);
        self.push_event(t, kind);
    }

    fn apply_cluster_update(&mut self, update: &ClusterUpdate) {
        for u in &mut self.ugvs {
            let id = &self.agents[u.agent].id;
            u.members = update
                .assignments
                .iter()
                .find(|a| *a.ugv == **id)
                .map(|a| {
                    a.members
                        .iter()
                        .filter_map(|m| {
                            self.agents
                                .binary_search_by(|x| (*x.id).cmp(m.as_str()))
                                .ok()
                        })
                        .collect()
                })
                .unwrap_or_default();
        }
    }
}

fn fail_setup(agent: &str) -> RunError {
    RunError::Setup {
        agent: agent.to_string(),
        reason: "the fleet has UGVs but the scenario has no [ugv]".into(),
    }
}
