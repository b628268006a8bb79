//! Writing the run folder: the CSV files tick by tick as the run goes,
//! the JSON files at the end.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::metrics::Metrics;
use crate::record::{AgentInfo, Event, Run, TickRecord};
use crate::scenario::{ObstacleGeometry, Scenario, Vec3};

use super::{files, CLUSTERS_HEADER, OBSTACLES_HEADER, SERIES_HEADER, TRAJECTORY_HEADER};

/// A file of the run folder could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {error}", path.display())]
pub struct OutputError {
    /// The file or folder.
    pub path: PathBuf,
    /// The IO error.
    pub error: std::io::Error,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |error| OutputError {
        path: path.to_path_buf(),
        error,
    }
}

/// Writes `,x,y,z`.
fn write_vec(w: &mut impl Write, v: &Vec3) -> std::io::Result<()> {
    write!(w, ",{},{},{}", v[0], v[1], v[2])
}

/// Writes the `trajectory.csv` rows of one tick.
pub fn write_trajectory_rows(
    w: &mut impl Write,
    agents: &[AgentInfo],
    rec: &TickRecord,
) -> std::io::Result<()> {
    for (info, a) in agents.iter().zip(&rec.agents) {
        write!(
            w,
            "{},{},{},{}",
            rec.tick,
            rec.t,
            info.id,
            info.kind.as_str()
        )?;
        for v in [
            &a.q,
            &a.p,
            &a.mq,
            &a.mp,
            &a.terms.grad,
            &a.terms.cons,
            &a.terms.int,
            &a.terms.beta,
            &a.terms.gamma,
            &a.terms.delta,
            &a.u,
            &a.safe,
        ] {
            write_vec(w, v)?;
        }
        writeln!(w, ",{}", a.neighbours.join(";"))?;
    }
    Ok(())
}

/// Writes the `clusters.csv` rows of one tick.
pub fn write_cluster_rows(
    w: &mut impl Write,
    agents: &[AgentInfo],
    rec: &TickRecord,
) -> std::io::Result<()> {
    for c in &rec.clusters {
        write!(w, "{},{},{}", rec.tick, rec.t, agents[c.ugv].id)?;
        match &c.centre {
            Some(centre) => write_vec(w, centre)?,
            None => write!(w, ",,,")?,
        }
        let members: Vec<&str> = c.members.iter().map(|&m| agents[m].id.as_str()).collect();
        writeln!(w, ",{}", members.join(";"))?;
    }
    Ok(())
}

/// Writes the `obstacles.csv` rows of one tick (moving obstacles only).
pub fn write_obstacle_rows(
    w: &mut impl Write,
    scenario: &Scenario,
    rec: &TickRecord,
) -> std::io::Result<()> {
    for (spec, geometry) in scenario.obstacles().iter().zip(&rec.obstacles) {
        if !spec.is_moving() {
            continue;
        }
        if let ObstacleGeometry::Sphere { centre, radius } = geometry {
            write!(w, "{},{},{},{}", rec.tick, rec.t, spec.id, spec.kind_str())?;
            write_vec(w, centre)?;
            writeln!(w, ",{radius}")?;
        }
    }
    Ok(())
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// Writes `series.csv` from the metrics' time series.
pub fn write_series(w: &mut impl Write, metrics: &Metrics) -> std::io::Result<()> {
    writeln!(w, "{SERIES_HEADER}")?;
    let s = &metrics.series;
    for k in 0..s.t.len() {
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{}",
            k,
            s.t[k],
            opt(s.formation_error_mean_m[k]),
            opt(s.formation_error_max_m[k]),
            s.deviation_energy[k],
            opt(s.goal_error_m[k]),
            opt(s.goal_velocity_error_m_s[k]),
            opt(s.orientation_error_deg[k]),
            opt(s.min_inter_agent_distance_m[k]),
        )?;
    }
    Ok(())
}

/// Writes `events.jsonl`: one object per line, keys `t`, `tick`, `kind`,
/// then the event's fields.
pub fn write_events(w: &mut impl Write, events: &[Event]) -> std::io::Result<()> {
    for e in events {
        serde_json::to_writer(&mut *w, e).map_err(std::io::Error::other)?;
        writeln!(w)?;
    }
    Ok(())
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), OutputError> {
    let file = File::create(path).map_err(io_err(path))?;
    let mut w = BufWriter::new(file);
    serde_json::to_writer_pretty(&mut w, value)
        .map_err(std::io::Error::other)
        .map_err(io_err(path))?;
    writeln!(w).map_err(io_err(path))?;
    w.flush().map_err(io_err(path))
}

/// Streams a run into its folder: [`RunWriter::create`] opens the CSV files
/// and writes their headers, [`RunWriter::write_tick`] appends one tick,
/// [`RunWriter::finish`] writes the JSON files and flushes everything.
#[derive(Debug)]
pub struct RunWriter {
    dir: PathBuf,
    agents: Vec<AgentInfo>,
    trajectory: BufWriter<File>,
    clusters: Option<BufWriter<File>>,
    obstacles: Option<BufWriter<File>>,
    files: Vec<PathBuf>,
}

impl RunWriter {
    /// Creates `dir` (and parents) and the CSV files a scenario needs.
    pub fn create(
        dir: &Path,
        scenario: &Scenario,
        agents: &[AgentInfo],
    ) -> Result<RunWriter, OutputError> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let mut files = Vec::new();
        let mut open = |name: &str, header: &str| -> Result<BufWriter<File>, OutputError> {
            let path = dir.join(name);
            let file = File::create(&path).map_err(io_err(&path))?;
            let mut w = BufWriter::with_capacity(1 << 16, file);
            writeln!(w, "{header}").map_err(io_err(&path))?;
            files.push(path);
            Ok(w)
        };
        let trajectory = open(files::TRAJECTORY, TRAJECTORY_HEADER)?;
        let clusters = scenario
            .has_ugvs()
            .then(|| open(files::CLUSTERS, CLUSTERS_HEADER))
            .transpose()?;
        let obstacles = scenario
            .obstacles()
            .iter()
            .any(|o| o.is_moving())
            .then(|| open(files::OBSTACLES, OBSTACLES_HEADER))
            .transpose()?;
        Ok(RunWriter {
            dir: dir.to_path_buf(),
            agents: agents.to_vec(),
            trajectory,
            clusters,
            obstacles,
            files,
        })
    }

    /// Appends one tick to the CSV files.
    pub fn write_tick(&mut self, scenario: &Scenario, rec: &TickRecord) -> Result<(), OutputError> {
        let path = |name: &str| self.dir.join(name);
        write_trajectory_rows(&mut self.trajectory, &self.agents, rec).map_err(|error| {
            OutputError {
                path: path(files::TRAJECTORY),
                error,
            }
        })?;
        if let Some(w) = &mut self.clusters {
            write_cluster_rows(w, &self.agents, rec).map_err(|error| OutputError {
                path: path(files::CLUSTERS),
                error,
            })?;
        }
        if let Some(w) = &mut self.obstacles {
            write_obstacle_rows(w, scenario, rec).map_err(|error| OutputError {
                path: path(files::OBSTACLES),
                error,
            })?;
        }
        Ok(())
    }

    /// Flushes the CSV files and writes `series.csv`, `resolved.json`,
    /// `events.jsonl` and `metrics.json`. Returns every file written.
    pub fn finish(
        mut self,
        scenario: &Scenario,
        events: &[Event],
        metrics: &Metrics,
    ) -> Result<Vec<PathBuf>, OutputError> {
        let dir = self.dir.clone();
        let flush = |w: &mut BufWriter<File>, name: &str| {
            w.flush().map_err(|error| OutputError {
                path: dir.join(name),
                error,
            })
        };
        flush(&mut self.trajectory, files::TRAJECTORY)?;
        if let Some(w) = &mut self.clusters {
            flush(w, files::CLUSTERS)?;
        }
        if let Some(w) = &mut self.obstacles {
            flush(w, files::OBSTACLES)?;
        }

        let series = dir.join(files::SERIES);
        {
            let file = File::create(&series).map_err(io_err(&series))?;
            let mut w = BufWriter::new(file);
            write_series(&mut w, metrics).map_err(io_err(&series))?;
            w.flush().map_err(io_err(&series))?;
        }
        self.files.push(series);

        let resolved = dir.join(files::RESOLVED);
        write_json(&resolved, &scenario.resolved())?;
        self.files.push(resolved);

        let events_path = dir.join(files::EVENTS);
        {
            let file = File::create(&events_path).map_err(io_err(&events_path))?;
            let mut w = BufWriter::new(file);
            write_events(&mut w, events).map_err(io_err(&events_path))?;
            w.flush().map_err(io_err(&events_path))?;
        }
        self.files.push(events_path);

        let metrics_path = dir.join(files::METRICS);
        write_json(&metrics_path, metrics)?;
        self.files.push(metrics_path);
        Ok(self.files)
    }
}

/// Writes a finished in-memory run (and its metrics) as a run folder.
pub fn write_run(
    dir: &Path,
    scenario: &Scenario,
    run: &Run,
    metrics: &Metrics,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut writer = RunWriter::create(dir, scenario, &run.agents)?;
    for rec in &run.ticks {
        writer.write_tick(scenario, rec)?;
    }
    writer.finish(scenario, &run.events, metrics)
}
