//! Flockmesh simulator: robot models, scenarios, runners, metrics and reports.
//!
//! - [`scenario`]: scenario files (TOML) parsed and validated.
//! - [`runner`]: the pure runner ([`runner::simulate`], [`runner::run_pure`]).
//! - [`mesh`]: mesh runs (lockstep, realtime) with real agent processes.
//! - [`run_folder`]: the run folder, written and read back typed.
//! - [`metrics`]: DESIGN §7 metrics and the `[expect]` checks.
//! - [`model`], [`grid`]: robot models and the spatial grid.
//! - [`report`]: plots of a run folder.
//! - [`scene`]: the run as a Foxglove scene (`run.mcap`, the live view).
//! - [`network_effects`]: delay and loss sweeps (docs/network-effects.md).

pub mod bench;
pub mod drops;
pub mod grid;
pub mod mesh;
pub mod metrics;
pub mod model;
pub mod network_effects;
pub mod record;
pub mod report;
pub mod run_folder;
pub mod runner;
pub mod scenario;
pub mod scene;

pub use runner::{run_pure, simulate, Run, RunError, RunOptions, RunSummary};
pub use scenario::{Scenario, ScenarioError};
