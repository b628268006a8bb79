//! `Clusterer::update` cost for fleets of (UAVs, UGVs) = (12, 3), (100, 10)
//! and (1000, 50), under the stable rule (4 restarts) and the thesis rule.
//!
//! The positions are fixed and seeded; the clusterer is warmed with one
//! update, so each measured call is a steady-state update (repair, the
//! alternative's k-means runs, matching, decision).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use flockmesh_coordinator::clustering::{
    ClusterConfig, ClusterRule, Clusterer, StableParams, Vec3,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Fleet = Vec<(String, Vec3)>;

/// UAVs spread over a square whose area grows with their number (about
/// 25 m² each, as a lattice at d ≈ 5 m would have), UGVs on the ground.
fn fleet(n_uav: usize, n_ugv: usize) -> (Fleet, Fleet) {
    let mut rng = ChaCha8Rng::seed_from_u64(2022);
    let half = 2.5 * (n_uav as f64).sqrt();
    let mut at = |z: f64| {
        Vec3::new(
            rng.random_range(-half..half),
            rng.random_range(-half..half),
            z,
        )
    };
    let uavs = (0..n_uav)
        .map(|i| (format!("uav{i:04}"), at(1.5)))
        .collect();
    let ugvs = (0..n_ugv)
        .map(|i| (format!("ugv{i:03}"), at(0.0)))
        .collect();
    (ugvs, uavs)
}

fn bench_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("clusterer_update");
    let rules = [
        ("stable_r4", ClusterRule::Stable(StableParams::default())),
        ("thesis", ClusterRule::Thesis),
    ];
    for (n_uav, n_ugv) in [(12, 3), (100, 10), (1000, 50)] {
        let (ugvs, uavs) = fleet(n_uav, n_ugv);
        for (name, rule) in &rules {
            let mut clusterer = Clusterer::new(ClusterConfig {
                rule: rule.clone(),
                max_iterations: 100,
                seed: 7,
            });
            clusterer.update(0.0, &ugvs, &uavs);
            let mut now_s = 0.0;
            group.bench_with_input(
                BenchmarkId::new(*name, format!("{n_uav}x{n_ugv}")),
                &(),
                |b, ()| {
                    b.iter(|| {
                        now_s += 0.1;
                        clusterer.update(now_s, &ugvs, &uavs)
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_update);
criterion_main!(benches);
