//! A (re)starting agent's late-joiner fetch: the goal, the obstacles, the
//! flight orders and (a UGV) the assignment others hold.

use std::time::Duration;

use super::driver::RobotDriver;
use super::Shell;
use crate::config::Timing;
use crate::runtime::node::{Node, Output, Source};

/// `get`s `goal` and `obstacles` (and, for a UGV, `coord/assignment`) and
/// hands every reply to the node, which keeps the newest.
pub(super) async fn fetch_latest<D: RobotDriver>(
    session: &zenoh::Session,
    shell: &Shell<D>,
    node: &mut Node,
) {
    // A get ends as soon as every queryable has answered; the timeout only
    // bounds a missing answer. In lockstep what a (re)started agent knows
    // must not depend on how busy the machine is, so it waits as long as
    // a tick may.
    let timeout = match node.config().timing {
        Timing::Realtime => Duration::from_secs(1),
        Timing::Lockstep => shell.lockstep_timeout.max(Duration::from_secs(1)),
    };
    let keys = &shell.keys;
    let mut gets = vec![
        (Source::Goal, keys.goal()),
        (Source::Obstacles, keys.obstacles()),
        (Source::Flight, keys.flight()),
    ];
    // A UGV (re)starting mid-mission learns the current term and clusters
    // from the UGVs that follow them, before it could elect itself with a
    // term the fleet has already passed.
    if node.coordinates() {
        gets.push((Source::Assignment, keys.assignment()));
    }
    for (source, key) in gets {
        let replies = match session.get(key.clone()).timeout(timeout).await {
            Ok(r) => r,
            Err(e) => {
                tracing::debug!(%e, key, "get failed");
                continue;
            }
        };
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let bytes = sample.payload().to_bytes();
            let outs = node.fetched(source, sample.key_expr().as_str(), &bytes, shell.now());
            for out in outs {
                if let Output::Event(e) = out {
                    shell.log(&e);
                }
            }
        }
    }
}
