//! The fleet's coordination as the simbridge observes it (and the mission
//! station's recorder, the same way): which assignment each UGV follows,
//! from the `assignment` field of its telemetry.
//!
//! Why from telemetry rather than from `coord/assignment`: what matters for
//! safety is what each UGV *applied* (after its own fencing), not what some
//! leader published; the fault tests check their invariants (no UGV goes
//! back to a lower term, UGVs agree within the failover bound) on these
//! events.

use std::collections::BTreeMap;

use flockmesh_schemas::Telemetry;

use crate::runner::EventKind;

/// Per UGV, the last `(term, leader)` followed; and the highest overall.
#[derive(Debug, Default)]
pub struct CoordWatch {
    following: BTreeMap<String, (u64, String)>,
    highest: Option<(u64, String)>,
}

/// Epoch order: term first, then the better-ranked (smaller) leader id.
fn greater(a: &(u64, String), b: &(u64, String)) -> bool {
    a.0 > b.0 || (a.0 == b.0 && a.1 < b.1)
}

impl CoordWatch {
    /// The events `t` (from `id`) causes: a `ugv_assignment` when the UGV
    /// follows a different assignment, then a `coordinator` when that is
    /// the highest epoch seen so far.
    pub fn observe(&mut self, id: &str, t: &Telemetry) -> Vec<EventKind> {
        let Some(a) = &t.assignment else {
            return Vec::new();
        };
        let now = (a.term, a.leader.as_str().to_owned());
        if self.following.get(id) == Some(&now) {
            return Vec::new();
        }
        self.following.insert(id.to_owned(), now.clone());
        let mut out = vec![EventKind::UgvAssignment {
            ugv: id.to_owned(),
            term: now.0,
            leader: now.1.clone(),
        }];
        if self.highest.as_ref().is_none_or(|h| greater(&now, h)) {
            self.highest = Some(now.clone());
            out.push(EventKind::Coordinator {
                leader: now.1,
                term: now.0,
            });
        }
        out
    }

    /// What each UGV follows now.
    pub fn following(&self) -> &BTreeMap<String, (u64, String)> {
        &self.following
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flockmesh_schemas::{AgentId, AssignmentRef, CmdMode, Header, Stamp};

    fn tel(term: Option<(u64, &str)>) -> Telemetry {
        Telemetry {
            header: Header::new(AgentId::new("ugv1").unwrap(), 1, Stamp::Tick(0)),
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
            assignment: term.map(|(term, l)| AssignmentRef {
                term,
                leader: AgentId::new(l).unwrap(),
            }),
            phase: flockmesh_schemas::FlightPhase::Flying,
            battery: None,
            link: None,
            not_ready: Vec::new(),
        }
    }

    #[test]
    fn changes_become_events_once() {
        let mut w = CoordWatch::default();
        assert!(w.observe("ugv1", &tel(None)).is_empty());
        let e = w.observe("ugv1", &tel(Some((1, "ugv1"))));
        assert_eq!(e.len(), 2, "{e:?}");
        assert!(w.observe("ugv1", &tel(Some((1, "ugv1")))).is_empty());
        // A second UGV following the same: no new coordinator.
        let e = w.observe("ugv2", &tel(Some((1, "ugv1"))));
        assert!(matches!(e[..], [EventKind::UgvAssignment { .. }]));
        // A failover.
        let e = w.observe("ugv2", &tel(Some((2, "ugv2"))));
        assert!(matches!(
            e[..],
            [
                EventKind::UgvAssignment { .. },
                EventKind::Coordinator { term: 2, .. }
            ]
        ));
        assert_eq!(w.following()["ugv1"], (1, "ugv1".to_string()));
    }
}
