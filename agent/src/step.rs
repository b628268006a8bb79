//! The one control step every runner (pure simulator, mesh agent, robot)
//! calls: the law, then the output limits, then the frame change.
//!
//! Keeping the limits here rather than in each runner means a simulated
//! robot and a real one receive exactly the same command for the same
//! inputs.
//!
//! Order of operations:
//! 1. Validate every input (NaN/inf, `dt ≤ 0`, limits); on error nothing is
//!    advanced and no command is produced.
//! 2. Sort the neighbours by id (stable order ⇒ deterministic sums); a
//!    repeated id is an error.
//! 3. Law terms ([`crate::law::compute_terms`]).
//! 4. UAV (double integrator): `u = sat(total, max_accel)`,
//!    `v_nom = sat(v_sp + u·dt, max_speed)`; UGV (single integrator):
//!    `v_nom = sat(total, max_speed)`. Saturation scales by norm, keeping
//!    the direction.
//! 5. The safety filter ([`crate::safety`]): `v = filter(v_nom)`, the
//!    nearest setpoint that keeps every robot of the kind and every
//!    obstacle apart (bit for bit `v_nom` when nothing is near or the
//!    filter is off); its correction `v − v_nom` is the step's `safety`
//!    term. Then the geofence; the UAV's stored setpoint is the result, so
//!    the integrator does not wind up against the filter.
//! 6. Body frame: `v_body = R(yaw)ᵀ v_world` (thesis eq. 5.1 gives
//!    `v_world = R(yaw) v_body`); z is unchanged.
//!
//! Geofence: for each axis, a setpoint component is zeroed when it points
//! outwards and one step of it (`q_k + v_k·dt`) would leave `[min_k,
//! max_k]`. A component pointing back into the box is kept, so a robot that
//! is already outside can return. The stored UAV setpoint is the fenced
//! one, so it does not wind up against the fence.

use crate::law::terms::{evaluate, validate, CoreInput};
use crate::law::{
    Formation, Gains, Goal, LawError, LawReport, LawState, Neighbour, Obstacle, OrientationRef,
    Terms, Vec3,
};
use crate::safety::{self, SafetyParams, SafetyReport, SafetyView};
use serde::Serialize;

pub use crate::robot::{Geofence, Limits, RobotKind};

/// Everything the controller carries between steps.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ControllerState {
    /// The law's integral.
    pub law: LawState,
    /// The last world velocity setpoint (UAV: integrated; UGV: last command).
    pub velocity_setpoint: Vec3,
}

/// One step's input.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// This agent's id.
    pub id: &'a str,
    /// Position (m).
    pub q: Vec3,
    /// Velocity (m/s).
    pub p: Vec3,
    /// Yaw (rad), for the body frame.
    pub yaw_rad: f64,
    /// Candidate neighbours, in any order.
    pub neighbours: &'a [Neighbour],
    /// Obstacles.
    pub obstacles: &'a [Obstacle],
    /// Navigation goal.
    pub goal: Option<&'a Goal>,
    /// Orientation reference.
    pub orientation: Option<&'a OrientationRef>,
    /// What the safety filter sees: every robot of this kind the agent
    /// hears (not only the law's neighbours) and the obstacles' velocities.
    pub safety: SafetyView<'a>,
}

/// The velocity setpoint to send, in both frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Command {
    /// World frame (m/s).
    pub world_velocity: Vec3,
    /// Body frame: `R(yaw)ᵀ world` (m/s).
    pub body_velocity: Vec3,
}

/// One step's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepOutput {
    /// The command.
    pub command: Command,
    /// The law's terms (before limits).
    pub terms: Terms,
    /// The command after limits: the saturated acceleration for a UAV, the
    /// saturated and fenced velocity for a UGV.
    pub u: Vec3,
    /// Neighbours used, sorted by id.
    #[serde(serialize_with = "crate::law::shared_id::serialize_all")]
    pub neighbours_used: Vec<std::sync::Arc<str>>,
    /// What the safety filter did (its correction is the `safe` term).
    pub safety: SafetyReport,
}

/// The per-robot controller: gains, formation, limits and state.
#[derive(Clone, Debug)]
pub struct Controller {
    kind: RobotKind,
    gains: Gains,
    formation: Formation,
    limits: Limits,
    safety: SafetyParams,
    state: ControllerState,
}

/// Scales `v` down to norm `max` if longer, keeping its direction.
pub fn saturate(v: Vec3, max: Option<f64>) -> Vec3 {
    match max {
        Some(m) => {
            let n = v.norm();
            if n > m {
                // n > m ≥ 0, so n > 0.
                v * (m / n)
            } else {
                v
            }
        }
        None => v,
    }
}

/// Zeroes each component of `v` that points out of `fence` and would leave
/// it within one step `dt` from `q` (see the module docs).
pub fn apply_geofence(v: Vec3, q: &Vec3, dt: f64, fence: Option<&Geofence>) -> Vec3 {
    let Some(fence) = fence else { return v };
    let mut out = v;
    for k in 0..3 {
        let next = q[k] + v[k] * dt;
        if (v[k] > 0.0 && next > fence.max[k]) || (v[k] < 0.0 && next < fence.min[k]) {
            out[k] = 0.0;
        }
    }
    out
}

/// `R(yaw)ᵀ v`: world frame to body frame about z (inverse of thesis
/// eq. 5.1). Yaw 90° turns world +x into body −y.
pub fn world_to_body(v: &Vec3, yaw_rad: f64) -> Vec3 {
    let (s, c) = yaw_rad.sin_cos();
    Vec3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
}

impl Controller {
    /// A controller with zero state and the safety filter's defaults for
    /// `kind` (on).
    pub fn new(kind: RobotKind, gains: Gains, formation: Formation, limits: Limits) -> Self {
        Controller {
            kind,
            gains,
            formation,
            limits,
            safety: SafetyParams::defaults(kind),
            state: ControllerState::default(),
        }
    }

    /// Replaces the safety filter's settings (`SafetyParams::off` gives
    /// the bare law).
    pub fn with_safety(mut self, safety: SafetyParams) -> Self {
        self.safety = safety;
        self
    }

    /// Replaces the state (resuming a run, or `explain` replaying a
    /// snapshot).
    pub fn with_state(mut self, state: ControllerState) -> Self {
        self.state = state;
        self
    }

    /// One control step (see the module docs). On error the state is not
    /// advanced.
    pub fn step(&mut self, input: &StepInput, dt: f64) -> Result<StepOutput, LawError> {
        self.step_inner(input, dt, None)
    }

    /// [`Controller::step`], also returning the numbers behind the terms.
    /// The report's neighbour list is in id order.
    pub fn step_with_report(
        &mut self,
        input: &StepInput,
        dt: f64,
    ) -> Result<(StepOutput, LawReport), LawError> {
        let mut report = LawReport::default();
        let out = self.step_inner(input, dt, Some(&mut report))?;
        Ok((out, report))
    }

    fn step_inner(
        &mut self,
        input: &StepInput,
        dt: f64,
        report: Option<&mut LawReport>,
    ) -> Result<StepOutput, LawError> {
        let mut neighbours: Vec<&Neighbour> = input.neighbours.iter().collect();
        if !neighbours.is_sorted_by(|a, b| a.id <= b.id) {
            neighbours.sort_by(|a, b| a.id.cmp(&b.id));
        }
        if let Some(w) = neighbours.windows(2).find(|w| w[0].id == w[1].id) {
            return Err(LawError::DuplicateNeighbour {
                id: w[0].id.to_string(),
            });
        }
        let core = CoreInput {
            id: input.id,
            q: input.q,
            p: input.p,
            neighbours: &neighbours,
            obstacles: input.obstacles,
            goal: input.goal,
            orientation: input.orientation,
        };
        validate(&core, &self.state.law, dt)?;
        if !input.yaw_rad.is_finite() {
            return Err(LawError::NonFinite {
                field: "yaw_rad".into(),
            });
        }
        if !self.state.velocity_setpoint.iter().all(|c| c.is_finite()) {
            return Err(LawError::NonFinite {
                field: "state.velocity_setpoint".into(),
            });
        }
        self.limits.validate()?;

        let (terms, integral, neighbours_used) = evaluate(
            &self.gains,
            &self.formation,
            crate::robot::dynamics(self.kind),
            &core,
            self.state.law.integral,
            dt,
            report,
        )?;

        let fence = self.limits.geofence.as_ref();
        let (u, v_nom) = match self.kind {
            RobotKind::Uav => {
                let u = saturate(terms.total, self.limits.max_accel);
                let v = saturate(self.state.velocity_setpoint + u * dt, self.limits.max_speed);
                (u, v)
            }
            RobotKind::Ugv => {
                let v = saturate(terms.total, self.limits.max_speed);
                (v, v)
            }
        };
        let (world, safety) = self.filter_and_fence(input, v_nom, fence, dt);
        let u = match self.kind {
            RobotKind::Uav => u,
            RobotKind::Ugv => world,
        };
        self.state.law.integral = integral;
        self.state.velocity_setpoint = world;
        Ok(StepOutput {
            command: Command {
                world_velocity: world,
                body_velocity: world_to_body(&world, input.yaw_rad),
            },
            terms,
            u,
            neighbours_used,
            safety,
        })
    }

    /// A step that flies `v_nom` (m/s, world frame; a flight phase's
    /// guidance, [`crate::flight`]) instead of the law: the speed limit,
    /// the safety filter, the geofence and the body frame as in
    /// [`Controller::step`]; the law's terms are zero and its state is
    /// kept, the stored setpoint is the result (so the law, once it runs
    /// again, starts from the velocity flown). On error the state is not
    /// advanced.
    ///
    /// `landing`: the geofence's lower z bound does not stop a descent
    /// (a landing robot is going to the floor, below a fence that keeps
    /// flying robots up).
    pub fn guided(
        &mut self,
        input: &StepInput,
        v_nom: Vec3,
        landing: bool,
        dt: f64,
    ) -> Result<StepOutput, LawError> {
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        for (field, ok) in [
            ("q", finite(&input.q)),
            ("p", finite(&input.p)),
            ("yaw_rad", input.yaw_rad.is_finite()),
            ("guidance", finite(&v_nom)),
            ("dt", dt.is_finite() && dt > 0.0),
        ] {
            if !ok {
                return Err(LawError::NonFinite {
                    field: field.into(),
                });
            }
        }
        self.limits.validate()?;
        let lowered = match (landing, &self.limits.geofence) {
            (true, Some(f)) => Some(Geofence {
                min: Vec3::new(f.min.x, f.min.y, f64::NEG_INFINITY),
                max: f.max,
            }),
            _ => None,
        };
        let fence = lowered.as_ref().or(self.limits.geofence.as_ref());
        let v_nom = saturate(v_nom, self.limits.max_speed);
        let (world, safety) = self.filter_and_fence(input, v_nom, fence, dt);
        self.state.velocity_setpoint = world;
        Ok(StepOutput {
            command: Command {
                world_velocity: world,
                body_velocity: world_to_body(&world, input.yaw_rad),
            },
            terms: Terms::default(),
            u: world,
            neighbours_used: Vec::new(),
            safety,
        })
    }

    /// Step 5 of the module docs: the safety filter, then `fence`.
    fn filter_and_fence(
        &self,
        input: &StepInput,
        v_nom: Vec3,
        fence: Option<&Geofence>,
        dt: f64,
    ) -> (Vec3, SafetyReport) {
        let own = safety::Own {
            kind: self.kind,
            q: input.q,
            p: input.p,
            obstacles: input.safety.obstacles.unwrap_or(input.obstacles),
            fence,
            max_speed: self.limits.max_speed,
        };
        let (v, safety) = safety::filter(&self.safety, &own, &input.safety, v_nom);
        (apply_geofence(v, &input.q, dt, fence), safety)
    }

    /// Motors off: the stored setpoint is zero (a robot on the floor, or
    /// on a deck), so a take-off starts from rest.
    pub fn idle(&mut self) {
        self.state.velocity_setpoint = Vec3::zeros();
    }

    /// The state after the last successful step.
    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    /// The robot kind.
    pub fn kind(&self) -> RobotKind {
        self.kind
    }

    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// The formation.
    pub fn formation(&self) -> &Formation {
        &self.formation
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The safety filter's settings.
    pub fn safety(&self) -> &SafetyParams {
        &self.safety
    }
}
