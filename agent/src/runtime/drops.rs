//! What the agent dropped, per reason and sender, and when to say so.
//!
//! Why a core of its own: every receiving path of the node (a pose, the
//! own state, the goal, an estop, the clock) can refuse a sample, and an
//! attack is only visible if those refusals are counted where a user looks —
//! the agent's telemetry (`Telemetry::drops`) and, from there, the run's
//! metrics — rather than in a debug line. A flood must not grow memory or
//! the log, so both are bounded here:
//!
//! - **Rows.** At most [`TRACKED_ROWS`] `(reason, sender)` rows are kept
//!   one by one; drops past them are summed per reason in a row without a
//!   sender, so [`Drops::rows`] never exceeds
//!   [`MAX_DROP_ROWS`](flockmesh_schemas::limits::MAX_DROP_ROWS) and a flood
//!   of fake ids costs a fixed amount of memory.
//! - **Log lines.** A drop is logged when its sender's key has not been
//!   logged for a minute (DESIGN §2) *and* its reason has not been logged
//!   for a second, so one sender never hides behind another's flood for
//!   long and a flood of ids is at most one line a second per reason.

use std::collections::BTreeMap;
use std::time::Duration;

use flockmesh_schemas::limits::MAX_DROP_ROWS;
use flockmesh_schemas::reject::RejectCounter;
use flockmesh_schemas::{AgentId, DropCount, DropReason};

/// The `(reason, sender)` rows tracked one by one; the rest of the
/// telemetry's rows are one overflow row per reason.
pub const TRACKED_ROWS: usize = MAX_DROP_ROWS - DropReason::ALL.len();

/// How often one reason may be logged at most.
pub const REASON_LOG_INTERVAL: Duration = Duration::from_secs(1);

/// Whether to log one drop, and what to say with it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Logged {
    /// Drops from this sender key so far, this one included.
    pub sender_total: u64,
    /// Drops from this sender key not logged since its previous line.
    pub suppressed: u64,
}

/// The drop counts of one agent. See the module docs.
#[derive(Clone, Debug)]
pub struct Drops {
    rows: BTreeMap<(DropReason, AgentId), u64>,
    overflow: BTreeMap<DropReason, u64>,
    total: u64,
    per_sender: RejectCounter,
    per_reason: RejectCounter,
}

impl Default for Drops {
    fn default() -> Self {
        Self::new()
    }
}

impl Drops {
    /// Nothing dropped yet.
    pub fn new() -> Self {
        Self {
            rows: BTreeMap::new(),
            overflow: BTreeMap::new(),
            total: 0,
            per_sender: RejectCounter::new(),
            per_reason: RejectCounter::with_interval(REASON_LOG_INTERVAL),
        }
    }

    /// Counts one drop of a sample on `key`, claimed by `sender`, at `now`;
    /// returns what to log, or `None` to count it silently.
    pub fn record(
        &mut self,
        reason: DropReason,
        sender: Option<&AgentId>,
        key: &str,
        now: Duration,
    ) -> Option<Logged> {
        self.total = self.total.saturating_add(1);
        let tracked = sender
            .map(|id| (reason, id.clone()))
            .filter(|key| self.rows.contains_key(key) || self.rows.len() < TRACKED_ROWS);
        let n = match tracked {
            Some(key) => self.rows.entry(key).or_insert(0),
            None => self.overflow.entry(reason).or_insert(0),
        };
        *n = n.saturating_add(1);
        let sender_verdict = self.per_sender.record(key, now);
        if !sender_verdict.log || !self.per_reason.record(reason.as_str(), now).log {
            return None;
        }
        Some(Logged {
            sender_total: sender_verdict.sender_total,
            suppressed: sender_verdict.suppressed,
        })
    }

    /// Every drop so far.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Drops for `reason`, over every sender.
    pub fn of(&self, reason: DropReason) -> u64 {
        let tracked: u64 = self
            .rows
            .iter()
            .filter(|((r, _), _)| *r == reason)
            .map(|(_, n)| n)
            .sum();
        tracked + self.overflow.get(&reason).copied().unwrap_or(0)
    }

    /// The rows the telemetry carries: the tracked rows in (reason, sender)
    /// order, then one row per reason without a sender for the rest.
    pub fn rows(&self) -> Vec<DropCount> {
        self.rows
            .iter()
            .map(|((reason, sender), &count)| DropCount {
                reason: *reason,
                sender: Some(sender.clone()),
                count,
            })
            .chain(self.overflow.iter().map(|(&reason, &count)| DropCount {
                reason,
                sender: None,
                count,
            }))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(s: &str) -> AgentId {
        AgentId::new(s).unwrap()
    }

    #[test]
    fn counts_per_reason_and_sender() {
        let mut d = Drops::new();
        let t = Duration::ZERO;
        d.record(DropReason::OutOfSequence, Some(&id("uav2")), "k/uav2", t);
        d.record(DropReason::OutOfSequence, Some(&id("uav2")), "k/uav2", t);
        d.record(DropReason::Malformed, None, "k/??", t);
        d.record(DropReason::Implausible, Some(&id("uav1")), "k/uav1", t);
        assert_eq!(d.total(), 4);
        assert_eq!(d.of(DropReason::OutOfSequence), 2);
        let rows: Vec<(DropReason, Option<String>, u64)> = d
            .rows()
            .into_iter()
            .map(|r| (r.reason, r.sender.map(|s| s.as_str().to_owned()), r.count))
            .collect();
        assert_eq!(
            rows,
            vec![
                (DropReason::Implausible, Some("uav1".into()), 1),
                (DropReason::OutOfSequence, Some("uav2".into()), 2),
                (DropReason::Malformed, None, 1),
            ]
        );
    }

    #[test]
    fn a_flood_of_ids_is_bounded_in_rows_and_log_lines() {
        let mut d = Drops::new();
        let mut logged = 0;
        for i in 0..10_000u32 {
            let sender = id(&format!("fake{i}"));
            let now = Duration::from_millis(u64::from(i)); // 10 s of flood
            if d.record(
                DropReason::Implausible,
                Some(&sender),
                &format!("k/fake{i}"),
                now,
            )
            .is_some()
            {
                logged += 1;
            }
        }
        assert_eq!(d.total(), 10_000);
        assert_eq!(d.of(DropReason::Implausible), 10_000);
        let rows = d.rows();
        assert_eq!(rows.len(), TRACKED_ROWS + 1);
        assert!(rows.len() <= MAX_DROP_ROWS);
        assert_eq!(rows.last().unwrap().sender, None);
        assert_eq!(rows.last().unwrap().count, 10_000 - TRACKED_ROWS as u64);
        // At most one line a second for the reason (10 s of flood), and
        // past the tracked keys the shared overflow key is logged once a
        // minute: the first line, one a second later, then silence.
        assert_eq!(logged, 2);
    }

    #[test]
    fn one_sender_is_logged_once_a_minute() {
        let mut d = Drops::new();
        let me = id("uav2");
        let mut lines = Vec::new();
        for s in 0..130u64 {
            if let Some(l) = d.record(
                DropReason::OutOfSequence,
                Some(&me),
                "k/uav2",
                Duration::from_secs(s),
            ) {
                lines.push((s, l.suppressed));
            }
        }
        assert_eq!(lines, vec![(0, 0), (60, 59), (120, 59)]);
    }
}
