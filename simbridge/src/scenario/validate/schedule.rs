//! `[battery]`, `[flight]` and the `[[mission]]` schedule: times within
//! the run, ids of the fleet, the fields each command needs and no others,
//! a take-off height inside the UAVs' geofence.

use super::*;
use flockmesh_agent::flight::FlightParams;
use flockmesh_schemas::FlightOrder;

use crate::scenario::raw::{RawBattery, RawMission, RawMissionCommand};

/// `[battery]`; the agents' starting fractions default to 1 with it, and
/// are refused without it.
pub(super) fn battery(
    ctx: &Ctx,
    raw: Option<&RawBattery>,
    agents: &mut [AgentSpec],
) -> Result<Option<BatterySpec>, ScenarioError> {
    let Some(raw) = raw else {
        if let Some(i) = agents.iter().position(|a| a.battery.is_some()) {
            return Err(ctx.structure(
                format!("agents[{i}].battery"),
                "a starting battery needs a [battery] table (uav_endurance_s)",
            ));
        }
        return Ok(None);
    };
    let endurance = ctx.positive("battery.uav_endurance_s", raw.uav_endurance_s)?;
    if endurance > 1e6 {
        return Err(ctx.invalid("battery.uav_endurance_s", num(endurance), "at most 1e6 s"));
    }
    let low = raw
        .low_fraction
        .unwrap_or(FlightParams::default().low_battery);
    if !(low.is_finite() && (0.0..=1.0).contains(&low)) {
        return Err(ctx.invalid(
            "battery.low_fraction",
            num(low),
            "must be a fraction in [0, 1]",
        ));
    }
    for a in agents.iter_mut().filter(|a| a.kind == AgentKind::Uav) {
        a.battery.get_or_insert(1.0);
    }
    Ok(Some(BatterySpec {
        uav_endurance_s: endurance,
        low_fraction: low,
    }))
}

/// `[flight]`, with `[battery] low_fraction` as its `low_battery`.
pub(super) fn flight(
    ctx: &Ctx,
    raw: &FlightParams,
    battery: Option<&BatterySpec>,
) -> Result<FlightParams, ScenarioError> {
    let mut params = raw.clone();
    if let Some(b) = battery {
        params.low_battery = b.low_fraction;
    }
    params
        .validate("flight")
        .map_err(|e| ctx.invalid(e.field, num(e.value), e.requirement))?;
    Ok(params)
}

/// `[[mission]]`, in time order (entries at the same tick keep file order).
pub(super) fn mission(
    ctx: &Ctx,
    raw: &[RawMission],
    dt_s: f64,
    ticks: u64,
    agents: &[AgentSpec],
    uav_fence_z: Option<(f64, f64)>,
) -> Result<Vec<MissionSpec>, ScenarioError> {
    let mut out = Vec::with_capacity(raw.len());
    for (index, m) in raw.iter().enumerate() {
        let field = |name: &str| format!("mission[{index}].{name}");
        let at_s = ctx.non_negative(&field("at_s"), m.at_s)?;
        let tick = tick_at_or_after(at_s, dt_s);
        if tick >= ticks {
            return Err(ctx.invalid(
                field("at_s"),
                num(at_s),
                format!("at or after the end of the run ({} s)", ticks as f64 * dt_s),
            ));
        }
        let refuse = |name: &str, present: bool| {
            if present {
                Err(ctx.structure(
                    field(name),
                    format!("not used by command = {:?}", m.command),
                ))
            } else {
                Ok(())
            }
        };
        let flight_like = matches!(
            m.command,
            RawMissionCommand::Takeoff
                | RawMissionCommand::Land
                | RawMissionCommand::Hold
                | RawMissionCommand::Resume
        );
        if m.command != RawMissionCommand::Takeoff {
            refuse("height_m", m.height_m.is_some())?;
            refuse("force", m.force.is_some())?;
        }
        if m.command != RawMissionCommand::Goal {
            refuse("q", m.q.is_some())?;
            refuse("p", m.p.is_some())?;
        }
        if !flight_like {
            refuse("ids", m.ids.is_some())?;
        }
        let mut ids = Vec::new();
        for (j, id) in m.ids.iter().flatten().enumerate() {
            let f = format!("mission[{index}].ids[{j}]");
            ctx.id(&f, id)?;
            if !agents.iter().any(|a| &a.id == id) {
                return Err(ctx.invalid(f, quoted(id), "not an agent of the fleet"));
            }
            if ids.contains(id) {
                return Err(ctx.invalid(f, quoted(id), "listed twice"));
            }
            ids.push(id.clone());
        }
        if m.ids.as_ref().is_some_and(|v| v.is_empty()) {
            return Err(ctx.structure(
                field("ids"),
                "an empty list names no robot: leave ids out for the whole fleet",
            ));
        }
        ids.sort();
        let order = match m.command {
            RawMissionCommand::Takeoff => {
                let h = m.height_m.ok_or_else(|| {
                    ctx.structure(field("height_m"), "command = \"takeoff\" needs height_m")
                })?;
                let h = ctx.positive(&field("height_m"), h)?;
                if let Some((min, max)) = uav_fence_z {
                    if !(min..=max).contains(&h) {
                        return Err(ctx.invalid(
                            field("height_m"),
                            num(h),
                            format!("outside the UAVs' geofence z range [{min}, {max}]"),
                        ));
                    }
                }
                if h > flockmesh_schemas::limits::MAX_LENGTH_M {
                    return Err(ctx.invalid(field("height_m"), num(h), "beyond 10 km"));
                }
                Some(FlightOrder::Takeoff { height_m: h })
            }
            RawMissionCommand::Land => Some(FlightOrder::Land),
            RawMissionCommand::Hold => Some(FlightOrder::Hold),
            RawMissionCommand::Resume => Some(FlightOrder::Resume),
            _ => None,
        };
        let action = match (order, m.command) {
            (Some(order), _) => MissionAction::Flight {
                name: order.as_str(),
                height_m: match order {
                    FlightOrder::Takeoff { height_m } => Some(height_m),
                    _ => None,
                },
                order,
                ids,
                force: m.force.unwrap_or(false),
            },
            (None, RawMissionCommand::Goal) => {
                let q =
                    m.q.ok_or_else(|| ctx.structure(field("q"), "command = \"goal\" needs q"))?;
                let q = ctx.position(&field("q"), &q)?;
                let p = ctx.velocity(&field("p"), &m.p.unwrap_or([0.0; 3]))?;
                MissionAction::Goal {
                    q: [q.x, q.y, q.z],
                    p: [p.x, p.y, p.z],
                }
            }
            (None, RawMissionCommand::Estop) => MissionAction::Estop,
            (None, _) => MissionAction::Clear,
        };
        out.push(MissionSpec { at_s, tick, action });
    }
    // Stable: entries of one tick keep their file order.
    out.sort_by_key(|m| m.tick);
    Ok(out)
}
