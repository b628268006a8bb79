//! Who is in a mesh run's roster: the agents whose commands a lockstep tick
//! waits for and whose poses the clock lists.
//!
//! Pure: the run loop feeds it what the mesh says (alive tokens, the
//! simbridge's own faults) and records the events it returns. Only agents
//! of the scenario can join, a change is reported once, and a change seen
//! while a lockstep tick is being collected is held until the tick is over
//! (that tick's roster is already on the wire), then applied in arrival
//! order.

use std::collections::BTreeSet;

use crate::record::EventKind;

/// The roster of a mesh run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Roster {
    expected: BTreeSet<String>,
    members: BTreeSet<String>,
    held: Vec<(String, bool)>,
}

impl Roster {
    /// Every agent of the scenario, all in the roster.
    pub fn new(expected: BTreeSet<String>) -> Roster {
        Roster {
            members: expected.clone(),
            expected,
            held: Vec::new(),
        }
    }

    /// The agents in the roster, in id order.
    pub fn members(&self) -> &BTreeSet<String> {
        &self.members
    }

    /// Whether `id` is in the roster.
    pub fn contains(&self, id: &str) -> bool {
        self.members.contains(id)
    }

    /// `id` is up (its alive token came, or it was restarted): it rejoins
    /// if it is an agent of the scenario and was out. Returns the event to
    /// record.
    pub fn join(&mut self, id: &str) -> Option<EventKind> {
        (self.expected.contains(id) && self.members.insert(id.to_string()))
            .then(|| EventKind::AgentJoined { id: id.to_string() })
    }

    /// `id` is gone (its token went, or it was killed or paused). Returns the
    /// event to record if it was in the roster.
    pub fn leave(&mut self, id: &str) -> Option<EventKind> {
        self.members
            .remove(id)
            .then(|| EventKind::AgentLeft { id: id.to_string() })
    }

    /// A change seen during a tick: held until [`Roster::end_tick`].
    pub fn hold(&mut self, id: String, up: bool) {
        self.held.push((id, up));
    }

    /// Applies the held changes in arrival order; returns each change that
    /// took effect, as `(id, event)`.
    pub fn end_tick(&mut self) -> Vec<(String, EventKind)> {
        let held = std::mem::take(&mut self.held);
        held.into_iter()
            .filter_map(|(id, up)| {
                let e = if up { self.join(&id) } else { self.leave(&id) };
                e.map(|e| (id, e))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roster(ids: &[&str]) -> Roster {
        Roster::new(ids.iter().map(|s| s.to_string()).collect())
    }

    fn left(id: &str) -> Option<EventKind> {
        Some(EventKind::AgentLeft { id: id.into() })
    }

    fn joined(id: &str) -> Option<EventKind> {
        Some(EventKind::AgentJoined { id: id.into() })
    }

    #[test]
    fn every_agent_of_the_scenario_starts_in_it() {
        let r = roster(&["uav2", "uav1"]);
        let ids: Vec<&str> = r.members().iter().map(String::as_str).collect();
        assert_eq!(ids, ["uav1", "uav2"]);
        assert!(r.contains("uav1") && !r.contains("uav3"));
    }

    #[test]
    fn a_change_is_reported_once() {
        let mut r = roster(&["uav1", "uav2"]);
        assert_eq!(r.leave("uav1"), left("uav1"));
        assert_eq!(r.leave("uav1"), None, "a second token loss");
        assert!(!r.contains("uav1"));
        assert_eq!(r.join("uav1"), joined("uav1"));
        assert_eq!(r.join("uav1"), None, "a second token");
        assert_eq!(r.join("uav2"), None, "never left");
    }

    #[test]
    fn a_stranger_never_joins() {
        let mut r = roster(&["uav1"]);
        assert_eq!(r.join("intruder"), None);
        assert_eq!(r.leave("intruder"), None);
        assert_eq!(r.members().len(), 1);
    }

    #[test]
    fn changes_during_a_tick_apply_after_it_in_arrival_order() {
        let mut r = roster(&["uav1", "uav2"]);
        r.hold("uav1".into(), false);
        r.hold("uav1".into(), true);
        r.hold("uav2".into(), false);
        r.hold("ghost".into(), true);
        assert!(
            r.contains("uav1") && r.contains("uav2"),
            "held, not applied"
        );
        let applied = r.end_tick();
        assert_eq!(
            applied,
            [
                ("uav1".to_string(), left("uav1").unwrap()),
                ("uav1".to_string(), joined("uav1").unwrap()),
                ("uav2".to_string(), left("uav2").unwrap()),
            ]
        );
        assert!(r.contains("uav1") && !r.contains("uav2"));
        assert!(r.end_tick().is_empty(), "applied once");
    }
}
