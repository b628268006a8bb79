//! The failsafe supervisor at exact instants: hold at 0.5 s, stop at 2 s,
//! the latched emergency stop, and properties over random event streams.

use flockmesh_agent::runtime::failsafe::{
    Decision, Mode, Reason, Supervisor, SupervisorConfig, Transition,
};
use proptest::prelude::*;
use std::time::Duration;

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn sup() -> Supervisor {
    Supervisor::new(SupervisorConfig::default()).unwrap()
}

fn tr(from: Mode, to: Mode, reason: Reason, at: Duration) -> Option<Transition> {
    Some(Transition {
        from,
        to,
        reason,
        at,
    })
}

#[test]
fn starts_in_hold_and_stays_there_without_own_state() {
    let mut s = sup();
    assert_eq!(s.mode(), Mode::Hold);
    for t in [0, 499, 500, 2_000, 60_000] {
        assert_eq!(
            s.tick(ms(t)),
            Decision {
                mode: Mode::Hold,
                transition: None
            }
        );
    }
    assert_eq!(s.own_state_age(ms(60_000)), None);
}

#[test]
fn first_own_state_enters_track() {
    let mut s = sup();
    let d = s.own_state(ms(100));
    assert_eq!(d.mode, Mode::Track);
    assert_eq!(
        d.transition,
        tr(
            Mode::Hold,
            Mode::Track,
            Reason::OwnStateFresh { age: ms(0) },
            ms(100)
        )
    );
}

#[test]
fn hold_exactly_at_half_a_second_not_before() {
    let mut s = sup();
    s.own_state(ms(1_000));
    let before = s.tick(Duration::from_micros(1_499_999));
    assert_eq!(before.mode, Mode::Track);
    assert_eq!(before.transition, None);
    assert_eq!(s.tick(ms(1_499)).mode, Mode::Track);
    let at = s.tick(ms(1_500));
    assert_eq!(
        at.transition,
        tr(
            Mode::Track,
            Mode::Hold,
            Reason::OwnStateStale {
                age: ms(500),
                hold_after: ms(500)
            },
            ms(1_500)
        )
    );
    assert_eq!(at.mode, Mode::Hold);
    // Staying in Hold is not a transition.
    assert_eq!(s.tick(ms(1_600)).transition, None);
}

#[test]
fn stop_exactly_at_two_seconds_then_track_when_state_returns() {
    let mut s = sup();
    s.own_state(ms(0));
    assert_eq!(s.tick(ms(500)).mode, Mode::Hold);
    let before = s.tick(ms(1_999));
    assert_eq!((before.mode, before.transition), (Mode::Hold, None));
    let at = s.tick(ms(2_000));
    assert_eq!(
        at.transition,
        tr(
            Mode::Hold,
            Mode::Stop,
            Reason::OwnStateLost {
                age: ms(2_000),
                stop_after: ms(2_000)
            },
            ms(2_000)
        )
    );
    // Stop stays however long it takes.
    assert_eq!(s.tick(ms(3_600_000)).mode, Mode::Stop);
    let back = s.own_state(ms(3_600_001));
    assert_eq!(
        back.transition,
        tr(
            Mode::Stop,
            Mode::Track,
            Reason::OwnStateFresh { age: ms(0) },
            ms(3_600_001)
        )
    );
}

#[test]
fn a_long_gap_between_ticks_goes_straight_from_track_to_stop() {
    let mut s = sup();
    s.own_state(ms(0));
    let d = s.tick(ms(2_500));
    assert_eq!(
        d.transition,
        tr(
            Mode::Track,
            Mode::Stop,
            Reason::OwnStateLost {
                age: ms(2_500),
                stop_after: ms(2_000)
            },
            ms(2_500)
        )
    );
}

#[test]
fn estop_is_immediate_and_latched_through_fresh_state() {
    let mut s = sup();
    s.own_state(ms(0));
    let d = s.estop(true, ms(10));
    assert_eq!(
        d.transition,
        tr(Mode::Track, Mode::Estop, Reason::EstopEngaged, ms(10))
    );
    for t in (20..5_000).step_by(20) {
        let d = s.own_state(ms(t));
        assert_eq!((d.mode, d.transition), (Mode::Estop, None), "at {t} ms");
    }
    // Engaging again changes nothing.
    assert_eq!(s.estop(true, ms(5_000)).transition, None);
    assert!(s.estop_latched());
}

#[test]
fn clearing_with_fresh_state_returns_to_track() {
    let mut s = sup();
    s.own_state(ms(0));
    s.estop(true, ms(10));
    s.own_state(ms(900));
    let d = s.estop(false, ms(1_000));
    assert_eq!(
        d.transition,
        tr(
            Mode::Estop,
            Mode::Track,
            Reason::EstopReleased {
                own_state_age: Some(ms(100))
            },
            ms(1_000)
        )
    );
    assert!(!s.estop_latched());
}

#[test]
fn clearing_while_stale_goes_to_hold_or_stop_by_age() {
    let mut s = sup();
    s.own_state(ms(0));
    s.estop(true, ms(10));
    let d = s.estop(false, ms(700));
    assert_eq!(
        d.transition,
        tr(
            Mode::Estop,
            Mode::Hold,
            Reason::EstopReleased {
                own_state_age: Some(ms(700))
            },
            ms(700)
        )
    );

    let mut s = sup();
    s.own_state(ms(0));
    s.estop(true, ms(10));
    let d = s.estop(false, ms(2_000));
    assert_eq!(d.mode, Mode::Stop);
    assert_eq!(
        d.transition.map(|t| t.reason),
        Some(Reason::EstopReleased {
            own_state_age: Some(ms(2_000))
        })
    );
}

#[test]
fn clearing_before_any_own_state_goes_to_hold() {
    let mut s = sup();
    s.estop(true, ms(0));
    let d = s.estop(false, ms(5));
    assert_eq!(
        d.transition,
        tr(
            Mode::Estop,
            Mode::Hold,
            Reason::EstopReleased {
                own_state_age: None
            },
            ms(5)
        )
    );
    assert_eq!(
        d.transition.map(|t| t.to_string()),
        Some("estop -> hold: emergency stop released (no own state yet)".to_owned())
    );
}

#[test]
fn releasing_an_estop_that_is_not_engaged_changes_nothing() {
    let mut s = sup();
    s.own_state(ms(0));
    assert_eq!(
        s.estop(false, ms(10)),
        Decision {
            mode: Mode::Track,
            transition: None
        }
    );
}

#[test]
fn a_clock_going_backwards_counts_as_age_zero() {
    let mut s = sup();
    s.own_state(ms(1_000));
    s.own_state(ms(400)); // an older `now` must not age the state
    assert_eq!(s.tick(ms(900)).mode, Mode::Track);
    assert_eq!(s.own_state_age(ms(900)), Some(ms(0)));
    assert_eq!(s.tick(ms(1_499)).mode, Mode::Track);
    assert_eq!(s.tick(ms(1_500)).mode, Mode::Hold);
}

#[test]
fn custom_bounds_apply() {
    let mut s = Supervisor::new(SupervisorConfig {
        hold_after: ms(100),
        stop_after: ms(100),
    })
    .unwrap();
    s.own_state(ms(0));
    assert_eq!(s.tick(ms(99)).mode, Mode::Track);
    // Equal bounds: straight to Stop, never Hold.
    assert_eq!(s.tick(ms(100)).mode, Mode::Stop);
}

#[derive(Clone, Copy, Debug)]
enum Event {
    Own,
    Engage,
    Release,
    Tick,
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        4 => Just(Event::Own),
        1 => Just(Event::Engage),
        1 => Just(Event::Release),
        4 => Just(Event::Tick),
    ]
}

proptest! {
    /// Over any event stream with non-decreasing times: the supervisor
    /// leaves Estop only on a release; it is in Estop exactly while the
    /// stop is latched; outside Estop the mode is the age rule's; and every
    /// transition starts from the previous mode and ends at the new one.
    #[test]
    fn mode_follows_the_rules(
        steps in prop::collection::vec((event(), 0u64..800), 1..200)
    ) {
        let mut s = sup();
        let mut now = Duration::ZERO;
        let mut prev = s.mode();
        let mut last_own: Option<Duration> = None;
        let mut latched = false;
        for (ev, dt_ms) in steps {
            now += Duration::from_millis(dt_ms);
            let d = match ev {
                Event::Own => { last_own = Some(now); s.own_state(now) }
                Event::Engage => { latched = true; s.estop(true, now) }
                Event::Release => { latched = false; s.estop(false, now) }
                Event::Tick => s.tick(now),
            };
            if prev == Mode::Estop && d.mode != Mode::Estop {
                prop_assert!(matches!(ev, Event::Release));
            }
            prop_assert_eq!(d.mode == Mode::Estop, latched);
            if !latched {
                let expected = match last_own.map(|t| now - t) {
                    None => Mode::Hold,
                    Some(a) if a >= Duration::from_secs(2) => Mode::Stop,
                    Some(a) if a >= Duration::from_millis(500) => Mode::Hold,
                    Some(_) => Mode::Track,
                };
                prop_assert_eq!(d.mode, expected);
            }
            match d.transition {
                Some(t) => {
                    prop_assert_eq!(t.from, prev);
                    prop_assert_eq!(t.to, d.mode);
                    prop_assert_ne!(t.from, t.to);
                    prop_assert_eq!(t.at, now);
                }
                None => prop_assert_eq!(d.mode, prev),
            }
            prev = d.mode;
        }
    }
}
