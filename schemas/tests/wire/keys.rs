//! Key expressions, checked with Zenoh's own parser (`zenoh-keyexpr`):
//! every built key is a valid canonical key expression, parses back to its
//! topic, and each wildcard matches exactly the concrete keys it should.

use flockmesh_schemas::keys::{KEY_ROOT, WIRE_VERSION};
use flockmesh_schemas::{parse_key, AgentId, FleetName, Keys, ObstacleId, ParsedKey, Topic};
use proptest::prelude::*;
use zenoh_keyexpr::keyexpr;

use crate::common;

fn ke(s: &str) -> &keyexpr {
    keyexpr::new(s).unwrap_or_else(|e| panic!("{s:?} is not a Zenoh key expression: {e}"))
}

fn topics(id: &AgentId, ob: &ObstacleId) -> Vec<Topic> {
    vec![
        Topic::Pose { id: id.clone() },
        Topic::RobotState { id: id.clone() },
        Topic::RobotCmd { id: id.clone() },
        Topic::Goal,
        Topic::Obstacles,
        Topic::Obstacle { id: ob.clone() },
        Topic::Candidate { id: id.clone() },
        Topic::Assignment,
        Topic::Estop,
        Topic::Flight,
        Topic::Mocap { id: id.clone() },
        Topic::Telemetry { id: id.clone() },
        Topic::SimClock,
        Topic::Alive { id: id.clone() },
    ]
}

/// A wildcard key and the topics it should match.
type Wildcard = (String, fn(&Topic) -> bool);

/// Which wildcard should match which topic.
fn wildcards(keys: &Keys) -> Vec<Wildcard> {
    vec![
        (keys.all_poses(), |t| matches!(t, Topic::Pose { .. })),
        (keys.all_robot_states(), |t| {
            matches!(t, Topic::RobotState { .. })
        }),
        (keys.all_robot_cmds(), |t| {
            matches!(t, Topic::RobotCmd { .. })
        }),
        (keys.all_obstacles(), |t| {
            matches!(t, Topic::Obstacle { .. })
        }),
        (keys.all_candidates(), |t| {
            matches!(t, Topic::Candidate { .. })
        }),
        (keys.all_telemetry(), |t| {
            matches!(t, Topic::Telemetry { .. })
        }),
        (keys.all_alive(), |t| matches!(t, Topic::Alive { .. })),
        (keys.all_mocap(), |t| matches!(t, Topic::Mocap { .. })),
        (keys.fleet_wildcard(), |_| true),
    ]
}

/// The named builder for each topic agrees with `Keys::topic`.
fn named(keys: &Keys, t: &Topic) -> String {
    match t {
        Topic::Pose { id } => keys.pose(id),
        Topic::RobotState { id } => keys.robot_state(id),
        Topic::RobotCmd { id } => keys.robot_cmd(id),
        Topic::Goal => keys.goal(),
        Topic::Obstacles => keys.obstacles(),
        Topic::Obstacle { id } => keys.obstacle(id),
        Topic::Candidate { id } => keys.candidate(id),
        Topic::Assignment => keys.assignment(),
        Topic::Estop => keys.estop(),
        Topic::Flight => keys.flight(),
        Topic::Mocap { id } => keys.mocap(id),
        Topic::Telemetry { id } => keys.telemetry(id),
        Topic::SimClock => keys.sim_clock(),
        Topic::Alive { id } => keys.alive(id),
        other => panic!("untested topic {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn built_keys_are_canonical_and_parse_back(
        fleet in common::fleet(),
        id in common::agent_id(),
        ob in common::obstacle_id(),
    ) {
        let keys = Keys::new(&fleet);
        let prefix = format!("{KEY_ROOT}/{WIRE_VERSION}/{fleet}/");
        for topic in topics(&id, &ob) {
            let key = keys.topic(&topic);
            prop_assert_eq!(&key, &named(&keys, &topic));
            prop_assert!(key.starts_with(&prefix), "{}", key);
            // Valid and already canonical (keyexpr::new refuses non-canon).
            ke(&key);
            prop_assert!(!key.contains('*'), "{}", key);
            let parsed = parse_key(&key).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(parsed, ParsedKey { fleet: fleet.clone(), topic: topic.clone() });
        }
    }

    #[test]
    fn wildcards_match_exactly_their_topics_in_their_fleet(
        fleet in common::fleet(),
        other_fleet in common::fleet(),
        id in common::agent_id(),
        other_id in common::agent_id(),
        ob in common::obstacle_id(),
    ) {
        prop_assume!(fleet != other_fleet);
        let keys = Keys::new(&fleet);
        let others = Keys::new(&other_fleet);
        let mut concrete = Vec::new();
        for t in topics(&id, &ob).into_iter().chain(topics(&other_id, &ob)) {
            concrete.push((keys.topic(&t), t.clone(), true));
            concrete.push((others.topic(&t), t, false));
        }
        for (wild, should) in wildcards(&keys) {
            let w = ke(&wild);
            prop_assert!(wild.contains('*'), "{}", wild);
            prop_assert!(parse_key(&wild).is_err(), "wildcard {} parsed as concrete", wild);
            for (key, topic, same_fleet) in &concrete {
                let k = ke(key);
                let expected = *same_fleet && should(topic);
                prop_assert_eq!(w.includes(k), expected, "{} includes {}", wild, key);
                prop_assert_eq!(w.intersects(k), expected, "{} intersects {}", wild, key);
            }
        }
    }

    #[test]
    fn distinct_topics_never_share_a_key(
        fleet in common::fleet(),
        id in common::agent_id(),
        ob in common::obstacle_id(),
    ) {
        let keys = Keys::new(&fleet);
        let built: Vec<String> = topics(&id, &ob).iter().map(|t| keys.topic(t)).collect();
        for (i, a) in built.iter().enumerate() {
            for b in &built[i + 1..] {
                prop_assert!(!ke(a).intersects(ke(b)), "{} and {}", a, b);
            }
        }
    }
}

#[test]
fn ids_that_look_like_key_syntax_cannot_be_built() {
    // The id rule is what keeps keys well-formed: none of these can become
    // an id, so none can reach a key builder.
    for bad in ["*", "**", "a/b", "$*", "a?b", "#", "@x", ""] {
        assert!(AgentId::new(bad).is_err(), "{bad:?}");
        assert!(FleetName::new(bad).is_err(), "{bad:?}");
    }
    // What Zenoh thinks of them, for the record: several are valid key
    // expressions with another meaning (wildcards, extra chunks).
    assert!(keyexpr::new("flockmesh/v6/f/pose/*").is_ok());
    assert!(keyexpr::new("flockmesh/v6/f/pose/a/b").is_ok());
    assert!(keyexpr::new("flockmesh/v6/f/pose/a?b").is_err());
}

#[test]
fn the_fleet_wildcard_covers_the_whole_fleet_and_nothing_else() {
    let keys = Keys::new(&FleetName::new("lund").unwrap());
    let wild = keys.fleet_wildcard();
    let all = ke(&wild);
    assert!(all.includes(ke(&keys.all_poses())));
    assert!(all.includes(ke(&keys.all_robot_states())));
    assert!(!all.intersects(ke("flockmesh/v6/lund2/goal")));
    assert!(!all.intersects(ke("flockmesh/v1/lund/goal")));
    // Zenoh's `**` also matches zero chunks, so the bare prefix is covered;
    // no topic is published there.
    assert!(all.includes(ke("flockmesh/v6/lund")));
}

#[test]
fn one_agents_sharded_poses_are_covered_in_every_cell_and_no_one_elses() {
    use flockmesh_schemas::keys::Cell;
    let keys = Keys::new(&FleetName::new("lund").unwrap());
    let me = AgentId::new("uav1").unwrap();
    let other = AgentId::new("uav2").unwrap();
    let mine = ke_owned(keys.cell_poses_of(&me));
    for cell in [
        Cell { x: 0, y: 0 },
        Cell { x: -3, y: 7 },
        Cell {
            x: i32::MIN,
            y: i32::MAX,
        },
    ] {
        assert!(mine.includes(ke(&keys.cell_pose(cell, &me))));
        assert!(!mine.intersects(ke(&keys.cell_pose(cell, &other))));
    }
    assert!(!mine.intersects(ke(&keys.pose(&me))));
    assert!(ke(&keys.all_poses()).includes(&mine));
}

fn ke_owned(s: String) -> zenoh_keyexpr::OwnedKeyExpr {
    zenoh_keyexpr::OwnedKeyExpr::new(s).unwrap()
}
