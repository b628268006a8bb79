//! The rotational potential turns a formation to δ_ref the short way round,
//! across the ±180° wrap-around, and converges.

use flockmesh_agent::law::sigma::wrap_angle;
use flockmesh_agent::law::{
    compute_terms, Dynamics, Formation, GainsConfig, Goal, LawInput, LawState, Neighbour,
    OrientationRef, Vec3,
};
use nalgebra::Rotation3;

const IDS: [&str; 4] = ["a", "b", "c", "d"];

/// Angle about z of the vector from the centroid to agent "a".
fn heading(qs: &[Vec3]) -> f64 {
    let c = qs.iter().sum::<Vec3>() / qs.len() as f64;
    let f = qs[0] - c;
    f.y.atan2(f.x)
}

/// Simulates a square (side 0.5) starting with heading `start_deg` under
/// reference `reference_deg`; returns the heading after every step.
fn simulate(dynamics: Dynamics, start_deg: f64, reference_deg: f64) -> Vec<f64> {
    let mut cfg = GainsConfig {
        c1_delta: Some(0.5),
        c3_alpha: Some(0.0),
        ..GainsConfig::thesis()
    };
    let dt;
    let steps;
    if dynamics == Dynamics::DoubleIntegrator {
        // Only velocity damping from the goal (c1γ = 0): consensus does not
        // damp a rigid rotation, so a UAV needs it to settle.
        cfg.c1_gamma = Some(0.0);
        cfg.c2_gamma = Some(1.0);
        dt = 0.01;
        steps = 2500;
    } else {
        dt = 0.02;
        steps = 500;
    }
    let gains = cfg.resolve().unwrap();
    let formation = Formation::square(0.5, &IDS).unwrap();
    let Formation::Shape { template } = &formation else {
        unreachable!("square builds a shape")
    };
    // Template vertex "a" is at angle 0; rotate the square to start_deg.
    let rot = Rotation3::from_axis_angle(&Vec3::z_axis(), start_deg.to_radians());
    let mut qs: Vec<Vec3> = IDS
        .iter()
        .map(|id| rot * template[*id] + Vec3::new(2.0, -1.0, 0.0))
        .collect();
    let mut ps = [Vec3::zeros(); 4];
    let mut states = vec![LawState::default(); 4];
    let orientation = OrientationRef {
        reference_rad: reference_deg.to_radians(),
        agent: "a".into(),
    };
    let goal = Goal {
        q_r: Vec3::zeros(),
        p_r: Vec3::zeros(),
    };
    let mut headings = vec![heading(&qs)];
    for _ in 0..steps {
        let mut us = Vec::with_capacity(4);
        for i in 0..4 {
            let ns: Vec<Neighbour> = (0..4)
                .filter(|&j| j != i)
                .map(|j| Neighbour {
                    id: IDS[j].into(),
                    q: qs[j],
                    p: ps[j],
                })
                .collect();
            let input = LawInput {
                id: IDS[i],
                q: qs[i],
                p: ps[i],
                neighbours: &ns,
                obstacles: &[],
                goal: (dynamics == Dynamics::DoubleIntegrator).then_some(&goal),
                orientation: Some(&orientation),
            };
            let out =
                compute_terms(&gains, &formation, dynamics, &input, &mut states[i], dt).unwrap();
            us.push(out.terms.total);
        }
        for i in 0..4 {
            match dynamics {
                Dynamics::SingleIntegrator => {
                    ps[i] = us[i];
                    qs[i] += us[i] * dt;
                }
                Dynamics::DoubleIntegrator => {
                    ps[i] += us[i] * dt;
                    qs[i] += ps[i] * dt;
                }
            }
        }
        headings.push(heading(&qs));
    }
    headings
}

fn check(dynamics: Dynamics, start_deg: f64, reference_deg: f64) {
    let h = simulate(dynamics, start_deg, reference_deg);
    assert!((h[0].to_degrees() - start_deg).abs() < 1e-9);
    // The short way is through ±180°: the heading must never come near 0°
    // (the long way would sweep through it).
    let min_abs = h.iter().map(|x| x.abs()).fold(f64::INFINITY, f64::min);
    assert!(
        min_abs.to_degrees() > 160.0,
        "went the long way: |heading| dropped to {:.1}°",
        min_abs.to_degrees()
    );
    // The first move goes the short way: from −170° towards −180° (the
    // heading decreases), or from +170° towards +180°.
    let first_move = wrap_angle(h[5] - h[0]);
    assert!(
        first_move.signum() == start_deg.signum(),
        "first move {first_move} rad is the wrong way"
    );
    let final_error = wrap_angle(reference_deg.to_radians() - h[h.len() - 1]);
    assert!(
        final_error.abs().to_degrees() < 0.5,
        "did not converge: final error {:.3}°",
        final_error.to_degrees()
    );
}

#[test]
fn ugv_turns_from_minus_170_to_plus_170_the_short_way() {
    check(Dynamics::SingleIntegrator, -170.0, 170.0);
}

#[test]
fn ugv_turns_from_plus_170_to_minus_170_the_short_way() {
    check(Dynamics::SingleIntegrator, 170.0, -170.0);
}

#[test]
fn uav_turns_across_the_wrap_and_settles() {
    check(Dynamics::DoubleIntegrator, -170.0, 170.0);
    check(Dynamics::DoubleIntegrator, 170.0, -170.0);
}

#[test]
fn orientation_by_hand() {
    // Agent "a" at (1,0,0), neighbour "b" at (−1,0,0): centroid 0,
    // δ_c = atan2(0, 1) = 0 (a is the orientation agent), δ_ref = π/2,
    // α = π/2, t̂_a = ẑ × (1,0,0)/1 = (0,1,0), δ = 0.4 · π/2 · ŷ = 0.6283185 ŷ.
    let gains = GainsConfig {
        c1_delta: Some(0.4),
        ..GainsConfig::thesis()
    }
    .resolve()
    .unwrap();
    let ns = [Neighbour {
        id: "b".into(),
        q: Vec3::new(-1.0, 0.0, 0.0),
        p: Vec3::zeros(),
    }];
    let o = OrientationRef {
        reference_rad: std::f64::consts::FRAC_PI_2,
        agent: "a".into(),
    };
    let input = LawInput {
        id: "a",
        q: Vec3::new(1.0, 0.0, 0.0),
        p: Vec3::zeros(),
        neighbours: &ns,
        obstacles: &[],
        goal: None,
        orientation: Some(&o),
    };
    let mut st = LawState::default();
    let out = compute_terms(
        &gains,
        &Formation::Lattice,
        Dynamics::DoubleIntegrator,
        &input,
        &mut st,
        0.02,
    )
    .unwrap();
    assert!((out.terms.delta - Vec3::new(0.0, 0.628_318_530_717_958_6, 0.0)).norm() < 1e-12);
    // An orientation agent that is not a used neighbour gives δ = 0.
    let unseen = OrientationRef {
        reference_rad: 1.0,
        agent: "zz".into(),
    };
    let input = LawInput {
        orientation: Some(&unseen),
        ..input
    };
    let out = compute_terms(
        &gains,
        &Formation::Lattice,
        Dynamics::DoubleIntegrator,
        &input,
        &mut st,
        0.02,
    )
    .unwrap();
    assert_eq!(out.terms.delta, Vec3::zeros());
}
