//! `flockmesh-coordinator record`: a live fleet written into the run
//! folder its simulation writes, so a flight and its simulation can be
//! compared row for row with the same readers, metrics and plots.
//!
//! Why it is built this way: the folder is the simulation's contract
//! (docs/run-folder.md), so it is written by the simulation's own shell —
//! `flockmesh_simbridge::runner::Recorder` into a
//! `flockmesh_simbridge::run_folder::Staged` folder, under a partial name
//! with an `INCOMPLETE` marker, renamed into place only once complete —
//! and only the rows' source differs: the frames of the live fleet
//! ([`crate::live`]) instead of a `Simulation`.
//!
//! The scenario file the fleet flies gives the fleet (ids, kinds), `dt_s`,
//! the default duration and what the metrics need (formation, goal,
//! obstacles, `[expect]`). Every flag and the file are checked before the
//! folder is staged or a session opened ([`RecordPlan::new`]).
//!
//! Sampling: a tick every `dt_s` on the wall clock (a Tokio interval), the
//! first once every agent of the scenario has been heard (a pose and a
//! telemetry sample; at most `--wait-s`, then the command fails naming
//! who was not heard); tick `k` is at `t = k·dt_s`, as in a simulation.
//! Before each tick everything heard so far is taken in. When the recorder
//! is late (a loaded machine, a slow disk), the interval keeps its
//! schedule: the ticks it missed are taken at once, one after the other,
//! with the state held then (so they repeat it), and the next ones are on
//! time again; every tick has its row and `t` never stretches. The summary
//! counts the ticks taken more than one `dt_s` late and the worst delay.
//!
//! It stops after `--duration` (default: the scenario's) or at SIGINT /
//! SIGTERM; either way the folder is finished (events, metrics, series,
//! plots) and put in place. After an early stop `resolved.json` and
//! `metrics.json` give the duration recorded (`run_started` keeps the
//! ticks planned, `run_finished` the ticks recorded). A failure (no fleet,
//! a file that cannot be written) leaves the partial folder, marked
//! incomplete, as a failed simulation does.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::Keys;
use flockmesh_simbridge::record::{Event, EventKind};
use flockmesh_simbridge::run_folder::Staged;
use flockmesh_simbridge::runner::{Recorder, RunOptions, RunSummary};
use flockmesh_simbridge::scenario::{AgentKind, Scenario};
use tokio::signal::unix::{signal, Signal, SignalKind};
use tokio::sync::mpsc;
use tokio::time::MissedTickBehavior;

use crate::live::{self, Heard, LiveFleet};

/// The receiver named in the recorder's own `dropped` events.
const RECEIVER: &str = "recorder";
/// At most this many samples are taken in before a tick, so a flood
/// cannot hold a tick back.
const MAX_INTAKE: usize = 100_000;

/// `record` as given on the command line.
#[derive(Debug, Clone)]
pub struct RecordRequest {
    /// `--out`.
    pub out: PathBuf,
    /// `--scenario`.
    pub scenario: PathBuf,
    /// `--duration` (s).
    pub duration_s: Option<f64>,
    /// `--force`.
    pub replace: bool,
    /// Not `--no-plots`.
    pub plots: bool,
    /// `--wait-s`.
    pub wait_s: f64,
}

/// A checked `record`: nothing in it can be refused later but the fleet
/// and the file system.
#[derive(Debug)]
pub struct RecordPlan {
    scenario: Scenario,
    options: RunOptions,
    wait: Duration,
}

impl RecordPlan {
    /// Loads and checks the scenario (every error names the file, the
    /// field and the value) and the flags.
    pub fn new(req: RecordRequest) -> Result<Self> {
        if !req.wait_s.is_finite() || req.wait_s <= 0.0 || req.wait_s > 86_400.0 {
            bail!(
                "--wait-s {}: must be finite, > 0 and at most a day",
                req.wait_s
            );
        }
        let mut scenario = Scenario::load(&req.scenario)?;
        if let Some(d) = req.duration_s {
            scenario = scenario.with_duration(d)?;
        }
        if req.out.file_name().is_none() {
            bail!("--out {}: does not name a folder", req.out.display());
        }
        Ok(RecordPlan {
            scenario,
            options: RunOptions {
                out_dir: req.out,
                replace: req.replace,
                plots: req.plots,
                progress: false,
                duration_s: None,
                // Set to the first row's Unix time when recording begins.
                time_base_ns: 0,
                mcap: true,
            },
            wait: Duration::from_secs_f64(req.wait_s),
        })
    }

    /// The scenario, with `--duration` applied.
    #[cfg(test)]
    fn scenario(&self) -> &Scenario {
        &self.scenario
    }
}

/// SIGINT and SIGTERM, handled from the start of the command.
pub(crate) struct Stop {
    int: Signal,
    term: Signal,
}

impl Stop {
    pub(crate) fn new() -> Result<Self> {
        Ok(Stop {
            int: signal(SignalKind::interrupt()).context("cannot handle SIGINT")?,
            term: signal(SignalKind::terminate()).context("cannot handle SIGTERM")?,
        })
    }

    pub(crate) async fn recv(&mut self) -> &'static str {
        tokio::select! {
            _ = self.int.recv() => "SIGINT",
            _ = self.term.recv() => "SIGTERM",
        }
    }
}

/// How late the ticks were taken.
#[derive(Debug, Default)]
struct Lateness {
    late: u64,
    worst: Duration,
}

impl Lateness {
    fn observe(&mut self, delay: Duration, dt: Duration) {
        if delay > dt {
            self.late += 1;
        }
        self.worst = self.worst.max(delay);
    }
}

/// Now, in nanoseconds since the Unix epoch.
pub(crate) fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// Takes in what has been heard, at most [`MAX_INTAKE`] samples.
pub(crate) fn intake(rx: &mut mpsc::UnboundedReceiver<Heard>, fleet: &mut LiveFleet) {
    for _ in 0..MAX_INTAKE {
        match rx.try_recv() {
            Ok(h) => fleet.handle(h),
            Err(_) => break,
        }
    }
}

/// Waits until every agent of `scenario` has been heard, at most `wait`;
/// a signal, the session closing or the deadline end it with an error
/// naming who was not heard.
pub(crate) async fn wait_for_fleet(
    stop: &mut Stop,
    rx: &mut mpsc::UnboundedReceiver<Heard>,
    fleet: &mut LiveFleet,
    wait: Duration,
    scenario: &Scenario,
    keys: &Keys,
) -> Result<()> {
    let deadline = tokio::time::Instant::now() + wait;
    while !fleet.not_heard().is_empty() {
        tokio::select! {
            biased;
            sig = stop.recv() => bail!("interrupted by {sig} while waiting for the fleet"),
            h = rx.recv() => match h {
                Some(h) => fleet.handle(h),
                None => bail!("the Zenoh session closed"),
            },
            _ = tokio::time::sleep_until(deadline) => bail!(
                "not every agent of {} was heard within {:.1} s (--wait-s): {} \
                 (is the fleet flying, on fleet {}?)",
                scenario.origin(),
                wait.as_secs_f64(),
                fleet.not_heard().join(", "),
                keys.fleet()
            ),
        }
    }
    Ok(())
}

/// Records the fleet of `keys` as `plan` says (see the module docs).
pub async fn record(zenoh: &ZenohArgs, keys: &Keys, plan: RecordPlan) -> Result<()> {
    let RecordPlan {
        scenario,
        options,
        wait,
    } = plan;
    let mut stop = Stop::new()?;
    let started = Instant::now();
    // A session Flockmesh refuses (open to other hosts without `--lab`) is
    // refused before the folder is staged.
    let config = zenoh.to_config()?;
    zenoh.admit(&config)?;
    let stage = Staged::begin(&options.out_dir, options.replace)?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))?;
    let (mut rx, listening) = live::listen(&session, keys).await?;
    let mut fleet = LiveFleet::new(&scenario, RECEIVER);
    let n = fleet.agents().len();
    eprintln!(
        "record: listening to fleet {} for the {n} agents of {} (at most {:.1} s)",
        keys.fleet(),
        scenario.origin(),
        wait.as_secs_f64()
    );

    wait_for_fleet(&mut stop, &mut rx, &mut fleet, wait, &scenario, keys)
        .await
        .context("nothing recorded")?;

    let ticks = scenario.ticks();
    // run.mcap logs a flight at the Unix time of its first row.
    let mut options = options;
    options.time_base_ns = unix_ns();
    let mut recorder =
        Recorder::create(&scenario, &options, fleet.agents().to_vec(), started, stage)?;
    let mut events = vec![Event {
        t: 0.0,
        tick: 0,
        kind: EventKind::RunStarted {
            name: scenario.name().to_string(),
            seed: scenario.seed(),
            agents: n,
            ticks,
            dt_s: scenario.dt_s(),
        },
    }];
    let dt = Duration::from_secs_f64(scenario.dt_s());
    let mut interval = tokio::time::interval(dt);
    interval.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let mut lateness = Lateness::default();
    let mut tick = 0u64;
    let stopped_by = loop {
        if tick == ticks {
            break None;
        }
        tokio::select! {
            biased;
            sig = stop.recv() => break Some(sig),
            at = interval.tick() => {
                lateness.observe(at.elapsed(), dt);
                intake(&mut rx, &mut fleet);
                let rec = fleet.frame(tick);
                events.extend(fleet.take_events());
                recorder.record(&scenario, rec, tick + 1)?;
                if tick == 0 {
                    eprintln!(
                        "record: recording {ticks} ticks ({} s) of {n} agents into {}",
                        scenario.time_of(ticks),
                        options.out_dir.display()
                    );
                }
                tick += 1;
            }
            h = rx.recv() => match h {
                Some(h) => fleet.handle(h),
                None => break Some("the Zenoh session closing"),
            },
        }
    };
    drop(listening);
    let _ = session.close().await;
    if let Some(why) = stopped_by {
        eprintln!("record: stopped by {why} after {tick} of {ticks} ticks; finishing the folder");
    }
    if tick == 0 {
        bail!("stopped before the first row; nothing recorded");
    }
    // The folder says what was recorded: an early stop shortens it.
    let recorded = match tick < ticks {
        true => scenario
            .clone()
            .with_duration(scenario.time_of(tick))
            .context("the duration recorded")?,
        false => scenario.clone(),
    };
    events.extend(fleet.finish(tick));
    events.push(Event {
        t: scenario.time_of(tick),
        tick,
        kind: EventKind::RunFinished { ticks: tick },
    });
    let summary = recorder.finish(&recorded, events)?;
    if let Some(e) = &summary.plot_error {
        eprintln!("warning: plots not rendered: {e}");
    }
    print_summary(&summary, &fleet, &lateness, stopped_by);
    Ok(())
}

fn print_summary(s: &RunSummary, fleet: &LiveFleet, late: &Lateness, stopped_by: Option<&str>) {
    let row = |k: &str, v: String| println!("  {k:<30} {v}");
    println!("record {} -> {}", s.name, s.run_dir.display());
    let uavs = fleet
        .agents()
        .iter()
        .filter(|a| a.kind == AgentKind::Uav)
        .count();
    row(
        "agents",
        format!("{} ({uavs} UAV, {} UGV)", s.agents, s.agents - uavs),
    );
    row(
        "ticks",
        format!(
            "{} ({:.2} s){}",
            s.ticks,
            s.simulated_s,
            stopped_by.map_or(String::new(), |w| format!(", stopped by {w}"))
        ),
    );
    row(
        "ticks taken late (> dt)",
        format!(
            "{} (worst {:.1} ms)",
            late.late,
            late.worst.as_secs_f64() * 1e3
        ),
    );
    let malformed: Vec<String> = fleet
        .malformed()
        .iter()
        .map(|(topic, n)| format!("{topic} {n}"))
        .collect();
    row(
        "malformed samples dropped",
        match malformed.is_empty() {
            true => "0".into(),
            false => malformed.join(", "),
        },
    );
    let (strangers, ids) = fleet.strangers();
    if strangers > 0 {
        let ids: Vec<&str> = ids.iter().map(String::as_str).collect();
        row(
            "samples of other agents",
            format!(
                "{strangers} ignored (not in the scenario: {})",
                ids.join(", ")
            ),
        );
    }
    if let Some(f) = &s.metrics.formation {
        row(
            "formation error final mean",
            f.error_final_mean_m
                .map_or("-".into(), |e| format!("{e:.4} m")),
        );
    }
    if let Some(g) = &s.metrics.goal {
        row("goal error final", format!("{:.4} m", g.error_final_m));
    }
    if let Some(i) = &s.metrics.inter_agent {
        row(
            "min inter-agent distance",
            format!("{:.4} m ({}-{})", i.min_distance_m, i.pair[0], i.pair[1]),
        );
    }
    row("plots", s.plots.len().to_string());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(scenario: &str, duration_s: Option<f64>) -> RecordRequest {
        RecordRequest {
            out: PathBuf::from("unused/run"),
            scenario: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios"))
                .join(scenario),
            duration_s,
            replace: false,
            plots: false,
            wait_s: 10.0,
        }
    }

    fn refusal(req: RecordRequest) -> String {
        format!("{:#}", RecordPlan::new(req).unwrap_err())
    }

    #[test]
    fn a_bad_duration_is_refused_naming_the_flag_and_the_value() {
        for (d, value) in [(0.0, "0"), (-3.0, "-3"), (f64::NAN, "NaN")] {
            let e = refusal(request("6.1.5-uav-ugv.toml", Some(d)));
            assert!(e.contains("--duration = ") && e.contains(value), "{e}");
            assert!(e.contains("must be > 0"), "{e}");
        }
        let e = refusal(request("6.1.5-uav-ugv.toml", Some(0.001)));
        assert!(e.contains("shorter than one tick"), "{e}");
    }

    #[test]
    fn a_bad_scenario_or_wait_is_refused_naming_what_is_wrong() {
        let e = refusal(request("no-such-file.toml", None));
        assert!(
            e.contains("no-such-file.toml") && e.contains("cannot read"),
            "{e}"
        );
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string(request("6.1.5-uav-ugv.toml", None).scenario)
            .unwrap()
            .replace("dt_s = 0.02", "dt_s = -0.02");
        let bad = dir.path().join("bad.toml");
        std::fs::write(&bad, text).unwrap();
        let e = refusal(RecordRequest {
            scenario: bad,
            ..request("", None)
        });
        assert!(
            e.contains("bad.toml") && e.contains("dt_s") && e.contains("-0.02"),
            "{e}"
        );
        let e = refusal(RecordRequest {
            wait_s: 0.0,
            ..request("6.1.5-uav-ugv.toml", None)
        });
        assert!(e.contains("--wait-s 0"), "{e}");
    }

    #[test]
    fn the_duration_defaults_to_the_scenarios_and_the_flag_overrides_it() {
        let plan = RecordPlan::new(request("6.1.5-uav-ugv.toml", None)).unwrap();
        assert_eq!(plan.scenario().ticks(), 4500);
        let plan = RecordPlan::new(request("6.1.5-uav-ugv.toml", Some(3.0))).unwrap();
        assert_eq!(plan.scenario().ticks(), 150);
    }
}
