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
//! The launcher ([`run_mesh`]) opens a router session on a free loopback
//! port, writes `<run>/agents/<id>.toml`, spawns one agent per robot
//! (`<run>/logs/<id>.log`, pids in `<run>/logs/pids`), waits for every
//! `alive/<id>` token, runs, and stops every child (see [`children`]);
//! SIGINT / SIGTERM to the launcher end the run through the same path.
//! Scenario `[[faults]]` are injected at their tick and logged as events,
//! with what followed (agent left / rejoined the roster).

pub mod agent_file;
pub mod children;
pub mod timing;
pub mod watch;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use flockmesh_schemas::{
    encode, Estop, Goal as WireGoal, Header, Keys, Obstacle as WireObstacle,
    Obstacles as WireObstacles, OrientationRef as WireOrientation, RobotCmd, RobotState, Setpoint,
    Shape, SimClock, Stamp, Telemetry, Topic,
};
use flockmesh_schemas::{parse_key, AgentId, FleetName, ObstacleId};
use nix::sys::signal::Signal;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Session;

use self::agent_file::{AgentTimeouts, Timing};
use self::children::{AgentCommand, Children};
use crate::runner::{
    AgentOutput, EventKind, Recorder, RunOptions, RunSummary, Simulation, TickPlan,
};
use crate::scenario::arr;
use crate::scenario::{FaultAction, FaultKey, ObstacleGeometry, Scenario, Vec3};

/// The sender id of everything the simbridge publishes.
pub const SIMBRIDGE_ID: &str = "simbridge";
/// The fleet name mesh runs use.
pub const FLEET: &str = "default";
/// Mixed into the scenario seed for garbage payloads.
const GARBAGE_SEED_SALT: u64 = 0x6761_7262_6167_6521; // "garbage!"

/// Lockstep or realtime.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshMode {
    /// Deterministic, one tick at a time.
    Lockstep,
    /// On the wall clock.
    Realtime,
}

/// Who starts the agents.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Agents {
    /// Spawn `flockmesh-agent` (this binary, or the path given).
    Spawn {
        /// The agent binary.
        binary: PathBuf,
    },
    /// Spawn nothing; wait for the scenario's ids to appear.
    External,
}

/// Options of [`run_mesh`].
#[derive(Clone, Debug)]
pub struct MeshOptions {
    /// Run folder and progress.
    pub run: RunOptions,
    /// Lockstep or realtime.
    pub mode: MeshMode,
    /// Spawned or external agents.
    pub agents: Agents,
    /// Peer mode for everyone (explicit loopback endpoints) instead of a
    /// router with client agents.
    pub peer: bool,
    /// The simbridge's listen endpoint; default `tcp/127.0.0.1:<free>`.
    pub listen: Option<String>,
    /// How long to wait for every `alive/<id>` token.
    pub ready_timeout: Duration,
    /// Lockstep: how long a tick may go without progress (no pose and no
    /// command of the tick arriving) before the run fails.
    pub tick_timeout: Duration,
    /// SIGINT → SIGKILL grace period for children.
    pub grace: Duration,
    /// Zenoh link lease (ms) of the simbridge and the agents it spawns;
    /// `None`: [`DEFAULT_LEASE_MS`] in realtime, [`LOCKSTEP_LEASE_MS`] in
    /// lockstep.
    pub lease_ms: Option<u64>,
    /// Sharded pose keys with this cell size (m) in every agent file
    /// (`pose_cell_m`, realtime only); `None`: the flat layout.
    pub pose_cell_m: Option<f64>,
}

/// The field configuration's lease: a paused or cut-off agent loses its
/// liveliness tokens (its neighbours drop it, a coordinator is replaced)
/// within about a second, as on robots.
pub const DEFAULT_LEASE_MS: u64 = 1000;

/// Lockstep's lease: the roster changes only at the scenario's faults, so
/// a lease serves only to notice a link that is really gone. A short one
/// would let a starved machine (keep-alives not sent in time) take a live
/// agent off the roster and change the run.
pub const LOCKSTEP_LEASE_MS: u64 = 30_000;

impl MeshOptions {
    /// Defaults: 30 s to get ready, 30 s without progress in a tick, 2 s
    /// grace, router mode.
    pub fn new(run: RunOptions, mode: MeshMode, agents: Agents) -> Self {
        MeshOptions {
            run,
            mode,
            agents,
            peer: false,
            listen: None,
            ready_timeout: Duration::from_secs(30),
            tick_timeout: Duration::from_secs(30),
            grace: Duration::from_secs(2),
            lease_ms: None,
            pose_cell_m: None,
        }
    }

    /// The lease in force: the one given, else the mode's default.
    pub fn lease(&self) -> u64 {
        self.lease_ms.unwrap_or(match self.mode {
            MeshMode::Lockstep => LOCKSTEP_LEASE_MS,
            MeshMode::Realtime => DEFAULT_LEASE_MS,
        })
    }
}

/// A free TCP port on 127.0.0.1 (bound, read, released).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("cannot bind a loopback port")?;
    Ok(l.local_addr()?.port())
}

/// The agent binary next to the current executable (`flockmesh-agent`),
/// also looking one folder up (test executables live in `deps/`).
pub fn default_agent_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the current executable")?;
    let mut dir = exe.parent().map(Path::to_path_buf);
    for _ in 0..2 {
        let Some(d) = dir else { break };
        let candidate = d.join("flockmesh-agent");
        if candidate.is_file() {
            return Ok(candidate);
        }
        dir = d.parent().map(Path::to_path_buf);
    }
    bail!(
        "flockmesh-agent not found next to {} (build it with `cargo build --workspace --bins`, \
         or pass --agent-bin PATH)",
        exe.display()
    )
}

/// What the Zenoh callbacks hand to the run loop (never blocking).
#[derive(Debug)]
enum Inbound {
    Cmd(String, RobotCmd),
    Telemetry(String, Box<Telemetry>),
    /// Lockstep: an agent published its pose for this tick.
    Pose(String, u64),
    Alive(String, bool),
}

fn id(s: &str) -> Result<AgentId> {
    AgentId::new(s).map_err(|e| anyhow!("{s:?}: {e}"))
}

use flockmesh_coordinator::net::zerr;

/// Runs `scenario` on the mesh and writes its run folder.
pub fn run_mesh(scenario: &Scenario, options: &MeshOptions) -> Result<RunSummary> {
    match options.mode {
        MeshMode::Lockstep if scenario.neighbour_loss() > 0.0 => bail!(
            "scenario.neighbour_loss = {}: a lost pose would stall a lockstep tick until its \
             timeout; run it in realtime (each agent's receive-loss stage) or --mode pure",
            scenario.neighbour_loss()
        ),
        MeshMode::Lockstep if options.pose_cell_m.is_some() => bail!(
            "--pose-cell-m: sharded pose keys are realtime only (a lockstep tick waits for \
             every roster pose, which a sharded agent does not subscribe to)"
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
    let out = &options.run.out_dir;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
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
    };
    let mut config = zargs.to_config()?;
    // Every agent connects at once; Zenoh's default of 100 pending
    // incoming links would close the rest (the agent sees "early eof").
    let pending = (scenario.agents().len() + 16).max(100);
    config
        .insert_json5("transport/unicast/accept_pending", &pending.to_string())
        .map_err(|e| anyhow!("transport/unicast/accept_pending = {pending}: {e}"))?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow!("opening the Zenoh session: {e}"))?;
    eprintln!("simbridge: listening on {listen}");
    let fleet = FleetName::new(FLEET).map_err(|e| anyhow!("{e}"))?;
    let keys = Keys::new(&fleet);
    let (tx, mut rx) = mpsc::unbounded_channel::<Inbound>();

    // Subscriptions first, so nothing an agent says is missed.
    let tx_cmd = tx.clone();
    let _cmd_sub = session
        .declare_subscriber(keys.all_robot_cmds())
        .callback(move |sample| {
            let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                return;
            };
            if let Topic::RobotCmd { id } = parsed.topic {
                if let Ok(cmd) = flockmesh_schemas::decode::<RobotCmd>(&sample.payload().to_bytes())
                {
                    let _ = tx_cmd.send(Inbound::Cmd(id.into_string(), cmd));
                }
            }
        })
        .await
        .map_err(zerr("subscribing to commands"))?;
    let tx_tel = tx.clone();
    let _tel_sub = session
        .declare_subscriber(keys.all_telemetry())
        .callback(move |sample| {
            let Ok(parsed) = parse_key(sample.key_expr().as_str()) else {
                return;
            };
            if let Topic::Telemetry { id } = parsed.topic {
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
        for (agent, file) in &files {
            let mut args = vec!["run".to_string(), file.display().to_string()];
            if options.peer {
                args.extend([
                    "--mode".into(),
                    "peer".into(),
                    "--listen".into(),
                    format!("tcp/127.0.0.1:{}", free_port()?),
                ]);
            } else {
                args.extend(["--mode".into(), "client".into()]);
            }
            args.extend([
                "--connect".into(),
                listen.clone(),
                "--no-multicast-scouting".into(),
                "--lease-ms".into(),
                options.lease().to_string(),
            ]);
            // The kernel stops the agent if this process dies without
            // cleaning up (SIGKILL); see `flockmesh-agent run --help`.
            #[cfg(target_os = "linux")]
            args.extend(["--parent-pid".into(), std::process::id().to_string()]);
            children.spawn(
                agent,
                AgentCommand {
                    program: binary.clone(),
                    args,
                    log: logs.join(format!("{agent}.log")),
                },
            )?;
        }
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
            bail!(
                "agent {agent} exited before it was ready ({status}); see {}",
                logs.join(format!("{agent}.log")).display()
            );
        }
    }
    // Declarations take a moment to reach the agents' side.
    tokio::time::sleep(Duration::from_millis(300)).await;

    let mut bridge = Bridge::new(&session, &keys, scenario)?;
    let mut sim = Simulation::new(scenario)?;
    let mut recorder = Recorder::create(scenario, &options.run, &sim, started)?;
    let mut roster: BTreeSet<String> = expected.clone();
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
                handle_between_ticks(Inbound::Alive(id, false), &mut roster, &expected, &mut sim, &mut latest, &mut latest_tel);
            }
            // Roster changes since the last tick (alive tokens).
            while let Ok(msg) = rx.try_recv() {
                handle_between_ticks(msg, &mut roster, &expected, &mut sim, &mut latest, &mut latest_tel);
            }
            if lockstep {
                // A resumed agent whose token never went is back at once.
                for id in &fired.resumed {
                    if bridge.token_alive(id).await? {
                        handle_between_ticks(Inbound::Alive(id.clone(), true), &mut roster, &expected, &mut sim, &mut latest, &mut latest_tel);
                    }
                }
                for id in fired.restarted.iter().chain(&fired.resumed) {
                    let wait = Rejoin { tick, timeout: options.ready_timeout, log: children.log_of(id).map(Path::to_path_buf) };
                    rejoin(&mut rx, id, wait, &mut roster, &expected, &mut sim).await?;
                }
            }
            let plan = sim.begin_tick()?;
            bridge.publish_tick(&sim, &plan, options.mode).await?;
            let outputs = match options.mode {
                MeshMode::Lockstep => {
                    bridge.publish_clock(&plan, &roster).await?;
                    let outputs = tokio::select! {
                        r = collect_tick(&mut rx, TickWait { scenario, plan: &plan, timeout: options.tick_timeout, children: &children }, &mut roster, &mut sim, &expected, &mut coord_watch) => r?,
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
                                latest_tel.insert(id, *t);
                            }
                            Inbound::Cmd(id, cmd) => {
                                let yaw = yaw_of(scenario, &plan, &id);
                                let out = output_of(&cmd, latest_tel.get(&id), yaw);
                                latest.insert(id, out);
                            }
                            Inbound::Pose(..) => {}
                            other => handle_between_ticks(other, &mut roster, &expected, &mut sim, &mut latest, &mut latest_tel),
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
        mode: match options.mode {
            MeshMode::Lockstep => "lockstep",
            MeshMode::Realtime => "realtime",
        },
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
    let timing_path = out.join("timing.json");
    let text = serde_json::to_string_pretty(&timing).context("encoding timing.json")?;
    std::fs::write(&timing_path, text + "\n")
        .with_context(|| format!("cannot write {}", timing_path.display()))?;
    eprintln!("simbridge: {}", describe_timing(&timing));
    let mut summary = recorder.finish(scenario, sim)?;
    summary.files.push(timing_path);
    Ok(summary)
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

fn handle_between_ticks(
    msg: Inbound,
    roster: &mut BTreeSet<String>,
    expected: &BTreeSet<String>,
    sim: &mut Simulation,
    latest: &mut BTreeMap<String, AgentOutput>,
    latest_tel: &mut BTreeMap<String, Telemetry>,
) {
    match msg {
        Inbound::Alive(id, true) => {
            if expected.contains(&id) && roster.insert(id.clone()) {
                sim.push_external_event(EventKind::AgentJoined { id });
            }
        }
        Inbound::Alive(id, false) => {
            if roster.remove(&id) {
                latest.remove(&id);
                latest_tel.remove(&id);
                sim.push_external_event(EventKind::AgentLeft { id });
            }
        }
        Inbound::Cmd(..) | Inbound::Telemetry(..) | Inbound::Pose(..) => {}
    }
}

/// Where a lockstep rejoin waits: the fault's tick, the bound, the log.
struct Rejoin {
    tick: u64,
    timeout: Duration,
    log: Option<PathBuf>,
}

/// Lockstep: a restarted or resumed agent rejoins the roster at the
/// fault's tick: this waits (at most `wait.timeout`) for its alive token.
async fn rejoin(
    rx: &mut mpsc::UnboundedReceiver<Inbound>,
    agent: &str,
    wait: Rejoin,
    roster: &mut BTreeSet<String>,
    expected: &BTreeSet<String>,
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
            Some(m) => handle_between_ticks(m, roster, expected, sim, &mut none, &mut none_tel),
        }
    }
    Ok(())
}

/// One output per agent in id order; absent agents hold.
fn ordered_outputs(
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
fn yaw_of(scenario: &Scenario, plan: &TickPlan, id: &str) -> f64 {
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
fn output_of(cmd: &RobotCmd, telemetry: Option<&Telemetry>, yaw_rad: f64) -> AgentOutput {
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
    match telemetry {
        Some(t) => AgentOutput {
            terms: terms_of(t),
            u: Vec3::new(t.u[0], t.u[1], t.u[2]),
            world_velocity,
            neighbours: t.neighbours.iter().map(|n| n.as_str().into()).collect(),
            safe: Vec3::from(t.safe),
            infeasible: t.safety_infeasible,
        },
        None => AgentOutput {
            world_velocity,
            ..AgentOutput::hold()
        },
    }
}

/// What a lockstep tick waits with: the scenario, the tick's plan, how
/// long it may go without progress, the agents' logs for the error.
struct TickWait<'a> {
    scenario: &'a Scenario,
    plan: &'a TickPlan,
    timeout: Duration,
    children: &'a Children,
}

/// Lockstep: waits for the telemetry and command of `plan.tick` from every
/// roster id and returns the outputs. Every pose or command of the tick
/// is progress; `timeout` without any fails the run, naming the agents
/// whose command is missing and whose pose of the tick never came (the
/// one the others wait for). A tick never goes on without somebody: that
/// would be another simulation, not a slower one.
async fn collect_tick(
    rx: &mut mpsc::UnboundedReceiver<Inbound>,
    wait: TickWait<'_>,
    roster: &mut BTreeSet<String>,
    sim: &mut Simulation<'_>,
    expected: &BTreeSet<String>,
    coord_watch: &mut watch::CoordWatch,
) -> Result<BTreeMap<String, AgentOutput>> {
    let TickWait {
        scenario,
        plan,
        timeout,
        children,
    } = wait;
    let mut waiting: BTreeSet<String> = roster.clone();
    let mut no_pose: BTreeSet<String> = roster.clone();
    let mut telemetry: BTreeMap<String, Telemetry> = BTreeMap::new();
    let mut outputs = BTreeMap::new();
    let mut changes = Vec::new();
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
                outputs.insert(id.clone(), output_of(&cmd, telemetry.get(&id), yaw));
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
                changes.push((id, up));
            }
            Some(_) => {}
        }
    }
    // In id order, not arrival order, so events.jsonl is deterministic.
    for (id, t) in &telemetry {
        for e in coord_watch.observe(id, t) {
            sim.push_external_event(e);
        }
    }
    // This tick's roster is already on the wire: the changes apply from the
    // next tick on, in arrival order.
    let (mut none, mut none_tel) = (BTreeMap::new(), BTreeMap::new());
    for (id, up) in changes {
        handle_between_ticks(
            Inbound::Alive(id, up),
            roster,
            expected,
            sim,
            &mut none,
            &mut none_tel,
        );
    }
    Ok(outputs)
}

/// The error of a lockstep tick that made no progress for `timeout`.
fn stall_message(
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
    }
    text
}

/// The law's terms as a telemetry sample carries them.
fn terms_of(t: &Telemetry) -> flockmesh_agent::law::Terms {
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

fn now_nanos() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The simbridge's publishing side: one session, every put blocking on
/// congestion, in the protocol's order.
struct Bridge<'a> {
    session: &'a Session,
    keys: &'a Keys,
    scenario: &'a Scenario,
    me: AgentId,
    ids: Vec<AgentId>,
    obstacle_ids: Vec<ObstacleId>,
    last_goal: Option<Option<crate::scenario::GoalPoint>>,
    last_obstacles: Option<(Vec<ObstacleGeometry>, Vec<Vec3>)>,
    seq: u64,
}

impl std::fmt::Debug for Bridge<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bridge")
            .field("seq", &self.seq)
            .finish_non_exhaustive()
    }
}

impl<'a> Bridge<'a> {
    fn new(session: &'a Session, keys: &'a Keys, scenario: &'a Scenario) -> Result<Self> {
        Ok(Bridge {
            session,
            keys,
            scenario,
            me: id(SIMBRIDGE_ID)?,
            ids: scenario
                .agents()
                .iter()
                .map(|a| id(&a.id))
                .collect::<Result<_>>()?,
            obstacle_ids: scenario
                .obstacles()
                .iter()
                .map(|o| ObstacleId::new(&o.id).map_err(|e| anyhow!("obstacle {:?}: {e}", o.id)))
                .collect::<Result<_>>()?,
            last_goal: None,
            last_obstacles: None,
            seq: 0,
        })
    }

    fn header(&mut self, stamp: Stamp) -> Header {
        self.seq += 1;
        Header::new(self.me.clone(), self.seq, stamp)
    }

    async fn put_bytes(&self, key: String, bytes: Vec<u8>) -> Result<()> {
        self.session
            .put(key.as_str(), bytes)
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| anyhow!("publishing on {key}: {e}"))
    }

    async fn put<M: flockmesh_schemas::Message>(&self, key: String, msg: &M) -> Result<()> {
        let bytes = encode(msg).map_err(|e| anyhow!("encoding for {key}: {e}"))?;
        self.put_bytes(key, bytes).await
    }

    /// Steps 1 and 2 of a lockstep tick (also every realtime tick): goal and
    /// obstacles when they change, then every robot's state. (Assignments
    /// come from the UGV agents' elected coordinator, not from here.)
    async fn publish_tick(
        &mut self,
        sim: &Simulation<'_>,
        plan: &TickPlan,
        mode: MeshMode,
    ) -> Result<()> {
        let stamp = match mode {
            MeshMode::Lockstep => Stamp::Tick(plan.tick),
            MeshMode::Realtime => Stamp::UnixNanos(now_nanos()),
        };
        let scenario = self.scenario;
        if self.last_goal.as_ref() != Some(&plan.goal) {
            if let Some(goal) = &plan.goal {
                let orientation = scenario
                    .orientation()
                    .map(|o| -> Result<WireOrientation> {
                        Ok(WireOrientation {
                            reference_rad: o.reference_rad,
                            agent: id(&o.agent)?,
                        })
                    })
                    .transpose()?;
                let msg = WireGoal {
                    header: self.header(stamp),
                    q_r: arr(&goal.q),
                    p_r: arr(&goal.p),
                    waypoints: Vec::new(),
                    orientation,
                };
                self.put(self.keys.goal(), &msg).await?;
            }
            self.last_goal = Some(plan.goal);
        }
        let now = (plan.obstacles.clone(), plan.obstacle_velocities.clone());
        if self.last_obstacles.as_ref() != Some(&now) {
            let obstacles = plan
                .obstacles
                .iter()
                .zip(&self.obstacle_ids)
                .zip(&plan.obstacle_velocities)
                .map(|((g, oid), w)| WireObstacle {
                    id: oid.clone(),
                    shape: match g {
                        ObstacleGeometry::Sphere { centre, radius } => Shape::Sphere {
                            centre: arr(centre),
                            radius: *radius,
                        },
                        ObstacleGeometry::Wall { point, normal } => Shape::Wall {
                            point: arr(point),
                            normal: arr(normal),
                        },
                    },
                    velocity: arr(w),
                })
                .collect();
            let msg = WireObstacles {
                header: self.header(stamp),
                obstacles,
            };
            self.put(self.keys.obstacles(), &msg).await?;
            self.last_obstacles = Some(now);
        }
        let infos = sim.agent_infos();
        for (i, info) in infos.iter().enumerate() {
            let (q, p) = plan.measured[i];
            let msg = RobotState {
                header: self.header(stamp),
                kind: info.kind,
                q: arr(&q),
                p: arr(&p),
                yaw_rad: plan.yaw_rad[i],
                yaw_rate_rad_s: 0.0,
            };
            self.put(self.keys.robot_state(&self.ids[i]), &msg).await?;
        }
        Ok(())
    }

    /// Whether `agent`'s alive token is up now (asked of the mesh).
    async fn token_alive(&self, agent: &str) -> Result<bool> {
        let replies = self
            .session
            .liveliness()
            .get(self.keys.alive(&id(agent)?))
            .await
            .map_err(|e| anyhow!("asking for {agent}'s alive token: {e}"))?;
        let mut alive = false;
        while let Ok(reply) = replies.recv_async().await {
            alive |= reply.result().is_ok();
        }
        Ok(alive)
    }

    /// Step 3 of a lockstep tick.
    async fn publish_clock(&mut self, plan: &TickPlan, roster: &BTreeSet<String>) -> Result<()> {
        let roster = roster.iter().map(|r| id(r)).collect::<Result<Vec<_>>>()?;
        let msg = SimClock {
            header: self.header(Stamp::Tick(plan.tick)),
            tick: plan.tick,
            dt_s: self.scenario.dt_s(),
            t_s: plan.t,
            roster,
        };
        self.put(self.keys.sim_clock(), &msg).await
    }

    async fn estop(&mut self, engaged: bool, tick: u64) -> Result<()> {
        let msg = Estop {
            header: self.header(Stamp::Tick(tick)),
            engaged,
            reason: if engaged {
                "scenario fault: estop".into()
            } else {
                "scenario fault: clear".into()
            },
        };
        self.put(self.keys.estop(), &msg).await
    }
}

/// What the faults of one tick did to the roster.
#[derive(Debug, Default)]
struct Fired {
    /// Killed agents.
    killed: Vec<String>,
    /// Paused agents.
    paused: Vec<String>,
    /// Restarted agents.
    restarted: Vec<String>,
    /// Resumed agents.
    resumed: Vec<String>,
}

impl Fired {
    /// The agents that leave the roster now: the killed, and in lockstep
    /// also the paused and the restarted (whose old process is gone; in
    /// realtime a paused agent stays until its lease runs out, as on a
    /// robot).
    fn gone(&self, lockstep: bool) -> Vec<String> {
        let mut gone = self.killed.clone();
        if lockstep {
            gone.extend(self.paused.iter().cloned());
            gone.extend(self.restarted.iter().cloned());
        }
        gone
    }
}

/// The scenario's `[[faults]]`, fired at their tick in file order.
struct Faults {
    pending: Vec<crate::scenario::FaultSpec>,
    rng: ChaCha8Rng,
}

impl Faults {
    fn new(scenario: &Scenario) -> Self {
        Faults {
            pending: scenario.faults().to_vec(),
            rng: ChaCha8Rng::seed_from_u64(scenario.seed() ^ GARBAGE_SEED_SALT),
        }
    }

    /// Fires the faults due at `tick`; returns what they did to the roster.
    async fn fire(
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
