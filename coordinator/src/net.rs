//! Zenoh session arguments shared by every Flockmesh binary.
//!
//! Each binary (`flockmesh-agent`, `flockmesh-simbridge`,
//! `flockmesh-coordinator`) flattens [`ZenohArgs`] into its clap command
//! line, so a user sets up the mesh the same way everywhere: a Zenoh
//! configuration file and a few overrides on top of it. This module lives in
//! the coordinator crate because it is the lowest crate that depends on
//! Zenoh; the agent and the simbridge depend on it.

use std::path::PathBuf;

use anyhow::{Context, Result};

/// Turns a Zenoh error into an `anyhow` error that says what was being
/// done: `.map_err(zerr("publishing the pose"))`. (Zenoh's error type is a
/// boxed trait object that `anyhow`'s `?` conversion does not take.)
pub fn zerr(what: &str) -> impl FnOnce(zenoh::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("{what}: {e}")
}

/// The wall clock in ns since the Unix epoch (0 before it, saturating
/// far after it): the stamps of realtime messages.
pub fn unix_nanos() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// How a session joins the mesh.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionMode {
    /// Connects directly to other peers (discovered by multicast scouting or
    /// configured endpoints). Peers form a full mesh.
    Peer,
    /// Connects to a router; scales to large fleets.
    Client,
    /// Routes for clients (a ground station, or the simbridge in tests).
    Router,
}

impl SessionMode {
    fn as_str(self) -> &'static str {
        match self {
            SessionMode::Peer => "peer",
            SessionMode::Client => "client",
            SessionMode::Router => "router",
        }
    }
}

/// Zenoh session arguments: a configuration file plus overrides.
#[derive(clap::Args, Clone, Debug, Default, PartialEq, Eq)]
pub struct ZenohArgs {
    /// A Zenoh configuration file (JSON5), e.g. one from deploy/.
    #[arg(long = "config", value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Session mode [default: the file's, else peer].
    #[arg(long, value_enum)]
    pub mode: Option<SessionMode>,
    /// Endpoints to connect to, e.g. tcp/192.168.1.10:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoints to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Disable multicast scouting (use explicit endpoints instead).
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Link lease (ms): how long a silent peer (paused, cut off) keeps its
    /// liveliness tokens; keep-alives go out four times per lease. Zenoh's
    /// default is 10 000, too slow for robots; the field configs use 1000.
    /// Set it on both ends of a link.
    #[arg(long, value_name = "MS", value_parser = clap::value_parser!(u64).range(100..=600_000))]
    pub lease_ms: Option<u64>,
}

impl ZenohArgs {
    /// Arguments for a client that connects to one router endpoint, with
    /// multicast scouting off: what the launcher and the tests use.
    pub fn client_of(endpoint: &str) -> Self {
        Self {
            config: None,
            mode: Some(SessionMode::Client),
            connect: vec![endpoint.to_string()],
            listen: Vec::new(),
            no_multicast_scouting: true,
            lease_ms: None,
        }
    }

    /// The command-line form of these arguments, to pass them on to a
    /// child process.
    pub fn to_cli_args(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(path) = &self.config {
            out.push("--config".into());
            out.push(path.display().to_string());
        }
        if let Some(mode) = self.mode {
            out.push("--mode".into());
            out.push(mode.as_str().into());
        }
        for ep in &self.connect {
            out.push("--connect".into());
            out.push(ep.clone());
        }
        for ep in &self.listen {
            out.push("--listen".into());
            out.push(ep.clone());
        }
        if self.no_multicast_scouting {
            out.push("--no-multicast-scouting".into());
        }
        if let Some(ms) = self.lease_ms {
            out.push("--lease-ms".into());
            out.push(ms.to_string());
        }
        out
    }

    /// Builds the Zenoh configuration: the file (or Zenoh's defaults), then
    /// each override. With explicit endpoints and scouting off the scouting
    /// delay is lowered, so opening does not wait for discovery that cannot
    /// happen.
    pub fn to_config(&self) -> Result<zenoh::Config> {
        let mut config = match &self.config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("reading Zenoh config {}", path.display()))?,
            None => zenoh::Config::default(),
        };
        let mut set = |key: &str, value: String| -> Result<()> {
            config
                .insert_json5(key, &value)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("setting Zenoh config {key} = {value}"))
        };
        if let Some(mode) = self.mode {
            set("mode", format!("\"{}\"", mode.as_str()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", json_list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", json_list(&self.listen))?;
        }
        if self.no_multicast_scouting {
            set("scouting/multicast/enabled", "false".into())?;
            set("scouting/delay", "50".into())?;
        }
        if let Some(ms) = self.lease_ms {
            set("transport/link/tx/lease", ms.to_string())?;
            set("transport/link/tx/keep_alive", "4".into())?;
        }
        Ok(config)
    }

    /// Opens a session with these arguments.
    pub async fn open(&self) -> Result<zenoh::Session> {
        let config = self.to_config()?;
        zenoh::open(config)
            .await
            .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))
    }
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    struct Cli {
        #[command(flatten)]
        zenoh: ZenohArgs,
    }

    #[test]
    fn overrides_reach_the_config() {
        let cli = Cli::parse_from([
            "x",
            "--mode",
            "client",
            "--connect",
            "tcp/127.0.0.1:7447",
            "--no-multicast-scouting",
        ]);
        let config = cli.zenoh.to_config().unwrap();
        assert_eq!(config.get_json("mode").unwrap(), "\"client\"");
        assert_eq!(
            config.get_json("connect/endpoints").unwrap(),
            "[\"tcp/127.0.0.1:7447\"]"
        );
        assert_eq!(
            config.get_json("scouting/multicast/enabled").unwrap(),
            "false"
        );
    }

    #[test]
    fn cli_args_round_trip() {
        let args = ZenohArgs {
            config: Some("deploy/zenoh/peer.json5".into()),
            mode: Some(SessionMode::Peer),
            connect: vec!["tcp/10.0.0.1:7447".into()],
            listen: vec!["tcp/0.0.0.0:0".into()],
            no_multicast_scouting: true,
            lease_ms: Some(1000),
        };
        let mut argv = vec!["x".to_string()];
        argv.extend(args.to_cli_args());
        assert_eq!(Cli::parse_from(argv).zenoh, args);
    }

    #[test]
    fn the_lease_sets_lease_and_keep_alive() {
        let args = ZenohArgs {
            lease_ms: Some(1000),
            ..ZenohArgs::default()
        };
        let config = args.to_config().unwrap();
        assert_eq!(config.get_json("transport/link/tx/lease").unwrap(), "1000");
        assert_eq!(
            config.get_json("transport/link/tx/keep_alive").unwrap(),
            "4"
        );
        let too_short = Cli::try_parse_from(["x", "--lease-ms", "5"]);
        assert!(too_short.is_err());
    }

    #[test]
    fn a_bad_endpoint_names_the_key() {
        let args = ZenohArgs {
            connect: vec!["not an endpoint".into()],
            ..ZenohArgs::default()
        };
        let err = format!("{:#}", args.to_config().unwrap_err());
        assert!(err.contains("connect/endpoints"), "{err}");
    }

    #[test]
    fn a_missing_config_file_is_named() {
        let args = ZenohArgs {
            config: Some("/nonexistent/zenoh.json5".into()),
            ..ZenohArgs::default()
        };
        let err = format!("{:#}", args.to_config().unwrap_err());
        assert!(err.contains("/nonexistent/zenoh.json5"), "{err}");
    }
}
