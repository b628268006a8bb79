//! Metrics on hand-made trajectories with answers worked by hand.

mod common;

use flockmesh_agent::law::Terms;
use flockmesh_simbridge::metrics::{compute, settling_time, wrap_deg};
use flockmesh_simbridge::runner::{
    AgentInfo, AgentRecord, ClusterRecord, ClusterUpdateRecord, Run, TickRecord,
};
use flockmesh_simbridge::scenario::{ObstacleGeometry, Scenario};
use nalgebra::Vector3;

type Vec3 = Vector3<f64>;

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

fn agent(q: Vec3, p: Vec3) -> AgentRecord {
    AgentRecord {
        q,
        p,
        mq: q,
        mp: p,
        terms: Terms::default(),
        u: Vec3::zeros(),
        world_velocity: Vec3::zeros(),
        neighbours: Vec::new(),
        safe: Vec3::zeros(),
        infeasible: false,
    }
}

fn tick(scenario: &Scenario, k: u64, agents: Vec<AgentRecord>) -> TickRecord {
    TickRecord {
        tick: k,
        t: scenario.time_of(k),
        agents,
        goal: scenario.goal().map(|g| g.at_tick(k).1),
        obstacles: scenario
            .obstacles()
            .iter()
            .map(|o| o.geometry_at(k, scenario.time_of(k)))
            .collect(),
        clusters: Vec::new(),
        cluster_update: None,
    }
}

fn run_of(scenario: &Scenario, ticks: Vec<TickRecord>) -> Run {
    Run {
        agents: scenario
            .agents()
            .iter()
            .map(|a| AgentInfo {
                id: a.id.clone(),
                kind: a.kind,
            })
            .collect(),
        dt_s: scenario.dt_s(),
        ticks,
        events: Vec::new(),
    }
}

const THREE_UAVS: &str = r#"
[scenario]
name = "m"
dt_s = 1.0
duration_s = 6.0

[[agents]]
id = "a"
kind = "uav"
q = [0.0, 0.0, 1.0]
[[agents]]
id = "b"
kind = "uav"
q = [0.5, 0.0, 1.0]
[[agents]]
id = "c"
kind = "uav"
q = [0.0, 0.5, 1.0]

[goal]
q = [0.0, 0.0, 1.0]

[orientation]
reference_deg = 0.0
agent = "a"

[[obstacles]]
id = "o"
kind = "sphere"
centre = [3.0, 0.0, 1.0]
radius = 0.25

[expect]
formation_error_final_mean_max_m = 0.1
goal_error_final_max_m = 0.2
goal_error_final_min_m = 0.2
orientation_error_final_max_deg = 180.0
obstacle_clearance_min_m = 0.0
min_inter_agent_distance_min_m = 0.4
"#;

#[test]
fn formation_error_and_deviation_energy_of_a_right_triangle() {
    let s = common::scenario(THREE_UAVS);
    // Legs of d = 0.5 and a hypotenuse of √0.5 ≈ 0.7071: errors 0, 0 and
    // √0.5 − 0.5; E = 2·(√0.5 − 0.5)² / (2·3 + 1).
    let still = |q: Vec3| agent(q, Vec3::zeros());
    let ticks = (0..6)
        .map(|k| {
            tick(
                &s,
                k,
                vec![
                    still(v(0.0, 0.0, 1.0)),
                    still(v(0.5, 0.0, 1.0)),
                    still(v(0.0, 0.5, 1.0)),
                ],
            )
        })
        .collect();
    let m = compute(&s, &run_of(&s, ticks));
    let f = m.formation.expect("formation metrics");
    let hyp = 0.5f64.sqrt() - 0.5;
    assert_eq!(f.pairs_final, 3);
    assert!((f.error_final_mean_m.expect("mean") - hyp / 3.0).abs() < 1e-12);
    assert!((f.error_final_max_m.expect("max") - hyp).abs() < 1e-12);
    let energy = 2.0 * hyp * hyp / 7.0;
    assert!((f.deviation_energy_final - energy).abs() < 1e-12);
    assert!((f.deviation_energy_max - energy).abs() < 1e-12);
    // Minimum inter-agent distance: a legs' 0.5.
    let i = m.inter_agent.expect("inter-agent");
    assert!((i.min_distance_m - 0.5).abs() < 1e-12);
    assert_eq!(i.pair, ["a".to_string(), "b".to_string()]);
    // Obstacle: the closest UAV is b, 2.5 m from the centre, 2.25 from the
    // surface; clearance = 2.25 − d_obs (0.8 · 0.5).
    let o = m.obstacles.expect("obstacles");
    assert!((o.clearance_min_m - (2.25 - 0.4)).abs() < 1e-12);
    let b = o.pairs.iter().find(|p| p.agent == "b").expect("b");
    assert!((b.min_distance_m - 2.25).abs() < 1e-12);
}

#[test]
fn goal_error_settling_orientation_and_checks() {
    let s = common::scenario(THREE_UAVS);
    // The formation translates rigidly along x towards the goal at the
    // origin: centroid x = offset + 1/6, so the error is |offset + 1/6|
    // (the centroid's y is 1/6 as well).
    let offsets = [1.0, 0.5, 0.03, -0.1, 0.02, 0.01];
    let ticks: Vec<TickRecord> = offsets
        .iter()
        .enumerate()
        .map(|(k, &dx)| {
            let shift = v(dx - 1.0 / 6.0, -1.0 / 6.0, 0.0);
            tick(
                &s,
                k as u64,
                vec![
                    agent(v(0.0, 0.0, 1.0) + shift, v(0.1, 0.0, 0.0)),
                    agent(v(0.5, 0.0, 1.0) + shift, v(0.1, 0.0, 0.0)),
                    agent(v(0.0, 0.5, 1.0) + shift, v(0.1, 0.0, 0.0)),
                ],
            )
        })
        .collect();
    let m = compute(&s, &run_of(&s, ticks));
    let g = m.goal.expect("goal");
    assert!((g.error_final_m - 0.01).abs() < 1e-12);
    assert!((g.velocity_error_final_m_s - 0.1).abs() < 1e-12);
    // Outside the 0.05 m band last at tick 3 (0.1): settled from t = 4 s.
    assert_eq!(g.settling_time_s, Some(4.0));
    // Velocity error 0.1 m/s throughout: never settles.
    assert_eq!(g.velocity_settling_time_s, None);

    // Orientation: a is at (-1/6, -1/6) from the centroid, angle −135°;
    // error = wrap(0 − (−135)) = 135.
    let o = m.orientation.expect("orientation");
    assert!(
        (o.error_final_deg - 135.0).abs() < 1e-9,
        "{}",
        o.error_final_deg
    );

    // Checks, in the contract's order, with value, bound and verdict.
    let names: Vec<(&str, bool)> = m.checks.iter().map(|c| (c.name, c.passed)).collect();
    assert_eq!(
        names,
        [
            ("formation_error_final_mean_max_m", true),
            ("goal_error_final_max_m", true),
            ("goal_error_final_min_m", false),
            ("orientation_error_final_max_deg", true),
            ("obstacle_clearance_min_m", true),
            ("min_inter_agent_distance_min_m", true),
        ]
    );
    let min_check = &m.checks[2];
    assert_eq!(min_check.comparison, ">=");
    assert_eq!(min_check.bound, 0.2);
    assert!((min_check.value.expect("value") - 0.01).abs() < 1e-12);
    assert!(!m.all_checks_passed);
}

#[test]
fn settling_time_definition() {
    let t = [0.0, 1.0, 2.0, 3.0];
    assert_eq!(settling_time(&t, &[Some(0.01); 4], 0.05), Some(0.0));
    assert_eq!(
        settling_time(&t, &[Some(1.0), Some(0.01), Some(0.2), Some(0.04)], 0.05),
        Some(3.0)
    );
    assert_eq!(
        settling_time(&t, &[Some(0.0), Some(0.0), Some(0.0), Some(0.06)], 0.05),
        None
    );
    // A tick without a value counts as outside the band.
    assert_eq!(
        settling_time(&t, &[Some(0.0), None, Some(0.0), Some(0.0)], 0.05),
        Some(2.0)
    );
}

#[test]
fn angles_wrap_into_half_open_interval() {
    assert_eq!(wrap_deg(190.0), -170.0);
    assert_eq!(wrap_deg(-180.0), 180.0);
    assert_eq!(wrap_deg(180.0), 180.0);
    assert_eq!(wrap_deg(-190.0), 170.0);
    assert_eq!(wrap_deg(720.0 + 45.0), 45.0);
}

const UGV_FLEET: &str = r#"
[scenario]
name = "u"
dt_s = 1.0
duration_s = 4.0

[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]
[[agents]]
id = "uav2"
kind = "uav"
q = [1.0, 0.0, 1.0]
[[agents]]
id = "ugv1"
kind = "ugv"
q = [-0.5, 0.0, 0.0]

[ugv]
d_ugv = 0.6
angle_deg = 180.0

[expect]
ugv_cluster_error_final_max_m = 0.2
"#;

#[test]
fn ugv_cluster_distance_angle_and_reconfigurations() {
    let s = common::scenario(UGV_FLEET);
    let ugv_x = [-2.0, -1.0, -0.2, 0.0];
    let ticks: Vec<TickRecord> = ugv_x
        .iter()
        .enumerate()
        .map(|(k, &x)| {
            let mut rec = tick(
                &s,
                k as u64,
                vec![
                    agent(v(0.0, 0.0, 1.0), Vec3::zeros()),
                    agent(v(1.0, 0.0, 1.0), Vec3::zeros()),
                    agent(v(x, 0.4, 0.0), Vec3::zeros()),
                ],
            );
            rec.clusters = vec![ClusterRecord {
                ugv: 2,
                centre: Some(v(0.5, 0.0, 1.0)),
                members: vec![0, 1],
            }];
            rec.cluster_update = Some(ClusterUpdateRecord {
                reconfigured: k != 2,
                first: k == 0,
                e_maintain: 1.0,
                e_change: 1.0,
            });
            rec
        })
        .collect();
    let m = compute(&s, &run_of(&s, ticks));
    let u = &m.ugvs[0];
    // Final: UGV at (0, 0.4), centre (0.5, 0): horizontal distance
    // √(0.25 + 0.16); the height difference is ignored.
    let d_final = (0.25f64 + 0.16).sqrt();
    assert!((u.final_distance_m.expect("d") - d_final).abs() < 1e-12);
    assert!((u.final_error_m.expect("e") - (d_final - 0.6).abs()).abs() < 1e-12);
    // Angle centre → UGV = atan2(0.4, −0.5); error = 180° − that.
    let angle = 0.4f64.atan2(-0.5).to_degrees();
    assert!((u.final_angle_error_deg.expect("angle") - (180.0 - angle)).abs() < 1e-9);
    // Second half = ticks 2 and 3.
    let d2 = (0.49f64 + 0.16).sqrt();
    let mean = ((d2 - 0.6).abs() + (d_final - 0.6).abs()) / 2.0;
    assert!((u.mean_error_second_half_m.expect("mean") - mean).abs() < 1e-12);
    // Updates 4; reconfigured at ticks 0 (first, not counted), 1 and 3.
    let c = m.clusters.expect("clusters");
    assert_eq!(c.updates, 4);
    assert_eq!(c.reconfigurations, 2);
    assert!((c.per_minute - 2.0 * 60.0 / 4.0).abs() < 1e-12);
    // |0.64 − 0.6| passes a 0.2 bound.
    assert!(m.checks[0].passed);
    assert!(m.all_checks_passed);
}

#[test]
fn an_empty_cluster_at_the_end_fails_the_ugv_check() {
    let s = common::scenario(UGV_FLEET);
    let ticks: Vec<TickRecord> = (0..4)
        .map(|k| {
            let mut rec = tick(
                &s,
                k,
                vec![
                    agent(v(0.0, 0.0, 1.0), Vec3::zeros()),
                    agent(v(1.0, 0.0, 1.0), Vec3::zeros()),
                    agent(v(-0.1, 0.0, 0.0), Vec3::zeros()),
                ],
            );
            rec.clusters = vec![ClusterRecord {
                ugv: 2,
                centre: None,
                members: Vec::new(),
            }];
            rec
        })
        .collect();
    let m = compute(&s, &run_of(&s, ticks));
    assert_eq!(m.ugvs[0].final_error_m, None);
    assert_eq!(m.checks[0].value, None);
    assert!(!m.checks[0].passed);
    assert_eq!(m.ugvs[0].mean_error_second_half_m, None);
}

#[test]
fn moving_obstacles_are_measured_where_they_are_at_each_tick() {
    let text = r#"
[scenario]
name = "mo"
dt_s = 1.0
duration_s = 3.0

[gains.uav]
d_obs = 0.5

[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]

[[obstacles]]
id = "s"
kind = "sphere"
centre = [5.0, 0.0, 1.0]
radius = 0.5
interpolate = false
[[obstacles.waypoints]]
t_s = 2.0
centre = [1.5, 0.0, 1.0]

[[obstacles]]
id = "w"
kind = "wall"
point = [0.0, -3.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;
    let s = common::scenario(text);
    let ticks = (0..3)
        .map(|k| tick(&s, k, vec![agent(v(0.0, 0.0, 1.0), Vec3::zeros())]))
        .collect();
    let m = compute(&s, &run_of(&s, ticks));
    let o = m.obstacles.expect("obstacles");
    // Sphere: 4.5 m from the surface until it jumps to 1.0 m at t = 2.
    assert_eq!(o.pairs[0].obstacle, "s");
    assert_eq!(o.pairs[0].min_distance_m, 1.0);
    assert_eq!(o.pairs[0].t_s, 2.0);
    // Wall: 3 m from the plane y = −3.
    assert_eq!(o.pairs[1].min_distance_m, 3.0);
    assert_eq!(o.clearance_min_m, 0.5);
    assert_eq!(
        ObstacleGeometry::Sphere {
            centre: v(0.0, 0.0, 0.0),
            radius: 1.0
        }
        .surface_distance(&v(0.0, 0.5, 0.0)),
        -0.5
    );
}
