//! The product law's α part (`law = "flockmesh"`): one quasi-lattice for a
//! flock of any size.
//!
//! Why not the thesis's α: with `k = 7` every pair within `r` wants to be
//! `d` apart, which only four points in 3-D can satisfy, and a 12-, 50- or
//! 200-UAV flock collapses to millimetres; at Olfati-Saber's `k = 1.2` it
//! fragments instead (docs/product-law.md has the measurements). Its
//! repulsion also vanishes at contact (`n_ij = σ_ε(q_j − q_i)` shrinks
//! with the distance). The choices here, each against one of those:
//!
//! - **Units of `d`.** Every pair term is a function of `s = ‖q_j − q_i‖/d`
//!   and the gradient is scaled by `d`, so the law's shape does not depend
//!   on the fleet's physical scale.
//! - **Repulsion from every robot closer than `d`**, `½(1 − 1/s²)` — the
//!   negative gradient of `½(s + 1/s)`, unbounded at contact (clamped at
//!   `s = S_MIN` to stay finite; the output limits clip it).
//! - **Attraction only along skeleton edges**, after the lune-based
//!   β-skeleton (β = 1.5: the lune of the two balls of radius
//!   `0.75‖q_j − q_i‖` centred a quarter and three quarters of the way from
//!   `i` to `j`). The edge `ij` is cut by two robots in its lune, or by one
//!   nearly in line (the angle `i m j` at least 150°). A robot hidden
//!   behind nearer ones does not pull, so the flock cannot want every pair
//!   at `d`, whatever `k` is. One robot alone does not cut a bent pair:
//!   with the plain β-skeleton a chain of three bent at 70–180° has no
//!   force on its angle, and three UAVs ended as a 95° chain instead of
//!   the triangle (6.2.5.1 under this law: formation error 0.126 m; with
//!   this rule 0.2 mm). In a lattice the pairs beyond the first shell have
//!   two or more robots in their lunes (the `√2·d` pair of a square face has
//!   two, `√3·d` two, `2d` a whole row), so they stay cut. The lune lies
//!   within `‖q_j − q_i‖` of both ends, so `i` and `j` see the same
//!   blockers and agree on the edge.
//!   Bounded, `(s − 1)/√(1 + 16(s − 1)²)` (at most ¼), and faded to zero
//!   at `s = r/d` with the bump `ρ_hα` so the force is continuous where a
//!   neighbour leaves the range.
//! - **Velocity consensus with Metropolis weights** over the robots within
//!   `2.5·d` (and `r`): `c2α·w_ij`, `w_ij = 1 / (1 + max(deg_i, deg_j))`, so a robot
//!   with many neighbours does not get a consensus gain many times its
//!   neighbours' (the thesis's `Σ a_ij` grows with the flock and a dense
//!   flock over-damps and rings). `deg_j` is counted from this robot's own
//!   view (the robots it hears within `2.5·d` of `j`, itself included):
//!   no wire field, and exact when both see the same neighbourhood.
//! - **No integral on a lattice.** The thesis's integral remembers pulls
//!   that are gone (a neighbour that left, a transient) for ever; the
//!   lattice needs none, since nothing steady pulls it off `d` but the
//!   goal's spring, which the stiff repulsion holds to a fraction of a
//!   percent.
//!
//! - **A UGV (single integrator) tracks.** Its only neighbour is its
//!   cluster's virtual agent (crate::coupling), and following a moving
//!   cluster is a tracking problem, not a lattice: the attraction is the
//!   linear spring `s − 1` (faded over the last tenth of the range), and
//!   the consensus slot carries the neighbours' velocity fed forward,
//!   `Σ w_ij p_j / Σ w_ij`, so a UGV following a cluster at constant
//!   velocity does not lag. With the lattice's bounded pull and no
//!   feedforward a UGV fell 3.7 m behind its cluster in 6.2.5.1.
//!
//! Navigation (in [`super::terms`]) steers the centroid of the robot and
//! its used neighbours rather than the robot, so robots that see the same
//! neighbourhood get the same pull and a goal moves the flock without
//! squeezing it.
//!
//! A shape formation uses the same pair force on every pair of the
//! template within range (with the pair's `d_ij` as the unit), without a
//! skeleton.

use super::sigma::bump;
use super::terms::{AlphaSums, CoreInput};
use super::{Dynamics, Formation, Gains, LawError, NeighbourReport, NeighbourStatus, Vec3};

/// β of the lune-based β-skeleton.
pub const SKELETON_BETA: f64 = 1.5;
/// The consensus range in units of `d`.
pub const CONSENSUS_RANGE: f64 = 2.5;
/// The nearest robots the skeleton test considers as blockers.
pub const SKELETON_BLOCKERS: usize = 64;
/// How many robots in a lune cut its edge (a single one cuts it only
/// when nearly in line, see [`LINE_ANGLE_DEG`]).
pub const SKELETON_CUT_BY: usize = 2;
/// The angle at a lone blocker from which it cuts the edge (degrees).
pub const LINE_ANGLE_DEG: f64 = 150.0;
/// The smallest `s` the repulsion is evaluated at (keeps it finite).
pub const S_MIN: f64 = 0.05;

/// Repulsion `½(1 − 1/s²)` for `s < 1`, else 0 (negative: away from `j`).
pub fn repulsion(s: f64) -> f64 {
    if s < 1.0 {
        let s = s.max(S_MIN);
        0.5 * (1.0 - 1.0 / (s * s))
    } else {
        0.0
    }
}

/// Bounded attraction `(s − 1)/√(1 + 16(s − 1)²)` for `1 < s`, faded to
/// zero at `s_r` with `ρ_h`.
pub fn attraction(s: f64, s_r: f64, h: f64) -> f64 {
    if s <= 1.0 || s >= s_r {
        return 0.0;
    }
    let x = s - 1.0;
    x / (1.0 + 16.0 * x * x).sqrt() * bump(x / (s_r - 1.0), h)
}

/// A single integrator's (a UGV's) attraction: the linear spring `s − 1`
/// for `1 < s`, faded to zero over the last tenth of the range with `ρ_h`
/// (h = 0.9), so a UGV left behind by its cluster is pulled harder, not
/// at the lattice's bounded ¼.
pub fn tracking(s: f64, s_r: f64) -> f64 {
    if s <= 1.0 || s >= s_r {
        return 0.0;
    }
    let x = s - 1.0;
    x * bump(x / (s_r - 1.0), TRACKING_FADE)
}

/// Where a single integrator's attraction starts to fade, as a share of
/// the range beyond `d`.
pub const TRACKING_FADE: f64 = 0.9;

/// Whether the edge `a`–`b` (`length` apart) is cut: two robots in its
/// lune, or one nearly in line (its angle `a m b` at least
/// [`LINE_ANGLE_DEG`]). `blockers` are `a`'s nearest with their distances
/// from `a`, nearest first: the lune lies within `length` of `a`, so the
/// scan stops at the first one that far (`b` itself among them). Robots at
/// `a`'s or `b`'s place are not blockers. Symmetric in `a` and `b`.
fn is_cut(a: &Vec3, b: &Vec3, length: f64, blockers: &[(Vec3, f64)]) -> bool {
    let ab = b - a;
    // The lune: the balls of radius β/2·|ab| centred β/2 of the way from
    // each end.
    let radius2 = (0.5 * SKELETON_BETA) * (0.5 * SKELETON_BETA) * ab.norm_squared();
    let c1 = a + ab * (0.5 * SKELETON_BETA);
    let c2 = b - ab * (0.5 * SKELETON_BETA);
    let cos_line = LINE_ANGLE_DEG.to_radians().cos();
    let cos2_line = cos_line * cos_line;
    let mut count = 0;
    for (m, from_a) in blockers {
        if *from_a >= length {
            break;
        }
        if *from_a == 0.0
            || (m - c1).norm_squared() >= radius2
            || (m - c2).norm_squared() >= radius2
            || (m - b).norm_squared() == 0.0
        {
            continue;
        }
        count += 1;
        if count >= SKELETON_CUT_BY {
            return true;
        }
        // Nearly in line: cos(a m b) ≤ cos 150° (< 0), squared to spare
        // the roots.
        let (ma, mb) = (a - m, b - m);
        let dot = ma.dot(&mb);
        if dot < 0.0 && dot * dot >= cos2_line * ma.norm_squared() * mb.norm_squared() {
            return true;
        }
    }
    false
}

/// The product law's α sums for `input`'s agent among its neighbours (in
/// the caller's order; sums run in that order).
pub(crate) fn alpha(
    gains: &Gains,
    formation: &Formation,
    dynamics: Dynamics,
    input: &CoreInput,
    orientation_agent: Option<&str>,
    report: Option<&mut Vec<NeighbourReport>>,
) -> Result<AlphaSums, LawError> {
    let (id, q, p, neighbours) = (input.id, input.q, input.p, input.neighbours);
    // The report keeps the input order although the used candidates are
    // summed in a second pass.
    let mut rows: Option<Vec<Option<NeighbourReport>>> =
        report.as_ref().map(|_| vec![None; neighbours.len()]);
    let d = gains.d;
    let s_r = gains.r / d;
    let lattice = matches!(formation, Formation::Lattice);
    // The robots in range (not self), with their offsets.
    let mut near: Vec<(usize, Vec3, f64)> = Vec::with_capacity(neighbours.len());
    for (k, n) in neighbours.iter().enumerate() {
        let diff = n.q - q;
        let dist = diff.norm();
        let is_self = *n.id == *id;
        if is_self || dist >= gains.r {
            if let Some(rows) = rows.as_mut() {
                rows[k] = Some(NeighbourReport::unused(
                    &n.id,
                    dist,
                    dist / d,
                    formation.try_desired_distance(gains, id, &n.id).ok(),
                    is_self,
                ));
            }
            continue;
        }
        near.push((k, diff, dist));
    }
    // `near` by distance, ties in input order: the skeleton's blockers are
    // the first few, and the degree count stops where no robot can be
    // within the consensus range of the pair's far end.
    let mut by_distance: Vec<usize> = (0..near.len()).collect();
    by_distance.sort_by(|&a, &b| {
        near[a]
            .2
            .total_cmp(&near[b].2)
            .then(near[a].0.cmp(&near[b].0))
    });
    let blockers: Vec<(Vec3, f64)> = if lattice {
        by_distance
            .iter()
            .take(SKELETON_BLOCKERS)
            .map(|&o| (neighbours[near[o].0].q, near[o].2))
            .collect()
    } else {
        Vec::new()
    };
    let consensus_range = CONSENSUS_RANGE.min(s_r) * d;
    let consensus_range2 = consensus_range * consensus_range;
    let deg_i = near.iter().filter(|e| e.2 < consensus_range).count();
    let single = dynamics == Dynamics::SingleIntegrator;
    let (mut velocity_sum, mut weight_sum) = (Vec3::zeros(), 0.0);
    let mut out = AlphaSums {
        gradient: Vec3::zeros(),
        consensus: Vec3::zeros(),
        feedforward: Vec3::zeros(),
        q_sum: q,
        q_oa: if orientation_agent == Some(id) {
            Some(q)
        } else {
            None
        },
        used: Vec::with_capacity(near.len()),
    };
    for &(k, diff, dist) in &near {
        let n = neighbours[k];
        let d_ij = formation.try_desired_distance(gains, id, &n.id)?;
        let s = dist / d_ij;
        let edge = !lattice || !is_cut(&q, &n.q, dist, &blockers);
        let f = repulsion(s)
            + match (edge, single) {
                (false, _) => 0.0,
                (true, false) => attraction(s, gains.r / d_ij, gains.h_alpha),
                (true, true) => tracking(s, gains.r / d_ij),
            };
        let unit = if dist > 0.0 {
            diff / dist
        } else {
            Vec3::zeros()
        };
        out.gradient += (f * d_ij) * unit;
        let w = if dist < consensus_range || single {
            // Robots within the range of `j` are within `dist` + range of
            // this one (the triangle inequality).
            let bound = dist + consensus_range;
            let mut deg_j = 1;
            for &o in &by_distance {
                let (other, _, from_here) = near[o];
                if from_here >= bound {
                    break;
                }
                if other != k && (neighbours[other].q - n.q).norm_squared() < consensus_range2 {
                    deg_j += 1;
                }
            }
            1.0 / (1.0 + deg_i.max(deg_j) as f64)
        } else {
            0.0
        };
        out.consensus += w * (n.p - p);
        velocity_sum += w * n.p;
        weight_sum += w;
        out.q_sum += n.q;
        if orientation_agent == Some(&*n.id) {
            out.q_oa = Some(n.q);
        }
        out.used.push(n.id.clone());
        if let Some(rows) = rows.as_mut() {
            rows[k] = Some(NeighbourReport {
                id: n.id.to_string(),
                distance: dist,
                sigma_distance: s,
                desired_distance: Some(d_ij),
                phi_alpha: f,
                a_ij: w,
                status: NeighbourStatus::Used,
                skeleton_edge: Some(edge),
            });
        }
    }
    if single && weight_sum > 0.0 {
        out.feedforward = velocity_sum / weight_sum;
    }
    if let (Some(report), Some(rows)) = (report, rows) {
        report.extend(rows.into_iter().flatten());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::law::{GainsConfig, Neighbour};

    fn gains(k: f64) -> Gains {
        GainsConfig {
            law: Some(crate::law::Law::Flockmesh),
            k: Some(k),
            ..GainsConfig::default()
        }
        .resolve()
        .unwrap()
    }

    fn at(id: &str, q: [f64; 3]) -> Neighbour {
        Neighbour {
            id: id.into(),
            q: Vec3::from(q),
            p: Vec3::zeros(),
        }
    }

    fn run(g: &Gains, q: [f64; 3], others: &[Neighbour]) -> (AlphaSums, Vec<NeighbourReport>) {
        let refs: Vec<&Neighbour> = others.iter().collect();
        let input = CoreInput {
            id: "me",
            q: Vec3::from(q),
            p: Vec3::zeros(),
            neighbours: &refs,
            obstacles: &[],
            goal: None,
            orientation: None,
        };
        let mut rep = Vec::new();
        let a = alpha(
            g,
            &Formation::Lattice,
            Dynamics::DoubleIntegrator,
            &input,
            None,
            Some(&mut rep),
        )
        .unwrap();
        (a, rep)
    }

    #[test]
    fn the_repulsion_does_not_vanish_at_contact() {
        assert_eq!(repulsion(1.0), 0.0);
        assert!((repulsion(0.5) + 1.5).abs() < 1e-12);
        assert!(repulsion(0.1) < repulsion(0.3));
        assert!(repulsion(0.0).is_finite() && repulsion(0.0) < -100.0);
    }

    #[test]
    fn the_attraction_is_bounded_and_fades_at_the_range() {
        let s_r = 7.0;
        let peak = (1..600)
            .map(|i| attraction(1.0 + i as f64 * 0.01, s_r, 0.2))
            .fold(0.0, f64::max);
        assert!(peak > 0.2 && peak <= 0.25, "{peak}");
        assert_eq!(attraction(s_r, s_r, 0.2), 0.0);
        assert!(attraction(s_r - 1e-6, s_r, 0.2) < 1e-9);
        assert_eq!(attraction(0.9, s_r, 0.2), 0.0);
    }

    #[test]
    fn a_robot_behind_a_nearer_one_does_not_pull() {
        // Three in a row 0.6 m apart (d = 0.5): the far one is behind the
        // middle one.
        let g = gains(7.0);
        let (a, rep) = run(
            &g,
            [0.0, 0.0, 0.0],
            &[at("mid", [0.6, 0.0, 0.0]), at("far", [1.2, 0.0, 0.0])],
        );
        assert_eq!(rep[0].skeleton_edge, Some(true));
        assert_eq!(rep[1].skeleton_edge, Some(false));
        assert_eq!(rep[1].phi_alpha, 0.0);
        // Only the middle one pulls: the gradient is d·f(1.2) along x.
        let expected = 0.5 * attraction(1.2, g.r / g.d, g.h_alpha);
        assert!((a.gradient.x - expected).abs() < 1e-12, "{:?}", a.gradient);
        // Seen from the middle, both ends are edges.
        let (_, rep) = run(
            &g,
            [0.6, 0.0, 0.0],
            &[at("a", [0.0, 0.0, 0.0]), at("b", [1.2, 0.0, 0.0])],
        );
        assert!(rep.iter().all(|r| r.skeleton_edge == Some(true)));
    }

    #[test]
    fn a_lone_robot_in_the_lune_cuts_the_edge_only_when_nearly_in_line() {
        // A bent chain a–m–b with m at d from both ends: at 95° the far
        // pair still attracts (else the chain would be a floppy equilibrium
        // and three UAVs would never close into the triangle), at 160° it
        // does not; two robots in the lune cut it at any angle.
        let g = gains(7.0);
        let bent = |deg: f64| {
            let half = (deg / 2.0).to_radians();
            let m = [0.5 * half.sin(), 0.5 * half.cos(), 0.0];
            let b = [2.0 * m[0], 0.0, 0.0];
            (m, b)
        };
        for (deg, edge) in [(95.0, true), (140.0, true), (160.0, false)] {
            let (m, b) = bent(deg);
            let (_, rep) = run(&g, [0.0; 3], &[at("b", b), at("m", m)]);
            assert_eq!(rep[0].skeleton_edge, Some(edge), "{deg}°");
            assert_eq!(rep[0].phi_alpha > 0.0, edge, "{deg}°: {:?}", rep[0]);
        }
        let (m, b) = bent(95.0);
        let (_, rep) = run(
            &g,
            [0.0; 3],
            &[at("b", b), at("m", m), at("m2", [m[0], -m[1], 0.0])],
        );
        assert_eq!(rep[0].skeleton_edge, Some(false));
    }

    #[test]
    fn both_ends_of_an_edge_agree() {
        // A scattered cloud: every robot's view of every pair agrees.
        let pts: Vec<[f64; 3]> = (0..12)
            .map(|i| {
                let f = i as f64;
                [
                    (f * 0.37).sin() * 0.9,
                    (f * 0.71).cos() * 0.8,
                    (f * 1.3).sin() * 0.5,
                ]
            })
            .collect();
        let g = gains(7.0);
        let edge = |i: usize, j: usize| {
            let others: Vec<Neighbour> = (0..pts.len())
                .filter(|&k| k != i)
                .map(|k| at(&format!("n{k:02}"), pts[k]))
                .collect();
            let (_, rep) = run(&g, pts[i], &others);
            rep.iter()
                .find(|r| r.id == format!("n{j:02}"))
                .unwrap()
                .skeleton_edge
        };
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                assert_eq!(edge(i, j), edge(j, i), "{i}-{j}");
            }
        }
    }

    #[test]
    fn consensus_weights_are_shared_by_degree() {
        // A star seen from its centre: four leaves within 2.5 d; each leaf
        // sees the centre and (from the centre's view) the others.
        let g = gains(7.0);
        let leaves: Vec<Neighbour> = [
            [0.5, 0.0, 0.0],
            [-0.5, 0.0, 0.0],
            [0.0, 0.5, 0.0],
            [0.0, -0.5, 0.0],
        ]
        .iter()
        .enumerate()
        .map(|(i, q)| Neighbour {
            p: Vec3::new(1.0, 0.0, 0.0),
            ..at(&format!("l{i}"), *q)
        })
        .collect();
        let (a, rep) = run(&g, [0.0; 3], &leaves);
        for r in &rep {
            assert!((r.a_ij - 0.2).abs() < 1e-12, "{r:?}");
        }
        assert!((a.consensus.x - 0.8).abs() < 1e-12);
    }
}
