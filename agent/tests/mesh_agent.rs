//! `mesh::run` in-process against a test-side router session that plays the
//! robot (and the simbridge): real Zenoh sessions on loopback, explicit
//! tcp/127.0.0.1 ports from the OS, multicast off, every wait bounded.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockmesh_agent::config::AgentConfig;
use flockmesh_agent::law::{Neighbour, Vec3};
use flockmesh_agent::mesh::{self, RunReport};
use flockmesh_agent::near;
use flockmesh_agent::step::StepInput;
use flockmesh_coordinator::net::{SessionMode, ZenohArgs};
use flockmesh_schemas::{
    encode, AgentId, CmdMode, Estop, FleetName, Header, Keys, Pose, RobotCmd, RobotKind,
    RobotState, Setpoint, SimClock, Stamp, Telemetry,
};
use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use zenoh::qos::CongestionControl;

const WAIT: Duration = Duration::from_secs(15);

fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind :0");
    l.local_addr().expect("local addr").port()
}

fn id(s: &str) -> AgentId {
    AgentId::new(s).expect("valid id")
}

struct Harness {
    router: zenoh::Session,
    keys: Keys,
    endpoint: String,
}

impl Harness {
    async fn new(fleet: &str) -> Self {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let args = ZenohArgs {
            config: None,
            mode: Some(SessionMode::Router),
            connect: Vec::new(),
            listen: vec![endpoint.clone()],
            no_multicast_scouting: true,
            lease_ms: None,
            lab: false,
        };
        let router = args.open().await.expect("router session");
        Self {
            router,
            keys: Keys::new(&FleetName::new(fleet).expect("fleet")),
            endpoint,
        }
    }

    fn start(&self, toml: &str) -> (oneshot::Sender<()>, JoinHandle<anyhow::Result<RunReport>>) {
        let config = AgentConfig::from_toml(toml).expect("valid config");
        let zenoh = ZenohArgs::client_of(&self.endpoint);
        let (tx, rx) = oneshot::channel::<()>();
        let handle = tokio::spawn(async move {
            mesh::run(config, &zenoh, async {
                let _ = rx.await;
            })
            .await
        });
        (tx, handle)
    }

    async fn wait_alive(&self, agent: &AgentId) {
        let key = self.keys.alive(agent);
        tokio::time::timeout(WAIT, async {
            loop {
                let replies = self
                    .router
                    .liveliness()
                    .get(key.clone())
                    .await
                    .expect("get");
                if let Ok(r) = replies.recv_async().await {
                    if r.result().is_ok() {
                        return;
                    }
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
        .await
        .expect("agent token within the timeout");
        // Declarations take a moment to propagate.
        tokio::time::sleep(Duration::from_millis(200)).await;
    }

    async fn put<M: flockmesh_schemas::Message>(&self, key: String, m: &M) {
        self.router
            .put(key, encode(m).expect("encodable"))
            .congestion_control(CongestionControl::Block)
            .await
            .expect("put");
    }

    async fn put_raw(&self, key: String, bytes: Vec<u8>) {
        self.router.put(key, bytes).await.expect("put");
    }

    async fn subscribe<M: flockmesh_schemas::Message + Send + 'static>(
        &self,
        key: String,
    ) -> (zenoh::pubsub::Subscriber<()>, mpsc::UnboundedReceiver<M>) {
        let (tx, rx) = mpsc::unbounded_channel();
        let sub = self
            .router
            .declare_subscriber(key)
            .callback(move |s: zenoh::sample::Sample| {
                if let Ok(m) = flockmesh_schemas::decode::<M>(&s.payload().to_bytes()) {
                    let _ = tx.send(m);
                }
            })
            .await
            .expect("subscriber");
        (sub, rx)
    }
}

fn state(agent: &str, seq: u64, stamp: Stamp, q: [f64; 3]) -> RobotState {
    RobotState {
        header: Header::new(id(agent), seq, stamp),
        kind: RobotKind::Uav,
        q,
        p: [0.0; 3],
        yaw_rad: 0.0,
        yaw_rate_rad_s: 0.0,
        battery: None,
        link: None,
        settled: true,
    }
}

/// Waits for the first received value satisfying `pred`.
async fn until<M>(rx: &mut mpsc::UnboundedReceiver<M>, what: &str, pred: impl Fn(&M) -> bool) -> M {
    tokio::time::timeout(WAIT, async {
        loop {
            match rx.recv().await {
                Some(m) if pred(&m) => return m,
                Some(_) => {}
                None => panic!("channel closed waiting for {what}"),
            }
        }
    })
    .await
    .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
}

/// Publishes the robot's state every 20 ms while `feeding` is set.
fn feeder(h: Arc<Harness>, agent: &'static str, feeding: Arc<AtomicBool>) -> JoinHandle<()> {
    tokio::spawn(async move {
        let mut seq = 0;
        loop {
            if feeding.load(Ordering::SeqCst) {
                seq += 1;
                let s = state(agent, seq, Stamp::UnixNanos(seq), [0.0, 0.0, 1.0]);
                h.put(h.keys.robot_state(&id(agent)), &s).await;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
}

fn realtime_toml(agent: &str, fleet: &str) -> String {
    format!(
        "id = \"{agent}\"\nkind = \"uav\"\nfleet = \"{fleet}\"\nrate_hz = 50.0\n\
         hold_after_s = 0.5\nstop_after_s = 2.0\n[limits]\nmax_speed = 1.0\n"
    )
}

async fn stop(tx: oneshot::Sender<()>, handle: JoinHandle<anyhow::Result<RunReport>>) -> RunReport {
    let _ = tx.send(());
    tokio::time::timeout(WAIT, handle)
        .await
        .expect("agent stops within the timeout")
        .expect("agent task")
        .expect("agent run ok")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_estop_latch_and_failsafe_modes() {
    let h = Arc::new(Harness::new("t-modes").await);
    let me = id("uav1");
    let (_cs, mut cmds) = h.subscribe::<RobotCmd>(h.keys.robot_cmd(&me)).await;
    let (_ts, mut tel) = h.subscribe::<Telemetry>(h.keys.telemetry(&me)).await;
    let (tx, handle) = h.start(&realtime_toml("uav1", "t-modes"));
    h.wait_alive(&me).await;
    let feeding = Arc::new(AtomicBool::new(true));
    let feed = feeder(h.clone(), "uav1", feeding.clone());

    // Fresh state: Track commands and telemetry.
    until(&mut cmds, "a Track command", |c| c.mode == CmdMode::Track).await;
    let t = until(&mut tel, "Track telemetry", |t| t.mode == CmdMode::Track).await;
    assert_eq!(t.header.sender, me);

    // Estop: Stop at once, latched while states keep arriving.
    let estop = |engaged, seq| Estop {
        header: Header::new(id("station"), seq, Stamp::UnixNanos(seq)),
        engaged,
        reason: "test".into(),
    };
    h.put(h.keys.estop(), &estop(true, 1)).await;
    until(&mut cmds, "a Stop command", |c| c.mode == CmdMode::Stop).await;
    for _ in 0..10 {
        let c = until(&mut cmds, "a command", |_| true).await;
        assert_eq!(c.mode, CmdMode::Stop, "estop is latched");
        if let Setpoint::Velocity { world, .. } = c.setpoint {
            assert_eq!(world, [0.0; 3]);
        }
    }
    h.put(h.keys.estop(), &estop(false, 2)).await;
    until(&mut cmds, "Track after the release", |c| {
        c.mode == CmdMode::Track
    })
    .await;

    // No state: Hold, then Stop, in that order.
    feeding.store(false, Ordering::SeqCst);
    until(&mut cmds, "Hold without state", |c| c.mode == CmdMode::Hold).await;
    let next = until(&mut cmds, "a mode change after Hold", |c| {
        c.mode != CmdMode::Hold
    })
    .await;
    assert_eq!(next.mode, CmdMode::Stop);

    feed.abort();
    let report = stop(tx, handle).await;
    assert!(report.mode_changes >= 4, "{report:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_is_counted_and_the_agent_keeps_commanding() {
    let h = Arc::new(Harness::new("t-garbage").await);
    let me = id("uav1");
    let (_cs, mut cmds) = h.subscribe::<RobotCmd>(h.keys.robot_cmd(&me)).await;
    let (_ts, mut tel) = h.subscribe::<Telemetry>(h.keys.telemetry(&me)).await;
    let (tx, handle) = h.start(&realtime_toml("uav1", "t-garbage"));
    h.wait_alive(&me).await;
    let feeding = Arc::new(AtomicBool::new(true));
    let feed = feeder(h.clone(), "uav1", feeding.clone());
    until(&mut cmds, "a Track command", |c| c.mode == CmdMode::Track).await;

    for i in 0..1000u32 {
        let junk = vec![0xff; (i % 17 + 1) as usize];
        h.put_raw(h.keys.pose(&id("ghost")), junk.clone()).await;
        h.put_raw(h.keys.robot_state(&me), junk).await;
    }
    let t = until(&mut tel, "2000 dropped samples", |t| {
        t.dropped_samples >= 2000
    })
    .await;
    assert_eq!(t.dropped_samples, 2000);
    until(&mut cmds, "Track after the garbage", |c| {
        c.mode == CmdMode::Track
    })
    .await;

    feed.abort();
    let report = stop(tx, handle).await;
    assert_eq!(report.dropped_samples, 2000);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn near_queries_answer_only_within_range() {
    let h = Arc::new(Harness::new("t-near").await);
    let me = id("uav1");
    let (_cs, mut cmds) = h.subscribe::<RobotCmd>(h.keys.robot_cmd(&me)).await;
    let (tx, handle) = h.start(&realtime_toml("uav1", "t-near"));
    h.wait_alive(&me).await;
    let feeding = Arc::new(AtomicBool::new(true));
    let feed = feeder(h.clone(), "uav1", feeding.clone());
    until(&mut cmds, "a Track command", |c| c.mode == CmdMode::Track).await;

    let inside = near::parse_near("1,0,1,1.5").unwrap();
    let found = near::query_near(&h.router, &h.keys, &inside, Duration::from_secs(1))
        .await
        .expect("near query");
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].id, "uav1");
    assert_eq!(found[0].q, [0.0, 0.0, 1.0]);
    assert!((found[0].distance_m - 1.0).abs() < 1e-12);
    let outside = near::parse_near("1,0,1,0.5").unwrap();
    let none = near::query_near(&h.router, &h.keys, &outside, Duration::from_secs(1))
        .await
        .expect("near query");
    assert!(none.is_empty(), "{none:?}");

    feed.abort();
    stop(tx, handle).await;
}

/// How a lockstep tick is fed to the agent under test.
struct LockstepCase {
    fleet: &'static str,
    /// The agent's failsafe and lockstep-wait bounds (wall seconds before
    /// the fix; simulated time or log pacing after it).
    bounds: &'static str,
    /// A tick before the measured one whose roster leaves the agent out.
    absent_tick_first: bool,
    /// How long the neighbour's pose is held back after the clock.
    pose_late_by: Duration,
}

/// One lockstep tick: the agent's command and telemetry for it equal a
/// direct controller step on the same inputs. Returns the run report.
async fn lockstep_tick_case(case: LockstepCase) -> RunReport {
    let h = Harness::new(case.fleet).await;
    let me = id("uav1");
    let toml = format!(
        "id = \"uav1\"\nkind = \"uav\"\nfleet = \"{}\"\ntiming = \"lockstep\"\n\
         neighbour_delay_ticks = 0\n{}\n[limits]\nmax_speed = 1.0\n",
        case.fleet, case.bounds
    );
    let (_cs, mut cmds) = h.subscribe::<RobotCmd>(h.keys.robot_cmd(&me)).await;
    let (_ts, mut tel) = h.subscribe::<Telemetry>(h.keys.telemetry(&me)).await;
    let (tx, handle) = h.start(&toml);
    h.wait_alive(&me).await;

    let own_q = [0.0, 0.0, 1.0];
    let other_q = [0.3, 0.1, 1.0];
    let clock = |tick: u64, roster: Vec<AgentId>| SimClock {
        header: Header::new(id("simbridge"), tick + 1, Stamp::Tick(tick)),
        tick,
        dt_s: 0.02,
        t_s: tick as f64 * 0.02,
        roster,
        cells: Vec::new(),
    };
    let tick = u64::from(case.absent_tick_first);
    if case.absent_tick_first {
        // Tick 0 without uav1 in the roster: it must compute nothing.
        h.put(
            h.keys.robot_state(&me),
            &state("uav1", 1, Stamp::Tick(0), own_q),
        )
        .await;
        h.put(h.keys.sim_clock(), &clock(0, vec![id("uav2")])).await;
    }
    h.put(
        h.keys.robot_state(&me),
        &state("uav1", tick + 1, Stamp::Tick(tick), own_q),
    )
    .await;
    h.put(
        h.keys.sim_clock(),
        &clock(tick, vec![id("uav1"), id("uav2")]),
    )
    .await;
    // The fake neighbour's pose of the tick arrives after the clock: the
    // agent must wait for it, however long it takes.
    tokio::time::sleep(case.pose_late_by).await;
    let pose = Pose {
        header: Header::new(id("uav2"), 1, Stamp::Tick(tick)),
        kind: RobotKind::Uav,
        q: other_q,
        p: [0.1, 0.0, 0.0],
        yaw_rad: 0.0,
        phase: flockmesh_schemas::FlightPhase::Flying,
    };
    h.put(h.keys.pose(&id("uav2")), &pose).await;

    // Commands come in order: the first is this tick's, in Track.
    let cmd = until(&mut cmds, "the first command", |_| true).await;
    assert_eq!(cmd.tick, tick, "first command: {cmd:?}");
    assert_eq!(cmd.mode, CmdMode::Track, "{cmd:?}");
    let t = until(&mut tel, "telemetry of the tick", |t| {
        t.header.stamp == Stamp::Tick(tick)
    })
    .await;

    let config = AgentConfig::from_toml(&toml).unwrap();
    let mut controller = config.controller().unwrap();
    let neighbours = [Neighbour {
        id: "uav2".into(),
        q: Vec3::from(other_q),
        p: Vec3::new(0.1, 0.0, 0.0),
    }];
    let out = controller
        .step(
            &StepInput {
                id: "uav1",
                q: Vec3::from(own_q),
                p: Vec3::zeros(),
                yaw_rad: 0.0,
                neighbours: &neighbours,
                obstacles: &[],
                goal: None,
                orientation: None,
                safety: Default::default(),
            },
            0.02,
        )
        .unwrap();
    let Setpoint::Velocity { world, body, .. } = cmd.setpoint else {
        panic!("velocity setpoint expected");
    };
    assert_eq!(world, <[f64; 3]>::from(out.command.world_velocity));
    assert_eq!(body, <[f64; 3]>::from(out.command.body_velocity));
    assert_ne!(world, [0.0; 3], "the neighbour must move the agent");
    assert_eq!(t.grad, <[f64; 3]>::from(out.terms.grad));
    assert_eq!(t.u, <[f64; 3]>::from(out.u));
    assert_eq!(t.neighbours, vec![id("uav2")]);

    let report = stop(tx, handle).await;
    assert_eq!(report.steps, 1, "{report:?}");
    report
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_tick_equals_a_direct_controller_step() {
    let report = lockstep_tick_case(LockstepCase {
        fleet: "t-lock",
        bounds: "lockstep_timeout_s = 10.0",
        absent_tick_first: false,
        pose_late_by: Duration::ZERO,
    })
    .await;
    assert_eq!(report.lockstep_timeouts, 0);
}

/// A lockstep tick whose neighbour pose comes far later (on the wall
/// clock) than the failsafe's hold bound and the lockstep wait bound
/// computes exactly what a prompt one does: the own state of tick t is
/// fresh at tick t, and the tick waits for its pose instead of going on
/// without it. (Before, the agent held its robot, or stepped without the
/// neighbour, whenever the machine was slower than those bounds.) The tick
/// before, whose roster leaves the agent out, computes nothing.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_lockstep_tick_computes_what_a_fast_one_does() {
    let report = lockstep_tick_case(LockstepCase {
        fleet: "t-slow",
        bounds:
            "lockstep_timeout_s = 0.2\nhold_after_s = 0.2\nstop_after_s = 0.3\nstaleness_s = 0.1",
        absent_tick_first: true,
        pose_late_by: Duration::from_millis(1000),
    })
    .await;
    assert!(
        report.lockstep_timeouts >= 1,
        "the wait outlasted lockstep_timeout_s and said so: {report:?}"
    );
}

fn unix_nanos() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

fn world_x(c: &RobotCmd) -> f64 {
    match c.setpoint {
        Setpoint::Velocity { world, .. } => world[0],
        Setpoint::WheelSpeeds { .. } => f64::NAN,
    }
}

/// A neighbour that falls silent stays an obstacle for the safety filter
/// until the bound for gone: uav1 is pulled by its goal towards uav2,
/// 0.45 m ahead. While uav2 is heard the filter holds uav1 to the
/// reciprocal barrier rate; when uav2 goes quiet (its agent died, its
/// link broke) uav1 backs away from where uav2 was, and only after
/// `gone_after_s` (2 s) since the last pose does it fly on.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_neighbour_stays_an_obstacle_until_it_is_gone() {
    let h = Arc::new(Harness::new("t-lost").await);
    let me = id("uav1");
    let (_cs, mut cmds) = h.subscribe::<RobotCmd>(h.keys.robot_cmd(&me)).await;
    let (tx, handle) = h.start(&realtime_toml("uav1", "t-lost"));
    h.wait_alive(&me).await;
    let feeding = Arc::new(AtomicBool::new(true));
    let feed = feeder(h.clone(), "uav1", feeding.clone());
    until(&mut cmds, "a first command", |_| true).await;
    let goal = flockmesh_schemas::Goal {
        header: Header::new(id("mission"), 1, Stamp::UnixNanos(1)),
        q_r: [3.0, 0.0, 1.0],
        p_r: [0.0; 3],
        waypoints: Vec::new(),
        orientation: None,
    };
    h.put(h.keys.goal(), &goal).await;

    // uav2 talks every 20 ms for 1.5 s, stamped now.
    let other = id("uav2");
    let pose = |seq| Pose {
        header: Header::new(other.clone(), seq, Stamp::UnixNanos(unix_nanos())),
        kind: RobotKind::Uav,
        q: [0.45, 0.0, 1.0],
        p: [0.0; 3],
        yaw_rad: 0.0,
        phase: flockmesh_schemas::FlightPhase::Flying,
    };
    // Reciprocal barrier, heard: v_x <= (κ/2)·h, h = 0.45 − 0.15 − 0.05 −
    // 1 m/s·age; lost: uav2's band (0.5 m) covers uav1, so v_x <= 0: uav1
    // may not close in, and since the certain part (0.45 − 0.2) holds it
    // is not shoved back either.
    let heard_bound = 1.5 * (0.45 - 0.2) + 1e-9;
    let mut seq = 0;
    let mut tracked = Vec::new();
    let talking = tokio::time::Instant::now();
    while talking.elapsed() < Duration::from_millis(1500) {
        seq += 1;
        h.put(h.keys.pose(&other), &pose(seq)).await;
        tokio::time::sleep(Duration::from_millis(20)).await;
        while let Ok(c) = cmds.try_recv() {
            if c.mode == CmdMode::Track {
                tracked.push(world_x(&c));
            }
        }
    }
    let silent_from = std::time::Instant::now();
    assert!(
        tracked.len() > 10,
        "few Track commands while heard: {tracked:?}"
    );
    assert!(
        tracked.iter().all(|&x| x <= heard_bound),
        "heard: a command broke the barrier ({heard_bound}): {tracked:?}"
    );

    // Silent: uav1 never lets go before gone; once uav2 is lost it holds
    // (no approach, no shove). That it flies on afterwards shows the
    // goal's pull throughout.
    let mut held = false;
    let mut lowest = f64::INFINITY;
    let released = tokio::time::timeout(WAIT, async {
        loop {
            let c = cmds.recv().await.expect("commands");
            if c.mode != CmdMode::Track {
                continue;
            }
            let x = world_x(&c);
            if x > heard_bound {
                return (x, silent_from.elapsed());
            }
            lowest = lowest.min(x);
            if x.abs() < 1e-6 {
                held = true;
            }
        }
    })
    .await
    .expect("uav1 flies on once uav2 is gone");
    assert!(held, "uav1 never held still near the lost uav2");
    assert!(
        lowest > -1e-6,
        "uav1 was shoved back ({lowest} m/s) although the certain part of the barrier held"
    );
    assert!(
        released.1 >= Duration::from_secs(2),
        "uav1 flew on {:?} after uav2's last pose (v_x {}), before the 2 s bound",
        released.1,
        released.0
    );

    feed.abort();
    stop(tx, handle).await;
}
