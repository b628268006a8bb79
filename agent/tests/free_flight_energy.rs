//! Free flight of the double integrator (Olfati-Saber 2006, Theorem 1):
//! with no integral term, goal or obstacle, the Hamiltonian
//! `H = c1α V(q) + ½ Σ ‖p_i‖²`, `V = ½ Σ_i Σ_{j≠i} ψ_α(‖q_j − q_i‖σ)`,
//! `ψ_α(z) = ∫_{d_α}^{z} φ_α(s) ds`, never increases:
//! `dH/dt = −½ c2α Σ_i Σ_j a_ij ‖p_j − p_i‖² ≤ 0`.
//!
//! The agents are integrated with classical RK4 at dt = 5 ms, ψ_α by
//! adaptive Simpson to 1e-13 per pair. Tolerance per step: 1e-9. The true
//! H decreases at rate `½ c2α Σ a_ij ‖p_j − p_i‖²`, which is zero only when
//! all velocities agree, so a spurious rise can only come from the RK4
//! local error (the law is C¹, so O(dt³) ≈ 1e-7·C in a step that crosses a
//! kink of the bump and O(dt⁵) ≈ 3e-12·C elsewhere, with C of order the
//! accelerations' derivatives, < 1 here) or from the quadrature (≤ 1e-12
//! for ten pairs). In practice the largest rise observed with these
//! configurations is 0 (H is strictly monotone), so 1e-9 leaves room for
//! platform rounding while a sign error in the law (tried: flipping the
//! consensus term) raises H by ~1e-2 in the first step. The total must
//! also drop by more than 1 %, so the test cannot pass on a frozen
//! simulation.

mod common;

use common::{flock_terms, ids};
use flockmesh_agent::law::sigma::{phi_alpha, sigma_norm, sigma_norm_scalar};
use flockmesh_agent::law::{Dynamics, Formation, Gains, GainsConfig, Vec3};

fn simpson(a: f64, b: f64, fa: f64, fm: f64, fb: f64) -> f64 {
    (b - a) / 6.0 * (fa + 4.0 * fm + fb)
}

#[allow(clippy::too_many_arguments)]
fn adaptive(
    f: &dyn Fn(f64) -> f64,
    a: f64,
    b: f64,
    fa: f64,
    fm: f64,
    fb: f64,
    whole: f64,
    tol: f64,
    depth: u32,
) -> f64 {
    let m = 0.5 * (a + b);
    let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
    let (flm, frm) = (f(lm), f(rm));
    let left = simpson(a, m, fa, flm, fm);
    let right = simpson(m, b, fm, frm, fb);
    if depth == 0 || (left + right - whole).abs() <= 15.0 * tol {
        left + right + (left + right - whole) / 15.0
    } else {
        adaptive(f, a, m, fa, flm, fm, left, tol / 2.0, depth - 1)
            + adaptive(f, m, b, fm, frm, fb, right, tol / 2.0, depth - 1)
    }
}

/// ∫_a^b f by adaptive Simpson.
fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    let whole = simpson(a, b, fa, fm, fb);
    adaptive(f, a, b, fa, fm, fb, whole, tol, 40)
}

fn psi_alpha(g: &Gains, z: f64, d_ij: f64) -> f64 {
    let ra = sigma_norm_scalar(g.r, g.epsilon);
    let da = sigma_norm_scalar(d_ij, g.epsilon);
    // φ_α vanishes beyond r_α, so ψ_α is constant there.
    let upper = z.min(ra);
    let f = |s: f64| phi_alpha(s, ra, da, g.h_alpha, g.a, g.b);
    integrate(&f, da, upper, 1e-13)
}

fn hamiltonian(g: &Gains, formation: &Formation, ids: &[String], qs: &[Vec3], ps: &[Vec3]) -> f64 {
    let mut v = 0.0;
    for i in 0..qs.len() {
        for j in (i + 1)..qs.len() {
            let d_ij = formation.try_desired_distance(g, &ids[i], &ids[j]).unwrap();
            // ½ Σ_i Σ_{j≠i} = Σ_{i<j}: ψ_α(‖q_j − q_i‖σ) is symmetric.
            v += psi_alpha(g, sigma_norm(&(qs[j] - qs[i]), g.epsilon), d_ij);
        }
    }
    let kinetic: f64 = ps.iter().map(|p| 0.5 * p.norm_squared()).sum();
    g.c1_alpha * v + kinetic
}

fn accelerations(
    g: &Gains,
    formation: &Formation,
    ids: &[String],
    qs: &[Vec3],
    ps: &[Vec3],
) -> Vec<Vec3> {
    (0..qs.len())
        .map(|i| flock_terms(g, formation, Dynamics::DoubleIntegrator, ids, qs, ps, i).total)
        .collect()
}

fn rk4(g: &Gains, f: &Formation, ids: &[String], qs: &mut [Vec3], ps: &mut [Vec3], dt: f64) {
    let n = qs.len();
    let add = |a: &[Vec3], b: &[Vec3], s: f64| -> Vec<Vec3> {
        a.iter().zip(b).map(|(x, y)| x + y * s).collect()
    };
    let k1q = ps.to_vec();
    let k1p = accelerations(g, f, ids, qs, ps);
    let (q2, p2) = (add(qs, &k1q, dt / 2.0), add(ps, &k1p, dt / 2.0));
    let k2q = p2.clone();
    let k2p = accelerations(g, f, ids, &q2, &p2);
    let (q3, p3) = (add(qs, &k2q, dt / 2.0), add(ps, &k2p, dt / 2.0));
    let k3q = p3.clone();
    let k3p = accelerations(g, f, ids, &q3, &p3);
    let (q4, p4) = (add(qs, &k3q, dt), add(ps, &k3p, dt));
    let k4p = accelerations(g, f, ids, &q4, &p4);
    let k4q = p4;
    for i in 0..n {
        qs[i] += (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]) * (dt / 6.0);
        ps[i] += (k1p[i] + 2.0 * k2p[i] + 2.0 * k3p[i] + k4p[i]) * (dt / 6.0);
    }
}

fn run(formation: Formation, mut qs: Vec<Vec3>, mut ps: Vec<Vec3>, seconds: f64) {
    let g = GainsConfig {
        c3_alpha: Some(0.0),
        ..GainsConfig::thesis()
    }
    .resolve()
    .unwrap();
    let ids = ids(qs.len());
    let dt = 0.005;
    let h0 = hamiltonian(&g, &formation, &ids, &qs, &ps);
    let mut h_prev = h0;
    let mut worst_increase = 0.0f64;
    let steps = (seconds / dt) as usize;
    for step in 0..steps {
        rk4(&g, &formation, &ids, &mut qs, &mut ps, dt);
        let h = hamiltonian(&g, &formation, &ids, &qs, &ps);
        worst_increase = worst_increase.max(h - h_prev);
        assert!(
            h <= h_prev + 1e-9,
            "H rose from {h_prev} to {h} at step {step} (t = {:.3} s)",
            step as f64 * dt
        );
        h_prev = h;
    }
    assert!(
        h_prev < 0.99 * h0,
        "H only went from {h0} to {h_prev}: nothing dissipated (worst rise {worst_increase:e})"
    );
}

#[test]
fn lattice_energy_never_increases() {
    // Five agents, one of them (a4) leaving the range r = 3.5 of a0, so the
    // cut-off is crossed during the run.
    let qs = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.2, 0.1, 0.0),
        Vec3::new(0.3, 1.4, 0.2),
        Vec3::new(1.5, 1.3, -0.1),
        Vec3::new(3.3, -0.5, 0.0),
    ];
    let ps = vec![
        Vec3::new(0.3, -0.2, 0.0),
        Vec3::new(-0.1, 0.4, 0.1),
        Vec3::zeros(),
        Vec3::new(0.2, 0.2, -0.2),
        Vec3::new(0.6, 0.0, 0.0),
    ];
    run(Formation::Lattice, qs, ps, 8.0);
}

#[test]
fn square_shape_energy_never_increases() {
    let ids = ["a0", "a1", "a2", "a3"];
    let formation = Formation::square(0.5, &ids).unwrap();
    let qs = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.2, 0.9, 0.0),
        Vec3::new(1.1, 0.7, 0.0),
        Vec3::new(0.8, -0.3, 0.0),
    ];
    let ps = vec![
        Vec3::new(0.2, 0.0, 0.0),
        Vec3::zeros(),
        Vec3::new(0.0, -0.3, 0.0),
        Vec3::new(-0.1, 0.1, 0.0),
    ];
    run(formation, qs, ps, 8.0);
}
