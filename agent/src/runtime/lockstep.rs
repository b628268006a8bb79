//! The lockstep tick gate, for the simulator's mesh lockstep mode.
//!
//! Why a core of its own: in lockstep the simbridge publishes tick `t` and
//! waits for every agent's command for `t`. Each agent publishes its pose
//! stamped `t` and computes `t` from its neighbours' poses of tick `t − 1`
//! or later (the one-tick neighbour delay of DESIGN §6: the mesh cannot do
//! better without a second round trip). Computing too early would use a
//! neighbour's pose of `t − 2` and make the run depend on network timing;
//! waiting forever would hang the whole simulation on one dead agent. The
//! gate decides between the two, with the time handed in, so "waits",
//! "ready" and "timed out, missing b and c" are exact, testable answers.
//!
//! Use: when the own robot state for tick `t` arrives, the shell calls
//! [`TickGate::begin`] with the roster of agents expected (the own id in it
//! is ignored); every received pose calls [`TickGate::pose_seen`]; after
//! each event and on a timer the shell asks [`TickGate::ready`]:
//!
//! - [`GateState::Ready`]: every rostered agent has a pose stamped
//!   `≥ t − 1` (at tick 0: any pose, since there is no tick −1);
//! - [`GateState::TimedOut`]: `timeout` has passed since `begin` and some
//!   are still missing (listed, sorted): proceed without waiting longer and
//!   report them;
//! - [`GateState::Waiting`]: neither, or no tick has begun.
//!
//! Ready wins over timed out: a late pose that completes the set turns a
//! timed-out tick into a ready one. The answer is a function of the inputs,
//! so asking twice gives the same answer.
//!
//! Poses may arrive before the tick that needs them (a fast neighbour is
//! already at `t` while this agent is still at `t − 1`), so the gate keeps
//! the highest tick seen per id across ticks. It keeps at most `capacity`
//! ids; `begin` forgets ids not in the new roster. A `begin` with a tick
//! lower than the current one is a restarted simulation: every recorded
//! tick is forgotten, so poses of the previous run cannot satisfy the new
//! one. A `begin` with the current tick is a duplicate clock sample and
//! keeps the original start time (so duplicates cannot extend the
//! timeout).

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use super::{age, ConfigError};

/// Default per-tick timeout: 1 s.
pub const DEFAULT_TICK_TIMEOUT: Duration = Duration::from_secs(1);
/// Default number of ids the gate tracks.
pub const DEFAULT_GATE_CAPACITY: usize = 4096;

/// Gate settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GateConfig {
    /// How long after `begin` to stop waiting; `> 0`.
    pub timeout: Duration,
    /// The most ids tracked; `> 0`.
    pub capacity: usize,
}

impl Default for GateConfig {
    fn default() -> Self {
        Self {
            timeout: DEFAULT_TICK_TIMEOUT,
            capacity: DEFAULT_GATE_CAPACITY,
        }
    }
}

impl GateConfig {
    /// Checks `timeout > 0` and `capacity > 0`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.timeout.is_zero() {
            return Err(ConfigError::Duration {
                field: "lockstep.timeout",
                value: self.timeout,
                requirement: "must be > 0",
            });
        }
        if self.capacity == 0 {
            return Err(ConfigError::Count {
                field: "lockstep.capacity",
                value: self.capacity,
                requirement: "must be > 0",
            });
        }
        Ok(())
    }
}

/// Whether the current tick may be computed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GateState {
    /// Not yet (or no tick has begun).
    Waiting,
    /// Every rostered neighbour's pose is recent enough.
    Ready,
    /// The timeout expired; proceed without these ids (sorted).
    TimedOut {
        /// Rostered ids with no pose stamped `≥ t − 1`.
        missing: Vec<String>,
    },
}

/// What [`TickGate::begin`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Begin {
    /// A new tick started.
    Started,
    /// The same tick again (duplicate clock sample): nothing changed.
    Duplicate,
    /// A lower tick: the simulation restarted; recorded ticks forgotten.
    Restarted,
}

#[derive(Clone, Debug)]
struct Current {
    tick: u64,
    began_at: Duration,
    roster: BTreeSet<String>,
}

/// The lockstep gate. See the module docs for the rules.
#[derive(Clone, Debug)]
pub struct TickGate {
    own_id: String,
    config: GateConfig,
    current: Option<Current>,
    latest: BTreeMap<String, u64>,
}

impl TickGate {
    /// A gate for the agent `own_id`, with no tick begun.
    pub fn new(own_id: impl Into<String>, config: GateConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            own_id: own_id.into(),
            config,
            current: None,
            latest: BTreeMap::new(),
        })
    }

    /// The tick in progress, if any.
    pub fn tick(&self) -> Option<u64> {
        self.current.as_ref().map(|c| c.tick)
    }

    /// The highest tick seen from `id`.
    pub fn latest(&self, id: &str) -> Option<u64> {
        self.latest.get(id).copied()
    }

    /// Starts tick `tick` at `now`, expecting a pose from every id of
    /// `roster` other than this agent's own.
    pub fn begin(&mut self, tick: u64, roster: &[String], now: Duration) -> Begin {
        let outcome = match &self.current {
            Some(c) if c.tick == tick => return Begin::Duplicate,
            Some(c) if tick < c.tick => Begin::Restarted,
            _ => Begin::Started,
        };
        if outcome == Begin::Restarted {
            self.latest.clear();
        }
        let roster: BTreeSet<String> = roster
            .iter()
            .filter(|id| **id != self.own_id)
            .cloned()
            .collect();
        self.latest.retain(|id, _| roster.contains(id));
        self.current = Some(Current {
            tick,
            began_at: now,
            roster,
        });
        outcome
    }

    /// A pose from `id` stamped `tick` arrived. Returns whether it was
    /// recorded: the own id is not, nor a new id when `capacity` ids are
    /// already tracked. A lower tick than one already seen changes nothing
    /// but still counts as recorded.
    pub fn pose_seen(&mut self, id: &str, tick: u64) -> bool {
        if id == self.own_id {
            return false;
        }
        if let Some(t) = self.latest.get_mut(id) {
            *t = (*t).max(tick);
            return true;
        }
        if self.latest.len() >= self.config.capacity {
            return false;
        }
        self.latest.insert(id.to_owned(), tick);
        true
    }

    /// The rostered ids with no pose stamped `≥ t − 1`, sorted; empty when
    /// no tick has begun.
    pub fn missing(&self) -> Vec<String> {
        let Some(c) = &self.current else {
            return Vec::new();
        };
        let needed = c.tick.saturating_sub(1);
        c.roster
            .iter()
            .filter(|id| self.latest.get(*id).is_none_or(|t| *t < needed))
            .cloned()
            .collect()
    }

    /// Whether the current tick may be computed at `now`.
    pub fn ready(&self, now: Duration) -> GateState {
        let Some(c) = &self.current else {
            return GateState::Waiting;
        };
        let missing = self.missing();
        if missing.is_empty() {
            GateState::Ready
        } else if age(now, c.began_at) >= self.config.timeout {
            GateState::TimedOut { missing }
        } else {
            GateState::Waiting
        }
    }
}
