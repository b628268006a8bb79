//! The scalar building blocks of the flocking law (DESIGN.md §3): the
//! σ-norm and its gradient, the bump function, σ1, the action functions φ,
//! φ_α and φ_β.
//!
//! They are kept as free functions of plain numbers so that each one can be
//! checked against a value worked by hand, and so that the simulator's
//! metrics can reuse them without building a controller.
//!
//! The σ-norm is evaluated as `‖z‖² / (1 + √(1+ε‖z‖²))`, which is
//! algebraically identical to `(√(1+ε‖z‖²) − 1)/ε` but does not lose digits
//! to cancellation when `ε‖z‖²` is small.

use super::Vec3;
use std::f64::consts::PI;

/// σ-norm of a vector: `‖z‖σ = (√(1+ε‖z‖²) − 1)/ε`.
///
/// Unlike `‖z‖` it is differentiable at `z = 0`, which is why the law uses
/// it for every distance fed to a potential.
pub fn sigma_norm(z: &Vec3, epsilon: f64) -> f64 {
    sigma_norm_of_squared(z.norm_squared(), epsilon)
}

/// σ-norm of a scalar distance `s ≥ 0` (used for `r_α = ‖r‖σ`,
/// `d_α = ‖d_ij‖σ`, `d_β = ‖d_obs‖σ`).
pub fn sigma_norm_scalar(s: f64, epsilon: f64) -> f64 {
    sigma_norm_of_squared(s * s, epsilon)
}

/// σ-norm from the squared Euclidean norm, in the cancellation-free form.
pub(crate) fn sigma_norm_of_squared(norm_squared: f64, epsilon: f64) -> f64 {
    norm_squared / (1.0 + (1.0 + epsilon * norm_squared).sqrt())
}

/// Gradient of the σ-norm: `σ_ε(z) = z / √(1+ε‖z‖²)`.
///
/// This is the direction `n_ij` (or `n̂_ik`) along which a pair interacts.
/// It is zero at `z = 0` and its length stays below `1/√ε`.
pub fn sigma_grad(z: &Vec3, epsilon: f64) -> Vec3 {
    z / (1.0 + epsilon * z.norm_squared()).sqrt()
}

/// Bump function `ρ_h(z)`: 1 on `[0, h)`, `½[1 + cos(π(z−h)/(1−h))]` on
/// `[h, 1]`, 0 otherwise (including negative `z`).
///
/// It gives the potentials a smooth (C¹) cut-off at the interaction range.
/// `h` must lie in `(0, 1)`; the gains validation guarantees it.
pub fn bump(z: f64, h: f64) -> f64 {
    if (0.0..h).contains(&z) {
        1.0
    } else if (h..=1.0).contains(&z) {
        0.5 * (1.0 + (PI * (z - h) / (1.0 - h)).cos())
    } else {
        0.0
    }
}

/// Scalar `σ1(z) = z / √(1+z²)`, a smooth saturation to `(−1, 1)`.
pub fn sigma1(z: f64) -> f64 {
    z / (1.0 + z * z).sqrt()
}

/// Vector `σ1(z) = z / √(1+‖z‖²)`, used by the "sigma" navigation form.
pub fn sigma1_vec(z: &Vec3) -> Vec3 {
    z / (1.0 + z.norm_squared()).sqrt()
}

/// The offset `c = |a−b| / √(4ab)` that makes `φ(0) = 0`.
pub fn phi_c(a: f64, b: f64) -> f64 {
    (a - b).abs() / (4.0 * a * b).sqrt()
}

/// Uneven sigmoid `φ(z) = ½[(a+b) σ1(z+c) + (a−b)]` with `0 < a ≤ b`.
///
/// It tends to `a` (attraction) for large `z`, to `−b` (repulsion) for very
/// negative `z`, and vanishes at `z = 0`.
pub fn phi(z: f64, a: f64, b: f64) -> f64 {
    let c = phi_c(a, b);
    0.5 * ((a + b) * sigma1(z + c) + (a - b))
}

/// Pairwise action function `φ_α(z) = ρ_hα(z/r_α) φ(z − d_α)`.
///
/// `z` is the σ-norm of the separation, `r_alpha = ‖r‖σ` and
/// `d_alpha = ‖d_ij‖σ` for the pair in question.
pub fn phi_alpha(z: f64, r_alpha: f64, d_alpha: f64, h_alpha: f64, a: f64, b: f64) -> f64 {
    let rho = bump(z / r_alpha, h_alpha);
    // An exact 0 beyond the range (not −0 from 0 × a negative φ).
    if rho == 0.0 {
        0.0
    } else {
        rho * phi(z - d_alpha, a, b)
    }
}

/// Obstacle repulsion `φ_β(z) = ρ_hβ(z/d_β)(σ1(z − d_β) − 1)`.
///
/// It is never positive (obstacles only repel) and vanishes from
/// `z = d_β = ‖d_obs‖σ` on.
pub fn phi_beta(z: f64, d_beta: f64, h_beta: f64) -> f64 {
    let rho = bump(z / d_beta, h_beta);
    if rho == 0.0 {
        0.0
    } else {
        rho * (sigma1(z - d_beta) - 1.0)
    }
}

/// Wraps an angle into `(−π, π]`.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let wrapped = (angle_rad + PI).rem_euclid(2.0 * PI) - PI;
    if wrapped <= -PI {
        wrapped + 2.0 * PI
    } else {
        wrapped
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn sigma_norm_by_hand() {
        // z = (3, 4, 0), ‖z‖² = 25, ε = 0.1: √(1 + 2.5) = √3.5 = 1.8708287,
        // (1.8708287 − 1)/0.1 = 8.708287.
        let z = Vec3::new(3.0, 4.0, 0.0);
        assert_relative_eq!(sigma_norm(&z, 0.1), 8.708_286_933_869_7, epsilon = 1e-12);
        // Scalar form: ‖0.5‖σ with ε = 0.1: √(1.025) = 1.01242284, → 0.1242284.
        assert_relative_eq!(
            sigma_norm_scalar(0.5, 0.1),
            0.124_228_365_658_292,
            epsilon = 1e-12
        );
        // r = 3.5: √(1 + 1.225) = √2.225 = 1.4916434, → 4.916434.
        assert_relative_eq!(
            sigma_norm_scalar(3.5, 0.1),
            4.916_433_890_176_3,
            epsilon = 1e-12
        );
        assert_eq!(sigma_norm(&Vec3::zeros(), 0.1), 0.0);
        // The closed form and the cancellation-free form agree.
        let direct = ((1.0 + 0.1 * 25.0_f64).sqrt() - 1.0) / 0.1;
        assert_relative_eq!(sigma_norm(&z, 0.1), direct, epsilon = 1e-12);
    }

    #[test]
    fn sigma_grad_by_hand() {
        // z = (3, 4, 0), ε = 0.1: z / √3.5 = (3, 4, 0)/1.8708287 = (1.6035675, 2.1380899, 0).
        let g = sigma_grad(&Vec3::new(3.0, 4.0, 0.0), 0.1);
        assert_relative_eq!(g.x, 1.603_567_451_474_546, epsilon = 1e-12);
        assert_relative_eq!(g.y, 2.138_089_935_299_395, epsilon = 1e-12);
        assert_eq!(g.z, 0.0);
        assert_eq!(sigma_grad(&Vec3::zeros(), 0.1), Vec3::zeros());
    }

    #[test]
    fn bump_on_each_branch() {
        let h = 0.2;
        // Below h: 1.
        assert_eq!(bump(0.0, h), 1.0);
        assert_eq!(bump(0.1, h), 1.0);
        // At h: ½[1 + cos 0] = 1.
        assert_relative_eq!(bump(0.2, h), 1.0, epsilon = 1e-15);
        // Middle of the transition, z = 0.6: π·0.4/0.8 = π/2, ½[1 + 0] = 0.5.
        assert_relative_eq!(bump(0.6, h), 0.5, epsilon = 1e-15);
        // z = 0.4: π·0.2/0.8 = π/4, ½[1 + 0.7071068] = 0.8535534.
        assert_relative_eq!(bump(0.4, h), 0.853_553_390_593_273_7, epsilon = 1e-15);
        // At 1: ½[1 + cos π] = 0.
        assert_relative_eq!(bump(1.0, h), 0.0, epsilon = 1e-15);
        // Beyond 1 and below 0: 0.
        assert_eq!(bump(1.0001, h), 0.0);
        assert_eq!(bump(-0.1, h), 0.0);
    }

    #[test]
    fn sigma1_by_hand() {
        // 1/√2 = 0.70710678; −3/√10 = −0.9486833.
        assert_relative_eq!(
            sigma1(1.0),
            std::f64::consts::FRAC_1_SQRT_2,
            epsilon = 1e-15
        );
        assert_relative_eq!(sigma1(-3.0), -0.948_683_298_050_513_8, epsilon = 1e-15);
        assert_eq!(sigma1(0.0), 0.0);
        // Vector: (3, 4, 0)/√26 = (0.5883484, 0.7844645, 0).
        let v = sigma1_vec(&Vec3::new(3.0, 4.0, 0.0));
        assert_relative_eq!(v.x, 0.588_348_405_414_552, epsilon = 1e-12);
        assert_relative_eq!(v.y, 0.784_464_540_552_736, epsilon = 1e-12);
    }

    #[test]
    fn c_and_phi_by_hand() {
        // a = b: c = 0, φ(z) = 5 σ1(z): φ(1) = 5/√2 = 3.5355339.
        assert_eq!(phi_c(5.0, 5.0), 0.0);
        assert_relative_eq!(phi(1.0, 5.0, 5.0), 3.535_533_905_932_737_6, epsilon = 1e-12);
        // a = 1, b = 4: c = 3/√16 = 0.75.
        assert_relative_eq!(phi_c(1.0, 4.0), 0.75, epsilon = 1e-15);
        // φ(1) = ½[5 σ1(1.75) − 3]; σ1(1.75) = 1.75/√4.0625 = 0.86824314,
        // → ½[4.3412157 − 3] = 0.67060786.
        assert_relative_eq!(phi(1.0, 1.0, 4.0), 0.670_607_855_311_148, epsilon = 1e-12);
        // Limits: φ → a for large z, → −b for very negative z.
        assert_relative_eq!(phi(1e9, 1.0, 4.0), 1.0, epsilon = 1e-9);
        assert_relative_eq!(phi(-1e9, 1.0, 4.0), -4.0, epsilon = 1e-9);
    }

    #[test]
    fn phi_vanishes_at_zero() {
        // a = b: σ1(0) = 0 → 0. a ≠ b: ½[(a+b) σ1(c) + a − b] with
        // σ1(c) = c/√(1+c²) = |a−b|/(a+b) exactly, so it cancels.
        assert_eq!(phi(0.0, 5.0, 5.0), 0.0);
        assert_relative_eq!(phi(0.0, 1.0, 4.0), 0.0, epsilon = 1e-15);
        assert_relative_eq!(phi(0.0, 2.0, 7.0), 0.0, epsilon = 1e-15);
    }

    #[test]
    fn phi_alpha_by_hand() {
        // Table 6.1: ε = 0.1, d = 0.5, r = 3.5, hα = 0.2, a = b = 5.
        // d_α = 0.1242284, r_α = 4.9164339.
        let (ra, da) = (sigma_norm_scalar(3.5, 0.1), sigma_norm_scalar(0.5, 0.1));
        // At z = d_α: φ(0) = 0.
        assert_relative_eq!(phi_alpha(da, ra, da, 0.2, 5.0, 5.0), 0.0, epsilon = 1e-15);
        // Separation 1 m: z = ‖1‖σ = (√1.1 − 1)/0.1 = 0.4880885; z/r_α = 0.0992769 < h,
        // so ρ = 1; φ(0.4880885 − 0.1242284 = 0.3638601) = 5·0.3638601/√1.1323942
        // = 5·0.3419288 = 1.7096438.
        let z = sigma_norm_scalar(1.0, 0.1);
        assert_relative_eq!(z, 0.488_088_481_701_516, epsilon = 1e-12);
        assert_relative_eq!(
            phi_alpha(z, ra, da, 0.2, 5.0, 5.0),
            1.709_643_8,
            epsilon = 1e-6
        );
        // z = 0.6 r_α: ρ = ½ (middle of the transition); φ(0.6·4.9164339 − 0.1242284
        // = 2.8256319) = 5·2.8256319/√8.9841960 = 5·0.9427054 = 4.7135269, × ½ = 2.3567635.
        let z = 0.6 * ra;
        assert_relative_eq!(
            phi_alpha(z, ra, da, 0.2, 5.0, 5.0),
            2.356_763_5,
            epsilon = 1e-6
        );
        // Beyond r_α: 0.
        assert_eq!(phi_alpha(1.01 * ra, ra, da, 0.2, 5.0, 5.0), 0.0);
    }

    #[test]
    fn a_ij_by_hand() {
        // a_ij = ρ_hα(‖q_j − q_i‖σ / r_α). Separation 1 m: z/r_α = 0.0992775 < 0.2 → 1.
        let ra = sigma_norm_scalar(3.5, 0.1);
        assert_eq!(bump(sigma_norm_scalar(1.0, 0.1) / ra, 0.2), 1.0);
        // Separation 3 m: ‖3‖σ = (√1.9 − 1)/0.1 = 3.7840488, /4.9164339 = 0.7696735;
        // π(0.7696735 − 0.2)/0.8 = 2.2371025, cos = −0.6180865, ½(1 − 0.6180865) = 0.1909568.
        let aij = bump(sigma_norm_scalar(3.0, 0.1) / ra, 0.2);
        assert_relative_eq!(aij, 0.190_956_8, epsilon = 1e-6);
    }

    #[test]
    fn phi_beta_and_b_ik_by_hand() {
        // d_obs = 0.4, ε = 0.1: d_β = (√1.016 − 1)/0.1 = 0.0796825; hβ = 0.9.
        let db = sigma_norm_scalar(0.4, 0.1);
        assert_relative_eq!(db, 0.079_682_534_7, epsilon = 1e-9);
        // z = 0: ρ(0) = 1, σ1(−0.0796825) − 1 = −0.0794308 − 1 = −1.0794308.
        assert_relative_eq!(phi_beta(0.0, db, 0.9), -1.079_430_8, epsilon = 1e-6);
        // z = 0.5 d_β (< hβ): ρ = 1, σ1(−0.0398413) = −0.0398097, → −1.0398097.
        assert_relative_eq!(phi_beta(0.5 * db, db, 0.9), -1.039_809_7, epsilon = 1e-6);
        // z = 0.95 d_β: ρ = ½[1 + cos(π·0.05/0.1)] = ½; σ1(−0.0039841) = −0.0039841,
        // → ½·(−1.0039841) = −0.5019920.
        assert_relative_eq!(phi_beta(0.95 * db, db, 0.9), -0.501_992_0, epsilon = 1e-6);
        // b_ik at the same point is the bump alone: ½.
        assert_relative_eq!(bump(0.95, 0.9), 0.5, epsilon = 1e-12);
        // At and beyond d_β: 0.
        assert_relative_eq!(phi_beta(db, db, 0.9), 0.0, epsilon = 1e-15);
        assert_eq!(phi_beta(2.0 * db, db, 0.9), 0.0);
    }

    #[test]
    fn wrap_angle_range() {
        assert_relative_eq!(wrap_angle(PI), PI, epsilon = 1e-15);
        assert_relative_eq!(wrap_angle(-PI), PI, epsilon = 1e-15);
        assert_relative_eq!(wrap_angle(3.0 * PI / 2.0), -PI / 2.0, epsilon = 1e-12);
        // 170° − (−170°) = 340° → −20°.
        let alpha = wrap_angle(170f64.to_radians() - (-170f64).to_radians());
        assert_relative_eq!(alpha, (-20f64).to_radians(), epsilon = 1e-12);
        assert_eq!(wrap_angle(0.25), 0.25);
    }
}
