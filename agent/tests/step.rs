//! The control step: input checks, limits, frames, the UGV variant.

use approx::assert_relative_eq;
use flockmesh_agent::law::{
    Formation, Gains, GainsConfig, Goal, LawError, LawState, Neighbour, Obstacle, OrientationRef,
    Vec3,
};
use flockmesh_agent::step::{
    world_to_body, Controller, ControllerState, Geofence, Limits, RobotKind, StepInput,
};
use proptest::prelude::*;
use std::f64::consts::FRAC_PI_2;

fn nb(id: &str, q: [f64; 3], p: [f64; 3]) -> Neighbour {
    Neighbour {
        id: id.into(),
        q: Vec3::from(q),
        p: Vec3::from(p),
    }
}

fn scene() -> (Vec<Neighbour>, Vec<Obstacle>, Goal) {
    let ns = vec![
        nb("b2", [0.9, 0.1, 0.0], [0.2, -0.1, 0.0]),
        nb("b1", [0.2, 0.7, 0.1], [-0.3, 0.2, 0.0]),
        nb("b3", [4.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ];
    let obs = vec![Obstacle::Sphere {
        centre: Vec3::new(-0.4, -0.2, 0.0),
        radius: 0.1,
    }];
    let goal = Goal {
        q_r: Vec3::new(-1.55, 0.0, 0.0),
        p_r: Vec3::new(0.05, 0.0, 0.0),
    };
    (ns, obs, goal)
}

fn input<'a>(ns: &'a [Neighbour], obs: &'a [Obstacle], goal: &'a Goal) -> StepInput<'a> {
    StepInput {
        id: "a",
        q: Vec3::zeros(),
        p: Vec3::new(0.1, 0.05, 0.0),
        yaw_rad: 0.0,
        neighbours: ns,
        obstacles: obs,
        goal: Some(goal),
        orientation: None,
        safety: Default::default(),
    }
}

#[test]
fn body_frame_rotation() {
    // Yaw 90°: world +x is the body's right, i.e. body −y.
    let b = world_to_body(&Vec3::x(), FRAC_PI_2);
    assert_relative_eq!(b, Vec3::new(0.0, -1.0, 0.0), epsilon = 1e-15);
    // World +y is body +x; z passes through.
    let b = world_to_body(&Vec3::new(0.0, 2.0, 0.5), FRAC_PI_2);
    assert_relative_eq!(b, Vec3::new(2.0, 0.0, 0.5), epsilon = 1e-15);
    // Through the controller: a UGV pulled towards +x, facing +y.
    let mut c = Controller::new(
        RobotKind::Ugv,
        Gains::thesis(),
        Formation::Lattice,
        Limits::default(),
    );
    let goal = Goal {
        q_r: Vec3::new(1.0, 0.0, 0.0),
        p_r: Vec3::zeros(),
    };
    let out = c
        .step(
            &StepInput {
                id: "a",
                q: Vec3::zeros(),
                p: Vec3::zeros(),
                yaw_rad: FRAC_PI_2,
                neighbours: &[],
                obstacles: &[],
                goal: Some(&goal),
                orientation: None,
                safety: Default::default(),
            },
            0.02,
        )
        .unwrap();
    // u = −c1γ (q − q_r) = 0.25 x̂.
    assert_relative_eq!(
        out.command.world_velocity,
        Vec3::new(0.25, 0.0, 0.0),
        epsilon = 1e-15
    );
    assert_relative_eq!(
        out.command.body_velocity,
        Vec3::new(0.0, -0.25, 0.0),
        epsilon = 1e-15
    );
}

#[test]
fn ugv_excludes_damping_terms() {
    let (ns, obs, goal) = scene();
    let g = Gains::thesis();
    let mut ugv = Controller::new(
        RobotKind::Ugv,
        g.clone(),
        Formation::Lattice,
        Limits::default(),
    );
    let mut uav = Controller::new(
        RobotKind::Uav,
        g.clone(),
        Formation::Lattice,
        Limits::default(),
    );
    let inp = input(&ns, &obs, &goal);
    let (u, ru) = ugv.step_with_report(&inp, 0.02).unwrap();
    let (a, ra) = uav.step_with_report(&inp, 0.02).unwrap();
    // Same gradient and integral for both.
    assert_relative_eq!(u.terms.grad, a.terms.grad, epsilon = 1e-15);
    assert_relative_eq!(u.terms.int, a.terms.int, epsilon = 1e-15);
    // No consensus for the UGV, while the UAV's is nonzero here.
    assert_eq!(u.terms.cons, Vec3::zeros());
    assert!(a.terms.cons.norm() > 1e-3);
    // γ: UGV has only −c1γ (q − q_r) = 0.25·(−1.55, 0, 0);
    // UAV adds −c2γ (p − p_r) = −0.2·(0.05, 0.05, 0).
    assert_relative_eq!(u.terms.gamma, Vec3::new(-0.3875, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(
        a.terms.gamma,
        Vec3::new(-0.3975, -0.01, 0.0),
        epsilon = 1e-15
    );
    // β: the UGV has only c1β Σ φ_β n̂; the UAV adds c2β Σ b_ik (p̂ − p).
    let o = &ru.obstacles[0];
    assert!(o.in_range && o.phi_beta < 0.0);
    let n_hat = flockmesh_agent::law::sigma::sigma_grad(&(o.beta_agent.q_hat - inp.q), g.epsilon);
    assert_relative_eq!(
        u.terms.beta,
        g.c1_beta * o.phi_beta * n_hat,
        epsilon = 1e-15
    );
    let damping = g.c2_beta * ra.obstacles[0].b_ik * (o.beta_agent.p_hat - inp.p);
    assert_relative_eq!(a.terms.beta, u.terms.beta + damping, epsilon = 1e-15);
    // The UGV's command is its total (no limits set), the UAV's is integrated.
    let sum = u.terms.grad + u.terms.int + u.terms.beta + u.terms.gamma + u.terms.delta;
    assert_relative_eq!(u.terms.total, sum, epsilon = 1e-15);
    assert_eq!(u.u, u.terms.total);
    assert_eq!(u.command.world_velocity, u.terms.total);
    assert_relative_eq!(
        a.command.world_velocity,
        a.terms.total * 0.02,
        epsilon = 1e-15
    );
    // Only b1 and b2 are within r = 3.5, in id order.
    assert_eq!(u.neighbours_used, vec!["b1".into(), "b2".into()]);
}

#[test]
fn uav_integrates_and_saturates() {
    let limits = Limits {
        max_speed: Some(0.3),
        max_accel: Some(1.0),
        geofence: None,
    };
    let goal = Goal {
        q_r: Vec3::new(-10.0, 0.0, 0.0),
        p_r: Vec3::zeros(),
    };
    let mut c = Controller::new(RobotKind::Uav, Gains::thesis(), Formation::Lattice, limits)
        .with_state(ControllerState {
            law: LawState::default(),
            velocity_setpoint: Vec3::new(0.0, 0.1, 0.0),
        });
    let inp = StepInput {
        id: "a",
        q: Vec3::zeros(),
        p: Vec3::zeros(),
        yaw_rad: 0.0,
        neighbours: &[],
        obstacles: &[],
        goal: Some(&goal),
        orientation: None,
        safety: Default::default(),
    };
    // total = −0.25·(10, 0, 0) = (−2.5, 0, 0) → saturated to (−1, 0, 0);
    // v = (0, 0.1, 0) + (−1, 0, 0)·0.1 = (−0.1, 0.1, 0), within 0.3.
    let out = c.step(&inp, 0.1).unwrap();
    assert_relative_eq!(out.terms.total, Vec3::new(-2.5, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(out.u, Vec3::new(-1.0, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(
        out.command.world_velocity,
        Vec3::new(-0.1, 0.1, 0.0),
        epsilon = 1e-15
    );
    assert_eq!(c.state().velocity_setpoint, out.command.world_velocity);
    // Four more steps: (−0.5, 0.1, 0) has norm 0.5099 > 0.3 → scaled to 0.3.
    let mut last = out;
    for _ in 0..4 {
        last = c.step(&inp, 0.1).unwrap();
    }
    let v = last.command.world_velocity;
    assert_relative_eq!(v.norm(), 0.3, epsilon = 1e-12);
    assert!(v.x < 0.0 && v.y > 0.0);
}

#[test]
fn geofence_zeroes_outward_components() {
    let limits = Limits {
        max_speed: None,
        max_accel: None,
        geofence: Some(Geofence {
            min: Vec3::new(-1.0, -1.0, 0.0),
            max: Vec3::new(1.0, 1.0, 2.0),
        }),
    };
    // The clamp itself, without the safety filter (which brakes towards a
    // fence face before the clamp is needed).
    let mut c = Controller::new(RobotKind::Ugv, Gains::thesis(), Formation::Lattice, limits)
        .with_safety(flockmesh_agent::safety::SafetyParams::off(RobotKind::Ugv));
    let goal = Goal {
        q_r: Vec3::new(5.0, 5.0, 0.0),
        p_r: Vec3::zeros(),
    };
    // At x = 0.999 a +x step of 0.02 s would cross x = 1: zeroed; y is far
    // from its fence and keeps its component.
    let at_edge = StepInput {
        id: "a",
        q: Vec3::new(0.999, 0.0, 0.0),
        p: Vec3::zeros(),
        yaw_rad: 0.0,
        neighbours: &[],
        obstacles: &[],
        goal: Some(&goal),
        orientation: None,
        safety: Default::default(),
    };
    let out = c.step(&at_edge, 0.02).unwrap();
    assert_eq!(out.command.world_velocity.x, 0.0);
    assert_relative_eq!(out.command.world_velocity.y, 1.25, epsilon = 1e-12);
    // Outside the box, a component pointing back in is kept.
    let goal_in = Goal {
        q_r: Vec3::zeros(),
        p_r: Vec3::zeros(),
    };
    let outside = StepInput {
        q: Vec3::new(1.5, 0.0, 1.0),
        goal: Some(&goal_in),
        ..at_edge
    };
    let out = c.step(&outside, 0.02).unwrap();
    assert_relative_eq!(out.command.world_velocity.x, -0.375, epsilon = 1e-12);
}

#[test]
fn non_finite_inputs_name_the_field_and_do_not_advance() {
    let (ns, obs, goal) = scene();
    let mut c = Controller::new(
        RobotKind::Uav,
        Gains::thesis(),
        Formation::Lattice,
        Limits::default(),
    );
    c.step(&input(&ns, &obs, &goal), 0.02).unwrap();
    let before = c.state().clone();
    assert_ne!(before.law.integral, Vec3::zeros());

    let nan = f64::NAN;
    let mut bad_ns = ns.clone();
    bad_ns[1].q.y = nan; // b1
    let mut bad_p = ns.clone();
    bad_p[0].p.z = f64::INFINITY; // b2
    let bad_obs = vec![Obstacle::Sphere {
        centre: Vec3::zeros(),
        radius: nan,
    }];
    let bad_goal = Goal {
        q_r: Vec3::new(nan, 0.0, 0.0),
        p_r: Vec3::zeros(),
    };
    let bad_orientation = OrientationRef {
        reference_rad: f64::NEG_INFINITY,
        agent: "b1".into(),
    };
    let base = input(&ns, &obs, &goal);
    let cases: Vec<(StepInput, f64, LawError)> = vec![
        (
            StepInput {
                q: Vec3::new(0.0, nan, 0.0),
                ..base
            },
            0.02,
            LawError::NonFinite { field: "q".into() },
        ),
        (
            StepInput {
                p: Vec3::new(f64::INFINITY, 0.0, 0.0),
                ..base
            },
            0.02,
            LawError::NonFinite { field: "p".into() },
        ),
        (
            StepInput {
                yaw_rad: nan,
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "yaw_rad".into(),
            },
        ),
        (
            StepInput {
                neighbours: &bad_ns,
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "neighbours[b1].q".into(),
            },
        ),
        (
            StepInput {
                neighbours: &bad_p,
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "neighbours[b2].p".into(),
            },
        ),
        (
            StepInput {
                obstacles: &bad_obs,
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "obstacles[0].radius".into(),
            },
        ),
        (
            StepInput {
                goal: Some(&bad_goal),
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "goal.q_r".into(),
            },
        ),
        (
            StepInput {
                orientation: Some(&bad_orientation),
                ..base
            },
            0.02,
            LawError::NonFinite {
                field: "orientation.reference_rad".into(),
            },
        ),
        (base, nan, LawError::NonFinite { field: "dt".into() }),
        (
            base,
            0.0,
            LawError::Invalid {
                field: "dt".into(),
                value: 0.0,
                requirement: "must be > 0",
            },
        ),
        (
            base,
            -0.02,
            LawError::Invalid {
                field: "dt".into(),
                value: -0.02,
                requirement: "must be > 0",
            },
        ),
    ];
    for (inp, dt, expected) in cases {
        let err = c.step(&inp, dt).unwrap_err();
        assert_eq!(err, expected);
        assert_eq!(c.state(), &before, "state advanced on {expected}");
    }
    assert_eq!(
        LawError::NonFinite {
            field: "neighbours[b1].q".into()
        }
        .to_string(),
        "non-finite value in neighbours[b1].q"
    );
}

#[test]
fn neighbours_are_sorted_and_unique() {
    let (ns, obs, goal) = scene();
    let mut sorted = ns.clone();
    sorted.sort_by(|a, b| a.id.cmp(&b.id));
    let mut c1 = Controller::new(
        RobotKind::Uav,
        Gains::thesis(),
        Formation::Lattice,
        Limits::default(),
    );
    let mut c2 = c1.clone();
    let a = c1.step(&input(&ns, &obs, &goal), 0.02).unwrap();
    let b = c2.step(&input(&sorted, &obs, &goal), 0.02).unwrap();
    // Bit-identical, not merely close: the summation order is the same.
    assert_eq!(a, b);
    let mut dup = ns.clone();
    dup.push(nb("b1", [1.0, 1.0, 0.0], [0.0, 0.0, 0.0]));
    assert_eq!(
        c1.step(&input(&dup, &obs, &goal), 0.02).unwrap_err(),
        LawError::DuplicateNeighbour { id: "b1".into() }
    );
}

#[test]
fn shape_with_missing_member_is_a_clear_error() {
    let (ns, obs, goal) = scene();
    let f = Formation::triangle(0.5, &["a", "b2", "x"]).unwrap();
    let mut c = Controller::new(RobotKind::Uav, Gains::thesis(), f, Limits::default());
    // b1 is within range but has no template point.
    assert_eq!(
        c.step(&input(&ns, &obs, &goal), 0.02).unwrap_err(),
        LawError::NotInFormation { id: "b1".into() }
    );
}

#[test]
fn adaptive_gain_by_hand() {
    // Wall x = −0.3 (normal +x), agent at 0: distance to the β-agent 0.3 m.
    // b = 0.5: c1α (1 − b)^0.3 = 0.2 · 0.5^0.3 = 0.2 · 0.8122524 = 0.1624505.
    let g = GainsConfig {
        adaptive_decay: Some(0.5),
        ..GainsConfig::thesis()
    }
    .resolve()
    .unwrap();
    let wall = [Obstacle::Wall {
        point: Vec3::new(-0.3, 0.0, 0.0),
        normal: Vec3::x(),
    }];
    let ns = [nb("b", [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])];
    let mut c = Controller::new(
        RobotKind::Uav,
        g.clone(),
        Formation::Lattice,
        Limits::default(),
    );
    let inp = StepInput {
        id: "a",
        q: Vec3::zeros(),
        p: Vec3::zeros(),
        yaw_rad: 0.0,
        neighbours: &ns,
        obstacles: &wall,
        goal: None,
        orientation: None,
        safety: Default::default(),
    };
    let (out, rep) = c.step_with_report(&inp, 0.02).unwrap();
    assert_relative_eq!(rep.c1_alpha_effective, 0.162_450_479, epsilon = 1e-9);
    assert_relative_eq!(
        out.terms.grad,
        rep.c1_alpha_effective * rep.e_i,
        epsilon = 1e-15
    );
    // No obstacle in range: exponent r_obs = 2.8, 0.2 · 0.5^2.8 = 0.0287175.
    let (_, rep) = c
        .step_with_report(
            &StepInput {
                obstacles: &[],
                ..inp
            },
            0.02,
        )
        .unwrap();
    assert_relative_eq!(rep.c1_alpha_effective, 0.028_717_459, epsilon = 1e-9);
}

proptest! {
    /// The UAV's acceleration after limits keeps the law's direction.
    #[test]
    fn saturated_command_keeps_direction(
        gx in -20.0f64..20.0, gy in -20.0f64..20.0, gz in -5.0f64..5.0,
        max_accel in 0.01f64..3.0,
    ) {
        let goal = Goal { q_r: Vec3::new(gx, gy, gz), p_r: Vec3::zeros() };
        let limits = Limits { max_speed: None, max_accel: Some(max_accel), geofence: None };
        let mut c = Controller::new(RobotKind::Uav, Gains::thesis(), Formation::Lattice, limits);
        let out = c.step(&StepInput {
            id: "a", q: Vec3::zeros(), p: Vec3::zeros(), yaw_rad: 0.3,
            neighbours: &[], obstacles: &[], goal: Some(&goal), orientation: None,
            safety: Default::default(),
        }, 0.02).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let total = out.terms.total;
        prop_assert!(out.u.norm() <= max_accel + 1e-12);
        prop_assert!(out.u.cross(&total).norm() <= 1e-9 * (1.0 + total.norm()));
        prop_assert!(out.u.dot(&total) >= 0.0);
    }
}
