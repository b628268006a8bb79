//! `flockmesh-simbridge`: run and validate scenarios.
//!
//! ```text
//! flockmesh-simbridge run SCENARIO [--mode lockstep|realtime|pure] [--out DIR]
//!                         [--duration S] [--seed N] [--no-plots] [--force] [--check]
//!                         [--agents spawn|external] [--agent-bin PATH] [--peer]
//!                         [--listen EP [--lab]] [--ready-timeout S] [--tick-timeout S]
//! flockmesh-simbridge validate SCENARIO...
//! ```
//!
//! Exit codes:
//! - 0: success (for `run`, also when `[expect]` checks fail, unless `--check`);
//! - 1: the scenario is invalid, the run failed, or the output folder
//!   could not be written (or is not empty and `--force` was not given);
//!   a failed run leaves `<out>.partial-<pid>/`, marked INCOMPLETE;
//! - 2: bad command line (clap);
//! - 3: `run --check` and at least one `[expect]` check failed.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::time::Duration;

use flockmesh_simbridge::mesh::{default_agent_binary, run_mesh, Agents, MeshMode, MeshOptions};
use flockmesh_simbridge::metrics::Metrics;
use flockmesh_simbridge::run_folder::{self, files};
use flockmesh_simbridge::runner::{run_pure, RunOptions, RunSummary};
use flockmesh_simbridge::scenario::Scenario;

/// Exit code of `run --check` when an expectation fails.
const EXIT_CHECK_FAILED: u8 = 3;

#[derive(Debug, Parser)]
#[command(
    name = "flockmesh-simbridge",
    version,
    about = "Flockmesh simulator: run and validate scenarios"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a scenario and write its run folder.
    Run(RunArgs),
    /// Load scenarios and report every error; exits 1 if any is invalid.
    Validate {
        /// Scenario files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Measure the mesh against its references (raw Zenoh, the flat pose
    /// layout, real time) and print a Markdown table; docs/benchmarks.md.
    Bench {
        /// Smaller fleets and fewer samples (a smoke run, about a minute).
        #[arg(long)]
        quick: bool,
        /// Also write the figures as JSON here.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Folder for the mesh runs' run folders [default: runs/bench].
        #[arg(long, value_name = "DIR")]
        work_dir: Option<PathBuf>,
        /// The agent binary (default: next to this one).
        #[arg(long)]
        agent_bin: Option<PathBuf>,
        /// Only the scale rows: a spread fleet at N = 200 and 1,000 in
        /// lockstep and at N = 200 in real time, one process per agent
        /// beside hosts of many, flat beside sharded (a few minutes).
        #[arg(long)]
        scale_only: bool,
    },
    /// Sweep communication delay and loss over a scenario (pure runner) and
    /// print a Markdown table of the outcome (docs/network-effects.md).
    Study {
        /// The scenario file.
        scenario: PathBuf,
        /// Neighbour-view delays (ms, multiples of the scenario's dt).
        #[arg(long, value_delimiter = ',', default_value = "0,20,60,100,200")]
        delays_ms: Vec<f64>,
        /// Update loss probabilities (0 to < 1).
        #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.3")]
        losses: Vec<f64>,
        /// Where each cell runs: `pure` (in process, seconds for a whole
        /// sweep) or `realtime` (one agent process per robot over Zenoh on
        /// the wall clock, each with a receive-delay and receive-loss
        /// stage, faults injected; a cell takes the scenario's duration).
        #[arg(long, value_enum, default_value_t = Over::Pure)]
        over: Over,
        /// `--over realtime`: the folder for the cells' run folders
        /// (`d<ms>-l<percent>`); default `runs/study-<scenario name>`.
        #[arg(long)]
        out: Option<PathBuf>,
        /// `--over realtime`: the agent binary (default: next to this one).
        #[arg(long)]
        agent_bin: Option<PathBuf>,
        /// Fly this law for both kinds instead of the file's: a gains table
        /// on another law loses its α gains (c1_alpha c2_alpha c3_alpha
        /// h_alpha a b epsilon), which mean something else under this one,
        /// and keeps every other value; a table already on this law is
        /// left as it is (docs/thesis-reproduction.md).
        #[arg(long, value_enum)]
        law: Option<LawArg>,
    },
}

/// `--law`: the law both kinds fly, overriding the file's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum LawArg {
    /// The thesis's law (DESIGN §3).
    Thesis,
    /// The product law (docs/product-law.md).
    Flockmesh,
}

impl From<LawArg> for flockmesh_agent::law::Law {
    fn from(l: LawArg) -> Self {
        match l {
            LawArg::Thesis => flockmesh_agent::law::Law::Thesis,
            LawArg::Flockmesh => flockmesh_agent::law::Law::Flockmesh,
        }
    }
}

/// The scenario text at `path`, under `law` when given (the file's α gains
/// dropped, see `scenario::law`).
fn scenario_text(path: &std::path::Path, law: Option<LawArg>) -> Result<String> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    match law {
        None => Ok(text),
        Some(law) => flockmesh_simbridge::scenario::law::with_law(&text, law.into())
            .with_context(|| format!("{}: --law needs a well-formed file", path.display())),
    }
}

/// Where a study's cells run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Over {
    /// The pure runner.
    Pure,
    /// The real mesh on the wall clock.
    Realtime,
}

/// How the fleet is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// In-process lockstep, no Zenoh.
    Pure,
    /// One agent process per robot over Zenoh, one tick at a time
    /// (deterministic: the same trajectory as pure).
    Lockstep,
    /// One agent process per robot over Zenoh, on the wall clock.
    Realtime,
}

/// Who starts the agents of a mesh run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum AgentsArg {
    /// Spawn one `flockmesh-agent run` per robot.
    Spawn,
    /// Spawn nothing; wait for the scenario's ids to appear.
    External,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// The scenario file (TOML).
    scenario: PathBuf,
    /// Simulation mode.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    mode: Mode,
    /// Mesh: spawn the agents, or wait for external ones.
    #[arg(long, value_enum, default_value_t = AgentsArg::Spawn)]
    agents: AgentsArg,
    /// Mesh: the agent binary [default: flockmesh-agent next to this one].
    #[arg(long, value_name = "PATH")]
    agent_bin: Option<PathBuf>,
    /// Mesh: peer mode for everyone (explicit loopback endpoints) instead
    /// of a router with client agents.
    #[arg(long)]
    peer: bool,
    /// Mesh: the simbridge's listen endpoint [default: tcp/127.0.0.1:<free port>].
    #[arg(long, value_name = "ENDPOINT")]
    listen: Option<String>,
    /// Mesh: lab mode (`flockmesh-agent run --help`): needed when --listen
    /// is off loopback, so agents on other hosts join an unauthenticated
    /// mesh; passed on to the agents it spawns. Warns at start.
    #[arg(long)]
    lab: bool,
    /// Mesh: seconds to wait for every agent's alive token.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    ready_timeout: f64,
    /// Mesh: Zenoh link lease (ms) for the simbridge and its agents: how
    /// long a paused agent stays "alive" [default: realtime the field
    /// config's 1000; lockstep 30000, where a fault, not a lease, takes an
    /// agent off the roster].
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(100..=600_000))]
    lease_ms: Option<u64>,
    /// Mesh: sharded pose keys with cells this wide (m, at least the
    /// interaction range r): each UAV agent subscribes to the 3 x 3 cells
    /// around it instead of every pose; in lockstep the clock names every
    /// UAV's cell and an agent waits only for those around its own
    /// [default: the flat layout].
    #[arg(long, value_name = "M")]
    pose_cell_m: Option<f64>,
    /// Mesh: agents per spawned process. 1, the default: one
    /// `flockmesh-agent run` per robot, as in the field. K > 1: the
    /// scenario's agents in order, in chunks of K, each chunk one
    /// `flockmesh-agent host` process (one Zenoh session, agents still
    /// separate on the wire; docs/hosts.md). `auto`: about two hosts per
    /// available core, K = ceil(agents / (2 x cores)).
    #[arg(long, value_name = "K|auto", default_value = "1")]
    agents_per_process: flockmesh_simbridge::mesh::AgentsPerProcess,
    /// Mesh lockstep: seconds a tick may go without progress (no pose and
    /// no command of the tick arriving) before the run fails with an error
    /// naming whom it waited for. It never changes what a tick computes.
    #[arg(long, value_name = "S", default_value_t = 30.0)]
    tick_timeout: f64,
    /// Run folder [default: runs/<name>-<seed>/ under the current directory].
    /// The run writes `<DIR>.partial-<pid>/` (with an INCOMPLETE marker) and
    /// renames it to DIR only when complete; a killed run leaves that.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Simulated time in seconds (overrides scenario.duration_s).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Seed (overrides scenario.seed).
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// Do not render plots.
    #[arg(long)]
    no_plots: bool,
    /// Do not write run.mcap (the run as a Foxglove scene).
    #[arg(long)]
    no_mcap: bool,
    /// Fly the bare law: the safety filter off for every robot (overrides
    /// the scenario's [safety] enabled). Robots may then collide.
    #[arg(long)]
    no_safety: bool,
    /// Fly this law for both kinds instead of the file's: a gains table
    /// on another law loses its α gains (c1_alpha c2_alpha c3_alpha
    /// h_alpha a b epsilon), which mean something else under this one,
    /// and keeps every other value; a table already on this law is
    /// left as it is (docs/thesis-reproduction.md).
    #[arg(long, value_enum)]
    law: Option<LawArg>,

    /// Replace a non-empty run folder as a whole: the new run is written
    /// beside it and swapped in when complete; nothing of the old run
    /// (plots, timing.json, agents/, logs/) remains.
    #[arg(long)]
    force: bool,
    /// Exit with code 3 when an [expect] check fails.
    #[arg(long)]
    check: bool,
}

fn main() -> ExitCode {
    flockmesh_coordinator::cli::init_logging("warn");
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(&args),
        Command::Validate { scenarios } => Ok(validate(&scenarios)),
        Command::Bench {
            quick,
            json,
            work_dir,
            agent_bin,
            scale_only,
        } => bench(quick, json, work_dir, agent_bin, scale_only),
        Command::Study {
            scenario,
            delays_ms,
            losses,
            over,
            out,
            agent_bin,
            law,
        } => study(&scenario, &delays_ms, &losses, over, out, agent_bin, law),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn study(
    path: &std::path::Path,
    delays_ms: &[f64],
    losses: &[f64],
    over: Over,
    out: Option<PathBuf>,
    agent_bin: Option<PathBuf>,
    law: Option<LawArg>,
) -> anyhow::Result<ExitCode> {
    use flockmesh_simbridge::network_effects::{self as ne, Outcome, StudyError};
    let text = scenario_text(path, law)?;
    let origin = path.display().to_string();
    let cells = match over {
        Over::Pure => ne::sweep(&text, &origin, delays_ms, losses)?,
        Over::Realtime => {
            let name = Scenario::from_toml_str(&text, &origin)?.name().to_owned();
            let root = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("study-{name}")));
            let binary = match agent_bin {
                Some(p) => p,
                None => default_agent_binary()?,
            };
            ne::sweep_with(&text, &origin, delays_ms, losses, |s, label| {
                let dir = root.join(label);
                eprintln!(
                    "study: {label} ({} s, realtime) -> {}",
                    s.duration_s(),
                    dir.display()
                );
                // The study owns its cells' folders: a rerun replaces them.
                let mesh = MeshOptions::new(
                    RunOptions {
                        replace: true,
                        ..RunOptions::new(&dir)
                    },
                    MeshMode::Realtime,
                    Agents::Spawn {
                        binary: binary.clone(),
                    },
                );
                let fail = |reason: String| StudyError::Mesh {
                    cell: label.to_owned(),
                    reason,
                };
                let summary = run_mesh(s, &mesh).map_err(|e| fail(format!("{e:#}")))?;
                let events = run_folder::read_events(&dir.join(files::EVENTS))
                    .map_err(|e| fail(e.to_string()))?;
                let ugvs: Vec<String> = s
                    .agents()
                    .iter()
                    .filter(|a| a.kind == flockmesh_simbridge::scenario::AgentKind::Ugv)
                    .map(|a| a.id.clone())
                    .collect();
                Ok(Outcome {
                    metrics: summary.metrics,
                    failovers_s: ne::failovers(&events, &ugvs),
                })
            })?
        }
    };
    print!("{}", ne::table(&cells));
    Ok(ExitCode::SUCCESS)
}

fn bench(
    quick: bool,
    json: Option<PathBuf>,
    work_dir: Option<PathBuf>,
    agent_bin: Option<PathBuf>,
    scale_only: bool,
) -> anyhow::Result<ExitCode> {
    use flockmesh_simbridge::bench;
    let options = bench::BenchOptions {
        quick,
        scale_only,
        agent_bin: match agent_bin {
            Some(p) => p,
            None => default_agent_binary()?,
        },
        work_dir: work_dir.unwrap_or_else(|| PathBuf::from("runs").join("bench")),
    };
    let report = bench::run(&options)?;
    print!("{}", bench::table(&report));
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(&path, text + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("bench: figures written to {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn validate(paths: &[PathBuf]) -> ExitCode {
    let mut failed = 0;
    for path in paths {
        match Scenario::load(path) {
            Ok(s) => println!(
                "ok    {} ({}: {} agents, {} ticks)",
                path.display(),
                s.name(),
                s.agents().len(),
                s.ticks()
            ),
            Err(e) => {
                failed += 1;
                println!("error {e}");
            }
        }
    }
    if failed > 0 {
        eprintln!("{failed} of {} scenario(s) invalid", paths.len());
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    }
}

fn run(args: &RunArgs) -> Result<ExitCode> {
    let mut scenario = match args.law {
        None => Scenario::load(&args.scenario)?,
        Some(law) => Scenario::from_toml_str(
            &scenario_text(&args.scenario, Some(law))?,
            &args.scenario.display().to_string(),
        )?,
    };
    if let Some(seed) = args.seed {
        scenario = scenario.with_seed(seed);
    }
    if args.no_safety {
        scenario = scenario.with_safety_enabled(false);
    }
    if let Some(duration) = args.duration {
        scenario = scenario.with_duration(duration)?;
    }
    let out_dir = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", scenario.name(), scenario.seed()))
    });
    tracing::info!(scenario = scenario.name(), out = %out_dir.display(), "running");
    let options = RunOptions {
        out_dir,
        replace: args.force,
        plots: !args.no_plots,
        progress: true,
        duration_s: None,
        time_base_ns: 0,
        mcap: !args.no_mcap,
    };
    let summary = match args.mode {
        Mode::Pure => run_pure(&scenario, &options)
            .with_context(|| format!("run of {} failed", args.scenario.display()))?,
        Mode::Lockstep | Mode::Realtime => {
            let agents = match args.agents {
                AgentsArg::External => Agents::External,
                AgentsArg::Spawn => Agents::Spawn {
                    binary: match &args.agent_bin {
                        Some(path) => path.clone(),
                        None => default_agent_binary()?,
                    },
                },
            };
            let seconds = |name: &str, v: f64| -> Result<Duration> {
                if v.is_finite() && v > 0.0 {
                    Ok(Duration::from_secs_f64(v))
                } else {
                    bail!("--{name} = {v}: must be a positive number of seconds")
                }
            };
            let mode = if args.mode == Mode::Lockstep {
                MeshMode::Lockstep
            } else {
                MeshMode::Realtime
            };
            let mut mesh = MeshOptions::new(options, mode, agents);
            mesh.peer = args.peer;
            mesh.listen = args.listen.clone();
            mesh.lab = args.lab;
            mesh.ready_timeout = seconds("ready-timeout", args.ready_timeout)?;
            mesh.tick_timeout = seconds("tick-timeout", args.tick_timeout)?;
            mesh.pose_cell_m = args.pose_cell_m;
            mesh.lease_ms = args.lease_ms;
            mesh.agents_per_process = args.agents_per_process;
            run_mesh(&scenario, &mesh)
                .with_context(|| format!("mesh run of {} failed", args.scenario.display()))?
        }
    };

    if let Some(e) = &summary.plot_error {
        // The run folder is complete; a plotting failure is reported but
        // does not undo the run.
        eprintln!("warning: plots not rendered: {e}");
    }
    print_summary(&summary, summary.plots.len());
    if args.check && !summary.metrics.all_checks_passed {
        return Ok(ExitCode::from(EXIT_CHECK_FAILED));
    }
    Ok(ExitCode::SUCCESS)
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or("-".to_string(), |x| format!("{x:.4} {unit}"))
}

fn print_summary(s: &RunSummary, plots: usize) {
    let m: &Metrics = &s.metrics;
    let row = |k: &str, v: String| println!("  {k:<30} {v}");
    println!(
        "run {} (seed {}) -> {}",
        s.name,
        s.seed,
        s.run_dir.display()
    );
    row(
        "agents",
        format!("{} ({} UAV, {} UGV)", s.agents, s.uavs, s.ugvs),
    );
    row(
        "ticks",
        format!("{} ({:.2} s simulated)", s.ticks, s.simulated_s),
    );
    row("wall time", format!("{:.3} s", s.wall_time_s));
    row("real-time factor", format!("{:.1}x", s.real_time_factor));
    if let Some(f) = &m.formation {
        row(
            "formation error final mean",
            fmt_opt(f.error_final_mean_m, "m"),
        );
        row(
            "formation error final max",
            fmt_opt(f.error_final_max_m, "m"),
        );
        row(
            "deviation energy final",
            format!("{:.6} m^2", f.deviation_energy_final),
        );
    }
    if let Some(g) = &m.goal {
        row("goal error final", format!("{:.4} m", g.error_final_m));
        row("goal settling time", fmt_opt(g.settling_time_s, "s"));
    }
    if let Some(o) = &m.orientation {
        row(
            "orientation error final",
            format!("{:.3} deg", o.error_final_deg),
        );
    }
    if let Some(o) = &m.obstacles {
        row(
            "obstacle clearance min",
            format!("{:.4} m", o.clearance_min_m),
        );
    }
    if let Some(i) = &m.inter_agent {
        row(
            "min inter-agent distance",
            format!("{:.4} m ({}-{})", i.min_distance_m, i.pair[0], i.pair[1]),
        );
    }
    for u in &m.ugvs {
        row(
            &format!("{} cluster error final", u.ugv),
            fmt_opt(u.final_error_m, "m"),
        );
    }
    if let Some(c) = &m.clusters {
        row(
            "cluster reconfigurations",
            format!("{} ({:.2}/min)", c.reconfigurations, c.per_minute),
        );
    }
    row("plots", plots.to_string());
    if !m.checks.is_empty() {
        println!("checks:");
        for c in &m.checks {
            println!(
                "  {} {:<34} {} {} {}",
                if c.passed { "PASS" } else { "FAIL" },
                c.name,
                c.value.map_or("-".to_string(), |v| format!("{v:.4}")),
                c.comparison,
                c.bound
            );
        }
    }
}
