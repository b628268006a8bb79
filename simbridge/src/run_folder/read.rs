//! The run folder read back, typed: what the report, the study, the bench
//! and the tests read instead of parsing the files themselves.
//!
//! Every reader is the inverse of its writer in `write.rs`: the floats read
//! back to the very numbers the run recorded (they are written shortest
//! round-trip), `resolved.json` into [`ResolvedScenario`], `events.jsonl`
//! into [`Event`]s. A malformed file is an error that names the file, the
//! line and the column or field; nothing is guessed.
//!
//! The CSV readers find their columns by header name, so a folder written
//! before a column was added still reads (the only such column today is
//! `trajectory.csv`'s `safe_*`, added with the safety filter, which reads as
//! `None`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use flockmesh_agent::law::Terms;
use flockmesh_schemas::RobotKind;

use super::files;
use crate::record::Event;
use crate::scenario::{ResolvedScenario, Vec3};

/// A file of the run folder could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The folder holds the [`INCOMPLETE`](super::INCOMPLETE) marker: its
    /// run is still writing it, or was killed or failed before it finished.
    #[error(
        "{}: an incomplete run folder (it holds {}: the run was killed, failed or is still \
         running; run it again): {}",
        dir.display(), super::INCOMPLETE, marker
    )]
    Incomplete {
        /// The folder.
        dir: PathBuf,
        /// What the marker says (pid, start time, target, when it stopped),
        /// its lines joined by `; `.
        marker: String,
    },
    /// The file could not be opened or read.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The IO error.
        error: std::io::Error,
    },
    /// The file is not what the writer writes.
    #[error("{} line {line}: {reason}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line (the header is line 1).
        line: u64,
        /// What is wrong, naming the column or field and the value.
        reason: String,
    },
}

fn malformed(path: &Path, line: u64, reason: impl Into<String>) -> ReadError {
    ReadError::Malformed {
        path: path.to_path_buf(),
        line,
        reason: reason.into(),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReadError + '_ {
    move |error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    }
}

/// One row of `trajectory.csv`: one agent at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryRow {
    /// Tick index.
    pub tick: u64,
    /// Time (s).
    pub t: f64,
    /// Agent id.
    pub id: String,
    /// UAV or UGV.
    pub kind: RobotKind,
    /// True position (m).
    pub q: Vec3,
    /// True velocity (m/s).
    pub p: Vec3,
    /// Measured position the law used (m).
    pub mq: Vec3,
    /// Measured velocity (m/s).
    pub mp: Vec3,
    /// The control terms (`total` is not a column and reads as zero).
    pub terms: Terms,
    /// The command after limits.
    pub u: Vec3,
    /// The safety filter's correction (m/s); `None` in a folder written
    /// before the filter existed.
    pub safe: Option<Vec3>,
    /// The neighbours the law used, in id order.
    pub neighbours: Vec<String>,
}

/// One row of `clusters.csv`: the cluster one UGV follows at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterRow {
    /// Tick index.
    pub tick: u64,
    /// Time (s).
    pub t: f64,
    /// UGV id.
    pub ugv: String,
    /// Centre of the members as the UGV saw them; `None` for an empty
    /// cluster.
    pub centre: Option<Vec3>,
    /// Member UAV ids.
    pub members: Vec<String>,
}

/// One row of `obstacles.csv`: a moving obstacle at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleRow {
    /// Tick index.
    pub tick: u64,
    /// Time (s).
    pub t: f64,
    /// Obstacle id.
    pub id: String,
    /// Centre (m).
    pub centre: Vec3,
    /// Radius (m).
    pub radius: f64,
}

/// One row of `series.csv`: the metrics' time series at one tick (`None`
/// where the metric is undefined, e.g. no goal).
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesRow {
    /// Tick index.
    pub tick: u64,
    /// Time (s).
    pub t: f64,
    /// Mean formation error (m).
    pub formation_error_mean_m: Option<f64>,
    /// Largest formation error (m).
    pub formation_error_max_m: Option<f64>,
    /// Deviation energy.
    pub deviation_energy: f64,
    /// Centroid-to-goal distance (m).
    pub goal_error_m: Option<f64>,
    /// Centroid velocity error against the goal's (m/s).
    pub goal_velocity_error_m_s: Option<f64>,
    /// Orientation error (degrees).
    pub orientation_error_deg: Option<f64>,
    /// Closest pair of agents (m).
    pub min_inter_agent_distance_m: Option<f64>,
}

/// A run folder, read back whole.
#[derive(Clone, Debug)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// `resolved.json`.
    pub resolved: ResolvedScenario,
    /// `trajectory.csv`, in file order (tick, then agent id).
    pub trajectory: Vec<TrajectoryRow>,
    /// `clusters.csv` (empty when the fleet has no UGV).
    pub clusters: Vec<ClusterRow>,
    /// `obstacles.csv` (empty when no obstacle moves).
    pub obstacles: Vec<ObstacleRow>,
    /// `series.csv`.
    pub series: Vec<SeriesRow>,
    /// `events.jsonl`.
    pub events: Vec<Event>,
}

impl RunFolder {
    /// Reads every file of the folder at `dir`. `clusters.csv` and
    /// `obstacles.csv` are optional (a run writes them only when they apply);
    /// the others must be there. A folder holding the
    /// [`INCOMPLETE`](super::INCOMPLETE) marker is refused.
    pub fn open(dir: &Path) -> Result<RunFolder, ReadError> {
        let marker = dir.join(super::INCOMPLETE);
        if marker.exists() {
            return Err(ReadError::Incomplete {
                dir: dir.to_path_buf(),
                marker: std::fs::read_to_string(&marker)
                    .map_err(io(&marker))?
                    .lines()
                    .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
                    .collect::<Vec<_>>()
                    .join("; "),
            });
        }
        Self::read_staged(dir)
    }

    /// [`RunFolder::open`] without the marker check: for the runner itself,
    /// which draws the plots of its complete data before it commits.
    pub(crate) fn read_staged(dir: &Path) -> Result<RunFolder, ReadError> {
        let optional = |name: &str| {
            let path = dir.join(name);
            path.exists().then_some(path)
        };
        // The trajectory first: an empty or wrong folder is named by the
        // file every run has.
        let trajectory = read_trajectory(&dir.join(files::TRAJECTORY))?;
        Ok(RunFolder {
            dir: dir.to_path_buf(),
            resolved: read_resolved(&dir.join(files::RESOLVED))?,
            trajectory,
            clusters: match optional(files::CLUSTERS) {
                Some(path) => read_clusters(&path)?,
                None => Vec::new(),
            },
            obstacles: match optional(files::OBSTACLES) {
                Some(path) => read_obstacles(&path)?,
                None => Vec::new(),
            },
            series: read_series(&dir.join(files::SERIES))?,
            events: read_events(&dir.join(files::EVENTS))?,
        })
    }
}

/// Reads `resolved.json`.
pub fn read_resolved(path: &Path) -> Result<ResolvedScenario, ReadError> {
    read_json(path)
}

/// Reads one JSON file of the folder into `T` (`resolved.json`, a mesh
/// run's `timing.json`).
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ReadError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|e| malformed(path, e.line() as u64, e.to_string()))
}

/// Reads `events.jsonl`.
pub fn read_events(path: &Path) -> Result<Vec<Event>, ReadError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, l)| {
            serde_json::from_str(l).map_err(|e| malformed(path, n as u64 + 1, e.to_string()))
        })
        .collect()
}

/// Reads `trajectory.csv`.
pub fn read_trajectory(path: &Path) -> Result<Vec<TrajectoryRow>, ReadError> {
    read_rows(path, &TRAJECTORY_REQUIRED, |r| {
        let v = |names| r.v3(names);
        Ok(TrajectoryRow {
            tick: r.tick()?,
            t: r.f64("t")?,
            id: r.str("id").to_string(),
            kind: match r.str("kind") {
                "uav" => RobotKind::Uav,
                "ugv" => RobotKind::Ugv,
                other => return Err(r.bad("kind", other, "`uav` or `ugv`")),
            },
            q: v(["x", "y", "z"])?,
            p: v(["vx", "vy", "vz"])?,
            mq: v(["mx", "my", "mz"])?,
            mp: v(["mvx", "mvy", "mvz"])?,
            terms: Terms {
                grad: v(["grad_x", "grad_y", "grad_z"])?,
                cons: v(["cons_x", "cons_y", "cons_z"])?,
                int: v(["int_x", "int_y", "int_z"])?,
                beta: v(["beta_x", "beta_y", "beta_z"])?,
                gamma: v(["gamma_x", "gamma_y", "gamma_z"])?,
                delta: v(["delta_x", "delta_y", "delta_z"])?,
                total: Vec3::zeros(),
            },
            u: v(["u_x", "u_y", "u_z"])?,
            safe: r
                .has(["safe_x", "safe_y", "safe_z"])
                .then(|| v(["safe_x", "safe_y", "safe_z"]))
                .transpose()?,
            neighbours: r.list("neighbours"),
        })
    })
}

/// The columns every `trajectory.csv` has had (`safe_*` came later).
const TRAJECTORY_REQUIRED: [&str; 38] = [
    "tick",
    "t",
    "id",
    "kind",
    "x",
    "y",
    "z",
    "vx",
    "vy",
    "vz",
    "mx",
    "my",
    "mz",
    "mvx",
    "mvy",
    "mvz",
    "grad_x",
    "grad_y",
    "grad_z",
    "cons_x",
    "cons_y",
    "cons_z",
    "int_x",
    "int_y",
    "int_z",
    "beta_x",
    "beta_y",
    "beta_z",
    "gamma_x",
    "gamma_y",
    "gamma_z",
    "delta_x",
    "delta_y",
    "delta_z",
    "u_x",
    "u_y",
    "u_z",
    "neighbours",
];

/// Reads `clusters.csv`.
pub fn read_clusters(path: &Path) -> Result<Vec<ClusterRow>, ReadError> {
    let required = ["tick", "t", "ugv", "cx", "cy", "cz", "members"];
    read_rows(path, &required, |r| {
        Ok(ClusterRow {
            tick: r.tick()?,
            t: r.f64("t")?,
            ugv: r.str("ugv").to_string(),
            centre: match r.str("cx") {
                "" => None,
                _ => Some(r.v3(["cx", "cy", "cz"])?),
            },
            members: r.list("members"),
        })
    })
}

/// Reads `obstacles.csv`.
pub fn read_obstacles(path: &Path) -> Result<Vec<ObstacleRow>, ReadError> {
    let required = ["tick", "t", "id", "cx", "cy", "cz", "radius"];
    read_rows(path, &required, |r| {
        Ok(ObstacleRow {
            tick: r.tick()?,
            t: r.f64("t")?,
            id: r.str("id").to_string(),
            centre: r.v3(["cx", "cy", "cz"])?,
            radius: r.f64("radius")?,
        })
    })
}

/// Reads `series.csv`.
pub fn read_series(path: &Path) -> Result<Vec<SeriesRow>, ReadError> {
    let required: Vec<&str> = super::SERIES_HEADER.split(',').collect();
    read_rows(path, &required, |r| {
        Ok(SeriesRow {
            tick: r.tick()?,
            t: r.f64("t")?,
            formation_error_mean_m: r.opt("formation_error_mean_m")?,
            formation_error_max_m: r.opt("formation_error_max_m")?,
            deviation_energy: r.f64("deviation_energy")?,
            goal_error_m: r.opt("goal_error_m")?,
            goal_velocity_error_m_s: r.opt("goal_velocity_error_m_s")?,
            orientation_error_deg: r.opt("orientation_error_deg")?,
            min_inter_agent_distance_m: r.opt("min_inter_agent_distance_m")?,
        })
    })
}

/// Streams the records of the CSV file at `path` through `row`, after
/// checking that every `required` column is in its header.
fn read_rows<T>(
    path: &Path,
    required: &[&str],
    mut row: impl FnMut(&Record) -> Result<T, ReadError>,
) -> Result<Vec<T>, ReadError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_path(path)
        .map_err(|e| csv_error(path, e))?;
    let header = reader.headers().map_err(|e| csv_error(path, e))?;
    let columns: BTreeMap<String, usize> = header
        .iter()
        .enumerate()
        .map(|(i, h)| (h.trim().to_string(), i))
        .collect();
    if let Some(missing) = required.iter().find(|c| !columns.contains_key(**c)) {
        return Err(malformed(path, 1, format!("missing column `{missing}`")));
    }
    let mut out = Vec::new();
    let mut fields = csv::StringRecord::new();
    let mut line = 1;
    while reader
        .read_record(&mut fields)
        .map_err(|e| csv_error(path, e))?
    {
        line += 1;
        out.push(row(&Record {
            path,
            columns: &columns,
            line,
            fields: &fields,
        })?);
    }
    Ok(out)
}

fn csv_error(path: &Path, e: csv::Error) -> ReadError {
    let line = e.position().map_or(0, csv::Position::line);
    match e.into_kind() {
        csv::ErrorKind::Io(error) => ReadError::Io {
            path: path.to_path_buf(),
            error,
        },
        other => malformed(path, line, format!("{other:?}")),
    }
}

/// One CSV record, with what is needed to name it in an error.
struct Record<'a> {
    path: &'a Path,
    columns: &'a BTreeMap<String, usize>,
    line: u64,
    fields: &'a csv::StringRecord,
}

impl Record<'_> {
    fn has<const N: usize>(&self, names: [&str; N]) -> bool {
        names.iter().all(|n| self.columns.contains_key(*n))
    }

    /// The field under `name`, trimmed (`""` where the row is short).
    fn str(&self, name: &str) -> &str {
        self.columns
            .get(name)
            .and_then(|&i| self.fields.get(i))
            .unwrap_or("")
            .trim()
    }

    fn bad(&self, name: &str, value: &str, expected: &str) -> ReadError {
        malformed(
            self.path,
            self.line,
            format!("column `{name}` is `{value}`, not {expected}"),
        )
    }

    fn tick(&self) -> Result<u64, ReadError> {
        let s = self.str("tick");
        s.parse().map_err(|_| self.bad("tick", s, "a tick number"))
    }

    fn f64(&self, name: &str) -> Result<f64, ReadError> {
        let s = self.str(name);
        s.parse().map_err(|_| self.bad(name, s, "a number"))
    }

    /// An empty field is `None`.
    fn opt(&self, name: &str) -> Result<Option<f64>, ReadError> {
        match self.str(name) {
            "" => Ok(None),
            _ => self.f64(name).map(Some),
        }
    }

    fn v3(&self, names: [&str; 3]) -> Result<Vec3, ReadError> {
        Ok(Vec3::new(
            self.f64(names[0])?,
            self.f64(names[1])?,
            self.f64(names[2])?,
        ))
    }

    /// A `;`-separated list (empty field: empty list).
    fn list(&self, name: &str) -> Vec<String> {
        self.str(name)
            .split(';')
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect()
    }
}
