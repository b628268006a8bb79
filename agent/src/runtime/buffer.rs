//! The lockstep pose buffer: the last few poses of every agent, by tick.
//!
//! Why not only the latest pose: in lockstep a fast neighbour may already
//! have published tick `t + 1` while this agent computes `t` with a delay
//! of one tick, i.e. from poses stamped exactly `t − 1`. Using "the latest"
//! would make the result depend on network timing; keeping a few ticks per
//! id and asking for one exact tick makes it deterministic (the mesh run
//! equals the pure run). Pure: no clock, no IO.
//!
//! It also keeps the roster of the last ticks: with a delay of d ticks,
//! tick t needs the poses of tick t − d, and only from the agents that
//! were in the roster *then* (an agent restarted at tick k never published
//! a pose of k − d, and one that was paused published nothing while it was
//! off the roster). An agent that did not see the clock of t − d (it
//! started later) needs nothing of that tick. So what a tick waits for is
//! a function of the ticks, never of who happened to be fast.

use std::collections::BTreeMap;

use crate::runtime::neighbours::PoseSample;

/// Ticks kept per id.
pub const DEFAULT_DEPTH: usize = 8;

/// Poses by id, then by tick.
#[derive(Clone, Debug, Default)]
pub struct PoseBuffer {
    depth: usize,
    by_id: BTreeMap<String, BTreeMap<u64, PoseSample>>,
    rosters: BTreeMap<u64, Vec<String>>,
}

impl PoseBuffer {
    /// A buffer keeping `depth` (at least 1) ticks per id.
    pub fn new(depth: usize) -> Self {
        Self {
            depth: depth.max(1),
            by_id: BTreeMap::new(),
            rosters: BTreeMap::new(),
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

    /// Forgets everything (the simulation restarted).
    pub fn clear(&mut self) {
        self.by_id.clear();
        self.rosters.clear();
    }

    /// Records the roster of the clock of `tick`; the newest `depth` ticks
    /// are kept.
    pub fn record_roster(&mut self, tick: u64, roster: Vec<String>) {
        self.rosters.insert(tick, roster);
        while self.rosters.len() > self.depth {
            self.rosters.pop_first();
        }
    }

    /// Whose pose of `needed` a tick with `roster` uses and waits for: the
    /// ids of `roster` other than `own` that were also in the roster of
    /// `needed`; none if that roster was not seen. In roster order.
    pub fn required(&self, roster: &[String], own: &str, needed: u64) -> Vec<String> {
        let Some(then) = self.rosters.get(&needed) else {
            return Vec::new();
        };
        roster
            .iter()
            .filter(|id| id.as_str() != own && then.contains(id))
            .cloned()
            .collect()
    }

    /// The ids of `ids` with no pose stamped `tick`, in their order.
    pub fn missing<'a>(&self, ids: &'a [String], tick: u64) -> Vec<&'a str> {
        ids.iter()
            .filter(|id| self.get(id, tick).is_none())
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
            phase: flockmesh_schemas::FlightPhase::Flying,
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
        let others = vec!["a".to_string(), "b".to_string()];
        assert_eq!(b.missing(&others, 2), vec!["b"]);
        assert_eq!(b.missing(&others, 4), vec!["a", "b"]);
    }

    fn ids(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn a_tick_requires_those_in_the_roster_of_the_tick_it_reads() {
        let mut b = PoseBuffer::new(4);
        // "c" was restarted at tick 3; "b" paused from tick 2 to tick 4.
        b.record_roster(1, ids(&["a", "b", "me"]));
        b.record_roster(2, ids(&["a", "me"]));
        b.record_roster(3, ids(&["a", "c", "me"]));
        b.record_roster(4, ids(&["a", "b", "c", "me"]));
        let now = ids(&["a", "b", "c", "me"]);
        // No delay: everyone of the tick.
        assert_eq!(b.required(&now, "me", 4), ids(&["a", "b", "c"]));
        // Reading tick 1: "c" did not exist then, "b" did.
        assert_eq!(b.required(&now, "me", 1), ids(&["a", "b"]));
        // Reading tick 2: "b" was paused.
        assert_eq!(b.required(&now, "me", 2), ids(&["a"]));
        // A tick this agent never saw (it started later): nothing.
        assert!(b.required(&now, "me", 0).is_empty());
        // Only the newest `depth` rosters are kept.
        b.record_roster(5, now.clone());
        assert!(b.required(&now, "me", 1).is_empty());
    }
}
