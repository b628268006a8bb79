//! The neighbour table: sequence ordering, staleness, lost and gone
//! entries, range and kind filters, sorted output, capacity, `near`
//! queries.

use flockmesh_agent::law::{Neighbour, Vec3};
use flockmesh_agent::runtime::neighbours::{
    KindFilter, Near, NeighbourConfig, NeighbourEntry, NeighbourError, NeighbourTable, PoseSample,
    Upsert,
};
use flockmesh_agent::step::RobotKind;
use flockmesh_schemas::Stamp;
use proptest::prelude::*;
use std::time::Duration;

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn pose(kind: RobotKind, seq: u64, q: [f64; 3], p: [f64; 3]) -> PoseSample {
    PoseSample {
        kind,
        q: Vec3::from(q),
        p: Vec3::from(p),
        yaw_rad: 0.0,
        seq,
        stamp: Stamp::UnixNanos(seq * 20_000_000),
        phase: flockmesh_schemas::FlightPhase::Flying,
    }
}

fn uav(seq: u64, q: [f64; 3]) -> PoseSample {
    pose(RobotKind::Uav, seq, q, [0.0; 3])
}

fn table() -> NeighbourTable {
    NeighbourTable::new("me", NeighbourConfig::default()).unwrap()
}

fn ids(ns: &[Neighbour]) -> Vec<&str> {
    ns.iter().map(|n| &*n.id).collect()
}

fn ids_of(es: &[&NeighbourEntry]) -> Vec<String> {
    es.iter().map(|e| e.id.clone()).collect()
}

fn fresh_ages(t: &NeighbourTable, now: Duration) -> Vec<(String, Duration)> {
    t.fresh(now)
        .into_iter()
        .map(|(e, age)| (e.id.clone(), age))
        .collect()
}

#[test]
fn newer_seq_replaces_older_or_equal_is_ignored() {
    let mut t = table();
    assert_eq!(
        t.upsert("a", uav(5, [1.0, 0.0, 0.0]), ms(0)),
        Ok(Upsert::Inserted { evicted: vec![] })
    );
    assert_eq!(
        t.upsert("a", uav(7, [1.1, 0.0, 0.0]), ms(10)),
        Ok(Upsert::Updated)
    );
    // Reordered (6 < 7) and duplicated (7 = 7) samples are refused.
    assert_eq!(
        t.upsert("a", uav(6, [9.0, 0.0, 0.0]), ms(20)),
        Ok(Upsert::Ignored {
            stored_seq: 7,
            seq: 6
        })
    );
    assert_eq!(
        t.upsert("a", uav(7, [9.0, 0.0, 0.0]), ms(30)),
        Ok(Upsert::Ignored {
            stored_seq: 7,
            seq: 7
        })
    );
    let e = t.get("a").unwrap();
    assert_eq!(e.pose.q, Vec3::new(1.1, 0.0, 0.0));
    assert_eq!(e.pose.seq, 7);
    // An ignored sample does not refresh the entry.
    assert_eq!(e.received_at, ms(10));
}

#[test]
fn a_sender_that_left_is_lost_at_once_and_accepted_again_from_seq_zero() {
    let mut t = table();
    t.upsert("a", uav(100, [1.0, 0.0, 0.0]), ms(0)).unwrap();
    assert!(t.left("a"));
    assert!(!t.left("a"));
    assert!(!t.left("nobody"));
    // The law forgets it at once; the filter keeps it where it was.
    assert!(t
        .candidates(Vec3::zeros(), 10.0, KindFilter::Any, ms(1))
        .is_empty());
    assert_eq!(ids_of(&t.lost(ms(1))), ["a"]);
    assert_eq!(t.lost(ms(1))[0].pose.q, Vec3::new(1.0, 0.0, 0.0));
    // A restart counts its seq from 0 again: a new sequence.
    assert_eq!(
        t.upsert("a", uav(0, [1.5, 0.0, 0.0]), ms(5)),
        Ok(Upsert::Rebased {
            stored_seq: 100,
            seq: 0
        })
    );
    assert!(t.lost(ms(6)).is_empty());
    assert_eq!(
        ids(&t.candidates(Vec3::zeros(), 10.0, KindFilter::Any, ms(6))),
        ["a"]
    );
    // Back to the ordering rule once it has been heard again.
    assert!(matches!(
        t.upsert("a", uav(0, [2.0, 0.0, 0.0]), ms(7)),
        Ok(Upsert::Ignored { .. })
    ));
}

#[test]
fn entries_go_stale_exactly_at_the_bound() {
    let mut t = table();
    t.upsert("a", uav(1, [0.5, 0.0, 0.0]), ms(1_000)).unwrap();
    t.upsert("b", uav(1, [0.0, 0.5, 0.0]), ms(1_200)).unwrap();
    let fresh = |t: &NeighbourTable, now| {
        t.candidates(Vec3::zeros(), 10.0, KindFilter::Any, now)
            .into_iter()
            .map(|n| n.id.to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(fresh(&t, Duration::from_micros(1_499_999)), ["a", "b"]);
    assert_eq!(fresh(&t, ms(1_500)), ["b"]);
    assert_eq!(fresh(&t, ms(1_700)), Vec::<String>::new());
    assert!(t.lost(Duration::from_micros(1_499_999)).is_empty());
    assert_eq!(ids_of(&t.lost(ms(1_500))), ["a"]);
    assert_eq!(ids_of(&t.lost(ms(1_700))), ["a", "b"]);

    // Stale is not gone: entries are dropped at gone_after (2 s).
    assert_eq!(t.prune(ms(1_500)), Vec::<String>::new());
    assert_eq!(
        t.prune(Duration::from_micros(2_999_999)),
        Vec::<String>::new()
    );
    assert_eq!(t.prune(ms(3_000)), ["a"]);
    assert_eq!(t.len(), 1);
    assert_eq!(t.prune(ms(3_200)), ["b"]);
    assert!(t.is_empty());
}

#[test]
fn gone_after_below_staleness_is_refused() {
    let err = NeighbourTable::new(
        "me",
        NeighbourConfig {
            staleness: ms(500),
            gone_after: ms(400),
            ..NeighbourConfig::default()
        },
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "neighbours.gone_after = 400ms is invalid: must be >= neighbours.staleness"
    );
}

#[test]
fn candidates_are_in_range_of_the_wanted_kind_sorted_by_id() {
    let mut t = table();
    // Inserted out of id order.
    t.upsert("c", uav(1, [1.0, 0.0, 0.0]), ms(0)).unwrap();
    t.upsert(
        "a",
        pose(RobotKind::Uav, 1, [0.0, 2.0, 0.0], [0.1, 0.0, 0.0]),
        ms(0),
    )
    .unwrap();
    t.upsert(
        "b",
        pose(RobotKind::Ugv, 1, [0.0, 0.0, 0.5], [0.0; 3]),
        ms(0),
    )
    .unwrap();
    t.upsert("d", uav(1, [3.0, 4.0, 0.0]), ms(0)).unwrap(); // exactly 5 m away
    t.upsert("e", uav(1, [3.0, 3.9, 0.0]), ms(0)).unwrap(); // 4.92 m away

    let all = t.candidates(Vec3::zeros(), 5.0, KindFilter::Any, ms(10));
    assert_eq!(ids(&all), ["a", "b", "c", "e"]);
    assert_eq!(
        all[0],
        Neighbour {
            id: "a".into(),
            q: Vec3::new(0.0, 2.0, 0.0),
            p: Vec3::new(0.1, 0.0, 0.0)
        }
    );
    let uavs = t.candidates(Vec3::zeros(), 5.0, KindFilter::Only(RobotKind::Uav), ms(10));
    assert_eq!(ids(&uavs), ["a", "c", "e"]);
    let ugvs = t.candidates(Vec3::zeros(), 5.0, KindFilter::Only(RobotKind::Ugv), ms(10));
    assert_eq!(ids(&ugvs), ["b"]);
    // The range is around own_q.
    let far = t.candidates(Vec3::new(3.0, 4.0, 0.0), 0.5, KindFilter::Any, ms(10));
    assert_eq!(ids(&far), ["d", "e"]);
    assert!(t
        .candidates(Vec3::zeros(), f64::NAN, KindFilter::Any, ms(10))
        .is_empty());
}

#[test]
fn non_finite_samples_are_refused_and_not_stored() {
    let mut t = table();
    let err = t
        .upsert("a", uav(1, [0.0, f64::NAN, 0.0]), ms(0))
        .unwrap_err();
    assert!(matches!(
        err,
        NeighbourError::NonFinite { ref id, field: "q.y", .. } if id == "a"
    ));
    assert_eq!(err.to_string(), "pose from a: q.y = NaN is not finite");
    let mut s = uav(1, [0.0; 3]);
    s.yaw_rad = f64::INFINITY;
    assert_eq!(
        t.upsert("a", s, ms(0)).unwrap_err().to_string(),
        "pose from a: yaw_rad = inf is not finite"
    );
    assert!(t.is_empty());
}

#[test]
fn a_full_table_evicts_stale_entries_then_refuses_newcomers() {
    let config = NeighbourConfig {
        staleness: ms(500),
        capacity: 2,
        ..NeighbourConfig::default()
    };
    let mut t = NeighbourTable::new("me", config).unwrap();
    t.upsert("a", uav(1, [0.0; 3]), ms(0)).unwrap();
    t.upsert("b", uav(1, [0.0; 3]), ms(300)).unwrap();
    // Both fresh: the newcomer is refused, the table is unchanged.
    assert_eq!(
        t.upsert("c", uav(1, [0.0; 3]), ms(400)),
        Err(NeighbourError::Full {
            id: "c".into(),
            capacity: 2
        })
    );
    // A known sender still updates.
    assert_eq!(
        t.upsert("b", uav(2, [0.0; 3]), ms(450)),
        Ok(Upsert::Updated)
    );
    // At 0.5 s `a` is stale: it makes room.
    assert_eq!(
        t.upsert("c", uav(1, [0.0; 3]), ms(500)),
        Ok(Upsert::Inserted {
            evicted: vec!["a".into()]
        })
    );
    assert_eq!(ids_of(&t.lost(ms(600))), Vec::<String>::new());
    assert_eq!(
        fresh_ages(&t, ms(600)),
        [("b".to_owned(), ms(150)), ("c".to_owned(), ms(100))]
    );
    // A sender that left makes room too.
    assert!(t.left("b"));
    assert_eq!(
        t.upsert("d", uav(1, [0.0; 3]), ms(610)),
        Ok(Upsert::Inserted {
            evicted: vec!["b".into()]
        })
    );
    assert_eq!(
        NeighbourError::Full {
            id: "c".into(),
            capacity: 2
        }
        .to_string(),
        "neighbour table full (2 fresh entries): new sender c refused"
    );
}

#[test]
fn near_answers_fresh_agents_with_their_age() {
    let mut t = table();
    t.upsert("b", uav(1, [1.0, 1.0, 1.0]), ms(100)).unwrap();
    t.upsert("a", uav(1, [1.2, 1.0, 1.0]), ms(300)).unwrap();
    t.upsert("z", uav(1, [1.0, 1.0, 1.3]), ms(0)).unwrap(); // stale at 500 ms
    t.upsert("far", uav(1, [9.0, 1.0, 1.0]), ms(300)).unwrap();
    let got = t.near(Vec3::new(1.0, 1.0, 1.0), 0.5, ms(500));
    assert_eq!(
        got,
        [
            Near {
                id: "a".into(),
                q: Vec3::new(1.2, 1.0, 1.0),
                age: ms(200)
            },
            Near {
                id: "b".into(),
                q: Vec3::new(1.0, 1.0, 1.0),
                age: ms(400)
            },
        ]
    );
    // `fresh` lists the fresh entries of any range, `lost` the rest.
    assert_eq!(
        fresh_ages(&t, ms(500)),
        [
            ("a".to_owned(), ms(200)),
            ("b".to_owned(), ms(400)),
            ("far".to_owned(), ms(200)),
        ]
    );
    assert_eq!(ids_of(&t.lost(ms(500))), ["z"]);
}

proptest! {
    /// Whatever order the samples of one sender arrive in, the table ends
    /// with the highest seq, and candidates are always sorted by id,
    /// unique, within range and never more than the capacity.
    #[test]
    fn highest_seq_wins_and_output_is_sorted(
        samples in prop::collection::vec(
            (0usize..12, 0u64..50, -3.0f64..3.0, -3.0f64..3.0), 1..150)
    ) {
        let config = NeighbourConfig { staleness: ms(500), capacity: 8, ..NeighbourConfig::default() };
        let mut t = NeighbourTable::new("me", config).unwrap();
        let mut best = std::collections::BTreeMap::new();
        for (k, seq, x, y) in &samples {
            let id = format!("n{k:02}");
            if t.upsert(&id, uav(*seq, [*x, *y, 0.0]), ms(0)).is_ok() {
                let e = best.entry(id).or_insert(*seq);
                *e = (*e).max(*seq);
            }
        }
        for (id, seq) in &best {
            prop_assert_eq!(t.get(id).map(|e| e.pose.seq), Some(*seq));
        }
        prop_assert!(t.len() <= 8);
        let c = t.candidates(Vec3::zeros(), 2.0, KindFilter::Any, ms(1));
        prop_assert!(c.windows(2).all(|w| w[0].id < w[1].id));
        prop_assert!(c.iter().all(|n| n.q.norm() < 2.0));
    }
}
