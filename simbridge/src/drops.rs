//! What the run's receivers dropped, as events and metrics.
//!
//! Why: an attack on a running fleet (a forged pose, a replayed clear, a
//! command from a stranger) is refused where it lands — an agent or the
//! simbridge — and counted there per reason and sender. This turns those
//! counts into the run's record: a `dropped` event when a receiver first
//! drops something of a (reason, sender) and each time that count doubles
//! (so a flood of a million drops is ~20 events, not a million), a last one
//! with the final count when the run ends, and `metrics.json`'s `drops`
//! (the final counts). A run without an attack has none of them, so pure
//! and lockstep runs stay byte-identical.

use std::collections::BTreeMap;

use flockmesh_schemas::{DropCount, DropReason};

use crate::record::EventKind;

/// The receiver named for the simbridge's own drops.
pub const SIMBRIDGE: &str = "simbridge";

/// One receiver's count of one (reason, sender): `(by, reason, sender)`.
type Row = (String, DropReason, Option<String>);

/// The counts seen so far and the count each last event reported.
#[derive(Clone, Debug, Default)]
pub struct DropWatch {
    rows: BTreeMap<Row, (u64, u64)>,
}

impl DropWatch {
    /// An agent's telemetry reported these cumulative rows; returns the
    /// events to record.
    pub fn observe(&mut self, by: &str, rows: &[DropCount]) -> Vec<EventKind> {
        let mut events = Vec::new();
        for r in rows {
            let key = (
                by.to_owned(),
                r.reason,
                r.sender.as_ref().map(|s| s.as_str().to_owned()),
            );
            let seen = self.rows.get(&key).map_or(0, |(c, _)| *c);
            // Counts only grow; a restarted agent starts again from zero
            // and adds to what was seen.
            let count = if r.count >= seen {
                r.count
            } else {
                seen.saturating_add(r.count)
            };
            if count > 0 {
                events.extend(self.observe_row(key, count));
            }
        }
        events
    }

    /// The simbridge itself dropped one sample.
    pub fn own(&mut self, reason: DropReason, sender: Option<&str>) -> Vec<EventKind> {
        self.dropped_by(SIMBRIDGE, reason, sender)
    }

    /// The receiver `by` (the simbridge, a mission station's recorder)
    /// dropped one sample itself.
    pub fn dropped_by(
        &mut self,
        by: &str,
        reason: DropReason,
        sender: Option<&str>,
    ) -> Vec<EventKind> {
        let key = (by.to_owned(), reason, sender.map(str::to_owned));
        let count = self.rows.get(&key).map_or(0, |(c, _)| *c) + 1;
        self.observe_row(key, count)
    }

    fn observe_row(&mut self, key: Row, count: u64) -> Vec<EventKind> {
        let (c, reported) = self.rows.entry(key.clone()).or_insert((0, 0));
        *c = count;
        if *reported == 0 || count >= reported.saturating_mul(2) {
            *reported = count;
            return vec![event(&key, count)];
        }
        Vec::new()
    }

    /// The run ended: an event for every count past its last report.
    pub fn finish(&mut self) -> Vec<EventKind> {
        let mut events = Vec::new();
        for (key, (count, reported)) in &mut self.rows {
            if *count > *reported {
                *reported = *count;
                events.push(event(key, *count));
            }
        }
        events
    }
}

fn event((by, reason, sender): &Row, count: u64) -> EventKind {
    EventKind::Dropped {
        by: by.clone(),
        reason: *reason,
        sender: sender.clone(),
        count,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flockmesh_schemas::AgentId;

    fn row(reason: DropReason, sender: &str, count: u64) -> DropCount {
        DropCount {
            reason,
            sender: Some(AgentId::new(sender).unwrap()),
            count,
        }
    }

    fn counts(events: &[EventKind]) -> Vec<u64> {
        events
            .iter()
            .map(|e| match e {
                EventKind::Dropped { count, .. } => *count,
                _ => panic!("{e:?}"),
            })
            .collect()
    }

    #[test]
    fn first_drop_doublings_and_the_final_count_are_events() {
        let mut w = DropWatch::default();
        let mut seen = Vec::new();
        for n in 1..=1000 {
            seen.extend(w.observe("uav1", &[row(DropReason::OutOfSequence, "uav2", n)]));
        }
        assert_eq!(counts(&seen), vec![1, 2, 4, 8, 16, 32, 64, 128, 256, 512]);
        assert_eq!(counts(&w.finish()), vec![1000]);
        assert!(w.finish().is_empty());
    }

    #[test]
    fn a_restarted_agent_adds_to_its_count_and_own_drops_are_the_simbridges() {
        let mut w = DropWatch::default();
        w.observe("uav1", &[row(DropReason::Malformed, "x", 5)]);
        w.observe("uav1", &[row(DropReason::Malformed, "x", 3)]);
        let e = w.finish();
        assert_eq!(counts(&e), vec![8]);
        let own = w.own(DropReason::Unsealed, Some("uav1"));
        match &own[0] {
            EventKind::Dropped { by, reason, .. } => {
                assert_eq!((by.as_str(), *reason), (SIMBRIDGE, DropReason::Unsealed))
            }
            e => panic!("{e:?}"),
        }
    }
}
