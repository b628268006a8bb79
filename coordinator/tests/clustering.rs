//! Hand-worked cases, edge cases, and the thesis-vs-stable flip-flop
//! comparison for `flockmesh_coordinator::clustering`.

use approx::assert_relative_eq;
use flockmesh_coordinator::clustering::{
    ClusterConfig, ClusterConfigError, ClusterRule, ClusterUpdate, Clusterer, InputError, Role,
    StableParams, Vec3, MAX_ABS_COORDINATE_M,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn ent(id: &str, x: f64, y: f64, z: f64) -> (String, Vec3) {
    (id.to_string(), Vec3::new(x, y, z))
}

fn stable(restarts: usize, margin_m: f64, hold_time_s: f64) -> ClusterRule {
    ClusterRule::Stable(StableParams {
        restarts,
        margin_m,
        hold_time_s,
    })
}

fn clusterer(rule: ClusterRule, seed: u64) -> Clusterer {
    Clusterer::try_new(ClusterConfig {
        rule,
        max_iterations: 100,
        seed,
    })
    .expect("valid config")
}

fn members(u: &ClusterUpdate, ugv: &str) -> Vec<String> {
    u.assignments
        .iter()
        .find(|a| a.ugv == ugv)
        .map(|a| a.members.clone())
        .unwrap_or_else(|| panic!("no assignment for {ugv}"))
}

fn centre(u: &ClusterUpdate, ugv: &str) -> Vec3 {
    u.assignments
        .iter()
        .find(|a| a.ugv == ugv)
        .map(|a| a.centre)
        .unwrap_or_else(|| panic!("no assignment for {ugv}"))
}

fn ids(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Two groups on the x axis: {a, b} around x = 1 and {c, d} around x = 11.
fn two_groups() -> Vec<(String, Vec3)> {
    vec![
        ent("a", 0.0, 0.0, 0.0),
        ent("b", 2.0, 0.0, 0.0),
        ent("c", 10.0, 0.0, 0.0),
        ent("d", 12.0, 0.0, 0.0),
    ]
}

/// g1 is 3 m from (1, 0, 0), g2 is 4 m from (11, 0, 0).
fn two_ugvs() -> Vec<(String, Vec3)> {
    vec![ent("g1", 1.0, 3.0, 0.0), ent("g2", 11.0, 4.0, 0.0)]
}

#[test]
fn each_ugv_gets_the_near_group_with_hand_worked_energies() {
    for rule in [ClusterRule::Thesis, stable(4, 1.0, 2.0)] {
        for seed in 0..10 {
            let mut c = clusterer(rule.clone(), seed);
            let u = c.update(0.0, &two_ugvs(), &two_groups());
            assert_eq!(members(&u, "g1"), ids(&["a", "b"]), "{rule:?} seed {seed}");
            assert_eq!(members(&u, "g2"), ids(&["c", "d"]));
            assert_eq!(centre(&u, "g1"), Vec3::new(1.0, 0.0, 0.0));
            assert_eq!(centre(&u, "g2"), Vec3::new(11.0, 0.0, 0.0));
            assert!(u.reconfigured);
            assert_eq!(u.e_maintain, f64::INFINITY);
            // E_c = ‖(1,0,0) − (1,3,0)‖ + ‖(11,0,0) − (11,4,0)‖ = 3 + 4.
            assert_relative_eq!(u.e_change, 7.0, epsilon = 1e-12);
            // Every UAV is 1 m from its centroid.
            assert_relative_eq!(u.inertia, 4.0, epsilon = 1e-12);
            assert!(u.unassigned.is_empty());
            assert!(u.rejected.is_empty());

            let again = c.update(1.0, &two_ugvs(), &two_groups());
            assert!(!again.reconfigured);
            assert_relative_eq!(again.e_maintain, 7.0, epsilon = 1e-12);
            assert_relative_eq!(again.e_change, 7.0, epsilon = 1e-12);
            // Cluster indices may be renumbered; members and centres may not.
            let strip = |u: &ClusterUpdate| -> Vec<(String, Vec3, Vec<String>)> {
                u.assignments
                    .iter()
                    .map(|a| (a.ugv.clone(), a.centre, a.members.clone()))
                    .collect()
            };
            assert_eq!(strip(&again), strip(&u));
        }
    }
}

/// UAV b flies from the left group to x = 11. The current configuration
/// still has g1 following {a, b}, centred at (5.5, 0, 0):
/// `E_m = √(4.5² + 3²) + 4 = √29.25 + 4 ≈ 9.408`. The alternative is
/// {a} for g1 (3.162 m) and {b, c, d} for g2, centred at (11, 0, 0) (4 m):
/// `E_c = √10 + 4 ≈ 7.162`, better by 2.246 m.
fn b_moved() -> Vec<(String, Vec3)> {
    vec![
        ent("a", 0.0, 0.0, 0.0),
        ent("b", 11.0, 0.0, 0.0),
        ent("c", 10.0, 0.0, 0.0),
        ent("d", 12.0, 0.0, 0.0),
    ]
}

const E_M_MOVED: f64 = 9.408_326_913_195_984; // √29.25 + 4
const E_C_MOVED: f64 = 7.162_277_660_168_379; // √10 + 4

#[test]
fn stable_rule_waits_for_the_hold_time_then_switches() {
    let mut c = clusterer(stable(4, 1.0, 1.0), 3);
    c.update(0.0, &two_ugvs(), &two_groups());

    let held = c.update(0.5, &two_ugvs(), &b_moved());
    assert!(!held.reconfigured, "hold time of 1 s not elapsed at 0.5 s");
    assert_relative_eq!(held.e_maintain, E_M_MOVED, epsilon = 1e-12);
    assert_relative_eq!(held.e_change, E_C_MOVED, epsilon = 1e-12);
    assert_eq!(members(&held, "g1"), ids(&["a", "b"]));
    // The centre follows the members even without a switch.
    assert_eq!(centre(&held, "g1"), Vec3::new(5.5, 0.0, 0.0));
    // Inertia of the kept configuration: 5.5² · 2 + 1² · 2 = 62.5.
    assert_relative_eq!(held.inertia, 62.5, epsilon = 1e-12);

    let switched = c.update(1.0, &two_ugvs(), &b_moved());
    assert!(switched.reconfigured);
    assert_eq!(members(&switched, "g1"), ids(&["a"]));
    assert_eq!(members(&switched, "g2"), ids(&["b", "c", "d"]));
    assert_eq!(centre(&switched, "g2"), Vec3::new(11.0, 0.0, 0.0));
    assert_relative_eq!(switched.inertia, 2.0, epsilon = 1e-12);
    assert_eq!(c.last_switch_s(), Some(1.0));
}

#[test]
fn stable_rule_keeps_the_configuration_within_the_margin() {
    // The gain is 2.246 m; a 2.5 m margin blocks it for good.
    let mut c = clusterer(stable(4, 2.5, 0.0), 3);
    c.update(0.0, &two_ugvs(), &two_groups());
    for t in 1..20 {
        let u = c.update(f64::from(t), &two_ugvs(), &b_moved());
        assert!(!u.reconfigured);
        assert_eq!(members(&u, "g1"), ids(&["a", "b"]));
    }
    // A 2.2 m margin lets it through at once.
    let mut c = clusterer(stable(4, 2.2, 0.0), 3);
    c.update(0.0, &two_ugvs(), &two_groups());
    assert!(c.update(0.1, &two_ugvs(), &b_moved()).reconfigured);
}

#[test]
fn thesis_rule_switches_as_soon_as_change_is_cheaper() {
    for seed in 0..10 {
        let mut c = clusterer(ClusterRule::Thesis, seed);
        c.update(0.0, &two_ugvs(), &two_groups());
        let u = c.update(0.01, &two_ugvs(), &b_moved());
        assert!(u.reconfigured, "seed {seed}");
        assert_relative_eq!(u.e_maintain, E_M_MOVED, epsilon = 1e-12);
        assert_relative_eq!(u.e_change, E_C_MOVED, epsilon = 1e-12);
        assert_eq!(members(&u, "g2"), ids(&["b", "c", "d"]));
    }
}

/// Both UGVs park left of group A; group B is 20 m away. The thesis's
/// per-UGV minimum sends both to A and nobody follows B. The bijection
/// sends g1 to A (1 m) and g2 to B (√404 m): total 21.100 m, against
/// √401 + 2 = 22.025 m for the only other bijection.
#[test]
fn hungarian_matching_beats_the_per_ugv_minimum() {
    let uavs = vec![
        ent("a1", -1.0, 0.0, 0.0),
        ent("a2", 1.0, 0.0, 0.0),
        ent("b1", 19.0, 0.0, 0.0),
        ent("b2", 21.0, 0.0, 0.0),
    ];
    let ugvs = vec![ent("g1", 0.0, 1.0, 0.0), ent("g2", 0.0, 2.0, 0.0)];

    for seed in 0..10 {
        let thesis = clusterer(ClusterRule::Thesis, seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&thesis, "g1"), ids(&["a1", "a2"]));
        assert_eq!(members(&thesis, "g2"), ids(&["a1", "a2"]));
        assert_eq!(thesis.assignments[0].cluster, thesis.assignments[1].cluster);
        assert_eq!(thesis.unassigned, ids(&["b1", "b2"]));
        assert_relative_eq!(thesis.e_change, 3.0, epsilon = 1e-12);

        let st = clusterer(stable(2, 0.5, 1.0), seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&st, "g1"), ids(&["a1", "a2"]));
        assert_eq!(members(&st, "g2"), ids(&["b1", "b2"]));
        assert_ne!(st.assignments[0].cluster, st.assignments[1].cluster);
        assert!(st.unassigned.is_empty());
        let optimal = 1.0 + 404f64.sqrt();
        let other = 401f64.sqrt() + 2.0;
        assert_relative_eq!(st.e_change, optimal, epsilon = 1e-12);
        assert!(st.e_change < other);
    }
}

#[test]
fn zero_uavs_leave_every_ugv_holding_still() {
    let ugvs = vec![
        ent("g1", 1.0, 2.0, 0.0),
        ent("g2", -3.0, 0.0, 0.0),
        ent("g3", 0.0, 7.0, 0.0),
    ];
    for rule in [ClusterRule::Thesis, stable(3, 1.0, 1.0)] {
        let mut c = clusterer(rule.clone(), 1);
        for t in 0..3 {
            let u = c.update(f64::from(t), &ugvs, &[]);
            assert_eq!(u.assignments.len(), 3);
            for (a, (id, q)) in u.assignments.iter().zip(&ugvs) {
                assert_eq!(&a.ugv, id);
                assert!(a.members.is_empty());
                assert_eq!(a.centre, *q, "{rule:?}: empty cluster centred on its UGV");
            }
            assert_eq!(u.e_change, 0.0);
            assert_eq!(u.inertia, 0.0);
            assert_eq!(u.reconfigured, t == 0);
        }
    }
}

#[test]
fn zero_ugvs_give_an_empty_result() {
    let mut c = clusterer(stable(2, 1.0, 1.0), 0);
    let u = c.update(0.0, &[], &two_groups());
    assert!(u.assignments.is_empty());
    assert_eq!(u.unassigned, ids(&["a", "b", "c", "d"]));
    assert_eq!((u.e_maintain, u.e_change, u.inertia), (0.0, 0.0, 0.0));
    assert!(u.reconfigured, "the first update adopts");
    let u = c.update(1.0, &[], &two_groups());
    assert!(!u.reconfigured);
    // UGVs arriving later get clusters at once.
    let u = c.update(2.0, &two_ugvs(), &two_groups());
    assert!(u.reconfigured);
    assert_eq!(members(&u, "g1"), ids(&["a", "b"]));
}

#[test]
fn more_ugvs_than_uavs_leaves_some_clusters_empty() {
    let uavs = vec![ent("u1", 0.0, 0.0, 1.0), ent("u2", 10.0, 0.0, 1.0)];
    let ugvs = vec![
        ent("g1", 0.0, 0.0, 0.0),
        ent("g2", 10.0, 0.0, 0.0),
        ent("g3", 6.0, 5.0, 0.0),
        ent("g4", -5.0, -5.0, 0.0),
    ];
    for seed in 0..10 {
        let u = clusterer(stable(4, 1.0, 1.0), seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&u, "g1"), ids(&["u1"]));
        assert_eq!(members(&u, "g2"), ids(&["u2"]));
        assert!(members(&u, "g3").is_empty());
        assert!(members(&u, "g4").is_empty());
        assert_eq!(centre(&u, "g3"), Vec3::new(6.0, 5.0, 0.0));
        assert_eq!(centre(&u, "g4"), Vec3::new(-5.0, -5.0, 0.0));
        // Only g1 and g2 drive: 1 m each (the UAVs fly 1 m up).
        assert_relative_eq!(u.e_change, 2.0, epsilon = 1e-12);
        assert_eq!(u.inertia, 0.0);

        // The thesis rule pairs the idle UGVs with the nearest occupied
        // cluster: g3 with u2, g4 with u1.
        let t = clusterer(ClusterRule::Thesis, seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&t, "g3"), ids(&["u2"]));
        assert_eq!(members(&t, "g4"), ids(&["u1"]));
        assert!(t.unassigned.is_empty());
    }
}

#[test]
fn coincident_uavs_form_one_cluster() {
    let uavs: Vec<_> = (0..5)
        .map(|i| ent(&format!("u{i}"), 3.0, 3.0, 1.0))
        .collect();
    let ugvs = vec![ent("g1", 0.0, 0.0, 0.0), ent("g2", 10.0, 10.0, 0.0)];
    let all = ids(&["u0", "u1", "u2", "u3", "u4"]);
    for seed in 0..10 {
        let u = clusterer(stable(4, 1.0, 1.0), seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&u, "g1"), all);
        assert!(members(&u, "g2").is_empty());
        assert_eq!(centre(&u, "g2"), Vec3::new(10.0, 10.0, 0.0));
        assert_relative_eq!(u.e_change, 19f64.sqrt(), epsilon = 1e-12);
        assert_eq!(u.inertia, 0.0);

        let t = clusterer(ClusterRule::Thesis, seed).update(0.0, &ugvs, &uavs);
        assert_eq!(members(&t, "g1"), all);
        assert_eq!(members(&t, "g2"), all, "both UGVs share the only cluster");
    }
}

#[test]
fn joining_and_leaving_uavs_repair_the_current_configuration() {
    // A huge margin keeps the current configuration, so what we see is
    // the repair, not a switch.
    let mut c = clusterer(stable(2, 1.0e3, 0.0), 5);
    c.update(0.0, &two_ugvs(), &two_groups());

    let mut joined = two_groups();
    joined.push(ent("e", 11.0, 1.0, 0.0));
    let u = c.update(1.0, &two_ugvs(), &joined);
    assert!(!u.reconfigured, "a join moves no UAV between UGVs");
    assert_eq!(members(&u, "g2"), ids(&["c", "d", "e"]));
    assert_eq!(centre(&u, "g2"), Vec3::new(11.0, 1.0 / 3.0, 0.0));

    let left: Vec<_> = joined.into_iter().filter(|(id, _)| id != "a").collect();
    let u = c.update(2.0, &two_ugvs(), &left);
    assert!(!u.reconfigured, "a departure moves no UAV between UGVs");
    assert_eq!(members(&u, "g1"), ids(&["b"]));
    assert_eq!(centre(&u, "g1"), Vec3::new(2.0, 0.0, 0.0));
    // E_m = ‖(2,0,0) − (1,3,0)‖ + ‖(11,1/3,0) − (11,4,0)‖ = √10 + 11/3.
    assert_relative_eq!(u.e_maintain, 10f64.sqrt() + 11.0 / 3.0, epsilon = 1e-12);
}

#[test]
fn a_changed_ugv_set_rebuilds_the_configuration() {
    let mut c = clusterer(stable(2, 1.0e3, 1.0e3), 5);
    c.update(0.0, &two_ugvs(), &two_groups());
    let mut three = two_ugvs();
    three.push(ent("g3", 20.0, 0.0, 0.0));
    let u = c.update(0.1, &three, &two_groups());
    assert!(u.reconfigured, "rebuilt despite margin and hold time");
    assert_eq!(u.e_maintain, f64::INFINITY);
    assert_eq!(u.assignments.len(), 3);
    assert_eq!(c.last_switch_s(), Some(0.1));
    // Back to two UGVs: rebuilt again.
    let u = c.update(0.2, &two_ugvs(), &two_groups());
    assert!(u.reconfigured);
    assert_eq!(members(&u, "g1"), ids(&["a", "b"]));
}

#[test]
fn invalid_positions_and_duplicates_are_skipped_and_reported() {
    let mut uavs = two_groups();
    uavs.push(ent("nan", f64::NAN, 0.0, 0.0));
    uavs.push(ent("far", 0.0, 2.0 * MAX_ABS_COORDINATE_M, 0.0));
    uavs.push(ent("a", 100.0, 100.0, 0.0));
    let mut ugvs = two_ugvs();
    ugvs.push(ent("ginf", f64::INFINITY, 0.0, 0.0));

    for rule in [ClusterRule::Thesis, stable(2, 1.0, 1.0)] {
        let u = clusterer(rule, 0).update(0.0, &ugvs, &uavs);
        assert_eq!(
            u.rejected[0],
            InputError::NonFinite {
                role: Role::Ugv,
                id: "ginf".into(),
                position: [f64::INFINITY, 0.0, 0.0],
            }
        );
        // NaN != NaN, so check that entry by shape.
        assert!(
            matches!(&u.rejected[1], InputError::NonFinite { role: Role::Uav, id, position }
            if id == "nan" && position[0].is_nan())
        );
        assert_eq!(
            u.rejected[2],
            InputError::OutOfRange {
                role: Role::Uav,
                id: "far".into(),
                position: [0.0, 2.0e6, 0.0],
                limit_m: MAX_ABS_COORDINATE_M,
            }
        );
        assert_eq!(
            u.rejected[3],
            InputError::DuplicateId {
                role: Role::Uav,
                id: "a".into(),
            }
        );
        assert_eq!(u.rejected.len(), 4);
        assert_eq!(u.assignments.len(), 2);
        assert_eq!(members(&u, "g1"), ids(&["a", "b"]));
        assert_eq!(members(&u, "g2"), ids(&["c", "d"]));
    }
    let msg = InputError::NonFinite {
        role: Role::Uav,
        id: "u7".into(),
        position: [f64::NAN, 1.0, 2.0],
    }
    .to_string();
    assert_eq!(msg, "UAV \"u7\": position [NaN, 1.0, 2.0] is not finite");
}

#[test]
fn a_nan_clock_never_panics_and_blocks_switches() {
    let mut c = clusterer(stable(2, 0.0, 0.0), 0);
    let first = c.update(f64::NAN, &two_ugvs(), &two_groups());
    assert!(first.reconfigured, "the first update always adopts");
    let u = c.update(f64::NAN, &two_ugvs(), &b_moved());
    assert!(!u.reconfigured, "NaN - NaN >= 0 is false: hold not elapsed");
}

#[test]
fn input_order_does_not_matter() {
    let mut uavs = b_moved();
    uavs.push(ent("e", 5.0, 5.0, 1.0));
    let ugvs = vec![
        ent("g1", 1.0, 3.0, 0.0),
        ent("g2", 11.0, 4.0, 0.0),
        ent("g3", 5.0, 9.0, 0.0),
    ];
    let mut uavs_rev = uavs.clone();
    uavs_rev.reverse();
    let mut ugvs_rev = ugvs.clone();
    ugvs_rev.reverse();
    for rule in [ClusterRule::Thesis, stable(3, 0.5, 0.0)] {
        let mut a = clusterer(rule.clone(), 11);
        let mut b = clusterer(rule, 11);
        for t in 0..5 {
            let ua = a.update(f64::from(t), &ugvs, &uavs);
            let ub = b.update(f64::from(t), &ugvs_rev, &uavs_rev);
            let mut rev = ub.assignments.clone();
            rev.reverse();
            assert_eq!(ua.assignments, rev, "assignments come in input order");
            assert_eq!(ua.e_change, ub.e_change);
            assert_eq!(ua.reconfigured, ub.reconfigured);
        }
    }
}

#[test]
fn config_validation_names_field_and_value() {
    let mut cfg = ClusterConfig {
        rule: stable(1, -0.5, 1.0),
        max_iterations: 10,
        seed: 0,
    };
    let err = Clusterer::try_new(cfg.clone()).expect_err("negative margin");
    assert_eq!(err, ClusterConfigError::MarginM { value: -0.5 });
    assert_eq!(
        err.to_string(),
        "stable.margin_m must be finite and >= 0, got -0.5"
    );
    cfg.rule = stable(1, 0.5, f64::INFINITY);
    assert_eq!(
        cfg.validate().map_err(|e| e.to_string()),
        Err("stable.hold_time_s must be finite and >= 0, got inf".to_string())
    );
    cfg.rule = ClusterRule::Thesis;
    cfg.max_iterations = 0;
    assert_eq!(
        cfg.validate(),
        Err(ClusterConfigError::MaxIterations { value: 0 })
    );
    assert_eq!(ClusterConfig::default().validate(), Ok(()));
}

/// 12 UAVs hovering on a 5 m ring with ±1 cm of seeded position noise, three
/// UGVs parked on a 5 cm triangle at its centre: every partition into arcs
/// is (nearly) as good as any other.
fn ring_run(rule: ClusterRule, seed: u64) -> (usize, Vec<ClusterUpdate>) {
    const N: usize = 12;
    let ugvs: Vec<_> = (0..3)
        .map(|i| {
            let a = f64::from(i) * std::f64::consts::TAU / 3.0;
            ent(&format!("g{i}"), 0.05 * a.cos(), 0.05 * a.sin(), 0.0)
        })
        .collect();
    let mut noise = ChaCha8Rng::seed_from_u64(99);
    let mut c = clusterer(rule, seed);
    let mut switches = 0;
    let mut out = Vec::new();
    for t in 0..200 {
        let uavs: Vec<_> = (0..N)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / N as f64;
                let (dx, dy) = (
                    noise.random_range(-0.01..=0.01),
                    noise.random_range(-0.01..=0.01),
                );
                ent(
                    &format!("u{i:02}"),
                    5.0 * a.cos() + dx,
                    5.0 * a.sin() + dy,
                    1.0,
                )
            })
            .collect();
        let u = c.update(f64::from(t) * 0.1, &ugvs, &uavs);
        switches += usize::from(u.reconfigured);
        out.push(u);
    }
    (switches, out)
}

#[test]
fn thesis_rule_flip_flops_on_a_ring_and_the_stable_rule_does_not() {
    // Measured over seeds 0..8: thesis 46–59 switches in 200 updates,
    // stable exactly 1 (the first adoption).
    for seed in 0..8 {
        let (thesis, _) = ring_run(ClusterRule::Thesis, seed);
        let (stable_n, _) = ring_run(ClusterRule::Stable(StableParams::default()), seed);
        assert!(
            thesis >= 20,
            "seed {seed}: thesis switched only {thesis} times"
        );
        assert!(
            stable_n <= 1,
            "seed {seed}: stable switched {stable_n} times"
        );
    }
}

#[test]
fn same_seed_same_outputs_other_seed_other_outputs() {
    let (_, a) = ring_run(ClusterRule::Thesis, 42);
    let (_, b) = ring_run(ClusterRule::Thesis, 42);
    assert_eq!(a, b);
    let (_, c) = ring_run(ClusterRule::Thesis, 43);
    assert_ne!(a, c);
    let (_, s1) = ring_run(ClusterRule::Stable(StableParams::default()), 42);
    let (_, s2) = ring_run(ClusterRule::Stable(StableParams::default()), 42);
    assert_eq!(s1, s2);
}

/// A new coordinator that adopts the fleet's current assignment continues
/// from it: the first update is not a reconfiguration (E_m is finite), even
/// when the adopted split is not what a fresh start would choose, as long
/// as the alternative does not beat it by the margin.
#[test]
fn an_adopted_assignment_is_continued_not_restarted() {
    let ugvs = vec![ent("g1", 1.0, -1.0, 0.0), ent("g2", 11.0, -1.0, 0.0)];
    let uavs = two_groups();
    // The natural split, adopted: kept, finite E_m.
    let mut c = clusterer(stable(4, 0.5, 0.0), 3);
    c.adopt(&[
        ("g1".into(), ids(&["a", "b"])),
        ("g2".into(), ids(&["c", "d"])),
    ]);
    let u = c.update(0.0, &ugvs, &uavs);
    assert!(!u.reconfigured, "{u:?}");
    assert!(u.e_maintain.is_finite());
    assert_eq!(members(&u, "g1"), ids(&["a", "b"]));
    // A poor split, adopted with a margin larger than its excess: kept too.
    let mut c = clusterer(stable(4, 100.0, 0.0), 3);
    c.adopt(&[
        ("g1".into(), ids(&["a", "c"])),
        ("g2".into(), ids(&["b", "d"])),
    ]);
    let u = c.update(0.0, &ugvs, &uavs);
    assert!(!u.reconfigured);
    assert_eq!(members(&u, "g2"), ids(&["b", "d"]));
    // Without adoption the same clusterer starts over: a reconfiguration.
    let mut fresh = clusterer(stable(4, 100.0, 0.0), 3);
    assert!(fresh.update(0.0, &ugvs, &uavs).reconfigured);
}
