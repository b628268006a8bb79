//! Zenoh session arguments shared by every Flockmesh binary.
//!
//! Each binary (`flockmesh-agent`, `flockmesh-simbridge`,
//! `flockmesh-coordinator`) flattens [`ZenohArgs`] into its clap command
//! line, so a user sets up the mesh the same way everywhere: a Zenoh
//! configuration file and a few overrides on top of it. This module lives in
//! the coordinator crate because it is the lowest crate that depends on
//! Zenoh; the agent and the simbridge depend on it.
//!
//! It is also where a session is admitted: before opening, the built
//! configuration is classified ([`crate::exposure`]) and a session that
//! other hosts could join unauthenticated is refused unless the user
//! asked for lab mode (`--lab`), which then warns at start.

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::exposure::{classify, AclPlan, Exposure, PlanMode, SessionPlan, TlsPlan};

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
    /// Lab mode: allow a session that other hosts can join without
    /// authentication (plain TCP off loopback, multicast scouting, Zenoh's
    /// defaults). Anyone who reaches such a mesh can estop, move the goal
    /// or drive a robot; without this flag it is refused. Secured (mutual
    /// TLS with access control) and loopback-only sessions need no flag.
    #[arg(long)]
    pub lab: bool,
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
            lab: false,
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
        if self.lab {
            out.push("--lab".into());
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

    /// Classifies `config` and decides whether it may open: an open
    /// session is refused, naming why, unless lab mode is on; in lab mode
    /// it is allowed with a warning.
    pub fn admit(&self, config: &zenoh::Config) -> Result<Exposure> {
        let exposure = classify(&session_plan(config)?);
        match (&exposure, self.lab) {
            (Exposure::Open { .. }, false) => anyhow::bail!(
                "refusing an unauthenticated Zenoh session that other hosts can join: \
                 {exposure}. Use a mutual-TLS config with access control \
                 (deploy/zenoh/peer-wifi.json5, tls-*.json5), keep every endpoint on \
                 loopback with multicast scouting off, or pass --lab for a lab mesh"
            ),
            (Exposure::Open { .. }, true) => tracing::warn!(
                %exposure,
                "lab mode: this mesh is unauthenticated; anyone who reaches it can \
                 command the fleet"
            ),
            _ => tracing::debug!(%exposure, "Zenoh session admitted"),
        }
        Ok(exposure)
    }

    /// Opens a session with these arguments (admitted first).
    pub async fn open(&self) -> Result<zenoh::Session> {
        self.open_with(self.to_config()?).await
    }

    /// Opens a session with `config` (built from these arguments and
    /// adjusted by the caller), admitted first.
    pub async fn open_with(&self, config: zenoh::Config) -> Result<zenoh::Session> {
        self.admit(&config)?;
        zenoh::open(config)
            .await
            .map_err(|e| anyhow::anyhow!("opening the Zenoh session: {e}"))
    }
}

/// Reads what [`classify`] needs out of a Zenoh configuration, resolving
/// mode-dependent values (`{ peer: …, router: … }`) for its mode.
pub fn session_plan(config: &zenoh::Config) -> Result<SessionPlan> {
    let get = |key: &str| -> serde_json::Value {
        config
            .get_json(key)
            .ok()
            .and_then(|j| serde_json::from_str(&j).ok())
            .unwrap_or(serde_json::Value::Null)
    };
    let mode = match get("mode").as_str() {
        None | Some("peer") => PlanMode::Peer,
        Some("client") => PlanMode::Client,
        Some("router") => PlanMode::Router,
        Some(other) => anyhow::bail!("Zenoh config mode = {other:?}: not peer, client or router"),
    };
    let mode_name = match mode {
        PlanMode::Peer => "peer",
        PlanMode::Client => "client",
        PlanMode::Router => "router",
    };
    let strings = |v: &serde_json::Value| -> Vec<String> {
        let list = match v {
            serde_json::Value::Object(by_mode) => by_mode.get(mode_name).cloned(),
            other => Some(other.clone()),
        };
        list.and_then(|l| serde_json::from_value(l).ok())
            .unwrap_or_default()
    };
    let set = |key: &str| !get(key).is_null() || !get(&format!("{key}_base64")).is_null();
    let tls = "transport/link/tls";
    let protocols = get("transport/link/protocols");
    Ok(SessionPlan {
        mode,
        listen: strings(&get("listen/endpoints")),
        connect: strings(&get("connect/endpoints")),
        multicast: get("scouting/multicast/enabled").as_bool().unwrap_or(true),
        protocols: (!protocols.is_null()).then(|| strings(&protocols)),
        tls: TlsPlan {
            root_ca: set(&format!("{tls}/root_ca_certificate")),
            mtls: get(&format!("{tls}/enable_mtls")).as_bool() == Some(true),
            listen_identity: set(&format!("{tls}/listen_certificate"))
                && set(&format!("{tls}/listen_private_key")),
            connect_identity: set(&format!("{tls}/connect_certificate"))
                && set(&format!("{tls}/connect_private_key")),
        },
        acl: AclPlan {
            enabled: get("access_control/enabled").as_bool() == Some(true),
            default_deny: get("access_control/default_permission").as_str() == Some("deny"),
        },
    })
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
            lab: true,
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

    #[test]
    fn zenohs_defaults_are_refused_without_lab_mode() {
        let args = ZenohArgs::default();
        let config = args.to_config().unwrap();
        let err = format!("{:#}", args.admit(&config).unwrap_err());
        assert!(err.contains("multicast scouting is on"), "{err}");
        assert!(err.contains("--lab"), "{err}");
        let lab = ZenohArgs {
            lab: true,
            ..ZenohArgs::default()
        };
        assert!(lab.admit(&config).unwrap().is_open());
    }

    #[test]
    fn a_loopback_client_is_local() {
        let args = ZenohArgs::client_of("tcp/127.0.0.1:7447");
        let config = args.to_config().unwrap();
        assert_eq!(args.admit(&config).unwrap(), Exposure::Local);
        // A router's default listen endpoint is on every interface.
        let router = ZenohArgs {
            mode: Some(SessionMode::Router),
            no_multicast_scouting: true,
            ..ZenohArgs::default()
        };
        let plan = session_plan(&router.to_config().unwrap()).unwrap();
        assert_eq!(plan.mode, PlanMode::Router);
        assert!(classify(&plan).is_open(), "{plan:?}");
    }

    #[test]
    fn a_mutual_tls_client_is_secured() {
        let args = ZenohArgs {
            mode: Some(SessionMode::Client),
            connect: vec!["tls/ground.local:7447".into()],
            no_multicast_scouting: true,
            ..ZenohArgs::default()
        };
        let mut config = args.to_config().unwrap();
        for (k, v) in [
            ("transport/link/tls/root_ca_certificate", "\"/c/ca.pem\""),
            ("transport/link/tls/enable_mtls", "true"),
            ("transport/link/tls/connect_certificate", "\"/c/r.pem\""),
            ("transport/link/tls/connect_private_key", "\"/c/r.key\""),
        ] {
            config.insert_json5(k, v).unwrap();
        }
        assert_eq!(args.admit(&config).unwrap(), Exposure::Secured);
    }
}
