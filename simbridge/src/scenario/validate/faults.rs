//! `[[faults]]`: times within the run, agents of the fleet, the fields each kind needs.

use super::*;

/// `[[faults]]`: times within the run, agents of the fleet, the fields
/// each kind needs and no others.
pub(super) fn faults(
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
