//! `[goal]` (with its orientation and waypoints) and `[[obstacles]]`.

use super::*;

pub(super) fn goal(ctx: &Ctx, raw: &RawGoal, dt_s: f64) -> Result<GoalSpec, ScenarioError> {
    let initial = GoalPoint {
        q: ctx.position("goal.q", &raw.q)?,
        p: ctx.velocity("goal.p", &raw.p.unwrap_or([0.0; 3]))?,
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
                q: ctx.position(&field("q"), &w.q)?,
                p: ctx.velocity(&field("p"), &w.p.unwrap_or([0.0; 3]))?,
            },
        });
    }
    Ok(GoalSpec { initial, waypoints })
}

pub(super) fn orientation(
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

pub(super) fn obstacles(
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
                let centre = ctx.position(&field("centre"), &centre)?;
                let radius = ctx.length(&field("radius"), radius)?;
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
                        knots.push((t_s, tick, ctx.position(&wfield("centre"), &w.centre)?));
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
                let point = ctx.position(&field("point"), &point)?;
                let normal = ctx.direction(&field("normal"), &normal)?;
                ObstacleSpec {
                    id: o.id.clone(),
                    geometry: ObstacleGeometry::Wall { point, normal },
                    track: None,
                }
            }
        };
        out.push(spec);
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(out)
}
