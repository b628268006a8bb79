//! Obstacles and their β-agents (Olfati-Saber 2006 §VII).
//!
//! An obstacle acts on an agent through a virtual "β-agent": the point of
//! the obstacle's surface nearest to the agent (`q̂`), moving with the
//! agent's velocity projected onto the surface's tangent plane (`p̂`).
//!
//! Inside a sphere the textbook formula would put the β-agent on the
//! surface but the repulsion `φ_β n̂` would then point *inwards* (n̂ points
//! from the agent to the surface, φ_β < 0). Flockmesh handles that case
//! explicitly: an agent with `‖q_i − y‖ ≤ R` is flagged `inside`, its
//! β-agent is the nearest surface point and `p̂ = P p_i` (μ taken as 1).
//! The law then uses the mirror image of the outside repulsion (the force
//! the agent would feel at its reflection outside the surface), so the push
//! is outwards and continuous across the surface, with the depth clamped so
//! that it does not fade deep inside (see `law::terms`). An agent at the
//! exact centre
//! (`‖q_i − y‖ < 1e-12 m`) has no nearest direction; it uses `a = +x̂`, a
//! fixed choice so that the result is deterministic and finite.

use super::{LawError, Vec3};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// Below this distance from a sphere's centre the direction to the agent
/// is treated as undefined (see the module docs).
pub const CENTRE_EPSILON_M: f64 = 1e-12;

/// A static or moving obstacle, as seen at one instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Obstacle {
    /// A sphere (a cylinder's cross-section for ground robots) of centre `y`
    /// and radius `R ≥ 0`.
    Sphere {
        /// Centre y.
        centre: Vec3,
        /// Radius R (m), finite and `≥ 0` (0 is a point obstacle).
        radius: f64,
    },
    /// An infinite plane through `point` with the given normal. The normal
    /// need not be unit length (it is normalised) but must be nonzero.
    Wall {
        /// A point y on the plane.
        point: Vec3,
        /// The plane's normal a.
        normal: Vec3,
    },
}

/// The β-agent an obstacle presents to one agent.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BetaAgent {
    /// Position q̂ on the obstacle's surface.
    pub q_hat: Vec3,
    /// Velocity p̂, tangent to the surface.
    pub p_hat: Vec3,
    /// The agent is inside (or on) a sphere; the law mirrors the repulsion.
    pub inside: bool,
}

impl Obstacle {
    /// Checks the obstacle's numbers; `index` names it in the error
    /// (`obstacles[2].radius`).
    pub fn validate(&self, index: usize) -> Result<(), LawError> {
        let finite = |v: &Vec3, name: &str| {
            if v.iter().all(|c| c.is_finite()) {
                Ok(())
            } else {
                Err(LawError::NonFinite {
                    field: format!("obstacles[{index}].{name}"),
                })
            }
        };
        match self {
            Obstacle::Sphere { centre, radius } => {
                finite(centre, "centre")?;
                if !radius.is_finite() {
                    return Err(LawError::NonFinite {
                        field: format!("obstacles[{index}].radius"),
                    });
                }
                if *radius < 0.0 {
                    return Err(LawError::Invalid {
                        field: format!("obstacles[{index}].radius"),
                        value: *radius,
                        requirement: "must be >= 0",
                    });
                }
            }
            Obstacle::Wall { point, normal } => {
                finite(point, "point")?;
                finite(normal, "normal")?;
                let n = normal.norm();
                if !(n > 1e-12 && n.is_finite()) {
                    return Err(LawError::Invalid {
                        field: format!("obstacles[{index}].normal"),
                        value: n,
                        requirement: "norm must be > 0",
                    });
                }
            }
        }
        Ok(())
    }

    /// The β-agent for an agent at `q` moving with `p`. Assumes a validated
    /// obstacle (see [`Obstacle::validate`]); never returns NaN for one.
    pub fn beta_agent(&self, q: &Vec3, p: &Vec3) -> BetaAgent {
        match self {
            Obstacle::Sphere { centre, radius } => {
                let offset = q - centre;
                let rho = offset.norm();
                if rho < CENTRE_EPSILON_M {
                    let a = Vec3::x();
                    let proj = Matrix3::identity() - a * a.transpose();
                    return BetaAgent {
                        q_hat: centre + *radius * a,
                        p_hat: proj * p,
                        inside: true,
                    };
                }
                let a = offset / rho;
                let proj = Matrix3::identity() - a * a.transpose();
                let inside = rho <= *radius;
                // μ = R/‖q_i − y‖; q̂ = μ q_i + (1−μ) y = y + R a, written in
                // the second form to avoid the rounding of μ·q_i for large q.
                let mu = if inside { 1.0 } else { radius / rho };
                BetaAgent {
                    q_hat: centre + *radius * a,
                    p_hat: mu * (proj * p),
                    inside,
                }
            }
            Obstacle::Wall { point, normal } => {
                let a = normal.normalize();
                let proj = Matrix3::identity() - a * a.transpose();
                // q̂ = P q_i + (I − P) y.
                BetaAgent {
                    q_hat: proj * q + (a * a.transpose()) * point,
                    p_hat: proj * p,
                    inside: false,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn sphere_beta_agent_by_hand() {
        // Centre (0,0,0), R = 1, agent at (2,0,0) moving (1,1,0):
        // μ = 0.5, a = x̂, q̂ = (1,0,0), P p = (0,1,0), p̂ = (0,0.5,0).
        let s = Obstacle::Sphere {
            centre: Vec3::zeros(),
            radius: 1.0,
        };
        let b = s.beta_agent(&Vec3::new(2.0, 0.0, 0.0), &Vec3::new(1.0, 1.0, 0.0));
        assert_relative_eq!(b.q_hat, Vec3::new(1.0, 0.0, 0.0), epsilon = 1e-15);
        assert_relative_eq!(b.p_hat, Vec3::new(0.0, 0.5, 0.0), epsilon = 1e-15);
        assert!(!b.inside);
    }

    #[test]
    fn inside_and_centre_are_finite() {
        let s = Obstacle::Sphere {
            centre: Vec3::new(1.0, 1.0, 0.0),
            radius: 1.0,
        };
        let b = s.beta_agent(&Vec3::new(1.5, 1.0, 0.0), &Vec3::new(1.0, 1.0, 0.0));
        assert!(b.inside);
        assert_relative_eq!(b.q_hat, Vec3::new(2.0, 1.0, 0.0), epsilon = 1e-15);
        assert_relative_eq!(b.p_hat, Vec3::new(0.0, 1.0, 0.0), epsilon = 1e-15);
        let c = s.beta_agent(&Vec3::new(1.0, 1.0, 0.0), &Vec3::new(1.0, 1.0, 0.0));
        assert!(c.inside);
        assert_relative_eq!(c.q_hat, Vec3::new(2.0, 1.0, 0.0), epsilon = 1e-15);
        assert_relative_eq!(c.p_hat, Vec3::new(0.0, 1.0, 0.0), epsilon = 1e-15);
    }

    #[test]
    fn wall_beta_agent_by_hand() {
        // Plane x = 3 (point (3,0,0), normal (2,0,0) normalised to x̂); agent
        // at (1,2,0) moving (1,1,0): q̂ = (3,2,0), p̂ = (0,1,0).
        let w = Obstacle::Wall {
            point: Vec3::new(3.0, 0.0, 0.0),
            normal: Vec3::new(2.0, 0.0, 0.0),
        };
        let b = w.beta_agent(&Vec3::new(1.0, 2.0, 0.0), &Vec3::new(1.0, 1.0, 0.0));
        assert_relative_eq!(b.q_hat, Vec3::new(3.0, 2.0, 0.0), epsilon = 1e-15);
        assert_relative_eq!(b.p_hat, Vec3::new(0.0, 1.0, 0.0), epsilon = 1e-15);
    }

    #[test]
    fn bad_obstacles_are_named() {
        let s = Obstacle::Sphere {
            centre: Vec3::new(f64::NAN, 0.0, 0.0),
            radius: 1.0,
        };
        assert_eq!(
            s.validate(3).unwrap_err().to_string(),
            "non-finite value in obstacles[3].centre"
        );
        let w = Obstacle::Wall {
            point: Vec3::zeros(),
            normal: Vec3::zeros(),
        };
        assert_eq!(
            w.validate(0).unwrap_err().to_string(),
            "obstacles[0].normal = 0: norm must be > 0"
        );
    }
}
