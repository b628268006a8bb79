//! The safety layer in the pure runner, on scenarios where the bare law
//! collides (docs/safety.md): with the filter on (the default) every pair
//! of UAVs stays at least the separation apart and every UAV clear of the
//! obstacles; with it off (`[safety] enabled = false`, `--no-safety`) the
//! same file collides, so these tests fail if the filter is bypassed.

use std::path::PathBuf;

use flockmesh_simbridge::metrics::{self, Metrics};
use flockmesh_simbridge::{simulate, Scenario};

fn scenario(file: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file);
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn metrics_of(s: &Scenario) -> Metrics {
    let run = simulate(s).unwrap_or_else(|e| panic!("{}: {e}", s.name()));
    metrics::compute(s, &run)
}

fn closest_uav(m: &Metrics) -> f64 {
    m.safety
        .closest_uav_pair
        .as_ref()
        .map(|p| p.min_distance_m)
        .expect("a UAV pair")
}

/// Both ways: the filter keeps `separation` where the bare law does not.
fn kept_apart(file: &str, duration_s: f64) -> (f64, f64) {
    let s = scenario(file).with_duration(duration_s).unwrap();
    let sep = s
        .safety(flockmesh_simbridge::scenario::AgentKind::Uav)
        .separation_m;
    let on = closest_uav(&metrics_of(&s));
    let off = closest_uav(&metrics_of(&s.clone().with_safety_enabled(false)));
    assert!(
        on >= sep,
        "{file}: with the filter two UAVs came within {on} m"
    );
    assert!(
        off < sep,
        "{file}: premise: the bare law should collide here, closest {off} m"
    );
    (on, off)
}

#[test]
fn merging_groups_do_not_collide() {
    let (on, off) = kept_apart("safety-groups-merge.toml", 20.0);
    eprintln!("safety-groups-merge: closest pair {on:.3} m with the filter, {off:.4} m bare");
}

#[test]
fn a_compact_flock_of_fifty_does_not_collapse_into_contact() {
    let (on, off) = kept_apart("safety-compact-50.toml", 10.0);
    eprintln!("safety-compact-50: closest pair {on:.3} m with the filter, {off:.4} m bare");
}

#[test]
fn a_wide_start_does_not_overshoot_into_contact() {
    let (on, off) = kept_apart("safety-wide-start.toml", 15.0);
    eprintln!("safety-wide-start: closest pair {on:.3} m with the filter, {off:.4} m bare");
}

#[test]
fn delayed_lossy_groups_stay_apart() {
    let (on, off) = kept_apart("safety-coord-delay-loss.toml", 120.0);
    eprintln!("safety-coord-delay-loss: closest pair {on:.3} m with the filter, {off:.4} m bare");
}

/// 6.1.4.2, the sphere on the path: the bare law flies 8 cm into it; the
/// filter keeps every UAV's centre `obstacle_margin_m` off its surface.
#[test]
fn no_uav_reaches_the_sphere_on_its_path() {
    let s = scenario("6.1.4.2-obstacle-on-path.toml");
    let margin = s
        .safety(flockmesh_simbridge::scenario::AgentKind::Uav)
        .obstacle_margin_m;
    let surface = |m: &Metrics| {
        m.obstacles
            .as_ref()
            .expect("obstacles")
            .pairs
            .iter()
            .map(|p| p.min_distance_m)
            .fold(f64::INFINITY, f64::min)
    };
    let on = surface(&metrics_of(&s));
    let off = surface(&metrics_of(&s.clone().with_safety_enabled(false)));
    assert!(
        on >= margin,
        "with the filter a UAV came {on} m from the surface"
    );
    assert!(
        off < 0.0,
        "premise: the bare law enters the sphere, got {off} m"
    );
}

/// Closest pair of each kind, and the closest approach of a UAV's centre
/// to an obstacle's surface (infinite where there is none).
fn closest(m: &Metrics) -> (f64, f64, f64) {
    let pair = |p: &Option<metrics::InterAgentMetrics>| {
        p.as_ref().map_or(f64::INFINITY, |p| p.min_distance_m)
    };
    let surface = m.obstacles.as_ref().map_or(f64::INFINITY, |o| {
        o.pairs
            .iter()
            .map(|p| p.min_distance_m)
            .fold(f64::INFINITY, f64::min)
    });
    (
        pair(&m.safety.closest_uav_pair),
        pair(&m.safety.closest_ugv_pair),
        surface,
    )
}

/// Checks whose outcome the thesis's clustering rule leaves to chance: in
/// 6.2.5.2 it reassigns the clusters at most ticks, and whether the final
/// instant catches a UGV between clusters is a coin flip (seeds 1-20: 4
/// fail bare, 7 with the filter, whose one small nudge at 1.5 s changes
/// every later reassignment). simbridge/tests/thesis.rs lists it.
const CHAOTIC: &[(&str, &str)] = &[(
    "6.2.5.2-real-uav-ugv-2.toml",
    "ugv_cluster_error_final_max_m",
)];

/// Every shipped scenario both ways (the first 60 s of the long ones):
/// with the filter no two robots of a kind come closer than the separation
/// and no UAV closer to an obstacle than its margin; where the bare law is
/// already safe, the final formation error moves by at most 1 mm or 10 %
/// and every `[expect]` check that passes bare passes filtered.
#[test]
fn every_shipped_scenario_both_ways() {
    use flockmesh_simbridge::scenario::AgentKind;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.ends_with(".toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 25, "scenarios: {files:?}");
    let mut unchanged = 0;
    for file in &files {
        let full = scenario(file);
        let s = if full.duration_s() > 60.0 {
            full.with_duration(60.0).unwrap()
        } else {
            full
        };
        let uav = s.safety(AgentKind::Uav).clone();
        let ugv = s.safety(AgentKind::Ugv).clone();
        let on = metrics_of(&s);
        let off = metrics_of(&s.clone().with_safety_enabled(false));
        let (uav_on, ugv_on, surface_on) = closest(&on);
        let (uav_off, ugv_off, surface_off) = closest(&off);
        assert!(
            uav_on >= uav.separation_m,
            "{file}: UAVs {uav_on} m apart with the filter"
        );
        assert!(
            ugv_on >= ugv.separation_m,
            "{file}: UGVs {ugv_on} m apart with the filter"
        );
        assert!(
            surface_on >= uav.obstacle_margin_m,
            "{file}: a UAV {surface_on} m from an obstacle with the filter"
        );
        let bare_safe = uav_off >= uav.separation_m
            && ugv_off >= ugv.separation_m
            && surface_off >= uav.obstacle_margin_m;
        if !bare_safe {
            continue;
        }
        if let (Some(a), Some(b)) = (
            on.formation.as_ref().and_then(|f| f.error_final_mean_m),
            off.formation.as_ref().and_then(|f| f.error_final_mean_m),
        ) {
            assert!(
                (a - b).abs() <= 0.001_f64.max(0.1 * b),
                "{file}: formation error {a} with the filter, {b} bare"
            );
        }
        for (c_on, c_off) in on.checks.iter().zip(&off.checks) {
            assert_eq!(c_on.name, c_off.name);
            if CHAOTIC.contains(&(file.as_str(), c_on.name)) {
                continue;
            }
            assert!(
                c_on.passed || !c_off.passed,
                "{file}: {} passes bare ({:?}) but fails with the filter ({:?})",
                c_on.name,
                c_off.value,
                c_on.value
            );
        }
        unchanged += 1;
    }
    // The premise: most shipped scenarios are safe under the bare law.
    assert!(unchanged >= 20, "only {unchanged} bare-safe scenarios");
}

/// Where the bare law is already safe the filter leaves the outcome: the
/// final formation error moves by at most 1 mm or 10 %.
#[test]
fn safe_runs_keep_their_outcome() {
    for file in [
        "6.1.1.1-free-formation.toml",
        "6.1.3-formation-flocking.toml",
        "6.2.3-real-flocking.toml",
        "B.2.1-five-uav-formation.toml",
        "coord-3ugv-12uav.toml",
    ] {
        let s = scenario(file);
        let on = metrics_of(&s);
        let off = metrics_of(&s.clone().with_safety_enabled(false));
        let e = |m: &Metrics| {
            m.formation
                .as_ref()
                .and_then(|f| f.error_final_mean_m)
                .unwrap()
        };
        let (a, b) = (e(&on), e(&off));
        assert!(
            (a - b).abs() <= 0.001_f64.max(0.1 * b),
            "{file}: formation error {a} with the filter, {b} bare"
        );
        assert!(
            on.all_checks_passed,
            "{file}: a check fails with the filter"
        );
    }
}
