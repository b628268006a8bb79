//! The node's control step: what it hears of the others, the law's inputs
//! built from it, the failsafe's decision, then Telemetry and RobotCmd.

use flockmesh_coordinator::service::Coord;
use flockmesh_schemas::{
    AgentId, FlightPhase, Header, NotReady, Obstacles, RobotState, Shape, Stamp, Telemetry,
};
use std::time::Duration;

use super::{Event, Node, Now, Output};
use crate::coupling;
use crate::flight::{Guidance, Outcome, Surroundings};
use crate::law::{self, Neighbour, Vec3};
use crate::runtime::command::to_robot_cmd;
use crate::runtime::failsafe::Mode;
use crate::runtime::neighbours::PoseSample;
use crate::safety::{Other, SafetyReport, SafetyView};
use crate::step::{RobotKind, StepInput, StepOutput};

/// What this agent hears of the others at one step.
pub(super) struct Heard {
    /// Fresh poses, sorted by id (lockstep: in roster order, which is
    /// sorted).
    pub others: Vec<(String, PoseSample)>,
    /// The age of each one's state (s).
    pub ages: Vec<f64>,
    /// Robots of this kind lost but not yet gone: obstacles for the
    /// safety filter, not neighbours for the law.
    pub lost: Vec<Other>,
}

/// The wire obstacle list as the law takes it (walls normalised).
pub(crate) fn law_obstacles(msg: Option<&Obstacles>) -> Vec<law::Obstacle> {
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

fn micros(d: Duration) -> u32 {
    u32::try_from(d.as_micros()).unwrap_or(u32::MAX)
}

impl Node {
    /// The clock the failsafe reads: realtime, the monotonic time;
    /// lockstep, simulated time at the current tick (a state stamped for
    /// tick k is fresh at tick k however long the machine took).
    pub(super) fn control_clock(&self, now: Now) -> Duration {
        match self.config.timing {
            crate::config::Timing::Realtime => now.mono,
            crate::config::Timing::Lockstep => self.lockstep.time(),
        }
    }

    /// Realtime: the fresh neighbours with the age of their state (since
    /// the sender measured it, when its stamp is plausible, else since it
    /// arrived), and the robots of this kind lost but not yet gone.
    pub(super) fn heard(&self, now: Now) -> Heard {
        let (others, ages) = self
            .table
            .fresh(now.mono)
            .into_iter()
            .map(|(e, arrived)| {
                let sent = match e.pose.stamp {
                    Stamp::UnixNanos(n) if n <= now.unix_nanos => {
                        Duration::from_nanos(now.unix_nanos - n).min(Duration::from_secs(10))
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
            .lost(now.mono)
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

    /// c–d: the controller step on the heard poses, the failsafe
    /// decision, Telemetry then RobotCmd.
    pub(super) fn control_step(
        &mut self,
        tick: u64,
        dt: f64,
        heard: &Heard,
        stamp: Stamp,
        now: Now,
    ) {
        let period = self
            .last_step_at
            .map(|s| now.mono.saturating_sub(s))
            .unwrap_or_default();
        self.last_step_at = Some(now.mono);
        if let Some(t) = self.lockstep.untold_own_state() {
            // Lockstep: the own state of tick t, fresh at tick t.
            let d = self.supervisor.own_state(t);
            self.mode_decision(d);
        }
        let d = self.supervisor.tick(self.control_clock(now));
        self.mode_decision(d);
        let not_ready = self.not_ready(d.mode);
        self.apply_orders(&not_ready);
        let guidance = self.guidance(heard);
        let output = match self.own.clone() {
            Some(state) => self.step_on(&state, dt, heard, guidance),
            None => None,
        };
        // On the floor or a deck the motors are off.
        let mode = match (guidance, d.mode) {
            (Guidance::Idle, Mode::Track) => Mode::Stop,
            (_, m) => m,
        };
        let values = to_robot_cmd(mode, self.config.kind, output.as_ref());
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
            self.event(Event::SafetyInfeasible {
                constraints: safety.constraints,
            });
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
            compute_us: 0,
            dropped_samples: self.drops.total(),
            assignment: self.coord.as_ref().and_then(Coord::applied_ref),
            drops: self.drops.rows(),
            phase: self.phase(),
            battery: self.own.as_ref().and_then(|s| s.battery),
            link: self.own.as_ref().and_then(|s| s.link),
            not_ready,
        };
        self.out.push(Output::Telemetry(Box::new(telemetry)));
        self.command(tick, &values, stamp);
        tracing::trace!(tick, mode = ?values.mode, "step");
    }

    /// Why this robot could not take off now, in failsafe mode `mode`.
    fn not_ready(&self, mode: Mode) -> Vec<NotReady> {
        let state = self.own.as_ref();
        let fresh = state.is_some() && !matches!(mode, Mode::Hold | Mode::Stop);
        match &self.flight {
            Some(f) => f.not_ready(
                fresh,
                state.is_some_and(|s| s.settled),
                state.and_then(|s| s.battery),
                state.and_then(|s| s.link),
            ),
            None => vec![NotReady::NoState],
        }
    }

    /// Applies the orders received since the last step, in order, on the
    /// own state of this step.
    fn apply_orders(&mut self, not_ready: &[NotReady]) {
        let orders = std::mem::take(&mut self.orders);
        let (Some(state), Some(flight)) = (self.own.as_ref(), self.flight.as_mut()) else {
            // No state yet: nothing to take off from; the orders wait.
            self.orders = orders;
            return;
        };
        let q = Vec3::from(state.q);
        let z_range = self
            .config
            .limits
            .geofence
            .as_ref()
            .map(|f| (f.min.z, f.max.z));
        let mut events = Vec::new();
        for order in orders {
            let outcome = flight.order(&order.order, order.force, q, not_ready, z_range);
            self.last_order = Some(order.header.clone());
            match outcome {
                Outcome::Changed(c) => events.push(Event::Phase {
                    from: c.from,
                    to: c.to,
                    why: c.why,
                }),
                Outcome::Ignored => {
                    tracing::debug!(order = order.order.as_str(), phase = ?flight.phase(), "flight order does not apply")
                }
                Outcome::Refused(r) => events.push(Event::FlightRefused {
                    order: order.order.as_str(),
                    reason: r.to_string(),
                }),
            }
        }
        for e in events {
            self.event(e);
        }
    }

    /// The flight phase's guidance for this step (the law, a guided
    /// velocity, or idle), from the own state and what it hears.
    fn guidance(&mut self, heard: &Heard) -> Guidance {
        let (Some(state), Some(flight)) = (self.own.as_ref(), self.flight.as_mut()) else {
            return Guidance::Law;
        };
        let ugvs: Vec<(&str, Vec3)> = heard
            .others
            .iter()
            .filter(|(_, s)| s.kind == RobotKind::Ugv)
            .map(|(id, s)| (id.as_str(), s.q))
            .collect();
        let uavs: Vec<(Vec3, FlightPhase)> = heard
            .others
            .iter()
            .filter(|(_, s)| s.kind == RobotKind::Uav)
            .map(|(_, s)| (s.q, s.phase))
            .collect();
        let (guidance, change) = flight.step(&Surroundings {
            q: Vec3::from(state.q),
            battery: state.battery,
            ugvs: &ugvs,
            uavs: &uavs,
        });
        if let Some(c) = change {
            self.event(Event::Phase {
                from: c.from,
                to: c.to,
                why: c.why,
            });
        }
        guidance
    }

    /// The law's inputs from the own state and the heard poses.
    fn step_on(
        &mut self,
        state: &RobotState,
        dt: f64,
        heard: &Heard,
        guidance: Guidance,
    ) -> Option<StepOutput> {
        if guidance == Guidance::Idle {
            self.controller.idle();
            return None;
        }
        let others = &heard.others;
        // The safety filter's robots: every robot of this kind we hear,
        // and those lost but not yet gone.
        let kind = self.config.kind;
        let q = Vec3::from(state.q);
        // Only robots within the filter's horizon can constrain it (what the
        // pure runner hands it too): a crowd of far-off senders costs
        // nothing per step. The horizon is taken for the oldest state the
        // table keeps, so it is a superset of the pure runner's.
        let max_age_s = heard
            .ages
            .iter()
            .copied()
            .fold(self.table.config().staleness.as_secs_f64(), f64::max);
        let horizon =
            self.controller
                .safety()
                .horizon_m(kind, self.controller.limits().max_speed, max_age_s);
        let safety_others: Vec<Other> = others
            .iter()
            .zip(heard.ages.iter().copied().chain(std::iter::repeat(0.0)))
            .filter(|((_, s), _)| s.kind == kind && (s.q - q).norm() < horizon)
            .map(|((_, s), age_s)| Other {
                q: s.q,
                p: s.p,
                age_s,
                lost: false,
            })
            .chain(
                heard
                    .lost
                    .iter()
                    .copied()
                    .filter(|o| (o.q - q).norm() < horizon),
            )
            .collect();
        let real_obstacles = law_obstacles(self.obstacles.as_ref());
        let velocities: Vec<Vec3> = self
            .obstacles
            .as_ref()
            .map(|o| o.obstacles.iter().map(|o| Vec3::from(o.velocity)).collect())
            .unwrap_or_default();
        let p = Vec3::from(state.p);
        let mut obstacles = real_obstacles.clone();
        let goal = self.goal.as_ref().map(|g| law::Goal {
            q_r: Vec3::from(g.q_r),
            p_r: Vec3::from(g.p_r),
        });
        if let Guidance::Velocity(v) | Guidance::Land(v) = guidance {
            let input = StepInput {
                id: self.config.id.as_str(),
                q,
                p,
                yaw_rad: state.yaw_rad,
                neighbours: &[],
                obstacles: &obstacles,
                goal: None,
                orientation: None,
                safety: SafetyView {
                    others: &safety_others,
                    obstacles: Some(&real_obstacles),
                    obstacle_velocities: &velocities,
                },
            };
            let landing = matches!(guidance, Guidance::Land(_));
            return match self.controller.guided(&input, v, landing, dt) {
                Ok(out) => Some(out),
                Err(e) => {
                    self.step_failed(e.to_string());
                    None
                }
            };
        }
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
                // No members yet: nothing to follow, the robot holds.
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
                let formation = self.controller.formation();
                let neighbours: Vec<Neighbour> = others
                    .iter()
                    .filter(|(id, s)| {
                        s.kind == RobotKind::Uav
                            && s.phase == FlightPhase::Flying
                            && (s.q - q).norm() < r
                            && formation.includes(id.as_str())
                    })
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
                self.step_failed(e.to_string());
                None
            }
        }
    }

    /// Logs a failed step: a new reason at once, the same one at most
    /// once a second, saying how many went unlogged in between.
    fn step_failed(&mut self, reason: String) {
        let now = self.now.mono;
        match &mut self.step_failure {
            Some((last, at, unlogged))
                if *last == reason && now.saturating_sub(*at) < Duration::from_secs(1) =>
            {
                *unlogged += 1;
            }
            slot => {
                let unlogged = slot.as_ref().map_or(0, |(_, _, n)| *n);
                *slot = Some((reason.clone(), now, 0));
                let text = if unlogged > 0 {
                    format!("{reason} ({unlogged} more failed steps since the last line)")
                } else {
                    reason
                };
                self.event(Event::StepFailed(text));
            }
        }
    }
}
