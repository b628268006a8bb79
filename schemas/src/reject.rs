//! Counting malformed samples and rate-limiting their log lines.
//!
//! DESIGN §2: a bad sample is counted, logged at most once per sender per
//! minute, and dropped. A peer that floods bad samples must not flood the
//! log or grow memory, so this is a pure counter: the caller hands in the
//! time (a monotonic `Duration`, e.g. since the process started) and gets
//! back whether to log. No clock is read here.
//!
//! Memory is bounded: at most [`MAX_TRACKED_SENDERS`] sender keys are
//! tracked, each at most [`MAX_SENDER_KEY_BYTES`] long; rejects from any
//! other sender are counted together under one overflow entry, which is
//! rate-limited like a sender.

use std::collections::BTreeMap;
use std::time::Duration;

/// The default interval between two log lines for one sender.
pub const LOG_INTERVAL: Duration = Duration::from_secs(60);

/// How many distinct sender keys are tracked individually.
pub const MAX_TRACKED_SENDERS: usize = 1024;

/// Longer sender keys are counted under the overflow entry.
pub const MAX_SENDER_KEY_BYTES: usize = 256;

/// What to do about one rejected sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verdict {
    /// Log this reject. `false` means count it silently.
    pub log: bool,
    /// Rejects counted for this sender so far, this one included.
    pub sender_total: u64,
    /// Rejects from this sender that were not logged since the previous
    /// logged one (report it in the log line: "and N more").
    pub suppressed: u64,
    /// The sender was not tracked individually (too many senders, or a key
    /// too long); the counts are those of the shared overflow entry.
    pub overflow: bool,
}

#[derive(Debug, Clone, Default)]
struct Entry {
    total: u64,
    suppressed: u64,
    last_logged: Option<Duration>,
}

impl Entry {
    fn record(&mut self, now: Duration, interval: Duration, overflow: bool) -> Verdict {
        self.total = self.total.saturating_add(1);
        // A time earlier than the last log (a restarted clock) logs at once
        // rather than suppressing until the old time comes round again.
        let log = match self.last_logged {
            None => true,
            Some(last) => now < last || now - last >= interval,
        };
        let suppressed = self.suppressed;
        if log {
            self.last_logged = Some(now);
            self.suppressed = 0;
        } else {
            self.suppressed = self.suppressed.saturating_add(1);
        }
        Verdict {
            log,
            sender_total: self.total,
            suppressed: if log { suppressed } else { self.suppressed },
            overflow,
        }
    }
}

/// Counts rejected samples per sender key and rate-limits their logging.
#[derive(Debug, Clone)]
pub struct RejectCounter {
    interval: Duration,
    senders: BTreeMap<String, Entry>,
    overflow: Entry,
    total: u64,
}

impl Default for RejectCounter {
    fn default() -> Self {
        Self::new()
    }
}

impl RejectCounter {
    /// A counter that logs each sender at most once per [`LOG_INTERVAL`].
    pub fn new() -> Self {
        Self::with_interval(LOG_INTERVAL)
    }

    /// A counter with another log interval.
    pub fn with_interval(interval: Duration) -> Self {
        Self {
            interval,
            senders: BTreeMap::new(),
            overflow: Entry::default(),
            total: 0,
        }
    }

    /// Records one rejected sample from `sender` (its key expression) at
    /// time `now`, and says whether to log it.
    pub fn record(&mut self, sender: &str, now: Duration) -> Verdict {
        self.total = self.total.saturating_add(1);
        if let Some(entry) = self.senders.get_mut(sender) {
            return entry.record(now, self.interval, false);
        }
        if self.senders.len() < MAX_TRACKED_SENDERS && sender.len() <= MAX_SENDER_KEY_BYTES {
            return self.senders.entry(sender.to_owned()).or_default().record(
                now,
                self.interval,
                false,
            );
        }
        self.overflow.record(now, self.interval, true)
    }

    /// Rejects counted for `sender` (0 if untracked or never seen).
    pub fn count(&self, sender: &str) -> u64 {
        self.senders.get(sender).map_or(0, |e| e.total)
    }

    /// Rejects counted over all senders, the overflow entry included.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Rejects counted under the overflow entry.
    pub fn overflow_count(&self) -> u64 {
        self.overflow.total
    }

    /// The tracked senders and their counts, in key order.
    pub fn senders(&self) -> impl Iterator<Item = (&str, u64)> + '_ {
        self.senders.iter().map(|(k, e)| (k.as_str(), e.total))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Duration = Duration::from_secs(1);

    #[test]
    fn logs_once_per_interval_per_sender_and_reports_suppressed() {
        let mut c = RejectCounter::new();
        let a = "flockmesh/v6/f/pose/a";
        let v = c.record(a, Duration::ZERO);
        assert_eq!(
            v,
            Verdict {
                log: true,
                sender_total: 1,
                suppressed: 0,
                overflow: false
            }
        );
        let v = c.record(a, 10 * S);
        assert!(!v.log);
        assert_eq!((v.sender_total, v.suppressed), (2, 1));
        let v = c.record(a, 59 * S + Duration::from_nanos(999_999_999));
        assert!(!v.log, "59.999999999 s after the last log is still inside");
        assert_eq!((v.sender_total, v.suppressed), (3, 2));
        let v = c.record(a, 60 * S);
        assert!(v.log, "exactly 60 s after the last log");
        assert_eq!((v.sender_total, v.suppressed), (4, 2));
        // The window restarts at the logged time, not at the first reject.
        assert!(!c.record(a, 119 * S).log);
        assert!(c.record(a, 120 * S).log);
        assert_eq!(c.count(a), 6);
    }

    #[test]
    fn senders_are_independent() {
        let mut c = RejectCounter::with_interval(10 * S);
        assert!(c.record("a", S).log);
        assert!(c.record("b", 2 * S).log);
        assert!(!c.record("a", 3 * S).log);
        assert!(!c.record("b", 11 * S).log);
        assert!(c.record("a", 11 * S).log);
        assert_eq!(c.total(), 5);
        assert_eq!(c.senders().collect::<Vec<_>>(), vec![("a", 3), ("b", 2)]);
        assert_eq!(c.count("nobody"), 0);
    }

    #[test]
    fn time_going_backwards_logs_and_restarts_the_window() {
        let mut c = RejectCounter::new();
        assert!(c.record("a", 100 * S).log);
        assert!(c.record("a", 5 * S).log);
        assert!(!c.record("a", 6 * S).log);
    }

    #[test]
    fn too_many_senders_share_one_rate_limited_overflow_entry() {
        let mut c = RejectCounter::new();
        for i in 0..MAX_TRACKED_SENDERS {
            assert!(c.record(&format!("k{i}"), Duration::ZERO).log);
        }
        let v = c.record("one-more", Duration::ZERO);
        assert!(v.log && v.overflow && v.sender_total == 1);
        let v = c.record("and-another", S);
        assert!(!v.log && v.overflow && v.sender_total == 2);
        let long = "x".repeat(MAX_SENDER_KEY_BYTES + 1);
        assert!(c.record(&long, 2 * S).overflow);
        assert_eq!(c.overflow_count(), 3);
        assert_eq!(c.senders().count(), MAX_TRACKED_SENDERS);
        assert_eq!(c.total(), MAX_TRACKED_SENDERS as u64 + 3);
        // A sender already tracked keeps its own entry.
        assert!(!c.record("k0", S).overflow);
    }
}
