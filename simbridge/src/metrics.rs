//! What "it works" means, computed from an in-memory [`Run`] (DESIGN §7),
//! and the scenario's `[expect]` block evaluated into named checks.
//!
//! Pure: a run and its scenario in, numbers out. Every metric uses the
//! **true** states (not what the agents measured), so noise shows up as the
//! error it causes rather than hiding it.
//!
//! Definitions (all distances in metres, `d_ij` the desired distance of the
//! formation: `d` for a lattice, `‖s_i − s_j‖` for a shape):
//!
//! - **Formation error** at a tick: over the UAV pairs `{i, j}` (unordered)
//!   with `‖q_j − q_i‖ < r` (`gains.uav.r`), the values
//!   `|‖q_j − q_i‖ − d_ij|`; their mean and max. `None` when no pair is
//!   within range. "Final" = the last tick.
//! - **Deviation energy** (thesis eq. 3.5, with Olfati-Saber's pairwise
//!   potential `ψ(z) = z²`): `E(q) = 1/(|E(q)|+1) Σ_i Σ_{j∈N_i} (‖q_j − q_i‖
//!   − d_ij)²`, where the edge set `E(q)` holds ordered pairs `(i, j)`,
//!   `i ≠ j`, within `r` (eq. 3.2), so each unordered pair counts twice in
//!   both the sum and `|E(q)|`. 0 with no edge.
//! - **Centroid-to-goal error**: `‖q̄ − q_r‖` and `‖p̄ − p_r‖` with `q̄`, `p̄`
//!   the mean UAV position and velocity and `(q_r, p_r)` the goal in force.
//!   **Settling time**: the time of the first tick after which the error
//!   stays within the band ([`GOAL_SETTLING_BAND_M`],
//!   [`GOAL_VELOCITY_SETTLING_BAND_M_S`]) until the end; `None` if the last
//!   tick is outside it; 0 if it never left.
//! - **Orientation error**: `wrap(δ_ref − δ_c)` in degrees, in (−180, 180],
//!   with `δ_c` the angle about z of the vector from the centroid of all
//!   UAVs to the orientation agent.
//! - **Obstacle distance**: for every UAV and obstacle, the minimum over the
//!   run of the distance to the obstacle's surface (`‖q − c‖ − R` for a
//!   sphere at its position at that tick, `|(q − y)·n|` for a wall); the
//!   **clearance** is that minus `gains.uav.d_obs`.
//! - **Minimum inter-agent distance**: over every pair of agents (UAVs and
//!   UGVs, 3D) and every tick.
//! - **UGV-to-cluster distance**: the horizontal distance from the UGV to the
//!   centroid of its cluster's members (the thesis works in the plane); its
//!   error `|distance − d_ugv|`, and the angle error `wrap(δ_ugv − angle of
//!   centre → UGV)`. Final values, and the mean error over the second half
//!   of the run (ticks with a non-empty cluster).
//! - **Cluster reconfigurations**: clustering updates whose `reconfigured`
//!   flag is set, excluding the first (which always is); per minute of
//!   simulated time.

use serde::Serialize;

use crate::grid::SpatialGrid;
use crate::record::{Run, TickRecord};
use crate::scenario::{AgentKind, ExpectSpec, Scenario, Vec3};

/// Band of the centroid-to-goal position settling time (m).
pub const GOAL_SETTLING_BAND_M: f64 = 0.05;

/// Band of the centroid-to-goal velocity settling time (m/s).
pub const GOAL_VELOCITY_SETTLING_BAND_M_S: f64 = 0.05;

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
    /// The `[expect]` checks, in the order of the contract.
    pub checks: Vec<Check>,
    /// Whether every check passed (true with no checks).
    pub all_checks_passed: bool,
    /// Per-tick values.
    #[serde(skip)]
    pub series: Series,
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

/// Wraps an angle in degrees into (−180, 180].
pub fn wrap_deg(a: f64) -> f64 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    if w <= -180.0 {
        w + 360.0
    } else {
        w
    }
}

/// Formation error statistics of one tick: `(pairs, mean, max, E(q))`.
pub fn formation_at(
    scenario: &Scenario,
    ids: &[&str],
    positions: &[Vec3],
) -> (usize, Option<f64>, Option<f64>, f64) {
    let r = scenario.gains_uav().r;
    let grid = SpatialGrid::build(r, positions);
    let (mut pairs, mut sum, mut max, mut sum_sq) = (0usize, 0.0, 0.0f64, 0.0);
    for i in 0..positions.len() {
        for j in grid.neighbours_within(positions, i, r) {
            if j <= i {
                continue;
            }
            let dist = (positions[j] - positions[i]).norm();
            let dev = dist - scenario.desired_distance(ids[i], ids[j]);
            pairs += 1;
            sum += dev.abs();
            max = max.max(dev.abs());
            sum_sq += dev * dev;
        }
    }
    // Ordered pairs: each unordered pair twice in the sum and in |E(q)|.
    let energy = 2.0 * sum_sq / (2.0 * pairs as f64 + 1.0);
    if pairs == 0 {
        (0, None, None, energy)
    } else {
        (pairs, Some(sum / pairs as f64), Some(max), energy)
    }
}

/// Minimum distance between any two of `positions` and the pair, using a
/// grid of radius `hint` first and all pairs when nothing is that close.
fn min_pair(positions: &[Vec3], hint: f64) -> Option<(f64, usize, usize)> {
    fn consider(best: &mut Option<(f64, usize, usize)>, positions: &[Vec3], i: usize, j: usize) {
        let d = (positions[j] - positions[i]).norm();
        if best.is_none_or(|(b, _, _)| d < b) {
            *best = Some((d, i, j));
        }
    }
    let mut best = None;
    let grid = SpatialGrid::build(hint, positions);
    for i in 0..positions.len() {
        for j in grid.neighbours_within(positions, i, hint) {
            if j > i {
                consider(&mut best, positions, i, j);
            }
        }
    }
    if best.is_none() {
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                consider(&mut best, positions, i, j);
            }
        }
    }
    best
}

/// Settling time: the time of the first tick after which every value is
/// `≤ band` until the end (`t[0]` if all are; `None` if the last is not).
/// A missing value counts as outside the band.
pub fn settling_time(t: &[f64], values: &[Option<f64>], band: f64) -> Option<f64> {
    let last_out = values.iter().rposition(|v| v.is_none_or(|x| x > band));
    match last_out {
        None => t.first().copied(),
        Some(k) => t.get(k + 1).copied(),
    }
}

fn centroid(points: impl Iterator<Item = Vec3>) -> Option<Vec3> {
    let mut n = 0usize;
    let sum = points.fold(Vec3::zeros(), |acc, p| {
        n += 1;
        acc + p
    });
    (n > 0).then(|| sum / n as f64)
}

/// Computes every metric of `run` and evaluates `scenario.expect()`.
pub fn compute(scenario: &Scenario, run: &Run) -> Metrics {
    let uavs: Vec<usize> = (0..run.agents.len())
        .filter(|&i| run.agents[i].kind == AgentKind::Uav)
        .collect();
    let ugvs: Vec<usize> = (0..run.agents.len())
        .filter(|&i| run.agents[i].kind == AgentKind::Ugv)
        .collect();
    let uav_ids: Vec<&str> = uavs.iter().map(|&i| run.agents[i].id.as_str()).collect();
    let d_obs = scenario.gains_uav().d_obs;
    let orientation_agent = scenario
        .orientation()
        .and_then(|o| run.agent_index(&o.agent));

    let mut series = Series {
        ugv_cluster_distance_m: vec![Vec::with_capacity(run.ticks.len()); ugvs.len()],
        ..Series::default()
    };
    let mut ugv_angle_final: Vec<Option<f64>> = vec![None; ugvs.len()];
    // Per (UAV, obstacle): (min distance, time).
    let n_obs = scenario.obstacles().len();
    let mut obstacle_min: Vec<(f64, f64)> = vec![(f64::INFINITY, 0.0); uavs.len() * n_obs];
    let mut closest: Option<(f64, usize, usize, f64)> = None;
    let ugvs_all: Vec<usize> = (0..run.agents.len())
        .filter(|&i| run.agents[i].kind == AgentKind::Ugv)
        .collect();
    let mut safety = SafetyMetrics {
        enabled: [
            scenario.safety(AgentKind::Uav).enabled,
            scenario.safety(AgentKind::Ugv).enabled,
        ],
        ..SafetyMetrics::default()
    };
    let mut closest_kind: [Option<(f64, usize, usize, f64)>; 2] = [None, None];
    let mut formation_final = (0, None, None, 0.0);
    let mut energy_max = 0.0f64;
    let mut cluster_updates = 0u64;
    let mut reconfigurations = 0u64;

    for rec in &run.ticks {
        series.t.push(rec.t);
        let uav_q: Vec<Vec3> = uavs.iter().map(|&i| rec.agents[i].q).collect();

        let f = formation_at(scenario, &uav_ids, &uav_q);
        series.formation_error_mean_m.push(f.1);
        series.formation_error_max_m.push(f.2);
        series.deviation_energy.push(f.3);
        energy_max = energy_max.max(f.3);
        formation_final = f;

        let q_bar = centroid(uav_q.iter().copied());
        let p_bar = centroid(uavs.iter().map(|&i| rec.agents[i].p));
        let (eq, ep) = match (rec.goal, q_bar, p_bar) {
            (Some(g), Some(q), Some(p)) => (Some((q - g.q).norm()), Some((p - g.p).norm())),
            _ => (None, None),
        };
        series.goal_error_m.push(eq);
        series.goal_velocity_error_m_s.push(ep);

        let orientation_error = match (scenario.orientation(), orientation_agent, q_bar) {
            (Some(o), Some(a), Some(c)) => {
                let v = rec.agents[a].q - c;
                let delta_c = v.y.atan2(v.x).to_degrees();
                Some(wrap_deg(o.reference_deg - delta_c))
            }
            _ => None,
        };
        series.orientation_error_deg.push(orientation_error);

        for (u, q) in uav_q.iter().enumerate() {
            for (k, geometry) in rec.obstacles.iter().enumerate() {
                let d = geometry.surface_distance(q);
                let slot = &mut obstacle_min[u * n_obs + k];
                if d < slot.0 {
                    *slot = (d, rec.t);
                }
            }
        }

        let all_q: Vec<Vec3> = rec.agents.iter().map(|a| a.q).collect();
        let pair = min_pair(&all_q, scenario.gains_uav().d.max(1e-3));
        series.min_inter_agent_distance_m.push(pair.map(|p| p.0));
        if let Some((d, i, j)) = pair {
            if closest.is_none_or(|(b, ..)| d < b) {
                closest = Some((d, i, j, rec.t));
            }
        }

        let mut any_active = false;
        for (i, a) in rec.agents.iter().enumerate() {
            let c = a.safe.norm();
            if c > 0.0 {
                any_active = true;
                safety.agent_ticks_active += 1;
            }
            if a.infeasible {
                safety.infeasible_ticks += 1;
            }
            if c > safety.largest_correction_m_s {
                safety.largest_correction_m_s = c;
                safety.largest_correction_agent = Some(run.agents[i].id.clone());
                safety.largest_correction_t_s = Some(rec.t);
            }
        }
        safety.ticks_active += u64::from(any_active);
        for (slot, members) in closest_kind.iter_mut().zip([&uavs, &ugvs_all]) {
            let q: Vec<Vec3> = members.iter().map(|&i| rec.agents[i].q).collect();
            if let Some((d, a, b)) = min_pair(&q, scenario.gains_uav().d.max(1e-3)) {
                if slot.is_none_or(|(best, ..)| d < best) {
                    *slot = Some((d, members[a], members[b], rec.t));
                }
            }
        }

        ugv_metrics_at(scenario, rec, &ugvs, &mut series, &mut ugv_angle_final);

        if let Some(update) = rec.cluster_update {
            cluster_updates += 1;
            if update.reconfigured && !update.first {
                reconfigurations += 1;
            }
        }
    }

    let ticks = run.ticks.len() as u64;
    let simulated_s = scenario.time_of(ticks);

    let formation = (uavs.len() >= 2 && !run.ticks.is_empty()).then(|| FormationMetrics {
        r_m: scenario.gains_uav().r,
        pairs_final: formation_final.0,
        error_final_mean_m: formation_final.1,
        error_final_max_m: formation_final.2,
        deviation_energy_final: formation_final.3,
        deviation_energy_max: energy_max,
    });

    let goal = match (
        series.goal_error_m.last().copied().flatten(),
        series.goal_velocity_error_m_s.last().copied().flatten(),
    ) {
        (Some(error_final_m), Some(velocity_error_final_m_s)) => Some(GoalMetrics {
            error_final_m,
            velocity_error_final_m_s,
            settling_band_m: GOAL_SETTLING_BAND_M,
            settling_time_s: settling_time(&series.t, &series.goal_error_m, GOAL_SETTLING_BAND_M),
            velocity_settling_band_m_s: GOAL_VELOCITY_SETTLING_BAND_M_S,
            velocity_settling_time_s: settling_time(
                &series.t,
                &series.goal_velocity_error_m_s,
                GOAL_VELOCITY_SETTLING_BAND_M_S,
            ),
        }),
        _ => None,
    };

    let orientation = match (
        scenario.orientation(),
        series.orientation_error_deg.last().copied().flatten(),
    ) {
        (Some(o), Some(e)) => Some(OrientationMetrics {
            agent: o.agent.clone(),
            reference_deg: o.reference_deg,
            error_final_deg: e,
            error_final_abs_deg: e.abs(),
        }),
        _ => None,
    };

    let obstacles = (n_obs > 0 && !uavs.is_empty() && !run.ticks.is_empty()).then(|| {
        let mut pairs = Vec::with_capacity(obstacle_min.len());
        for (u, &agent) in uavs.iter().enumerate() {
            for (k, o) in scenario.obstacles().iter().enumerate() {
                let (d, t_s) = obstacle_min[u * n_obs + k];
                pairs.push(ObstacleDistance {
                    agent: run.agents[agent].id.clone(),
                    obstacle: o.id.clone(),
                    min_distance_m: d,
                    clearance_m: d - d_obs,
                    t_s,
                });
            }
        }
        let clearance_min_m = pairs
            .iter()
            .map(|p| p.clearance_m)
            .fold(f64::INFINITY, f64::min);
        ObstacleMetrics {
            d_obs_m: d_obs,
            clearance_min_m,
            pairs,
        }
    });

    let pair_of = |(d, i, j, t_s): (f64, usize, usize, f64)| InterAgentMetrics {
        min_distance_m: d,
        pair: [run.agents[i].id.clone(), run.agents[j].id.clone()],
        t_s,
    };
    let inter_agent = closest.map(pair_of);
    safety.closest_uav_pair = closest_kind[0].map(pair_of);
    safety.closest_ugv_pair = closest_kind[1].map(pair_of);

    let half = run.ticks.len() / 2;
    let ugv_metrics: Vec<UgvMetrics> = ugvs
        .iter()
        .enumerate()
        .map(|(n, &agent)| {
            let d_ugv = scenario.ugv().map_or(f64::NAN, |u| u.d_ugv);
            let distances = &series.ugv_cluster_distance_m[n];
            let final_distance_m = distances.last().copied().flatten();
            let late: Vec<f64> = distances[half..]
                .iter()
                .flatten()
                .map(|d| (d - d_ugv).abs())
                .collect();
            UgvMetrics {
                ugv: run.agents[agent].id.clone(),
                d_ugv_m: d_ugv,
                final_distance_m,
                final_error_m: final_distance_m.map(|d| (d - d_ugv).abs()),
                final_angle_error_deg: ugv_angle_final[n],
                mean_error_second_half_m: (!late.is_empty())
                    .then(|| late.iter().sum::<f64>() / late.len() as f64),
            }
        })
        .collect();

    let clusters = (!ugvs.is_empty()).then(|| ClusterMetrics {
        updates: cluster_updates,
        reconfigurations,
        per_minute: if simulated_s > 0.0 {
            reconfigurations as f64 * 60.0 / simulated_s
        } else {
            0.0
        },
    });

    let mut metrics = Metrics {
        ticks,
        dt_s: run.dt_s,
        simulated_s,
        formation,
        goal,
        orientation,
        obstacles,
        inter_agent,
        ugvs: ugv_metrics,
        clusters,
        safety,
        checks: Vec::new(),
        all_checks_passed: true,
        series,
    };
    metrics.checks = evaluate(scenario.expect(), &metrics);
    metrics.all_checks_passed = metrics.checks.iter().all(|c| c.passed);
    metrics
}

fn ugv_metrics_at(
    scenario: &Scenario,
    rec: &TickRecord,
    ugvs: &[usize],
    series: &mut Series,
    angle_final: &mut [Option<f64>],
) {
    let angle_ref_deg = scenario.ugv().map_or(0.0, |u| u.angle_deg);
    for (n, &agent) in ugvs.iter().enumerate() {
        let cluster = rec.clusters.iter().find(|c| c.ugv == agent);
        let centre = cluster.and_then(|c| centroid(c.members.iter().map(|&m| rec.agents[m].q)));
        let value = centre.map(|c| {
            let v = rec.agents[agent].q - c;
            let horizontal = (v.x * v.x + v.y * v.y).sqrt();
            (
                horizontal,
                wrap_deg(angle_ref_deg - v.y.atan2(v.x).to_degrees()),
            )
        });
        series.ugv_cluster_distance_m[n].push(value.map(|v| v.0));
        angle_final[n] = value.map(|v| v.1);
    }
}

fn check(
    name: &'static str,
    metric: &'static str,
    value: Option<f64>,
    comparison: &'static str,
    bound: f64,
) -> Check {
    let passed = match (value, comparison) {
        (Some(v), "<=") => v <= bound,
        (Some(v), ">=") => v >= bound,
        _ => false,
    };
    Check {
        name,
        metric,
        value,
        comparison,
        bound,
        passed,
    }
}

/// Evaluates `[expect]` against computed metrics; one [`Check`] per bound
/// given, in the contract's order.
pub fn evaluate(expect: &ExpectSpec, m: &Metrics) -> Vec<Check> {
    let mut checks = Vec::new();
    if let Some(bound) = expect.formation_error_final_mean_max_m {
        checks.push(check(
            "formation_error_final_mean_max_m",
            "formation.error_final_mean_m",
            m.formation.as_ref().and_then(|f| f.error_final_mean_m),
            "<=",
            bound,
        ));
    }
    let goal_error = m.goal.as_ref().map(|g| g.error_final_m);
    if let Some(bound) = expect.goal_error_final_max_m {
        checks.push(check(
            "goal_error_final_max_m",
            "goal.error_final_m",
            goal_error,
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.goal_error_final_min_m {
        checks.push(check(
            "goal_error_final_min_m",
            "goal.error_final_m",
            goal_error,
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.orientation_error_final_max_deg {
        checks.push(check(
            "orientation_error_final_max_deg",
            "orientation.error_final_abs_deg",
            m.orientation.as_ref().map(|o| o.error_final_abs_deg),
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.obstacle_clearance_min_m {
        checks.push(check(
            "obstacle_clearance_min_m",
            "obstacles.clearance_min_m",
            m.obstacles.as_ref().map(|o| o.clearance_min_m),
            ">=",
            bound,
        ));
    }
    if let Some(bound) = expect.ugv_cluster_error_final_max_m {
        // The worst UGV; a UGV without a cluster at the end has no value,
        // which fails the check.
        let worst = m
            .ugvs
            .iter()
            .map(|u| u.final_error_m)
            .try_fold(None::<f64>, |acc, e| {
                e.map(|e| Some(acc.map_or(e, |a: f64| a.max(e))))
            })
            .flatten();
        checks.push(check(
            "ugv_cluster_error_final_max_m",
            "max(ugvs[].final_error_m)",
            worst,
            "<=",
            bound,
        ));
    }
    if let Some(bound) = expect.min_inter_agent_distance_min_m {
        checks.push(check(
            "min_inter_agent_distance_min_m",
            "inter_agent.min_distance_m",
            m.inter_agent.as_ref().map(|i| i.min_distance_m),
            ">=",
            bound,
        ));
    }
    checks
}
