//! What an update reports: the cluster each UGV follows, the scores, and
//! the inputs it skipped.

use std::fmt;

use serde::{Deserialize, Serialize};

use super::*;

/// Which input list an entity came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// A ground robot (cluster follower).
    Ugv,
    /// A quadcopter (cluster member).
    Uav,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Role::Ugv => "UGV",
            Role::Uav => "UAV",
        })
    }
}

/// An input entity that [`Clusterer::update`] skipped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InputError {
    /// A coordinate is NaN or infinite.
    #[error("{role} {id:?}: position {position:?} is not finite")]
    NonFinite {
        /// Input list.
        role: Role,
        /// The entity's id.
        id: String,
        /// The position given.
        position: [f64; 3],
    },
    /// A coordinate exceeds [`MAX_ABS_COORDINATE_M`] in magnitude.
    #[error("{role} {id:?}: position {position:?} has a coordinate beyond ±{limit_m} m")]
    OutOfRange {
        /// Input list.
        role: Role,
        /// The entity's id.
        id: String,
        /// The position given.
        position: [f64; 3],
        /// The bound, [`MAX_ABS_COORDINATE_M`].
        limit_m: f64,
    },
    /// The id occurred earlier in the same list; only the first occurrence
    /// is considered.
    #[error("{role} {id:?}: duplicate id, only its first occurrence is used")]
    DuplicateId {
        /// Input list.
        role: Role,
        /// The repeated id.
        id: String,
    },
}

/// The cluster one UGV follows.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterAssignment {
    /// The UGV's id.
    pub ugv: String,
    /// The centroid of `members`' current positions, or the UGV's own
    /// position when `members` is empty.
    pub centre: Vec3,
    /// Ids of the UAVs in the cluster, sorted.
    pub members: Vec<String>,
    /// Index of the cluster within this update's partition. Two UGVs with
    /// the same index share a cluster (possible only under the thesis
    /// rule). Indices carry no meaning from one update to the next.
    pub cluster: usize,
}

/// The outcome of one [`Clusterer::update`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterUpdate {
    /// One per accepted UGV, in input order.
    pub assignments: Vec<ClusterAssignment>,
    /// The UGV → member-set map changed (see the module docs); always true
    /// on the first update and after the UGV set changed.
    pub reconfigured: bool,
    /// `E_m` of the current (repaired) configuration, metres; `+∞` when
    /// there is none (first update, changed UGV set); 0 with no UGVs.
    pub e_maintain: f64,
    /// `E_c` of the alternative configuration, metres; 0 with no UGVs.
    pub e_change: f64,
    /// Inertia of the adopted configuration: Σ over UAVs of the squared
    /// distance to their cluster's centroid, m²; 0 with no UGVs.
    pub inertia: f64,
    /// Sorted ids of accepted UAVs that no UGV follows: the members of
    /// clusters left unfollowed by the thesis rule, or every UAV when there
    /// are no UGVs. Always empty under the stable rule with UGVs present.
    pub unassigned: Vec<String>,
    /// Inputs skipped, in input order (UGVs first, then UAVs).
    pub rejected: Vec<InputError>,
}
