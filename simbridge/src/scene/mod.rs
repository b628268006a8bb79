//! The fleet as a Foxglove scene: `run.mcap` in every run folder, and the
//! channels the mission station's live view serves.
//!
//! Robotics users open fleets in Foxglove (or its open fork Lichtblick)
//! and keep flights as MCAP files, so a run is written in the well-known
//! schemas those tools draw without configuration:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` | at 10 Hz in a file, every tick live: each robot (locked to its `/tf` frame, so it moves at every tick) (`robot/<id>`: sphere or box, velocity and safety-correction arrows, label), the neighbour links, the clusters |
//! | `/scene/world` | `foxglove.SceneUpdate` | the obstacles and the goal, on change and once a second |
//! | `/tf` | `foxglove.FrameTransforms` | `world → <id>` per robot |
//! | `/robot/<id>/pose` | `foxglove.PoseInFrame` | true pose |
//! | `/robot/<id>/measured` | `foxglove.PoseInFrame` | the pose the law used |
//! | `/robot/<id>/state` | `RobotState` | the robot's `trajectory.csv` row: poses, velocities, every control term, the safety correction, neighbours |
//! | `/clusters` | `Clusters` | UGV → members and centres (fleets with UGVs) |
//! | `/events` | `foxglove.Log` | `events.jsonl`, a message each (elections, faults, phases, ...) |
//!
//! Messages are protobuf, with their descriptors in the file, as the
//! Foxglove SDK defines them. The conversion ([`convert`]) is pure; the
//! [`SceneLog`] numbers the channels and writes each tick to a
//! [`SceneSink`]: the MCAP file ([`McapRecorder`]) or the live view.

pub mod convert;
pub mod live;
mod log;
mod mcap;

pub use live::{LiveSink, LiveView};
pub use log::{topics, ChannelSpec, ClusterState, Clusters, RobotState, SceneLog, SceneSink, Xyz};
pub use mcap::{
    scene_every, McapError, McapFile, McapRecorder, BACKLOG, CHUNK_BYTES, RUN_MCAP, SCENE_HZ,
};
