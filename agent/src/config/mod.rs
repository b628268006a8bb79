//! The agent configuration file (`flockmesh-agent run FILE`).
//!
//! Two stages, so a running agent can never hold an unusable value: the raw
//! TOML form ([`RawAgentConfig`], every field as written, unknown fields
//! refused) and the validated [`AgentConfig`] (ids checked, gains resolved,
//! the formation built, durations converted, cross-field rules applied).
//! Command-line flags ([`Overrides`]) are applied to the raw form before
//! validation, so a flag is checked exactly like the file value it replaces.
//! Every error names the field and the value.
//!
//! ```toml
//! id = "uav1"                # AgentId
//! kind = "uav"               # uav | ugv
//! fleet = "default"          # FleetName
//! rate_hz = 50.0             # realtime control rate
//! driver = "sim"             # sim | external
//! timing = "realtime"        # realtime | lockstep (lockstep needs driver sim)
//! neighbour_delay_ticks = 0  # lockstep: neighbour poses stamped t - delay (0 to 500)
//! pose_cell_m = 4.0          # sharded pose keys with this cell size (>= r); absent: flat
//! receive_delay_ms = 0.0     # realtime: hold what other robots say this long (0 to 10000)
//! receive_jitter_ms = 0.0    # ... plus a uniform jitter in [0, this)
//! receive_loss = 0.0         # realtime: drop this share of received poses/assignments (< 1)
//! receive_loss_seed = 0      # ... seeded draws (mixed with the id)
//! lockstep_timeout_s = 5.0   # lockstep: log who is missing after this long (never proceeds without)
//! staleness_s = 0.5          # neighbours not heard this long leave the law...
//! gone_after_s = 2.0         # ... and, kept as obstacles until then, the filter
//! hold_after_s = 0.5         # no own state this long -> Hold
//! stop_after_s = 2.0         # ... this long -> Stop
//! [gains]                    # GainsConfig (thesis names)
//! [formation]                # kind = "lattice" | "shape", [formation.points] id = [x, y, z]
//! [limits]                   # max_speed, max_accel, geofence = { min = [..], max = [..] }
//! [ugv]                      # UGV only: d_ugv, angle_deg, peer_radius,
//!                            # command = "velocity" | "wheel_speeds", [ugv.omni]
//! [coordinator]              # UGV only: candidate, period_s, start_after_s,
//!                            # [coordinator.clustering] (rule, max_iterations, seed)
//! [safety]                   # enabled, separation_m, vertical_factor, obstacle_margin_m,
//!                            # margin_m, gain, lag_s, neighbour_speed_m_s (crate::safety)
//! [flight]                   # ground_z_m, floor_z_m, climb_m_s, descend_m_s, gain, arrive_m,
//!                            # touchdown_m, low_battery, min_link, deck_z_m, transit_z_m,
//!                            # align_m, hold_radius_m (crate::flight)
//! ```

use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_schemas::limits::{MAX_LENGTH_M, MAX_POSITION_M, MAX_SPEED_M_S};
use flockmesh_schemas::{AgentId, FleetName, IdError};

use crate::coupling::{self, UgvCoupling};
use crate::kinematics::OmniWheelGeometry;
use crate::law::{Formation, Gains, LawError, ParamError, Vec3};
use crate::step::{Controller, Limits, RobotKind};

mod raw;

pub use flockmesh_coordinator::service::CoordinatorConfig;
pub use raw::{
    DriverKind, Overrides, RawAgentConfig, RawCoordinator, RawFormation, RawGeofence, RawLimits,
    RawUgv, Timing, UgvCommand,
};

/// The validated agent configuration.
#[derive(Clone, Debug)]
pub struct AgentConfig {
    /// Agent id.
    pub id: AgentId,
    /// Robot kind.
    pub kind: RobotKind,
    /// Fleet.
    pub fleet: FleetName,
    /// Realtime control rate (Hz), finite and > 0.
    pub rate_hz: f64,
    /// Robot driver.
    pub driver: DriverKind,
    /// Loop timing (lockstep implies driver sim).
    pub timing: Timing,
    /// Lockstep neighbour delay in ticks (0 to 500).
    pub neighbour_delay_ticks: u64,
    /// The sharded pose layout's cell size (m); `None`: flat layout.
    pub pose_cell_m: Option<f64>,
    /// Realtime: the receive delay of what other robots say.
    pub receive_delay: Duration,
    /// Realtime: the receive delay's jitter bound.
    pub receive_jitter: Duration,
    /// Realtime: share of received poses and assignments dropped on purpose.
    pub receive_loss: f64,
    /// Seed of the `receive_loss` draws.
    pub receive_loss_seed: u64,
    /// Lockstep: longest wait for the roster's poses of one tick.
    pub lockstep_timeout: Duration,
    /// Realtime: neighbour entries this old are stale (the law forgets
    /// them; the safety filter keeps them as lost robots).
    pub staleness: Duration,
    /// Realtime: neighbour entries this old are gone (dropped).
    pub gone_after: Duration,
    /// Hold after this long without own state.
    pub hold_after: Duration,
    /// Stop after this long without own state (≥ `hold_after`).
    pub stop_after: Duration,
    /// Resolved gains.
    pub gains: Gains,
    /// The UAV formation (a UGV uses its pair formation instead).
    pub formation: Formation,
    /// Output limits.
    pub limits: Limits,
    /// UGV coupling (`Some` exactly for a UGV).
    pub ugv: Option<UgvCoupling>,
    /// `Some` for a UGV that commands wheel speeds: its base.
    pub wheels: Option<OmniWheelGeometry>,
    /// `Some` exactly for a UGV: its embedded coordinator.
    pub coordinator: Option<CoordinatorConfig>,
    /// The safety filter's settings.
    pub safety: crate::safety::SafetyParams,
    /// The flight phases' numbers (`[flight]`, crate::flight).
    pub flight: crate::flight::FlightParams,
}

/// Why a configuration cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("reading agent config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this format (unknown field, wrong type).
    #[error("parsing agent config {path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The TOML error (names the field and line).
        source: Box<toml::de::Error>,
    },
    /// A required field is missing.
    #[error("{field} is required (in the file or as --{flag})")]
    Missing {
        /// The field.
        field: &'static str,
        /// The flag that can supply it.
        flag: &'static str,
    },
    /// An id field is not a valid id.
    #[error("{field} = {value:?}: {source}")]
    Id {
        /// The field.
        field: &'static str,
        /// The value.
        value: String,
        /// Why.
        source: IdError,
    },
    /// A value outside its allowed range.
    #[error("{field} = {value}: {requirement}")]
    Invalid {
        /// The field.
        field: String,
        /// The value, as written.
        value: String,
        /// What it must satisfy.
        requirement: String,
    },
    /// The gains do not resolve.
    #[error("gains: {0}")]
    Gains(#[from] ParamError),
    /// The formation or the limits are invalid.
    #[error("{0}")]
    Law(#[from] LawError),
}

fn invalid(
    field: impl Into<String>,
    value: impl ToString,
    requirement: impl Into<String>,
) -> ConfigError {
    ConfigError::Invalid {
        field: field.into(),
        value: value.to_string(),
        requirement: requirement.into(),
    }
}

fn seconds(field: &'static str, value: Option<f64>, default: f64) -> Result<Duration, ConfigError> {
    let v = value.unwrap_or(default);
    if !v.is_finite() || v <= 0.0 {
        return Err(invalid(field, v, "must be finite and > 0 (seconds)"));
    }
    Duration::try_from_secs_f64(v).map_err(|_| invalid(field, v, "too large"))
}

impl AgentConfig {
    /// The longest lockstep neighbour delay (10 s at 50 Hz), as in scenarios.
    pub const MAX_NEIGHBOUR_DELAY_TICKS: u64 = 500;

    /// Reads, overrides and validates the file at `path`.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        let mut raw: RawAgentConfig =
            toml::from_str(&text).map_err(|source| ConfigError::Parse {
                path: path.to_owned(),
                source: Box::new(source),
            })?;
        raw.apply(overrides);
        Self::from_raw(&raw)
    }

    /// Parses and validates TOML text (no overrides).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let raw: RawAgentConfig = toml::from_str(text).map_err(|source| ConfigError::Parse {
            path: PathBuf::from("<text>"),
            source: Box::new(source),
        })?;
        Self::from_raw(&raw)
    }

    /// Validates a raw configuration.
    pub fn from_raw(raw: &RawAgentConfig) -> Result<Self, ConfigError> {
        let id_text = raw.id.clone().ok_or(ConfigError::Missing {
            field: "id",
            flag: "id",
        })?;
        let id = AgentId::new(&id_text).map_err(|source| ConfigError::Id {
            field: "id",
            value: id_text.clone(),
            source,
        })?;
        let kind = raw.kind.ok_or(ConfigError::Missing {
            field: "kind",
            flag: "kind",
        })?;
        check_bounds(raw)?;
        let fleet_text = raw.fleet.clone().unwrap_or_else(|| "default".into());
        let fleet = FleetName::new(&fleet_text).map_err(|source| ConfigError::Id {
            field: "fleet",
            value: fleet_text.clone(),
            source,
        })?;
        let rate_hz = raw.rate_hz.unwrap_or(50.0);
        if !rate_hz.is_finite() || rate_hz <= 0.0 || rate_hz > 10_000.0 {
            return Err(invalid(
                "rate_hz",
                rate_hz,
                "must be finite, > 0 and <= 10000",
            ));
        }
        let driver = raw.driver.unwrap_or(DriverKind::Sim);
        let timing = raw.timing.unwrap_or(Timing::Realtime);
        if timing == Timing::Lockstep && driver != DriverKind::Sim {
            return Err(invalid(
                "timing",
                "\"lockstep\"",
                "lockstep needs driver = \"sim\" (an external robot runs on the wall clock)",
            ));
        }
        let neighbour_delay_ticks = raw.neighbour_delay_ticks.unwrap_or(0);
        if neighbour_delay_ticks > Self::MAX_NEIGHBOUR_DELAY_TICKS {
            return Err(invalid(
                "neighbour_delay_ticks",
                neighbour_delay_ticks,
                "must be 0 to 500",
            ));
        }
        let receive_loss = raw.receive_loss.unwrap_or(0.0);
        if !(0.0..1.0).contains(&receive_loss) {
            return Err(invalid("receive_loss", receive_loss, "must be in [0, 1)"));
        }
        if receive_loss > 0.0 && timing == Timing::Lockstep {
            return Err(invalid(
                "receive_loss",
                receive_loss,
                "realtime only (a lost pose would stall a lockstep tick until its timeout)",
            ));
        }
        let receive_loss_seed = raw.receive_loss_seed.unwrap_or(0);
        let millis = |field: &'static str, v: Option<f64>| -> Result<Duration, ConfigError> {
            let v = v.unwrap_or(0.0);
            if !(0.0..=10_000.0).contains(&v) {
                return Err(invalid(field, v, "must be in [0, 10000] ms"));
            }
            if v > 0.0 && timing == Timing::Lockstep {
                return Err(invalid(
                    field,
                    v,
                    "realtime only (lockstep delays by neighbour_delay_ticks)",
                ));
            }
            Ok(Duration::from_secs_f64(v / 1000.0))
        };
        let receive_delay = millis("receive_delay_ms", raw.receive_delay_ms)?;
        let receive_jitter = millis("receive_jitter_ms", raw.receive_jitter_ms)?;
        let lockstep_timeout = seconds("lockstep_timeout_s", raw.lockstep_timeout_s, 5.0)?;
        let staleness = seconds("staleness_s", raw.staleness_s, 0.5)?;
        let gone_after = seconds("gone_after_s", raw.gone_after_s, 2.0)?;
        if gone_after < staleness {
            return Err(invalid(
                "gone_after_s",
                gone_after.as_secs_f64(),
                "must be >= staleness_s",
            ));
        }
        let hold_after = seconds("hold_after_s", raw.hold_after_s, 0.5)?;
        let stop_after = seconds("stop_after_s", raw.stop_after_s, 2.0)?;
        if stop_after < hold_after {
            return Err(invalid(
                "stop_after_s",
                stop_after.as_secs_f64(),
                "must be >= hold_after_s",
            ));
        }
        let gains = raw.gains.resolve()?;
        let pose_cell_m = match raw.pose_cell_m {
            None => None,
            Some(c) if !(c.is_finite() && c <= MAX_LENGTH_M) => {
                return Err(invalid(
                    "pose_cell_m",
                    c,
                    format!("must be finite and <= {MAX_LENGTH_M} m (limits::MAX_LENGTH_M)"),
                ));
            }
            Some(c) if c < gains.r => {
                return Err(ConfigError::Invalid {
                    field: "pose_cell_m".into(),
                    value: format!("{c} (r = {})", gains.r),
                    requirement: "must be at least the interaction range r, or a neighbour \
                                  could be outside the 3 x 3 cells subscribed"
                        .into(),
                });
            }
            Some(c) => Some(c),
        };
        let formation = match raw.formation.kind.as_deref().unwrap_or("lattice") {
            "lattice" => {
                if raw.formation.points.is_some() {
                    return Err(invalid(
                        "formation.points",
                        "(a table)",
                        "only with formation.kind = \"shape\"",
                    ));
                }
                Formation::Lattice
            }
            "shape" => {
                let points = raw.formation.points.as_ref().ok_or(ConfigError::Missing {
                    field: "formation.points",
                    flag: "(no flag: write [formation.points])",
                })?;
                Formation::shape(
                    points
                        .iter()
                        .map(|(k, v)| (k.clone(), Vec3::from(*v)))
                        .collect(),
                )?
            }
            other => {
                return Err(invalid(
                    "formation.kind",
                    format!("{other:?}"),
                    "must be \"lattice\" or \"shape\"",
                ))
            }
        };
        let limits = raw.limits.limits();
        limits.validate()?;
        let safety = raw.safety.resolve(kind, "safety")?;
        let flight = raw.flight.clone();
        flight
            .validate("flight")
            .map_err(|e| invalid(e.field, e.value, e.requirement))?;
        let ugv = match (kind, &raw.ugv) {
            (RobotKind::Ugv, None) => {
                return Err(ConfigError::Missing {
                    field: "ugv",
                    flag: "(no flag: write [ugv] for a UGV)",
                })
            }
            (RobotKind::Ugv, Some(u)) => {
                if !u.d_ugv.is_finite() || u.d_ugv <= 0.0 {
                    return Err(invalid("ugv.d_ugv", u.d_ugv, "must be finite and > 0"));
                }
                if !u.angle_deg.is_finite() {
                    return Err(invalid("ugv.angle_deg", u.angle_deg, "must be finite"));
                }
                if !u.peer_radius.is_finite() || u.peer_radius < 0.0 {
                    return Err(invalid(
                        "ugv.peer_radius",
                        u.peer_radius,
                        "must be finite and >= 0",
                    ));
                }
                Some(UgvCoupling {
                    d_ugv: u.d_ugv,
                    angle_rad: u.angle_deg.to_radians(),
                    peer_radius: u.peer_radius,
                })
            }
            // A UAV ignores a [ugv] section (a launcher may write one file
            // template for every robot).
            (RobotKind::Uav, _) => None,
        };
        let wheels = match (kind, &raw.ugv) {
            (RobotKind::Ugv, Some(u)) if u.command == UgvCommand::WheelSpeeds => {
                let geom = u.omni.unwrap_or_default();
                geom.validate()
                    .map_err(|e| invalid(format!("ugv.{}", e.field), e.value, e.expected))?;
                Some(geom)
            }
            _ => None,
        };
        let coordinator = match kind {
            RobotKind::Uav => None,
            RobotKind::Ugv => {
                let raw_c = raw.coordinator.clone().unwrap_or_default();
                let period_s = raw_c.period_s.unwrap_or(1.0);
                if !period_s.is_finite() || period_s <= 0.0 {
                    return Err(invalid(
                        "coordinator.period_s",
                        period_s,
                        "must be finite and > 0",
                    ));
                }
                let start_after_s = raw_c.start_after_s.unwrap_or(0.5);
                if !start_after_s.is_finite() || !(0.0..=3600.0).contains(&start_after_s) {
                    return Err(invalid(
                        "coordinator.start_after_s",
                        start_after_s,
                        "must be finite and in [0, 3600]",
                    ));
                }
                let clustering = raw_c.clustering.unwrap_or_default();
                clustering.validate().map_err(|e| ConfigError::Invalid {
                    field: "coordinator.clustering".into(),
                    value: e.to_string(),
                    requirement: "a valid clustering configuration".into(),
                })?;
                Some(CoordinatorConfig {
                    candidate: raw_c.candidate.unwrap_or(true),
                    period_s,
                    start_after: Duration::from_secs_f64(start_after_s),
                    clustering,
                })
            }
        };
        Ok(Self {
            id,
            kind,
            fleet,
            rate_hz,
            driver,
            timing,
            neighbour_delay_ticks,
            receive_delay,
            receive_jitter,
            receive_loss,
            receive_loss_seed,
            lockstep_timeout,
            staleness,
            gone_after,
            hold_after,
            stop_after,
            gains,
            pose_cell_m,
            formation,
            limits,
            ugv,
            wheels,
            coordinator,
            safety,
            flight,
        })
    }
}

impl AgentConfig {
    /// The controller this configuration describes (a UGV uses its pair
    /// formation with the virtual cluster agent).
    pub fn controller(&self) -> anyhow::Result<Controller> {
        let formation = match (&self.kind, &self.ugv) {
            (RobotKind::Ugv, Some(c)) => coupling::ugv_formation(self.id.as_str(), c)?,
            _ => self.formation.clone(),
        };
        Ok(Controller::new(
            self.kind,
            self.gains.clone(),
            formation,
            self.limits.clone(),
        )
        .with_safety(self.safety.clone()))
    }
}

/// The physical bounds of `flockmesh_schemas::limits` on what the file
/// holds (geofence corners and formation points as positions, the speed
/// limit, the UGV's lengths): a finite value far past them (1e160 m) is
/// refused like a NaN, naming the field.
fn check_bounds(raw: &RawAgentConfig) -> Result<(), ConfigError> {
    use flockmesh_coordinator::mission::number_text as text;
    let vector = |field: String, v: &[f64; 3], bound: f64, what: &str| {
        if v.iter().all(|c| c.is_finite() && c.abs() <= bound) {
            Ok(())
        } else {
            Err(invalid(
                field,
                format!("[{}, {}, {}]", text(v[0]), text(v[1]), text(v[2])),
                format!("every component must be finite and within +-{bound} {what}"),
            ))
        }
    };
    let position = "m (limits::MAX_POSITION_M)";
    if let Some(g) = &raw.limits.geofence {
        vector(
            "limits.geofence.min".into(),
            &g.min,
            MAX_POSITION_M,
            position,
        )?;
        vector(
            "limits.geofence.max".into(),
            &g.max,
            MAX_POSITION_M,
            position,
        )?;
    }
    if let Some(points) = &raw.formation.points {
        for (id, point) in points {
            vector(
                format!("formation.points.{id}"),
                point,
                MAX_POSITION_M,
                position,
            )?;
        }
    }
    let at_most = |field: &str, v: f64, bound: f64, what: &str| {
        if v <= bound {
            Ok(())
        } else {
            Err(invalid(
                field,
                text(v),
                format!("must be at most {bound} {what}"),
            ))
        }
    };
    if let Some(v) = raw.limits.max_speed {
        at_most(
            "limits.max_speed",
            v,
            MAX_SPEED_M_S,
            "m/s (limits::MAX_SPEED_M_S)",
        )?;
    }
    if let Some(u) = &raw.ugv {
        let length = "m (limits::MAX_LENGTH_M)";
        at_most("ugv.d_ugv", u.d_ugv, MAX_LENGTH_M, length)?;
        at_most("ugv.peer_radius", u.peer_radius, MAX_LENGTH_M, length)?;
    }
    Ok(())
}
