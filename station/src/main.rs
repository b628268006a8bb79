//! `flockmesh-coordinator`: the mission station's commands.
//!
//! ```text
//! flockmesh-coordinator [ZENOH ARGS] [--fleet F] [--sender ID] goal --position x,y,z
//!                       [--velocity x,y,z] [--orientation-deg A --orientation-agent ID]
//! flockmesh-coordinator ... goal --waypoints FILE
//! flockmesh-coordinator ... obstacles add-sphere --id ID --centre x,y,z --radius R
//! flockmesh-coordinator ... obstacles add-wall --id ID --point x,y,z --normal x,y,z
//! flockmesh-coordinator ... obstacles remove --id ID
//! flockmesh-coordinator ... obstacles load FILE
//! flockmesh-coordinator ... obstacles clear
//! flockmesh-coordinator ... estop [--reason TEXT]
//! flockmesh-coordinator ... clear
//! flockmesh-coordinator ... takeoff --height H [--max-height M] [--ids ID,..] [--wait-s S] [--force]
//! flockmesh-coordinator ... land|hold|resume [--ids ID,..]
//! flockmesh-coordinator ... status [--json]
//! flockmesh-coordinator ... watch
//! flockmesh-coordinator ... candidate --id ID [--period-s S] [--rule stable|thesis]
//! flockmesh-coordinator --fleet F acl --ugv ID,.. --uav ID,.. [--ground ID]
//! flockmesh-coordinator ... record --out DIR --scenario FILE [--duration S] [--force]
//! flockmesh-coordinator ... view --listen ADDR --scenario FILE [--duration S]
//!                       [--no-plots] [--wait-s S]
//! ```
//!
//! `status` and `watch` show the coordination (candidates, leader, term,
//! assignment and its age, what each UGV follows, inconsistencies);
//! `candidate` runs a ground station as an election candidate that, when it
//! leads, clusters from the poses on the mesh and publishes assignments.
//! `acl` prints the fleet's Zenoh access control by role (no session).
//! `view` serves the live fleet to Foxglove/Lichtblick ([`view`]).
//! `record` writes the live fleet into the run folder its simulation
//! writes ([`record`]; what it samples and how: [`live`]).
//!
//! Each command opens one Zenoh session, publishes, and exits. Late joiners
//! are served by the agents, which keep the latest goal and obstacle set
//! and answer `get` on those keys; so that `obstacles add`/`remove`
//! compose, they first `get` the fleet's current set (waiting at most
//! [`GET_TIMEOUT`]), edit it and publish the whole set with a higher seq.
//! `clear` releases an engaged emergency stop.
//!
//! `takeoff`, `land`, `hold` and `resume` publish a `Flight` order for the
//! `--ids` given or the whole fleet. `takeoff` first listens to the fleet
//! (`alive/*` tokens, `telemetry/*`, `pose/**` for the robots' kinds) for at
//! most `--wait-s`, ending early once every expected agent has reported,
//! and publishes nothing, exiting non-zero, unless every UAV it is for is
//! ready ([`mission::flight::readiness`]); `--force` skips the check and
//! tells the agents to skip theirs.
//!
//! Zenoh's `put` returns once the sample is queued, not sent; the command
//! waits [`FLUSH_WAIT`] before closing so the sample leaves the process (a
//! documented sleep: Zenoh 1.10 has no stable "flush" call).

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use clap::Parser;
use flockmesh_coordinator::mission::{self, flight, GoalSpec, WaypointPlan};
use flockmesh_schemas::{
    decode, encode, AgentId, FleetName, FlightOrder, Header, Keys, Message, Obstacles, Stamp,
};
use zenoh::qos::CongestionControl;

use args::{Cli, Command, ObstacleAction, RuleArg};

mod args;
mod live;
mod observe;
mod preflight;
mod record;
mod view;

/// How long `obstacles add/remove` wait for the fleet's current set.
const GET_TIMEOUT: Duration = Duration::from_secs(1);
/// How long a command waits after its last put before closing.
const FLUSH_WAIT: Duration = Duration::from_millis(200);

fn now() -> (u64, u64) {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    (
        u64::try_from(d.as_nanos()).unwrap_or(u64::MAX),
        u64::try_from(d.as_millis()).unwrap_or(u64::MAX),
    )
}

/// A header stamped now, with a seq above `previous`.
fn header(sender: &AgentId, previous: Option<u64>) -> Header {
    let (nanos, millis) = now();
    Header::new(
        sender.clone(),
        mission::next_seq(previous, millis),
        Stamp::UnixNanos(nanos),
    )
}

async fn put<M: Message>(session: &zenoh::Session, key: &str, message: &M) -> Result<()> {
    let bytes = encode(message).with_context(|| format!("encoding the sample for {key}"))?;
    session
        .put(key, bytes)
        .congestion_control(CongestionControl::Block)
        .await
        .map_err(|e| anyhow::anyhow!("publishing on {key}: {e}"))?;
    tracing::info!(key, ?message, "published");
    Ok(())
}

/// The fleet's current obstacle set, from the agents' replicas: the reply
/// with the highest (stamp, seq), or `None` when nobody answered.
async fn current_obstacles(session: &zenoh::Session, key: &str) -> Result<Option<Obstacles>> {
    let replies = session
        .get(key)
        .timeout(GET_TIMEOUT)
        .await
        .map_err(|e| anyhow::anyhow!("querying {key}: {e}"))?;
    let mut sets = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => match decode::<Obstacles>(&sample.payload().to_bytes()) {
                Ok(set) => sets.push(set),
                Err(e) => tracing::warn!(key, "ignoring a malformed reply: {e}"),
            },
            Err(e) => tracing::warn!(key, "error reply: {e:?}"),
        }
    }
    let found = mission::latest_obstacles(sets);
    if found.is_none() {
        tracing::warn!(key, "no agent answered; editing an empty set");
    }
    Ok(found)
}

/// `value` seconds, which must be finite and > 0 (`flag` names it).
fn positive_seconds(flag: &str, value: f64) -> Result<Duration> {
    if !value.is_finite() || value <= 0.0 || value > 86_400.0 {
        anyhow::bail!("{flag} {value}: must be finite, > 0 and at most a day");
    }
    Ok(Duration::from_secs_f64(value))
}

async fn run(cli: Cli) -> Result<()> {
    let sender = mission::sender_id(&cli.sender)?;
    let fleet = FleetName::new(cli.fleet.as_str()).map_err(|e| anyhow::anyhow!("--fleet: {e}"))?;
    let keys = Keys::new(&fleet);

    match &cli.command {
        Command::Acl { ugv, uav, ground } => {
            let ids = |flag: &str, list: &[String]| -> Result<Vec<AgentId>> {
                list.iter()
                    .map(|s| AgentId::new(s).map_err(|e| anyhow::anyhow!("{flag} {s:?}: {e}")))
                    .collect()
            };
            let roles = flockmesh_coordinator::acl::FleetRoles {
                fleet,
                ugvs: ids("--ugv", ugv)?,
                uavs: ids("--uav", uav)?,
                ground: ids("--ground", ground.as_slice())?.pop(),
            };
            let block = flockmesh_coordinator::acl::access_control(&roles)?;
            print!("{}", flockmesh_coordinator::acl::render(&block));
            return Ok(());
        }
        Command::Status { json, listen_s } => {
            let listen = positive_seconds("--listen-s", *listen_s)?;
            return observe::status(&cli.zenoh, &keys, listen, *json).await;
        }
        Command::Watch { interval_s } => {
            let every = positive_seconds("--interval-s", *interval_s)?;
            return observe::watch(&cli.zenoh, &keys, every).await;
        }
        Command::Candidate {
            id,
            period_s,
            rule,
            seed,
        } => {
            let id = AgentId::new(id.as_str()).map_err(|e| anyhow::anyhow!("--id {id:?}: {e}"))?;
            let period = positive_seconds("--period-s", *period_s)?;
            let rule = match rule {
                RuleArg::Stable => flockmesh_coordinator::clustering::ClusterRule::Stable(
                    flockmesh_coordinator::clustering::StableParams::default(),
                ),
                RuleArg::Thesis => flockmesh_coordinator::clustering::ClusterRule::Thesis,
            };
            let config = flockmesh_coordinator::service::CoordinatorConfig {
                candidate: true,
                period_s: period.as_secs_f64(),
                start_after: Duration::from_millis(500),
                clustering: flockmesh_coordinator::clustering::ClusterConfig {
                    rule,
                    max_iterations: 100,
                    seed: *seed,
                },
            };
            return observe::candidate(&cli.zenoh, &keys, id, config).await;
        }
        Command::Record(r) => {
            // Every flag and the scenario file are checked before the run
            // folder or the session.
            let plan = record::RecordPlan::new(record::RecordRequest {
                out: r.out.clone(),
                scenario: r.scenario.clone(),
                duration_s: r.duration,
                replace: r.force,
                plots: !r.no_plots,
                wait_s: r.wait_s,
            })?;
            return record::record(&cli.zenoh, &keys, plan).await;
        }
        Command::View(v) => {
            let plan = view::ViewPlan::new(v)?;
            return view::view(&cli.zenoh, &keys, plan).await;
        }
        _ => {}
    }

    // Validate every argument and file before touching the network.
    enum Plan {
        Goal(GoalSpec),
        Waypoints(WaypointPlan),
        Edit(
            Box<
                dyn FnOnce(
                    Vec<flockmesh_schemas::Obstacle>,
                ) -> Result<Vec<flockmesh_schemas::Obstacle>>,
            >,
        ),
        Replace(Vec<flockmesh_schemas::Obstacle>),
        Estop(bool, String),
        Flight(FlightOrder, Vec<AgentId>),
        Takeoff {
            height_m: f64,
            ids: Vec<AgentId>,
            wait: Duration,
            force: bool,
        },
    }
    let plan = match cli.command {
        Command::Goal(g) => match (g.position, g.waypoints) {
            (Some(position), _) => Plan::Goal(GoalSpec::parse(
                &position,
                g.velocity.as_deref(),
                g.orientation_deg,
                g.orientation_agent.as_deref(),
            )?),
            (None, Some(file)) => {
                Plan::Waypoints(WaypointPlan::new(mission::load_waypoints(&file)?))
            }
            (None, None) => anyhow::bail!("goal: give --position or --waypoints"),
        },
        Command::Obstacles { action } => match action {
            ObstacleAction::AddSphere { id, centre, radius } => {
                let o = mission::sphere(&id, &centre, radius)?;
                Plan::Edit(Box::new(move |set| Ok(mission::add_obstacle(set, o))))
            }
            ObstacleAction::AddWall { id, point, normal } => {
                let o = mission::wall(&id, &point, &normal)?;
                Plan::Edit(Box::new(move |set| Ok(mission::add_obstacle(set, o))))
            }
            ObstacleAction::Remove { id } => {
                let id = flockmesh_schemas::ObstacleId::new(id.as_str())
                    .map_err(|e| anyhow::anyhow!("--id: {e}"))?;
                Plan::Edit(Box::new(move |set| {
                    Ok(mission::remove_obstacle(set, id.as_str())?)
                }))
            }
            ObstacleAction::Load { file } => Plan::Replace(mission::load_obstacles(&file)?),
            ObstacleAction::Clear => Plan::Replace(Vec::new()),
        },
        Command::Estop { reason } => {
            if reason.len() > flockmesh_schemas::limits::MAX_STRING_BYTES {
                anyhow::bail!(
                    "--reason: {} bytes, at most {} allowed",
                    reason.len(),
                    flockmesh_schemas::limits::MAX_STRING_BYTES
                );
            }
            Plan::Estop(true, reason)
        }
        Command::Clear => Plan::Estop(false, String::new()),
        Command::Takeoff(t) => Plan::Takeoff {
            height_m: flight::takeoff_height(t.height, t.max_height)?,
            ids: flight::flight_ids(t.target.ids.as_deref())?,
            wait: positive_seconds("--wait-s", t.wait_s)?,
            force: t.force,
        },
        Command::Land(t) => Plan::Flight(FlightOrder::Land, flight::flight_ids(t.ids.as_deref())?),
        Command::Hold(t) => Plan::Flight(FlightOrder::Hold, flight::flight_ids(t.ids.as_deref())?),
        Command::Resume(t) => {
            Plan::Flight(FlightOrder::Resume, flight::flight_ids(t.ids.as_deref())?)
        }
        Command::Status { .. }
        | Command::Watch { .. }
        | Command::Candidate { .. }
        | Command::Record(_)
        | Command::View(_)
        | Command::Acl { .. } => {
            unreachable!("handled above")
        }
    };

    let session = cli.zenoh.open().await?;
    match plan {
        Plan::Goal(spec) => {
            put(&session, &keys.goal(), &spec.to_goal(header(&sender, None))).await?
        }
        Plan::Waypoints(mut plan) => {
            let start = Instant::now();
            let mut last_seq = None;
            while let Some(at) = plan.next_at() {
                let wait = Duration::from_secs_f64(at).saturating_sub(start.elapsed());
                tokio::time::sleep(wait).await;
                for w in plan.due(start.elapsed().as_secs_f64()) {
                    let h = header(&sender, last_seq);
                    last_seq = Some(h.seq);
                    put(&session, &keys.goal(), &mission::waypoint_goal(h, &w)).await?;
                }
            }
        }
        Plan::Edit(edit) => {
            let key = keys.obstacles();
            let current = current_obstacles(&session, &key).await?;
            let previous = current.as_ref().map(|o| o.header.seq);
            let set = edit(current.map(|o| o.obstacles).unwrap_or_default())?;
            let msg = mission::obstacles_message(header(&sender, previous), set);
            put(&session, &key, &msg).await?;
        }
        Plan::Replace(set) => {
            let msg = mission::obstacles_message(header(&sender, None), set);
            put(&session, &keys.obstacles(), &msg).await?;
        }
        Plan::Estop(engaged, reason) => {
            let msg = mission::estop_message(header(&sender, None), engaged, &reason);
            put(&session, &keys.estop(), &msg).await?;
        }
        Plan::Flight(order, ids) => {
            let msg = flight::flight_message(header(&sender, None), order, ids, false);
            put(&session, &keys.flight(), &msg).await?;
        }
        Plan::Takeoff {
            height_m,
            ids,
            wait,
            force,
        } => {
            if !force {
                let report = preflight::check(&session, &keys, &ids, wait).await?;
                if !report.go() {
                    let _ = session.close().await;
                    anyhow::bail!(
                        "take-off refused, nothing published (--force to override):\n{}",
                        report.render().trim_end()
                    );
                }
                eprint!("take-off: every agent ready\n{}", report.render());
            }
            let order = FlightOrder::Takeoff { height_m };
            let msg = flight::flight_message(header(&sender, None), order, ids, force);
            put(&session, &keys.flight(), &msg).await?;
        }
    }
    tokio::time::sleep(FLUSH_WAIT).await;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing the Zenoh session: {e}"))?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    flockmesh_coordinator::cli::init_logging("warn");
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: starting the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli)) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
