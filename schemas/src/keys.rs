//! Zenoh key expressions: one builder per key, and the parser.
//!
//! Every key of a fleet lives under `flockmesh/<WIRE_VERSION>/<fleet>/`; the
//! version chunk changes whenever a message layout does, so two builds with
//! different layouts never decode each other's bytes. All key text is
//! produced here (other crates call these functions instead of formatting
//! keys), so the key shape is defined in one place and tested against
//! Zenoh's own key-expression parser.
//!
//! | builder | key (after `flockmesh/v6/<fleet>/`) | payload |
//! |---|---|---|
//! | [`Keys::pose`] | `pose/<id>` | [`Pose`](crate::Pose) |
//! | [`Keys::cell_pose`] | `pose/<cx>/<cy>/<id>` | [`Pose`](crate::Pose), sharded layout |
//! | [`Keys::robot_state`] | `robot/<id>/state` | [`RobotState`](crate::RobotState) |
//! | [`Keys::robot_cmd`] | `robot/<id>/cmd` | [`RobotCmd`](crate::RobotCmd) |
//! | [`Keys::goal`] | `goal` | [`Goal`](crate::Goal) |
//! | [`Keys::obstacles`] | `obstacles` | [`Obstacles`](crate::Obstacles), the full set |
//! | [`Keys::obstacle`] | `obstacle/<id>` | [`Obstacles`](crate::Obstacles) holding that one obstacle |
//! | [`Keys::candidate`] | `coord/candidate/<id>` | none: a liveliness token |
//! | [`Keys::assignment`] | `coord/assignment` | [`Assignment`](crate::Assignment) |
//! | [`Keys::estop`] | `estop` | [`Estop`](crate::Estop) |
//! | [`Keys::flight`] | `flight` | [`Flight`](crate::Flight) |
//! | [`Keys::mocap`] | `mocap/<id>` | [`RobotState`](crate::RobotState), a motion-capture measurement for the robot's bridge |
//! | [`Keys::telemetry`] | `telemetry/<id>` | [`Telemetry`](crate::Telemetry) |
//! | [`Keys::sim_clock`] | `sim/clock` | [`SimClock`](crate::SimClock) |
//! | [`Keys::alive`] | `alive/<id>` | none: every agent's liveliness token |
//!
//! **Sharded pose layout.** A large fleet publishes each pose under the
//! horizontal grid [`Cell`] the agent is in (cell size at least the
//! interaction range r), so an agent subscribes to the 3 × 3 cells around
//! its own ([`Keys::cell_poses`], [`Cell::neighbourhood`]): every neighbour
//! within r is in them, and what it receives no longer grows with the
//! fleet. The flat layout (`pose/<id>`) stays for small fleets;
//! [`Keys::all_poses`] (`pose/**`) matches both.
//!
//! Wildcards for subscribers (and access control): [`Keys::all_poses`],
//! [`Keys::cell_poses_of`], [`Keys::all_robot_states`],
//! [`Keys::all_robot_cmds`], [`Keys::all_obstacles`],
//! [`Keys::all_candidates`], [`Keys::all_telemetry`], [`Keys::all_alive`],
//! [`Keys::fleet_wildcard`].

use crate::id::{AgentId, FleetName, IdError, ObstacleId};

/// The first chunk of every key.
pub const KEY_ROOT: &str = "flockmesh";

/// The wire version chunk. Bump it with any change of a message layout
/// (field order, field type, variant order) or of a key's shape.
pub const WIRE_VERSION: &str = "v6";

/// A cell of the horizontal pose grid: `(⌊x / s⌋, ⌊y / s⌋)` for cell
/// size `s` (m). Heights are not sharded: fleets spread over the ground,
/// and one column of cells costs nothing when it is empty.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Cell {
    /// Column, `⌊x / s⌋`.
    pub x: i32,
    /// Row, `⌊y / s⌋`.
    pub y: i32,
}

impl Cell {
    /// The cell holding position `q` for cell size `size` (> 0); far
    /// outside the i32 range (or not finite) saturates to the edge cell.
    pub fn of(q: [f64; 3], size: f64) -> Self {
        let idx = |v: f64| {
            let c = (v / size).floor();
            if c.is_nan() {
                0
            } else {
                c.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
            }
        };
        Cell {
            x: idx(q[0]),
            y: idx(q[1]),
        }
    }

    /// This cell and its eight neighbours, row by row: with a cell size of
    /// at least r, every point within r of a point in this cell is in one
    /// of them.
    pub fn neighbourhood(self) -> [Cell; 9] {
        let mut out = [self; 9];
        let mut i = 0;
        for dy in -1..=1 {
            for dx in -1..=1 {
                out[i] = Cell {
                    x: self.x.saturating_add(dx),
                    y: self.y.saturating_add(dy),
                };
                i += 1;
            }
        }
        out
    }
}

/// The topic of a concrete key, with the ids it carries.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Topic {
    /// `pose/<id>`.
    Pose {
        /// The publishing agent.
        id: AgentId,
    },
    /// `pose/<cx>/<cy>/<id>`: the sharded layout.
    CellPose {
        /// The cell the agent was in when it published.
        cell: Cell,
        /// The publishing agent.
        id: AgentId,
    },
    /// `robot/<id>/state`.
    RobotState {
        /// The robot.
        id: AgentId,
    },
    /// `robot/<id>/cmd`.
    RobotCmd {
        /// The robot.
        id: AgentId,
    },
    /// `goal`.
    Goal,
    /// `obstacles`.
    Obstacles,
    /// `obstacle/<id>`.
    Obstacle {
        /// The obstacle.
        id: ObstacleId,
    },
    /// `coord/candidate/<id>` (liveliness token, no payload).
    Candidate {
        /// The candidate UGV.
        id: AgentId,
    },
    /// `coord/assignment`.
    Assignment,
    /// `estop`.
    Estop,
    /// `flight`.
    Flight,
    /// `mocap/<id>`.
    Mocap {
        /// The tracked robot.
        id: AgentId,
    },
    /// `telemetry/<id>`.
    Telemetry {
        /// The publishing agent.
        id: AgentId,
    },
    /// `sim/clock`.
    SimClock,
    /// `alive/<id>` (liveliness token, no payload).
    Alive {
        /// The live agent.
        id: AgentId,
    },
}

impl Topic {
    /// The agent a key of this topic names, if any: whom a sample on it
    /// claims to be from (a pose, a state, a command, telemetry) or about.
    pub fn agent(&self) -> Option<&AgentId> {
        match self {
            Topic::Pose { id }
            | Topic::CellPose { id, .. }
            | Topic::RobotState { id }
            | Topic::RobotCmd { id }
            | Topic::Candidate { id }
            | Topic::Telemetry { id }
            | Topic::Mocap { id }
            | Topic::Alive { id } => Some(id),
            Topic::Goal
            | Topic::Obstacles
            | Topic::Obstacle { .. }
            | Topic::Assignment
            | Topic::Estop
            | Topic::Flight
            | Topic::SimClock => None,
        }
    }

    /// The [`Message::NAME`](crate::Message::NAME) of the payload on this
    /// topic, or `None` for a liveliness token.
    pub fn payload(&self) -> Option<&'static str> {
        Some(match self {
            Topic::Pose { .. } | Topic::CellPose { .. } => "Pose",
            Topic::RobotState { .. } | Topic::Mocap { .. } => "RobotState",
            Topic::RobotCmd { .. } => "RobotCmd",
            Topic::Goal => "Goal",
            Topic::Obstacles | Topic::Obstacle { .. } => "Obstacles",
            Topic::Candidate { .. } | Topic::Alive { .. } => return None,
            Topic::Assignment => "Assignment",
            Topic::Estop => "Estop",
            Topic::Flight => "Flight",
            Topic::Telemetry { .. } => "Telemetry",
            Topic::SimClock => "SimClock",
        })
    }
}

/// A concrete key taken apart by [`parse_key`].
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ParsedKey {
    /// The fleet chunk.
    pub fleet: FleetName,
    /// The topic and its ids.
    pub topic: Topic,
}

/// Why a key is not a concrete Flockmesh key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    /// The key does not start with `flockmesh/`.
    #[error("key {key:?} does not start with \"{KEY_ROOT}/\"")]
    NotFlockmesh {
        /// The key (truncated for display).
        key: String,
    },
    /// The version chunk is not [`WIRE_VERSION`].
    #[error("key {key:?} has wire version {found:?}, this build speaks {WIRE_VERSION:?}")]
    WrongVersion {
        /// The key (truncated for display).
        key: String,
        /// The version chunk found.
        found: String,
    },
    /// The fleet chunk is missing or not a valid [`FleetName`].
    #[error("key {key:?}: {source}")]
    BadFleet {
        /// The key (truncated for display).
        key: String,
        /// Why the fleet chunk is invalid.
        source: IdError,
    },
    /// The part after the fleet is no known topic.
    #[error("key {key:?}: unknown topic {rest:?}")]
    UnknownTopic {
        /// The key (truncated for display).
        key: String,
        /// The part after `flockmesh/v6/<fleet>/`.
        rest: String,
    },
    /// A cell chunk of a sharded pose key is not a decimal i32.
    #[error("key {key:?}: cell chunk {chunk:?} is not an integer")]
    BadCell {
        /// The key (truncated for display).
        key: String,
        /// The chunk.
        chunk: String,
    },
    /// An id chunk is not a valid id (wildcards included).
    #[error("key {key:?}: {source}")]
    BadId {
        /// The key (truncated for display).
        key: String,
        /// Why the id chunk is invalid.
        source: IdError,
    },
}

/// Keeps errors about hostile keys short.
fn shown(key: &str) -> String {
    const SHOW: usize = 160;
    if key.len() <= SHOW {
        return key.to_owned();
    }
    let mut end = SHOW;
    while !key.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}...", &key[..end])
}

/// Builds every key of one fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    fleet: FleetName,
    prefix: String,
}

impl Keys {
    /// The keys of `fleet`.
    pub fn new(fleet: &FleetName) -> Self {
        Self {
            fleet: fleet.clone(),
            prefix: format!("{KEY_ROOT}/{WIRE_VERSION}/{fleet}"),
        }
    }

    /// The fleet.
    pub fn fleet(&self) -> &FleetName {
        &self.fleet
    }

    /// `flockmesh/v6/<fleet>`, the prefix of every key of the fleet.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    fn key(&self, rest: std::fmt::Arguments<'_>) -> String {
        format!("{}/{rest}", self.prefix)
    }

    /// `…/pose/<id>`: the agent's [`Pose`](crate::Pose); agents also answer
    /// queries (neighbours within range) on it.
    pub fn pose(&self, id: &AgentId) -> String {
        self.key(format_args!("pose/{id}"))
    }

    /// `…/pose/<cx>/<cy>/<id>`: the agent's pose in the sharded layout,
    /// under the cell it is in.
    pub fn cell_pose(&self, cell: Cell, id: &AgentId) -> String {
        self.key(format_args!("pose/{}/{}/{id}", cell.x, cell.y))
    }

    /// `…/pose/<cx>/<cy>/*`: every pose published in `cell`.
    pub fn cell_poses(&self, cell: Cell) -> String {
        self.key(format_args!("pose/{}/{}/*", cell.x, cell.y))
    }

    /// `…/pose/*/*/<id>`: the agent's pose in the sharded layout, in any
    /// cell (what access control lets the agent publish).
    pub fn cell_poses_of(&self, id: &AgentId) -> String {
        self.key(format_args!("pose/*/*/{id}"))
    }

    /// `…/robot/<id>/state`: the robot's measured
    /// [`RobotState`](crate::RobotState).
    pub fn robot_state(&self, id: &AgentId) -> String {
        self.key(format_args!("robot/{id}/state"))
    }

    /// `…/robot/<id>/cmd`: the [`RobotCmd`](crate::RobotCmd) for the robot.
    pub fn robot_cmd(&self, id: &AgentId) -> String {
        self.key(format_args!("robot/{id}/cmd"))
    }

    /// `…/goal`: the mission [`Goal`](crate::Goal).
    pub fn goal(&self) -> String {
        self.key(format_args!("goal"))
    }

    /// `…/obstacles`: the full obstacle set, an
    /// [`Obstacles`](crate::Obstacles).
    pub fn obstacles(&self) -> String {
        self.key(format_args!("obstacles"))
    }

    /// `…/obstacle/<id>`: an update of one obstacle, an
    /// [`Obstacles`](crate::Obstacles) holding exactly that obstacle.
    pub fn obstacle(&self, id: &ObstacleId) -> String {
        self.key(format_args!("obstacle/{id}"))
    }

    /// `…/coord/candidate/<id>`: the liveliness token a UGV declares to
    /// stand for coordinator election. No payload.
    pub fn candidate(&self, id: &AgentId) -> String {
        self.key(format_args!("coord/candidate/{id}"))
    }

    /// `…/coord/assignment`: the leader's [`Assignment`](crate::Assignment).
    pub fn assignment(&self) -> String {
        self.key(format_args!("coord/assignment"))
    }

    /// `…/estop`: the emergency stop, an [`Estop`](crate::Estop).
    pub fn estop(&self) -> String {
        self.key(format_args!("estop"))
    }

    /// `…/flight`: the mission station's flight order, a
    /// [`Flight`](crate::Flight).
    pub fn flight(&self) -> String {
        self.key(format_args!("flight"))
    }

    /// `…/mocap/<id>`: a motion-capture system's measurement of the robot,
    /// a [`RobotState`](crate::RobotState) its bridge feeds to the robot
    /// (the Crazyflie's external position) and fuses into the state it
    /// publishes.
    pub fn mocap(&self, id: &AgentId) -> String {
        self.key(format_args!("mocap/{id}"))
    }

    /// `…/mocap/*`: every motion-capture measurement.
    pub fn all_mocap(&self) -> String {
        self.key(format_args!("mocap/*"))
    }

    /// `…/telemetry/<id>`: the agent's [`Telemetry`](crate::Telemetry).
    pub fn telemetry(&self, id: &AgentId) -> String {
        self.key(format_args!("telemetry/{id}"))
    }

    /// `…/sim/clock`: the simbridge's lockstep [`SimClock`](crate::SimClock).
    pub fn sim_clock(&self) -> String {
        self.key(format_args!("sim/clock"))
    }

    /// `…/alive/<id>`: the liveliness token every agent declares while it
    /// runs; neighbour tables and the simbridge's roster drop an id when its
    /// token goes. No payload.
    pub fn alive(&self, id: &AgentId) -> String {
        self.key(format_args!("alive/{id}"))
    }

    /// The key of a parsed topic (the inverse of [`parse_key`]).
    pub fn topic(&self, topic: &Topic) -> String {
        match topic {
            Topic::Pose { id } => self.pose(id),
            Topic::CellPose { cell, id } => self.cell_pose(*cell, id),
            Topic::RobotState { id } => self.robot_state(id),
            Topic::RobotCmd { id } => self.robot_cmd(id),
            Topic::Goal => self.goal(),
            Topic::Obstacles => self.obstacles(),
            Topic::Obstacle { id } => self.obstacle(id),
            Topic::Candidate { id } => self.candidate(id),
            Topic::Assignment => self.assignment(),
            Topic::Estop => self.estop(),
            Topic::Flight => self.flight(),
            Topic::Mocap { id } => self.mocap(id),
            Topic::Telemetry { id } => self.telemetry(id),
            Topic::SimClock => self.sim_clock(),
            Topic::Alive { id } => self.alive(id),
        }
    }

    /// `…/pose/*`: the poses on the flat key only (one chunk: never a
    /// cell key); in the sharded layout, the UGVs'.
    pub fn flat_poses(&self) -> String {
        self.key(format_args!("pose/*"))
    }

    /// `…/pose/**`: every agent's pose, in either layout.
    pub fn all_poses(&self) -> String {
        self.key(format_args!("pose/**"))
    }

    /// `…/robot/*/state`: every robot's measured state.
    pub fn all_robot_states(&self) -> String {
        self.key(format_args!("robot/*/state"))
    }

    /// `…/robot/*/cmd`: every robot's command (the simbridge listens here).
    pub fn all_robot_cmds(&self) -> String {
        self.key(format_args!("robot/*/cmd"))
    }

    /// `…/obstacle/*`: every single-obstacle update.
    pub fn all_obstacles(&self) -> String {
        self.key(format_args!("obstacle/*"))
    }

    /// `…/coord/candidate/*`: every election candidate's liveliness token.
    pub fn all_candidates(&self) -> String {
        self.key(format_args!("coord/candidate/*"))
    }

    /// `…/telemetry/*`: every agent's telemetry.
    pub fn all_telemetry(&self) -> String {
        self.key(format_args!("telemetry/*"))
    }

    /// `…/alive/*`: every agent's liveliness token.
    pub fn all_alive(&self) -> String {
        self.key(format_args!("alive/*"))
    }

    /// `…/**`: everything in the fleet (recorders, `watch` tools).
    pub fn fleet_wildcard(&self) -> String {
        self.key(format_args!("**"))
    }
}

/// Takes a concrete key apart into its fleet and [`Topic`].
///
/// Refuses other roots, other wire versions, invalid fleets or ids
/// (wildcards among them: this parses the keys of received samples, which
/// are concrete) and unknown topics.
pub fn parse_key(key: &str) -> Result<ParsedKey, KeyError> {
    let mut chunks = key.split('/');
    if chunks.next() != Some(KEY_ROOT) {
        return Err(KeyError::NotFlockmesh { key: shown(key) });
    }
    let version = chunks.next().unwrap_or("");
    if version != WIRE_VERSION {
        return Err(KeyError::WrongVersion {
            key: shown(key),
            found: shown(version),
        });
    }
    let fleet =
        FleetName::new(chunks.next().unwrap_or("")).map_err(|source| KeyError::BadFleet {
            key: shown(key),
            source,
        })?;
    // One chunk more than the longest topic has, so a key with chunks past
    // a topic's last (`pose/0/0/uav-1/x`) matches no topic instead of
    // being read as the shorter key.
    let rest: Vec<&str> = chunks.take(5).collect();
    let unknown = || KeyError::UnknownTopic {
        key: shown(key),
        rest: shown(key.splitn(4, '/').nth(3).unwrap_or("")),
    };
    let agent = |s: &str| {
        AgentId::new(s).map_err(|source| KeyError::BadId {
            key: shown(key),
            source,
        })
    };
    let cell = |s: &str| {
        // Decimal only: i32's parser also takes a leading `+`, which would
        // give one cell two spellings.
        let canonical = s.parse::<i32>().ok().filter(|v| v.to_string() == s);
        canonical.ok_or_else(|| KeyError::BadCell {
            key: shown(key),
            chunk: shown(s),
        })
    };
    let topic = match rest.as_slice() {
        ["pose", id] => Topic::Pose { id: agent(id)? },
        ["pose", cx, cy, id] => Topic::CellPose {
            cell: Cell {
                x: cell(cx)?,
                y: cell(cy)?,
            },
            id: agent(id)?,
        },
        ["robot", id, "state"] => Topic::RobotState { id: agent(id)? },
        ["robot", id, "cmd"] => Topic::RobotCmd { id: agent(id)? },
        ["goal"] => Topic::Goal,
        ["obstacles"] => Topic::Obstacles,
        ["obstacle", id] => Topic::Obstacle {
            id: ObstacleId::new(*id).map_err(|source| KeyError::BadId {
                key: shown(key),
                source,
            })?,
        },
        ["coord", "candidate", id] => Topic::Candidate { id: agent(id)? },
        ["coord", "assignment"] => Topic::Assignment,
        ["estop"] => Topic::Estop,
        ["flight"] => Topic::Flight,
        ["mocap", id] => Topic::Mocap { id: agent(id)? },
        ["telemetry", id] => Topic::Telemetry { id: agent(id)? },
        ["sim", "clock"] => Topic::SimClock,
        ["alive", id] => Topic::Alive { id: agent(id)? },
        _ => return Err(unknown()),
    };
    Ok(ParsedKey { fleet, topic })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys() -> Keys {
        Keys::new(&FleetName::new("lund").unwrap())
    }

    #[test]
    fn builders_spell_the_documented_keys() {
        let k = keys();
        let id = AgentId::new("uav-1").unwrap();
        assert_eq!(k.prefix(), "flockmesh/v6/lund");
        assert_eq!(k.pose(&id), "flockmesh/v6/lund/pose/uav-1");
        assert_eq!(k.robot_state(&id), "flockmesh/v6/lund/robot/uav-1/state");
        assert_eq!(k.robot_cmd(&id), "flockmesh/v6/lund/robot/uav-1/cmd");
        assert_eq!(k.goal(), "flockmesh/v6/lund/goal");
        assert_eq!(k.obstacles(), "flockmesh/v6/lund/obstacles");
        let ob = ObstacleId::new("pillar").unwrap();
        assert_eq!(k.obstacle(&ob), "flockmesh/v6/lund/obstacle/pillar");
        assert_eq!(k.candidate(&id), "flockmesh/v6/lund/coord/candidate/uav-1");
        assert_eq!(k.assignment(), "flockmesh/v6/lund/coord/assignment");
        assert_eq!(k.estop(), "flockmesh/v6/lund/estop");
        assert_eq!(k.telemetry(&id), "flockmesh/v6/lund/telemetry/uav-1");
        assert_eq!(k.sim_clock(), "flockmesh/v6/lund/sim/clock");
        assert_eq!(k.all_poses(), "flockmesh/v6/lund/pose/**");
        let c = Cell { x: -3, y: 12 };
        assert_eq!(k.cell_pose(c, &id), "flockmesh/v6/lund/pose/-3/12/uav-1");
        assert_eq!(k.cell_poses(c), "flockmesh/v6/lund/pose/-3/12/*");
        assert_eq!(k.all_robot_states(), "flockmesh/v6/lund/robot/*/state");
        assert_eq!(k.all_robot_cmds(), "flockmesh/v6/lund/robot/*/cmd");
        assert_eq!(k.all_obstacles(), "flockmesh/v6/lund/obstacle/*");
        assert_eq!(k.all_candidates(), "flockmesh/v6/lund/coord/candidate/*");
        assert_eq!(k.all_telemetry(), "flockmesh/v6/lund/telemetry/*");
        assert_eq!(k.alive(&id), "flockmesh/v6/lund/alive/uav-1");
        assert_eq!(k.all_alive(), "flockmesh/v6/lund/alive/*");
        assert_eq!(k.fleet_wildcard(), "flockmesh/v6/lund/**");
    }

    #[test]
    fn parse_rejects_foreign_keys_with_the_reason() {
        assert!(matches!(
            parse_key("other/v2/lund/goal"),
            Err(KeyError::NotFlockmesh { .. })
        ));
        assert_eq!(
            parse_key("flockmesh/v1/lund/goal"),
            Err(KeyError::WrongVersion {
                key: "flockmesh/v1/lund/goal".into(),
                found: "v1".into()
            })
        );
        assert!(matches!(
            parse_key("flockmesh/v6"),
            Err(KeyError::BadFleet {
                source: IdError::Empty { .. },
                ..
            })
        ));
        let err = parse_key("flockmesh/v6/lund/pose/*").unwrap_err();
        assert!(
            matches!(
                &err,
                KeyError::BadId {
                    source: IdError::BadChar { ch: '*', .. },
                    ..
                }
            ),
            "{err}"
        );
        assert_eq!(
            parse_key("flockmesh/v6/lund/pose/a/b"),
            Err(KeyError::UnknownTopic {
                key: "flockmesh/v6/lund/pose/a/b".into(),
                rest: "pose/a/b".into()
            })
        );
        assert!(matches!(
            parse_key("flockmesh/v6/lund"),
            Err(KeyError::UnknownTopic { .. })
        ));
        assert!(matches!(
            parse_key("flockmesh/v6/lund/goal/"),
            Err(KeyError::UnknownTopic { .. })
        ));
        assert!(matches!(
            parse_key("flockmesh/v6/lund/robot/x/odom"),
            Err(KeyError::UnknownTopic { .. })
        ));
    }

    #[test]
    fn chunks_past_a_topics_last_are_refused() {
        // Found by fuzzing (fuzz/fuzz_targets/keys.rs): the parser read
        // only the first four chunks after the fleet, so a sharded pose key
        // with more was taken for the pose of its fourth chunk.
        for extra in ["pose/-3/11/h/v4", "pose/0/0/uav1/x/y", "robot/a/state/x"] {
            let key = format!("flockmesh/v6/lund/{extra}");
            let err = parse_key(&key).unwrap_err();
            assert!(
                matches!(&err, KeyError::UnknownTopic { rest, .. } if rest == extra),
                "{key}: {err:?}"
            );
        }
    }

    #[test]
    fn payload_names_match_message_names() {
        use crate::Message;
        let id = AgentId::new("a").unwrap();
        assert_eq!(
            Topic::Pose { id: id.clone() }.payload(),
            Some(crate::Pose::NAME)
        );
        assert_eq!(
            Topic::Obstacle {
                id: ObstacleId::new("o").unwrap()
            }
            .payload(),
            Some(crate::Obstacles::NAME)
        );
        assert_eq!(Topic::Candidate { id: id.clone() }.payload(), None);
        assert_eq!(Topic::Alive { id }.payload(), None);
        assert_eq!(Topic::SimClock.payload(), Some(crate::SimClock::NAME));
    }

    #[test]
    fn cells_floor_and_saturate() {
        assert_eq!(Cell::of([0.0, 0.0, 5.0], 4.0), Cell { x: 0, y: 0 });
        assert_eq!(Cell::of([3.999, -0.001, 0.0], 4.0), Cell { x: 0, y: -1 });
        assert_eq!(Cell::of([-4.0, 8.0, 0.0], 4.0), Cell { x: -1, y: 2 });
        assert_eq!(
            Cell::of([1e300, f64::NAN, 0.0], 1.0),
            Cell { x: i32::MAX, y: 0 }
        );
        let n = Cell { x: 5, y: -2 }.neighbourhood();
        assert_eq!(n.len(), 9);
        assert!(n.contains(&Cell { x: 4, y: -3 }) && n.contains(&Cell { x: 6, y: -1 }));
        assert_eq!(n[4], Cell { x: 5, y: -2 });
    }

    #[test]
    fn cell_pose_keys_round_trip_and_bad_cells_are_named() {
        let k = keys();
        let id = AgentId::new("uav7").unwrap();
        let c = Cell { x: i32::MIN, y: 0 };
        let parsed = parse_key(&k.cell_pose(c, &id)).unwrap();
        assert_eq!(parsed.topic, Topic::CellPose { cell: c, id });
        for bad in ["+1", "01", "1.5", "x", "99999999999"] {
            let key = format!("flockmesh/v6/lund/pose/{bad}/0/uav1");
            let err = parse_key(&key).unwrap_err();
            assert!(
                matches!(&err, KeyError::BadCell { chunk, .. } if chunk == bad),
                "{bad}: {err}"
            );
        }
    }
}
