//! The lockstep protocol of one agent, as a pure state machine.
//!
//! Why a state machine of its own: in lockstep the simulation clock, not
//! the wall clock, decides what a tick computes. A tick `t` starts when
//! the clock's sample for `t` arrives (step a: the agent publishes its pose
//! stamped `t`), waits until the pose of tick `t − neighbour_delay_ticks`
//! of every roster member that was in the roster then is here (b), and is
//! then computed from exactly those poses (c–d) — never from whichever
//! poses happened to be fast. The wall clock only paces a warning for a
//! tick that waits long ([`Lockstep::overdue`]); it never changes what
//! the tick computes. ARCHITECTURE.md has the whole protocol; this type
//! holds its state and [`crate::runtime::node::Node`] drives it.
//!
//! No clock, no IO: the caller hands in the time.

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;

use flockmesh_schemas::{Cell, SimClock};

use crate::runtime::buffer::{self, PoseBuffer};
use crate::runtime::neighbours::PoseSample;

/// A tick waiting for its neighbours' poses (and, for a UGV on a
/// clustering tick, for the leader's assignment of the tick).
#[derive(Clone, Debug, PartialEq)]
pub struct Pending {
    /// The clock sample that started the tick (shared with the buffer and,
    /// in a host, with the other agents of the process).
    pub clock: Arc<SimClock>,
    /// The tick whose poses the step uses (`tick − delay`).
    pub needed: u64,
    /// Whose pose of `needed` the tick uses and waits for
    /// ([`PoseBuffer::required`]), in roster order.
    pub required: Vec<String>,
    /// Those of `required` whose pose is not here yet: a tick of a large
    /// roster must not rescan it at every arrival.
    pub missing: BTreeSet<String>,
    /// When to say (again) that the tick is still waiting.
    pub deadline: Duration,
    /// The coordinator already ran for this tick.
    pub coord_done: bool,
}

/// What a clock sample did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Begin {
    /// A repeat of the tick just finished: nothing to do.
    Duplicate,
    /// This agent is not in the tick's roster (paused, restarted, or
    /// behind): nobody waits for it and it computes nothing.
    OffRoster,
    /// The tick started; publish the own pose stamped with it.
    Started {
        /// The clock went backwards: the simulation restarted and the
        /// buffered poses were forgotten.
        restarted: bool,
    },
}

/// A tick that has waited past its deadline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Overdue {
    /// The waiting tick.
    pub tick: u64,
    /// The tick whose poses it waits for.
    pub poses_of_tick: u64,
    /// Who has not delivered that pose yet.
    pub missing: Vec<String>,
}

/// The lockstep state of one agent.
#[derive(Clone, Debug)]
pub struct Lockstep {
    me: String,
    delay_ticks: u64,
    timeout: Duration,
    buffer: PoseBuffer,
    pending: Option<Pending>,
    last_tick: Option<u64>,
    dt_s: f64,
    /// The tick stamp of the latest own state, and whether the failsafe
    /// has been told of it.
    own_tick: Option<(u64, bool)>,
    /// A sharded UAV: wait only for the roster members in the cells
    /// around the own one (when the clock carries cells).
    by_cells: bool,
}

impl Lockstep {
    /// The protocol for agent `me`, reading poses `delay_ticks` old and
    /// warning after `timeout` of waiting.
    pub fn new(me: &str, delay_ticks: u64, timeout: Duration) -> Self {
        Self {
            me: me.to_owned(),
            delay_ticks,
            timeout,
            // A delay of k ticks reads poses k ticks old: keep them.
            buffer: PoseBuffer::new(
                buffer::DEFAULT_DEPTH + usize::try_from(delay_ticks).unwrap_or(0),
            ),
            pending: None,
            last_tick: None,
            dt_s: 0.0,
            own_tick: None,
            by_cells: false,
        }
    }

    /// Waits only for the members in the 3 × 3 cells around the own one
    /// when the clock carries cells (a UAV in the sharded layout, which
    /// receives no other poses); a UGV, which clusters the whole fleet,
    /// keeps waiting for everyone.
    pub fn by_cells(mut self, on: bool) -> Self {
        self.by_cells = on;
        self
    }

    /// The latest clock tick (0 before the first).
    pub fn tick(&self) -> u64 {
        self.last_tick.unwrap_or(0)
    }

    /// Simulated time at the latest tick: what the failsafe reads in
    /// lockstep, so a state stamped for tick k is fresh at tick k however
    /// long the machine took to get there.
    pub fn time(&self) -> Duration {
        sim_time(self.tick(), self.dt_s)
    }

    /// The tick waiting for poses, if any.
    pub fn pending(&self) -> Option<&Pending> {
        self.pending.as_ref()
    }

    /// Marks the pending tick's coordinator step as done.
    pub fn set_coord_done(&mut self) {
        if let Some(p) = self.pending.as_mut() {
            p.coord_done = true;
        }
    }

    /// When the pending tick's next warning is due.
    pub fn deadline(&self) -> Option<Duration> {
        self.pending.as_ref().map(|p| p.deadline)
    }

    /// A clock sample arrived at `now` (a).
    pub fn begin(&mut self, clock: Arc<SimClock>, now: Duration) -> Begin {
        let restarted = self.last_tick.is_some_and(|t| clock.tick < t);
        if restarted {
            self.buffer.clear();
        }
        if self.last_tick == Some(clock.tick) && self.pending.is_none() {
            return Begin::Duplicate;
        }
        self.last_tick = Some(clock.tick);
        self.dt_s = clock.dt_s;
        let t = clock.tick;
        self.buffer.record_roster(t, clock.clone());
        let Ok(me) = clock
            .roster
            .binary_search_by(|id| id.as_str().cmp(&self.me))
        else {
            // What this agent does when it rejoins must not depend on how
            // many ticks went by while it could not keep up.
            self.pending = None;
            return Begin::OffRoster;
        };
        // The own cell this tick: the pure runner looks for neighbours
        // around the own current position, whatever the delay.
        let near: Option<[Cell; 9]> = match clock.cells.get(me) {
            Some(Some(cell)) if self.by_cells => Some(cell.neighbourhood()),
            _ => None,
        };
        let needed = t.saturating_sub(self.delay_ticks);
        let required = self
            .buffer
            .required(&clock.roster, &self.me, needed, near.as_ref());
        let missing = self
            .buffer
            .missing(&required, needed)
            .into_iter()
            .map(str::to_owned)
            .collect();
        self.pending = Some(Pending {
            clock,
            needed,
            required,
            missing,
            deadline: now + self.timeout,
            coord_done: false,
        });
        Begin::Started { restarted }
    }

    /// Keeps `id`'s pose of `tick` (the own one too: a leader clusters
    /// every robot's position of the same, possibly delayed, tick).
    pub fn insert(&mut self, id: &str, tick: u64, sample: PoseSample) {
        self.buffer.insert(id, tick, sample);
        if let Some(p) = self.pending.as_mut() {
            if p.needed == tick {
                p.missing.remove(id);
            }
        }
    }

    /// The own pose of the pending tick's `needed`, if it was kept.
    pub fn own_pose(&self) -> Option<&PoseSample> {
        let p = self.pending.as_ref()?;
        self.buffer.get(&self.me, p.needed)
    }

    /// Every pose the pending tick waits for is here (b).
    pub fn poses_in(&self) -> bool {
        self.pending.as_ref().is_some_and(|p| p.missing.is_empty())
    }

    /// The pending tick's required poses, in roster order.
    pub fn others(&self) -> Vec<(String, PoseSample)> {
        let Some(p) = &self.pending else {
            return Vec::new();
        };
        p.required
            .iter()
            .filter_map(|id| self.buffer.get(id, p.needed).map(|s| (id.clone(), *s)))
            .collect()
    }

    /// Ends the pending tick (it is being computed).
    pub fn finish(&mut self) -> Option<Pending> {
        self.pending.take()
    }

    /// At `now`, past the pending tick's deadline: who it waits for, and
    /// the next deadline set. A tick computed without them would be
    /// another simulation, not a slower one, so it keeps waiting.
    pub fn overdue(&mut self, now: Duration) -> Option<Overdue> {
        let p = self.pending.as_mut()?;
        if now < p.deadline {
            return None;
        }
        p.deadline = now + self.timeout;
        let p = self.pending.as_ref()?;
        Some(Overdue {
            tick: p.clock.tick,
            poses_of_tick: p.needed,
            missing: p
                .required
                .iter()
                .filter(|id| p.missing.contains(*id))
                .cloned()
                .collect(),
        })
    }

    /// An own state stamped for `tick` arrived.
    pub fn own_state(&mut self, tick: u64) {
        self.own_tick = Some((tick, false));
    }

    /// The time of an own state the failsafe has not been told of yet
    /// (told now).
    pub fn untold_own_state(&mut self) -> Option<Duration> {
        match self.own_tick {
            Some((t, false)) => {
                self.own_tick = Some((t, true));
                Some(sim_time(t, self.dt_s))
            }
            _ => None,
        }
    }
}

/// Simulated time at `tick` with steps of `dt_s`.
pub fn sim_time(tick: u64, dt_s: f64) -> Duration {
    Duration::try_from_secs_f64(tick as f64 * dt_s).unwrap_or(Duration::ZERO)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::Vec3;
    use crate::step::RobotKind;
    use flockmesh_schemas::{AgentId, Header, Stamp};

    fn clock(tick: u64, roster: &[&str]) -> Arc<SimClock> {
        Arc::new(SimClock {
            header: Header::new(AgentId::new("simbridge").unwrap(), tick, Stamp::Tick(tick)),
            tick,
            t_s: tick as f64 * 0.02,
            dt_s: 0.02,
            roster: roster.iter().map(|r| AgentId::new(*r).unwrap()).collect(),
            cells: Vec::new(),
        })
    }

    fn sample(x: f64, tick: u64) -> PoseSample {
        PoseSample {
            kind: RobotKind::Uav,
            q: Vec3::new(x, 0.0, 1.0),
            p: Vec3::zeros(),
            yaw_rad: 0.0,
            seq: tick + 1,
            stamp: Stamp::Tick(tick),
            phase: flockmesh_schemas::FlightPhase::Flying,
        }
    }

    const S: Duration = Duration::from_secs(1);

    #[test]
    fn a_tick_waits_for_every_roster_pose_of_the_delayed_tick() {
        let mut l = Lockstep::new("a", 1, S);
        assert_eq!(
            l.begin(clock(0, &["a", "b"]), Duration::ZERO),
            Begin::Started { restarted: false }
        );
        // Tick 0 with a delay of 1 needs tick 0's poses (saturating).
        assert_eq!(l.pending().unwrap().required, vec!["b".to_owned()]);
        assert!(!l.poses_in());
        l.insert("b", 0, sample(1.0, 0));
        assert!(l.poses_in());
        assert_eq!(l.others(), vec![("b".to_owned(), sample(1.0, 0))]);
        assert_eq!(l.finish().unwrap().needed, 0);
        assert_eq!(
            l.begin(clock(1, &["a", "b"]), Duration::ZERO),
            Begin::Started { restarted: false }
        );
        // Tick 1 reads tick 0: already here.
        assert!(l.poses_in());
        l.insert("b", 1, sample(1.1, 1));
        assert_eq!(l.others(), vec![("b".to_owned(), sample(1.0, 0))]);
    }

    #[test]
    fn an_agent_off_the_roster_computes_nothing_and_a_repeat_is_a_duplicate() {
        let mut l = Lockstep::new("a", 0, S);
        assert_eq!(l.begin(clock(3, &["b"]), Duration::ZERO), Begin::OffRoster);
        assert_eq!(l.pending(), None);
        assert_eq!(l.tick(), 3);
        assert_eq!(
            l.begin(clock(4, &["a", "b"]), Duration::ZERO),
            Begin::Started { restarted: false }
        );
        l.insert("b", 4, sample(1.0, 4));
        l.finish();
        assert_eq!(
            l.begin(clock(4, &["a", "b"]), Duration::ZERO),
            Begin::Duplicate
        );
        assert_eq!(l.pending(), None);
    }

    #[test]
    fn a_clock_that_goes_back_forgets_the_buffered_poses() {
        let mut l = Lockstep::new("a", 0, S);
        l.begin(clock(5, &["a", "b"]), Duration::ZERO);
        l.insert("b", 2, sample(1.0, 2));
        assert_eq!(
            l.begin(clock(2, &["a", "b"]), Duration::ZERO),
            Begin::Started { restarted: true }
        );
        assert!(!l.poses_in(), "the pose of the old run's tick 2 is gone");
    }

    #[test]
    fn an_overdue_tick_names_who_is_missing_and_keeps_waiting() {
        let mut l = Lockstep::new("a", 0, S);
        l.begin(clock(7, &["a", "b", "c"]), Duration::from_secs(10));
        l.insert("c", 7, sample(2.0, 7));
        assert_eq!(l.deadline(), Some(Duration::from_secs(11)));
        assert_eq!(l.overdue(Duration::from_millis(10_999)), None);
        assert_eq!(
            l.overdue(Duration::from_secs(11)),
            Some(Overdue {
                tick: 7,
                poses_of_tick: 7,
                missing: vec!["b".to_owned()],
            })
        );
        assert_eq!(l.deadline(), Some(Duration::from_secs(12)));
        assert!(l.pending().is_some(), "it still waits");
    }

    #[test]
    fn an_own_state_is_told_to_the_failsafe_once_in_simulated_time() {
        let mut l = Lockstep::new("a", 0, S);
        l.begin(clock(50, &["a"]), Duration::ZERO);
        l.own_state(50);
        assert_eq!(l.untold_own_state(), Some(Duration::from_secs(1)));
        assert_eq!(l.untold_own_state(), None);
        assert_eq!(l.time(), Duration::from_secs(1));
    }
}
