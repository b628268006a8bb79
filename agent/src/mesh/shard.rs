//! The sharded pose layout: publish under the own grid cell, subscribe to
//! the 3 × 3 cells around it (schemas/README.md, "Sharded pose layout").
//!
//! Why: with one `pose/*` subscription every agent receives every pose, so
//! its load grows with the fleet; the flocking law only needs the
//! neighbours within r. With cells at least r wide, the nine cells around
//! the own one hold every neighbour, and an agent's fan-in depends on the
//! density around it only. [`plan`] (pure) says which subscriptions to add
//! and drop when the agent changes cell; [`Shards`] applies it to a Zenoh
//! session, declaring the new subscribers before undeclaring the old ones
//! so no neighbour is missed across the move.

use std::collections::BTreeMap;

use flockmesh_schemas::{AgentId, Cell, Keys};
use tracing::debug;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;

use flockmesh_coordinator::net::zerr;

use super::{Arrival, Sink};
use crate::runtime::node::{Input, Source};

/// Cells to subscribe to and to drop when the own cell goes from `old` to
/// `new` (both sorted).
pub fn plan(old: Option<Cell>, new: Cell) -> (Vec<Cell>, Vec<Cell>) {
    let want: std::collections::BTreeSet<Cell> = new.neighbourhood().into_iter().collect();
    let had: std::collections::BTreeSet<Cell> = old
        .map(|c| c.neighbourhood().into_iter().collect())
        .unwrap_or_default();
    (
        want.difference(&had).copied().collect(),
        had.difference(&want).copied().collect(),
    )
}

/// The own cell's publisher and, for a UAV, the neighbourhood's subscribers.
pub(super) struct Shards {
    session: zenoh::Session,
    keys: Keys,
    id: AgentId,
    size: f64,
    congestion: CongestionControl,
    /// Subscribe to the neighbourhood (UAVs); a UGV subscribes to every pose.
    follow: bool,
    tx: Sink,
    own: Option<(Cell, Publisher<'static>)>,
    subs: BTreeMap<Cell, Subscriber<()>>,
    /// Cell changes so far.
    pub(super) moves: u64,
}

impl Shards {
    /// Shards of cell size `size` for agent `id`; `follow`: subscribe to
    /// the cells around the own one.
    pub(super) fn new(
        session: zenoh::Session,
        keys: Keys,
        id: AgentId,
        size: f64,
        congestion: CongestionControl,
        follow: bool,
        tx: Sink,
    ) -> Self {
        Self {
            session,
            keys,
            id,
            size,
            congestion,
            follow,
            tx,
            own: None,
            subs: BTreeMap::new(),
            moves: 0,
        }
    }

    /// Publishes `bytes` (the pose at `q`) under the cell of `q`, moving
    /// the publisher and the subscriptions first if the cell changed.
    pub(super) async fn publish(&mut self, q: [f64; 3], bytes: Vec<u8>) -> anyhow::Result<()> {
        let cell = Cell::of(q, self.size);
        let old = self.own.as_ref().map(|(c, _)| *c);
        if old != Some(cell) {
            self.enter(old, cell).await?;
        }
        if let Some((_, p)) = &self.own {
            p.put(bytes).await.map_err(zerr("publishing the pose"))?;
        }
        Ok(())
    }

    async fn enter(&mut self, old: Option<Cell>, cell: Cell) -> anyhow::Result<()> {
        if old.is_some() {
            self.moves += 1;
        }
        debug!(?old, ?cell, "pose cell changed");
        let publisher = self
            .session
            .declare_publisher(self.keys.cell_pose(cell, &self.id))
            .congestion_control(self.congestion)
            .await
            .map_err(zerr("declaring the pose publisher"))?;
        if let Some((_, p)) = self.own.replace((cell, publisher)) {
            let _ = p.undeclare().await;
        }
        if !self.follow {
            return Ok(());
        }
        let (add, drop) = plan(old, cell);
        for c in add {
            let key = self.keys.cell_poses(c);
            let tx = self.tx.clone();
            let sub = self
                .session
                .declare_subscriber(key.clone())
                .callback(move |sample: zenoh::sample::Sample| {
                    tx.send(Arrival::Input(Input::Sample {
                        source: Source::Pose,
                        key: sample.key_expr().as_str().to_owned(),
                        bytes: sample.payload().to_bytes().into_owned(),
                    }));
                })
                .await
                .map_err(|e| anyhow::anyhow!("subscribing to {key}: {e}"))?;
            self.subs.insert(c, sub);
        }
        for c in drop {
            if let Some(s) = self.subs.remove(&c) {
                let _ = s.undeclare().await;
            }
        }
        Ok(())
    }

    /// Undeclares everything.
    pub(super) async fn close(self) {
        if let Some((_, p)) = self.own {
            let _ = p.undeclare().await;
        }
        for (_, s) in self.subs {
            let _ = s.undeclare().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_cell_subscribes_its_neighbourhood() {
        let c = Cell { x: 0, y: 0 };
        let (add, drop) = plan(None, c);
        assert_eq!(add.len(), 9);
        assert!(drop.is_empty());
    }

    #[test]
    fn a_move_swaps_one_row_and_a_diagonal_move_five_cells() {
        let (add, drop) = plan(Some(Cell { x: 0, y: 0 }), Cell { x: 1, y: 0 });
        assert_eq!(
            add,
            vec![
                Cell { x: 2, y: -1 },
                Cell { x: 2, y: 0 },
                Cell { x: 2, y: 1 }
            ]
        );
        assert_eq!(
            drop,
            vec![
                Cell { x: -1, y: -1 },
                Cell { x: -1, y: 0 },
                Cell { x: -1, y: 1 }
            ]
        );
        let (add, drop) = plan(Some(Cell { x: 0, y: 0 }), Cell { x: 1, y: 1 });
        assert_eq!((add.len(), drop.len()), (5, 5));
        let (add, drop) = plan(Some(Cell { x: 0, y: 0 }), Cell { x: 0, y: 0 });
        assert!(add.is_empty() && drop.is_empty());
    }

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
