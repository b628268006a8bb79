//! The node's side of the coordinator service a UGV carries: feeding the
//! election, deciding when a leader publishes, and whether a following
//! UGV's lockstep tick waits for the leader's assignment.
//!
//! Why here and not in the service: the service
//! ([`flockmesh_coordinator::service::Coord`]) decides who leads and what
//! the clusters are; *when* the node clusters depends on the node's timing
//! (every clustering tick of the simulation clock in lockstep, the
//! election's period in realtime) and *on what* (the poses of the tick the
//! step uses, or the fresh ones).

use std::collections::BTreeSet;
use std::time::Duration;

use flockmesh_coordinator::election::StepDownReason;
use flockmesh_coordinator::service::{Coord, CoordOut};
use flockmesh_schemas::{Assignment, Stamp};

use super::control::Heard;
use super::{Event, Node, Now, Output};
use crate::law::Vec3;
use crate::runtime::neighbours::PoseSample;
use crate::step::RobotKind;

/// Robots' positions by id.
type Positions = Vec<(String, Vec3)>;

/// The coordinator's news, for the log.
#[derive(Clone, Debug, PartialEq)]
pub enum CoordEvent {
    /// This UGV now leads.
    Elected {
        /// Its term.
        term: u64,
    },
    /// This UGV stopped leading.
    SteppedDown {
        /// The term it led.
        term: u64,
        /// Why.
        why: StepDownReason,
    },
    /// An assignment of an older term arrived; the one this UGV follows
    /// was republished so its sender learns the current term.
    Refuted {
        /// The stale assignment's epoch.
        seen: String,
        /// The highest epoch known.
        highest: String,
    },
}

impl Node {
    /// Carries out the service's outputs; publishing a computed assignment
    /// is left to the caller (it has the positions).
    pub(super) fn coord_outs(&mut self, outs: Vec<CoordOut>) {
        for out in outs {
            match out {
                CoordOut::Elected { term } => {
                    self.event(Event::Coord(CoordEvent::Elected { term }));
                }
                CoordOut::SteppedDown { term, why } => {
                    self.event(Event::Coord(CoordEvent::SteppedDown { term, why }));
                }
                CoordOut::PublishDue { .. } => {}
                CoordOut::Applied(epoch) => tracing::debug!(%epoch, "following a new assignment"),
                CoordOut::Stale {
                    seen,
                    highest,
                    refutation,
                } => {
                    tracing::debug!(%seen, %highest, "stale assignment dropped");
                    if let Some(a) = refutation {
                        self.event(Event::Coord(CoordEvent::Refuted {
                            seen: seen.to_string(),
                            highest: highest.to_string(),
                        }));
                        self.out.push(Output::Assignment(a));
                    }
                }
            }
        }
    }

    /// An assignment sample.
    pub(super) fn assignment(&mut self, key: &str, bytes: &[u8]) {
        if self.coord.is_none() {
            return; // UAVs follow no assignment
        }
        if self.loss.drop_next() {
            return;
        }
        let Some(a) = self.decode::<Assignment>(key, bytes) else {
            return;
        };
        if let Some(c) = self.coord.as_mut() {
            let outs = c.assignment(a);
            self.coord_outs(outs);
        }
        // Lockstep: elected (after a refutation) once this tick's
        // coordinator step ran: publish for this tick now, the followers
        // are waiting for it.
        let done = self.lockstep.pending().is_some_and(|p| p.coord_done);
        let elected = self.coord.as_ref().is_some_and(Coord::just_elected);
        if elected && done {
            self.lockstep_publish();
        }
    }

    /// As leader: cluster and publish (the schedule's flags clear).
    fn publish_computed(
        &mut self,
        now_s: f64,
        stamp: Stamp,
        ugvs: &[(String, Vec3)],
        uavs: &[(String, Vec3)],
    ) {
        let Some(c) = self.coord.as_mut() else {
            return;
        };
        if let Some(a) = c.publish(now_s, stamp, ugvs, uavs) {
            tracing::trace!(
                term = a.term,
                clusters = a.clusters.len(),
                "publishing an assignment"
            );
            self.out.push(Output::Assignment(a));
        }
    }

    /// The UGVs (this one first) and the UAVs of `others`.
    fn split(&self, others: &[(String, PoseSample)], own: Vec3) -> (Positions, Positions) {
        let mut ugvs = vec![(self.config.id.as_str().to_owned(), own)];
        let mut uavs = Vec::new();
        for (id, s) in others {
            match s.kind {
                RobotKind::Ugv => ugvs.push((id.clone(), s.q)),
                RobotKind::Uav => uavs.push((id.clone(), s.q)),
            }
        }
        (ugvs, uavs)
    }

    /// Realtime, each step: the election's clock, and a leader publishes
    /// when the election says (its period) or just elected, from the
    /// fresh poses.
    pub(super) fn realtime_coord(&mut self, heard: &Heard, now: Now) {
        let Some(c) = self.coord.as_mut() else {
            return;
        };
        let outs = c.tick(now.mono);
        self.coord_outs(outs);
        if !self.coord.as_ref().is_some_and(Coord::publish_due) {
            return;
        }
        let Some(state) = &self.own else {
            return;
        };
        let (ugvs, uavs) = self.split(&heard.others, Vec3::from(state.q));
        let stamp = Stamp::UnixNanos(now.unix_nanos);
        self.publish_computed(now.mono.as_secs_f64(), stamp, &ugvs, &uavs);
    }

    /// Lockstep, once per tick when the poses are in: the election sees the
    /// roster's UGVs as the live candidates, and a leader publishes on
    /// every clustering tick (and at once when just elected), from the
    /// same positions and at the same ticks as the pure runner.
    pub(super) fn lockstep_coord(&mut self, others: &[(String, PoseSample)]) {
        self.lockstep.set_coord_done();
        let Some(p) = self.lockstep.pending() else {
            return;
        };
        let (tick, t_s, dt_s) = (p.clock.tick, p.clock.t_s, p.clock.dt_s);
        let Some(c) = self.coord.as_mut() else {
            return;
        };
        let live: BTreeSet<String> = others
            .iter()
            .filter(|(_, s)| s.kind == RobotKind::Ugv)
            .map(|(id, _)| id.clone())
            .collect();
        let mut outs = c.set_candidates(&live);
        outs.extend(c.tick(Duration::from_secs_f64(t_s.max(0.0))));
        self.coord_outs(outs);
        let due = self
            .coord
            .as_mut()
            .is_some_and(|c| c.due_at_tick(tick, dt_s));
        if due {
            self.lockstep_publish();
        }
    }

    /// Lockstep, as leader: cluster the pending tick's positions and
    /// publish stamped with that tick.
    fn lockstep_publish(&mut self) {
        let Some(p) = self.lockstep.pending() else {
            return;
        };
        let (tick, t_s) = (p.clock.tick, p.clock.t_s);
        let others = self.lockstep.others();
        let own = match (self.lockstep.own_pose(), &self.own) {
            (Some(s), _) => s.q,
            (None, Some(state)) => Vec3::from(state.q),
            (None, None) => return,
        };
        let (ugvs, uavs) = self.split(&others, own);
        self.publish_computed(t_s, Stamp::Tick(tick), &ugvs, &uavs);
    }

    /// Lockstep: a following UGV on a clustering tick has not yet received
    /// the expected leader's assignment of this tick.
    pub(super) fn awaiting_assignment(&self) -> bool {
        let (Some(p), Some(c)) = (self.lockstep.pending(), &self.coord) else {
            return false;
        };
        c.awaiting_assignment(p.clock.tick, p.clock.dt_s)
    }
}
