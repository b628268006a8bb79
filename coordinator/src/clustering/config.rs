//! How the clusterer is configured: the rule and its parameters, checked.

use serde::{Deserialize, Serialize};

/// When an alternative configuration replaces the current one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClusterRule {
    /// Thesis Algorithm 1: one k-means++ run, per-UGV nearest cluster,
    /// switch when `E_c ≤ E_m`. Kept for comparison; it flip-flops.
    Thesis,
    /// Lowest inertia over restarts, optimal matching, hysteresis.
    Stable(StableParams),
}

/// Parameters of [`ClusterRule::Stable`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StableParams {
    /// K-means++ restarts besides the start seeded at the UGV positions;
    /// the alternative is the lowest-inertia result of the `1 + restarts`
    /// runs (ties: the earliest, the seeded start first).
    pub restarts: usize,
    /// Hysteresis, metres of total UGV–centre distance: switch only when
    /// `E_c < E_m − margin_m`.
    pub margin_m: f64,
    /// Minimum time between two switches, seconds.
    pub hold_time_s: f64,
}

impl Default for StableParams {
    /// Four restarts, a 1 m margin and a 2 s hold: enough to stop the
    /// flip-flop of a symmetric fleet without delaying a real change much.
    fn default() -> Self {
        Self {
            restarts: 4,
            margin_m: 1.0,
            hold_time_s: 2.0,
        }
    }
}

/// Clustering configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterConfig {
    /// The switching rule.
    pub rule: ClusterRule,
    /// Cap on Lloyd's iterations per k-means run (each stops earlier when
    /// no assignment changes).
    pub max_iterations: usize,
    /// Seed of the ChaCha8 RNG used by k-means++.
    pub seed: u64,
}

impl Default for ClusterConfig {
    /// The stable rule with [`StableParams::default`], 100 iterations, seed 0.
    fn default() -> Self {
        Self {
            rule: ClusterRule::Stable(StableParams::default()),
            max_iterations: 100,
            seed: 0,
        }
    }
}

/// An invalid [`ClusterConfig`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ClusterConfigError {
    /// `max_iterations` was 0.
    #[error("max_iterations must be at least 1, got {value}")]
    MaxIterations {
        /// The value given.
        value: usize,
    },
    /// `margin_m` was negative or not finite.
    #[error("stable.margin_m must be finite and >= 0, got {value}")]
    MarginM {
        /// The value given.
        value: f64,
    },
    /// `hold_time_s` was negative or not finite.
    #[error("stable.hold_time_s must be finite and >= 0, got {value}")]
    HoldTimeS {
        /// The value given.
        value: f64,
    },
}

impl ClusterConfig {
    /// Checks `max_iterations ≥ 1` and, for the stable rule, that
    /// `margin_m` and `hold_time_s` are finite and non-negative.
    pub fn validate(&self) -> Result<(), ClusterConfigError> {
        if self.max_iterations == 0 {
            return Err(ClusterConfigError::MaxIterations {
                value: self.max_iterations,
            });
        }
        if let ClusterRule::Stable(p) = &self.rule {
            if !(p.margin_m.is_finite() && p.margin_m >= 0.0) {
                return Err(ClusterConfigError::MarginM { value: p.margin_m });
            }
            if !(p.hold_time_s.is_finite() && p.hold_time_s >= 0.0) {
                return Err(ClusterConfigError::HoldTimeS {
                    value: p.hold_time_s,
                });
            }
        }
        Ok(())
    }
}
