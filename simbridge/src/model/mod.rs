//! Robot models for the simulator: pure, deterministic stand-ins for the
//! physical Crazyflie UAVs and three-wheeled omni-wheel UGVs.
//!
//! Why this module exists: the formation law (in `flockmesh-agent`) is the
//! thing under test, so the simulator needs plant models that reproduce what
//! the thesis (§4.2, §4.2.1) measured on the real robots, and nothing more.
//! Every model here is a plain state machine: a command and a time step go
//! in, a new state comes out. No clock, no IO, no hidden randomness; the only
//! randomness is [`NoiseSource`], seeded explicitly.
//!
//! - [`UavModel`]: the Crazyflie's identified closed velocity loop per axis
//!   (thesis eq. 4.28–4.29), discretised exactly under a zero-order hold, with
//!   position integrated consistently (see [`uav`] for the method and why).
//! - [`UgvModel`]: the thesis's single integrator, or a wheel-level
//!   three-wheel omni base (thesis eq. 4.23–4.27) that saturates wheel speeds
//!   (see [`ugv`]).
//! - [`MeasurementNoise`] / [`NoiseSource`]: the Gaussian measurement noise
//!   the thesis adds to what each agent measures (see [`noise`]).

pub mod noise;
pub mod uav;
pub mod ugv;

pub use noise::{MeasurementNoise, NoiseSource};
pub use uav::{Discretisation, UavModel, UavParams, VelocityLoop};
pub use ugv::{
    clamp_wheel_speeds, omni_forward, omni_inverse, IntegratorUgv, OmniWheelGeometry, OmniWheelUgv,
    UgvModel,
};

/// World-frame 3-vector, the same alias the agent and coordinator use.
pub type Vec3 = nalgebra::Vector3<f64>;

/// An invalid model parameter. The message names the field and its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// A parameter is outside its valid range (or not finite).
    #[error("invalid {field} = {value}: expected {expected}")]
    InvalidParameter {
        /// Dotted name of the parameter, e.g. `noise.std_dev`.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// Forward-Euler discretisation of a velocity loop is unstable at this
    /// time step (the discrete poles leave the unit circle).
    #[error(
        "invalid dt = {dt}: forward-Euler discretisation of the {axis} velocity loop is \
         unstable at this step (use zero-order hold or a smaller dt)"
    )]
    UnstableEuler {
        /// The time step in seconds.
        dt: f64,
        /// Which axis loop (`x`, `y` or `z`).
        axis: &'static str,
    },
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn require_positive(field: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter {
            field,
            value,
            expected: "a finite number > 0",
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn require_finite(field: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ModelError::InvalidParameter {
            field,
            value,
            expected: "a finite number",
        })
    }
}

/// Wraps an angle into `(-π, π]`.
pub(crate) fn wrap_angle(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let wrapped = (angle_rad + PI).rem_euclid(TAU) - PI;
    // rem_euclid maps +π to -π; keep the half-open interval (-π, π].
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert!((wrap_angle(PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_angle(-5.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn errors_name_field_and_value() {
        let err = require_positive("uav.dt", -0.5).unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid uav.dt = -0.5: expected a finite number > 0"
        );
        let err = require_finite("noise.mean", f64::NAN).unwrap_err();
        assert!(err.to_string().contains("noise.mean = NaN"));
    }
}
