//! `flockmesh-simbridge bench`: the mesh's speed and scale figures, each
//! measured side by side with its reference in the same run (this machine
//! is shared and noisy, so only ratios mean something).
//!
//! - **Latency**: a pose published by one client session until the
//!   receiving agent's loop has it in its neighbour table (callback →
//!   inbox, stamped → loop → key parse → decode → table, the agent's own
//!   code path and types), against a raw Zenoh put → subscriber callback, over
//!   the same router on loopback, interleaved sample by sample.
//! - **Fan-in**: pose messages each agent receives per tick as the fleet
//!   grows at constant density, flat layout (`pose/**`) against the
//!   sharded one (3 × 3 cells), counted by Zenoh's own matching in one
//!   session.
//! - **Lockstep throughput**: ticks per second of a real lockstep mesh run
//!   (one agent process per robot) for a growing lattice, and the
//!   real-time factor at 50 Hz.
//! - **Agent cost**: one agent process at 50 Hz with 10 neighbours in a
//!   realtime mesh run: resident memory and CPU share, from /proc.
//!
//! The pure parts (control step, clustering, pure-runner tick) are
//! criterion benches (`cargo bench --workspace`); docs/benchmarks.md has
//! both.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context as _, Result};
use flockmesh_agent::runtime::neighbours::{NeighbourConfig, NeighbourTable, PoseSample};
use flockmesh_coordinator::net::{SessionMode, ZenohArgs};
use flockmesh_schemas::{
    decode, encode, parse_key, AgentId, Cell, FleetName, Header, Keys, Pose, Stamp, Topic,
};

use crate::mesh::{run_mesh, Agents, MeshMode, MeshOptions};
use crate::runner::RunOptions;
use crate::scenario::Scenario;

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Fewer samples and smaller fleets (a smoke run, for CI).
    pub quick: bool,
    /// The agent binary for the mesh runs.
    pub agent_bin: PathBuf,
    /// Where the mesh runs' folders go.
    pub work_dir: PathBuf,
    /// Only the scale rows (lockstep and realtime in every layout).
    pub scale_only: bool,
}

mod report;
pub mod scale;
pub use scale::groups_scenario;

use report::percentiles;
pub use report::{
    table, AgentCost, BenchReport, FanIn, FanInRow, Latency, LockstepRow, Percentiles,
};

/// Runs every part.
pub fn run(options: &BenchOptions) -> Result<BenchReport> {
    std::fs::create_dir_all(&options.work_dir)
        .with_context(|| format!("cannot create {}", options.work_dir.display()))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    let (latency, fan_in, mut lockstep, agent) = if options.scale_only {
        (None, None, Vec::new(), None)
    } else {
        let samples = if options.quick { 300 } else { 3000 };
        eprintln!("bench: latency ({samples} samples each, interleaved)");
        let latency = runtime.block_on(latency(samples))?;
        let sizes: &[usize] = if options.quick {
            &[10, 50, 200]
        } else {
            &[10, 50, 200, 500]
        };
        eprintln!("bench: fan-in at N = {sizes:?}");
        let fan_in = runtime.block_on(fan_in(sizes, 4.0, 4.0))?;
        let lockstep_sizes: &[(usize, f64)] = if options.quick {
            &[(10, 1.0), (50, 0.5)]
        } else {
            &[(10, 4.0), (50, 2.0), (200, 0.5)]
        };
        let mut lockstep = Vec::new();
        for &(n, seconds) in lockstep_sizes {
            eprintln!("bench: lockstep mesh, {n} agents, {seconds} s simulated");
            lockstep.push(lockstep_run(options, n, seconds)?);
        }
        let seconds = if options.quick { 4.0 } else { 12.0 };
        eprintln!("bench: one agent's cost, 11 agents at 50 Hz for {seconds} s");
        let agent = agent_cost(options, seconds)?;
        (Some(latency), Some(fan_in), lockstep, Some(agent))
    };
    drop(runtime);
    let cores = std::thread::available_parallelism().map_or(2, usize::from);
    // (N, simulated seconds): the quick run is a smoke test of every layout.
    let scale_sizes: &[(usize, f64)] = if options.quick {
        &[(40, 0.4)]
    } else {
        &[(200, 1.0), (1000, 0.4)]
    };
    for &(n, seconds) in scale_sizes {
        let k = crate::mesh::AgentsPerProcess::Auto.resolve(n, cores);
        for layout in layouts(k) {
            eprintln!(
                "bench: lockstep, {n} spread UAVs, {}, {seconds} s simulated",
                layout.name()
            );
            lockstep.push(scale::lockstep(options, n, seconds, layout)?);
        }
    }
    let (n, seconds) = if options.quick {
        (40, 3.0)
    } else {
        (200, 10.0)
    };
    let mut realtime = Vec::new();
    let k = crate::mesh::AgentsPerProcess::Auto.resolve(n, cores);
    for layout in layouts(k) {
        eprintln!(
            "bench: realtime, {n} spread UAVs at 50 Hz, {}, {seconds} s",
            layout.name()
        );
        realtime.push(scale::realtime(options, n, seconds, layout)?);
    }
    Ok(BenchReport {
        quick: options.quick,
        latency,
        fan_in,
        lockstep,
        realtime,
        agent,
    })
}

/// Every layout side by side: one process per agent and hosts of `k`,
/// each flat and sharded.
fn layouts(k: usize) -> [scale::Layout; 4] {
    let l = |agents_per_process, sharded| scale::Layout {
        agents_per_process,
        sharded,
    };
    [l(1, false), l(1, true), l(k, false), l(k, true)]
}

use flockmesh_coordinator::net::zerr;

/// A session of `mode` with explicit endpoints and no scouting, through
/// the same builder every Flockmesh binary uses.
async fn open(
    mode: SessionMode,
    listen: Option<&str>,
    connect: Option<&str>,
) -> Result<zenoh::Session> {
    ZenohArgs {
        config: None,
        mode: Some(mode),
        connect: connect.map(str::to_owned).into_iter().collect(),
        // A peer listens on loopback only: the bench is a local mesh.
        listen: listen
            .or((mode == SessionMode::Peer).then_some("tcp/127.0.0.1:0"))
            .map(str::to_owned)
            .into_iter()
            .collect(),
        no_multicast_scouting: true,
        lease_ms: None,
        lab: false,
    }
    .open()
    .await
}

async fn latency(samples: usize) -> Result<Latency> {
    let port = crate::mesh::free_port()?;
    let ep = format!("tcp/127.0.0.1:{port}");
    let router = open(SessionMode::Router, Some(&ep), None).await?;
    let a = open(SessionMode::Client, None, Some(&ep)).await?;
    let b = open(SessionMode::Client, None, Some(&ep)).await?;
    let keys = Keys::new(&FleetName::new("bench").map_err(|e| anyhow!("{e}"))?);
    let base = Instant::now();
    let warm = 100;
    let total = samples + warm;

    // Raw: the payload carries the send time.
    let raw_lat = Arc::new(Mutex::new(Vec::with_capacity(total)));
    let raw_rec = raw_lat.clone();
    let raw_key = format!("{}/bench/raw", keys.prefix());
    let _raw_sub = b
        .declare_subscriber(raw_key.clone())
        .callback(move |s| {
            let now = base.elapsed().as_nanos() as u64;
            let bytes = s.payload().to_bytes();
            if let Ok(arr) = <[u8; 8]>::try_from(&bytes[..]) {
                let sent = u64::from_le_bytes(arr);
                if let Ok(mut v) = raw_rec.lock() {
                    v.push(now.saturating_sub(sent));
                }
            }
        })
        .await
        .map_err(zerr("raw subscriber"))?;

    // Mesh: the agent's realtime receive path into its neighbour table.
    // The callback queues the sample in the agent's inbox, stamped on
    // arrival; the loop drains the inbox at its next step and parses,
    // decodes and upserts each pose. A pose is usable from its arrival
    // plus that processing, which is timed per pose. The wait for the next
    // step (up to one period) is the loop's sampling, the same for any
    // transport, and is not counted.
    let sent_at: Arc<Vec<AtomicU64>> = Arc::new((0..total).map(|_| AtomicU64::new(0)).collect());
    let (tx, mut inbox) = flockmesh_agent::transport::inbox::inbox::<(String, Vec<u8>)>();
    let _pose_sub = b
        .declare_subscriber(keys.all_poses())
        .callback(move |s| {
            tx.send((
                s.key_expr().as_str().to_owned(),
                s.payload().to_bytes().into_owned(),
            ));
        })
        .await
        .map_err(zerr("pose subscriber"))?;
    let sent = sent_at.clone();
    let lp = tokio::spawn(async move {
        let mut table =
            NeighbourTable::new("uav2", NeighbourConfig::default()).map_err(|e| anyhow!("{e}"))?;
        let mut lat = Vec::with_capacity(total);
        let mut step = tokio::time::interval(Duration::from_millis(1));
        while lat.len() < total {
            step.tick().await;
            for (arrived, (key, bytes)) in inbox.drain() {
                let started = Instant::now();
                let Ok(parsed) = parse_key(&key) else {
                    continue;
                };
                let Topic::Pose { id } = parsed.topic else {
                    continue;
                };
                let Ok(pose) = decode::<Pose>(&bytes) else {
                    continue;
                };
                let sample = PoseSample::from(&pose);
                let at = arrived.saturating_duration_since(base);
                if table.upsert(id.as_str(), sample, at).is_ok() {
                    let usable = at + started.elapsed();
                    let i = pose.header.seq as usize;
                    let t0 = sent.get(i).map_or(0, |a| a.load(Ordering::Acquire));
                    lat.push((usable.as_nanos() as u64).saturating_sub(t0));
                }
            }
        }
        Ok::<_, anyhow::Error>(lat)
    });

    let raw_pub = a
        .declare_publisher(raw_key)
        .await
        .map_err(zerr("raw publisher"))?;
    let id = AgentId::new("uav1").map_err(|e| anyhow!("{e}"))?;
    let pose_pub = a
        .declare_publisher(keys.pose(&id))
        .await
        .map_err(zerr("pose publisher"))?;
    tokio::time::sleep(Duration::from_millis(500)).await; // routes settle
    for i in 0..total {
        let t = base.elapsed().as_nanos() as u64;
        raw_pub
            .put(t.to_le_bytes().to_vec())
            .await
            .map_err(zerr("raw put"))?;
        tokio::time::sleep(Duration::from_millis(1)).await;
        let t = base.elapsed().as_nanos() as u64;
        sent_at[i].store(t, Ordering::Release);
        let pose = Pose {
            header: Header::new(id.clone(), i as u64, Stamp::UnixNanos(t)),
            kind: flockmesh_schemas::RobotKind::Uav,
            q: [0.1 * i as f64, 0.0, 1.0],
            p: [0.0; 3],
            yaw_rad: 0.0,
            phase: flockmesh_schemas::FlightPhase::Flying,
        };
        pose_pub
            .put(encode(&pose)?)
            .await
            .map_err(zerr("pose put"))?;
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let mesh = tokio::time::timeout(Duration::from_secs(10), lp)
        .await
        .map_err(|_| anyhow!("the mesh loop did not see every pose"))?
        .map_err(|e| anyhow!("{e}"))??;
    tokio::time::sleep(Duration::from_millis(100)).await;
    let raw = raw_lat.lock().map_err(|_| anyhow!("poisoned"))?.clone();
    let (raw, mesh) = (
        percentiles(raw.into_iter().skip(warm).collect()),
        percentiles(mesh.into_iter().skip(warm).collect()),
    );
    for s in [a, b, router] {
        let _ = s.close().await;
    }
    Ok(Latency {
        ratio_p50: mesh.p50_us / raw.p50_us,
        ratio_p99: mesh.p99_us / raw.p99_us,
        raw,
        mesh,
    })
}

/// Positions of `n` UAVs: groups of four (a 0.5 m square) with centres
/// on a square grid `spacing` apart: constant density at every `n`.
pub fn grouped_positions(n: usize, spacing: f64) -> Vec<[f64; 3]> {
    let groups = n.div_ceil(4);
    let side = (groups as f64).sqrt().ceil() as usize;
    let corners = [[0.0, 0.0], [0.5, 0.0], [0.0, 0.5], [0.5, 0.5]];
    (0..n)
        .map(|i| {
            let g = i / 4;
            let c = corners[i % 4];
            [
                (g % side) as f64 * spacing + c[0],
                (g / side) as f64 * spacing + c[1],
                1.0,
            ]
        })
        .collect()
}

/// Least-squares slope of log y against log x.
fn log_slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = pts.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    sxy / sxx
}

async fn fan_in(sizes: &[usize], spacing: f64, cell_m: f64) -> Result<FanIn> {
    const TICKS: u64 = 5;
    let mut rows = Vec::new();
    for &n in sizes {
        let positions = grouped_positions(n, spacing);
        let mut means = Vec::new();
        let mut max_sharded = 0.0;
        for sharded in [false, true] {
            let session = open(SessionMode::Peer, None, None).await?;
            let keys = Keys::new(&FleetName::new("bench").map_err(|e| anyhow!("{e}"))?);
            let counters: Vec<Arc<AtomicU64>> =
                (0..n).map(|_| Arc::new(AtomicU64::new(0))).collect();
            let mut subs = Vec::new();
            let mut pubs = Vec::new();
            for (i, q) in positions.iter().enumerate() {
                let id = AgentId::new(format!("uav{i}")).map_err(|e| anyhow!("{e}"))?;
                let cell = Cell::of(*q, cell_m);
                let sub_keys: Vec<String> = if sharded {
                    cell.neighbourhood()
                        .iter()
                        .map(|c| keys.cell_poses(*c))
                        .collect()
                } else {
                    vec![keys.all_poses()]
                };
                for key in sub_keys {
                    let c = counters[i].clone();
                    subs.push(
                        session
                            .declare_subscriber(key)
                            .callback(move |_| {
                                c.fetch_add(1, Ordering::Relaxed);
                            })
                            .await
                            .map_err(zerr("subscriber"))?,
                    );
                }
                let key = if sharded {
                    keys.cell_pose(cell, &id)
                } else {
                    keys.pose(&id)
                };
                let pose = Pose {
                    header: Header::new(id.clone(), 1, Stamp::Tick(0)),
                    kind: flockmesh_schemas::RobotKind::Uav,
                    q: *q,
                    p: [0.0; 3],
                    yaw_rad: 0.0,
                    phase: flockmesh_schemas::FlightPhase::Flying,
                };
                pubs.push((
                    session
                        .declare_publisher(key)
                        .await
                        .map_err(zerr("publisher"))?,
                    encode(&pose)?,
                ));
            }
            for _ in 0..TICKS {
                for (p, bytes) in &pubs {
                    p.put(bytes.clone()).await.map_err(zerr("put"))?;
                }
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
            // Own poses come back to a matching local subscriber: not fan-in.
            let per: Vec<f64> = counters
                .iter()
                .map(|c| (c.load(Ordering::Relaxed).saturating_sub(TICKS)) as f64 / TICKS as f64)
                .collect();
            means.push(per.iter().sum::<f64>() / n as f64);
            if sharded {
                max_sharded = per.iter().copied().fold(0.0, f64::max);
            }
            drop(subs);
            drop(pubs);
            let _ = session.close().await;
        }
        rows.push(FanInRow {
            n,
            flat_mean: means[0],
            sharded_mean: means[1],
            sharded_max: max_sharded,
        });
    }
    let slope_from = |min_n: usize, f: &dyn Fn(&FanInRow) -> f64| {
        log_slope(
            &rows
                .iter()
                .filter(|r| r.n >= min_n)
                .map(|r| (r.n as f64, f(r)))
                .collect::<Vec<_>>(),
        )
    };
    let slope = |f: &dyn Fn(&FanInRow) -> f64| slope_from(0, f);
    Ok(FanIn {
        slope_sharded_mean_from_50: slope_from(50, &|r| r.sharded_mean),
        slope_sharded_max_from_50: slope_from(50, &|r| r.sharded_max),
        group_spacing_m: spacing,
        cell_m,
        slope_flat: slope(&|r| r.flat_mean),
        slope_sharded_mean: slope(&|r| r.sharded_mean),
        slope_sharded_max: slope(&|r| r.sharded_max),
        rows,
    })
}

/// A UAV lattice scenario of `n` agents (the pure-runner bench's gains),
/// `seconds` long, no noise, no goal.
fn lattice_scenario(n: usize, seconds: f64, spacing: f64) -> Result<Scenario> {
    let mut text = format!(
        "[scenario]\nname = \"bench-{n}\"\ndt_s = 0.02\nduration_s = {seconds:?}\n\
         neighbour_delay_ticks = 1\n[limits.uav]\nmax_speed = 1.0\n\n"
    );
    let side = (n as f64).sqrt().ceil() as usize;
    for i in 0..n {
        text.push_str(&format!(
            "[[agents]]\nid = \"uav{i:04}\"\nkind = \"uav\"\nq = [{:?}, {:?}, 1.0]\n\n",
            (i % side) as f64 * spacing,
            (i / side) as f64 * spacing,
        ));
    }
    Scenario::from_toml_str(&text, "bench").map_err(|e| anyhow!("{e}"))
}

fn lockstep_run(options: &BenchOptions, n: usize, seconds: f64) -> Result<LockstepRow> {
    let scenario = lattice_scenario(n, seconds, 0.5)?;
    let dir = options.work_dir.join(format!("lockstep-{n}"));
    let mut mesh = MeshOptions::new(
        RunOptions {
            replace: true,
            ..RunOptions::new(&dir)
        },
        MeshMode::Lockstep,
        Agents::Spawn {
            binary: options.agent_bin.clone(),
        },
    );
    mesh.ready_timeout = Duration::from_secs(120);
    mesh.tick_timeout = Duration::from_secs(30);
    run_mesh(&scenario, &mesh)?;
    let timing = crate::mesh::timing::Timing::read(&dir)?;
    Ok(LockstepRow {
        n,
        fleet: "lattice".into(),
        layout: scale::Layout {
            agents_per_process: 1,
            sharded: false,
        },
        processes: n,
        error: None,
        ticks: timing.ticks,
        ticks_per_s: timing.ticks_per_s,
        real_time_factor: timing.ticks_per_s * 0.02,
    })
}

/// (rss kB, utime + stime in clock ticks) of `pid` from /proc.
fn proc_sample(pid: u32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // Fields 14 and 15 of stat (utime, stime) are 12 and 13 after the name.
    let cpu = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    Some((rss, cpu))
}

fn agent_cost(options: &BenchOptions, seconds: f64) -> Result<AgentCost> {
    // Eleven UAVs within 1.5 m of each other: every one has 10 neighbours.
    let scenario = lattice_scenario(11, seconds, 0.5)?;
    let dir = options.work_dir.join("agent-cost");
    let mesh = MeshOptions::new(
        RunOptions {
            replace: true,
            ..RunOptions::new(&dir)
        },
        MeshMode::Realtime,
        Agents::Spawn {
            binary: options.agent_bin.clone(),
        },
    );
    // The agents' pids, in the folder while the run writes it.
    let pids = crate::run_folder::partial_dir(&dir)
        .join("logs")
        .join("pids");
    let sampler = std::thread::spawn(move || -> Option<(f64, f64, f64)> {
        let deadline = Instant::now() + Duration::from_secs(60);
        let pid = loop {
            let found = std::fs::read_to_string(&pids).ok().and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("uav0000 "))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse::<u32>().ok())
            });
            if let Some(p) = found {
                break p;
            }
            if Instant::now() > deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // Let it connect and settle, then measure while it flies.
        std::thread::sleep(Duration::from_secs(2));
        let (mut rss_max, first) = (0u64, proc_sample(pid)?);
        let t0 = Instant::now();
        let mut last = first;
        while let Some(s) = proc_sample(pid) {
            rss_max = rss_max.max(s.0);
            last = s;
            if t0.elapsed() > Duration::from_secs_f64((seconds - 3.0).max(1.0)) {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let wall = t0.elapsed().as_secs_f64();
        // /proc counts CPU time in USER_HZ = 100 ticks per second on Linux.
        let cpu_s = (last.1 - first.1) as f64 / 100.0;
        Some((rss_max as f64 / 1024.0, 100.0 * cpu_s / wall, wall))
    });
    run_mesh(&scenario, &mesh)?;
    let (rss, cpu, wall) = sampler
        .join()
        .map_err(|_| anyhow!("the sampler panicked"))?
        .ok_or_else(|| anyhow!("could not sample the agent process from /proc"))?;
    Ok(AgentCost {
        neighbours: 10,
        rate_hz: 50.0,
        rss_max_mb: rss,
        cpu_percent: cpu,
        measured_s: wall,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_keep_their_density() {
        let p = grouped_positions(9, 4.0);
        assert_eq!(p.len(), 9);
        assert_eq!(p[0], [0.0, 0.0, 1.0]);
        assert_eq!(p[3], [0.5, 0.5, 1.0]);
        assert_eq!(p[4], [4.0, 0.0, 1.0]);
        // Three groups: a 2 x 2 grid of centres, the third starts row 2.
        assert_eq!(p[8], [0.0, 4.0, 1.0]);
    }

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let pts: Vec<(f64, f64)> = [10.0, 50.0, 200.0, 500.0]
            .iter()
            .map(|&n: &f64| (n, 3.0 * n.powf(0.8)))
            .collect();
        assert!((log_slope(&pts) - 0.8).abs() < 1e-9);
        let flat: Vec<(f64, f64)> = [10.0, 500.0].iter().map(|&n| (n, 7.0)).collect();
        assert!(log_slope(&flat).abs() < 1e-12);
    }

    #[test]
    fn percentiles_pick_the_ranks() {
        let p = percentiles((1..=100).map(|v| v * 1000).collect());
        assert_eq!(p.n, 100);
        assert_eq!(p.p50_us, 51.0);
        assert_eq!(p.p99_us, 99.0);
    }
}
