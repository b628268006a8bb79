//! Raw file → validated [`Scenario`]: defaults, derivations and every check.
//!
//! Checks run in file order (header, gains, agents, formation, goal, ...) and
//! stop at the first problem, whose message names the field path and the
//! value as written.

use std::collections::{BTreeMap, BTreeSet};

use flockmesh_agent::law::{Formation, GainsConfig};
use flockmesh_coordinator::clustering::StableParams;

use super::raw::{
    RawAgent, RawClusterRule, RawExpect, RawFault, RawFaultKey, RawFaultKind, RawFormation,
    RawFormationKind, RawGoal, RawLimits, RawModels, RawObstacle, RawObstacleKind, RawOrientation,
    RawScenario, RawShapeName, RawUavModel, RawUgv, RawUgvModel,
};
use super::{
    is_valid_id, is_valid_name, AgentKind, AgentSpec, ClusterRuleSpec, ExpectSpec, FaultAction,
    FaultKey, FaultSpec, FormationSpec, GoalPoint, GoalSpec, GoalWaypoint, LimitsSpec, Meta,
    ModelsSpec, NoiseSpec, ObstacleGeometry, ObstacleSpec, ObstacleTrack, OrientationSpec,
    Scenario, ScenarioError, ShapeName, UavModelKind, UgvModelKind, UgvSpec, Vec3, DEFAULT_DT_S,
    DEFAULT_NEIGHBOUR_DELAY_TICKS, MAX_AGENTS, MAX_TICKS, MAX_UGV_ID_LEN,
};
use crate::model::{Discretisation, UavParams};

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

fn num(v: f64) -> String {
    format!("{v}")
}

fn vec_text(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", v[0], v[1], v[2])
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

    fn id(&self, field: &str, id: &str) -> Result<(), ScenarioError> {
        if is_valid_id(id) {
            Ok(())
        } else {
            Err(self.invalid(field, quoted(id), ID_RULE))
        }
    }
}

/// `round(duration_s / dt_s)`, checked to be between 1 and [`MAX_TICKS`].
pub(super) fn ticks_for(
    file: &str,
    duration_s: f64,
    dt_s: f64,
    field: &str,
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
    let ticks = ticks_for(file, header.duration_s, dt_s, "scenario.duration_s")?;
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
            AgentKind::Uav => (limits_uav.geofence, "limits.uav.geofence"),
            AgentKind::Ugv => (limits_ugv.geofence, "limits.ugv.geofence"),
        };
        if let Some((min, max)) = fence {
            let inside = (0..3).all(|k| agent.q[k] >= min[k] && agent.q[k] <= max[k]);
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

/// `[[faults]]`: times within the run, agents of the fleet, the fields
/// each kind needs and no others.
fn faults(
    ctx: &Ctx,
    raw: &[RawFault],
    dt_s: f64,
    ticks: u64,
    agents: &[AgentSpec],
) -> Result<Vec<FaultSpec>, ScenarioError> {
    let mut out = Vec::with_capacity(raw.len());
    for (index, f) in raw.iter().enumerate() {
        let field = |name: &str| format!("faults[{index}].{name}");
        let t_s = ctx.non_negative(&field("t_s"), f.t_s)?;
        let tick = tick_at_or_after(t_s, dt_s);
        if tick >= ticks {
            return Err(ctx.invalid(
                field("t_s"),
                num(t_s),
                format!("at or after the end of the run ({} s)", ticks as f64 * dt_s),
            ));
        }
        let agent = match &f.agent {
            Some(id) => {
                ctx.id(&field("agent"), id)?;
                if !agents.iter().any(|a| &a.id == id) {
                    return Err(ctx.invalid(
                        field("agent"),
                        quoted(id),
                        "not an agent of the fleet",
                    ));
                }
                Some(id.clone())
            }
            None => None,
        };
        let needs_agent = |agent: Option<String>| {
            agent.ok_or_else(|| ctx.structure(field("agent"), "this fault kind needs an agent"))
        };
        let refuse = |name: &str, present: bool| {
            if present {
                Err(ctx.structure(field(name), "not used by this fault kind"))
            } else {
                Ok(())
            }
        };
        if f.kind != RawFaultKind::Garbage {
            refuse("key", f.key.is_some())?;
            refuse("count", f.count.is_some())?;
        }
        let action = match f.kind {
            RawFaultKind::Kill => FaultAction::Kill {
                agent: needs_agent(agent)?,
            },
            RawFaultKind::Restart => FaultAction::Restart {
                agent: needs_agent(agent)?,
            },
            RawFaultKind::Pause => FaultAction::Pause {
                agent: needs_agent(agent)?,
            },
            RawFaultKind::Resume => FaultAction::Resume {
                agent: needs_agent(agent)?,
            },
            RawFaultKind::Estop => {
                refuse("agent", agent.is_some())?;
                FaultAction::Estop
            }
            RawFaultKind::Clear => {
                refuse("agent", agent.is_some())?;
                FaultAction::Clear
            }
            RawFaultKind::Garbage => {
                let key = match f.key {
                    Some(RawFaultKey::Pose) => FaultKey::Pose,
                    Some(RawFaultKey::Cmd) => FaultKey::Cmd,
                    Some(RawFaultKey::Goal) => FaultKey::Goal,
                    None => {
                        return Err(ctx.structure(
                            field("key"),
                            "a garbage fault needs key = \"pose\", \"cmd\" or \"goal\"",
                        ))
                    }
                };
                let agent = match key {
                    FaultKey::Goal => {
                        refuse("agent", agent.is_some())?;
                        None
                    }
                    FaultKey::Pose | FaultKey::Cmd => Some(needs_agent(agent)?),
                };
                let count = f.count.unwrap_or(1);
                if !(1..=MAX_GARBAGE_COUNT).contains(&count) {
                    return Err(ctx.invalid(
                        field("count"),
                        count.to_string(),
                        format!("must be between 1 and {MAX_GARBAGE_COUNT}"),
                    ));
                }
                FaultAction::Garbage {
                    agent,
                    key,
                    count: count as u32,
                }
            }
        };
        out.push(FaultSpec { t_s, tick, action });
    }
    Ok(out)
}

/// The agents in file order, checked.
fn agents(ctx: &Ctx, raw: &[RawAgent]) -> Result<Vec<AgentSpec>, ScenarioError> {
    if raw.is_empty() {
        return Err(ctx.structure(
            "agents",
            "the fleet is empty: add at least one [[agents]] table",
        ));
    }
    if raw.len() > MAX_AGENTS {
        return Err(ctx.invalid(
            "agents",
            format!("{} agents", raw.len()),
            format!("at most {MAX_AGENTS} agents allowed"),
        ));
    }
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(raw.len());
    for (i, a) in raw.iter().enumerate() {
        let field = |name: &str| format!("agents[{i}].{name}");
        ctx.id(&field("id"), &a.id)?;
        if let Some(first) = seen.insert(a.id.as_str(), i) {
            return Err(ctx.invalid(
                field("id"),
                quoted(&a.id),
                format!("duplicate id (also agents[{first}].id)"),
            ));
        }
        let kind = a.kind;
        if kind == AgentKind::Ugv && a.id.len() > MAX_UGV_ID_LEN {
            return Err(ctx.invalid(
                field("id"),
                quoted(&a.id),
                format!(
                    "a UGV id may have at most {MAX_UGV_ID_LEN} characters (its virtual cluster \
                     neighbour is called cluster-<id>)"
                ),
            ));
        }
        let q = ctx.vec3(&field("q"), &a.q)?;
        let p = ctx.vec3(&field("p"), &a.p.unwrap_or([0.0; 3]))?;
        let yaw_deg = ctx.finite(&field("yaw_deg"), a.yaw_deg.unwrap_or(0.0))?;
        out.push(AgentSpec {
            id: a.id.clone(),
            kind,
            q,
            p,
            yaw_rad: yaw_deg.to_radians(),
            yaw_deg,
        });
    }
    Ok(out)
}

fn formation(
    ctx: &Ctx,
    raw: Option<&RawFormation>,
    uav_ids: &[String],
    d: f64,
) -> Result<FormationSpec, ScenarioError> {
    let Some(raw) = raw else {
        return Ok(FormationSpec {
            shape: None,
            formation: Formation::Lattice,
        });
    };
    match raw.kind {
        RawFormationKind::Lattice => {
            if let Some(shape) = raw.shape {
                return Err(ctx.invalid(
                    "formation.shape",
                    quoted(shape_str(shape)),
                    "only allowed with kind = \"shape\"",
                ));
            }
            if raw.points.is_some() {
                return Err(ctx.structure("formation.points", "only allowed with kind = \"shape\""));
            }
            Ok(FormationSpec {
                shape: None,
                formation: Formation::Lattice,
            })
        }
        RawFormationKind::Shape => match (raw.shape, &raw.points) {
            (Some(_), Some(_)) => Err(ctx.structure(
                "formation",
                "give either shape or [formation.points], not both",
            )),
            (None, None) => Err(ctx.structure(
                "formation",
                "kind = \"shape\" needs shape = \"...\" or a [formation.points] table",
            )),
            (Some(shape), None) => named_shape(ctx, shape, uav_ids, d),
            (None, Some(points)) => explicit_points(ctx, points, uav_ids),
        },
    }
}

fn shape_str(shape: RawShapeName) -> &'static str {
    match shape {
        RawShapeName::Pair => "pair",
        RawShapeName::Triangle => "triangle",
        RawShapeName::Square => "square",
        RawShapeName::Pentagon => "pentagon",
        RawShapeName::Polygon => "polygon",
    }
}

fn named_shape(
    ctx: &Ctx,
    shape: RawShapeName,
    uav_ids: &[String],
    d: f64,
) -> Result<FormationSpec, ScenarioError> {
    let (needed, name) = match shape {
        RawShapeName::Pair => (Some(2), ShapeName::Pair),
        RawShapeName::Triangle => (Some(3), ShapeName::Triangle),
        RawShapeName::Square => (Some(4), ShapeName::Square),
        RawShapeName::Pentagon => (Some(5), ShapeName::Pentagon),
        RawShapeName::Polygon => (None, ShapeName::Polygon),
    };
    let n = uav_ids.len();
    let fits = match needed {
        Some(k) => n == k,
        None => n >= 2,
    };
    if !fits {
        let wanted = needed.map_or("at least 2".to_string(), |k| k.to_string());
        return Err(ctx.invalid(
            "formation.shape",
            quoted(shape_str(shape)),
            format!("needs {wanted} UAVs, the fleet has {n}"),
        ));
    }
    // Vertex k goes to the k-th UAV in file order, so the file decides who
    // stands where.
    let built = match shape {
        RawShapeName::Pair => Formation::pair(d, uav_ids),
        RawShapeName::Triangle => Formation::triangle(d, uav_ids),
        RawShapeName::Square => Formation::square(d, uav_ids),
        RawShapeName::Pentagon => Formation::pentagon(d, uav_ids),
        RawShapeName::Polygon => Formation::polygon(n, d, uav_ids),
    }
    .map_err(|e| ctx.invalid("formation.shape", quoted(shape_str(shape)), e.to_string()))?;
    Ok(FormationSpec {
        shape: Some(name),
        formation: built,
    })
}

fn explicit_points(
    ctx: &Ctx,
    points: &BTreeMap<String, [f64; 3]>,
    uav_ids: &[String],
) -> Result<FormationSpec, ScenarioError> {
    let uavs: BTreeSet<&str> = uav_ids.iter().map(String::as_str).collect();
    let mut template = BTreeMap::new();
    for (id, point) in points {
        let field = format!("formation.points.{id}");
        if !uavs.contains(id.as_str()) {
            return Err(ctx.invalid(field, vec_text(point), "not a UAV of the fleet"));
        }
        template.insert(id.clone(), ctx.vec3(&field, point)?);
    }
    if let Some(missing) = uav_ids.iter().find(|id| !points.contains_key(*id)) {
        return Err(ctx.structure(
            "formation.points",
            format!("no point for UAV {missing:?} (every UAV needs one)"),
        ));
    }
    let built =
        Formation::shape(template).map_err(|e| ctx.structure("formation.points", e.to_string()))?;
    Ok(FormationSpec {
        shape: None,
        formation: built,
    })
}

fn goal(ctx: &Ctx, raw: &RawGoal, dt_s: f64) -> Result<GoalSpec, ScenarioError> {
    let initial = GoalPoint {
        q: ctx.vec3("goal.q", &raw.q)?,
        p: ctx.vec3("goal.p", &raw.p.unwrap_or([0.0; 3]))?,
    };
    let mut waypoints = Vec::with_capacity(raw.waypoints.len());
    let mut last_t: Option<f64> = None;
    for (i, w) in raw.waypoints.iter().enumerate() {
        let field = |name: &str| format!("goal.waypoints[{i}].{name}");
        let t_s = ctx.non_negative(&field("t_s"), w.t_s)?;
        if let Some(prev) = last_t {
            if t_s <= prev {
                return Err(ctx.invalid(
                    field("t_s"),
                    num(t_s),
                    format!("must be later than the previous waypoint's t_s = {prev}"),
                ));
            }
        }
        last_t = Some(t_s);
        waypoints.push(GoalWaypoint {
            t_s,
            tick: tick_at_or_after(t_s, dt_s),
            goal: GoalPoint {
                q: ctx.vec3(&field("q"), &w.q)?,
                p: ctx.vec3(&field("p"), &w.p.unwrap_or([0.0; 3]))?,
            },
        });
    }
    Ok(GoalSpec { initial, waypoints })
}

fn orientation(
    ctx: &Ctx,
    raw: &RawOrientation,
    agents: &[AgentSpec],
) -> Result<OrientationSpec, ScenarioError> {
    let reference_deg = ctx.finite("orientation.reference_deg", raw.reference_deg)?;
    match agents.iter().find(|a| a.id == raw.agent) {
        None => Err(ctx.invalid(
            "orientation.agent",
            quoted(&raw.agent),
            "not an agent of the fleet",
        )),
        Some(a) if a.kind != AgentKind::Uav => Err(ctx.invalid(
            "orientation.agent",
            quoted(&raw.agent),
            "must be a UAV (UGVs hold their own angle, ugv.angle_deg)",
        )),
        Some(_) => Ok(OrientationSpec {
            reference_rad: reference_deg.to_radians(),
            reference_deg,
            agent: raw.agent.clone(),
        }),
    }
}

fn obstacles(
    ctx: &Ctx,
    raw: &[RawObstacle],
    dt_s: f64,
) -> Result<Vec<ObstacleSpec>, ScenarioError> {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(raw.len());
    for (i, o) in raw.iter().enumerate() {
        let field = |name: &str| format!("obstacles[{i}].{name}");
        ctx.id(&field("id"), &o.id)?;
        if let Some(first) = seen.insert(o.id.as_str(), i) {
            return Err(ctx.invalid(
                field("id"),
                quoted(&o.id),
                format!("duplicate id (also obstacles[{first}].id)"),
            ));
        }
        let not_for = |name: &str, kind: &str| {
            ctx.structure(field(name), format!("not allowed for kind = \"{kind}\""))
        };
        let spec = match o.kind {
            RawObstacleKind::Sphere => {
                if o.point.is_some() {
                    return Err(not_for("point", "sphere"));
                }
                if o.normal.is_some() {
                    return Err(not_for("normal", "sphere"));
                }
                let centre = o
                    .centre
                    .ok_or_else(|| ctx.structure(field("centre"), "required for a sphere"))?;
                let radius = o
                    .radius
                    .ok_or_else(|| ctx.structure(field("radius"), "required for a sphere"))?;
                let centre = ctx.vec3(&field("centre"), &centre)?;
                let radius = ctx.positive(&field("radius"), radius)?;
                let track = if o.waypoints.is_empty() {
                    if o.interpolate.is_some() {
                        return Err(ctx.structure(
                            field("interpolate"),
                            "only meaningful with [[obstacles.waypoints]]",
                        ));
                    }
                    None
                } else {
                    let mut knots = vec![(0.0, 0, centre)];
                    for (k, w) in o.waypoints.iter().enumerate() {
                        let wfield = |name: &str| format!("obstacles[{i}].waypoints[{k}].{name}");
                        let t_s = ctx.positive(&wfield("t_s"), w.t_s)?;
                        let prev = knots[knots.len() - 1].0;
                        if t_s <= prev {
                            return Err(ctx.invalid(
                                wfield("t_s"),
                                num(t_s),
                                format!("must be later than {prev} (the previous knot)"),
                            ));
                        }
                        let tick = tick_at_or_after(t_s, dt_s);
                        knots.push((t_s, tick, ctx.vec3(&wfield("centre"), &w.centre)?));
                    }
                    Some(ObstacleTrack {
                        knots,
                        interpolate: o.interpolate.unwrap_or(true),
                    })
                };
                ObstacleSpec {
                    id: o.id.clone(),
                    geometry: ObstacleGeometry::Sphere { centre, radius },
                    track,
                }
            }
            RawObstacleKind::Wall => {
                if o.centre.is_some() {
                    return Err(not_for("centre", "wall"));
                }
                if o.radius.is_some() {
                    return Err(not_for("radius", "wall"));
                }
                if !o.waypoints.is_empty() {
                    return Err(ctx.structure(field("waypoints"), "only spheres can move"));
                }
                if o.interpolate.is_some() {
                    return Err(not_for("interpolate", "wall"));
                }
                let point = o
                    .point
                    .ok_or_else(|| ctx.structure(field("point"), "required for a wall"))?;
                let normal = o
                    .normal
                    .ok_or_else(|| ctx.structure(field("normal"), "required for a wall"))?;
                let point = ctx.vec3(&field("point"), &point)?;
                let n = ctx.vec3(&field("normal"), &normal)?;
                let norm = n.norm();
                if norm < 1e-9 {
                    return Err(ctx.invalid(
                        field("normal"),
                        vec_text(&normal),
                        "must be a nonzero vector",
                    ));
                }
                ObstacleSpec {
                    id: o.id.clone(),
                    geometry: ObstacleGeometry::Wall {
                        point,
                        normal: n / norm,
                    },
                    track: None,
                }
            }
        };
        out.push(spec);
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(out)
}

fn ugv(ctx: &Ctx, raw: &RawUgv, dt_s: f64) -> Result<UgvSpec, ScenarioError> {
    let d_ugv = ctx.positive("ugv.d_ugv", raw.d_ugv)?;
    let angle_deg = ctx.finite("ugv.angle_deg", raw.angle_deg.unwrap_or(DEFAULT_ANGLE_DEG))?;
    let peer_radius = ctx.non_negative(
        "ugv.peer_radius",
        raw.peer_radius.unwrap_or(DEFAULT_PEER_RADIUS_M),
    )?;
    let period_s = ctx.positive("ugv.cluster_period_s", raw.cluster_period_s.unwrap_or(dt_s))?;
    let period_ticks = (period_s / dt_s).round();
    if period_ticks < 1.0 || (period_ticks * dt_s - period_s).abs() > 1e-6 * period_s {
        return Err(ctx.invalid(
            "ugv.cluster_period_s",
            num(period_s),
            format!("must be a whole multiple (>= 1) of dt_s = {dt_s}"),
        ));
    }
    let max_iterations = raw.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS);
    if !(1..=MAX_MAX_ITERATIONS).contains(&max_iterations) {
        return Err(ctx.invalid(
            "ugv.max_iterations",
            max_iterations.to_string(),
            format!("must be between 1 and {MAX_MAX_ITERATIONS}"),
        ));
    }
    // [ugv.stable] is checked whatever the rule, so switching a scenario
    // between the rules needs only the one key changed.
    let stable = raw.stable.as_ref();
    let restarts = stable
        .and_then(|s| s.restarts)
        .unwrap_or(StableParams::default().restarts as i64);
    if !(1..=MAX_RESTARTS).contains(&restarts) {
        return Err(ctx.invalid(
            "ugv.stable.restarts",
            restarts.to_string(),
            format!("must be between 1 and {MAX_RESTARTS}"),
        ));
    }
    let margin_m = ctx.non_negative(
        "ugv.stable.margin_m",
        stable
            .and_then(|s| s.margin_m)
            .unwrap_or(StableParams::default().margin_m),
    )?;
    let hold_time_s = ctx.non_negative(
        "ugv.stable.hold_time_s",
        stable
            .and_then(|s| s.hold_time_s)
            .unwrap_or(StableParams::default().hold_time_s),
    )?;
    let rule = match raw.cluster_rule.unwrap_or(RawClusterRule::Stable) {
        RawClusterRule::Thesis => ClusterRuleSpec::Thesis,
        RawClusterRule::Stable => ClusterRuleSpec::Stable {
            restarts: restarts as usize,
            margin_m,
            hold_time_s,
        },
    };
    Ok(UgvSpec {
        d_ugv,
        angle_rad: angle_deg.to_radians(),
        angle_deg,
        peer_radius,
        rule,
        cluster_period_s: period_s,
        cluster_period_ticks: period_ticks as u64,
        max_iterations: max_iterations as usize,
        command: raw.command.unwrap_or_default(),
    })
}

fn limits(ctx: &Ctx, prefix: &str, raw: &RawLimits) -> Result<LimitsSpec, ScenarioError> {
    let max_speed = raw
        .max_speed
        .map(|v| ctx.positive(&format!("{prefix}.max_speed"), v))
        .transpose()?;
    let max_accel = raw
        .max_accel
        .map(|v| ctx.positive(&format!("{prefix}.max_accel"), v))
        .transpose()?;
    let geofence = match &raw.geofence {
        None => None,
        Some(g) => {
            let min = ctx.vec3(&format!("{prefix}.geofence.min"), &g.min)?;
            let max = ctx.vec3(&format!("{prefix}.geofence.max"), &g.max)?;
            if let Some(axis) = (0..3).find(|&k| min[k] >= max[k]) {
                return Err(ctx.invalid(
                    format!("{prefix}.geofence.max"),
                    vec_text(&g.max),
                    format!(
                        "must exceed geofence.min = {} on every axis (axis {} does not)",
                        vec_text(&g.min),
                        ["x", "y", "z"][axis]
                    ),
                ));
            }
            Some((min, max))
        }
    };
    Ok(LimitsSpec {
        max_speed,
        max_accel,
        geofence,
    })
}

fn models(
    ctx: &Ctx,
    raw: &RawModels,
    dt_s: f64,
    has_uavs: bool,
) -> Result<ModelsSpec, ScenarioError> {
    let uav = match raw.uav.unwrap_or(RawUavModel::Zoh) {
        RawUavModel::Zoh => UavModelKind::Zoh,
        RawUavModel::Euler => UavModelKind::Euler,
    };
    if has_uavs {
        let params = UavParams {
            discretisation: match uav {
                UavModelKind::Zoh => Discretisation::ZeroOrderHold,
                UavModelKind::Euler => Discretisation::ForwardEuler,
            },
            ..UavParams::crazyflie(dt_s)
        };
        params
            .validate()
            .map_err(|e| ctx.invalid("models.uav", quoted(uav_str(uav)), e.to_string()))?;
    }
    let ugv = match raw.ugv.unwrap_or(RawUgvModel::Integrator) {
        RawUgvModel::Integrator => UgvModelKind::Integrator,
        RawUgvModel::Omni => UgvModelKind::Omni,
    };
    Ok(ModelsSpec { uav, ugv })
}

fn uav_str(kind: UavModelKind) -> &'static str {
    match kind {
        UavModelKind::Zoh => "zoh",
        UavModelKind::Euler => "euler",
    }
}

/// What the fleet and tables offer, for checking that each expectation
/// has a metric to compare against.
struct ExpectNeeds {
    uavs: usize,
    agents: usize,
    goal: bool,
    orientation: bool,
    obstacles: bool,
    ugvs: bool,
}

fn expect(ctx: &Ctx, raw: &RawExpect, has: &ExpectNeeds) -> Result<ExpectSpec, ScenarioError> {
    let check = |name: &str,
                 value: Option<f64>,
                 signed: bool,
                 available: bool,
                 needs: &str|
     -> Result<Option<f64>, ScenarioError> {
        let Some(v) = value else { return Ok(None) };
        let field = format!("expect.{name}");
        if signed {
            ctx.finite(&field, v)?;
        } else {
            ctx.non_negative(&field, v)?;
        }
        if !available {
            return Err(ctx.invalid(field, num(v), format!("has nothing to check: {needs}")));
        }
        Ok(Some(v))
    };
    Ok(ExpectSpec {
        formation_error_final_mean_max_m: check(
            "formation_error_final_mean_max_m",
            raw.formation_error_final_mean_max_m,
            false,
            has.uavs >= 2,
            "needs at least 2 UAVs",
        )?,
        goal_error_final_max_m: check(
            "goal_error_final_max_m",
            raw.goal_error_final_max_m,
            false,
            has.goal && has.uavs >= 1,
            "needs a [goal] and at least one UAV",
        )?,
        goal_error_final_min_m: check(
            "goal_error_final_min_m",
            raw.goal_error_final_min_m,
            false,
            has.goal && has.uavs >= 1,
            "needs a [goal] and at least one UAV",
        )?,
        orientation_error_final_max_deg: check(
            "orientation_error_final_max_deg",
            raw.orientation_error_final_max_deg,
            false,
            has.orientation,
            "needs an [orientation] table",
        )?,
        obstacle_clearance_min_m: check(
            "obstacle_clearance_min_m",
            raw.obstacle_clearance_min_m,
            true,
            has.obstacles && has.uavs >= 1,
            "needs [[obstacles]] and at least one UAV",
        )?,
        ugv_cluster_error_final_max_m: check(
            "ugv_cluster_error_final_max_m",
            raw.ugv_cluster_error_final_max_m,
            false,
            has.ugvs,
            "needs UGVs in the fleet",
        )?,
        min_inter_agent_distance_min_m: check(
            "min_inter_agent_distance_min_m",
            raw.min_inter_agent_distance_min_m,
            false,
            has.agents >= 2,
            "needs at least 2 agents",
        )?,
    })
}
