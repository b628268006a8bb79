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

use crate::grid::SpatialGrid;
use crate::record::{Run, TickRecord};
use crate::scenario::{AgentKind, ExpectSpec, Scenario, Vec3};

/// Band of the centroid-to-goal position settling time (m).
pub const GOAL_SETTLING_BAND_M: f64 = 0.05;

/// Band of the centroid-to-goal velocity settling time (m/s).
pub const GOAL_VELOCITY_SETTLING_BAND_M_S: f64 = 0.05;

mod checks;
mod types;

pub use checks::evaluate;
pub use types::*;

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
        drops: drops(run),
        flight: flight(scenario, run),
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

/// The final count of every (receiver, reason, sender) the run's
/// `dropped` events name, in that order.
fn drops(run: &Run) -> Vec<DropMetric> {
    let mut last: std::collections::BTreeMap<
        (String, flockmesh_schemas::DropReason, Option<String>),
        u64,
    > = std::collections::BTreeMap::new();
    for e in &run.events {
        if let crate::record::EventKind::Dropped {
            by,
            reason,
            sender,
            count,
        } = &e.kind
        {
            let n = last
                .entry((by.clone(), *reason, sender.clone()))
                .or_default();
            *n = (*n).max(*count);
        }
    }
    last.into_iter()
        .map(|((by, reason, sender), count)| DropMetric {
            by,
            reason,
            sender,
            count,
        })
        .collect()
}

/// Where each UAV's flight ended (a run with a `[[mission]]` schedule or
/// a phase change): its last phase from the `phase` events, when it
/// landed, and on which UGV's deck (within 0.25 m horizontally of a UGV at
/// that tick, true positions).
fn flight(scenario: &Scenario, run: &Run) -> Option<FlightMetrics> {
    use crate::record::EventKind;
    use flockmesh_schemas::FlightPhase;
    let has_phases = run
        .events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Phase { .. }));
    if scenario.mission().is_empty() && !has_phases {
        return None;
    }
    let ugvs: Vec<usize> = (0..run.agents.len())
        .filter(|&i| run.agents[i].kind == AgentKind::Ugv)
        .collect();
    let mut uavs = Vec::new();
    for (i, a) in run.agents.iter().enumerate() {
        if a.kind != AgentKind::Uav {
            continue;
        }
        let mut phase = None;
        let mut landed: Option<(f64, u64)> = None;
        for e in &run.events {
            if let EventKind::Phase {
                id,
                from,
                phase: to,
            } = &e.kind
            {
                if *id == a.id {
                    phase.get_or_insert(*from);
                    phase = Some(*to);
                    landed = (*to == FlightPhase::Landed).then_some((e.t, e.tick));
                }
            }
        }
        // No change at all: as it started (the first tick's height).
        let phase = phase.unwrap_or_else(|| {
            let z = run.ticks.first().map_or(0.0, |r| r.agents[i].q.z);
            if z <= scenario.flight().ground_z_m {
                FlightPhase::Ground
            } else {
                FlightPhase::Flying
            }
        });
        let on_ugv = landed.and_then(|(_, tick)| {
            let rec = run.ticks.iter().find(|r| r.tick == tick)?;
            let q = rec.agents[i].q;
            ugvs.iter()
                .map(|&u| (u, rec.agents[u].q))
                .find(|(_, g)| ((g.x - q.x).powi(2) + (g.y - q.y).powi(2)).sqrt() < 0.25)
                .map(|(u, _)| run.agents[u].id.clone())
        });
        uavs.push(FlightOutcome {
            id: a.id.clone(),
            final_phase: phase,
            landed_t_s: landed.map(|(t, _)| t),
            on_ugv,
        });
    }
    let all_landed = uavs.iter().all(|u| u.final_phase.is_down());
    Some(FlightMetrics { uavs, all_landed })
}
