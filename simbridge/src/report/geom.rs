//! Small vector helpers on plain arrays (the plots need no more).

use super::*;

pub(super) fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(super) fn add(a: P3, b: P3) -> P3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(super) fn scale(a: P3, s: f64) -> P3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub(super) fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(super) fn norm(a: P3) -> f64 {
    dot(a, a).sqrt()
}

/// Wraps `deg` into `(centre − 180°, centre + 180°]`.
pub(super) fn wrap_deg_around(deg: f64, centre: f64) -> f64 {
    let mut x = (deg - centre).rem_euclid(360.0);
    if x > 180.0 {
        x -= 360.0;
    }
    centre + x
}
