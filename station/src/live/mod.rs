//! The live fleet over Zenoh: what the mission station hears of a flying
//! fleet, held per agent and turned into the simulation's frames.
//!
//! Why a module of its own: `record` writes these frames into a run
//! folder, and a live view draws the same frames as they come; both must
//! read the mesh the same way, so the reading is here once. It is split
//! as the rest of Flockmesh is: [`fleet`] is the pure core (samples in,
//! [`TickRecord`](flockmesh_simbridge::record::TickRecord)s and events
//! out, no clock, no socket; its tests need no Zenoh), and [`listen`] is
//! the thin shell: subscriptions whose callbacks only decode a sample and
//! push it into a channel, never blocking; the caller's loop owns the
//! [`LiveFleet`] and decides when a frame is taken.
//!
//! What is heard: `pose/**` (either pose layout), `telemetry/*`, the
//! `alive/*` liveliness tokens (with their history, so the agents already
//! up are known at once), `coord/assignment` and `goal`; and, at start,
//! a `get` of `goal` and of `coord/assignment`, which the agents answer
//! with the goal they hold and the assignment each UGV follows (both were
//! published before this process joined). A sample that does not decode
//! (`flockmesh_schemas::decode` validates every field) is handed in as
//! [`Heard::Malformed`] and counted, never used.

pub mod fleet;

use std::time::Duration;

use anyhow::Result;
use flockmesh_coordinator::net::zerr;
use flockmesh_schemas::{decode, parse_key, Assignment, Goal, Keys, Pose, Telemetry, Topic};
use tokio::sync::mpsc;
use zenoh::sample::{Sample, SampleKind};

pub use fleet::{Heard, LiveFleet};

/// How long the start-up `get`s wait for the agents' replies.
const GET_TIMEOUT: Duration = Duration::from_secs(1);

/// The subscriptions of [`listen`]: dropping it undeclares them.
pub struct Listening {
    _keep: Vec<Box<dyn std::any::Any + Send>>,
}

impl std::fmt::Debug for Listening {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Listening")
            .field("subscriptions", &self._keep.len())
            .finish()
    }
}

/// The id a sample's key names, for a topic with one.
fn key_id(sample: &Sample) -> Option<String> {
    let parsed = parse_key(sample.key_expr().as_str()).ok()?;
    match parsed.topic {
        Topic::Pose { id }
        | Topic::CellPose { id, .. }
        | Topic::Telemetry { id }
        | Topic::Alive { id } => Some(id.into_string()),
        _ => None,
    }
}

/// What a sample of `topic` says: `wrap` of its payload, or that it is
/// malformed (claiming `id`).
fn heard<M: flockmesh_schemas::Message>(
    sample: &Sample,
    topic: &'static str,
    id: Option<&String>,
    wrap: impl FnOnce(M) -> Heard,
) -> Heard {
    match decode::<M>(&sample.payload().to_bytes()) {
        Ok(m) => wrap(m),
        Err(e) => {
            tracing::debug!(key = %sample.key_expr(), "dropping a malformed {topic} sample: {e}");
            Heard::Malformed {
                topic,
                sender: id.cloned(),
            }
        }
    }
}

/// Subscribes `session` to the fleet of `keys` and starts the start-up
/// `get`s; everything heard lands in the returned channel.
pub async fn listen(
    session: &zenoh::Session,
    keys: &Keys,
) -> Result<(mpsc::UnboundedReceiver<Heard>, Listening)> {
    let (tx, rx) = mpsc::unbounded_channel();
    let mut keep: Vec<Box<dyn std::any::Any + Send>> = Vec::new();

    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.all_poses())
            .callback(move |s| {
                let id = key_id(&s);
                let said = match &id {
                    None => Heard::Malformed {
                        topic: "pose",
                        sender: None,
                    },
                    Some(id) => heard(&s, "pose", Some(id), |pose: Pose| Heard::Pose {
                        id: id.clone(),
                        pose,
                    }),
                };
                let _ = t.send(said);
            })
            .await
            .map_err(zerr("subscribing to the poses"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.all_telemetry())
            .callback(move |s| {
                let id = key_id(&s);
                let said = match &id {
                    None => Heard::Malformed {
                        topic: "telemetry",
                        sender: None,
                    },
                    Some(id) => heard(&s, "telemetry", Some(id), |tel: Telemetry| {
                        Heard::Telemetry {
                            id: id.clone(),
                            telemetry: Box::new(tel),
                        }
                    }),
                };
                let _ = t.send(said);
            })
            .await
            .map_err(zerr("subscribing to the telemetry"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .liveliness()
            .declare_subscriber(keys.all_alive())
            .history(true)
            .callback(move |s| {
                if let Some(id) = key_id(&s) {
                    let up = s.kind() == SampleKind::Put;
                    let _ = t.send(Heard::Alive { id, up });
                }
            })
            .await
            .map_err(zerr("subscribing to the alive tokens"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.assignment())
            .callback(move |s| {
                let _ = t.send(heard(&s, "assignment", None, |a: Assignment| {
                    Heard::Assignment(Box::new(a))
                }));
            })
            .await
            .map_err(zerr("subscribing to the assignments"))?,
    ));
    let t = tx.clone();
    keep.push(Box::new(
        session
            .declare_subscriber(keys.goal())
            .callback(move |s| {
                let _ = t.send(heard(&s, "goal", None, |g: Goal| Heard::Goal(Box::new(g))));
            })
            .await
            .map_err(zerr("subscribing to the goal"))?,
    ));

    // What was published before this process joined: the agents keep it
    // and answer. The replies come through callbacks too.
    let t = tx.clone();
    session
        .get(keys.goal())
        .timeout(GET_TIMEOUT)
        .callback(move |reply| {
            if let Ok(s) = reply.result() {
                let _ = t.send(heard(s, "goal", None, |g: Goal| {
                    Heard::FetchedGoal(Box::new(g))
                }));
            }
        })
        .await
        .map_err(zerr("asking for the goal"))?;
    let t = tx;
    session
        .get(keys.assignment())
        .timeout(GET_TIMEOUT)
        .callback(move |reply| {
            if let Ok(s) = reply.result() {
                let _ = t.send(heard(s, "assignment", None, |a: Assignment| {
                    Heard::Assignment(Box::new(a))
                }));
            }
        })
        .await
        .map_err(zerr("asking for the assignment"))?;
    Ok((rx, Listening { _keep: keep }))
}
