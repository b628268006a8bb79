//! `flockmesh-agent explain`: replay one control step from a snapshot and
//! show every number behind the command.
//!
//! A snapshot is everything one agent knows at one instant: its own state,
//! its neighbours', the obstacles, the goal, the orientation reference, the
//! formation, the gains, the limits, `dt` and optionally the controller
//! state carried from the previous step. It is read from TOML or JSON (by
//! the file's extension); the format is documented in `docs/explain.md` and
//! the examples live in `agent/examples/snapshot.{toml,json}`.
//!
//! The report is built by [`explain`], a pure function of the snapshot, so
//! the CLI, the tests and any tool get the same numbers; [`render_table`]
//! turns it into text.

use crate::config::RawLimits;
use crate::law::{
    Formation, Gains, GainsConfig, Goal, LawError, LawReport, LawState, Neighbour, NeighbourReport,
    Obstacle, OrientationRef, OrientationReport, ParamError, Vec3,
};
use crate::step::{Command, Controller, ControllerState, RobotKind, StepInput, StepOutput};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

mod report;
mod table;

pub use report::{
    explain, CommandView, DerivedView, Explanation, ObstacleView, TermsView, VecView,
};
pub use table::render_table;

/// A 3-vector as written in a snapshot: `[x, y, z]`.
pub type Triple = [f64; 3];

fn vec3(t: &Triple) -> Vec3 {
    Vec3::new(t[0], t[1], t[2])
}

/// The snapshot file, as written.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Snapshot {
    /// Step length (s), > 0.
    pub dt: f64,
    /// The agent being explained.
    pub agent: AgentSpec,
    /// Its candidate neighbours (in range or not).
    #[serde(default)]
    pub neighbours: Vec<NeighbourSpec>,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Navigation goal.
    #[serde(default)]
    pub goal: Option<GoalSpec>,
    /// Orientation reference.
    #[serde(default)]
    pub orientation: Option<OrientationSpec>,
    /// Formation; lattice when absent.
    #[serde(default)]
    pub formation: FormationSpec,
    /// Gains; Table 6.1 defaults for anything absent.
    #[serde(default)]
    pub gains: GainsConfig,
    /// Output limits; none when absent.
    #[serde(default)]
    pub limits: RawLimits,
    /// Controller state from the previous step; zero when absent.
    #[serde(default)]
    pub state: StateSpec,
}

/// The agent's own state.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Id.
    pub id: String,
    /// `"uav"` or `"ugv"`.
    pub kind: RobotKind,
    /// Position (m).
    pub q: Triple,
    /// Velocity (m/s), zero when absent.
    #[serde(default)]
    pub p: Triple,
    /// Yaw (rad), zero when absent.
    #[serde(default)]
    pub yaw_rad: f64,
}

/// A neighbour's state.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NeighbourSpec {
    /// Id.
    pub id: String,
    /// Position (m).
    pub q: Triple,
    /// Velocity (m/s), zero when absent.
    #[serde(default)]
    pub p: Triple,
}

/// An obstacle: `kind = "sphere"` with `centre`, `radius`, or
/// `kind = "wall"` with `point`, `normal`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleSpec {
    /// Sphere.
    Sphere {
        /// Centre (m).
        centre: Triple,
        /// Radius (m).
        radius: f64,
    },
    /// Plane.
    Wall {
        /// A point on it (m).
        point: Triple,
        /// Its normal (normalised by the law).
        normal: Triple,
    },
}

/// The navigation goal.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Goal position (m).
    pub q_r: Triple,
    /// Goal velocity (m/s), zero when absent.
    #[serde(default)]
    pub p_r: Triple,
}

/// The orientation reference.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationSpec {
    /// δ_ref (rad).
    pub reference_rad: f64,
    /// The orientation agent's id.
    pub agent: String,
}

/// The formation: `kind = "lattice"`; `kind = "shape"` with a `template`
/// table of id → `[x, y, z]`; or `kind = "pair" | "triangle" | "square" |
/// "pentagon"` with side `d` and the vertex `ids` in order.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum FormationSpec {
    /// Uniform lattice at `gains.d`.
    #[default]
    Lattice,
    /// Explicit template.
    Shape {
        /// id → point.
        template: BTreeMap<String, Triple>,
    },
    /// Two agents.
    Pair {
        /// Side (m).
        d: f64,
        /// Ids in vertex order.
        ids: Vec<String>,
    },
    /// Equilateral triangle.
    Triangle {
        /// Side (m).
        d: f64,
        /// Ids in vertex order.
        ids: Vec<String>,
    },
    /// Square (diagonals √2·d).
    Square {
        /// Side (m).
        d: f64,
        /// Ids in vertex order.
        ids: Vec<String>,
    },
    /// Regular pentagon.
    Pentagon {
        /// Side (m).
        d: f64,
        /// Ids in vertex order.
        ids: Vec<String>,
    },
}

/// Controller state carried from the previous step.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Previous world velocity setpoint (m/s).
    #[serde(default)]
    pub velocity_setpoint: Triple,
    /// Integral `∫ e_i dt`.
    #[serde(default)]
    pub integral: Triple,
}

/// Why a snapshot could not be explained. Each message names the file or
/// the snapshot field.
#[derive(Debug, thiserror::Error)]
pub enum ExplainError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The path.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// Neither `.toml` nor `.json`.
    #[error("{path}: unknown snapshot format, the extension must be .toml or .json")]
    Extension {
        /// The path.
        path: String,
    },
    /// TOML syntax or a field of the wrong type / unknown.
    #[error("invalid TOML snapshot: {0}")]
    Toml(#[from] toml::de::Error),
    /// JSON syntax or a field of the wrong type / unknown.
    #[error("invalid JSON snapshot: {0}")]
    Json(#[from] serde_json::Error),
    /// The gains do not resolve.
    #[error("snapshot field gains.{0}")]
    Gains(ParamError),
    /// A field the controller refuses (NaN, bad obstacle, bad formation...).
    #[error("snapshot rejected: {0}")]
    Law(LawError),
}

/// Snapshot file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `.toml`.
    Toml,
    /// `.json`.
    Json,
}

/// Parses a snapshot from text.
pub fn parse_snapshot(text: &str, format: Format) -> Result<Snapshot, ExplainError> {
    Ok(match format {
        Format::Toml => toml::from_str(text)?,
        Format::Json => serde_json::from_str(text)?,
    })
}

/// Reads a snapshot, choosing the format by extension.
pub fn load_snapshot(path: &Path) -> Result<Snapshot, ExplainError> {
    let shown = path.display().to_string();
    let format = match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("toml") => Format::Toml,
        Some(e) if e.eq_ignore_ascii_case("json") => Format::Json,
        _ => return Err(ExplainError::Extension { path: shown }),
    };
    let text = std::fs::read_to_string(path).map_err(|source| ExplainError::Read {
        path: shown,
        source,
    })?;
    parse_snapshot(&text, format)
}

/// The library values a snapshot stands for.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The controller, with the snapshot's state.
    pub controller: Controller,
    /// Neighbours.
    pub neighbours: Vec<Neighbour>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Goal.
    pub goal: Option<Goal>,
    /// Orientation reference.
    pub orientation: Option<OrientationRef>,
    /// The snapshot's neighbours as the safety filter's robots (their
    /// states taken as fresh).
    pub others: Vec<crate::safety::Other>,
}

impl Prepared {
    /// The step input these values make for `snapshot`'s agent.
    pub fn input<'a>(&'a self, snapshot: &'a Snapshot) -> StepInput<'a> {
        StepInput {
            id: &snapshot.agent.id,
            q: vec3(&snapshot.agent.q),
            p: vec3(&snapshot.agent.p),
            yaw_rad: snapshot.agent.yaw_rad,
            neighbours: &self.neighbours,
            obstacles: &self.obstacles,
            goal: self.goal.as_ref(),
            orientation: self.orientation.as_ref(),
            safety: crate::safety::SafetyView {
                others: &self.others,
                obstacles: None,
                obstacle_velocities: &[],
            },
        }
    }
}

/// Names the agent's own fields as the snapshot does (`q` → `agent.q`).
fn snapshot_field(err: LawError) -> LawError {
    match err {
        LawError::NonFinite { field } if matches!(field.as_str(), "q" | "p" | "yaw_rad") => {
            LawError::NonFinite {
                field: format!("agent.{field}"),
            }
        }
        other => other,
    }
}

/// Turns a snapshot into a controller and the step's inputs.
pub fn prepare(snapshot: &Snapshot) -> Result<Prepared, ExplainError> {
    let gains = snapshot.gains.resolve().map_err(ExplainError::Gains)?;
    let formation = match &snapshot.formation {
        FormationSpec::Lattice => Ok(Formation::Lattice),
        FormationSpec::Shape { template } => {
            Formation::shape(template.iter().map(|(k, v)| (k.clone(), vec3(v))).collect())
        }
        FormationSpec::Pair { d, ids } => Formation::pair(*d, ids),
        FormationSpec::Triangle { d, ids } => Formation::triangle(*d, ids),
        FormationSpec::Square { d, ids } => Formation::square(*d, ids),
        FormationSpec::Pentagon { d, ids } => Formation::pentagon(*d, ids),
    }
    .map_err(ExplainError::Law)?;
    let limits = snapshot.limits.limits();
    let state = ControllerState {
        law: LawState {
            integral: vec3(&snapshot.state.integral),
        },
        velocity_setpoint: vec3(&snapshot.state.velocity_setpoint),
    };
    let controller =
        Controller::new(snapshot.agent.kind, gains, formation, limits).with_state(state);
    let others = snapshot
        .neighbours
        .iter()
        .map(|n| crate::safety::Other {
            q: vec3(&n.q),
            p: vec3(&n.p),
            age_s: 0.0,
            lost: false,
        })
        .collect();
    Ok(Prepared {
        controller,
        others,
        neighbours: snapshot
            .neighbours
            .iter()
            .map(|n| Neighbour {
                id: n.id.as_str().into(),
                q: vec3(&n.q),
                p: vec3(&n.p),
            })
            .collect(),
        obstacles: snapshot
            .obstacles
            .iter()
            .map(|o| match o {
                ObstacleSpec::Sphere { centre, radius } => Obstacle::Sphere {
                    centre: vec3(centre),
                    radius: *radius,
                },
                ObstacleSpec::Wall { point, normal } => Obstacle::Wall {
                    point: vec3(point),
                    normal: vec3(normal),
                },
            })
            .collect(),
        goal: snapshot.goal.as_ref().map(|g| Goal {
            q_r: vec3(&g.q_r),
            p_r: vec3(&g.p_r),
        }),
        orientation: snapshot.orientation.as_ref().map(|o| OrientationRef {
            reference_rad: o.reference_rad,
            agent: o.agent.clone(),
        }),
    })
}
