//! The lockstep pose buffer: the last few poses of every agent, by tick.
//!
//! Why not only the latest pose: in lockstep a fast neighbour may already
//! have published tick `t + 1` while this agent computes `t` with a delay
//! of one tick, i.e. from poses stamped exactly `t − 1`. Using "the latest"
//! would make the result depend on network timing; keeping a few ticks per
//! id and asking for one exact tick makes it deterministic (the mesh run
//! equals the pure run). Pure: no clock, no IO.

use std::collections::BTreeMap;

use crate::runtime::neighbours::PoseSample;

/// Ticks kept per id.
pub const DEFAULT_DEPTH: usize = 8;

/// Poses by id, then by tick.
#[derive(Clone, Debug, Default)]
pub struct PoseBuffer {
    depth: usize,
    by_id: BTreeMap<String, BTreeMap<u64, PoseSample>>,
}

impl PoseBuffer {
    /// A buffer keeping `depth` (at least 1) ticks per id.
    pub fn new(depth: usize) -> Self {
        Self {
            depth: depth.max(1),
            by_id: BTreeMap::new(),
        }
    }

    /// Records `id`'s pose stamped `tick` (a later sample of the same tick
    /// replaces the earlier one); only the newest `depth` ticks are kept.
    pub fn insert(&mut self, id: &str, tick: u64, sample: PoseSample) {
        let ticks = self.by_id.entry(id.to_owned()).or_default();
        ticks.insert(tick, sample);
        while ticks.len() > self.depth {
            ticks.pop_first();
        }
    }

    /// `id`'s pose stamped exactly `tick`.
    pub fn get(&self, id: &str, tick: u64) -> Option<&PoseSample> {
        self.by_id.get(id).and_then(|t| t.get(&tick))
    }

    /// Forgets `id` (it left the fleet).
    pub fn remove(&mut self, id: &str) {
        self.by_id.remove(id);
    }

    /// Forgets everything (the simulation restarted).
    pub fn clear(&mut self) {
        self.by_id.clear();
    }

    /// The ids of `roster` other than `own` with no pose stamped `tick`,
    /// in roster order.
    pub fn missing<'a>(&self, roster: &'a [String], own: &str, tick: u64) -> Vec<&'a str> {
        roster
            .iter()
            .filter(|id| id.as_str() != own && self.get(id, tick).is_none())
            .map(String::as_str)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Vec3;
    use crate::step::RobotKind;
    use flockmesh_schemas::Stamp;

    fn sample(x: f64, tick: u64) -> PoseSample {
        PoseSample {
            kind: RobotKind::Uav,
            q: Vec3::new(x, 0.0, 0.0),
            p: Vec3::zeros(),
            yaw_rad: 0.0,
            seq: tick,
            stamp: Stamp::Tick(tick),
        }
    }

    #[test]
    fn exact_ticks_are_kept_up_to_the_depth() {
        let mut b = PoseBuffer::new(2);
        b.insert("a", 1, sample(1.0, 1));
        b.insert("a", 2, sample(2.0, 2));
        b.insert("a", 3, sample(3.0, 3));
        assert!(b.get("a", 1).is_none());
        assert_eq!(b.get("a", 2).map(|s| s.q.x), Some(2.0));
        assert_eq!(b.get("a", 3).map(|s| s.q.x), Some(3.0));
        let roster = vec!["a".to_string(), "b".to_string(), "me".to_string()];
        assert_eq!(b.missing(&roster, "me", 2), vec!["b"]);
        assert_eq!(b.missing(&roster, "me", 4), vec!["a", "b"]);
        b.remove("a");
        assert_eq!(b.missing(&roster, "me", 2), vec!["a", "b"]);
    }
}
