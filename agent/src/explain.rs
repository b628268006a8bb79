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

use crate::law::{
    Formation, Gains, GainsConfig, Goal, LawError, LawReport, LawState, Neighbour, NeighbourReport,
    Obstacle, OrientationRef, OrientationReport, ParamError, Vec3,
};
use crate::step::{
    Command, Controller, ControllerState, Geofence, Limits, RobotKind, StepInput, StepOutput,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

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
    pub limits: LimitsSpec,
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

/// Output limits.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Maximum speed (m/s).
    #[serde(default)]
    pub max_speed: Option<f64>,
    /// Maximum acceleration (m/s², UAV).
    #[serde(default)]
    pub max_accel: Option<f64>,
    /// Box `{ min = [..], max = [..] }`.
    #[serde(default)]
    pub geofence: Option<GeofenceSpec>,
}

/// A geofence box.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GeofenceSpec {
    /// Lower corner (m).
    pub min: Triple,
    /// Upper corner (m).
    pub max: Triple,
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
    let limits = Limits {
        max_speed: snapshot.limits.max_speed,
        max_accel: snapshot.limits.max_accel,
        geofence: snapshot.limits.geofence.as_ref().map(|g| Geofence {
            min: vec3(&g.min),
            max: vec3(&g.max),
        }),
    };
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

/// A vector with its norm, for display.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VecView {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// Euclidean norm.
    pub norm: f64,
}

impl From<Vec3> for VecView {
    /// Adding 0.0 turns a negative zero into 0 so reports do not show `-0`.
    fn from(v: Vec3) -> Self {
        VecView {
            x: v.x + 0.0,
            y: v.y + 0.0,
            z: v.z + 0.0,
            norm: v.norm(),
        }
    }
}

/// Each term, the total, and the limited command `u`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TermsView {
    /// Formation gradient.
    pub grad: VecView,
    /// Velocity consensus.
    pub cons: VecView,
    /// Integral.
    pub int: VecView,
    /// Obstacles.
    pub beta: VecView,
    /// Navigation.
    pub gamma: VecView,
    /// Orientation.
    pub delta: VecView,
    /// Sum before limits.
    pub total: VecView,
    /// After limits (UAV: acceleration; UGV: velocity).
    pub u: VecView,
}

/// The gains that shape this step, resolved.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DerivedView {
    /// `r_α = ‖r‖σ`.
    pub r_alpha: f64,
    /// `d_β = ‖d_obs‖σ`.
    pub d_beta: f64,
    /// Gradient gain used (eq. 7.1 when adaptive).
    pub c1_alpha_effective: f64,
}

/// One obstacle in the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ObstacleView {
    /// Index in the snapshot.
    pub index: usize,
    /// `"sphere"` or `"wall"`.
    pub kind: &'static str,
    /// β-agent position.
    pub q_hat: Triple,
    /// β-agent velocity.
    pub p_hat: Triple,
    /// The agent is inside (or on) a sphere.
    pub inside: bool,
    /// `‖q̂ − q_i‖` (m).
    pub distance: f64,
    /// Within `r_obs`.
    pub in_range: bool,
    /// `φ_β`.
    pub phi_beta: f64,
    /// `b_ik`.
    pub b_ik: f64,
}

/// The command in both frames.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CommandView {
    /// World frame (m/s).
    pub world_velocity: VecView,
    /// Body frame (m/s).
    pub body_velocity: VecView,
    /// The safety filter's correction of the world setpoint (m/s): zero
    /// when it did not act (docs/safety.md).
    pub safe: VecView,
    /// The filter found no safe command and braked.
    pub safety_infeasible: bool,
}

/// Everything `explain` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Explanation {
    /// Agent id.
    pub id: String,
    /// Agent kind.
    pub kind: RobotKind,
    /// Step length (s).
    pub dt: f64,
    /// Resolved gains.
    pub gains: Gains,
    /// Derived values.
    pub derived: DerivedView,
    /// The terms.
    pub terms: TermsView,
    /// Neighbours, sorted by id.
    pub neighbours: Vec<NeighbourReport>,
    /// Ids used, in summation order.
    pub neighbours_used: Vec<String>,
    /// Obstacles, in snapshot order.
    pub obstacles: Vec<ObstacleView>,
    /// Orientation term inputs, when a reference is given.
    pub orientation: Option<OrientationReport>,
    /// The product law: the sphere navigation was routed around.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub route: Option<crate::law::route::Route>,
    /// The command.
    pub command: CommandView,
    /// Controller state before the step.
    pub state_before: ControllerState,
    /// Controller state after the step.
    pub state_after: ControllerState,
}

fn triple(v: &Vec3) -> Triple {
    [v.x, v.y, v.z]
}

/// Runs one `Controller::step` on the snapshot and gathers the report.
pub fn explain(snapshot: &Snapshot) -> Result<Explanation, ExplainError> {
    let prepared = prepare(snapshot)?;
    let state_before = prepared.controller.state().clone();
    // The step needs the controller mutably while the input borrows the
    // rest of `prepared`, so it runs on a copy.
    let mut controller = prepared.controller.clone();
    let (out, report): (StepOutput, LawReport) = controller
        .step_with_report(&prepared.input(snapshot), snapshot.dt)
        .map_err(|e| ExplainError::Law(snapshot_field(e)))?;
    let t = out.terms;
    let Command {
        world_velocity,
        body_velocity,
    } = out.command;
    let obstacles = report
        .obstacles
        .iter()
        .map(|o| ObstacleView {
            index: o.index,
            kind: match prepared.obstacles[o.index] {
                Obstacle::Sphere { .. } => "sphere",
                Obstacle::Wall { .. } => "wall",
            },
            q_hat: triple(&o.beta_agent.q_hat),
            p_hat: triple(&o.beta_agent.p_hat),
            inside: o.beta_agent.inside,
            distance: o.distance,
            in_range: o.in_range,
            phi_beta: o.phi_beta,
            b_ik: o.b_ik,
        })
        .collect();
    Ok(Explanation {
        id: snapshot.agent.id.clone(),
        kind: snapshot.agent.kind,
        dt: snapshot.dt,
        gains: controller.gains().clone(),
        derived: DerivedView {
            r_alpha: report.r_alpha,
            d_beta: report.d_beta,
            c1_alpha_effective: report.c1_alpha_effective,
        },
        terms: TermsView {
            grad: t.grad.into(),
            cons: t.cons.into(),
            int: t.int.into(),
            beta: t.beta.into(),
            gamma: t.gamma.into(),
            delta: t.delta.into(),
            total: t.total.into(),
            u: out.u.into(),
        },
        neighbours: report.neighbours,
        neighbours_used: out
            .neighbours_used
            .iter()
            .map(|id| id.to_string())
            .collect(),
        obstacles,
        orientation: report.orientation,
        route: report.route,
        command: CommandView {
            world_velocity: world_velocity.into(),
            body_velocity: body_velocity.into(),
            safe: out.safety.correction.into(),
            safety_infeasible: out.safety.infeasible,
        },
        state_before,
        state_after: controller.state().clone(),
    })
}

/// A number in at most six decimals without trailing zeros (and no "-0").
fn num(x: f64) -> String {
    let s = format!("{:.6}", x + 0.0);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |x| format!("{:.4}", x + 0.0))
}

/// Adds 0.0 so that a negative zero prints as 0.
fn z(x: f64) -> f64 {
    x + 0.0
}

/// The human-readable table `explain` prints without `--json`.
pub fn render_table(e: &Explanation) -> String {
    let mut s = String::new();
    // Writing to a String cannot fail; the results are ignored on purpose.
    let kind = match e.kind {
        RobotKind::Uav => "uav (double integrator: u is an acceleration, m/s²)",
        RobotKind::Ugv => "ugv (single integrator: u is a velocity, m/s)",
    };
    let _ = writeln!(s, "agent {}  kind {}  dt {} s", e.id, kind, num(e.dt));
    let g = &e.gains;
    let law = match g.law {
        crate::law::Law::Thesis => "thesis",
        crate::law::Law::Flockmesh => "flockmesh",
    };
    let _ = writeln!(s, "\ngains (resolved; law {law})");
    let _ = writeln!(
        s,
        "  c1_alpha {}  c2_alpha {}  c3_alpha {}  c1_beta {}  c2_beta {}",
        num(g.c1_alpha),
        num(g.c2_alpha),
        num(g.c3_alpha),
        num(g.c1_beta),
        num(g.c2_beta)
    );
    let _ = writeln!(
        s,
        "  c1_gamma {}  c2_gamma {}  c1_delta {}  navigation {:?}  adaptive_decay {}",
        num(g.c1_gamma),
        num(g.c2_gamma),
        num(g.c1_delta),
        g.navigation,
        opt(g.adaptive_decay)
    );
    let _ = writeln!(
        s,
        "  a {}  b {}  epsilon {}  h_alpha {}  h_beta {}",
        num(g.a),
        num(g.b),
        num(g.epsilon),
        num(g.h_alpha),
        num(g.h_beta)
    );
    let _ = writeln!(
        s,
        "  d {}  k {}  r {}  ratio {}  d_obs {}  r_obs {}",
        num(g.d),
        num(g.k),
        num(g.r),
        num(g.ratio),
        num(g.d_obs),
        num(g.r_obs)
    );
    let _ = writeln!(
        s,
        "  r_alpha {:.6}  d_beta {:.6}  c1_alpha_effective {:.6}",
        e.derived.r_alpha, e.derived.d_beta, e.derived.c1_alpha_effective
    );

    let _ = writeln!(s, "\nterms");
    let _ = writeln!(
        s,
        "  {:<7} {:>11} {:>11} {:>11} {:>11}",
        "term", "x", "y", "z", "norm"
    );
    let t = &e.terms;
    for (name, v) in [
        ("grad", &t.grad),
        ("cons", &t.cons),
        ("int", &t.int),
        ("beta", &t.beta),
        ("gamma", &t.gamma),
        ("delta", &t.delta),
        ("total", &t.total),
        ("u", &t.u),
    ] {
        let _ = writeln!(
            s,
            "  {:<7} {:>11.6} {:>11.6} {:>11.6} {:>11.6}",
            name,
            z(v.x),
            z(v.y),
            z(v.z),
            v.norm
        );
    }

    let _ = writeln!(
        s,
        "\nneighbours (sorted by id; used = within r = {})",
        num(g.r)
    );
    // The product law's pair force f(s) and consensus weight w_ij sit in
    // the thesis's φ_α and a_ij columns.
    let (force, weight) = match g.law {
        crate::law::Law::Thesis => ("phi_alpha", "a_ij"),
        crate::law::Law::Flockmesh => ("pair_f", "w_ij"),
    };
    let _ = writeln!(
        s,
        "  {:<12} {:>9} {:>9} {:>10} {:>9} status",
        "id", "dist", "d_ij", force, weight
    );
    for n in &e.neighbours {
        let status = match (n.status, n.skeleton_edge) {
            (crate::law::NeighbourStatus::Used, Some(true)) => "used (skeleton edge)",
            (crate::law::NeighbourStatus::Used, Some(false)) => "used (no edge: repels only)",
            (crate::law::NeighbourStatus::Used, None) => "used",
            (crate::law::NeighbourStatus::OutOfRange, _) => "out of range",
            (crate::law::NeighbourStatus::IsSelf, _) => "self (skipped)",
        };
        let _ = writeln!(
            s,
            "  {:<12} {:>9.4} {:>9} {:>10.5} {:>9.5} {}",
            n.id,
            n.distance,
            opt(n.desired_distance),
            z(n.phi_alpha),
            z(n.a_ij),
            status
        );
    }
    if e.neighbours.is_empty() {
        let _ = writeln!(s, "  (none)");
    }

    let _ = writeln!(
        s,
        "\nobstacles (in range = beta-agent within r_obs = {})",
        num(g.r_obs)
    );
    let _ = writeln!(
        s,
        "  {:<3} {:<7} {:>27} {:>9} {:>9} {:>9} range",
        "#", "kind", "beta-agent q_hat", "dist", "phi_beta", "b_ik"
    );
    for o in &e.obstacles {
        let q = format!(
            "({:.3}, {:.3}, {:.3})",
            z(o.q_hat[0]),
            z(o.q_hat[1]),
            z(o.q_hat[2])
        );
        let range = match (o.in_range, o.inside) {
            (true, true) => "in (inside!)",
            (true, false) => "in",
            (false, _) => "out",
        };
        let _ = writeln!(
            s,
            "  {:<3} {:<7} {:>27} {:>9.4} {:>9.5} {:>9.5} {}",
            o.index,
            o.kind,
            q,
            o.distance,
            z(o.phi_beta),
            z(o.b_ik),
            range
        );
    }
    if e.obstacles.is_empty() {
        let _ = writeln!(s, "  (none)");
    }

    if let Some(o) = &e.orientation {
        let _ = writeln!(s, "\norientation");
        let _ = writeln!(
            s,
            "  centroid ({:.4}, {:.4}, {:.4})  agent visible {}  delta_c {} rad  error {} rad",
            z(o.centroid.x),
            z(o.centroid.y),
            z(o.centroid.z),
            o.agent_visible,
            opt(o.delta_c_rad),
            opt(o.error_rad)
        );
    }

    if let Some(r) = &e.route {
        let _ = writeln!(
            s,
            "\nnavigation routed around obstacle {} via ({:.4}, {:.4}, {:.4})",
            r.obstacle,
            z(r.waypoint.x),
            z(r.waypoint.y),
            z(r.waypoint.z)
        );
    }

    let c = &e.command;
    let _ = writeln!(s, "\ncommand (velocity setpoint, m/s)");
    for (name, v) in [
        ("world", &c.world_velocity),
        ("body", &c.body_velocity),
        ("safe", &c.safe),
    ] {
        let _ = writeln!(
            s,
            "  {:<7} {:>11.6} {:>11.6} {:>11.6} {:>11.6}",
            name,
            z(v.x),
            z(v.y),
            z(v.z),
            v.norm
        );
    }
    let i = &e.state_after.law.integral;
    let _ = writeln!(
        s,
        "\nstate after: integral ({:.6}, {:.6}, {:.6})",
        z(i.x),
        z(i.y),
        z(i.z)
    );
    s
}
