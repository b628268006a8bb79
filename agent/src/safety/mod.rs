//! The safety layer: a minimally invasive filter between the control law
//! and the output limits, in every runner (it lives in [`crate::step`]).
//!
//! Why: the thesis's law (and any nominal law) lets robots collide — its
//! repulsion vanishes at contact and its collision-freedom needs an energy
//! bound that the integral term, delay and merging groups break
//! (docs/safety.md has the measurements). The filter keeps every pair of
//! robots of a kind and every robot and obstacle apart *whatever the law
//! asks*, changing the command as little as it can.
//!
//! # Method: a reciprocal control barrier function on the braking point
//!
//! The decision variable is the velocity setpoint `v` the robot is sent
//! (for a UAV the law's acceleration integrated into a setpoint; for a UGV
//! the law's velocity). The robot does not move at `v` at once: the
//! Crazyflie's identified velocity loop `k/(s² + a₁s + a₀)` lags it. For a
//! loop of that kind the point
//!
//! ```text
//! z = q + τ·p        τ = a₁/a₀   (0.22 s for the Crazyflie; 0 for a UGV)
//! ```
//!
//! is where the robot comes to rest if the setpoint is set to zero now
//! (the area under the loop's step error is exactly `a₁/a₀`), and to first
//! order `ż = v`: the setpoint drives the braking point like a single
//! integrator. The filter puts its barriers on `z`, so a robot that is
//! already flying fast towards another is braked *before* its setpoint
//! would have reached it; `margin_m` covers what the first-order view
//! leaves out (the loop's overshoot, measurement noise).
//!
//! For each robot `j` of the same kind that this robot hears (or has lost
//! only recently: [`Other::lost`]), with
//! `h = ‖E(zᵢ − zⱼ)‖ − D − margin − s̄·ageⱼ` (`E` squeezes the vertical axis
//! by `vertical_factor`, so a UAV's body is an ellipsoid taller than wide,
//! for downwash; `s̄` bounds how far `j` may have moved since its state was
//! measured), the constraint is
//!
//! ```text
//! ∇h·v ≥ −(κ/2)·h
//! ```
//!
//! Both robots run it, each taking half of the responsibility (Wang, Ames,
//! Egerstedt 2017's reciprocal barrier certificates), so together
//! `ḣ ≥ −κh`: `h` never falls below zero. The age term is a band of
//! uncertainty, not a body: a robot inside it (the band grew while the
//! state aged) keeps `∇h·v ≥ 0` — it may not close in but is not shoved
//! out; only a breach of the certain part (`D + margin`) is repaired at
//! the barrier's rate. A robot not heard for longer
//! than the staleness bound may no longer see this one: it stays an
//! obstacle at its last position, with the margin it had when it was
//! lost, and this robot takes all of the responsibility (`∇h·v ≥ −κh`)
//! until the bound for "gone" passes. Obstacles do not cooperate: a
//! sphere (with its velocity `w`) gives `∇h·v ≥ −κh + ∇h·w`, a wall and
//! each face of the geofence `∇h·v ≥ −κh`. Constraints that the speed
//! limit already implies are dropped; the rest form a 3-variable QP
//! solved exactly ([`qp`]).
//!
//! When no command meets every constraint the robot brakes (`v = 0`, a
//! UAV hovers) and the step says so ([`SafetyReport::infeasible`]). A
//! head-on pair whose nominal commands point straight at each other would
//! brake to a standstill and stay there; the filter then adds a sideways
//! component to the nominal (to the right of the line between them, as
//! seen by each), so the two pass each other: a deterministic tie-break.

pub mod qp;

use serde::{Deserialize, Serialize};

use crate::law::{LawError, Obstacle, Vec3};
use crate::robot::{Geofence, RobotKind};
use qp::HalfSpace;

/// The Crazyflie's braking lag `a₁/a₀` of its identified x loop (s).
pub const CRAZYFLIE_LAG_S: f64 = 7.488 / 33.97;

/// `[safety]` as written in a scenario or an agent file; every key
/// optional.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// The filter on (`true`, the default) or off (the bare law).
    pub enabled: Option<bool>,
    /// Least distance between the centres of two robots of a kind (m);
    /// for UAVs the horizontal one. Default 0.15.
    pub separation_m: Option<f64>,
    /// UAVs: the vertical separation is this many times `separation_m`
    /// (downwash). Default 2.
    pub vertical_factor: Option<f64>,
    /// Least distance from a robot's centre to an obstacle's surface or a
    /// geofence face (m). Default 0.1.
    pub obstacle_margin_m: Option<f64>,
    /// Extra distance on every barrier for what the model leaves out (m).
    /// Default 0.05.
    pub margin_m: Option<f64>,
    /// Barrier gain κ (1/s): how fast a barrier may be approached.
    /// Default 3.
    pub gain: Option<f64>,
    /// Braking lag τ (s). Default: the Crazyflie's 0.22 for a UAV, 0 for
    /// a UGV.
    pub lag_s: Option<f64>,
    /// Speed bound of other robots (m/s) for the margin that grows with
    /// the age of their state. Default 1.
    pub neighbour_speed_m_s: Option<f64>,
}

/// The validated filter settings.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct SafetyParams {
    /// On or off.
    pub enabled: bool,
    /// Least centre distance (m).
    pub separation_m: f64,
    /// Vertical separation factor (UAVs).
    pub vertical_factor: f64,
    /// Least centre-to-surface distance to obstacles (m).
    pub obstacle_margin_m: f64,
    /// Extra distance on every barrier (m).
    pub margin_m: f64,
    /// κ (1/s).
    pub gain: f64,
    /// τ (s).
    pub lag_s: f64,
    /// Other robots' speed bound (m/s).
    pub neighbour_speed_m_s: f64,
}

impl SafetyConfig {
    /// Fills the defaults for `kind` and validates; errors name the key
    /// under `table` (e.g. `safety`).
    pub fn resolve(&self, kind: RobotKind, table: &str) -> Result<SafetyParams, LawError> {
        let p = SafetyParams {
            enabled: self.enabled.unwrap_or(true),
            separation_m: self.separation_m.unwrap_or(0.15),
            vertical_factor: self.vertical_factor.unwrap_or(2.0),
            obstacle_margin_m: self.obstacle_margin_m.unwrap_or(0.1),
            margin_m: self.margin_m.unwrap_or(0.05),
            gain: self.gain.unwrap_or(3.0),
            lag_s: self.lag_s.unwrap_or(match kind {
                RobotKind::Uav => CRAZYFLIE_LAG_S,
                RobotKind::Ugv => 0.0,
            }),
            neighbour_speed_m_s: self.neighbour_speed_m_s.unwrap_or(1.0),
        };
        p.validate(table)?;
        Ok(p)
    }
}

impl SafetyParams {
    /// The defaults for `kind`.
    pub fn defaults(kind: RobotKind) -> Self {
        SafetyConfig::default()
            .resolve(kind, "safety")
            .expect("the defaults are valid")
    }

    /// The same settings as a `[safety]` table with every key written
    /// (what the launcher puts in an agent's file).
    pub fn to_config(&self) -> SafetyConfig {
        SafetyConfig {
            enabled: Some(self.enabled),
            separation_m: Some(self.separation_m),
            vertical_factor: Some(self.vertical_factor),
            obstacle_margin_m: Some(self.obstacle_margin_m),
            margin_m: Some(self.margin_m),
            gain: Some(self.gain),
            lag_s: Some(self.lag_s),
            neighbour_speed_m_s: Some(self.neighbour_speed_m_s),
        }
    }

    /// The bare law: the filter off.
    pub fn off(kind: RobotKind) -> Self {
        SafetyParams {
            enabled: false,
            ..Self::defaults(kind)
        }
    }

    /// How far (m, centre to centre) another robot of `kind` can be and
    /// still give a constraint the speed limit does not already imply,
    /// when its state is at most `max_age_s` old; infinite without a speed
    /// limit. Runners use it to choose whom to hand the filter.
    pub fn horizon_m(&self, kind: RobotKind, max_speed: Option<f64>, max_age_s: f64) -> f64 {
        let Some(s) = max_speed else {
            return f64::INFINITY;
        };
        if !self.enabled {
            return 0.0;
        }
        let barrier = self.separation_m
            + self.margin_m
            + self.neighbour_speed_m_s * max_age_s.max(0.0)
            + 2.0 * s / self.gain;
        let stretch = match kind {
            RobotKind::Uav => self.vertical_factor,
            RobotKind::Ugv => 1.0,
        };
        // Braking points lead the centres by τ·|p| each; a measured speed
        // may overshoot the limit (the loop's overshoot, noise): allow 1.5×.
        (barrier * stretch + 2.0 * self.lag_s * 1.5 * s.max(self.neighbour_speed_m_s)) * 1.05
    }

    /// Checks every value; errors name `<table>.<key>` and the value.
    pub fn validate(&self, table: &str) -> Result<(), LawError> {
        let checks: [(&str, f64, f64, &'static str); 7] = [
            ("separation_m", self.separation_m, 0.0, "must be > 0"),
            ("vertical_factor", self.vertical_factor, 1.0, "must be >= 1"),
            (
                "obstacle_margin_m",
                self.obstacle_margin_m,
                0.0,
                "must be >= 0",
            ),
            ("margin_m", self.margin_m, 0.0, "must be >= 0"),
            ("gain", self.gain, 0.0, "must be > 0"),
            ("lag_s", self.lag_s, 0.0, "must be >= 0"),
            (
                "neighbour_speed_m_s",
                self.neighbour_speed_m_s,
                0.0,
                "must be >= 0",
            ),
        ];
        for (key, value, low, requirement) in checks {
            let field = format!("{table}.{key}");
            if !value.is_finite() {
                return Err(LawError::NonFinite { field });
            }
            let strict = requirement.contains("> 0");
            if value < low || (strict && value <= low) {
                return Err(LawError::Invalid {
                    field,
                    value,
                    requirement,
                });
            }
        }
        Ok(())
    }
}

/// Another robot of the same kind, as this one last heard it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Other {
    /// Position (m).
    pub q: Vec3,
    /// Velocity (m/s).
    pub p: Vec3,
    /// How old that state is (s): the tick delay in lockstep and pure
    /// runs, now minus the sender's stamp on a robot.
    pub age_s: f64,
    /// Not heard for longer than the staleness bound, or its agent left
    /// the mesh: a robot that may no longer run a filter that sees this
    /// one. It is kept as an obstacle at its last position `q` (`p` is not
    /// used to predict it) and this robot takes all of the responsibility;
    /// `age_s` is then the age at which it was lost (the runner caps it at
    /// the staleness bound, so the margin stops growing).
    pub lost: bool,
}

/// What the filter sees besides the own state: the other robots of this
/// robot's kind, and the obstacles' velocities (parallel to the step's
/// obstacles; missing entries are static).
#[derive(Clone, Copy, Debug, Default)]
pub struct SafetyView<'a> {
    /// Robots of the same kind that this robot hears.
    pub others: &'a [Other],
    /// The physical obstacles, when the step's obstacle list holds more
    /// (a UGV's law treats the other UGVs as spheres; the filter keeps
    /// them apart as robots). `None`: the step's obstacles.
    pub obstacles: Option<&'a [Obstacle]>,
    /// Velocity of each obstacle of the step (m/s).
    pub obstacle_velocities: &'a [Vec3],
}

/// What the filter did in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SafetyReport {
    /// `v_safe − v_nominal` (m/s): the filter's term.
    pub correction: Vec3,
    /// The correction is not zero.
    pub active: bool,
    /// No command met every constraint: the robot brakes.
    pub infeasible: bool,
    /// Constraints the QP kept (after dropping those the speed limit
    /// implies).
    pub constraints: u32,
    /// The smallest barrier value `h` over the kept constraints (m); `None`
    /// when none was kept.
    pub min_barrier_m: Option<f64>,
}

/// Everything the filter needs about the own robot.
#[derive(Clone, Copy, Debug)]
pub struct Own<'a> {
    /// The kind (the body shape).
    pub kind: RobotKind,
    /// Position (m).
    pub q: Vec3,
    /// Velocity (m/s).
    pub p: Vec3,
    /// Obstacles of the step.
    pub obstacles: &'a [Obstacle],
    /// The geofence.
    pub fence: Option<&'a Geofence>,
    /// The speed limit (m/s), if any.
    pub max_speed: Option<f64>,
}

/// The filtered setpoint and the report. With the filter off, or when the
/// nominal command already meets every constraint, the nominal is returned
/// bit for bit.
pub fn filter(
    params: &SafetyParams,
    own: &Own,
    view: &SafetyView,
    v_nom: Vec3,
) -> (Vec3, SafetyReport) {
    if !params.enabled {
        return (v_nom, SafetyReport::default());
    }
    let (cons, min_h, lead) = constraints(params, own, view);
    let mut report = SafetyReport {
        constraints: u32::try_from(cons.len()).unwrap_or(u32::MAX),
        min_barrier_m: min_h,
        ..SafetyReport::default()
    };
    // A nominal already at the speed limit is not rescaled by rounding.
    let within_speed = |v: Vec3| match own.max_speed {
        Some(s) if v.norm() > s * (1.0 + 1e-12) => v * (s / v.norm()),
        _ => v,
    };
    let meets = |v: &Vec3| cons.iter().all(|c| c.slack(v) >= -1e-9);
    let solve = |nominal: Vec3| qp::project(nominal, &cons).map(within_speed).filter(&meets);
    let mut v = solve(v_nom);
    // Tie-break: braked to (nearly) nothing by a neighbour straight ahead.
    if let (Some(sol), Some(n)) = (v, lead) {
        let speed = v_nom.norm();
        if speed > 0.05 && sol.norm() < 0.2 * speed && v_nom.dot(&n) < -0.9 * speed {
            let side = if n.x.abs() + n.y.abs() > 1e-6 {
                Vec3::z().cross(&n)
            } else {
                Vec3::x().cross(&n)
            };
            let side = side.normalize();
            if let Some(alt) = solve(v_nom + side * (0.5 * speed)) {
                if alt.norm() > sol.norm() {
                    v = Some(alt);
                }
            }
        }
    }
    let v = match v {
        Some(v) => v,
        None => {
            report.infeasible = true;
            Vec3::zeros()
        }
    };
    report.correction = v - v_nom;
    report.active = v != v_nom;
    (v, report)
}

/// The kept constraints, the smallest barrier value, and the gradient of
/// the most pressing robot barrier (for the tie-break).
fn constraints(
    params: &SafetyParams,
    own: &Own,
    view: &SafetyView,
) -> (Vec<HalfSpace>, Option<f64>, Option<Vec3>) {
    let kappa = params.gain;
    let tau = params.lag_s;
    let z = own.q + own.p * tau;
    let squeeze = match own.kind {
        RobotKind::Uav => 1.0 / params.vertical_factor,
        RobotKind::Ugv => 1.0,
    };
    let scale = Vec3::new(1.0, 1.0, squeeze);
    let mut cons = Vec::new();
    let mut min_h: Option<f64> = None;
    let mut lead: Option<(f64, Vec3)> = None;
    // A constraint `a·v ≥ b` with ‖a‖ ≤ 1 is implied by the speed limit
    // when b ≤ −‖a‖·max_speed: the whole ball of allowed speeds meets it.
    let mut keep = |a: Vec3, b: f64, h: f64| {
        min_h = Some(min_h.map_or(h, |m: f64| m.min(h)));
        if let Some(s) = own.max_speed {
            if b <= -a.norm() * s * (1.0 + 1e-9) {
                return;
            }
        }
        cons.push(HalfSpace { a, b });
    };
    for o in view.others {
        // A heard robot is predicted forward over the age of its state
        // (then braked like this one); a lost one stays where it was.
        let zj = if o.lost {
            o.q
        } else {
            o.q + o.p * (o.age_s.max(0.0) + tau)
        };
        let d = (z - zj).component_mul(&scale);
        let dist = d.norm();
        // The certain part of the barrier (the bodies and the model's
        // margin) and the uncertain band on top (where the neighbour may
        // have moved since its state was measured).
        let h_sure = dist - params.separation_m - params.margin_m;
        let h = h_sure - params.neighbour_speed_m_s * o.age_s.max(0.0);
        // ∇‖E Δ‖ = E·(EΔ)/‖EΔ‖; coincident braking points: push along x.
        let grad = if dist > 1e-9 {
            d.component_mul(&scale) / dist
        } else {
            Vec3::x()
        };
        // Reciprocal: half the responsibility each; a lost robot none.
        let share = if o.lost { 1.0 } else { 0.5 };
        // Outside the band the barrier is approached at the usual rate.
        // Inside it (the band grew while the state aged, or the robot was
        // lost) the robot may not close in, but is not shoved out either:
        // a state half a second old would otherwise kick a lattice at its
        // spacing apart on every dropout. Only a breach of the certain
        // part is repaired actively.
        let b = if h_sure < 0.0 {
            -share * kappa * h_sure
        } else {
            (-share * kappa * h).min(0.0)
        };
        if lead.is_none_or(|(best, _)| b > best) {
            lead = Some((b, grad));
        }
        keep(grad, b, h);
    }
    let clear = params.obstacle_margin_m + params.margin_m;
    for (k, obstacle) in own.obstacles.iter().enumerate() {
        match obstacle {
            Obstacle::Sphere { centre, radius } => {
                let w = view
                    .obstacle_velocities
                    .get(k)
                    .copied()
                    .unwrap_or_else(Vec3::zeros);
                let d = z - centre;
                let dist = d.norm();
                let grad = if dist > 1e-9 { d / dist } else { Vec3::z() };
                let h = dist - radius - clear;
                keep(grad, -kappa * h + grad.dot(&w), h);
            }
            Obstacle::Wall { point, normal } => {
                // The side the robot is on now.
                let side = if normal.dot(&(own.q - point)) >= 0.0 {
                    *normal
                } else {
                    -*normal
                };
                let h = side.dot(&(z - point)) - clear;
                keep(side, -kappa * h, h);
            }
        }
    }
    if let Some(fence) = own.fence {
        // A UGV drives in the plane: the fence's z faces are not its to
        // keep. The faces are a boundary, not a body: no margin.
        let axes = match own.kind {
            RobotKind::Uav => 3,
            RobotKind::Ugv => 2,
        };
        for k in 0..axes {
            let axis = Vec3::ith(k, 1.0);
            let inside_max = fence.max[k] - z[k];
            keep(-axis, -kappa * inside_max, inside_max);
            let inside_min = z[k] - fence.min[k];
            keep(axis, -kappa * inside_min, inside_min);
        }
    }
    (cons, min_h, lead.map(|(_, g)| g))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uav(q: Vec3, p: Vec3) -> Own<'static> {
        Own {
            kind: RobotKind::Uav,
            q,
            p,
            obstacles: &[],
            fence: None,
            max_speed: Some(1.0),
        }
    }

    /// A robot at rest at `q`, its state `age_s` old.
    fn still(q: [f64; 3], age_s: f64) -> Other {
        Other {
            q: Vec3::from(q),
            p: Vec3::zeros(),
            age_s,
            lost: false,
        }
    }

    /// The default filter of `own`'s kind among `others`, nominal `v_nom`.
    fn among(own: &Own, others: &[Other], v_nom: [f64; 3]) -> (Vec3, SafetyReport) {
        let view = SafetyView {
            others,
            obstacles: None,
            obstacle_velocities: &[],
        };
        filter(
            &SafetyParams::defaults(own.kind),
            own,
            &view,
            Vec3::from(v_nom),
        )
    }

    const AT_1M: [f64; 3] = [0.0, 0.0, 1.0];

    #[test]
    fn far_from_everything_the_nominal_passes_bit_for_bit() {
        let v_nom = [0.31, -0.2, 0.05];
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        let (v, r) = among(&own, &[still([3.0, 0.0, 1.0], 0.0)], v_nom);
        assert_eq!(v, Vec3::from(v_nom));
        assert!(!r.active && !r.infeasible);
        assert_eq!(r.constraints, 0, "the speed limit implies the far barrier");
    }

    #[test]
    fn a_close_approach_is_slowed_to_the_barrier_rate() {
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        let (v, r) = among(&own, &[still([0.4, 0.0, 1.0], 0.0)], [1.0, 0.0, 0.0]);
        let h: f64 = 0.4 - 0.15 - 0.05;
        // ∇h = (−1, 0, 0): −v_x ≥ −(κ/2) h.
        assert!((v.x - 0.5 * 3.0 * h).abs() < 1e-9, "{v:?}");
        assert!(r.active && !r.infeasible);
        assert!((r.correction.x - (v.x - 1.0)).abs() < 1e-12);
    }

    #[test]
    fn the_lag_brakes_a_fast_robot_earlier() {
        let other = [still([0.6, 0.0, 1.0], 0.0)];
        let slow = among(
            &uav(Vec3::from(AT_1M), Vec3::zeros()),
            &other,
            [1.0, 0.0, 0.0],
        );
        let moving = Vec3::new(1.0, 0.0, 0.0);
        let fast = among(&uav(Vec3::from(AT_1M), moving), &other, [1.0, 0.0, 0.0]);
        assert!(fast.0.x < slow.0.x, "{fast:?} vs {slow:?}");
    }

    #[test]
    fn stale_neighbours_widen_the_margin() {
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        let at = |age_s| {
            among(&own, &[still([0.5, 0.0, 1.0], age_s)], [1.0, 0.0, 0.0])
                .0
                .x
        };
        assert!(at(0.2) < at(0.0));
    }

    /// Two UAVs flying side by side along y while one sinks onto the
    /// other: a neighbour seen 0.2 s ago sits behind where it is now, so
    /// flying forward looks like flying away from it. Predicted over its
    /// age it is below, where it is, and the descent is what gets braked.
    #[test]
    fn old_states_are_predicted_forward_so_the_right_motion_is_braked() {
        let own = uav(Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.8, -0.4));
        let below = Other {
            q: Vec3::new(0.0, -0.16, 0.55),
            p: Vec3::new(0.0, 0.8, 0.0),
            age_s: 0.2,
            lost: false,
        };
        let nominal = [0.0, 0.8, -0.4];
        let (v, r) = among(&own, &[below], nominal);
        assert!(r.active, "{r:?}");
        assert!(v.z > -0.4 + 0.1, "the descent is not braked: {v:?}");
    }

    #[test]
    fn a_lost_robot_is_an_obstacle_at_its_last_position_with_all_the_responsibility() {
        // 0.5 m ahead, flying towards us at 1 m/s when it was last heard.
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        let towards = Other {
            q: Vec3::new(0.5, 0.0, 1.0),
            p: Vec3::new(-1.0, 0.0, 0.0),
            age_s: 0.0,
            lost: false,
        };
        let heard = among(&own, &[towards], [1.0, 0.0, 0.0]).0.x;
        let lost = among(
            &own,
            &[Other {
                lost: true,
                ..towards
            }],
            [1.0, 0.0, 0.0],
        )
        .0
        .x;
        // Not predicted forward (its braking point is its position): the
        // barrier value is larger, but the whole of it is ours.
        let h = 0.5 - 0.15 - 0.05;
        assert!((lost - 3.0 * h).abs() < 1e-9, "lost {lost}");
        let h_heard = 0.5 - CRAZYFLIE_LAG_S - 0.15 - 0.05;
        assert!((heard - 1.5 * h_heard).abs() < 1e-9, "heard {heard}");
    }

    #[test]
    fn inside_the_uncertain_band_a_robot_holds_and_is_not_shoved() {
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        // 0.45 m away, 0.5 s old: the band (0.5 m) covers this robot, the
        // certain part (0.45 − 0.15 − 0.05) holds.
        let old = [still([0.45, 0.0, 1.0], 0.5)];
        let (towards, r) = among(&own, &old, [0.5, 0.0, 0.0]);
        assert!(r.active);
        assert!(towards.x.abs() < 1e-9, "closed in or shoved: {towards:?}");
        let (idle, _) = among(&own, &old, [0.0, 0.0, 0.0]);
        assert_eq!(idle, Vec3::zeros(), "shoved out of the band");
        let (away, _) = among(&own, &old, [-0.3, 0.0, 0.0]);
        assert!(
            (away.x + 0.3).abs() < 1e-12,
            "moving away is free: {away:?}"
        );
        // A breach of the certain part is repaired.
        let (out, _) = among(&own, &[still([0.15, 0.0, 1.0], 0.0)], [0.0; 3]);
        assert!(out.x < -0.05, "a breach is not repaired: {out:?}");
    }

    #[test]
    fn contradicting_barriers_brake_and_say_so() {
        // Squeezed between two robots closer than the separation.
        let others = [still([0.1, 0.0, 0.0], 0.0), still([-0.1, 0.0, 0.0], 0.0)];
        let own = Own {
            kind: RobotKind::Ugv,
            q: Vec3::zeros(),
            p: Vec3::zeros(),
            obstacles: &[],
            fence: None,
            max_speed: Some(0.5),
        };
        let (v, r) = among(&own, &others, [0.3, 0.0, 0.0]);
        assert_eq!(v, Vec3::zeros());
        assert!(r.infeasible);
    }

    #[test]
    fn head_on_pairs_step_aside_instead_of_freezing() {
        let own = uav(Vec3::from(AT_1M), Vec3::zeros());
        let (v, r) = among(&own, &[still([0.3, 0.0, 1.0], 0.0)], [0.8, 0.0, 0.0]);
        assert!(r.active);
        assert!(v.y.abs() > 0.1, "no sideways step: {v:?}");
    }

    #[test]
    fn bad_values_name_the_key() {
        let e = SafetyConfig {
            separation_m: Some(-1.0),
            ..SafetyConfig::default()
        }
        .resolve(RobotKind::Uav, "safety")
        .unwrap_err();
        assert_eq!(e.to_string(), "safety.separation_m = -1: must be > 0");
        let e = SafetyConfig {
            gain: Some(f64::NAN),
            ..SafetyConfig::default()
        }
        .resolve(RobotKind::Uav, "safety")
        .unwrap_err();
        assert!(e.to_string().contains("safety.gain"), "{e}");
    }
}
