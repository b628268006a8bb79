//! The run folder: the files a run leaves behind (contract in
//! `docs/run-folder.md`), written (`write.rs`) and read back typed
//! (`read.rs`) here and nowhere else, so the writer and every reader —
//! the report, the study, the tests — agree on one layout.
//!
//! | file | content |
//! |---|---|
//! | `trajectory.csv` | one row per tick and agent (tick, then agent id order) |
//! | `clusters.csv` | one row per tick and UGV (fleets with UGVs) |
//! | `obstacles.csv` | one row per tick and moving obstacle (when any moves) |
//! | `series.csv` | one row per tick: the metrics' time series |
//! | `resolved.json` | the scenario after defaults and derivations |
//! | `events.jsonl` | one JSON object per event |
//! | `metrics.json` | the metrics and the `[expect]` checks |
//! | `run.mcap` | the run as a Foxglove scene (`crate::scene`) |
//!
//! Byte-reproducible: floats are written with Rust's `{}` for `f64` (the
//! shortest text that reads back to the same number), JSON with serde_json
//! (also shortest round-trip), rows in a fixed order, and nothing that
//! depends on the clock, the host or the path the scenario was loaded from.
//! CSV fields never need quoting: ids are `[A-Za-z0-9_-]`, lists are joined
//! with `;`, an absent value is an empty field.
//!
//! A runner writes the folder through [`Staged`] (`stage.rs`): under a
//! partial name with an [`INCOMPLETE`] marker, renamed into place only when
//! complete, so a killed run is recognisable and a `--force` rerun leaves
//! nothing of the previous one; [`RunFolder::open`] refuses a folder that
//! still holds the marker.

mod read;
mod stage;
mod write;

pub use read::{
    read_clusters, read_events, read_json, read_obstacles, read_resolved, read_series,
    read_trajectory, ClusterRow, ObstacleRow, ReadError, RunFolder, SeriesRow, TrajectoryRow,
};
pub use stage::{partial_dir, StageError, Staged, INCOMPLETE};
pub use write::{
    write_cluster_rows, write_events, write_obstacle_rows, write_run, write_series,
    write_trajectory_rows, OutputError, RunWriter,
};

/// Header of `trajectory.csv`, exactly as in the contract.
pub const TRAJECTORY_HEADER: &str = "tick,t,id,kind,x,y,z,vx,vy,vz,mx,my,mz,mvx,mvy,mvz,\
grad_x,grad_y,grad_z,cons_x,cons_y,cons_z,int_x,int_y,int_z,beta_x,beta_y,beta_z,\
gamma_x,gamma_y,gamma_z,delta_x,delta_y,delta_z,u_x,u_y,u_z,safe_x,safe_y,safe_z,neighbours";

/// Header of `clusters.csv`.
pub const CLUSTERS_HEADER: &str = "tick,t,ugv,cx,cy,cz,members";

/// Header of `obstacles.csv`.
pub const OBSTACLES_HEADER: &str = "tick,t,id,kind,cx,cy,cz,radius";

/// Header of `series.csv`.
pub const SERIES_HEADER: &str = "tick,t,formation_error_mean_m,formation_error_max_m,\
deviation_energy,goal_error_m,goal_velocity_error_m_s,orientation_error_deg,\
min_inter_agent_distance_m";

/// File names of the run folder.
pub mod files {
    /// Per tick and agent.
    pub const TRAJECTORY: &str = "trajectory.csv";
    /// Per tick and UGV.
    pub const CLUSTERS: &str = "clusters.csv";
    /// Per tick and moving obstacle.
    pub const OBSTACLES: &str = "obstacles.csv";
    /// Per tick metrics.
    pub const SERIES: &str = "series.csv";
    /// The resolved scenario.
    pub const RESOLVED: &str = "resolved.json";
    /// Events.
    pub const EVENTS: &str = "events.jsonl";
    /// Metrics and checks.
    pub const METRICS: &str = "metrics.json";
}
