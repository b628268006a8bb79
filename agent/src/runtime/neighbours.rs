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
//! - **Ordering, and who owns a slot.** A sender's samples form a
//!   sequence (`seq` grows by one per sample). While the stored entry is
//!   *live* (fresh, its token not gone) a sample is accepted only if it
//!   continues that sequence: `stored < seq ≤ stored + max_seq_gap`. An
//!   older or equal `seq` (reordered, duplicated, replayed) and a jump past
//!   the gap (a forged `u64::MAX` that would lock the real robot out) are
//!   refused as [`Upsert::Ignored`], and the real robot keeps its slot. Once
//!   the entry is no longer live — not heard for `staleness`, or its token
//!   went away — any `seq` starts a new sequence ([`Upsert::Rebased`]): a
//!   restarted agent, whose `seq` starts again from 1, is accepted as soon
//!   as its old sequence has gone quiet, which a restart always does. Only a
//!   robot that is already silent can be impersonated this way, and the
//!   deploy configs' access control stops that (deploy/README.md).
//! - **Plausibility.** A live entry's next sample may not have moved
//!   faster than `max_speed_m_s` (plus a `jump_slack_m` for jitter) since
//!   the previous one arrived: a teleport is refused as
//!   [`NeighbourError::TooFast`] and the stored pose kept; a robot that
//!   really jumped (a positioning system re-acquiring it) is accepted
//!   again once its entry has gone stale.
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

use flockmesh_schemas::{FlightPhase, Pose, Stamp};

use super::{age, ConfigError};
use crate::law::{Neighbour, Vec3};
use crate::step::RobotKind;

/// Default staleness bound: 0.5 s (25 periods of the 50 Hz loop).
pub const DEFAULT_STALENESS: Duration = Duration::from_millis(500);
/// Default bound for "gone": a neighbour not heard for 2 s is forgotten.
pub const DEFAULT_GONE_AFTER: Duration = Duration::from_secs(2);
/// Default capacity: 4096 neighbours.
pub const DEFAULT_CAPACITY: usize = 4096;
/// Default largest step of a live sequence: 1000 samples (20 s of a 50 Hz
/// sender lost in a row).
pub const DEFAULT_MAX_SEQ_GAP: u64 = 1000;
/// Default speed no robot of a fleet reaches: 10 m/s (a Crazyflie flies at
/// most about 5 m/s, the UGVs under 1 m/s).
pub const DEFAULT_MAX_SPEED_M_S: f64 = 10.0;
/// Default slack on top of the speed bound: 0.5 m (jitter, bunched
/// samples, a positioning system's glitch).
pub const DEFAULT_JUMP_SLACK_M: f64 = 0.5;

/// Table settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeighbourConfig {
    /// An entry received this long ago or longer is stale; `> 0`.
    pub staleness: Duration,
    /// An entry received this long ago or longer is dropped; until then a
    /// stale entry is a lost robot. `≥ staleness`.
    pub gone_after: Duration,
    /// The most entries the table holds; `> 0`.
    pub capacity: usize,
    /// The largest `seq` step a live sequence may take; `> 0`.
    pub max_seq_gap: u64,
    /// No robot moves faster than this between two samples (m/s); `> 0`.
    pub max_speed_m_s: f64,
    /// Added to the distance the speed bound allows (m); `≥ 0`.
    pub jump_slack_m: f64,
}

impl Default for NeighbourConfig {
    fn default() -> Self {
        Self {
            staleness: DEFAULT_STALENESS,
            gone_after: DEFAULT_GONE_AFTER,
            capacity: DEFAULT_CAPACITY,
            max_seq_gap: DEFAULT_MAX_SEQ_GAP,
            max_speed_m_s: DEFAULT_MAX_SPEED_M_S,
            jump_slack_m: DEFAULT_JUMP_SLACK_M,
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
        if self.max_seq_gap == 0 {
            return Err(ConfigError::Count {
                field: "neighbours.max_seq_gap",
                value: 0,
                requirement: "must be > 0",
            });
        }
        if !(self.max_speed_m_s.is_finite() && self.max_speed_m_s > 0.0) {
            return Err(ConfigError::Number {
                field: "neighbours.max_speed_m_s",
                value: self.max_speed_m_s,
                requirement: "must be finite and > 0",
            });
        }
        if !(self.jump_slack_m.is_finite() && self.jump_slack_m >= 0.0) {
            return Err(ConfigError::Number {
                field: "neighbours.jump_slack_m",
                value: self.jump_slack_m,
                requirement: "must be finite and >= 0",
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
    /// The sender's flight phase: only a flying UAV is a lattice
    /// neighbour.
    pub phase: FlightPhase,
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
            phase: pose.phase,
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
    /// A sample out of the stored sequence arrived after that sequence
    /// went quiet (or its sender left): a restarted sender, accepted.
    Rebased {
        /// The `seq` of the old sequence.
        stored_seq: u64,
        /// The `seq` the new sequence starts at.
        seq: u64,
    },
    /// A live sender's sample out of its sequence: an older or equal `seq`
    /// (reordered, duplicated, replayed) or a jump past `max_seq_gap`; the
    /// table is unchanged.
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
    /// A live sender's sample moved faster than any robot can.
    #[error("pose from {id}: moved {distance_m:.3} m in {elapsed_s:.3} s, more than the {allowed_m:.3} m the speed bound allows")]
    TooFast {
        /// The sender.
        id: String,
        /// How far from the stored position (m).
        distance_m: f64,
        /// Since the stored sample arrived (s).
        elapsed_s: f64,
        /// What `max_speed_m_s · elapsed + jump_slack_m` allows (m).
        allowed_m: f64,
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
        let config = self.config;
        if let Some(entry) = self.entries.get_mut(id) {
            let stored_seq = entry.pose.seq;
            let elapsed = entry.age(now);
            let live = !entry.left && elapsed < config.staleness;
            let in_sequence =
                sample.seq > stored_seq && sample.seq - stored_seq <= config.max_seq_gap;
            if live && !in_sequence {
                return Ok(Upsert::Ignored {
                    stored_seq,
                    seq: sample.seq,
                });
            }
            if live {
                let distance_m = (sample.q - entry.pose.q).norm();
                let elapsed_s = elapsed.as_secs_f64();
                let allowed_m = config.max_speed_m_s * elapsed_s + config.jump_slack_m;
                if distance_m > allowed_m {
                    return Err(NeighbourError::TooFast {
                        id: id.to_owned(),
                        distance_m,
                        elapsed_s,
                        allowed_m,
                    });
                }
            }
            entry.pose = sample;
            entry.received_at = now;
            entry.left = false;
            return Ok(if in_sequence {
                Upsert::Updated
            } else {
                Upsert::Rebased {
                    stored_seq,
                    seq: sample.seq,
                }
            });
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
            phase: flockmesh_schemas::FlightPhase::Flying,
        }
    }

    #[test]
    fn own_samples_are_ignored() {
        let mut t = NeighbourTable::new("me", NeighbourConfig::default()).unwrap();
        let out = t.upsert("me", sample(1, [0.0; 3]), Duration::ZERO);
        assert_eq!(out, Ok(Upsert::Own));
        assert!(t.is_empty());
    }

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn a_forged_seq_cannot_take_a_live_robots_slot() {
        let mut t = NeighbourTable::new("me", NeighbourConfig::default()).unwrap();
        t.upsert("uav2", sample(10, [0.0, 0.0, 1.0]), Duration::ZERO)
            .unwrap();
        // u64::MAX, and a jump just past the gap: refused while uav2 talks.
        for seq in [u64::MAX, 10 + DEFAULT_MAX_SEQ_GAP + 1] {
            assert_eq!(
                t.upsert("uav2", sample(seq, [7.0, 0.0, 1.0]), 10 * MS),
                Ok(Upsert::Ignored {
                    stored_seq: 10,
                    seq
                })
            );
        }
        // The real robot goes on, within the gap (samples lost on the way).
        assert_eq!(
            t.upsert("uav2", sample(12, [0.01, 0.0, 1.0]), 20 * MS),
            Ok(Upsert::Updated)
        );
        assert_eq!(t.get("uav2").unwrap().pose.q.x, 0.01);
        // Replayed (equal or older) samples are refused too.
        assert!(matches!(
            t.upsert("uav2", sample(11, [0.0; 3]), 30 * MS),
            Ok(Upsert::Ignored { .. })
        ));
    }

    #[test]
    fn a_restarted_robot_is_accepted_once_its_old_sequence_is_quiet() {
        let mut t = NeighbourTable::new("me", NeighbourConfig::default()).unwrap();
        t.upsert("uav2", sample(5000, [0.0, 0.0, 1.0]), Duration::ZERO)
            .unwrap();
        // 100 ms later its seq starts again from 1: the old sequence is
        // still live, so this could be a forgery.
        assert!(matches!(
            t.upsert("uav2", sample(1, [0.0, 0.0, 1.0]), 100 * MS),
            Ok(Upsert::Ignored { .. })
        ));
        // Past the staleness bound with nothing from the old sequence: a
        // restart, accepted, and the new sequence goes on.
        assert_eq!(
            t.upsert("uav2", sample(2, [0.0, 0.0, 1.0]), DEFAULT_STALENESS),
            Ok(Upsert::Rebased {
                stored_seq: 5000,
                seq: 2
            })
        );
        assert_eq!(
            t.upsert(
                "uav2",
                sample(3, [0.0, 0.0, 1.0]),
                DEFAULT_STALENESS + 20 * MS
            ),
            Ok(Upsert::Updated)
        );
        // A token that went away rebases at once.
        t.left("uav2");
        assert!(matches!(
            t.upsert(
                "uav2",
                sample(1, [0.0, 0.0, 1.0]),
                DEFAULT_STALENESS + 30 * MS
            ),
            Ok(Upsert::Rebased { .. })
        ));
    }

    #[test]
    fn a_teleport_is_refused_until_the_entry_is_stale() {
        let mut t = NeighbourTable::new("me", NeighbourConfig::default()).unwrap();
        t.upsert("uav2", sample(1, [0.0, 0.0, 1.0]), Duration::ZERO)
            .unwrap();
        // 20 ms later, 7 m away: 350 m/s.
        let err = t
            .upsert("uav2", sample(2, [7.0, 0.0, 1.0]), 20 * MS)
            .unwrap_err();
        assert!(matches!(err, NeighbourError::TooFast { .. }), "{err}");
        assert_eq!(t.get("uav2").unwrap().pose.q.x, 0.0);
        // 20 cm in 20 ms (10 m/s bound + 0.5 m slack): accepted.
        assert_eq!(
            t.upsert("uav2", sample(3, [0.2, 0.0, 1.0]), 40 * MS),
            Ok(Upsert::Updated)
        );
        // A robot that really jumped is taken once its entry went stale.
        assert_eq!(
            t.upsert(
                "uav2",
                sample(4, [7.0, 0.0, 1.0]),
                40 * MS + DEFAULT_STALENESS
            ),
            Ok(Upsert::Updated)
        );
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
