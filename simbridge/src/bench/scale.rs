//! The scale rows: a spread fleet ([`super::groups_scenario`]) at N = 200
//! and N = 1,000, flown over the real mesh in each layout side by side in
//! one run — one agent process per robot or host processes of many agents
//! (`--agents-per-process`), flat or sharded pose keys — in lockstep
//! (ticks per second, real-time factor) and, at N = 200, in real time at
//! 50 Hz (the agents' loop-period jitter from their telemetry).
//!
//! Why the spread fleet: sharding saves what a neighbourhood does not need,
//! so it is measured on a fleet whose neighbourhood does not grow with N
//! (groups of four 5 m apart, r = 3.5 m). The dense-lattice rows above it
//! show the other end: there every UAV needs every pose.

use std::time::Duration;

use anyhow::Result;
use serde::Serialize;

use super::{groups_scenario, BenchOptions};
use crate::mesh::{run_mesh, Agents, AgentsPerProcess, MeshMode, MeshOptions};
use crate::runner::RunOptions;

/// Cell size of the sharded rows (m): the groups' spacing, at least r.
pub const CELL_M: f64 = 5.0;

/// How the fleet was spread over processes and keys.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Layout {
    /// Agents per process (1: one `flockmesh-agent run` per robot).
    pub agents_per_process: usize,
    /// Sharded pose keys (cells of [`CELL_M`]).
    pub sharded: bool,
}

impl Layout {
    /// "process" or "host", then "flat" or "sharded".
    pub fn name(&self) -> String {
        format!(
            "{}, {}",
            if self.agents_per_process == 1 {
                "one process per agent".to_string()
            } else {
                format!("hosts of {}", self.agents_per_process)
            },
            if self.sharded { "sharded" } else { "flat" }
        )
    }
}

/// One realtime run of the spread fleet.
#[derive(Clone, Debug, Serialize)]
pub struct RealtimeRow {
    /// Agents.
    pub n: usize,
    /// Its layout.
    pub layout: Layout,
    /// Processes the agents ran in.
    pub processes: usize,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Loop periods measured (the agents' telemetry).
    pub samples: usize,
    /// Median `|period − 20 ms|` over the fleet (µs).
    pub jitter_p50_us: u32,
    /// 99th percentile (µs).
    pub jitter_p99_us: u32,
    /// Largest (µs).
    pub jitter_max_us: u32,
}

fn options(
    bench: &BenchOptions,
    name: &str,
    mode: MeshMode,
    layout: Layout,
) -> (MeshOptions, std::path::PathBuf) {
    let dir = bench.work_dir.join(name);
    let mut mesh = MeshOptions::new(
        RunOptions {
            replace: true,
            mcap: false,
            plots: false,
            ..RunOptions::new(&dir)
        },
        mode,
        Agents::Spawn {
            binary: bench.agent_bin.clone(),
        },
    );
    mesh.ready_timeout = Duration::from_secs(600);
    mesh.tick_timeout = Duration::from_secs(120);
    mesh.agents_per_process = AgentsPerProcess::Fixed(layout.agents_per_process);
    mesh.pose_cell_m = layout.sharded.then_some(CELL_M);
    (mesh, dir)
}

/// A lockstep run of `n` spread UAVs for `seconds` in `layout`.
pub fn lockstep(
    bench: &BenchOptions,
    n: usize,
    seconds: f64,
    layout: Layout,
) -> Result<super::LockstepRow> {
    let scenario = groups_scenario(n, seconds, CELL_M)?;
    let name = format!(
        "scale-lockstep-{n}-{}-{}",
        layout.agents_per_process,
        if layout.sharded { "sharded" } else { "flat" }
    );
    let (mesh, dir) = options(bench, &name, MeshMode::Lockstep, layout);
    run_mesh(&scenario, &mesh)?;
    let timing = crate::mesh::timing::Timing::read(&dir)?;
    Ok(super::LockstepRow {
        n,
        fleet: "groups".into(),
        layout,
        processes: n.div_ceil(layout.agents_per_process),
        ticks: timing.ticks,
        ticks_per_s: timing.ticks_per_s,
        real_time_factor: timing.ticks_per_s * 0.02,
    })
}

/// A realtime run of `n` spread UAVs at 50 Hz for `seconds` in `layout`.
pub fn realtime(bench: &BenchOptions, n: usize, seconds: f64, layout: Layout) -> Result<RealtimeRow> {
    let scenario = groups_scenario(n, seconds, CELL_M)?;
    let name = format!(
        "scale-realtime-{n}-{}-{}",
        layout.agents_per_process,
        if layout.sharded { "sharded" } else { "flat" }
    );
    let (mesh, dir) = options(bench, &name, MeshMode::Realtime, layout);
    run_mesh(&scenario, &mesh)?;
    let timing = crate::mesh::timing::Timing::read(&dir)?;
    let fleet = timing
        .realtime
        .and_then(|r| r.fleet)
        .ok_or_else(|| anyhow::anyhow!("{name}: the run measured no loop period"))?;
    Ok(RealtimeRow {
        n,
        layout,
        processes: n.div_ceil(layout.agents_per_process),
        rate_hz: 50.0,
        samples: fleet.samples,
        jitter_p50_us: fleet.jitter_p50_us,
        jitter_p99_us: fleet.jitter_p99_us,
        jitter_max_us: fleet.jitter_max_us,
    })
}
