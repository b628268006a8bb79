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
/// the bridge by a veth pair; everything is removed on drop.
#[derive(Debug)]
pub struct Hosts {
    tag: String,
    subnet: u8,
    names: Vec<String>,
}

impl Hosts {
    /// The bridge and one namespace per name (addresses .2, .3, ... in
    /// order; the bridge is .1).
    pub fn new(names: &[&str]) -> Result<Self, String> {
        let pid = std::process::id();
        let tag = format!("fm{}", pid % 10_000);
        let subnet = (pid % 200 + 20) as u8;
        let hosts = Hosts {
            tag: tag.clone(),
            subnet,
            names: names.iter().map(|n| n.to_string()).collect(),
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
            let ns = hosts.ns(name);
            let (outer, inner) = hosts.veth(name);
            sh(&["ip", "netns", "add", &ns])?;
            sh(&[
                "ip", "link", "add", &outer, "type", "veth", "peer", "name", &inner,
            ])?;
            sh(&["ip", "link", "set", &inner, "netns", &ns])?;
            sh(&["ip", "link", "set", &outer, "master", &br, "up"])?;
            let addr = format!("10.77.{subnet}.{}/24", i + 2);
            sh(&["ip", "-n", &ns, "addr", "add", &addr, "dev", &inner])?;
            sh(&["ip", "-n", &ns, "link", "set", &inner, "up"])?;
            sh(&["ip", "-n", &ns, "link", "set", "lo", "up"])?;
        }
        Ok(hosts)
    }

    /// The bridge interface.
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
        for name in &self.names {
            let _ = sh(&["ip", "link", "del", &self.veth(name).0]);
            let _ = sh(&["ip", "netns", "del", &self.ns(name)]);
        }
        let _ = sh(&["ip", "link", "del", &self.bridge()]);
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
