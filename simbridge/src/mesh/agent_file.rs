//! The agent configuration files the launcher writes, one per robot
//! (`<run>/agents/<id>.toml`, the `flockmesh-agent run FILE` format of the
//! mesh contract).
//!
//! The file is the agent's own config type ([`RawAgentConfig`]),
//! serialised: one definition of the format, so what the launcher writes
//! is what `flockmesh-agent` reads. Every gain is written explicitly,
//! resolved from the scenario (derived damping gains, ranges), so the agent
//! computes with exactly the numbers the pure runner uses: a float printed
//! by `toml` round-trips bit for bit.

use std::path::{Path, PathBuf};

use flockmesh_agent::config::{DriverKind, RawAgentConfig, RawCoordinator, RawFormation, RawUgv};
use flockmesh_agent::law::{Gains, GainsConfig};

pub use flockmesh_agent::config::Timing;

use crate::scenario::arr;
use crate::scenario::{template_points, AgentKind, AgentSpec, Scenario};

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
        Some(points) => RawFormation {
            kind: Some("shape".into()),
            points: Some(points.iter().map(|(k, v)| (k.clone(), arr(v))).collect()),
        },
        None => RawFormation {
            kind: Some("lattice".into()),
            points: None,
        },
    };
    let limits = scenario.limits(agent.kind);
    let file = RawAgentConfig {
        id: Some(agent.id.clone()),
        kind: Some(agent.kind),
        fleet: Some(fleet.to_string()),
        rate_hz: Some(1.0 / scenario.dt_s()),
        driver: Some(DriverKind::Sim),
        timing: Some(timing),
        // The scenario's neighbour delay: in ticks for lockstep agents, as
        // their receive delay (the same time) for realtime ones.
        neighbour_delay_ticks: Some(match timing {
            Timing::Lockstep => scenario.neighbour_delay_ticks() as u64,
            Timing::Realtime => 0,
        }),
        pose_cell_m,
        receive_delay_ms: match timing {
            Timing::Realtime if scenario.neighbour_delay_ticks() > 0 => {
                Some(scenario.neighbour_delay_ticks() as f64 * scenario.dt_s() * 1000.0)
            }
            _ => None,
        },
        receive_jitter_ms: None,
        receive_loss: (scenario.neighbour_loss() > 0.0).then(|| scenario.neighbour_loss()),
        receive_loss_seed: (scenario.neighbour_loss() > 0.0).then(|| scenario.seed()),
        lockstep_timeout_s: Some(timeouts.lockstep_timeout_s),
        staleness_s: Some(timeouts.staleness_s),
        gone_after_s: Some(timeouts.gone_after_s),
        hold_after_s: Some(timeouts.hold_after_s),
        stop_after_s: Some(timeouts.stop_after_s),
        gains: explicit_gains(scenario.gains(agent.kind)),
        formation,
        limits: limits.clone(),
        ugv: match (agent.kind, scenario.ugv()) {
            (AgentKind::Ugv, Some(u)) => Some(RawUgv {
                d_ugv: u.d_ugv,
                angle_deg: u.angle_deg,
                peer_radius: u.peer_radius,
                command: u.command,
                omni: None,
            }),
            _ => None,
        },
        coordinator: match (
            agent.kind,
            scenario.ugv(),
            crate::runner::cluster_config(scenario),
        ) {
            (AgentKind::Ugv, Some(u), Some(clustering)) => Some(RawCoordinator {
                candidate: Some(true),
                period_s: Some(u.cluster_period_s),
                start_after_s: Some(timeouts.start_after_s),
                clustering: Some(clustering),
            }),
            _ => None,
        },
        safety: scenario.safety(agent.kind).to_config(),
        flight: scenario.flight().clone(),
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
