//! `flockmesh-agent`: the per-robot agent binary.
//!
//! Each subcommand is one variant of [`Command`] with its own argument
//! struct and `run_*` function; `main` only parses, starts logging and
//! dispatches, so adding `run`, `near` or `check-config` is one variant and
//! one function.

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use flockmesh_agent::config::{AgentConfig, Overrides};
use flockmesh_agent::mesh;
use flockmesh_agent::near;
use flockmesh_coordinator::cli::{init_logging, shutdown_signal};
use flockmesh_coordinator::exposure::Exposure;
use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::{FleetName, Keys};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Flockmesh per-robot agent.
#[derive(Debug, Parser)]
#[command(name = "flockmesh-agent", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Replay one control step from a snapshot (TOML or JSON) and print
    /// every term, the neighbours and obstacles behind it, and the command.
    Explain(ExplainArgs),
    /// Run the agent: join the mesh and control the robot until SIGINT or
    /// SIGTERM (then a final Stop command is sent).
    Run(RunArgs),
    /// Run several agents in one process (the simulation harness's layout;
    /// one agent per process, `run`, is the field default).
    #[command(long_about = HOST_ABOUT)]
    Host(HostArgs),
    /// List the agents within a range of a point (a `get` on `pose/*` with
    /// `near=x,y,z,r`).
    Near(NearArgs),
    /// Validate an agent config file (and the Zenoh config it will run
    /// with) without joining the mesh; prints what the agent would run.
    CheckConfig(CheckArgs),
}

#[derive(Debug, Args)]
struct CheckArgs {
    /// The agent config file (TOML).
    file: PathBuf,
    #[command(flatten)]
    overrides: Overrides,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// `check-config`: the agent file through the same loader as `run`, then
/// the Zenoh arguments through the same builder and the same admission
/// (secured, local, or open only with `--lab`); files a Zenoh config
/// names (TLS certificates and keys) must exist.
fn run_check(args: &CheckArgs) -> anyhow::Result<()> {
    let config = AgentConfig::load(&args.file, &args.overrides)?;
    let zenoh = args
        .zenoh
        .to_config()
        .with_context(|| "the Zenoh configuration".to_string())?;
    let exposure = args.zenoh.admit(&zenoh)?;
    let mut missing = Vec::new();
    for key in [
        "transport/link/tls/root_ca_certificate",
        "transport/link/tls/listen_certificate",
        "transport/link/tls/listen_private_key",
        "transport/link/tls/connect_certificate",
        "transport/link/tls/connect_private_key",
    ] {
        if let Ok(v) = zenoh.get_json(key) {
            if let Ok(Some(path)) = serde_json::from_str::<Option<String>>(&v) {
                if !std::path::Path::new(&path).is_file() {
                    missing.push(format!("{key} = {path:?}"));
                }
            }
        }
    }
    let mode = zenoh.get_json("mode").unwrap_or_else(|_| "?".into());
    let lease = zenoh
        .get_json("transport/link/tx/lease")
        .unwrap_or_else(|_| "?".into());
    println!(
        "{}: agent {} ({:?}) in fleet {}, {} Hz, driver {:?}, timing {:?}; zenoh mode {mode}, lease {lease} ms, session {}{}",
        args.file.display(),
        config.id,
        config.kind,
        config.fleet,
        config.rate_hz,
        config.driver,
        config.timing,
        match exposure {
            Exposure::Open { .. } => "open (lab mode: unauthenticated)",
            Exposure::Secured => "secured (mutual TLS, access control)",
            Exposure::Local => "local (loopback only)",
        },
        match &config.coordinator {
            Some(c) if c.candidate => "; stands for coordinator",
            Some(_) => "; follows the coordinator",
            None => "",
        }
    );
    if !missing.is_empty() {
        anyhow::bail!(
            "the Zenoh configuration names files that do not exist: {}",
            missing.join(", ")
        );
    }
    Ok(())
}

#[derive(Debug, Args)]
struct RunArgs {
    /// The agent config file (TOML).
    file: PathBuf,
    #[command(flatten)]
    overrides: Overrides,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Exit (as on SIGTERM) when the process PID exits, even if it is
    /// SIGKILLed. The simbridge launcher passes its own pid, so no agent
    /// outlives a launcher. Linux only.
    #[arg(long, value_name = "PID")]
    parent_pid: Option<u32>,
}

const HOST_ABOUT: &str = "\
Run several agents in one process: one Zenoh session, one tokio runtime,
K agents. Each is still its own agent on the wire (its own keys,
publishers, subscribers, queryables, liveliness tokens, election
candidacy and failsafes); a put of one reaches the others of the host
inside the session, without a round trip through the router. This is for
the simulation harness (`flockmesh-simbridge run --agents-per-process K`);
on robots run one agent per process (`flockmesh-agent run`), the field
default. See docs/hosts.md.

Each FILE goes through the same loader as `run` (no overrides); two files
with the same agent id are refused.

Control on stdin, one command a line: `kill ID` (abort the agent at once,
no final Stop), `pause ID` (it does nothing; its liveliness tokens go after
the lease, --lease-ms or Zenoh's 10 s), `resume ID`, `restart ID` (stop it
gently, start it afresh from its file). Once carried out, one line on
stdout: `ok <command> <ID>` or `error <command> <ID>: <why>`; an agent that
ends on its own (a fatal error, which ends only that agent) prints
`exited <ID>: <why>`. Logs go to stderr.

SIGINT, SIGTERM or the end of stdin stop every agent gently (a final Stop
each), then the session closes. The host exits when no agent is left
(unless one was killed by a command: it may be restarted).";

#[derive(Debug, Args)]
struct HostArgs {
    /// The agent config files (TOML), one per agent.
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Exit (as on SIGTERM) when the process PID exits (see `run --help`).
    #[arg(long, value_name = "PID")]
    parent_pid: Option<u32>,
}

#[derive(Debug, Args)]
struct NearArgs {
    /// The point, `x,y,z` (m).
    #[arg(long, allow_hyphen_values = true)]
    at: String,
    /// The range (m).
    #[arg(long)]
    range: f64,
    /// The fleet.
    #[arg(long, default_value = "default")]
    fleet: String,
    /// How long to wait for answers (s).
    #[arg(long, default_value_t = 1.0)]
    timeout_s: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// The runtime the agent's loop runs on: one worker is plenty (the loop is
/// one task; Zenoh has its own pools), and every extra worker is one more
/// thread to wake on a Pi.
fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// Zenoh's thread pools for an agent unless `ZENOH_RUNTIME` is set: one
/// receive thread instead of Zenoh's two. An agent has one link (a client)
/// or a handful (a peer) and receives a few hundred small samples a
/// second; with two receive threads each sample may wake both, which cost
/// a measurable share of a core (docs/benchmarks.md, "one agent").
const AGENT_ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1))";

/// Asks the kernel for SIGTERM when our parent dies, then checks that the
/// parent is still `pid` (it may have died before the request was made).
#[cfg(target_os = "linux")]
fn exit_with_parent(pid: u32) -> anyhow::Result<()> {
    nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM)
        .context("--parent-pid: prctl(PR_SET_PDEATHSIG) failed")?;
    let parent = nix::unistd::getppid().as_raw();
    if u32::try_from(parent).ok() != Some(pid) {
        anyhow::bail!(
            "--parent-pid {pid}: the parent is already gone (our parent is now {parent})"
        );
    }
    Ok(())
}

#[cfg(not(target_os = "linux"))]
fn exit_with_parent(pid: u32) -> anyhow::Result<()> {
    anyhow::bail!("--parent-pid {pid}: only supported on Linux")
}

fn run_agent(args: &RunArgs) -> anyhow::Result<()> {
    if let Some(pid) = args.parent_pid {
        exit_with_parent(pid)?;
    }
    let config = AgentConfig::load(&args.file, &args.overrides)?;
    // The loop runs as a task on the runtime's worker, the thread that also
    // drives its timers and sockets, not on the main thread: a timer that
    // fires then runs the loop where it fired instead of waking a second
    // thread for it (two thread switches per wake-up saved).
    let zenoh = args.zenoh.clone();
    let report = runtime()?.block_on(async move {
        tokio::spawn(async move { mesh::run(config, &zenoh, shutdown_signal()).await })
            .await
            .context("the agent task failed")?
    })?;
    tracing::info!(?report, "finished");
    Ok(())
}

/// `host`: every file's agent on one session. The runtime keeps one
/// worker as for one agent: the agents' loops are short bursts, Zenoh's
/// own threads do the receiving, and the launcher runs about two hosts per
/// core (`--agents-per-process auto`), so more workers per host would only
/// add threads competing for the same cores. Zenoh's one receive thread
/// (`AGENT_ZENOH_RUNTIME`) stays right too: a host has the one link to the
/// router, and a link is read by one thread however many agents share it.
fn run_host(args: &HostArgs) -> anyhow::Result<()> {
    if let Some(pid) = args.parent_pid {
        exit_with_parent(pid)?;
    }
    let agents = flockmesh_agent::host::load(&args.files)?;
    let zenoh = args.zenoh.clone();
    runtime()?.block_on(async move {
        // stdin is read by a thread of its own (a blocking read), line by
        // line; its end (or an unreadable stdin) closes the channel.
        let (tx, commands) = tokio::sync::mpsc::unbounded_channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        tokio::spawn(async move {
            let reply = |line: &str| {
                use std::io::Write as _;
                let mut out = std::io::stdout().lock();
                let _ = writeln!(out, "{line}");
                let _ = out.flush();
            };
            flockmesh_agent::host::run_host(agents, &zenoh, shutdown_signal(), commands, reply)
                .await
        })
        .await
        .context("the host task failed")?
    })
}

fn run_near(args: &NearArgs) -> anyhow::Result<()> {
    let at = format!("{},{}", args.at, args.range);
    let query = near::parse_near(&at)?;
    let fleet = FleetName::new(&args.fleet).with_context(|| format!("--fleet {:?}", args.fleet))?;
    if !args.timeout_s.is_finite() || args.timeout_s <= 0.0 {
        anyhow::bail!("--timeout-s = {}: must be finite and > 0", args.timeout_s);
    }
    let keys = Keys::new(&fleet);
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let agents = runtime()?.block_on(near::near(&args.zenoh, &keys, &query, timeout))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&agents)?);
    } else {
        print!("{}", near::render_table(&agents));
    }
    Ok(())
}

#[derive(Debug, Args)]
struct ExplainArgs {
    /// Snapshot file; the format is chosen by the extension (.toml or .json).
    file: PathBuf,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn run_explain(args: &ExplainArgs) -> anyhow::Result<()> {
    let snapshot = flockmesh_agent::explain::load_snapshot(&args.file)?;
    let report = flockmesh_agent::explain::explain(&snapshot)
        .with_context(|| format!("explaining {}", args.file.display()))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", flockmesh_agent::explain::render_table(&report));
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before any thread exists: Zenoh reads this when it starts its pools.
    if std::env::var_os("ZENOH_RUNTIME").is_none() {
        std::env::set_var("ZENOH_RUNTIME", AGENT_ZENOH_RUNTIME);
    }
    init_logging("info,zenoh=warn");
    let result = match &cli.command {
        Command::Explain(args) => run_explain(args),
        Command::Run(args) => run_agent(args),
        Command::Host(args) => run_host(args),
        Command::Near(args) => run_near(args),
        Command::CheckConfig(args) => run_check(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
