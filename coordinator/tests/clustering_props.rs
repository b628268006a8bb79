//! Property tests for `flockmesh_coordinator::clustering` over random fleets
//! (0..30 UAVs, 1..6 UGVs) and random update sequences in which robots
//! move, appear and disappear, and UAV positions are sometimes NaN.

use std::collections::{BTreeMap, BTreeSet};

use flockmesh_coordinator::clustering::{
    ClusterConfig, ClusterRule, ClusterUpdate, Clusterer, StableParams, Vec3, MATCHING_RESOLUTION_M,
};
use proptest::prelude::*;

const MAX_UAVS: usize = 30;
const MAX_UGVS: usize = 6;

/// One update of a scenario: which slots are present, where everything is.
#[derive(Clone, Debug)]
struct Step {
    dt_s: f64,
    ugvs: Vec<(String, Vec3)>,
    uavs: Vec<(String, Vec3)>,
}

/// A coordinate: often on a coarse grid, so coincident UAVs are common.
fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![(-4i32..=4).prop_map(|i| f64::from(i) * 5.0), -40.0..40.0f64,]
}

fn position() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), 0.0..3.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A UAV position, NaN once in a while.
fn uav_position() -> impl Strategy<Value = Vec3> {
    prop_oneof![
        30 => position(),
        1 => Just(Vec3::new(f64::NAN, 0.0, 1.0)),
    ]
}

/// A scenario: up to `n_uav` UAV slots and `n_ugv` UGV slots. Each step
/// draws which slots are present and where; the UGV set usually stays as
/// it was, so the switching rule gets exercised.
fn scenario() -> impl Strategy<Value = Vec<Step>> {
    (0..=MAX_UAVS, 1..=MAX_UGVS).prop_flat_map(|(n_uav, n_ugv)| {
        let step = (
            0.0..3.0f64,
            prop::collection::vec((prop::bool::weighted(0.9), uav_position()), n_uav),
            prop::option::weighted(0.2, prop::collection::vec(prop::bool::weighted(0.7), n_ugv)),
            prop::collection::vec(position(), n_ugv),
        );
        prop::collection::vec(step, 1..8).prop_map(move |raw| {
            let mut ugv_present = vec![true; n_ugv];
            raw.into_iter()
                .map(|(dt_s, uavs, ugv_change, ugv_pos)| {
                    if let Some(p) = ugv_change {
                        ugv_present = p;
                        if !ugv_present.iter().any(|&b| b) {
                            ugv_present[0] = true;
                        }
                    }
                    Step {
                        dt_s,
                        ugvs: ugv_pos
                            .into_iter()
                            .enumerate()
                            .filter(|(i, _)| ugv_present[*i])
                            .map(|(i, q)| (format!("g{i}"), q))
                            .collect(),
                        uavs: uavs
                            .into_iter()
                            .enumerate()
                            .filter(|(_, (present, _))| *present)
                            .map(|(i, (_, q))| (format!("u{i:02}"), q))
                            .collect(),
                    }
                })
                .collect()
        })
    })
}

fn rule() -> impl Strategy<Value = ClusterRule> {
    prop_oneof![
        Just(ClusterRule::Thesis),
        (0usize..4, 0.0..5.0f64, 0.0..4.0f64).prop_map(|(restarts, margin_m, hold_time_s)| {
            ClusterRule::Stable(StableParams {
                restarts,
                margin_m,
                hold_time_s,
            })
        }),
    ]
}

fn run(rule: &ClusterRule, seed: u64, steps: &[Step], reversed: bool) -> Vec<ClusterUpdate> {
    let mut c = Clusterer::new(ClusterConfig {
        rule: rule.clone(),
        max_iterations: 50,
        seed,
    });
    let mut now_s = 0.0;
    steps
        .iter()
        .map(|s| {
            now_s += s.dt_s;
            if reversed {
                let ugvs: Vec<_> = s.ugvs.iter().rev().cloned().collect();
                let uavs: Vec<_> = s.uavs.iter().rev().cloned().collect();
                c.update(now_s, &ugvs, &uavs)
            } else {
                c.update(now_s, &s.ugvs, &s.uavs)
            }
        })
        .collect()
}

fn valid_uavs(step: &Step) -> BTreeMap<String, Vec3> {
    step.uavs
        .iter()
        .filter(|(_, q)| q.iter().all(|c| c.is_finite()))
        .cloned()
        .collect()
}

/// UAV id → sorted set of UGVs following it.
type Followers = BTreeMap<String, BTreeSet<String>>;

fn followers(u: &ClusterUpdate) -> Followers {
    let mut map = Followers::new();
    for a in &u.assignments {
        for m in &a.members {
            map.entry(m.clone()).or_default().insert(a.ugv.clone());
        }
    }
    map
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

proptest! {
    #![proptest_config(ProptestConfig { cases: 192, ..ProptestConfig::default() })]

    #[test]
    fn updates_keep_every_invariant(
        steps in scenario(),
        rule in rule(),
        seed in any::<u64>(),
    ) {
        let updates = run(&rule, seed, &steps, false);
        let stable = match &rule {
            ClusterRule::Stable(p) => Some(*p),
            ClusterRule::Thesis => None,
        };
        let mut now_s = 0.0;
        let mut last_switch_s: Option<f64> = None;
        let mut prev: Option<(Vec<String>, Followers)> = None;

        for (step, u) in steps.iter().zip(&updates) {
            now_s += step.dt_s;
            let uavs = valid_uavs(step);
            let ugv_ids: Vec<String> = step.ugvs.iter().map(|(id, _)| id.clone()).collect();
            let ugv_pos: BTreeMap<&str, Vec3> =
                step.ugvs.iter().map(|(id, q)| (id.as_str(), *q)).collect();

            // One assignment per UGV, in input order; NaN UAVs reported.
            let got: Vec<&str> = u.assignments.iter().map(|a| a.ugv.as_str()).collect();
            prop_assert_eq!(got, ugv_ids.iter().map(String::as_str).collect::<Vec<_>>());
            prop_assert_eq!(u.rejected.len(), step.uavs.len() - uavs.len());

            // Every valid UAV is in exactly one cluster (or unassigned).
            let mut by_cluster: BTreeMap<usize, &Vec<String>> = BTreeMap::new();
            for a in &u.assignments {
                prop_assert!(a.members.windows(2).all(|w| w[0] < w[1]), "members sorted");
                if let Some(existing) = by_cluster.insert(a.cluster, &a.members) {
                    prop_assert_eq!(existing, &a.members, "shared cluster, same members");
                }
            }
            let mut seen: Vec<&String> = by_cluster.values().flat_map(|m| m.iter()).collect();
            seen.extend(u.unassigned.iter());
            seen.sort();
            let expected: Vec<&String> = uavs.keys().collect();
            prop_assert_eq!(seen, expected);

            // Centres: members' centroid, or the UGV's own position.
            let mut adopted_energy = 0.0;
            let mut inertia = 0.0;
            for a in &u.assignments {
                let q = ugv_pos[a.ugv.as_str()];
                if a.members.is_empty() {
                    prop_assert_eq!(a.centre, q);
                } else {
                    let sum = a.members.iter().fold(Vec3::zeros(), |s, m| s + uavs[m]);
                    let c = sum / a.members.len() as f64;
                    prop_assert!((c - a.centre).norm() < 1e-9);
                }
                adopted_energy += (a.centre - q).norm();
            }
            let mut distinct: BTreeMap<usize, (&Vec<String>, Vec3)> = BTreeMap::new();
            for a in &u.assignments {
                distinct.entry(a.cluster).or_insert((&a.members, a.centre));
            }
            for (members, centre) in distinct.values() {
                inertia += members.iter().map(|m| (uavs[m] - centre).norm_squared()).sum::<f64>();
            }
            prop_assert!(u.e_change.is_finite() && u.e_change >= 0.0);
            prop_assert!(u.e_maintain >= 0.0);
            prop_assert!(u.inertia.is_finite() && u.inertia >= 0.0);
            if u.unassigned.is_empty() {
                prop_assert!((u.inertia - inertia).abs() < 1e-6 * (1.0 + inertia));
            }

            let same_ugv_set = prev.as_ref().is_some_and(|(ids, _)| {
                let mut a = ids.clone();
                let mut b = ugv_ids.clone();
                a.sort();
                b.sort();
                a == b
            });
            if !same_ugv_set {
                prop_assert!(u.reconfigured, "first update / new UGV set adopts");
                prop_assert_eq!(u.e_maintain, f64::INFINITY);
            } else {
                prop_assert!(u.e_maintain.is_finite());
            }
            // The reported energy of whatever was adopted matches the
            // assignments: E_c after a switch, E_m otherwise.
            let reported = if u.reconfigured { u.e_change } else { u.e_maintain };
            prop_assert!((reported - adopted_energy).abs() < 1e-9 * (1.0 + adopted_energy),
                "reported {} vs assignments {}", reported, adopted_energy);

            if let Some((_, prev_followers)) = prev.as_ref().filter(|_| same_ugv_set) {
                if !u.reconfigured {
                    // No UAV present in both updates changed UGV.
                    let now_followers = followers(u);
                    for id in uavs.keys() {
                        if let Some(before) = prev_followers.get(id) {
                            prop_assert_eq!(Some(before), now_followers.get(id));
                        }
                    }
                }
            }

            if let Some(p) = stable {
                // A bijection: no two UGVs share a cluster, all followed.
                let clusters: BTreeSet<usize> = u.assignments.iter().map(|a| a.cluster).collect();
                prop_assert_eq!(clusters.len(), u.assignments.len());
                prop_assert!(u.unassigned.is_empty());
                if same_ugv_set && u.reconfigured {
                    prop_assert!(u.e_change < u.e_maintain - p.margin_m,
                        "switched with E_c {} not below E_m {} - {}", u.e_change, u.e_maintain, p.margin_m);
                    let last = last_switch_s.expect("a switch happened before");
                    prop_assert!(now_s - last >= p.hold_time_s,
                        "switched {} s after the last one, hold {}", now_s - last, p.hold_time_s);
                }
                if u.reconfigured && u.assignments.len() <= 5 {
                    // The matching is optimal over all bijections.
                    let n = u.assignments.len();
                    let cost = |i: usize, j: usize| {
                        let a = &u.assignments[j];
                        if a.members.is_empty() { 0.0 } else {
                            (a.centre - ugv_pos[u.assignments[i].ugv.as_str()]).norm()
                        }
                    };
                    let best = permutations(n).iter()
                        .map(|perm| (0..n).map(|i| cost(i, perm[i])).sum::<f64>())
                        .fold(f64::INFINITY, f64::min);
                    prop_assert!(u.e_change <= best + n as f64 * MATCHING_RESOLUTION_M,
                        "matching {} worse than optimum {}", u.e_change, best);
                }
            }
            if u.reconfigured {
                last_switch_s = Some(now_s);
            }
            prev = Some((ugv_ids, followers(u)));
        }
    }

    #[test]
    fn same_seed_and_inputs_give_the_same_outputs_in_any_input_order(
        steps in scenario(),
        rule in rule(),
        seed in any::<u64>(),
    ) {
        let a = run(&rule, seed, &steps, false);
        let b = run(&rule, seed, &steps, false);
        // Debug text, because a NaN in a rejected position is != itself.
        prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
        let r = run(&rule, seed, &steps, true);
        for (x, y) in a.iter().zip(&r) {
            let mut ya = y.assignments.clone();
            ya.reverse();
            prop_assert_eq!(&x.assignments, &ya);
            prop_assert_eq!(x.reconfigured, y.reconfigured);
            prop_assert_eq!(x.e_change.to_bits(), y.e_change.to_bits());
            prop_assert_eq!(&x.unassigned, &y.unassigned);
        }
    }
}
