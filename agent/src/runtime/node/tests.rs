//! The node's decisions on exact outputs: each test feeds inputs with
//! literal times and asserts the whole list of what comes out, in order.

use std::time::Duration;

use flockmesh_schemas::{encode, CmdMode, Goal, Header, RobotKind as WireKind, RobotState, Stamp};

use super::test_support::*;
use super::*;
use crate::law::{Neighbour, Vec3};
use crate::runtime::failsafe::Mode;
use crate::safety::{Other, SafetyView};
use crate::step::StepInput;

#[test]
fn a_realtime_step_publishes_pose_then_telemetry_then_command() {
    let mut n = realtime("");
    assert_eq!(
        n.poll_timeout(),
        Some(Duration::ZERO),
        "the first step is due at once"
    );
    let outs = n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    assert_eq!(brief(&outs), strings(&["mode Hold -> Track"]));
    let outs = n.handle_timeout(at(0));
    let stamp = Stamp::UnixNanos(UNIX0);
    assert_eq!(
        brief(&outs),
        vec![
            format!("pose #1 {stamp:?}"),
            "telemetry #1 Track neighbours []".to_owned(),
            "cmd #1 Track tick 1".to_owned(),
        ]
    );
    assert_eq!(n.poll_timeout(), Some(Duration::from_millis(20)));
    assert_eq!(n.report().steps, 1);
    assert_eq!(n.report().commands, 1);
}

#[test]
fn missed_steps_are_skipped_not_caught_up() {
    let mut n = realtime("");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    n.handle_timeout(at(0));
    // Woken 65 ms later: one step, and the next on the 20 ms grid.
    let outs = n.handle_timeout(at(65));
    assert_eq!(
        outs.iter()
            .filter(|o| matches!(o, Output::Command(_)))
            .count(),
        1
    );
    assert_eq!(n.poll_timeout(), Some(Duration::from_millis(80)));
    assert!(
        n.handle_timeout(at(70)).is_empty(),
        "nothing is due at 70 ms"
    );
    assert_eq!(n.report().steps, 2);
}

#[test]
fn without_state_the_robot_holds_then_stops() {
    let mut n = realtime("");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    n.handle_timeout(at(0));
    let outs = n.handle_timeout(at(500));
    assert_eq!(
        brief(&outs)[1..],
        strings(&[
            "mode Track -> Hold",
            "telemetry #2 Hold neighbours []",
            "cmd #2 Hold tick 2"
        ])
    );
    let outs = n.handle_timeout(at(2000));
    assert_eq!(
        brief(&outs)[1..],
        strings(&[
            "mode Hold -> Stop",
            "telemetry #3 Stop neighbours []",
            "cmd #3 Stop tick 3"
        ])
    );
    assert_eq!(n.mode(), Mode::Stop);
}

#[test]
fn an_estop_stops_at_once_latches_and_releases() {
    let mut n = realtime("");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    n.handle_timeout(at(0));
    let outs = n.handle(estop(true, 1), at(5));
    assert_eq!(
        brief(&outs),
        strings(&["mode Track -> Estop", "cmd #2 Stop tick 1"]),
        "the Stop goes out at once, not at the next step"
    );
    assert!(
        n.handle(estop(true, 2), at(6)).is_empty(),
        "a repeat changes nothing"
    );
    // Latched while states keep coming.
    n.handle(state(2, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(19));
    let outs = n.handle_timeout(at(20));
    assert_eq!(brief(&outs)[2], "cmd #3 Stop tick 2");
    let outs = n.handle(estop(false, 3), at(25));
    assert_eq!(brief(&outs), strings(&["mode Estop -> Track"]));
}

#[test]
fn a_clear_older_than_the_estop_is_refused_and_counted() {
    let mut n = realtime("");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    n.handle_timeout(at(0));
    n.handle(estop(true, 100), at(5));
    assert_eq!(n.mode(), Mode::Estop);
    // A replayed clear (stamp 0) and one from before the estop.
    for stamp in [0, 99] {
        let outs = n.handle(estop(false, stamp), at(6));
        assert!(
            matches!(
                &outs[..],
                [Output::Event(Event::Rejected {
                    reason: DropReason::StaleClear,
                    ..
                })] | []
            ),
            "{outs:?}"
        );
        assert_eq!(
            n.mode(),
            Mode::Estop,
            "a clear stamped {stamp} released the estop"
        );
    }
    assert_eq!(n.drops.of(DropReason::StaleClear), 2);
    // A later estop moves the bar; the clear of its own time releases.
    n.handle(estop(true, 200), at(7));
    n.handle(estop(false, 150), at(8));
    assert_eq!(n.mode(), Mode::Estop);
    let outs = n.handle(estop(false, 200), at(9));
    assert_eq!(brief(&outs), strings(&["mode Estop -> Track"]));
    // With nothing latched, a clear changes nothing and is not a drop.
    n.handle(estop(false, 1), at(10));
    assert_eq!(n.drops.of(DropReason::StaleClear), 3);
    assert_eq!(n.mode(), Mode::Track);
}

#[test]
fn a_forged_pose_is_counted_against_the_sender_it_claims() {
    let mut n = realtime("");
    n.handle(
        pose("uav2", 10, Stamp::UnixNanos(UNIX0), [0.5, 0.0, 1.0]),
        at(0),
    );
    n.handle(
        pose("uav2", u64::MAX, Stamp::UnixNanos(UNIX0), [7.5, 0.0, 1.0]),
        at(1),
    );
    n.handle(
        pose("uav2", 11, Stamp::UnixNanos(UNIX0), [0.51, 0.0, 1.0]),
        at(20),
    );
    // Beyond the world bound: refused by the decoder as implausible.
    let far = Input::Sample {
        source: Source::Pose,
        key: keys().pose(&id("uav3")),
        bytes: {
            let mut b = encode(&pose_msg("uav3", 1, Stamp::Tick(0), [0.25, 0.0, 1.0])).unwrap();
            let at = b
                .windows(8)
                .position(|w| w == 0.25f64.to_le_bytes())
                .unwrap();
            b[at..at + 8].copy_from_slice(&1e160f64.to_le_bytes());
            b
        },
    };
    n.handle(far, at(21));
    n.handle(
        Input::Unsealed {
            key: keys().robot_state(&id("uav1")),
        },
        at(22),
    );
    let rows: Vec<(DropReason, Option<String>, u64)> = n
        .drops
        .rows()
        .into_iter()
        .map(|r| (r.reason, r.sender.map(|s| s.as_str().to_owned()), r.count))
        .collect();
    assert_eq!(
        rows,
        vec![
            (DropReason::Implausible, Some("uav3".into()), 1),
            (DropReason::OutOfSequence, Some("uav2".into()), 1),
            (DropReason::Unsealed, Some("uav1".into()), 1),
        ]
    );
    // The real uav2 kept its slot.
    assert_eq!(n.table.get("uav2").unwrap().pose.seq, 11);
    // And the telemetry carries the rows.
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(23));
    let outs = n.handle_timeout(at(40));
    let t = outs
        .iter()
        .find_map(|o| match o {
            Output::Telemetry(t) => Some(t),
            _ => None,
        })
        .unwrap();
    assert_eq!(t.drops.len(), 3);
    assert_eq!(t.dropped_samples, 3);
}

#[test]
fn a_stranger_in_range_is_no_part_of_a_shape() {
    let mut n = realtime(
        "[formation]\nkind = \"shape\"\n[formation.points]\nuav1 = [0.0, 0.0, 0.0]\nuav2 = [0.5, 0.0, 0.0]\n",
    );
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    n.handle(
        pose("uav2", 1, Stamp::UnixNanos(UNIX0), [0.5, 0.0, 1.0]),
        at(0),
    );
    n.handle(
        pose("intruder", 1, Stamp::UnixNanos(UNIX0), [0.0, 0.6, 1.0]),
        at(0),
    );
    let outs = n.handle_timeout(at(0));
    assert!(
        !outs
            .iter()
            .any(|o| matches!(o, Output::Event(Event::StepFailed(_)))),
        "{outs:?}"
    );
    assert_eq!(
        brief(&outs)[1],
        "telemetry #1 Track neighbours [\"uav2\"]",
        "the stranger is no neighbour"
    );
}

#[test]
fn a_malformed_sample_is_dropped_counted_and_the_rest_goes_on() {
    let mut n = realtime("");
    let garbage = Input::Sample {
        source: Source::Goal,
        key: keys().goal(),
        bytes: vec![0xff, 0x00, 0x13],
    };
    let outs = n.handle(garbage.clone(), at(0));
    assert!(
        matches!(
            &outs[..],
            [Output::Event(Event::Rejected {
                sender_total: 1,
                ..
            })]
        ),
        "{outs:?}"
    );
    n.handle(garbage, at(1));
    assert_eq!(n.report().dropped_samples, 2);
    assert_eq!(n.goal(), None);
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(2));
    let outs = n.handle_timeout(at(2));
    assert_eq!(brief(&outs)[2], "cmd #1 Track tick 1", "still commanding");
}

#[test]
fn queries_are_answered_from_the_state() {
    let mut n = realtime("");
    assert_eq!(n.answer(Served::Goal, None), None);
    assert_eq!(n.answer(Served::Pose, None), None, "no pose published yet");
    let goal = Goal {
        header: Header::new(id("station"), 1, Stamp::UnixNanos(1)),
        q_r: [2.0, 0.0, 1.0],
        p_r: [0.0; 3],
        orientation: None,
        waypoints: Vec::new(),
    };
    n.handle(input(Source::Goal, keys().goal(), &goal), at(0));
    assert_eq!(n.answer(Served::Goal, None), Some(Reply::Goal(goal)));
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [1.0, 0.0, 1.0]), at(0));
    let outs = n.handle_timeout(at(0));
    let Output::Pose(published) = &outs[0] else {
        panic!("{outs:?}")
    };
    let mine = Some(Reply::Pose(published.clone()));
    assert_eq!(n.answer(Served::Pose, None), mine);
    assert_eq!(n.answer(Served::Pose, Some("1,0,1.5,1")), mine);
    assert_eq!(
        n.answer(Served::Pose, Some("5,0,1,1")),
        None,
        "out of range"
    );
    assert_eq!(n.answer(Served::Pose, Some("1,0")), None, "a bad parameter");
    assert_eq!(
        n.answer(Served::Assignment, None),
        None,
        "a UAV follows none"
    );
}

#[test]
fn the_receive_delay_holds_a_neighbour_until_it_is_due() {
    let mut n = realtime("receive_delay_ms = 100.0");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 1.0]), at(0));
    let near = pose("uav2", 1, Stamp::UnixNanos(UNIX0), [0.5, 0.0, 1.0]);
    assert!(n.handle(near, at(0)).is_empty());
    assert_eq!(n.poll_timeout(), Some(Duration::ZERO));
    let outs = n.handle_timeout(at(0));
    assert_eq!(brief(&outs)[1], "telemetry #1 Track neighbours []");
    for ms in [20, 40, 60, 80] {
        n.handle_timeout(at(ms));
    }
    assert_eq!(n.poll_timeout(), Some(Duration::from_millis(100)));
    let outs = n.handle_timeout(at(100));
    assert_eq!(brief(&outs)[1], "telemetry #6 Track neighbours [\"uav2\"]");
}

#[test]
fn a_lockstep_tick_waits_for_the_neighbour_and_computes_the_controllers_step() {
    let mut n = lockstep("");
    let own_q = [0.0, 0.0, 1.0];
    let other_q = [0.3, 0.1, 1.0];
    assert!(n.handle(state(1, Stamp::Tick(0), own_q), at(0)).is_empty());
    assert_eq!(
        n.poll_timeout(),
        None,
        "lockstep has no timer before a tick"
    );
    let outs = n.handle(clock(0, &["uav1", "uav2"]), at(1));
    assert_eq!(brief(&outs), strings(&["pose #1 Tick(0)"]));
    assert_eq!(n.poll_timeout(), Some(Duration::from_millis(5001)));
    let outs = n.handle(pose("uav2", 1, Stamp::Tick(0), other_q), at(2));
    assert_eq!(
        brief(&outs),
        strings(&[
            "mode Hold -> Track",
            "telemetry #1 Track neighbours [\"uav2\"]",
            "cmd #1 Track tick 0"
        ])
    );
    // The same as a direct controller step on the same inputs.
    let mut controller = n.config().controller().unwrap();
    let neighbours = [Neighbour {
        id: "uav2".into(),
        q: Vec3::from(other_q),
        p: Vec3::zeros(),
    }];
    let others = [Other {
        q: Vec3::from(other_q),
        p: Vec3::zeros(),
        age_s: 0.0,
        lost: false,
    }];
    let direct = controller
        .step(
            &StepInput {
                id: "uav1",
                q: Vec3::from(own_q),
                p: Vec3::zeros(),
                yaw_rad: 0.0,
                neighbours: &neighbours,
                obstacles: &[],
                goal: None,
                orientation: None,
                safety: SafetyView {
                    others: &others,
                    obstacles: None,
                    obstacle_velocities: &[],
                },
            },
            0.02,
        )
        .unwrap();
    let w = direct.command.world_velocity;
    assert_eq!(world_velocity(&outs), [w.x, w.y, w.z]);
    assert_eq!(n.poll_timeout(), None, "the tick is done");
}

#[test]
fn a_lockstep_agent_off_the_roster_computes_nothing() {
    let mut n = lockstep("");
    n.handle(state(1, Stamp::Tick(0), [0.0, 0.0, 1.0]), at(0));
    assert!(n.handle(clock(0, &["uav2"]), at(1)).is_empty());
    assert!(n
        .handle(pose("uav2", 1, Stamp::Tick(0), [1.0, 0.0, 1.0]), at(2))
        .is_empty());
    assert_eq!(n.report().steps, 0);
}

#[test]
fn an_overdue_tick_names_who_is_missing_and_keeps_waiting() {
    let mut n = lockstep("");
    n.handle(state(1, Stamp::Tick(0), [0.0, 0.0, 1.0]), at(0));
    n.handle(clock(0, &["uav1", "uav2", "uav3"]), at(0));
    n.handle(pose("uav3", 1, Stamp::Tick(0), [0.0, 1.0, 1.0]), at(1));
    assert!(n.handle_timeout(at(4999)).is_empty());
    let outs = n.handle_timeout(at(5000));
    assert_eq!(
        outs,
        vec![Output::Event(Event::LockstepWaiting {
            tick: 0,
            poses_of_tick: 0,
            missing: vec!["uav2".to_owned()],
            assignment: false,
        })]
    );
    assert_eq!(n.report().lockstep_timeouts, 1);
    assert_eq!(n.poll_timeout(), Some(Duration::from_millis(10_000)));
    let outs = n.handle(pose("uav2", 1, Stamp::Tick(0), [1.0, 0.0, 1.0]), at(7000));
    assert_eq!(brief(&outs).last().unwrap(), "cmd #1 Track tick 0");
}

#[test]
fn a_lockstep_estop_is_timed_by_the_simulation_clock() {
    let mut n = lockstep("");
    n.handle(state(1, Stamp::Tick(0), [0.0, 0.0, 1.0]), at(0));
    n.handle(clock(0, &["uav1"]), at(0));
    let outs = n.handle(estop(true, 1), at(90_000));
    let [Output::Event(Event::ModeChange(t)), Output::Command(c)] = &outs[..] else {
        panic!("{outs:?}")
    };
    assert_eq!(
        (t.to, t.at),
        (Mode::Estop, Duration::ZERO),
        "tick 0, not 90 s"
    );
    assert_eq!((c.mode, c.tick), (CmdMode::Stop, 0));
}

#[test]
fn a_lone_ugv_elects_itself_and_publishes_its_assignment_on_the_tick() {
    let toml = "id = \"ugv1\"\nkind = \"ugv\"\nfleet = \"t\"\ntiming = \"lockstep\"\n\
        [limits]\nmax_speed = 0.5\n[ugv]\nd_ugv = 0.9\nangle_deg = 180.0\npeer_radius = 0.15\n\
        [coordinator]\ncandidate = true\nperiod_s = 0.5\n";
    let mut n = Node::new(AgentConfig::from_toml(toml).unwrap(), at(0)).unwrap();
    let s = RobotState {
        header: Header::new(id("ugv1"), 1, Stamp::Tick(0)),
        kind: WireKind::Ugv,
        q: [0.0, 0.0, 0.0],
        p: [0.0; 3],
        yaw_rad: 0.0,
        yaw_rate_rad_s: 0.0,
        battery: None,
        link: None,
        settled: true,
    };
    n.handle(
        input(Source::State, keys().robot_state(&id("ugv1")), &s),
        at(0),
    );
    let outs = n.handle(clock(0, &["ugv1"]), at(0));
    assert_eq!(
        brief(&outs),
        strings(&[
            "pose #1 Tick(0)",
            "Coord(Elected { term: 1 })",
            "assignment Tick(0) by ugv1",
            "mode Hold -> Track",
            "telemetry #1 Hold neighbours []",
            "cmd #1 Hold tick 0",
        ]),
        "no cluster members yet: the UGV holds"
    );
    let Some(Reply::Assignment(a)) = n.answer(Served::Assignment, None) else {
        panic!("a leader answers with what it follows")
    };
    assert_eq!(a.term, 1);
}
