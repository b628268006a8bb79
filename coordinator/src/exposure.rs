//! How exposed a Zenoh session is, decided before it opens.
//!
//! A mesh that anyone on the network can join lets anyone estop, clear,
//! move the goal or drive a robot, so no Flockmesh binary opens such a
//! session by accident. Each session is one of three kinds:
//!
//! - **secured**: every link it can make or accept is TLS or QUIC with
//!   mutual authentication against the fleet CA (`root_ca_certificate`,
//!   `enable_mtls`, its own certificate and key), a peer or router only
//!   makes such links (`transport/link/protocols`), and a peer or router —
//!   which accepts links and so must decide what each party may do —
//!   carries access control with default deny;
//! - **local**: every endpoint is on a loopback address (or a Unix
//!   socket) and multicast scouting is off, so only this host can reach
//!   it: the simbridge's meshes and the tests;
//! - **open**: anything else, Zenoh's own defaults among them (TCP on
//!   every interface, multicast on). The binaries refuse an open session
//!   unless the user asks for lab mode (`--lab`), and then warn.
//!
//! This module is the decision only: [`SessionPlan`] holds what the
//! decision needs, read out of a Zenoh configuration by
//! [`crate::net`], and [`classify`] returns the kind with the reasons.

use std::fmt;
use std::net::IpAddr;

/// The session mode, as the plan needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanMode {
    /// A peer: accepts links and connects to the peers it discovers.
    Peer,
    /// A client: connects to a router (or a peer) only.
    Client,
    /// A router: accepts links and routes for others.
    Router,
}

/// The TLS settings that decide whether links are mutually authenticated
/// (`transport/link/tls/*`): which of them are set.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TlsPlan {
    /// A root CA (file or inline) that peers' certificates must chain to.
    pub root_ca: bool,
    /// `enable_mtls`: the other end must present a certificate too.
    pub mtls: bool,
    /// The certificate and key this session presents when it accepts.
    pub listen_identity: bool,
    /// The certificate and key this session presents when it connects.
    pub connect_identity: bool,
}

/// The access-control settings (`access_control/*`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AclPlan {
    /// `enabled`.
    pub enabled: bool,
    /// `default_permission` is `deny`.
    pub default_deny: bool,
}

/// What [`classify`] looks at, read from a Zenoh configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionPlan {
    /// The mode.
    pub mode: PlanMode,
    /// The endpoints it listens on (after Zenoh's mode defaults).
    pub listen: Vec<String>,
    /// The endpoints it connects to.
    pub connect: Vec<String>,
    /// Multicast scouting is on.
    pub multicast: bool,
    /// `transport/link/protocols`, when set: the only link protocols the
    /// session will make or accept.
    pub protocols: Option<Vec<String>>,
    /// TLS settings.
    pub tls: TlsPlan,
    /// Access control.
    pub acl: AclPlan,
}

/// The kind of a session (see the module documentation).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exposure {
    /// Mutually authenticated, authorised links only.
    Secured,
    /// Reachable from this host only.
    Local,
    /// Reachable from elsewhere without authentication.
    Open {
        /// Why another host can reach it (endpoints, scouting).
        reachable: Vec<String>,
        /// What it lacks to be secured.
        unsecured: Vec<String>,
    },
}

impl Exposure {
    /// A short name: `secured`, `local` or `open`.
    pub fn name(&self) -> &'static str {
        match self {
            Exposure::Secured => "secured",
            Exposure::Local => "local",
            Exposure::Open { .. } => "open",
        }
    }

    /// True for [`Exposure::Open`].
    pub fn is_open(&self) -> bool {
        matches!(self, Exposure::Open { .. })
    }
}

impl fmt::Display for Exposure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Exposure::Secured => {
                f.write_str("secured (mutual TLS against the fleet CA, access control)")
            }
            Exposure::Local => f.write_str("local (loopback only, no multicast scouting)"),
            Exposure::Open {
                reachable,
                unsecured,
            } => write!(
                f,
                "open: {}; not secured: {}",
                reachable.join("; "),
                unsecured.join("; ")
            ),
        }
    }
}

/// The protocols whose links carry certificates.
const SECURE_PROTOCOLS: [&str; 2] = ["tls", "quic"];

/// Link protocols that never leave the host.
const HOST_ONLY_PROTOCOLS: [&str; 2] = ["unixsock-stream", "unixpipe"];

/// The protocol of an endpoint (`tcp/127.0.0.1:7447` → `tcp`).
fn protocol(endpoint: &str) -> &str {
    endpoint.split('/').next().unwrap_or("")
}

/// True when `endpoint` can only be reached from this host: a loopback
/// address, `localhost`, or a Unix socket.
pub fn is_host_only(endpoint: &str) -> bool {
    let Some((proto, rest)) = endpoint.split_once('/') else {
        return false;
    };
    if HOST_ONLY_PROTOCOLS.contains(&proto) {
        return true;
    }
    // `address?metadata#config`: the address alone.
    let address = rest.split(['?', '#']).next().unwrap_or("");
    let host = match address.rsplit_once(':') {
        Some((host, port)) if port.chars().all(|c| c.is_ascii_digit()) => host,
        _ => address,
    };
    let host = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    if host.eq_ignore_ascii_case("localhost") {
        return true;
    }
    host.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Classifies a session before it opens.
pub fn classify(plan: &SessionPlan) -> Exposure {
    let unsecured = unsecured(plan);
    if unsecured.is_empty() {
        return Exposure::Secured;
    }
    let mut reachable: Vec<String> = endpoints(plan)
        .filter(|(_, ep)| !is_host_only(ep))
        .map(|(kind, ep)| format!("{kind} endpoint {ep} is not on a loopback address"))
        .collect();
    if plan.multicast {
        reachable.push("multicast scouting is on".into());
    }
    if reachable.is_empty() {
        Exposure::Local
    } else {
        Exposure::Open {
            reachable,
            unsecured,
        }
    }
}

fn endpoints(plan: &SessionPlan) -> impl Iterator<Item = (&'static str, &str)> {
    let listen = plan.listen.iter().map(|e| ("listen", e.as_str()));
    let connect = plan.connect.iter().map(|e| ("connect", e.as_str()));
    listen.chain(connect)
}

/// Why the session is not secured (empty when it is).
fn unsecured(plan: &SessionPlan) -> Vec<String> {
    let mut why = Vec::new();
    for (kind, ep) in endpoints(plan) {
        if !SECURE_PROTOCOLS.contains(&protocol(ep)) {
            why.push(format!("{kind} endpoint {ep} is neither tls nor quic"));
        }
    }
    let tls = &plan.tls;
    if !tls.root_ca {
        why.push("transport/link/tls/root_ca_certificate is not set".into());
    }
    if !tls.mtls {
        why.push("transport/link/tls/enable_mtls is not true".into());
    }
    if !plan.listen.is_empty() && !tls.listen_identity {
        why.push("transport/link/tls/listen_certificate and listen_private_key are not set".into());
    }
    // A peer connects to the peers it discovers, a client to its router.
    let connects = !plan.connect.is_empty() || plan.mode == PlanMode::Peer || plan.multicast;
    if connects && !tls.connect_identity {
        why.push(
            "transport/link/tls/connect_certificate and connect_private_key are not set".into(),
        );
    }
    // A peer or router also makes links to locators it is told about
    // (scouting, gossip): only secure protocols may be among them.
    if plan.mode != PlanMode::Client || plan.multicast {
        let only_secure = plan.protocols.as_ref().is_some_and(|p| {
            !p.is_empty() && p.iter().all(|x| SECURE_PROTOCOLS.contains(&x.as_str()))
        });
        if !only_secure {
            why.push(
                "transport/link/protocols does not restrict links to [\"tls\"] or [\"quic\"]"
                    .into(),
            );
        }
    }
    // A peer or router accepts links: without access control any
    // certified party could command the fleet.
    if plan.mode != PlanMode::Client && !(plan.acl.enabled && plan.acl.default_deny) {
        why.push(
            "access_control is not enabled with default_permission \"deny\" \
             (flockmesh-coordinator acl prints the fleet's)"
                .into(),
        );
    }
    why
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(mode: PlanMode, listen: &[&str], connect: &[&str], multicast: bool) -> SessionPlan {
        SessionPlan {
            mode,
            listen: listen.iter().map(|s| s.to_string()).collect(),
            connect: connect.iter().map(|s| s.to_string()).collect(),
            multicast,
            protocols: None,
            tls: TlsPlan::default(),
            acl: AclPlan::default(),
        }
    }

    fn full_tls() -> TlsPlan {
        TlsPlan {
            root_ca: true,
            mtls: true,
            listen_identity: true,
            connect_identity: true,
        }
    }

    #[test]
    fn loopback_endpoints_without_multicast_are_local() {
        let p = plan(
            PlanMode::Router,
            &["tcp/127.0.0.1:7447", "tcp/[::1]:7448"],
            &["tcp/localhost:7449", "unixsock-stream//tmp/z.sock"],
            false,
        );
        assert_eq!(classify(&p), Exposure::Local);
        let client = plan(PlanMode::Client, &[], &["tcp/127.0.0.5:1"], false);
        assert_eq!(classify(&client), Exposure::Local);
    }

    #[test]
    fn multicast_makes_loopback_open() {
        let p = plan(PlanMode::Peer, &["tcp/127.0.0.1:7447"], &[], true);
        let Exposure::Open { reachable, .. } = classify(&p) else {
            panic!("{:?}", classify(&p));
        };
        assert_eq!(reachable, ["multicast scouting is on"]);
    }

    #[test]
    fn zenohs_defaults_are_open_and_say_why() {
        // What a session with no file gets: tcp on every interface,
        // multicast on.
        let p = plan(PlanMode::Peer, &["tcp/[::]:0"], &[], true);
        let e = classify(&p);
        assert!(e.is_open());
        let text = e.to_string();
        assert!(text.contains("listen endpoint tcp/[::]:0"), "{text}");
        assert!(text.contains("multicast scouting is on"), "{text}");
        assert!(text.contains("neither tls nor quic"), "{text}");
    }

    #[test]
    fn a_plain_field_endpoint_is_open() {
        let p = plan(PlanMode::Client, &[], &["tcp/192.168.10.1:7447"], false);
        let Exposure::Open {
            reachable,
            unsecured,
        } = classify(&p)
        else {
            panic!("not open");
        };
        assert_eq!(
            reachable,
            ["connect endpoint tcp/192.168.10.1:7447 is not on a loopback address"]
        );
        assert!(
            unsecured[0].contains("tcp/192.168.10.1:7447"),
            "{unsecured:?}"
        );
    }

    #[test]
    fn a_tls_client_with_mtls_is_secured() {
        let mut p = plan(PlanMode::Client, &[], &["tls/ground.local:7447"], false);
        p.tls = full_tls();
        assert_eq!(classify(&p), Exposure::Secured);
        // Without its own certificate the router refuses it anyway, but
        // the session is not what the deploy files promise.
        p.tls.connect_identity = false;
        assert!(classify(&p).to_string().contains("connect_certificate"));
        // Without mTLS the router cannot tell who it is.
        p.tls = full_tls();
        p.tls.mtls = false;
        assert!(classify(&p).to_string().contains("enable_mtls"));
    }

    #[test]
    fn a_tls_router_needs_access_control_and_tls_only_links() {
        let mut p = plan(PlanMode::Router, &["tls/0.0.0.0:7447"], &[], false);
        p.tls = full_tls();
        let text = classify(&p).to_string();
        assert!(text.contains("access_control"), "{text}");
        assert!(text.contains("transport/link/protocols"), "{text}");
        p.protocols = Some(vec!["tls".into()]);
        p.acl = AclPlan {
            enabled: true,
            default_deny: false,
        };
        assert!(classify(&p).to_string().contains("default_permission"));
        p.acl.default_deny = true;
        assert_eq!(classify(&p), Exposure::Secured);
        // A tcp protocol among the allowed ones lets a discovered plain
        // locator in.
        p.protocols = Some(vec!["tls".into(), "tcp".into()]);
        assert!(classify(&p).is_open());
    }

    #[test]
    fn a_tls_peer_with_multicast_is_secured_when_complete() {
        let mut p = plan(PlanMode::Peer, &["tls/0.0.0.0:7447"], &[], true);
        p.tls = full_tls();
        p.protocols = Some(vec!["tls".into()]);
        p.acl = AclPlan {
            enabled: true,
            default_deny: true,
        };
        assert_eq!(classify(&p), Exposure::Secured);
        p.tls.connect_identity = false;
        let e = classify(&p);
        assert!(e.is_open(), "{e:?}");
        assert!(e.to_string().contains("connect_private_key"), "{e}");
    }

    #[test]
    fn tls_on_loopback_reports_secured_not_local() {
        let mut p = plan(PlanMode::Client, &[], &["tls/localhost:7447"], false);
        p.tls = full_tls();
        assert_eq!(classify(&p), Exposure::Secured);
        p.tls.root_ca = false;
        assert_eq!(classify(&p), Exposure::Local);
    }

    #[test]
    fn host_only_parses_endpoints() {
        for ep in [
            "tcp/127.0.0.1:7447",
            "tcp/127.1.2.3:1?prio=1",
            "udp/[::1]:7447#iface=lo",
            "tls/localhost:7447",
            "tcp/LOCALHOST:7447",
            "unixpipe/flockmesh",
        ] {
            assert!(is_host_only(ep), "{ep}");
        }
        for ep in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:0",
            "tcp/10.0.0.1:7447",
            "tls/ground.local:7447",
            "tcp/localhost.evil.example:7447",
            "tcp",
            "",
        ] {
            assert!(!is_host_only(ep), "{ep}");
        }
    }
}
