//! `flockmesh-coordinator record` against a live fleet: a shipped scenario
//! flown in realtime by real agent processes over Zenoh, recorded by the
//! real binary, and the recorded folder held to the simulation's run-folder
//! contract: the same files as a pure run of the same scenario, the same
//! CSV headers, one row per tick and agent in id order at `t = tick·dt`,
//! positions the fleet really flew (its own simulation's trajectory), the
//! same metrics keys, the plots. A second recording of the same fleet is
//! stopped by SIGINT and must still be a complete folder.
//!
//! Every wait is bounded by an event (a process exiting, a line in its
//! output), each with a generous timeout for a loaded machine.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_simbridge::run_folder::{files, RunFolder, TrajectoryRow};
use flockmesh_simbridge::runner::{run_pure, RunOptions};
use flockmesh_simbridge::scenario::Scenario;
use flockmesh_tests::tools::{python_modules_missing, read_mcap, MCAP_MODULES};
use flockmesh_tests::{
    command, describe, launch, read_events, router_endpoint, run, wait_until, workspace_root,
    EventKind, Process,
};

const SCENARIO: &str = "scenarios/6.1.5-uav-ugv.toml";
/// The fleet flies this long (s): past both recordings, even when the
/// machine is slow to start them.
const FLEET_S: &str = "30";
const TIMEOUT: Duration = Duration::from_secs(180);

fn scenario_path() -> PathBuf {
    workspace_root().join(SCENARIO)
}

/// `flockmesh-coordinator` as a client of the fleet's router.
fn station(endpoint: &str) -> std::process::Command {
    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.args([
        "--mode",
        "client",
        "--connect",
        endpoint,
        "--no-multicast-scouting",
    ]);
    cmd
}

/// The file names at the top of a folder.
fn names(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

fn header(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines().next().unwrap_or_default().to_owned()
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default()
}

/// Rows are ticks × agents, every agent in id order each tick, at
/// `t = tick·dt` (the scenario's rounding), ticks from 0.
fn check_rows(rows: &[TrajectoryRow], ids: &[String], ticks: u64, scenario: &Scenario) {
    assert_eq!(rows.len() as u64, ticks * ids.len() as u64, "rows");
    for (i, r) in rows.iter().enumerate() {
        let tick = (i / ids.len()) as u64;
        assert_eq!(r.tick, tick, "row {i}");
        assert_eq!(r.id, ids[i % ids.len()], "row {i}: id order");
        assert_eq!(r.t, scenario.time_of(tick), "row {i}: t = tick·dt");
    }
}

#[test]
fn a_recorded_flight_is_the_run_folder_its_simulation_writes() {
    let dir = tempfile::tempdir().unwrap();
    let path = scenario_path();
    let scenario = Scenario::load(&path).unwrap();
    let ids: Vec<String> = scenario.agents().iter().map(|a| a.id.clone()).collect();

    // The fleet: one agent process per robot, realtime, over Zenoh.
    let fleet_run = dir.path().join("fleet");
    let mut fleet = launch(&path, "realtime", &fleet_run, &["--duration", FLEET_S]).unwrap();
    let endpoint = router_endpoint(&fleet_run, Duration::from_secs(60))
        .unwrap_or_else(|e| panic!("{e:#}\n{}", fleet.logs()));

    // Two recordings at once: 3 s, and one stopped by SIGINT.
    let recorded = dir.path().join("recorded");
    let mut cmd = station(&endpoint);
    cmd.arg("record")
        .arg("--out")
        .arg(&recorded)
        .arg("--scenario")
        .arg(&path)
        .args(["--duration", "3", "--wait-s", "60"]);
    let mut recorder = Process::spawn(cmd, dir.path(), "record", None).unwrap();
    let stopped = dir.path().join("stopped");
    let mut cmd = station(&endpoint);
    cmd.arg("record")
        .arg("--out")
        .arg(&stopped)
        .arg("--scenario")
        .arg(&path)
        .args(["--duration", "60", "--wait-s", "60", "--no-plots"]);
    let mut interrupted = Process::spawn(cmd, dir.path(), "record-stopped", None).unwrap();

    let status = recorder
        .wait(TIMEOUT)
        .unwrap_or_else(|e| panic!("{e:#}\n{}", fleet.logs()));
    assert!(status.success(), "record: {status}\n{}", recorder.logs());
    wait_until(TIMEOUT, "the second recording's first row", || {
        std::fs::read_to_string(&interrupted.stderr)
            .ok()
            .filter(|s| s.contains("record: recording"))
    })
    .unwrap_or_else(|e| panic!("{e:#}\n{}", interrupted.logs()));
    interrupted.interrupt().unwrap();
    let status = interrupted.wait(TIMEOUT).unwrap();
    assert!(status.success(), "{status}\n{}", interrupted.logs());
    let status = fleet.wait(TIMEOUT).unwrap();
    assert!(status.success(), "the fleet: {status}\n{}", fleet.logs());

    // The simulation of the same scenario and duration.
    let pure = dir.path().join("pure");
    let options = RunOptions {
        plots: true,
        duration_s: Some(3.0),
        ..RunOptions::new(&pure)
    };
    run_pure(&scenario, &options).unwrap();

    // The folder opens with the simulation's reader (complete, every file
    // well formed) and has every file the simulation's has.
    let run = RunFolder::open(&recorded).unwrap_or_else(|e| panic!("{e}\n{}", recorder.logs()));
    let (ours, theirs) = (names(&recorded), names(&pure));
    let missing: Vec<&String> = theirs.difference(&ours).collect();
    assert!(missing.is_empty(), "missing {missing:?}; has {ours:?}");
    for name in theirs.iter().filter(|n| n.ends_with(".csv")) {
        assert_eq!(
            header(&recorded.join(name)),
            header(&pure.join(name)),
            "{name}"
        );
    }
    let plots: Vec<&String> = theirs.iter().filter(|n| n.ends_with(".png")).collect();
    assert!(plots.len() >= 3, "the simulation drew {plots:?}");
    for p in plots {
        let len = std::fs::metadata(recorded.join(p)).unwrap().len();
        assert!(len > 1000, "{p}: {len} bytes");
    }

    // One row per tick and agent, in id order, t = tick·dt.
    let ticks = 150;
    check_rows(&run.trajectory, &ids, ticks, &scenario);

    // run.mcap holds the same rows, at the flight's Unix time.
    let (modules, pip) = MCAP_MODULES;
    if !python_modules_missing("recorded run.mcap", modules, pip) {
        let m = read_mcap("summary", &recorded.join("run.mcap")).unwrap();
        for id in &ids {
            let poses = m["poses"][id].as_array().unwrap();
            assert_eq!(poses.len() as u64, ticks, "{id}");
            let first = run.trajectory.iter().find(|r| &r.id == id).unwrap();
            assert_eq!(poses[0][1].as_f64(), Some(first.q[0]), "{id}");
            // A flight is logged at its wall-clock time (after 2020).
            assert!(poses[0][0].as_u64().unwrap() > 1_577_836_800_000_000_000);
        }
        assert_eq!(m["channels"]["/scene"]["read"], ticks / 5);
    }
    assert_eq!(run.resolved.scenario.ticks, ticks);
    assert_eq!(run.series.len() as u64, ticks);
    assert_eq!(
        run.clusters.len() as u64,
        ticks * 2,
        "one row per tick and UGV"
    );

    // The fleet really flew what was recorded: every recorded position is
    // one the fleet's own run measured for that agent (the pose an agent
    // publishes is its measured state), and the UAVs moved.
    let flown = RunFolder::open(&fleet_run).unwrap();
    let mut path_of: BTreeMap<&str, Vec<&TrajectoryRow>> = BTreeMap::new();
    for r in &flown.trajectory {
        path_of.entry(r.id.as_str()).or_default().push(r);
    }
    let mut worst: f64 = 0.0;
    let mut matched: BTreeMap<&str, Vec<u64>> = BTreeMap::new();
    for r in &run.trajectory {
        let (d, tick) = path_of[r.id.as_str()]
            .iter()
            .map(|f| ((f.mq - r.q).norm(), f.tick))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
        worst = worst.max(d);
        matched.entry(r.id.as_str()).or_default().push(tick);
        assert_eq!((r.mq, r.mp), (r.q, r.p), "measured = true in the field");
    }
    assert!(
        worst < 0.02,
        "a recorded position {worst} m off the flown path"
    );
    for id in ids.iter().filter(|i| i.starts_with("uav")) {
        let rows: Vec<&TrajectoryRow> = run.trajectory.iter().filter(|r| r.id == *id).collect();
        let moved = (rows[rows.len() - 1].q - rows[0].q).norm();
        assert!(moved > 0.02, "{id} moved {moved} m in 3 s");
        // The 3 s recorded are about 3 s of the fleet's own clock.
        let m = &matched[id.as_str()];
        let span = m[m.len() - 1] as i64 - m[0] as i64;
        assert!(
            (50..=250).contains(&span),
            "{id}: 150 ticks recorded span {span} of the fleet's"
        );
    }

    // Clusters from the coordinator's assignment: every UAV served.
    let last: Vec<_> = run
        .clusters
        .iter()
        .filter(|c| c.tick == ticks - 1)
        .collect();
    let mut served: Vec<&String> = last.iter().flat_map(|c| c.members.iter()).collect();
    served.sort();
    assert_eq!(served, ["uav1", "uav2", "uav3"], "{last:?}");

    // The events bracket the run and carry the election as the UGVs follow it.
    let events = read_events(&recorded).unwrap();
    assert!(matches!(
        events.first().map(|e| &e.kind),
        Some(EventKind::RunStarted {
            ticks: 150,
            agents: 5,
            ..
        })
    ));
    assert!(matches!(
        events.last().map(|e| (e.tick, &e.kind)),
        Some((150, EventKind::RunFinished { ticks: 150 }))
    ));
    for ugv in ["ugv1", "ugv2"] {
        assert!(
            events
                .iter()
                .any(|e| matches!(&e.kind, EventKind::UgvAssignment { ugv: u, .. } if u == ugv)),
            "{ugv} follows no assignment: {events:?}"
        );
    }
    assert!(events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Coordinator { .. })));
    assert!(
        events.windows(2).all(|w| w[0].tick <= w[1].tick),
        "time order"
    );

    // metrics.json: the simulation's keys, section by section.
    let (ours, theirs) = (
        json(&recorded.join(files::METRICS)),
        json(&pure.join(files::METRICS)),
    );
    // `flight` is there only when a phase changed: a real one (a failsafe
    // hold on a starved machine) would add it to the recording alone.
    let phases = events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Phase { .. }));
    let mut our_keys = keys(&ours);
    if phases {
        our_keys.remove("flight");
    }
    assert_eq!(our_keys, keys(&theirs), "events: {events:?}");
    for k in keys(&theirs) {
        if ours[&k].is_object() && theirs[&k].is_object() {
            assert_eq!(keys(&ours[&k]), keys(&theirs[&k]), "metrics.json {k}");
        }
    }
    assert_eq!(ours["ticks"], 150);
    assert!(ours["formation"].is_object() && ours["clusters"].is_object());

    // The recording stopped by SIGINT: complete, and as long as it ran.
    let cut = RunFolder::open(&stopped).unwrap_or_else(|e| panic!("{e}\n{}", interrupted.logs()));
    let cut_ticks = cut.resolved.scenario.ticks;
    assert!(cut_ticks > 0 && cut_ticks < 3000, "{cut_ticks} ticks");
    check_rows(&cut.trajectory, &ids, cut_ticks, &scenario);
    let cut_events = read_events(&stopped).unwrap();
    assert!(matches!(
        cut_events.last().map(|e| &e.kind),
        Some(EventKind::RunFinished { ticks }) if *ticks == cut_ticks
    ));
    assert!(!names(&stopped).iter().any(|n| n.ends_with(".png")));
    assert!(
        interrupted.logs().contains("stopped by SIGINT"),
        "{}",
        interrupted.logs()
    );
}

/// Refused before anything starts, naming the flag or field and value: no
/// session is needed, and nothing is written.
#[test]
fn a_bad_duration_scenario_or_folder_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let refuse = |args: &[&str], needle: &str| {
        let mut cmd = command("flockmesh-coordinator").unwrap();
        // An endpoint nobody listens on: a refusal must not need the mesh.
        cmd.args([
            "--mode",
            "client",
            "--connect",
            "tcp/127.0.0.1:9",
            "--no-multicast-scouting",
        ])
        .arg("record")
        .arg("--out")
        .arg(&out)
        .args(args);
        let result = run(cmd, Duration::from_secs(30)).unwrap();
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(!result.status.success(), "{}", describe(&result));
        assert!(stderr.contains(needle), "{needle:?} not in\n{stderr}");
    };
    let path = scenario_path();
    let good = path.to_str().unwrap();
    refuse(
        &["--scenario", good, "--duration", "0"],
        "--duration = 0: must be > 0",
    );
    refuse(
        &["--scenario", good, "--duration", "-2"],
        "--duration = -2: must be > 0",
    );
    refuse(&["--scenario", good, "--wait-s", "0"], "--wait-s 0");
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("dt_s = 0.02", "dt_s = 0");
    std::fs::write(&bad, text).unwrap();
    refuse(&["--scenario", bad.to_str().unwrap()], "scenario.dt_s = 0");
    refuse(&["--scenario", "no-such.toml"], "no-such.toml: cannot read");
    assert!(
        names(dir.path()) == BTreeSet::from(["bad.toml".to_string()]),
        "nothing staged: {:?}",
        names(dir.path())
    );
    // A session open to other hosts (multicast scouting, no --lab) is
    // refused before the folder is staged.
    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.args(["--mode", "peer", "record", "--out"])
        .arg(&out)
        .args(["--scenario", good]);
    let result = run(cmd, Duration::from_secs(30)).unwrap();
    assert!(!result.status.success(), "{}", describe(&result));
    assert!(
        String::from_utf8_lossy(&result.stderr)
            .contains("refusing an unauthenticated Zenoh session"),
        "{}",
        describe(&result)
    );
    assert_eq!(names(dir.path()), BTreeSet::from(["bad.toml".to_string()]));
    // A folder that holds something is refused unless --force.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep"), "mine").unwrap();
    refuse(&["--scenario", good], "is not empty (use --force");
    assert_eq!(names(&out), BTreeSet::from(["keep".to_string()]));
}
