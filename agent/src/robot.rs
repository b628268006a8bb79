//! What the control step knows of the robot it drives: its kind (and so
//! the dynamics the law assumes) and the output limits every command keeps
//! (speed, acceleration, geofence).
//!
//! Apart from `step.rs` so that the safety filter, which the step calls,
//! can name them without importing the step.

use crate::law::{Dynamics, LawError, Vec3};
use serde::{Deserialize, Serialize};

/// The kind of robot: the wire's own type, one definition for every
/// crate (config files spell it `uav` / `ugv`).
pub use flockmesh_schemas::RobotKind;

/// The dynamics the law assumes for a kind: a UAV is a double integrator
/// (acceleration command), a UGV a single integrator (velocity command).
pub fn dynamics(kind: RobotKind) -> Dynamics {
    match kind {
        RobotKind::Uav => Dynamics::DoubleIntegrator,
        RobotKind::Ugv => Dynamics::SingleIntegrator,
    }
}

/// An axis-aligned box the robot must stay in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geofence {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
}

/// Output limits. `None` = unlimited.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Maximum speed ‖v‖ (m/s).
    pub max_speed: Option<f64>,
    /// Maximum acceleration ‖u‖ (m/s², UAV only).
    pub max_accel: Option<f64>,
    /// Box to stay in.
    pub geofence: Option<Geofence>,
}

impl Limits {
    /// Checks the limits: finite, non-negative, `min ≤ max` per axis.
    pub fn validate(&self) -> Result<(), LawError> {
        for (field, value) in [
            ("limits.max_speed", self.max_speed),
            ("limits.max_accel", self.max_accel),
        ] {
            if let Some(v) = value {
                if !v.is_finite() {
                    return Err(LawError::NonFinite {
                        field: field.into(),
                    });
                }
                if v < 0.0 {
                    return Err(LawError::Invalid {
                        field: field.into(),
                        value: v,
                        requirement: "must be >= 0",
                    });
                }
            }
        }
        if let Some(fence) = &self.geofence {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                let (lo, hi) = (fence.min[k], fence.max[k]);
                if !lo.is_finite() {
                    return Err(LawError::NonFinite {
                        field: format!("limits.geofence.min.{axis}"),
                    });
                }
                if !hi.is_finite() {
                    return Err(LawError::NonFinite {
                        field: format!("limits.geofence.max.{axis}"),
                    });
                }
                if lo > hi {
                    return Err(LawError::Invalid {
                        field: format!("limits.geofence.min.{axis}"),
                        value: lo,
                        requirement: "must be <= geofence.max on the same axis",
                    });
                }
            }
        }
        Ok(())
    }
}
