//! Test hosts: network namespaces joined by veth pairs to a bridge on this
//! host, for tests of what crosses a network (partitions, loss). Every
//! name is derived from the test process id, so parallel test binaries do
//! not collide, and everything is removed on drop.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// Runs a command; its stderr on failure.
pub fn sh(args: &[&str]) -> Result<(), String> {
    let out = Command::new(args[0])
        .args(&args[1..])
        .output()
        .map_err(|e| format!("{args:?}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Why network-namespace tests cannot run here, if they cannot (not
/// root, no iproute2).
pub fn unavailable() -> Option<String> {
    // The effective uid, from /proc (no unsafe, no extra crate feature).
    let euid = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .and_then(|l| l.split_whitespace().nth(2).map(str::to_owned))
        });
    if euid.as_deref() != Some("0") {
        return Some(format!(
            "needs root for network namespaces (effective uid {euid:?})"
        ));
    }
    if Command::new("ip").arg("-V").output().is_err() {
        return Some("needs iproute2 (`ip`)".into());
    }
    None
}

/// A bridge on this host and one namespace per extra host, each joined to
/// the bridge by a veth pair ([`Hosts::new`]), or two subnets joined only
/// by a router host ([`Hosts::routed`]); everything is removed on drop.
#[derive(Debug)]
pub struct Hosts {
    tag: String,
    subnet: u8,
    names: Vec<String>,
    /// Bridges and bridge-side veth ends to delete on drop.
    bridges: Vec<String>,
    outers: Vec<String>,
    /// Each host's address.
    addrs: std::collections::BTreeMap<String, String>,
}

impl Hosts {
    /// The bridge and one namespace per name (addresses .2, .3, ... in
    /// order; the bridge is .1).
    pub fn new(names: &[&str]) -> Result<Self, String> {
        let pid = std::process::id();
        let tag = format!("fm{}", pid % 10_000);
        let subnet = (pid % 200 + 20) as u8;
        let mut hosts = Hosts {
            tag: tag.clone(),
            subnet,
            names: names.iter().map(|n| n.to_string()).collect(),
            bridges: vec![format!("{tag}br")],
            outers: Vec::new(),
            addrs: Default::default(),
        };
        let br = hosts.bridge();
        sh(&["ip", "link", "add", &br, "type", "bridge"])?;
        sh(&[
            "ip",
            "addr",
            "add",
            &format!("10.77.{subnet}.1/24"),
            "dev",
            &br,
        ])?;
        sh(&["ip", "link", "set", &br, "up"])?;
        for (i, name) in names.iter().enumerate() {
            hosts.add_ns(name)?;
            hosts.attach(name, name, &br, &format!("10.77.{subnet}.{}", i + 2))?;
        }
        Ok(hosts)
    }

    /// Two subnets, each on its own bridge with no address on this host,
    /// joined only by `router`, a host with one link on each (`.1` on
    /// both); the hosts of `a` and `b` get `.2`, `.3`, ... of their subnet
    /// and no route to the other one. IP forwarding stays off on the
    /// router, so only a Zenoh router session running there joins them.
    pub fn routed(a: &[&str], b: &[&str], router: &str) -> Result<Self, String> {
        let pid = std::process::id();
        let tag = format!("fm{}", pid % 10_000);
        let subnet = (pid % 100 * 2 + 20) as u8;
        let (bra, brb) = (format!("{tag}bra"), format!("{tag}brb"));
        let mut names: Vec<String> = vec![router.to_string()];
        names.extend(a.iter().chain(b).map(|n| n.to_string()));
        let mut hosts = Hosts {
            tag: tag.clone(),
            subnet,
            names,
            bridges: vec![bra.clone(), brb.clone()],
            outers: Vec::new(),
            addrs: Default::default(),
        };
        for br in [&bra, &brb] {
            sh(&["ip", "link", "add", br, "type", "bridge"])?;
            sh(&["ip", "link", "set", br, "up"])?;
        }
        let sb = subnet + 1;
        hosts.add_ns(router)?;
        hosts.attach(
            router,
            &format!("{router}a"),
            &bra,
            &format!("10.77.{subnet}.1"),
        )?;
        hosts.attach(
            router,
            &format!("{router}b"),
            &brb,
            &format!("10.77.{sb}.1"),
        )?;
        let ns = hosts.ns(router);
        sh(&[
            "ip",
            "netns",
            "exec",
            &ns,
            "sysctl",
            "-qw",
            "net.ipv4.ip_forward=0",
        ])?;
        for (side, net) in [(a, subnet), (b, sb)] {
            let br = if net == subnet { &bra } else { &brb };
            for (i, name) in side.iter().enumerate() {
                hosts.add_ns(name)?;
                hosts.attach(name, name, br, &format!("10.77.{net}.{}", i + 2))?;
            }
        }
        // The first address given to the router is its subnet-a one.
        hosts
            .addrs
            .insert(router.to_string(), format!("10.77.{subnet}.1"));
        Ok(hosts)
    }

    fn add_ns(&self, name: &str) -> Result<(), String> {
        let ns = self.ns(name);
        sh(&["ip", "netns", "add", &ns])?;
        sh(&["ip", "-n", &ns, "link", "set", "lo", "up"])
    }

    /// A veth pair `link` from host `name` to bridge `br`, the host side
    /// with address `ip`/24.
    fn attach(&mut self, name: &str, link: &str, br: &str, ip: &str) -> Result<(), String> {
        let ns = self.ns(name);
        let (outer, inner) = self.veth(link);
        sh(&[
            "ip", "link", "add", &outer, "type", "veth", "peer", "name", &inner,
        ])?;
        self.outers.push(outer.clone());
        sh(&["ip", "link", "set", &inner, "netns", &ns])?;
        sh(&["ip", "link", "set", &outer, "master", br, "up"])?;
        let addr = format!("{ip}/24");
        sh(&["ip", "-n", &ns, "addr", "add", &addr, "dev", &inner])?;
        sh(&["ip", "-n", &ns, "link", "set", &inner, "up"])?;
        self.addrs
            .entry(name.to_string())
            .or_insert_with(|| ip.to_string());
        Ok(())
    }

    /// Host `name`'s address (a router's on subnet a).
    pub fn ip(&self, name: &str) -> String {
        self.addrs.get(name).cloned().unwrap_or_default()
    }

    /// The router's address on subnet b of [`Hosts::routed`].
    pub fn router_ip_b(&self) -> String {
        format!("10.77.{}.1", self.subnet + 1)
    }

    /// Limits what host `name` sends on `link` (its name for a plain host;
    /// `<router>a`/`<router>b` for the router's links) to `rate` (tc
    /// syntax, e.g. `1mbit`) with a token bucket (`tbf`): a slow radio.
    pub fn rate_limit(&self, name: &str, link: &str, rate: &str) -> Result<(), String> {
        let ns = self.ns(name);
        let (_, inner) = self.veth(link);
        sh(&[
            "ip", "netns", "exec", &ns, "tc", "qdisc", "add", "dev", &inner, "root", "tbf", "rate",
            rate, "burst", "32kbit", "latency", "400ms",
        ])
    }

    /// `tc -s qdisc` of host `name`'s `link` (bytes sent, drops, overlimits).
    pub fn qdisc_stats(&self, name: &str, link: &str) -> String {
        let (_, inner) = self.veth(link);
        Command::new("ip")
            .args([
                "netns",
                "exec",
                &self.ns(name),
                "tc",
                "-s",
                "qdisc",
                "show",
                "dev",
            ])
            .arg(&inner)
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default()
    }

    /// The bridge interface ([`Hosts::new`]).
    pub fn bridge(&self) -> String {
        format!("{}br", self.tag)
    }

    /// The namespace of host `name`.
    pub fn ns(&self, name: &str) -> String {
        format!("{}-{name}", self.tag)
    }

    /// (bridge side, host side) of `name`'s link.
    pub fn veth(&self, name: &str) -> (String, String) {
        (
            format!("{}{name}0", self.tag),
            format!("{}{name}1", self.tag),
        )
    }

    /// The bridge's (this host's) address.
    pub fn hub_ip(&self) -> String {
        format!("10.77.{}.1", self.subnet)
    }

    /// Cuts (`false`) or heals (`true`) `name`'s link to the bridge.
    pub fn link(&self, name: &str, up: bool) -> Result<(), String> {
        let (outer, _) = self.veth(name);
        sh(&["ip", "link", "set", &outer, if up { "up" } else { "down" }])
    }
}

impl Hosts {
    /// A command that runs `program` on host `name` (in its namespace).
    pub fn command(&self, name: &str, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns(name)]).arg(program);
        c
    }

    /// Drops `percent` % of the packets host `name` receives (nftables
    /// `numgen random` in its namespace): WiFi-like loss on a real link.
    pub fn receive_loss(&self, name: &str, percent: u32) -> Result<(), String> {
        let ns = self.ns(name);
        let percent = percent.to_string();
        let nft: [&[&str]; 3] = [
            &["add", "table", "inet", "fmloss"],
            &[
                "add",
                "chain",
                "inet",
                "fmloss",
                "in",
                "{ type filter hook input priority 0 ; }",
            ],
            &[
                "add", "rule", "inet", "fmloss", "in", "numgen", "random", "mod", "100", "<",
                &percent, "drop",
            ],
        ];
        for args in nft {
            let mut all = vec!["ip", "netns", "exec", ns.as_str(), "nft"];
            all.extend_from_slice(args);
            sh(&all)?;
        }
        Ok(())
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for outer in &self.outers {
            let _ = sh(&["ip", "link", "del", outer]);
        }
        for name in &self.names {
            let _ = sh(&["ip", "netns", "del", &self.ns(name)]);
        }
        for br in &self.bridges {
            let _ = sh(&["ip", "link", "del", br]);
        }
    }
}

/// Waits until `path` is a file, at most `timeout`.
pub fn wait_for_file(path: &Path, timeout: Duration) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if path.is_file() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}
