//! The mission station's pure parts: command-line values into wire messages.
//!
//! `flockmesh-coordinator goal|obstacles|estop|clear|takeoff|land|hold|resume`
//! is how an operator steers a running fleet. Everything it decides without
//! the network lives here, so it can be tested without a session: parsing
//! `x,y,z` values, building [`Goal`], [`Obstacles`] and [`Estop`] messages
//! (and, in [`flight`], the flight orders and the take-off readiness
//! check), reading the
//! waypoint and obstacle files, scheduling waypoints, and editing an
//! obstacle set (the binary `get`s the fleet's current set, edits it here,
//! and publishes the whole set again, so add and remove compose across
//! invocations).
//!
//! Sequence numbers: the tool is one short process per command, so it has
//! no counter of its own that survives between invocations. [`next_seq`]
//! takes the larger of "one more than the last seq seen on the key" and the
//! wall clock in milliseconds, so successive invocations keep growing and
//! an edited obstacle set always outranks the set it replaces.

use std::path::Path;

use flockmesh_schemas::{
    AgentId, Estop, Goal, Header, Obstacle, ObstacleId, Obstacles, OrientationRef, Shape, Stamp,
    Waypoint,
};
use serde::Deserialize;

mod bounds;
mod error;
pub mod flight;
pub use bounds::number_text;
use bounds::{direction, position, radius, velocity};
pub use error::MissionError;

/// Parses `x,y,z` (spaces allowed) into finite numbers; `arg` names the
/// argument in the error.
pub fn parse_vec3(arg: &str, value: &str) -> Result<[f64; 3], MissionError> {
    let bad = || MissionError::BadVector {
        arg: arg.to_string(),
        value: value.to_string(),
    };
    let parts: Vec<&str> = value.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut out = [0.0; 3];
    for (slot, part) in out.iter_mut().zip(parts) {
        let x: f64 = part.parse().map_err(|_| bad())?;
        if !x.is_finite() {
            return Err(bad());
        }
        *slot = x;
    }
    Ok(out)
}

fn finite_vec(arg: &str, v: [f64; 3]) -> Result<[f64; 3], MissionError> {
    for x in v {
        if !x.is_finite() {
            return Err(MissionError::BadNumber {
                arg: arg.to_string(),
                value: x,
                why: "not finite",
            });
        }
    }
    Ok(v)
}

fn agent_id(arg: &str, s: &str) -> Result<AgentId, MissionError> {
    AgentId::new(s).map_err(|source| MissionError::BadId {
        arg: arg.to_string(),
        source,
    })
}

fn obstacle_id(arg: &str, s: &str) -> Result<ObstacleId, MissionError> {
    ObstacleId::new(s).map_err(|source| MissionError::BadId {
        arg: arg.to_string(),
        source,
    })
}

/// Validates the `--sender` id.
pub fn sender_id(s: &str) -> Result<AgentId, MissionError> {
    agent_id("--sender", s)
}

/// The seq for a new sample: one more than the last seq seen on the key
/// (if any), and at least the wall clock in milliseconds, so it outranks
/// both the set it edits and this tool's earlier invocations.
pub fn next_seq(previous: Option<u64>, now_ms: u64) -> u64 {
    previous.map_or(now_ms, |p| p.saturating_add(1).max(now_ms))
}

/// The order agents use to pick the latest of several replies: by stamp
/// (ticks before wall time, then the value), then seq.
pub fn rank(header: &Header) -> (u8, u64, u64) {
    match header.stamp {
        Stamp::Tick(t) => (0, t, header.seq),
        Stamp::UnixNanos(n) => (1, n, header.seq),
    }
}

/// The reply with the highest `(stamp, seq)`, as agents choose it.
pub fn latest_obstacles(replies: Vec<Obstacles>) -> Option<Obstacles> {
    replies.into_iter().max_by_key(|o| rank(&o.header))
}

/// `goal --position [--velocity] [--orientation-deg --orientation-agent]`
/// as given on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalSpec {
    /// Reference position for the centroid.
    pub position: [f64; 3],
    /// Reference velocity (zero if not given).
    pub velocity: [f64; 3],
    /// Orientation reference: degrees and the orientation agent.
    pub orientation: Option<(f64, AgentId)>,
}

impl GoalSpec {
    /// Parses the raw argument strings. `--orientation-deg` and
    /// `--orientation-agent` come together or not at all.
    pub fn parse(
        position: &str,
        velocity: Option<&str>,
        orientation_deg: Option<f64>,
        orientation_agent: Option<&str>,
    ) -> Result<Self, MissionError> {
        let position = self::position("--position", parse_vec3("--position", position)?)?;
        let velocity = match velocity {
            Some(v) => self::velocity("--velocity", parse_vec3("--velocity", v)?)?,
            None => [0.0; 3],
        };
        let orientation = match (orientation_deg, orientation_agent) {
            (None, None) => None,
            (Some(deg), Some(agent)) => {
                if !deg.is_finite() {
                    return Err(MissionError::BadNumber {
                        arg: "--orientation-deg".into(),
                        value: deg,
                        why: "not finite",
                    });
                }
                Some((deg, agent_id("--orientation-agent", agent)?))
            }
            (Some(deg), None) => {
                return Err(MissionError::BadNumber {
                    arg: "--orientation-deg".into(),
                    value: deg,
                    why: "needs --orientation-agent too",
                })
            }
            (None, Some(agent)) => {
                return Err(MissionError::BadVector {
                    arg: "--orientation-agent (needs --orientation-deg too)".into(),
                    value: agent.to_string(),
                })
            }
        };
        Ok(Self {
            position,
            velocity,
            orientation,
        })
    }

    /// The wire message.
    pub fn to_goal(&self, header: Header) -> Goal {
        Goal {
            header,
            q_r: self.position,
            p_r: self.velocity,
            waypoints: Vec::new(),
            orientation: self
                .orientation
                .as_ref()
                .map(|(deg, agent)| OrientationRef {
                    reference_rad: deg.to_radians(),
                    agent: agent.clone(),
                }),
        }
    }
}

/// A goal that holds one waypoint as its setpoint.
pub fn waypoint_goal(header: Header, waypoint: &Waypoint) -> Goal {
    Goal {
        header,
        q_r: waypoint.q,
        p_r: waypoint.p,
        waypoints: Vec::new(),
        orientation: None,
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWaypointFile {
    waypoints: Vec<RawWaypoint>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWaypoint {
    t_s: f64,
    q: [f64; 3],
    #[serde(default)]
    p: [f64; 3],
}

/// Parses a waypoint file: `[[waypoints]]` tables with `t_s` (seconds
/// after the command starts), `q` and optional `p` (default zero); times
/// `>= 0` and strictly increasing. `path` names the file in errors.
pub fn parse_waypoints(path: &str, text: &str) -> Result<Vec<Waypoint>, MissionError> {
    let raw: RawWaypointFile = toml::from_str(text).map_err(|e| MissionError::Parse {
        path: path.to_string(),
        message: e.to_string(),
    })?;
    if raw.waypoints.is_empty() {
        return Err(MissionError::NoWaypoints {
            path: path.to_string(),
        });
    }
    let mut out = Vec::with_capacity(raw.waypoints.len());
    let mut last: Option<f64> = None;
    for (index, w) in raw.waypoints.into_iter().enumerate() {
        let ordered = w.t_s.is_finite() && w.t_s >= 0.0 && last.is_none_or(|l| w.t_s > l);
        if !ordered {
            return Err(MissionError::WaypointOrder { index, t_s: w.t_s });
        }
        last = Some(w.t_s);
        out.push(Waypoint {
            t_s: w.t_s,
            q: position(
                &format!("waypoints[{index}].q"),
                finite_vec(&format!("waypoints[{index}].q"), w.q)?,
            )?,
            p: velocity(
                &format!("waypoints[{index}].p"),
                finite_vec(&format!("waypoints[{index}].p"), w.p)?,
            )?,
        });
    }
    Ok(out)
}

/// Publishes waypoints as their times come: the binary asks what is due at
/// the elapsed time and sleeps until [`WaypointPlan::next_at`].
#[derive(Debug, Clone)]
pub struct WaypointPlan {
    waypoints: Vec<Waypoint>,
    next: usize,
}

impl WaypointPlan {
    /// A plan over waypoints sorted by time (as [`parse_waypoints`] returns).
    pub fn new(waypoints: Vec<Waypoint>) -> Self {
        Self { waypoints, next: 0 }
    }

    /// The waypoints due at `elapsed_s` that were not handed out yet, in
    /// time order.
    pub fn due(&mut self, elapsed_s: f64) -> Vec<Waypoint> {
        let start = self.next;
        while self
            .waypoints
            .get(self.next)
            .is_some_and(|w| w.t_s <= elapsed_s)
        {
            self.next += 1;
        }
        self.waypoints[start..self.next].to_vec()
    }

    /// When the next waypoint is due, or `None` when all were handed out.
    pub fn next_at(&self) -> Option<f64> {
        self.waypoints.get(self.next).map(|w| w.t_s)
    }
}

/// A sphere obstacle from `obstacles add-sphere`.
pub fn sphere(id: &str, centre: &str, radius: f64) -> Result<Obstacle, MissionError> {
    let id = obstacle_id("--id", id)?;
    let centre = position("--centre", parse_vec3("--centre", centre)?)?;
    let radius = self::radius("--radius", radius)?;
    Ok(Obstacle {
        id,
        shape: Shape::Sphere { centre, radius },
        velocity: [0.0; 3],
    })
}

/// A wall obstacle from `obstacles add-wall`.
pub fn wall(id: &str, point: &str, normal: &str) -> Result<Obstacle, MissionError> {
    let id = obstacle_id("--id", id)?;
    let point = parse_vec3("--point", point)?;
    let normal = parse_vec3("--normal", normal)?;
    if normal.iter().all(|x| *x == 0.0) {
        return Err(MissionError::BadVector {
            arg: "--normal (must be non-zero)".into(),
            value: "0,0,0".into(),
        });
    }
    Ok(Obstacle {
        id,
        shape: Shape::Wall { point, normal },
        velocity: [0.0; 3],
    })
}

/// Adds `obstacle` to the set, replacing one with the same id (so
/// `add-sphere` with a known id moves it). The set stays sorted by id.
pub fn add_obstacle(mut set: Vec<Obstacle>, obstacle: Obstacle) -> Vec<Obstacle> {
    set.retain(|o| o.id != obstacle.id);
    set.push(obstacle);
    set.sort_by(|a, b| a.id.cmp(&b.id));
    set
}

/// Removes the obstacle `id`; an unknown id is an error that lists the
/// ids held.
pub fn remove_obstacle(mut set: Vec<Obstacle>, id: &str) -> Result<Vec<Obstacle>, MissionError> {
    let before = set.len();
    set.retain(|o| o.id.as_str() != id);
    if set.len() == before {
        return Err(MissionError::NoSuchObstacle {
            id: id.to_string(),
            held: set.iter().map(|o| o.id.to_string()).collect(),
        });
    }
    Ok(set)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacleFile {
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObstacle {
    id: String,
    kind: RawKind,
    centre: Option<[f64; 3]>,
    radius: Option<f64>,
    point: Option<[f64; 3]>,
    normal: Option<[f64; 3]>,
    #[serde(default)]
    velocity: [f64; 3],
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum RawKind {
    Sphere,
    Wall,
}

/// A scenario-file field name and whether the entry sets it.
type FieldPresence = (&'static str, bool);

/// Parses an obstacle file: `[[obstacles]]` tables as in scenario files
/// (`id`, `kind = "sphere"` with `centre`, `radius`, or `kind = "wall"`
/// with `point`, `normal`; optional `velocity`). The result replaces the
/// fleet's set, sorted by id.
pub fn parse_obstacles(path: &str, text: &str) -> Result<Vec<Obstacle>, MissionError> {
    let raw: RawObstacleFile = toml::from_str(text).map_err(|e| MissionError::Parse {
        path: path.to_string(),
        message: e.to_string(),
    })?;
    let mut out: Vec<Obstacle> = Vec::with_capacity(raw.obstacles.len());
    for (index, o) in raw.obstacles.into_iter().enumerate() {
        let field = |name: &str| format!("obstacles[{index}].{name}");
        let id = obstacle_id(&field("id"), &o.id)?;
        if out.iter().any(|x| x.id == id) {
            return Err(MissionError::DuplicateObstacle { id: o.id });
        }
        let (kind, needs, rejects): (&str, [FieldPresence; 2], [FieldPresence; 2]) = match o.kind {
            RawKind::Sphere => (
                "sphere",
                [
                    ("centre", o.centre.is_some()),
                    ("radius", o.radius.is_some()),
                ],
                [("point", o.point.is_some()), ("normal", o.normal.is_some())],
            ),
            RawKind::Wall => (
                "wall",
                [("point", o.point.is_some()), ("normal", o.normal.is_some())],
                [
                    ("centre", o.centre.is_some()),
                    ("radius", o.radius.is_some()),
                ],
            ),
        };
        if let Some((name, _)) = needs.iter().find(|(_, present)| !present) {
            return Err(MissionError::MissingField {
                index,
                id: o.id,
                kind: kind.into(),
                field: name,
            });
        }
        if let Some((name, _)) = rejects.iter().find(|(_, present)| *present) {
            return Err(MissionError::ExtraField {
                index,
                id: o.id,
                kind: kind.into(),
                field: name,
            });
        }
        let shape = match o.kind {
            RawKind::Sphere => {
                let centre = finite_vec(&field("centre"), o.centre.unwrap_or_default())?;
                let centre = position(&field("centre"), centre)?;
                let radius = radius(&field("radius"), o.radius.unwrap_or_default())?;
                Shape::Sphere { centre, radius }
            }
            RawKind::Wall => {
                let point = finite_vec(&field("point"), o.point.unwrap_or_default())?;
                let point = position(&field("point"), point)?;
                let normal = finite_vec(&field("normal"), o.normal.unwrap_or_default())?;
                let normal = direction(&field("normal"), normal)?;
                Shape::Wall { point, normal }
            }
        };
        out.push(Obstacle {
            id,
            shape,
            velocity: velocity(
                &field("velocity"),
                finite_vec(&field("velocity"), o.velocity)?,
            )?,
        });
    }
    out.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(out)
}

/// Reads and parses an obstacle file.
pub fn load_obstacles(path: &Path) -> Result<Vec<Obstacle>, MissionError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MissionError::Io {
        path: shown.clone(),
        source,
    })?;
    parse_obstacles(&shown, &text)
}

/// Reads and parses a waypoint file.
pub fn load_waypoints(path: &Path) -> Result<Vec<Waypoint>, MissionError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| MissionError::Io {
        path: shown.clone(),
        source,
    })?;
    parse_waypoints(&shown, &text)
}

/// The full-set message.
pub fn obstacles_message(header: Header, obstacles: Vec<Obstacle>) -> Obstacles {
    Obstacles { header, obstacles }
}

/// `estop` (engaged) or `clear` (released).
pub fn estop_message(header: Header, engaged: bool, reason: &str) -> Estop {
    Estop {
        header,
        engaged,
        reason: reason.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(seq: u64) -> Header {
        Header::new(AgentId::new("mission").unwrap(), seq, Stamp::UnixNanos(5))
    }

    #[test]
    fn vectors_parse_and_errors_name_the_argument() {
        assert_eq!(
            parse_vec3("--position", "1, -2.5,3e1").unwrap(),
            [1.0, -2.5, 30.0]
        );
        for bad in ["1,2", "1,2,3,4", "a,b,c", "1,NaN,2", "1,inf,2", ""] {
            let err = parse_vec3("--position", bad).unwrap_err().to_string();
            assert!(err.contains("--position"), "{err}");
            assert!(err.contains(&format!("{bad:?}")), "{err}");
        }
    }

    #[test]
    fn goal_spec_builds_the_message_in_radians() {
        let spec = GoalSpec::parse("1,2,3", Some("0.5,0,0"), Some(90.0), Some("ugv1")).unwrap();
        let goal = spec.to_goal(header(7));
        assert_eq!(goal.q_r, [1.0, 2.0, 3.0]);
        assert_eq!(goal.p_r, [0.5, 0.0, 0.0]);
        let o = goal.orientation.unwrap();
        assert!((o.reference_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert_eq!(o.agent.as_str(), "ugv1");
        assert_eq!(goal.header.seq, 7);
        let plain = GoalSpec::parse("0,0,1", None, None, None).unwrap();
        assert_eq!(plain.velocity, [0.0; 3]);
        assert!(plain.to_goal(header(0)).orientation.is_none());
    }

    #[test]
    fn goals_and_obstacles_past_the_physical_bounds_are_refused() {
        let e = GoalSpec::parse("1e160,0,1", None, None, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--position: 1e160,0,1 is out of bounds: every component must be within +-10000 m \
             (limits::MAX_POSITION_M)"
        );
        let e = GoalSpec::parse("0,0,1", Some("0,-1e160,0"), None, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--velocity: 0,-1e160,0 is out of bounds: every component must be within +-100 m/s \
             (limits::MAX_SPEED_M_S)"
        );
        // At the bound is still a place.
        GoalSpec::parse("10000,-10000,1", Some("100,0,0"), None, None).unwrap();
        let e = parse_waypoints("w.toml", "[[waypoints]]\nt_s = 0.0\nq = [0.0, 2e4, 1.0]\n")
            .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("waypoints[0].q: 0,20000,1 is out of bounds"),
            "{e}"
        );
        let e = sphere("o", "0,0,0", 1e160).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--radius: 1e160 is out of bounds: must be at most 10000 m (limits::MAX_LENGTH_M)"
        );
        let wall = "[[obstacles]]\nid = \"w\"\nkind = \"wall\"\npoint = [0.0, 0.0, 0.0]\n\
                    normal = [1e-300, 0.0, 0.0]\n";
        let e = parse_obstacles("o.toml", wall).unwrap_err();
        assert_eq!(
            e.to_string(),
            "obstacles[0].normal: 1e-300,0,0 is out of bounds: a direction's norm (0) must \
             be finite and at least 1e-6 (limits::MIN_DIRECTION_NORM)"
        );
    }

    #[test]
    fn orientation_needs_both_arguments_and_a_valid_id() {
        let e = GoalSpec::parse("0,0,0", None, Some(10.0), None).unwrap_err();
        assert!(e.to_string().contains("--orientation-agent"), "{e}");
        let e = GoalSpec::parse("0,0,0", None, None, Some("u")).unwrap_err();
        assert!(e.to_string().contains("--orientation-deg"), "{e}");
        let e = GoalSpec::parse("0,0,0", None, Some(10.0), Some("bad id")).unwrap_err();
        assert!(e.to_string().contains("--orientation-agent"), "{e}");
        let e = GoalSpec::parse("0,0,0", Some("1,2"), None, None).unwrap_err();
        assert!(e.to_string().contains("--velocity"), "{e}");
    }

    #[test]
    fn seq_outranks_both_the_previous_and_the_clock() {
        assert_eq!(next_seq(None, 1000), 1000);
        assert_eq!(next_seq(Some(5), 1000), 1000);
        assert_eq!(next_seq(Some(5000), 1000), 5001);
        assert_eq!(next_seq(Some(u64::MAX), 0), u64::MAX);
    }

    #[test]
    fn the_latest_reply_wins_by_stamp_then_seq() {
        let mk = |stamp, seq| Obstacles {
            header: Header::new(AgentId::new("a").unwrap(), seq, stamp),
            obstacles: Vec::new(),
        };
        let best = latest_obstacles(vec![
            mk(Stamp::UnixNanos(10), 3),
            mk(Stamp::UnixNanos(10), 9),
            mk(Stamp::Tick(500), 100),
            mk(Stamp::UnixNanos(2), 50),
        ])
        .unwrap();
        assert_eq!(best.header.seq, 9);
        assert!(latest_obstacles(Vec::new()).is_none());
    }

    #[test]
    fn add_replaces_by_id_and_keeps_the_set_sorted() {
        let a = sphere("b", "0,0,0", 1.0).unwrap();
        let b = wall("a", "0,0,0", "0,1,0").unwrap();
        let set = add_obstacle(add_obstacle(Vec::new(), a), b);
        let ids: Vec<_> = set.iter().map(|o| o.id.as_str()).collect();
        assert_eq!(ids, ["a", "b"]);
        let moved = sphere("b", "5,0,0", 2.0).unwrap();
        let set = add_obstacle(set, moved);
        assert_eq!(set.len(), 2);
        assert_eq!(
            set[1].shape,
            Shape::Sphere {
                centre: [5.0, 0.0, 0.0],
                radius: 2.0
            }
        );
    }

    #[test]
    fn remove_drops_one_and_refuses_an_unknown_id() {
        let set = vec![
            sphere("s1", "0,0,0", 1.0).unwrap(),
            sphere("s2", "1,0,0", 1.0).unwrap(),
        ];
        let left = remove_obstacle(set.clone(), "s1").unwrap();
        assert_eq!(left.len(), 1);
        assert_eq!(left[0].id.as_str(), "s2");
        let err = remove_obstacle(set, "s9").unwrap_err().to_string();
        assert!(
            err.contains("s9") && err.contains("s1") && err.contains("s2"),
            "{err}"
        );
    }

    #[test]
    fn bad_obstacle_arguments_name_the_argument_and_value() {
        let e = sphere("s", "0,0,0", -1.0).unwrap_err().to_string();
        assert!(e.contains("--radius") && e.contains("-1"), "{e}");
        let e = sphere("bad id", "0,0,0", 1.0).unwrap_err().to_string();
        assert!(e.contains("--id"), "{e}");
        let e = wall("w", "0,0,0", "0,0,0").unwrap_err().to_string();
        assert!(e.contains("--normal"), "{e}");
        let e = wall("w", "0,0", "0,0,1").unwrap_err().to_string();
        assert!(e.contains("--point") && e.contains("\"0,0\""), "{e}");
    }

    #[test]
    fn obstacle_files_parse_sorted_and_refuse_mixed_fields() {
        let text = r#"
            [[obstacles]]
            id = "wall1"
            kind = "wall"
            point = [0.0, 5.0, 0.0]
            normal = [0.0, -1.0, 0.0]

            [[obstacles]]
            id = "rock"
            kind = "sphere"
            centre = [1.0, 2.0, 0.0]
            radius = 0.5
            velocity = [0.1, 0.0, 0.0]
        "#;
        let set = parse_obstacles("o.toml", text).unwrap();
        assert_eq!(set[0].id.as_str(), "rock");
        assert_eq!(set[0].velocity, [0.1, 0.0, 0.0]);
        assert_eq!(
            set[1].shape,
            Shape::Wall {
                point: [0.0, 5.0, 0.0],
                normal: [0.0, -1.0, 0.0]
            }
        );
        assert!(parse_obstacles("o.toml", "").unwrap().is_empty());

        let mixed = "[[obstacles]]\nid = \"x\"\nkind = \"sphere\"\ncentre = [0.0,0.0,0.0]\nradius = 1.0\nnormal = [0.0,0.0,1.0]\n";
        let e = parse_obstacles("o.toml", mixed).unwrap_err().to_string();
        assert!(e.contains("normal") && e.contains("sphere"), "{e}");
        let missing = "[[obstacles]]\nid = \"x\"\nkind = \"sphere\"\ncentre = [0.0,0.0,0.0]\n";
        let e = parse_obstacles("o.toml", missing).unwrap_err().to_string();
        assert!(e.contains("radius"), "{e}");
        let dup = "[[obstacles]]\nid = \"x\"\nkind = \"wall\"\npoint = [0.0,0.0,0.0]\nnormal = [0.0,0.0,1.0]\n\
                   [[obstacles]]\nid = \"x\"\nkind = \"wall\"\npoint = [0.0,0.0,0.0]\nnormal = [0.0,0.0,1.0]\n";
        let e = parse_obstacles("o.toml", dup).unwrap_err().to_string();
        assert!(e.contains("\"x\"") && e.contains("twice"), "{e}");
        let e = parse_obstacles("o.toml", "[[obstacles]]\nid = 3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.toml"), "{e}");
    }

    #[test]
    fn waypoint_files_need_increasing_times() {
        let text = "[[waypoints]]\nt_s = 0.0\nq = [0.0,0.0,1.0]\n\
                    [[waypoints]]\nt_s = 2.5\nq = [1.0,0.0,1.0]\np = [0.5,0.0,0.0]\n";
        let w = parse_waypoints("w.toml", text).unwrap();
        assert_eq!(w.len(), 2);
        assert_eq!(w[1].p, [0.5, 0.0, 0.0]);
        assert_eq!(w[0].p, [0.0; 3]);

        let back = "[[waypoints]]\nt_s = 2.0\nq = [0.0,0.0,1.0]\n[[waypoints]]\nt_s = 2.0\nq = [0.0,0.0,1.0]\n";
        let e = parse_waypoints("w.toml", back).unwrap_err().to_string();
        assert!(e.contains("waypoints[1].t_s") && e.contains('2'), "{e}");
        let neg = "[[waypoints]]\nt_s = -1.0\nq = [0.0,0.0,1.0]\n";
        assert!(parse_waypoints("w.toml", neg).is_err());
        let e = parse_waypoints("w.toml", "waypoints = []\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("w.toml"), "{e}");
    }

    #[test]
    fn the_plan_hands_out_each_waypoint_once_in_order() {
        let w = |t_s: f64| Waypoint {
            t_s,
            q: [t_s, 0.0, 0.0],
            p: [0.0; 3],
        };
        let mut plan = WaypointPlan::new(vec![w(0.0), w(1.0), w(1.5), w(4.0)]);
        assert_eq!(plan.next_at(), Some(0.0));
        assert_eq!(plan.due(0.0).len(), 1);
        assert!(plan.due(0.5).is_empty());
        let two = plan.due(2.0);
        assert_eq!(two.iter().map(|w| w.t_s).collect::<Vec<_>>(), [1.0, 1.5]);
        assert_eq!(plan.next_at(), Some(4.0));
        assert_eq!(plan.due(10.0).len(), 1);
        assert_eq!(plan.next_at(), None);
        assert!(plan.due(20.0).is_empty());
    }

    #[test]
    fn estop_and_clear_messages() {
        let e = estop_message(header(1), true, "operator");
        assert!(e.engaged);
        assert_eq!(e.reason, "operator");
        let c = estop_message(header(2), false, "");
        assert!(!c.engaged);
        let bytes = flockmesh_schemas::encode(&e).unwrap();
        assert_eq!(flockmesh_schemas::decode::<Estop>(&bytes).unwrap(), e);
    }
}
