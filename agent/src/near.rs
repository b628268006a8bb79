//! "Which agents are within r of a point?": the `near=x,y,z,r` selector
//! parameter agents answer on their pose queryable, and the client side
//! (`flockmesh-agent near`).
//!
//! Why a query and not a subscription: tools and late joiners want one
//! answer now, not a stream; each agent decides for itself whether it is
//! within range, so no node needs the whole fleet's state.

use std::time::{Duration, Instant};

use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::{decode, Keys, Pose, Stamp};
use serde::Serialize;

use crate::law::Vec3;
pub use crate::runtime::near::{near_parameter, parse_near, NearError, NearQuery};

/// One agent in a `near` answer.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NearAgent {
    /// The agent id.
    pub id: String,
    /// `uav` | `ugv`.
    pub kind: String,
    /// Position (m).
    pub q: [f64; 3],
    /// Distance to the query point (m).
    pub distance_m: f64,
    /// Age of the pose (s), from its wall-clock stamp; `None` for a tick
    /// stamp (lockstep) or a clock ahead of ours.
    pub age_s: Option<f64>,
}

/// Asks every agent of the fleet within `q.r` of `q.point`; answers sorted
/// by distance, then id. Malformed replies are skipped.
pub async fn query_near(
    session: &zenoh::Session,
    keys: &Keys,
    q: &NearQuery,
    timeout: Duration,
) -> anyhow::Result<Vec<NearAgent>> {
    let selector = format!("{}?{}", keys.all_poses(), near_parameter(q));
    let replies = session
        .get(selector)
        .timeout(timeout)
        .await
        .map_err(|e| anyhow::anyhow!("near query: {e}"))?;
    let deadline = Instant::now() + timeout + Duration::from_millis(500);
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as f64)
        .unwrap_or(0.0);
    let mut out = Vec::new();
    while let Ok(Ok(reply)) = tokio::time::timeout_at(deadline.into(), replies.recv_async()).await {
        let Ok(sample) = reply.result() else { continue };
        let Ok(pose) = decode::<Pose>(&sample.payload().to_bytes()) else {
            continue;
        };
        let qv = Vec3::from(pose.q);
        let age_s = match pose.header.stamp {
            Stamp::UnixNanos(n) if (n as f64) <= now_ns => Some((now_ns - n as f64) / 1e9),
            _ => None,
        };
        out.push(NearAgent {
            id: pose.header.sender.as_str().to_owned(),
            kind: match pose.kind {
                flockmesh_schemas::RobotKind::Uav => "uav".into(),
                flockmesh_schemas::RobotKind::Ugv => "ugv".into(),
            },
            q: pose.q,
            distance_m: (qv - q.point).norm(),
            age_s,
        });
    }
    out.sort_by(|a, b| {
        a.distance_m
            .total_cmp(&b.distance_m)
            .then_with(|| a.id.cmp(&b.id))
    });
    Ok(out)
}

/// Opens a session, queries, closes.
pub async fn near(
    zenoh: &ZenohArgs,
    keys: &Keys,
    q: &NearQuery,
    timeout: Duration,
) -> anyhow::Result<Vec<NearAgent>> {
    let session = zenoh.open().await?;
    let result = query_near(&session, keys, q, timeout).await;
    let _ = session.close().await;
    result
}

/// A plain table of the answer.
pub fn render_table(agents: &[NearAgent]) -> String {
    let mut out = format!(
        "{:<20} {:<4} {:>9} {:>9} {:>9} {:>10} {:>8}\n",
        "id", "kind", "x", "y", "z", "distance", "age_s"
    );
    for a in agents {
        let age = a
            .age_s
            .map(|s| format!("{s:.3}"))
            .unwrap_or_else(|| "-".into());
        out.push_str(&format!(
            "{:<20} {:<4} {:>9.3} {:>9.3} {:>9.3} {:>10.3} {:>8}\n",
            a.id, a.kind, a.q[0], a.q[1], a.q[2], a.distance_m, age
        ));
    }
    out
}
