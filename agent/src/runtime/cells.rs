//! Which pose cells a sharded agent subscribes to (pure; the shell that
//! applies it is `crate::mesh::shard`, whose docs say why a margin ahead
//! of the agent is enough for lockstep).

use std::collections::BTreeSet;

use flockmesh_schemas::Cell;

/// The cells to subscribe to at `q` for cell size `size` and `margin`
/// (m): the 3 × 3 neighbourhood of every cell a point within `margin` (per
/// axis) of `q` is in. With no margin, the neighbourhood of `q`'s cell.
pub fn wanted(q: [f64; 3], size: f64, margin: f64) -> BTreeSet<Cell> {
    let lo = Cell::of([q[0] - margin, q[1] - margin, q[2]], size);
    let hi = Cell::of([q[0] + margin, q[1] + margin, q[2]], size);
    let mut out = BTreeSet::new();
    for x in lo.x.saturating_sub(1)..=hi.x.saturating_add(1) {
        for y in lo.y.saturating_sub(1)..=hi.y.saturating_add(1) {
            out.insert(Cell { x, y });
        }
    }
    out
}

/// How far ahead (m) a lockstep agent's subscriptions must reach: twice
/// the farthest it can move between the tick a subscription is made and
/// the tick whose poses it needs (`neighbour_delay_ticks` + 2 steps at its
/// speed limit), plus 5 cm for measurement noise; a quarter cell without a
/// speed limit.
pub fn lockstep_margin(config: &crate::config::AgentConfig, size: f64) -> f64 {
    let steps = config.neighbour_delay_ticks.saturating_add(2) as f64;
    match config.limits.max_speed {
        Some(v) => 2.0 * steps * v / config.rate_hz + 0.05,
        None => size / 4.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wanted_cells_cover_every_neighbourhood_within_the_margin() {
        let s = 4.0;
        // No margin: the 3 x 3 of the own cell.
        let q = [1.0, 1.0, 1.0];
        let w = wanted(q, s, 0.0);
        assert_eq!(w.len(), 9);
        assert!(Cell::of(q, s).neighbourhood().iter().all(|c| w.contains(c)));
        // Far from every border the margin adds nothing; near one it adds
        // the next row.
        assert_eq!(wanted([2.0, 2.0, 1.0], s, 0.5).len(), 9);
        assert_eq!(wanted([3.8, 2.0, 1.0], s, 0.5).len(), 12);
        assert_eq!(wanted([3.8, 3.8, 1.0], s, 0.5).len(), 16);
        // Property: every point within the margin has its 3 x 3 inside.
        for i in -30..30 {
            for j in -30..30 {
                let q = [f64::from(i) * 0.29, f64::from(j) * 0.31, 1.0];
                let w = wanted(q, s, 0.3);
                for k in 0..8 {
                    let a = f64::from(k) * std::f64::consts::TAU / 8.0;
                    let p = [q[0] + 0.3 * a.cos(), q[1] + 0.3 * a.sin(), 1.0];
                    let n = Cell::of(p, s).neighbourhood();
                    assert!(n.iter().all(|c| w.contains(c)), "{q:?} -> {p:?}");
                }
            }
        }
    }
}
