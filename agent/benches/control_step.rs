//! Cost of one agent's `Controller::step` with 1, 8 and 64 neighbours (all
//! within range, so every pair does the full work) and two obstacles:
//! `bare` is the law with the safety filter off, `filtered` the default
//! step, whose filter sees the same neighbours as robots (their states one
//! tick old), side by side in one run (docs/safety.md). The `law` group
//! runs the bare step under the thesis's law and under the product law
//! (`law = "flockmesh"`, docs/product-law.md) side by side.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use flockmesh_agent::law::{
    Formation, Gains, GainsConfig, Goal, Law, Neighbour, Obstacle, OrientationRef, Vec3,
};
use flockmesh_agent::safety::{Other, SafetyParams, SafetyView};
use flockmesh_agent::step::{Controller, Limits, RobotKind, StepInput};

/// `n` neighbours on a deterministic spiral within 3 m (r = 3.5), ids in
/// reverse order so the step's sort does real work.
fn neighbours(n: usize) -> Vec<Neighbour> {
    (0..n)
        .map(|k| {
            let t = k as f64 + 1.0;
            let radius = 0.4 + 2.5 * t / n as f64;
            Neighbour {
                id: format!("uav{:03}", n - k).into(),
                q: Vec3::new(
                    radius * (2.4 * t).cos(),
                    radius * (2.4 * t).sin(),
                    0.1 * (t % 3.0),
                ),
                p: Vec3::new(0.01 * t.sin(), 0.01 * t.cos(), 0.0),
            }
        })
        .collect()
}

/// The step's input for `ns`, the filter seeing `others`.
fn step_input<'a>(
    ns: &'a [Neighbour],
    obstacles: &'a [Obstacle],
    goal: &'a Goal,
    orientation: &'a OrientationRef,
    others: &'a [Other],
) -> StepInput<'a> {
    StepInput {
        id: "uav000",
        q: Vec3::zeros(),
        p: Vec3::new(0.1, 0.0, 0.0),
        yaw_rad: 0.2,
        neighbours: ns,
        obstacles,
        goal: Some(goal),
        orientation: Some(orientation),
        safety: SafetyView {
            others,
            obstacles: None,
            obstacle_velocities: &[],
        },
    }
}

fn bench_step(c: &mut Criterion) {
    let obstacles = [
        Obstacle::Sphere {
            centre: Vec3::new(-0.5, -0.2, 0.0),
            radius: 0.25,
        },
        Obstacle::Wall {
            point: Vec3::new(0.0, 0.0, -0.3),
            normal: Vec3::z(),
        },
    ];
    let goal = Goal {
        q_r: Vec3::new(-1.55, 0.0, 0.0),
        p_r: Vec3::zeros(),
    };
    let orientation = OrientationRef {
        reference_rad: 0.3,
        agent: "uav001".into(),
    };
    let limits = Limits {
        max_speed: Some(1.0),
        max_accel: Some(2.0),
        geofence: None,
    };
    let mut group = c.benchmark_group("control_step");
    for n in [1usize, 8, 64] {
        let ns = neighbours(n);
        let others: Vec<Other> = ns
            .iter()
            .map(|nb| Other {
                q: nb.q,
                p: nb.p,
                age_s: 0.02,
                lost: false,
            })
            .collect();
        for (name, filtered) in [("bare", false), ("filtered", true)] {
            let controller = Controller::new(
                RobotKind::Uav,
                Gains::thesis(),
                Formation::Lattice,
                limits.clone(),
            );
            let mut controller = match filtered {
                true => controller,
                false => controller.with_safety(SafetyParams::off(RobotKind::Uav)),
            };
            let seen: &[Other] = if filtered { &others } else { &[] };
            let input = step_input(&ns, &obstacles, &goal, &orientation, seen);
            group.bench_with_input(BenchmarkId::new(name, n), &input, |b, input| {
                b.iter(|| controller.step(black_box(input), black_box(0.02)))
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("law");
    for n in [1usize, 8, 64] {
        let ns = neighbours(n);
        for (name, law) in [("thesis", Law::Thesis), ("flockmesh", Law::Flockmesh)] {
            let gains = GainsConfig {
                law: Some(law),
                ..GainsConfig::default()
            }
            .resolve()
            .expect("default gains");
            let mut controller =
                Controller::new(RobotKind::Uav, gains, Formation::Lattice, limits.clone())
                    .with_safety(SafetyParams::off(RobotKind::Uav));
            let input = step_input(&ns, &obstacles, &goal, &orientation, &[]);
            group.bench_with_input(BenchmarkId::new(name, n), &input, |b, input| {
                b.iter(|| controller.step(black_box(input), black_box(0.02)))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
