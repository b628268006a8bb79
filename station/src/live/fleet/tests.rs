//! The live fleet driven sample by sample, without Zenoh.

use super::*;
use flockmesh_schemas::{
    AgentId, AssignmentRef, ClusterMsg, CmdMode, DropCount, FlightPhase, Header, RobotKind, Stamp,
};

fn scenario() -> Scenario {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/6.1.5-uav-ugv.toml"
    );
    Scenario::load(path).unwrap()
}

fn aid(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

fn pose(id: &str, q: [f64; 3]) -> Heard {
    Heard::Pose {
        id: id.into(),
        pose: Pose {
            header: Header::new(aid(id), 1, Stamp::UnixNanos(1)),
            kind: if id.starts_with("ugv") {
                RobotKind::Ugv
            } else {
                RobotKind::Uav
            },
            q,
            p: [0.1, 0.0, 0.0],
            yaw_rad: 0.0,
            phase: FlightPhase::Flying,
        },
    }
}

fn telemetry(id: &str) -> Telemetry {
    Telemetry {
        header: Header::new(aid(id), 1, Stamp::UnixNanos(1)),
        mode: CmdMode::Track,
        grad: [1.0, 0.0, 0.0],
        cons: [0.0, 2.0, 0.0],
        int: [0.0; 3],
        beta: [0.0; 3],
        gamma: [0.0, 0.0, 3.0],
        delta: [0.0; 3],
        total: [1.0, 2.0, 3.0],
        u: [0.5, 0.5, 0.5],
        safe: [0.0; 3],
        safety_infeasible: false,
        neighbours: vec![aid("uav2")],
        loop_period_us: 20_000,
        compute_us: 10,
        dropped_samples: 0,
        drops: Vec::new(),
        assignment: None,
        phase: FlightPhase::Flying,
        battery: None,
        link: None,
        not_ready: Vec::new(),
    }
}

fn tel(t: Telemetry) -> Heard {
    Heard::Telemetry {
        id: t.header.sender.as_str().to_owned(),
        telemetry: Box::new(t),
    }
}

const IDS: [&str; 5] = ["uav1", "uav2", "uav3", "ugv1", "ugv2"];

/// Every agent heard: UAVs at x = 1, 2, 3 (z 1), UGVs at x = -1, -2.
fn heard_fleet() -> LiveFleet {
    let mut f = LiveFleet::new(&scenario(), "recorder");
    for (i, id) in IDS.iter().enumerate() {
        let x = if i < 3 {
            i as f64 + 1.0
        } else {
            2.0 - i as f64
        };
        f.handle(pose(id, [x, 0.0, if i < 3 { 1.0 } else { 0.0 }]));
        f.handle(tel(telemetry(id)));
    }
    f
}

fn assignment(term: u64, leader: &str, seq: u64, clusters: &[(&str, &[&str])]) -> Heard {
    Heard::Assignment(Box::new(Assignment {
        header: Header::new(aid(leader), seq, Stamp::UnixNanos(seq)),
        term,
        leader: aid(leader),
        clusters: clusters
            .iter()
            .map(|(ugv, members)| ClusterMsg {
                ugv: aid(ugv),
                centre: [0.0; 3],
                members: members.iter().map(|m| aid(m)).collect(),
            })
            .collect(),
    }))
}

fn kinds(events: &[Event]) -> Vec<(u64, &EventKind)> {
    events.iter().map(|e| (e.tick, &e.kind)).collect()
}

#[test]
fn rows_start_once_every_agent_sent_a_pose_and_telemetry() {
    let mut f = LiveFleet::new(&scenario(), "recorder");
    assert_eq!(f.not_heard().len(), 5);
    f.handle(pose("uav1", [0.0, 0.0, 1.0]));
    f.handle(tel(telemetry("uav2")));
    let missing = f.not_heard();
    assert_eq!(
        missing,
        [
            "uav1 (no telemetry)",
            "uav2 (no pose, no telemetry)",
            "uav3 (no pose, no telemetry)",
            "ugv1 (no pose, no telemetry)",
            "ugv2 (no pose, no telemetry)"
        ]
    );
    // Telemetry before the first pose is an agent without its state yet.
    f.handle(pose("uav2", [0.0, 0.0, 1.0]));
    assert!(f.not_heard()[1].starts_with("uav2 (no telemetry)"));
    f.handle(tel(telemetry("uav2")));
    assert!(f.not_heard()[1].starts_with("uav3"));
    assert!(heard_fleet().not_heard().is_empty());
}

#[test]
fn a_frame_is_the_latest_pose_and_telemetry_of_every_agent_in_id_order() {
    let mut f = heard_fleet();
    let s = scenario();
    let rec = f.frame(7);
    assert_eq!((rec.tick, rec.t), (7, s.time_of(7)));
    assert_eq!(rec.agents.len(), 5);
    let uav2 = &rec.agents[1];
    assert_eq!(uav2.q, Vec3::new(2.0, 0.0, 1.0));
    assert_eq!((uav2.mq, uav2.mp), (uav2.q, uav2.p));
    assert_eq!(uav2.p, Vec3::new(0.1, 0.0, 0.0));
    assert_eq!(uav2.terms.grad, Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(uav2.terms.total, Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(uav2.u, Vec3::new(0.5, 0.5, 0.5));
    assert_eq!(uav2.neighbours, vec![Arc::<str>::from("uav2")]);
    assert_eq!(rec.agents[3].q, Vec3::new(-1.0, 0.0, 0.0));
    // The scenario's goal until the fleet's goal key says otherwise.
    assert_eq!(rec.goal.unwrap().q, Vec3::new(1.42, 0.0, 1.0));
    assert!(rec.obstacles.is_empty());
    // A newer pose moves the agent in the next frame, nothing else does.
    f.handle(pose("uav2", [2.5, 0.0, 1.0]));
    let next = f.frame(8);
    assert_eq!(next.agents[1].q, Vec3::new(2.5, 0.0, 1.0));
    assert_eq!(next.agents[0], rec.agents[0]);
}

#[test]
fn the_goal_is_the_fleets_and_an_older_reply_does_not_replace_it() {
    let mut f = heard_fleet();
    let goal = |seq: u64, x: f64| {
        Box::new(Goal {
            header: Header::new(aid("mission"), seq, Stamp::UnixNanos(seq)),
            q_r: [x, 0.0, 1.0],
            p_r: [0.0, 0.1, 0.0],
            waypoints: Vec::new(),
            orientation: None,
        })
    };
    f.handle(Heard::Goal(goal(10, 3.0)));
    f.handle(Heard::FetchedGoal(goal(5, 4.0)));
    let g = f.frame(0).goal.unwrap();
    assert_eq!(
        (g.q, g.p),
        (Vec3::new(3.0, 0.0, 1.0), Vec3::new(0.0, 0.1, 0.0))
    );
    f.handle(Heard::FetchedGoal(goal(11, 5.0)));
    assert_eq!(f.frame(1).goal.unwrap().q.x, 5.0);
}

#[test]
fn clusters_follow_the_assignment_and_each_new_one_is_a_clustering() {
    let mut f = heard_fleet();
    let rec = f.frame(0);
    assert_eq!(rec.clusters.len(), 2);
    assert!(rec
        .clusters
        .iter()
        .all(|c| c.members.is_empty() && c.centre.is_none()));
    assert_eq!(rec.cluster_update, None);

    f.handle(assignment(
        1,
        "ugv1",
        1,
        &[("ugv1", &["uav1", "uav2"]), ("ugv2", &["uav3"])],
    ));
    let rec = f.frame(1);
    assert_eq!(rec.clusters[0].ugv, 3);
    assert_eq!(rec.clusters[0].members, [0, 1]);
    assert_eq!(rec.clusters[0].centre, Some(Vec3::new(1.5, 0.0, 1.0)));
    assert_eq!(rec.clusters[1].members, [2]);
    let update = rec.cluster_update.unwrap();
    assert!(update.first && update.reconfigured);
    assert!(update.e_maintain.is_infinite());
    // ‖(1.5,0,1) − (−1,0,0)‖ + ‖(3,0,1) − (−2,0,0)‖
    let expected = (2.5f64.powi(2) + 1.0).sqrt() + (25.0f64 + 1.0).sqrt();
    assert!((update.e_change - expected).abs() < 1e-12);
    // The same assignment again (another UGV's reply): no clustering.
    f.handle(assignment(
        1,
        "ugv1",
        1,
        &[("ugv1", &["uav1", "uav2"]), ("ugv2", &["uav3"])],
    ));
    assert_eq!(f.frame(2).cluster_update, None);
    // The leader's next period, same clusters: an update, not a change.
    f.handle(assignment(
        1,
        "ugv1",
        2,
        &[("ugv1", &["uav2", "uav1"]), ("ugv2", &["uav3"])],
    ));
    let update = f.frame(3).cluster_update.unwrap();
    assert!(!update.first && !update.reconfigured);
    assert!((update.e_maintain - update.e_change).abs() < 1e-12);
    // A move of uav2, and a stale leader's lower term is not a clustering.
    f.handle(assignment(
        0,
        "ugv2",
        9,
        &[("ugv1", &["uav1"]), ("ugv2", &["uav2", "uav3"])],
    ));
    assert_eq!(f.frame(4).cluster_update, None);
    f.handle(assignment(
        1,
        "ugv1",
        3,
        &[("ugv1", &["uav1"]), ("ugv2", &["uav2", "uav3"])],
    ));
    let rec = f.frame(5);
    assert!(rec.cluster_update.unwrap().reconfigured);
    assert_eq!(rec.clusters[1].members, [1, 2]);
    let events = f.take_events();
    let reconfigs: Vec<(u64, bool)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::ClusterReconfigured { first, .. } => Some((e.tick, *first)),
            _ => None,
        })
        .collect();
    assert_eq!(reconfigs, [(1, true), (5, false)]);
}

#[test]
fn each_ugv_follows_the_epoch_its_telemetry_reports() {
    let mut f = heard_fleet();
    f.handle(assignment(
        1,
        "ugv1",
        1,
        &[("ugv1", &["uav1"]), ("ugv2", &["uav2", "uav3"])],
    ));
    f.handle(assignment(
        2,
        "ugv2",
        1,
        &[("ugv1", &["uav1", "uav2"]), ("ugv2", &["uav3"])],
    ));
    let mut t = telemetry("ugv1");
    t.assignment = Some(AssignmentRef {
        term: 1,
        leader: aid("ugv1"),
    });
    f.handle(tel(t));
    let rec = f.frame(0);
    assert_eq!(rec.clusters[0].members, [0], "ugv1 still follows term 1");
    assert_eq!(
        rec.clusters[1].members,
        [2],
        "ugv2 has not said: the highest"
    );
    let events = f.take_events();
    assert!(events.iter().any(|e| e.kind
        == EventKind::UgvAssignment {
            ugv: "ugv1".into(),
            term: 1,
            leader: "ugv1".into()
        }));
    assert!(events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Coordinator { term: 1, .. })));
}

#[test]
fn a_silent_agent_keeps_its_values_and_its_token_gives_left_and_joined() {
    let mut f = heard_fleet();
    let before = f.frame(0);
    f.handle(Heard::Alive {
        id: "uav3".into(),
        up: false,
    });
    let rec = f.frame(1);
    assert_eq!(rec.agents[2], before.agents[2]);
    f.handle(Heard::Alive {
        id: "uav3".into(),
        up: true,
    });
    // Up again while up: nothing; a stranger's token: nothing.
    f.handle(Heard::Alive {
        id: "uav3".into(),
        up: true,
    });
    f.handle(Heard::Alive {
        id: "zz9".into(),
        up: false,
    });
    f.frame(2);
    assert_eq!(
        kinds(&f.take_events()),
        [
            (1, &EventKind::AgentLeft { id: "uav3".into() }),
            (2, &EventKind::AgentJoined { id: "uav3".into() })
        ]
    );
}

#[test]
fn telemetry_gives_phase_changes_and_infeasible_episodes() {
    let mut f = heard_fleet();
    // Before the first frame a phase only says where the record starts.
    let mut t = telemetry("uav1");
    t.phase = FlightPhase::Ground;
    f.handle(tel(t));
    f.handle(tel(telemetry("uav1")));
    f.frame(3);
    assert!(f.take_events().is_empty(), "start-up phases are no events");
    let mut t = telemetry("uav1");
    t.phase = FlightPhase::Landing;
    t.safety_infeasible = true;
    f.handle(tel(t.clone()));
    f.handle(tel(t.clone()));
    f.frame(4);
    t.safety_infeasible = false;
    f.handle(tel(t.clone()));
    t.safety_infeasible = true;
    f.handle(tel(t));
    f.frame(5);
    assert_eq!(
        kinds(&f.take_events()),
        [
            (
                4,
                &EventKind::Phase {
                    id: "uav1".into(),
                    from: FlightPhase::Flying,
                    phase: FlightPhase::Landing
                }
            ),
            (
                4,
                &EventKind::SafetyInfeasible {
                    agent: "uav1".into()
                }
            ),
            (
                5,
                &EventKind::SafetyInfeasible {
                    agent: "uav1".into()
                }
            )
        ]
    );
}

#[test]
fn malformed_samples_and_strangers_are_counted_and_drops_reported_at_the_end() {
    let mut f = heard_fleet();
    for _ in 0..3 {
        f.handle(Heard::Malformed {
            topic: "pose",
            sender: Some("uav1".into()),
        });
    }
    f.handle(Heard::Malformed {
        topic: "telemetry",
        sender: Some("made-up".into()),
    });
    f.handle(pose("uav9", [0.0; 3]));
    let mut t = telemetry("uav2");
    t.drops = vec![DropCount {
        reason: DropReason::OutOfSequence,
        sender: Some(aid("uav1")),
        count: 5,
    }];
    f.handle(tel(t));
    assert_eq!(f.malformed()["pose"], 3);
    assert_eq!(f.malformed()["telemetry"], 1);
    let (n, ids) = f.strangers();
    assert_eq!(
        (n, ids.iter().map(String::as_str).collect::<Vec<_>>()),
        (1, vec!["uav9"])
    );
    f.frame(0);
    let first = f.take_events();
    let end = f.finish(10);
    let dropped = |events: &[Event]| -> Vec<(u64, String, Option<String>, u64)> {
        events
            .iter()
            .filter_map(|e| match &e.kind {
                EventKind::Dropped {
                    by, sender, count, ..
                } => Some((e.tick, by.clone(), sender.clone(), *count)),
                _ => None,
            })
            .collect()
    };
    let uav1 = Some("uav1".to_string());
    assert_eq!(
        dropped(&first),
        [
            (0, "recorder".into(), uav1.clone(), 1),
            (0, "recorder".into(), uav1.clone(), 2),
            (0, "recorder".into(), None, 1),
            (0, "uav2".into(), uav1.clone(), 5),
        ]
    );
    assert_eq!(dropped(&end), [(10, "recorder".into(), uav1, 3)]);
}
