//! Specific rejections, each asserting the field path and the reason.
//!
//! Invalid messages are written with `postcard::to_allocvec` directly
//! (bypassing `encode`, which would refuse them), or by patching golden
//! bytes where the type system cannot even hold the bad value (ids).

use flockmesh_schemas::limits::{
    MAX_CLUSTERS, MAX_CLUSTER_MEMBERS, MAX_NEIGHBOURS, MAX_OBSTACLES, MAX_PAYLOAD_BYTES,
    MAX_STRING_BYTES, MAX_WAYPOINTS,
};
use flockmesh_schemas::{
    decode, encode, Assignment, ClusterMsg, DecodeError, DecodeErrorKind, EncodeError, Estop, Goal,
    Message, Obstacle, ObstacleId, Obstacles, Pose, RobotCmd, RobotState, Setpoint, Shape,
    SimClock, Telemetry, Violation, Waypoint,
};

use crate::common;

/// The raw postcard bytes of a message, valid or not.
fn raw<M: Message>(m: &M) -> Vec<u8> {
    postcard::to_allocvec(m).unwrap()
}

/// Replaces the unique occurrence of `from` in `bytes` by `to`.
fn patch(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let hits: Vec<usize> = bytes
        .windows(from.len())
        .enumerate()
        .filter(|(_, w)| *w == from)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(hits.len(), 1, "pattern {from:02x?} must occur once");
    let mut out = bytes[..hits[0]].to_vec();
    out.extend_from_slice(to);
    out.extend_from_slice(&bytes[hits[0] + from.len()..]);
    out
}

/// A length-prefixed string, as postcard writes it (lengths < 128).
fn lp(s: &str) -> Vec<u8> {
    assert!(s.len() < 128);
    let mut v = vec![s.len() as u8];
    v.extend_from_slice(s.as_bytes());
    v
}

fn err<M: Message>(bytes: &[u8]) -> DecodeError {
    match decode::<M>(bytes) {
        Ok(m) => panic!("{} accepted: {m:?}", M::NAME),
        Err(e) => e,
    }
}

type Setter<M> = fn(&mut M, f64);

/// Puts NaN, inf and -inf at each position; decode, validate and encode
/// must all refuse with the same path.
fn non_finite_everywhere<M: Message + Clone>(base: &M, cases: &[(&str, Setter<M>)]) {
    base.validate().expect("base message is valid");
    for (path, set) in cases {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut m = base.clone();
            set(&mut m, bad);
            let e = err::<M>(&raw(&m));
            assert_eq!(e.path, *path);
            assert!(
                matches!(e.kind, DecodeErrorKind::Invalid(Violation::NotFinite { value }) if value.to_bits() == bad.to_bits()),
                "{e}"
            );
            assert_eq!(e.to_string(), format!("{path}: not finite ({bad})"));
            let v = m.validate().unwrap_err();
            assert_eq!(v.path, *path, "validate and decode disagree");
            match encode(&m) {
                Err(EncodeError::Invalid(v)) => assert_eq!(v.path, *path),
                other => panic!("encode of {path} = {bad}: {other:?}"),
            }
        }
    }
}

#[test]
fn non_finite_floats_in_every_position_class() {
    // Top-level vector components and scalars.
    non_finite_everywhere(
        &common::pose(),
        &[
            ("Pose.q[0]", |m, v| m.q[0] = v),
            ("Pose.q[2]", |m, v| m.q[2] = v),
            ("Pose.p[1]", |m, v| m.p[1] = v),
            ("Pose.yaw_rad", |m, v| m.yaw_rad = v),
        ],
    );
    non_finite_everywhere(
        &common::robot_state(),
        &[
            ("RobotState.q[1]", |m, v| m.q[1] = v),
            ("RobotState.p[2]", |m, v| m.p[2] = v),
            ("RobotState.yaw_rad", |m, v| m.yaw_rad = v),
            ("RobotState.yaw_rate_rad_s", |m, v| m.yaw_rate_rad_s = v),
        ],
    );
    // Inside struct variants of an enum.
    non_finite_everywhere(
        &common::robot_cmd_velocity(),
        &[
            ("RobotCmd.setpoint.Velocity.world[0]", |m, v| {
                if let Setpoint::Velocity { world, .. } = &mut m.setpoint {
                    world[0] = v;
                }
            }),
            ("RobotCmd.setpoint.Velocity.body[2]", |m, v| {
                if let Setpoint::Velocity { body, .. } = &mut m.setpoint {
                    body[2] = v;
                }
            }),
            ("RobotCmd.setpoint.Velocity.yaw_rate_rad_s", |m, v| {
                if let Setpoint::Velocity { yaw_rate_rad_s, .. } = &mut m.setpoint {
                    *yaw_rate_rad_s = v;
                }
            }),
        ],
    );
    non_finite_everywhere(
        &common::robot_cmd_wheels(),
        &[("RobotCmd.setpoint.WheelSpeeds.rad_s[1]", |m, v| {
            if let Setpoint::WheelSpeeds { rad_s } = &mut m.setpoint {
                rad_s[1] = v;
            }
        })],
    );
    // Inside sequence elements and an option.
    non_finite_everywhere(
        &common::goal(),
        &[
            ("Goal.q_r[1]", |m, v| m.q_r[1] = v),
            ("Goal.p_r[0]", |m, v| m.p_r[0] = v),
            ("Goal.waypoints[1].t_s", |m, v| m.waypoints[1].t_s = v),
            ("Goal.waypoints[0].q[2]", |m, v| m.waypoints[0].q[2] = v),
            ("Goal.waypoints[1].p[0]", |m, v| m.waypoints[1].p[0] = v),
            ("Goal.orientation.reference_rad", |m, v| {
                if let Some(o) = &mut m.orientation {
                    o.reference_rad = v;
                }
            }),
        ],
    );
    non_finite_everywhere(
        &common::obstacles(),
        &[
            ("Obstacles.obstacles[0].shape.Sphere.centre[1]", |m, v| {
                if let Shape::Sphere { centre, .. } = &mut m.obstacles[0].shape {
                    centre[1] = v;
                }
            }),
            ("Obstacles.obstacles[0].shape.Sphere.radius", |m, v| {
                if let Shape::Sphere { radius, .. } = &mut m.obstacles[0].shape {
                    *radius = v;
                }
            }),
            ("Obstacles.obstacles[1].shape.Wall.point[0]", |m, v| {
                if let Shape::Wall { point, .. } = &mut m.obstacles[1].shape {
                    point[0] = v;
                }
            }),
            ("Obstacles.obstacles[1].shape.Wall.normal[2]", |m, v| {
                if let Shape::Wall { normal, .. } = &mut m.obstacles[1].shape {
                    normal[2] = v;
                }
            }),
            ("Obstacles.obstacles[1].velocity[2]", |m, v| {
                m.obstacles[1].velocity[2] = v
            }),
        ],
    );
    // The example from the documentation: a third cluster.
    let mut a = common::assignment();
    a.clusters.push(ClusterMsg {
        ugv: common::id("ugv-3"),
        centre: [0.0, 0.0, 0.0],
        members: vec![],
    });
    non_finite_everywhere(
        &a,
        &[
            ("Assignment.clusters[0].centre[0]", |m, v| {
                m.clusters[0].centre[0] = v
            }),
            ("Assignment.clusters[2].centre[1]", |m, v| {
                m.clusters[2].centre[1] = v
            }),
        ],
    );
    non_finite_everywhere(
        &common::telemetry(),
        &[
            ("Telemetry.grad[0]", |m, v| m.grad[0] = v),
            ("Telemetry.cons[1]", |m, v| m.cons[1] = v),
            ("Telemetry.int[2]", |m, v| m.int[2] = v),
            ("Telemetry.beta[0]", |m, v| m.beta[0] = v),
            ("Telemetry.gamma[1]", |m, v| m.gamma[1] = v),
            ("Telemetry.delta[2]", |m, v| m.delta[2] = v),
            ("Telemetry.total[0]", |m, v| m.total[0] = v),
            ("Telemetry.u[1]", |m, v| m.u[1] = v),
        ],
    );
    non_finite_everywhere(
        &common::sim_clock(),
        &[
            ("SimClock.dt_s", |m, v| m.dt_s = v),
            ("SimClock.t_s", |m, v| m.t_s = v),
        ],
    );
}

#[test]
fn the_documented_error_message_is_produced_verbatim() {
    let mut a = common::assignment();
    a.clusters.push(ClusterMsg {
        ugv: common::id("ugv-3"),
        centre: [0.0, f64::NAN, 0.0],
        members: vec![],
    });
    assert_eq!(
        err::<Assignment>(&raw(&a)).to_string(),
        "Assignment.clusters[2].centre[1]: not finite (NaN)"
    );
    assert_eq!(
        encode(&a).unwrap_err().to_string(),
        "cannot encode: Assignment.clusters[2].centre[1]: not finite (NaN)"
    );
}

#[test]
fn a_trailing_byte_is_refused() {
    let mut b = encode(&common::pose()).unwrap();
    b.push(0);
    let e = err::<Pose>(&b);
    assert_eq!(e.path, "Pose");
    assert_eq!(e.kind, DecodeErrorKind::TrailingBytes { count: 1 });
    b.extend_from_slice(&[1, 2, 3]);
    assert_eq!(
        err::<Pose>(&b).kind,
        DecodeErrorKind::TrailingBytes { count: 4 }
    );
}

#[test]
fn bad_ids_are_refused_with_their_path_and_character() {
    let pose = encode(&common::pose()).unwrap();
    for (bad, ch) in [
        ("uav/1", '/'),
        ("uav*1", '*'),
        ("uav$1", '$'),
        ("uav?1", '?'),
        ("uav#1", '#'),
        ("uav@1", '@'),
        ("uav 1", ' '),
    ] {
        let e = err::<Pose>(&patch(&pose, &lp("uav-1"), &lp(bad)));
        assert_eq!(e.path, "Pose.header.sender");
        let DecodeErrorKind::Rejected { reason } = &e.kind else {
            panic!("{e}");
        };
        assert!(reason.contains(&format!("{ch:?} at byte 3")), "{reason}");
        assert!(reason.contains(bad), "{reason}");
    }
    let e = err::<Pose>(&patch(&pose, &lp("uav-1"), &lp("")));
    assert_eq!(e.path, "Pose.header.sender");
    assert!(e.to_string().contains("must not be empty"), "{e}");
    let long = "u".repeat(65);
    let e = err::<Pose>(&patch(&pose, &lp("uav-1"), &lp(&long)));
    assert!(
        e.to_string().contains("65 bytes exceeds the bound 64"),
        "{e}"
    );
    // Invalid UTF-8 in an id is caught before the id check.
    let e = err::<Pose>(&patch(
        &pose,
        &lp("uav-1"),
        &[5, b'u', 0xff, b'v', b'-', b'1'],
    ));
    assert_eq!(
        (e.path.as_str(), &e.kind),
        ("Pose.header.sender", &DecodeErrorKind::BadUtf8)
    );

    // Ids deep inside sequences.
    let a = encode(&common::assignment()).unwrap();
    let e = err::<Assignment>(&patch(&a, &lp("uav-2"), &lp("uav.2")));
    assert_eq!(e.path, "Assignment.clusters[0].members[1]");
    let e = err::<Assignment>(&patch(&a, &lp("ugv-2"), &lp("ugv/2")));
    assert_eq!(e.path, "Assignment.clusters[1].ugv");
    let g = encode(&common::goal()).unwrap();
    let e = err::<Goal>(&patch(&g, &lp("uav-2"), &lp("**")));
    assert_eq!(e.path, "Goal.orientation.agent");
    let o = encode(&common::obstacles()).unwrap();
    let e = err::<Obstacles>(&patch(&o, &lp("pillar"), &lp("pil/ar")));
    assert_eq!(e.path, "Obstacles.obstacles[0].id");
    assert!(e.to_string().contains("invalid obstacle id"), "{e}");
}

#[test]
fn over_long_sequences_and_strings_are_refused_by_their_bound() {
    fn check<M: Message>(m: &M, path: &str, len: usize, max: usize) {
        // decode: refused from the length prefix, by the field's bound.
        let e = err::<M>(&raw(m));
        assert_eq!(e.path, path);
        assert_eq!(
            e.kind,
            DecodeErrorKind::Rejected {
                reason: format!("length {len} exceeds the bound {max}")
            }
        );
        // encode: refused by validate, same path.
        match encode(m) {
            Err(EncodeError::Invalid(v)) => {
                assert_eq!(v.path, path);
                assert_eq!(v.violation, Violation::TooLong { len, max });
            }
            other => panic!("{path}: {other:?}"),
        }
    }

    let mut g = common::goal();
    g.waypoints = (0..=MAX_WAYPOINTS)
        .map(|i| Waypoint {
            t_s: i as f64,
            q: [0.0; 3],
            p: [0.0; 3],
        })
        .collect();
    check(&g, "Goal.waypoints", MAX_WAYPOINTS + 1, MAX_WAYPOINTS);

    let mut o = common::obstacles();
    o.obstacles = (0..=MAX_OBSTACLES)
        .map(|i| Obstacle {
            id: ObstacleId::new(format!("o{i}")).unwrap(),
            shape: Shape::Sphere {
                centre: [0.0; 3],
                radius: 1.0,
            },
            velocity: [0.0; 3],
        })
        .collect();
    check(&o, "Obstacles.obstacles", MAX_OBSTACLES + 1, MAX_OBSTACLES);

    let mut a = common::assignment();
    a.clusters = (0..=MAX_CLUSTERS)
        .map(|i| ClusterMsg {
            ugv: common::id(&format!("g{i}")),
            centre: [0.0; 3],
            members: vec![],
        })
        .collect();
    check(&a, "Assignment.clusters", MAX_CLUSTERS + 1, MAX_CLUSTERS);

    let mut a = common::assignment();
    a.clusters[1].members = (0..=MAX_CLUSTER_MEMBERS)
        .map(|i| common::id(&format!("m{i}")))
        .collect();
    check(
        &a,
        "Assignment.clusters[1].members",
        MAX_CLUSTER_MEMBERS + 1,
        MAX_CLUSTER_MEMBERS,
    );

    let mut t = common::telemetry();
    t.neighbours = (0..=MAX_NEIGHBOURS)
        .map(|i| common::id(&format!("n{i}")))
        .collect();
    check(
        &t,
        "Telemetry.neighbours",
        MAX_NEIGHBOURS + 1,
        MAX_NEIGHBOURS,
    );

    let mut e = common::estop();
    e.reason = "x".repeat(MAX_STRING_BYTES + 1);
    check(&e, "Estop.reason", MAX_STRING_BYTES + 1, MAX_STRING_BYTES);

    let mut c = common::sim_clock();
    // Zero-padded so the ids stay sorted: only the length is wrong.
    c.roster = (0..=MAX_NEIGHBOURS)
        .map(|i| common::id(&format!("a{i:05}")))
        .collect();
    check(&c, "SimClock.roster", MAX_NEIGHBOURS + 1, MAX_NEIGHBOURS);
}

#[test]
fn huge_length_prefixes_are_refused_before_allocating() {
    let mut g = common::goal();
    g.waypoints.clear();
    g.orientation = None;
    let b = encode(&g).unwrap();
    // The layout ends with: waypoints length (0x00), orientation tag (0x00).
    assert_eq!(&b[b.len() - 2..], &[0x00, 0x00]);
    let mut huge = b[..b.len() - 2].to_vec();
    huge.extend_from_slice(&[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01]);
    huge.push(0x00);
    let e = err::<Goal>(&huge);
    assert_eq!(e.path, "Goal.waypoints");
    assert_eq!(
        e.kind,
        DecodeErrorKind::LengthExceedsInput {
            len: u64::MAX,
            remaining: 1
        }
    );

    // A string length far beyond the input.
    let pose = encode(&common::pose()).unwrap();
    let mut b = vec![0xff, 0xff, 0xff, 0xff, 0x0f];
    b.extend_from_slice(&pose[6..]);
    let e = err::<Pose>(&b);
    assert_eq!(e.path, "Pose.header.sender");
    assert!(
        matches!(
            e.kind,
            DecodeErrorKind::LengthExceedsInput {
                len: 0xffff_ffff,
                ..
            }
        ),
        "{e}"
    );

    // A prefix that fits the input but not the bound is refused by the
    // bound, before any element is decoded.
    let mut t = common::telemetry();
    t.neighbours.clear();
    let b = encode(&t).unwrap();
    // Put a 5000-element prefix (0x88 0x27) where the empty list (0x00,
    // before loop_period_us = a0 9c 01) was, and pad with 10 000 junk bytes.
    let mut b = patch(
        &b,
        &[0x00, 0xa0, 0x9c, 0x01],
        &[0x88, 0x27, 0xa0, 0x9c, 0x01],
    );
    b.extend(std::iter::repeat_n(0xee, 10_000));
    let e = err::<Telemetry>(&b);
    assert_eq!(e.path, "Telemetry.neighbours");
    assert_eq!(
        e.kind,
        DecodeErrorKind::Rejected {
            reason: "length 5000 exceeds the bound 4096".into()
        }
    );
}

#[test]
fn unknown_enum_tags_name_the_field_and_the_enum() {
    fn unknown(e: &DecodeError, path: &str, enum_name: &'static str, tag: u32, variants: usize) {
        assert_eq!(e.path, path, "{e}");
        assert_eq!(
            e.kind,
            DecodeErrorKind::UnknownVariant {
                enum_name,
                tag,
                variants
            },
            "{e}"
        );
    }
    // Pose: ... sender, seq 0x2a, stamp tag 0x00, tick 0x07, kind 0x00, ...
    let pose = encode(&common::pose()).unwrap();
    let kind = patch(&pose, &[0x2a, 0x00, 0x07, 0x00], &[0x2a, 0x00, 0x07, 0x02]);
    unknown(&err::<Pose>(&kind), "Pose.kind", "RobotKind", 2, 2);
    let stamp = patch(&pose, &[0x2a, 0x00, 0x07], &[0x2a, 0x05, 0x07]);
    unknown(&err::<Pose>(&stamp), "Pose.header.stamp", "Stamp", 5, 2);
    assert_eq!(
        err::<Pose>(&stamp).to_string(),
        "Pose.header.stamp: unknown variant tag 5 for Stamp (2 variants)"
    );
    // A tag beyond u32.
    let big = patch(
        &pose,
        &[0x2a, 0x00, 0x07],
        &[0x2a, 0x80, 0x80, 0x80, 0x80, 0x10, 0x07],
    );
    let e = err::<Pose>(&big);
    assert_eq!(e.path, "Pose.header.stamp");
    assert!(
        matches!(e.kind, DecodeErrorKind::IntegerOverflow { .. }),
        "{e}"
    );

    // RobotCmd: ... tick 0x07, mode 0x00, setpoint tag 0x00, ...
    let cmd = encode(&common::robot_cmd_velocity()).unwrap();
    let mode = patch(&cmd, &[0x07, 0x07, 0x00, 0x00], &[0x07, 0x07, 0x03, 0x00]);
    unknown(&err::<RobotCmd>(&mode), "RobotCmd.mode", "CmdMode", 3, 3);
    let sp = patch(&cmd, &[0x07, 0x07, 0x00, 0x00], &[0x07, 0x07, 0x00, 0x02]);
    unknown(&err::<RobotCmd>(&sp), "RobotCmd.setpoint", "Setpoint", 2, 2);

    // Obstacles: ... id "pillar", shape tag 0x00, ...
    let ob = encode(&common::obstacles()).unwrap();
    let mut pillar = lp("pillar");
    pillar.push(0x00);
    let mut bad = lp("pillar");
    bad.push(0x07);
    unknown(
        &err::<Obstacles>(&patch(&ob, &pillar, &bad)),
        "Obstacles.obstacles[0].shape",
        "Shape",
        7,
        2,
    );

    // Telemetry: ... seq 0x2c, Tick 0x00 0x07, mode 0x00, ...
    let t = encode(&common::telemetry()).unwrap();
    let bad = patch(&t, &[0x2c, 0x00, 0x07, 0x00], &[0x2c, 0x00, 0x07, 0x09]);
    unknown(&err::<Telemetry>(&bad), "Telemetry.mode", "CmdMode", 9, 3);
}

#[test]
fn bad_bool_and_option_tags_are_refused() {
    // Estop: ... engaged 0x01, reason "operator".
    let e = encode(&common::estop()).unwrap();
    let mut from = vec![0x01];
    from.extend(lp("operator"));
    let mut to = vec![0x02];
    to.extend(lp("operator"));
    let err_ = err::<Estop>(&patch(&e, &from, &to));
    assert_eq!(err_.path, "Estop.engaged");
    assert_eq!(err_.kind, DecodeErrorKind::BadBool { byte: 2 });

    // Goal ends with the orientation: tag 0x01, reference, agent "uav-2".
    let g = encode(&common::goal()).unwrap();
    let i = g.len() - (1 + 8 + 6);
    assert_eq!(g[i], 0x01);
    let mut b = g.clone();
    b[i] = 0x02;
    let e = err::<Goal>(&b);
    assert_eq!(e.path, "Goal.orientation");
    assert_eq!(e.kind, DecodeErrorKind::BadOptionTag { byte: 2 });
}

#[test]
fn non_canonical_and_overflowing_varints_are_refused() {
    let pose = encode(&common::pose()).unwrap();
    // seq 42 = 0x2a; the overlong form 0xaa 0x00 means the same.
    let overlong = patch(&pose, &[0x2a, 0x00, 0x07], &[0xaa, 0x00, 0x00, 0x07]);
    let e = err::<Pose>(&overlong);
    assert_eq!(
        (e.path.as_str(), &e.kind),
        ("Pose.header.seq", &DecodeErrorKind::BadVarint)
    );
    // postcard itself would accept it; we refuse so encodings stay unique.
    assert!(postcard::from_bytes::<Pose>(&overlong).is_ok());

    let t = encode(&common::telemetry()).unwrap();
    // loop_period_us 20000 = a0 9c 01; put 2^32 there.
    let big = patch(&t, &[0xa0, 0x9c, 0x01], &[0x80, 0x80, 0x80, 0x80, 0x10]);
    let e = err::<Telemetry>(&big);
    assert_eq!(e.path, "Telemetry.loop_period_us");
    assert_eq!(
        e.kind,
        DecodeErrorKind::IntegerOverflow {
            value: 1 << 32,
            ty: "u32"
        }
    );
}

#[test]
fn oversize_payloads_are_refused_both_ways() {
    let big = vec![0u8; MAX_PAYLOAD_BYTES + 1];
    let e = err::<Pose>(&big);
    assert_eq!(e.path, "Pose");
    assert_eq!(
        e.kind,
        DecodeErrorKind::TooLarge {
            len: MAX_PAYLOAD_BYTES + 1,
            max: MAX_PAYLOAD_BYTES
        }
    );
    // An assignment within every per-field bound but over 1 MiB in total:
    // 20 clusters of 1000 ids of 64 bytes.
    let mut a = common::assignment();
    a.clusters = (0..20)
        .map(|c| ClusterMsg {
            ugv: common::id(&format!("g{c}")),
            centre: [0.0; 3],
            members: (0..1000)
                .map(|m| common::id(&format!("{c:02}-{m:0>61}")))
                .collect(),
        })
        .collect();
    match encode(&a) {
        Err(EncodeError::TooLarge { message, len, max }) => {
            assert_eq!(message, "Assignment");
            assert!(len > 20 * 1000 * 65, "{len}");
            assert_eq!(max, MAX_PAYLOAD_BYTES);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn semantic_rules_are_enforced_on_both_sides() {
    fn both<M: Message>(m: &M, path: &str, violation: Violation) {
        let e = err::<M>(&raw(m));
        assert_eq!(e.path, path);
        assert_eq!(e.kind, DecodeErrorKind::Invalid(violation.clone()));
        let v = m.validate().unwrap_err();
        assert_eq!((v.path.as_str(), &v.violation), (path, &violation));
    }

    let mut o = common::obstacles();
    o.obstacles[0].shape = Shape::Sphere {
        centre: [0.0; 3],
        radius: 0.0,
    };
    both(
        &o,
        "Obstacles.obstacles[0].shape.Sphere.radius",
        Violation::NotPositive { value: 0.0 },
    );
    let mut o = common::obstacles();
    o.obstacles[1].shape = Shape::Wall {
        point: [0.0; 3],
        normal: [0.0, -0.0, 0.0],
    };
    both(
        &o,
        "Obstacles.obstacles[1].shape.Wall.normal",
        Violation::ZeroVector {
            value: [0.0, -0.0, 0.0],
        },
    );
    let mut o = common::obstacles();
    o.obstacles[1].id = o.obstacles[0].id.clone();
    both(
        &o,
        "Obstacles.obstacles[1].id",
        Violation::Duplicate {
            id: "pillar".into(),
        },
    );

    let mut g = common::goal();
    g.waypoints[1].t_s = 0.0;
    both(
        &g,
        "Goal.waypoints[1].t_s",
        Violation::NotIncreasing {
            previous: 0.0,
            value: 0.0,
        },
    );
    let mut g = common::goal();
    g.waypoints[0].t_s = -1.0;
    both(
        &g,
        "Goal.waypoints[0].t_s",
        Violation::Negative { value: -1.0 },
    );

    let mut a = common::assignment();
    a.clusters[1].members.push(common::id("uav-1"));
    both(
        &a,
        "Assignment.clusters[1].members[1]",
        Violation::Duplicate { id: "uav-1".into() },
    );
    let mut a = common::assignment();
    a.clusters[1].ugv = common::id("ugv-1");
    both(
        &a,
        "Assignment.clusters[1].ugv",
        Violation::Duplicate { id: "ugv-1".into() },
    );

    let mut c = common::sim_clock();
    c.dt_s = 0.0;
    both(&c, "SimClock.dt_s", Violation::NotPositive { value: 0.0 });
    let mut c = common::sim_clock();
    c.t_s = -0.02;
    both(&c, "SimClock.t_s", Violation::Negative { value: -0.02 });
    let mut c = common::sim_clock();
    c.roster = vec![
        common::id("uav-1"),
        common::id("uav-2"),
        common::id("uav-2"),
    ];
    both(
        &c,
        "SimClock.roster[2]",
        Violation::Duplicate { id: "uav-2".into() },
    );
    let mut c = common::sim_clock();
    c.roster = vec![common::id("uav-2"), common::id("uav-1")];
    both(
        &c,
        "SimClock.roster[1]",
        Violation::NotSorted {
            previous: "uav-2".into(),
            id: "uav-1".into(),
        },
    );
    assert_eq!(
        c.validate().unwrap_err().to_string(),
        "SimClock.roster[1]: must be sorted ascending: \"uav-1\" comes after \"uav-2\""
    );
}

#[test]
fn other_types_are_refused_for_a_payload() {
    // A Pose payload read as a RobotState runs out of bytes for the yaw rate.
    let pose = encode(&common::pose()).unwrap();
    let e = err::<RobotState>(&pose);
    assert_eq!(
        (e.path.as_str(), &e.kind),
        ("RobotState.yaw_rate_rad_s", &DecodeErrorKind::UnexpectedEnd)
    );
    // A SimClock read as an Estop: the bool byte after seq/stamp is 0x07.
    let clock = encode(&common::sim_clock()).unwrap();
    let e = err::<Estop>(&clock);
    assert_eq!(e.path, "Estop.engaged");
    // And the reverse direction also fails.
    assert!(decode::<SimClock>(&encode(&common::estop()).unwrap()).is_err());
}

#[test]
fn a_clock_whose_cells_do_not_match_its_roster_is_refused() {
    let mut c = common::sim_clock();
    c.cells.pop();
    let err = encode(&c).unwrap_err().to_string();
    assert!(
        err.contains("SimClock.cells") && err.contains("length 2") && err.contains("3"),
        "{err}"
    );
    // No cells at all: the flat layout.
    c.cells.clear();
    let bytes = encode(&c).unwrap();
    assert_eq!(decode::<SimClock>(&bytes).unwrap(), c);
}
