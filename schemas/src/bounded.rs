//! Length-bounded `deserialize_with` helpers for strings and sequences.
//!
//! They refuse an over-long sequence from its length prefix, before
//! allocating or decoding any element, and cap the pre-allocation at the
//! bound. The wire decoder already refuses a prefix larger than the bytes
//! left; this adds the per-field protocol bound, and it also protects other
//! serde formats (JSON files written by tools) that reuse these types.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer};

use crate::limits;
use crate::validate::Violation;

struct VecVisitor<T> {
    max: usize,
    marker: PhantomData<fn() -> T>,
}

impl<'de, T: Deserialize<'de>> Visitor<'de> for VecVisitor<T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence of at most {} elements", self.max)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let hint = seq.size_hint();
        if let Some(len) = hint {
            if len > self.max {
                return Err(de::Error::custom(Violation::TooLong { len, max: self.max }));
            }
        }
        let mut out = Vec::with_capacity(hint.unwrap_or(0).min(self.max));
        while let Some(item) = seq.next_element()? {
            if out.len() == self.max {
                // Only reachable in formats without a length prefix.
                return Err(de::Error::custom(format_args!(
                    "more than {} elements (the bound)",
                    self.max
                )));
            }
            out.push(item);
        }
        Ok(out)
    }
}

fn vec<'de, D, T>(deserializer: D, max: usize) -> Result<Vec<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    deserializer.deserialize_seq(VecVisitor {
        max,
        marker: PhantomData,
    })
}

struct StringVisitor {
    max: usize,
}

impl Visitor<'_> for StringVisitor {
    type Value = String;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a string of at most {} bytes", self.max)
    }

    fn visit_str<E: de::Error>(self, s: &str) -> Result<String, E> {
        if s.len() > self.max {
            return Err(E::custom(Violation::TooLong {
                len: s.len(),
                max: self.max,
            }));
        }
        Ok(s.to_owned())
    }
}

macro_rules! bounded_vecs {
    ($($(#[$doc:meta])* $name:ident => $max:path;)*) => {$(
        $(#[$doc])*
        pub(crate) fn $name<'de, D, T>(deserializer: D) -> Result<Vec<T>, D::Error>
        where
            D: Deserializer<'de>,
            T: Deserialize<'de>,
        {
            vec(deserializer, $max)
        }
    )*};
}

bounded_vecs! {
    /// `Goal.waypoints`.
    waypoints => limits::MAX_WAYPOINTS;
    /// `Obstacles.obstacles`.
    obstacles => limits::MAX_OBSTACLES;
    /// `Assignment.clusters`.
    clusters => limits::MAX_CLUSTERS;
    /// `ClusterMsg.members`.
    members => limits::MAX_CLUSTER_MEMBERS;
    /// `Telemetry.neighbours`.
    neighbours => limits::MAX_NEIGHBOURS;
    /// `Telemetry.drops`.
    drops => limits::MAX_DROP_ROWS;
    /// `SimClock.roster` and `Flight.ids` (as many agents as a neighbour
    /// list may name).
    roster => limits::MAX_NEIGHBOURS;
    /// `Telemetry.not_ready`.
    not_ready => limits::MAX_NOT_READY;
}

/// Free-text strings (`Estop.reason`).
pub(crate) fn text<'de, D: Deserializer<'de>>(deserializer: D) -> Result<String, D::Error> {
    deserializer.deserialize_str(StringVisitor {
        max: limits::MAX_STRING_BYTES,
    })
}
