//! Mutual TLS and access control as `deploy/` ships them, over real
//! sessions: certificates from `deploy/security/make-certs.sh`, the router
//! config `deploy/zenoh/tls-router.json5` with the access control it ships
//! (the example fleet `lab`: UGVs ugv1, ugv2, UAVs uav1, uav2, ground
//! candidate zz-ground), the client config `tls-client.json5` with each
//! party's certificate, and the real `flockmesh-coordinator` binary as the
//! mission station and as election candidates.
//!
//! Every refusal is checked against an allowed message of the same kind
//! that does arrive in the same test (so a broken setup that delivers
//! nothing cannot pass), and every "did not arrive" is decided after a
//! later message on the same link did arrive: what the router let through
//! would have come first.
//!
//! Needs openssl (the certificate script's only tool); without it the test
//! says so and returns.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;

use flockmesh_coordinator::net::ZenohArgs;
use flockmesh_schemas::{decode, AgentId, Assignment, Estop, FleetName, Goal, Keys, Obstacles};
use flockmesh_tests::{
    command, describe, free_port, open_session, openssl_missing, run, wait_until, workspace_root,
    write_file, Process, Recorder,
};
use zenoh::sample::SampleKind;
use zenoh::Wait;

const FLEET: &str = "lab";
const WAIT: Duration = Duration::from_secs(20);

fn make_certs(out: &Path, names: &[&str]) {
    let o = out.display().to_string();
    let mut args = vec![o.as_str(), "localhost"];
    args.extend(names);
    let res = Command::new(workspace_root().join("deploy/security/make-certs.sh"))
        .args(&args)
        .output()
        .expect("make-certs.sh runs");
    assert!(
        res.status.success(),
        "make-certs.sh {args:?}: {}",
        String::from_utf8_lossy(&res.stderr)
    );
}

/// A deploy TLS config with its certificate paths pointed at `certs` and
/// the party's own files (`robot.*`/`ground.*` in the template) named
/// `me`; the endpoint set to `endpoint`. Lines listed in `drop` (by a
/// substring) are left out.
fn tls_config(
    dir: &Path,
    template: &str,
    certs: &Path,
    me: &str,
    endpoint: &str,
    drop: &[&str],
) -> PathBuf {
    let text = std::fs::read_to_string(workspace_root().join("deploy/zenoh").join(template))
        .unwrap()
        .lines()
        .filter(|l| !drop.iter().any(|d| l.contains(d)))
        .collect::<Vec<_>>()
        .join("\n")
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
    let tag = certs.file_name().unwrap().to_string_lossy();
    let name = format!("{me}-{tag}-{}.json5", drop.len());
    write_file(dir, &name, &text).unwrap()
}

fn args(config: &Path) -> ZenohArgs {
    ZenohArgs {
        config: Some(config.to_path_buf()),
        ..ZenohArgs::default()
    }
}

/// Opens a session in a thread, giving up after `timeout` (a refused TLS
/// handshake makes the client retry rather than fail).
fn try_open(config: &Path, timeout: Duration) -> Option<zenoh::Session> {
    let (tx, rx) = mpsc::channel();
    let a = args(config);
    std::thread::spawn(move || {
        let _ = tx.send(open_session(&a).ok());
    });
    rx.recv_timeout(timeout).ok().flatten()
}

/// The shipped TLS router with the fleet's certificates, and client
/// configs for each party.
struct Fleet {
    dir: tempfile::TempDir,
    certs: PathBuf,
    connect: String,
    keys: Keys,
    router: Option<zenoh::Session>,
}

impl Fleet {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let certs = dir.path().join("certs");
        make_certs(&certs, &["mission", "uav1", "uav2", "ugv1", "observer"]);
        let port = free_port().unwrap();
        let router_file = tls_config(
            dir.path(),
            "tls-router.json5",
            &certs,
            "ground",
            &format!("tls/127.0.0.1:{port}"),
            &[],
        );
        let router_args = args(&router_file);
        let router_cfg = router_args.to_config().unwrap();
        let exposure = router_args.admit(&router_cfg).unwrap();
        assert!(
            exposure == flockmesh_coordinator::exposure::Exposure::Secured,
            "the shipped router config is {exposure}"
        );
        let router = zenoh::open(router_cfg)
            .wait()
            .expect("the TLS router opens");
        Fleet {
            dir,
            certs,
            connect: format!("tls/localhost:{port}"),
            keys: Keys::new(&FleetName::new(FLEET).unwrap()),
            router: Some(router),
        }
    }

    /// The client config of the party whose certificate is `me`.
    fn config(&self, me: &str) -> PathBuf {
        tls_config(
            self.dir.path(),
            "tls-client.json5",
            &self.certs,
            me,
            &self.connect,
            &[],
        )
    }

    fn join(&self, me: &str) -> zenoh::Session {
        try_open(&self.config(me), WAIT).unwrap_or_else(|| panic!("{me} could not join"))
    }

    /// `flockmesh-coordinator` as the party `me`, to completion.
    fn coordinator(&self, me: &str, sub: &[&str]) {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        cmd.arg("--config")
            .arg(self.config(me))
            .args(["--fleet", FLEET, "--sender", me])
            .args(sub);
        let out = run(cmd, Duration::from_secs(30)).unwrap();
        assert!(out.status.success(), "{me} {sub:?}: {}", describe(&out));
    }

    /// `flockmesh-coordinator status --json` as the observer.
    fn status(&self) -> serde_json::Value {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        cmd.arg("--config")
            .arg(self.config("observer"))
            .args(["--fleet", FLEET, "status", "--json"]);
        let out = run(cmd, Duration::from_secs(30)).unwrap();
        assert!(out.status.success(), "{}", describe(&out));
        serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", describe(&out)))
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        if let Some(r) = self.router.take() {
            let _ = r.close().wait();
        }
    }
}

fn id(s: &str) -> AgentId {
    AgentId::new(s).unwrap()
}

/// The payloads received on `key` so far.
fn payloads(rec: &Recorder, key: &str) -> Vec<Vec<u8>> {
    rec.snapshot()
        .into_iter()
        .filter(|(_, k, _)| k == key)
        .map(|(_, _, b)| b)
        .collect()
}

/// Waits until `payload` has arrived on `key`.
fn arrives(rec: &Recorder, key: &str, payload: &[u8]) {
    wait_until(WAIT, &format!("{key} = {payload:?}"), || {
        payloads(rec, key)
            .iter()
            .any(|b| b == payload)
            .then_some(())
    })
    .unwrap_or_else(|e| panic!("{e:#}; got {:?}", rec.snapshot()));
}

fn put(session: &zenoh::Session, key: &str, payload: &[u8]) {
    session.put(key, payload.to_vec()).wait().unwrap();
}

/// Liveliness tokens seen (with history) on a key expression.
struct Tokens {
    seen: Arc<Mutex<Vec<String>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Tokens {
    fn new(session: &zenoh::Session, key_expr: &str) -> Self {
        let seen: Arc<Mutex<Vec<String>>> = Arc::default();
        let sink = seen.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(key_expr.to_string())
            .history(true)
            .callback(move |s| {
                if s.kind() == SampleKind::Put {
                    sink.lock().unwrap().push(s.key_expr().as_str().to_owned());
                }
            })
            .wait()
            .unwrap();
        Tokens { seen, _sub: sub }
    }

    fn has(&self, key: &str) -> bool {
        self.seen.lock().unwrap().iter().any(|k| k == key)
    }

    fn wait_for(&self, key: &str) {
        wait_until(WAIT, key, || self.has(key).then_some(()))
            .unwrap_or_else(|e| panic!("{e:#}; seen {:?}", self.seen.lock().unwrap()));
    }
}

#[test]
fn strangers_cannot_join_the_fleet() {
    if openssl_missing("strangers_cannot_join_the_fleet") {
        return;
    }
    let fleet = Fleet::new();
    // A certificate of another CA, even with the mission station's name.
    let rogue = fleet.dir.path().join("rogue");
    make_certs(&rogue, &["mission"]);
    let foreign = tls_config(
        fleet.dir.path(),
        "tls-client.json5",
        &rogue,
        "mission",
        &fleet.connect,
        &[],
    );
    // No certificate at all (the fleet's CA to trust the router).
    let anonymous = tls_config(
        fleet.dir.path(),
        "tls-client.json5",
        &fleet.certs,
        "observer",
        &fleet.connect,
        &["connect_certificate", "connect_private_key"],
    );
    // The same template with the fleet's certificate does join (checked
    // first, so a router that lets nobody in cannot pass).
    let observer = fleet.join("observer");
    let k = &fleet.keys;
    let rec = Recorder::new(&observer, &k.fleet_wildcard()).unwrap();
    let candidates = Tokens::new(&observer, &k.all_candidates());
    let mut strangers = Vec::new();
    for (what, file) in [("a foreign CA's", &foreign), ("no", &anonymous)] {
        // Zenoh keeps retrying a refused handshake, so the open does not
        // return; should it ever return, the session must still get
        // nothing through.
        let Some(s) = try_open(file, Duration::from_secs(5)) else {
            continue;
        };
        eprintln!("a session with {what} certificate opened; checking it is powerless");
        for key in [
            k.estop(),
            k.goal(),
            k.obstacles(),
            k.assignment(),
            k.pose(&id("uav1")),
            k.robot_state(&id("uav1")),
            k.robot_cmd(&id("uav1")),
        ] {
            put(&s, &key, b"stranger");
        }
        let token = s
            .liveliness()
            .declare_token(k.candidate(&id("ugv1")))
            .wait()
            .ok();
        strangers.push((token, s));
    }
    // The mission station, with the fleet's certificate, gets through (the
    // barrier: anything the strangers got in would be here by now).
    fleet.coordinator("mission", &["estop", "--reason", "drill"]);
    let key = k.estop();
    wait_until(WAIT, "the mission station's estop", || {
        (!payloads(&rec, &key).is_empty()).then_some(())
    })
    .unwrap();
    for (_, key, bytes) in rec.snapshot() {
        assert_ne!(bytes, b"stranger", "a stranger published {key}");
    }
    assert!(!candidates.has(&k.candidate(&id("ugv1"))));
    drop((strangers, observer));
}

#[test]
fn each_party_publishes_only_what_its_role_allows() {
    if openssl_missing("each_party_publishes_only_what_its_role_allows") {
        return;
    }
    let fleet = Fleet::new();
    let k = &fleet.keys;
    let observer = fleet.join("observer");
    let rec = Recorder::new(&observer, &k.fleet_wildcard()).unwrap();

    // A certified UAV's agent: what it may not, then what it may (the
    // last put is the barrier: the router forwards a link in order).
    let uav1 = fleet.join("uav1");
    let denied_to_uav1 = [
        k.estop(),
        k.goal(),
        k.obstacles(),
        k.assignment(),
        k.pose(&id("uav2")),
        k.robot_state(&id("uav1")),
        k.robot_cmd(&id("uav2")),
        k.telemetry(&id("uav2")),
        k.sim_clock(),
    ];
    for key in &denied_to_uav1 {
        put(&uav1, key, b"uav1-denied");
    }
    let sharded = k.cell_pose(flockmesh_schemas::Cell { x: -2, y: 3 }, &id("uav1"));
    let allowed_to_uav1 = [
        k.telemetry(&id("uav1")),
        k.robot_cmd(&id("uav1")),
        sharded.clone(),
        k.pose(&id("uav1")),
    ];
    for key in &allowed_to_uav1 {
        put(&uav1, key, b"uav1-own");
    }
    for key in &allowed_to_uav1 {
        arrives(&rec, key, b"uav1-own");
    }
    // The same through the real binary: uav1's certificate as a mission
    // station (the commands exit 0: Zenoh drops denied samples silently).
    fleet.coordinator("uav1", &["estop", "--reason", "rogue"]);
    fleet.coordinator("uav1", &["clear"]);
    fleet.coordinator("uav1", &["goal", "--position", "5,5,1"]);

    // Its bridge publishes its state, and nothing else.
    let bridge = fleet.join("uav1.bridge");
    for key in [
        k.robot_state(&id("uav2")),
        k.pose(&id("uav1")),
        k.robot_cmd(&id("uav1")),
        k.estop(),
    ] {
        put(&bridge, &key, b"bridge-denied");
    }
    put(&bridge, &k.robot_state(&id("uav1")), b"bridge-state");
    arrives(&rec, &k.robot_state(&id("uav1")), b"bridge-state");

    // A UGV may publish an assignment; the mission station its commands.
    let ugv1 = fleet.join("ugv1");
    put(&ugv1, &k.goal(), b"ugv1-denied");
    put(&ugv1, &k.assignment(), b"ugv1-assignment");
    arrives(&rec, &k.assignment(), b"ugv1-assignment");
    fleet.coordinator("mission", &["goal", "--position", "1,0,1"]);
    fleet.coordinator("mission", &["estop", "--reason", "test"]);
    fleet.coordinator("mission", &["clear"]);
    fleet.coordinator(
        "mission",
        &[
            "obstacles",
            "add-sphere",
            "--id",
            "rock",
            "--centre",
            "2,0,1",
            "--radius",
            "0.3",
        ],
    );
    wait_until(WAIT, "the mission station's obstacles", || {
        (!payloads(&rec, &k.obstacles()).is_empty()).then_some(())
    })
    .unwrap();

    let got = rec.snapshot();
    for (_, key, bytes) in &got {
        assert_ne!(bytes, b"uav1-denied", "uav1 published {key}");
        assert_ne!(bytes, b"bridge-denied", "uav1's bridge published {key}");
        assert_ne!(bytes, b"ugv1-denied", "ugv1 published {key}");
    }
    // What arrived on the mission keys is the mission station's, decoded.
    let estops: Vec<Estop> = payloads(&rec, &k.estop())
        .iter()
        .map(|b| decode(b).expect("only the mission station's estops arrive"))
        .collect();
    assert_eq!(
        estops
            .iter()
            .map(|e| (e.header.sender.as_str(), e.engaged, e.reason.as_str()))
            .collect::<Vec<_>>(),
        [("mission", true, "test"), ("mission", false, "")],
        "estop and clear: {estops:?}"
    );
    let goals: Vec<Goal> = payloads(&rec, &k.goal())
        .iter()
        .map(|b| decode(b).expect("only the mission station's goals arrive"))
        .collect();
    assert_eq!(goals.len(), 1, "{goals:?}");
    assert_eq!(goals[0].header.sender.as_str(), "mission");
    let obstacles: Vec<Obstacles> = payloads(&rec, &k.obstacles())
        .iter()
        .map(|b| decode(b).expect("only the mission station's obstacles arrive"))
        .collect();
    assert_eq!(obstacles.len(), 1, "{obstacles:?}");
    drop((uav1, bridge, ugv1, observer));
}

#[test]
fn only_ugvs_and_the_ground_station_stand_for_election() {
    if openssl_missing("only_ugvs_and_the_ground_station_stand_for_election") {
        return;
    }
    let fleet = Fleet::new();
    let k = &fleet.keys;
    let observer = fleet.join("observer");
    let candidates = Tokens::new(&observer, &k.all_candidates());
    let alive = Tokens::new(&observer, &k.all_alive());
    let assignments = Recorder::new(&observer, &k.assignment()).unwrap();

    // A UAV's agent declares a candidate token and another robot's alive
    // token (both refused), then its own alive token (allowed: the
    // barrier).
    let uav1 = fleet.join("uav1");
    let lv = uav1.liveliness();
    let _c = lv.declare_token(k.candidate(&id("uav1"))).wait().unwrap();
    let _o = lv.declare_token(k.alive(&id("uav2"))).wait().unwrap();
    let _a = lv.declare_token(k.alive(&id("uav1"))).wait().unwrap();
    alive.wait_for(&k.alive(&id("uav1")));
    // The ground station's certificate may stand under its candidate id.
    let ground = fleet.join("ground");
    let _g = ground
        .liveliness()
        .declare_token(k.candidate(&id("zz-ground")))
        .wait()
        .unwrap();
    candidates.wait_for(&k.candidate(&id("zz-ground")));
    assert!(
        !candidates.has(&k.candidate(&id("uav1"))),
        "uav1's candidate token reached the fleet"
    );
    assert!(
        !alive.has(&k.alive(&id("uav2"))),
        "uav1 declared uav2 alive"
    );

    // The real binary: a UGV stands and leads; a UAV that runs the
    // candidate believes it leads (it ranks first) and publishes, but nobody
    // sees it.
    let mut ugv = command("flockmesh-coordinator").unwrap();
    ugv.arg("--config").arg(fleet.config("ugv1")).args([
        "--fleet",
        FLEET,
        "candidate",
        "--id",
        "ugv1",
        "--period-s",
        "0.5",
    ]);
    let ugv = Process::spawn(ugv, fleet.dir.path(), "ugv1-candidate", None).unwrap();
    candidates.wait_for(&k.candidate(&id("ugv1")));
    let mut uav = command("flockmesh-coordinator").unwrap();
    uav.arg("--config").arg(fleet.config("uav1")).args([
        "--fleet",
        FLEET,
        "candidate",
        "--id",
        "uav1",
        "--period-s",
        "0.5",
    ]);
    let uav = Process::spawn(uav, fleet.dir.path(), "uav1-candidate", None).unwrap();
    wait_until(WAIT, "the UAV candidate to think itself elected", || {
        let err = std::fs::read_to_string(&uav.stderr).unwrap_or_default();
        err.contains("candidate uav1: elected").then_some(())
    })
    .unwrap_or_else(|e| panic!("{e:#}\n{}", uav.logs()));

    let status = fleet.status();
    let listed: Vec<&str> = status["candidates"]
        .as_array()
        .unwrap_or_else(|| panic!("{status}"))
        .iter()
        .filter_map(|c| c.as_str())
        .collect();
    assert!(listed.contains(&"ugv1"), "{status}");
    assert!(listed.contains(&"zz-ground"), "{status}");
    assert!(!listed.contains(&"uav1"), "status lists the UAV: {status}");
    assert_eq!(status["assignment"]["leader"], "ugv1", "{status}");
    assert!(!candidates.has(&k.candidate(&id("uav1"))));
    // The UGV's assignments arrive; none of the UAV's.
    let leaders: Vec<String> = assignments
        .snapshot()
        .iter()
        .filter_map(|(_, _, b)| decode::<Assignment>(b).ok())
        .map(|a| a.leader.as_str().to_owned())
        .collect();
    assert!(leaders.iter().any(|l| l == "ugv1"), "{leaders:?}");
    assert!(
        leaders.iter().all(|l| l != "uav1"),
        "the UAV's assignment reached the fleet: {leaders:?}"
    );
    drop((uav, ugv, uav1, ground, observer));
}

/// The Crazyflie bridge's stand-in over mutual TLS with the robot's bridge
/// certificate: its state reaches the fleet; the same certificate cannot
/// publish another robot's state.
#[test]
fn the_crazyflie_bridge_speaks_mutual_tls_with_its_own_certificate() {
    let test = "the_crazyflie_bridge_speaks_mutual_tls_with_its_own_certificate";
    if openssl_missing(test) {
        return;
    }
    if flockmesh_tests::python_zenoh_missing(test) {
        return;
    }
    let fleet = Fleet::new();
    let k = &fleet.keys;
    let observer = fleet.join("observer");
    let rec = Recorder::new(&observer, &k.all_robot_states()).unwrap();
    let c = |name: &str| fleet.certs.join(name).display().to_string();
    let bridge = |robot: &str| {
        let mut cmd = Command::new("python3");
        cmd.arg(workspace_root().join("clients/python/crazyflie_bridge.py"))
            .args(["--id", robot, "--fleet", FLEET, "--sim", "--seconds", "30"])
            .args(["--connect", &fleet.connect])
            .args(["--tls-ca", &c("ca.pem")])
            .args(["--tls-cert", &c("uav1.bridge.pem")])
            .args(["--tls-key", &c("uav1.bridge.key")]);
        Process::spawn(cmd, fleet.dir.path(), &format!("bridge-{robot}"), None).unwrap()
    };
    // uav1's bridge certificate posing as uav2's bridge first, then as its
    // own: uav1's states arrive, uav2's never.
    let impostor = bridge("uav2");
    let own = bridge("uav1");
    let key = k.robot_state(&id("uav1"));
    wait_until(WAIT, "uav1's state from its bridge", || {
        let states = payloads(&rec, &key);
        (states.len() >= 10).then_some(())
    })
    .unwrap_or_else(|e| panic!("{e:#}\n{}\n{}", own.logs(), impostor.logs()));
    let state: flockmesh_schemas::RobotState = decode(&payloads(&rec, &key)[0]).unwrap();
    assert_eq!(state.header.sender.as_str(), "uav1");
    assert!(
        payloads(&rec, &k.robot_state(&id("uav2"))).is_empty(),
        "uav1's bridge certificate published uav2's state\n{}",
        impostor.logs()
    );
    drop((own, impostor, observer));
}
