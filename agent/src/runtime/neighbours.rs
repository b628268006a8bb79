//! The neighbour table: the latest pose of every other agent.
//!
//! Why a core of its own: the Zenoh shell receives `pose/<id>` samples in
//! any order, possibly duplicated, and liveliness events when an agent
//! disappears. The control step wants something much simpler: a list of
//! fresh neighbours within range, sorted by id (so its sums are
//! deterministic). This table is the bridge between the two, and every rule
//! about which sample wins is here, where it can be tested with literal
//! times:
//!
//! - **Ordering.** Per sender, a sample is accepted only if its `seq` is
//!   strictly greater than the stored one; an older or equal `seq` is a
//!   reordered or duplicated sample and is reported as
//!   [`Upsert::Ignored`]. [`NeighbourTable::left`] (the sender's liveliness
//!   token went away) and [`NeighbourTable::prune`] forget the sender's
//!   `seq`, so a restarted agent whose `seq` starts again from 0 is
//!   accepted as soon as it reappears. A restart the liveliness token did
//!   not notice heals within the `gone_after` bound: the old entry is
//!   pruned and the restarted sender's samples are accepted again.
//! - **Staleness.** An entry is fresh while `now − received_at <
//!   staleness` (default 0.5 s) and its sender has not left; at exactly the
//!   bound it is stale. Staleness is measured on the receiver's clock
//!   (`received_at`), never on the sender's stamp, so clocks of different
//!   robots need not agree. Stale entries are never candidates and never
//!   answer `near`: the law forgets them.
//! - **Lost, then gone.** A stale entry is kept, as a *lost* robot, until
//!   `now − received_at ≥ gone_after` (default 2 s); then
//!   [`NeighbourTable::prune`] drops it. The safety filter keeps a lost
//!   robot as an obstacle at its last position ([`NeighbourTable::lost`]):
//!   a robot that stopped talking, or whose agent died, is still where it
//!   was, hovering, landing or crashed, and the robots around it must not
//!   fly into it because the mesh went quiet.
//! - **Capacity.** At most `capacity` entries (default 4096). A new sender
//!   arriving at a full table first evicts the entries that are not fresh;
//!   if the table is still full the new sender is refused
//!   ([`NeighbourError::Full`]) and the existing fresh neighbours are kept.
//!   Refusing the newcomer rather than evicting a fresh entry means a flood
//!   of fake ids cannot push real neighbours out of the control loop.
//! - **Validity.** A pose with a non-finite number is refused with
//!   [`NeighbourError::NonFinite`] and never stored (the wire decoder
//!   already rejects these; the table does not rely on it).
//! - **Own id.** Zenoh delivers an agent's own publications to its own
//!   subscribers; the table knows its owner's id and ignores them
//!   ([`Upsert::Own`]).

use std::collections::BTreeMap;
use std::time::Duration;

use flockmesh_schemas::{Pose, Stamp};

use super::{age, ConfigError};
use crate::law::{Neighbour, Vec3};
use crate::step::RobotKind;

/// Default staleness bound: 0.5 s (25 periods of the 50 Hz loop).
pub const DEFAULT_STALENESS: Duration = Duration::from_millis(500);
/// Default bound for "gone": a neighbour not heard for 2 s is forgotten.
pub const DEFAULT_GONE_AFTER: Duration = Duration::from_secs(2);
/// Default capacity: 4096 neighbours.
pub const DEFAULT_CAPACITY: usize = 4096;

/// Table settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NeighbourConfig {
    /// An entry received this long ago or longer is stale; `> 0`.
    pub staleness: Duration,
    /// An entry received this long ago or longer is dropped; until then a
    /// stale entry is a lost robot. `≥ staleness`.
    pub gone_after: Duration,
    /// The most entries the table holds; `> 0`.
    pub capacity: usize,
}

impl Default for NeighbourConfig {
    fn default() -> Self {
        Self {
            staleness: DEFAULT_STALENESS,
            gone_after: DEFAULT_GONE_AFTER,
            capacity: DEFAULT_CAPACITY,
        }
    }
}

impl NeighbourConfig {
    /// Checks `staleness > 0`, `gone_after ≥ staleness` and `capacity > 0`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.staleness.is_zero() {
            return Err(ConfigError::Duration {
                field: "neighbours.staleness",
                value: self.staleness,
                requirement: "must be > 0",
            });
        }
        if self.gone_after < self.staleness {
            return Err(ConfigError::Duration {
                field: "neighbours.gone_after",
                value: self.gone_after,
                requirement: "must be >= neighbours.staleness",
            });
        }
        if self.capacity == 0 {
            return Err(ConfigError::Count {
                field: "neighbours.capacity",
                value: self.capacity,
                requirement: "must be > 0",
            });
        }
        Ok(())
    }
}

/// The fields of one received pose sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample {
    /// The sender's robot kind.
    pub kind: RobotKind,
    /// Position, world frame (m).
    pub q: Vec3,
    /// Velocity, world frame (m/s).
    pub p: Vec3,
    /// Heading about world z (rad).
    pub yaw_rad: f64,
    /// The sender's sequence number for its pose key.
    pub seq: u64,
    /// The sender's stamp (kept for telemetry; not
    /// used for ordering or staleness).
    pub stamp: Stamp,
}

impl From<&Pose> for PoseSample {
    /// The fields of a decoded wire pose (the decoder has validated them).
    fn from(pose: &Pose) -> Self {
        Self {
            kind: pose.kind,
            q: Vec3::from(pose.q),
            p: Vec3::from(pose.p),
            yaw_rad: pose.yaw_rad,
            seq: pose.header.seq,
            stamp: pose.header.stamp,
        }
    }
}

/// One stored neighbour.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourEntry {
    /// The neighbour's id.
    pub id: String,
    /// The latest accepted sample.
    pub pose: PoseSample,
    /// When the latest accepted sample arrived, on the receiver's clock.
    pub received_at: Duration,
    /// The sender's liveliness token went away after that sample.
    pub left: bool,
}

impl NeighbourEntry {
    /// How long ago the latest sample arrived (zero if `now` is earlier).
    pub fn age(&self, now: Duration) -> Duration {
        age(now, self.received_at)
    }
}

/// What [`NeighbourTable::upsert`] did with an acceptable sample.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Upsert {
    /// A new sender; `evicted` lists the stale entries removed to make
    /// room, sorted by id (usually empty).
    Inserted {
        /// Stale ids evicted because the table was full.
        evicted: Vec<String>,
    },
    /// A newer sample from a known sender replaced the stored one.
    Updated,
    /// An older or equal `seq` from a known sender: reordered or
    /// duplicated; the table is unchanged.
    Ignored {
        /// The `seq` already stored.
        stored_seq: u64,
        /// The `seq` of the refused sample.
        seq: u64,
    },
    /// The sample came from this table's own agent; the table is unchanged.
    Own,
}

/// A pose sample the table refuses.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NeighbourError {
    /// A non-finite number in the sample.
    #[error("pose from {id}: {field} = {value} is not finite")]
    NonFinite {
        /// The sender.
        id: String,
        /// The field, e.g. `q.x`.
        field: &'static str,
        /// The value.
        value: f64,
    },
    /// The table is full of fresh entries and `id` is new.
    #[error("neighbour table full ({capacity} fresh entries): new sender {id} refused")]
    Full {
        /// The refused sender.
        id: String,
        /// The table's capacity.
        capacity: usize,
    },
}

/// Which robot kinds [`NeighbourTable::candidates`] returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KindFilter {
    /// Every kind.
    Any,
    /// Only this kind (e.g. a UAV's lattice is made of UAVs only).
    Only(RobotKind),
}

impl KindFilter {
    fn admits(self, kind: RobotKind) -> bool {
        match self {
            KindFilter::Any => true,
            KindFilter::Only(k) => k == kind,
        }
    }
}

/// One answer to a `near` query.
#[derive(Clone, Debug, PartialEq)]
pub struct Near {
    /// The agent's id.
    pub id: String,
    /// Its latest position (m).
    pub q: Vec3,
    /// How long ago that position arrived.
    pub age: Duration,
}

/// The latest pose per neighbour id. See the module docs for the rules.
#[derive(Clone, Debug)]
pub struct NeighbourTable {
    own_id: String,
    config: NeighbourConfig,
    // A BTreeMap keeps the ids sorted, so every listing is in id order
    // without a separate sort.
    entries: BTreeMap<String, NeighbourEntry>,
}

impl NeighbourTable {
    /// An empty table for the agent `own_id`.
    pub fn new(own_id: impl Into<String>, config: NeighbourConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            own_id: own_id.into(),
            config,
            entries: BTreeMap::new(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &NeighbourConfig {
        &self.config
    }

    /// Number of entries, fresh or stale.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the table holds no entry.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The stored entry for `id`, fresh or stale.
    pub fn get(&self, id: &str) -> Option<&NeighbourEntry> {
        self.entries.get(id)
    }

    /// Whether `entry` is fresh at `now`.
    fn is_fresh(&self, entry: &NeighbourEntry, now: Duration) -> bool {
        !entry.left && entry.age(now) < self.config.staleness
    }

    /// Stores the sample from `id` received at `now`, unless it is from
    /// this agent, older than or equal to the stored `seq`, non-finite, or
    /// the table is full of fresh entries.
    pub fn upsert(
        &mut self,
        id: &str,
        sample: PoseSample,
        now: Duration,
    ) -> Result<Upsert, NeighbourError> {
        if id == self.own_id {
            return Ok(Upsert::Own);
        }
        check_finite(id, &sample)?;
        if let Some(entry) = self.entries.get_mut(id) {
            // A sender that left starts its `seq` again when it returns.
            if !entry.left && sample.seq <= entry.pose.seq {
                return Ok(Upsert::Ignored {
                    stored_seq: entry.pose.seq,
                    seq: sample.seq,
                });
            }
            entry.pose = sample;
            entry.received_at = now;
            entry.left = false;
            return Ok(Upsert::Updated);
        }
        let mut evicted = Vec::new();
        if self.entries.len() >= self.config.capacity {
            evicted = self.evict(now);
            if self.entries.len() >= self.config.capacity {
                return Err(NeighbourError::Full {
                    id: id.to_owned(),
                    capacity: self.config.capacity,
                });
            }
        }
        self.entries.insert(
            id.to_owned(),
            NeighbourEntry {
                id: id.to_owned(),
                pose: sample,
                received_at: now,
                left: false,
            },
        );
        Ok(Upsert::Inserted { evicted })
    }

    /// `id`'s liveliness token went away: it is no longer fresh (the law
    /// forgets it at once) but stays a lost robot until `gone_after`, and
    /// its next sample is accepted whatever its `seq` (a restart). Returns
    /// whether it was stored and had not already left.
    pub fn left(&mut self, id: &str) -> bool {
        match self.entries.get_mut(id) {
            Some(e) if !e.left => {
                e.left = true;
                true
            }
            _ => false,
        }
    }

    /// Drops every entry not heard for `gone_after` or longer; returns
    /// their ids, sorted.
    pub fn prune(&mut self, now: Duration) -> Vec<String> {
        let gone_after = self.config.gone_after;
        self.drop_where(|e| e.age(now) >= gone_after)
    }

    /// Drops every entry that is not fresh (to make room).
    fn evict(&mut self, now: Duration) -> Vec<String> {
        let staleness = self.config.staleness;
        self.drop_where(|e| e.left || e.age(now) >= staleness)
    }

    fn drop_where(&mut self, drop: impl Fn(&NeighbourEntry) -> bool) -> Vec<String> {
        let ids: Vec<String> = self
            .entries
            .values()
            .filter(|e| drop(e))
            .map(|e| e.id.clone())
            .collect();
        for id in &ids {
            self.entries.remove(id);
        }
        ids
    }

    /// The fresh neighbours of the given kinds strictly within `r` of
    /// `own_q` (`‖q_j − q_i‖ < r`), sorted by id, as the control step takes
    /// them. A NaN `r` or `own_q` matches nothing.
    pub fn candidates(
        &self,
        own_q: Vec3,
        r: f64,
        kinds: KindFilter,
        now: Duration,
    ) -> Vec<Neighbour> {
        self.entries
            .values()
            .filter(|e| {
                self.is_fresh(e, now) && kinds.admits(e.pose.kind) && (e.pose.q - own_q).norm() < r
            })
            .map(|e| Neighbour {
                id: e.id.as_str().into(),
                q: e.pose.q,
                p: e.pose.p,
            })
            .collect()
    }

    /// The fresh entries at `now` with their ages, sorted by id.
    pub fn fresh(&self, now: Duration) -> Vec<(&NeighbourEntry, Duration)> {
        self.entries
            .values()
            .filter(|e| self.is_fresh(e, now))
            .map(|e| (e, e.age(now)))
            .collect()
    }

    /// The lost entries at `now` (stale or left, not yet gone), sorted by
    /// id: robots the safety filter keeps as obstacles at their last
    /// position.
    pub fn lost(&self, now: Duration) -> Vec<&NeighbourEntry> {
        self.entries
            .values()
            .filter(|e| !self.is_fresh(e, now))
            .collect()
    }

    /// The fresh agents of any kind strictly within `r` of `point`, sorted
    /// by id, with the age of their position: the answer to a
    /// `near=x,y,z,r` query. This agent itself is not in the table; the
    /// shell adds its own pose if it is within range.
    pub fn near(&self, point: Vec3, r: f64, now: Duration) -> Vec<Near> {
        self.entries
            .values()
            .filter(|e| self.is_fresh(e, now) && (e.pose.q - point).norm() < r)
            .map(|e| Near {
                id: e.id.clone(),
                q: e.pose.q,
                age: e.age(now),
            })
            .collect()
    }
}

fn check_finite(id: &str, sample: &PoseSample) -> Result<(), NeighbourError> {
    let fields = [
        ("q.x", sample.q.x),
        ("q.y", sample.q.y),
        ("q.z", sample.q.z),
        ("p.x", sample.p.x),
        ("p.y", sample.p.y),
        ("p.z", sample.p.z),
        ("yaw_rad", sample.yaw_rad),
    ];
    for (field, value) in fields {
        if !value.is_finite() {
            return Err(NeighbourError::NonFinite {
                id: id.to_owned(),
                field,
                value,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(seq: u64, q: [f64; 3]) -> PoseSample {
        PoseSample {
            kind: RobotKind::Uav,
            q: Vec3::from(q),
            p: Vec3::zeros(),
            yaw_rad: 0.0,
            seq,
            stamp: Stamp::Tick(seq),
        }
    }

    #[test]
    fn own_samples_are_ignored() {
        let mut t = NeighbourTable::new("me", NeighbourConfig::default()).unwrap();
        let out = t.upsert("me", sample(1, [0.0; 3]), Duration::ZERO);
        assert_eq!(out, Ok(Upsert::Own));
        assert!(t.is_empty());
    }

    #[test]
    fn zero_settings_are_refused() {
        let err = NeighbourTable::new(
            "me",
            NeighbourConfig {
                staleness: Duration::ZERO,
                capacity: 1,
                ..NeighbourConfig::default()
            },
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "neighbours.staleness = 0ns is invalid: must be > 0"
        );
        let err = NeighbourTable::new(
            "me",
            NeighbourConfig {
                staleness: DEFAULT_STALENESS,
                capacity: 0,
                ..NeighbourConfig::default()
            },
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "neighbours.capacity = 0 is invalid: must be > 0"
        );
    }
}
