//! UAV–UGV coupling in the pure runner (DESIGN §4): a UGV follows the
//! centre of its UAV cluster at `d_ugv` and `angle_deg`.

mod common;

use flockmesh_simbridge::metrics;
use flockmesh_simbridge::runner::{simulate, EventKind};
use flockmesh_simbridge::scenario::AgentKind;

/// Three UAVs hovering in a triangle of side d (already in formation, no
/// goal), one UGV starting 1.4 m away on the wrong side.
const TOY: &str = r#"
[scenario]
name = "toy-ugv"
dt_s = 0.02
duration_s = 40.0
neighbour_delay_ticks = 1

[gains.ugv]
c1_alpha = 1.0
c3_alpha = 0.0
c1_delta = 0.5

[[agents]]
id = "uav1"
kind = "uav"
q = [0.5, 0.0, 1.0]
[[agents]]
id = "uav2"
kind = "uav"
q = [-0.25, 0.4330127018922193, 1.0]
[[agents]]
id = "uav3"
kind = "uav"
q = [-0.25, -0.4330127018922193, 1.0]
[[agents]]
id = "ugv1"
kind = "ugv"
q = [1.4, 0.3, 0.0]

[ugv]
d_ugv = 0.6
angle_deg = 90.0
cluster_rule = "stable"

[expect]
ugv_cluster_error_final_max_m = 0.05
"#;

#[test]
fn ugv_ends_at_d_ugv_from_its_cluster_at_the_commanded_angle() {
    let scenario = common::scenario(TOY);
    let run = simulate(&scenario).expect("run");
    let last = run.ticks.last().expect("ticks");
    let ugv = run.agent_index("ugv1").expect("ugv1");
    assert_eq!(run.agents[ugv].kind, AgentKind::Ugv);

    // The cluster is the three UAVs; its centre is their centroid (0, 0, 1).
    assert_eq!(last.clusters.len(), 1);
    assert_eq!(last.clusters[0].members, vec![0, 1, 2]);
    let q = last.agents[ugv].q;
    let centre = (last.agents[0].q + last.agents[1].q + last.agents[2].q) / 3.0;
    let dx = q.x - centre.x;
    let dy = q.y - centre.y;
    let distance = (dx * dx + dy * dy).sqrt();
    let angle_deg = dy.atan2(dx).to_degrees();
    assert!((distance - 0.6).abs() < 0.05, "distance {distance}");
    assert!((angle_deg - 90.0).abs() < 5.0, "angle {angle_deg}");
    // The UGV stays on the ground.
    assert_eq!(q.z, 0.0);
    // Its only neighbour is the virtual cluster agent.
    assert_eq!(
        last.agents[ugv].neighbours,
        vec![std::sync::Arc::<str>::from("cluster-ugv1")]
    );

    let m = metrics::compute(&scenario, &run);
    assert_eq!(m.ugvs.len(), 1);
    let u = &m.ugvs[0];
    assert!(u.final_error_m.expect("final error") < 0.05);
    assert!(u.final_angle_error_deg.expect("angle").abs() < 5.0);
    assert!(m.all_checks_passed, "{:?}", m.checks);
    // One cluster for one UGV: the first update is the only one that
    // changes anything.
    let c = m.clusters.expect("cluster metrics");
    assert_eq!(c.updates, scenario.ticks());
    assert_eq!(c.reconfigurations, 0);
}

#[test]
fn a_ugv_with_an_empty_cluster_holds_its_position() {
    // One UAV, two UGVs: under the stable rule one UGV gets the UAV and the
    // other an empty cluster.
    let text = r#"
[scenario]
name = "empty-cluster"
dt_s = 0.02
duration_s = 2.0

[[agents]]
id = "uav1"
kind = "uav"
q = [0.0, 0.0, 1.0]
[[agents]]
id = "ugv1"
kind = "ugv"
q = [0.5, 0.0, 0.0]
[[agents]]
id = "ugv2"
kind = "ugv"
q = [5.0, 5.0, 0.0]

[ugv]
d_ugv = 0.5
"#;
    let scenario = common::scenario(text);
    let run = simulate(&scenario).expect("run");
    let ugv2 = run.agent_index("ugv2").expect("ugv2");
    let mut saw_empty = false;
    for rec in &run.ticks {
        let cluster = rec
            .clusters
            .iter()
            .find(|c| c.ugv == ugv2)
            .expect("a cluster record per UGV");
        if cluster.members.is_empty() {
            saw_empty = true;
            assert_eq!(cluster.centre, None);
            let a = &rec.agents[ugv2];
            assert_eq!(a.u, nalgebra::Vector3::zeros());
            assert!(a.neighbours.is_empty());
        }
        assert_eq!(rec.agents[ugv2].q, nalgebra::Vector3::new(5.0, 5.0, 0.0));
    }
    assert!(saw_empty, "ugv2 should have had an empty cluster");
    // The first clustering is announced.
    assert!(run
        .events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::ClusterReconfigured { first: true, .. })));
}
