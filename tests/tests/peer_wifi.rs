//! The field-WiFi case: robots as Zenoh peers that find each other by
//! multicast scouting on a named interface, with no endpoint configured
//! between them, and talk only over mutual TLS under the fleet's access
//! control — here across network-namespace hosts on a bridge, with the
//! deploy config `deploy/zenoh/peer-wifi.json5` (the interface name set to
//! each host's link, the certificates from `deploy/security/make-certs.sh`).
//!
//! Host `a` runs uav1's agent (peer, uav1's certificate) and, as its robot,
//! the Crazyflie bridge's stand-in connected to it over the host's loopback
//! with the bridge's own certificate (`uav1.bridge`, the only one the
//! access control lets publish uav1's state). Host `b` asks `flockmesh-agent
//! near` (also a peer, same config, an observer's certificate) who is
//! around: the answer can only come over multicast discovery and a TLS
//! link. Then a stranger on host b, with the plain lab config in lab mode,
//! asks the same and hears nobody.
//!
//! Needs root, iproute2, openssl and python3 with `zenoh`; without them the
//! test says so and returns.

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::netns::{unavailable, Hosts};
use flockmesh_tests::{bin, describe, run, workspace_root, write_file, Process};

#[test]
fn peers_find_each_other_by_multicast_across_hosts() {
    if let Some(why) = unavailable() {
        flockmesh_tests::skip("peers_find_each_other_by_multicast_across_hosts", &why);
        return;
    }
    let test = "peers_find_each_other_by_multicast_across_hosts";
    if flockmesh_tests::python_zenoh_missing(test) || flockmesh_tests::openssl_missing(test) {
        return;
    }
    let hosts = Hosts::new(&["a", "b"]).unwrap_or_else(|e| panic!("namespaces: {e}"));
    let dir = tempfile::tempdir().unwrap();
    let certs = dir.path().join("certs");
    let made = Command::new(workspace_root().join("deploy/security/make-certs.sh"))
        .arg(&certs)
        .args(["localhost", "uav1", "observer"])
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", describe(&made));
    let c = |name: &str| certs.join(name).display().to_string();
    let config_for = |file: &str, host: &str, me: &str| {
        let template =
            std::fs::read_to_string(workspace_root().join("deploy/zenoh").join(file)).unwrap();
        assert!(template.contains("interface: \"wlan0\""), "{file}");
        let iface = hosts.veth(host).1;
        let text = template
            .replace("interface: \"wlan0\"", &format!("interface: \"{iface}\""))
            .replace("/etc/flockmesh/certs/ca.pem", &c("ca.pem"))
            .replace("/etc/flockmesh/certs/robot.", &c(&format!("{me}.")));
        write_file(dir.path(), &format!("{file}-{host}-{me}.json5"), &text).unwrap()
    };
    let cfg_a = config_for("peer-wifi.json5", "a", "uav1");
    let cfg_b = config_for("peer-wifi.json5", "b", "observer");
    let stranger_b = config_for("lab-peer-wifi.json5", "b", "none");
    // Multicast needs a route on the host's link.
    for h in ["a", "b"] {
        let ns = hosts.ns(h);
        let iface = hosts.veth(h).1;
        flockmesh_tests::netns::sh(&[
            "ip",
            "-n",
            &ns,
            "route",
            "add",
            "224.0.0.0/4",
            "dev",
            &iface,
        ])
        .unwrap_or_else(|e| panic!("multicast route on {h}: {e}"));
    }
    // The shipped access control is the example fleet's (`lab`, uav1, ...).
    let agent_file = workspace_root().join("deploy/agents/uav.toml");
    assert!(std::fs::read_to_string(&agent_file)
        .unwrap()
        .contains("fleet = \"lab\""));

    let agent_bin = bin("flockmesh-agent").unwrap();
    let mut agent = hosts.command("a", &agent_bin);
    agent
        .arg("run")
        .arg(&agent_file)
        .arg("--config")
        .arg(&cfg_a);
    let agent = Process::spawn(agent, dir.path(), "agent", None).unwrap();
    let mut robot = hosts.command("a", "python3");
    robot
        .arg(workspace_root().join("clients/python/crazyflie_bridge.py"))
        .args([
            "--id",
            "uav1",
            "--fleet",
            "lab",
            "--connect",
            "tls/127.0.0.1:7447",
            "--sim",
        ])
        .args(["--tls-ca", &c("ca.pem")])
        .args(["--tls-cert", &c("uav1.bridge.pem")])
        .args(["--tls-key", &c("uav1.bridge.key")])
        .args(["--start", "0.5,0.5,1", "--seconds", "30"]);
    let robot = Process::spawn(robot, dir.path(), "robot", None).unwrap();
    std::thread::sleep(Duration::from_secs(3));

    // From host b, with nothing but multicast to go on.
    let near = |config: &std::path::Path, extra: &[&str]| -> serde_json::Value {
        let mut near = hosts.command("b", &agent_bin);
        near.args([
            "near",
            "--at",
            "0,0,1",
            "--range",
            "3",
            "--fleet",
            "lab",
            "--json",
            "--timeout-s",
            "2",
        ])
        .arg("--config")
        .arg(config)
        .args(extra);
        let out = run(near, Duration::from_secs(30)).unwrap();
        assert!(out.status.success(), "{}", describe(&out));
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&out)))
    };
    // Ends as soon as host b hears the agent; the bound only stops a run
    // where multicast never works (a loaded machine can take a while to
    // scout and connect the two peers).
    let mut found = None;
    for _ in 0..20 {
        let list = near(&cfg_b, &[]);
        if list.as_array().is_some_and(|a| !a.is_empty()) {
            found = Some(list);
            break;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    let list =
        found.unwrap_or_else(|| panic!("host b found nobody\n{}\n{}", agent.logs(), robot.logs()));
    let text = list.to_string();
    assert!(text.contains("uav1"), "{text}");
    // A stranger on the same WiFi without the fleet's certificates hears
    // nobody, though multicast tells it where the agent is.
    let heard = near(&stranger_b, &["--lab"]);
    assert_eq!(heard, serde_json::json!([]), "a plain peer was answered");
    drop(robot);
    drop(agent);
}
