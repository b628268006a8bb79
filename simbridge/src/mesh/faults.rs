//! The scenario's `[[faults]]`: which fire at a tick, and what they did
//! to the roster.

use super::*;

/// Mixed into the scenario seed for garbage payloads.
pub(super) const GARBAGE_SEED_SALT: u64 = 0x6761_7262_6167_6521; // "garbage!"

/// What the faults of one tick did to the roster.
#[derive(Debug, Default)]
pub(super) struct Fired {
    /// Killed agents.
    pub(super) killed: Vec<String>,
    /// Paused agents.
    pub(super) paused: Vec<String>,
    /// Restarted agents.
    pub(super) restarted: Vec<String>,
    /// Resumed agents.
    pub(super) resumed: Vec<String>,
}

impl Fired {
    /// The agents that leave the roster now: the killed, and in lockstep
    /// also the paused and the restarted (whose old process is gone; in
    /// realtime a paused agent stays until its lease runs out, as on a
    /// robot).
    pub(super) fn gone(&self, lockstep: bool) -> Vec<String> {
        let mut gone = self.killed.clone();
        if lockstep {
            gone.extend(self.paused.iter().cloned());
            gone.extend(self.restarted.iter().cloned());
        }
        gone
    }
}

/// The scenario's `[[faults]]`, fired at their tick in file order.
pub(super) struct Faults {
    pub(super) pending: Vec<crate::scenario::FaultSpec>,
    pub(super) rng: ChaCha8Rng,
}

impl Faults {
    pub(super) fn new(scenario: &Scenario) -> Self {
        Faults {
            pending: scenario.faults().to_vec(),
            rng: ChaCha8Rng::seed_from_u64(scenario.seed() ^ GARBAGE_SEED_SALT),
        }
    }

    /// Fires the faults due at `tick`; returns what they did to the roster.
    pub(super) async fn fire(
        &mut self,
        tick: u64,
        sim: &mut Simulation<'_>,
        children: &mut Children,
        bridge: &mut Bridge<'_>,
    ) -> Result<Fired> {
        let mut fired = Fired::default();
        let (now, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|f| f.tick <= tick);
        self.pending = later;
        for fault in now {
            let (name, agent, key, count) = match &fault.action {
                FaultAction::Kill { agent } => {
                    children.kill_now(agent);
                    fired.killed.push(agent.clone());
                    ("kill", Some(agent.clone()), None, None)
                }
                FaultAction::Restart { agent } => {
                    children.restart(agent).with_context(|| {
                        format!("fault at t = {} s: restart {agent}", fault.t_s)
                    })?;
                    fired.restarted.push(agent.clone());
                    ("restart", Some(agent.clone()), None, None)
                }
                FaultAction::Pause { agent } => {
                    children.signal(agent, Signal::SIGSTOP);
                    fired.paused.push(agent.clone());
                    ("pause", Some(agent.clone()), None, None)
                }
                FaultAction::Resume { agent } => {
                    children.signal(agent, Signal::SIGCONT);
                    fired.resumed.push(agent.clone());
                    ("resume", Some(agent.clone()), None, None)
                }
                FaultAction::Garbage { agent, key, count } => {
                    let (wire_key, name) = match (key, agent) {
                        (FaultKey::Pose, Some(a)) => (bridge.keys.pose(&id(a)?), "pose"),
                        (FaultKey::Cmd, Some(a)) => (bridge.keys.robot_cmd(&id(a)?), "cmd"),
                        _ => (bridge.keys.goal(), "goal"),
                    };
                    for _ in 0..*count {
                        let len = self.rng.random_range(1..=64usize);
                        let bytes: Vec<u8> = (0..len).map(|_| self.rng.random()).collect();
                        bridge.put_bytes(wire_key.clone(), bytes).await?;
                    }
                    (
                        "garbage",
                        agent.clone(),
                        Some(name.to_string()),
                        Some(*count),
                    )
                }
                FaultAction::Estop => {
                    bridge.estop(true, tick).await?;
                    ("estop", None, None, None)
                }
                FaultAction::Clear => {
                    bridge.estop(false, tick).await?;
                    ("clear", None, None, None)
                }
            };
            sim.push_external_event(EventKind::Fault {
                fault: name.to_string(),
                agent,
                key,
                count,
            });
        }
        Ok(fired)
    }
}
