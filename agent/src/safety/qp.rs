//! The safety filter's quadratic program, solved exactly.
//!
//! `minimise ‖v − v₀‖²  subject to  aₖ·v ≥ bₖ` over `v ∈ ℝ³`: the point of
//! a polyhedron nearest the nominal command. Why an exact enumeration and
//! not a general solver: the problem has three unknowns, so by
//! Carathéodory's theorem its unique optimum is fixed by at most three
//! linearly independent active constraints with non-negative multipliers
//! (the KKT conditions, which are sufficient for this strictly convex
//! problem). Trying the candidate active sets of size 0, 1, 2 and 3 and
//! keeping the first that satisfies every KKT condition is therefore
//! exact and finite — no iteration count, no tolerance on convergence —
//! and on the typical step (nothing active, or one neighbour) it costs a
//! handful of dot products, where an interior-point solver such as
//! `clarabel` took tens of microseconds for the same 3-variable problem
//! (docs/safety.md). The caller keeps `m` small by dropping constraints
//! that the speed limit already implies.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// A half-space `a·v ≥ b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfSpace {
    /// Normal (any length > 0).
    pub a: Vector3<f64>,
    /// Bound.
    pub b: f64,
}

impl HalfSpace {
    /// `a·v − b`: ≥ 0 when `v` satisfies it.
    pub fn slack(&self, v: &Vector3<f64>) -> f64 {
        self.a.dot(v) - self.b
    }
}

/// Feasibility tolerance (m/s): a constraint counts as met within it.
pub const TOLERANCE: f64 = 1e-9;

fn feasible(v: &Vector3<f64>, cons: &[HalfSpace]) -> bool {
    cons.iter()
        .all(|c| c.slack(v) >= -TOLERANCE * (1.0 + c.a.norm()))
}

/// The nearest point to `v0` satisfying every constraint, or `None` when
/// no point does. Deterministic: candidates are tried in index order.
pub fn project(v0: Vector3<f64>, cons: &[HalfSpace]) -> Option<Vector3<f64>> {
    if feasible(&v0, cons) {
        return Some(v0);
    }
    let r: Vec<f64> = cons.iter().map(|c| c.b - c.a.dot(&v0)).collect();
    let m = cons.len();
    // One active constraint: v = v0 + λ a, λ = r / ‖a‖² > 0.
    for k in 0..m {
        let aa = cons[k].a.norm_squared();
        if r[k] <= 0.0 || aa <= f64::EPSILON {
            continue;
        }
        let v = v0 + cons[k].a * (r[k] / aa);
        if feasible(&v, cons) {
            return Some(v);
        }
    }
    // Two: the Gram system for (λk, λl) ≥ 0.
    for k in 0..m {
        for l in k + 1..m {
            let (ak, al) = (cons[k].a, cons[l].a);
            let g = Matrix2::new(ak.dot(&ak), ak.dot(&al), al.dot(&ak), al.dot(&al));
            let det = g.determinant();
            if det.abs() <= 1e-12 * g[(0, 0)] * g[(1, 1)] {
                continue; // parallel normals: covered by a single
            }
            let Some(inv) = g.try_inverse() else { continue };
            let lam = inv * Vector2::new(r[k], r[l]);
            if lam.iter().any(|x| *x < 0.0) {
                continue;
            }
            let v = v0 + ak * lam[0] + al * lam[1];
            if feasible(&v, cons) {
                return Some(v);
            }
        }
    }
    // Three.
    for k in 0..m {
        for l in k + 1..m {
            for n in l + 1..m {
                let a = [cons[k].a, cons[l].a, cons[n].a];
                let g = Matrix3::from_fn(|i, j| a[i].dot(&a[j]));
                let scale = g[(0, 0)] * g[(1, 1)] * g[(2, 2)];
                if g.determinant().abs() <= 1e-12 * scale {
                    continue;
                }
                let Some(inv) = g.try_inverse() else { continue };
                let lam = inv * Vector3::new(r[k], r[l], r[n]);
                if lam.iter().any(|x| *x < 0.0) {
                    continue;
                }
                let v = v0 + a[0] * lam[0] + a[1] * lam[1] + a[2] * lam[2];
                if feasible(&v, cons) {
                    return Some(v);
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn h(a: [f64; 3], b: f64) -> HalfSpace {
        HalfSpace {
            a: Vector3::from(a),
            b,
        }
    }

    #[test]
    fn a_feasible_nominal_is_returned_unchanged() {
        let v0 = Vector3::new(0.3, -0.2, 0.1);
        assert_eq!(project(v0, &[h([1.0, 0.0, 0.0], 0.0)]), Some(v0));
        assert_eq!(project(v0, &[]), Some(v0));
    }

    #[test]
    fn one_two_and_three_active_constraints() {
        let v0 = Vector3::new(-1.0, -1.0, -1.0);
        let x = h([1.0, 0.0, 0.0], 0.0);
        let y = h([0.0, 1.0, 0.0], 0.0);
        let z = h([0.0, 0.0, 1.0], 0.0);
        assert_eq!(project(v0, &[x]), Some(Vector3::new(0.0, -1.0, -1.0)));
        assert_eq!(project(v0, &[x, y]), Some(Vector3::new(0.0, 0.0, -1.0)));
        assert_eq!(project(v0, &[x, y, z]), Some(Vector3::zeros()));
    }

    #[test]
    fn contradicting_constraints_are_infeasible() {
        let v0 = Vector3::new(0.0, 0.0, 0.0);
        let cons = [h([1.0, 0.0, 0.0], 1.0), h([-1.0, 0.0, 0.0], 1.0)];
        assert_eq!(project(v0, &cons), None);
    }

    fn arb_half() -> impl Strategy<Value = HalfSpace> {
        (prop::array::uniform3(-1.0f64..1.0), -1.0f64..0.3)
            .prop_filter("non-zero normal", |(a, _)| Vector3::from(*a).norm() > 1e-3)
            .prop_map(|(a, b)| h(a, b))
    }

    proptest! {
        /// The answer meets every constraint, and no feasible point on the
        /// segment towards a random feasible point is nearer the nominal
        /// (first-order optimality, checked numerically).
        #[test]
        fn the_projection_is_feasible_and_nearest(
            v0 in prop::array::uniform3(-2.0f64..2.0),
            cons in prop::collection::vec(arb_half(), 0..12),
            probe in prop::array::uniform3(-0.05f64..0.05),
        ) {
            let v0 = Vector3::from(v0);
            // v = 0 meets every constraint with b ≤ 0; with some b > 0 the
            // set may be empty, which `project` must then say.
            match project(v0, &cons) {
                Some(v) => {
                    prop_assert!(feasible(&v, &cons));
                    let d = (v - v0).norm();
                    for t in [0.25, 0.5, 1.0] {
                        let w = v + Vector3::from(probe) * t;
                        if feasible(&w, &cons) {
                            prop_assert!((w - v0).norm() >= d - 1e-9,
                                "{w:?} is nearer {v0:?} than {v:?}");
                        }
                    }
                }
                None => {
                    prop_assert!(cons.iter().any(|c| c.b > 0.0),
                        "infeasible although v = 0 meets every constraint");
                }
            }
        }
    }
}
