//! The mesh (issue 4) over real processes: `flockmesh-simbridge` launching
//! `flockmesh-agent`s over Zenoh, checked from the run folder and, where
//! timing matters, from a Zenoh session of the test's own.
//!
//! These tests follow the mesh protocol agreement (lockstep order, the
//! launcher's command line for agents, scenario `[[faults]]`, the agent's
//! config file). Every wait has a timeout; every process is stopped when
//! its guard drops, and agents of a run are swept by their command line.

use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_tests::{
    lattice_error, launch, mesh_scenario, read_events, read_trajectory, write_file, EventKind,
    Process, TrajRow, MESH_D,
};

/// Longest a lockstep run of these tests may take.
const RUN_TIMEOUT: Duration = Duration::from_secs(90);

/// Runs `scenario` in `mode` into `<dir>/<name>` and returns the run folder.
fn run_to_end(dir: &Path, scenario: &Path, mode: &str, name: &str) -> PathBuf {
    run_with(dir, scenario, mode, name, &[])
}

/// [`run_to_end`] with `extra` launcher arguments (a layout).
fn run_with(dir: &Path, scenario: &Path, mode: &str, name: &str, extra: &[&str]) -> PathBuf {
    let run = dir.join(name);
    let mut sim = launch(scenario, mode, &run, extra).expect("launching the simbridge");
    let status = sim
        .wait(RUN_TIMEOUT)
        .unwrap_or_else(|e| panic!("{mode} run {name}: {e:#}"));
    assert!(
        status.success(),
        "{mode} run {name}: {status}\n{}",
        sim.logs()
    );
    run
}

fn rows_of<'a>(rows: &'a [TrajRow], id: &'a str) -> impl Iterator<Item = &'a TrajRow> + 'a {
    rows.iter().filter(move |r| r.id == id)
}

/// The first line where two files differ, for assertion messages.
fn first_difference(a: &str, b: &str) -> String {
    for (i, (x, y)) in a.lines().zip(b.lines()).enumerate() {
        if x != y {
            return format!("line {}:\n  {x}\n  {y}", i + 1);
        }
    }
    format!(
        "one file is a prefix of the other ({} vs {} lines)",
        a.lines().count(),
        b.lines().count()
    )
}

mod lockstep {
    use super::*;

    /// The same scenario run twice over the mesh gives byte-identical
    /// trajectories.
    #[test]
    fn lockstep_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let scenario =
            write_file(dir.path(), "det.toml", &mesh_scenario("det", 3, 3.0, "")).unwrap();
        let a = run_to_end(dir.path(), &scenario, "lockstep", "a");
        let b = run_to_end(dir.path(), &scenario, "lockstep", "b");
        let ta = std::fs::read_to_string(a.join("trajectory.csv")).unwrap();
        let tb = std::fs::read_to_string(b.join("trajectory.csv")).unwrap();
        assert!(ta.lines().count() > 3 * 100, "too short a trajectory");
        assert!(ta == tb, "runs differ: {}", first_difference(&ta, &tb));
    }

    /// A lockstep run over the mesh equals the in-process pure run, byte
    /// for byte (the contract's guarantee: same inputs, same order).
    #[test]
    fn lockstep_mesh_equals_pure() {
        let dir = tempfile::tempdir().unwrap();
        let scenario = write_file(dir.path(), "eq.toml", &mesh_scenario("eq", 3, 3.0, "")).unwrap();
        let pure = run_to_end(dir.path(), &scenario, "pure", "pure");
        let mesh = run_to_end(dir.path(), &scenario, "lockstep", "mesh");
        let tp = std::fs::read_to_string(pure.join("trajectory.csv")).unwrap();
        let tm = std::fs::read_to_string(mesh.join("trajectory.csv")).unwrap();
        assert!(tp.lines().count() > 3 * 100, "too short a trajectory");
        assert!(
            tp == tm,
            "mesh differs from pure: {}",
            first_difference(&tp, &tm)
        );
    }

    /// The same with hosts: five agents in two `flockmesh-agent host`
    /// processes (3 + 2) write the pure run's bytes, and the pid log
    /// names each agent with its host's pid.
    #[test]
    fn a_hosted_lockstep_run_equals_pure() {
        let dir = tempfile::tempdir().unwrap();
        let scenario =
            write_file(dir.path(), "heq.toml", &mesh_scenario("heq", 5, 2.0, "")).unwrap();
        let pure = run_to_end(dir.path(), &scenario, "pure", "pure");
        let mesh = run_with(dir.path(), &scenario, "lockstep", "mesh", HOSTS_OF_3);
        let tp = std::fs::read_to_string(pure.join("trajectory.csv")).unwrap();
        let tm = std::fs::read_to_string(mesh.join("trajectory.csv")).unwrap();
        assert!(tp.lines().count() > 5 * 90, "too short a trajectory");
        assert!(
            tp == tm,
            "the hosted mesh differs from pure: {}",
            first_difference(&tp, &tm)
        );
        let pids = std::fs::read_to_string(mesh.join("logs/pids")).unwrap();
        let pid_of = |id: &str| {
            pids.lines()
                .find_map(|l| l.strip_prefix(&format!("{id} ")).map(str::to_string))
                .unwrap_or_else(|| panic!("{id} not in the pid log:\n{pids}"))
        };
        assert_eq!(pid_of("uav1"), pid_of("uav3"), "{pids}");
        assert_eq!(pid_of("uav4"), pid_of("uav5"), "{pids}");
        assert_ne!(pid_of("uav1"), pid_of("uav4"), "{pids}");
        for k in [1, 2] {
            let log = mesh.join(format!("logs/host-{k}.log"));
            assert!(log.is_file(), "no {}", log.display());
        }
    }
}

/// The launcher's host layouts: K agents per `flockmesh-agent host`.
const HOSTS_OF_2: &[&str] = &["--agents-per-process", "2"];
const HOSTS_OF_3: &[&str] = &["--agents-per-process", "3"];

mod faults {
    use super::*;

    /// Killing one UAV's agent mid-flight (lockstep): from the kill on its
    /// neighbours no longer use it, and the remaining three re-form a
    /// lattice among themselves. (The survivors first contract, carrying
    /// the integral term built up in the four-agent formation; they are
    /// back within 2 cm of d after about 20 s.)
    #[test]
    fn a_killed_agent_is_dropped_and_the_rest_reform() {
        killed_agent_is_dropped(&[]);
    }

    /// The same with hosts of two: uav4 is killed in the host it shares
    /// with uav3, which flies on to the end.
    #[test]
    fn a_killed_agent_is_dropped_and_the_rest_reform_hosted() {
        killed_agent_is_dropped(HOSTS_OF_2);
    }

    fn killed_agent_is_dropped(layout: &[&str]) {
        let dir = tempfile::tempdir().unwrap();
        let faults = "[[faults]]\nt_s = 3.0\nkind = \"kill\"\nagent = \"uav4\"\n";
        let scenario = write_file(
            dir.path(),
            "kill.toml",
            &mesh_scenario("kill", 4, 25.0, faults),
        )
        .unwrap();
        let run = run_with(dir.path(), &scenario, "lockstep", "run", layout);
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();

        // Before the kill uav4 was somebody's neighbour...
        assert!(
            rows.iter()
                .any(|r| r.t < 3.0 && r.id != "uav4" && r.neighbours.iter().any(|n| n == "uav4")),
            "uav4 was never a neighbour before the kill"
        );
        // ...from the kill tick on nobody uses it (lockstep: the simbridge
        // takes it off the roster when it kills it).
        let late: Vec<&TrajRow> = rows
            .iter()
            .filter(|r| r.t >= 3.0 && r.id != "uav4")
            .collect();
        assert!(!late.is_empty(), "no rows after the kill");
        for r in &late {
            assert!(
                !r.neighbours.iter().any(|n| n == "uav4"),
                "{} still uses uav4 at t = {}: {:?}",
                r.id,
                r.t,
                r.neighbours
            );
        }
        // The rest still see each other and re-form (uav3, uav4's host
        // mate when hosted, included: it flies to the last tick).
        let last = late.iter().map(|r| r.tick).max().unwrap();
        let mut at_end: Vec<&str> = late
            .iter()
            .filter(|r| r.tick == last)
            .map(|r| r.id.as_str())
            .collect();
        at_end.sort_unstable();
        assert_eq!(at_end, ["uav1", "uav2", "uav3"], "at the last tick");
        for r in late.iter().filter(|r| r.tick == last) {
            assert_eq!(
                r.neighbours.len(),
                2,
                "{} at the end: {:?}",
                r.id,
                r.neighbours
            );
        }
        let err = lattice_error(&rows, &["uav1", "uav2", "uav3"], MESH_D).unwrap();
        assert!(err < 0.05, "the three left are {err} m off the lattice");

        let events = read_events(&run).unwrap();
        let at_3s: Vec<&EventKind> = events
            .iter()
            .filter(|e| (e.t - 3.0).abs() < 1e-9)
            .map(|e| &e.kind)
            .collect();
        assert!(
            at_3s.iter().any(|k| matches!(k, EventKind::Fault { .. }))
                && at_3s
                    .iter()
                    .any(|k| matches!(k, EventKind::AgentLeft { .. })),
            "events at t = 3 s: {at_3s:?}"
        );
    }

    /// The same in realtime, where nothing is taken off a roster: every
    /// neighbour drops the killed agent within the staleness bound (0.5 s,
    /// the launcher's agent config), as the telemetry they publish shows.
    #[test]
    fn a_killed_agent_is_dropped_within_the_staleness_bound_in_realtime() {
        killed_agent_is_dropped_in_realtime(&[]);
    }

    /// The same with the three agents in one host.
    #[test]
    fn a_killed_agent_is_dropped_within_the_staleness_bound_in_realtime_hosted() {
        killed_agent_is_dropped_in_realtime(HOSTS_OF_3);
    }

    fn killed_agent_is_dropped_in_realtime(layout: &[&str]) {
        let dir = tempfile::tempdir().unwrap();
        let faults = "[[faults]]\nt_s = 2.0\nkind = \"kill\"\nagent = \"uav3\"\n";
        let scenario = write_file(
            dir.path(),
            "rtkill.toml",
            &mesh_scenario("rtkill", 3, 4.0, faults),
        )
        .unwrap();
        let run = run_with(dir.path(), &scenario, "realtime", "run", layout);
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
        for id in ["uav1", "uav2"] {
            assert!(
                rows_of(&rows, id).any(|r| r.t < 2.0 && r.neighbours.iter().any(|n| n == "uav3")),
                "{id} never used uav3 before the kill"
            );
            // A row's neighbours are those of the telemetry the simbridge
            // held at that tick: allow one control period on top.
            let late: Vec<&TrajRow> = rows_of(&rows, id).filter(|r| r.t >= 2.52).collect();
            assert!(late.len() > 50, "{id}: too few rows after the kill");
            for r in late {
                assert!(
                    !r.neighbours.iter().any(|n| n == "uav3"),
                    "{id} still uses uav3 at t = {} (killed at 2 s)",
                    r.t
                );
            }
        }
    }

    /// A killed agent restarted later rejoins (others use it again) and
    /// holds the goal and obstacles the simbridge sent only at t = 0 (it
    /// publishes them again only when they change): its γ and β terms are
    /// non-zero again without anything being re-sent.
    #[test]
    fn a_restarted_agent_rejoins_with_the_current_goal_and_obstacles() {
        restarted_agent_rejoins(&[]);
    }

    /// The same with the three agents in one host.
    #[test]
    fn a_restarted_agent_rejoins_with_the_current_goal_and_obstacles_hosted() {
        restarted_agent_rejoins(HOSTS_OF_3);
    }

    fn restarted_agent_rejoins(layout: &[&str]) {
        let dir = tempfile::tempdir().unwrap();
        // A sphere at the goal, in the middle of the triangle: from about
        // 1 s on every UAV is within d_obs = ratio * d = 0.3 m of its
        // surface and stays there (the goal holds the triangle around it),
        // so β stays non-zero (β is exactly zero beyond d_obs; with a
        // 0.05 m sphere the UAVs drift out to that edge).
        let extra = "[[obstacles]]\nid = \"rock\"\nkind = \"sphere\"\ncentre = [0.0, 0.0, 1.0]\n\
                     radius = 0.12\n\n\
                     [[faults]]\nt_s = 2.0\nkind = \"kill\"\nagent = \"uav2\"\n\n\
                     [[faults]]\nt_s = 3.0\nkind = \"restart\"\nagent = \"uav2\"\n";
        let scenario = write_file(
            dir.path(),
            "restart.toml",
            &mesh_scenario("restart", 3, 8.0, extra),
        )
        .unwrap();
        let run = run_with(dir.path(), &scenario, "lockstep", "run", layout);
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
        let nonzero = |v: flockmesh_simbridge::scenario::Vec3| v.iter().any(|x| *x != 0.0);

        let before: Vec<&TrajRow> = rows_of(&rows, "uav2")
            .filter(|r| r.t >= 1.0 && r.t < 2.0)
            .collect();
        assert!(!before.is_empty());
        for r in &before {
            assert!(
                nonzero(r.terms.gamma) && nonzero(r.terms.beta),
                "premise: uav2 at t = {} before the kill: gamma {:?} beta {:?}",
                r.t,
                r.terms.gamma,
                r.terms.beta
            );
        }

        let after: Vec<&TrajRow> = rows_of(&rows, "uav2").filter(|r| r.t >= 4.0).collect();
        assert!(!after.is_empty(), "no rows of uav2 after the restart");
        for r in &after {
            assert!(nonzero(r.terms.gamma), "uav2 has no goal at t = {}", r.t);
            assert!(
                nonzero(r.terms.beta),
                "uav2 has no obstacles at t = {}",
                r.t
            );
            assert!(
                !r.neighbours.is_empty(),
                "uav2 has no neighbours at t = {}",
                r.t
            );
        }
        for other in ["uav1", "uav3"] {
            let last = rows_of(&rows, other).last().expect("rows");
            assert!(
                last.neighbours.iter().any(|n| n == "uav2"),
                "{other} does not use uav2 again: {:?}",
                last.neighbours
            );
        }
        let events = read_events(&run).unwrap();
        assert!(
            events
                .iter()
                .any(|e| matches!(&e.kind, EventKind::Fault { fault, .. } if fault == "restart")),
            "events.jsonl records no restart: {events:?}"
        );
    }

    /// 1000 garbage samples on a pose key and on a cmd key: counted and
    /// dropped (telemetry's dropped_samples), nobody panics, and the
    /// formation still converges.
    #[test]
    fn garbage_samples_are_counted_and_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let extra = "[[faults]]\nt_s = 1.0\nkind = \"garbage\"\nagent = \"uav1\"\nkey = \"pose\"\ncount = 1000\n\n\
                     [[faults]]\nt_s = 1.0\nkind = \"garbage\"\nagent = \"uav2\"\nkey = \"cmd\"\ncount = 1000\n";
        let scenario = write_file(
            dir.path(),
            "garbage.toml",
            &mesh_scenario("garbage", 3, 12.0, extra),
        )
        .unwrap();
        let run = dir.path().join("run");
        let mut sim = launch(&scenario, "lockstep", &run, &[]).unwrap();

        // Listen to telemetry on the run's router.
        let endpoint = flockmesh_tests::router_endpoint(&run, Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
        let session = flockmesh_tests::open_client(&endpoint).unwrap();
        let keys =
            flockmesh_schemas::Keys::new(&flockmesh_schemas::FleetName::new("default").unwrap());
        let telemetry = flockmesh_tests::Recorder::new(&session, &keys.all_telemetry()).unwrap();

        let status = sim.wait(RUN_TIMEOUT).unwrap();
        assert!(status.success(), "{status}\n{}", sim.logs());

        let mut dropped = std::collections::BTreeMap::<String, u64>::new();
        for (_, _, bytes) in telemetry.snapshot() {
            if let Ok(t) = flockmesh_schemas::decode::<flockmesh_schemas::Telemetry>(&bytes) {
                let e = dropped.entry(t.header.sender.to_string()).or_default();
                *e = (*e).max(t.dropped_samples);
            }
        }
        // uav2 and uav3 subscribe to pose/*, so each met uav1's 1000.
        for id in ["uav2", "uav3"] {
            let n = dropped.get(id).copied().unwrap_or(0);
            assert!(n >= 1000, "{id} counted {n} dropped samples: {dropped:?}");
        }
        for id in ["uav1", "uav2", "uav3"] {
            let log = std::fs::read_to_string(run.join("logs").join(format!("{id}.log")))
                .unwrap_or_default();
            assert!(!log.contains("panicked"), "{id} panicked:\n{log}");
        }
        let rows = read_trajectory(&run.join("trajectory.csv")).unwrap();
        let err = lattice_error(&rows, &["uav1", "uav2", "uav3"], MESH_D).unwrap();
        assert!(err < 0.1, "the formation is {err} m off the lattice");
    }
}

mod realtime {
    use super::*;
    use flockmesh_schemas::{decode, CmdMode, FleetName, Keys, RobotCmd, Setpoint};

    fn is_zero(cmd: &RobotCmd) -> bool {
        match &cmd.setpoint {
            Setpoint::Velocity {
                world,
                body,
                yaw_rate_rad_s,
            } => world.iter().chain(body).all(|x| *x == 0.0) && *yaw_rate_rad_s == 0.0,
            Setpoint::WheelSpeeds { rad_s } => rad_s.iter().all(|x| *x == 0.0),
        }
    }

    /// An estop from `flockmesh-coordinator estop` reaches every agent: from
    /// the moment the test's own session sees it, every agent's commands
    /// are Stop with zero setpoints within 100 ms.
    #[test]
    fn estop_zeroes_every_command_within_100_ms() {
        let dir = tempfile::tempdir().unwrap();
        let scenario =
            write_file(dir.path(), "rt.toml", &mesh_scenario("rt", 3, 20.0, "")).unwrap();
        let run = dir.path().join("run");
        let sim = launch(&scenario, "realtime", &run, &[]).unwrap();
        let endpoint = flockmesh_tests::router_endpoint(&run, Duration::from_secs(30))
            .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
        let session = flockmesh_tests::open_client(&endpoint).unwrap();
        let keys = Keys::new(&FleetName::new("default").unwrap());
        let cmds = flockmesh_tests::Recorder::new(&session, &keys.all_robot_cmds()).unwrap();
        let estops = flockmesh_tests::Recorder::new(&session, &keys.estop()).unwrap();
        let ids = ["uav1", "uav2", "uav3"];

        // Every agent is commanding.
        flockmesh_tests::wait_until(Duration::from_secs(20), "commands from every agent", || {
            let seen = cmds.snapshot();
            ids.iter()
                .all(|id| seen.iter().any(|(_, k, _)| k == &keys.robot_cmd(&aid(id))))
                .then_some(())
        })
        .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
        std::thread::sleep(Duration::from_millis(500));

        let mut cmd = flockmesh_tests::command("flockmesh-coordinator").unwrap();
        cmd.args([
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast-scouting",
        ])
        .args(["estop", "--reason", "mesh test"]);
        let out = flockmesh_tests::run(cmd, Duration::from_secs(20)).unwrap();
        assert!(out.status.success(), "{}", flockmesh_tests::describe(&out));

        let seen_at = flockmesh_tests::wait_until(Duration::from_secs(5), "the estop", || {
            estops.snapshot().first().map(|(t, _, _)| *t)
        })
        .unwrap();
        std::thread::sleep(Duration::from_millis(400));
        let all = cmds.snapshot();
        for id in ids {
            let key = keys.robot_cmd(&aid(id));
            let mine: Vec<(std::time::Instant, RobotCmd)> = all
                .iter()
                .filter(|(_, k, _)| *k == key)
                .filter_map(|(t, _, b)| decode::<RobotCmd>(b).ok().map(|c| (*t, c)))
                .collect();
            let stopped_at = mine
                .iter()
                .find(|(t, c)| *t >= seen_at && c.mode == CmdMode::Stop && is_zero(c))
                .map(|(t, _)| *t)
                .unwrap_or_else(|| panic!("{id} never sent a zero Stop command after the estop"));
            let delay = stopped_at.saturating_duration_since(seen_at);
            assert!(
                delay <= Duration::from_millis(100),
                "{id} stopped after {delay:?}"
            );
            for (t, c) in mine.iter().filter(|(t, _)| *t > stopped_at) {
                assert!(
                    c.mode == CmdMode::Stop && is_zero(c),
                    "{id} moved again {:?} after stopping: {c:?}",
                    t.saturating_duration_since(stopped_at)
                );
            }
        }
    }

    fn aid(id: &str) -> flockmesh_schemas::AgentId {
        flockmesh_schemas::AgentId::new(id).expect("valid id")
    }
}

mod failsafe {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Instant;

    use flockmesh_schemas::{
        decode, encode, AgentId, CmdMode, FleetName, Goal, Header, Keys, RobotCmd, RobotKind,
        RobotState, Stamp,
    };
    use zenoh::Wait;

    use super::*;

    const AGENT: &str = "uav1";

    fn agent_config(dir: &Path) -> PathBuf {
        let text = format!(
            "id = \"{AGENT}\"\nkind = \"uav\"\nfleet = \"default\"\nrate_hz = 50.0\n\
             driver = \"external\"\ntiming = \"realtime\"\nstaleness_s = 0.5\n\
             hold_after_s = 0.3\nstop_after_s = 1.0\n\n\
             [gains]\nd = 0.5\n\n[formation]\nkind = \"lattice\"\n\n\
             [limits]\nmax_speed = 1.0\n"
        );
        write_file(dir, "uav1.toml", &text).unwrap()
    }

    /// One agent against the test's fake robot, which publishes its state
    /// at 50 Hz and then falls silent: the agent's commands go Track →
    /// Hold after about hold_after_s → Stop after about stop_after_s, in
    /// that order and never back.
    #[test]
    fn losing_own_state_holds_then_stops() {
        let dir = tempfile::tempdir().unwrap();
        let config = agent_config(dir.path());
        let port = flockmesh_tests::free_port().unwrap();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let router = flockmesh_tests::open_router(port).unwrap();
        let keys = Keys::new(&FleetName::new("default").unwrap());
        let me = AgentId::new(AGENT).unwrap();
        let cmds = flockmesh_tests::Recorder::new(&router, &keys.robot_cmd(&me)).unwrap();

        let mut cmd = flockmesh_tests::command("flockmesh-agent").unwrap();
        cmd.arg("run").arg(&config).args([
            "--mode",
            "client",
            "--connect",
            &endpoint,
            "--no-multicast-scouting",
        ]);
        let agent = Process::spawn(cmd, dir.path(), "agent", None).unwrap();

        // The fake robot: state at 50 Hz until told to stop.
        let publishing = Arc::new(AtomicBool::new(true));
        let flag = publishing.clone();
        let state_key = keys.robot_state(&me);
        let robot_session = router.clone();
        let robot = std::thread::spawn(move || {
            let mut seq = 0u64;
            while flag.load(Ordering::Relaxed) {
                let nanos = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_nanos() as u64);
                let state = RobotState {
                    header: Header::new(me.clone(), seq, Stamp::UnixNanos(nanos)),
                    kind: RobotKind::Uav,
                    q: [0.5, 0.0, 1.0],
                    p: [0.0; 3],
                    yaw_rad: 0.0,
                    yaw_rate_rad_s: 0.0,
                    battery: None,
                    link: None,
                    settled: true,
                };
                if let Ok(bytes) = encode(&state) {
                    let _ = robot_session.put(state_key.as_str(), bytes).wait();
                }
                seq += 1;
                std::thread::sleep(Duration::from_millis(20));
            }
        });

        // A goal, so the agent tracks while its state is fresh.
        let goal = Goal {
            header: Header::new(AgentId::new("mission").unwrap(), 1, Stamp::UnixNanos(1)),
            q_r: [0.0, 0.0, 1.0],
            p_r: [0.0; 3],
            waypoints: Vec::new(),
            orientation: None,
        };
        let goal_bytes = encode(&goal).unwrap();
        flockmesh_tests::wait_until(Duration::from_secs(20), "the agent's first command", || {
            (!cmds.snapshot().is_empty()).then_some(())
        })
        .unwrap_or_else(|e| panic!("{e:#}\n{}", agent.logs()));
        router.put(keys.goal(), goal_bytes).wait().unwrap();
        let tracking =
            flockmesh_tests::wait_until(Duration::from_secs(5), "a Track command", || {
                cmds.snapshot().iter().find_map(|(t, _, b)| {
                    decode::<RobotCmd>(b)
                        .ok()
                        .filter(|c| c.mode == CmdMode::Track)
                        .map(|_| *t)
                })
            });
        tracking.unwrap_or_else(|e| panic!("{e:#}\n{}", agent.logs()));

        std::thread::sleep(Duration::from_millis(300));
        publishing.store(false, Ordering::Relaxed);
        robot.join().unwrap();
        let silent_from = Instant::now();
        std::thread::sleep(Duration::from_millis(2000));

        let after: Vec<(Duration, CmdMode)> = cmds
            .snapshot()
            .iter()
            .filter(|(t, _, _)| *t >= silent_from)
            .filter_map(|(t, _, b)| {
                decode::<RobotCmd>(b)
                    .ok()
                    .map(|c| (t.saturating_duration_since(silent_from), c.mode))
            })
            .collect();
        let first = |mode: CmdMode| after.iter().find(|(_, m)| *m == mode).map(|(d, _)| *d);
        let hold = first(CmdMode::Hold).unwrap_or_else(|| panic!("no Hold: {after:?}"));
        let stop = first(CmdMode::Stop).unwrap_or_else(|| panic!("no Stop: {after:?}"));
        assert!(
            hold < stop,
            "Hold at {hold:?} must come before Stop at {stop:?}"
        );
        // Approximate times: hold_after_s = 0.3 s, stop_after_s = 1.0 s.
        assert!(
            hold >= Duration::from_millis(150) && hold <= Duration::from_millis(600),
            "Hold after {hold:?}"
        );
        assert!(
            stop >= Duration::from_millis(800) && stop <= Duration::from_millis(1500),
            "Stop after {stop:?}"
        );
        // Never back to Track; after Stop only Stop.
        assert!(after
            .iter()
            .filter(|(d, _)| *d >= hold)
            .all(|(_, m)| *m != CmdMode::Track));
        assert!(after
            .iter()
            .filter(|(d, _)| *d >= stop)
            .all(|(_, m)| *m == CmdMode::Stop));
    }
}

mod launcher {
    use super::*;
    use flockmesh_tests::agents_mentioning;

    /// Launches a long realtime run of three agents, waits until all three
    /// run, stops the launcher with `stop`, and asserts that within
    /// `within` no `flockmesh-agent` with the run's config path is left.
    fn no_agent_left_after(stop: impl FnOnce(&Process) -> anyhow::Result<()>, within: Duration) {
        let dir = tempfile::tempdir().unwrap();
        let scenario =
            write_file(dir.path(), "long.toml", &mesh_scenario("long", 3, 60.0, "")).unwrap();
        let run = dir.path().join("run");
        let mut sim = launch(&scenario, "realtime", &run, &[]).unwrap();
        // The agents' config paths, in the folder the run writes until it
        // is complete (`<run>.partial-<pid>/agents/`).
        let needle = format!("{}.partial-", run.display());
        flockmesh_tests::wait_until(Duration::from_secs(30), "three agents running", || {
            (agents_mentioning(&needle).len() == 3).then_some(())
        })
        .unwrap_or_else(|e| panic!("{e:#}\n{}", sim.logs()));
        std::thread::sleep(Duration::from_millis(500));

        stop(&sim).unwrap();
        sim.wait(Duration::from_secs(15)).unwrap();
        let left = flockmesh_tests::wait_until(within, "no agent left", || {
            agents_mentioning(&needle).is_empty().then_some(())
        });
        assert!(
            left.is_ok(),
            "agents left behind: {:?}",
            agents_mentioning(&needle)
        );
    }

    /// SIGINT to the launcher stops every agent it spawned.
    #[test]
    fn sigint_leaves_no_agent_behind() {
        no_agent_left_after(Process::interrupt, Duration::from_secs(3));
    }

    /// SIGKILL to the launcher (no clean-up can run in it): the kernel's
    /// parent-death signal still stops every agent it spawned.
    #[test]
    fn sigkill_leaves_no_agent_behind() {
        no_agent_left_after(Process::kill, Duration::from_secs(5));
    }
}
