//! The scenario after defaults and derivations, as written to
//! `resolved.json`: what a run actually used, so a result can be
//! reproduced or questioned without re-deriving anything.
//!
//! Angles are degrees (`*_deg`) as in the files; gains are under the
//! thesis's names (`gains.uav.c1_alpha`, `d`, `r`, `d_obs`, `r_obs`, ...).
//! The source path is deliberately absent: it differs between invocations
//! and would break byte-identical run folders.

use std::collections::BTreeMap;

use flockmesh_agent::config::UgvCommand;
use flockmesh_agent::law::Gains;
use serde::{Deserialize, Serialize};

use super::arr;
use super::raw::{RawClusterRule, RawFormationKind, RawLimits, RawObstacleKind};
use super::{
    template_points, AgentKind, ClusterRuleSpec, ExpectSpec, ObstacleGeometry, Scenario, ShapeName,
    UavModelKind, UgvModelKind,
};

/// The whole resolved scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedScenario {
    /// Header, timing and seed.
    pub scenario: ResolvedHeader,
    /// Gains per kind (`ugv` only when the fleet has UGVs).
    pub gains: ResolvedGains,
    /// The UAV formation.
    pub formation: ResolvedFormation,
    /// The fleet in id order.
    pub agents: Vec<ResolvedAgent>,
    /// Goal and waypoints.
    pub goal: Option<ResolvedGoal>,
    /// Orientation reference.
    pub orientation: Option<ResolvedOrientation>,
    /// Obstacles in id order.
    pub obstacles: Vec<ResolvedObstacle>,
    /// UAV–UGV coupling.
    pub ugv: Option<ResolvedUgv>,
    /// Measurement noise (`null` = exact).
    pub noise: Option<ResolvedNoise>,
    /// Limits per kind.
    pub limits: ResolvedLimitsByKind,
    /// Plant models.
    pub models: ResolvedModels,
    /// The safety filter per kind.
    pub safety: ResolvedSafety,
    /// The expectations to check.
    pub expect: ExpectSpec,
}

/// `safety`: the filter's settings, per kind (the lag differs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedSafety {
    /// UAVs.
    pub uav: flockmesh_agent::safety::SafetyParams,
    /// UGVs.
    pub ugv: flockmesh_agent::safety::SafetyParams,
}

/// `scenario`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedHeader {
    /// Short id.
    pub name: String,
    /// Free text.
    pub title: String,
    /// What it reproduces.
    pub source: String,
    /// Free text.
    pub notes: String,
    /// Control period (s).
    pub dt_s: f64,
    /// Horizon as given (s).
    pub duration_s: f64,
    /// Ticks simulated.
    pub ticks: u64,
    /// Seed.
    pub seed: u64,
    /// Neighbour state age (ticks).
    pub neighbour_delay_ticks: usize,
    /// Neighbour update loss probability (absent when 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub neighbour_loss: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// `gains`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedGains {
    /// UAV gains.
    pub uav: Gains,
    /// UGV gains (`[gains.ugv]` over `[gains.uav]`), when there are UGVs.
    pub ugv: Option<Gains>,
}

/// `formation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedFormation {
    /// `"lattice"` or `"shape"`.
    pub kind: RawFormationKind,
    /// The named shape, if one was given.
    pub shape: Option<ShapeName>,
    /// Template points per UAV id (shapes only).
    pub points: Option<BTreeMap<String, [f64; 3]>>,
}

/// One agent at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedAgent {
    /// Id.
    pub id: String,
    /// Kind.
    pub kind: AgentKind,
    /// Position (m).
    pub q: [f64; 3],
    /// Velocity (m/s).
    pub p: [f64; 3],
    /// Yaw (degrees).
    pub yaw_deg: f64,
}

/// `goal`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedGoal {
    /// Initial goal position (m).
    pub q: [f64; 3],
    /// Initial flocking velocity (m/s).
    pub p: [f64; 3],
    /// Later goals.
    pub waypoints: Vec<ResolvedGoalWaypoint>,
}

/// One goal waypoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedGoalWaypoint {
    /// Time given (s).
    pub t_s: f64,
    /// Tick from which it applies.
    pub tick: u64,
    /// Position (m).
    pub q: [f64; 3],
    /// Velocity (m/s).
    pub p: [f64; 3],
}

/// `orientation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedOrientation {
    /// δ_ref (degrees).
    pub reference_deg: f64,
    /// Orientation agent.
    pub agent: String,
}

/// One obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedObstacle {
    /// Id.
    pub id: String,
    /// `"sphere"` or `"wall"`.
    pub kind: RawObstacleKind,
    /// Sphere centre at t = 0 (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centre: Option<[f64; 3]>,
    /// Sphere radius (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Wall point (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub point: Option<[f64; 3]>,
    /// Wall unit normal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub normal: Option<[f64; 3]>,
    /// Moving sphere: knots after t = 0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<ResolvedObstacleWaypoint>,
    /// Moving sphere: interpolation between knots.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interpolate: Option<bool>,
}

/// One obstacle knot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedObstacleWaypoint {
    /// Time (s).
    pub t_s: f64,
    /// Tick the knot is reached.
    pub tick: u64,
    /// Centre (m).
    pub centre: [f64; 3],
}

/// `ugv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedUgv {
    /// UGV ↔ cluster distance (m).
    pub d_ugv: f64,
    /// Angle centre → UGV (degrees).
    pub angle_deg: f64,
    /// Peer sphere radius (m).
    pub peer_radius: f64,
    /// `"thesis"` or `"stable"`.
    pub cluster_rule: RawClusterRule,
    /// Clustering period (s).
    pub cluster_period_s: f64,
    /// Clustering period (ticks).
    pub cluster_period_ticks: u64,
    /// k-means iteration cap.
    pub max_iterations: usize,
    /// Stable-rule parameters.
    pub stable: Option<ResolvedStable>,
    /// `"wheel_speeds"` when UGV agents command wheel speeds (absent for
    /// the default, velocity).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command: Option<UgvCommand>,
}

/// `ugv.stable`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedStable {
    /// Restarts.
    pub restarts: usize,
    /// Margin (m).
    pub margin_m: f64,
    /// Hold time (s).
    pub hold_time_s: f64,
}

/// `noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedNoise {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub std_dev: f64,
}

/// `limits`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedLimitsByKind {
    /// UAV limits (`null` = no limit), as an agent config writes them.
    pub uav: RawLimits,
    /// UGV limits.
    pub ugv: RawLimits,
}

/// `models`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedModels {
    /// UAV plant.
    pub uav: UavModelKind,
    /// UGV plant.
    pub ugv: UgvModelKind,
}

impl Scenario {
    /// The serialisable resolved view (`resolved.json`).
    pub fn resolved(&self) -> ResolvedScenario {
        let formation = &self.formation;
        ResolvedScenario {
            scenario: ResolvedHeader {
                name: self.meta.name.clone(),
                title: self.meta.title.clone(),
                source: self.meta.source.clone(),
                notes: self.meta.notes.clone(),
                dt_s: self.dt_s,
                duration_s: self.duration_s,
                ticks: self.ticks,
                seed: self.seed,
                neighbour_delay_ticks: self.neighbour_delay_ticks,
                neighbour_loss: self.neighbour_loss,
            },
            gains: ResolvedGains {
                uav: self.gains_uav.clone(),
                ugv: self.has_ugvs().then(|| self.gains_ugv.clone()),
            },
            formation: ResolvedFormation {
                kind: if template_points(&formation.formation).is_some() {
                    RawFormationKind::Shape
                } else {
                    RawFormationKind::Lattice
                },
                shape: formation.shape,
                points: template_points(&formation.formation)
                    .map(|t| t.iter().map(|(id, s)| (id.clone(), arr(s))).collect()),
            },
            agents: self
                .agents
                .iter()
                .map(|a| ResolvedAgent {
                    id: a.id.clone(),
                    kind: a.kind,
                    q: arr(&a.q),
                    p: arr(&a.p),
                    yaw_deg: a.yaw_deg,
                })
                .collect(),
            goal: self.goal.as_ref().map(|g| ResolvedGoal {
                q: arr(&g.initial.q),
                p: arr(&g.initial.p),
                waypoints: g
                    .waypoints
                    .iter()
                    .map(|w| ResolvedGoalWaypoint {
                        t_s: w.t_s,
                        tick: w.tick,
                        q: arr(&w.goal.q),
                        p: arr(&w.goal.p),
                    })
                    .collect(),
            }),
            orientation: self.orientation.as_ref().map(|o| ResolvedOrientation {
                reference_deg: o.reference_deg,
                agent: o.agent.clone(),
            }),
            obstacles: self
                .obstacles
                .iter()
                .map(|o| {
                    let mut r = ResolvedObstacle {
                        id: o.id.clone(),
                        kind: match o.geometry {
                            ObstacleGeometry::Sphere { .. } => RawObstacleKind::Sphere,
                            ObstacleGeometry::Wall { .. } => RawObstacleKind::Wall,
                        },
                        centre: None,
                        radius: None,
                        point: None,
                        normal: None,
                        waypoints: Vec::new(),
                        interpolate: None,
                    };
                    match o.geometry {
                        ObstacleGeometry::Sphere { centre, radius } => {
                            r.centre = Some(arr(&centre));
                            r.radius = Some(radius);
                        }
                        ObstacleGeometry::Wall { point, normal } => {
                            r.point = Some(arr(&point));
                            r.normal = Some(arr(&normal));
                        }
                    }
                    if let Some(track) = &o.track {
                        r.waypoints = track.knots[1..]
                            .iter()
                            .map(|(t_s, tick, c)| ResolvedObstacleWaypoint {
                                t_s: *t_s,
                                tick: *tick,
                                centre: arr(c),
                            })
                            .collect();
                        r.interpolate = Some(track.interpolate);
                    }
                    r
                })
                .collect(),
            ugv: self.ugv.as_ref().map(|u| ResolvedUgv {
                d_ugv: u.d_ugv,
                angle_deg: u.angle_deg,
                peer_radius: u.peer_radius,
                cluster_rule: match u.rule {
                    ClusterRuleSpec::Thesis => RawClusterRule::Thesis,
                    ClusterRuleSpec::Stable { .. } => RawClusterRule::Stable,
                },
                cluster_period_s: u.cluster_period_s,
                cluster_period_ticks: u.cluster_period_ticks,
                max_iterations: u.max_iterations,
                command: (u.command == UgvCommand::WheelSpeeds).then_some(u.command),
                stable: match u.rule {
                    ClusterRuleSpec::Thesis => None,
                    ClusterRuleSpec::Stable {
                        restarts,
                        margin_m,
                        hold_time_s,
                    } => Some(ResolvedStable {
                        restarts,
                        margin_m,
                        hold_time_s,
                    }),
                },
            }),
            noise: self.noise.map(|n| ResolvedNoise {
                mean: n.mean,
                std_dev: n.std_dev,
            }),
            limits: ResolvedLimitsByKind {
                uav: self.limits_uav.clone(),
                ugv: self.limits_ugv.clone(),
            },
            models: ResolvedModels {
                uav: self.models.uav,
                ugv: self.models.ugv,
            },
            safety: ResolvedSafety {
                uav: self.safety_uav.clone(),
                ugv: self.safety_ugv.clone(),
            },
            expect: self.expect,
        }
    }
}
