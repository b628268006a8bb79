//! The fleet's coordination at a glance: what `flockmesh-coordinator
//! status` prints once and `watch` redraws.
//!
//! Built from three things anyone on the mesh can observe: the live
//! candidate tokens, the assignments the UGVs hold (each UGV agent answers
//! `get coord/assignment` with the one it follows), and each UGV's
//! telemetry (the epoch it applied this step). Pure: the shell gathers, this
//! module decides what is consistent and what is not.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use flockmesh_schemas::{Assignment, Stamp, Telemetry};
use serde::Serialize;

use crate::election::Epoch;

/// The highest assignment seen.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AssignmentView {
    /// Its term.
    pub term: u64,
    /// Its leader.
    pub leader: String,
    /// Seconds since it was computed (wall-clock stamps only).
    pub age_s: Option<f64>,
    /// UGV → member UAVs.
    pub clusters: BTreeMap<String, Vec<String>>,
}

/// What one UGV follows, from its latest telemetry.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FollowView {
    /// The term it applied (`None`: no assignment yet).
    pub term: Option<u64>,
    /// That assignment's leader.
    pub leader: Option<String>,
}

/// One agent's flight, from its latest telemetry.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AgentView {
    /// Its flight phase (`ground`, `flying`, ...).
    pub phase: &'static str,
    /// Its robot's battery fraction, if the robot reports one.
    pub battery: Option<f64>,
    /// Its robot's link quality, if known.
    pub link: Option<f64>,
    /// Why it could not take off now (`battery_low`, ...); empty: ready.
    pub not_ready: Vec<&'static str>,
}

/// The status report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FleetStatus {
    /// Live candidates, best-ranked (the expected leader) first.
    pub candidates: Vec<String>,
    /// The highest assignment held by anyone.
    pub assignment: Option<AssignmentView>,
    /// Per UGV (by telemetry sender; UGVs are the senders with an
    /// assignment field or listed in a cluster).
    pub following: BTreeMap<String, FollowView>,
    /// Every agent that sent telemetry: its phase, battery and link.
    pub agents: BTreeMap<String, AgentView>,
    /// Inconsistencies, each a sentence; empty when all is well.
    pub problems: Vec<String>,
}

fn age_s(stamp: &Stamp, now_unix_nanos: u64) -> Option<f64> {
    match stamp {
        Stamp::UnixNanos(n) => Some(now_unix_nanos.saturating_sub(*n) as f64 * 1e-9),
        Stamp::Tick(_) => None,
    }
}

impl FleetStatus {
    /// Combines the observations. `telemetry` may hold several samples per
    /// sender; the one with the highest seq counts.
    pub fn build(
        candidates: &BTreeSet<String>,
        assignments: &[Assignment],
        telemetry: &[Telemetry],
        now_unix_nanos: u64,
    ) -> Self {
        let best = assignments.iter().max_by(|a, b| {
            Epoch::new(a.term, a.leader.as_str()).cmp(&Epoch::new(b.term, b.leader.as_str()))
        });
        let assignment = best.map(|a| AssignmentView {
            term: a.term,
            leader: a.leader.as_str().to_owned(),
            age_s: age_s(&a.header.stamp, now_unix_nanos),
            clusters: a
                .clusters
                .iter()
                .map(|c| {
                    (
                        c.ugv.as_str().to_owned(),
                        c.members.iter().map(|m| m.as_str().to_owned()).collect(),
                    )
                })
                .collect(),
        });
        let mut latest: BTreeMap<&str, &Telemetry> = BTreeMap::new();
        for t in telemetry {
            let id = t.header.sender.as_str();
            if latest
                .get(id)
                .is_none_or(|cur| t.header.seq > cur.header.seq)
            {
                latest.insert(id, t);
            }
        }
        let ugv_ids: BTreeSet<String> = assignment
            .as_ref()
            .map(|a| a.clusters.keys().cloned().collect())
            .unwrap_or_default();
        let mut following = BTreeMap::new();
        for (id, t) in &latest {
            if t.assignment.is_some() || ugv_ids.contains(*id) {
                following.insert(
                    id.to_string(),
                    FollowView {
                        term: t.assignment.as_ref().map(|a| a.term),
                        leader: t.assignment.as_ref().map(|a| a.leader.as_str().to_owned()),
                    },
                );
            }
        }
        let agents = latest
            .iter()
            .map(|(id, t)| {
                (
                    id.to_string(),
                    AgentView {
                        phase: t.phase.as_str(),
                        battery: t.battery,
                        link: t.link,
                        not_ready: t.not_ready.iter().map(|n| n.as_str()).collect(),
                    },
                )
            })
            .collect();
        let candidates: Vec<String> = candidates.iter().cloned().collect();
        let mut problems = Vec::new();
        if candidates.is_empty() {
            problems.push("no live candidate: nobody can coordinate".to_owned());
        }
        if let Some(a) = &assignment {
            if !candidates.contains(&a.leader) {
                problems.push(format!(
                    "the highest assignment's leader {} is not a live candidate (failover pending)",
                    a.leader
                ));
            } else if candidates.first() != Some(&a.leader) {
                problems.push(format!(
                    "{} leads but {} outranks it (handover pending)",
                    a.leader, candidates[0]
                ));
            }
            for (ugv, f) in &following {
                if f.term != Some(a.term) || f.leader.as_deref() != Some(a.leader.as_str()) {
                    problems.push(format!(
                        "{ugv} follows {} while the highest is term {} ({})",
                        f.term.map_or("nothing".to_owned(), |t| format!("term {t}")),
                        a.term,
                        a.leader
                    ));
                }
            }
        } else if !candidates.is_empty() {
            problems.push("no assignment yet".to_owned());
        }
        FleetStatus {
            candidates,
            assignment,
            following,
            agents,
            problems,
        }
    }

    /// The report as text.
    pub fn render(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "candidates  {}",
            if self.candidates.is_empty() {
                "(none)".to_owned()
            } else {
                self.candidates.join(" ")
            }
        );
        match &self.assignment {
            Some(a) => {
                let age = a
                    .age_s
                    .map_or("sim time".to_owned(), |x| format!("{x:.2} s ago"));
                let _ = writeln!(
                    s,
                    "leader      {} (term {}), assignment {age}",
                    a.leader, a.term
                );
                for (ugv, members) in &a.clusters {
                    let _ = writeln!(s, "  {ugv:<12} {}", members.join(" "));
                }
            }
            None => {
                let _ = writeln!(s, "leader      (no assignment seen)");
            }
        }
        for (ugv, f) in &self.following {
            let what = match (&f.term, &f.leader) {
                (Some(t), Some(l)) => format!("term {t} ({l})"),
                _ => "nothing yet".to_owned(),
            };
            let _ = writeln!(s, "follows     {ugv:<12} {what}");
        }
        if !self.agents.is_empty() {
            let _ = writeln!(
                s,
                "agent        {:<11} {:>7} {:>5}  not ready",
                "phase", "battery", "link"
            );
        }
        let fraction = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{x:.2}"));
        for (id, a) in &self.agents {
            let _ = writeln!(
                s,
                "  {id:<10} {:<11} {:>7} {:>5}  {}",
                a.phase,
                fraction(a.battery),
                fraction(a.link),
                if a.not_ready.is_empty() {
                    "-".to_owned()
                } else {
                    a.not_ready.join(",")
                }
            );
        }
        if self.problems.is_empty() {
            let _ = writeln!(s, "ok");
        }
        for p in &self.problems {
            let _ = writeln!(s, "PROBLEM     {p}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flockmesh_schemas::{AgentId, AssignmentRef, ClusterMsg, CmdMode, Header};

    fn id(s: &str) -> AgentId {
        AgentId::new(s).unwrap()
    }

    fn assignment(term: u64, leader: &str, stamp: Stamp) -> Assignment {
        Assignment {
            header: Header::new(id(leader), 1, stamp),
            term,
            leader: id(leader),
            clusters: vec![ClusterMsg {
                ugv: id("ugv1"),
                centre: [0.0; 3],
                members: vec![id("uav1")],
            }],
        }
    }

    fn tel(sender: &str, seq: u64, follows: Option<(u64, &str)>) -> Telemetry {
        Telemetry {
            header: Header::new(id(sender), seq, Stamp::UnixNanos(0)),
            mode: CmdMode::Track,
            grad: [0.0; 3],
            cons: [0.0; 3],
            int: [0.0; 3],
            beta: [0.0; 3],
            gamma: [0.0; 3],
            delta: [0.0; 3],
            total: [0.0; 3],
            u: [0.0; 3],
            safe: [0.0; 3],
            safety_infeasible: false,
            neighbours: Vec::new(),
            loop_period_us: 0,
            compute_us: 0,
            dropped_samples: 0,
            drops: Vec::new(),
            assignment: follows.map(|(term, l)| AssignmentRef {
                term,
                leader: id(l),
            }),
            phase: flockmesh_schemas::FlightPhase::Flying,
            battery: None,
            link: None,
            not_ready: Vec::new(),
        }
    }

    #[test]
    fn a_consistent_fleet_has_no_problems() {
        let c: BTreeSet<String> = ["ugv1".to_string(), "ugv2".to_string()].into();
        let s = FleetStatus::build(
            &c,
            &[
                assignment(2, "ugv1", Stamp::UnixNanos(1_000_000_000)),
                assignment(1, "ugv2", Stamp::UnixNanos(0)),
            ],
            &[
                tel("ugv1", 5, Some((2, "ugv1"))),
                tel("ugv2", 9, Some((2, "ugv1"))),
                tel("uav1", 3, None),
            ],
            1_500_000_000,
        );
        assert_eq!(s.problems, Vec::<String>::new(), "{}", s.render());
        let a = s.assignment.as_ref().unwrap();
        assert_eq!((a.term, a.leader.as_str()), (2, "ugv1"));
        assert!((a.age_s.unwrap() - 0.5).abs() < 1e-9);
        assert_eq!(s.following.len(), 2, "UAVs are not listed");
        assert!(s.render().contains("leader      ugv1 (term 2)"));
        assert_eq!(s.agents.len(), 3, "every telemetry sender has a row");
        assert!(
            s.render()
                .contains("  uav1       flying            -     -  -"),
            "{}",
            s.render()
        );
    }

    #[test]
    fn stale_followers_and_dead_leaders_are_reported() {
        let c: BTreeSet<String> = ["ugv2".to_string()].into();
        let s = FleetStatus::build(
            &c,
            &[assignment(3, "ugv1", Stamp::Tick(0))],
            &[
                tel("ugv2", 1, Some((2, "ugv1"))),
                tel("ugv2", 2, Some((3, "ugv1"))),
            ],
            0,
        );
        // The latest sample of ugv2 counts: term 3, consistent; but ugv1
        // is gone.
        assert_eq!(s.problems.len(), 1, "{:?}", s.problems);
        assert!(s.problems[0].contains("not a live candidate"));
        let s = FleetStatus::build(
            &c,
            &[assignment(3, "ugv2", Stamp::Tick(0))],
            &[tel("ugv2", 1, Some((2, "ugv1")))],
            0,
        );
        assert!(
            s.problems[0].contains("ugv2 follows term 2"),
            "{:?}",
            s.problems
        );
        let none = FleetStatus::build(&BTreeSet::new(), &[], &[], 0);
        assert!(none.problems[0].contains("no live candidate"));
    }
}
