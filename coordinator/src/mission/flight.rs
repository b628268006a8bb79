//! `takeoff`, `land`, `hold`, `resume`: the flight orders' arguments and
//! the take-off readiness check, without the network.
//!
//! The agents refuse a take-off themselves when they are not ready (their
//! telemetry's `not_ready`), but each one alone: a fleet half of which
//! takes off is worse than one that stays down. So `takeoff` first listens
//! to the fleet's telemetry and refuses unless every UAV it is for is
//! ready; [`readiness`] is that decision, telemetry rows in, a report out.
//! A UGV in the list is fine (agents ignore a take-off for a UGV), and so
//! is a UAV already in the air (the order does not apply to it).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use flockmesh_schemas::limits::MAX_NEIGHBOURS;
use flockmesh_schemas::{
    AgentId, Flight, FlightOrder, FlightPhase, Header, NotReady, RobotKind, Telemetry,
};

use super::bounds::{height, number_text};
use super::{agent_id, MissionError};

/// `--ids a,b,c` as given: `None` (the flag absent) is the whole fleet,
/// an empty `Flight.ids` on the wire. Ids come back sorted; an empty
/// list, an invalid id, a repeated id or more than the wire's bound are
/// refused, naming `--ids`.
pub fn flight_ids(raw: Option<&[String]>) -> Result<Vec<AgentId>, MissionError> {
    let Some(raw) = raw else {
        return Ok(Vec::new());
    };
    if raw.iter().all(|s| s.trim().is_empty()) {
        return Err(MissionError::EmptyIds {
            arg: "--ids".into(),
        });
    }
    let mut ids = BTreeSet::new();
    for s in raw {
        let id = agent_id("--ids", s.trim())?;
        if !ids.insert(id.clone()) {
            return Err(MissionError::DuplicateId {
                arg: "--ids".into(),
                id: id.into_string(),
            });
        }
    }
    if ids.len() > MAX_NEIGHBOURS {
        return Err(MissionError::TooManyIds {
            arg: "--ids".into(),
            count: ids.len(),
            max: MAX_NEIGHBOURS,
        });
    }
    Ok(ids.into_iter().collect())
}

/// `--height` (m, world z) checked against the mission bounds
/// (`limits::MAX_LENGTH_M`, what the wire accepts for `height_m`) and the
/// optional geofence top `--max-height`: finite, `> 0`, at most both.
pub fn takeoff_height(height_m: f64, max_height_m: Option<f64>) -> Result<f64, MissionError> {
    if let Some(max) = max_height_m {
        if !(max.is_finite() && max > 0.0) {
            return Err(MissionError::BadNumber {
                arg: "--max-height".into(),
                value: max,
                why: "must be a finite number > 0",
            });
        }
    }
    let height_m = height("--height", height_m)?;
    if let Some(max) = max_height_m {
        if height_m > max {
            return Err(MissionError::OutOfBounds {
                arg: "--height".into(),
                value: number_text(height_m),
                why: format!(
                    "above --max-height {} m (the geofence top)",
                    number_text(max)
                ),
            });
        }
    }
    Ok(height_m)
}

/// The wire message. `force` only means something for a take-off (skip
/// the agents' own readiness check); other orders send `false`.
pub fn flight_message(
    header: Header,
    order: FlightOrder,
    ids: Vec<AgentId>,
    force: bool,
) -> Flight {
    let force = force && matches!(order, FlightOrder::Takeoff { .. });
    Flight {
        header,
        order,
        ids,
        force,
    }
}

/// What the station knows of one agent during the readiness window: its
/// latest telemetry's flight fields and, from its pose, its kind.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadinessRow {
    /// The robot kind (from its pose), `None` when no pose came yet.
    pub kind: Option<RobotKind>,
    /// Its phase.
    pub phase: FlightPhase,
    /// Its battery fraction.
    pub battery: Option<f64>,
    /// Its link quality.
    pub link: Option<f64>,
    /// Why its agent could not take off now.
    pub not_ready: Vec<NotReady>,
}

impl ReadinessRow {
    /// The row of a telemetry sample (kind unknown until a pose says).
    pub fn from_telemetry(t: &Telemetry) -> Self {
        Self {
            kind: None,
            phase: t.phase,
            battery: t.battery,
            link: t.link,
            not_ready: t.not_ready.clone(),
        }
    }
}

/// The verdict on one agent.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// A UAV on the ground, ready.
    Ready,
    /// A UGV: the take-off does not apply, fine.
    Ugv,
    /// A UAV already up (its phase): the take-off does not apply, fine.
    Airborne(FlightPhase),
    /// Alive or asked for, but no telemetry came in the window.
    NoTelemetry,
    /// Its agent says it is not ready: each reason with the value behind
    /// it where there is one (battery, link).
    NotReady(Vec<(NotReady, Option<f64>)>),
}

impl Verdict {
    /// Whether it blocks the take-off.
    pub fn blocks(&self) -> bool {
        matches!(self, Verdict::NoTelemetry | Verdict::NotReady(_))
    }
}

/// The readiness report: one verdict per expected agent, by id.
#[derive(Debug, Clone, PartialEq)]
pub struct Readiness {
    /// Agent id → verdict, sorted by id.
    pub agents: BTreeMap<String, Verdict>,
}

impl Readiness {
    /// Go: at least one agent expected and none blocks.
    pub fn go(&self) -> bool {
        !self.agents.is_empty() && !self.agents.values().any(Verdict::blocks)
    }

    /// The blocking agents, one line each:
    /// `uav3: battery_low (0.12), link_poor (0.31)`, `uav7: no telemetry`.
    pub fn blockers(&self) -> Vec<String> {
        let mut out = Vec::new();
        for (id, v) in &self.agents {
            match v {
                Verdict::NoTelemetry => out.push(format!("{id}: no telemetry")),
                Verdict::NotReady(reasons) => {
                    let why: Vec<String> = reasons
                        .iter()
                        .map(|(r, value)| match value {
                            Some(x) => format!("{} ({x:.2})", r.as_str()),
                            None => r.as_str().to_owned(),
                        })
                        .collect();
                    out.push(format!("{id}: {}", why.join(", ")));
                }
                _ => {}
            }
        }
        out
    }

    /// The whole report as text, blockers first.
    pub fn render(&self) -> String {
        let mut s = String::new();
        if self.agents.is_empty() {
            let _ = writeln!(s, "no agent is alive or reporting on the fleet");
        }
        for line in self.blockers() {
            let _ = writeln!(s, "  not ready  {line}");
        }
        for (id, v) in &self.agents {
            let what = match v {
                Verdict::Ready => "ready".to_owned(),
                Verdict::Ugv => "ugv (take-off does not apply)".to_owned(),
                Verdict::Airborne(p) => format!("already {} (take-off does not apply)", p.as_str()),
                _ => continue,
            };
            let _ = writeln!(s, "  ok         {id}: {what}");
        }
        s
    }
}

/// The agents a take-off waits for: the `--ids` given, else every agent
/// alive (its `alive/<id>` token) or reporting telemetry.
pub fn expected_agents(
    ids: &[AgentId],
    alive: &BTreeSet<String>,
    rows: &BTreeMap<String, ReadinessRow>,
) -> BTreeSet<String> {
    if ids.is_empty() {
        alive.iter().chain(rows.keys()).cloned().collect()
    } else {
        ids.iter().map(|i| i.as_str().to_owned()).collect()
    }
}

/// Whether the window can end early: some agent expected and every one
/// has reported telemetry and its kind.
pub fn all_reported(expected: &BTreeSet<String>, rows: &BTreeMap<String, ReadinessRow>) -> bool {
    !expected.is_empty()
        && expected
            .iter()
            .all(|id| rows.get(id).is_some_and(|r| r.kind.is_some()))
}

/// The take-off readiness of `expected` from the rows seen. An agent of
/// unknown kind counts as a UAV (the cautious reading).
pub fn readiness(expected: &BTreeSet<String>, rows: &BTreeMap<String, ReadinessRow>) -> Readiness {
    let agents = expected
        .iter()
        .map(|id| {
            let verdict = match rows.get(id) {
                None => Verdict::NoTelemetry,
                Some(r) if r.kind == Some(RobotKind::Ugv) => Verdict::Ugv,
                Some(r) if !r.phase.is_down() => Verdict::Airborne(r.phase),
                Some(r) if r.not_ready.is_empty() => Verdict::Ready,
                Some(r) => Verdict::NotReady(
                    r.not_ready
                        .iter()
                        .map(|n| {
                            let value = match n {
                                NotReady::BatteryLow => r.battery,
                                NotReady::LinkPoor => r.link,
                                NotReady::NoState | NotReady::NotSettled => None,
                            };
                            (*n, value)
                        })
                        .collect(),
                ),
            };
            (id.clone(), verdict)
        })
        .collect();
    Readiness { agents }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flockmesh_schemas::Stamp;

    fn row(kind: Option<RobotKind>, phase: FlightPhase, not_ready: &[NotReady]) -> ReadinessRow {
        ReadinessRow {
            kind,
            phase,
            battery: Some(0.12),
            link: Some(0.31),
            not_ready: not_ready.to_vec(),
        }
    }

    fn set(ids: &[&str]) -> BTreeSet<String> {
        ids.iter().map(|s| s.to_string()).collect()
    }

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_ready_fleet_goes_and_ugvs_and_airborne_uavs_do_not_block() {
        let uav = Some(RobotKind::Uav);
        let rows: BTreeMap<String, ReadinessRow> = [
            ("uav1".into(), row(uav, FlightPhase::Ground, &[])),
            ("uav2".into(), row(uav, FlightPhase::Landed, &[])),
            (
                "uav3".into(),
                row(uav, FlightPhase::Flying, &[NotReady::BatteryLow]),
            ),
            (
                "ugv1".into(),
                row(
                    Some(RobotKind::Ugv),
                    FlightPhase::Flying,
                    &[NotReady::NoState],
                ),
            ),
        ]
        .into();
        let expected = expected_agents(&[], &set(&["uav1", "ugv1"]), &rows);
        assert_eq!(expected, set(&["uav1", "uav2", "uav3", "ugv1"]));
        assert!(all_reported(&expected, &rows));
        let r = readiness(&expected, &rows);
        assert!(r.go(), "{}", r.render());
        assert_eq!(r.agents["ugv1"], Verdict::Ugv);
        assert_eq!(r.agents["uav3"], Verdict::Airborne(FlightPhase::Flying));
        assert!(r.blockers().is_empty());
    }

    #[test]
    fn not_ready_and_silent_agents_block_with_their_reasons_and_values() {
        let rows: BTreeMap<String, ReadinessRow> = [
            (
                "uav1".into(),
                row(Some(RobotKind::Uav), FlightPhase::Ground, &[]),
            ),
            (
                "uav3".into(),
                row(
                    Some(RobotKind::Uav),
                    FlightPhase::Ground,
                    &[NotReady::BatteryLow, NotReady::LinkPoor],
                ),
            ),
            // Kind unknown (no pose yet): counted as a UAV.
            (
                "uav4".into(),
                row(None, FlightPhase::Ground, &[NotReady::NotSettled]),
            ),
        ]
        .into();
        let ids: Vec<AgentId> = ["uav1", "uav3", "uav4", "uav7"]
            .iter()
            .map(|s| AgentId::new(*s).unwrap())
            .collect();
        let expected = expected_agents(&ids, &set(&["uav9"]), &rows);
        assert_eq!(
            expected,
            set(&["uav1", "uav3", "uav4", "uav7"]),
            "--ids only"
        );
        assert!(!all_reported(&expected, &rows));
        let r = readiness(&expected, &rows);
        assert!(!r.go());
        assert_eq!(
            r.blockers(),
            strings(&[
                "uav3: battery_low (0.12), link_poor (0.31)",
                "uav4: not_settled",
                "uav7: no telemetry",
            ])
        );
        assert!(
            r.render().contains("ok         uav1: ready"),
            "{}",
            r.render()
        );
    }

    #[test]
    fn nobody_there_is_no_go() {
        let rows = BTreeMap::new();
        let expected = expected_agents(&[], &BTreeSet::new(), &rows);
        assert!(!all_reported(&expected, &rows));
        let r = readiness(&expected, &rows);
        assert!(!r.go());
        assert!(r.render().contains("no agent"), "{}", r.render());
    }

    #[test]
    fn ids_are_sorted_and_bad_lists_name_the_flag() {
        let ids = flight_ids(Some(&strings(&["uav2", " uav1"]))).unwrap();
        assert_eq!(
            ids,
            [AgentId::new("uav1").unwrap(), AgentId::new("uav2").unwrap()]
        );
        assert!(flight_ids(None).unwrap().is_empty(), "absent: the fleet");
        for bad in [
            vec![],
            strings(&[""]),
            strings(&["uav1", "uav1"]),
            strings(&["uav 1"]),
        ] {
            let err = flight_ids(Some(&bad)).unwrap_err().to_string();
            assert!(err.contains("--ids"), "{bad:?}: {err}");
        }
        let many: Vec<String> = (0..=MAX_NEIGHBOURS).map(|i| format!("a{i}")).collect();
        assert!(flight_ids(Some(&many))
            .unwrap_err()
            .to_string()
            .contains("at most"));
    }

    #[test]
    fn heights_are_positive_finite_and_under_both_bounds() {
        assert_eq!(takeoff_height(1.0, None).unwrap(), 1.0);
        assert_eq!(takeoff_height(1.5, Some(2.0)).unwrap(), 1.5);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e160] {
            let err = takeoff_height(bad, None).unwrap_err().to_string();
            assert!(err.contains("--height"), "{bad}: {err}");
        }
        let err = takeoff_height(2.5, Some(2.0)).unwrap_err().to_string();
        assert!(
            err.contains("--height") && err.contains("--max-height 2"),
            "{err}"
        );
        for bad in [0.0, f64::NAN] {
            let err = takeoff_height(1.0, Some(bad)).unwrap_err().to_string();
            assert!(err.contains("--max-height"), "{err}");
        }
    }

    #[test]
    fn force_only_rides_on_a_take_off() {
        let h = Header::new(AgentId::new("mission").unwrap(), 1, Stamp::UnixNanos(5));
        let f = flight_message(
            h.clone(),
            FlightOrder::Takeoff { height_m: 1.0 },
            Vec::new(),
            true,
        );
        assert!(f.force && f.ids.is_empty());
        let f = flight_message(h, FlightOrder::Land, Vec::new(), true);
        assert!(!f.force);
        assert_eq!(f.order, FlightOrder::Land);
        flockmesh_schemas::encode(&f).expect("a valid Flight");
    }
}
