//! Raw file → validated [`Scenario`]: defaults, derivations and every check.
//!
//! Checks run in file order (header, gains, agents, formation, goal, ...) and
//! stop at the first problem, whose message names the field path and the
//! value as written.

use std::collections::{BTreeMap, BTreeSet};

use flockmesh_agent::law::{Formation, GainsConfig};
use flockmesh_coordinator::clustering::StableParams;
use flockmesh_schemas::limits::{MAX_LENGTH_M, MAX_POSITION_M, MAX_SPEED_M_S, MIN_DIRECTION_NORM};

use super::raw::{
    RawAgent, RawClusterRule, RawExpect, RawFault, RawFaultKey, RawFaultKind, RawFormation,
    RawFormationKind, RawGoal, RawLimits, RawModels, RawObstacle, RawObstacleKind, RawOrientation,
    RawScenario, RawShapeName, RawUavModel, RawUgv, RawUgvModel,
};
use super::record_bytes_per_tick;
use super::{
    is_valid_id, is_valid_name, AgentKind, AgentSpec, BatterySpec, ClusterRuleSpec, ExpectSpec,
    FaultAction, FaultKey, FaultSpec, FormationSpec, GoalPoint, GoalSpec, GoalWaypoint, Meta,
    MissionAction, MissionSpec, ModelsSpec, NoiseSpec, ObstacleGeometry, ObstacleSpec,
    ObstacleTrack, OrientationSpec, Scenario, ScenarioError, ShapeName, UavModelKind, UgvModelKind,
    UgvSpec, Vec3, DEFAULT_DT_S, DEFAULT_NEIGHBOUR_DELAY_TICKS, MAX_AGENTS, MAX_RECORD_BYTES,
    MAX_TICKS, MAX_UGV_ID_LEN, RECORD_BYTES_PER_TICK, RECORD_BYTES_PER_TICK_AGENT,
    TRAJECTORY_BYTES_PER_TICK_AGENT,
};
use crate::model::{Discretisation, UavParams};

mod agents;
mod expect;
mod faults;
mod mission;
mod robots;
mod schedule;

use agents::{agents, formation};
use expect::{expect, ExpectNeeds};
use faults::faults;
use mission::{goal, obstacles, orientation};
use robots::{limits, models, ugv};

const ID_RULE: &str = "not a valid id (allowed: A-Z a-z 0-9 _ -, 1 to 64 characters)";

/// Defaults of `[ugv]` (those of `[ugv.stable]` are the coordinator's
/// `StableParams::default()`).
const DEFAULT_ANGLE_DEG: f64 = 180.0;
/// `gains.ugv.c1_delta` when neither `[gains.uav]` nor `[gains.ugv]` sets
/// it: the thesis's simulation orientation gain (§6.1.2).
pub(super) const DEFAULT_UGV_C1_DELTA: f64 = 0.25;
const DEFAULT_PEER_RADIUS_M: f64 = 0.15;
const DEFAULT_MAX_ITERATIONS: i64 = 100;
const MAX_MAX_ITERATIONS: i64 = 100_000;
const MAX_RESTARTS: i64 = 1_000;
/// Default `[noise]` values when the table is present but a key is not
/// (thesis Table 6.1).
const DEFAULT_NOISE_STD_DEV: f64 = 0.001;
/// Most samples one garbage fault may publish.
const MAX_GARBAGE_COUNT: i64 = 1_000_000;

struct Ctx<'a> {
    file: &'a str,
}

/// A number as a user would write it: plain, but in exponent form when
/// it is huge or tiny (1e160, not 161 digits).
fn num(v: f64) -> String {
    flockmesh_coordinator::mission::number_text(v)
}

fn vec_text(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

fn quoted(s: &str) -> String {
    format!("{s:?}")
}

impl Ctx<'_> {
    fn invalid(
        &self,
        field: impl Into<String>,
        value: impl Into<String>,
        reason: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            field: field.into(),
            value: value.into(),
            reason: reason.into(),
        }
    }

    fn structure(&self, field: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Structure {
            file: self.file.to_string(),
            field: field.into(),
            reason: reason.into(),
        }
    }

    fn finite(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(field, num(v), "must be finite"))
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, num(v), "must be > 0"))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, num(v), "must be >= 0"))
        }
    }

    fn vec3(&self, field: &str, v: &[f64; 3]) -> Result<Vec3, ScenarioError> {
        if v.iter().all(|c| c.is_finite()) {
            Ok(Vec3::new(v[0], v[1], v[2]))
        } else {
            Err(self.invalid(field, vec_text(v), "every component must be finite"))
        }
    }

    /// A 3-vector whose every component is finite and within `bound`.
    fn bounded(
        &self,
        field: &str,
        v: &[f64; 3],
        bound: f64,
        what: &str,
    ) -> Result<Vec3, ScenarioError> {
        let v3 = self.vec3(field, v)?;
        if v3.iter().all(|c| c.abs() <= bound) {
            Ok(v3)
        } else {
            Err(self.invalid(
                field,
                vec_text(v),
                format!("every component must be within +-{bound} {what}"),
            ))
        }
    }

    /// A position (m): within [`MAX_POSITION_M`] of the origin per axis.
    fn position(&self, field: &str, v: &[f64; 3]) -> Result<Vec3, ScenarioError> {
        self.bounded(field, v, MAX_POSITION_M, "m (limits::MAX_POSITION_M)")
    }

    /// A velocity (m/s): within [`MAX_SPEED_M_S`] per axis.
    fn velocity(&self, field: &str, v: &[f64; 3]) -> Result<Vec3, ScenarioError> {
        self.bounded(field, v, MAX_SPEED_M_S, "m/s (limits::MAX_SPEED_M_S)")
    }

    /// A length (m): > 0 and at most [`MAX_LENGTH_M`].
    fn length(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        self.positive(field, v)?;
        self.at_most(field, v, MAX_LENGTH_M, "m (limits::MAX_LENGTH_M)")
    }

    /// `v`, refused above `bound`.
    fn at_most(&self, field: &str, v: f64, bound: f64, unit: &str) -> Result<f64, ScenarioError> {
        if v <= bound {
            Ok(v)
        } else {
            Err(self.invalid(field, num(v), format!("must be at most {bound} {unit}")))
        }
    }

    /// A direction, normalised: its norm at least [`MIN_DIRECTION_NORM`]
    /// (and finite), so it is a direction and not noise.
    fn direction(&self, field: &str, v: &[f64; 3]) -> Result<Vec3, ScenarioError> {
        let n = self.vec3(field, v)?;
        let norm = n.norm();
        if norm.is_finite() && norm >= MIN_DIRECTION_NORM {
            Ok(n / norm)
        } else {
            Err(self.invalid(
                field,
                vec_text(v),
                format!(
                    "must be a direction: its norm ({}) must be finite and at least {} \
                     (limits::MIN_DIRECTION_NORM)",
                    num(norm),
                    num(MIN_DIRECTION_NORM)
                ),
            ))
        }
    }

    fn id(&self, field: &str, id: &str) -> Result<(), ScenarioError> {
        if is_valid_id(id) {
            Ok(())
        } else {
            Err(self.invalid(field, quoted(id), ID_RULE))
        }
    }
}

/// `round(duration_s / dt_s)`, checked to be between 1 and [`MAX_TICKS`],
/// and such that the record of a run of the fleet's `agents` stays within
/// [`MAX_RECORD_BYTES`].
pub(super) fn ticks_for(
    file: &str,
    duration_s: f64,
    dt_s: f64,
    field: &str,
    agents: usize,
) -> Result<u64, ScenarioError> {
    let ctx = Ctx { file };
    ctx.positive(field, duration_s)?;
    let ticks = (duration_s / dt_s).round();
    if ticks < 1.0 {
        return Err(ctx.invalid(
            field,
            num(duration_s),
            format!("shorter than one tick (dt_s = {dt_s})"),
        ));
    }
    if ticks > MAX_TICKS as f64 {
        return Err(ctx.invalid(
            field,
            num(duration_s),
            format!("{ticks} ticks at dt_s = {dt_s}: at most {MAX_TICKS} ticks allowed"),
        ));
    }
    let memory = ticks * record_bytes_per_tick(agents) as f64;
    if memory > MAX_RECORD_BYTES as f64 {
        let gb = |bytes: f64| bytes / 1e9;
        return Err(ctx.invalid(
            field,
            num(duration_s),
            format!(
                "{ticks} ticks at dt_s = {dt_s} with {agents} agents: the run's record would \
                 take about {:.1} GB of memory ({RECORD_BYTES_PER_TICK_AGENT} bytes per tick and \
                 agent + {RECORD_BYTES_PER_TICK} per tick) and {:.1} GB of trajectory.csv, \
                 past the bound of {:.1} GB (MAX_RECORD_BYTES); shorten the run or split it",
                gb(memory),
                gb(ticks * (agents as u64 * TRAJECTORY_BYTES_PER_TICK_AGENT) as f64),
                gb(MAX_RECORD_BYTES as f64)
            ),
        ));
    }
    Ok(ticks as u64)
}

/// First tick whose time is at or after `t_s` (a hair of tolerance so that
/// `t_s = 0.1` with `dt_s = 0.02` is tick 5, not 6).
fn tick_at_or_after(t_s: f64, dt_s: f64) -> u64 {
    let ticks = (t_s / dt_s - 1e-9).ceil();
    if ticks <= 0.0 {
        0
    } else {
        ticks as u64
    }
}

pub(super) fn validate(raw: RawScenario, file: &str) -> Result<Scenario, ScenarioError> {
    let ctx = Ctx { file };

    // [scenario]
    let header = &raw.scenario;
    if !is_valid_name(&header.name) {
        return Err(ctx.invalid(
            "scenario.name",
            quoted(&header.name),
            "not a valid name (allowed: A-Z a-z 0-9 _ - and . not in first place, 1 to 64 \
             characters)",
        ));
    }
    let dt_s = ctx.positive("scenario.dt_s", header.dt_s.unwrap_or(DEFAULT_DT_S))?;
    let ticks = ticks_for(
        file,
        header.duration_s,
        dt_s,
        "scenario.duration_s",
        raw.agents.len(),
    )?;
    let neighbour_delay_ticks = match header.neighbour_delay_ticks {
        None => DEFAULT_NEIGHBOUR_DELAY_TICKS,
        Some(n @ 0..=500) => n as usize,
        Some(other) => {
            return Err(ctx.invalid(
                "scenario.neighbour_delay_ticks",
                other.to_string(),
                "must be 0 to 500 (ticks)",
            ))
        }
    };
    let neighbour_loss = header.neighbour_loss.unwrap_or(0.0);
    if !(neighbour_loss.is_finite() && (0.0..1.0).contains(&neighbour_loss)) {
        return Err(ctx.invalid(
            "scenario.neighbour_loss",
            neighbour_loss.to_string(),
            "must be a probability >= 0 and < 1",
        ));
    }

    // [gains]
    let gains_uav = raw
        .gains
        .uav
        .resolve()
        .map_err(|error| ScenarioError::Gains {
            file: file.to_string(),
            kind: "uav",
            error,
        })?;
    let mut ugv_config: GainsConfig = raw.gains.uav.overlay(&raw.gains.ugv);
    // The UGV holds `ugv.angle_deg` through its orientation term; the agent
    // crate's c1_delta default (0, orientation off) would silently ignore
    // the angle, so UGVs get the thesis's orientation gain unless a file
    // sets one.
    if ugv_config.c1_delta.is_none() {
        ugv_config.c1_delta = Some(DEFAULT_UGV_C1_DELTA);
    }
    let gains_ugv = ugv_config.resolve().map_err(|error| ScenarioError::Gains {
        file: file.to_string(),
        kind: "ugv",
        error,
    })?;

    // [[agents]]
    let agents_in_file = agents(&ctx, &raw.agents)?;
    let uav_ids: Vec<String> = agents_in_file
        .iter()
        .filter(|a| a.kind == AgentKind::Uav)
        .map(|a| a.id.clone())
        .collect();
    let ugv_ids: Vec<String> = agents_in_file
        .iter()
        .filter(|a| a.kind == AgentKind::Ugv)
        .map(|a| a.id.clone())
        .collect();
    if !ugv_ids.is_empty() && uav_ids.is_empty() {
        return Err(ctx.structure(
            "agents",
            format!(
                "the fleet has UGVs ({}) but no UAV for them to follow",
                ugv_ids.join(", ")
            ),
        ));
    }

    let formation = formation(&ctx, raw.formation.as_ref(), &uav_ids, gains_uav.d)?;
    let goal = raw.goal.as_ref().map(|g| goal(&ctx, g, dt_s)).transpose()?;
    let orientation = raw
        .orientation
        .as_ref()
        .map(|o| orientation(&ctx, o, &agents_in_file))
        .transpose()?;
    let obstacles = obstacles(&ctx, &raw.obstacles, dt_s)?;

    let ugv = match (&raw.ugv, ugv_ids.is_empty()) {
        (Some(u), _) => Some(ugv(&ctx, u, dt_s)?),
        (None, true) => None,
        (None, false) => {
            return Err(ctx.structure(
                "ugv",
                format!(
                    "a [ugv] table (at least d_ugv) is required because the fleet has UGVs ({})",
                    ugv_ids.join(", ")
                ),
            ))
        }
    };

    let noise = match &raw.noise {
        None => None,
        Some(n) => Some(NoiseSpec {
            mean: ctx.finite("noise.mean", n.mean.unwrap_or(0.0))?,
            std_dev: ctx
                .non_negative("noise.std_dev", n.std_dev.unwrap_or(DEFAULT_NOISE_STD_DEV))?,
        }),
    };

    let safety_uav = safety(&ctx, &raw.safety, flockmesh_agent::step::RobotKind::Uav)?;
    let safety_ugv = safety(&ctx, &raw.safety, flockmesh_agent::step::RobotKind::Ugv)?;
    let limits_uav = limits(&ctx, "limits.uav", &raw.limits.uav)?;
    let limits_ugv = limits(&ctx, "limits.ugv", &raw.limits.ugv)?;
    for (index, agent) in raw.agents.iter().enumerate() {
        let (fence, name) = match agent.kind {
            AgentKind::Uav => (&limits_uav.geofence, "limits.uav.geofence"),
            AgentKind::Ugv => (&limits_ugv.geofence, "limits.ugv.geofence"),
        };
        if let Some(g) = fence {
            let inside = (0..3).all(|k| agent.q[k] >= g.min[k] && agent.q[k] <= g.max[k]);
            if !inside {
                return Err(ctx.invalid(
                    format!("agents[{index}].q"),
                    vec_text(&agent.q),
                    format!("outside {name}"),
                ));
            }
        }
    }

    let models = models(&ctx, &raw.models, dt_s, !uav_ids.is_empty())?;
    let expect = expect(
        &ctx,
        &raw.expect,
        &ExpectNeeds {
            uavs: uav_ids.len(),
            agents: agents_in_file.len(),
            goal: goal.is_some(),
            orientation: orientation.is_some(),
            obstacles: !obstacles.is_empty(),
            ugvs: !ugv_ids.is_empty(),
        },
    )?;

    let mut agents = agents_in_file;
    agents.sort_by(|a, b| a.id.cmp(&b.id));
    let faults = faults(&ctx, &raw.faults, dt_s, ticks, &agents)?;
    let battery = schedule::battery(&ctx, raw.battery.as_ref(), &mut agents)?;
    let flight = schedule::flight(&ctx, &raw.flight, battery.as_ref())?;
    let fence_z = limits_uav.geofence.as_ref().map(|g| (g.min[2], g.max[2]));
    let mission = schedule::mission(&ctx, &raw.mission, dt_s, ticks, &agents, fence_z)?;

    Ok(Scenario {
        origin: file.to_string(),
        meta: Meta {
            name: header.name.clone(),
            title: header.title.clone(),
            source: header.source.clone(),
            notes: header.notes.clone(),
        },
        dt_s,
        duration_s: header.duration_s,
        ticks,
        seed: header.seed,
        neighbour_delay_ticks,
        neighbour_loss,
        gains_uav,
        gains_ugv,
        formation,
        agents,
        goal,
        orientation,
        obstacles,
        ugv,
        noise,
        limits_uav,
        limits_ugv,
        safety_uav,
        safety_ugv,
        models,
        expect,
        faults,
        flight,
        battery,
        mission,
    })
}

/// `[safety]`, resolved for one kind of robot.
fn safety(
    ctx: &Ctx,
    raw: &flockmesh_agent::safety::SafetyConfig,
    kind: flockmesh_agent::step::RobotKind,
) -> Result<flockmesh_agent::safety::SafetyParams, ScenarioError> {
    use flockmesh_agent::law::LawError;
    raw.resolve(kind, "safety").map_err(|e| match e {
        LawError::Invalid {
            field,
            value,
            requirement,
        } => ctx.invalid(field, num(value), requirement),
        LawError::NonFinite { field } => ctx.invalid(field, "non-finite", "must be finite"),
        other => ctx.structure("safety", other.to_string()),
    })
}
