//! `flockmesh-agent`: the per-robot agent binary.
//!
//! Each subcommand is one variant of [`Command`] with its own argument
//! struct and `run_*` function; `main` only parses, starts logging and
//! dispatches, so adding `run`, `near` or `check-config` is one variant and
//! one function.

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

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
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match &cli.command {
        Command::Explain(args) => run_explain(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
