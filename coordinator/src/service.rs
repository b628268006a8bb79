//! The coordinator service every UGV agent carries (and a ground station
//! can run, `flockmesh-coordinator candidate`): the election, the
//! clustering it runs as leader, and the fencing of the assignments it
//! follows.
//!
//! Why in every UGV agent and not a central node: the thesis computed the
//! clusters on one computer, a single point of failure. Here each UGV holds
//! an [`Election`] (fed by Zenoh liveliness in the field, by the lockstep
//! roster in simulation) and a [`Clusterer`]; whichever leads computes and
//! publishes, the others follow the highest epoch they have seen. This core
//! has no IO and no clock: the shell hands in events and the time, and
//! publishes what comes out.

use std::collections::BTreeSet;
use std::time::Duration;

use flockmesh_schemas::{AgentId, Assignment, AssignmentRef, ClusterMsg, Header, Stamp};

use crate::clustering::{ClusterConfig, Clusterer, Vec3 as ClusterVec3};
use crate::election::{Action, Election, ElectionConfig, Epoch, Event, StepDownReason};

/// A coordinator's configuration (the `[coordinator]` table of a UGV
/// agent's config, validated).
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinatorConfig {
    /// Stands for election.
    pub candidate: bool,
    /// Clustering period (s), finite and > 0.
    pub period_s: f64,
    /// No self-election before this.
    pub start_after: Duration,
    /// Clustering configuration, validated.
    pub clustering: ClusterConfig,
}

/// What the shell must do or report after an event.
#[derive(Clone, Debug, PartialEq)]
pub enum CoordOut {
    /// This node now leads with `term` (log it; the first assignment
    /// follows at once: a [`CoordOut::PublishDue`]).
    Elected {
        /// The new term.
        term: u64,
    },
    /// This node stopped leading.
    SteppedDown {
        /// The term it led.
        term: u64,
        /// Why.
        why: StepDownReason,
    },
    /// Time to compute and publish an assignment ([`Coord::compute`]).
    PublishDue {
        /// The term.
        term: u64,
    },
    /// A stale assignment was dropped; the shell republishes
    /// `refutation` (the assignment this node follows) so its sender learns
    /// the current term. `None` when rate-limited or when there is nothing
    /// to republish.
    Stale {
        /// The dropped assignment's epoch.
        seen: Epoch,
        /// The highest epoch this node has seen.
        highest: Epoch,
        /// What to republish, if anything.
        refutation: Option<Assignment>,
    },
    /// A newer assignment is now followed.
    Applied(Epoch),
}

/// The embedded coordinator of one UGV agent.
#[derive(Debug)]
pub struct Coord {
    me: AgentId,
    election: Election,
    clusterer: Clusterer,
    applied: Option<Assignment>,
    seq: u64,
    last_refute: Option<Duration>,
    refute_every: Duration,
    now: Duration,
    /// The clustering period (s).
    period_s: f64,
    /// Elected since the last publish.
    elected: bool,
    /// The election's period came round since the last publish.
    period_due: bool,
}

fn epoch_of(a: &Assignment) -> Epoch {
    Epoch::new(a.term, a.leader.as_str())
}

impl Coord {
    /// A follower that has seen nothing. `lockstep` turns the start-up
    /// grace off (the roster gives exact views from the first tick).
    pub fn new(me: AgentId, config: &CoordinatorConfig, lockstep: bool) -> Self {
        let period = Duration::from_secs_f64(config.period_s);
        Self {
            election: Election::new(ElectionConfig {
                me: me.as_str().to_owned(),
                candidate: config.candidate,
                publish_period: period,
                start_after: if lockstep {
                    Duration::ZERO
                } else {
                    config.start_after
                },
            }),
            clusterer: Clusterer::new(config.clustering.clone()),
            me,
            applied: None,
            seq: 0,
            last_refute: None,
            refute_every: period,
            now: Duration::ZERO,
            period_s: config.period_s,
            elected: false,
            period_due: false,
        }
    }

    /// Realtime: whether this node, leading, should cluster and publish
    /// now (just elected, or the election's period came round). The
    /// schedule is the service's, so the UGV agent and the ground-station
    /// candidate publish alike.
    pub fn publish_due(&self) -> bool {
        self.is_leader() && (self.elected || self.period_due)
    }

    /// Elected and not yet published: lockstep publishes for the tick at
    /// once (after a refutation, too) since the followers wait for it.
    pub fn just_elected(&self) -> bool {
        self.elected
    }

    /// The clustering period in ticks of `dt_s` (at least 1).
    pub fn period_ticks(&self, dt_s: f64) -> u64 {
        ((self.period_s / dt_s).round() as u64).max(1)
    }

    /// Lockstep, once a tick: whether this node, leading, publishes for
    /// `tick` (every clustering tick, and at once when just elected). The
    /// simulation clock, not the election's wall-clock period, paces a
    /// lockstep run, so the period flag is dropped.
    pub fn due_at_tick(&mut self, tick: u64, dt_s: f64) -> bool {
        self.period_due = false;
        self.is_leader() && (tick % self.period_ticks(dt_s) == 0 || self.elected)
    }

    /// Lockstep: a follower on a clustering tick that has not yet received
    /// the expected leader's assignment stamped with `tick` (its step
    /// waits for it, so it follows the same clusters as the pure runner).
    pub fn awaiting_assignment(&self, tick: u64, dt_s: f64) -> bool {
        if self.is_leader() || tick % self.period_ticks(dt_s) != 0 {
            return false;
        }
        let Some(leader) = self.expected_leader() else {
            return false;
        };
        if leader == self.me.as_str() {
            return false;
        }
        !self
            .applied
            .as_ref()
            .is_some_and(|a| a.leader.as_str() == leader && a.header.stamp == Stamp::Tick(tick))
    }

    /// Whether this node leads.
    pub fn is_leader(&self) -> bool {
        self.election.is_leader()
    }

    /// The live candidate that should lead, as this node sees it.
    pub fn expected_leader(&self) -> Option<String> {
        self.election.expected_leader()
    }

    /// The live candidates known, best first.
    pub fn candidates(&self) -> Vec<String> {
        self.election.candidates()
    }

    /// The highest epoch seen.
    pub fn highest(&self) -> Option<&Epoch> {
        self.election.highest()
    }

    /// The assignment this node follows.
    pub fn applied(&self) -> Option<&Assignment> {
        self.applied.as_ref()
    }

    /// The followed assignment's epoch, for telemetry.
    pub fn applied_ref(&self) -> Option<AssignmentRef> {
        self.applied.as_ref().map(|a| AssignmentRef {
            term: a.term,
            leader: a.leader.clone(),
        })
    }

    fn run(&mut self, event: Event, incoming: Option<Assignment>) -> Vec<CoordOut> {
        let actions = self.election.handle(event);
        let mut out = Vec::new();
        let mut incoming = incoming;
        for action in actions {
            match action {
                Action::BecomeLeader { term } => {
                    // Continue from what the fleet follows.
                    if let Some(a) = &self.applied {
                        let clusters: Vec<(String, Vec<String>)> = a
                            .clusters
                            .iter()
                            .map(|c| {
                                (
                                    c.ugv.as_str().to_owned(),
                                    c.members.iter().map(|m| m.as_str().to_owned()).collect(),
                                )
                            })
                            .collect();
                        self.clusterer.adopt(&clusters);
                    }
                    self.elected = true;
                    out.push(CoordOut::Elected { term });
                }
                Action::StepDown { term, why } => {
                    self.elected = false;
                    self.period_due = false;
                    out.push(CoordOut::SteppedDown { term, why });
                }
                Action::Publish { term } => {
                    self.period_due = true;
                    out.push(CoordOut::PublishDue { term });
                }
                Action::Apply(epoch) => {
                    if let Some(a) = incoming.take() {
                        let newer = self
                            .applied
                            .as_ref()
                            .is_none_or(|cur| epoch_of(cur) != epoch);
                        self.applied = Some(a);
                        if newer {
                            out.push(CoordOut::Applied(epoch));
                        }
                    }
                }
                Action::Ignore { seen, highest } => {
                    let due = self
                        .last_refute
                        .is_none_or(|t| self.now.saturating_sub(t) >= self.refute_every);
                    let refutation = match (&self.applied, due) {
                        (Some(a), true) if epoch_of(a) == highest => {
                            self.last_refute = Some(self.now);
                            Some(a.clone())
                        }
                        _ => None,
                    };
                    out.push(CoordOut::Stale {
                        seen,
                        highest,
                        refutation,
                    });
                }
            }
        }
        out
    }

    /// Time passed (monotonic; sim time in lockstep).
    pub fn tick(&mut self, now: Duration) -> Vec<CoordOut> {
        self.now = self.now.max(now);
        self.run(Event::Tick(now), None)
    }

    /// A candidate's token appeared or went.
    pub fn candidate(&mut self, id: &str, up: bool) -> Vec<CoordOut> {
        let e = if up {
            Event::CandidateUp(id.to_owned())
        } else {
            Event::CandidateDown(id.to_owned())
        };
        self.run(e, None)
    }

    /// Lockstep: the live candidates are exactly `live` (the roster's UGVs).
    pub fn set_candidates(&mut self, live: &BTreeSet<String>) -> Vec<CoordOut> {
        let known: BTreeSet<String> = self
            .election
            .candidates()
            .into_iter()
            .filter(|c| c != self.me.as_str())
            .collect();
        let mut out = Vec::new();
        for gone in known.difference(live) {
            out.extend(self.candidate(gone, false));
        }
        for new in live.difference(&known) {
            if new != self.me.as_str() {
                out.extend(self.candidate(new, true));
            }
        }
        out
    }

    /// An assignment arrived (possibly our own echo).
    pub fn assignment(&mut self, a: Assignment) -> Vec<CoordOut> {
        let epoch = epoch_of(&a);
        self.run(Event::AssignmentSeen(epoch), Some(a))
    }

    /// As leader: cluster with the highest term ([`Coord::compute`]);
    /// the schedule's flags clear. `None` when not leading.
    pub fn publish(
        &mut self,
        now_s: f64,
        stamp: Stamp,
        ugvs: &[(String, ClusterVec3)],
        uavs: &[(String, ClusterVec3)],
    ) -> Option<Assignment> {
        self.elected = false;
        self.period_due = false;
        let term = self.highest()?.term;
        self.compute(term, now_s, stamp, ugvs, uavs)
    }

    /// As leader with `term`: cluster the UAVs among the UGVs (ids and
    /// positions, the own one included) at time `now_s`, follow the result
    /// and return it for publishing. `None` when not leading `term`.
    pub fn compute(
        &mut self,
        term: u64,
        now_s: f64,
        stamp: Stamp,
        ugvs: &[(String, ClusterVec3)],
        uavs: &[(String, ClusterVec3)],
    ) -> Option<Assignment> {
        if self.election.highest() != Some(&Epoch::new(term, self.me.as_str())) || !self.is_leader()
        {
            return None;
        }
        let update = self.clusterer.update(now_s, ugvs, uavs);
        let clusters = update
            .assignments
            .iter()
            .filter_map(|c| {
                Some(ClusterMsg {
                    ugv: AgentId::new(&c.ugv).ok()?,
                    centre: [c.centre.x, c.centre.y, c.centre.z],
                    members: c
                        .members
                        .iter()
                        .filter_map(|m| AgentId::new(m).ok())
                        .collect(),
                })
            })
            .collect();
        self.seq += 1;
        let a = Assignment {
            header: Header::new(self.me.clone(), self.seq, stamp),
            term,
            leader: self.me.clone(),
            clusters,
        };
        self.applied = Some(a.clone());
        Some(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> CoordinatorConfig {
        CoordinatorConfig {
            candidate: true,
            period_s: 1.0,
            start_after: Duration::ZERO,
            clustering: ClusterConfig::default(),
        }
    }

    fn id(s: &str) -> AgentId {
        AgentId::new(s).unwrap()
    }

    fn assignment(term: u64, leader: &str, ugv: &str, members: &[&str]) -> Assignment {
        Assignment {
            header: Header::new(id(leader), 1, Stamp::Tick(0)),
            term,
            leader: id(leader),
            clusters: vec![ClusterMsg {
                ugv: id(ugv),
                centre: [0.0; 3],
                members: members.iter().map(|m| id(m)).collect(),
            }],
        }
    }

    fn pos(id: &str, x: f64) -> (String, ClusterVec3) {
        (id.to_owned(), ClusterVec3::new(x, 0.0, 0.0))
    }

    #[test]
    fn a_lone_ugv_leads_computes_and_follows_its_own_assignment() {
        let mut c = Coord::new(id("ugv1"), &config(), true);
        let out = c.tick(Duration::ZERO);
        assert_eq!(
            out,
            vec![
                CoordOut::Elected { term: 1 },
                CoordOut::PublishDue { term: 1 }
            ]
        );
        let a = c
            .compute(
                1,
                0.0,
                Stamp::Tick(0),
                &[pos("ugv1", 0.0)],
                &[pos("uav1", 1.0), pos("uav2", 2.0)],
            )
            .unwrap();
        assert_eq!((a.term, a.leader.as_str()), (1, "ugv1"));
        assert_eq!(a.clusters[0].members.len(), 2);
        assert_eq!(c.applied_ref().unwrap().term, 1);
        // Not leading term 2: nothing computed.
        assert!(c.compute(2, 0.0, Stamp::Tick(0), &[], &[]).is_none());
    }

    #[test]
    fn the_service_owns_the_publish_schedule() {
        // Realtime: elected -> due; published -> not due; the election's
        // period -> due again.
        let mut c = Coord::new(id("ugv1"), &config(), false);
        assert!(!c.publish_due(), "a follower publishes nothing");
        c.tick(Duration::ZERO);
        assert!(c.publish_due() && c.just_elected());
        let a = c.publish(
            0.0,
            Stamp::UnixNanos(1),
            &[pos("ugv1", 0.0)],
            &[pos("uav1", 1.0)],
        );
        assert_eq!(a.map(|a| a.term), Some(1));
        assert!(!c.publish_due() && !c.just_elected());
        c.tick(Duration::from_millis(500));
        assert!(!c.publish_due(), "half a period");
        let out = c.tick(Duration::from_millis(1000));
        assert_eq!(out, vec![CoordOut::PublishDue { term: 1 }]);
        assert!(c.publish_due());

        // Lockstep: every clustering tick (1 s of 20 ms ticks = 50), and
        // at once when just elected.
        let mut c = Coord::new(id("ugv1"), &config(), true);
        c.tick(Duration::from_millis(20));
        assert_eq!(c.period_ticks(0.02), 50);
        assert!(c.due_at_tick(1, 0.02), "just elected");
        c.publish(0.02, Stamp::Tick(1), &[pos("ugv1", 0.0)], &[]);
        assert!(!c.due_at_tick(2, 0.02));
        assert!(c.due_at_tick(50, 0.02));
    }

    #[test]
    fn a_lockstep_follower_waits_for_the_leaders_assignment_of_a_clustering_tick() {
        let mut c = Coord::new(id("ugv2"), &config(), true);
        c.set_candidates(&["ugv1".to_owned()].into_iter().collect());
        c.tick(Duration::ZERO);
        assert_eq!(c.expected_leader().as_deref(), Some("ugv1"));
        assert!(!c.awaiting_assignment(49, 0.02), "not a clustering tick");
        assert!(c.awaiting_assignment(50, 0.02));
        let mut a = assignment(1, "ugv1", "ugv2", &[]);
        a.header.stamp = Stamp::Tick(50);
        c.assignment(a);
        assert!(!c.awaiting_assignment(50, 0.02));
        assert!(c.awaiting_assignment(100, 0.02), "the next one waits again");
    }

    #[test]
    fn a_follower_fences_and_refutes_at_most_once_per_period() {
        let mut c = Coord::new(id("ugv2"), &config(), true);
        c.candidate("ugv1", true);
        let out = c.assignment(assignment(5, "ugv1", "ugv2", &["uav1"]));
        assert_eq!(out, vec![CoordOut::Applied(Epoch::new(5, "ugv1"))]);
        // A stale leader's term 4: dropped, refuted with term 5.
        let out = c.assignment(assignment(4, "ugv0", "ugv2", &["uav9"]));
        match &out[..] {
            [CoordOut::Stale {
                refutation: Some(r),
                ..
            }] => assert_eq!(r.term, 5),
            other => panic!("{other:?}"),
        }
        assert_eq!(c.applied().unwrap().term, 5);
        // Again within the period: dropped, not refuted.
        let out = c.assignment(assignment(4, "ugv0", "ugv2", &["uav9"]));
        assert!(matches!(
            &out[..],
            [CoordOut::Stale {
                refutation: None,
                ..
            }]
        ));
        c.tick(Duration::from_secs(2));
        let out = c.assignment(assignment(4, "ugv0", "ugv2", &["uav9"]));
        assert!(matches!(
            &out[..],
            [CoordOut::Stale {
                refutation: Some(_),
                ..
            }]
        ));
    }

    #[test]
    fn a_new_leader_continues_from_the_followed_assignment() {
        let mut c = Coord::new(id("ugv2"), &config(), true);
        c.candidate("ugv1", true);
        // ugv1 put every UAV with ugv2, though uav3 is nearer ugv1.
        let mut a = assignment(3, "ugv1", "ugv2", &["uav1", "uav2", "uav3"]);
        a.clusters.push(ClusterMsg {
            ugv: id("ugv1"),
            centre: [0.0; 3],
            members: vec![],
        });
        c.assignment(a);
        let out = c.candidate("ugv1", false);
        assert_eq!(
            out,
            vec![
                CoordOut::Elected { term: 4 },
                CoordOut::PublishDue { term: 4 }
            ]
        );
        // The first update continues from the adopted split (E_m finite,
        // nothing beats it by the stable rule's 1 m margin) instead of
        // starting over as a fresh clusterer would.
        let next = c
            .compute(
                4,
                10.0,
                Stamp::Tick(500),
                &[pos("ugv1", 0.9), pos("ugv2", 0.0)],
                &[pos("uav1", 0.0), pos("uav2", 0.1), pos("uav3", 0.5)],
            )
            .unwrap();
        let mine = next
            .clusters
            .iter()
            .find(|c| c.ugv.as_str() == "ugv2")
            .unwrap();
        assert_eq!(mine.members.len(), 3, "{next:?}");
    }

    #[test]
    fn lockstep_roster_views_become_candidate_events() {
        let mut c = Coord::new(id("ugv2"), &config(), true);
        let live: BTreeSet<String> = ["ugv1".to_string(), "ugv3".to_string()].into();
        assert!(c.set_candidates(&live).is_empty());
        assert_eq!(c.candidates(), vec!["ugv1", "ugv2", "ugv3"]);
        let live: BTreeSet<String> = ["ugv3".to_string()].into();
        let out = c.set_candidates(&live);
        assert_eq!(out[0], CoordOut::Elected { term: 1 });
        assert_eq!(c.candidates(), vec!["ugv2", "ugv3"]);
    }
}
