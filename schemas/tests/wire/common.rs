//! Sample messages (the golden instances) and proptest strategies that
//! generate valid messages.

use flockmesh_schemas::limits;
use flockmesh_schemas::{
    AgentId, Assignment, AssignmentRef, ClusterMsg, CmdMode, DropCount, DropReason, Estop,
    FleetName, Flight, FlightOrder, FlightPhase, Goal, Header, NotReady, Obstacle, ObstacleId,
    Obstacles, OrientationRef, Pose, RobotCmd, RobotKind, RobotState, Setpoint, Shape, SimClock,
    Stamp, Telemetry, Waypoint,
};
use proptest::prelude::*;

pub fn id(s: &str) -> AgentId {
    AgentId::new(s).expect("test id is valid")
}

pub fn header(sender: &str, seq: u64, stamp: Stamp) -> Header {
    Header::new(id(sender), seq, stamp)
}

// ---- the golden instances: exact binary fractions, so hex dumps and the
// ---- README's Python output are easy to read.

pub fn pose() -> Pose {
    Pose {
        header: header("uav-1", 42, Stamp::Tick(7)),
        kind: RobotKind::Uav,
        q: [1.0, -2.5, 0.75],
        p: [0.25, 0.0, -0.125],
        yaw_rad: 1.5,
        phase: FlightPhase::Flying,
    }
}

pub fn robot_state() -> RobotState {
    RobotState {
        header: header("ugv-1", 1000, Stamp::UnixNanos(1_700_000_000_000_000_000)),
        kind: RobotKind::Ugv,
        q: [3.0, 4.0, 0.0],
        p: [-0.5, 0.5, 0.0],
        yaw_rad: -1.0,
        yaw_rate_rad_s: 0.125,
        battery: Some(0.75),
        link: None,
        settled: true,
    }
}

pub fn robot_cmd_velocity() -> RobotCmd {
    RobotCmd {
        header: header("uav-1", 43, Stamp::Tick(7)),
        tick: 7,
        mode: CmdMode::Track,
        setpoint: Setpoint::Velocity {
            world: [0.5, -0.25, 0.0],
            body: [0.25, 0.5, 0.0],
            yaw_rate_rad_s: 0.0,
        },
    }
}

pub fn robot_cmd_wheels() -> RobotCmd {
    RobotCmd {
        header: header("ugv-1", 9, Stamp::Tick(8)),
        tick: 8,
        mode: CmdMode::Hold,
        setpoint: Setpoint::WheelSpeeds {
            rad_s: [1.5, -0.75, -0.75],
        },
    }
}

pub fn goal() -> Goal {
    Goal {
        header: header("station", 3, Stamp::UnixNanos(1_000_000_000)),
        q_r: [10.0, 0.0, 1.5],
        p_r: [0.0, 0.0, 0.0],
        waypoints: vec![
            Waypoint {
                t_s: 0.0,
                q: [0.0, 0.0, 1.5],
                p: [0.5, 0.0, 0.0],
            },
            Waypoint {
                t_s: 20.0,
                q: [10.0, 0.0, 1.5],
                p: [0.0, 0.0, 0.0],
            },
        ],
        orientation: Some(OrientationRef {
            reference_rad: 0.5,
            agent: id("uav-2"),
        }),
    }
}

pub fn obstacles() -> Obstacles {
    Obstacles {
        header: header("station", 4, Stamp::Tick(0)),
        obstacles: vec![
            Obstacle {
                id: ObstacleId::new("pillar").unwrap(),
                shape: Shape::Sphere {
                    centre: [5.0, 1.0, 0.0],
                    radius: 0.5,
                },
                velocity: [0.0, 0.0, 0.0],
            },
            Obstacle {
                id: ObstacleId::new("north-wall").unwrap(),
                shape: Shape::Wall {
                    point: [0.0, 8.0, 0.0],
                    normal: [0.0, -1.0, 0.0],
                },
                velocity: [0.0, 0.0, 0.0],
            },
        ],
    }
}

pub fn assignment() -> Assignment {
    Assignment {
        header: header("ugv-1", 12, Stamp::Tick(100)),
        term: 3,
        leader: id("ugv-1"),
        clusters: vec![
            ClusterMsg {
                ugv: id("ugv-1"),
                centre: [1.0, 2.0, 1.5],
                members: vec![id("uav-1"), id("uav-2")],
            },
            ClusterMsg {
                ugv: id("ugv-2"),
                centre: [-4.0, 0.5, 1.5],
                members: vec![id("uav-3")],
            },
        ],
    }
}

pub fn estop() -> Estop {
    Estop {
        header: header("station", 5, Stamp::UnixNanos(1_700_000_000_000_000_000)),
        engaged: true,
        reason: "operator".to_owned(),
    }
}

pub fn flight() -> Flight {
    Flight {
        header: header("station", 6, Stamp::UnixNanos(1_700_000_000_000_000_000)),
        order: FlightOrder::Takeoff { height_m: 1.0 },
        ids: vec![id("uav-1"), id("uav-2")],
        force: false,
    }
}

pub fn telemetry() -> Telemetry {
    Telemetry {
        header: header("uav-1", 44, Stamp::Tick(7)),
        mode: CmdMode::Track,
        grad: [0.125, 0.0, 0.0],
        cons: [0.0, 0.25, 0.0],
        int: [0.0, 0.0, 0.5],
        beta: [-0.5, 0.0, 0.0],
        gamma: [0.0, -1.0, 0.0],
        delta: [0.0, 0.0, 0.0625],
        total: [-0.375, -0.75, 0.5625],
        u: [-0.375, -0.75, 0.5625],
        safe: [0.0, 0.125, 0.0],
        safety_infeasible: false,
        neighbours: vec![id("uav-2"), id("uav-3")],
        loop_period_us: 20_000,
        compute_us: 150,
        dropped_samples: 2,
        assignment: Some(AssignmentRef {
            term: 3,
            leader: id("ugv-1"),
        }),
        drops: vec![
            DropCount {
                reason: DropReason::OutOfSequence,
                sender: Some(id("uav-9")),
                count: 1,
            },
            DropCount {
                reason: DropReason::Malformed,
                sender: None,
                count: 1,
            },
        ],
        phase: FlightPhase::Flying,
        battery: Some(0.5),
        link: Some(1.0),
        not_ready: vec![NotReady::BatteryLow],
    }
}

pub fn sim_clock() -> SimClock {
    SimClock {
        header: header("simbridge", 7, Stamp::Tick(7)),
        tick: 7,
        dt_s: 0.02,
        t_s: 0.14,
        roster: vec![id("uav-1"), id("uav-2"), id("ugv-1")],
        cells: vec![
            Some(flockmesh_schemas::Cell { x: 0, y: -1 }),
            Some(flockmesh_schemas::Cell { x: 1, y: 0 }),
            None,
        ],
    }
}

// ---- strategies for valid messages.

pub fn id_string() -> impl Strategy<Value = String> {
    "[A-Za-z0-9_-]{1,64}"
}

pub fn agent_id() -> impl Strategy<Value = AgentId> {
    id_string().prop_map(|s| AgentId::new(s).unwrap())
}

pub fn fleet() -> impl Strategy<Value = FleetName> {
    id_string().prop_map(|s| FleetName::new(s).unwrap())
}

pub fn obstacle_id() -> impl Strategy<Value = ObstacleId> {
    id_string().prop_map(|s| ObstacleId::new(s).unwrap())
}

/// Any finite f64, subnormals, zeros of both signs and extremes included.
pub fn finite() -> impl Strategy<Value = f64> {
    use proptest::num::f64 as F;
    F::POSITIVE | F::NEGATIVE | F::NORMAL | F::SUBNORMAL | F::ZERO
}

/// Any finite f64 within the physical bounds of a velocity (±100), which
/// every vector field of the protocol accepts; subnormals and zeros of both
/// signs included.
pub fn bounded() -> impl Strategy<Value = f64> {
    finite().prop_map(|x| if x.abs() <= 100.0 { x } else { x % 100.0 })
}

pub fn vec3() -> impl Strategy<Value = [f64; 3]> {
    proptest::array::uniform3(bounded())
}

pub fn stamp() -> impl Strategy<Value = Stamp> {
    prop_oneof![
        any::<u64>().prop_map(Stamp::Tick),
        any::<u64>().prop_map(Stamp::UnixNanos)
    ]
}

pub fn header_s() -> impl Strategy<Value = Header> {
    (agent_id(), any::<u64>(), stamp()).prop_map(|(s, q, t)| Header::new(s, q, t))
}

pub fn kind() -> impl Strategy<Value = RobotKind> {
    prop_oneof![Just(RobotKind::Uav), Just(RobotKind::Ugv)]
}

pub fn mode() -> impl Strategy<Value = CmdMode> {
    prop_oneof![
        Just(CmdMode::Track),
        Just(CmdMode::Hold),
        Just(CmdMode::Stop)
    ]
}

pub fn pose_s() -> impl Strategy<Value = Pose> {
    (header_s(), kind(), vec3(), vec3(), finite()).prop_map(|(header, kind, q, p, yaw_rad)| Pose {
        header,
        kind,
        q,
        p,
        yaw_rad,
        phase: FlightPhase::TakingOff,
    })
}

pub fn robot_state_s() -> impl Strategy<Value = RobotState> {
    (
        header_s(),
        kind(),
        vec3(),
        vec3(),
        finite(),
        finite(),
        proptest::option::of(0.0..=1.0f64),
        proptest::option::of(0.0..=1.0f64),
        any::<bool>(),
    )
        .prop_map(
            |(header, kind, q, p, yaw_rad, yaw_rate_rad_s, battery, link, settled)| RobotState {
                header,
                kind,
                q,
                p,
                yaw_rad,
                yaw_rate_rad_s,
                battery,
                link,
                settled,
            },
        )
}

pub fn setpoint() -> impl Strategy<Value = Setpoint> {
    prop_oneof![
        (vec3(), vec3(), finite()).prop_map(|(world, body, yaw_rate_rad_s)| Setpoint::Velocity {
            world,
            body,
            yaw_rate_rad_s
        }),
        vec3().prop_map(|rad_s| Setpoint::WheelSpeeds { rad_s }),
    ]
}

pub fn robot_cmd_s() -> impl Strategy<Value = RobotCmd> {
    (header_s(), any::<u64>(), mode(), setpoint()).prop_map(|(header, tick, mode, setpoint)| {
        RobotCmd {
            header,
            tick,
            mode,
            setpoint,
        }
    })
}

pub fn goal_s() -> impl Strategy<Value = Goal> {
    let waypoints =
        proptest::collection::vec((0.0..1e6f64, vec3(), vec3()), 0..8).prop_map(|mut raw| {
            // Strictly increasing, non-negative times.
            raw.sort_by(|a, b| a.0.total_cmp(&b.0));
            raw.dedup_by(|a, b| a.0 == b.0);
            raw.into_iter()
                .map(|(t_s, q, p)| Waypoint { t_s, q, p })
                .collect::<Vec<_>>()
        });
    let orientation =
        proptest::option::of((finite(), agent_id()).prop_map(|(reference_rad, agent)| {
            OrientationRef {
                reference_rad,
                agent,
            }
        }));
    (header_s(), vec3(), vec3(), waypoints, orientation).prop_map(
        |(header, q_r, p_r, waypoints, orientation)| Goal {
            header,
            q_r,
            p_r,
            waypoints,
            orientation,
        },
    )
}

pub fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        (vec3(), 1e-9..1e4f64).prop_map(|(centre, radius)| Shape::Sphere { centre, radius }),
        (
            vec3(),
            vec3().prop_filter("a normal of norm >= 1e-6", |n| {
                n.iter().map(|c| c * c).sum::<f64>().sqrt() >= limits::MIN_DIRECTION_NORM
            })
        )
            .prop_map(|(point, normal)| Shape::Wall { point, normal }),
    ]
}

pub fn obstacles_s() -> impl Strategy<Value = Obstacles> {
    let list =
        proptest::collection::btree_map(obstacle_id(), (shape(), vec3()), 0..6).prop_map(|m| {
            m.into_iter()
                .map(|(id, (shape, velocity))| Obstacle {
                    id,
                    shape,
                    velocity,
                })
                .collect::<Vec<_>>()
        });
    (header_s(), list).prop_map(|(header, obstacles)| Obstacles { header, obstacles })
}

pub fn assignment_s() -> impl Strategy<Value = Assignment> {
    let ugvs = proptest::collection::btree_set(agent_id(), 0..5);
    let uavs = proptest::collection::btree_set(agent_id(), 0..12);
    (
        header_s(),
        any::<u64>(),
        agent_id(),
        ugvs,
        uavs,
        proptest::collection::vec(vec3(), 5),
        any::<u64>(),
    )
        .prop_map(|(header, term, leader, ugvs, uavs, centres, split)| {
            let n = ugvs.len();
            let mut clusters: Vec<ClusterMsg> = ugvs
                .into_iter()
                .zip(centres)
                .map(|(ugv, centre)| ClusterMsg {
                    ugv,
                    centre,
                    members: Vec::new(),
                })
                .collect();
            if n > 0 {
                // Spread the UAVs over the clusters, each in exactly one.
                for (i, uav) in uavs.into_iter().enumerate() {
                    let k = (split.rotate_left(i as u32 * 7) as usize) % n;
                    clusters[k].members.push(uav);
                }
            }
            Assignment {
                header,
                term,
                leader,
                clusters,
            }
        })
}

pub fn estop_s() -> impl Strategy<Value = Estop> {
    // At most 64 chars of at most 4 bytes each: within MAX_STRING_BYTES.
    let reason = proptest::collection::vec(any::<char>(), 0..=limits::MAX_STRING_BYTES / 4)
        .prop_map(String::from_iter);
    (header_s(), any::<bool>(), reason).prop_map(|(header, engaged, reason)| Estop {
        header,
        engaged,
        reason,
    })
}

pub fn telemetry_s() -> impl Strategy<Value = Telemetry> {
    let terms = proptest::collection::vec(vec3(), 9);
    (
        header_s(),
        mode(),
        terms,
        proptest::collection::vec(agent_id(), 0..8),
        any::<u32>(),
        any::<u32>(),
        any::<u64>(),
        proptest::option::of((any::<u64>(), agent_id())),
        proptest::collection::vec(
            (
                proptest::sample::select(DropReason::ALL.to_vec()),
                proptest::option::of(agent_id()),
                any::<u64>(),
            ),
            0..4,
        ),
    )
        .prop_map(
            |(header, mode, t, neighbours, loop_period_us, compute_us, dropped_samples, a, d)| {
                Telemetry {
                    header,
                    mode,
                    grad: t[0],
                    cons: t[1],
                    int: t[2],
                    beta: t[3],
                    gamma: t[4],
                    delta: t[5],
                    total: t[6],
                    u: t[7],
                    safe: t[8],
                    safety_infeasible: dropped_samples % 2 == 1,
                    neighbours,
                    loop_period_us,
                    compute_us,
                    dropped_samples,
                    assignment: a.map(|(term, leader)| AssignmentRef { term, leader }),
                    drops: d
                        .into_iter()
                        .map(|(reason, sender, count)| DropCount {
                            reason,
                            sender,
                            count,
                        })
                        .collect(),
                    phase: FlightPhase::Landing,
                    battery: Some(0.5),
                    link: None,
                    not_ready: vec![NotReady::NotSettled, NotReady::LinkPoor],
                }
            },
        )
}

pub fn flight_s() -> impl Strategy<Value = Flight> {
    let ids = proptest::collection::btree_set(agent_id(), 0..8);
    let order = prop_oneof![
        (1e-3..100.0f64).prop_map(|height_m| FlightOrder::Takeoff { height_m }),
        Just(FlightOrder::Land),
        Just(FlightOrder::Hold),
        Just(FlightOrder::Resume),
    ];
    (header_s(), order, ids, any::<bool>()).prop_map(|(header, order, ids, force)| Flight {
        header,
        order,
        ids: ids.into_iter().collect(),
        force,
    })
}

pub fn sim_clock_s() -> impl Strategy<Value = SimClock> {
    // A BTreeSet yields the ids sorted and unique, as the roster must be.
    let roster = proptest::collection::btree_set(agent_id(), 0..8);
    (header_s(), any::<u64>(), 1e-9..10.0f64, 0.0..1e9f64, roster).prop_map(
        |(header, tick, dt_s, t_s, roster)| SimClock {
            header,
            tick,
            dt_s,
            t_s,
            roster: roster.into_iter().collect(),
            cells: Vec::new(),
        },
    )
}
