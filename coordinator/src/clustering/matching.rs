//! Which UGV follows which cluster.
//!
//! The thesis (eq. 3.48) lets each UGV take the cluster nearest to it, which
//! can hand one cluster to two UGVs and leave another cluster with none. The
//! stable rule instead solves the assignment problem: the bijection
//! UGV → cluster of least total distance (Kuhn–Munkres, from the
//! `pathfinding` crate).
//!
//! Cost of UGV `n` following cluster `p`: the distance from the UGV to the
//! cluster's centroid, or 0 for an empty cluster (its centre is the UGV's
//! own position, so the UGV holds still).

use pathfinding::prelude::{kuhn_munkres_min, Matrix};

use super::Vec3;

/// The resolution of the integer weights handed to Kuhn–Munkres, which
/// works on exact integers: distances are rounded to micrometres. Two
/// matchings whose totals differ by less than about `k` µm may be taken as
/// equal; the reported energies are always recomputed in `f64`.
pub const MATCHING_RESOLUTION_M: f64 = 1e-6;

fn cost(ugv: &Vec3, centre: Option<&Vec3>) -> f64 {
    centre.map_or(0.0, |c| (c - ugv).norm())
}

/// Thesis eq. 3.48: each UGV independently takes the non-empty cluster
/// whose centroid is nearest (ties: lowest cluster index). When every
/// cluster is empty (no UAVs), UGV `n` takes cluster `n`, which is empty.
pub(crate) fn per_ugv_minimum(ugvs: &[Vec3], centres: &[Option<Vec3>]) -> Vec<usize> {
    ugvs.iter()
        .enumerate()
        .map(|(n, q)| {
            let mut best = None;
            let mut best_d = f64::INFINITY;
            for (p, c) in centres.iter().enumerate() {
                if let Some(c) = c {
                    let d = (c - q).norm();
                    if d < best_d {
                        best = Some(p);
                        best_d = d;
                    }
                }
            }
            best.unwrap_or(n)
        })
        .collect()
}

/// The bijection UGV → cluster minimising the total distance, with
/// distances rounded to [`MATCHING_RESOLUTION_M`]. `centres.len()` must
/// equal `ugvs.len()` (the caller always has `k = N_ugv`); otherwise, and
/// for no UGVs, the identity over the shorter list is returned.
///
/// The [`Clusterer`](super::Clusterer) bounds coordinates to
/// [`MAX_ABS_COORDINATE_M`](super::MAX_ABS_COORDINATE_M), so a distance is
/// at most ~3.5·10¹² µm and a total over a million UGVs still fits an `i64`.
pub(crate) fn optimal_bijection(ugvs: &[Vec3], centres: &[Option<Vec3>]) -> Vec<usize> {
    let k = ugvs.len();
    if k == 0 || centres.len() != k {
        return (0..k.min(centres.len())).collect();
    }
    let weights = Matrix::from_fn(k, k, |(n, p)| {
        // In range by the coordinate bound above; `as` saturates anyway.
        (cost(&ugvs[n], centres[p].as_ref()) / MATCHING_RESOLUTION_M).round() as i64
    });
    let (_total, assignment) = kuhn_munkres_min(&weights);
    assignment
}

/// Total distance of a UGV → cluster assignment, in `f64`, summed in UGV order.
#[cfg(test)]
fn total_cost(ugvs: &[Vec3], centres: &[Option<Vec3>], owner: &[usize]) -> f64 {
    ugvs.iter()
        .zip(owner)
        .map(|(q, &p)| cost(q, centres[p].as_ref()))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn v(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    fn permutations(k: usize) -> Vec<Vec<usize>> {
        if k == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(k - 1) {
            for pos in 0..=p.len() {
                let mut q = p.clone();
                q.insert(pos, k - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn per_ugv_minimum_can_share_a_cluster_and_the_bijection_cannot() {
        // Both UGVs sit left, nearest cluster 0; cluster 1 is far right.
        let ugvs = [v(0.0, 1.0), v(0.0, 2.0)];
        let centres = [Some(v(0.0, 0.0)), Some(v(10.0, 0.0))];
        assert_eq!(per_ugv_minimum(&ugvs, &centres), vec![0, 0]);
        let owner = optimal_bijection(&ugvs, &centres);
        // UGV 0 keeps cluster 0 (1 m), UGV 1 drives to cluster 1
        // (sqrt(104) m): 1 + 10.198 < 2 + sqrt(101) = 12.050.
        assert_eq!(owner, vec![0, 1]);
        let total = total_cost(&ugvs, &centres, &owner);
        assert!((total - (1.0 + 104f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn empty_clusters_cost_nothing_and_are_skipped_by_the_thesis_rule() {
        let ugvs = [v(0.0, 0.0), v(5.0, 0.0)];
        let centres = [None, Some(v(4.0, 0.0))];
        assert_eq!(per_ugv_minimum(&ugvs, &centres), vec![1, 1]);
        // UGV 1 is nearer the occupied cluster (1 m vs 4 m).
        assert_eq!(optimal_bijection(&ugvs, &centres), vec![0, 1]);
        assert_eq!(per_ugv_minimum(&ugvs, &[None, None]), vec![0, 1]);
    }

    #[test]
    fn bijection_matches_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let k = rng.random_range(1..=5);
            let ugvs: Vec<Vec3> = (0..k)
                .map(|_| v(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)))
                .collect();
            let centres: Vec<Option<Vec3>> = (0..k)
                .map(|_| {
                    rng.random_bool(0.8)
                        .then(|| v(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0)))
                })
                .collect();
            let owner = optimal_bijection(&ugvs, &centres);
            let mut seen = owner.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..k).collect::<Vec<_>>());
            let best = permutations(k)
                .iter()
                .map(|p| total_cost(&ugvs, &centres, p))
                .fold(f64::INFINITY, f64::min);
            let got = total_cost(&ugvs, &centres, &owner);
            assert!(
                got <= best + k as f64 * MATCHING_RESOLUTION_M,
                "got {got}, best {best}"
            );
        }
    }
}
