//! Mesh runs: the fleet's control steps run in real `flockmesh-agent`
//! processes talking Zenoh; the simbridge keeps the plants, the
//! measurements, the goal/obstacle schedule and the clustering (the same
//! [`Simulation`] as the pure runner: only "who computes the commands"
//! differs) and writes the same run folder with the same writers.
//!
//! - [`MeshMode::Lockstep`]: per tick, one session publishes goal /
//!   obstacles / assignment (when they change), every robot's measured
//!   state, then `sim/clock`; it waits for every roster agent's telemetry
//!   and command of that tick. Deterministic: the trajectory equals the
//!   pure run's, however loaded the machine is. Every rule that decides
//!   what is computed counts ticks (an agent's failsafe ages its state in
//!   simulated time; who is in the roster changes only at a tick the
//!   scenario names: a kill or pause takes the agent off at once, a
//!   restart or resume waits for it to be back). The wall clock only
//!   bounds waiting: a tick with no progress for `tick_timeout` ends the
//!   run with an error that names the agents and the poses it waited for.
//! - [`MeshMode::Realtime`]: the plants advance on the wall clock every
//!   `dt`; agents run their own timers; the latest command is applied.
//!
//! The launcher ([`run_mesh`]) stages the run folder (`run_folder::Staged`:
//! everything below is written under its partial name and put in place only
//! when the run is complete), opens a router session on a free loopback
//! port, writes `<run>/agents/<id>.toml`, spawns one agent per robot
//! (`<run>/logs/<id>.log`, pids in `<run>/logs/pids`) or, with
//! `--agents-per-process K`, one `flockmesh-agent host` per K agents
//! (`<run>/logs/host-<k>.log`, [`spawn`]), waits for every
//! `alive/<id>` token, runs, and stops every child (see [`children`]);
//! SIGINT / SIGTERM to the launcher end the run through the same path.
//! Scenario `[[faults]]` are injected at their tick and logged as events,
//! with what followed (agent left / rejoined the roster).

pub mod agent_file;
mod bridge;
pub mod children;
mod faults;
mod options;
pub mod roster;
mod spawn;
mod tick;
pub mod timing;
pub mod watch;

use bridge::Bridge;
use faults::Faults;
pub use options::{
    default_agent_binary, free_port, group, Agents, AgentsPerProcess, MeshMode, MeshOptions,
};
use roster::Roster;
use tick::{
    collect_tick, handle_between_ticks, max_speed_of, ordered_outputs, output_of, rejoin, yaw_of,
    Rejoin, TickWait,
};

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use flockmesh_schemas::{
    encode, Cell, Estop, Goal as WireGoal, Header, Keys, Obstacle as WireObstacle,
    Obstacles as WireObstacles, OrientationRef as WireOrientation, RobotCmd, RobotState, Setpoint,
    Shape, SimClock, Stamp, Telemetry, Topic,
};
use flockmesh_schemas::{parse_key, AgentId, DropReason, FleetName, ObstacleId};
use nix::sys::signal::Signal;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Session;

use self::agent_file::{AgentTimeouts, Timing};
use self::children::{AgentCommand, Children};
use crate::run_folder::Staged;
use crate::runner::{
    AgentOutput, EventKind, Recorder, RunOptions, RunSummary, Simulation, TickPlan,
};
use crate::scenario::arr;
use crate::scenario::{FaultAction, FaultKey, ObstacleGeometry, Scenario, Vec3};

/// The sender id of everything the simbridge publishes.
pub const SIMBRIDGE_ID: &str = "simbridge";
/// The fleet name mesh runs use.
pub const FLEET: &str = "default";
/// What the Zenoh callbacks hand to the run loop (never blocking).
#[derive(Debug)]
enum Inbound {
    Cmd(String, RobotCmd),
    Telemetry(String, Box<Telemetry>),
    /// A command or telemetry sample claiming this agent without the run's
    /// seal: not from the agent the simbridge started.
    Unsealed(String),
    /// Lockstep: an agent published its pose for this tick.
    Pose(String, u64),
    Alive(String, bool),
}

fn id(s: &str) -> Result<AgentId> {
    AgentId::new(s).map_err(|e| anyhow!("{s:?}: {e}"))
}

use flockmesh_coordinator::net::zerr;
use flockmesh_coordinator::seal::Seal;

/// Runs `scenario` on the mesh and writes its run folder.
pub fn run_mesh(scenario: &Scenario, options: &MeshOptions) -> Result<RunSummary> {
    match options.mode {
        MeshMode::Lockstep if scenario.neighbour_loss() > 0.0 => bail!(
            "scenario.neighbour_loss = {}: a lost pose would stall a lockstep tick until its \
             timeout; run it in realtime (each agent's receive-loss stage) or --mode pure",
            scenario.neighbour_loss()
        ),
        _ => {}
    }
    let scenario = match options.run.duration_s {
        Some(d) => scenario.clone().with_duration(d)?,
        None => scenario.clone(),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")?;
    runtime.block_on(run_async(&scenario, options))
}

async fn run_async(scenario: &Scenario, options: &MeshOptions) -> Result<RunSummary> {
    let started = Instant::now();
    let stage = Staged::begin(&options.run.out_dir, options.run.replace)?;
    let out = stage.dir().to_path_buf();
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let pid_log = logs.join("pids");
    let _ = std::fs::remove_file(&pid_log);

    let listen = match &options.listen {
        Some(ep) => ep.clone(),
        None => format!("tcp/127.0.0.1:{}", free_port()?),
    };
    let zargs = flockmesh_coordinator::net::ZenohArgs {
        config: None,
        mode: Some(if options.peer {
            flockmesh_coordinator::net::SessionMode::Peer
        } else {
            flockmesh_coordinator::net::SessionMode::Router
        }),
        connect: Vec::new(),
        listen: vec![listen.clone()],
        no_multicast_scouting: true,
        lease_ms: Some(options.lease()),
        lab: options.lab,
    };
    let mut config = zargs.to_config()?;
    // Every agent connects at once; Zenoh's default of 100 pending
    // incoming links would close the rest (the agent sees "early eof").
    let pending = (scenario.agents().len() + 16).max(100);
    config
        .insert_json5("transport/unicast/accept_pending", &pending.to_string())
        .map_err(|e| anyhow!("transport/unicast/accept_pending = {pending}: {e}"))?;
    let session = zargs.open_with(config).await?;
    eprintln!("simbridge: listening on {listen}");
    let fleet = FleetName::new(FLEET).map_err(|e| anyhow!("{e}"))?;
    let keys = Keys::new(&fleet);
    let (tx, mut rx) = mpsc::unbounded_channel::<Inbound>();
    // The agents this process starts share a fresh secret with it: their
    // commands and telemetry carry it, its clock and robot states carry
    // it, and each side drops what lacks it (`flockmesh_coordinator::seal`).
    // Agents started elsewhere (`--agents external`) cannot have it.
    let seal = matches!(options.agents, Agents::Spawn { .. }).then(Seal::generate);

    // Subscriptions first, so nothing an agent says is missed.
    let tx_cmd = tx.clone();
    let cmd_seal = seal.clone();
    let _cmd_sub = session
        .declare_subscriber(keys.all_robot_cmds())
        .callback(move |sample| {
            let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                return;
            };
            if let Topic::RobotCmd { id } = parsed.topic {
                if !unsealed_ok(cmd_seal.as_ref(), &sample) {
                    let _ = tx_cmd.send(Inbound::Unsealed(id.into_string()));
                    return;
                }
                if let Ok(cmd) = flockmesh_schemas::decode::<RobotCmd>(&sample.payload().to_bytes())
                {
                    let _ = tx_cmd.send(Inbound::Cmd(id.into_string(), cmd));
                }
            }
        })
        .await
        .map_err(zerr("subscribing to commands"))?;
    let tx_tel = tx.clone();
    let tel_seal = seal.clone();
    let _tel_sub = session
        .declare_subscriber(keys.all_telemetry())
        .callback(move |sample| {
            let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                return;
            };
            if let Topic::Telemetry { id } = parsed.topic {
                if !unsealed_ok(tel_seal.as_ref(), &sample) {
                    let _ = tx_tel.send(Inbound::Unsealed(id.into_string()));
                    return;
                }
                if let Ok(t) = flockmesh_schemas::decode::<Telemetry>(&sample.payload().to_bytes())
                {
                    let _ = tx_tel.send(Inbound::Telemetry(id.into_string(), Box::new(t)));
                }
            }
        })
        .await
        .map_err(zerr("subscribing to telemetry"))?;
    // Lockstep: whose pose of a tick is out, to name the one a stalled
    // tick waits for.
    let _pose_sub = match options.mode {
        MeshMode::Lockstep => {
            let tx_pose = tx.clone();
            Some(
                session
                    .declare_subscriber(keys.all_poses())
                    .callback(move |sample| {
                        let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                            return;
                        };
                        if let Topic::Pose { id } = parsed.topic {
                            if let Ok(pose) = flockmesh_schemas::decode::<flockmesh_schemas::Pose>(
                                &sample.payload().to_bytes(),
                            ) {
                                if let Stamp::Tick(t) = pose.header.stamp {
                                    let _ = tx_pose.send(Inbound::Pose(id.into_string(), t));
                                }
                            }
                        }
                    })
                    .await
                    .map_err(zerr("subscribing to poses"))?,
            )
        }
        MeshMode::Realtime => None,
    };
    let tx_alive = tx.clone();
    let _alive_sub = session
        .liveliness()
        .declare_subscriber(keys.all_alive())
        .history(true)
        .callback(move |sample| {
            let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                return;
            };
            if let Topic::Alive { id } = parsed.topic {
                let alive = sample.kind() == SampleKind::Put;
                let _ = tx_alive.send(Inbound::Alive(id.into_string(), alive));
            }
        })
        .await
        .map_err(zerr("subscribing to liveliness"))?;
    drop(tx);

    // Agents.
    let timing = match options.mode {
        MeshMode::Lockstep => Timing::Lockstep,
        MeshMode::Realtime => Timing::Realtime,
    };
    // In lockstep the agents' failsafe ages their state in simulated time,
    // so the field's bounds hold as they are; `lockstep_timeout_s` only
    // paces an agent's "still waiting" warning.
    let timeouts = AgentTimeouts {
        lockstep_timeout_s: options.tick_timeout.as_secs_f64(),
        ..AgentTimeouts::default()
    };
    let files = agent_file::write_all(
        &out.join("agents"),
        scenario,
        FLEET,
        timing,
        &timeouts,
        options.pose_cell_m,
    )?;
    // Every file through the agent's own loader: a value the agents would
    // refuse stops the run here, before anything starts.
    for (agent, file) in &files {
        flockmesh_agent::config::AgentConfig::load(file, &Default::default())
            .with_context(|| format!("agent {agent}: {}", file.display()))?;
    }
    let mut children = Children::new(options.grace, pid_log);
    if let Agents::Spawn { binary } = &options.agents {
        let seal = seal.as_ref();
        spawn::spawn_agents(&mut children, binary, &files, options, &listen, &logs, seal)?;
    }

    let mut signals = Signals::new()?;
    let expected: BTreeSet<String> = scenario.agents().iter().map(|a| a.id.clone()).collect();
    let mut alive = BTreeSet::new();
    let deadline = tokio::time::Instant::now() + options.ready_timeout;
    while !expected.is_subset(&alive) {
        tokio::select! {
            msg = rx.recv() => match msg {
                Some(Inbound::Alive(id, true)) => { alive.insert(id); }
                Some(Inbound::Alive(id, false)) => { alive.remove(&id); }
                Some(_) => {}
                None => bail!("the Zenoh session closed"),
            },
            _ = tokio::time::sleep_until(deadline) => {
                let missing: Vec<&String> = expected.difference(&alive).collect();
                let hint = match &options.agents {
                    Agents::Spawn { .. } => format!(
                        "; see {}",
                        missing
                            .iter()
                            .filter_map(|m| children.log_of(m))
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    Agents::External => format!(" (connect them to {listen})"),
                };
                bail!(
                    "agents not alive after {:.1} s: {}{hint}",
                    options.ready_timeout.as_secs_f64(),
                    missing.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
                );
            }
            sig = signals.recv() => bail!("interrupted by {sig} while waiting for the agents"),
            // Wake up now and then to notice an agent that exited.
            _ = tokio::time::sleep(Duration::from_millis(200)) => {}
        }
        if let Some((agent, status)) = children.exited().into_iter().next() {
            let log = children.log_of(&agent).map(Path::to_path_buf);
            bail!(
                "agent {agent} exited before it was ready ({status}); see {}",
                log.unwrap_or_else(|| logs.join(format!("{agent}.log")))
                    .display()
            );
        }
    }
    // Declarations take a moment to reach the agents' side.
    tokio::time::sleep(Duration::from_millis(300)).await;

    let mut bridge = Bridge::new(&session, &keys, scenario, seal)?;
    let mut sim = Simulation::new(scenario)?;
    let mut recorder = Recorder::create(scenario, &options.run, sim.agent_infos(), started, stage)?;
    let mut roster = Roster::new(expected);
    let mut faults = Faults::new(scenario);
    let dt = Duration::from_secs_f64(scenario.dt_s());
    let mut interval = tokio::time::interval(dt);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut latest: BTreeMap<String, AgentOutput> = BTreeMap::new();
    let mut latest_tel: BTreeMap<String, Telemetry> = BTreeMap::new();
    let mut periods = timing::PeriodLog::default();
    let mut coord_watch = watch::CoordWatch::default();
    let first_tick = sim.tick();
    let loop_started = Instant::now();

    let result: Result<()> = async {
        while !sim.is_finished() {
            let tick = sim.tick();
            let fired = faults
                .fire(tick, &mut sim, &mut children, &mut bridge)
                .await?;
            // The simbridge knows a killed agent is gone: it leaves the
            // roster at once rather than when its token times out, so the
            // kill lands on the same tick in every run. In lockstep a
            // paused agent leaves too, and a restarted or resumed one is
            // waited for and rejoins at the fault's tick.
            let lockstep = options.mode == MeshMode::Lockstep;
            for id in fired.gone(lockstep) {
                handle_between_ticks(Inbound::Alive(id, false), &mut roster, &mut sim, &mut latest, &mut latest_tel);
            }
            // Roster changes since the last tick (alive tokens).
            while let Ok(msg) = rx.try_recv() {
                handle_between_ticks(msg, &mut roster, &mut sim, &mut latest, &mut latest_tel);
            }
            if lockstep {
                // A resumed agent whose token never went is back at once.
                for id in &fired.resumed {
                    if bridge.token_alive(id).await? {
                        handle_between_ticks(Inbound::Alive(id.clone(), true), &mut roster, &mut sim, &mut latest, &mut latest_tel);
                    }
                }
                for id in fired.restarted.iter().chain(&fired.resumed) {
                    let wait = Rejoin { tick, timeout: options.ready_timeout, log: children.log_of(id).map(Path::to_path_buf) };
                    rejoin(&mut rx, id, wait, &mut roster, &mut sim).await?;
                }
            }
            let plan = sim.begin_tick()?;
            bridge.publish_tick(&sim, &plan, options.mode).await?;
            let outputs = match options.mode {
                MeshMode::Lockstep => {
                    bridge.publish_clock(&plan, roster.members(), options.pose_cell_m).await?;
                    let outputs = tokio::select! {
                        r = collect_tick(&mut rx, TickWait { scenario, plan: &plan, timeout: options.tick_timeout, children: &children }, &mut roster, &mut sim, &mut coord_watch) => r?,
                        sig = signals.recv() => bail!("interrupted by {sig} at tick {}", plan.tick),
                    };
                    ordered_outputs(scenario, outputs)
                }
                MeshMode::Realtime => {
                    tokio::select! {
                        _ = interval.tick() => {}
                        sig = signals.recv() => bail!("interrupted by {sig} at tick {}", plan.tick),
                    }
                    while let Ok(msg) = rx.try_recv() {
                        match msg {
                            Inbound::Telemetry(id, t) => {
                                periods.record(&id, t.header.seq, t.loop_period_us);
                                for e in coord_watch.observe(&id, &t) {
                                    sim.push_external_event(e);
                                }
                                sim.observe_drops(&id, &t.drops);
                                latest_tel.insert(id, *t);
                            }
                            Inbound::Cmd(id, cmd) => {
                                let yaw = yaw_of(scenario, &plan, &id);
                                let out = output_of(&cmd, latest_tel.get(&id), yaw, max_speed_of(scenario, &id));
                                latest.insert(id, out);
                            }
                            Inbound::Pose(..) => {}
                            other => handle_between_ticks(other, &mut roster, &mut sim, &mut latest, &mut latest_tel),
                        }
                    }
                    ordered_outputs(scenario, latest.clone())
                }
            };
            let rec = sim.end_tick(plan, outputs);
            recorder.record(scenario, rec, sim.tick())?;
            for (agent, status) in children.exited() {
                tracing::warn!(agent = %agent, status = %status, "agent process exited");
            }
        }
        Ok(())
    }
    .await;
    let wall_s = loop_started.elapsed().as_secs_f64();
    let ticks = sim.tick() - first_tick;
    children.shutdown();
    drop(bridge);
    let _ = session.close().await;
    result?;
    let target_us = u32::try_from(dt.as_micros()).unwrap_or(u32::MAX);
    let timing = timing::Timing {
        mode: options.mode,
        agents: scenario.agents().len(),
        ticks,
        wall_s,
        ticks_per_s: if wall_s > 0.0 {
            ticks as f64 / wall_s
        } else {
            0.0
        },
        realtime: matches!(options.mode, MeshMode::Realtime).then(|| periods.report(target_us)),
    };
    let timing_path = out.join(timing::TIMING_JSON);
    let text = serde_json::to_string_pretty(&timing).context("encoding timing.json")?;
    std::fs::write(&timing_path, text + "\n")
        .with_context(|| format!("cannot write {}", timing_path.display()))?;
    eprintln!("simbridge: {}", describe_timing(&timing));
    let mut summary = recorder.finish(scenario, sim.finish())?;
    summary
        .files
        .push(summary.run_dir.join(timing::TIMING_JSON));
    Ok(summary)
}

/// Whether a sample may be taken: no seal in this run, or it carries it.
fn unsealed_ok(seal: Option<&Seal>, sample: &zenoh::sample::Sample) -> bool {
    match seal {
        None => true,
        Some(s) => s.opens(sample.attachment().map(|a| a.to_bytes()).as_deref()),
    }
}

/// One line for the console: ticks/s, and in realtime the fleet's jitter.
fn describe_timing(t: &timing::Timing) -> String {
    let mut line = format!(
        "{} ticks with {} agents in {:.2} s ({:.0} ticks/s)",
        t.ticks, t.agents, t.wall_s, t.ticks_per_s
    );
    if let Some(fleet) = t.realtime.as_ref().and_then(|r| r.fleet.as_ref()) {
        line.push_str(&format!(
            "; loop period jitter p50 {} µs, p99 {} µs, max {} µs ({} samples, target {} µs)",
            fleet.jitter_p50_us,
            fleet.jitter_p99_us,
            fleet.jitter_max_us,
            fleet.samples,
            fleet.target_us
        ));
    }
    line
}

/// SIGINT and SIGTERM to the launcher, as a future the run loop selects on.
struct Signals {
    int: tokio::signal::unix::Signal,
    term: tokio::signal::unix::Signal,
}

impl Signals {
    fn new() -> Result<Self> {
        use tokio::signal::unix::{signal, SignalKind};
        Ok(Signals {
            int: signal(SignalKind::interrupt()).context("cannot handle SIGINT")?,
            term: signal(SignalKind::terminate()).context("cannot handle SIGTERM")?,
        })
    }

    async fn recv(&mut self) -> &'static str {
        tokio::select! {
            _ = self.int.recv() => "SIGINT",
            _ = self.term.recv() => "SIGTERM",
        }
    }
}
