//! The pure runner: determinism, the CSV contract, agreement with a direct
//! `Controller::step`, the neighbour delay, events.

mod common;

use std::path::Path;

use flockmesh_agent::law::{Formation, Neighbour};
use flockmesh_agent::step::{Controller, ControllerState, Limits, RobotKind, StepInput};
use flockmesh_simbridge::model::UavModel;
use flockmesh_simbridge::run_folder::files;
use flockmesh_simbridge::runner::{run_pure, simulate, EventKind, RunOptions, TickRecord};
use flockmesh_simbridge::scenario::{ObstacleGeometry, Scenario};
use nalgebra::Vector3;

type Vec3 = Vector3<f64>;

fn run_into(scenario: &Scenario, dir: &Path) {
    run_pure(scenario, &RunOptions::new(dir)).expect("run");
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn same_seed_gives_byte_identical_files_and_another_seed_does_not() {
    let scenario = common::scenario(common::FOUR_UAVS);
    let (a, b, c) = (
        tempfile::tempdir().expect("dir"),
        tempfile::tempdir().expect("dir"),
        tempfile::tempdir().expect("dir"),
    );
    run_into(&scenario, a.path());
    run_into(&scenario, b.path());
    for name in [
        files::TRAJECTORY,
        files::SERIES,
        files::RESOLVED,
        files::EVENTS,
        files::METRICS,
    ] {
        assert_eq!(read(a.path(), name), read(b.path(), name), "{name} differs");
    }
    run_into(&scenario.clone().with_seed(8), c.path());
    let first = read(a.path(), files::TRAJECTORY);
    let other = read(c.path(), files::TRAJECTORY);
    assert_ne!(
        first, other,
        "noise is on: another seed must change the run"
    );
    // The initial true state is the same; only what was measured differs.
    let row = |bytes: &[u8]| {
        String::from_utf8_lossy(bytes)
            .lines()
            .nth(1)
            .expect("row")
            .split(',')
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(row(&first)[..10], row(&other)[..10]);
    assert_ne!(row(&first)[10..13], row(&other)[10..13]);
}

#[test]
fn trajectory_header_matches_the_contract() {
    let dir = tempfile::tempdir().expect("dir");
    run_into(&common::scenario(common::TWO_UAVS), dir.path());
    let text = String::from_utf8(read(dir.path(), files::TRAJECTORY)).expect("utf8");
    let header = text.lines().next().expect("header");
    assert_eq!(
        header,
        "tick,t,id,kind,x,y,z,vx,vy,vz,mx,my,mz,mvx,mvy,mvz,grad_x,grad_y,grad_z,cons_x,cons_y,cons_z,int_x,int_y,int_z,beta_x,beta_y,beta_z,gamma_x,gamma_y,gamma_z,delta_x,delta_y,delta_z,u_x,u_y,u_z,safe_x,safe_y,safe_z,neighbours"
    );
    // Two agents × five ticks, ordered by tick then id.
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 10);
    let keys: Vec<(String, String)> = rows
        .iter()
        .map(|r| {
            let f: Vec<&str> = r.split(',').collect();
            (f[0].to_string(), f[2].to_string())
        })
        .collect();
    assert_eq!(keys[0], ("0".into(), "a".into()));
    assert_eq!(keys[1], ("0".into(), "b".into()));
    assert_eq!(keys[9], ("4".into(), "b".into()));
    // Without UGVs or moving obstacles those files are absent.
    assert!(!dir.path().join(files::CLUSTERS).exists());
    assert!(!dir.path().join(files::OBSTACLES).exists());
}

/// Replays `TWO_UAVS` by hand: two controllers and two plant models, each
/// controller seeing the other's state `delay` ticks old. Returns per tick
/// the (terms.grad, u, q) of agents a and b.
fn replay_two_uavs(delay: usize, ticks: usize) -> Vec<[(Vec3, Vec3, Vec3); 2]> {
    let scenario = common::scenario(common::TWO_UAVS);
    let dt = scenario.dt_s();
    let specs = scenario.agents();
    let mut controllers: Vec<Controller> = specs
        .iter()
        .map(|s| {
            Controller::new(
                RobotKind::Uav,
                scenario.gains_uav().clone(),
                Formation::Lattice,
                Limits::default(),
            )
            .with_state(ControllerState {
                velocity_setpoint: s.p,
                ..ControllerState::default()
            })
        })
        .collect();
    let mut models: Vec<UavModel> = specs.iter().map(|s| UavModel::new(dt, s.q, s.p)).collect();
    let mut previous: Option<Vec<(Vec3, Vec3)>> = None;
    let mut out = Vec::new();
    for _ in 0..ticks {
        let now: Vec<(Vec3, Vec3)> = models
            .iter()
            .map(|m| (m.position(), m.velocity()))
            .collect();
        let view = match (&previous, delay) {
            (Some(p), 1) => p.clone(),
            _ => now.clone(),
        };
        let mut row = [(Vec3::zeros(), Vec3::zeros(), Vec3::zeros()); 2];
        let mut commands = Vec::new();
        for i in 0..2 {
            let j = 1 - i;
            let neighbours = [Neighbour {
                id: specs[j].id.as_str().into(),
                q: view[j].0,
                p: view[j].1,
            }];
            let input = StepInput {
                id: &specs[i].id,
                q: now[i].0,
                p: now[i].1,
                yaw_rad: 0.0,
                neighbours: &neighbours,
                obstacles: &[],
                goal: None,
                orientation: None,
                safety: Default::default(),
            };
            let o = controllers[i].step(&input, dt).expect("step");
            row[i] = (o.terms.grad, o.u, now[i].0);
            commands.push(o.command.world_velocity);
        }
        for (m, c) in models.iter_mut().zip(commands) {
            m.step(c);
        }
        previous = Some(now);
        out.push(row);
    }
    out
}

fn recorded(rec: &TickRecord) -> [(Vec3, Vec3, Vec3); 2] {
    [0, 1].map(|i| (rec.agents[i].terms.grad, rec.agents[i].u, rec.agents[i].q))
}

#[test]
fn first_rows_match_a_direct_controller_step() {
    let scenario = common::scenario(common::TWO_UAVS);
    let run = simulate(&scenario).expect("run");
    let direct = replay_two_uavs(0, 5);
    for (k, rec) in run.ticks.iter().enumerate() {
        assert_eq!(recorded(rec), direct[k], "tick {k}");
    }
    // The two start 0.806 m apart, farther than d = 0.5, so the gradient
    // pulls a towards b (+x) at tick 0.
    assert!(direct[0][0].0.x > 0.0);
    assert_eq!(
        run.ticks[0].agents[0].neighbours,
        vec![std::sync::Arc::<str>::from("b")]
    );

    // The CSV row of tick 0, agent a, is the record printed with `{}`.
    let dir = tempfile::tempdir().expect("dir");
    run_into(&scenario, dir.path());
    let text = String::from_utf8(read(dir.path(), files::TRAJECTORY)).expect("utf8");
    let row: Vec<&str> = text.lines().nth(1).expect("row").split(',').collect();
    let a = &run.ticks[0].agents[0];
    assert_eq!(row[0..4], ["0", "0", "a", "uav"]);
    assert_eq!(row[4..7], ["0", "0", "1"]);
    let parse = |s: &str| s.parse::<f64>().expect("float");
    assert_eq!(parse(row[16]), a.terms.grad.x);
    assert_eq!(parse(row[17]), a.terms.grad.y);
    assert_eq!(parse(row[34]), a.u.x);
    assert_eq!(parse(row[37]), a.safe.x);
    assert_eq!(row[40], "b");
}

#[test]
fn neighbour_delay_zero_and_one_differ_as_specified() {
    let delayed_text =
        common::TWO_UAVS.replace("neighbour_delay_ticks = 0", "neighbour_delay_ticks = 1");
    let now = simulate(&common::scenario(common::TWO_UAVS)).expect("run");
    let delayed = simulate(&common::scenario(&delayed_text)).expect("run");
    // Tick 0 has no older state: identical.
    assert_eq!(recorded(&now.ticks[0]), recorded(&delayed.ticks[0]));
    // From tick 1 on, the neighbour's state is one tick old.
    assert_ne!(
        now.ticks[1].agents[0].terms.grad,
        delayed.ticks[1].agents[0].terms.grad
    );
    let direct = replay_two_uavs(1, 5);
    for (k, rec) in delayed.ticks.iter().enumerate() {
        assert_eq!(recorded(rec), direct[k], "tick {k}");
    }
}

#[test]
fn waypoints_and_moving_obstacles_produce_events_and_rows() {
    let text = r#"
[scenario]
name = "events"
dt_s = 0.02
duration_s = 0.2

[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]

[goal]
q = [1.0, 0.0, 1.0]
[[goal.waypoints]]
t_s = 0.05
q = [2.0, 0.0, 1.0]
p = [0.1, 0.0, 0.0]

[[obstacles]]
id = "jumper"
kind = "sphere"
centre = [0.0, 3.0, 1.0]
radius = 0.2
interpolate = false
[[obstacles.waypoints]]
t_s = 0.04
centre = [0.0, 4.0, 1.0]

[[obstacles]]
id = "glider"
kind = "sphere"
centre = [3.0, 0.0, 1.0]
radius = 0.3
[[obstacles.waypoints]]
t_s = 0.1
centre = [4.0, 0.0, 1.0]

[[obstacles]]
id = "wall"
kind = "wall"
point = [0.0, -2.0, 0.0]
normal = [0.0, 2.0, 0.0]
"#;
    let scenario = common::scenario(text);
    let run = simulate(&scenario).expect("run");
    // Obstacles are in id order: glider, jumper, wall.
    let centre = |tick: usize, k: usize| match run.ticks[tick].obstacles[k] {
        ObstacleGeometry::Sphere { centre, .. } => centre,
        ObstacleGeometry::Wall { .. } => panic!("not a sphere"),
    };
    assert_eq!(centre(1, 1), Vec3::new(0.0, 3.0, 1.0));
    assert_eq!(centre(2, 1), Vec3::new(0.0, 4.0, 1.0));
    // Linear: halfway at t = 0.05 s (tick 2.5 does not exist; tick 2 is 40 %).
    assert!((centre(2, 0).x - 3.4).abs() < 1e-12);
    assert_eq!(centre(5, 0), Vec3::new(4.0, 0.0, 1.0));
    // The wall's normal was normalised.
    assert_eq!(
        run.ticks[0].obstacles[2],
        ObstacleGeometry::Wall {
            point: Vec3::new(0.0, -2.0, 0.0),
            normal: Vec3::new(0.0, 1.0, 0.0)
        }
    );
    // Goal waypoint at 0.05 s = tick 3 (the first tick at or after it).
    assert_eq!(run.ticks[2].goal.map(|g| g.q.x), Some(1.0));
    assert_eq!(run.ticks[3].goal.map(|g| g.q.x), Some(2.0));
    let kinds: Vec<(u64, &str)> = run
        .events
        .iter()
        .map(|e| {
            let name = match &e.kind {
                EventKind::RunStarted { .. } => "run_started",
                EventKind::Waypoint { .. } => "waypoint",
                EventKind::ObstacleMoved { id, .. } => {
                    if id == "jumper" {
                        "jumper"
                    } else {
                        "glider"
                    }
                }
                EventKind::RunFinished { .. } => "run_finished",
                _ => "other",
            };
            (e.tick, name)
        })
        .collect();
    assert_eq!(
        kinds,
        [
            (0, "run_started"),
            (2, "jumper"),
            (3, "waypoint"),
            (5, "glider"),
            (10, "run_finished")
        ]
    );

    // obstacles.csv holds the two moving spheres, every tick.
    let dir = tempfile::tempdir().expect("dir");
    run_into(&scenario, dir.path());
    let csv = String::from_utf8(read(dir.path(), files::OBSTACLES)).expect("utf8");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "tick,t,id,kind,cx,cy,cz,radius");
    assert_eq!(lines.len(), 1 + 2 * 10);
    assert_eq!(lines[5], "2,0.04,glider,sphere,3.4,0,1,0.3");
    assert_eq!(lines[6], "2,0.04,jumper,sphere,0,4,1,0.2");
    let events = String::from_utf8(read(dir.path(), files::EVENTS)).expect("utf8");
    let first: serde_json::Value =
        serde_json::from_str(events.lines().next().expect("line")).expect("json");
    assert_eq!(first["kind"], "run_started");
    assert_eq!(first["tick"], 0);
    assert_eq!(first["name"], "events");
    let waypoint: serde_json::Value =
        serde_json::from_str(events.lines().nth(2).expect("line")).expect("json");
    assert_eq!(waypoint["kind"], "waypoint");
    assert_eq!(waypoint["t"], 0.06);
    assert_eq!(waypoint["q"][0], 2.0);
}

#[test]
fn clusters_csv_lists_centre_and_members() {
    let text = r#"
[scenario]
name = "clusters"
dt_s = 0.02
duration_s = 0.04
neighbour_delay_ticks = 0

[[agents]]
id = "uav1"
kind = "uav"
q = [1.0, 0.0, 1.0]
[[agents]]
id = "uav2"
kind = "uav"
q = [0.0, 1.0, 1.0]
[[agents]]
id = "ugv1"
kind = "ugv"
q = [0.0, 0.0, 0.0]

[ugv]
d_ugv = 0.5
"#;
    let dir = tempfile::tempdir().expect("dir");
    run_into(&common::scenario(text), dir.path());
    let csv = String::from_utf8(read(dir.path(), files::CLUSTERS)).expect("utf8");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "tick,t,ugv,cx,cy,cz,members");
    assert_eq!(lines[1], "0,0,ugv1,0.5,0.5,1,uav1;uav2");
    assert_eq!(lines.len(), 3);
}
