//! The agent configuration files the launcher writes, one per robot
//! (`<run>/agents/<id>.toml`, the `flockmesh-agent run FILE` format of the
//! mesh contract).
//!
//! Every gain is written explicitly, resolved from the scenario (derived
//! damping gains, ranges), so the agent computes with exactly the numbers
//! the pure runner uses: a float printed by `toml` round-trips bit for bit.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use flockmesh_agent::law::{Gains, GainsConfig};
use serde::Serialize;

use crate::scenario::arr;
use crate::scenario::{template_points, AgentKind, AgentSpec, Scenario};

/// How the agent is clocked (`timing`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// One control step per `SimClock` tick.
    Lockstep,
    /// Its own timer at `rate_hz`.
    Realtime,
}

/// Agent runtime timeouts written into every file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AgentTimeouts {
    /// `lockstep_timeout_s`.
    pub lockstep_timeout_s: f64,
    /// `staleness_s`.
    pub staleness_s: f64,
    /// `gone_after_s`.
    pub gone_after_s: f64,
    /// `hold_after_s`.
    pub hold_after_s: f64,
    /// `stop_after_s`.
    pub stop_after_s: f64,
    /// `coordinator.start_after_s` (realtime: let liveliness settle first).
    pub start_after_s: f64,
}

impl Default for AgentTimeouts {
    fn default() -> Self {
        AgentTimeouts {
            lockstep_timeout_s: 5.0,
            staleness_s: 0.5,
            gone_after_s: 2.0,
            hold_after_s: 0.5,
            stop_after_s: 2.0,
            start_after_s: 0.5,
        }
    }
}

#[derive(Serialize)]
struct AgentFile {
    id: String,
    kind: &'static str,
    fleet: String,
    rate_hz: f64,
    driver: &'static str,
    timing: &'static str,
    neighbour_delay_ticks: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pose_cell_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    receive_delay_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    receive_loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    receive_loss_seed: Option<u64>,
    lockstep_timeout_s: f64,
    staleness_s: f64,
    gone_after_s: f64,
    hold_after_s: f64,
    stop_after_s: f64,
    gains: GainsConfig,
    formation: FormationFile,
    limits: LimitsFile,
    #[serde(skip_serializing_if = "Option::is_none")]
    ugv: Option<UgvFile>,
    #[serde(skip_serializing_if = "Option::is_none")]
    coordinator: Option<CoordinatorFile>,
    safety: flockmesh_agent::safety::SafetyConfig,
}

/// `[coordinator]`: every UGV stands for election and, as leader, clusters
/// exactly as the pure runner does (same rule, period and seed).
#[derive(Serialize)]
struct CoordinatorFile {
    candidate: bool,
    period_s: f64,
    start_after_s: f64,
    clustering: flockmesh_coordinator::clustering::ClusterConfig,
}

#[derive(Serialize)]
struct FormationFile {
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    points: Option<BTreeMap<String, [f64; 3]>>,
}

#[derive(Serialize)]
struct LimitsFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    max_speed: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_accel: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    geofence: Option<GeofenceFile>,
}

#[derive(Serialize)]
struct GeofenceFile {
    min: [f64; 3],
    max: [f64; 3],
}

#[derive(Serialize)]
struct UgvFile {
    d_ugv: f64,
    angle_deg: f64,
    peer_radius: f64,
    command: flockmesh_agent::config::UgvCommand,
}

/// Every field of `gains` as an explicit config value.
pub fn explicit_gains(g: &Gains) -> GainsConfig {
    GainsConfig {
        law: Some(g.law),
        c1_alpha: Some(g.c1_alpha),
        c2_alpha: Some(g.c2_alpha),
        c3_alpha: Some(g.c3_alpha),
        c1_beta: Some(g.c1_beta),
        c2_beta: Some(g.c2_beta),
        c1_gamma: Some(g.c1_gamma),
        c2_gamma: Some(g.c2_gamma),
        c1_delta: Some(g.c1_delta),
        a: Some(g.a),
        b: Some(g.b),
        epsilon: Some(g.epsilon),
        h_alpha: Some(g.h_alpha),
        h_beta: Some(g.h_beta),
        d: Some(g.d),
        k: Some(g.k),
        r: Some(g.r),
        ratio: Some(g.ratio),
        d_obs: Some(g.d_obs),
        r_obs: Some(g.r_obs),
        navigation: Some(g.navigation),
        adaptive_decay: g.adaptive_decay,
    }
}

/// The TOML text of `agent`'s config file.
pub fn render(
    scenario: &Scenario,
    agent: &AgentSpec,
    fleet: &str,
    timing: Timing,
    timeouts: &AgentTimeouts,
    pose_cell_m: Option<f64>,
) -> Result<String, toml::ser::Error> {
    let formation = &scenario.formation().formation;
    let formation = match template_points(formation) {
        Some(points) => FormationFile {
            kind: "shape",
            points: Some(points.iter().map(|(k, v)| (k.clone(), arr(v))).collect()),
        },
        None => FormationFile {
            kind: "lattice",
            points: None,
        },
    };
    let limits = scenario.limits(agent.kind);
    let file = AgentFile {
        id: agent.id.clone(),
        kind: match agent.kind {
            AgentKind::Uav => "uav",
            AgentKind::Ugv => "ugv",
        },
        fleet: fleet.to_string(),
        rate_hz: 1.0 / scenario.dt_s(),
        driver: "sim",
        timing: match timing {
            Timing::Lockstep => "lockstep",
            Timing::Realtime => "realtime",
        },
        // The scenario's neighbour delay: in ticks for lockstep agents, as
        // their receive delay (the same time) for realtime ones.
        neighbour_delay_ticks: match timing {
            Timing::Lockstep => scenario.neighbour_delay_ticks(),
            Timing::Realtime => 0,
        },
        pose_cell_m,
        receive_delay_ms: match timing {
            Timing::Realtime if scenario.neighbour_delay_ticks() > 0 => {
                Some(scenario.neighbour_delay_ticks() as f64 * scenario.dt_s() * 1000.0)
            }
            _ => None,
        },
        receive_loss: (scenario.neighbour_loss() > 0.0).then(|| scenario.neighbour_loss()),
        receive_loss_seed: (scenario.neighbour_loss() > 0.0).then(|| scenario.seed()),
        lockstep_timeout_s: timeouts.lockstep_timeout_s,
        staleness_s: timeouts.staleness_s,
        gone_after_s: timeouts.gone_after_s,
        hold_after_s: timeouts.hold_after_s,
        stop_after_s: timeouts.stop_after_s,
        gains: explicit_gains(scenario.gains(agent.kind)),
        formation,
        limits: LimitsFile {
            max_speed: limits.max_speed,
            max_accel: limits.max_accel,
            geofence: limits.geofence.map(|(min, max)| GeofenceFile {
                min: arr(&min),
                max: arr(&max),
            }),
        },
        ugv: match (agent.kind, scenario.ugv()) {
            (AgentKind::Ugv, Some(u)) => Some(UgvFile {
                d_ugv: u.d_ugv,
                angle_deg: u.angle_deg,
                peer_radius: u.peer_radius,
                command: u.command,
            }),
            _ => None,
        },
        coordinator: match (
            agent.kind,
            scenario.ugv(),
            crate::runner::cluster_config(scenario),
        ) {
            (AgentKind::Ugv, Some(u), Some(clustering)) => Some(CoordinatorFile {
                candidate: true,
                period_s: u.cluster_period_s,
                start_after_s: timeouts.start_after_s,
                clustering,
            }),
            _ => None,
        },
        safety: scenario.safety(agent.kind).to_config(),
    };
    toml::to_string(&file)
}

/// Writes `<dir>/<id>.toml` for every agent; returns the paths in id order.
pub fn write_all(
    dir: &Path,
    scenario: &Scenario,
    fleet: &str,
    timing: Timing,
    timeouts: &AgentTimeouts,
    pose_cell_m: Option<f64>,
) -> anyhow::Result<Vec<(String, PathBuf)>> {
    use anyhow::Context as _;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut out = Vec::new();
    for agent in scenario.agents() {
        let text = render(scenario, agent, fleet, timing, timeouts, pose_cell_m)
            .with_context(|| format!("agent {}: cannot write its config", agent.id))?;
        let path = dir.join(format!("{}.toml", agent.id));
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        out.push((agent.id.clone(), path));
    }
    Ok(out)
}
