//! What `bench` reports: the rows of every figure (`--json`) and the
//! Markdown table.

use serde::Serialize;

/// Percentiles of a latency sample (µs).
#[derive(Clone, Debug, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub n: usize,
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
}

pub(super) fn percentiles(mut v: Vec<u64>) -> Percentiles {
    v.sort_unstable();
    let at = |q: f64| {
        if v.is_empty() {
            return f64::NAN;
        }
        let i = ((v.len() as f64 - 1.0) * q).round() as usize;
        v[i] as f64 / 1e3
    };
    Percentiles {
        n: v.len(),
        p50_us: at(0.5),
        p99_us: at(0.99),
    }
}

/// Pose publish → the receiving loop has it, against raw Zenoh.
#[derive(Clone, Debug, Serialize)]
pub struct Latency {
    /// Raw put → subscriber callback.
    pub raw: Percentiles,
    /// Pose publish → in the receiving agent loop's neighbour table.
    pub mesh: Percentiles,
    /// mesh p50 / raw p50.
    pub ratio_p50: f64,
    /// mesh p99 / raw p99.
    pub ratio_p99: f64,
}

/// One fleet size of the fan-in figure.
#[derive(Clone, Debug, Serialize)]
pub struct FanInRow {
    /// Fleet size.
    pub n: usize,
    /// Flat layout: poses received per agent per tick (mean over agents).
    pub flat_mean: f64,
    /// Sharded layout, mean over agents.
    pub sharded_mean: f64,
    /// Sharded layout, the busiest agent.
    pub sharded_max: f64,
}

/// The fan-in figure: rows and log-log slopes.
#[derive(Clone, Debug, Serialize)]
pub struct FanIn {
    /// Group centres' spacing (m); groups of four UAVs 0.5 m apart.
    pub group_spacing_m: f64,
    /// Cell size (m).
    pub cell_m: f64,
    /// One row per fleet size.
    pub rows: Vec<FanInRow>,
    /// Slope of log(flat mean) against log(N), first to last size.
    pub slope_flat: f64,
    /// Same for the sharded mean.
    pub slope_sharded_mean: f64,
    /// Same for the sharded maximum.
    pub slope_sharded_max: f64,
    /// The sharded mean's slope over the sizes from 50 on, once the fleet
    /// is larger than one neighbourhood (9 cells of 4 m hold 36 UAVs).
    pub slope_sharded_mean_from_50: f64,
    /// Same for the sharded maximum.
    pub slope_sharded_max_from_50: f64,
}

/// One lockstep mesh run.
#[derive(Clone, Debug, Serialize)]
pub struct LockstepRow {
    /// Agents.
    pub n: usize,
    /// `lattice`: one dense lattice, every UAV within r of every other;
    /// `groups`: groups of four 5 m apart (the scale rows).
    pub fleet: String,
    /// Processes and keys.
    pub layout: super::scale::Layout,
    /// Processes the agents ran in.
    pub processes: usize,
    /// Why the row has no figure (not run, or the run failed); `None`
    /// when it was measured.
    pub error: Option<String>,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks per wall second.
    pub ticks_per_s: f64,
    /// `ticks_per_s · dt` (dt = 20 ms).
    pub real_time_factor: f64,
}

/// One agent's cost in a realtime run.
#[derive(Clone, Debug, Serialize)]
pub struct AgentCost {
    /// Its neighbours (all within r).
    pub neighbours: usize,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Largest resident set seen (MB).
    pub rss_max_mb: f64,
    /// CPU time over wall time while flying, percent of one core.
    pub cpu_percent: f64,
    /// Wall seconds measured over.
    pub measured_s: f64,
}

/// Everything `bench` measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Quick mode.
    pub quick: bool,
    /// Latency (`None` with `--scale-only`).
    pub latency: Option<Latency>,
    /// Fan-in (`None` with `--scale-only`).
    pub fan_in: Option<FanIn>,
    /// Lockstep throughput: the dense lattice (one process per agent,
    /// flat), then the spread fleet in every layout.
    pub lockstep: Vec<LockstepRow>,
    /// Realtime loop-period jitter of the spread fleet in every layout.
    pub realtime: Vec<super::scale::RealtimeRow>,
    /// Agent cost (`None` with `--scale-only`).
    pub agent: Option<AgentCost>,
}

/// The report as a Markdown table (one row per figure, with its goal).
pub fn table(r: &BenchReport) -> String {
    let mut s =
        String::from("| figure | measured | reference | ratio | goal |\n|---|---|---|---|---|\n");
    if let Some(l) = &r.latency {
        s.push_str(&format!(
        "| latency p50, pose → neighbour loop (loopback, via router) | {:.0} µs | raw Zenoh {:.0} µs | {:.2} | ≤ 1.3 |\n",
        l.mesh.p50_us, l.raw.p50_us, l.ratio_p50
    ));
        s.push_str(&format!(
            "| latency p99 | {:.0} µs | raw Zenoh {:.0} µs | {:.2} | < 1000 µs |\n",
            l.mesh.p99_us, l.raw.p99_us, l.ratio_p99
        ));
    }
    if let Some(f) = &r.fan_in {
        for row in &f.rows {
            s.push_str(&format!(
            "| fan-in N = {}: poses per agent per tick, sharded mean / max | {:.1} / {:.1} | flat {:.1} | {:.3} | flat in N |\n",
            row.n,
            row.sharded_mean,
            row.sharded_max,
            row.flat_mean,
            row.sharded_mean / row.flat_mean
        ));
        }
        s.push_str(&format!(
        "| fan-in log-log slope over all N, sharded mean / max | {:.2} / {:.2} | flat {:.2} | – | ≤ 0.1 |\n",
        f.slope_sharded_mean, f.slope_sharded_max, f.slope_flat
    ));
        s.push_str(&format!(
        "| fan-in log-log slope from N = 50, sharded mean / max | {:.2} / {:.2} | – | – | ≤ 0.1 |\n",
        f.slope_sharded_mean_from_50, f.slope_sharded_max_from_50
    ));
    }
    for row in &r.lockstep {
        let what = match row.fleet.as_str() {
            "lattice" => format!("lockstep mesh N = {} ({} ticks)", row.n, row.ticks),
            _ => format!(
                "lockstep mesh N = {}, groups, {} ({} processes, {} ticks)",
                row.n,
                row.layout.name(),
                row.processes,
                row.ticks
            ),
        };
        match &row.error {
            Some(why) => s.push_str(&format!(
                "| {what} | – ({why}) | 50 ticks/s (real time) | – | ≥ 1× at N = 200, ≥ 0.25× at N = 1000 |\n"
            )),
            None => s.push_str(&format!(
                "| {what} | {:.1} ticks/s | 50 ticks/s (real time) | {:.2}× real time | ≥ 1× at N = 200, ≥ 0.25× at N = 1000 |\n",
                row.ticks_per_s, row.real_time_factor
            )),
        }
    }
    for row in &r.realtime {
        if let Some(why) = &row.error {
            s.push_str(&format!(
                "| realtime N = {}, groups, {} ({} processes) at {} Hz | – ({why}) | period 20000 µs | – | p99 ≤ 5000 µs |\n",
                row.n,
                row.layout.name(),
                row.processes,
                row.rate_hz
            ));
            continue;
        }
        s.push_str(&format!(
            "| realtime N = {}, groups, {} ({} processes) at {} Hz: loop-period jitter p50 / p99 / max | {} / {} / {} µs | period 20000 µs | {:.3} (p99 / period) | p99 ≤ 5000 µs |\n",
            row.n,
            row.layout.name(),
            row.processes,
            row.rate_hz,
            row.jitter_p50_us,
            row.jitter_p99_us,
            row.jitter_max_us,
            f64::from(row.jitter_p99_us) / 20_000.0
        ));
    }
    if let Some(a) = &r.agent {
        s.push_str(&format!(
            "| one agent, {} neighbours at {} Hz: RSS | {:.1} MB | – | – | ≤ 30 MB |\n",
            a.neighbours, a.rate_hz, a.rss_max_mb
        ));
        s.push_str(&format!(
            "| one agent: CPU ({:.0} s) | {:.1} % of a core | – | – | ≤ 5 % (a Pi) |\n",
            a.measured_s, a.cpu_percent
        ));
    }
    s
}
