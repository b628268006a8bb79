//! `[[agents]]` and `[formation]`: ids, kinds, starts; the lattice or the shape template.

use super::*;

/// The agents in file order, checked.
pub(super) fn agents(ctx: &Ctx, raw: &[RawAgent]) -> Result<Vec<AgentSpec>, ScenarioError> {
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
        let q = ctx.position(&field("q"), &a.q)?;
        let p = ctx.velocity(&field("p"), &a.p.unwrap_or([0.0; 3]))?;
        let yaw_deg = ctx.finite(&field("yaw_deg"), a.yaw_deg.unwrap_or(0.0))?;
        let battery = match a.battery {
            Some(b) if !(b.is_finite() && (0.0..=1.0).contains(&b)) => {
                return Err(ctx.invalid(field("battery"), num(b), "must be a fraction in [0, 1]"));
            }
            Some(_) if kind == AgentKind::Ugv => {
                return Err(ctx.structure(field("battery"), "only a UAV has a simulated battery"));
            }
            b => b,
        };
        out.push(AgentSpec {
            id: a.id.clone(),
            kind,
            q,
            p,
            yaw_rad: yaw_deg.to_radians(),
            yaw_deg,
            battery,
        });
    }
    Ok(out)
}

pub(super) fn formation(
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
        template.insert(id.clone(), ctx.position(&field, point)?);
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
