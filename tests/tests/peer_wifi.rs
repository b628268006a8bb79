//! The field-WiFi case: robots as Zenoh peers that find each other by
//! multicast scouting on a named interface, with no endpoint configured
//! between them — here across network-namespace hosts on a bridge, with the
//! deploy config `deploy/zenoh/peer-wifi.json5` (the interface name set to
//! each host's link).
//!
//! Host `a` runs uav1's agent (peer) and, as its robot, the Crazyflie
//! bridge's stand-in connected to it over the host's loopback. Host `b`
//! asks `flockmesh-agent near` (also a peer, same config) who is around:
//! the answer can only come over multicast discovery.
//!
//! Needs root, iproute2 and python3 with `zenoh`; without them the test
//! says so and returns.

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
    let python = Command::new("python3")
        .args(["-c", "import zenoh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !python {
        flockmesh_tests::skip(
            "peers_find_each_other_by_multicast_across_hosts",
            "python3 has no zenoh module (the robot stand-in); pip install eclipse-zenoh",
        );
        return;
    }
    let hosts = Hosts::new(&["a", "b"]).unwrap_or_else(|e| panic!("namespaces: {e}"));
    let dir = tempfile::tempdir().unwrap();
    let template =
        std::fs::read_to_string(workspace_root().join("deploy/zenoh/peer-wifi.json5")).unwrap();
    assert!(template.contains("interface: \"wlan0\""));
    let config_for = |host: &str| {
        let iface = hosts.veth(host).1;
        write_file(
            dir.path(),
            &format!("peer-{host}.json5"),
            &template.replace("interface: \"wlan0\"", &format!("interface: \"{iface}\"")),
        )
        .unwrap()
    };
    let (cfg_a, cfg_b) = (config_for("a"), config_for("b"));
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
    let agent_file = std::fs::read_to_string(workspace_root().join("deploy/agents/uav.toml"))
        .unwrap()
        .replace("fleet = \"lab\"", "fleet = \"wifi\"");
    let agent_file = write_file(dir.path(), "uav1.toml", &agent_file).unwrap();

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
            "wifi",
            "--connect",
            "tcp/127.0.0.1:7447",
            "--sim",
        ])
        .args(["--start", "0.5,0.5,1", "--seconds", "30"]);
    let robot = Process::spawn(robot, dir.path(), "robot", None).unwrap();
    std::thread::sleep(Duration::from_secs(3));

    // From host b, with nothing but multicast to go on.
    let mut found = None;
    for _ in 0..5 {
        let mut near = hosts.command("b", &agent_bin);
        near.args([
            "near",
            "--at",
            "0,0,1",
            "--range",
            "3",
            "--fleet",
            "wifi",
            "--json",
            "--timeout-s",
            "2",
        ])
        .arg("--config")
        .arg(&cfg_b);
        let out = run(near, Duration::from_secs(30)).unwrap();
        assert!(out.status.success(), "{}", describe(&out));
        let list: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{e}: {}", describe(&out)));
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
    drop(robot);
    drop(agent);
}
