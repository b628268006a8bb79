//! Field paths and the semantic checks every message passes before it is
//! encoded and after it is decoded.
//!
//! Errors name the exact field, e.g. `Assignment.clusters[2].centre[1]`, so a
//! log line points at the broken value. The same [`Segment`] rendering is
//! used by the wire decoder, so a NaN rejected while decoding and a NaN
//! rejected by [`Message::validate`](crate::Message::validate) report the
//! same path.

use std::collections::BTreeSet;
use std::fmt;

/// One step of a field path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Segment {
    /// A struct field: `.name`.
    Field(&'static str),
    /// A sequence or array element: `[i]`.
    Index(usize),
    /// The payload of an enum variant: `.Variant`.
    Variant(&'static str),
}

/// Renders `root` followed by `segments`, e.g. `Goal.waypoints[3].q[0]`.
pub(crate) fn render<'a>(root: &str, segments: impl IntoIterator<Item = &'a Segment>) -> String {
    use fmt::Write as _;
    let mut out = String::from(root);
    for seg in segments {
        // Writing into a String cannot fail.
        let _ = match seg {
            Segment::Field(name) | Segment::Variant(name) => write!(out, ".{name}"),
            Segment::Index(i) => write!(out, "[{i}]"),
        };
    }
    out
}

/// A field path built on the stack while validating: a linked list from the
/// leaf to the message root, rendered only when an error is reported.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Path<'a> {
    root: &'static str,
    parent: Option<&'a Path<'a>>,
    segment: Option<Segment>,
}

impl<'a> Path<'a> {
    /// The path of a whole message.
    pub(crate) fn root(name: &'static str) -> Self {
        Self {
            root: name,
            parent: None,
            segment: None,
        }
    }

    pub(crate) fn field(&'a self, name: &'static str) -> Path<'a> {
        self.child(Segment::Field(name))
    }

    pub(crate) fn index(&'a self, i: usize) -> Path<'a> {
        self.child(Segment::Index(i))
    }

    pub(crate) fn variant(&'a self, name: &'static str) -> Path<'a> {
        self.child(Segment::Variant(name))
    }

    fn child(&'a self, segment: Segment) -> Path<'a> {
        Path {
            root: self.root,
            parent: Some(self),
            segment: Some(segment),
        }
    }

    fn render(&self) -> String {
        let mut segments = Vec::new();
        let mut node = Some(self);
        while let Some(p) = node {
            segments.extend(p.segment);
            node = p.parent;
        }
        segments.reverse();
        render(self.root, &segments)
    }

    /// An error at this path.
    pub(crate) fn error(&self, violation: Violation) -> ValidationError {
        ValidationError {
            path: self.render(),
            violation,
        }
    }
}

/// What is wrong with a field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Violation {
    /// A float is NaN or infinite.
    #[error("not finite ({value})")]
    NotFinite {
        /// The value (NaN, inf or -inf).
        value: f64,
    },
    /// A sequence or string is longer than its bound.
    #[error("length {len} exceeds the bound {max}")]
    TooLong {
        /// The length found (elements, or bytes for a string).
        len: usize,
        /// The bound (see [`limits`](crate::limits)).
        max: usize,
    },
    /// A value that must be strictly positive is not.
    #[error("must be > 0, got {value}")]
    NotPositive {
        /// The value.
        value: f64,
    },
    /// A value that must be non-negative is negative.
    #[error("must be >= 0, got {value}")]
    Negative {
        /// The value.
        value: f64,
    },
    /// A vector that must be non-zero is zero.
    #[error("must be a non-zero vector, got [{}, {}, {}]", .value[0], .value[1], .value[2])]
    ZeroVector {
        /// The vector.
        value: [f64; 3],
    },
    /// A time in a sequence does not increase.
    #[error("must be greater than the previous value {previous}, got {value}")]
    NotIncreasing {
        /// The previous element's value.
        previous: f64,
        /// This element's value.
        value: f64,
    },
    /// An id list that must be strictly ascending is out of order.
    #[error("must be sorted ascending: {id:?} comes after {previous:?}")]
    NotSorted {
        /// The previous element.
        previous: String,
        /// This element.
        id: String,
    },
    /// An id appears twice where ids must be unique.
    #[error("duplicate id {id:?}")]
    Duplicate {
        /// The repeated id.
        id: String,
    },
    /// A finite number beyond what a physical fleet can mean (see the
    /// physical bounds in [`limits`](crate::limits)).
    #[error("{value:e} is beyond the physical bound ±{bound} {unit}")]
    OutOfBounds {
        /// The value.
        value: f64,
        /// The bound.
        bound: f64,
        /// Its unit (`m`, `m/s`).
        unit: &'static str,
    },
    /// A fraction (a battery level, a link quality) outside `[0, 1]`.
    #[error("must be a fraction in [0, 1], got {value}")]
    NotFraction {
        /// The value.
        value: f64,
    },
    /// A list that must be as long as another is not.
    #[error("length {len} does not match the {expected} it must have")]
    LengthMismatch {
        /// The length found.
        len: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A direction too short to have one.
    #[error("a direction of norm {norm:e} is too short (at least {min:e})")]
    TooShort {
        /// Its norm.
        norm: f64,
        /// [`MIN_DIRECTION_NORM`](crate::limits::MIN_DIRECTION_NORM).
        min: f64,
    },
}

impl Violation {
    /// Whether this is a finite value out of its physical bounds (rather
    /// than a malformed one): what a receiver counts as implausible.
    pub fn is_implausible(&self) -> bool {
        matches!(
            self,
            Violation::OutOfBounds { .. }
                | Violation::TooShort { .. }
                | Violation::NotFraction { .. }
        )
    }
}

/// A message field that breaks a rule, with its path.
///
/// Displays as `<path>: <violation>`, e.g.
/// `Assignment.clusters[2].centre[1]: not finite (NaN)`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {violation}")]
pub struct ValidationError {
    /// The field path, starting with the message name.
    pub path: String,
    /// What is wrong.
    pub violation: Violation,
}

pub(crate) type Check = Result<(), ValidationError>;

pub(crate) fn finite(value: f64, path: &Path<'_>) -> Check {
    if value.is_finite() {
        Ok(())
    } else {
        Err(path.error(Violation::NotFinite { value }))
    }
}

pub(crate) fn positive(value: f64, path: &Path<'_>) -> Check {
    finite(value, path)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(path.error(Violation::NotPositive { value }))
    }
}

pub(crate) fn non_negative(value: f64, path: &Path<'_>) -> Check {
    finite(value, path)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(path.error(Violation::Negative { value }))
    }
}

pub(crate) fn vec3(value: &[f64; 3], path: &Path<'_>) -> Check {
    for (i, &c) in value.iter().enumerate() {
        finite(c, &path.index(i))?;
    }
    Ok(())
}

/// Finite and within `±bound` on every axis.
fn bounded_vec3(value: &[f64; 3], bound: f64, unit: &'static str, path: &Path<'_>) -> Check {
    for (i, &c) in value.iter().enumerate() {
        let at = path.index(i);
        finite(c, &at)?;
        if c.abs() > bound {
            return Err(at.error(Violation::OutOfBounds {
                value: c,
                bound,
                unit,
            }));
        }
    }
    Ok(())
}

/// A position: finite, within [`MAX_POSITION_M`](crate::limits::MAX_POSITION_M) per axis.
pub(crate) fn position(value: &[f64; 3], path: &Path<'_>) -> Check {
    bounded_vec3(value, crate::limits::MAX_POSITION_M, "m", path)
}

/// A velocity: finite, within [`MAX_SPEED_M_S`](crate::limits::MAX_SPEED_M_S) per axis.
pub(crate) fn velocity(value: &[f64; 3], path: &Path<'_>) -> Check {
    bounded_vec3(value, crate::limits::MAX_SPEED_M_S, "m/s", path)
}

/// A length: positive and at most [`MAX_LENGTH_M`](crate::limits::MAX_LENGTH_M).
pub(crate) fn length(value: f64, path: &Path<'_>) -> Check {
    positive(value, path)?;
    let bound = crate::limits::MAX_LENGTH_M;
    if value > bound {
        return Err(path.error(Violation::OutOfBounds {
            value,
            bound,
            unit: "m",
        }));
    }
    Ok(())
}

/// A direction (normalised by the receiver): not zero, not shorter than
/// [`MIN_DIRECTION_NORM`](crate::limits::MIN_DIRECTION_NORM), its
/// components within the position bound (so the norm cannot overflow).
pub(crate) fn direction(value: &[f64; 3], path: &Path<'_>) -> Check {
    bounded_vec3(value, crate::limits::MAX_POSITION_M, "", path)?;
    if value.iter().all(|&c| c == 0.0) {
        return Err(path.error(Violation::ZeroVector { value: *value }));
    }
    let norm = value.iter().map(|c| c * c).sum::<f64>().sqrt();
    let min = crate::limits::MIN_DIRECTION_NORM;
    if norm < min {
        return Err(path.error(Violation::TooShort { norm, min }));
    }
    Ok(())
}

/// A fraction (battery, link quality): finite, in `[0, 1]`.
pub(crate) fn fraction(value: f64, path: &Path<'_>) -> Check {
    finite(value, path)?;
    if !(0.0..=1.0).contains(&value) {
        return Err(path.error(Violation::NotFraction { value }));
    }
    Ok(())
}

pub(crate) fn max_len(len: usize, max: usize, path: &Path<'_>) -> Check {
    if len <= max {
        Ok(())
    } else {
        Err(path.error(Violation::TooLong { len, max }))
    }
}

/// Tracks ids that must be unique within one message.
#[derive(Debug, Default)]
pub(crate) struct Unique<'a> {
    seen: BTreeSet<&'a str>,
}

impl<'a> Unique<'a> {
    pub(crate) fn insert(&mut self, id: &'a str, path: &Path<'_>) -> Check {
        if self.seen.insert(id) {
            Ok(())
        } else {
            Err(path.error(Violation::Duplicate { id: id.to_owned() }))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_render_fields_indices_and_variants() {
        let root = Path::root("Assignment");
        let clusters = root.field("clusters");
        let c2 = clusters.index(2);
        let centre = c2.field("centre");
        let err = vec3(&[0.0, f64::NAN, 0.0], &centre).unwrap_err();
        assert_eq!(
            err.to_string(),
            "Assignment.clusters[2].centre[1]: not finite (NaN)"
        );
        let shape = root.field("shape");
        let sphere = shape.variant("Sphere");
        let e = positive(-1.0, &sphere.field("radius")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "Assignment.shape.Sphere.radius: must be > 0, got -1"
        );
        assert_eq!(
            root.error(Violation::Negative { value: -0.5 }).path,
            "Assignment"
        );
    }

    #[test]
    fn infinities_are_named() {
        let root = Path::root("M");
        assert_eq!(
            finite(f64::INFINITY, &root).unwrap_err().to_string(),
            "M: not finite (inf)"
        );
        assert_eq!(
            finite(f64::NEG_INFINITY, &root).unwrap_err().to_string(),
            "M: not finite (-inf)"
        );
    }

    #[test]
    fn positive_rejects_zero_and_nan_differently() {
        let root = Path::root("M");
        assert_eq!(
            positive(0.0, &root).unwrap_err().violation,
            Violation::NotPositive { value: 0.0 }
        );
        assert!(matches!(
            positive(f64::NAN, &root).unwrap_err().violation,
            Violation::NotFinite { .. }
        ));
        assert!(positive(1e-300, &root).is_ok());
        assert!(non_negative(0.0, &root).is_ok());
    }

    #[test]
    fn physical_bounds_are_named() {
        let goal = Path::root("Goal");
        let root = goal.field("q_r");
        assert_eq!(
            position(&[0.0, 1e160, 0.0], &root).unwrap_err().to_string(),
            "Goal.q_r[1]: 1e160 is beyond the physical bound ±10000 m"
        );
        assert!(position(&[-10_000.0, 10_000.0, 0.0], &root).is_ok());
        assert!(velocity(&[100.5, 0.0, 0.0], &root)
            .unwrap_err()
            .violation
            .is_implausible());
        assert!(length(1e-3, &root).is_ok());
        assert!(length(2e4, &root).is_err());
        // A wall normal of 1e-300 is noise, not a direction.
        let err = direction(&[0.0, 1e-300, 0.0], &root).unwrap_err();
        assert_eq!(
            err.violation,
            // Its square underflows: the norm is 0.
            Violation::TooShort {
                norm: 0.0,
                min: 1e-6
            }
        );
        assert!(direction(&[0.0, 0.0, -0.0], &root).is_err());
        assert!(direction(&[0.0, 0.0, 1e-3], &root).is_ok());
        assert!(direction(&[1e200, 0.0, 0.0], &root).is_err());
    }

    #[test]
    fn unique_reports_the_second_occurrence() {
        let root = Path::root("M");
        let mut u = Unique::default();
        u.insert("a", &root.index(0)).unwrap();
        u.insert("b", &root.index(1)).unwrap();
        let err = u.insert("a", &root.index(2)).unwrap_err();
        assert_eq!(err.to_string(), "M[2]: duplicate id \"a\"");
    }
}
