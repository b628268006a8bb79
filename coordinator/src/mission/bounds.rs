//! The protocol's physical bounds (`flockmesh_schemas::limits`) on what a
//! mission command sends: a finite goal at 1e160 m is as wrong as a NaN and
//! would freeze the fleet, so it is refused here, naming the argument.

use flockmesh_schemas::limits::{MAX_LENGTH_M, MAX_POSITION_M, MAX_SPEED_M_S, MIN_DIRECTION_NORM};

use super::MissionError;

/// A number as a user writes it, for an error message: plain, but in
/// exponent form when huge or tiny (`1e160`, not 161 digits). The agent
/// config and the scenario files show refused values with it too.
pub fn number_text(v: f64) -> String {
    let a = v.abs();
    if a.is_finite() && a != 0.0 && !(1e-5..1e16).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn shown3(v: [f64; 3]) -> String {
    format!(
        "{},{},{}",
        number_text(v[0]),
        number_text(v[1]),
        number_text(v[2])
    )
}

/// `v`, refused unless every component is within `bound` (`what` names
/// the unit and the constant).
fn bounded(arg: &str, v: [f64; 3], bound: f64, what: &str) -> Result<[f64; 3], MissionError> {
    if v.iter().all(|x| x.abs() <= bound) {
        Ok(v)
    } else {
        Err(MissionError::OutOfBounds {
            arg: arg.to_string(),
            value: shown3(v),
            why: format!("every component must be within +-{bound} {what}"),
        })
    }
}

/// A position (m, per axis within `limits::MAX_POSITION_M`).
pub(super) fn position(arg: &str, v: [f64; 3]) -> Result<[f64; 3], MissionError> {
    bounded(arg, v, MAX_POSITION_M, "m (limits::MAX_POSITION_M)")
}

/// A velocity (m/s, per axis within `limits::MAX_SPEED_M_S`).
pub(super) fn velocity(arg: &str, v: [f64; 3]) -> Result<[f64; 3], MissionError> {
    bounded(arg, v, MAX_SPEED_M_S, "m/s (limits::MAX_SPEED_M_S)")
}

/// A radius: finite, > 0 and at most `limits::MAX_LENGTH_M`.
pub(super) fn radius(arg: &str, r: f64) -> Result<f64, MissionError> {
    length(arg, r)
}

/// A take-off height (m, world z): finite, > 0 and at most
/// `limits::MAX_LENGTH_M`, what the wire accepts for `height_m`.
pub(super) fn height(arg: &str, h: f64) -> Result<f64, MissionError> {
    length(arg, h)
}

/// A length: finite, > 0 and at most `limits::MAX_LENGTH_M`.
fn length(arg: &str, r: f64) -> Result<f64, MissionError> {
    if !(r.is_finite() && r > 0.0) {
        return Err(MissionError::BadNumber {
            arg: arg.to_string(),
            value: r,
            why: "must be a finite number > 0",
        });
    }
    if r > MAX_LENGTH_M {
        return Err(MissionError::OutOfBounds {
            arg: arg.to_string(),
            value: number_text(r),
            why: format!("must be at most {MAX_LENGTH_M} m (limits::MAX_LENGTH_M)"),
        });
    }
    Ok(r)
}

/// A direction (a wall's normal): its norm finite and at least
/// `limits::MIN_DIRECTION_NORM`, or it is noise, not a direction.
pub(super) fn direction(arg: &str, v: [f64; 3]) -> Result<[f64; 3], MissionError> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm.is_finite() && norm >= MIN_DIRECTION_NORM {
        Ok(v)
    } else {
        Err(MissionError::OutOfBounds {
            arg: arg.to_string(),
            value: shown3(v),
            why: format!(
                "a direction's norm ({}) must be finite and at least {} \
                 (limits::MIN_DIRECTION_NORM)",
                number_text(norm),
                number_text(MIN_DIRECTION_NORM)
            ),
        })
    }
}
