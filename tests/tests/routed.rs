//! The routed field setup: a ground station's Zenoh router joins two
//! subnets that have no IP route between them, and the fleet flies as one
//! across it, with the far subnet's radios limited to 1 Mbit/s (`tbf`).
//!
//! Hosts (network namespaces): `sim` (the simbridge, standing in for the
//! robots) and `a1` on subnet a; `b1` and `b2` on subnet b; `gnd`, the
//! ground station, on both, running `flockmesh-coordinator candidate` with
//! `deploy/zenoh/lab-routed-router.json5`. Every agent runs with
//! `deploy/zenoh/lab-routed-client.json5`, connected to the router's address
//! on its own subnet. These are the plain-TCP lab configs (every process
//! passes `--lab`): the test measures routing and bandwidth, and
//! `security.rs` checks the same topology's TLS configs.
//!
//! Needs root, iproute2 and tc; without them the test says so and returns
//! (CI installs iproute2 and runs as root).

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::netns::{unavailable, Hosts};
use flockmesh_tests::{
    bin, lattice_error, mesh_scenario, read_trajectory, wait_for_run_file, workspace_root,
    write_file, Process, MESH_D,
};

#[test]
fn a_ground_router_joins_two_subnets_into_one_fleet() {
    let name = "a_ground_router_joins_two_subnets_into_one_fleet";
    if let Some(why) = unavailable() {
        flockmesh_tests::skip(name, &why);
        return;
    }
    if Command::new("tc").arg("-V").output().is_err() {
        flockmesh_tests::skip(name, "needs tc (iproute2)");
        return;
    }
    let hosts = Hosts::routed(&["sim", "a1"], &["b1", "b2"], "gnd")
        .unwrap_or_else(|e| panic!("namespaces: {e}"));
    // No IP path from subnet a to subnet b: only the Zenoh router joins them.
    let route = hosts
        .command("a1", "ip")
        .args(["route", "get", &hosts.ip("b1")])
        .output()
        .unwrap();
    assert!(
        !route.status.success(),
        "a1 has a route to b1: {}",
        String::from_utf8_lossy(&route.stdout)
    );
    for h in ["b1", "b2"] {
        hosts
            .rate_limit(h, h, "1mbit")
            .unwrap_or_else(|e| panic!("tbf on {h}: {e}"));
    }

    let dir = tempfile::tempdir().unwrap();
    let scenario = write_file(
        dir.path(),
        "routed.toml",
        &mesh_scenario("routed", 3, 20.0, ""),
    )
    .unwrap();
    let root = workspace_root();
    // The plain routed configs: a lab mesh, so every process says --lab.
    let router_conf = root.join("deploy/zenoh/lab-routed-router.json5");
    let client_conf = root.join("deploy/zenoh/lab-routed-client.json5");
    let logs = dir.path().join("logs");
    let sim_ep = format!("tcp/{}:{}", hosts.ip("sim"), 7450);
    let run = dir.path().join("run");

    let mut cmd = hosts.command("sim", bin("flockmesh-simbridge").unwrap());
    cmd.arg("run")
        .arg(&scenario)
        .args(["--mode", "realtime", "--no-plots", "--agents", "external"])
        .args(["--listen", &sim_ep, "--lab", "--out"])
        .arg(&run);
    let mut sim = Process::spawn(cmd, &logs, "simbridge", None).unwrap();
    // The run writes its folder under a partial name until it is complete.
    let staged = wait_for_run_file(&run, "agents/uav3.toml", Duration::from_secs(20))
        .and_then(|file| Some(file.parent()?.parent()?.to_path_buf()))
        .unwrap_or_else(|| panic!("no agent files after 20 s\n{}", sim.logs()));

    // The ground station: the router of both subnets, linked to the
    // simbridge, and a (last-ranked) coordinator candidate.
    let mut cmd = hosts.command("gnd", bin("flockmesh-coordinator").unwrap());
    cmd.arg("--config")
        .arg(&router_conf)
        .args(["--connect", &sim_ep, "--lab", "--fleet", "default"])
        .args(["candidate", "--id", "zz-ground"]);
    let ground = Process::spawn(cmd, &logs, "ground", None).unwrap();

    let agent = bin("flockmesh-agent").unwrap();
    let placement = [
        ("uav1", "a1", hosts.ip("gnd")),
        ("uav2", "b1", hosts.router_ip_b()),
        ("uav3", "b2", hosts.router_ip_b()),
    ];
    let mut agents = Vec::new();
    for (id, host, router) in &placement {
        let mut cmd = hosts.command(host, &agent);
        cmd.arg("run")
            .arg(staged.join("agents").join(format!("{id}.toml")))
            .arg("--config")
            .arg(&client_conf)
            .args(["--connect", &format!("tcp/{router}:7447"), "--lab"]);
        agents.push(Process::spawn(cmd, &logs, id, None).unwrap());
    }
    let status = sim.wait(Duration::from_secs(120)).unwrap();
    assert!(
        status.success(),
        "{status}\n{}\n{}\n{}",
        sim.logs(),
        ground.logs(),
        agents
            .iter()
            .map(Process::logs)
            .collect::<Vec<_>>()
            .join("\n")
    );
    drop(agents);

    let ids = ["uav1", "uav2", "uav3"];
    let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
    let err = lattice_error(&rows, &ids, MESH_D).unwrap();
    let stats: Vec<String> = ["b1", "b2"]
        .iter()
        .map(|h| format!("{h}: {}", hosts.qdisc_stats(h, h).replace('\n', " ")))
        .collect();
    eprintln!("routed, two subnets, 1 Mbit/s on subnet b: lattice error {err:.4} m; {stats:?}");
    assert!(
        err < 0.05,
        "the fleet across the router is {err} m off the lattice"
    );
    // The far subnet's agents really sent through their limited links.
    for s in &stats {
        let sent: u64 = s
            .split_whitespace()
            .skip_while(|w| *w != "Sent")
            .nth(1)
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        assert!(sent > 100_000, "too little through the limit: {s}");
    }
}
