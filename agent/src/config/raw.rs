//! The agent configuration as written: every TOML table and field, unknown
//! fields refused, and the command-line overrides applied to it before
//! validation. The scenarios, `explain` and the launcher use these very
//! types, so a table means one thing wherever it is written.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::kinematics::OmniWheelGeometry;
use crate::law::{GainsConfig, Vec3};
use crate::step::{Geofence, Limits, RobotKind};

/// Which robot link the agent drives. Both speak `robot/<id>/state` and
/// `robot/<id>/cmd`; see [`crate::mesh::driver`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DriverKind {
    /// The simbridge plays the robot (lockstep or realtime).
    Sim,
    /// A hardware bridge on the robot; never lockstep.
    External,
}

/// How the control loop is clocked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Timing {
    /// The agent's own timer at `rate_hz`.
    Realtime,
    /// One step per `SimClock` tick (driver `sim` only).
    Lockstep,
}

/// `[formation]` as written.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFormation {
    /// `"lattice"` (default) or `"shape"`.
    #[serde(default)]
    pub kind: Option<String>,
    /// For `shape`: id → `[x, y, z]`.
    #[serde(default)]
    pub points: Option<BTreeMap<String, [f64; 3]>>,
}

/// `[limits]` as written.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawLimits {
    /// Maximum speed (m/s).
    #[serde(default)]
    pub max_speed: Option<f64>,
    /// Maximum acceleration (m/s², UAV).
    #[serde(default)]
    pub max_accel: Option<f64>,
    /// `{ min = [..], max = [..] }`.
    #[serde(default)]
    pub geofence: Option<RawGeofence>,
}

/// A geofence box as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawGeofence {
    /// Lower corner (m).
    pub min: [f64; 3],
    /// Upper corner (m).
    pub max: [f64; 3],
}

impl RawLimits {
    /// The step's limits (not yet validated: [`Limits::validate`]). The one
    /// conversion the agent config, `explain` and the scenarios share.
    pub fn limits(&self) -> Limits {
        Limits {
            max_speed: self.max_speed,
            max_accel: self.max_accel,
            geofence: self.geofence.as_ref().map(|g| Geofence {
                min: Vec3::from(g.min),
                max: Vec3::from(g.max),
            }),
        }
    }
}

/// `[ugv]` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawUgv {
    /// Distance UGV ↔ cluster centre (m, > 0).
    pub d_ugv: f64,
    /// Angle of the vector cluster centre → UGV (degrees).
    pub angle_deg: f64,
    /// Radius of the sphere each other UGV presents (m, ≥ 0).
    pub peer_radius: f64,
    /// What the robot is sent: world/body velocity (default) or the
    /// omni-wheel speeds for `omni`.
    #[serde(default)]
    pub command: UgvCommand,
    /// The omni base, for `command = "wheel_speeds"` (default: the Lund
    /// robot's plausible geometry, see `flockmesh_agent::kinematics`).
    #[serde(default)]
    pub omni: Option<OmniWheelGeometry>,
}

/// `[coordinator]` as written (UGVs; every field optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCoordinator {
    /// Stand for election (default true).
    pub candidate: Option<bool>,
    /// Clustering and republishing period as leader (s, default 1).
    pub period_s: Option<f64>,
    /// No self-election for this long after start (s, default 0.5;
    /// ignored in lockstep).
    pub start_after_s: Option<f64>,
    /// The clustering rule and its parameters (default: the stable rule).
    pub clustering: Option<flockmesh_coordinator::clustering::ClusterConfig>,
}

/// What a UGV agent sends its robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UgvCommand {
    /// [`flockmesh_schemas::Setpoint::Velocity`].
    #[default]
    Velocity,
    /// [`flockmesh_schemas::Setpoint::WheelSpeeds`] (three-wheel omni base).
    WheelSpeeds,
}

/// The file as written: every field optional (defaults and CLI overrides
/// fill them), unknown fields refused.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAgentConfig {
    /// Agent id (required here or as `--id`).
    pub id: Option<String>,
    /// `uav` | `ugv` (required here or as `--kind`).
    pub kind: Option<RobotKind>,
    /// Fleet name; default `default`.
    pub fleet: Option<String>,
    /// Realtime control rate (Hz); default 50.
    pub rate_hz: Option<f64>,
    /// Default `sim`.
    pub driver: Option<DriverKind>,
    /// Default `realtime`.
    pub timing: Option<Timing>,
    /// 0 (default) to 500.
    pub neighbour_delay_ticks: Option<u64>,
    /// Sharded pose keys with this cell size (m, at least r); absent: the
    /// flat layout.
    pub pose_cell_m: Option<f64>,
    /// Realtime: what other robots say is held this long before the
    /// agent sees it (network-effects studies); default 0.
    pub receive_delay_ms: Option<f64>,
    /// Realtime: plus a uniform jitter below this; default 0.
    pub receive_jitter_ms: Option<f64>,
    /// Realtime: share of received poses and assignments dropped on
    /// purpose (network-effects studies); default 0.
    pub receive_loss: Option<f64>,
    /// Seed of the `receive_loss` draws (mixed with the id); default 0.
    pub receive_loss_seed: Option<u64>,
    /// Default 5 s.
    pub lockstep_timeout_s: Option<f64>,
    /// Default 0.5 s.
    pub staleness_s: Option<f64>,
    /// Default 2 s; `>= staleness_s`.
    pub gone_after_s: Option<f64>,
    /// Default 0.5 s.
    pub hold_after_s: Option<f64>,
    /// Default 2 s.
    pub stop_after_s: Option<f64>,
    /// The law's gains (thesis names).
    #[serde(default)]
    pub gains: GainsConfig,
    /// The UAV formation.
    #[serde(default)]
    pub formation: RawFormation,
    /// Output limits.
    #[serde(default)]
    pub limits: RawLimits,
    /// UGV coupling (required for a UGV).
    #[serde(default)]
    pub ugv: Option<RawUgv>,
    /// UGV: the embedded coordinator (election and clustering).
    #[serde(default)]
    pub coordinator: Option<RawCoordinator>,
    /// The safety filter (on by default; `enabled = false` flies the bare
    /// law).
    #[serde(default)]
    pub safety: crate::safety::SafetyConfig,
    /// The flight phases' numbers (every field defaults).
    #[serde(default)]
    pub flight: crate::flight::FlightParams,
}

/// Command-line overrides of file values (`None` = keep the file's).
#[derive(Clone, Debug, Default, PartialEq, clap::Args)]
pub struct Overrides {
    /// Agent id.
    #[arg(long)]
    pub id: Option<String>,
    /// Robot kind.
    #[arg(long, value_parser = parse_kind)]
    pub kind: Option<RobotKind>,
    /// Fleet name.
    #[arg(long)]
    pub fleet: Option<String>,
    /// Realtime control rate (Hz).
    #[arg(long)]
    pub rate_hz: Option<f64>,
    /// Robot driver.
    #[arg(long, value_enum)]
    pub driver: Option<DriverKind>,
    /// Loop timing.
    #[arg(long, value_enum)]
    pub timing: Option<Timing>,
}

fn parse_kind(s: &str) -> Result<RobotKind, String> {
    match s {
        "uav" => Ok(RobotKind::Uav),
        "ugv" => Ok(RobotKind::Ugv),
        other => Err(format!("kind {other:?}: expected uav or ugv")),
    }
}

impl RawAgentConfig {
    /// Field-wise: values set in `over` win.
    pub fn apply(&mut self, over: &Overrides) {
        if let Some(v) = &over.id {
            self.id = Some(v.clone());
        }
        if let Some(v) = over.kind {
            self.kind = Some(v);
        }
        if let Some(v) = &over.fleet {
            self.fleet = Some(v.clone());
        }
        if let Some(v) = over.rate_hz {
            self.rate_hz = Some(v);
        }
        if let Some(v) = over.driver {
            self.driver = Some(v);
        }
        if let Some(v) = over.timing {
            self.timing = Some(v);
        }
    }
}
