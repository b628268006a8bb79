//! The product law (`law = "flockmesh"`) in the pure runner: one flock of
//! many UAVs from a compact scattered 3-D start forms one quasi-lattice,
//! where the thesis's law collapses (k = 7) or fragments (k = 1.2).
//! The safety filter is off here: the lattice must keep its spacing by
//! itself (docs/product-law.md).

use std::path::PathBuf;

use flockmesh_agent::law::Vec3;
use flockmesh_simbridge::runner::Run;
use flockmesh_simbridge::scenario::AgentKind;
use flockmesh_simbridge::{simulate, Scenario};

const D: f64 = 0.5;

/// A jittered `nx × ny × nz` grid of spacing 0.45 m (0.9·d), seeded
/// jitter of ±5 cm, `n` UAVs, no goal, the filter off.
fn compact_flock(law: &str, n: usize, k: f64, duration_s: f64) -> Scenario {
    flock_with(law, n, k, duration_s, None)
}

/// The same with a goal `offset` from the start's centroid (c1γ 0.25,
/// c2γ 1.0), or none.
fn flock_with(law: &str, n: usize, k: f64, duration_s: f64, offset: Option<[f64; 3]>) -> Scenario {
    let side = (n as f64).cbrt().ceil() as usize;
    let mut text = format!(
        "[scenario]\nname = \"flock-{law}-{n}-k{k}\"\ntitle = \"compact flock\"\n\
         source = \"simbridge/tests/product_law.rs\"\nnotes = \"generated\"\n\
         dt_s = 0.02\nduration_s = {duration_s:?}\nseed = 1\nneighbour_delay_ticks = 0\n\n\
         [gains.uav]\nlaw = \"{law}\"\nk = {k:?}\nd = {D:?}\nc1_gamma = 0.25\nc2_gamma = 1.0\n\n\
         [formation]\nkind = \"lattice\"\n\n[safety]\nenabled = false\n\n\
         [noise]\nmean = 0.0\nstd_dev = 0.001\n\n[limits.uav]\nmax_speed = 1.0\n\n\
         [models]\nuav = \"zoh\"\n\n"
    );
    // A small LCG: the start is part of the test, not of the simulator.
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut jitter = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.1
    };
    let mut centroid = [0.0; 3];
    for i in 0..n {
        let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
        let q = [
            0.45 * x as f64 + jitter(),
            0.45 * y as f64 + jitter(),
            1.0 + 0.45 * z as f64 + jitter(),
        ];
        for (c, v) in centroid.iter_mut().zip(q) {
            *c += v / n as f64;
        }
        text.push_str(&format!(
            "[[agents]]\nid = \"uav{i:03}\"\nkind = \"uav\"\nq = [{:?}, {:?}, {:?}]\n\n",
            q[0], q[1], q[2]
        ));
    }
    if let Some(o) = offset {
        text.push_str(&format!(
            "[goal]\nq = [{:?}, {:?}, {:?}]\np = [0.0, 0.0, 0.0]\n\n",
            centroid[0] + o[0],
            centroid[1] + o[1],
            centroid[2] + o[2]
        ));
    }
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(format!("flock-{law}-{n}-k{k}-{}.toml", offset.is_some()));
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Closest pair over the whole run; mean and largest nearest-neighbour
/// distance at the end.
struct Lattice {
    closest: f64,
    nn_mean: f64,
    nn_max: f64,
    /// Connected groups at the end, robots linked within 1.2·d.
    components: usize,
}

fn lattice(run: &Run) -> Lattice {
    let mut closest = f64::INFINITY;
    let nearest = |t: &flockmesh_simbridge::runner::TickRecord, i: usize| {
        t.agents
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, b)| (b.q - t.agents[i].q).norm())
            .fold(f64::INFINITY, f64::min)
    };
    for t in &run.ticks {
        for i in 0..t.agents.len() {
            closest = closest.min(nearest(t, i));
        }
    }
    let last = run.ticks.last().expect("ticks");
    let nn: Vec<f64> = (0..last.agents.len()).map(|i| nearest(last, i)).collect();
    let n = last.agents.len();
    let mut group: Vec<Option<usize>> = vec![None; n];
    let mut components = 0;
    for start in 0..n {
        if group[start].is_some() {
            continue;
        }
        let mut stack = vec![start];
        group[start] = Some(components);
        while let Some(i) = stack.pop() {
            let here = last.agents[i].q;
            for (j, g) in group.iter_mut().enumerate() {
                if g.is_none() && (last.agents[j].q - here).norm() <= 1.2 * D {
                    *g = Some(components);
                    stack.push(j);
                }
            }
        }
        components += 1;
    }
    Lattice {
        closest,
        nn_mean: nn.iter().sum::<f64>() / nn.len() as f64,
        nn_max: nn.iter().cloned().fold(0.0, f64::max),
        components,
    }
}

/// The bar for one quasi-lattice: closest pair ≥ 0.5·d, mean NN
/// within 10 % of d, no NN above 1.2·d, one group.
fn assert_one_lattice(l: &Lattice, what: &str) {
    eprintln!(
        "{what}: closest {:.3} m, final NN mean {:.4} m, max {:.4} m, {} group(s)",
        l.closest, l.nn_mean, l.nn_max, l.components
    );
    assert!(l.closest >= 0.5 * D, "{what}: closest pair {} m", l.closest);
    assert!(
        (l.nn_mean - D).abs() <= 0.1 * D,
        "{what}: mean nearest neighbour {} m",
        l.nn_mean
    );
    assert!(
        l.nn_max <= 1.2 * D,
        "{what}: a UAV ends {} m from its nearest",
        l.nn_max
    );
    assert_eq!(l.components, 1, "{what}: the flock fragmented");
}

fn check(n: usize, k: f64, duration_s: f64) {
    let run = simulate(&compact_flock("flockmesh", n, k, duration_s)).unwrap();
    assert_one_lattice(&lattice(&run), &format!("product law, {n} UAVs, k = {k}"));
}

#[test]
fn fifty_uavs_form_one_lattice_at_k_1_2() {
    check(50, 1.2, 30.0);
}

#[test]
fn fifty_uavs_form_one_lattice_at_k_7() {
    check(50, 7.0, 30.0);
}

#[test]
fn twelve_uavs_form_one_lattice_at_both_ranges() {
    check(12, 1.2, 30.0);
    check(12, 7.0, 30.0);
}

/// The shipped file: fifty UAVs, k = 7, with the filter on (the default)
/// and off; the filter never has to act.
#[test]
fn the_shipped_flock_file_forms_one_lattice_both_ways() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/flock-50-compact.toml");
    let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let both: Vec<Lattice> = [true, false]
        .into_iter()
        .map(|filtered| {
            let l = lattice(&simulate(&s.clone().with_safety_enabled(filtered)).unwrap());
            assert_one_lattice(&l, &format!("flock-50-compact (filter {filtered})"));
            l
        })
        .collect();
    // The lattice keeps its spacing by itself: the filter does not change
    // the outcome.
    assert!((both[0].nn_mean - both[1].nn_mean).abs() < 1e-3);
    assert!((both[0].nn_max - both[1].nn_max).abs() < 1e-3);
}

/// A goal 2 m away at k = 7: the flock flies there as one lattice (the
/// navigation term steers the centre of what each robot sees, so it does
/// not squeeze the flock) and its centroid ends on the goal.
#[test]
fn fifty_uavs_fly_to_a_goal_as_one_lattice() {
    let s = flock_with("flockmesh", 50, 7.0, 40.0, Some([2.0, 0.0, 0.0]));
    let run = simulate(&s).unwrap();
    let l = lattice(&run);
    let m = flockmesh_simbridge::metrics::compute(&s, &run);
    let goal = m.goal.as_ref().expect("a goal").error_final_m;
    eprintln!("product law, 50 UAVs, k = 7, goal 2 m away: goal error {goal:.4} m");
    assert_one_lattice(&l, "product law, 50 UAVs, k = 7, goal 2 m away");
    assert!(goal < 0.05, "the centroid ends {goal} m from the goal");
}

/// The premise: the thesis's law on the same start collapses at k = 7.
#[test]
fn the_thesis_law_collapses_the_same_flock() {
    let run = simulate(&compact_flock("thesis", 50, 7.0, 30.0)).unwrap();
    let l = lattice(&run);
    eprintln!("thesis law, 50 UAVs, k = 7: closest {:.4} m", l.closest);
    assert!(l.closest < 0.5 * D, "premise: closest {} m", l.closest);
}

#[test]
fn two_hundred_uavs_form_one_lattice_at_k_1_2() {
    check(200, 1.2, 30.0);
}

#[test]
fn two_hundred_uavs_form_one_lattice_at_k_7() {
    check(200, 7.0, 30.0);
}

fn shipped(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(file)
}

/// `file`'s text with every agent's start scaled about the agents'
/// centroid in x and y by `scale` (the docs' 0.4×–1.0× sweep of 6.1.2's
/// first start is 0.67×–1.67× of the shipped one), with `edits` applied.
fn variant(file: &str, scale: f64, edits: &[(&str, &str)]) -> Scenario {
    let mut text = std::fs::read_to_string(shipped(file)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{file} has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    // The `q = [x, y, z]` line after each `[[agents]]`.
    let starts: Vec<(usize, usize, [f64; 3])> = text
        .match_indices("[[agents]]")
        .map(|(at, _)| {
            let begin = at + text[at..].find("\nq = [").unwrap() + 1;
            let end = begin + text[begin..].find(']').unwrap() + 1;
            let v: Vec<f64> = text[begin + 5..end - 1]
                .split(',')
                .map(|x| x.trim().parse().unwrap())
                .collect();
            (begin, end, [v[0], v[1], v[2]])
        })
        .collect();
    let n = starts.len() as f64;
    let cx = starts.iter().map(|s| s.2[0]).sum::<f64>() / n;
    let cy = starts.iter().map(|s| s.2[1]).sum::<f64>() / n;
    for (begin, end, q) in starts.into_iter().rev() {
        let line = format!(
            "q = [{:?}, {:?}, {:?}]",
            cx + (q[0] - cx) * scale,
            cy + (q[1] - cy) * scale,
            q[2]
        );
        text.replace_range(begin..end, &line);
    }
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("{file}-{scale}-{}.toml", edits.len()));
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Orientation converges under the product law from every start of the
/// sweep (the thesis's law ends 2–77° off over the same sweep, its integral
/// absorbing the orientation term): error ≤ 1°, formation error ≤ 1 cm,
/// the shipped safety filter on.
#[test]
fn orientation_converges_from_every_start_of_the_sweep() {
    for file in [
        "product-6.1.2-orientation.toml",
        "product-6.2.2-orientation.toml",
        "product-B.1.2-orientation.toml",
        "product-B.2.2-orientation.toml",
    ] {
        for scale in [0.667, 0.833, 1.0, 1.333, 1.667] {
            let s = variant(file, scale, &[]);
            let m = flockmesh_simbridge::metrics::compute(&s, &simulate(&s).unwrap());
            let o = m.orientation.as_ref().unwrap().error_final_abs_deg;
            let f = m.formation.as_ref().unwrap().error_final_mean_m.unwrap();
            eprintln!("{file} x{scale}: orientation {o:.3} deg, formation {f:.5} m");
            assert!(o <= 1.0, "{file} x{scale}: orientation {o} deg");
            assert!(f <= 0.01, "{file} x{scale}: formation {f} m");
        }
    }
}

/// The premise of the sweep: the thesis's law on the same starts ends
/// more than 1° off from some of them.
#[test]
fn the_thesis_law_leaves_an_orientation_error_on_the_same_sweep() {
    let worst = [0.667, 1.667]
        .into_iter()
        .map(|scale| {
            let s = variant("6.1.2-formation-orientation.toml", scale, &[]);
            let m = flockmesh_simbridge::metrics::compute(&s, &simulate(&s).unwrap());
            m.orientation.unwrap().error_final_abs_deg
        })
        .fold(0.0, f64::max);
    assert!(
        worst > 5.0,
        "premise: thesis law ends {worst} deg off at worst"
    );
}

/// 6.2.5.1 under the product law: the UGV ends on the commanded side (the
/// thesis's law leaves it 175° off) at d_ugv.
#[test]
fn the_ugv_ends_on_the_commanded_side() {
    let s = Scenario::load(shipped("product-6.2.5.1-uav-ugv.toml")).unwrap();
    let m = flockmesh_simbridge::metrics::compute(&s, &simulate(&s).unwrap());
    let u = &m.ugvs[0];
    let (angle, error) = (u.final_angle_error_deg.unwrap(), u.final_error_m.unwrap());
    eprintln!("{}: angle {angle:.3} deg, error {error:.4} m", u.ugv);
    assert!(angle.abs() <= 2.0, "{u:?}");
    assert!(error <= 0.05, "{u:?}");
}

/// The three groups of product-coord-3ugv-12uav stay apart with the filter
/// off: for 600 s without delay and for 300 s with 10 ticks of neighbour
/// delay (the thesis's law merges them in 126 s and 52 s with one tick).
#[test]
fn the_coord_groups_stay_apart_without_the_filter() {
    let file = "product-coord-3ugv-12uav.toml";
    for (edits, what) in [
        (vec![], "600 s, no delay"),
        (
            vec![
                ("duration_s = 600.0", "duration_s = 300.0"),
                ("neighbour_delay_ticks = 0", "neighbour_delay_ticks = 10"),
            ],
            "300 s, 10 ticks of delay",
        ),
    ] {
        let s = variant(file, 1.0, &edits).with_safety_enabled(false);
        let run = simulate(&s).unwrap();
        let m = flockmesh_simbridge::metrics::compute(&s, &run);
        let closest = m.safety.closest_uav_pair.as_ref().unwrap().min_distance_m;
        // Three groups of four: the UAVs within 1.5 m of each UAV (its
        // group; the groups start 4 m apart).
        let last = run.ticks.last().unwrap();
        let uavs: Vec<Vec3> = run
            .agents
            .iter()
            .zip(&last.agents)
            .filter(|(info, _)| info.kind == AgentKind::Uav)
            .map(|(_, a)| a.q)
            .collect();
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for a in &uavs {
            let near: Vec<usize> = (0..uavs.len())
                .filter(|&j| (uavs[j] - a).norm() < 1.5)
                .collect();
            if !groups.contains(&near) {
                groups.push(near);
            }
        }
        eprintln!("{what}: closest {closest:.3} m, groups {groups:?}");
        assert!(closest >= 0.3, "{what}: closest pair {closest} m");
        assert_eq!(groups.len(), 3, "{what}: groups {groups:?}");
        assert!(
            groups.iter().all(|g| g.len() == 4),
            "{what}: groups {groups:?}"
        );
    }
}

/// A lone UAV flying exactly at the centre of a sphere, with no noise to
/// break the symmetry: the safety filter alone would hold it in front
/// (measured: it stays 1.82 m from the goal); the routed navigation takes
/// it round, clear of the surface.
#[test]
fn a_head_on_uav_goes_round_the_sphere() {
    let text = "[scenario]\nname = \"head-on\"\ntitle = \"head-on\"\n\
        source = \"simbridge/tests/product_law.rs\"\nnotes = \"generated\"\n\
        dt_s = 0.02\nduration_s = 60.0\nseed = 1\nneighbour_delay_ticks = 0\n\n\
        [gains.uav]\nlaw = \"flockmesh\"\nc1_gamma = 0.05\nc2_gamma = 0.447214\n\
        k = 7.0\nd = 0.5\nh_beta = 0.9\nratio = 0.6\n\n[formation]\nkind = \"lattice\"\n\n\
        [[agents]]\nid = \"uav1\"\nkind = \"uav\"\nq = [-1.6, 0.0, 1.0]\n\n\
        [goal]\nq = [1.42, 0.0, 1.0]\np = [0.0, 0.0, 0.0]\n\n\
        [[obstacles]]\nid = \"o1\"\nkind = \"sphere\"\ncentre = [0.0, 0.0, 1.0]\nradius = 0.25\n\n\
        [limits.uav]\nmax_speed = 1.0\n\n[models]\nuav = \"zoh\"\n";
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("head-on.toml");
    std::fs::write(&path, text).unwrap();
    let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let m = flockmesh_simbridge::metrics::compute(&s, &simulate(&s).unwrap());
    let goal = m.goal.as_ref().unwrap().error_final_m;
    let surface = m.obstacles.as_ref().unwrap().pairs[0].min_distance_m;
    eprintln!("head-on: goal error {goal:.4} m, closest to the surface {surface:.3} m");
    assert!(goal <= 0.05, "stalled {goal} m from the goal");
    assert!(surface >= 0.15, "{surface} m from the surface");
}

/// The flocking velocity `p` of a fixed goal keeps the thesis's meaning
/// under both laws: a velocity reference in the navigation term's damping,
/// so the flock comes to rest `c2γ·p_r/c1γ` beyond `q_r` (6.1.4.1:
/// 0.447214 · 0.1 / 0.05 = 0.894 m), not a goal that moves for ever. A
/// moving goal is `[[goal.waypoints]]` (docs/product-law.md).
#[test]
fn a_flocking_velocity_at_a_fixed_goal_leaves_the_flock_at_rest_at_its_offset() {
    use flockmesh_agent::law::Law;
    use flockmesh_simbridge::scenario::law::with_law;
    let text = std::fs::read_to_string(shipped("6.1.4.1-obstacle-beside-path.toml")).unwrap();
    let offset = 0.447214 * 0.1 / 0.05;
    for law in [Law::Thesis, Law::Flockmesh] {
        let text = with_law(&text, law).unwrap();
        let s = Scenario::from_toml_str(&text, "6.1.4.1").unwrap_or_else(|e| panic!("{e}"));
        let run = simulate(&s).unwrap();
        let m = flockmesh_simbridge::metrics::compute(&s, &run);
        let goal = m.goal.as_ref().expect("a goal").error_final_m;
        let last = run.ticks.last().expect("ticks");
        let n = last.agents.len() as f64;
        let speed = (last.agents.iter().map(|a| a.p).sum::<Vec3>() / n).norm();
        eprintln!(
            "{law:?}: goal error {goal:.4} m (offset {offset:.4} m), centroid speed {speed:.4} m/s"
        );
        assert!(
            (goal - offset).abs() < 0.01,
            "{law:?}: {goal} m, not the offset {offset} m"
        );
        assert!(
            speed < 0.01,
            "{law:?}: the flock still moves at {speed} m/s"
        );
    }
}
