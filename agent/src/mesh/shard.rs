//! The sharded pose layout: publish under the own grid cell, subscribe to
//! the 3 × 3 cells around it (schemas/README.md, "Sharded pose layout").
//!
//! Why: with one `pose/*` subscription every agent receives every pose, so
//! its load grows with the fleet; the flocking law only needs the
//! neighbours within r. With cells at least r wide, the nine cells around
//! the own one hold every neighbour, and an agent's fan-in depends on the
//! density around it only. [`wanted`] (pure) says which cells to subscribe
//! to at a position; [`Shards`] applies it to a Zenoh
//! session, declaring the new subscribers before undeclaring the old ones
//! so no neighbour is missed across the move.
//!
//! In lockstep a missed pose stalls the tick, so the subscriptions run
//! ahead of the agent: it subscribes to the 3 × 3 cells around every point
//! within a margin of its position ([`wanted`]; the margin covers how far
//! it can move before a subscription made now is sure to be in force).
//! Why that suffices: a subscription declared while the agent computes
//! tick t reaches the router before the agent's command of t does (one
//! link, in order), and the simbridge sends the clock of t + 1 only once
//! it has every command of t; so from t + 1 on every pose is routed to it.
//! The 3 × 3 cells the agent needs at t + 1 lie within the margin of where
//! it was at t. A UGV publishes on the flat key (every agent needs the
//! UGVs: a landing UAV looks for the nearest deck), which a sharded UAV
//! also subscribes to (`pose/*`, one chunk: never a cell key).
//!
//! Before its first tick a lockstep agent does not know where it is, and
//! cells it subscribes to at that tick are not sure to be in force for it;
//! so it starts with every pose (`pose/**`, [`Shards::open_wide`]) and
//! drops that subscription at its second pose, once its cells are in force.
//! A start (or a restart) costs one tick of the flat layout's fan-in.

use std::collections::BTreeMap;

use flockmesh_schemas::{AgentId, Cell, Keys};
use std::sync::Arc;
use tracing::debug;

use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;

use flockmesh_coordinator::net::zerr;
use flockmesh_coordinator::seal::Seal;

use super::{Arrival, Sink};
pub use crate::runtime::cells::{lockstep_margin, wanted};
use crate::runtime::node::{Input, Source};
use crate::transport::bus::{Bus, Callback, Subscription};

/// A sharded UAV's own-cell publisher and its neighbourhood's subscriptions.
pub(super) struct Shards {
    bus: Arc<Bus>,
    keys: Keys,
    id: AgentId,
    size: f64,
    congestion: CongestionControl,
    /// How far ahead of the agent the subscriptions reach (m; lockstep).
    margin: f64,
    /// The corner cells of the subscribed range, to skip the set
    /// arithmetic while the range stays the same.
    range: Option<(Cell, Cell)>,
    tx: Sink,
    /// The run's seal: attached to every pose, and required of every pose
    /// received when `check_seal` (lockstep, as on the flat key).
    seal: Option<Seal>,
    check_seal: bool,
    own: Option<(Cell, Publisher<'static>)>,
    subs: BTreeMap<Cell, Subscription>,
    /// Lockstep, until the cells are in force: every pose.
    wide: Option<Subscription>,
    /// Poses published so far.
    published: u64,
    /// Cell changes so far.
    pub(super) moves: u64,
}

impl Shards {
    /// Shards of cell size `size` for UAV agent `id`: it publishes under
    /// its own cell and subscribes to the cells around it (a UGV publishes
    /// on the flat key and needs no shards).
    pub(super) fn new(
        bus: Arc<Bus>,
        keys: Keys,
        id: AgentId,
        size: f64,
        congestion: CongestionControl,
        tx: Sink,
    ) -> Self {
        Self {
            bus,
            keys,
            id,
            size,
            congestion,
            margin: 0.0,
            range: None,
            tx,
            seal: None,
            check_seal: false,
            own: None,
            subs: BTreeMap::new(),
            wide: None,
            published: 0,
            moves: 0,
        }
    }

    /// Attaches `seal` to the poses; with `check`, drops a received pose
    /// without it (counted by the node).
    pub(super) fn with_seal(mut self, seal: Option<Seal>, check: bool) -> Self {
        self.seal = seal;
        self.check_seal = check;
        self
    }

    /// Subscriptions that run `margin` metres ahead of the agent (lockstep).
    pub(super) fn with_margin(mut self, margin: f64) -> Self {
        self.margin = margin.max(0.0);
        self
    }

    /// Publishes `bytes` (the pose at `q`) under the cell of `q`, moving
    /// the publisher and the subscriptions first if the cell changed.
    pub(super) async fn publish(&mut self, q: [f64; 3], bytes: Vec<u8>) -> anyhow::Result<()> {
        let cell = Cell::of(q, self.size);
        let old = self.own.as_ref().map(|(c, _)| *c);
        self.follow_to(q).await?;
        self.published += 1;
        if self.published >= 2 {
            self.wide = None;
        }
        if old != Some(cell) {
            self.enter(old, cell).await?;
        }
        if let Some((_, p)) = &self.own {
            p.put(bytes)
                .attachment(self.seal.as_ref().map(|s| s.as_bytes().to_vec()))
                .await
                .map_err(zerr("publishing the pose"))?;
        }
        Ok(())
    }

    async fn enter(&mut self, old: Option<Cell>, cell: Cell) -> anyhow::Result<()> {
        if old.is_some() {
            self.moves += 1;
        }
        debug!(?old, ?cell, "pose cell changed");
        let publisher = self
            .bus
            .session()
            .declare_publisher(self.keys.cell_pose(cell, &self.id))
            .congestion_control(self.congestion)
            .await
            .map_err(zerr("declaring the pose publisher"))?;
        if let Some((_, p)) = self.own.replace((cell, publisher)) {
            let _ = p.undeclare().await;
        }
        Ok(())
    }

    /// Subscribes to every pose until the cells are in force (lockstep).
    pub(super) async fn open_wide(&mut self) -> anyhow::Result<()> {
        let key = self.keys.all_poses();
        let sub = self.subscribe(key).await?;
        self.wide = Some(sub);
        Ok(())
    }

    /// A registration handing `key`'s poses to the node (sealed as set).
    async fn subscribe(&self, key: String) -> anyhow::Result<Subscription> {
        let tx = self.tx.clone();
        let seal = self.seal.clone().filter(|_| self.check_seal);
        let callback: Callback = Arc::new(move |sample: &zenoh::sample::Sample| {
            let key = sample.key_expr().as_str().to_owned();
            let attachment = sample.attachment().map(|a| a.to_bytes());
            let input = match &seal {
                Some(s) if !s.opens(attachment.as_deref()) => Input::Unsealed { key },
                _ => Input::Sample {
                    source: Source::Pose,
                    key,
                    bytes: sample.payload().to_bytes().into_owned(),
                },
            };
            tx.send(Arrival::Input(input));
        });
        self.bus.subscribe(key, callback).await
    }

    /// Moves the subscriptions to [`wanted`] at `q`: the new ones are
    /// declared before the old ones go.
    async fn follow_to(&mut self, q: [f64; 3]) -> anyhow::Result<()> {
        let m = self.margin;
        let corners = (
            Cell::of([q[0] - m, q[1] - m, q[2]], self.size),
            Cell::of([q[0] + m, q[1] + m, q[2]], self.size),
        );
        if self.range == Some(corners) {
            return Ok(());
        }
        self.range = Some(corners);
        let want = wanted(q, self.size, m);
        let add: Vec<Cell> = want
            .iter()
            .filter(|c| !self.subs.contains_key(c))
            .copied()
            .collect();
        let drop: Vec<Cell> = self
            .subs
            .keys()
            .filter(|c| !want.contains(c))
            .copied()
            .collect();
        for c in add {
            let sub = self.subscribe(self.keys.cell_poses(c)).await?;
            self.subs.insert(c, sub);
        }
        for c in drop {
            self.subs.remove(&c);
        }
        Ok(())
    }

    /// Undeclares everything.
    pub(super) async fn close(self) {
        if let Some((_, p)) = self.own {
            let _ = p.undeclare().await;
        }
        drop(self.subs);
        drop(self.wide);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_within_the_cell_size_is_in_the_neighbourhood() {
        // Property over a grid of points and offsets: |offset| <= s.
        let s = 3.5;
        for i in -20..20 {
            for j in -20..20 {
                let q = [f64::from(i) * 0.37, f64::from(j) * 0.41, 1.0];
                let n = Cell::of(q, s).neighbourhood();
                for k in 0..16 {
                    let a = f64::from(k) * std::f64::consts::TAU / 16.0;
                    let p = [q[0] + s * a.cos(), q[1] + s * a.sin(), 1.0];
                    assert!(n.contains(&Cell::of(p, s)), "{q:?} -> {p:?}");
                }
            }
        }
    }
}
