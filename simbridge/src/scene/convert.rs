//! A tick of the fleet as Foxglove messages: pure functions from a
//! [`TickRecord`] to the well-known schemas (`foxglove.SceneUpdate`,
//! `foxglove.FrameTransforms`, `foxglove.PoseInFrame`) and the robot-state
//! message, so the recording and the live view draw the same scene and a
//! test can check a frame without a file or a socket.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, KeyValuePair,
    LinePrimitive, Point3, Pose, PoseInFrame, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, TextPrimitive, Timestamp, Vector3,
};

use crate::record::{AgentInfo, AgentRecord, TickRecord};
use crate::scenario::{AgentKind, ObstacleGeometry, Vec3};

/// The frame every position is given in: the scenario's world frame
/// (x east, y north, z up; metres).
pub const WORLD: &str = "world";

/// Seconds of velocity drawn as an arrow's length.
const ARROW_S: f64 = 0.5;
/// A UAV's marker diameter (m): a Crazyflie with its guards.
const UAV_SIZE: f64 = 0.12;
/// A UGV's footprint (m) and height.
const UGV_SIZE: [f64; 3] = [0.35, 0.35, 0.12];
/// Walls are infinite; this is how much of one is drawn (m).
const WALL_EXTENT: f64 = 20.0;

/// A colour palette for clusters (one per UGV, in id order, cycling).
const PALETTE: [[f64; 3]; 8] = [
    [0.12, 0.47, 0.71],
    [1.00, 0.50, 0.05],
    [0.17, 0.63, 0.17],
    [0.58, 0.40, 0.74],
    [0.55, 0.34, 0.29],
    [0.89, 0.47, 0.76],
    [0.50, 0.50, 0.50],
    [0.74, 0.74, 0.13],
];

/// A time in nanoseconds as a Foxglove timestamp.
pub fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new(
        (t_ns / 1_000_000_000).min(u32::MAX as u64) as u32,
        (t_ns % 1_000_000_000) as u32,
    )
}

fn v3(v: &Vec3) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn p3(v: &Vec3) -> Point3 {
    Point3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

fn rgba(c: [f64; 3], a: f64) -> Color {
    Color {
        r: c[0],
        g: c[1],
        b: c[2],
        a,
    }
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

/// The rotation taking the unit vector `from` onto the direction of `to`
/// (identity for a zero `to`; a half turn about an axis normal to `from`
/// when the two are opposite).
pub fn rotation_between(from: &Vec3, to: &Vec3) -> Quaternion {
    let n = to.norm();
    if n < 1e-12 {
        return IDENTITY;
    }
    let to = to / n;
    let d = from.dot(&to);
    if d < -1.0 + 1e-9 {
        // Opposite: any axis normal to `from`.
        let axis = if from[0].abs() < 0.9 {
            from.cross(&Vec3::x())
        } else {
            from.cross(&Vec3::y())
        }
        .normalize();
        return Quaternion {
            x: axis[0],
            y: axis[1],
            z: axis[2],
            w: 0.0,
        };
    }
    let c = from.cross(&to);
    let w = 1.0 + d;
    let norm = (c.norm_squared() + w * w).sqrt();
    Quaternion {
        x: c[0] / norm,
        y: c[1] / norm,
        z: c[2] / norm,
        w: w / norm,
    }
}

fn pose_at(q: &Vec3, orientation: Quaternion) -> Pose {
    Pose {
        position: Some(v3(q)),
        orientation: Some(orientation),
    }
}

/// A robot's pose in the world frame (true or measured): its position, the
/// world's axes (see [`transforms`]).
pub fn pose_in_frame(t_ns: u64, q: &Vec3) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(t_ns)),
        frame_id: WORLD.to_string(),
        pose: Some(pose_at(q, IDENTITY)),
    }
}

/// `world → <id>` for every robot: its position, axes parallel to the
/// world's (a quadcopter and an omni-wheel base have no heading the law
/// uses). The robots' markers are locked to these frames, so they move at
/// the rate of `/tf` whatever the rate of `/scene`.
pub fn transforms(t_ns: u64, agents: &[AgentInfo], rec: &TickRecord) -> FrameTransforms {
    FrameTransforms {
        transforms: agents
            .iter()
            .zip(&rec.agents)
            .map(|(info, a)| FrameTransform {
                timestamp: Some(timestamp(t_ns)),
                parent_frame_id: WORLD.to_string(),
                child_frame_id: info.id.clone(),
                translation: Some(v3(&a.q)),
                rotation: Some(IDENTITY),
            })
            .collect(),
    }
}

/// The colour of agent `index` at this tick: its cluster's (UAVs in a
/// cluster, and each UGV), grey for a UAV in none, red while its safety
/// filter is braking.
fn colour(index: usize, a: &AgentRecord, rec: &TickRecord) -> Color {
    if a.infeasible {
        return rgba([0.86, 0.08, 0.08], 1.0);
    }
    let cluster = rec
        .clusters
        .iter()
        .position(|c| c.ugv == index || c.members.binary_search(&index).is_ok());
    match cluster {
        Some(k) => rgba(PALETTE[k % PALETTE.len()], 1.0),
        None => rgba([0.6, 0.6, 0.6], 1.0),
    }
}

fn entity(t_ns: u64, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: Some(timestamp(t_ns)),
        frame_id: WORLD.to_string(),
        id,
        ..Default::default()
    }
}

fn arrow(from: &Vec3, v: &Vec3, scale: f64, colour: Color) -> Option<ArrowPrimitive> {
    let length = v.norm() * scale;
    (length > 1e-3).then(|| ArrowPrimitive {
        pose: Some(pose_at(from, rotation_between(&Vec3::x(), v))),
        shaft_length: length,
        shaft_diameter: 0.015,
        head_length: 0.04,
        head_diameter: 0.04,
        color: Some(colour),
    })
}

/// The moving part of the scene (topic `/scene`): an entity per robot
/// (`robot/<id>`, locked to the robot's frame: a sphere for a UAV, a box
/// for a UGV, its velocity and safety-correction arrows, its label), the
/// neighbour links (`links`), and the clusters (`clusters`: a line from
/// each UGV to each member, the centre it follows).
pub fn fleet_update(t_ns: u64, agents: &[AgentInfo], rec: &TickRecord) -> SceneUpdate {
    let mut entities = Vec::with_capacity(agents.len() + 2);
    let origin = Vec3::zeros();
    for (k, (info, a)) in agents.iter().zip(&rec.agents).enumerate() {
        let mut e = entity(t_ns, format!("robot/{}", info.id));
        e.frame_id = info.id.clone();
        e.frame_locked = true;
        let c = colour(k, a, rec);
        match info.kind {
            AgentKind::Uav => e.spheres.push(SpherePrimitive {
                pose: Some(pose_at(&origin, IDENTITY)),
                size: Some(Vector3 {
                    x: UAV_SIZE,
                    y: UAV_SIZE,
                    z: UAV_SIZE,
                }),
                color: Some(c),
            }),
            AgentKind::Ugv => e.cubes.push(CubePrimitive {
                pose: Some(pose_at(&origin, IDENTITY)),
                size: Some(Vector3 {
                    x: UGV_SIZE[0],
                    y: UGV_SIZE[1],
                    z: UGV_SIZE[2],
                }),
                color: Some(c),
            }),
        }
        e.arrows
            .extend(arrow(&origin, &a.p, ARROW_S, rgba([0.1, 0.1, 0.1], 0.9)));
        e.arrows.extend(arrow(
            &origin,
            &a.safe,
            ARROW_S,
            rgba([0.86, 0.08, 0.08], 0.9),
        ));
        e.texts.push(TextPrimitive {
            pose: Some(pose_at(&Vec3::new(0.0, 0.0, 0.12), IDENTITY)),
            billboard: true,
            font_size: 12.0,
            scale_invariant: true,
            color: Some(rgba([0.0, 0.0, 0.0], 1.0)),
            text: info.id.clone(),
        });
        e.metadata.push(KeyValuePair {
            key: "kind".to_string(),
            value: info.kind.as_str().to_string(),
        });
        entities.push(e);
    }

    // Neighbour links, each pair once (the lower index lists the higher).
    let mut links = entity(t_ns, "links".to_string());
    let mut line = LinePrimitive {
        pose: Some(pose_at(&Vec3::zeros(), IDENTITY)),
        thickness: 1.5,
        scale_invariant: true,
        color: Some(rgba([0.3, 0.3, 0.3], 0.6)),
        r#type: foxglove::messages::line_primitive::Type::LineList as i32,
        ..Default::default()
    };
    for (k, (info, a)) in agents.iter().zip(&rec.agents).enumerate() {
        for n in &a.neighbours {
            let Ok(j) = agents.binary_search_by(|x| x.id.as_str().cmp(n)) else {
                continue; // a virtual cluster agent, or a stranger
            };
            let listed_by_other = rec.agents[j].neighbours.iter().any(|m| **m == *info.id);
            if j > k || !listed_by_other {
                line.points.push(p3(&a.q));
                line.points.push(p3(&rec.agents[j].q));
            }
        }
    }
    links.lines.push(line);
    entities.push(links);

    let mut clusters = entity(t_ns, "clusters".to_string());
    for (k, c) in rec.clusters.iter().enumerate() {
        let colour = rgba(PALETTE[k % PALETTE.len()], 0.7);
        let ugv = &rec.agents[c.ugv].q;
        let mut line = LinePrimitive {
            pose: Some(pose_at(&Vec3::zeros(), IDENTITY)),
            thickness: 1.0,
            scale_invariant: true,
            color: Some(colour),
            r#type: foxglove::messages::line_primitive::Type::LineList as i32,
            ..Default::default()
        };
        for &m in &c.members {
            line.points.push(p3(ugv));
            line.points.push(p3(&rec.agents[m].q));
        }
        clusters.lines.push(line);
        if let Some(centre) = &c.centre {
            clusters.spheres.push(SpherePrimitive {
                pose: Some(pose_at(centre, IDENTITY)),
                size: Some(Vector3 {
                    x: 0.06,
                    y: 0.06,
                    z: 0.06,
                }),
                color: Some(rgba(PALETTE[k % PALETTE.len()], 0.5)),
            });
        }
    }
    entities.push(clusters);
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// The slow part of the scene (topic `/scene/world`): the obstacles
/// (`obstacle/<k>`: spheres; walls as a large thin slab) and the goal
/// (`goal`: its point and velocity). Sent when it changes and once a
/// second, so a player that seeks still finds it.
pub fn world_update(t_ns: u64, rec: &TickRecord) -> SceneUpdate {
    let mut entities = Vec::with_capacity(rec.obstacles.len() + 1);
    for (k, o) in rec.obstacles.iter().enumerate() {
        let mut e = entity(t_ns, format!("obstacle/{k}"));
        let grey = rgba([0.45, 0.45, 0.5], 0.8);
        match o {
            ObstacleGeometry::Sphere { centre, radius } => e.spheres.push(SpherePrimitive {
                pose: Some(pose_at(centre, IDENTITY)),
                size: Some(Vector3 {
                    x: 2.0 * radius,
                    y: 2.0 * radius,
                    z: 2.0 * radius,
                }),
                color: Some(grey),
            }),
            ObstacleGeometry::Wall { point, normal } => e.cubes.push(CubePrimitive {
                pose: Some(pose_at(point, rotation_between(&Vec3::z(), normal))),
                size: Some(Vector3 {
                    x: WALL_EXTENT,
                    y: WALL_EXTENT,
                    z: 0.01,
                }),
                color: Some(rgba([0.45, 0.45, 0.5], 0.25)),
            }),
        }
        entities.push(e);
    }
    let mut goal = entity(t_ns, "goal".to_string());
    if let Some(g) = &rec.goal {
        let green = rgba([0.1, 0.7, 0.2], 0.9);
        goal.spheres.push(SpherePrimitive {
            pose: Some(pose_at(&g.q, IDENTITY)),
            size: Some(Vector3 {
                x: 0.08,
                y: 0.08,
                z: 0.08,
            }),
            color: Some(green),
        });
        goal.arrows.extend(arrow(&g.q, &g.p, 2.0 * ARROW_S, green));
    }
    entities.push(goal);
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{AgentRecord, ClusterRecord};
    use std::sync::Arc;

    fn rotate(q: &Quaternion, v: &Vec3) -> Vec3 {
        let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q.w, q.x, q.y, q.z,
        ));
        r * v
    }

    #[test]
    fn rotation_between_takes_from_onto_to() {
        for to in [
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.3, -0.4, 2.0),
            Vec3::new(0.0, 0.0, -5.0),
        ] {
            for from in [Vec3::x(), Vec3::z()] {
                let q = rotation_between(&from, &to);
                let got = rotate(&q, &from);
                assert!(
                    (got - to.normalize()).norm() < 1e-9,
                    "{from:?} → {to:?}: {got:?}"
                );
            }
        }
        let q = rotation_between(&Vec3::x(), &Vec3::zeros());
        assert_eq!((q.x, q.y, q.z, q.w), (0.0, 0.0, 0.0, 1.0));
    }

    fn agent(q: [f64; 3], neighbours: &[&str]) -> AgentRecord {
        let z = Vec3::zeros();
        AgentRecord {
            q: Vec3::from(q),
            p: Vec3::new(1.0, 0.0, 0.0),
            mq: Vec3::from(q),
            mp: z,
            terms: Default::default(),
            u: z,
            world_velocity: z,
            neighbours: neighbours.iter().map(|n| Arc::from(*n)).collect(),
            safe: z,
            infeasible: false,
        }
    }

    #[test]
    fn the_fleet_update_draws_each_robot_each_link_once_and_each_cluster() {
        let agents = vec![
            AgentInfo {
                id: "uav1".into(),
                kind: AgentKind::Uav,
            },
            AgentInfo {
                id: "uav2".into(),
                kind: AgentKind::Uav,
            },
            AgentInfo {
                id: "ugv1".into(),
                kind: AgentKind::Ugv,
            },
        ];
        let rec = TickRecord {
            tick: 3,
            t: 0.06,
            agents: vec![
                agent([0.0, 0.0, 1.0], &["uav2"]),
                agent([1.0, 0.0, 1.0], &["uav1"]),
                agent([0.5, 0.0, 0.0], &["cluster-ugv1"]),
            ],
            goal: None,
            obstacles: vec![],
            clusters: vec![ClusterRecord {
                ugv: 2,
                centre: Some(Vec3::new(0.5, 0.0, 1.0)),
                members: vec![0, 1],
            }],
            cluster_update: None,
        };
        let u = fleet_update(60_000_000, &agents, &rec);
        let ids: Vec<&str> = u.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "robot/uav1",
                "robot/uav2",
                "robot/ugv1",
                "links",
                "clusters"
            ]
        );
        assert_eq!(u.entities[0].spheres.len(), 1);
        assert_eq!(u.entities[2].cubes.len(), 1);
        assert_eq!(u.entities[0].texts[0].text, "uav1");
        // One link uav1–uav2 (listed by both), the virtual agent skipped.
        assert_eq!(u.entities[3].lines[0].points.len(), 2);
        // Two member lines and the centre.
        assert_eq!(u.entities[4].lines[0].points.len(), 4);
        assert_eq!(u.entities[4].spheres.len(), 1);
        // Members share their UGV's colour.
        assert_eq!(u.entities[0].spheres[0].color, u.entities[2].cubes[0].color);
        let tf = transforms(60_000_000, &agents, &rec);
        assert_eq!(tf.transforms[1].child_frame_id, "uav2");
        assert_eq!(tf.transforms[1].translation.as_ref().unwrap().x, 1.0);
        assert_eq!(u.entities[1].frame_id, "uav2");
        assert!(u.entities[1].frame_locked);
    }
}
