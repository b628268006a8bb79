//! The `near=x,y,z,r` selector parameter: which agents are within r of a
//! point. Agents answer it on their pose queryable
//! ([`crate::runtime::node::Node::answer`]); `flockmesh-agent near` asks
//! it (`crate::near`). Pure: parsing and formatting only.

use crate::law::Vec3;

/// A parsed `near=x,y,z,r` parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NearQuery {
    /// The point (m).
    pub point: Vec3,
    /// The range (m), finite and ≥ 0.
    pub r: f64,
}

/// Why a `near` parameter is unusable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NearError {
    /// Not four comma-separated numbers.
    #[error("near = {value:?}: expected four comma-separated numbers x,y,z,r")]
    Shape {
        /// The parameter text.
        value: String,
    },
    /// A number is not finite, or r is negative.
    #[error("near = {value:?}: {what} must be finite (and r >= 0)")]
    Value {
        /// The parameter text.
        value: String,
        /// Which number.
        what: &'static str,
    },
}

/// Parses `x,y,z,r`.
pub fn parse_near(text: &str) -> Result<NearQuery, NearError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let shape = || NearError::Shape {
        value: text.to_owned(),
    };
    if parts.len() != 4 {
        return Err(shape());
    }
    let mut v = [0.0; 4];
    for (slot, part) in v.iter_mut().zip(&parts) {
        *slot = part.parse::<f64>().map_err(|_| shape())?;
    }
    for (value, what) in v.iter().zip(["x", "y", "z", "r"]) {
        if !value.is_finite() {
            return Err(NearError::Value {
                value: text.to_owned(),
                what,
            });
        }
    }
    if v[3] < 0.0 {
        return Err(NearError::Value {
            value: text.to_owned(),
            what: "r",
        });
    }
    Ok(NearQuery {
        point: Vec3::new(v[0], v[1], v[2]),
        r: v[3],
    })
}

/// The `near=...` parameter text of a query.
pub fn near_parameter(q: &NearQuery) -> String {
    format!("near={},{},{},{}", q.point.x, q.point.y, q.point.z, q.r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_parses_and_round_trips() {
        let q = parse_near("1, -2.5,0.75,3").unwrap();
        assert_eq!(q.point, Vec3::new(1.0, -2.5, 0.75));
        assert_eq!(q.r, 3.0);
        assert_eq!(near_parameter(&q), "near=1,-2.5,0.75,3");
        assert!(matches!(parse_near("1,2,3"), Err(NearError::Shape { .. })));
        assert_eq!(
            parse_near("1,2,3,-1"),
            Err(NearError::Value {
                value: "1,2,3,-1".into(),
                what: "r"
            })
        );
        assert!(matches!(
            parse_near("1,NaN,3,1"),
            Err(NearError::Value { what: "y", .. })
        ));
    }
}
