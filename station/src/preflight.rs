//! `takeoff`'s readiness window: a thin Zenoh shell around
//! [`flockmesh_coordinator::mission::flight::readiness`]. Callbacks only
//! copy samples into a channel; one loop owns the rows.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use anyhow::Result;
use flockmesh_coordinator::mission::flight::{self, Readiness, ReadinessRow};
use flockmesh_coordinator::net::zerr;
use flockmesh_schemas::{decode, parse_key, AgentId, Keys, Pose, RobotKind, Telemetry, Topic};
use tokio::sync::mpsc;

enum Seen {
    Telemetry(Box<Telemetry>),
    Kind(String, RobotKind),
}

/// Listens for at most `wait` to the fleet's `alive/*` tokens, telemetry
/// and poses, ending as soon as every expected agent (`ids`, or every
/// alive one) has reported; returns the readiness of the expected agents.
pub async fn check(
    session: &zenoh::Session,
    keys: &Keys,
    ids: &[AgentId],
    wait: Duration,
) -> Result<Readiness> {
    let deadline = tokio::time::Instant::now() + wait;
    let (tx, mut rx) = mpsc::unbounded_channel();
    let t = tx.clone();
    let telemetry = session
        .declare_subscriber(keys.all_telemetry())
        .callback(move |s| {
            if let Ok(m) = decode::<Telemetry>(&s.payload().to_bytes()) {
                let _ = t.send(Seen::Telemetry(Box::new(m)));
            }
        })
        .await
        .map_err(zerr("subscribing to telemetry"))?;
    let poses = session
        .declare_subscriber(keys.all_poses())
        .callback(move |s| {
            if let Ok(m) = decode::<Pose>(&s.payload().to_bytes()) {
                let _ = tx.send(Seen::Kind(m.header.sender.as_str().to_owned(), m.kind));
            }
        })
        .await
        .map_err(zerr("subscribing to poses"))?;

    // Who is there: the liveliness query ends once every router and peer
    // has answered, so after it the alive set is complete.
    let mut alive = BTreeSet::new();
    let replies = session
        .liveliness()
        .get(keys.all_alive())
        .timeout(wait)
        .await
        .map_err(zerr("querying the alive tokens"))?;
    while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline, replies.recv_async()).await {
        if let Ok(sample) = reply.result() {
            if let Ok(p) = parse_key(sample.key_expr().as_str()) {
                if let Topic::Alive { id } = p.topic {
                    alive.insert(id.into_string());
                }
            }
        }
    }

    let mut rows: BTreeMap<String, ReadinessRow> = BTreeMap::new();
    let mut kinds: BTreeMap<String, RobotKind> = BTreeMap::new();
    loop {
        let expected = flight::expected_agents(ids, &alive, &rows);
        if flight::all_reported(&expected, &rows) {
            break;
        }
        let seen = tokio::select! {
            m = rx.recv() => match m { Some(m) => m, None => break },
            _ = tokio::time::sleep_until(deadline) => break,
        };
        match seen {
            Seen::Telemetry(t) => {
                let id = t.header.sender.as_str().to_owned();
                let mut row = ReadinessRow::from_telemetry(&t);
                row.kind = kinds.get(&id).copied();
                rows.insert(id, row);
            }
            Seen::Kind(id, kind) => {
                if let Some(row) = rows.get_mut(&id) {
                    row.kind = Some(kind);
                }
                kinds.insert(id, kind);
            }
        }
    }
    drop(telemetry);
    drop(poses);
    let expected = flight::expected_agents(ids, &alive, &rows);
    Ok(flight::readiness(&expected, &rows))
}
