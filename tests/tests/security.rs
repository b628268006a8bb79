//! Mutual TLS and access control as `deploy/security/` sets them up, over
//! real sessions: certificates from `make-certs.sh`, the router's access
//! control from `make-acl.sh`, the client and router configs of
//! `deploy/zenoh/tls-*.json5` with the paths filled in, and the real
//! `flockmesh-coordinator` binary as the mission station.
//!
//! Needs openssl (the certificate script's only tool); without it the test
//! says so and returns.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::{AgentId, FleetName, Keys};
use flockmesh_tests::{
    command, describe, free_port, open_session, run, workspace_root, write_file, Recorder,
};
use zenoh::Wait;

const FLEET: &str = "lab";

fn script(name: &str, args: &[&str]) -> String {
    let out = Command::new(workspace_root().join("deploy/security").join(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        out.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A deploy TLS config with its certificate paths pointed at `certs` and
/// the party's own files (`robot.pem`/`ground.pem` in the template) named
/// `me`; the endpoint set to `endpoint`.
fn tls_config(
    dir: &Path,
    template: &str,
    certs: &Path,
    me: &str,
    endpoint: &str,
    name: &str,
) -> PathBuf {
    let text = std::fs::read_to_string(workspace_root().join("deploy/zenoh").join(template))
        .unwrap()
        .replace(
            "/etc/flockmesh/certs/ca.pem",
            &certs.join("ca.pem").display().to_string(),
        )
        .replace(
            "/etc/flockmesh/certs/robot.",
            &format!("{}/{me}.", certs.display()),
        )
        .replace(
            "/etc/flockmesh/certs/ground.",
            &format!("{}/{me}.", certs.display()),
        )
        .replace("tls/ground.local:7447", endpoint)
        .replace("tls/0.0.0.0:7447", endpoint);
    assert!(
        !text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .any(|l| l.contains("/etc/flockmesh")),
        "{template}: a path was not replaced"
    );
    write_file(dir, name, &text).unwrap()
}

fn args(config: &Path) -> ZenohArgs {
    ZenohArgs {
        config: Some(config.to_path_buf()),
        ..ZenohArgs::default()
    }
}

/// Opens a session in a thread, giving up after `timeout` (a refused TLS
/// handshake may make the client retry rather than fail).
fn try_open(config: &Path, timeout: Duration) -> Option<zenoh::Session> {
    let (tx, rx) = mpsc::channel();
    let a = args(config);
    std::thread::spawn(move || {
        let _ = tx.send(open_session(&a).ok());
    });
    rx.recv_timeout(timeout).ok().flatten()
}

#[test]
fn only_certified_parties_join_and_each_publishes_only_its_own_keys() {
    if Command::new("openssl").arg("version").output().is_err() {
        flockmesh_tests::skip(
            "only_certified_parties_join_and_each_publishes_only_its_own_keys",
            "needs openssl for deploy/security/make-certs.sh",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let certs = dir.path().join("certs");
    let rogue = dir.path().join("rogue");
    let c = certs.display().to_string();
    script(
        "make-certs.sh",
        &[&c, "localhost", "mission", "uav1", "uav2", "observer"],
    );
    let r = rogue.display().to_string();
    script("make-certs.sh", &[&r, "localhost", "uav1"]);
    let acl = write_file(
        dir.path(),
        "acl.json5",
        &script("make-acl.sh", &[FLEET, "uav1", "uav2"]),
    )
    .unwrap();

    let port = free_port().unwrap();
    let listen = format!("tls/127.0.0.1:{port}");
    let connect = format!("tls/localhost:{port}");
    let router_file = tls_config(
        dir.path(),
        "tls-router.json5",
        &certs,
        "ground",
        &listen,
        "router.json5",
    );
    let mut router_cfg = args(&router_file).to_config().unwrap();
    let acl_cfg = zenoh::Config::from_file(&acl).unwrap();
    router_cfg
        .insert_json5(
            "access_control",
            &acl_cfg.get_json("access_control").unwrap(),
        )
        .unwrap();
    let router = zenoh::open(router_cfg)
        .wait()
        .expect("the TLS router opens");

    let client = |me: &str, certs: &Path| {
        tls_config(
            dir.path(),
            "tls-client.json5",
            certs,
            me,
            &connect,
            &format!(
                "{me}-{}.json5",
                certs.file_name().unwrap().to_string_lossy()
            ),
        )
    };
    let observer_cfg = client("observer", &certs);
    let uav1_cfg = client("uav1", &certs);
    let mission_cfg = client("mission", &certs);
    let rogue_cfg = client("uav1", &rogue);

    // A certificate from another CA does not get in.
    assert!(
        try_open(&rogue_cfg, Duration::from_secs(8)).is_none(),
        "a session with a foreign CA's certificate joined"
    );

    let observer = try_open(&observer_cfg, Duration::from_secs(15)).expect("the observer joins");
    let keys = Keys::new(&FleetName::new(FLEET).unwrap());
    let seen = Recorder::new(&observer, &keys.fleet_wildcard()).unwrap();
    let uav1 = try_open(&uav1_cfg, Duration::from_secs(15)).expect("uav1 joins");
    std::thread::sleep(Duration::from_millis(500));

    let id = |s: &str| AgentId::new(s).unwrap();
    // uav1 tries what it may not, then what it may.
    for key in [
        keys.pose(&id("uav2")),
        keys.goal(),
        keys.estop(),
        keys.obstacles(),
    ] {
        uav1.put(key.as_str(), vec![1u8, 2, 3]).wait().unwrap();
    }
    // The same through the real binary: uav1's certificate as a mission
    // station.
    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.arg("--config").arg(&uav1_cfg).args([
        "--fleet", FLEET, "--sender", "uav1", "estop", "--reason", "rogue",
    ]);
    let out = run(cmd, Duration::from_secs(30)).unwrap();
    assert!(out.status.success(), "{}", describe(&out));
    uav1.put(keys.pose(&id("uav1")).as_str(), vec![9u8])
        .wait()
        .unwrap();

    // The mission station publishes a goal and an estop.
    for sub in [
        &["goal", "--position", "1,0,1"][..],
        &["estop", "--reason", "test"][..],
    ] {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        cmd.arg("--config")
            .arg(&mission_cfg)
            .args(["--fleet", FLEET])
            .args(sub);
        let out = run(cmd, Duration::from_secs(30)).unwrap();
        assert!(out.status.success(), "{}", describe(&out));
    }
    std::thread::sleep(Duration::from_secs(1));

    let got: Vec<(String, Vec<u8>)> = seen
        .snapshot()
        .into_iter()
        .map(|(_, k, b)| (k, b))
        .collect();
    let count = |key: &str| got.iter().filter(|(k, _)| k == key).count();
    assert_eq!(
        count(&keys.pose(&id("uav1"))),
        1,
        "uav1's own pose: {got:?}"
    );
    assert_eq!(
        count(&keys.pose(&id("uav2"))),
        0,
        "uav1 published uav2's pose: {got:?}"
    );
    assert_eq!(
        count(&keys.obstacles()),
        0,
        "uav1 published obstacles: {got:?}"
    );
    // Goal: only the mission station's (decodable); estop: only the
    // mission station's (reason "test").
    let goals: Vec<&Vec<u8>> = got
        .iter()
        .filter(|(k, _)| *k == keys.goal())
        .map(|(_, b)| b)
        .collect();
    assert_eq!(goals.len(), 1, "goals: {got:?}");
    assert!(flockmesh_schemas::decode::<flockmesh_schemas::Goal>(goals[0]).is_ok());
    let estops: Vec<flockmesh_schemas::Estop> = got
        .iter()
        .filter(|(k, _)| *k == keys.estop())
        .map(|(_, b)| flockmesh_schemas::decode(b).expect("only decodable estops arrive"))
        .collect();
    assert_eq!(estops.len(), 1, "estops: {estops:?}");
    assert_eq!(estops[0].reason, "test");

    drop(uav1);
    drop(observer);
    router.close().wait().unwrap();
}
