//! The command line of `flockmesh-coordinator`: every command and its
//! flags, as clap reads them (`--help` prints these docs).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use flockmesh_coordinator::net::ZenohArgs;

#[derive(Debug, Parser)]
#[command(
    name = "flockmesh-coordinator",
    version,
    about = "Flockmesh mission station: goals, obstacles, flight orders (take-off, land, hold, resume), emergency stop, the fleet's status, and recording a flight into a run folder"
)]
pub(crate) struct Cli {
    #[command(flatten)]
    pub(crate) zenoh: ZenohArgs,
    /// The fleet to command.
    #[arg(long, default_value = "default", global = true)]
    pub(crate) fleet: String,
    /// The sender id written into every message header.
    #[arg(long, default_value = "mission", global = true)]
    pub(crate) sender: String,
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Publish a goal, or play a waypoint file.
    Goal(GoalArgs),
    /// Edit the fleet's obstacle set.
    Obstacles {
        #[command(subcommand)]
        action: ObstacleAction,
    },
    /// Engage the emergency stop on every agent.
    Estop {
        /// Why (at most 256 bytes).
        #[arg(long, default_value = "")]
        reason: String,
    },
    /// Release the emergency stop.
    Clear,
    /// Take off to --height: first check that every UAV it is for is ready
    /// (telemetry: settled estimate, battery, link); refuse, listing who is
    /// not ready and why, unless --force.
    Takeoff(TakeoffArgs),
    /// Land: descend vertically to the floor and stop the motors.
    Land(FlightTarget),
    /// Hold: keep the current position (a UAV in the air, a UGV on the spot).
    Hold(FlightTarget),
    /// Resume: leave a hold for the phase held from.
    Resume(FlightTarget),
    /// Print the coordination once: candidates, leader, term, assignment
    /// and its age, what each UGV follows, inconsistencies; each agent's
    /// flight phase, battery and link.
    Status {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// How long to listen for candidates, assignments and telemetry (s).
        #[arg(long, default_value_t = 1.0)]
        listen_s: f64,
    },
    /// Redraw the status every interval until Ctrl-C.
    Watch {
        /// Redraw interval (s).
        #[arg(long, default_value_t = 0.5)]
        interval_s: f64,
    },
    /// Stand for election from this machine (a ground station): as leader,
    /// cluster the UAVs among the UGVs on the mesh and publish assignments.
    /// Rank is by id (smallest leads): pick an id that sorts after the
    /// UGVs' to lead only when none is left.
    Candidate {
        /// This candidate's id.
        #[arg(long)]
        id: String,
        /// Clustering and publishing period (s).
        #[arg(long, default_value_t = 1.0)]
        period_s: f64,
        /// Clustering rule.
        #[arg(long, value_enum, default_value_t = RuleArg::Stable)]
        rule: RuleArg,
        /// Seed of the clustering RNG.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Print the fleet's Zenoh access control (JSON5) for a router's or
    /// every peer's config: default deny, then by certificate name — only
    /// `mission` sends goal, obstacles, estop, clear and flight orders; only
    /// `mocap` publishes motion capture; only the UGVs and
    /// the ground station stand for election and publish assignments; each
    /// robot's agent publishes only its own pose, telemetry and command;
    /// only its bridge (`<id>.bridge`) its state. Opens no session.
    Acl {
        /// The UGVs' ids, comma-separated (they may stand for election).
        #[arg(long, value_delimiter = ',', value_name = "ID,..")]
        ugv: Vec<String>,
        /// The UAVs' ids, comma-separated.
        #[arg(long, value_delimiter = ',', value_name = "ID,..")]
        uav: Vec<String>,
        /// The ground station's candidate id (`candidate --id`), if it
        /// stands for election; its certificate name is `ground`.
        #[arg(long, value_name = "ID")]
        ground: Option<String>,
    },
    /// Record the live fleet into a run folder, the one its simulation
    /// writes (trajectory.csv, clusters.csv, events.jsonl, metrics.json,
    /// series.csv, resolved.json, plots): a row per agent every dt_s of the
    /// scenario, from the poses, telemetry and assignments on the mesh.
    /// Stops after --duration or on Ctrl-C/SIGTERM, finishing the folder
    /// either way (docs/recording.md).
    Record(RecordArgs),
    /// Serve the live fleet to Foxglove or Lichtblick over the Foxglove
    /// WebSocket protocol (foxglove.websocket.v1): the scene run.mcap holds
    /// (robots, velocities, safety corrections, neighbour links, clusters,
    /// obstacles, goal, events), at the scenario's rate, from the poses,
    /// telemetry and assignments on the mesh. Open it in the viewer with
    /// "Open connection" → "Foxglove WebSocket" → ws://ADDR
    /// (docs/recording.md).
    View(ViewArgs),
}

/// `view`.
#[derive(Debug, clap::Args)]
pub(crate) struct ViewArgs {
    /// Where to serve the viewers (host:port; port 0 picks a free one,
    /// printed at start). Keep it on loopback or the lab LAN: the protocol
    /// has no authentication.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8765")]
    pub(crate) listen: String,
    /// The scenario file the fleet flies: its ids and kinds, dt_s (the
    /// view's rate), the obstacles.
    #[arg(long, value_name = "FILE")]
    pub(crate) scenario: PathBuf,
    /// Stop after this long (s) [default: until Ctrl-C/SIGTERM].
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub(crate) duration: Option<f64>,
    /// How long to wait for every agent of the scenario to be heard before
    /// the scene starts (s); the command fails naming those not heard.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 10.0,
        allow_hyphen_values = true
    )]
    pub(crate) wait_s: f64,
}

/// `record`.
#[derive(Debug, clap::Args)]
pub(crate) struct RecordArgs {
    /// The run folder to write; written under `<DIR>.partial-<pid>` and
    /// renamed into place when complete. A non-empty folder is refused
    /// unless --force.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// The scenario file the fleet flies (the one its simulation uses):
    /// the fleet's ids and kinds, dt_s, the formation, goal and obstacles
    /// the metrics need, and the default duration.
    #[arg(long, value_name = "FILE")]
    pub(crate) scenario: PathBuf,
    /// How long to record (s) [default: the scenario's duration_s].
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub(crate) duration: Option<f64>,
    /// Replace a non-empty --out as a whole.
    #[arg(long)]
    pub(crate) force: bool,
    /// Do not draw the plots.
    #[arg(long)]
    pub(crate) no_plots: bool,
    /// How long to wait for every agent of the scenario to be heard (a pose
    /// and a telemetry sample each) before the first row (s); the command
    /// fails naming those not heard.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 10.0,
        allow_hyphen_values = true
    )]
    pub(crate) wait_s: f64,
}

/// `candidate --rule`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum RuleArg {
    /// Restarts, optimal matching, hysteresis.
    Stable,
    /// Thesis Algorithm 1.
    Thesis,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("target").required(true).args(["position", "waypoints"])))]
pub(crate) struct GoalArgs {
    /// Reference position of the formation centroid, x,y,z (m).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub(crate) position: Option<String>,
    /// Reference velocity, x,y,z (m/s) [default: 0,0,0].
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        requires = "position"
    )]
    pub(crate) velocity: Option<String>,
    /// Orientation reference, degrees (with --orientation-agent).
    #[arg(
        long,
        value_name = "A",
        allow_hyphen_values = true,
        requires = "position"
    )]
    pub(crate) orientation_deg: Option<f64>,
    /// The orientation agent's id (with --orientation-deg).
    #[arg(long, value_name = "ID", requires = "position")]
    pub(crate) orientation_agent: Option<String>,
    /// A TOML file of [[waypoints]] {t_s, q, p}: published one by one as
    /// their times come; the command exits after the last.
    #[arg(long, value_name = "FILE", conflicts_with = "position")]
    pub(crate) waypoints: Option<PathBuf>,
}

/// Who a flight order is for.
#[derive(Debug, clap::Args)]
pub(crate) struct FlightTarget {
    /// The robots the order is for, comma-separated [default: the whole
    /// fleet].
    #[arg(long, value_delimiter = ',', value_name = "ID,..")]
    pub(crate) ids: Option<Vec<String>>,
}

#[derive(Debug, clap::Args)]
pub(crate) struct TakeoffArgs {
    /// Take-off height, world z (m), > 0.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub(crate) height: f64,
    /// The geofence's top (m): refuse a --height above it.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub(crate) max_height: Option<f64>,
    /// How long to wait for the agents' telemetry before deciding (s); ends
    /// early once every expected agent (the --ids, or every alive agent)
    /// has reported.
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub(crate) wait_s: f64,
    /// Take off even when agents are not ready (no check here, and the
    /// agents skip theirs; the geofence still holds).
    #[arg(long)]
    pub(crate) force: bool,
    #[command(flatten)]
    pub(crate) target: FlightTarget,
}

#[derive(Debug, Subcommand)]
pub(crate) enum ObstacleAction {
    /// Add (or move) a sphere.
    AddSphere {
        /// Obstacle id.
        #[arg(long)]
        id: String,
        /// Centre x,y,z (m).
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        centre: String,
        /// Radius (m).
        #[arg(long, allow_hyphen_values = true)]
        radius: f64,
    },
    /// Add (or move) a wall (an infinite plane).
    AddWall {
        /// Obstacle id.
        #[arg(long)]
        id: String,
        /// A point on the plane, x,y,z (m).
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        point: String,
        /// The plane's normal, x,y,z.
        #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
        normal: String,
    },
    /// Remove one obstacle.
    Remove {
        /// Obstacle id.
        #[arg(long)]
        id: String,
    },
    /// Replace the set with a TOML file of [[obstacles]].
    Load {
        /// The file.
        file: PathBuf,
    },
    /// Remove every obstacle.
    Clear,
}
