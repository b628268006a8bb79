//! K-means over UAV positions: k-means++ seeding and Lloyd's iterations.
//!
//! Everything here is deterministic for a given point order and RNG state:
//! points are visited in index order (the caller sorts them by id), every
//! float sum runs in that order, and every tie (equal squared distances) goes
//! to the lowest cluster index. Non-finite points are a precondition
//! violation; the [`Clusterer`](super::Clusterer) filters them out first.

use rand::Rng;

use super::Vec3;

/// How Lloyd's iterations are started.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Start<'a> {
    /// Initial centres given by the caller (the UGV positions); one per
    /// cluster, so `k = centres.len()`.
    Centres(&'a [Vec3]),
    /// K-means++ seeding (Arthur & Vassilvitskii, 2007): the first centre
    /// is a uniformly random point, each next one a point drawn with
    /// probability proportional to its squared distance to the nearest
    /// centre already chosen.
    PlusPlus,
}

/// The result of one k-means run.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Partition {
    /// `labels[i]` is the cluster of point `i`.
    pub labels: Vec<usize>,
    /// The centroid of each cluster's members; `None` for an empty cluster.
    pub centres: Vec<Option<Vec3>>,
    /// Sum over points of the squared distance to their cluster's centroid.
    pub inertia: f64,
}

impl Partition {
    /// The member indices of each cluster, ascending.
    pub fn clusters(&self) -> Vec<Vec<usize>> {
        members_of(&self.labels, self.centres.len())
    }
}

/// The centroid of `members` (indices into `points`), summed in the given
/// order; `None` when `members` is empty.
pub(crate) fn centroid(points: &[Vec3], members: &[usize]) -> Option<Vec3> {
    if members.is_empty() {
        return None;
    }
    let sum = members
        .iter()
        .fold(Vec3::zeros(), |acc, &i| acc + points[i]);
    Some(sum / members.len() as f64)
}

/// Runs k-means with `k` clusters over `points`.
///
/// The initial assignment is to the start centres; then up to
/// `max_iterations` times the centres move to their members' centroids
/// (an empty cluster keeps its centre) and the points are reassigned,
/// stopping early when no assignment changes. The returned centres are the
/// centroids of the final assignment. With no points every cluster is
/// empty; with `k = 0` the partition is empty (the caller never asks).
pub(crate) fn run<R: Rng + ?Sized>(
    points: &[Vec3],
    k: usize,
    start: Start<'_>,
    max_iterations: usize,
    rng: &mut R,
) -> Partition {
    let mut centres: Vec<Vec3> = match start {
        Start::Centres(c) => c.to_vec(),
        Start::PlusPlus => plus_plus_centres(points, k, rng),
    };
    if points.is_empty() || k == 0 || centres.len() != k {
        return Partition {
            labels: Vec::new(),
            centres: vec![None; k],
            inertia: 0.0,
        };
    }
    let mut labels = assign(points, &centres);
    for _ in 0..max_iterations {
        let clusters = members_of(&labels, k);
        for (centre, members) in centres.iter_mut().zip(&clusters) {
            if let Some(c) = centroid(points, members) {
                *centre = c;
            }
        }
        let next = assign(points, &centres);
        if next == labels {
            break;
        }
        labels = next;
    }
    let clusters = members_of(&labels, k);
    let centres: Vec<Option<Vec3>> = clusters.iter().map(|m| centroid(points, m)).collect();
    let inertia = points
        .iter()
        .zip(&labels)
        .map(|(p, &l)| centres[l].map_or(0.0, |c| (p - c).norm_squared()))
        .sum();
    Partition {
        labels,
        centres,
        inertia,
    }
}

/// K-means++ seeding. With fewer distinct points than `k`, the remaining
/// draws have zero total weight; they then repeat point 0 without drawing
/// (a duplicate centre, whose cluster stays empty because ties go to the
/// lower index).
pub(crate) fn plus_plus_centres<R: Rng + ?Sized>(
    points: &[Vec3],
    k: usize,
    rng: &mut R,
) -> Vec<Vec3> {
    if points.is_empty() || k == 0 {
        return Vec::new();
    }
    let first = rng.random_range(0..points.len());
    let mut centres = Vec::with_capacity(k);
    centres.push(points[first]);
    let mut d2: Vec<f64> = points
        .iter()
        .map(|p| (p - points[first]).norm_squared())
        .collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let next = if total > 0.0 && total.is_finite() {
            let target = rng.random::<f64>() * total;
            let mut cumulative = 0.0;
            let mut last_positive = 0;
            let mut chosen = None;
            for (i, &w) in d2.iter().enumerate() {
                if w > 0.0 {
                    last_positive = i;
                    cumulative += w;
                    if cumulative > target {
                        chosen = Some(i);
                        break;
                    }
                }
            }
            // Rounding can leave the cumulative sum a hair below `target`;
            // the last point with positive weight is then the draw.
            chosen.unwrap_or(last_positive)
        } else {
            0
        };
        let c = points[next];
        centres.push(c);
        for (w, p) in d2.iter_mut().zip(points) {
            let d = (p - c).norm_squared();
            if d < *w {
                *w = d;
            }
        }
    }
    centres
}

/// Each point's nearest centre; ties go to the lowest index.
fn assign(points: &[Vec3], centres: &[Vec3]) -> Vec<usize> {
    points
        .iter()
        .map(|p| {
            let mut best = 0;
            let mut best_d2 = f64::INFINITY;
            for (j, c) in centres.iter().enumerate() {
                let d2 = (p - c).norm_squared();
                if d2 < best_d2 {
                    best = j;
                    best_d2 = d2;
                }
            }
            best
        })
        .collect()
}

fn members_of(labels: &[usize], k: usize) -> Vec<Vec<usize>> {
    let mut clusters = vec![Vec::new(); k];
    for (i, &l) in labels.iter().enumerate() {
        clusters[l].push(i);
    }
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn v(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    #[test]
    fn seeded_start_finds_two_groups_and_their_inertia() {
        let points = [v(0.0, 0.0), v(2.0, 0.0), v(10.0, 0.0), v(12.0, 0.0)];
        let seeds = [v(1.0, 3.0), v(11.0, 4.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let p = run(&points, 2, Start::Centres(&seeds), 10, &mut rng);
        assert_eq!(p.labels, vec![0, 0, 1, 1]);
        assert_eq!(p.centres, vec![Some(v(1.0, 0.0)), Some(v(11.0, 0.0))]);
        // Each point is 1 m from its centroid: 4 * 1^2.
        assert_eq!(p.inertia, 4.0);
        assert_eq!(p.clusters(), vec![vec![0, 1], vec![2, 3]]);
    }

    #[test]
    fn zero_iterations_keeps_the_initial_assignment() {
        // From centres 0 and 2.2 the point at x = 2 starts on the right;
        // one Lloyd step (centres 0 and 7) moves it left.
        let points = [v(0.0, 0.0), v(2.0, 0.0), v(9.0, 0.0), v(10.0, 0.0)];
        let seeds = [v(0.0, 0.0), v(2.2, 0.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let p0 = run(&points, 2, Start::Centres(&seeds), 0, &mut rng);
        assert_eq!(p0.labels, vec![0, 1, 1, 1]);
        assert_eq!(p0.centres[1], Some(v(7.0, 0.0)));
        let p = run(&points, 2, Start::Centres(&seeds), 10, &mut rng);
        assert_eq!(p.labels, vec![0, 0, 1, 1]);
        assert_eq!(p.centres, vec![Some(v(1.0, 0.0)), Some(v(9.5, 0.0))]);
        // 1 + 1 + 0.25 + 0.25
        assert_eq!(p.inertia, 2.5);
    }

    #[test]
    fn ties_go_to_the_lowest_index() {
        let points = [v(0.0, 0.0)];
        let seeds = [v(1.0, 0.0), v(-1.0, 0.0)];
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let p = run(&points, 2, Start::Centres(&seeds), 5, &mut rng);
        assert_eq!(p.labels, vec![0]);
        assert_eq!(p.centres[1], None);
    }

    #[test]
    fn plus_plus_picks_distinct_points_while_weight_remains() {
        let points = [v(0.0, 0.0), v(0.0, 0.0), v(5.0, 0.0)];
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let c = plus_plus_centres(&points, 3, &mut rng);
            assert_eq!(c.len(), 3);
            // The second centre always has positive D^2 weight, so the two
            // first centres are the two distinct locations.
            assert_ne!(c[0], c[1], "seed {seed}");
            // Then no weight is left: the third is point 0 (a duplicate).
            assert_eq!(c[2], points[0], "seed {seed}");
        }
    }

    #[test]
    fn plus_plus_never_picks_a_zero_weight_point() {
        // Three points at the origin and one far away: once an origin point
        // is chosen the far one has all the weight, and vice versa.
        let points = [v(0.0, 0.0), v(0.0, 0.0), v(0.0, 0.0), v(100.0, 0.0)];
        for seed in 0..50 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let c = plus_plus_centres(&points, 2, &mut rng);
            assert_ne!(c[0], c[1], "seed {seed}");
        }
    }

    #[test]
    fn no_points_gives_empty_clusters() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let p = run(&[], 3, Start::PlusPlus, 10, &mut rng);
        assert!(p.labels.is_empty());
        assert_eq!(p.centres, vec![None, None, None]);
        assert_eq!(p.inertia, 0.0);
    }
}
