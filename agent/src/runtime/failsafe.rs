//! The failsafe supervisor: the agent's mode machine.
//!
//! Why a core of its own: what a robot should do when its own measurements
//! stop arriving, or when the mission station presses the emergency stop,
//! is a safety decision. It must not depend on how the Zenoh shell happens
//! to schedule its tasks, and it must be testable at exact instants ("hold
//! at 0.5 s, not at 0.499 s"). So the supervisor is a state machine fed
//! events with the time handed in, returning the mode and, when it changed,
//! a [`Transition`] with a [`Reason`] for logs and telemetry.
//!
//! Events: [`Supervisor::own_state`] (a fresh measurement of the own robot
//! arrived), [`Supervisor::estop`] (the mission station engaged or released
//! the stop) and [`Supervisor::tick`] (time passed). Each returns a
//! [`Decision`].
//!
//! Modes, with `age = now − last own state`:
//!
//! | mode | when | the robot |
//! |---|---|---|
//! | [`Mode::Estop`] | the stop is engaged (latched) | stops; a UAV lands |
//! | [`Mode::Stop`] | `age ≥ stop_after` (default 2 s) | stops; a UAV lands |
//! | [`Mode::Hold`] | `age ≥ hold_after` (default 0.5 s), or no own state ever | zero velocity; a UAV hovers |
//! | [`Mode::Track`] | otherwise | follows the control step |
//!
//! Rules:
//! - The emergency stop takes effect on the event that engages it and is
//!   **latched**: fresh own state does not leave `Estop`; only an explicit
//!   `estop(false)` does. After the release the mode follows the age rule
//!   (`Track` only if own state is fresh, else `Hold` or `Stop`).
//! - `Stop` is left as soon as a fresh own state arrives (straight to
//!   `Track`): the age rule is the only criterion, so there is no hidden
//!   timer to reason about.
//! - Before the first own state ever the mode is `Hold`, however long that
//!   takes. The agent has never measured its robot, so it cannot know
//!   whether it is flying; `Hold` commands zero velocity and leaves the
//!   robot's own link-loss failsafe in charge. `Stop` (land) is reserved
//!   for a robot the agent has seen and then lost.
//! - A `now` earlier than the last own state counts as age zero.

use std::fmt;
use std::time::Duration;

use super::{age, ConfigError};

/// Default: hold after 0.5 s without own state.
pub const DEFAULT_HOLD_AFTER: Duration = Duration::from_millis(500);
/// Default: stop (land) after 2 s without own state.
pub const DEFAULT_STOP_AFTER: Duration = Duration::from_secs(2);

/// Supervisor settings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SupervisorConfig {
    /// `Hold` once the own state is this old; `> 0`.
    pub hold_after: Duration,
    /// `Stop` once the own state is this old; `≥ hold_after`.
    pub stop_after: Duration,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            hold_after: DEFAULT_HOLD_AFTER,
            stop_after: DEFAULT_STOP_AFTER,
        }
    }
}

impl SupervisorConfig {
    /// Checks `0 < hold_after ≤ stop_after`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.hold_after.is_zero() {
            return Err(ConfigError::Duration {
                field: "failsafe.hold_after",
                value: self.hold_after,
                requirement: "must be > 0",
            });
        }
        if self.stop_after < self.hold_after {
            return Err(ConfigError::Duration {
                field: "failsafe.stop_after",
                value: self.stop_after,
                requirement: "must be >= failsafe.hold_after",
            });
        }
        Ok(())
    }
}

/// The agent's mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Normal formation control.
    Track,
    /// Own state is stale: zero velocity (a UAV hovers).
    Hold,
    /// Own state is lost: stop (a UAV lands).
    Stop,
    /// Emergency stop engaged: stop (a UAV lands); latched.
    Estop,
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Mode::Track => "track",
            Mode::Hold => "hold",
            Mode::Stop => "stop",
            Mode::Estop => "estop",
        })
    }
}

/// Why a transition happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    /// Own state is fresh again.
    OwnStateFresh {
        /// Age of the latest own state.
        age: Duration,
    },
    /// Own state is at least `hold_after` old.
    OwnStateStale {
        /// Age of the latest own state.
        age: Duration,
        /// The bound it reached.
        hold_after: Duration,
    },
    /// Own state is at least `stop_after` old.
    OwnStateLost {
        /// Age of the latest own state.
        age: Duration,
        /// The bound it reached.
        stop_after: Duration,
    },
    /// The mission station engaged the emergency stop.
    EstopEngaged,
    /// The mission station released the emergency stop; the new mode
    /// follows the own state's age.
    EstopReleased {
        /// Age of the latest own state; `None` if none ever arrived.
        own_state_age: Option<Duration>,
    },
}

impl fmt::Display for Reason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reason::OwnStateFresh { age } => write!(f, "own state fresh (age {age:?})"),
            Reason::OwnStateStale { age, hold_after } => {
                write!(
                    f,
                    "own state stale: age {age:?} >= hold_after {hold_after:?}"
                )
            }
            Reason::OwnStateLost { age, stop_after } => {
                write!(
                    f,
                    "own state lost: age {age:?} >= stop_after {stop_after:?}"
                )
            }
            Reason::EstopEngaged => f.write_str("emergency stop engaged"),
            Reason::EstopReleased {
                own_state_age: Some(age),
            } => write!(f, "emergency stop released (own state age {age:?})"),
            Reason::EstopReleased {
                own_state_age: None,
            } => f.write_str("emergency stop released (no own state yet)"),
        }
    }
}

/// A change of mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Transition {
    /// The mode before.
    pub from: Mode,
    /// The mode after.
    pub to: Mode,
    /// Why.
    pub reason: Reason,
    /// When (the `now` of the event that caused it).
    pub at: Duration,
}

impl fmt::Display for Transition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} -> {}: {}", self.from, self.to, self.reason)
    }
}

/// The supervisor's answer to an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    /// The mode now in force.
    pub mode: Mode,
    /// The change this event caused, if any.
    pub transition: Option<Transition>,
}

/// The mode machine. See the module docs for the rules.
#[derive(Clone, Debug)]
pub struct Supervisor {
    config: SupervisorConfig,
    mode: Mode,
    last_own_state: Option<Duration>,
    estop_latched: bool,
}

impl Supervisor {
    /// A supervisor in `Hold` (no own state yet), stop not engaged.
    pub fn new(config: SupervisorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            mode: Mode::Hold,
            last_own_state: None,
            estop_latched: false,
        })
    }

    /// The settings.
    pub fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// The mode in force (as of the last event).
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether the emergency stop is latched.
    pub fn estop_latched(&self) -> bool {
        self.estop_latched
    }

    /// Age of the latest own state at `now`; `None` if none ever arrived.
    pub fn own_state_age(&self, now: Duration) -> Option<Duration> {
        self.last_own_state.map(|t| age(now, t))
    }

    /// A fresh measurement of the own robot arrived at `now`.
    pub fn own_state(&mut self, now: Duration) -> Decision {
        // Keep the latest: a `now` that went backwards must not make the
        // state look older than it is.
        self.last_own_state = Some(self.last_own_state.map_or(now, |t| t.max(now)));
        self.evaluate(now, None)
    }

    /// The mission station engaged (`true`) or released (`false`) the
    /// emergency stop at `now`. Engaging is immediate and latched;
    /// releasing when not engaged changes nothing.
    pub fn estop(&mut self, engaged: bool, now: Duration) -> Decision {
        let cause = match (engaged, self.estop_latched) {
            (true, _) => Some(Reason::EstopEngaged),
            (false, true) => Some(Reason::EstopReleased {
                own_state_age: self.own_state_age(now),
            }),
            (false, false) => None,
        };
        self.estop_latched = engaged;
        self.evaluate(now, cause)
    }

    /// Time passed: re-evaluates the age rule at `now`.
    pub fn tick(&mut self, now: Duration) -> Decision {
        self.evaluate(now, None)
    }

    /// The mode the rules give at `now`, with the reason for entering it.
    fn target(&self, now: Duration) -> (Mode, Reason) {
        if self.estop_latched {
            return (Mode::Estop, Reason::EstopEngaged);
        }
        let Some(age) = self.own_state_age(now) else {
            // No own state ever: Hold. Only reachable as a transition target
            // after an estop release, whose reason the caller supplies.
            return (
                Mode::Hold,
                Reason::EstopReleased {
                    own_state_age: None,
                },
            );
        };
        let SupervisorConfig {
            hold_after,
            stop_after,
        } = self.config;
        if age >= stop_after {
            (Mode::Stop, Reason::OwnStateLost { age, stop_after })
        } else if age >= hold_after {
            (Mode::Hold, Reason::OwnStateStale { age, hold_after })
        } else {
            (Mode::Track, Reason::OwnStateFresh { age })
        }
    }

    /// Applies the rules; `cause` overrides the reason of a resulting
    /// transition (the estop events name themselves).
    fn evaluate(&mut self, now: Duration, cause: Option<Reason>) -> Decision {
        let (to, rule_reason) = self.target(now);
        let from = self.mode;
        self.mode = to;
        let transition = (from != to).then(|| Transition {
            from,
            to,
            reason: cause.unwrap_or(rule_reason),
            at: now,
        });
        Decision {
            mode: to,
            transition,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverted_bounds_are_refused() {
        let err = Supervisor::new(SupervisorConfig {
            hold_after: Duration::from_secs(2),
            stop_after: Duration::from_secs(1),
        })
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "failsafe.stop_after = 1s is invalid: must be >= failsafe.hold_after"
        );
        let err = Supervisor::new(SupervisorConfig {
            hold_after: Duration::ZERO,
            stop_after: Duration::from_secs(1),
        })
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "failsafe.hold_after = 0ns is invalid: must be > 0"
        );
    }

    #[test]
    fn transition_text_names_both_modes_and_the_bound() {
        let t = Transition {
            from: Mode::Track,
            to: Mode::Hold,
            reason: Reason::OwnStateStale {
                age: Duration::from_millis(500),
                hold_after: Duration::from_millis(500),
            },
            at: Duration::from_millis(500),
        };
        assert_eq!(
            t.to_string(),
            "track -> hold: own state stale: age 500ms >= hold_after 500ms"
        );
    }
}
