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
//!
//! In the sharded layout the clock also says under which grid cell each
//! roster member publishes its pose of the tick (`SimClock::cells`); a UAV
//! then requires only the members in the 3 × 3 cells around its own (and
//! every member on the flat key, the UGVs): every robot within r of it,
//! without waiting for, or receiving, the rest of the fleet.

use std::collections::BTreeMap;
use std::sync::Arc;

use flockmesh_schemas::{Cell, SimClock};

use crate::runtime::neighbours::PoseSample;

/// Ticks kept per id.
pub const DEFAULT_DEPTH: usize = 8;

/// Poses by id, then by tick.
#[derive(Clone, Debug, Default)]
pub struct PoseBuffer {
    depth: usize,
    by_id: BTreeMap<String, BTreeMap<u64, PoseSample>>,
    /// The clock of each recent tick (its roster and cells), shared: a
    /// host's agents hold the one decoded clock, not a copy each.
    rosters: BTreeMap<u64, Arc<SimClock>>,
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
        // No key allocation for an id already known (every pose but the
        // first of each agent).
        let ticks = match self.by_id.get_mut(id) {
            Some(t) => t,
            None => self.by_id.entry(id.to_owned()).or_default(),
        };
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

    /// Records the clock of `tick` (its roster and cells); the newest
    /// `depth` ticks are kept.
    pub fn record_roster(&mut self, tick: u64, clock: Arc<SimClock>) {
        self.rosters.insert(tick, clock);
        while self.rosters.len() > self.depth {
            self.rosters.pop_first();
        }
    }

    /// Whose pose of `needed` a tick with `roster` uses and waits for: the
    /// ids of `roster` other than `own` that were also in the roster of
    /// `needed`; none if that roster was not seen. With `near` (a sharded
    /// UAV: the cells around its own) and cells in the clock of `needed`,
    /// only those whose pose of `needed` was published in one of `near`
    /// or on the flat key. In roster order.
    pub fn required(
        &self,
        roster: &[flockmesh_schemas::AgentId],
        own: &str,
        needed: u64,
        near: Option<&[Cell; 9]>,
    ) -> Vec<String> {
        let Some(then) = self.rosters.get(&needed) else {
            return Vec::new();
        };
        let cells = (!then.cells.is_empty() && then.cells.len() == then.roster.len())
            .then_some(&then.cells);
        // Over the roster of `needed`, the cell first (an integer test, so
        // a sharded tick of N agents costs N of those and a string search
        // per neighbour only), then whether it is in the roster now (both
        // are sorted, so the result is in roster order).
        let same = std::ptr::eq(then.roster.as_slice(), roster) || then.roster == roster;
        then.roster
            .iter()
            .enumerate()
            .filter(|(j, _)| match (near, cells) {
                (Some(near), Some(cells)) => cells[*j].is_none_or(|c| near.contains(&c)),
                _ => true,
            })
            .map(|(_, id)| id)
            .filter(|id| id.as_str() != own)
            .filter(|id| same || roster.binary_search(id).is_ok())
            .map(|id| id.as_str().to_owned())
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

    fn agent_ids(v: &[&str]) -> Vec<flockmesh_schemas::AgentId> {
        v.iter()
            .map(|s| flockmesh_schemas::AgentId::new(*s).unwrap())
            .collect()
    }

    fn clock(tick: u64, roster: &[&str], cells: Vec<Option<Cell>>) -> Arc<SimClock> {
        Arc::new(SimClock {
            header: flockmesh_schemas::Header::new(
                flockmesh_schemas::AgentId::new("simbridge").unwrap(),
                tick,
                Stamp::Tick(tick),
            ),
            tick,
            dt_s: 0.02,
            t_s: tick as f64 * 0.02,
            roster: agent_ids(roster),
            cells,
        })
    }

    #[test]
    fn a_tick_requires_those_in_the_roster_of_the_tick_it_reads() {
        let mut b = PoseBuffer::new(4);
        // "c" was restarted at tick 3; "b" paused from tick 2 to tick 4.
        b.record_roster(1, clock(1, &["a", "b", "me"], vec![]));
        b.record_roster(2, clock(2, &["a", "me"], vec![]));
        b.record_roster(3, clock(3, &["a", "c", "me"], vec![]));
        b.record_roster(4, clock(4, &["a", "b", "c", "me"], vec![]));
        let now = agent_ids(&["a", "b", "c", "me"]);
        // No delay: everyone of the tick.
        assert_eq!(b.required(&now, "me", 4, None), ids(&["a", "b", "c"]));
        // Reading tick 1: "c" did not exist then, "b" did.
        assert_eq!(b.required(&now, "me", 1, None), ids(&["a", "b"]));
        // Reading tick 2: "b" was paused.
        assert_eq!(b.required(&now, "me", 2, None), ids(&["a"]));
        // A tick this agent never saw (it started later): nothing.
        assert!(b.required(&now, "me", 0, None).is_empty());
        // Only the newest `depth` rosters are kept.
        b.record_roster(5, clock(5, &["a", "b", "c", "me"], vec![]));
        assert!(b.required(&now, "me", 1, None).is_empty());
    }

    #[test]
    fn a_sharded_tick_requires_the_cells_around_its_own_and_the_flat_keys() {
        let mut b = PoseBuffer::new(4);
        let c = |x, y| Some(Cell { x, y });
        // "a" next door, "b" two cells away, "g" a UGV on the flat key.
        let roster = ["a", "b", "g", "me"];
        b.record_roster(7, clock(7, &roster, vec![c(1, 1), c(2, 0), None, c(0, 0)]));
        let now = agent_ids(&roster);
        let near = Cell { x: 0, y: 0 }.neighbourhood();
        assert_eq!(b.required(&now, "me", 7, Some(&near)), ids(&["a", "g"]));
        // Without `near` (a UGV, or the flat layout): everyone.
        assert_eq!(b.required(&now, "me", 7, None), ids(&["a", "b", "g"]));
        // A clock without cells (the flat layout) filters nothing.
        b.record_roster(8, clock(8, &roster, vec![]));
        assert_eq!(
            b.required(&now, "me", 8, Some(&near)),
            ids(&["a", "b", "g"])
        );
    }
}
