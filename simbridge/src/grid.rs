//! A uniform spatial hash grid for neighbour queries.
//!
//! Why: every tick, every agent needs the agents within its interaction range
//! `r` (the law keeps `‖q_j − q_i‖ < r`), and the simulator needs them for
//! every agent. Checking all pairs costs O(N²) per tick; bucketing the points
//! into cubic cells of side `cell_size ≥ r` means a query only looks at the
//! 3×3×3 block of cells around the point, so a tick costs O(N·k) for `k`
//! points per neighbourhood. Cells are 3D because some fleets fly at several
//! altitudes.
//!
//! Guarantees:
//! - **Exact**: the result is exactly `{ j : (points[j] − p).norm() < r }`,
//!   the same floating-point test a brute-force loop does. The searched cell
//!   block is widened by a few ulps so rounding can never drop a neighbour
//!   that the brute-force test would keep, and a radius larger than the cell
//!   size simply searches more cells (still exact, just slower).
//! - **Deterministic**: indices come back ascending, whatever the hash order.
//! - **Robust**: a cell size that is not finite and positive falls back to a
//!   single cell (brute force, still exact); points with a non-finite
//!   coordinate are never anybody's neighbour (their distance is NaN or
//!   infinite, so the brute-force test rejects them too).
//!
//! The grid stores only indices: queries take the same `points` slice the
//! grid was built from.

use std::collections::HashMap;

/// World-frame 3-vector (same alias as [`crate::model::Vec3`]).
pub type Vec3 = nalgebra::Vector3<f64>;

type CellKey = [i64; 3];

/// A uniform hash grid over a set of points (see module docs).
#[derive(Clone, Debug)]
pub struct SpatialGrid {
    /// Cell side (m); `f64::INFINITY` in single-cell mode.
    cell_size: f64,
    /// Point indices grouped by cell (ascending within a cell).
    order: Vec<usize>,
    /// Cell → range into `order`.
    cells: HashMap<CellKey, (usize, usize)>,
    /// Number of points the grid was built from (finite or not).
    len: usize,
}

impl SpatialGrid {
    /// Buckets `points` into cubic cells of side `cell_size`. Choose
    /// `cell_size ≥ r` for the radius you will query (any positive value is
    /// correct; `≈ r` is fastest). A cell size that is not finite and positive
    /// gives a single cell (brute force).
    pub fn build(cell_size: f64, points: &[Vec3]) -> Self {
        let cell_size = if cell_size.is_finite() && cell_size > 0.0 {
            cell_size
        } else {
            f64::INFINITY
        };
        let mut keyed: Vec<(CellKey, usize)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.iter().all(|c| c.is_finite()))
            .map(|(i, p)| (cell_key(cell_size, p), i))
            .collect();
        keyed.sort_unstable();
        let mut cells = HashMap::new();
        let mut order = Vec::with_capacity(keyed.len());
        let mut start = 0;
        for (n, (key, index)) in keyed.iter().enumerate() {
            order.push(*index);
            let last_of_cell = keyed.get(n + 1).is_none_or(|(next, _)| next != key);
            if last_of_cell {
                cells.insert(*key, (start, n + 1));
                start = n + 1;
            }
        }
        Self {
            cell_size,
            order,
            cells,
            len: points.len(),
        }
    }

    /// Indices `j != i` with `‖points[j] − points[i]‖ < r`, ascending.
    /// `points` must be the slice the grid was built from. An `i` out of range,
    /// a non-finite `points[i]` or `r ≤ 0` (or NaN) gives an empty list.
    pub fn neighbours_within(&self, points: &[Vec3], i: usize, r: f64) -> Vec<usize> {
        let Some(p) = points.get(i) else {
            return Vec::new();
        };
        let mut found = self.query(points, *p, r);
        found.retain(|&j| j != i);
        found
    }

    /// Indices `j` with `‖points[j] − point‖ < r`, ascending. `points` must be
    /// the slice the grid was built from. A non-finite `point` or `r ≤ 0` (or
    /// NaN) gives an empty list; `r = ∞` gives every finite point.
    pub fn query(&self, points: &[Vec3], point: Vec3, r: f64) -> Vec<usize> {
        debug_assert_eq!(
            points.len(),
            self.len,
            "SpatialGrid queried with a different point set than it was built from"
        );
        let mut found = Vec::new();
        if r.is_nan() || r <= 0.0 || !point.iter().all(|c| c.is_finite()) {
            return found;
        }
        let mut accept = |j: usize| {
            if let Some(q) = points.get(j) {
                if (q - point).norm() < r {
                    found.push(j);
                }
            }
        };
        let (lo, hi) = self.key_range(&point, r);
        let block: f64 = (0..3)
            .map(|a| (hi[a] as f64 - lo[a] as f64) + 1.0)
            .product();
        if block > self.cells.len() as f64 {
            // Radius much larger than the cells: scanning the occupied cells
            // is cheaper than enumerating the block.
            for (key, &(s, e)) in &self.cells {
                if (0..3).all(|a| lo[a] <= key[a] && key[a] <= hi[a]) {
                    self.order[s..e].iter().for_each(|&j| accept(j));
                }
            }
        } else {
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        if let Some(&(s, e)) = self.cells.get(&[x, y, z]) {
                            self.order[s..e].iter().for_each(|&j| accept(j));
                        }
                    }
                }
            }
        }
        found.sort_unstable();
        found
    }

    /// Every point's neighbours within `r` (`neighbours_within` for each
    /// index, in index order).
    pub fn all_neighbours(&self, points: &[Vec3], r: f64) -> Vec<Vec<usize>> {
        (0..points.len())
            .map(|i| self.neighbours_within(points, i, r))
            .collect()
    }

    /// The cell side in use (`∞` in single-cell mode).
    pub fn cell_size(&self) -> f64 {
        self.cell_size
    }

    /// Number of occupied cells.
    pub fn cell_count(&self) -> usize {
        self.cells.len()
    }

    /// Number of points the grid was built from.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the grid was built from no points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Inclusive cell-key range covering the ball of radius `r` around `p`,
    /// widened so floating-point rounding cannot exclude a point the exact
    /// test accepts: the test `‖q − p‖ < r` implies `|q_a − p_a| < r(1 + 3ε)`
    /// per axis, and `p_a ± r` itself rounds by at most `ε(|p_a| + r)`; a
    /// slack of `8ε(|p_a| + r)` covers both. Division and `floor` are
    /// monotone, so the key of every accepted point lies in the range.
    fn key_range(&self, p: &Vec3, r: f64) -> (CellKey, CellKey) {
        let mut lo = [0; 3];
        let mut hi = [0; 3];
        for a in 0..3 {
            let slack = 8.0 * f64::EPSILON * (p[a].abs() + r) + f64::MIN_POSITIVE;
            lo[a] = axis_key(self.cell_size, p[a] - r - slack);
            hi[a] = axis_key(self.cell_size, p[a] + r + slack);
        }
        (lo, hi)
    }
}

/// Cell index along one axis; saturates for huge coordinates (still correct:
/// saturation is monotone), 0 in single-cell mode.
fn axis_key(cell_size: f64, x: f64) -> i64 {
    if cell_size.is_infinite() {
        0
    } else {
        // `as` saturates and maps NaN to 0; inputs here are finite or ±∞.
        (x / cell_size).floor() as i64
    }
}

fn cell_key(cell_size: f64, p: &Vec3) -> CellKey {
    [
        axis_key(cell_size, p.x),
        axis_key(cell_size, p.y),
        axis_key(cell_size, p.z),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(points: &[Vec3], i: usize, r: f64) -> Vec<usize> {
        (0..points.len())
            .filter(|&j| j != i && (points[j] - points[i]).norm() < r)
            .collect()
    }

    fn brute_query(points: &[Vec3], p: Vec3, r: f64) -> Vec<usize> {
        (0..points.len())
            .filter(|&j| (points[j] - p).norm() < r)
            .collect()
    }

    /// Coordinates that hit cell boundaries exactly (multiples of half a cell),
    /// negatives, and arbitrary values.
    fn coord(cell: f64) -> impl Strategy<Value = f64> {
        prop_oneof![
            (-6i32..6).prop_map(move |k| k as f64 * cell),
            (-12i32..12).prop_map(move |k| k as f64 * cell * 0.5),
            -5.0..5.0f64,
        ]
    }

    fn cloud() -> impl Strategy<Value = (f64, Vec<Vec3>, f64)> {
        (0.1..2.0f64).prop_flat_map(|cell| {
            let point =
                (coord(cell), coord(cell), coord(cell)).prop_map(|(x, y, z)| Vec3::new(x, y, z));
            let radius = prop_oneof![
                Just(cell),
                Just(cell * 0.5),
                Just(cell * std::f64::consts::SQRT_2),
                0.0..(2.5 * cell),
            ];
            (Just(cell), prop::collection::vec(point, 0..60), radius)
        })
    }

    proptest! {
        #[test]
        fn neighbours_within_equals_brute_force((cell, points, r) in cloud()) {
            let grid = SpatialGrid::build(cell, &points);
            for i in 0..points.len() {
                prop_assert_eq!(grid.neighbours_within(&points, i, r), brute(&points, i, r));
            }
        }

        #[test]
        fn query_equals_brute_force(
            (cell, points, r) in cloud(),
            px in -6.0..6.0f64, py in -6.0..6.0f64, pz in -6.0..6.0f64,
        ) {
            let grid = SpatialGrid::build(cell, &points);
            let p = Vec3::new(px, py, pz);
            prop_assert_eq!(grid.query(&points, p, r), brute_query(&points, p, r));
        }

        #[test]
        fn radius_much_larger_than_cells_is_still_exact(
            (cell, points, _) in cloud(), r in 5.0..50.0f64,
        ) {
            let grid = SpatialGrid::build(cell * 0.05, &points);
            for i in 0..points.len() {
                prop_assert_eq!(grid.neighbours_within(&points, i, r), brute(&points, i, r));
            }
        }
    }

    #[test]
    fn hand_worked_example() {
        let points = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.5, 0.0, 0.0),  // exactly d = 0.5 from 0
            Vec3::new(0.0, 0.49, 0.0), // 0.49 from 0
            Vec3::new(-0.3, 0.0, 0.4), // 0.5 from 0 (3-4-5), in a negative cell
            Vec3::new(10.0, 0.0, 0.0), // far away
            Vec3::new(0.0, 0.0, -0.2), // below, z matters
        ];
        let grid = SpatialGrid::build(0.5, &points);
        assert_eq!(grid.neighbours_within(&points, 0, 0.5), vec![2, 5]); // strict <
        assert_eq!(
            grid.neighbours_within(&points, 0, 0.500_001),
            vec![1, 2, 3, 5]
        );
        assert_eq!(grid.neighbours_within(&points, 4, 1.0), Vec::<usize>::new());
        assert_eq!(grid.query(&points, Vec3::new(9.9, 0.0, 0.0), 0.2), vec![4]);
        assert_eq!(grid.all_neighbours(&points, 0.3)[0], vec![5]);
        assert_eq!(grid.len(), 6);
    }

    #[test]
    fn degenerate_inputs() {
        let points = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(f64::NAN, 0.0, 0.0),
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::new(f64::INFINITY, 0.0, 0.0),
            Vec3::new(0.1, 0.0, 0.0), // duplicate: distance 0 is < r
        ];
        for cell in [0.5, 0.0, -1.0, f64::NAN, f64::INFINITY] {
            let grid = SpatialGrid::build(cell, &points);
            assert_eq!(
                grid.neighbours_within(&points, 0, 1.0),
                vec![2, 4],
                "cell {cell}"
            );
            assert_eq!(
                grid.neighbours_within(&points, 2, 1.0),
                vec![0, 4],
                "cell {cell}"
            );
            assert_eq!(grid.neighbours_within(&points, 1, 1.0), Vec::<usize>::new());
            assert_eq!(
                grid.neighbours_within(&points, 3, f64::INFINITY),
                Vec::<usize>::new()
            );
            assert_eq!(
                grid.neighbours_within(&points, 0, f64::INFINITY),
                vec![2, 4]
            );
            assert_eq!(grid.neighbours_within(&points, 0, 0.0), Vec::<usize>::new());
            assert_eq!(
                grid.neighbours_within(&points, 0, f64::NAN),
                Vec::<usize>::new()
            );
            assert_eq!(
                grid.neighbours_within(&points, 99, 1.0),
                Vec::<usize>::new()
            );
            for i in 0..points.len() {
                assert_eq!(
                    grid.neighbours_within(&points, i, 1.0),
                    brute(&points, i, 1.0)
                );
            }
        }
        assert_eq!(SpatialGrid::build(0.0, &points).cell_size(), f64::INFINITY);
        assert!(SpatialGrid::build(1.0, &[]).is_empty());
    }

    #[test]
    fn huge_coordinates_saturate_but_stay_exact() {
        let points = [
            Vec3::new(1e300, 0.0, 0.0),
            Vec3::new(1e300, 0.5, 0.0),
            Vec3::new(-1e300, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
        ];
        let grid = SpatialGrid::build(1.0, &points);
        for i in 0..points.len() {
            assert_eq!(
                grid.neighbours_within(&points, i, 1.0),
                brute(&points, i, 1.0)
            );
        }
        assert_eq!(grid.neighbours_within(&points, 0, 1.0), vec![1]);
    }

    #[test]
    fn cells_bucket_points() {
        let points = [
            Vec3::new(0.1, 0.1, 0.1),
            Vec3::new(0.9, 0.9, 0.9),
            Vec3::new(-0.1, 0.1, 0.1),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        // Cells [0,1)³ holds 0 and 1; (-1,0,0) holds 2; (1,0,0) holds 3.
        assert_eq!(SpatialGrid::build(1.0, &points).cell_count(), 3);
    }
}
