//! One lockstep tick on the simbridge's side: collecting every agent's
//! command and telemetry for the tick (and what arrives between ticks),
//! rejoining restarted agents, and turning the commands into the
//! simulation's outputs in id order.

use super::*;

/// A roster change between ticks: recorded as an event; an agent that
/// left takes its last command and telemetry with it.
pub(super) fn handle_between_ticks(
    msg: Inbound,
    roster: &mut Roster,
    sim: &mut Simulation,
    latest: &mut BTreeMap<String, AgentOutput>,
    latest_tel: &mut BTreeMap<String, Telemetry>,
) {
    match msg {
        Inbound::Alive(id, true) => {
            if let Some(e) = roster.join(&id) {
                sim.push_external_event(e);
            }
        }
        Inbound::Alive(id, false) => {
            if let Some(e) = roster.leave(&id) {
                latest.remove(&id);
                latest_tel.remove(&id);
                sim.push_external_event(e);
            }
        }
        Inbound::Unsealed(id) => sim.own_drop(DropReason::Unsealed, Some(&id)),
        Inbound::Cmd(..) | Inbound::Telemetry(..) | Inbound::Pose(..) => {}
    }
}

/// The robot's own speed limit (`[limits] max_speed` of its kind), which
/// the simulated robot holds to whatever it is told.
pub(super) fn max_speed_of(scenario: &Scenario, id: &str) -> Option<f64> {
    let kind = scenario.agents().iter().find(|a| a.id == id)?.kind;
    scenario.limits(kind).max_speed
}

/// Where a lockstep rejoin waits: the fault's tick, the bound, the log.
pub(super) struct Rejoin {
    pub(super) tick: u64,
    pub(super) timeout: Duration,
    pub(super) log: Option<PathBuf>,
}

/// Lockstep: a restarted or resumed agent rejoins the roster at the
/// fault's tick: this waits (at most `wait.timeout`) for its alive token.
pub(super) async fn rejoin(
    rx: &mut mpsc::UnboundedReceiver<Inbound>,
    agent: &str,
    wait: Rejoin,
    roster: &mut Roster,
    sim: &mut Simulation<'_>,
) -> Result<()> {
    let (mut none, mut none_tel) = (BTreeMap::new(), BTreeMap::new());
    let deadline = tokio::time::Instant::now() + wait.timeout;
    while !roster.contains(agent) {
        let msg = tokio::select! {
            biased;
            m = rx.recv() => m,
            _ = tokio::time::sleep_until(deadline) => {
                let log = wait.log.as_ref().map(|l| format!("; see {}", l.display())).unwrap_or_default();
                bail!(
                    "lockstep tick {}: agent {agent} is not back {:.1} s after its restart or                      resume (no alive token){log}",
                    wait.tick,
                    wait.timeout.as_secs_f64()
                );
            }
        };
        match msg {
            None => bail!("the Zenoh session closed"),
            Some(m) => handle_between_ticks(m, roster, sim, &mut none, &mut none_tel),
        }
    }
    Ok(())
}

/// One output per agent in id order; absent agents hold.
pub(super) fn ordered_outputs(
    scenario: &Scenario,
    mut outputs: BTreeMap<String, AgentOutput>,
) -> Vec<AgentOutput> {
    scenario
        .agents()
        .iter()
        .map(|a| outputs.remove(&a.id).unwrap_or_else(AgentOutput::hold))
        .collect()
}

/// `id`'s yaw at the tick of `plan` (0 for an unknown id).
pub(super) fn yaw_of(scenario: &Scenario, plan: &TickPlan, id: &str) -> f64 {
    // Agents are sorted by id (and the plan follows their order).
    scenario
        .agents()
        .binary_search_by(|a| a.id.as_str().cmp(id))
        .ok()
        .and_then(|i| plan.yaw_rad.get(i).copied())
        .unwrap_or(0.0)
}

/// The record of one agent's command and (if it arrived) its telemetry.
/// `yaw_rad` is the robot's yaw at the tick: the simulated plants take a
/// world velocity, so omni-wheel speeds are turned back into one (forward
/// kinematics, then the body-to-world rotation; a UGV drives in the plane).
pub(super) fn output_of(
    cmd: &RobotCmd,
    telemetry: Option<&Telemetry>,
    yaw_rad: f64,
    max_speed: Option<f64>,
) -> AgentOutput {
    let world_velocity = match &cmd.setpoint {
        Setpoint::Velocity { world, .. } => Vec3::new(world[0], world[1], world[2]),
        Setpoint::WheelSpeeds { rad_s } => {
            let body =
                crate::model::omni_forward(&crate::model::OmniWheelGeometry::default(), *rad_s);
            let (sin, cos) = yaw_rad.sin_cos();
            Vec3::new(
                cos * body.x - sin * body.y,
                sin * body.x + cos * body.y,
                0.0,
            )
        }
    };
    let world_velocity = clamp_speed(world_velocity, max_speed);
    let stopped = cmd.mode == flockmesh_schemas::CmdMode::Stop;
    match telemetry {
        Some(t) => AgentOutput {
            terms: terms_of(t),
            u: Vec3::new(t.u[0], t.u[1], t.u[2]),
            world_velocity,
            neighbours: t.neighbours.iter().map(|n| n.as_str().into()).collect(),
            safe: Vec3::from(t.safe),
            infeasible: t.safety_infeasible,
            stopped,
            phase: Some(t.phase),
        },
        None => AgentOutput {
            world_velocity,
            stopped,
            ..AgentOutput::hold()
        },
    }
}

/// The velocity a robot with speed limit `max` takes from a setpoint `v`:
/// `v` itself when within the limit (bit for bit: an agent's own commands
/// are already limited, and lockstep must equal pure), else `v` scaled
/// down to it. A robot, like a Crazyflie's or PX4's controller, does not
/// fly faster than it can because a command says so.
pub(super) fn clamp_speed(v: Vec3, max: Option<f64>) -> Vec3 {
    match max {
        Some(max) if v.norm() > max * (1.0 + 1e-9) => v * (max / v.norm()),
        _ => v,
    }
}

/// What a lockstep tick waits with: the scenario, the tick's plan, how
/// long it may go without progress, the agents' logs for the error.
pub(super) struct TickWait<'a> {
    pub(super) scenario: &'a Scenario,
    pub(super) plan: &'a TickPlan,
    pub(super) timeout: Duration,
    pub(super) children: &'a Children,
}

/// Lockstep: waits for the telemetry and command of `plan.tick` from every
/// roster id and returns the outputs. Every pose or command of the tick
/// is progress; `timeout` without any fails the run, naming the agents
/// whose command is missing and whose pose of the tick never came (the
/// one the others wait for). A tick never goes on without somebody: that
/// would be another simulation, not a slower one.
pub(super) async fn collect_tick(
    rx: &mut mpsc::UnboundedReceiver<Inbound>,
    wait: TickWait<'_>,
    roster: &mut Roster,
    sim: &mut Simulation<'_>,
    coord_watch: &mut watch::CoordWatch,
) -> Result<BTreeMap<String, AgentOutput>> {
    let TickWait {
        scenario,
        plan,
        timeout,
        children,
    } = wait;
    let mut waiting: BTreeSet<String> = roster.members().clone();
    let mut no_pose: BTreeSet<String> = roster.members().clone();
    let mut telemetry: BTreeMap<String, Telemetry> = BTreeMap::new();
    let mut outputs = BTreeMap::new();
    let mut deadline = tokio::time::Instant::now() + timeout;
    let stamp = Stamp::Tick(plan.tick);
    while !waiting.is_empty() {
        // Biased: what has arrived counts before the deadline does, so a
        // process that was itself not scheduled for a while does not time
        // out on messages waiting in its queue.
        let msg = tokio::select! {
            biased;
            m = rx.recv() => m,
            _ = tokio::time::sleep_until(deadline) => {
                bail!("{}", stall_message(plan.tick, timeout, &waiting, &no_pose, children));
            }
        };
        match msg {
            None => bail!("the Zenoh session closed"),
            Some(Inbound::Telemetry(id, t)) if t.header.stamp == stamp => {
                telemetry.insert(id, *t);
            }
            Some(Inbound::Pose(id, t)) if t == plan.tick => {
                no_pose.remove(&id);
                deadline = tokio::time::Instant::now() + timeout;
            }
            Some(Inbound::Cmd(id, cmd)) if cmd.tick == plan.tick && waiting.contains(&id) => {
                let yaw = yaw_of(scenario, plan, &id);
                let max_speed = max_speed_of(scenario, &id);
                outputs.insert(
                    id.clone(),
                    output_of(&cmd, telemetry.get(&id), yaw, max_speed),
                );
                waiting.remove(&id);
                deadline = tokio::time::Instant::now() + timeout;
            }
            Some(Inbound::Alive(id, up)) => {
                if !up && waiting.contains(&id) {
                    // A roster agent of this tick is gone without a fault
                    // saying so: the others wait for its pose in vain.
                    let log = children
                        .log_of(&id)
                        .map(|l| format!("; see {}", l.display()))
                        .unwrap_or_default();
                    bail!(
                        "lockstep tick {}: agent {id} left the mesh during the tick (its alive \
                         token is gone) without a scenario fault{log}",
                        plan.tick
                    );
                }
                roster.hold(id, up);
            }
            Some(_) => {}
        }
    }
    // In id order, not arrival order, so events.jsonl is deterministic.
    for (id, t) in &telemetry {
        sim.observe_drops(id, &t.drops);
        for e in coord_watch.observe(id, t) {
            sim.push_external_event(e);
        }
    }
    // This tick's roster is already on the wire: the changes apply from the
    // next tick on, in arrival order.
    for (_, e) in roster.end_tick() {
        sim.push_external_event(e);
    }
    Ok(outputs)
}

/// The error of a lockstep tick that made no progress for `timeout`.
pub(super) fn stall_message(
    tick: u64,
    timeout: Duration,
    waiting: &BTreeSet<String>,
    no_pose: &BTreeSet<String>,
    children: &Children,
) -> String {
    let list = |ids: &BTreeSet<String>| {
        let shown: Vec<&str> = ids.iter().take(12).map(String::as_str).collect();
        let more = ids.len().saturating_sub(shown.len());
        let mut text = shown.join(", ");
        if more > 0 {
            text.push_str(&format!(" and {more} more"));
        }
        text
    };
    let mut text = format!(
        "lockstep tick {tick} made no progress for {:.1} s (--tick-timeout): no command from {} \
         of the roster ({})",
        timeout.as_secs_f64(),
        waiting.len(),
        list(waiting)
    );
    if !no_pose.is_empty() {
        text.push_str(&format!(
            "; no pose of the tick from {} (every neighbour waits for it)",
            list(no_pose)
        ));
    }
    let first = no_pose.iter().chain(waiting).next();
    if let Some(log) = first.and_then(|id| children.log_of(id)) {
        text.push_str(&format!("; see {}", log.display()));
        // What the agent says it waits for (its lockstep warning names the
        // missing poses or the assignment), so the error alone tells.
        if let Some(line) = last_waiting_line(log) {
            text.push_str(&format!("; it last logged: {line}"));
        }
    }
    text
}

/// The last `lockstep: still waiting` line of an agent's log, trimmed.
fn last_waiting_line(log: &Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    let line = text
        .lines()
        .rev()
        .find(|l| l.contains("lockstep: still waiting"))?;
    let line = line.trim();
    Some(match line.char_indices().nth(600) {
        Some((cut, _)) => format!("{}...", &line[..cut]),
        None => line.to_string(),
    })
}

/// The law's terms as a telemetry sample carries them.
pub(super) fn terms_of(t: &Telemetry) -> flockmesh_agent::law::Terms {
    let v = |a: &[f64; 3]| Vec3::new(a[0], a[1], a[2]);
    flockmesh_agent::law::Terms {
        grad: v(&t.grad),
        cons: v(&t.cons),
        int: v(&t.int),
        beta: v(&t.beta),
        gamma: v(&t.gamma),
        delta: v(&t.delta),
        total: v(&t.total),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_holds_to_its_speed_limit_whatever_it_is_told() {
        // 3.2 m/s against a 1 m/s limit: flown at 1 m/s, same direction.
        let v = clamp_speed(Vec3::new(3.2, 0.0, 0.0), Some(1.0));
        assert_eq!(v, Vec3::new(1.0, 0.0, 0.0));
        // Within the limit (an agent's own, already limited command): the
        // same bits, so a lockstep run still equals the pure one.
        let own = Vec3::new(0.6, -0.8, 0.0) * (1.0 - 1e-12);
        assert_eq!(clamp_speed(own, Some(1.0)), own);
        assert_eq!(clamp_speed(Vec3::new(9.0, 0.0, 0.0), None).x, 9.0);
    }
}
