//! The node's flight phases on exact outputs: orders applied at the next
//! step, replays and older orders ignored, refusals, the late joiner's
//! answer.

use super::test_support::*;
use super::*;
use flockmesh_schemas::{Header, RobotKind as WireKind, RobotState, Stamp};

fn flight_msg(
    seq: u64,
    order: flockmesh_schemas::FlightOrder,
    ids: &[&str],
    force: bool,
) -> flockmesh_schemas::Flight {
    flockmesh_schemas::Flight {
        header: Header::new(id("station"), seq, Stamp::UnixNanos(UNIX0 + seq)),
        order,
        ids: ids.iter().map(|s| id(s)).collect(),
        force,
    }
}

fn telemetry_of(outs: &[Output]) -> &flockmesh_schemas::Telemetry {
    outs.iter()
        .find_map(|o| match o {
            Output::Telemetry(t) => Some(&**t),
            _ => None,
        })
        .expect("telemetry")
}

#[test]
fn a_uav_on_the_floor_waits_for_take_off_then_climbs_and_its_pose_says_so() {
    use flockmesh_schemas::{FlightOrder, FlightPhase};
    let mut n = realtime("");
    n.handle(state(1, Stamp::UnixNanos(UNIX0), [0.0, 0.0, 0.0]), at(0));
    let outs = n.handle_timeout(at(0));
    // On the floor: motors off, the pose and telemetry say ground.
    assert_eq!(brief(&outs)[2], "cmd #1 Stop tick 1");
    let Output::Pose(p) = &outs[0] else { panic!() };
    assert_eq!(p.phase, FlightPhase::Ground);
    assert_eq!(telemetry_of(&outs).phase, FlightPhase::Ground);
    assert!(telemetry_of(&outs).not_ready.is_empty());
    // An order for another robot changes nothing; one for the fleet
    // applies at the next step.
    let order = flight_msg(1, FlightOrder::Takeoff { height_m: 1.0 }, &["uav2"], false);
    n.handle(input(Source::Flight, keys().flight(), &order), at(5));
    let order = flight_msg(2, FlightOrder::Takeoff { height_m: 1.0 }, &[], false);
    assert!(n
        .handle(input(Source::Flight, keys().flight(), &order), at(10))
        .is_empty());
    n.handle(
        state(2, Stamp::UnixNanos(UNIX0 + 15_000_000), [0.0, 0.0, 0.0]),
        at(15),
    );
    let outs = n.handle_timeout(at(20));
    assert!(
        brief(&outs)
            .iter()
            .any(|l| l.contains("Phase { from: Ground, to: TakingOff")),
        "{:?}",
        brief(&outs)
    );
    assert_eq!(world_velocity(&outs), [0.0, 0.0, 0.5]);
    assert_eq!(telemetry_of(&outs).phase, FlightPhase::TakingOff);
    // A replay of the same order, and an older one, are ignored.
    n.handle(input(Source::Flight, keys().flight(), &order), at(25));
    let old = flight_msg(1, FlightOrder::Land, &[], false);
    n.handle(input(Source::Flight, keys().flight(), &old), at(26));
    let outs = n.handle_timeout(at(40));
    assert!(
        !brief(&outs).iter().any(|l| l.contains("Phase")),
        "{:?}",
        brief(&outs)
    );
    // A late joiner asks: the last fleet-wide order.
    assert_eq!(
        n.answer(Served::Flight, None),
        Some(Reply::Flight(order.clone()))
    );
}

#[test]
fn a_take_off_when_not_ready_is_refused_unless_forced() {
    use flockmesh_schemas::{FlightOrder, FlightPhase, NotReady};
    let mut n = realtime("");
    let low = RobotState {
        header: Header::new(id("uav1"), 1, Stamp::UnixNanos(UNIX0)),
        kind: WireKind::Uav,
        q: [0.0; 3],
        p: [0.0; 3],
        yaw_rad: 0.0,
        yaw_rate_rad_s: 0.0,
        battery: Some(0.9),
        link: Some(0.9),
        settled: false,
    };
    n.handle(
        input(Source::State, keys().robot_state(&id("uav1")), &low),
        at(0),
    );
    let outs = n.handle_timeout(at(0));
    let t = telemetry_of(&outs);
    assert_eq!(t.not_ready, vec![NotReady::NotSettled]);
    assert_eq!((t.battery, t.link), (Some(0.9), Some(0.9)));
    let order = flight_msg(1, FlightOrder::Takeoff { height_m: 1.0 }, &[], false);
    n.handle(input(Source::Flight, keys().flight(), &order), at(5));
    let outs = n.handle_timeout(at(20));
    assert!(
        brief(&outs)
            .iter()
            .any(|l| l.contains("FlightRefused") && l.contains("not_settled")),
        "{:?}",
        brief(&outs)
    );
    assert_eq!(telemetry_of(&outs).phase, FlightPhase::Ground);
    let forced = flight_msg(2, FlightOrder::Takeoff { height_m: 1.0 }, &[], true);
    n.handle(input(Source::Flight, keys().flight(), &forced), at(25));
    let outs = n.handle_timeout(at(40));
    assert_eq!(telemetry_of(&outs).phase, FlightPhase::TakingOff);
}
