//! Omni-wheel kinematics of the three-wheel UGV base (thesis eq. 4.23–4.27).
//!
//! Why in the agent: a UGV agent that drives its wheels directly
//! (`[ugv] command = "wheel_speeds"`) needs the inverse kinematics, and the
//! simbridge's wheel-level model needs both directions; one copy serves both.
//!
//! Body frame: `x_B` forward (`v_f`), `y_B` to the left (`v_n`), `z_B` up;
//! `ω` is the body yaw rate, `R` the base radius (centre to wheel contact),
//! `r` the wheel radius. Wheel `i` sits at angle `θ_i` on the base circle,
//! counter-clockwise from `x_B`, and rolls positively along the
//! counter-clockwise tangent:
//!
//! | wheel | `θ_i` | drive direction | rim speed `v_i = r ω_i` |
//! |---|---|---|---|
//! | 1 | 180° (rear) | `(0, −1)` | `−v_n + R ω` |
//! | 2 | −60° (front right) | `(cos 30°, sin 30°)` | `v_f cos 30° + v_n cos 60° + R ω` |
//! | 3 | +60° (front left) | `(−cos 30°, sin 30°)` | `−v_f cos 30° + v_n cos 60° + R ω` |
//!
//! [`omni_inverse`] is eq. 4.24–4.26 and [`omni_forward`] its exact inverse,
//! eq. 4.27: `[v_f, v_n, ω] = r/3 [0 √3 −√3; −2 1 1; 1/R 1/R 1/R] ω_w`.
//! [`clamp_wheel_speeds`] scales all three wheels by one factor, so the
//! body velocity keeps its direction.
//!
//! The thesis gives no dimensions for the Lund robot; the defaults
//! ([`OmniWheelGeometry::default`]) are plausible for a small 3D-printed
//! base with Dynamixel servos in wheel mode: 58 mm wheels (`r = 0.029 m`),
//! `R = 0.10 m`, 8 rad/s (≈ 77 rpm, an XM430-W210 at 12 V).

use serde::{Deserialize, Serialize};

use crate::law::Vec3;

/// An invalid [`OmniWheelGeometry`] field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invalid {field} = {value}: expected {expected}")]
pub struct GeometryError {
    /// Dotted field name, e.g. `omni.wheel_radius_m`.
    pub field: &'static str,
    /// The value given.
    pub value: f64,
    /// What a valid value looks like.
    pub expected: &'static str,
}

fn require_positive(field: &'static str, value: f64) -> Result<f64, GeometryError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(GeometryError {
            field,
            value,
            expected: "a finite number > 0",
        })
    }
}

/// Geometry and limits of a three-wheel omni base (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OmniWheelGeometry {
    /// Wheel radius `r` (m).
    pub wheel_radius_m: f64,
    /// Distance from the base centre to each wheel, `R` (m).
    pub base_radius_m: f64,
    /// Largest wheel angular speed magnitude (rad/s); `inf` disables the limit.
    pub max_wheel_speed_rad_s: f64,
}

impl Default for OmniWheelGeometry {
    /// Plausible values for the Lund robot (the thesis gives none; see the
    /// module docs): r = 0.029 m, R = 0.10 m, 8 rad/s.
    fn default() -> Self {
        Self {
            wheel_radius_m: 0.029,
            base_radius_m: 0.10,
            max_wheel_speed_rad_s: 8.0,
        }
    }
}

impl OmniWheelGeometry {
    /// Validates: radii finite and positive, wheel speed limit positive
    /// (may be infinite). Errors name the field and the value.
    pub fn validate(&self) -> Result<(), GeometryError> {
        require_positive("omni.wheel_radius_m", self.wheel_radius_m)?;
        require_positive("omni.base_radius_m", self.base_radius_m)?;
        let max = self.max_wheel_speed_rad_s;
        if max.is_nan() || max <= 0.0 {
            return Err(GeometryError {
                field: "omni.max_wheel_speed_rad_s",
                value: max,
                expected: "a number > 0 (inf = no limit)",
            });
        }
        Ok(())
    }

    /// Largest forward body speed `v_f` the wheel limit allows (m/s):
    /// wheels 2 and 3 turn at `±cos30° v_f / r`.
    pub fn max_forward_speed(&self) -> f64 {
        self.max_wheel_speed_rad_s * self.wheel_radius_m / (std::f64::consts::PI / 6.0).cos()
    }
}

const COS_30: f64 = 0.866_025_403_784_438_6; // cos(π/6) = √3/2
const COS_60: f64 = 0.5; // cos(π/3)
const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Inverse kinematics (thesis eq. 4.24–4.26): body velocity
/// `(v_f, v_n, ω)` (m/s, m/s, rad/s) → wheel angular speeds `[ω1, ω2, ω3]`
/// (rad/s). Wheel angles and signs as in the module docs. No clamping.
pub fn omni_inverse(geom: &OmniWheelGeometry, body_velocity: Vec3) -> [f64; 3] {
    let (vf, vn, w) = (body_velocity.x, body_velocity.y, body_velocity.z);
    let rw = geom.base_radius_m * w;
    let r = geom.wheel_radius_m;
    [
        (-vn + rw) / r,
        (vf * COS_30 + vn * COS_60 + rw) / r,
        (-vf * COS_30 + vn * COS_60 + rw) / r,
    ]
}

/// Forward kinematics (thesis eq. 4.27): wheel angular speeds
/// `[ω1, ω2, ω3]` (rad/s) → body velocity `(v_f, v_n, ω)`. Exact inverse of
/// [`omni_inverse`].
pub fn omni_forward(geom: &OmniWheelGeometry, wheels: [f64; 3]) -> Vec3 {
    let [w1, w2, w3] = wheels;
    let k = geom.wheel_radius_m / 3.0;
    Vec3::new(
        k * SQRT_3 * (w2 - w3),
        k * (-2.0 * w1 + w2 + w3),
        k * (w1 + w2 + w3) / geom.base_radius_m,
    )
}

/// Saturates wheel speeds at `max_rad_s` by scaling all three by one factor
/// `s = min(1, max / max_i |ω_i|)`, which keeps the body velocity's direction
/// (kinematics are linear). Returns the scaled speeds and `s`. A non-positive
/// or NaN limit stops the wheels.
pub fn clamp_wheel_speeds(wheels: [f64; 3], max_rad_s: f64) -> ([f64; 3], f64) {
    let peak = wheels.iter().fold(0.0_f64, |m, w| m.max(w.abs()));
    if max_rad_s.is_nan() || max_rad_s <= 0.0 {
        return ([0.0; 3], 0.0);
    }
    if peak <= max_rad_s {
        return (wheels, 1.0);
    }
    let scale = max_rad_s / peak;
    let mut scaled = wheels.map(|w| w * scale);
    // Guard against the product rounding one ulp above the limit.
    for w in &mut scaled {
        *w = w.clamp(-max_rad_s, max_rad_s);
    }
    (scaled, scale)
}

/// The wheel speeds that drive a body velocity `(v_f, v_n)` with yaw rate
/// `yaw_rate_rad_s`, saturated by [`clamp_wheel_speeds`].
pub fn wheel_speeds_for(
    geom: &OmniWheelGeometry,
    body_velocity: Vec3,
    yaw_rate_rad_s: f64,
) -> [f64; 3] {
    let v = Vec3::new(body_velocity.x, body_velocity.y, yaw_rate_rad_s);
    clamp_wheel_speeds(omni_inverse(geom, v), geom.max_wheel_speed_rad_s).0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_inverts_inverse() {
        let g = OmniWheelGeometry::default();
        for v in [
            Vec3::new(0.2, 0.0, 0.0),
            Vec3::new(-0.1, 0.15, 0.3),
            Vec3::new(0.0, 0.0, -1.0),
        ] {
            let back = omni_forward(&g, omni_inverse(&g, v));
            assert!((back - v).norm() < 1e-12, "{v:?} -> {back:?}");
        }
    }

    #[test]
    fn a_pure_rotation_turns_every_wheel_alike() {
        let g = OmniWheelGeometry::default();
        let w = omni_inverse(&g, Vec3::new(0.0, 0.0, 1.0));
        let expect = g.base_radius_m / g.wheel_radius_m;
        assert!(w.iter().all(|x| (x - expect).abs() < 1e-12), "{w:?}");
    }

    #[test]
    fn saturation_keeps_the_direction() {
        let g = OmniWheelGeometry::default();
        let fast = Vec3::new(1.0, 0.5, 0.0);
        let w = wheel_speeds_for(&g, fast, 0.0);
        let peak = w.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        assert!((peak - g.max_wheel_speed_rad_s).abs() < 1e-12);
        let v = omni_forward(&g, w);
        assert!(
            (v.y / v.x - 0.5).abs() < 1e-12 && v.z.abs() < 1e-12,
            "{v:?}"
        );
    }

    #[test]
    fn bad_geometry_names_the_field() {
        let g = OmniWheelGeometry {
            wheel_radius_m: -1.0,
            ..OmniWheelGeometry::default()
        };
        let e = g.validate().unwrap_err();
        assert_eq!(e.field, "omni.wheel_radius_m");
        assert!(e.to_string().contains("-1"), "{e}");
    }
}
