//! Agents on separate hosts (network namespaces on a bridge) with
//! WiFi-like loss on every host's receive path (nftables `numgen random`
//! drops): Zenoh's TCP links retransmit, so loss arrives as delay and
//! jitter, and the formation must still converge.
//!
//! Needs root, iproute2 and nftables; without them the test says so and
//! returns (CI installs both and runs as root).

use std::process::Command;
use std::time::Duration;

use flockmesh_tests::netns::{unavailable, Hosts};
use flockmesh_tests::{
    bin, lattice_error, launch_external, mesh_scenario, read_trajectory, write_file, Process,
    MESH_D,
};

#[test]
fn a_formation_converges_across_hosts_with_ten_percent_loss() {
    if let Some(why) = unavailable() {
        flockmesh_tests::skip(
            "a_formation_converges_across_hosts_with_ten_percent_loss",
            &why,
        );
        return;
    }
    if Command::new("nft").arg("--version").output().is_err() {
        flockmesh_tests::skip(
            "a_formation_converges_across_hosts_with_ten_percent_loss",
            "needs nftables (`nft`)",
        );
        return;
    }
    let ids = ["uav1", "uav2", "uav3"];
    let hosts = Hosts::new(&["a", "b", "c"]).unwrap_or_else(|e| panic!("namespaces: {e}"));
    for h in ["a", "b", "c"] {
        hosts
            .receive_loss(h, 10)
            .unwrap_or_else(|e| panic!("loss on {h}: {e}"));
    }
    let dir = tempfile::tempdir().unwrap();
    let scenario =
        write_file(dir.path(), "loss.toml", &mesh_scenario("loss", 3, 20.0, "")).unwrap();
    let port = flockmesh_tests::free_port().unwrap();
    let endpoint = format!("tcp/{}:{port}", hosts.hub_ip());
    let run = dir.path().join("run");
    let mut sim = launch_external(&scenario, &run, &endpoint, "uav3").unwrap();
    // The run writes its folder under a partial name until it is complete.
    let staged = flockmesh_tests::partial_run_dir(&run).expect("the run in progress");
    let agent = bin("flockmesh-agent").unwrap();
    let mut agents = Vec::new();
    for (id, host) in ids.iter().zip(["a", "b", "c"]) {
        let mut cmd = hosts.command(host, &agent);
        cmd.arg("run")
            .arg(staged.join("agents").join(format!("{id}.toml")))
            .args([
                "--mode",
                "client",
                "--connect",
                &endpoint,
                "--no-multicast-scouting",
                "--lease-ms",
                "1000",
                // Plain TCP between test hosts: a lab mesh.
                "--lab",
            ]);
        agents.push(Process::spawn(cmd, &dir.path().join("logs"), id, None).unwrap());
    }
    let status = sim.wait(Duration::from_secs(120)).unwrap();
    assert!(status.success(), "{status}\n{}", sim.logs());
    drop(agents);

    let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
    let err = lattice_error(&rows, &ids, MESH_D).unwrap();
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("timing.json")).unwrap()).unwrap();
    eprintln!(
        "multihost, 10 % receive loss on each of 3 hosts: lattice error {err:.4} m; loop jitter {}",
        timing["realtime"]["fleet"]
    );
    // The bare law ends 0.012–0.014 m off here; the filter must not add
    // to it (it once did: a state aged by a retransmission shoved the
    // lattice apart, 0.07–0.20 m).
    assert!(
        err < 0.05,
        "the formation is {err} m off the lattice with 10 % loss"
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    let closest = metrics["safety"]["closest_uav_pair"]["min_distance_m"]
        .as_f64()
        .unwrap_or_else(|| panic!("no closest pair in metrics.json: {metrics}"));
    assert!(closest >= 0.15, "two UAVs came {closest} m apart");
    // Every agent's telemetry reached the simbridge through the lossy links.
    for id in ids {
        assert!(
            timing["realtime"]["agents"][id]["samples"]
                .as_u64()
                .unwrap_or(0)
                > 200,
            "{id}: {timing}"
        );
    }
}
