//! The scenario file exactly as written: serde structs mirroring the TOML,
//! every table refusing unknown keys.
//!
//! Nothing here is validated beyond what serde's types enforce (a string
//! where a string belongs, a known enum tag); [`super::Scenario`] turns a
//! [`RawScenario`] into a value that cannot hold an invalid field. Keeping
//! the two apart means a typo such as `c1_aplha` or `durationn_s` is an
//! error with a line number rather than a silently ignored default.

use std::collections::BTreeMap;

use flockmesh_agent::law::params::GainsConfig;
use flockmesh_agent::safety::SafetyConfig;
use serde::Deserialize;

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    /// `[scenario]`: name, timing, seed.
    pub scenario: RawHeader,
    /// `[gains.uav]`, `[gains.ugv]`.
    #[serde(default)]
    pub gains: RawGains,
    /// `[formation]`; absent = a uniform lattice.
    pub formation: Option<RawFormation>,
    /// `[[agents]]`.
    #[serde(default)]
    pub agents: Vec<RawAgent>,
    /// `[goal]`; absent = no navigation term.
    pub goal: Option<RawGoal>,
    /// `[orientation]`; absent = no orientation term.
    pub orientation: Option<RawOrientation>,
    /// `[[obstacles]]`.
    #[serde(default)]
    pub obstacles: Vec<RawObstacle>,
    /// `[ugv]`: the UAV–UGV coupling; required when the fleet has UGVs.
    pub ugv: Option<RawUgv>,
    /// `[noise]`; absent = exact measurements.
    pub noise: Option<RawNoise>,
    /// `[limits.uav]`, `[limits.ugv]`.
    #[serde(default)]
    pub limits: RawLimitsByKind,
    /// `[models]`.
    #[serde(default)]
    pub models: RawModels,
    /// `[expect]`: the outcome the scenario claims.
    #[serde(default)]
    pub expect: RawExpect,
    /// `[[faults]]`: faults injected in mesh runs (ignored by pure runs).
    #[serde(default)]
    pub faults: Vec<RawFault>,
    /// `[safety]`: the safety filter (on by default).
    #[serde(default)]
    pub safety: SafetyConfig,
    /// `[flight]`: the flight phases' numbers (every field defaults).
    #[serde(default)]
    pub flight: flockmesh_agent::flight::FlightParams,
    /// `[battery]`: a simulated battery per UAV; absent = no battery.
    pub battery: Option<RawBattery>,
    /// `[[mission]]`: the mission station's schedule.
    #[serde(default)]
    pub mission: Vec<RawMission>,
}

/// `[battery]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBattery {
    /// Seconds of flight from full to empty (motors on).
    pub uav_endurance_s: f64,
    /// Below this fraction a UAV will not take off and a flying one goes
    /// to land on a UGV (it sets `[flight] low_battery`).
    pub low_fraction: Option<f64>,
}

/// One `[[mission]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    /// When (s).
    pub at_s: f64,
    /// `takeoff`, `land`, `hold`, `resume`, `goal`, `estop` or `clear`.
    pub command: RawMissionCommand,
    /// takeoff: the height (m).
    pub height_m: Option<f64>,
    /// goal: the position (m).
    pub q: Option<[f64; 3]>,
    /// goal: the flocking velocity (m/s).
    pub p: Option<[f64; 3]>,
    /// takeoff, land, hold, resume: the robots (absent: the fleet).
    pub ids: Option<Vec<String>>,
    /// takeoff: even when not ready.
    pub force: Option<bool>,
}

/// `mission[].command`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RawMissionCommand {
    /// Take off.
    Takeoff,
    /// Land.
    Land,
    /// Hold.
    Hold,
    /// Resume.
    Resume,
    /// A new goal.
    Goal,
    /// Emergency stop.
    Estop,
    /// Release the stop.
    Clear,
}

/// One `[[faults]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFault {
    /// When (s).
    pub t_s: f64,
    /// What.
    pub kind: RawFaultKind,
    /// Which agent (kill, restart, pause, resume, garbage on its keys).
    pub agent: Option<String>,
    /// garbage: `pose`, `cmd` or `goal`.
    pub key: Option<RawFaultKey>,
    /// garbage: how many samples.
    pub count: Option<i64>,
}

/// `faults[].kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawFaultKind {
    /// SIGKILL the agent process.
    Kill,
    /// Respawn the agent with the same config.
    Restart,
    /// SIGSTOP.
    Pause,
    /// SIGCONT.
    Resume,
    /// Random-byte samples on a key.
    Garbage,
    /// Publish an engaged Estop.
    Estop,
    /// Publish a released Estop.
    Clear,
}

/// `faults[].key`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawFaultKey {
    /// `pose/<agent>`.
    Pose,
    /// `robot/<agent>/cmd`.
    Cmd,
    /// `goal`.
    Goal,
}

/// `[scenario]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHeader {
    /// Short id used for the run folder name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub title: String,
    /// What the scenario reproduces.
    #[serde(default)]
    pub source: String,
    /// Free text, e.g. which values were chosen because the thesis omits them.
    #[serde(default)]
    pub notes: String,
    /// Control period (s).
    pub dt_s: Option<f64>,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Seed of every random source of the run.
    #[serde(default)]
    pub seed: u64,
    /// Age of the neighbour states each agent sees, in ticks (0 to 500;
    /// realtime mesh runs: the agents' receive delay).
    pub neighbour_delay_ticks: Option<i64>,
    /// Probability that one agent's state update is lost for a tick (all
    /// receivers then keep its last delivered state); 0 (default) to < 1.
    /// Realtime mesh runs: each agent's receive loss; refused in lockstep.
    pub neighbour_loss: Option<f64>,
}

/// `[gains]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGains {
    /// `[gains.uav]`.
    #[serde(default)]
    pub uav: GainsConfig,
    /// `[gains.ugv]`, overlaid on `[gains.uav]`.
    #[serde(default)]
    pub ugv: GainsConfig,
}

/// `[formation]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFormation {
    /// `"lattice"` or `"shape"`.
    pub kind: RawFormationKind,
    /// A named shape (with `kind = "shape"`).
    pub shape: Option<RawShapeName>,
    /// Explicit template points per UAV id (with `kind = "shape"`).
    pub points: Option<BTreeMap<String, [f64; 3]>>,
}

/// `formation.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RawFormationKind {
    /// Every neighbour pair at distance `d`.
    Lattice,
    /// Template points; `d_ij = ‖s_i − s_j‖`.
    Shape,
}

/// `formation.shape`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawShapeName {
    /// Two points at `d`.
    Pair,
    /// Equilateral triangle of side `d`.
    Triangle,
    /// Square of side `d` (diagonals `√2·d`).
    Square,
    /// Regular pentagon of side `d`.
    Pentagon,
    /// Regular polygon of side `d` with one vertex per UAV.
    Polygon,
}

/// `[[agents]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAgent {
    /// Agent id.
    pub id: String,
    /// `"uav"` or `"ugv"`.
    pub kind: flockmesh_schemas::RobotKind,
    /// Initial position (m).
    pub q: [f64; 3],
    /// Initial velocity (m/s).
    pub p: Option<[f64; 3]>,
    /// Initial yaw (degrees).
    pub yaw_deg: Option<f64>,
    /// `[battery]`: the starting battery fraction (default 1).
    pub battery: Option<f64>,
}

/// `[goal]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGoal {
    /// Goal position (m).
    pub q: [f64; 3],
    /// Flocking velocity (m/s).
    pub p: Option<[f64; 3]>,
    /// Later goals.
    #[serde(default)]
    pub waypoints: Vec<RawGoalWaypoint>,
}

/// `[[goal.waypoints]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGoalWaypoint {
    /// From this time on (s) the waypoint is the goal.
    pub t_s: f64,
    /// Goal position (m).
    pub q: [f64; 3],
    /// Flocking velocity (m/s).
    pub p: Option<[f64; 3]>,
}

/// `[orientation]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOrientation {
    /// Desired angle of the centroid → orientation-agent vector (degrees).
    pub reference_deg: f64,
    /// The orientation agent's id.
    pub agent: String,
}

/// `[[obstacles]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObstacle {
    /// Obstacle id.
    pub id: String,
    /// `"sphere"` or `"wall"`.
    pub kind: RawObstacleKind,
    /// Sphere centre (m).
    pub centre: Option<[f64; 3]>,
    /// Sphere radius (m).
    pub radius: Option<f64>,
    /// A point of the wall plane (m).
    pub point: Option<[f64; 3]>,
    /// The wall normal (normalised on load).
    pub normal: Option<[f64; 3]>,
    /// Moving sphere: later centres.
    #[serde(default)]
    pub waypoints: Vec<RawObstacleWaypoint>,
    /// Interpolate linearly between waypoints (default) or jump.
    pub interpolate: Option<bool>,
}

/// `obstacles[].kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RawObstacleKind {
    /// A sphere (a disc in the plane).
    Sphere,
    /// An infinite plane.
    Wall,
}

/// `[[obstacles.waypoints]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawObstacleWaypoint {
    /// Time the centre is reached (s).
    pub t_s: f64,
    /// Centre at that time (m).
    pub centre: [f64; 3],
}

/// `[ugv]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawUgv {
    /// Distance UGV ↔ cluster centre (m).
    pub d_ugv: f64,
    /// Angle of the vector cluster centre → UGV (degrees).
    pub angle_deg: Option<f64>,
    /// Radius of the sphere other UGVs present as obstacles (m).
    pub peer_radius: Option<f64>,
    /// `"thesis"` or `"stable"`.
    pub cluster_rule: Option<RawClusterRule>,
    /// Clustering period (s).
    pub cluster_period_s: Option<f64>,
    /// k-means iteration cap.
    pub max_iterations: Option<i64>,
    /// `[ugv.stable]`.
    pub stable: Option<RawStable>,
    /// `"velocity"` (default) or `"wheel_speeds"`: what mesh-run UGV
    /// agents send their robot.
    pub command: Option<flockmesh_agent::config::UgvCommand>,
}

/// `ugv.cluster_rule`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RawClusterRule {
    /// The thesis's Algorithm 1.
    Thesis,
    /// Restarts, optimal matching, hysteresis.
    Stable,
}

/// `[ugv.stable]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStable {
    /// Seeded k-means++ restarts.
    pub restarts: Option<i64>,
    /// Hysteresis margin (m).
    pub margin_m: Option<f64>,
    /// Minimum time between switches (s).
    pub hold_time_s: Option<f64>,
}

/// `[noise]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNoise {
    /// Mean (m, m/s).
    pub mean: Option<f64>,
    /// Standard deviation (m, m/s).
    pub std_dev: Option<f64>,
}

/// `[limits]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimitsByKind {
    /// `[limits.uav]`.
    #[serde(default)]
    pub uav: RawLimits,
    /// `[limits.ugv]`.
    #[serde(default)]
    pub ugv: RawLimits,
}

/// `[limits.uav]` / `[limits.ugv]`: the agent config's own table.
pub use flockmesh_agent::config::{RawGeofence, RawLimits};

/// `[models]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawModels {
    /// `"zoh"` or `"euler"`.
    pub uav: Option<RawUavModel>,
    /// `"integrator"` or `"omni"`.
    pub ugv: Option<RawUgvModel>,
}

/// `models.uav`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawUavModel {
    /// Exact zero-order-hold discretisation.
    Zoh,
    /// Forward Euler (the thesis's Matlab model).
    Euler,
}

/// `models.ugv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RawUgvModel {
    /// One integrator (thesis §4.2.2).
    Integrator,
    /// Wheel-level three-wheel omni base.
    Omni,
}

/// `[expect]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExpect {
    /// Upper bound on the final mean inter-agent distance error (m).
    pub formation_error_final_mean_max_m: Option<f64>,
    /// Upper bound on the final centroid-to-goal distance (m).
    pub goal_error_final_max_m: Option<f64>,
    /// Lower bound on the final centroid-to-goal distance (m).
    pub goal_error_final_min_m: Option<f64>,
    /// Upper bound on |final orientation error| (degrees).
    pub orientation_error_final_max_deg: Option<f64>,
    /// Lower bound on min over time of (obstacle surface distance − d_obs) (m).
    pub obstacle_clearance_min_m: Option<f64>,
    /// Upper bound on the final |‖centre − q_ugv‖ − d_ugv| of every UGV (m).
    pub ugv_cluster_error_final_max_m: Option<f64>,
    /// Lower bound on the minimum inter-agent distance over the run (m).
    pub min_inter_agent_distance_min_m: Option<f64>,
    /// Lower bound on the closest pair of one kind (UAV–UAV, UGV–UGV)
    /// over the run (m).
    pub same_kind_distance_min_m: Option<f64>,
    /// Upper bound on the UAVs not down (on the ground or landed) at the
    /// end.
    pub uavs_not_landed_final_max: Option<f64>,
}
