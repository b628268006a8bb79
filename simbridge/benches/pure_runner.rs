//! Cost of one pure-runner tick for a large UAV lattice.
//!
//! N = 1,000 and 10,000 UAVs on a square grid of spacing d = 0.5 m (the
//! thesis's Table 6.1 gains, r = 3.5 m), so the density, and with it the
//! number of neighbours k per UAV, is the same at both sizes apart from the
//! fleet's edge. No noise, no goal, no files. Each measured iteration starts
//! a fresh simulation (untimed), steps one tick to fill the neighbour
//! history, then times [`TIMED_TICKS`] ticks and reports their mean: a
//! lattice with a 7·d range is not at equilibrium and, left to run, first
//! contracts and then scatters, which would change k under the benchmark.
//!
//! With the spatial grid a tick is O(N·k), so the per-tick time should grow
//! about 10× from N = 1,000 to N = 10,000 (a little more: the smaller fleet
//! has proportionally more edge agents with fewer neighbours; the mean k is
//! printed to correct for it).

use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use flockmesh_simbridge::runner::Simulation;
use flockmesh_simbridge::scenario::Scenario;

/// Ticks timed per iteration.
const TIMED_TICKS: u32 = 3;

fn lattice_scenario(n: usize) -> Scenario {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut text = String::from(
        "[scenario]\nname = \"bench\"\ndt_s = 0.02\nduration_s = 10.0\nneighbour_delay_ticks = 1\n\
         [limits.uav]\nmax_speed = 1.0\n",
    );
    for i in 0..n {
        let (x, y) = ((i % side) as f64 * 0.5, (i / side) as f64 * 0.5);
        text.push_str(&format!(
            "[[agents]]\nid = \"u{i:05}\"\nkind = \"uav\"\nq = [{x}, {y}, 1.0]\n"
        ));
    }
    match Scenario::from_toml_str(&text, "<bench>") {
        Ok(s) => s,
        Err(e) => panic!("bench scenario: {e}"),
    }
}

fn fresh(scenario: &Scenario) -> Simulation<'_> {
    let mut sim = match Simulation::new(scenario) {
        Ok(s) => s,
        Err(e) => panic!("simulation: {e}"),
    };
    if let Err(e) = sim.step() {
        panic!("step: {e}");
    }
    sim
}

fn bench_tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("pure_runner_tick");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for n in [1_000usize, 10_000] {
        let scenario = lattice_scenario(n);
        let mut probe = fresh(&scenario);
        let rec = match probe.step() {
            Ok(r) => r,
            Err(e) => panic!("step: {e}"),
        };
        let k: usize = rec.agents.iter().map(|a| a.neighbours.len()).sum();
        eprintln!(
            "N = {n}: mean neighbours per UAV k = {:.1}",
            k as f64 / n as f64
        );
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let mut sim = fresh(&scenario);
                    let started = Instant::now();
                    for _ in 0..TIMED_TICKS {
                        match sim.step() {
                            Ok(r) => drop(std::hint::black_box(r)),
                            Err(e) => panic!("step: {e}"),
                        }
                    }
                    total += started.elapsed() / TIMED_TICKS;
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
