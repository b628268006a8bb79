//! The thesis's chapter 6 and appendix B outcomes, checked on every scenario
//! file in `scenarios/` (pure runner, in memory).
//!
//! Each file's `[expect]` table states the thesis's outcome as bounds; a
//! scenario test runs the file to its end and requires every check to pass,
//! except the ones listed in [`DIVERGENCES`]: outcomes the thesis reports
//! that this implementation of its law does not reproduce, each with the
//! reason (docs/thesis-reproduction.md has the evidence). A listed
//! divergence that starts passing fails the test too, so the list and the
//! document cannot silently go stale.
//!
//! Further tests check what the bounds alone do not: the orientation moves
//! most of the way to its reference, a four-UAV lattice cannot meet every
//! pair while the square shape can, the disturbed and the pushed formations
//! recover, a single UGV follows the UAV centroid, and the thesis and stable
//! clustering rules compared on 6.1.5 and 6.2.5.2.
//!
//! Every run is seeded, so every figure printed here is reproducible.

use std::path::{Path, PathBuf};

use flockmesh_simbridge::metrics::{self, Metrics};
use flockmesh_simbridge::scenario::AgentKind;
use flockmesh_simbridge::{simulate, Run, Scenario};

/// Every scenario file; [`every_scenario_file_is_tested`] keeps this list
/// equal to the folder's contents.
const FILES: &[&str] = &[
    "ops-takeoff-rendezvous-land.toml",
    "6.1.1.1-free-formation.toml",
    "6.1.1.2-free-formation-noisy.toml",
    "6.1.2-formation-orientation.toml",
    "6.1.3-formation-flocking.toml",
    "6.1.4.1-obstacle-beside-path.toml",
    "6.1.4.2-obstacle-on-path.toml",
    "6.1.5-uav-ugv.toml",
    "6.2.1.1-real-free-formation.toml",
    "6.2.1.2-real-disturbance.toml",
    "6.2.2-real-orientation.toml",
    "6.2.3-real-flocking.toml",
    "6.2.4.1-real-static-obstacle.toml",
    "6.2.4.2-real-moving-obstacle.toml",
    "6.2.5.1-real-uav-ugv-1.toml",
    "6.2.5.2-real-uav-ugv-2.toml",
    "B.1.1-three-uav-formation.toml",
    "B.1.2-three-uav-orientation.toml",
    "B.2.1-five-uav-formation.toml",
    "B.2.2-five-uav-orientation.toml",
    "demo-quick.toml",
    "coord-3ugv-12uav.toml",
    "coord-3ugv-12uav-faults.toml",
    "scale-200uav-10ugv.toml",
    "safety-compact-50.toml",
    "safety-coord-delay-loss.toml",
    "safety-groups-merge.toml",
    "safety-wide-start.toml",
    "flock-50-compact.toml",
    "product-6.1.2-orientation.toml",
    "product-6.1.3-formation-flocking.toml",
    "product-6.1.4.2-obstacle-on-path.toml",
    "product-6.1.5-uav-ugv.toml",
    "product-6.2.2-orientation.toml",
    "product-6.2.5.1-uav-ugv.toml",
    "product-B.1.2-orientation.toml",
    "product-B.2.2-orientation.toml",
    "product-coord-3ugv-12uav.toml",
];

/// A thesis outcome (one `[expect]` check of one scenario) that is not
/// reproduced.
struct Divergence {
    scenario: &'static str,
    check: &'static str,
    why: &'static str,
}

const ORIENTATION_WHY: &str = "the integral term c3_alpha*∫e_i dt, holding the formation against \
    the navigation squeeze, also cancels the tangential orientation term, leaving a residual \
    that grows with the initial orientation error (with c3_alpha = 0 the error goes to 0.03 deg \
    but the formation error to 0.11 m)";

/// The thesis outcomes this implementation does not reproduce.
const DIVERGENCES: &[Divergence] = &[
    Divergence {
        scenario: "6.1.2",
        check: "orientation_error_final_max_deg",
        why: ORIENTATION_WHY,
    },
    Divergence {
        scenario: "6.2.2",
        check: "orientation_error_final_max_deg",
        why: ORIENTATION_WHY,
    },
    Divergence {
        scenario: "B.1.2",
        check: "orientation_error_final_max_deg",
        why: ORIENTATION_WHY,
    },
    Divergence {
        scenario: "B.2.2",
        check: "orientation_error_final_max_deg",
        why: ORIENTATION_WHY,
    },
    Divergence {
        scenario: "6.1.4.2",
        check: "goal_error_final_min_m",
        why: "the flock does not get stuck: the beta gradient c1_beta*phi_beta*n_ik vanishes at the \
              surface (n_ik = sigma_eps(q_hat - q_i) shrinks with the distance), so with c1_beta 0.3 \
              the formation drags the front UAVs through the obstacle and reaches the goal",
    },
    Divergence {
        scenario: "6.1.4.2",
        check: "obstacle_clearance_min_m",
        why: "same cause: UAVs cross the obstacle's surface (clearance about -0.38 m); no c1_beta \
              from 0.3 to 30 and no approach geometry tried holds the flock for the run",
    },
    Divergence {
        scenario: "6.2.5.2",
        check: "ugv_cluster_error_final_max_m",
        why: "the thesis rule reassigns the clusters at most ticks and the final instant often \
              catches a UGV on its way to a new cluster: over seeds 1-20 the check fails for 4 \
              with the bare law and 7 with the safety filter (which nudges one UAV at 1.5 s and so \
              changes every later reassignment); seed 1 ends 0.53 m off with the filter, 0.13 m bare. \
              The stable rule holds its clusters (clustering_rules test)",
    },
];

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn load(file: &str) -> Scenario {
    let path = scenarios_dir().join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The scenario with `from` replaced by `to` in its text (how tests
/// override a field the library has no setter for).
fn load_with(file: &str, from: &str, to: &str) -> Scenario {
    let path = scenarios_dir().join(file);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    assert!(text.contains(from), "{file} does not contain `{from}`");
    let text = text.replace(from, to);
    Scenario::from_toml_str(&text, &format!("{file} with `{to}`"))
        .unwrap_or_else(|e| panic!("{file} with `{to}`: {e}"))
}

fn run(scenario: &Scenario) -> (Run, Metrics) {
    let run = simulate(scenario).unwrap_or_else(|e| panic!("{}: {e}", scenario.name()));
    let m = metrics::compute(scenario, &run);
    (run, m)
}

/// Runs one file and checks its `[expect]` against [`DIVERGENCES`].
fn check_file(file: &str) -> Metrics {
    let scenario = load(file);
    let name = scenario.name().to_string();
    let (_, m) = run(&scenario);
    assert!(
        !m.checks.is_empty(),
        "{file}: [expect] states no outcome to check"
    );
    let mut problems = Vec::new();
    for c in &m.checks {
        let listed = DIVERGENCES
            .iter()
            .find(|d| d.scenario == name && d.check == c.name);
        let value = c.value.map_or("none".to_string(), |v| format!("{v:.4}"));
        match (c.passed, listed) {
            (true, None) => println!(
                "{name}: PASS {} = {value} {} {}",
                c.name, c.comparison, c.bound
            ),
            (false, Some(d)) => println!(
                "{name}: NOT REPRODUCED {} = {value} (thesis: {} {}): {}",
                c.name, c.comparison, c.bound, d.why
            ),
            (false, None) => problems.push(format!(
                "{} = {value}, expected {} {}",
                c.name, c.comparison, c.bound
            )),
            (true, Some(_)) => problems.push(format!(
                "{} = {value} now passes ({} {}): remove it from DIVERGENCES and update \
                 docs/thesis-reproduction.md",
                c.name, c.comparison, c.bound
            )),
        }
    }
    assert!(problems.is_empty(), "{file}: {}", problems.join("; "));
    m
}

macro_rules! scenario_tests {
    ($($test:ident => $file:literal,)*) => {
        $(
            #[test]
            fn $test() {
                check_file($file);
            }
        )*
    };
}

scenario_tests! {
    s6_1_1_1_square_formation_converges => "6.1.1.1-free-formation.toml",
    s6_1_1_2_square_formation_survives_large_noise => "6.1.1.2-free-formation-noisy.toml",
    s6_1_2_square_formation_with_orientation => "6.1.2-formation-orientation.toml",
    s6_1_3_square_formation_flocks_to_the_goal => "6.1.3-formation-flocking.toml",
    s6_1_4_1_flock_passes_the_obstacle_keeping_d_obs => "6.1.4.1-obstacle-beside-path.toml",
    s6_1_4_2_obstacle_on_the_path => "6.1.4.2-obstacle-on-path.toml",
    s6_1_5_ugvs_follow_their_clusters => "6.1.5-uav-ugv.toml",
    s6_2_1_1_triangle_converges => "6.2.1.1-real-free-formation.toml",
    s6_2_1_2_triangle_recovers_from_a_kick => "6.2.1.2-real-disturbance.toml",
    s6_2_2_triangle_with_orientation => "6.2.2-real-orientation.toml",
    s6_2_3_triangle_flocks_to_the_goal => "6.2.3-real-flocking.toml",
    s6_2_4_1_triangle_keeps_clear_of_a_static_obstacle => "6.2.4.1-real-static-obstacle.toml",
    s6_2_4_2_triangle_survives_a_jumping_obstacle => "6.2.4.2-real-moving-obstacle.toml",
    s6_2_5_1_one_ugv_follows_the_flock => "6.2.5.1-real-uav-ugv-1.toml",
    s6_2_5_2_two_ugvs_follow_their_clusters => "6.2.5.2-real-uav-ugv-2.toml",
    b_1_1_three_uav_formation => "B.1.1-three-uav-formation.toml",
    b_1_2_three_uav_orientation => "B.1.2-three-uav-orientation.toml",
    b_2_1_five_uav_pentagon => "B.2.1-five-uav-formation.toml",
    b_2_2_five_uav_orientation => "B.2.2-five-uav-orientation.toml",
    demo_quick_smoke => "demo-quick.toml",
    coord_three_ugvs_shadow_three_groups => "coord-3ugv-12uav.toml",
    coord_faults_file_runs_pure => "coord-3ugv-12uav-faults.toml",
    scale_fifty_groups_and_ten_ugvs => "scale-200uav-10ugv.toml",
    product_6_1_2_square_turns_to_its_reference => "product-6.1.2-orientation.toml",
    product_6_1_4_2_flock_goes_round_the_obstacle => "product-6.1.4.2-obstacle-on-path.toml",
    product_6_1_5_ugvs_hold_their_stations_with_table_6_2_gains => "product-6.1.5-uav-ugv.toml",
    product_6_2_2_triangle_turns_to_its_reference => "product-6.2.2-orientation.toml",
    product_6_2_5_1_one_ugv_follows_the_triangle => "product-6.2.5.1-uav-ugv.toml",
    product_b_1_2_triangle_turns_to_its_reference => "product-B.1.2-orientation.toml",
    product_b_2_2_pentagon_turns_to_its_reference => "product-B.2.2-orientation.toml",
    product_coord_groups_stay_apart_for_ten_minutes => "product-coord-3ugv-12uav.toml",
    product_6_1_3_square_flocks_to_the_goal => "product-6.1.3-formation-flocking.toml",
    ops_the_fleet_takes_off_and_lands_one_on_its_ugv => "ops-takeoff-rendezvous-land.toml",
}

#[test]
fn every_scenario_file_is_tested() {
    let mut on_disk: Vec<String> = std::fs::read_dir(scenarios_dir())
        .expect("the scenarios folder exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = FILES.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(on_disk, listed, "scenarios/ and FILES differ");
}

#[test]
fn every_divergence_names_a_scenario_and_a_stated_bound() {
    for d in DIVERGENCES {
        let file = FILES
            .iter()
            .find(|f| load(f).name() == d.scenario)
            .unwrap_or_else(|| panic!("no scenario named {}", d.scenario));
        let s = load(file);
        let e = s.expect();
        let stated = match d.check {
            "orientation_error_final_max_deg" => e.orientation_error_final_max_deg.is_some(),
            "goal_error_final_min_m" => e.goal_error_final_min_m.is_some(),
            "obstacle_clearance_min_m" => e.obstacle_clearance_min_m.is_some(),
            "ugv_cluster_error_final_max_m" => e.ugv_cluster_error_final_max_m.is_some(),
            "min_inter_agent_distance_min_m" => e.min_inter_agent_distance_min_m.is_some(),
            other => panic!("unexpected check name {other}"),
        };
        assert!(stated, "{} does not state {}", d.scenario, d.check);
    }
}

/// Where the orientation bound is not met, the formation still turns most
/// of the way: the final error is at most a quarter of the initial one.
#[test]
fn orientation_turns_most_of_the_way_to_the_reference() {
    for file in [
        "6.1.2-formation-orientation.toml",
        "6.2.2-real-orientation.toml",
        "B.1.2-three-uav-orientation.toml",
        "B.2.2-five-uav-orientation.toml",
    ] {
        let (_, m) = run(&load(file));
        let initial = m.series.orientation_error_deg[0].expect("an orientation error at t = 0");
        let o = m.orientation.as_ref().expect("orientation metrics");
        println!(
            "{file}: orientation error {initial:.1} deg at t = 0, {:.2} deg at the end",
            o.error_final_deg
        );
        assert!(
            initial.abs() > 40.0,
            "{file}: the start should need a real turn"
        );
        assert!(
            o.error_final_abs_deg <= 0.25 * initial.abs(),
            "{file}: {:.2} deg left of {initial:.1} deg",
            o.error_final_abs_deg
        );
    }
}

/// The reason the four-UAV scenarios use the square shape: with r = 3.5 m
/// every pair is a neighbour, and four points in a plane cannot all be d
/// apart, so the lattice ends far from d where the shape (√2·d diagonals)
/// converges.
#[test]
fn four_uav_lattice_cannot_meet_every_pair_but_the_square_can() {
    let file = "6.1.1.1-free-formation.toml";
    let (_, shape) = run(&load(file));
    let lattice = load_with(
        file,
        "kind = \"shape\"\nshape = \"square\"",
        "kind = \"lattice\"",
    );
    let (_, lat) = run(&lattice);
    let err = |m: &Metrics| {
        m.formation
            .as_ref()
            .and_then(|f| f.error_final_mean_m)
            .expect("a final formation error")
    };
    println!(
        "6.1.1.1 final mean distance error: square shape {:.4} m, lattice {:.4} m",
        err(&shape),
        err(&lat)
    );
    assert!(err(&shape) < 0.005, "square: {:.4} m", err(&shape));
    assert!(
        err(&lat) > 10.0 * err(&shape),
        "lattice: {:.4} m",
        err(&lat)
    );
}

fn max_over(t: &[f64], v: &[Option<f64>], from_s: f64, to_s: f64) -> f64 {
    t.iter()
        .zip(v)
        .filter(|(t, _)| **t >= from_s && **t < to_s)
        .filter_map(|(_, v)| *v)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// 6.2.1.2: the kick breaks the formation, which then recovers.
#[test]
fn kicked_triangle_breaks_then_recovers() {
    let (_, m) = run(&load("6.2.1.2-real-disturbance.toml"));
    let s = &m.series;
    let at_start = s.formation_error_mean_m[0].expect("an error at t = 0");
    let peak = max_over(&s.t, &s.formation_error_mean_m, 0.0, 5.0);
    let last = m
        .formation
        .as_ref()
        .and_then(|f| f.error_final_mean_m)
        .expect("final error");
    println!(
        "6.2.1.2 formation error: {at_start:.4} m at t = 0, peak {peak:.3} m, final {last:.5} m"
    );
    assert!(
        at_start < 0.01,
        "the run starts in formation: {at_start:.4} m"
    );
    assert!(
        peak > 0.1,
        "the kick should break the formation: peak {peak:.3} m"
    );
    assert!(last < 0.01, "recovered: {last:.5} m");
}

/// 6.2.4.2: every jump lands the obstacle inside d_obs of a UAV; the
/// formation gives way, pushes the UAVs back out to about d_obs before the
/// next jump, and closes up again once the obstacle has gone (80 s).
#[test]
fn jumping_obstacle_pushes_the_triangle_which_then_recovers() {
    let scenario = load("6.2.4.2-real-moving-obstacle.toml");
    let d_obs = scenario.gains_uav().d_obs;
    let (run, m) = run(&scenario);
    let dt = scenario.dt_s();
    let nearest = |t_s: f64| -> f64 {
        let tick = &run.ticks[(t_s / dt).round() as usize];
        tick.agents
            .iter()
            .zip(&run.agents)
            .filter(|(_, info)| info.kind == AgentKind::Uav)
            .map(|(a, _)| tick.obstacles[0].surface_distance(&a.q))
            .fold(f64::INFINITY, f64::min)
    };
    for jump_s in [20.0, 35.0, 50.0, 65.0] {
        let landed = nearest(jump_s + dt);
        let later = nearest(jump_s + 14.0);
        println!(
            "6.2.4.2 jump at {jump_s} s: nearest UAV {landed:.3} m from the surface, {later:.3} m 14 s later (d_obs {d_obs:.2} m)"
        );
        assert!(
            landed < d_obs,
            "the jump at {jump_s} s should land inside d_obs: {landed:.3} m"
        );
        assert!(
            landed > 0.0,
            "the jump at {jump_s} s lands on a UAV: {landed:.3} m"
        );
        assert!(
            later > d_obs - 0.06,
            "not pushed out after the jump at {jump_s} s: {later:.3} m"
        );
    }
    let s = &m.series;
    let pushed = max_over(&s.t, &s.formation_error_mean_m, 20.0, 80.0);
    let last = m
        .formation
        .as_ref()
        .and_then(|f| f.error_final_mean_m)
        .expect("final error");
    println!(
        "6.2.4.2 formation error: peak {pushed:.3} m while the obstacle jumps, final {last:.5} m"
    );
    assert!(
        pushed > 0.03,
        "the jumps should deform the triangle: {pushed:.3} m"
    );
    assert!(last < 0.01, "recovered: {last:.5} m");
}

/// 6.2.5.1: with one UGV the cluster is the whole flock ("the cluster, in
/// this case, corresponds to the centroid of the three UAV formation").
#[test]
fn single_ugv_cluster_is_the_whole_flock() {
    let (run, _) = run(&load("6.2.5.1-real-uav-ugv-1.toml"));
    let uavs: Vec<usize> = (0..run.agents.len())
        .filter(|&i| run.agents[i].kind == AgentKind::Uav)
        .collect();
    assert_eq!(uavs.len(), 3);
    for tick in &run.ticks {
        assert_eq!(tick.clusters.len(), 1, "tick {}", tick.tick);
        assert_eq!(tick.clusters[0].members, uavs, "tick {}", tick.tick);
    }
}

/// The scenario with its cluster rule replaced by `rule`.
fn with_rule(file: &str, rule: &str) -> Scenario {
    let text = std::fs::read_to_string(scenarios_dir().join(file))
        .unwrap_or_else(|e| panic!("reading {file}: {e}"));
    let from = ["thesis", "stable"]
        .iter()
        .map(|r| format!("cluster_rule = \"{r}\""))
        .find(|f| text.contains(f.as_str()))
        .unwrap_or_else(|| panic!("{file} states no cluster_rule"));
    load_with(file, &from, &format!("cluster_rule = \"{rule}\""))
}

struct RuleFigures {
    reconfigurations: u64,
    mean_ugv_error_m: f64,
    shared_ticks: usize,
}

/// Runs `file` under one cluster rule and sums up the clustering.
fn rule_figures(file: &str, rule: &str) -> RuleFigures {
    let (run, m) = run(&with_rule(file, rule));
    let errors: Vec<f64> = m
        .ugvs
        .iter()
        .filter_map(|u| u.mean_error_second_half_m)
        .collect();
    assert_eq!(
        errors.len(),
        m.ugvs.len(),
        "{file} ({rule}): a UGV without a cluster"
    );
    // Ticks at which two UGVs follow clusters sharing a UAV: the thesis
    // rule's per-UGV minimum allows it, the optimal matching must not.
    let shared_ticks = run
        .ticks
        .iter()
        .filter(|t| {
            t.clusters.iter().enumerate().any(|(a, ca)| {
                t.clusters[a + 1..]
                    .iter()
                    .any(|cb| ca.members.iter().any(|m| cb.members.contains(m)))
            })
        })
        .count();
    RuleFigures {
        reconfigurations: m
            .clusters
            .as_ref()
            .expect("cluster metrics")
            .reconfigurations,
        mean_ugv_error_m: errors.iter().sum::<f64>() / errors.len() as f64,
        shared_ticks,
    }
}

/// The thesis rule and the stable rule on the same scenario: reconfigurations
/// (the first assignment included) and the mean over UGVs of the mean
/// UGV-to-cluster distance error over the second half of the run.
fn compare_rules(file: &str) {
    let thesis = rule_figures(file, "thesis");
    let stable = rule_figures(file, "stable");
    let ratio = thesis.reconfigurations as f64 / stable.reconfigurations.max(1) as f64;
    println!(
        "{file}: reconfigurations thesis {} / stable {} (ratio {ratio:.1}); mean UGV-to-cluster error \
         thesis {:.4} m / stable {:.4} m; ticks with a shared UAV thesis {} / stable {}",
        thesis.reconfigurations,
        stable.reconfigurations,
        thesis.mean_ugv_error_m,
        stable.mean_ugv_error_m,
        thesis.shared_ticks,
        stable.shared_ticks
    );
    println!(
        "{file}: 'stable reconfigures at least 10x less often with no worse UGV error': {}",
        if ratio >= 10.0 && stable.mean_ugv_error_m <= thesis.mean_ugv_error_m {
            "met"
        } else {
            "NOT met (docs/thesis-reproduction.md)"
        }
    );
    assert!(
        stable.reconfigurations < thesis.reconfigurations,
        "{file}: stable {} vs thesis {}",
        stable.reconfigurations,
        thesis.reconfigurations
    );
    assert_eq!(
        stable.shared_ticks, 0,
        "{file}: the stable rule shared a UAV"
    );
    assert!(
        thesis.shared_ticks > 0,
        "{file}: the thesis rule never shared a UAV here, so the scenario does not show its weakness"
    );
}

#[test]
fn stable_rule_reconfigures_less_than_the_thesis_rule_on_6_1_5() {
    compare_rules("6.1.5-uav-ugv.toml");
}

#[test]
fn stable_rule_reconfigures_less_than_the_thesis_rule_on_6_2_5_2() {
    compare_rules("6.2.5.2-real-uav-ugv-2.toml");
}

/// 6.1.5 runs with UGV c3_alpha = 0, a deliberate deviation from Table
/// 6.2's 0.09. With the stated 0.09 the UGV's integral winds up while it
/// follows the moving cluster and parks it on the cluster centre, where the
/// repulsion vanishes (n_ij = 0 at zero separation), so it never gets back
/// out to d_ugv: the documented divergence, under either rule.
#[test]
fn ugv_integral_parks_the_ugv_on_its_cluster_centre_on_6_1_5() {
    let file = "6.1.5-uav-ugv.toml";
    let (_, m) = run(&load(file));
    for u in &m.ugvs {
        let e = u.final_error_m.expect("a final UGV error");
        assert!(e < 0.02, "{file} (c3_alpha 0): {} error {e:.4} m", u.ugv);
    }
    for rule in ["stable", "thesis"] {
        let text = std::fs::read_to_string(scenarios_dir().join(file)).expect("6.1.5 is readable");
        let trapped = text
            .replace("c3_alpha = 0.0\n", "c3_alpha = 0.09\n")
            .replace(
                "cluster_rule = \"stable\"",
                &format!("cluster_rule = \"{rule}\""),
            );
        let s = Scenario::from_toml_str(&trapped, "6.1.5 with UGV c3_alpha 0.09")
            .expect("the variant parses");
        assert_eq!(s.gains_ugv().c3_alpha, 0.09, "the override took");
        let (_, m) = run(&s);
        let parked: Vec<(String, f64)> = m
            .ugvs
            .iter()
            .map(|u| (u.ugv.clone(), u.final_distance_m.expect("a final distance")))
            .collect();
        println!("6.1.5 ({rule}, UGV c3_alpha 0.09): final UGV-to-cluster distances {parked:?}");
        assert!(
            parked.iter().any(|(_, d)| *d < 0.1),
            "{rule}: no UGV parked on its centre with c3_alpha 0.09: {parked:?}"
        );
    }
}
