//! The metrics of a run as `metrics.json` holds them, and the per-tick
//! series (`series.csv`).

use serde::Serialize;

/// Every metric of a run (`metrics.json`; the time series are kept in
/// memory only, see [`Series`]).
#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    /// Ticks simulated.
    pub ticks: u64,
    /// Control period (s).
    pub dt_s: f64,
    /// Simulated time `ticks · dt_s` (s).
    pub simulated_s: f64,
    /// Formation error and deviation energy (≥ 2 UAVs).
    pub formation: Option<FormationMetrics>,
    /// Centroid-to-goal error (a goal and ≥ 1 UAV).
    pub goal: Option<GoalMetrics>,
    /// Orientation error (an `[orientation]`).
    pub orientation: Option<OrientationMetrics>,
    /// Obstacle distances (obstacles and ≥ 1 UAV).
    pub obstacles: Option<ObstacleMetrics>,
    /// Minimum inter-agent distance (≥ 2 agents).
    pub inter_agent: Option<InterAgentMetrics>,
    /// One per UGV, in id order.
    pub ugvs: Vec<UgvMetrics>,
    /// Clustering statistics (fleets with UGVs).
    pub clusters: Option<ClusterMetrics>,
    /// What the safety filter did, and the closest pair of each kind.
    pub safety: SafetyMetrics,
    /// Samples the receivers dropped, per receiver, reason and claimed
    /// sender: the final counts of the run's `dropped` events. Empty in a
    /// run nobody attacked.
    pub drops: Vec<DropMetric>,
    /// Where each UAV's flight ended (runs with flight phases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight: Option<FlightMetrics>,
    /// The `[expect]` checks, in the order of the contract.
    pub checks: Vec<Check>,
    /// Whether every check passed (true with no checks).
    pub all_checks_passed: bool,
    /// Per-tick values.
    #[serde(skip)]
    pub series: Series,
}

/// Where the UAVs' flights ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightMetrics {
    /// One per UAV, in id order.
    pub uavs: Vec<FlightOutcome>,
    /// Every UAV is on the ground or landed at the end.
    pub all_landed: bool,
}

/// One UAV's flight.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlightOutcome {
    /// The UAV.
    pub id: String,
    /// Its phase at the end of the run.
    pub final_phase: flockmesh_schemas::FlightPhase,
    /// When it last landed (s), if it did.
    pub landed_t_s: Option<f64>,
    /// The UGV whose deck it landed on, if any.
    pub on_ugv: Option<String>,
}

/// What one receiver dropped of one reason and claimed sender.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct DropMetric {
    /// The receiver (an agent id, or `simbridge`).
    pub by: String,
    /// Why.
    pub reason: flockmesh_schemas::DropReason,
    /// The sender the samples claimed (`null`: none, or past the bound).
    pub sender: Option<String>,
    /// How many over the run.
    pub count: u64,
}

/// Formation metrics.
#[derive(Clone, Debug, Serialize)]
pub struct FormationMetrics {
    /// Interaction range used to select pairs (m).
    pub r_m: f64,
    /// UAV pairs within range at the last tick.
    pub pairs_final: usize,
    /// Mean `|‖q_j−q_i‖ − d_ij|` at the last tick (m).
    pub error_final_mean_m: Option<f64>,
    /// Max of the same (m).
    pub error_final_max_m: Option<f64>,
    /// `E(q)` at the last tick (m²).
    pub deviation_energy_final: f64,
    /// Largest `E(q)` over the run (m²).
    pub deviation_energy_max: f64,
}

/// Centroid-to-goal metrics.
#[derive(Clone, Debug, Serialize)]
pub struct GoalMetrics {
    /// `‖q̄ − q_r‖` at the last tick (m).
    pub error_final_m: f64,
    /// `‖p̄ − p_r‖` at the last tick (m/s).
    pub velocity_error_final_m_s: f64,
    /// Position settling band (m).
    pub settling_band_m: f64,
    /// Position settling time (s).
    pub settling_time_s: Option<f64>,
    /// Velocity settling band (m/s).
    pub velocity_settling_band_m_s: f64,
    /// Velocity settling time (s).
    pub velocity_settling_time_s: Option<f64>,
}

/// Orientation metrics.
#[derive(Clone, Debug, Serialize)]
pub struct OrientationMetrics {
    /// The orientation agent.
    pub agent: String,
    /// δ_ref (degrees).
    pub reference_deg: f64,
    /// Signed error at the last tick (degrees).
    pub error_final_deg: f64,
    /// Its magnitude (degrees).
    pub error_final_abs_deg: f64,
}

/// Obstacle metrics.
#[derive(Clone, Debug, Serialize)]
pub struct ObstacleMetrics {
    /// `gains.uav.d_obs` (m).
    pub d_obs_m: f64,
    /// Smallest clearance over every UAV and obstacle (m).
    pub clearance_min_m: f64,
    /// Per UAV and obstacle, UAVs in id order then obstacles in id order.
    pub pairs: Vec<ObstacleDistance>,
}

/// One UAV's closest approach to one obstacle.
#[derive(Clone, Debug, Serialize)]
pub struct ObstacleDistance {
    /// UAV id.
    pub agent: String,
    /// Obstacle id.
    pub obstacle: String,
    /// Minimum distance to the surface (m).
    pub min_distance_m: f64,
    /// `min_distance_m − d_obs` (m).
    pub clearance_m: f64,
    /// When it happened (s).
    pub t_s: f64,
}

/// The safety filter over the run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SafetyMetrics {
    /// Whether the filter was on (UAVs, UGVs).
    pub enabled: [bool; 2],
    /// Ticks in which the filter changed some robot's command.
    pub ticks_active: u64,
    /// Agent-ticks in which it did.
    pub agent_ticks_active: u64,
    /// The largest correction ‖v_safe − v_nominal‖ (m/s), with who and when.
    pub largest_correction_m_s: f64,
    /// The agent of the largest correction.
    pub largest_correction_agent: Option<String>,
    /// When (s).
    pub largest_correction_t_s: Option<f64>,
    /// Agent-ticks in which no command met every constraint (braked).
    pub infeasible_ticks: u64,
    /// Closest pair of UAVs (true centres).
    pub closest_uav_pair: Option<InterAgentMetrics>,
    /// Closest pair of UGVs.
    pub closest_ugv_pair: Option<InterAgentMetrics>,
}

/// Closest approach between two agents.
#[derive(Clone, Debug, Serialize)]
pub struct InterAgentMetrics {
    /// The distance (m).
    pub min_distance_m: f64,
    /// The pair, ids in order.
    pub pair: [String; 2],
    /// When (s).
    pub t_s: f64,
}

/// One UGV's tracking of its cluster.
#[derive(Clone, Debug, Serialize)]
pub struct UgvMetrics {
    /// UGV id.
    pub ugv: String,
    /// Desired distance (m).
    pub d_ugv_m: f64,
    /// Horizontal distance to the cluster centre at the last tick (m).
    pub final_distance_m: Option<f64>,
    /// `|final_distance − d_ugv|` (m).
    pub final_error_m: Option<f64>,
    /// Angle error at the last tick (degrees).
    pub final_angle_error_deg: Option<f64>,
    /// Mean `|distance − d_ugv|` over the second half of the run (m).
    pub mean_error_second_half_m: Option<f64>,
}

/// Clustering statistics.
#[derive(Clone, Debug, Serialize)]
pub struct ClusterMetrics {
    /// Clustering updates run.
    pub updates: u64,
    /// Reconfigurations after the first update.
    pub reconfigurations: u64,
    /// Reconfigurations per minute of simulated time.
    pub per_minute: f64,
}

/// One `[expect]` bound checked against its metric.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// The `[expect]` key, e.g. `goal_error_final_max_m`.
    pub name: &'static str,
    /// Where the value comes from in `metrics.json`.
    pub metric: &'static str,
    /// The measured value (`null` when it does not exist, e.g. no pair in
    /// range: the check then fails).
    pub value: Option<f64>,
    /// `"<="` or `">="`.
    pub comparison: &'static str,
    /// The bound from the file.
    pub bound: f64,
    /// Whether `value comparison bound` holds.
    pub passed: bool,
}

/// Per-tick values, index = tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Time (s).
    pub t: Vec<f64>,
    /// Mean formation error (m).
    pub formation_error_mean_m: Vec<Option<f64>>,
    /// Max formation error (m).
    pub formation_error_max_m: Vec<Option<f64>>,
    /// Deviation energy (m²).
    pub deviation_energy: Vec<f64>,
    /// Centroid-to-goal position error (m).
    pub goal_error_m: Vec<Option<f64>>,
    /// Centroid-to-goal velocity error (m/s).
    pub goal_velocity_error_m_s: Vec<Option<f64>>,
    /// Orientation error (degrees).
    pub orientation_error_deg: Vec<Option<f64>>,
    /// Minimum distance between any two agents (m).
    pub min_inter_agent_distance_m: Vec<Option<f64>>,
    /// Per UGV (id order), horizontal distance to its cluster centre (m).
    pub ugv_cluster_distance_m: Vec<Vec<Option<f64>>>,
}
