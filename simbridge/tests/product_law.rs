//! The product law (`law = "flockmesh"`) in the pure runner: one flock of
//! many UAVs from a compact scattered 3-D start forms one quasi-lattice,
//! where the thesis's law collapses (k = 7) or fragments (k = 1.2).
//! The safety filter is off here: the lattice must keep its spacing by
//! itself (docs/product-law.md).

use std::path::PathBuf;

use flockmesh_simbridge::runner::Run;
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
