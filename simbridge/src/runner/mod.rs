//! The pure runner: the whole fleet in one process, in lockstep, no Zenoh,
//! no threads.
//!
//! Two entry points over the same [`Simulation`]:
//! - [`simulate`]: runs a scenario to the end and returns every record in
//!   memory ([`Run`]); no files, no clock. Tests and sweeps use it.
//! - [`run_pure`]: the same, streaming the records into a run folder
//!   (`run_folder`), then computing `metrics` and writing them, drawing the
//!   plots when asked, and only then putting the folder in place
//!   (`run_folder::Staged`: a killed run leaves a folder marked
//!   incomplete, never a half-written `out_dir`). This is the
//!   shell: it touches the file system, and reads the wall clock only to
//!   report the real-time factor and to decide whether to show a progress
//!   bar; neither reaches a file, so run folders stay byte-reproducible.

mod sim;

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use flockmesh_agent::law::LawError;

pub use crate::record::{
    AgentInfo, AgentRecord, ClusterRecord, ClusterUpdateRecord, Event, EventAssignment, EventKind,
    Run, TickRecord,
};
pub use sim::{cluster_config, AgentOutput, Simulation, TickPlan};

use crate::metrics::{self, Metrics};
use crate::run_folder::{OutputError, RunWriter, StageError, Staged};
use crate::scenario::{AgentKind, Scenario, ScenarioError};
use crate::scene::{McapError, McapRecorder, RUN_MCAP};

/// Runs longer than this (wall time) get a progress bar, when asked for
/// and stderr is a terminal.
const PROGRESS_AFTER: Duration = Duration::from_secs(2);

/// Why a run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// An override (e.g. `--duration`) is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A plant, noise source or formation could not be built.
    #[error("agent {agent}: cannot set up the simulation: {reason}")]
    Setup {
        /// The agent.
        agent: String,
        /// What failed.
        reason: String,
    },
    /// The control law refused its inputs (a NaN reached it, ...).
    #[error("tick {tick} (t = {t_s} s), agent {agent}: the control step failed: {error}")]
    Law {
        /// Tick.
        tick: u64,
        /// Its time (s).
        t_s: f64,
        /// The agent.
        agent: String,
        /// The law's error.
        error: LawError,
    },
    /// Writing the run folder failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Writing `run.mcap` failed.
    #[error(transparent)]
    Mcap(#[from] McapError),
    /// The run folder could not be staged or put in place (a non-empty
    /// folder without `replace`, ...).
    #[error(transparent)]
    Stage(#[from] StageError),
    /// The mesh (Zenoh session, agent processes) failed.
    #[error("mesh run: {reason}")]
    Mesh {
        /// What failed.
        reason: String,
    },
}

/// Options of [`run_pure`] (and of a mesh run).
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The run folder. It appears only when the run is complete; an empty
    /// or absent folder is fine, a non-empty one is refused unless
    /// `replace`.
    pub out_dir: PathBuf,
    /// Replace a non-empty `out_dir` as a whole (`--force`): nothing of the
    /// previous run remains.
    pub replace: bool,
    /// Draw the plots (`report`) into the folder before it is put in place.
    pub plots: bool,
    /// Show a progress bar on stderr when the run takes more than a couple
    /// of seconds and stderr is a terminal.
    pub progress: bool,
    /// Overrides `scenario.duration_s`.
    pub duration_s: Option<f64>,
    /// `run.mcap`'s log times are `time_base_ns + t · 10⁹`: 0 for a
    /// simulation (the file is reproducible), the Unix time of the first
    /// tick for a recorded flight.
    pub time_base_ns: u64,
    /// Write `run.mcap` (`--no-mcap` turns it off).
    pub mcap: bool,
}

impl RunOptions {
    /// Options writing to `out_dir` (refused if it is not empty), no plots,
    /// no progress bar, the scenario's horizon, with `run.mcap`.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        RunOptions {
            out_dir: out_dir.into(),
            replace: false,
            plots: false,
            progress: false,
            duration_s: None,
            time_base_ns: 0,
            mcap: true,
        }
    }
}

/// What [`run_pure`] did.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// The run folder (in place: the run is complete).
    pub run_dir: PathBuf,
    /// Every data file written, under `run_dir`.
    pub files: Vec<PathBuf>,
    /// The plots drawn, under `run_dir`.
    pub plots: Vec<PathBuf>,
    /// Why the plots could not be drawn, when they were asked for; the run
    /// folder is complete without them.
    pub plot_error: Option<String>,
    /// `scenario.name`.
    pub name: String,
    /// Seed used.
    pub seed: u64,
    /// Fleet size.
    pub agents: usize,
    /// UAVs in the fleet.
    pub uavs: usize,
    /// UGVs in the fleet.
    pub ugvs: usize,
    /// Ticks simulated.
    pub ticks: u64,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Wall time of the simulation and writing (s).
    pub wall_time_s: f64,
    /// `simulated_s / wall_time_s`.
    pub real_time_factor: f64,
    /// The metrics and checks.
    pub metrics: Metrics,
}

/// Runs `scenario` to its end in memory.
pub fn simulate(scenario: &Scenario) -> Result<Run, RunError> {
    let mut sim = Simulation::new(scenario)?;
    let agents = sim.agent_infos();
    let mut ticks = Vec::with_capacity(scenario.ticks() as usize);
    while !sim.is_finished() {
        ticks.push(sim.step()?);
    }
    Ok(Run {
        agents,
        dt_s: scenario.dt_s(),
        ticks,
        events: sim.finish(),
    })
}

/// Runs `scenario` and writes its run folder (see `run_folder`), returning a
/// summary with the metrics.
pub fn run_pure(scenario: &Scenario, options: &RunOptions) -> Result<RunSummary, RunError> {
    let scenario = match options.duration_s {
        Some(d) => scenario.clone().with_duration(d)?,
        None => scenario.clone(),
    };
    let started = Instant::now();
    let stage = Staged::begin(&options.out_dir, options.replace)?;
    let mut sim = Simulation::new(&scenario)?;
    let mut recorder = Recorder::create(&scenario, options, sim.agent_infos(), started, stage)?;
    while !sim.is_finished() {
        let rec = sim.step()?;
        recorder.record(&scenario, rec, sim.tick())?;
    }
    recorder.finish(&scenario, sim.finish())
}

/// The shell shared by every runner that writes a run folder (pure and
/// mesh, and the mission station's recording of a live fleet): streams
/// tick records into the staged folder, then writes the events and the
/// metrics, draws the plots and puts the folder in place, so every run
/// folder is written by the same code as a pure one's.
#[derive(Debug)]
pub struct Recorder {
    stage: Staged,
    plots: bool,
    started: Instant,
    agents: Vec<AgentInfo>,
    writer: RunWriter,
    mcap: Option<McapRecorder>,
    progress: Progress,
    ticks: Vec<TickRecord>,
}

impl Recorder {
    /// Creates the run folder's files for the fleet `agents` (in id order,
    /// as [`Simulation::agent_infos`] gives them) in `stage`'s folder.
    /// `started` is the wall-clock start reported in the summary (never
    /// written to a file).
    pub fn create(
        scenario: &Scenario,
        options: &RunOptions,
        agents: Vec<AgentInfo>,
        started: Instant,
        stage: Staged,
    ) -> Result<Self, RunError> {
        let writer = RunWriter::create(stage.dir(), scenario, &agents)?;
        let mcap = match options.mcap {
            true => Some(McapRecorder::create(
                &stage.dir().join(RUN_MCAP),
                &agents,
                options.time_base_ns,
                scenario.dt_s(),
            )?),
            false => None,
        };
        Ok(Recorder {
            stage,
            plots: options.plots,
            started,
            agents,
            writer,
            mcap,
            progress: Progress::new(options.progress, scenario.ticks()),
            ticks: Vec::with_capacity(scenario.ticks() as usize),
        })
    }

    /// Writes one tick's record; `done` is the number of ticks simulated.
    pub fn record(
        &mut self,
        scenario: &Scenario,
        mut rec: TickRecord,
        done: u64,
    ) -> Result<(), RunError> {
        self.writer.write_tick(scenario, &rec)?;
        if let Some(mcap) = &mut self.mcap {
            mcap.tick(&rec)?;
        }
        // The metrics do not read the neighbour lists; dropping them keeps
        // a long run's memory to a few hundred bytes per agent and tick.
        for a in &mut rec.agents {
            a.neighbours = Vec::new();
        }
        self.ticks.push(rec);
        self.progress.tick(done, self.started);
        Ok(())
    }

    /// Closes the run with its `events` (in time order, as
    /// [`Simulation::finish`] gives them): events, metrics, the remaining
    /// files, the plots; then puts the folder in place and returns the
    /// summary.
    pub fn finish(
        mut self,
        scenario: &Scenario,
        events: Vec<Event>,
    ) -> Result<RunSummary, RunError> {
        self.progress.finish();
        let run = Run {
            agents: self.agents,
            dt_s: scenario.dt_s(),
            ticks: self.ticks,
            events,
        };
        let mcap = match self.mcap.take() {
            Some(mut mcap) => {
                mcap.events(&run.events)?;
                Some(mcap.finish()?)
            }
            None => None,
        };
        let metrics = metrics::compute(scenario, &run);
        let mut files = self.writer.finish(scenario, &run.events, &metrics)?;
        files.extend(mcap);
        let (plots, plot_error) = match self.plots {
            false => (Vec::new(), None),
            true => match crate::report::render_staged(self.stage.dir()) {
                Ok(plots) => (plots, None),
                Err(e) => (Vec::new(), Some(format!("{e:#}"))),
            },
        };
        let staged_dir = self.stage.dir().to_path_buf();
        let run_dir = self.stage.commit()?;
        let moved = |paths: Vec<PathBuf>| -> Vec<PathBuf> {
            paths
                .into_iter()
                .map(|p| match p.strip_prefix(&staged_dir) {
                    Ok(rel) => run_dir.join(rel),
                    Err(_) => p,
                })
                .collect()
        };
        let wall_time_s = self.started.elapsed().as_secs_f64();
        let simulated_s = metrics.simulated_s;
        let count = |kind| run.agents.iter().filter(|a| a.kind == kind).count();
        Ok(RunSummary {
            files: moved(files),
            plots: moved(plots),
            plot_error,
            run_dir,
            name: scenario.name().to_string(),
            seed: scenario.seed(),
            agents: run.agents.len(),
            uavs: count(AgentKind::Uav),
            ugvs: count(AgentKind::Ugv),
            ticks: metrics.ticks,
            simulated_s,
            wall_time_s,
            real_time_factor: if wall_time_s > 0.0 {
                simulated_s / wall_time_s
            } else {
                f64::INFINITY
            },
            metrics,
        })
    }
}

/// A progress bar that appears only once a run has taken
/// [`PROGRESS_AFTER`], and never when stderr is not a terminal.
#[derive(Debug)]
struct Progress {
    enabled: bool,
    total: u64,
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    fn new(requested: bool, total: u64) -> Self {
        Progress {
            enabled: requested && std::io::stderr().is_terminal(),
            total,
            bar: None,
        }
    }

    fn tick(&mut self, done: u64, started: Instant) {
        if !self.enabled || !done.is_multiple_of(64) {
            return;
        }
        if self.bar.is_none() && started.elapsed() >= PROGRESS_AFTER {
            let bar = indicatif::ProgressBar::new(self.total);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} ticks (eta {eta})",
            ) {
                bar.set_style(style);
            }
            self.bar = Some(bar);
        }
        if let Some(bar) = &self.bar {
            bar.set_position(done);
        }
    }

    fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}
