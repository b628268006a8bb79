//! How well a mesh run kept time, written to `<run>/timing.json`.
//!
//! Lockstep runs are limited by the slowest agent's answer, so the figure
//! that matters is ticks per second of wall time. Realtime runs are limited
//! by each agent's own timer, so the figure is its period jitter: every
//! telemetry sample carries `loop_period_us` (the time since the previous
//! step started), and the jitter is `|period − dt|`. The percentiles are
//! nearest-rank over all samples, so they are exact sample values and a
//! reader can recompute them from a telemetry recording.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::MeshMode;

/// Loop-timing statistics of one agent (or of the whole fleet).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoopStats {
    /// Period samples used (the first sample of each process and zero
    /// periods are left out: they measure start-up, not the loop).
    pub samples: usize,
    /// The period the agents were configured for, microseconds.
    pub target_us: u32,
    /// Median period, microseconds.
    pub period_p50_us: u32,
    /// 99th-percentile period, microseconds.
    pub period_p99_us: u32,
    /// Longest period, microseconds.
    pub period_max_us: u32,
    /// Median of `|period − target|`, microseconds.
    pub jitter_p50_us: u32,
    /// 99th percentile of `|period − target|`, microseconds.
    pub jitter_p99_us: u32,
    /// Largest `|period − target|`, microseconds.
    pub jitter_max_us: u32,
}

/// Nearest-rank percentile of sorted `v` (`q` in 0..=1); `v` non-empty.
fn percentile(sorted: &[u32], q: f64) -> u32 {
    let n = sorted.len();
    // Nearest rank: the smallest value with at least q·n values ≤ it.
    let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
    sorted[rank - 1]
}

impl LoopStats {
    /// Statistics of `periods` against `target_us`; `None` when empty.
    pub fn of(periods: &[u32], target_us: u32) -> Option<LoopStats> {
        if periods.is_empty() {
            return None;
        }
        let mut p = periods.to_vec();
        p.sort_unstable();
        let mut j: Vec<u32> = periods.iter().map(|x| x.abs_diff(target_us)).collect();
        j.sort_unstable();
        Some(LoopStats {
            samples: p.len(),
            target_us,
            period_p50_us: percentile(&p, 0.5),
            period_p99_us: percentile(&p, 0.99),
            period_max_us: *p.last().unwrap_or(&0),
            jitter_p50_us: percentile(&j, 0.5),
            jitter_p99_us: percentile(&j, 0.99),
            jitter_max_us: *j.last().unwrap_or(&0),
        })
    }
}

/// Collects `loop_period_us` per agent during a realtime run.
#[derive(Debug, Default)]
pub struct PeriodLog {
    periods: BTreeMap<String, Vec<u32>>,
    last_seq: BTreeMap<String, u64>,
}

impl PeriodLog {
    /// Records one telemetry sample of `id` (sequence `seq`). A sequence
    /// that does not follow the last one (a restart, a lost sample) starts
    /// over: its period spans a gap and is not a loop period.
    pub fn record(&mut self, id: &str, seq: u64, period_us: u32) {
        let follows = self
            .last_seq
            .insert(id.to_string(), seq)
            .is_some_and(|last| seq == last.wrapping_add(1));
        if follows && period_us > 0 {
            self.periods
                .entry(id.to_string())
                .or_default()
                .push(period_us);
        }
    }

    /// The statistics per agent and over the whole fleet.
    pub fn report(&self, target_us: u32) -> RealtimeTiming {
        let all: Vec<u32> = self.periods.values().flatten().copied().collect();
        RealtimeTiming {
            fleet: LoopStats::of(&all, target_us),
            agents: self
                .periods
                .iter()
                .filter_map(|(id, p)| LoopStats::of(p, target_us).map(|s| (id.clone(), s)))
                .collect(),
        }
    }
}

/// The realtime section of `timing.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RealtimeTiming {
    /// Every agent's samples together.
    pub fleet: Option<LoopStats>,
    /// Per agent, by id.
    pub agents: BTreeMap<String, LoopStats>,
}

/// `timing.json` ([`Timing::read`] reads it back).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// `lockstep` or `realtime`.
    pub mode: MeshMode,
    /// Agents in the scenario.
    pub agents: usize,
    /// Ticks simulated.
    pub ticks: u64,
    /// Wall time from the first tick to the last, seconds.
    pub wall_s: f64,
    /// `ticks / wall_s`.
    pub ticks_per_s: f64,
    /// Realtime runs: the agents' loop periods.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeTiming>,
}

impl Timing {
    /// Reads `<dir>/timing.json`.
    pub fn read(dir: &Path) -> Result<Timing, crate::run_folder::ReadError> {
        crate::run_folder::read_json(&dir.join(TIMING_JSON))
    }
}

/// The file's name in a mesh run's folder.
pub const TIMING_JSON: &str = "timing.json";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<u32> = (1..=100).collect();
        assert_eq!(percentile(&v, 0.5), 50);
        assert_eq!(percentile(&v, 0.99), 99);
        assert_eq!(percentile(&v, 1.0), 100);
        assert_eq!(percentile(&[7], 0.99), 7);
    }

    #[test]
    fn jitter_is_distance_from_the_target() {
        // 98 on time, one 5 ms late, one 3 ms early.
        let mut p = vec![20_000; 98];
        p.push(25_000);
        p.push(17_000);
        let s = LoopStats::of(&p, 20_000).unwrap();
        assert_eq!(s.samples, 100);
        assert_eq!(s.jitter_p50_us, 0);
        assert_eq!(s.jitter_p99_us, 3_000);
        assert_eq!(s.jitter_max_us, 5_000);
        assert_eq!(s.period_max_us, 25_000);
        assert_eq!(s.period_p50_us, 20_000);
        assert!(LoopStats::of(&[], 20_000).is_none());
    }

    #[test]
    fn gaps_and_restarts_are_not_periods() {
        let mut log = PeriodLog::default();
        log.record("a", 0, 0); // first sample: start-up
        log.record("a", 1, 20_100);
        log.record("a", 2, 19_900);
        log.record("a", 5, 60_000); // samples 3 and 4 lost
        log.record("a", 6, 20_000);
        log.record("a", 0, 0); // restarted
        log.record("a", 1, 20_050);
        let r = log.report(20_000);
        let a = &r.agents["a"];
        assert_eq!(a.samples, 4);
        assert_eq!(a.period_max_us, 20_100);
        assert_eq!(r.fleet.as_ref().unwrap().samples, 4);
    }
}
