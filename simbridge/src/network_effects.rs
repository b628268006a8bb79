//! How communication delay and loss change the outcome — the thesis's open
//! question (its experiments assumed a fast, lossless link).
//!
//! The study runs a scenario in the pure runner with the neighbour view
//! `neighbour_delay_ticks` old and each agent's update lost for a tick with
//! probability `neighbour_loss` (all receivers then keep its last delivered
//! state, as with a lost broadcast on a shared WiFi channel). This models
//! exactly what the law sees of its neighbours under a given delay and
//! loss, deterministically (seeded), and fast enough to sweep; it does not
//! model the agents' own state path (the robot link), which a field setup
//! keeps local. `flockmesh-simbridge study` and docs/network-effects.md
//! use it.

use crate::metrics::{self, Metrics};
use crate::runner::{simulate, RunError};
use crate::scenario::{Scenario, ScenarioError};

/// One cell of the sweep.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Delay of the neighbour view (ms), a multiple of the scenario's dt.
    pub delay_ms: f64,
    /// Update loss probability.
    pub loss: f64,
    /// The run's metrics.
    pub metrics: Metrics,
}

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A modified scenario did not validate.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A run failed.
    #[error(transparent)]
    Run(#[from] RunError),
    /// The scenario text could not be edited (not TOML).
    #[error("{origin}: {reason}")]
    Edit {
        /// The scenario.
        origin: String,
        /// Why.
        reason: String,
    },
    /// A delay is not a whole number of ticks.
    #[error("delay {delay_ms} ms is not a multiple of dt = {dt_ms} ms")]
    Delay {
        /// The delay asked for.
        delay_ms: f64,
        /// The scenario's tick.
        dt_ms: f64,
    },
}

/// `text` (a scenario file) with its `[scenario]` delay and loss set
/// (edited as TOML, so comments and layout do not matter).
fn with_network(text: &str, delay_ticks: usize, loss: f64) -> Result<String, String> {
    let mut doc: toml::Table = text.parse().map_err(|e| format!("{e}"))?;
    let header = doc
        .get_mut("scenario")
        .and_then(toml::Value::as_table_mut)
        .ok_or("no [scenario] table")?;
    header.insert(
        "neighbour_delay_ticks".into(),
        toml::Value::Integer(delay_ticks as i64),
    );
    header.insert("neighbour_loss".into(), toml::Value::Float(loss));
    toml::to_string(&doc).map_err(|e| format!("{e}"))
}

/// Runs `text` (origin `origin`, for error messages) for every delay and
/// loss, in that order (delays outer).
pub fn sweep(
    text: &str,
    origin: &str,
    delays_ms: &[f64],
    losses: &[f64],
) -> Result<Vec<Cell>, StudyError> {
    let base = Scenario::from_toml_str(text, origin)?;
    let dt_ms = base.dt_s() * 1e3;
    let mut cells = Vec::new();
    for &delay_ms in delays_ms {
        let ticks = delay_ms / dt_ms;
        if (ticks - ticks.round()).abs() > 1e-9 || ticks < 0.0 {
            return Err(StudyError::Delay { delay_ms, dt_ms });
        }
        for &loss in losses {
            let edited = with_network(text, ticks.round() as usize, loss).map_err(|reason| {
                StudyError::Edit {
                    origin: origin.to_string(),
                    reason,
                }
            })?;
            let s = Scenario::from_toml_str(&edited, origin)?;
            let run = simulate(&s)?;
            cells.push(Cell {
                delay_ms,
                loss,
                metrics: metrics::compute(&s, &run),
            });
        }
    }
    Ok(cells)
}

fn mm(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{:.1}", v * 1e3))
}

/// The sweep as a Markdown table: formation error (final mean), goal error
/// (final), minimum inter-agent distance, UGV station error (worst final),
/// and whether the scenario's checks passed.
pub fn table(cells: &[Cell]) -> String {
    let mut s = String::from(
        "| delay (ms) | loss | formation error (mm) | goal error (mm) | min distance (mm) | worst UGV error (mm) | checks |\n|---|---|---|---|---|---|---|\n",
    );
    for c in cells {
        let m = &c.metrics;
        let ugv = m
            .ugvs
            .iter()
            .filter_map(|u| u.final_error_m)
            .fold(None, |acc: Option<f64>, e| {
                Some(acc.map_or(e, |a| a.max(e)))
            });
        s.push_str(&format!(
            "| {:.0} | {:.0} % | {} | {} | {} | {} | {} |\n",
            c.delay_ms,
            c.loss * 100.0,
            mm(m.formation.as_ref().and_then(|f| f.error_final_mean_m)),
            mm(m.goal.as_ref().map(|g| g.error_final_m)),
            mm(m.inter_agent.as_ref().map(|i| i.min_distance_m)),
            mm(ugv),
            if m.all_checks_passed { "pass" } else { "FAIL" },
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_gets_the_network() {
        let t =
            "[scenario]\nname = \"x\"\nneighbour_delay_ticks = 0\n\n[goal]\nq = [0.0, 0.0, 1.0]\n";
        let out: toml::Table = with_network(t, 5, 0.1).unwrap().parse().unwrap();
        assert_eq!(
            out["scenario"]["neighbour_delay_ticks"].as_integer(),
            Some(5)
        );
        assert_eq!(out["scenario"]["neighbour_loss"].as_float(), Some(0.1));
        assert!(out.contains_key("goal"));
        assert!(with_network("not toml [", 1, 0.0).is_err());
    }
}
