//! `flockmesh-coordinator view`: the live fleet as a Foxglove scene,
//! served over the Foxglove WebSocket protocol (`foxglove.websocket.v1`)
//! to Foxglove or Lichtblick.
//!
//! It is the recorder without the folder: the same subscriptions and
//! frames ([`crate::live`]), a frame every `dt_s` of the scenario, written
//! by the simbridge's `SceneLog` — the code that writes `run.mcap` — into
//! a WebSocket sink instead of a file, so the view and the recording show
//! the same topics, schemas and scene.
//!
//! The view is a listener on the mesh like any other subscriber: the
//! agents publish exactly what they publish without it, and nothing the
//! view does can slow them (a viewer that falls behind loses frames; see
//! `flockmesh_simbridge::scene::live`). The agent loop's jitter with and
//! without a viewer is measured by `cargo bench -p flockmesh-tests --bench
//! viewer` (docs/benchmarks.md).

use std::time::Duration;

use anyhow::{bail, Context, Result};
use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::Keys;
use flockmesh_simbridge::scenario::Scenario;
use flockmesh_simbridge::scene::{LiveView, SceneLog};
use tokio::time::MissedTickBehavior;

use crate::args::ViewArgs;
use crate::live::{self, LiveFleet};
use crate::record::{intake, unix_ns, wait_for_fleet, Stop};

/// The receiver named in the view's own `dropped` events.
const RECEIVER: &str = "view";

/// A checked `view`.
#[derive(Debug)]
pub struct ViewPlan {
    scenario: Scenario,
    listen: String,
    duration: Option<Duration>,
    wait: Duration,
}

impl ViewPlan {
    /// Loads the scenario and checks the flags (errors name the flag and
    /// the value).
    pub(crate) fn new(args: &ViewArgs) -> Result<Self> {
        if !args.wait_s.is_finite() || args.wait_s <= 0.0 || args.wait_s > 86_400.0 {
            bail!(
                "--wait-s {}: must be finite, > 0 and at most a day",
                args.wait_s
            );
        }
        let duration = match args.duration {
            None => None,
            Some(d) if d.is_finite() && d > 0.0 => Some(Duration::from_secs_f64(d)),
            Some(d) => bail!("--duration = {d}: must be finite and > 0"),
        };
        if args.listen.parse::<std::net::SocketAddr>().is_err() {
            bail!(
                "--listen = {:?}: not host:port (e.g. 127.0.0.1:8765)",
                args.listen
            );
        }
        Ok(ViewPlan {
            scenario: Scenario::load(&args.scenario)?,
            listen: args.listen.clone(),
            duration,
            wait: Duration::from_secs_f64(args.wait_s),
        })
    }
}

/// Serves the fleet of `keys` as `plan` says, until `--duration` or a
/// signal.
pub async fn view(zenoh: &ZenohArgs, keys: &Keys, plan: ViewPlan) -> Result<()> {
    let ViewPlan {
        scenario,
        listen,
        duration,
        wait,
    } = plan;
    let mut stop = Stop::new()?;
    let config = zenoh.to_config()?;
    zenoh.admit(&config)?;
    let (server, sink) = LiveView::start(&listen, &format!("flockmesh {}", keys.fleet()))
        .await
        .with_context(|| format!("--listen {listen}: cannot listen"))?;
    let session = zenoh::open(config)
        .await
        .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))?;
    let (mut rx, listening) = live::listen(&session, keys).await?;
    let mut fleet = LiveFleet::new(&scenario, RECEIVER);
    eprintln!(
        "view: serving foxglove.websocket.v1 on ws://{} (open it in Foxglove or Lichtblick: \
         Open connection → Foxglove WebSocket)",
        server.local_addr()
    );
    eprintln!(
        "view: waiting for the {} agents of {} on fleet {} (at most {:.1} s)",
        fleet.agents().len(),
        scenario.origin(),
        keys.fleet(),
        wait.as_secs_f64()
    );
    wait_for_fleet(&mut stop, &mut rx, &mut fleet, wait, &scenario, keys).await?;
    let mut log = SceneLog::new(sink, fleet.agents(), unix_ns())
        .map_err(|e| anyhow::anyhow!("starting the scene: {e}"))?;
    eprintln!(
        "view: the fleet is heard; the scene has {} channels at {:.0} Hz",
        log.channels().len(),
        1.0 / scenario.dt_s()
    );
    let dt = Duration::from_secs_f64(scenario.dt_s());
    let mut interval = tokio::time::interval(dt);
    // A late view skips frames: it shows the fleet as it is now.
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let started = tokio::time::Instant::now();
    let end = duration.map(|d| started + d);
    // A frame's tick is the time since the first, so its log time is
    // right even after a skip.
    let (mut tick, mut frames) = (0u64, 0u64);
    let stopped_by = loop {
        tokio::select! {
            biased;
            sig = stop.recv() => break sig,
            _ = async { tokio::time::sleep_until(end.unwrap_or_else(tokio::time::Instant::now)).await },
                if end.is_some() => break "--duration",
            _ = interval.tick() => {
                intake(&mut rx, &mut fleet);
                let now = (started.elapsed().as_secs_f64() / scenario.dt_s()).round() as u64;
                tick = if frames == 0 { 0 } else { now.max(tick + 1) };
                let rec = fleet.frame(tick);
                log.tick(&rec);
                log.events(&fleet.take_events());
                frames += 1;
            }
            h = rx.recv() => match h {
                Some(h) => fleet.handle(h),
                None => break "the Zenoh session closing",
            },
        }
    };
    drop(listening);
    let _ = session.close().await;
    eprintln!(
        "view: stopped by {stopped_by} after {frames} frames; {} messages sent to viewers, {} lost by slow ones",
        server.sent(),
        server.dropped()
    );
    Ok(())
}
