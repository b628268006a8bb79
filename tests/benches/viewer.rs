//! Does a live viewer slow the agents' control loops? One realtime fleet
//! (`scenarios/coord-3ugv-12uav.toml`: 15 agent processes at 50 Hz) and
//! one `flockmesh-coordinator view` serving it; the agents' own measured
//! loop periods (`Telemetry::loop_period_us`, the time since the previous
//! step started) are collected over alternating windows:
//!
//! - **A**: no viewer connected (the view runs, subscribed to the fleet,
//!   building its scene at 50 Hz for nobody);
//! - **B**: a viewer connected, subscribed to every advertised channel and
//!   reading every frame.
//!
//! The windows are interleaved (A B A B ...) in one run, so the shared
//! machine's noise falls on both alike, and the figures compared are the
//! jitter `|period − dt|` percentiles of each kind and their ratio B / A.
//!
//! ```text
//! cargo build --release -p flockmesh-station -p flockmesh-agent -p flockmesh-simbridge
//! cargo bench -p flockmesh-tests --bench viewer [-- --quick] [-- --json FILE]
//! ```
//!
//! **Binaries.** The fleet and the view are the release binaries,
//! `target/release/` next to this bench's own profile folder, picked
//! explicitly: under `cargo bench` that is where [`flockmesh_tests::bin`]
//! looks anyway (the bench profile builds into `target/release/`), but a
//! `cargo test --benches` build runs from `target/debug/`, whose debug
//! binaries would measure something else. `cargo bench` does not build
//! other packages' binaries, hence the `cargo build --release` first.
//!
//! **The viewer** is a client in this process, on a tokio runtime of its
//! own: it does the handshake Foxglove, Lichtblick and
//! `tests/python/foxglove_client.py` do (subprotocol
//! `foxglove.websocket.v1`, `serverInfo`, `advertise`, `subscribe` to
//! every channel) and reads every frame; it counts the frames and bytes
//! without decoding the protobuf, so what B adds to the machine is the
//! view's serving, not a viewer's rendering. It connects at a B window's
//! start and closes at its end.
//!
//! **Telemetry** is read by a Zenoh client session of the fleet's router,
//! a sample counted in the window in which it arrived; a sample whose
//! sequence does not follow the agent's previous one still carries a true
//! period (the agent measured it) and is counted, and the gap is reported
//! as telemetry the bench did not receive.
//!
//! Every wait is bounded by an event and a timeout, and every process (the
//! view, the simbridge and the run's agents, swept by their run folder) is
//! stopped when its guard drops, on success, error or panic alike.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use flockmesh_schemas::{decode, parse_key, FleetName, Keys, Telemetry, Topic};
use flockmesh_simbridge::mesh::timing::LoopStats;
use flockmesh_simbridge::scenario::Scenario;
use flockmesh_tests::{open_client, router_endpoint, wait_until, workspace_root, Process};
use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

const SCENARIO: &str = "scenarios/coord-3ugv-12uav.toml";
/// The one agent reported on its own (a UAV; all agents are reported too).
const AGENT: &str = "uav01";
const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Bound of each start-up wait (agents spawned, the view hearing them).
const START_TIMEOUT: Duration = Duration::from_secs(90);

/// The run's shape.
#[derive(Clone, Copy, Debug)]
struct Plan {
    pairs: usize,
    window: Duration,
    /// Flight after the view has heard the fleet, before the first window.
    warmup: Duration,
}

/// A window's kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    A,
    B,
}

impl Kind {
    fn label(self) -> &'static str {
        match self {
            Kind::A => "A: no viewer",
            Kind::B => "B: viewer on every channel",
        }
    }
    fn key(self) -> &'static str {
        match self {
            Kind::A => "a_no_viewer",
            Kind::B => "b_viewer",
        }
    }
}

/// What the viewer received in one window.
#[derive(Clone, Debug, Default)]
struct ViewerStats {
    channels: usize,
    text: u64,
    frames: u64,
    bytes: u64,
    /// From the connection's start to the first message frame.
    first_frame: Option<Duration>,
    /// Connected (handshake done) for this long.
    connected: Duration,
    /// Frames per topic.
    per_topic: BTreeMap<String, u64>,
}

#[derive(Debug)]
struct Window {
    kind: Kind,
    start: Instant,
    end: Instant,
    viewer: Option<ViewerStats>,
}

/// One telemetry sample as it arrived.
#[derive(Clone, Debug)]
struct Sample {
    at: Instant,
    id: String,
    seq: u64,
    period_us: u32,
}

/// The samples of one window kind.
#[derive(Debug, Default)]
struct Periods {
    agent: Vec<u32>,
    fleet: Vec<u32>,
    /// Telemetry samples missing from the sequence (all agents).
    lost: u64,
    windows: usize,
    seconds: f64,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let json = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1).cloned());
    let plan = if quick {
        Plan {
            pairs: 2,
            window: Duration::from_secs(3),
            warmup: Duration::from_secs(1),
        }
    } else {
        Plan {
            pairs: 4,
            window: Duration::from_secs(5),
            warmup: Duration::from_secs(3),
        }
    };
    // The guards inside `bench` stop every process before the exit.
    if let Err(e) = bench(plan, json.as_deref()) {
        eprintln!("viewer bench failed: {e:#}");
        std::process::exit(1);
    }
}

/// A release binary of the workspace (see the module doc).
fn release_bin(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the bench executable")?;
    // target/<profile>/deps/<bench>
    let target = exe
        .parent()
        .and_then(Path::parent)
        .and_then(Path::parent)
        .context("the bench executable is not in target/<profile>/deps")?;
    let path = target
        .join("release")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if !path.is_file() {
        bail!(
            "{} not found; build the release binaries first: cargo build --release \
             -p flockmesh-station -p flockmesh-agent -p flockmesh-simbridge",
            path.display()
        );
    }
    Ok(path)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn bench(plan: Plan, json: Option<&str>) -> Result<()> {
    let scenario_path = workspace_root().join(SCENARIO);
    let scenario =
        Scenario::load(&scenario_path).map_err(|e| anyhow!("{}: {e}", scenario_path.display()))?;
    let target_us = (scenario.dt_s() * 1e6).round() as u32;
    let n_agents = scenario.agents().len();
    let simbridge = release_bin("flockmesh-simbridge")?;
    let agent = release_bin("flockmesh-agent")?;
    let coordinator = release_bin("flockmesh-coordinator")?;
    let load_before = loadavg();

    let work = tempfile::tempdir().context("temp dir")?;
    let run_dir = work.path().join("fleet");
    let logs = run_dir.with_extension("logs");
    let windows = 2 * plan.pairs;
    // The run outlives the bench's windows by a margin; the bench stops it.
    let duration = START_TIMEOUT.as_secs_f64()
        + plan.warmup.as_secs_f64()
        + windows as f64 * plan.window.as_secs_f64()
        + 30.0;

    eprintln!(
        "viewer bench: {SCENARIO} in realtime ({n_agents} agents, {} Hz), {} pairs of {} s windows",
        1.0 / scenario.dt_s(),
        plan.pairs,
        plan.window.as_secs_f64()
    );
    let mut cmd = Command::new(&simbridge);
    cmd.current_dir(workspace_root())
        .arg("run")
        .arg(&scenario_path)
        .args(["--mode", "realtime", "--no-plots", "--out"])
        .arg(&run_dir)
        .arg("--duration")
        .arg(format!("{duration}"))
        .arg("--agent-bin")
        .arg(&agent);
    let mut fleet = Process::spawn(cmd, &logs, "simbridge", Some(run_dir.display().to_string()))?;
    let endpoint = router_endpoint(&run_dir, START_TIMEOUT)
        .with_context(|| format!("the fleet's router\n{}", fleet.logs()))?;

    // The telemetry of every agent, from the first sample on.
    let keys =
        Keys::new(&FleetName::new(flockmesh_simbridge::mesh::FLEET).map_err(|e| anyhow!("{e}"))?);
    let session = open_client(&endpoint)?;
    let samples: Arc<Mutex<Vec<Sample>>> = Arc::default();
    let sink = samples.clone();
    let _sub = {
        use zenoh::Wait;
        session
            .declare_subscriber(keys.all_telemetry())
            .callback(move |s| {
                let at = Instant::now();
                let Ok(parsed) = parse_key(s.key_expr().as_str()) else {
                    return;
                };
                let Topic::Telemetry { id } = parsed.topic else {
                    return;
                };
                let Ok(t) = decode::<Telemetry>(&s.payload().to_bytes()) else {
                    return;
                };
                if let Ok(mut v) = sink.lock() {
                    v.push(Sample {
                        at,
                        id: id.as_str().to_owned(),
                        seq: t.header.seq,
                        period_us: t.loop_period_us,
                    });
                }
            })
            .wait()
            .map_err(|e| anyhow!("subscribing to the telemetry: {e}"))?
    };

    let mut cmd = Command::new(&coordinator);
    cmd.current_dir(workspace_root())
        .args([
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast-scouting",
            "view",
            "--listen",
            "127.0.0.1:0",
            "--wait-s",
            "60",
            "--scenario",
        ])
        .arg(&scenario_path);
    let mut view = Process::spawn(cmd, &logs, "view", None)?;
    let stderr_of = |p: &Process| std::fs::read_to_string(&p.stderr).unwrap_or_default();
    let url = wait_until(START_TIMEOUT, "the view hearing the fleet", || {
        let err = stderr_of(&view);
        if !err.contains("the fleet is heard") {
            return None;
        }
        let marker = format!("serving {SUBPROTOCOL} on ws://");
        let at = err.find(&marker)? + marker.len() - "ws://".len();
        Some(
            err[at..]
                .chars()
                .take_while(|c| !c.is_whitespace())
                .collect::<String>(),
        )
    })
    .with_context(|| format!("{}\n{}", view.logs(), fleet.logs()))?;
    eprintln!("viewer bench: the view serves {url}; warming up");

    // Every agent heard by the bench too, then the warm-up.
    wait_until(START_TIMEOUT, "telemetry of every agent", || {
        let v = samples.lock().ok()?;
        let ids: std::collections::BTreeSet<&str> = v.iter().map(|s| s.id.as_str()).collect();
        (ids.len() >= n_agents).then_some(())
    })
    .with_context(|| fleet.logs())?;
    std::thread::sleep(plan.warmup);

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("the viewer's tokio runtime")?;
    let mut done: Vec<Window> = Vec::with_capacity(windows);
    for i in 0..windows {
        let kind = if i % 2 == 0 { Kind::A } else { Kind::B };
        let start = Instant::now();
        let deadline = start + plan.window;
        let viewer = match kind {
            Kind::A => {
                while Instant::now() < deadline {
                    alive(&mut fleet, "the fleet")?;
                    alive(&mut view, "the view")?;
                    std::thread::sleep(
                        deadline
                            .saturating_duration_since(Instant::now())
                            .min(Duration::from_millis(200)),
                    );
                }
                None
            }
            Kind::B => Some(
                runtime
                    .block_on(viewer(&url, deadline))
                    .with_context(|| format!("the viewer, window {i}\n{}", view.logs()))?,
            ),
        };
        let end = Instant::now();
        alive(&mut fleet, "the fleet")?;
        alive(&mut view, "the view")?;
        if let Some(v) = &viewer {
            if v.frames == 0 {
                bail!(
                    "the viewer received no frame in window {i}\n{}",
                    view.logs()
                );
            }
            eprintln!(
                "viewer bench: window {i} B: {} frames on {} channels ({:.0}/s)",
                v.frames,
                v.channels,
                v.frames as f64 / v.connected.as_secs_f64()
            );
        } else {
            eprintln!("viewer bench: window {i} A");
        }
        done.push(Window {
            kind,
            start,
            end,
            viewer,
        });
    }
    drop(runtime);
    let load_after = loadavg();

    // The view's own account, printed as it stops.
    view.interrupt()?;
    view.wait(Duration::from_secs(20))?;
    let view_line = stderr_of(&view)
        .lines()
        .find(|l| l.contains("messages sent to viewers"))
        .map(str::to_owned)
        .unwrap_or_default();
    drop(_sub);
    drop(session);
    let all = samples.lock().map(|v| v.clone()).unwrap_or_default();
    drop(view);
    drop(fleet);

    let (periods, each) = split(&all, &done);
    let each: Vec<Option<LoopStats>> = each.iter().map(|p| LoopStats::of(p, target_us)).collect();
    let stats = |kind: Kind, agent: bool| -> Result<LoopStats> {
        let p = periods
            .get(&kind)
            .context("a window kind without windows")?;
        let v = if agent { &p.agent } else { &p.fleet };
        LoopStats::of(v, target_us).with_context(|| format!("no samples in {}", kind.label()))
    };

    let mut rows = Vec::new();
    println!();
    println!(
        "Agent loop jitter |period − {target_us} µs|, {} pairs of {} s windows interleaved A B A B ...",
        plan.pairs,
        plan.window.as_secs_f64()
    );
    println!();
    println!("| agents | condition | samples | jitter p50 | jitter p99 | jitter max | period p50 | telemetry lost | p99 B/A | p50 B/A |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (agent, name) in [
        (true, AGENT.to_string()),
        (false, format!("all {n_agents}")),
    ] {
        let a = stats(Kind::A, agent)?;
        let b = stats(Kind::B, agent)?;
        let ratio = |x: u32, y: u32| f64::from(x) / f64::from(y.max(1));
        for (kind, s) in [(Kind::A, &a), (Kind::B, &b)] {
            let lost = if agent {
                "–".to_string()
            } else {
                periods[&kind].lost.to_string()
            };
            let (r99, r50) = match kind {
                Kind::A => ("".to_string(), "".to_string()),
                Kind::B => (
                    format!("{:.2}", ratio(b.jitter_p99_us, a.jitter_p99_us)),
                    format!("{:.2}", ratio(b.jitter_p50_us, a.jitter_p50_us)),
                ),
            };
            println!(
                "| {name} | {} | {} | {} µs | {} µs | {} µs | {} µs | {lost} | {r99} | {r50} |",
                kind.label(),
                s.samples,
                s.jitter_p50_us,
                s.jitter_p99_us,
                s.jitter_max_us,
                s.period_p50_us
            );
        }
        rows.push(serde_json::json!({
            "agents": name,
            "a_no_viewer": a,
            "b_viewer": b,
            "jitter_p99_ratio_b_over_a": ratio(b.jitter_p99_us, a.jitter_p99_us),
            "jitter_p50_ratio_b_over_a": ratio(b.jitter_p50_us, a.jitter_p50_us),
            "jitter_max_ratio_b_over_a": ratio(b.jitter_max_us, a.jitter_max_us),
        }));
    }

    // What the viewer received: proof it was loaded.
    let b: Vec<&ViewerStats> = done.iter().filter_map(|w| w.viewer.as_ref()).collect();
    let frames: u64 = b.iter().map(|v| v.frames).sum();
    let bytes: u64 = b.iter().map(|v| v.bytes).sum();
    let secs: f64 = b.iter().map(|v| v.connected.as_secs_f64()).sum();
    let channels = b.iter().map(|v| v.channels).max().unwrap_or(0);
    let first_ms: Vec<String> = b
        .iter()
        .map(|v| {
            v.first_frame
                .map_or("–".into(), |d| format!("{:.0}", d.as_secs_f64() * 1e3))
        })
        .collect();
    let mut topics: BTreeMap<String, u64> = BTreeMap::new();
    for v in &b {
        for (t, n) in &v.per_topic {
            *topics.entry(t.clone()).or_default() += n;
        }
    }
    let rate = |t: &str| topics.get(t).copied().unwrap_or(0) as f64 / secs.max(1e-9);
    println!();
    println!(
        "Viewer (B windows): {channels} channels subscribed, {frames} frames, {:.1} MB in {secs:.1} s: \
         {:.0} frames/s, {:.2} MB/s; /tf {:.1}/s, /scene {:.1}/s, /robot/{AGENT}/pose {:.1}/s; \
         first frame after {} ms",
        bytes as f64 / 1e6,
        frames as f64 / secs.max(1e-9),
        bytes as f64 / 1e6 / secs.max(1e-9),
        rate("/tf"),
        rate("/scene"),
        rate(&format!("/robot/{AGENT}/pose")),
        first_ms.join(", ")
    );
    if !view_line.is_empty() {
        println!("View: {}", view_line.trim_start_matches("view: "));
    }
    // The noise between windows of the same kind, next to the effect.
    let p99 = |i: usize| each[i].as_ref().map_or(0, |s| s.jitter_p99_us);
    let pairs: Vec<String> = (0..plan.pairs)
        .map(|k| {
            format!(
                "{:.2}",
                f64::from(p99(2 * k + 1)) / f64::from(p99(2 * k).max(1))
            )
        })
        .collect();
    println!(
        "All agents' jitter p99 per window (µs, A B A B ...): {}; B/A per pair: {}",
        (0..windows)
            .map(|i| p99(i).to_string())
            .collect::<Vec<_>>()
            .join(", "),
        pairs.join(", ")
    );
    println!("Load average (1, 5, 15 min): {load_before} before, {load_after} after");

    if let Some(path) = json {
        let per_window: Vec<serde_json::Value> = done
            .iter()
            .zip(&each)
            .map(|(w, stats)| {
                let v = w.viewer.as_ref();
                serde_json::json!({
                    "kind": w.kind.key(),
                    "all_agents": stats,
                    "seconds": (w.end - w.start).as_secs_f64(),
                    "viewer_frames": v.map(|v| v.frames),
                    "viewer_bytes": v.map(|v| v.bytes),
                    "viewer_text_messages": v.map(|v| v.text),
                    "viewer_first_frame_ms": v.and_then(|v| v.first_frame).map(|d| d.as_secs_f64() * 1e3),
                })
            })
            .collect();
        let report = serde_json::json!({
            "scenario": SCENARIO,
            "agents": n_agents,
            "target_period_us": target_us,
            "pairs": plan.pairs,
            "window_s": plan.window.as_secs_f64(),
            "warmup_s": plan.warmup.as_secs_f64(),
            "rows": rows,
            "telemetry_lost": {
                "a_no_viewer": periods[&Kind::A].lost,
                "b_viewer": periods[&Kind::B].lost,
            },
            "viewer": {
                "channels": channels,
                "frames": frames,
                "bytes": bytes,
                "connected_s": secs,
                "frames_per_s": frames as f64 / secs.max(1e-9),
                "per_topic": topics,
            },
            "view_stop_line": view_line,
            "windows": per_window,
            "loadavg_before": load_before,
            "loadavg_after": load_after,
        });
        std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing {path}"))?;
    }
    Ok(())
}

/// Fails (with its logs) when `p` has exited.
fn alive(p: &mut Process, what: &str) -> Result<()> {
    if let Some(status) = p.try_wait()? {
        bail!("{what} exited early ({status})\n{}", p.logs());
    }
    Ok(())
}

/// The periods of every window kind: each sample in the window it arrived
/// in (samples between windows, in the warm-up and after, are left out).
/// The first sample of an agent and zero periods measure start-up, not
/// the loop, and are left out too.
/// Also every window's own periods (all agents), in order.
fn split(all: &[Sample], windows: &[Window]) -> (BTreeMap<Kind, Periods>, Vec<Vec<u32>>) {
    let mut out: BTreeMap<Kind, Periods> = BTreeMap::new();
    let mut each: Vec<Vec<u32>> = vec![Vec::new(); windows.len()];
    for w in windows {
        let p = out.entry(w.kind).or_default();
        p.windows += 1;
        p.seconds += (w.end - w.start).as_secs_f64();
    }
    let mut last: BTreeMap<&str, u64> = BTreeMap::new();
    for s in all {
        let prev = last.insert(s.id.as_str(), s.seq);
        let Some(i) = windows.iter().position(|w| w.start <= s.at && s.at < w.end) else {
            continue;
        };
        let w = &windows[i];
        let Some(prev) = prev else {
            continue;
        };
        let p = out.entry(w.kind).or_default();
        p.lost += s.seq.saturating_sub(prev).saturating_sub(1);
        if s.period_us == 0 {
            continue;
        }
        p.fleet.push(s.period_us);
        each[i].push(s.period_us);
        if s.id == AGENT {
            p.agent.push(s.period_us);
        }
    }
    (out, each)
}

/// One viewer connection until `deadline`: the handshake, a subscription
/// to every channel advertised, every frame read and counted.
async fn viewer(url: &str, deadline: Instant) -> Result<ViewerStats> {
    let deadline = tokio::time::Instant::from_std(deadline);
    let started = tokio::time::Instant::now();
    let mut request = url.into_client_request().context("the view's URL")?;
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    let (mut ws, response) =
        tokio::time::timeout_at(deadline, tokio_tungstenite::connect_async(request))
            .await
            .context("no WebSocket handshake within the window")?
            .context("connecting to the view")?;
    let agreed = response
        .headers()
        .get("Sec-WebSocket-Protocol")
        .and_then(|v| v.to_str().ok());
    if agreed != Some(SUBPROTOCOL) {
        bail!("the view agreed to subprotocol {agreed:?}");
    }
    let connected = tokio::time::Instant::now();
    let mut stats = ViewerStats::default();
    // subscription id → topic
    let mut subs: BTreeMap<u32, String> = BTreeMap::new();
    loop {
        let msg = tokio::select! {
            _ = tokio::time::sleep_until(deadline) => break,
            m = ws.next() => m,
        };
        match msg {
            Some(Ok(Message::Text(text))) => {
                stats.text += 1;
                let m: serde_json::Value = serde_json::from_str(text.as_str())
                    .context("a text message that is not JSON")?;
                if m["op"] != "advertise" {
                    continue;
                }
                let mut new = Vec::new();
                for c in m["channels"]
                    .as_array()
                    .context("advertise without channels")?
                {
                    let (Some(cid), Some(topic)) = (c["id"].as_u64(), c["topic"].as_str()) else {
                        bail!("a channel without id or topic: {c}");
                    };
                    let sid = 100 + subs.len() as u32;
                    subs.insert(sid, topic.to_owned());
                    new.push(serde_json::json!({"id": sid, "channelId": cid}));
                }
                stats.channels = subs.len();
                let sub = serde_json::json!({"op": "subscribe", "subscriptions": new});
                ws.send(Message::Text(sub.to_string().into()))
                    .await
                    .context("sending subscribe")?;
            }
            Some(Ok(Message::Binary(frame))) => {
                if frame.len() < 13 || frame[0] != 1 {
                    bail!("a binary frame that is not a message data frame");
                }
                let sid = u32::from_le_bytes([frame[1], frame[2], frame[3], frame[4]]);
                let topic = subs
                    .get(&sid)
                    .with_context(|| format!("a frame for unknown subscription {sid}"))?;
                *stats.per_topic.entry(topic.clone()).or_default() += 1;
                stats.frames += 1;
                stats.bytes += frame.len() as u64;
                stats.first_frame.get_or_insert_with(|| started.elapsed());
            }
            Some(Ok(Message::Close(c))) => bail!("the view closed the connection: {c:?}"),
            Some(Ok(_)) => {}
            Some(Err(e)) => bail!("reading from the view: {e}"),
            None => bail!("the view's connection ended"),
        }
    }
    stats.connected = connected.elapsed();
    // A clean close, bounded: the window is over either way.
    let _ = tokio::time::timeout(Duration::from_secs(2), ws.close(None)).await;
    Ok(stats)
}
