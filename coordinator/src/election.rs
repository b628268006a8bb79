//! Coordinator election: which UGV computes the UAV clusters (DESIGN §5).
//!
//! The thesis ran the clustering on one central computer, a single point of
//! failure. Here every UGV agent (and, optionally, a ground station) is a
//! *candidate*, and the live candidate of highest rank leads. Zenoh
//! liveliness is the failure detector: the shell turns the appearance and
//! disappearance of `coord/candidate/<id>` tokens into [`Event`]s; this
//! module is the pure decision on top, with no clock and no IO, so every
//! transition can be asserted exactly.
//!
//! # Rank, terms and fencing
//!
//! * **Rank** is the candidate id in byte order: the *smallest* id leads
//!   (`ugv1` before `ugv2`). A ground station that should lead only when no
//!   UGV is left takes an id that sorts last (`zz-ground`).
//! * **Terms** number leaderships. A node that becomes leader takes a term
//!   one above the highest it has seen, so its assignments supersede every
//!   earlier one. A node's highest term never decreases.
//! * **Epochs** order assignments: `(term, leader)`, a higher term first,
//!   and at equal terms (two nodes elected themselves concurrently, e.g. at
//!   start-up before they saw each other) the higher-ranked leader. Every
//!   node applies an assignment only if its epoch is at least the highest
//!   it has seen (**fencing**), so a stale leader (paused, cut off, slow)
//!   is ignored, and a leader that sees a higher epoch steps down.
//! * A node that receives a stale assignment **refutes** it by republishing
//!   the highest one it holds ([`Action::Ignore`]), so a stale leader learns
//!   the current term even when nobody else is leading.
//! * After stepping down for a higher epoch, a node that is still the
//!   best-ranked candidate it can see takes over again with a fresh term:
//!   that is how two partitions' leaders converge to one after a heal (the
//!   lower-ranked one steps down because it now sees a better candidate;
//!   the better one outbids the other's term).
//!
//! A partition may have one leader per side (availability over
//! consistency); once the views agree, exactly one remains per connected
//! set. The property tests below check both claims over random event
//! sequences.

use std::cmp::Ordering;
use std::collections::BTreeSet;
use std::fmt;
use std::time::Duration;

use serde::Serialize;

/// A leadership: its term and its leader. Ordered for fencing (see the
/// module docs): term first, then rank (the smaller id is the greater
/// epoch).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize)]
pub struct Epoch {
    /// The election term, from 1.
    pub term: u64,
    /// The leader's id.
    pub leader: String,
}

impl Epoch {
    /// `(term, leader)`.
    pub fn new(term: u64, leader: impl Into<String>) -> Self {
        Self {
            term,
            leader: leader.into(),
        }
    }
}

impl Ord for Epoch {
    fn cmp(&self, other: &Self) -> Ordering {
        self.term
            .cmp(&other.term)
            .then_with(|| other.leader.cmp(&self.leader))
    }
}

impl PartialOrd for Epoch {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl fmt::Display for Epoch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "term {} ({})", self.term, self.leader)
    }
}

/// True when candidate `a` outranks `b` (leads if both are live).
pub fn outranks(a: &str, b: &str) -> bool {
    a < b
}

/// What the shell tells the machine.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    /// A candidate's liveliness token appeared (or it joined the lockstep
    /// roster). The own id is ignored: a candidate always counts itself.
    CandidateUp(String),
    /// A candidate's token went away.
    CandidateDown(String),
    /// An assignment arrived with this epoch (the node's own included).
    AssignmentSeen(Epoch),
    /// Time passed; `now` is monotonic from an arbitrary origin.
    Tick(Duration),
}

/// Why a leader stepped down.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "reason")]
pub enum StepDownReason {
    /// A live candidate of higher rank appeared.
    Outranked {
        /// The better candidate.
        by: String,
    },
    /// An assignment with a higher epoch arrived.
    HigherEpoch {
        /// The epoch seen.
        seen: Epoch,
    },
}

/// What the machine tells the shell to do, in order.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "action")]
pub enum Action {
    /// This node now leads with `term`: compute clusters and publish.
    BecomeLeader {
        /// The new term.
        term: u64,
    },
    /// This node no longer leads.
    StepDown {
        /// The term it led.
        term: u64,
        /// Why.
        why: StepDownReason,
    },
    /// Compute and publish an assignment with `term` now (on becoming
    /// leader, then every publish period).
    Publish {
        /// The leader's term.
        term: u64,
    },
    /// The assignment just seen passes fencing: apply it.
    Apply(Epoch),
    /// The assignment just seen is stale: drop it, and republish the
    /// assignment of `highest` (the shell rate-limits this) so that its
    /// sender learns it is stale. Without this refutation a leader that
    /// restarted (term 1) or healed out of a partition, and outranks the
    /// others, would lead forever with a term every follower ignores.
    Ignore {
        /// Its epoch.
        seen: Epoch,
        /// The highest epoch this node has seen.
        highest: Epoch,
    },
}

/// The node's configuration.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ElectionConfig {
    /// This node's id.
    pub me: String,
    /// Whether this node stands for election (UGV agents and ground
    /// stations do; a UGV can also be configured as follower only).
    pub candidate: bool,
    /// A leader republishes at least this often (the clustering period).
    pub publish_period: Duration,
    /// No self-election before this time: a node that just started first
    /// learns the live candidates and the current term (liveliness history,
    /// the next assignment) instead of grabbing a term-1 leadership that
    /// would only be refuted. Zero in lockstep, where views are exact.
    pub start_after: Duration,
}

/// The node's role.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "role")]
pub enum Role {
    /// Not leading.
    Follower,
    /// Leading with `term`.
    Leader {
        /// The term.
        term: u64,
    },
}

/// The election state of one node. Feed it with [`Election::handle`].
#[derive(Clone, Debug)]
pub struct Election {
    config: ElectionConfig,
    live: BTreeSet<String>,
    highest: Option<Epoch>,
    role: Role,
    now: Duration,
    next_publish: Duration,
}

impl Election {
    /// A follower that has seen nothing yet. Call
    /// [`Election::handle`] with any event (a `Tick` will do) to let a lone
    /// candidate elect itself.
    pub fn new(config: ElectionConfig) -> Self {
        Self {
            config,
            live: BTreeSet::new(),
            highest: None,
            role: Role::Follower,
            now: Duration::ZERO,
            next_publish: Duration::ZERO,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ElectionConfig {
        &self.config
    }

    /// The current role.
    pub fn role(&self) -> &Role {
        &self.role
    }

    /// Whether this node leads.
    pub fn is_leader(&self) -> bool {
        matches!(self.role, Role::Leader { .. })
    }

    /// The highest epoch seen (own leaderships included).
    pub fn highest(&self) -> Option<&Epoch> {
        self.highest.as_ref()
    }

    /// The live candidates this node knows of, itself included if it is
    /// one, best first.
    pub fn candidates(&self) -> Vec<String> {
        let mut all = self.live.clone();
        if self.config.candidate {
            all.insert(self.config.me.clone());
        }
        all.into_iter().collect()
    }

    /// The live candidate that should lead, as this node sees it.
    pub fn expected_leader(&self) -> Option<String> {
        self.candidates().into_iter().next()
    }

    /// Applies one event; returns what to do, in order.
    pub fn handle(&mut self, event: Event) -> Vec<Action> {
        let mut out = Vec::new();
        match event {
            Event::CandidateUp(id) => {
                if id != self.config.me {
                    self.live.insert(id);
                }
            }
            Event::CandidateDown(id) => {
                self.live.remove(&id);
            }
            Event::AssignmentSeen(seen) => self.seen(seen, &mut out),
            Event::Tick(now) => {
                self.now = self.now.max(now);
            }
        }
        self.reevaluate(&mut out);
        if let Role::Leader { term } = self.role {
            let just_elected = matches!(out.last(), Some(Action::BecomeLeader { .. }));
            if just_elected || self.now >= self.next_publish {
                out.push(Action::Publish { term });
                self.next_publish = self.now + self.config.publish_period;
            }
        }
        out
    }

    fn seen(&mut self, seen: Epoch, out: &mut Vec<Action>) {
        match &self.highest {
            Some(h) if seen < *h => {
                out.push(Action::Ignore {
                    seen,
                    highest: h.clone(),
                });
                return;
            }
            Some(h) if seen == *h => {
                out.push(Action::Apply(seen));
                return;
            }
            _ => {}
        }
        // A new highest epoch (someone else's: our own are recorded when we
        // take them).
        if let Role::Leader { term } = self.role {
            out.push(Action::StepDown {
                term,
                why: StepDownReason::HigherEpoch { seen: seen.clone() },
            });
            self.role = Role::Follower;
        }
        self.highest = Some(seen.clone());
        out.push(Action::Apply(seen));
    }

    fn reevaluate(&mut self, out: &mut Vec<Action>) {
        let best = self.expected_leader();
        let me_best = self.config.candidate && best.as_deref() == Some(self.config.me.as_str());
        match self.role {
            Role::Leader { term } if !me_best => {
                let by = best.unwrap_or_default();
                out.push(Action::StepDown {
                    term,
                    why: StepDownReason::Outranked { by },
                });
                self.role = Role::Follower;
            }
            Role::Follower if me_best && self.now >= self.config.start_after => {
                let term = self.highest.as_ref().map_or(1, |h| h.term + 1);
                self.highest = Some(Epoch::new(term, self.config.me.clone()));
                self.role = Role::Leader { term };
                out.push(Action::BecomeLeader { term });
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD: Duration = Duration::from_millis(100);

    fn node(me: &str) -> Election {
        Election::new(ElectionConfig {
            me: me.into(),
            candidate: true,
            publish_period: PERIOD,
            start_after: Duration::ZERO,
        })
    }

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn epochs_order_by_term_then_rank() {
        assert!(Epoch::new(2, "ugv9") > Epoch::new(1, "ugv1"));
        assert!(Epoch::new(1, "ugv1") > Epoch::new(1, "ugv2"));
        assert_eq!(Epoch::new(3, "a").cmp(&Epoch::new(3, "a")), Ordering::Equal);
    }

    #[test]
    fn a_lone_candidate_elects_itself_with_term_1_and_publishes() {
        let mut n = node("ugv1");
        assert_eq!(
            n.handle(Event::Tick(ms(0))),
            vec![
                Action::BecomeLeader { term: 1 },
                Action::Publish { term: 1 }
            ]
        );
        assert_eq!(n.handle(Event::Tick(ms(50))), vec![]);
        assert_eq!(
            n.handle(Event::Tick(ms(100))),
            vec![Action::Publish { term: 1 }]
        );
        assert_eq!(n.highest(), Some(&Epoch::new(1, "ugv1")));
    }

    #[test]
    fn no_self_election_before_start_after() {
        let mut n = Election::new(ElectionConfig {
            me: "ugv1".into(),
            candidate: true,
            publish_period: PERIOD,
            start_after: ms(300),
        });
        assert_eq!(n.handle(Event::Tick(ms(0))), vec![]);
        assert_eq!(n.handle(Event::Tick(ms(299))), vec![]);
        // Learning the current term first means outbidding it.
        n.handle(Event::AssignmentSeen(Epoch::new(6, "ugv2")));
        assert_eq!(
            n.handle(Event::Tick(ms(300))),
            vec![
                Action::BecomeLeader { term: 7 },
                Action::Publish { term: 7 }
            ]
        );
    }

    #[test]
    fn a_non_candidate_never_leads() {
        let mut n = Election::new(ElectionConfig {
            me: "ugv1".into(),
            candidate: false,
            publish_period: PERIOD,
            start_after: Duration::ZERO,
        });
        assert_eq!(n.handle(Event::Tick(ms(0))), vec![]);
        assert_eq!(n.handle(Event::CandidateUp("ugv2".into())), vec![]);
        assert_eq!(n.expected_leader().as_deref(), Some("ugv2"));
    }

    #[test]
    fn a_lower_ranked_candidate_follows() {
        let mut n = node("ugv2");
        assert_eq!(n.handle(Event::CandidateUp("ugv1".into())), vec![]);
        assert_eq!(n.handle(Event::Tick(ms(0))), vec![]);
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(1, "ugv1"))),
            vec![Action::Apply(Epoch::new(1, "ugv1"))]
        );
        assert_eq!(n.role(), &Role::Follower);
    }

    #[test]
    fn losing_the_leader_elects_the_next_with_a_higher_term() {
        let mut n = node("ugv2");
        n.handle(Event::CandidateUp("ugv1".into()));
        n.handle(Event::CandidateUp("ugv3".into()));
        n.handle(Event::AssignmentSeen(Epoch::new(4, "ugv1")));
        n.handle(Event::Tick(ms(1000)));
        assert_eq!(
            n.handle(Event::CandidateDown("ugv1".into())),
            vec![
                Action::BecomeLeader { term: 5 },
                Action::Publish { term: 5 }
            ]
        );
        assert_eq!(n.highest(), Some(&Epoch::new(5, "ugv2")));
    }

    #[test]
    fn a_leader_steps_down_when_outranked() {
        let mut n = node("ugv2");
        n.handle(Event::Tick(ms(0)));
        assert!(n.is_leader());
        assert_eq!(
            n.handle(Event::CandidateUp("ugv1".into())),
            vec![Action::StepDown {
                term: 1,
                why: StepDownReason::Outranked { by: "ugv1".into() }
            }]
        );
        // ugv1 takes over above our term; we apply it.
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(2, "ugv1"))),
            vec![Action::Apply(Epoch::new(2, "ugv1"))]
        );
    }

    #[test]
    fn a_stale_assignment_is_ignored() {
        let mut n = node("ugv3");
        n.handle(Event::CandidateUp("ugv1".into()));
        n.handle(Event::AssignmentSeen(Epoch::new(7, "ugv2")));
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(6, "ugv1"))),
            vec![Action::Ignore {
                seen: Epoch::new(6, "ugv1"),
                highest: Epoch::new(7, "ugv2")
            }]
        );
        // Equal term, lower rank: also stale.
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(7, "ugv4"))),
            vec![Action::Ignore {
                seen: Epoch::new(7, "ugv4"),
                highest: Epoch::new(7, "ugv2")
            }]
        );
    }

    #[test]
    fn a_resumed_leader_with_an_old_term_steps_down_then_outbids() {
        // ugv1 led term 3, was paused; ugv2 took term 4. ugv1 resumes: it
        // still thinks it leads term 3 and sees ugv2's term 4.
        let mut n = node("ugv1");
        n.handle(Event::CandidateUp("ugv2".into()));
        n.handle(Event::AssignmentSeen(Epoch::new(2, "ugv2")));
        n.handle(Event::Tick(ms(0)));
        assert_eq!(n.role(), &Role::Leader { term: 3 });
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(4, "ugv2"))),
            vec![
                Action::StepDown {
                    term: 3,
                    why: StepDownReason::HigherEpoch {
                        seen: Epoch::new(4, "ugv2")
                    }
                },
                Action::Apply(Epoch::new(4, "ugv2")),
                Action::BecomeLeader { term: 5 },
                Action::Publish { term: 5 },
            ]
        );
        // Its own old term is now stale even to itself.
        assert!(matches!(
            n.handle(Event::AssignmentSeen(Epoch::new(3, "ugv1")))[..],
            [Action::Ignore { .. }]
        ));
    }

    #[test]
    fn the_own_echo_is_applied() {
        let mut n = node("ugv1");
        n.handle(Event::Tick(ms(0)));
        assert_eq!(
            n.handle(Event::AssignmentSeen(Epoch::new(1, "ugv1"))),
            vec![Action::Apply(Epoch::new(1, "ugv1"))]
        );
        assert!(n.is_leader());
    }

    #[test]
    fn concurrent_start_up_leaders_resolve_by_rank() {
        // Both elected themselves with term 1 before seeing each other.
        let mut a = node("ugv1");
        let mut b = node("ugv2");
        a.handle(Event::Tick(ms(0)));
        b.handle(Event::Tick(ms(0)));
        // Their tokens and assignments cross.
        let a1 = a.handle(Event::CandidateUp("ugv2".into()));
        assert_eq!(a1, vec![]);
        let b1 = b.handle(Event::CandidateUp("ugv1".into()));
        assert!(matches!(b1[..], [Action::StepDown { term: 1, .. }]));
        assert!(matches!(
            a.handle(Event::AssignmentSeen(Epoch::new(1, "ugv2")))[..],
            [Action::Ignore { .. }]
        ));
        assert_eq!(
            b.handle(Event::AssignmentSeen(Epoch::new(1, "ugv1"))),
            vec![Action::Apply(Epoch::new(1, "ugv1"))]
        );
        assert!(a.is_leader() && !b.is_leader());
    }
}

#[cfg(test)]
mod properties {
    //! A whole fleet of [`Election`]s over a simulated network: random
    //! partitions, heals, crashes, restarts and message loss, with views
    //! delivered as liveliness would.

    use std::collections::{BTreeMap, VecDeque};

    use proptest::prelude::*;

    use super::*;

    #[derive(Clone, Debug)]
    enum Op {
        /// Move node `n` to group `g` (the groups are the partitions).
        Move(usize, usize),
        /// Crash node `n` (its state is lost) or bring it back fresh.
        Toggle(usize),
        /// Advance time by this many ms and let everyone tick.
        Advance(u64),
        /// Deliver up to this many queued messages.
        Deliver(usize),
        /// Drop the oldest queued message.
        Lose,
    }

    fn op(n: usize) -> impl Strategy<Value = Op> {
        prop_oneof![
            (0..n, 0..3usize).prop_map(|(a, g)| Op::Move(a, g)),
            (0..n).prop_map(Op::Toggle),
            (1..300u64).prop_map(Op::Advance),
            (1..20usize).prop_map(Op::Deliver),
            Just(Op::Lose),
        ]
    }

    struct Net {
        ids: Vec<String>,
        nodes: Vec<Option<Election>>,
        group: Vec<usize>,
        /// What each node's liveliness view currently holds.
        view: Vec<BTreeSet<usize>>,
        queue: VecDeque<(usize, Epoch)>,
        now: Duration,
        /// Highest term each node id ever reported (across restarts the
        /// node starts over; the invariant is per incarnation).
        last_highest: Vec<u64>,
    }

    impl Net {
        fn new(n: usize) -> Self {
            let ids: Vec<String> = (0..n).map(|i| format!("ugv{i}")).collect();
            let nodes = ids
                .iter()
                .map(|id| {
                    Some(Election::new(ElectionConfig {
                        me: id.clone(),
                        candidate: true,
                        publish_period: Duration::from_millis(100),
                        start_after: Duration::ZERO,
                    }))
                })
                .collect();
            Self {
                ids,
                nodes,
                group: vec![0; n],
                view: vec![BTreeSet::new(); n],
                queue: VecDeque::new(),
                now: Duration::ZERO,
                last_highest: vec![0; n],
            }
        }

        fn reachable(&self, a: usize, b: usize) -> bool {
            self.nodes[a].is_some() && self.nodes[b].is_some() && self.group[a] == self.group[b]
        }

        fn feed(&mut self, i: usize, e: Event) {
            let Some(node) = self.nodes[i].as_mut() else {
                return;
            };
            let actions = node.handle(e);
            let highest = node.highest().map_or(0, |h| h.term);
            assert!(
                highest >= self.last_highest[i],
                "{}: term went down {} -> {highest}",
                self.ids[i],
                self.last_highest[i]
            );
            self.last_highest[i] = highest;
            for a in actions {
                let e = match a {
                    Action::Publish { term } => Epoch::new(term, self.ids[i].clone()),
                    // The refutation: the highest assignment, republished.
                    Action::Ignore { highest, .. } => highest,
                    _ => continue,
                };
                for j in 0..self.ids.len() {
                    if self.reachable(i, j) {
                        self.queue.push_back((j, e.clone()));
                    }
                }
            }
        }

        /// Liveliness: every node's view becomes the candidates it can
        /// reach, as up/down events.
        fn sync_views(&mut self) {
            for i in 0..self.ids.len() {
                let want: BTreeSet<usize> = (0..self.ids.len())
                    .filter(|&j| j != i && self.reachable(i, j))
                    .collect();
                let have = self.view[i].clone();
                for &j in want.difference(&have) {
                    let id = self.ids[j].clone();
                    self.feed(i, Event::CandidateUp(id));
                }
                for &j in have.difference(&want) {
                    let id = self.ids[j].clone();
                    self.feed(i, Event::CandidateDown(id));
                }
                self.view[i] = if self.nodes[i].is_some() {
                    want
                } else {
                    BTreeSet::new()
                };
            }
        }

        fn apply(&mut self, op: &Op) {
            match *op {
                Op::Move(a, g) => self.group[a] = g,
                Op::Toggle(a) => {
                    self.nodes[a] = match self.nodes[a] {
                        Some(_) => None,
                        None => Some(Election::new(ElectionConfig {
                            me: self.ids[a].clone(),
                            candidate: true,
                            publish_period: Duration::from_millis(100),
                            start_after: Duration::ZERO,
                        })),
                    };
                    self.last_highest[a] = 0;
                    self.view[a].clear();
                }
                Op::Advance(ms) => {
                    self.now += Duration::from_millis(ms);
                    for i in 0..self.ids.len() {
                        self.feed(i, Event::Tick(self.now));
                    }
                }
                Op::Deliver(k) => {
                    for _ in 0..k {
                        let Some((j, e)) = self.queue.pop_front() else {
                            break;
                        };
                        self.feed(j, Event::AssignmentSeen(e));
                    }
                }
                Op::Lose => {
                    self.queue.pop_front();
                }
            }
            self.sync_views();
        }

        /// No more faults: views settle, leaders publish a few periods,
        /// everything is delivered.
        fn settle(&mut self) {
            self.sync_views();
            for _ in 0..5 {
                self.now += Duration::from_millis(100);
                for i in 0..self.ids.len() {
                    self.feed(i, Event::Tick(self.now));
                }
                while let Some((j, e)) = self.queue.pop_front() {
                    self.feed(j, Event::AssignmentSeen(e));
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Terms never decrease at any node (asserted on every event), and
        /// once events stop there is exactly one leader per connected set,
        /// the best-ranked member, and every member's highest epoch is its.
        #[test]
        fn one_leader_per_connected_set(n in 2..6usize, ops in prop::collection::vec(op(5), 0..80)) {
            let mut net = Net::new(n);
            net.sync_views();
            for o in &ops {
                let o = match o {
                    Op::Move(a, g) => Op::Move(a % n, *g),
                    Op::Toggle(a) => Op::Toggle(a % n),
                    other => other.clone(),
                };
                net.apply(&o);
            }
            net.settle();
            let mut sets: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
            for i in 0..n {
                if net.nodes[i].is_some() {
                    sets.entry(net.group[i]).or_default().push(i);
                }
            }
            for members in sets.values() {
                let leaders: Vec<usize> = members
                    .iter()
                    .copied()
                    .filter(|&i| net.nodes[i].as_ref().is_some_and(Election::is_leader))
                    .collect();
                prop_assert_eq!(leaders.len(), 1, "set {:?}", members);
                let leader = leaders[0];
                prop_assert_eq!(leader, members[0], "not the best-ranked");
                let epoch = net.nodes[leader].as_ref().unwrap().highest().cloned();
                for &i in members {
                    prop_assert_eq!(net.nodes[i].as_ref().unwrap().highest().cloned(), epoch.clone());
                }
            }
        }
    }
}
