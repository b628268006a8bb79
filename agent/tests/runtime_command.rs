//! The mapping from failsafe mode and control step to robot command values.

use flockmesh_agent::law::{Terms, Vec3};
use flockmesh_agent::runtime::command::{to_robot_cmd, CmdValues};
use flockmesh_agent::runtime::failsafe::Mode;
use flockmesh_agent::step::{Command, RobotKind, StepOutput};
use flockmesh_schemas::{CmdMode, Setpoint};

fn step_out(world: [f64; 3], body: [f64; 3]) -> StepOutput {
    StepOutput {
        command: Command {
            world_velocity: Vec3::from(world),
            body_velocity: Vec3::from(body),
        },
        terms: Terms::default(),
        u: Vec3::new(0.1, 0.0, 0.0),
        neighbours_used: vec!["b".into()],
        safety: Default::default(),
    }
}

fn zero(mode: CmdMode, land: bool) -> CmdValues {
    CmdValues {
        mode,
        world_velocity: Vec3::zeros(),
        body_velocity: Vec3::zeros(),
        yaw_rate_rad_s: 0.0,
        land,
    }
}

#[test]
fn track_passes_the_step_velocity_through() {
    let out = step_out([0.3, -0.2, 0.1], [-0.2, -0.3, 0.1]);
    let c = to_robot_cmd(Mode::Track, RobotKind::Uav, Some(&out));
    assert_eq!(
        c,
        CmdValues {
            mode: CmdMode::Track,
            world_velocity: Vec3::new(0.3, -0.2, 0.1),
            body_velocity: Vec3::new(-0.2, -0.3, 0.1),
            yaw_rate_rad_s: 0.0,
            land: false,
        }
    );
    assert_eq!(
        c.setpoint(None),
        Setpoint::Velocity {
            world: [0.3, -0.2, 0.1],
            body: [-0.2, -0.3, 0.1],
            yaw_rate_rad_s: 0.0
        }
    );
}

#[test]
fn a_wheel_speed_setpoint_is_the_inverse_kinematics_of_the_body_velocity() {
    use flockmesh_agent::kinematics::{omni_forward, OmniWheelGeometry};
    let geom = OmniWheelGeometry::default();
    let out = step_out([0.1, 0.05, 0.0], [0.08, -0.06, 0.0]);
    let c = to_robot_cmd(Mode::Track, RobotKind::Ugv, Some(&out));
    let Setpoint::WheelSpeeds { rad_s } = c.setpoint(Some(&geom)) else {
        panic!("not wheel speeds");
    };
    let body = omni_forward(&geom, rad_s);
    assert!(
        (body - Vec3::new(0.08, -0.06, 0.0)).norm() < 1e-12,
        "{body:?}"
    );
    // Stopping is zero wheel speed.
    let stop = to_robot_cmd(Mode::Stop, RobotKind::Ugv, Some(&out));
    assert_eq!(
        stop.setpoint(Some(&geom)),
        Setpoint::WheelSpeeds { rad_s: [0.0; 3] }
    );
}

#[test]
fn track_without_a_step_or_with_a_non_finite_one_holds() {
    assert_eq!(
        to_robot_cmd(Mode::Track, RobotKind::Ugv, None),
        zero(CmdMode::Hold, false)
    );
    let bad = step_out([f64::NAN, 0.0, 0.0], [0.0; 3]);
    assert_eq!(
        to_robot_cmd(Mode::Track, RobotKind::Uav, Some(&bad)),
        zero(CmdMode::Hold, false)
    );
    let bad = step_out([0.0; 3], [0.0, f64::INFINITY, 0.0]);
    assert_eq!(
        to_robot_cmd(Mode::Track, RobotKind::Uav, Some(&bad)),
        zero(CmdMode::Hold, false)
    );
}

#[test]
fn hold_is_zero_velocity_whatever_the_step_says() {
    let out = step_out([0.3, 0.0, 0.0], [0.3, 0.0, 0.0]);
    for kind in [RobotKind::Uav, RobotKind::Ugv] {
        assert_eq!(
            to_robot_cmd(Mode::Hold, kind, Some(&out)),
            zero(CmdMode::Hold, false)
        );
    }
}

#[test]
fn stop_and_estop_land_a_uav_and_stop_a_ugv() {
    let out = step_out([0.3, 0.0, 0.0], [0.3, 0.0, 0.0]);
    for mode in [Mode::Stop, Mode::Estop] {
        assert_eq!(
            to_robot_cmd(mode, RobotKind::Uav, Some(&out)),
            zero(CmdMode::Stop, true)
        );
        assert_eq!(
            to_robot_cmd(mode, RobotKind::Ugv, None),
            zero(CmdMode::Stop, false)
        );
    }
}
