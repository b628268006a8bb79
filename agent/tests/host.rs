//! Agents hosted on one session (`mesh::run_on`, as `flockmesh-agent host`
//! runs them): a put of one reaches another inside the session, without
//! the router. Real Zenoh on loopback, every wait bounded.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockmesh_agent::config::AgentConfig;
use flockmesh_agent::mesh::{self, control::Controls};
use flockmesh_coordinator::net::{SessionMode, ZenohArgs};
use flockmesh_schemas::{
    encode, AgentId, FleetName, Header, Keys, RobotKind, RobotState, Stamp, Telemetry,
};
use tokio::sync::{mpsc, oneshot};

const WAIT: Duration = Duration::from_secs(20);

fn id(s: &str) -> AgentId {
    AgentId::new(s).expect("valid id")
}

fn toml(agent: &str) -> String {
    format!(
        "id = \"{agent}\"\nkind = \"uav\"\nfleet = \"t-host\"\nrate_hz = 50.0\n\
         driver = \"external\"\nstaleness_s = 0.5\n\
         hold_after_s = 0.5\nstop_after_s = 2.0\n[limits]\nmax_speed = 1.0\n"
    )
}

/// Waits for telemetry of `who` that satisfies `pred`.
async fn until(
    rx: &mut mpsc::UnboundedReceiver<Telemetry>,
    what: &str,
    pred: impl Fn(&Telemetry) -> bool,
) {
    tokio::time::timeout(WAIT, async {
        while let Some(t) = rx.recv().await {
            if pred(&t) {
                return;
            }
        }
        panic!("channel closed waiting for {what}");
    })
    .await
    .unwrap_or_else(|_| panic!("timed out waiting for {what}"));
}

/// Two agents on one client session: each hears the other's poses, and
/// goes on hearing them after the router has closed; the router counts
/// the poses it routed, and none came from a hosted agent to the other
/// (it has no subscriber of its own, so whatever it would route for them
/// would have to come back over the same link, which Zenoh never does).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hosted_agents_hear_each_other_inside_the_session() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let router = ZenohArgs {
        mode: Some(SessionMode::Router),
        listen: vec![endpoint.clone()],
        no_multicast_scouting: true,
        ..Default::default()
    }
    .open()
    .await
    .expect("router");
    let host = ZenohArgs::client_of(&endpoint)
        .open()
        .await
        .expect("host session");
    let keys = Keys::new(&FleetName::new("t-host").expect("fleet"));

    // The host's own telemetry subscriber (local, like the agents').
    let (tel_tx, mut tel) = mpsc::unbounded_channel::<Telemetry>();
    let _tel = host
        .declare_subscriber(keys.telemetry(&id("uav2")))
        .callback(move |s| {
            if let Ok(t) = flockmesh_schemas::decode::<Telemetry>(&s.payload().to_bytes()) {
                let _ = tel_tx.send(t);
            }
        })
        .await
        .expect("telemetry subscriber");

    let mut stops = Vec::new();
    let mut tasks = Vec::new();
    // The host's agents share one bus, as in `flockmesh-agent host`.
    let bus = mesh::Bus::new(host.clone());
    for agent in ["uav1", "uav2"] {
        let config = AgentConfig::from_toml(&toml(agent)).expect("valid config");
        let (tx, rx) = oneshot::channel::<()>();
        let bus = bus.clone();
        tasks.push(tokio::spawn(async move {
            let shutdown = async {
                let _ = rx.await;
            };
            mesh::run_on(&bus, config, shutdown, Controls::none()).await
        }));
        stops.push(tx);
    }

    // Both robots' states, put on the host's session too (local).
    let feeding = Arc::new(AtomicBool::new(true));
    let fed = feeding.clone();
    let (feed_session, feed_keys) = (host.clone(), keys.clone());
    let feeder = tokio::spawn(async move {
        let mut seq = 0;
        while fed.load(Ordering::SeqCst) {
            seq += 1;
            for (agent, x) in [("uav1", 0.0), ("uav2", 0.5)] {
                let state = RobotState {
                    header: Header::new(id(agent), seq, Stamp::UnixNanos(seq)),
                    kind: RobotKind::Uav,
                    q: [x, 0.0, 1.0],
                    p: [0.0; 3],
                    yaw_rad: 0.0,
                    yaw_rate_rad_s: 0.0,
                    battery: None,
                    link: None,
                    settled: true,
                };
                let bytes = encode(&state).expect("encodable");
                let _ = feed_session
                    .put(feed_keys.robot_state(&id(agent)), bytes)
                    .await;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });

    let hears_uav1 = |t: &Telemetry| t.neighbours.iter().any(|n| n.as_str() == "uav1");
    until(&mut tel, "uav2 using uav1 as a neighbour", hears_uav1).await;

    // The router goes: whatever the agents exchange now stays inside.
    let routed = Arc::new(AtomicU64::new(0));
    let count = routed.clone();
    let _count = router
        .declare_subscriber(keys.all_poses())
        .callback(move |_| {
            count.fetch_add(1, Ordering::Relaxed);
        })
        .await
        .expect("router pose counter");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(
        routed.load(Ordering::Relaxed) > 0,
        "premise: the router hears the poses once it subscribes"
    );
    router.close().await.expect("router closed");
    // Past the staleness bound (0.5 s): uav2 still uses uav1, whose poses
    // can only have come inside the session.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    while tel.try_recv().is_ok() {}
    until(
        &mut tel,
        "uav2 using uav1 after the router closed",
        hears_uav1,
    )
    .await;

    feeding.store(false, Ordering::SeqCst);
    let _ = feeder.await;
    for tx in stops {
        let _ = tx.send(());
    }
    for task in tasks {
        let report = tokio::time::timeout(WAIT, task)
            .await
            .expect("the agent stops")
            .expect("the agent task")
            .expect("the agent's run");
        assert!(report.poses_received > 0, "{report:?}");
    }
    // run_on leaves the session open: it still works.
    host.put("t-host/after", vec![1u8])
        .await
        .expect("the session is still open");
    host.close().await.expect("closing");
}
