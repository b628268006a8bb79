//! From a failsafe mode and a control step to the robot command's values.
//!
//! Why a core of its own: the last decision before a command leaves the
//! agent ("does the robot follow the law, hover, or land?") must be the
//! same in the mesh agent, on a robot and in tests, and it must hold the
//! invariant that nothing non-finite ever becomes a command. The shell only
//! copies these values into a `flockmesh_schemas::RobotCmd` (with its
//! header and tick).
//!
//! | mode | step | result |
//! |---|---|---|
//! | `Track` | finite | [`CmdMode::Track`], the step's world and body velocity |
//! | `Track` | absent (the step failed) or non-finite | [`CmdMode::Hold`], zero velocity |
//! | `Hold` | any | [`CmdMode::Hold`], zero velocity (a UAV hovers) |
//! | `Stop`, `Estop` | any | [`CmdMode::Stop`], zero velocity, `land` for a UAV |
//!
//! The law commands no yaw, so the yaw rate is always zero. A UGV can send
//! the same command as omni-wheel speeds instead ([`CmdValues::setpoint`]);
//! zero velocity is zero wheel speed.

use flockmesh_schemas::{CmdMode, Setpoint};

use super::failsafe::Mode;
use crate::kinematics::{wheel_speeds_for, OmniWheelGeometry};
use crate::law::Vec3;
use crate::step::{RobotKind, StepOutput};

/// The values of one robot command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CmdValues {
    /// What the robot does with the setpoint.
    pub mode: CmdMode,
    /// Velocity setpoint, world frame (m/s).
    pub world_velocity: Vec3,
    /// Velocity setpoint, body frame (m/s): `R(yaw)ᵀ world`.
    pub body_velocity: Vec3,
    /// Yaw rate (rad/s); always zero (the law commands no yaw).
    pub yaw_rate_rad_s: f64,
    /// A UAV in `Stop` or `Estop` lands; always `false` for a UGV, for
    /// which stopping is zero velocity.
    pub land: bool,
}

impl CmdValues {
    /// A zero-velocity command in `mode`.
    fn zero(mode: CmdMode, land: bool) -> Self {
        Self {
            mode,
            world_velocity: Vec3::zeros(),
            body_velocity: Vec3::zeros(),
            yaw_rate_rad_s: 0.0,
            land,
        }
    }

    /// The wire setpoint: [`Setpoint::Velocity`], or with `wheels` (a UGV
    /// configured with `command = "wheel_speeds"`) the saturated
    /// [`Setpoint::WheelSpeeds`] that drive the body velocity and yaw rate.
    pub fn setpoint(&self, wheels: Option<&OmniWheelGeometry>) -> Setpoint {
        match wheels {
            None => Setpoint::Velocity {
                world: self.world_velocity.into(),
                body: self.body_velocity.into(),
                yaw_rate_rad_s: self.yaw_rate_rad_s,
            },
            Some(geom) => Setpoint::WheelSpeeds {
                rad_s: wheel_speeds_for(geom, self.body_velocity, self.yaw_rate_rad_s),
            },
        }
    }
}

/// The command for a robot of `kind` in `mode`; `step` is this period's
/// control step, `None` if it failed or was not run. See the module table.
pub fn to_robot_cmd(mode: Mode, kind: RobotKind, step: Option<&StepOutput>) -> CmdValues {
    match mode {
        Mode::Track => match step {
            Some(out)
                if finite(&out.command.world_velocity) && finite(&out.command.body_velocity) =>
            {
                CmdValues {
                    mode: CmdMode::Track,
                    world_velocity: out.command.world_velocity,
                    body_velocity: out.command.body_velocity,
                    yaw_rate_rad_s: 0.0,
                    land: false,
                }
            }
            _ => CmdValues::zero(CmdMode::Hold, false),
        },
        Mode::Hold => CmdValues::zero(CmdMode::Hold, false),
        Mode::Stop | Mode::Estop => CmdValues::zero(CmdMode::Stop, kind == RobotKind::Uav),
    }
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}
