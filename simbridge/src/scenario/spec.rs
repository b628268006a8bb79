//! The validated parts of a scenario, one type per table: what
//! `validate` builds from the raw TOML and every runner reads.

use super::*;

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
    /// `[battery]`: the starting battery fraction (UAVs; `None` without
    /// `[battery]`, and for UGVs).
    pub battery: Option<f64>,
}

/// `[battery]`, validated.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BatterySpec {
    /// Seconds of flight from full to empty.
    pub uav_endurance_s: f64,
    /// The low fraction (also `[flight] low_battery`).
    pub low_fraction: f64,
}

/// What a `[[mission]]` entry does.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "command", rename_all = "lowercase")]
pub enum MissionAction {
    /// A flight order (takeoff, land, hold, resume).
    Flight {
        /// The order.
        #[serde(skip)]
        order: flockmesh_schemas::FlightOrder,
        /// Its name.
        name: &'static str,
        /// takeoff: the height (m).
        #[serde(skip_serializing_if = "Option::is_none")]
        height_m: Option<f64>,
        /// The robots, sorted (empty: the fleet).
        ids: Vec<String>,
        /// takeoff: even when not ready.
        force: bool,
    },
    /// A new goal.
    Goal {
        /// Position (m).
        q: [f64; 3],
        /// Flocking velocity (m/s).
        p: [f64; 3],
    },
    /// Emergency stop.
    Estop,
    /// Release the stop.
    Clear,
}

/// One validated `[[mission]]` entry.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MissionSpec {
    /// When (s), as written.
    pub at_s: f64,
    /// The tick it takes effect at (first tick at or after `at_s`).
    pub tick: u64,
    /// What it does.
    #[serde(flatten)]
    pub action: MissionAction,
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
    /// The closest pair of one kind over the run ≥ this (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub same_kind_distance_min_m: Option<f64>,
    /// UAVs not down at the end ≤ this.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uavs_not_landed_final_max: Option<f64>,
}
