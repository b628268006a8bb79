//! UGV models: the thesis's single integrator, and a wheel-level model of
//! the Lund three-wheel omni-wheel base.
//!
//! # Single integrator
//!
//! Thesis §4.2.1 models the UGV as one integrator, `q̇ = q̇_r`: the robot
//! follows its world-frame velocity command exactly. [`IntegratorUgv`] is that
//! model. A UGV drives on the ground, so by default the z component of the
//! command is dropped (the law may produce one, e.g. towards a cluster centre
//! in the air); set [`IntegratorUgv::planar`] to `false` for a free 3D point.
//!
//! # Omni-wheel kinematics (thesis eq. 4.23–4.27)
//!
//! The frames, wheel layout and both directions live in
//! [`flockmesh_agent::kinematics`] (a UGV agent commanding wheel speeds
//! needs them too) and are re-exported here.
//!
//! # Wheel-level UGV model
//!
//! [`OmniWheelUgv`] turns the world command into what the robot can actually
//! do: rotate it into the body frame with the current yaw, compute the wheel
//! speeds, saturate them at `max_wheel_speed_rad_s` by scaling all three by
//! the same factor (so the body velocity keeps its direction and its ratio of
//! translation to rotation; clipping each wheel separately would bend the
//! path), and turn them back into body and world velocity. The wheel speeds
//! are held over the step (zero-order hold), so the body velocity is constant
//! and the robot moves on a circular arc; the position update integrates that
//! arc exactly (`Δq = dt · sinc(ω dt/2) · R(ψ + ω dt/2) v_B`).

use nalgebra::{Matrix2, Vector2};

use super::{require_finite, wrap_angle, ModelError, Vec3};

pub use flockmesh_agent::kinematics::{
    clamp_wheel_speeds, omni_forward, omni_inverse, GeometryError, OmniWheelGeometry,
};

impl From<GeometryError> for ModelError {
    fn from(e: GeometryError) -> Self {
        ModelError::InvalidParameter {
            field: e.field,
            value: e.value,
            expected: e.expected,
        }
    }
}

/// Rotation about z by `yaw` acting on the horizontal components.
fn rotation(yaw_rad: f64) -> Matrix2<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// `sin(x)/x`, accurate near 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Replaces non-finite components by 0; returns whether any was replaced.
fn sanitise(v: Vec3) -> (Vec3, bool) {
    let bad = v.iter().any(|c| !c.is_finite());
    (v.map(|c| if c.is_finite() { c } else { 0.0 }), bad)
}

/// The thesis's UGV model: a single integrator `q += v·dt`.
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorUgv {
    q: Vec3,
    p: Vec3,
    yaw_rad: f64,
    rejected_commands: u64,
    /// Drop the z component of commands (a ground robot). Default `true`.
    pub planar: bool,
}

impl IntegratorUgv {
    /// Starts at `q0` with yaw `yaw0_rad`, at rest, planar. Non-finite
    /// components of `q0` are an error naming `ugv.q0`.
    pub fn new(q0: Vec3, yaw0_rad: f64) -> Result<Self, ModelError> {
        for c in q0.iter() {
            require_finite("ugv.q0", *c)?;
        }
        require_finite("ugv.yaw0_rad", yaw0_rad)?;
        Ok(Self {
            q: q0,
            p: Vec3::zeros(),
            yaw_rad: wrap_angle(yaw0_rad),
            rejected_commands: 0,
            planar: true,
        })
    }
}

/// A wheel-level model of a three-wheel omni base (see module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct OmniWheelUgv {
    geometry: OmniWheelGeometry,
    q: Vec3,
    yaw_rad: f64,
    body_velocity: Vec3,
    wheels: [f64; 3],
    last_scale: f64,
    rejected_commands: u64,
}

impl OmniWheelUgv {
    /// Starts at `q0` with yaw `yaw0_rad`, at rest. Validates the geometry.
    pub fn new(geometry: OmniWheelGeometry, q0: Vec3, yaw0_rad: f64) -> Result<Self, ModelError> {
        geometry.validate()?;
        for c in q0.iter() {
            require_finite("ugv.q0", *c)?;
        }
        require_finite("ugv.yaw0_rad", yaw0_rad)?;
        Ok(Self {
            geometry,
            q: q0,
            yaw_rad: wrap_angle(yaw0_rad),
            body_velocity: Vec3::zeros(),
            wheels: [0.0; 3],
            last_scale: 1.0,
            rejected_commands: 0,
        })
    }

    /// The base geometry.
    pub fn geometry(&self) -> &OmniWheelGeometry {
        &self.geometry
    }

    /// Wheel speeds applied in the last step, after clamping (rad/s).
    pub fn wheel_speeds(&self) -> [f64; 3] {
        self.wheels
    }

    /// Body velocity `(v_f, v_n, ω)` applied in the last step.
    pub fn body_velocity(&self) -> Vec3 {
        self.body_velocity
    }

    /// The clamping factor of the last step (1 = not saturated).
    pub fn last_clamp_scale(&self) -> f64 {
        self.last_scale
    }
}

/// A simulated UGV.
#[derive(Clone, Debug, PartialEq)]
pub enum UgvModel {
    /// Thesis single integrator.
    Integrator(IntegratorUgv),
    /// Wheel-level omni base with wheel-speed saturation.
    OmniWheel(OmniWheelUgv),
}

impl UgvModel {
    /// A planar single integrator at `q0` with yaw `yaw0_rad`.
    pub fn integrator(q0: Vec3, yaw0_rad: f64) -> Result<Self, ModelError> {
        IntegratorUgv::new(q0, yaw0_rad).map(Self::Integrator)
    }

    /// An omni-wheel base at `q0` with yaw `yaw0_rad`.
    pub fn omni_wheel(
        geometry: OmniWheelGeometry,
        q0: Vec3,
        yaw0_rad: f64,
    ) -> Result<Self, ModelError> {
        OmniWheelUgv::new(geometry, q0, yaw0_rad).map(Self::OmniWheel)
    }

    /// Advances by `dt` with a world-frame velocity command held over the
    /// step and no yaw rate. See [`UgvModel::step_with_yaw_rate`].
    pub fn step(&mut self, world_velocity_cmd: Vec3, dt: f64) {
        self.step_with_yaw_rate(world_velocity_cmd, 0.0, dt);
    }

    /// Advances by `dt` with a world-frame velocity command and a yaw rate
    /// (rad/s), both held over the step.
    ///
    /// Invalid input never corrupts the state: a non-finite command component
    /// or yaw rate is replaced by 0, and a non-finite or non-positive `dt`
    /// moves nothing; both are counted in [`UgvModel::rejected_commands`].
    pub fn step_with_yaw_rate(&mut self, world_velocity_cmd: Vec3, yaw_rate_rad_s: f64, dt: f64) {
        let (cmd, bad_cmd) = sanitise(world_velocity_cmd);
        let (yaw_rate, bad_rate) = if yaw_rate_rad_s.is_finite() {
            (yaw_rate_rad_s, false)
        } else {
            (0.0, true)
        };
        let bad_dt = !(dt.is_finite() && dt > 0.0);
        let rejected = bad_cmd || bad_rate || bad_dt;
        match self {
            UgvModel::Integrator(m) => {
                if rejected {
                    m.rejected_commands += 1;
                }
                if bad_dt {
                    return;
                }
                let mut v = cmd;
                if m.planar {
                    v.z = 0.0;
                }
                m.q += v * dt;
                m.p = v;
                m.yaw_rad = wrap_angle(m.yaw_rad + yaw_rate * dt);
            }
            UgvModel::OmniWheel(m) => {
                if rejected {
                    m.rejected_commands += 1;
                }
                if bad_dt {
                    return;
                }
                let world_xy = Vector2::new(cmd.x, cmd.y);
                let body_xy = rotation(m.yaw_rad).transpose() * world_xy;
                let wanted = omni_inverse(&m.geometry, Vec3::new(body_xy.x, body_xy.y, yaw_rate));
                let (wheels, scale) = clamp_wheel_speeds(wanted, m.geometry.max_wheel_speed_rad_s);
                let body = omni_forward(&m.geometry, wheels);
                // Constant body velocity over the step: exact arc integration.
                let half = 0.5 * body.z * dt;
                let delta =
                    rotation(m.yaw_rad + half) * Vector2::new(body.x, body.y) * (dt * sinc(half));
                m.q.x += delta.x;
                m.q.y += delta.y;
                m.yaw_rad = wrap_angle(m.yaw_rad + body.z * dt);
                m.body_velocity = body;
                m.wheels = wheels;
                m.last_scale = scale;
            }
        }
    }

    /// World-frame position (m).
    pub fn position(&self) -> Vec3 {
        match self {
            UgvModel::Integrator(m) => m.q,
            UgvModel::OmniWheel(m) => m.q,
        }
    }

    /// World-frame velocity at the end of the last step (m/s).
    pub fn velocity(&self) -> Vec3 {
        match self {
            UgvModel::Integrator(m) => m.p,
            UgvModel::OmniWheel(m) => {
                let world =
                    rotation(m.yaw_rad) * Vector2::new(m.body_velocity.x, m.body_velocity.y);
                Vec3::new(world.x, world.y, 0.0)
            }
        }
    }

    /// Yaw in `(-π, π]` (rad).
    pub fn yaw_rad(&self) -> f64 {
        match self {
            UgvModel::Integrator(m) => m.yaw_rad,
            UgvModel::OmniWheel(m) => m.yaw_rad,
        }
    }

    /// How many steps had a non-finite command, yaw rate or `dt`.
    pub fn rejected_commands(&self) -> u64 {
        match self {
            UgvModel::Integrator(m) => m.rejected_commands,
            UgvModel::OmniWheel(m) => m.rejected_commands,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn geom() -> OmniWheelGeometry {
        OmniWheelGeometry::default()
    }

    fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
        (a - b).norm() <= tol
    }

    #[test]
    fn pure_rotation_gives_equal_wheel_speeds() {
        let g = geom();
        let w = omni_inverse(&g, Vec3::new(0.0, 0.0, 2.0));
        // R ω / r = 0.10 · 2 / 0.029.
        let expected = 0.10 * 2.0 / 0.029;
        for wi in w {
            assert!((wi - expected).abs() < 1e-12, "{w:?}");
        }
    }

    #[test]
    fn pure_forward_velocity_gives_expected_pattern() {
        let g = geom();
        let w = omni_inverse(&g, Vec3::new(0.2, 0.0, 0.0));
        // Rear wheel idle, front wheels ±cos30°·v/r = ±5.9726 rad/s.
        let front = (std::f64::consts::PI / 6.0).cos() * 0.2 / 0.029;
        assert_eq!(w[0], 0.0);
        assert!((w[1] - front).abs() < 1e-12);
        assert!((w[2] + front).abs() < 1e-12);
        assert!((front - 5.972_589).abs() < 1e-6);
        // Pure sideways (left): rear wheel −v/r, front wheels +v/(2r).
        let w = omni_inverse(&g, Vec3::new(0.0, 0.1, 0.0));
        assert!((w[0] + 0.1 / 0.029).abs() < 1e-12);
        assert!((w[1] - 0.05 / 0.029).abs() < 1e-12);
        assert!((w[2] - 0.05 / 0.029).abs() < 1e-12);
    }

    #[test]
    fn forward_matches_thesis_matrix_4_27() {
        let g = geom();
        let (r, big_r) = (g.wheel_radius_m, g.base_radius_m);
        let w = [1.0, -2.0, 0.5];
        let s3 = 3.0_f64.sqrt();
        let expected = Vec3::new(
            r / 3.0 * (s3 * w[1] - s3 * w[2]),
            r / 3.0 * (-2.0 * w[0] + w[1] + w[2]),
            r / 3.0 * (w[0] + w[1] + w[2]) / big_r,
        );
        assert!(close(omni_forward(&g, w), expected, 1e-15));
    }

    #[test]
    fn clamp_scales_uniformly_and_reports_factor() {
        let (w, s) = clamp_wheel_speeds([4.0, -16.0, 8.0], 8.0);
        assert_eq!(s, 0.5);
        assert_eq!(w, [2.0, -8.0, 4.0]);
        let (w, s) = clamp_wheel_speeds([1.0, 2.0, 3.0], 8.0);
        assert_eq!((w, s), ([1.0, 2.0, 3.0], 1.0));
        let (w, _) = clamp_wheel_speeds([1.0, 2.0, 3.0], f64::INFINITY);
        assert_eq!(w, [1.0, 2.0, 3.0]);
        assert_eq!(clamp_wheel_speeds([1.0, 2.0, 3.0], 0.0), ([0.0; 3], 0.0));
    }

    proptest! {
        #[test]
        fn forward_and_inverse_kinematics_invert_each_other(
            vf in -2.0..2.0f64, vn in -2.0..2.0f64, w in -5.0..5.0f64,
            r in 0.01..0.1f64, big_r in 0.05..0.5f64,
            w1 in -50.0..50.0f64, w2 in -50.0..50.0f64, w3 in -50.0..50.0f64,
        ) {
            let g = OmniWheelGeometry { wheel_radius_m: r, base_radius_m: big_r, max_wheel_speed_rad_s: 10.0 };
            let body = Vec3::new(vf, vn, w);
            let back = omni_forward(&g, omni_inverse(&g, body));
            prop_assert!(close(back, body, 1e-12 * (1.0 + body.norm())), "{back} vs {body}");
            let wheels = [w1, w2, w3];
            let again = omni_inverse(&g, omni_forward(&g, wheels));
            for i in 0..3 {
                prop_assert!((again[i] - wheels[i]).abs() < 1e-10, "{again:?} vs {wheels:?}");
            }
        }

        #[test]
        fn clamping_keeps_direction_and_respects_limit(
            vf in -3.0..3.0f64, vn in -3.0..3.0f64, w in -10.0..10.0f64,
            max in 0.5..20.0f64,
        ) {
            let g = OmniWheelGeometry { max_wheel_speed_rad_s: max, ..OmniWheelGeometry::default() };
            let body = Vec3::new(vf, vn, w);
            let wanted = omni_inverse(&g, body);
            let (wheels, scale) = clamp_wheel_speeds(wanted, max);
            prop_assert!(wheels.iter().all(|x| x.abs() <= max));
            prop_assert!(scale > 0.0 && scale <= 1.0);
            let peak = wanted.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            if peak > max {
                // Saturated: the fastest wheel sits exactly at the limit.
                let new_peak = wheels.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                prop_assert!((new_peak - max).abs() < 1e-12 * max);
            } else {
                prop_assert_eq!(scale, 1.0);
            }
            // The realised body velocity is the wanted one scaled: same direction.
            let realised = omni_forward(&g, wheels);
            prop_assert!(close(realised, body * scale, 1e-9 * (1.0 + body.norm())));
            if body.norm() > 1e-6 {
                let cos = realised.dot(&body) / (realised.norm() * body.norm());
                prop_assert!((cos - 1.0).abs() < 1e-12, "cos {cos}");
            }
        }

        #[test]
        fn omni_model_tracks_feasible_world_command_at_any_yaw(
            vx in -0.1..0.1f64, vy in -0.1..0.1f64, yaw in -PI..PI,
        ) {
            // |v| ≤ 0.1414 m/s is below the smallest wheel-limited speed
            // (r ω_max = 0.232 m/s sideways), so nothing saturates.
            let mut m = UgvModel::omni_wheel(geom(), Vec3::new(1.0, 2.0, 0.0), yaw).unwrap();
            m.step(Vec3::new(vx, vy, 0.0), 0.1);
            prop_assert!(close(m.velocity(), Vec3::new(vx, vy, 0.0), 1e-12));
            prop_assert!(close(m.position(), Vec3::new(1.0 + 0.1 * vx, 2.0 + 0.1 * vy, 0.0), 1e-12));
            prop_assert!((m.yaw_rad() - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn omni_model_saturates_fast_command_keeping_direction() {
        let g = geom();
        let mut m = UgvModel::omni_wheel(g, Vec3::zeros(), PI / 2.0).unwrap();
        // World +y at yaw 90° is body forward; 1 m/s is above the 0.268 m/s limit.
        m.step(Vec3::new(0.0, 1.0, 0.0), 0.5);
        let v = m.velocity();
        assert!(v.x.abs() < 1e-12, "{v}");
        assert!((v.y - g.max_forward_speed()).abs() < 1e-12, "{v}");
        assert!((g.max_forward_speed() - 0.267_890).abs() < 1e-6);
        assert!((m.position().y - 0.5 * g.max_forward_speed()).abs() < 1e-12);
        let UgvModel::OmniWheel(inner) = &m else {
            panic!("expected an omni-wheel model");
        };
        assert!((inner.last_clamp_scale() - g.max_forward_speed()).abs() < 1e-12);
        assert!((inner.wheel_speeds()[1] - 8.0).abs() < 1e-12);
        assert!((inner.wheel_speeds()[2] + 8.0).abs() < 1e-12);
    }

    #[test]
    fn omni_model_integrates_arc_exactly() {
        // Body forward 0.1 m/s while turning at 0.5 rad/s: a circle of radius
        // 0.2 m. After a quarter turn (π s) from yaw 0 at the origin the robot
        // is at (0.2, 0.2), whatever the number of steps.
        for steps in [1, 7, 100] {
            let mut m = UgvModel::omni_wheel(geom(), Vec3::zeros(), 0.0).unwrap();
            let dt = PI / steps as f64;
            for _ in 0..steps {
                // Keep commanding body-forward in world frame (rotate with yaw).
                let yaw = m.yaw_rad();
                m.step_with_yaw_rate(Vec3::new(0.1 * yaw.cos(), 0.1 * yaw.sin(), 0.0), 0.5, dt);
            }
            assert!(
                close(m.position(), Vec3::new(0.2, 0.2, 0.0), 1e-12),
                "{steps}: {}",
                m.position()
            );
            assert!((m.yaw_rad() - PI / 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn integrator_is_q_plus_v_dt_and_planar_by_default() {
        let mut m = UgvModel::integrator(Vec3::new(1.0, 1.0, 0.0), 0.0).unwrap();
        m.step(Vec3::new(0.5, -0.25, 3.0), 0.1);
        assert!(close(m.position(), Vec3::new(1.05, 0.975, 0.0), 1e-15));
        assert_eq!(m.velocity(), Vec3::new(0.5, -0.25, 0.0));
        let mut free = IntegratorUgv::new(Vec3::zeros(), 0.0).unwrap();
        free.planar = false;
        let mut free = UgvModel::Integrator(free);
        free.step(Vec3::new(0.0, 0.0, 1.0), 0.5);
        assert_eq!(free.position(), Vec3::new(0.0, 0.0, 0.5));
        // Yaw integrates the commanded rate.
        m.step_with_yaw_rate(Vec3::zeros(), 1.0, 0.25);
        assert_eq!(m.yaw_rad(), 0.25);
    }

    #[test]
    fn invalid_input_is_rejected_without_corrupting_state() {
        for mut m in [
            UgvModel::integrator(Vec3::zeros(), 0.0).unwrap(),
            UgvModel::omni_wheel(geom(), Vec3::zeros(), 0.0).unwrap(),
        ] {
            m.step(Vec3::new(f64::NAN, 0.1, 0.0), 0.1);
            assert_eq!(m.rejected_commands(), 1);
            assert!(close(m.position(), Vec3::new(0.0, 0.01, 0.0), 1e-15));
            m.step(Vec3::new(0.1, 0.0, 0.0), -1.0);
            m.step(Vec3::new(0.1, 0.0, 0.0), f64::NAN);
            assert_eq!(m.rejected_commands(), 3);
            assert!(close(m.position(), Vec3::new(0.0, 0.01, 0.0), 1e-15));
        }
    }

    #[test]
    fn invalid_geometry_names_the_field() {
        let g = OmniWheelGeometry {
            wheel_radius_m: 0.0,
            ..geom()
        };
        let err = UgvModel::omni_wheel(g, Vec3::zeros(), 0.0).unwrap_err();
        assert!(err.to_string().contains("omni.wheel_radius_m = 0"), "{err}");
        let g = OmniWheelGeometry {
            max_wheel_speed_rad_s: f64::NAN,
            ..geom()
        };
        let err = g.validate().unwrap_err();
        assert!(
            err.to_string().contains("omni.max_wheel_speed_rad_s = NaN"),
            "{err}"
        );
        let g = OmniWheelGeometry {
            max_wheel_speed_rad_s: f64::INFINITY,
            ..geom()
        };
        assert!(g.validate().is_ok());
        let err = UgvModel::integrator(Vec3::new(f64::NAN, 0.0, 0.0), 0.0).unwrap_err();
        assert!(err.to_string().contains("ugv.q0 = NaN"), "{err}");
    }

    #[test]
    fn geometry_deserializes_strictly() {
        let g: OmniWheelGeometry = toml::from_str(
            "wheel_radius_m = 0.03\nbase_radius_m = 0.12\nmax_wheel_speed_rad_s = 6.0",
        )
        .unwrap();
        assert_eq!(g.base_radius_m, 0.12);
        assert!(toml::from_str::<OmniWheelGeometry>("wheel_radius_m = 0.03").is_err());
    }
}
