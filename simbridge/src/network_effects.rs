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
//!
//! `study --over realtime` runs the same cells over the real mesh
//! instead: one agent process per robot on the wall clock, each holding
//! what other robots say for the delay (its receive-delay stage) and
//! dropping the loss share of it (per receiver), with the scenario's
//! `[[faults]]` injected; the failover column comes from those runs'
//! events ([`failovers`]).

use crate::metrics::{self, Metrics};
use crate::record::{Event, EventKind};
use crate::runner::{simulate, RunError};
use crate::scenario::{Scenario, ScenarioError};

/// Two robots of a kind whose centres come closer than this collide: the
/// safety layer's default separation (a Crazyflie 2.x is 92 mm across its
/// rotors; docs/safety.md).
pub const COLLISION_M: f64 = 0.15;

/// One cell of the sweep.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Delay of the neighbour view (ms), a multiple of the scenario's dt.
    pub delay_ms: f64,
    /// Update loss probability.
    pub loss: f64,
    /// The run's metrics.
    pub metrics: Metrics,
    /// Seconds from each leader fault (kill, pause) to every other live
    /// UGV following another leader; empty for pure runs and fault-free
    /// scenarios.
    pub failovers_s: Vec<f64>,
}

/// What one cell's run gives back.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The run's metrics.
    pub metrics: Metrics,
    /// See [`Cell::failovers_s`].
    pub failovers_s: Vec<f64>,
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
    /// A mesh run failed.
    #[error("{cell}: {reason}")]
    Mesh {
        /// The cell (`delay 20 ms, loss 10 %`).
        cell: String,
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

/// Runs `text` (origin `origin`, for error messages) in the pure runner
/// for every delay and loss, in that order (delays outer).
pub fn sweep(
    text: &str,
    origin: &str,
    delays_ms: &[f64],
    losses: &[f64],
) -> Result<Vec<Cell>, StudyError> {
    sweep_with(text, origin, delays_ms, losses, |s, _| {
        let run = simulate(s)?;
        Ok(Outcome {
            metrics: metrics::compute(s, &run),
            failovers_s: Vec::new(),
        })
    })
}

/// [`sweep`] with another runner: `run` gets each cell's scenario and a
/// label for it (`d20-l10`: 20 ms, 10 %), e.g. for a run folder name.
pub fn sweep_with(
    text: &str,
    origin: &str,
    delays_ms: &[f64],
    losses: &[f64],
    mut run: impl FnMut(&Scenario, &str) -> Result<Outcome, StudyError>,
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
            let label = format!("d{delay_ms:.0}-l{:.0}", loss * 100.0);
            let outcome = run(&s, &label)?;
            cells.push(Cell {
                delay_ms,
                loss,
                metrics: outcome.metrics,
                failovers_s: outcome.failovers_s,
            });
        }
    }
    Ok(cells)
}

fn mm(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{:.1}", v * 1e3))
}

/// The sweep as a Markdown table: formation error (final mean), goal error
/// (final), the closest pair of robots of a kind (UAV–UAV or UGV–UGV) and
/// whether it is a collision (below [`COLLISION_M`]), UGV station error (worst final), the failover
/// times (when any cell has some), and whether the scenario's checks
/// passed.
pub fn table(cells: &[Cell]) -> String {
    let with_failover = cells.iter().any(|c| !c.failovers_s.is_empty());
    let mut s = String::from(
        "| delay (ms) | loss | formation error (mm) | goal error (mm) | closest pair (mm) | collision | worst UGV error (mm) |",
    );
    s.push_str(if with_failover {
        " failover (s) | checks |\n|---|---|---|---|---|---|---|---|---|\n"
    } else {
        " checks |\n|---|---|---|---|---|---|---|---|\n"
    });
    for c in cells {
        let m = &c.metrics;
        let ugv = m
            .ugvs
            .iter()
            .filter_map(|u| u.final_error_m)
            .fold(None, |acc: Option<f64>, e| {
                Some(acc.map_or(e, |a| a.max(e)))
            });
        let min_d = [&m.safety.closest_uav_pair, &m.safety.closest_ugv_pair]
            .into_iter()
            .flatten()
            .map(|p| p.min_distance_m)
            .reduce(f64::min);
        s.push_str(&format!(
            "| {:.0} | {:.0} % | {} | {} | {} | {} | {} |",
            c.delay_ms,
            c.loss * 100.0,
            mm(m.formation.as_ref().and_then(|f| f.error_final_mean_m)),
            mm(m.goal.as_ref().map(|g| g.error_final_m)),
            mm(min_d),
            match min_d {
                Some(d) if d < COLLISION_M => "yes",
                Some(_) => "no",
                None => "–",
            },
            mm(ugv),
        ));
        if with_failover {
            let each: Vec<String> = c.failovers_s.iter().map(|x| format!("{x:.2}")).collect();
            s.push_str(&if each.is_empty() {
                " – |".to_owned()
            } else {
                format!(" {} |", each.join(" / "))
            });
        }
        s.push_str(if m.all_checks_passed {
            " pass |\n"
        } else {
            " FAIL |\n"
        });
    }
    s
}

/// Failover times from a mesh run's events: for every kill or pause of the
/// UGV the others were following, the seconds until every other live UGV
/// (of `ugvs`) follows an assignment from another leader. A fault never
/// recovered from within the run counts as the time left until the run's
/// last event, so a slow failover is not hidden.
pub fn failovers(events: &[Event], ugvs: &[String]) -> Vec<f64> {
    use std::collections::{BTreeMap, BTreeSet};
    let end = events.iter().map(|e| e.t).fold(0.0, f64::max);
    // Who follows which leader, and who is up, as the events replay.
    let apply =
        |e: &Event, follows: &mut BTreeMap<String, String>, down: &mut BTreeSet<String>| match &e
            .kind
        {
            EventKind::UgvAssignment { ugv, leader, .. } => {
                follows.insert(ugv.clone(), leader.clone());
            }
            EventKind::Fault {
                fault,
                agent: Some(a),
                ..
            } => match fault.as_str() {
                "kill" | "pause" => {
                    down.insert(a.clone());
                }
                "restart" | "resume" => {
                    down.remove(a);
                }
                _ => {}
            },
            _ => {}
        };
    let mut follows: BTreeMap<String, String> = BTreeMap::new();
    let mut down: BTreeSet<String> = BTreeSet::new();
    let mut out = Vec::new();
    for (i, e) in events.iter().enumerate() {
        let stopped = match &e.kind {
            EventKind::Fault {
                fault,
                agent: Some(a),
                ..
            } if fault == "kill" || fault == "pause" => Some(a.clone()),
            _ => None,
        };
        let was_leader = stopped
            .as_ref()
            .is_some_and(|a| follows.iter().any(|(u, l)| u != a && l == a));
        apply(e, &mut follows, &mut down);
        let (Some(agent), true) = (stopped, was_leader) else {
            continue;
        };
        let (mut f, mut d) = (follows.clone(), down.clone());
        let mut done = None;
        for later in &events[i + 1..] {
            apply(later, &mut f, &mut d);
            let others: Vec<&String> = ugvs
                .iter()
                .filter(|u| **u != agent && !d.contains(*u))
                .collect();
            if !others.is_empty()
                && others
                    .iter()
                    .all(|u| f.get(*u).is_some_and(|l| *l != agent))
            {
                done = Some(later.t - e.t);
                break;
            }
        }
        out.push(done.unwrap_or(end - e.t));
    }
    out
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

    fn ev(t: f64, kind: EventKind) -> Event {
        Event { t, tick: 0, kind }
    }

    fn follows(t: f64, ugv: &str, leader: &str) -> Event {
        let (ugv, leader) = (ugv.to_owned(), leader.to_owned());
        ev(
            t,
            EventKind::UgvAssignment {
                ugv,
                term: 1,
                leader,
            },
        )
    }

    fn fault(t: f64, f: &str, agent: &str) -> Event {
        let kind = EventKind::Fault {
            fault: f.to_owned(),
            agent: Some(agent.to_owned()),
            key: None,
            count: None,
        };
        ev(t, kind)
    }

    #[test]
    fn failover_is_the_time_until_every_live_ugv_follows_another_leader() {
        let ugvs: Vec<String> = ["ugv1", "ugv2", "ugv3"].map(String::from).to_vec();
        let events = vec![
            follows(0.1, "ugv1", "ugv1"),
            follows(0.1, "ugv2", "ugv1"),
            follows(0.1, "ugv3", "ugv1"),
            fault(5.0, "kill", "ugv1"),
            follows(5.04, "ugv2", "ugv2"),
            follows(5.30, "ugv3", "ugv2"),
            fault(9.0, "restart", "ugv1"),
            follows(9.6, "ugv1", "ugv1"),
            follows(9.6, "ugv2", "ugv1"),
            follows(9.62, "ugv3", "ugv1"),
            // Not the leader: no failover to measure.
            fault(12.0, "kill", "ugv3"),
            fault(13.0, "restart", "ugv3"),
            follows(13.5, "ugv3", "ugv1"),
            fault(15.0, "pause", "ugv1"),
            follows(16.0, "ugv2", "ugv2"),
            follows(16.1, "ugv3", "ugv2"),
            fault(18.0, "resume", "ugv1"),
            // The leader is killed and nobody takes over before the end.
            follows(18.5, "ugv2", "ugv1"),
            follows(18.5, "ugv3", "ugv1"),
            fault(20.0, "kill", "ugv1"),
            ev(22.0, EventKind::RunFinished { ticks: 440 }),
        ];
        let f = failovers(&events, &ugvs);
        let want = [0.30, 1.1, 2.0];
        assert_eq!(f.len(), want.len(), "{f:?}");
        for (got, want) in f.iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "{f:?}");
        }
    }

    #[test]
    fn the_table_has_a_failover_column_only_with_failovers() {
        let metrics = || Metrics {
            ticks: 1,
            dt_s: 0.02,
            simulated_s: 0.02,
            formation: None,
            goal: None,
            orientation: None,
            obstacles: None,
            inter_agent: Some(crate::metrics::InterAgentMetrics {
                min_distance_m: 0.05,
                pair: ["a".into(), "b".into()],
                t_s: 0.0,
            }),
            ugvs: Vec::new(),
            clusters: None,
            safety: crate::metrics::SafetyMetrics {
                closest_uav_pair: Some(crate::metrics::InterAgentMetrics {
                    min_distance_m: 0.05,
                    pair: ["a".into(), "b".into()],
                    t_s: 0.0,
                }),
                ..Default::default()
            },
            drops: Vec::new(),
            flight: None,
            checks: Vec::new(),
            all_checks_passed: true,
            series: Default::default(),
        };
        let plain = table(&[Cell {
            delay_ms: 20.0,
            loss: 0.1,
            metrics: metrics(),
            failovers_s: Vec::new(),
        }]);
        assert!(!plain.contains("failover"), "{plain}");
        assert!(
            plain.contains("| 20 | 10 % | – | – | 50.0 | yes | – | pass |"),
            "{plain}"
        );
        let with = table(&[Cell {
            delay_ms: 0.0,
            loss: 0.0,
            metrics: metrics(),
            failovers_s: vec![0.04, 1.02],
        }]);
        assert!(with.contains("failover (s)"), "{with}");
        assert!(with.contains("| 0.04 / 1.02 | pass |"), "{with}");
    }
}
