//! Properties of the law that hold for every configuration: pairwise
//! antisymmetry, invariance under rigid motions, β-agent geometry and
//! saturation.

mod common;

use approx::assert_relative_eq;
use common::{flock_terms, ids};
use flockmesh_agent::law::{
    compute_terms, Dynamics, Formation, Gains, GainsConfig, Goal, Law, LawInput, LawState,
    Obstacle, Vec3,
};
use flockmesh_agent::step::saturate;
use nalgebra::{Rotation3, Unit};
use proptest::prelude::*;

fn vec_in(lo: f64, hi: f64) -> impl Strategy<Value = Vec3> {
    (lo..hi, lo..hi, lo..hi).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn unit_axis() -> impl Strategy<Value = Unit<Vec3>> {
    vec_in(-1.0, 1.0)
        .prop_filter("axis must not vanish", |v| v.norm() > 0.1)
        .prop_map(Unit::new_normalize)
}

/// Agents in a 2 m cube: every pair is within r = 3.5 (the cube's diagonal
/// is 2√3 = 3.46 m).
fn flock(max_n: usize) -> impl Strategy<Value = (Vec<Vec3>, Vec<Vec3>)> {
    (2..=max_n).prop_flat_map(|n| {
        (
            proptest::collection::vec(vec_in(0.0, 2.0), n),
            proptest::collection::vec(vec_in(-1.0, 1.0), n),
        )
    })
}

/// Σ grad, Σ cons and the largest single term over a flock, and whether
/// every integral term was zero.
fn flock_sums(
    g: &Gains,
    formation: &Formation,
    qs: &[Vec3],
    ps: &[Vec3],
) -> (Vec3, Vec3, f64, bool) {
    let ids = ids(qs.len());
    let (mut grad, mut cons, mut scale, mut no_int) = (Vec3::zeros(), Vec3::zeros(), 0.0f64, true);
    for i in 0..qs.len() {
        let t = flock_terms(g, formation, Dynamics::DoubleIntegrator, &ids, qs, ps, i);
        grad += t.grad;
        cons += t.cons;
        scale = scale.max(t.grad.norm()).max(t.cons.norm());
        no_int &= t.int == Vec3::zeros();
    }
    (grad, cons, scale, no_int)
}

fn shape_for(n: usize) -> Formation {
    // An irregular template so that d_ij differs between pairs.
    let template = (0..n)
        .map(|k| {
            let k = k as f64;
            (
                format!("a{}", k as usize),
                Vec3::new(0.4 * k, 0.3 * (k * 1.7).sin(), 0.1 * k * k),
            )
        })
        .collect();
    match Formation::shape(template) {
        Ok(f) => f,
        Err(e) => panic!("test template invalid: {e}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// φ_α(‖q_j−q_i‖σ) n_ij = −φ_α(‖q_i−q_j‖σ) n_ji and a_ij = a_ji, so the
    /// gradient and consensus forces sum to zero over a flock.
    #[test]
    fn gradient_and_consensus_sum_to_zero((qs, ps) in flock(6), shaped in any::<bool>()) {
        let formation = if shaped { shape_for(qs.len()) } else { Formation::Lattice };
        let (sum_grad, sum_cons, scale, _) = flock_sums(&Gains::thesis(), &formation, &qs, &ps);
        prop_assert!(sum_grad.norm() <= 1e-12 * (1.0 + scale), "Σ grad = {sum_grad:?}");
        prop_assert!(sum_cons.norm() <= 1e-12 * (1.0 + scale), "Σ cons = {sum_cons:?}");
    }

    /// The product law (`law = "flockmesh"`) in a flock where every robot
    /// sees every other: both ends of a pair agree on its skeleton edge
    /// and on its Metropolis weight (each counts the other's degree from
    /// the same view), so its gradient and consensus forces sum to zero
    /// too, whatever the shape.
    #[test]
    fn the_product_law_forces_sum_to_zero((qs, ps) in flock(8), shaped in any::<bool>()) {
        let g = GainsConfig { law: Some(Law::Flockmesh), ..GainsConfig::thesis() }
            .resolve()
            .unwrap();
        let formation = if shaped { shape_for(qs.len()) } else { Formation::Lattice };
        let (sum_grad, sum_cons, scale, no_int) = flock_sums(&g, &formation, &qs, &ps);
        prop_assert!(no_int, "the product law has no integral");
        prop_assert!(sum_grad.norm() <= 1e-12 * (1.0 + scale), "Σ grad = {sum_grad:?}");
        prop_assert!(sum_cons.norm() <= 1e-12 * (1.0 + scale), "Σ cons = {sum_cons:?}");
    }

    /// The same with agents spread over 5 m, so some pairs are out of range:
    /// ‖q_j − q_i‖ < r is symmetric, so the sums still vanish.
    #[test]
    fn antisymmetry_survives_the_range_cut(
        qs in proptest::collection::vec(vec_in(0.0, 5.0), 5),
        ps in proptest::collection::vec(vec_in(-1.0, 1.0), 5),
    ) {
        let ids = ids(5);
        let g = Gains::thesis();
        let mut sum = Vec3::zeros();
        for i in 0..5 {
            let t = flock_terms(&g, &Formation::Lattice, Dynamics::DoubleIntegrator, &ids, &qs, &ps, i);
            sum += t.grad + t.cons;
        }
        prop_assert!(sum.norm() <= 1e-11, "Σ = {sum:?}");
    }

    /// u_α = grad + cons + int is unchanged by a translation and rotates with
    /// the flock (any 3D rotation).
    #[test]
    fn u_alpha_is_equivariant(
        (qs, ps) in flock(5),
        shift in vec_in(-50.0, 50.0),
        axis in unit_axis(),
        angle in -3.2f64..3.2,
    ) {
        let n = qs.len();
        let ids = ids(n);
        let g = Gains::thesis();
        let rot = Rotation3::from_axis_angle(&axis, angle);
        let qs2: Vec<Vec3> = qs.iter().map(|q| rot * q + shift).collect();
        let ps2: Vec<Vec3> = ps.iter().map(|p| rot * p).collect();
        let shifted: Vec<Vec3> = qs.iter().map(|q| q + shift).collect();
        for i in 0..n {
            let u = |t: flockmesh_agent::law::Terms| t.grad + t.cons + t.int;
            let base = u(flock_terms(&g, &Formation::Lattice, Dynamics::DoubleIntegrator, &ids, &qs, &ps, i));
            let moved = u(flock_terms(&g, &Formation::Lattice, Dynamics::DoubleIntegrator, &ids, &shifted, &ps, i));
            let turned = u(flock_terms(&g, &Formation::Lattice, Dynamics::DoubleIntegrator, &ids, &qs2, &ps2, i));
            prop_assert!((moved - base).norm() <= 1e-9, "translation changed u: {base:?} vs {moved:?}");
            prop_assert!((turned - rot * base).norm() <= 1e-9, "rotation: {:?} vs {turned:?}", rot * base);
        }
    }

    /// A rotation about z in particular (the plane the UGVs live in), also
    /// for the single integrator.
    #[test]
    fn u_alpha_rotates_about_z((qs, ps) in flock(5), angle in -3.2f64..3.2) {
        let n = qs.len();
        let ids = ids(n);
        let g = Gains::thesis();
        let rot = Rotation3::from_axis_angle(&Vec3::z_axis(), angle);
        let qs2: Vec<Vec3> = qs.iter().map(|q| rot * q).collect();
        let ps2: Vec<Vec3> = ps.iter().map(|p| rot * p).collect();
        for dynamics in [Dynamics::DoubleIntegrator, Dynamics::SingleIntegrator] {
            for i in 0..n {
                let a = flock_terms(&g, &Formation::Lattice, dynamics, &ids, &qs, &ps, i).total;
                let b = flock_terms(&g, &Formation::Lattice, dynamics, &ids, &qs2, &ps2, i).total;
                prop_assert!((b - rot * a).norm() <= 1e-9);
            }
        }
    }

    /// With the obstacles and the goal moved too, every term but δ is
    /// equivariant: β and γ rotate with the scene.
    #[test]
    fn beta_and_gamma_rotate_with_the_scene(
        q in vec_in(-2.0, 2.0),
        p in vec_in(-1.0, 1.0),
        centre in vec_in(-2.0, 2.0),
        radius in 0.05f64..0.5,
        wall_normal in vec_in(-1.0, 1.0).prop_filter("normal", |v| v.norm() > 0.1),
        goal in vec_in(-3.0, 3.0),
        axis in unit_axis(),
        angle in -3.2f64..3.2,
        shift in vec_in(-10.0, 10.0),
    ) {
        let g = Gains::thesis();
        let rot = Rotation3::from_axis_angle(&axis, angle);
        let terms = |m: &dyn Fn(Vec3) -> Vec3, r: &dyn Fn(Vec3) -> Vec3| {
            let obstacles = [
                Obstacle::Sphere { centre: m(centre), radius },
                Obstacle::Wall { point: m(Vec3::new(0.0, 0.0, -0.3)), normal: r(wall_normal) },
            ];
            let goal = Goal { q_r: m(goal), p_r: r(Vec3::new(0.1, 0.0, 0.0)) };
            let input = LawInput {
                id: "a", q: m(q), p: r(p), neighbours: &[], obstacles: &obstacles,
                goal: Some(&goal), orientation: None,
            };
            let mut st = LawState::default();
            compute_terms(&g, &Formation::Lattice, Dynamics::DoubleIntegrator, &input, &mut st, 0.1)
                .map(|o| o.terms)
        };
        let base = terms(&|v| v, &|v| v).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let moved = terms(&|v| rot * v + shift, &|v| rot * v).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((moved.beta - rot * base.beta).norm() <= 1e-9);
        prop_assert!((moved.gamma - rot * base.gamma).norm() <= 1e-9);
    }

    /// A sphere's β-agent lies on the sphere, on the ray from the centre
    /// through the agent, and moves tangentially.
    #[test]
    fn sphere_beta_agent_is_on_the_sphere(
        centre in vec_in(-5.0, 5.0),
        radius in 0.0f64..3.0,
        offset in vec_in(-6.0, 6.0).prop_filter("not at the centre", |v| v.norm() > 1e-6),
        p in vec_in(-2.0, 2.0),
    ) {
        let q = centre + offset;
        let b = Obstacle::Sphere { centre, radius }.beta_agent(&q, &p);
        let a = offset.normalize();
        prop_assert!(((b.q_hat - centre).norm() - radius).abs() <= 1e-9);
        prop_assert!((b.q_hat - (centre + radius * a)).norm() <= 1e-9);
        prop_assert!(b.p_hat.dot(&a).abs() <= 1e-9, "p̂·a = {}", b.p_hat.dot(&a));
        prop_assert_eq!(b.inside, offset.norm() <= radius);
        // The β-agent is the nearest point of the surface.
        prop_assert!(((b.q_hat - q).norm() - (offset.norm() - radius).abs()).abs() <= 1e-9);
    }

    /// A wall's β-agent is the foot of the perpendicular: on the plane, and
    /// its velocity lies in the plane.
    #[test]
    fn wall_beta_agent_is_on_the_plane(
        point in vec_in(-5.0, 5.0),
        normal in vec_in(-1.0, 1.0).prop_filter("normal", |v| v.norm() > 0.05),
        q in vec_in(-6.0, 6.0),
        p in vec_in(-2.0, 2.0),
    ) {
        let b = Obstacle::Wall { point, normal }.beta_agent(&q, &p);
        let a = normal.normalize();
        prop_assert!((b.q_hat - point).dot(&a).abs() <= 1e-9);
        prop_assert!(b.p_hat.dot(&a).abs() <= 1e-9);
        prop_assert!((b.q_hat - q).cross(&a).norm() <= 1e-9, "q̂ − q must be along the normal");
        prop_assert!(!b.inside);
    }

    /// Saturation keeps the direction and bounds the norm.
    #[test]
    fn saturation_keeps_direction(v in vec_in(-10.0, 10.0), max in 0.0f64..5.0) {
        let s = saturate(v, Some(max));
        prop_assert!(s.norm() <= max + 1e-12);
        if v.norm() > max {
            prop_assert!((s.norm() - max).abs() <= 1e-12);
            prop_assert!(s.cross(&v).norm() <= 1e-9 * (1.0 + v.norm()));
            prop_assert!(s.dot(&v) >= 0.0);
        } else {
            prop_assert_eq!(s, v);
        }
        prop_assert_eq!(saturate(v, None), v);
    }
}

#[test]
fn inside_a_sphere_the_push_is_outwards_and_finite() {
    let g = Gains::thesis();
    let centre = Vec3::new(1.0, 0.0, 0.0);
    let sphere = [Obstacle::Sphere {
        centre,
        radius: 0.5,
    }];
    for q in [
        Vec3::new(1.2, 0.0, 0.0),
        Vec3::new(1.0, 0.3, 0.0),
        centre, // exactly at the centre: direction +x by convention
    ] {
        let input = LawInput {
            id: "a",
            q,
            p: Vec3::zeros(),
            neighbours: &[],
            obstacles: &sphere,
            goal: None,
            orientation: None,
        };
        let mut st = LawState::default();
        let out = compute_terms(
            &g,
            &Formation::Lattice,
            Dynamics::DoubleIntegrator,
            &input,
            &mut st,
            0.02,
        )
        .unwrap();
        let outward = if q == centre {
            Vec3::x()
        } else {
            (q - centre).normalize()
        };
        assert!(out.terms.beta.iter().all(|c| c.is_finite()));
        assert!(
            out.terms.beta.dot(&outward) > 0.0,
            "at {q:?} beta = {:?} must point outwards",
            out.terms.beta
        );
        // Purely radial at rest: no sideways component.
        assert!(out.terms.beta.cross(&outward).norm() < 1e-12);
    }
}

#[test]
fn beta_repulsion_by_hand() {
    // Wall z = 0, agent at (0,0,0.2) at rest, defaults (ε 0.1, d_obs 0.4,
    // hβ 0.9, c1β 0.3). q̂ = (0,0,0), q̂ − q = (0,0,−0.2):
    // ‖·‖σ = (√1.004 − 1)/0.1 = 0.0199800, d_β = 0.0796825, z/d_β = 0.2507 < 0.9,
    // φ_β = σ1(0.0199800 − 0.0796825) − 1 = −0.0595964 − 1 = −1.0595964,
    // n̂ = (0,0,−0.2)/√1.004 = (0,0,−0.1996012),
    // beta = 0.3 · −1.0595964 · −0.1996012 = +0.0634490 ẑ.
    let g = Gains::thesis();
    let wall = [Obstacle::Wall {
        point: Vec3::zeros(),
        normal: Vec3::z(),
    }];
    let input = LawInput {
        id: "a",
        q: Vec3::new(0.0, 0.0, 0.2),
        p: Vec3::zeros(),
        neighbours: &[],
        obstacles: &wall,
        goal: None,
        orientation: None,
    };
    let mut st = LawState::default();
    let out = compute_terms(
        &g,
        &Formation::Lattice,
        Dynamics::DoubleIntegrator,
        &input,
        &mut st,
        0.02,
    )
    .unwrap();
    assert_relative_eq!(out.terms.beta.z, 0.063_449_0, epsilon = 1e-6);
    assert_eq!(out.terms.beta.x, 0.0);
}
