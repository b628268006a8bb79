//! The UAV (Crazyflie) model: the identified closed velocity loop per axis,
//! with position integrating velocity.
//!
//! # What is modelled
//!
//! Thesis §4.2.1 identified the Crazyflie's on-board velocity controller plus
//! airframe, per axis, as a second-order transfer function from the velocity
//! reference `q̇_r` to the velocity `q̇` (eq. 4.28–4.29):
//!
//! ```text
//! x: 33.62 / (s² + 7.488 s + 33.97)      y: 34.83 / (s² + 7.25 s + 35.04)
//! ```
//!
//! The thesis flew in 2D and identified no z loop; this model uses the x loop
//! for z as well (the Crazyflie's x and y loops are nearly identical, and the
//! z loop only matters for keeping altitude in these scenarios). The axes are
//! decoupled, as the thesis assumed.
//!
//! The input is a **world-frame** velocity reference. The agent Euler-integrates
//! its acceleration command into that reference (in `flockmesh-agent`, not
//! here) and also rotates it into the body frame for the real Crazyflie's hover
//! setpoint (thesis eq. 5.1); the real firmware rotates it back with the same
//! yaw, so a world-frame input is equivalent. Yaw is held constant unless a
//! yaw rate is commanded ([`UavModel::step_with_yaw_rate`]); the yaw-rate loop
//! was not identified, so the commanded rate is applied ideally.
//!
//! # Discretisation, and why zero-order hold
//!
//! Per axis, with `G(s) = k / (s² + a1 s + a0)`, the state is
//! `x = [q, v, v̇]` (position, velocity, velocity rate) and
//!
//! ```text
//! ẋ = A x + B u,   A = [0 1 0; 0 0 1; 0 -a0 -a1],   B = [0; 0; k]
//! ```
//!
//! i.e. the companion form of the loop augmented with the position
//! integrator. The agent changes the reference once per control tick and holds
//! it in between, so the input really is piecewise constant: a zero-order hold
//! (ZOH) is the *exact* discretisation of this plant, not an approximation.
//! It is computed once, from the matrix exponential of the augmented matrix
//!
//! ```text
//! exp([A B; 0 0]·dt) = [Ad Bd; 0 1],   x[k+1] = Ad x[k] + Bd u[k]
//! ```
//!
//! (Van Loan's construction; `nalgebra`'s Padé `exp`). Because the position is
//! part of the state, the position update is exact too: the samples equal the
//! continuous-time response at every sample instant, for any `dt`.
//!
//! The thesis instead integrated with first-order forward Euler
//! (`x[k+1] = x[k] + dt (A x[k] + B u[k])`). At 50 Hz its per-step error is
//! `O((ωn dt)²)` with `ωn ≈ 5.8 rad/s`, which visibly distorts the overshoot
//! and settling of the loop, and it becomes unstable for
//! `dt ≥ a1/a0 ≈ 0.22 s`. [`Discretisation::ForwardEuler`] is kept to
//! reproduce the thesis's simulation exactly; ZOH is the default.

use nalgebra::{Matrix3, Matrix4, Vector3};
use serde::{Deserialize, Serialize};

use super::{require_finite, require_positive, wrap_angle, ModelError, Vec3};

/// A second-order closed velocity loop `k / (s² + a1 s + a0)` of one axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityLoop {
    /// Numerator gain `k` (1/s²).
    pub k: f64,
    /// Coefficient of `s` in the denominator, `a1 = 2 ζ ωn` (1/s).
    pub a1: f64,
    /// Constant coefficient of the denominator, `a0 = ωn²` (1/s²).
    pub a0: f64,
}

impl VelocityLoop {
    /// The Crazyflie's identified x-axis loop (thesis eq. 4.28).
    pub const CRAZYFLIE_X: Self = Self {
        k: 33.62,
        a1: 7.488,
        a0: 33.97,
    };
    /// The Crazyflie's identified y-axis loop (thesis eq. 4.29).
    pub const CRAZYFLIE_Y: Self = Self {
        k: 34.83,
        a1: 7.25,
        a0: 35.04,
    };
    /// The z-axis loop: not identified in the thesis (it flew in 2D), so the
    /// x loop is reused.
    pub const CRAZYFLIE_Z: Self = Self::CRAZYFLIE_X;

    /// Steady-state gain `k / a0` (velocity per unit reference).
    pub fn dc_gain(&self) -> f64 {
        self.k / self.a0
    }

    /// Undamped natural frequency `ωn = √a0` (rad/s).
    pub fn natural_frequency(&self) -> f64 {
        self.a0.sqrt()
    }

    /// Damping ratio `ζ = a1 / (2 ωn)`.
    pub fn damping_ratio(&self) -> f64 {
        self.a1 / (2.0 * self.natural_frequency())
    }

    /// Continuous-time state matrices `(A, B)` of the loop augmented with the
    /// position integrator, state `[q, v, v̇]`.
    pub fn continuous_matrices(&self) -> (Matrix3<f64>, Vector3<f64>) {
        #[rustfmt::skip]
        let a = Matrix3::new(
            0.0, 1.0, 0.0,
            0.0, 0.0, 1.0,
            0.0, -self.a0, -self.a1,
        );
        (a, Vector3::new(0.0, 0.0, self.k))
    }

    /// Checks every coefficient is finite and the loop is stable
    /// (`a1 > 0`, `a0 > 0`) with `k > 0`. `fields` names `k`, `a1`, `a0`.
    fn validate(&self, fields: [&'static str; 3]) -> Result<(), ModelError> {
        require_positive(fields[0], self.k)?;
        require_positive(fields[1], self.a1)?;
        require_positive(fields[2], self.a0)?;
        Ok(())
    }
}

/// How the continuous model is turned into a discrete update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretisation {
    /// Exact under a piecewise-constant input (the default; see module docs).
    #[default]
    ZeroOrderHold,
    /// First-order forward Euler, as the thesis's Matlab simulation did.
    ForwardEuler,
}

/// Everything that defines a [`UavModel`] except its initial state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavParams {
    /// Step length in seconds (the control period; 0.02 s = 50 Hz).
    pub dt: f64,
    /// Discretisation method.
    #[serde(default)]
    pub discretisation: Discretisation,
    /// x-axis velocity loop.
    #[serde(default = "default_loop_x")]
    pub loop_x: VelocityLoop,
    /// y-axis velocity loop.
    #[serde(default = "default_loop_y")]
    pub loop_y: VelocityLoop,
    /// z-axis velocity loop (defaults to the x loop; see module docs).
    #[serde(default = "default_loop_z")]
    pub loop_z: VelocityLoop,
}

fn default_loop_x() -> VelocityLoop {
    VelocityLoop::CRAZYFLIE_X
}
fn default_loop_y() -> VelocityLoop {
    VelocityLoop::CRAZYFLIE_Y
}
fn default_loop_z() -> VelocityLoop {
    VelocityLoop::CRAZYFLIE_Z
}

impl UavParams {
    /// The thesis's Crazyflie loops at step `dt`, discretised with ZOH.
    pub fn crazyflie(dt: f64) -> Self {
        Self {
            dt,
            discretisation: Discretisation::ZeroOrderHold,
            loop_x: VelocityLoop::CRAZYFLIE_X,
            loop_y: VelocityLoop::CRAZYFLIE_Y,
            loop_z: VelocityLoop::CRAZYFLIE_Z,
        }
    }

    /// The loops of the three axes, in x, y, z order.
    pub fn loops(&self) -> [VelocityLoop; 3] {
        [self.loop_x, self.loop_y, self.loop_z]
    }

    /// Validates every field; errors name the field and the value.
    pub fn validate(&self) -> Result<(), ModelError> {
        require_positive("uav.dt", self.dt)?;
        self.loop_x
            .validate(["uav.loop_x.k", "uav.loop_x.a1", "uav.loop_x.a0"])?;
        self.loop_y
            .validate(["uav.loop_y.k", "uav.loop_y.a1", "uav.loop_y.a0"])?;
        self.loop_z
            .validate(["uav.loop_z.k", "uav.loop_z.a1", "uav.loop_z.a0"])?;
        if self.discretisation == Discretisation::ForwardEuler {
            for (l, axis) in self.loops().iter().zip(AXES) {
                if !euler_is_stable(l, self.dt) {
                    return Err(ModelError::UnstableEuler { dt: self.dt, axis });
                }
            }
        }
        Ok(())
    }
}

impl Default for UavParams {
    /// The Crazyflie at the thesis's 50 Hz control rate.
    fn default() -> Self {
        Self::crazyflie(0.02)
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Jury test on the forward-Euler characteristic polynomial of the velocity
/// loop, `z² + (a1 dt − 2) z + (1 − a1 dt + a0 dt²)`: both roots strictly
/// inside the unit circle. (The position integrator's pole at 1 is the
/// plant's own and is the same under either method.)
fn euler_is_stable(l: &VelocityLoop, dt: f64) -> bool {
    let c1 = l.a1 * dt - 2.0;
    let c0 = 1.0 - l.a1 * dt + l.a0 * dt * dt;
    c0.abs() < 1.0 && 1.0 + c1 + c0 > 0.0 && 1.0 - c1 + c0 > 0.0
}

/// Discrete update of one axis: `x[k+1] = ad x[k] + bd u[k]`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AxisUpdate {
    ad: Matrix3<f64>,
    bd: Vector3<f64>,
}

impl AxisUpdate {
    fn new(l: &VelocityLoop, dt: f64, method: Discretisation) -> Self {
        let (a, b) = l.continuous_matrices();
        match method {
            Discretisation::ZeroOrderHold => {
                // Van Loan: exp([A B; 0 0] dt) = [Ad Bd; 0 1].
                let mut m = Matrix4::<f64>::zeros();
                m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(a * dt));
                m.fixed_view_mut::<3, 1>(0, 3).copy_from(&(b * dt));
                let e = m.exp();
                Self {
                    ad: e.fixed_view::<3, 3>(0, 0).into_owned(),
                    bd: e.fixed_view::<3, 1>(0, 3).into_owned(),
                }
            }
            Discretisation::ForwardEuler => Self {
                ad: Matrix3::identity() + a * dt,
                bd: b * dt,
            },
        }
    }
}

/// A simulated Crazyflie: per-axis identified velocity loop, discretised
/// (ZOH by default), position integrating velocity, yaw integrating the
/// commanded yaw rate.
#[derive(Clone, Debug, PartialEq)]
pub struct UavModel {
    params: UavParams,
    updates: [AxisUpdate; 3],
    /// Per axis `[q, v, v̇]`.
    states: [Vector3<f64>; 3],
    yaw_rad: f64,
    reference: Vec3,
    rejected_commands: u64,
}

impl UavModel {
    /// A Crazyflie model at step `dt` (ZOH), starting at position `q0` with
    /// velocity `p0`, level yaw and zero velocity rate.
    ///
    /// # Panics
    ///
    /// If `dt` is not finite and positive, or `q0`/`p0` are not finite. Use
    /// [`UavModel::try_new`] or [`UavModel::with_params`] for unvalidated
    /// input.
    pub fn new(dt: f64, q0: Vec3, p0: Vec3) -> Self {
        match Self::try_new(dt, q0, p0) {
            Ok(model) => model,
            Err(e) => panic!("UavModel::new: {e}"),
        }
    }

    /// Like [`UavModel::new`], but returns an error instead of panicking.
    pub fn try_new(dt: f64, q0: Vec3, p0: Vec3) -> Result<Self, ModelError> {
        Self::with_params(UavParams::crazyflie(dt), q0, p0)
    }

    /// A model with explicit parameters, starting at `q0` with velocity `p0`.
    pub fn with_params(params: UavParams, q0: Vec3, p0: Vec3) -> Result<Self, ModelError> {
        params.validate()?;
        for i in 0..3 {
            require_finite("uav.q0", q0[i])?;
            require_finite("uav.p0", p0[i])?;
        }
        let loops = params.loops();
        let updates =
            [0, 1, 2].map(|i| AxisUpdate::new(&loops[i], params.dt, params.discretisation));
        let states = [0, 1, 2].map(|i| Vector3::new(q0[i], p0[i], 0.0));
        Ok(Self {
            params,
            updates,
            states,
            yaw_rad: 0.0,
            reference: Vec3::zeros(),
            rejected_commands: 0,
        })
    }

    /// Sets the initial yaw (wrapped into `(-π, π]`); non-finite is ignored.
    #[must_use]
    pub fn with_yaw(mut self, yaw_rad: f64) -> Self {
        if yaw_rad.is_finite() {
            self.yaw_rad = wrap_angle(yaw_rad);
        }
        self
    }

    /// Advances one step of `dt` with the world-frame velocity reference held
    /// constant over the step; yaw is held.
    ///
    /// A non-finite reference component is replaced by 0 (the model brakes
    /// towards hover on that axis, as a safety layer would) and counted in
    /// [`UavModel::rejected_commands`]; the state never becomes NaN.
    pub fn step(&mut self, world_velocity_ref: Vec3) {
        self.step_with_yaw_rate(world_velocity_ref, 0.0);
    }

    /// Like [`UavModel::step`], also integrating a commanded yaw rate (rad/s),
    /// as a hover setpoint carries one. The yaw-rate loop is ideal (not
    /// identified in the thesis). A non-finite rate is treated as 0 and
    /// counted.
    pub fn step_with_yaw_rate(&mut self, world_velocity_ref: Vec3, yaw_rate_rad_s: f64) {
        let mut rejected = false;
        let reference = world_velocity_ref.map(|c| {
            if c.is_finite() {
                c
            } else {
                rejected = true;
                0.0
            }
        });
        let yaw_rate = if yaw_rate_rad_s.is_finite() {
            yaw_rate_rad_s
        } else {
            rejected = true;
            0.0
        };
        if rejected {
            self.rejected_commands += 1;
        }
        for ((state, update), u) in self
            .states
            .iter_mut()
            .zip(&self.updates)
            .zip(reference.iter())
        {
            *state = update.ad * *state + update.bd * *u;
        }
        self.yaw_rad = wrap_angle(self.yaw_rad + yaw_rate * self.params.dt);
        self.reference = reference;
    }

    /// World-frame position (m).
    pub fn position(&self) -> Vec3 {
        Vec3::from_fn(|i, _| self.states[i][0])
    }

    /// World-frame velocity (m/s).
    pub fn velocity(&self) -> Vec3 {
        Vec3::from_fn(|i, _| self.states[i][1])
    }

    /// World-frame rate of change of velocity (m/s²): the loop's internal
    /// state, i.e. the UAV's acceleration.
    pub fn acceleration(&self) -> Vec3 {
        Vec3::from_fn(|i, _| self.states[i][2])
    }

    /// Yaw in `(-π, π]` (rad).
    pub fn yaw_rad(&self) -> f64 {
        self.yaw_rad
    }

    /// The velocity reference applied in the last step (after rejecting
    /// non-finite components).
    pub fn reference(&self) -> Vec3 {
        self.reference
    }

    /// Step length (s).
    pub fn dt(&self) -> f64 {
        self.params.dt
    }

    /// The parameters this model was built with.
    pub fn params(&self) -> &UavParams {
        &self.params
    }

    /// How many steps had a non-finite reference or yaw rate.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_commands
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Continuous-time response of `k/(s²+a1 s+a0)` from rest to a step of
    /// size `u` at t = 0 (underdamped): returns (position, velocity).
    /// Velocity: `g u [1 − e^{−σt}(cos ωd t + σ/ωd sin ωd t)]`; position is its
    /// integral, `g u [t − 2ζ/ωn + e^{−σt}((2ζ/ωn) cos ωd t + (2ζ²−1)/ωd sin ωd t)]`.
    fn continuous_step(l: &VelocityLoop, u: f64, t: f64) -> (f64, f64) {
        let wn = l.natural_frequency();
        let zeta = l.damping_ratio();
        let sigma = zeta * wn;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let g = l.dc_gain() * u;
        let e = (-sigma * t).exp();
        let (s, c) = (wd * t).sin_cos();
        let v = g * (1.0 - e * (c + sigma / wd * s));
        let q = g
            * (t - 2.0 * zeta / wn
                + e * (2.0 * zeta / wn * c + (2.0 * zeta * zeta - 1.0) / wd * s));
        (q, v)
    }

    fn axis_vec(axis: usize, value: f64) -> Vec3 {
        let mut v = Vec3::zeros();
        v[axis] = value;
        v
    }

    fn loop_of(axis: usize) -> VelocityLoop {
        UavParams::default().loops()[axis]
    }

    /// ZOH is exact for a step input: every sample equals the continuous
    /// response at the sample instant. Tolerance 1e-9 (the Padé exponential
    /// is accurate to ~1e-15 relative; 500 steps accumulate a few 1e-13).
    #[test]
    fn zoh_samples_equal_continuous_step_response() {
        let dt = 0.02;
        for axis in 0..3 {
            let l = loop_of(axis);
            let mut m = UavModel::new(dt, Vec3::zeros(), Vec3::zeros());
            for k in 1..=500 {
                m.step(axis_vec(axis, 1.0));
                let (q, v) = continuous_step(&l, 1.0, k as f64 * dt);
                assert!(
                    (m.velocity()[axis] - v).abs() < 1e-9,
                    "axis {axis} step {k}: v {} vs {v}",
                    m.velocity()[axis]
                );
                assert!(
                    (m.position()[axis] - q).abs() < 1e-9,
                    "axis {axis} step {k}: q {} vs {q}",
                    m.position()[axis]
                );
                // The other axes stay at rest (decoupled).
                for other in (0..3).filter(|&o| o != axis) {
                    assert_eq!(m.velocity()[other], 0.0);
                    assert_eq!(m.position()[other], 0.0);
                }
            }
        }
    }

    /// Steady state = k/a0 to 1e-6 after 10 s (envelope e^{−σ·10} ≈ 1e-16).
    #[test]
    fn step_response_steady_state_is_dc_gain() {
        let mut m = UavModel::new(0.02, Vec3::zeros(), Vec3::zeros());
        for _ in 0..500 {
            m.step(Vec3::new(1.0, 1.0, 1.0));
        }
        let v = m.velocity();
        assert!((v.x - 33.62 / 33.97).abs() < 1e-6, "x: {}", v.x);
        assert!((v.y - 34.83 / 35.04).abs() < 1e-6, "y: {}", v.y);
        assert!((v.z - 33.62 / 33.97).abs() < 1e-6, "z: {}", v.z);
    }

    /// Overshoot equals exp(−ζπ/√(1−ζ²)). The step is chosen so that the peak
    /// time π/ωd is exactly sample 200, so the sampled peak is the continuous
    /// peak (tolerance 1e-9 relative to the steady state).
    #[test]
    fn overshoot_matches_analytic_second_order_value() {
        for axis in 0..2 {
            let l = loop_of(axis);
            let wn = (l.a0).sqrt();
            let zeta = l.a1 / (2.0 * wn);
            let wd = wn * (1.0 - zeta * zeta).sqrt();
            let tp = PI / wd;
            let dt = tp / 200.0;
            let mut m = UavModel::new(dt, Vec3::zeros(), Vec3::zeros());
            let mut peak: f64 = 0.0;
            let mut peak_index = 0;
            for k in 1..=1000 {
                m.step(axis_vec(axis, 1.0));
                if m.velocity()[axis] > peak {
                    peak = m.velocity()[axis];
                    peak_index = k;
                }
            }
            let gain = l.k / l.a0;
            let overshoot = (peak - gain) / gain;
            let expected = (-zeta * PI / (1.0 - zeta * zeta).sqrt()).exp();
            assert_eq!(peak_index, 200, "axis {axis}");
            assert!(
                (overshoot - expected).abs() < 1e-9,
                "axis {axis}: overshoot {overshoot} vs {expected}"
            );
        }
        // Hand-worked value for x: ζ = 7.488/(2√33.97) = 0.64237, overshoot 7.18 %.
        let l = VelocityLoop::CRAZYFLIE_X;
        let z = l.damping_ratio();
        assert!((z - 0.642_37).abs() < 1e-5);
        assert!(((-z * PI / (1.0 - z * z).sqrt()).exp() - 0.0718).abs() < 1e-4);
    }

    /// The 2 % settling time of the sampled model equals the true continuous
    /// settling time (found by bisection on the analytic response) to within
    /// one step, and lies below the envelope bound −ln(0.02√(1−ζ²))/(ζωn).
    #[test]
    fn settling_time_matches_analytic_second_order_value() {
        let dt = 0.001;
        for axis in 0..2 {
            let l = loop_of(axis);
            let gain = l.dc_gain();
            let outside = |t: f64| (continuous_step(&l, 1.0, t).1 - gain).abs() > 0.02 * gain;
            // Last crossing of the 2 % band: scan the continuous response finely,
            // then bisect the last outside→inside transition.
            let mut last_outside = 0.0;
            let mut t = 0.0;
            while t < 5.0 {
                if outside(t) {
                    last_outside = t;
                }
                t += 1e-4;
            }
            let (mut lo, mut hi) = (last_outside, last_outside + 1e-4);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if outside(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let ts_true = hi;

            let mut m = UavModel::new(dt, Vec3::zeros(), Vec3::zeros());
            let mut ts_sampled = 0.0;
            for k in 1..=5000 {
                m.step(axis_vec(axis, 1.0));
                if (m.velocity()[axis] - gain).abs() > 0.02 * gain {
                    ts_sampled = k as f64 * dt;
                }
            }
            assert!(
                (ts_sampled - ts_true).abs() <= dt,
                "axis {axis}: sampled {ts_sampled} vs true {ts_true}"
            );
            let zeta = l.damping_ratio();
            let envelope =
                -(0.02 * (1.0 - zeta * zeta).sqrt()).ln() / (zeta * l.natural_frequency());
            assert!(ts_true <= envelope, "axis {axis}: {ts_true} > {envelope}");
            // Plausibility: about 1 s for the Crazyflie loops.
            assert!((0.5..1.5).contains(&ts_true), "axis {axis}: {ts_true}");
        }
    }

    /// A constant reference for a long time: the position slope is the
    /// steady-state gain times the reference, and the position lags the ideal
    /// ramp by exactly the loop's velocity lag 2ζ/ωn (the ramp response's
    /// asymptote).
    #[test]
    fn position_integrates_velocity() {
        let dt = 0.02;
        let reference = Vec3::new(0.5, -0.3, 0.2);
        let mut m = UavModel::new(dt, Vec3::new(1.0, 2.0, 3.0), Vec3::zeros());
        let steps = 1000;
        let mut previous = m.position();
        for _ in 0..steps {
            previous = m.position();
            m.step(reference);
        }
        let t = steps as f64 * dt;
        let slope = (m.position() - previous) / dt;
        for (axis, l) in UavParams::default().loops().iter().enumerate() {
            let gain = l.dc_gain();
            assert!((slope[axis] - gain * reference[axis]).abs() < 1e-9);
            let expected = [1.0, 2.0, 3.0][axis]
                + gain * reference[axis] * (t - 2.0 * l.damping_ratio() / l.natural_frequency());
            assert!(
                (m.position()[axis] - expected).abs() < 1e-9,
                "axis {axis}: {} vs {expected}",
                m.position()[axis]
            );
        }
    }

    /// Forward Euler (the thesis's method) is reproducible but measurably off
    /// the exact response at 50 Hz, which is why ZOH is the default.
    #[test]
    fn forward_euler_differs_from_exact_response() {
        let dt = 0.02;
        let params = UavParams {
            discretisation: Discretisation::ForwardEuler,
            ..UavParams::crazyflie(dt)
        };
        let mut m = UavModel::with_params(params, Vec3::zeros(), Vec3::zeros()).unwrap();
        let l = VelocityLoop::CRAZYFLIE_X;
        let mut max_err: f64 = 0.0;
        for k in 1..=100 {
            m.step(Vec3::new(1.0, 0.0, 0.0));
            max_err =
                max_err.max((m.velocity().x - continuous_step(&l, 1.0, k as f64 * dt).1).abs());
        }
        // First Euler step: v̇ = k·dt, v = 0; second: v = k dt² = 0.01345.
        assert!(max_err > 1e-2, "max error {max_err}");
        // Both methods converge to the same steady state.
        for _ in 0..1000 {
            m.step(Vec3::new(1.0, 0.0, 0.0));
        }
        assert!((m.velocity().x - l.dc_gain()).abs() < 1e-9);
    }

    #[test]
    fn forward_euler_first_steps_are_hand_computable() {
        let dt = 0.02;
        let params = UavParams {
            discretisation: Discretisation::ForwardEuler,
            ..UavParams::crazyflie(dt)
        };
        let mut m = UavModel::with_params(params, Vec3::zeros(), Vec3::zeros()).unwrap();
        m.step(Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(m.velocity().x, 0.0);
        assert!((m.acceleration().x - 33.62 * dt).abs() < 1e-12);
        m.step(Vec3::new(1.0, 0.0, 0.0));
        assert!((m.velocity().x - 33.62 * dt * dt).abs() < 1e-12);
    }

    #[test]
    fn euler_stability_limit_is_enforced() {
        // For the x loop the limit is dt < a1/a0 = 0.2204 s.
        let ok = UavParams {
            discretisation: Discretisation::ForwardEuler,
            ..UavParams::crazyflie(0.2)
        };
        assert!(ok.validate().is_ok());
        let bad = UavParams {
            discretisation: Discretisation::ForwardEuler,
            ..UavParams::crazyflie(0.25)
        };
        let err = bad.validate().unwrap_err();
        assert_eq!(
            err,
            ModelError::UnstableEuler {
                dt: 0.25,
                axis: "x"
            }
        );
        // ZOH is exact and stable at any step.
        assert!(UavParams::crazyflie(0.25).validate().is_ok());
    }

    #[test]
    fn invalid_parameters_name_the_field() {
        let err = UavModel::try_new(0.0, Vec3::zeros(), Vec3::zeros()).unwrap_err();
        assert!(err.to_string().starts_with("invalid uav.dt = 0"), "{err}");
        let err = UavModel::try_new(f64::NAN, Vec3::zeros(), Vec3::zeros()).unwrap_err();
        assert!(err.to_string().contains("uav.dt = NaN"), "{err}");
        let mut params = UavParams::default();
        params.loop_y.a1 = -1.0;
        let err = UavModel::with_params(params, Vec3::zeros(), Vec3::zeros()).unwrap_err();
        assert!(err.to_string().contains("uav.loop_y.a1 = -1"), "{err}");
        let err =
            UavModel::try_new(0.02, Vec3::new(0.0, f64::INFINITY, 0.0), Vec3::zeros()).unwrap_err();
        assert!(err.to_string().contains("uav.q0 = inf"), "{err}");
    }

    #[test]
    fn initial_velocity_decays_without_reference() {
        let mut m = UavModel::new(0.02, Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(m.velocity(), Vec3::new(1.0, 0.0, 0.0));
        for _ in 0..1000 {
            m.step(Vec3::zeros());
        }
        assert!(m.velocity().norm() < 1e-12);
        // The position moved forward and stopped.
        assert!(m.position().x > 0.0 && m.position().x < 1.0);
    }

    #[test]
    fn non_finite_reference_is_rejected_and_counted() {
        let mut m = UavModel::new(0.02, Vec3::zeros(), Vec3::zeros());
        m.step(Vec3::new(f64::NAN, 1.0, 0.0));
        assert_eq!(m.rejected_commands(), 1);
        assert_eq!(m.reference(), Vec3::new(0.0, 1.0, 0.0));
        assert!(m.position().iter().all(|c| c.is_finite()));
        assert!(m.velocity().iter().all(|c| c.is_finite()));
        m.step_with_yaw_rate(Vec3::zeros(), f64::INFINITY);
        assert_eq!(m.rejected_commands(), 2);
        assert_eq!(m.yaw_rad(), 0.0);
    }

    #[test]
    fn yaw_is_held_unless_commanded_and_wraps() {
        let mut m = UavModel::new(0.02, Vec3::zeros(), Vec3::zeros()).with_yaw(0.5);
        for _ in 0..10 {
            m.step(Vec3::new(1.0, 0.0, 0.0));
        }
        assert_eq!(m.yaw_rad(), 0.5);
        // 1 rad/s for 50 steps of 0.02 s: +1 rad.
        for _ in 0..50 {
            m.step_with_yaw_rate(Vec3::zeros(), 1.0);
        }
        assert!((m.yaw_rad() - 1.5).abs() < 1e-12);
        // Another 2 rad: 3.5 rad wraps to 3.5 − 2π.
        for _ in 0..100 {
            m.step_with_yaw_rate(Vec3::zeros(), 1.0);
        }
        assert!((m.yaw_rad() - (3.5 - 2.0 * PI)).abs() < 1e-12);
    }

    #[test]
    fn params_deserialize_with_defaults() {
        let p: UavParams = toml::from_str("dt = 0.01\ndiscretisation = \"forward_euler\"").unwrap();
        assert_eq!(p.dt, 0.01);
        assert_eq!(p.discretisation, Discretisation::ForwardEuler);
        assert_eq!(p.loop_y, VelocityLoop::CRAZYFLIE_Y);
        assert_eq!(p.loop_z, VelocityLoop::CRAZYFLIE_X);
        assert!(toml::from_str::<UavParams>("dt = 0.01\nbogus = 1").is_err());
    }
}
