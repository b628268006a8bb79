//! Lockstep runs do not depend on how fast the machine is (issue: the
//! scale test diverged from pure on a busy 2-core machine). Each run here
//! is started through [`Starvation`]: the simbridge and every agent are
//! pinned to one core that two busy threads also spin on, so a tick takes
//! many times longer than it does on an idle machine, and longer than any
//! wall-clock bound an agent used to apply (hold after 0.5 s, proceed
//! without a pose after the tick timeout).
//!
//! Asserted: the starved run equals the pure run byte for byte, and with
//! kill / restart / pause / resume faults and a neighbour delay (which the
//! pure runner does not model) a starved run equals an unstarved one, with
//! every roster change on its fault's tick.

use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_tests::starve::Starvation;
use flockmesh_tests::{launch, mesh_scenario, read_events, write_file, EventKind, Process};

/// Longest a (starved) run of these tests may take.
const RUN_TIMEOUT: Duration = Duration::from_secs(400);
/// Busy threads on the mesh's core.
const HOGS: usize = 2;

fn finish(mut sim: Process, what: &str) {
    let status = sim
        .wait(RUN_TIMEOUT)
        .unwrap_or_else(|e| panic!("{what}: {e:#}"));
    assert!(status.success(), "{what}: {status}\n{}", sim.logs());
}

/// A starved run of `scenario` in `mode` into `run`.
fn run_starved(starve: &Starvation, scenario: &Path, mode: &str, run: &Path, extra: &[&str]) {
    let sim = starve
        .launch(scenario, mode, run, extra)
        .expect("launching the simbridge");
    assert!(
        starve.pinned(sim.id()).expect("affinity"),
        "the simbridge is not pinned to the starved core {}",
        starve.cpu()
    );
    finish(sim, &format!("starved {mode} run"));
}

fn run_plain(scenario: &Path, mode: &str, run: &Path, extra: &[&str]) {
    let sim = launch(scenario, mode, run, extra).expect("launching the simbridge");
    finish(sim, &format!("{mode} run"));
}

fn read(path: PathBuf) -> String {
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn first_difference(a: &str, b: &str) -> String {
    match a
        .lines()
        .zip(b.lines())
        .enumerate()
        .find(|(_, (x, y))| x != y)
    {
        Some((i, (x, y))) => format!("line {}:\n  {x}\n  {y}", i + 1),
        None => format!("{} vs {} lines", a.lines().count(), b.lines().count()),
    }
}

/// Three UGVs electing a coordinator and twelve UAVs, starved: the run is
/// the pure run's, trajectory and clusters.
#[test]
fn a_starved_lockstep_run_equals_the_pure_run() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = flockmesh_tests::workspace_root().join("scenarios/coord-3ugv-12uav.toml");
    let (pure, mesh) = (dir.path().join("pure"), dir.path().join("mesh"));
    run_plain(&scenario, "pure", &pure, &["--duration", "2"]);
    let starve = Starvation::start(HOGS).expect("hogs");
    run_starved(&starve, &scenario, "lockstep", &mesh, &["--duration", "2"]);
    drop(starve);
    for file in ["trajectory.csv", "clusters.csv"] {
        let (a, b) = (read(pure.join(file)), read(mesh.join(file)));
        assert!(a.lines().count() > 100, "{file} too short");
        assert!(
            a == b,
            "{file}: the starved mesh run differs from pure: {}",
            first_difference(&a, &b)
        );
    }
}

/// Faults and a 3-tick neighbour delay: the kill, restart, pause and
/// resume change the roster on their own ticks, and a starved run writes
/// the same trajectory and events as an unstarved one.
#[test]
fn faults_land_on_their_ticks_whatever_the_load() {
    let dir = tempfile::tempdir().unwrap();
    let faults = "[[faults]]\nt_s = 0.6\nkind = \"kill\"\nagent = \"uav2\"\n\n\
                  [[faults]]\nt_s = 1.2\nkind = \"restart\"\nagent = \"uav2\"\n\n\
                  [[faults]]\nt_s = 0.8\nkind = \"pause\"\nagent = \"uav4\"\n\n\
                  [[faults]]\nt_s = 1.6\nkind = \"resume\"\nagent = \"uav4\"\n";
    let text = mesh_scenario("faults", 6, 2.5, faults)
        .replace("neighbour_delay_ticks = 0", "neighbour_delay_ticks = 3");
    let scenario = write_file(dir.path(), "faults.toml", &text).unwrap();
    let (plain, starved) = (dir.path().join("plain"), dir.path().join("starved"));
    run_plain(&scenario, "lockstep", &plain, &[]);
    let starve = Starvation::start(HOGS).expect("hogs");
    run_starved(&starve, &scenario, "lockstep", &starved, &[]);
    drop(starve);

    for file in ["trajectory.csv", "events.jsonl"] {
        let (a, b) = (read(plain.join(file)), read(starved.join(file)));
        assert!(
            a == b,
            "{file}: the starved run differs: {}",
            first_difference(&a, &b)
        );
    }
    // Every roster change on its fault's tick (dt 0.02 s).
    let events = read_events(&plain).unwrap();
    let at = |kind: &str, id: &str| -> Vec<u64> {
        events
            .iter()
            .filter(|e| match &e.kind {
                EventKind::AgentLeft { id: who } => kind == "agent_left" && who == id,
                EventKind::AgentJoined { id: who } => kind == "agent_joined" && who == id,
                _ => false,
            })
            .map(|e| e.tick)
            .collect()
    };
    assert_eq!(at("agent_left", "uav2"), vec![30], "{events:?}");
    assert_eq!(at("agent_joined", "uav2"), vec![60], "{events:?}");
    assert_eq!(at("agent_left", "uav4"), vec![40], "{events:?}");
    assert_eq!(at("agent_joined", "uav4"), vec![80], "{events:?}");
    // And the others used the rejoined agents again (3 ticks later).
    let traj = flockmesh_tests::read_trajectory(&plain.join("trajectory.csv")).unwrap();
    let last = traj.iter().map(|r| r.tick).max().unwrap();
    for r in traj.iter().filter(|r| r.tick == last && r.id == "uav1") {
        for back in ["uav2", "uav4"] {
            assert!(
                r.neighbours.iter().any(|n| n == back),
                "uav1 does not use {back} at the end: {:?}",
                r.neighbours
            );
        }
    }
}
