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

use super::BenchOptions;
use crate::mesh::{run_mesh, Agents, AgentsPerProcess, MeshMode, MeshOptions};
use crate::runner::RunOptions;
use crate::scenario::Scenario;
use anyhow::anyhow;

/// Cell size of the sharded rows (m): the groups' spacing, at least r.
pub const CELL_M: f64 = 5.0;

/// The most agent processes a row starts. With 1,000 `flockmesh-agent run`
/// processes on one loopback router here, links kept closing while they
/// were set up ("Error syncing transport ... closed") and the fleet never
/// came up within 10 minutes; 210 come up in seconds
/// (docs/benchmarks.md, "Scale").
pub const MAX_PROCESSES: usize = 250;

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
    /// Why the row has no figure (the run failed); `None` when measured.
    pub error: Option<String>,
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

/// The run folder's name of a row: mode, N, agents per process, keys.
fn run_name(mode: &str, n: usize, layout: Layout) -> String {
    let keys = if layout.sharded { "sharded" } else { "flat" };
    format!("scale-{mode}-{n}-{}-{keys}", layout.agents_per_process)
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
    let name = run_name("lockstep", n, layout);
    let processes = n.div_ceil(layout.agents_per_process);
    let row = |error: Option<String>, ticks: u64, ticks_per_s: f64| super::LockstepRow {
        n,
        fleet: "groups".into(),
        layout,
        processes,
        error,
        ticks,
        ticks_per_s,
        real_time_factor: ticks_per_s * 0.02,
    };
    if processes > MAX_PROCESSES {
        return Ok(row(
            Some(format!(
                "not run: {processes} agent processes; past {MAX_PROCESSES} they did not all \
                 connect to one router on this machine"
            )),
            0,
            0.0,
        ));
    }
    let (mesh, dir) = options(bench, &name, MeshMode::Lockstep, layout);
    if let Err(e) = run_mesh(&scenario, &mesh) {
        // A layout that fails is a finding of its own; the others still run.
        return Ok(row(Some(format!("failed: {e:#}")), 0, 0.0));
    }
    let timing = crate::mesh::timing::Timing::read(&dir)?;
    Ok(row(None, timing.ticks, timing.ticks_per_s))
}

/// A realtime run of `n` spread UAVs at 50 Hz for `seconds` in `layout`.
pub fn realtime(
    bench: &BenchOptions,
    n: usize,
    seconds: f64,
    layout: Layout,
) -> Result<RealtimeRow> {
    let scenario = groups_scenario(n, seconds, CELL_M)?;
    let name = run_name("realtime", n, layout);
    let (mut mesh, dir) = options(bench, &name, MeshMode::Realtime, layout);
    // A realtime fleet that cannot come up in two minutes is the finding.
    mesh.ready_timeout = Duration::from_secs(120);
    let processes = n.div_ceil(layout.agents_per_process);
    let failed = |why: String| RealtimeRow {
        n,
        layout,
        processes,
        error: Some(why),
        rate_hz: 50.0,
        samples: 0,
        jitter_p50_us: 0,
        jitter_p99_us: 0,
        jitter_max_us: 0,
    };
    if let Err(e) = run_mesh(&scenario, &mesh) {
        return Ok(failed(format!("failed: {e:#}")));
    }
    let timing = crate::mesh::timing::Timing::read(&dir)?;
    let Some(fleet) = timing.realtime.and_then(|r| r.fleet) else {
        return Ok(failed("the run measured no loop period".into()));
    };
    Ok(RealtimeRow {
        n,
        layout,
        processes,
        error: None,
        rate_hz: 50.0,
        samples: fleet.samples,
        jitter_p50_us: fleet.jitter_p50_us,
        jitter_p99_us: fleet.jitter_p99_us,
        jitter_max_us: fleet.jitter_max_us,
    })
}

/// Groups of four UAVs (a 0.5 m square) on a grid `spacing` apart, as
/// many as make `n`: a spread fleet, each group its own lattice (5 m apart
/// with r = 3.5 m), whose neighbourhood does not grow with `n`. The fleet
/// the host and sharded rows fly (`scenarios/scale-200uav-10ugv.toml`
/// without its UGVs).
pub fn groups_scenario(n: usize, seconds: f64, spacing: f64) -> Result<Scenario> {
    let mut text = format!(
        "[scenario]\nname = \"bench-groups-{n}\"\ndt_s = 0.02\nduration_s = {seconds:?}\n\
         [limits.uav]\nmax_speed = 1.0\n\n"
    );
    let groups = n.div_ceil(4);
    let side = (groups as f64).sqrt().ceil() as usize;
    let square = [[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5]];
    for i in 0..n {
        let (g, m) = (i / 4, i % 4);
        text.push_str(&format!(
            "[[agents]]\nid = \"uav{i:04}\"\nkind = \"uav\"\nq = [{:?}, {:?}, 1.0]\n\n",
            (g % side) as f64 * spacing + square[m][0],
            (g / side) as f64 * spacing + square[m][1],
        ));
    }
    Scenario::from_toml_str(&text, "bench").map_err(|e| anyhow!("{e}"))
}
