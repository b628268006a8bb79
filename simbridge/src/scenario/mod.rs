//! Scenario files: what a run simulates, parsed and validated before
//! anything starts.
//!
//! A scenario is a TOML file (format: `docs/scenarios.md`). Loading is two
//! stages, so a [`Scenario`] can never hold an invalid value:
//!
//! 1. [`raw`]: serde structs mirroring the file with `deny_unknown_fields`,
//!    so a misspelt key is an error with a line number, not a silent default;
//! 2. validation (`validate.rs`): defaults filled, gains resolved by the
//!    agent crate, shapes turned into template points, every number
//!    checked, ids checked and sorted. Errors name the file, the field path
//!    and the value ([`ScenarioError`]).
//!
//! The validated [`Scenario`] is read-only: its fields are private and
//! exposed through accessors; the only changes allowed afterwards are the
//! command-line overrides [`Scenario::with_seed`] and
//! [`Scenario::with_duration`], which re-check what they touch.
//! [`Scenario::resolved`] gives the serialisable view written to
//! `resolved.json`.

mod error;
pub mod law;
pub mod raw;
pub mod resolved;
mod validate;

use std::collections::BTreeMap;
use std::path::Path;

use flockmesh_agent::config::RawLimits;
use flockmesh_agent::law::{Formation, Gains};

pub use error::ScenarioError;
pub use resolved::ResolvedScenario;

/// World-frame 3-vector.
pub type Vec3 = nalgebra::Vector3<f64>;

/// Largest number of ticks a scenario may ask for (`duration_s / dt_s`):
/// 10⁷ ticks is 55 hours at 50 Hz, far beyond any experiment, and keeps a
/// typo such as `dt_s = 0.00002` from starting a run that never ends.
pub const MAX_TICKS: u64 = 10_000_000;

/// Largest fleet a scenario may hold.
pub const MAX_AGENTS: usize = 100_000;

/// Longest UGV id: the UGV's virtual cluster neighbour is called
/// `cluster-<ugv id>` and must itself be a valid id (at most 64 characters).
pub const MAX_UGV_ID_LEN: usize = 64 - VIRTUAL_PREFIX.len();

/// Prefix of the id of a UGV's virtual cluster neighbour.
pub const VIRTUAL_PREFIX: &str = flockmesh_agent::coupling::VIRTUAL_PREFIX;

/// Default control period (s): the thesis's 50 Hz loop.
pub const DEFAULT_DT_S: f64 = 0.02;

/// Default age of neighbour states (ticks): what the mesh imposes.
pub const DEFAULT_NEIGHBOUR_DELAY_TICKS: usize = 1;

/// Whether `s` is a valid agent/obstacle/scenario id: 1 to 64 characters
/// from `A-Z a-z 0-9 _ -` (a Zenoh key chunk without wildcards or `/`).
pub fn is_valid_id(s: &str) -> bool {
    (1..=64).contains(&s.len())
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

/// Whether `s` is a valid scenario name: like an id, and dots are allowed
/// too (thesis section numbers, `6.1.4.1`) except in first place, so the
/// run folder `runs/<name>-<seed>` is never hidden, `.` or `..`.
pub fn is_valid_name(s: &str) -> bool {
    (1..=64).contains(&s.len())
        && !s.starts_with('.')
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
}

/// The id of `ugv`'s virtual cluster neighbour.
pub fn virtual_neighbour_id(ugv: &str) -> String {
    format!("{VIRTUAL_PREFIX}{ugv}")
}

/// A vector as the `[x, y, z]` of the files and the wire.
pub fn arr(v: &Vec3) -> [f64; 3] {
    (*v).into()
}

/// A robot's kind: the wire's own type (`uav` / `ugv` in the files).
pub use flockmesh_schemas::RobotKind as AgentKind;

/// `[scenario]`'s descriptive fields.
#[derive(Clone, Debug, PartialEq)]
pub struct Meta {
    /// Short name ([`is_valid_name`]), used in the run folder name.
    pub name: String,
    /// Free text.
    pub title: String,
    /// What the scenario reproduces.
    pub source: String,
    /// Free text.
    pub notes: String,
}

/// One robot of the fleet at t = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSpec {
    /// Valid, unique id.
    pub id: String,
    /// UAV or UGV.
    pub kind: AgentKind,
    /// Initial position (m).
    pub q: Vec3,
    /// Initial velocity (m/s).
    pub p: Vec3,
    /// Initial yaw (rad).
    pub yaw_rad: f64,
    /// Initial yaw as written (degrees).
    pub yaw_deg: f64,
}

/// The UAV formation.
#[derive(Clone, Debug, PartialEq)]
pub struct FormationSpec {
    /// The named shape the template came from, if any.
    pub shape: Option<ShapeName>,
    /// Lattice, or the resolved template (one point per UAV).
    pub formation: Formation,
}

/// A named formation shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeName {
    /// Two points.
    Pair,
    /// Equilateral triangle.
    Triangle,
    /// Square (diagonals √2·d).
    Square,
    /// Regular pentagon.
    Pentagon,
    /// Regular polygon with one vertex per UAV.
    Polygon,
}

/// A goal position and flocking velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalPoint {
    /// q_r (m).
    pub q: Vec3,
    /// p_r (m/s).
    pub p: Vec3,
}

/// A later goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalWaypoint {
    /// Time given in the file (s).
    pub t_s: f64,
    /// First tick whose time `tick·dt_s` is at or after `t_s`.
    pub tick: u64,
    /// The goal from then on.
    pub goal: GoalPoint,
}

/// `[goal]`: the initial goal and its waypoints (ticks strictly increasing).
#[derive(Clone, Debug, PartialEq)]
pub struct GoalSpec {
    /// Goal from t = 0.
    pub initial: GoalPoint,
    /// Later goals, ordered by time.
    pub waypoints: Vec<GoalWaypoint>,
}

impl GoalSpec {
    /// The goal in force at `tick`, and which waypoint it is (`None` =
    /// the initial goal).
    pub fn at_tick(&self, tick: u64) -> (Option<usize>, GoalPoint) {
        let mut active = (None, self.initial);
        for (i, w) in self.waypoints.iter().enumerate() {
            if w.tick <= tick {
                active = (Some(i), w.goal);
            } else {
                break;
            }
        }
        active
    }
}

/// `[orientation]`.
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationSpec {
    /// δ_ref (rad).
    pub reference_rad: f64,
    /// δ_ref as written (degrees).
    pub reference_deg: f64,
    /// The orientation agent (a UAV of the fleet).
    pub agent: String,
}

/// An obstacle's shape at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObstacleGeometry {
    /// Sphere of `centre` and `radius > 0`.
    Sphere {
        /// Centre (m).
        centre: Vec3,
        /// Radius (m).
        radius: f64,
    },
    /// Infinite plane through `point` with unit `normal`.
    Wall {
        /// A point of the plane (m).
        point: Vec3,
        /// Unit normal.
        normal: Vec3,
    },
}

impl ObstacleGeometry {
    /// Distance from `q` to the obstacle's surface (m): `‖q − c‖ − R` for a
    /// sphere (negative inside), `|(q − y)·n|` for a wall.
    pub fn surface_distance(&self, q: &Vec3) -> f64 {
        match self {
            ObstacleGeometry::Sphere { centre, radius } => (q - centre).norm() - radius,
            ObstacleGeometry::Wall { point, normal } => (q - point).dot(normal).abs(),
        }
    }

    /// The agent crate's obstacle.
    pub fn to_law(&self) -> flockmesh_agent::law::Obstacle {
        match *self {
            ObstacleGeometry::Sphere { centre, radius } => {
                flockmesh_agent::law::Obstacle::Sphere { centre, radius }
            }
            ObstacleGeometry::Wall { point, normal } => {
                flockmesh_agent::law::Obstacle::Wall { point, normal }
            }
        }
    }
}

/// How a moving sphere's centre changes between waypoints.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleTrack {
    /// `(t_s, tick, centre)`; the first knot is `(0, 0, centre)` from the
    /// obstacle's own `centre`, then the waypoints, times strictly increasing.
    pub knots: Vec<(f64, u64, Vec3)>,
    /// Linear between knots (true) or a jump at each knot (false).
    pub interpolate: bool,
}

impl ObstacleTrack {
    /// The centre at `tick` (time `t_s = tick·dt_s`), held after the last
    /// knot. Knot boundaries are decided on ticks, so a jump happens exactly
    /// at the tick its `obstacle_moved` event names.
    pub fn centre_at(&self, tick: u64, t_s: f64) -> Vec3 {
        let mut centre = self.knots[0].2;
        for pair in self.knots.windows(2) {
            let (t0, tick0, c0) = pair[0];
            let (t1, tick1, c1) = pair[1];
            if tick >= tick1 {
                centre = c1;
            } else {
                if tick > tick0 && self.interpolate {
                    let s = ((t_s - t0) / (t1 - t0)).clamp(0.0, 1.0);
                    centre = c0 + (c1 - c0) * s;
                } else {
                    centre = c0;
                }
                break;
            }
        }
        centre
    }
}

/// One obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleSpec {
    /// Valid, unique id.
    pub id: String,
    /// The geometry at t = 0.
    pub geometry: ObstacleGeometry,
    /// Waypoints of a moving sphere.
    pub track: Option<ObstacleTrack>,
}

impl ObstacleSpec {
    /// Whether the obstacle moves (has waypoints).
    pub fn is_moving(&self) -> bool {
        self.track.is_some()
    }

    /// The geometry at `tick` (time `t_s`).
    pub fn geometry_at(&self, tick: u64, t_s: f64) -> ObstacleGeometry {
        match (&self.geometry, &self.track) {
            (ObstacleGeometry::Sphere { radius, .. }, Some(track)) => ObstacleGeometry::Sphere {
                centre: track.centre_at(tick, t_s),
                radius: *radius,
            },
            (geometry, _) => *geometry,
        }
    }

    /// `"sphere"` or `"wall"`.
    pub fn kind_str(&self) -> &'static str {
        match self.geometry {
            ObstacleGeometry::Sphere { .. } => "sphere",
            ObstacleGeometry::Wall { .. } => "wall",
        }
    }
}

/// The clustering rule and its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ClusterRuleSpec {
    /// Thesis Algorithm 1: switch when `E_c ≤ E_m`.
    Thesis,
    /// Seeded restarts, optimal matching, hysteresis.
    Stable {
        /// k-means++ restarts (≥ 1).
        restarts: usize,
        /// Hysteresis margin (m, ≥ 0).
        margin_m: f64,
        /// Minimum time between switches (s, ≥ 0).
        hold_time_s: f64,
    },
}

/// `[ugv]`: how UGVs follow UAV clusters (DESIGN §4).
#[derive(Clone, Debug, PartialEq)]
pub struct UgvSpec {
    /// Distance UGV ↔ cluster centre (m, > 0).
    pub d_ugv: f64,
    /// Angle of the vector cluster centre → UGV (rad).
    pub angle_rad: f64,
    /// The same as written (degrees).
    pub angle_deg: f64,
    /// Radius of the sphere each other UGV presents (m, ≥ 0).
    pub peer_radius: f64,
    /// Clustering rule.
    pub rule: ClusterRuleSpec,
    /// Clustering period (s), a whole multiple of `dt_s`.
    pub cluster_period_s: f64,
    /// The same in ticks (≥ 1).
    pub cluster_period_ticks: u64,
    /// k-means iteration cap (≥ 1).
    pub max_iterations: usize,
    /// What mesh-run UGV agents send their robot (the pure runner applies
    /// the velocity directly; wheel speeds are its omni-wheel image).
    pub command: flockmesh_agent::config::UgvCommand,
}

/// `[noise]`: Gaussian measurement noise on position and velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseSpec {
    /// Mean (m, m/s).
    pub mean: f64,
    /// Standard deviation (m, m/s, ≥ 0).
    pub std_dev: f64,
}

/// The UAV plant discretisation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UavModelKind {
    /// Exact zero-order hold (default).
    Zoh,
    /// Forward Euler, as the thesis's Matlab simulation.
    Euler,
}

/// The UGV plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UgvModelKind {
    /// One integrator (thesis §4.2.2; default).
    Integrator,
    /// Wheel-level omni base (default geometry) with wheel-speed saturation.
    Omni,
}

/// `[models]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelsSpec {
    /// UAV plant.
    pub uav: UavModelKind,
    /// UGV plant.
    pub ugv: UgvModelKind,
}

/// `[expect]`: bounds the run's metrics should meet (all optional). See
/// `metrics` for each metric's definition.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExpectSpec {
    /// Final mean formation error ≤ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub formation_error_final_mean_max_m: Option<f64>,
    /// Final centroid-to-goal distance ≤ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_error_final_max_m: Option<f64>,
    /// Final centroid-to-goal distance ≥ this (m): "gets stuck" scenarios.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal_error_final_min_m: Option<f64>,
    /// |final orientation error| ≤ this (degrees).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation_error_final_max_deg: Option<f64>,
    /// Min over time of (obstacle surface distance − d_obs) ≥ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub obstacle_clearance_min_m: Option<f64>,
    /// Every UGV's final |‖centre − q_ugv‖ − d_ugv| ≤ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ugv_cluster_error_final_max_m: Option<f64>,
    /// Minimum inter-agent distance over the run ≥ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_inter_agent_distance_min_m: Option<f64>,
}

/// A validated scenario. Agents and obstacles are sorted by id, which is
/// the order every runner iterates in.
#[derive(Clone, Debug)]
pub struct Scenario {
    origin: String,
    meta: Meta,
    dt_s: f64,
    duration_s: f64,
    ticks: u64,
    seed: u64,
    neighbour_delay_ticks: usize,
    neighbour_loss: f64,
    gains_uav: Gains,
    gains_ugv: Gains,
    formation: FormationSpec,
    agents: Vec<AgentSpec>,
    goal: Option<GoalSpec>,
    orientation: Option<OrientationSpec>,
    obstacles: Vec<ObstacleSpec>,
    ugv: Option<UgvSpec>,
    noise: Option<NoiseSpec>,
    limits_uav: RawLimits,
    limits_ugv: RawLimits,
    safety_uav: flockmesh_agent::safety::SafetyParams,
    safety_ugv: flockmesh_agent::safety::SafetyParams,
    models: ModelsSpec,
    expect: ExpectSpec,
    faults: Vec<FaultSpec>,
}

/// What a `[[faults]]` entry does (mesh runs only).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "fault", rename_all = "lowercase")]
pub enum FaultAction {
    /// SIGKILL the agent's process.
    Kill {
        /// The agent.
        agent: String,
    },
    /// Respawn the agent with the same config file.
    Restart {
        /// The agent.
        agent: String,
    },
    /// SIGSTOP the agent's process.
    Pause {
        /// The agent.
        agent: String,
    },
    /// SIGCONT the agent's process.
    Resume {
        /// The agent.
        agent: String,
    },
    /// Publish `count` random-byte samples on a key.
    Garbage {
        /// The agent whose key (`pose`, `cmd`); `None` for `goal`.
        agent: Option<String>,
        /// `pose`, `cmd` or `goal`.
        key: FaultKey,
        /// How many samples.
        count: u32,
    },
    /// Publish an engaged emergency stop.
    Estop,
    /// Publish a released emergency stop.
    Clear,
}

/// The key a garbage fault floods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKey {
    /// `pose/<agent>`.
    Pose,
    /// `robot/<agent>/cmd`.
    Cmd,
    /// `goal`.
    Goal,
}

/// One validated `[[faults]]` entry.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FaultSpec {
    /// When (s), as written.
    pub t_s: f64,
    /// The tick it fires at (first tick at or after `t_s`).
    pub tick: u64,
    /// What it does.
    #[serde(flatten)]
    pub action: FaultAction,
}

impl Scenario {
    /// Reads and validates a scenario file. Errors name `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Read {
            file: file.clone(),
            error,
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates scenario text; `origin` names it in errors
    /// (a path, or e.g. `"<inline>"`).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let raw: raw::RawScenario = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|span| line_column(text, span.start))
                .unwrap_or((0, 0));
            ScenarioError::Syntax {
                file: origin.to_string(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        validate::validate(raw, origin)
    }

    /// The same scenario with another seed (command-line `--seed`).
    #[must_use]
    pub fn with_seed(mut self, seed: u64) -> Scenario {
        self.seed = seed;
        self
    }

    /// The same scenario with another horizon (command-line `--duration`),
    /// checked like `scenario.duration_s`.
    pub fn with_duration(mut self, duration_s: f64) -> Result<Scenario, ScenarioError> {
        self.ticks = validate::ticks_for(&self.origin, duration_s, self.dt_s, "--duration")?;
        self.duration_s = duration_s;
        Ok(self)
    }

    /// The file (or label) the scenario came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }
    /// Name, title, source, notes.
    pub fn meta(&self) -> &Meta {
        &self.meta
    }
    /// `scenario.name`.
    pub fn name(&self) -> &str {
        &self.meta.name
    }
    /// Control period (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }
    /// Horizon as given (s); the run covers `ticks() · dt_s()`.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }
    /// Number of control ticks, `round(duration_s / dt_s)`, at least 1.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }
    /// Time of `tick` (s): `tick · dt_s` rounded to the nanosecond, so
    /// that tick 581 at 50 Hz is `11.62` in every file rather than
    /// `11.620000000000001` (the rounding is far below any time scale of
    /// the law and keeps the files readable).
    pub fn time_of(&self, tick: u64) -> f64 {
        (tick as f64 * self.dt_s * 1e9).round() / 1e9
    }
    /// Seed of every random source.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Age of neighbour states (ticks).
    pub fn neighbour_delay_ticks(&self) -> usize {
        self.neighbour_delay_ticks
    }
    /// Probability that an agent's state update is lost for a tick.
    pub fn neighbour_loss(&self) -> f64 {
        self.neighbour_loss
    }
    /// Resolved UAV gains.
    pub fn gains_uav(&self) -> &Gains {
        &self.gains_uav
    }
    /// Resolved UGV gains (`[gains.ugv]` overlaid on `[gains.uav]`).
    pub fn gains_ugv(&self) -> &Gains {
        &self.gains_ugv
    }
    /// Resolved gains of a kind.
    pub fn gains(&self, kind: AgentKind) -> &Gains {
        match kind {
            AgentKind::Uav => &self.gains_uav,
            AgentKind::Ugv => &self.gains_ugv,
        }
    }
    /// The UAV formation.
    pub fn formation(&self) -> &FormationSpec {
        &self.formation
    }
    /// The fleet, sorted by id.
    pub fn agents(&self) -> &[AgentSpec] {
        &self.agents
    }
    /// `[goal]`.
    pub fn goal(&self) -> Option<&GoalSpec> {
        self.goal.as_ref()
    }
    /// `[orientation]`.
    pub fn orientation(&self) -> Option<&OrientationSpec> {
        self.orientation.as_ref()
    }
    /// Obstacles, sorted by id.
    pub fn obstacles(&self) -> &[ObstacleSpec] {
        &self.obstacles
    }
    /// `[ugv]` (present whenever the fleet has UGVs).
    pub fn ugv(&self) -> Option<&UgvSpec> {
        self.ugv.as_ref()
    }
    /// `[noise]`; `None` = exact measurements.
    pub fn noise(&self) -> Option<&NoiseSpec> {
        self.noise.as_ref()
    }
    /// Limits of a kind (validated; [`RawLimits::limits`] gives the step's).
    pub fn limits(&self, kind: AgentKind) -> &RawLimits {
        match kind {
            AgentKind::Uav => &self.limits_uav,
            AgentKind::Ugv => &self.limits_ugv,
        }
    }

    /// The safety filter's settings for `kind` (`[safety]`).
    pub fn safety(&self, kind: AgentKind) -> &flockmesh_agent::safety::SafetyParams {
        match kind {
            AgentKind::Uav => &self.safety_uav,
            AgentKind::Ugv => &self.safety_ugv,
        }
    }

    /// The same with the filter switched off or on (`--no-safety`, and the
    /// both-ways comparisons of docs/thesis-reproduction.md).
    pub fn with_safety_enabled(mut self, enabled: bool) -> Scenario {
        self.safety_uav.enabled = enabled;
        self.safety_ugv.enabled = enabled;
        self
    }

    /// `[models]`.
    pub fn models(&self) -> &ModelsSpec {
        &self.models
    }
    /// `[[faults]]`, in file order (mesh runs inject them; pure runs
    /// ignore them).
    pub fn faults(&self) -> &[FaultSpec] {
        &self.faults
    }

    /// `[expect]`.
    pub fn expect(&self) -> &ExpectSpec {
        &self.expect
    }
    /// Whether the fleet has UGVs.
    pub fn has_ugvs(&self) -> bool {
        self.agents.iter().any(|a| a.kind == AgentKind::Ugv)
    }
    /// Desired distance between two UAVs of the formation.
    pub fn desired_distance(&self, i: &str, j: &str) -> f64 {
        self.formation
            .formation
            .desired_distance(&self.gains_uav, i, j)
    }
}

/// 1-based line and column of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map(|p| p + 1)
        .unwrap_or(0);
    (line, offset - line_start + 1)
}

/// Template points of the UAV formation, when it is a shape.
pub fn template_points(formation: &Formation) -> Option<&BTreeMap<String, Vec3>> {
    match formation {
        Formation::Shape { template } => Some(template),
        Formation::Lattice => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_and_names() {
        assert!(is_valid_id("uav_1-A"));
        assert!(!is_valid_id(""));
        assert!(!is_valid_id("uav 1"));
        assert!(!is_valid_id("a/b"));
        assert!(!is_valid_id("6.1.5"));
        assert!(!is_valid_id(&"x".repeat(65)));
        assert!(is_valid_name("6.1.4.1"));
        assert!(!is_valid_name(".hidden"));
        assert!(!is_valid_name(".."));
        assert_eq!(MAX_UGV_ID_LEN, 56);
        assert_eq!(virtual_neighbour_id("ugv1"), "cluster-ugv1");
    }

    #[test]
    fn line_and_column_are_one_based() {
        let text = "ab\ncde\nf";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 4), (2, 2));
        assert_eq!(line_column(text, 7), (3, 1));
        assert_eq!(line_column(text, 100), (3, 2));
    }

    fn track(interpolate: bool) -> ObstacleTrack {
        ObstacleTrack {
            knots: vec![
                (0.0, 0, Vec3::new(0.0, 0.0, 0.0)),
                (1.0, 10, Vec3::new(1.0, 0.0, 0.0)),
                (3.0, 30, Vec3::new(1.0, 2.0, 0.0)),
            ],
            interpolate,
        }
    }

    #[test]
    fn interpolated_track_is_piecewise_linear_and_holds_at_the_end() {
        let t = track(true);
        assert_eq!(t.centre_at(0, 0.0), Vec3::zeros());
        assert_eq!(t.centre_at(5, 0.5), Vec3::new(0.5, 0.0, 0.0));
        assert_eq!(t.centre_at(10, 1.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(t.centre_at(20, 2.0), Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(t.centre_at(99, 9.9), Vec3::new(1.0, 2.0, 0.0));
    }

    #[test]
    fn jumping_track_changes_exactly_at_the_knot_ticks() {
        let t = track(false);
        assert_eq!(t.centre_at(9, 0.9), Vec3::zeros());
        assert_eq!(t.centre_at(10, 1.0), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(t.centre_at(29, 2.9), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(t.centre_at(30, 3.0), Vec3::new(1.0, 2.0, 0.0));
    }

    #[test]
    fn goal_in_force_follows_waypoint_ticks() {
        let point = |x: f64| GoalPoint {
            q: Vec3::new(x, 0.0, 0.0),
            p: Vec3::zeros(),
        };
        let g = GoalSpec {
            initial: point(0.0),
            waypoints: vec![
                GoalWaypoint {
                    t_s: 0.1,
                    tick: 5,
                    goal: point(1.0),
                },
                GoalWaypoint {
                    t_s: 0.2,
                    tick: 10,
                    goal: point(2.0),
                },
            ],
        };
        assert_eq!(g.at_tick(4), (None, point(0.0)));
        assert_eq!(g.at_tick(5), (Some(0), point(1.0)));
        assert_eq!(g.at_tick(9), (Some(0), point(1.0)));
        assert_eq!(g.at_tick(10), (Some(1), point(2.0)));
    }

    #[test]
    fn surface_distances() {
        let sphere = ObstacleGeometry::Sphere {
            centre: Vec3::new(1.0, 0.0, 0.0),
            radius: 0.5,
        };
        assert_eq!(sphere.surface_distance(&Vec3::new(3.0, 0.0, 0.0)), 1.5);
        let wall = ObstacleGeometry::Wall {
            point: Vec3::new(0.0, 1.0, 0.0),
            normal: Vec3::new(0.0, 1.0, 0.0),
        };
        assert_eq!(wall.surface_distance(&Vec3::new(5.0, -2.0, 0.0)), 3.0);
    }
}
