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

/// Largest memory (bytes) a run's record may be estimated to need: 2 GB.
///
/// A run keeps its record in memory until the end (the metrics are computed
/// from the whole run, `record.rs`) and streams `trajectory.csv` to disk,
/// both in proportion to ticks x agents. Streaming the record would bound
/// the memory but not the disk, and the metrics need the whole run, so a
/// scenario past this bound is refused at validation, before anything
/// starts, naming `duration_s` (or `--duration`). At 50 Hz the bound is
/// about 16 h for one UAV, 2 h for 10 robots and 8 min for 210; the largest
/// shipped scenario (`scale-200uav-10ugv`, 3000 ticks x 210) needs 0.25 GB.
pub const MAX_RECORD_BYTES: u64 = 2_000_000_000;

/// Memory the record takes per tick and agent (bytes): the peak resident
/// size of `flockmesh-simbridge run --mode pure` grows by 392 bytes per
/// tick with 10 UAVs per agent, 360 with 50 (docs/run-folder.md).
pub const RECORD_BYTES_PER_TICK_AGENT: u64 = 400;

/// Memory the record takes per tick besides its agents (bytes): one UAV's
/// run grows by 693 bytes per tick.
pub const RECORD_BYTES_PER_TICK: u64 = 300;

/// Size of a `trajectory.csv` row (bytes): 505 to 792 on shipped scenarios.
pub const TRAJECTORY_BYTES_PER_TICK_AGENT: u64 = 800;

/// The estimated memory of one tick of a fleet of `agents`'s record.
pub fn record_bytes_per_tick(agents: usize) -> u64 {
    agents as u64 * RECORD_BYTES_PER_TICK_AGENT + RECORD_BYTES_PER_TICK
}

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

mod spec;
pub use spec::*;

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
    flight: flockmesh_agent::flight::FlightParams,
    battery: Option<BatterySpec>,
    mission: Vec<MissionSpec>,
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
        self.ticks = validate::ticks_for(
            &self.origin,
            duration_s,
            self.dt_s,
            "--duration",
            self.agents.len(),
        )?;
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

    /// `[flight]` (with `[battery] low_fraction` as its `low_battery`).
    pub fn flight(&self) -> &flockmesh_agent::flight::FlightParams {
        &self.flight
    }

    /// `[battery]`.
    pub fn battery(&self) -> Option<&BatterySpec> {
        self.battery.as_ref()
    }

    /// `[[mission]]`, in tick order.
    pub fn mission(&self) -> &[MissionSpec] {
        &self.mission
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
