//! The lockstep tick gate: waits, readies, times out with the missing list.

use flockmesh_agent::runtime::lockstep::{Begin, GateConfig, GateState, TickGate};
use std::time::Duration;

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn roster(ids: &[&str]) -> Vec<String> {
    ids.iter().map(|s| (*s).to_owned()).collect()
}

fn gate() -> TickGate {
    TickGate::new(
        "me",
        GateConfig {
            timeout: ms(200),
            capacity: 16,
        },
    )
    .unwrap()
}

#[test]
fn waits_until_every_neighbour_has_a_pose_of_the_previous_tick() {
    let mut g = gate();
    assert_eq!(g.ready(ms(0)), GateState::Waiting); // nothing begun
    assert_eq!(
        g.begin(5, &roster(&["me", "b", "a"]), ms(1_000)),
        Begin::Started
    );
    assert_eq!(g.missing(), ["a", "b"]); // own id not expected
    g.pose_seen("a", 3); // t - 2: too old
    assert_eq!(g.ready(ms(1_010)), GateState::Waiting);
    g.pose_seen("a", 4); // t - 1: enough
    assert_eq!(g.missing(), ["b"]);
    assert_eq!(g.ready(ms(1_020)), GateState::Waiting);
    g.pose_seen("b", 5);
    assert_eq!(g.ready(ms(1_030)), GateState::Ready);
    assert_eq!(g.ready(ms(1_030)), GateState::Ready); // idempotent
}

#[test]
fn times_out_exactly_at_the_timeout_with_the_missing_ids() {
    let mut g = gate();
    g.begin(2, &roster(&["c", "a", "b"]), ms(1_000));
    g.pose_seen("b", 1);
    assert_eq!(g.ready(ms(1_199)), GateState::Waiting);
    assert_eq!(
        g.ready(ms(1_200)),
        GateState::TimedOut {
            missing: vec!["a".into(), "c".into()]
        }
    );
    // A late pose that completes the set turns it into Ready.
    g.pose_seen("a", 2);
    g.pose_seen("c", 1);
    assert_eq!(g.ready(ms(1_300)), GateState::Ready);
}

#[test]
fn tick_zero_needs_any_pose() {
    let mut g = gate();
    g.begin(0, &roster(&["a"]), ms(0));
    assert_eq!(g.ready(ms(0)), GateState::Waiting);
    g.pose_seen("a", 0);
    assert_eq!(g.ready(ms(0)), GateState::Ready);
}

#[test]
fn early_poses_carry_over_to_the_next_tick() {
    let mut g = gate();
    g.begin(1, &roster(&["a", "b"]), ms(0));
    g.pose_seen("a", 1);
    g.pose_seen("b", 1);
    g.pose_seen("a", 2); // a is already a tick ahead
    assert_eq!(g.ready(ms(5)), GateState::Ready);
    assert_eq!(g.begin(3, &roster(&["a", "b"]), ms(20)), Begin::Started);
    // Needs >= 2: a has 2, b only 1; a lower tick later does not regress a.
    g.pose_seen("a", 0);
    assert_eq!(g.latest("a"), Some(2));
    assert_eq!(g.missing(), ["b"]);
    g.pose_seen("b", 2);
    assert_eq!(g.ready(ms(25)), GateState::Ready);
}

#[test]
fn duplicate_begin_keeps_the_original_deadline() {
    let mut g = gate();
    g.begin(4, &roster(&["a"]), ms(1_000));
    assert_eq!(g.begin(4, &roster(&["a"]), ms(1_150)), Begin::Duplicate);
    assert_eq!(
        g.ready(ms(1_200)),
        GateState::TimedOut {
            missing: vec!["a".into()]
        }
    );
}

#[test]
fn a_restart_forgets_the_previous_run() {
    let mut g = gate();
    g.begin(100, &roster(&["a"]), ms(0));
    g.pose_seen("a", 100);
    assert_eq!(g.ready(ms(1)), GateState::Ready);
    assert_eq!(g.begin(0, &roster(&["a"]), ms(10)), Begin::Restarted);
    assert_eq!(g.latest("a"), None);
    assert_eq!(g.ready(ms(11)), GateState::Waiting);
}

#[test]
fn roster_changes_and_capacity_bound_the_ids_tracked() {
    let mut g = TickGate::new(
        "me",
        GateConfig {
            timeout: ms(200),
            capacity: 2,
        },
    )
    .unwrap();
    assert!(!g.pose_seen("me", 1));
    assert!(g.pose_seen("a", 1));
    assert!(g.pose_seen("b", 1));
    assert!(!g.pose_seen("c", 1)); // full
    assert!(g.pose_seen("a", 2)); // known ids still update
                                  // A roster without `b` forgets it and makes room.
    g.begin(2, &roster(&["a", "c"]), ms(0));
    assert_eq!(g.latest("b"), None);
    assert!(g.pose_seen("c", 1));
    assert_eq!(g.ready(ms(0)), GateState::Ready);
    // An empty roster (alone in the sim) is ready at once.
    g.begin(3, &[], ms(10));
    assert_eq!(g.ready(ms(10)), GateState::Ready);
}

#[test]
fn zero_timeout_is_refused() {
    let err = TickGate::new(
        "me",
        GateConfig {
            timeout: Duration::ZERO,
            capacity: 1,
        },
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "lockstep.timeout = 0ns is invalid: must be > 0"
    );
}
