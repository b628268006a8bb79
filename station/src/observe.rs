//! The mission station's long-lived commands: `status`, `watch` and
//! `candidate`. Thin Zenoh shells around [`flockmesh_coordinator::status`]
//! and [`flockmesh_coordinator::service`]: callbacks only copy samples into
//! a channel; one loop owns the state.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use anyhow::Result;
use flockmesh_coordinator::clustering::Vec3;
use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_coordinator::service::{Coord, CoordOut, CoordinatorConfig};
use flockmesh_coordinator::status::FleetStatus;
use flockmesh_schemas::{
    decode, encode, parse_key, AgentId, Assignment, Keys, Pose, RobotKind, Stamp, Telemetry, Topic,
};
use tokio::sync::mpsc;
use zenoh::sample::SampleKind;

use flockmesh_coordinator::net::{unix_nanos, zerr};

/// What the subscriptions deliver.
enum Seen {
    Candidate(String, bool),
    Assignment(Assignment),
    Telemetry(Box<Telemetry>),
    Pose(String, Pose),
}

/// Subscribes to candidates (with history), assignments, telemetry and,
/// if `poses`, every pose; everything lands in the returned channel.
async fn subscribe(
    session: &zenoh::Session,
    keys: &Keys,
    poses: bool,
) -> Result<(
    mpsc::UnboundedReceiver<Seen>,
    Vec<Box<dyn std::any::Any + Send>>,
)> {
    let (tx, rx) = mpsc::unbounded_channel();
    let mut keep: Vec<Box<dyn std::any::Any + Send>> = Vec::new();
    let t = tx.clone();
    keep.push(Box::new(
        session
            .liveliness()
            .declare_subscriber(keys.all_candidates())
            .history(true)
            .callback(move |s| {
                if let Ok(p) = parse_key(s.key_expr().as_str()) {
                    if let Topic::Candidate { id } = p.topic {
                        let _ = t.send(Seen::Candidate(
                            id.into_string(),
                            s.kind() == SampleKind::Put,
                        ));
                    }
                }
            })
            .await
            .map_err(zerr("subscribing to the candidates"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.assignment())
            .callback(move |s| {
                if let Ok(a) = decode::<Assignment>(&s.payload().to_bytes()) {
                    let _ = t.send(Seen::Assignment(a));
                }
            })
            .await
            .map_err(zerr("subscribing to assignments"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.all_telemetry())
            .callback(move |s| {
                if let Ok(m) = decode::<Telemetry>(&s.payload().to_bytes()) {
                    let _ = t.send(Seen::Telemetry(Box::new(m)));
                }
            })
            .await
            .map_err(zerr("subscribing to telemetry"))?,
    ));
    if poses {
        let t = tx.clone();
        keep.push(Box::new(
            session
                .declare_subscriber(keys.all_poses())
                .callback(move |s| {
                    let Ok(p) = parse_key(s.key_expr().as_str()) else {
                        return;
                    };
                    if let Topic::Pose { id } | Topic::CellPose { id, .. } = p.topic {
                        if let Ok(m) = decode::<Pose>(&s.payload().to_bytes()) {
                            let _ = t.send(Seen::Pose(id.into_string(), m));
                        }
                    }
                })
                .await
                .map_err(zerr("subscribing to poses"))?,
        ));
    }
    Ok((rx, keep))
}

/// The observations `status` and `watch` accumulate.
#[derive(Default)]
struct Observed {
    candidates: BTreeSet<String>,
    assignments: BTreeMap<String, Assignment>,
    telemetry: BTreeMap<String, Telemetry>,
}

impl Observed {
    fn take(&mut self, seen: Seen) {
        match seen {
            Seen::Candidate(id, true) => {
                self.candidates.insert(id);
            }
            Seen::Candidate(id, false) => {
                self.candidates.remove(&id);
            }
            Seen::Assignment(a) => {
                self.assignments.insert(a.leader.as_str().to_owned(), a);
            }
            Seen::Telemetry(t) => {
                self.telemetry
                    .insert(t.header.sender.as_str().to_owned(), *t);
            }
            Seen::Pose(..) => {}
        }
    }

    fn status(&self) -> FleetStatus {
        let a: Vec<Assignment> = self.assignments.values().cloned().collect();
        let t: Vec<Telemetry> = self.telemetry.values().cloned().collect();
        FleetStatus::build(&self.candidates, &a, &t, unix_nanos())
    }
}

/// Listens for `listen`, also asking the UGVs for the assignment they
/// follow, and prints the status once.
pub async fn status(zenoh: &ZenohArgs, keys: &Keys, listen: Duration, json: bool) -> Result<()> {
    let session = zenoh.open().await?;
    let (mut rx, keep) = subscribe(&session, keys, false).await?;
    let mut seen = Observed::default();
    if let Ok(replies) = session.get(keys.assignment()).timeout(listen).await {
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result() {
                if let Ok(a) = decode::<Assignment>(&sample.payload().to_bytes()) {
                    seen.take(Seen::Assignment(a));
                }
            }
        }
    }
    let deadline = tokio::time::Instant::now() + listen;
    loop {
        tokio::select! {
            m = rx.recv() => match m { Some(m) => seen.take(m), None => break },
            _ = tokio::time::sleep_until(deadline) => break,
        }
    }
    let report = seen.status();
    let text = if json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        report.render()
    };
    // A closed pipe (`status | head`) is not an error worth a panic.
    let _ = std::io::Write::write_all(&mut std::io::stdout().lock(), text.as_bytes());
    drop(keep);
    session.close().await.map_err(zerr("closing the session"))?;
    Ok(())
}

/// Redraws the status every `every` until Ctrl-C.
pub async fn watch(zenoh: &ZenohArgs, keys: &Keys, every: Duration) -> Result<()> {
    let session = zenoh.open().await?;
    let (mut rx, keep) = subscribe(&session, keys, false).await?;
    let mut seen = Observed::default();
    let mut tick = tokio::time::interval(every);
    let ctrl_c = flockmesh_coordinator::cli::shutdown_signal();
    tokio::pin!(ctrl_c);
    loop {
        tokio::select! {
            _ = &mut ctrl_c => break,
            m = rx.recv() => match m { Some(m) => seen.take(m), None => break },
            _ = tick.tick() => {
                // Telemetry older than 2 s is from an agent that is gone.
                let now = unix_nanos();
                seen.telemetry.retain(|_, t| match t.header.stamp {
                    Stamp::UnixNanos(n) => now.saturating_sub(n) < 2_000_000_000,
                    Stamp::Tick(_) => true,
                });
                let frame = format!("\x1b[2J\x1b[H{}", seen.status().render());
                let mut out = std::io::stdout().lock();
                if std::io::Write::write_all(&mut out, frame.as_bytes())
                    .and_then(|()| std::io::Write::flush(&mut out))
                    .is_err()
                {
                    break; // the terminal went away
                }
            }
        }
    }
    drop(keep);
    session.close().await.map_err(zerr("closing the session"))?;
    Ok(())
}

/// A ground station standing for election until Ctrl-C.
pub async fn candidate(
    zenoh: &ZenohArgs,
    keys: &Keys,
    id: AgentId,
    config: CoordinatorConfig,
) -> Result<()> {
    let session = zenoh.open().await?;
    let (mut rx, keep) = subscribe(&session, keys, true).await?;
    let assignment_key = keys.assignment();
    let mut coord = Coord::new(id.clone(), &config, false);
    // Learn the current term first (the UGVs answer with the assignment
    // they follow), so that taking over means outbidding it.
    if let Ok(replies) = session
        .get(keys.assignment())
        .timeout(Duration::from_secs(1))
        .await
    {
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result() {
                if let Ok(a) = decode::<Assignment>(&sample.payload().to_bytes()) {
                    let _ = coord.assignment(a);
                }
            }
        }
    }
    let token = session
        .liveliness()
        .declare_token(keys.candidate(&id))
        .await
        .map_err(zerr("declaring the candidate token"))?;
    let mut poses: BTreeMap<String, (Instant, Pose)> = BTreeMap::new();
    let epoch = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    let ctrl_c = flockmesh_coordinator::cli::shutdown_signal();
    tokio::pin!(ctrl_c);
    eprintln!("candidate {id}: standing for election (Ctrl-C or SIGTERM to stop)");
    loop {
        let outs = tokio::select! {
            _ = &mut ctrl_c => break,
            m = rx.recv() => match m {
                None => break,
                Some(Seen::Candidate(c, up)) => coord.candidate(&c, up),
                Some(Seen::Assignment(a)) => {
                    tracing::debug!(term = a.term, leader = %a.leader, "assignment seen");
                    coord.assignment(a)
                }
                Some(Seen::Pose(pid, p)) => { poses.insert(pid, (Instant::now(), p)); Vec::new() }
                Some(Seen::Telemetry(_)) => Vec::new(),
            },
            _ = tick.tick() => coord.tick(epoch.elapsed()),
        };
        for out in outs {
            match out {
                CoordOut::Elected { term } => eprintln!("candidate {id}: elected, term {term}"),
                CoordOut::SteppedDown { term, why } => {
                    eprintln!("candidate {id}: stepped down from term {term}: {why:?}");
                }
                CoordOut::Stale {
                    refutation: Some(a),
                    ..
                } => {
                    session
                        .put(&assignment_key, encode(&a)?)
                        .await
                        .map_err(zerr("refuting"))?;
                }
                CoordOut::Stale { .. } | CoordOut::Applied(_) | CoordOut::PublishDue { .. } => {}
            }
        }
        // The service's schedule: just elected, or its period came round.
        if coord.publish_due() {
            // Poses older than 2 s belong to robots that are gone.
            poses.retain(|_, (at, _)| at.elapsed() < Duration::from_secs(2));
            let mut ugvs: Vec<(String, Vec3)> = Vec::new();
            let mut uavs: Vec<(String, Vec3)> = Vec::new();
            for (pid, (_, p)) in &poses {
                let q = Vec3::new(p.q[0], p.q[1], p.q[2]);
                match p.kind {
                    RobotKind::Ugv => ugvs.push((pid.clone(), q)),
                    RobotKind::Uav => uavs.push((pid.clone(), q)),
                }
            }
            let now_s = epoch.elapsed().as_secs_f64();
            if let Some(a) = coord.publish(now_s, Stamp::UnixNanos(unix_nanos()), &ugvs, &uavs) {
                match encode(&a) {
                    Ok(bytes) => session
                        .put(&assignment_key, bytes)
                        .await
                        .map_err(zerr("publishing"))?,
                    Err(e) => eprintln!("candidate {id}: assignment not encodable: {e}"),
                }
            }
        }
    }
    let _ = token.undeclare().await;
    drop(keep);
    session.close().await.map_err(zerr("closing the session"))?;
    Ok(())
}
