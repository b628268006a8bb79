//! Desired inter-agent distances: a uniform α-lattice or a shape template.
//!
//! A shape is a map from agent id to a template point; the law only ever
//! uses the distances `d_ij = ‖s_i − s_j‖`, so a template may be translated
//! or rotated freely without changing the formation it asks for (the
//! orientation term, not the template, fixes the heading).

use super::{Gains, LawError, Vec3};
use serde::Serialize;
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// The formation the agents hold.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Formation {
    /// Uniform lattice: `d_ij = gains.d` for every pair.
    #[default]
    Lattice,
    /// Shape template: `d_ij = ‖s_i − s_j‖`.
    Shape {
        /// One point per agent id.
        template: BTreeMap<String, Vec3>,
    },
}

impl Formation {
    /// Desired distance between `i` and `j`.
    ///
    /// For a shape, an id missing from the template has no defined distance;
    /// this infallible form (kept for the contract) then falls back to the
    /// lattice distance `gains.d`. The law itself calls
    /// [`Formation::try_desired_distance`], which reports it instead.
    pub fn desired_distance(&self, gains: &Gains, i: &str, j: &str) -> f64 {
        self.try_desired_distance(gains, i, j).unwrap_or(gains.d)
    }

    /// Whether `id` has a place in this formation: every id in a lattice;
    /// only the template's ids in a shape. A robot without one (a stranger
    /// in range) is no α-neighbour: the safety filter still keeps clear of
    /// it, but it neither pulls on the shape nor makes the law fail.
    pub fn includes(&self, id: &str) -> bool {
        match self {
            Formation::Lattice => true,
            Formation::Shape { template } => template.contains_key(id),
        }
    }

    /// Desired distance between `i` and `j`, or
    /// [`LawError::NotInFormation`] when a shape has no point for one of
    /// them, or [`LawError::InvalidFormation`] when the two points coincide
    /// or are not finite.
    pub fn try_desired_distance(&self, gains: &Gains, i: &str, j: &str) -> Result<f64, LawError> {
        match self {
            Formation::Lattice => Ok(gains.d),
            Formation::Shape { template } => {
                let point = |id: &str| {
                    template
                        .get(id)
                        .ok_or_else(|| LawError::NotInFormation { id: id.to_string() })
                };
                let d = (point(i)? - point(j)?).norm();
                if d.is_finite() && d > 0.0 {
                    Ok(d)
                } else {
                    Err(LawError::InvalidFormation {
                        reason: format!(
                            "template points of {i} and {j} give desired distance {d}, must be finite and > 0"
                        ),
                    })
                }
            }
        }
    }

    /// A shape from a template, checked: at least two points, every point
    /// finite, no two points closer than 1e-9 m.
    pub fn shape(template: BTreeMap<String, Vec3>) -> Result<Self, LawError> {
        if template.len() < 2 {
            return Err(LawError::InvalidFormation {
                reason: format!("a shape needs at least 2 points, got {}", template.len()),
            });
        }
        for (id, s) in &template {
            if !s.iter().all(|c| c.is_finite()) {
                return Err(LawError::NonFinite {
                    field: format!("formation.template[{id}]"),
                });
            }
        }
        let points: Vec<(&String, &Vec3)> = template.iter().collect();
        for (n, (id_i, s_i)) in points.iter().enumerate() {
            for (id_j, s_j) in &points[n + 1..] {
                let dist = (*s_i - *s_j).norm();
                if dist < 1e-9 {
                    return Err(LawError::InvalidFormation {
                        reason: format!(
                            "template points of {id_i} and {id_j} coincide (distance {dist})"
                        ),
                    });
                }
            }
        }
        Ok(Formation::Shape { template })
    }

    /// Regular polygon with `n ≥ 2` vertices and side `d`, in the xy plane,
    /// centred on the origin, vertex `k` at angle `2πk/n` (so vertex 0 lies
    /// on +x). The ids get the vertices in the order given.
    pub fn polygon<S: AsRef<str>>(n: usize, d: f64, ids: &[S]) -> Result<Self, LawError> {
        if n < 2 {
            return Err(LawError::InvalidFormation {
                reason: format!("a polygon needs n >= 2 vertices, got {n}"),
            });
        }
        if !(d.is_finite() && d > 0.0) {
            return Err(LawError::InvalidFormation {
                reason: format!("side d = {d}: must be finite and > 0"),
            });
        }
        if ids.len() != n {
            return Err(LawError::InvalidFormation {
                reason: format!("a {n}-vertex polygon needs {n} ids, got {}", ids.len()),
            });
        }
        // Circumradius of a regular n-gon of side d.
        let radius = d / (2.0 * (PI / n as f64).sin());
        let mut template = BTreeMap::new();
        for (k, id) in ids.iter().enumerate() {
            let angle = 2.0 * PI * k as f64 / n as f64;
            let point = Vec3::new(radius * angle.cos(), radius * angle.sin(), 0.0);
            if template.insert(id.as_ref().to_string(), point).is_some() {
                return Err(LawError::InvalidFormation {
                    reason: format!("id {} appears twice in the polygon", id.as_ref()),
                });
            }
        }
        Formation::shape(template)
    }

    /// Two agents at distance `d`.
    pub fn pair<S: AsRef<str>>(d: f64, ids: &[S]) -> Result<Self, LawError> {
        Formation::polygon(2, d, ids)
    }

    /// Equilateral triangle of side `d`.
    pub fn triangle<S: AsRef<str>>(d: f64, ids: &[S]) -> Result<Self, LawError> {
        Formation::polygon(3, d, ids)
    }

    /// Square of side `d`; the diagonals (√2·d) follow from the template.
    pub fn square<S: AsRef<str>>(d: f64, ids: &[S]) -> Result<Self, LawError> {
        Formation::polygon(4, d, ids)
    }

    /// Regular pentagon of side `d`.
    pub fn pentagon<S: AsRef<str>>(d: f64, ids: &[S]) -> Result<Self, LawError> {
        Formation::polygon(5, d, ids)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn square_diagonal_is_sqrt2_d() {
        let g = Gains::default();
        let f = Formation::square(0.5, &["a", "b", "c", "d"]).unwrap();
        assert_relative_eq!(
            f.try_desired_distance(&g, "a", "b").unwrap(),
            0.5,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            f.try_desired_distance(&g, "b", "c").unwrap(),
            0.5,
            epsilon = 1e-12
        );
        // a and c are opposite vertices: √2 · 0.5 = 0.7071068.
        assert_relative_eq!(
            f.try_desired_distance(&g, "a", "c").unwrap(),
            0.707_106_781_186_547_5,
            epsilon = 1e-12
        );
    }

    #[test]
    fn pentagon_diagonal_is_golden() {
        // The diagonal of a regular pentagon of side d is φ·d = 1.6180340·d.
        let g = Gains::default();
        let f = Formation::pentagon(1.0, &["a", "b", "c", "d", "e"]).unwrap();
        assert_relative_eq!(
            f.try_desired_distance(&g, "a", "b").unwrap(),
            1.0,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            f.try_desired_distance(&g, "a", "c").unwrap(),
            1.618_033_988_749_895,
            epsilon = 1e-12
        );
    }

    #[test]
    fn pair_triangle_lattice() {
        let g = Gains::default();
        let p = Formation::pair(0.9, &["u", "c"]).unwrap();
        assert_relative_eq!(
            p.try_desired_distance(&g, "u", "c").unwrap(),
            0.9,
            epsilon = 1e-12
        );
        let t = Formation::triangle(0.7, &["x", "y", "z"]).unwrap();
        assert_relative_eq!(
            t.try_desired_distance(&g, "x", "z").unwrap(),
            0.7,
            epsilon = 1e-12
        );
        assert_eq!(
            Formation::Lattice.desired_distance(&g, "x", "anything"),
            0.5
        );
    }

    #[test]
    fn missing_id_is_an_error_not_a_panic() {
        let g = Gains::default();
        let t = Formation::triangle(0.7, &["x", "y", "z"]).unwrap();
        let err = t.try_desired_distance(&g, "x", "w").unwrap_err();
        assert_eq!(
            err.to_string(),
            "agent w has no point in the formation template"
        );
        // The infallible form falls back to the lattice distance.
        assert_eq!(t.desired_distance(&g, "x", "w"), 0.5);
    }

    #[test]
    fn bad_constructions_are_refused() {
        assert!(Formation::square(0.5, &["a", "b", "c"]).is_err());
        assert!(Formation::square(-0.5, &["a", "b", "c", "d"]).is_err());
        assert!(Formation::triangle(0.5, &["a", "a", "b"]).is_err());
        let mut t = BTreeMap::new();
        t.insert("a".to_string(), Vec3::zeros());
        t.insert("b".to_string(), Vec3::zeros());
        assert!(Formation::shape(t).is_err());
    }
}
