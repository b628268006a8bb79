//! The run folder read back: every reader gives exactly what the run
//! recorded (floats bit for bit), `resolved.json` re-serialises to the same
//! bytes for every shipped scenario, and a malformed file is an error that
//! names the file, the line and the column.

mod common;

use std::path::Path;

use flockmesh_simbridge::metrics::compute;
use flockmesh_simbridge::run_folder::{
    files, read_events, read_resolved, read_trajectory, write_run, ReadError, RunFolder,
    StageError, Staged, INCOMPLETE,
};
use flockmesh_simbridge::runner::simulate;
use flockmesh_simbridge::scenario::{ResolvedScenario, Scenario};

fn shipped(name: &str) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    Scenario::load(root.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A fleet with UGVs, goal waypoints, an orientation reference and a moving
/// obstacle exercises every file of the folder.
#[test]
fn reading_a_folder_gives_back_exactly_what_the_run_recorded() {
    for name in ["6.2.4.2-real-moving-obstacle.toml", "coord-3ugv-12uav.toml"] {
        let scenario = shipped(name).with_duration(3.0).unwrap();
        let run = simulate(&scenario).unwrap();
        let metrics = compute(&scenario, &run);
        let dir = tempfile::tempdir().unwrap();
        write_run(dir.path(), &scenario, &run, &metrics).unwrap();
        let folder = RunFolder::open(dir.path()).unwrap();

        assert_eq!(
            folder.resolved,
            scenario.resolved(),
            "{name}: resolved.json"
        );
        assert_eq!(folder.events, run.events, "{name}: events.jsonl");
        assert!(!folder.events.is_empty(), "{name}: no events to compare");

        let n = run.agents.len();
        assert_eq!(folder.trajectory.len(), run.ticks.len() * n, "{name}");
        for (row, (k, a)) in folder
            .trajectory
            .iter()
            .zip(run.ticks.iter().flat_map(|t| (0..n).map(move |a| (t, a))))
        {
            let rec = &k.agents[a];
            let at = format!("{name}: tick {} {}", k.tick, row.id);
            assert_eq!((row.tick, row.t), (k.tick, k.t), "{at}");
            assert_eq!(
                (&row.id, row.kind),
                (&run.agents[a].id, run.agents[a].kind),
                "{at}"
            );
            assert_eq!(
                (row.q, row.p, row.mq, row.mp),
                (rec.q, rec.p, rec.mq, rec.mp),
                "{at}"
            );
            let (got, want) = (&row.terms, &rec.terms);
            assert_eq!(
                [got.grad, got.cons, got.int, got.beta, got.gamma, got.delta],
                [want.grad, want.cons, want.int, want.beta, want.gamma, want.delta],
                "{at}"
            );
            assert_eq!((row.u, row.safe), (rec.u, Some(rec.safe)), "{at}");
            let neighbours: Vec<&str> = rec.neighbours.iter().map(|n| &**n).collect();
            assert_eq!(row.neighbours, neighbours, "{at}");
        }

        let s = &metrics.series;
        assert_eq!(folder.series.len(), s.t.len(), "{name}: series.csv");
        for (k, row) in folder.series.iter().enumerate() {
            assert_eq!(row.t, s.t[k]);
            assert_eq!(row.goal_error_m, s.goal_error_m[k]);
            assert_eq!(row.orientation_error_deg, s.orientation_error_deg[k]);
            assert_eq!(
                row.min_inter_agent_distance_m,
                s.min_inter_agent_distance_m[k]
            );
        }

        let clusters: usize = run.ticks.iter().map(|t| t.clusters.len()).sum();
        assert_eq!(folder.clusters.len(), clusters, "{name}: clusters.csv");
        for (row, want) in folder
            .clusters
            .iter()
            .zip(run.ticks.iter().flat_map(|t| &t.clusters))
        {
            assert_eq!(row.centre, want.centre, "{name}: cluster of {}", row.ugv);
            let members: Vec<&str> = want.members.iter().map(|&m| &*run.agents[m].id).collect();
            assert_eq!(row.members, members);
        }
        let moving = scenario
            .obstacles()
            .iter()
            .filter(|o| o.is_moving())
            .count();
        assert_eq!(
            folder.obstacles.len(),
            moving * run.ticks.len(),
            "{name}: obstacles.csv"
        );
    }
}

/// `resolved.json` is typed both ways: for every shipped scenario it reads
/// back into a `ResolvedScenario` that writes the very same bytes.
#[test]
fn every_shipped_resolved_scenario_reads_back_to_the_same_bytes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut seen = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let scenario = Scenario::load(&path).unwrap();
        let text = serde_json::to_string_pretty(&scenario.resolved()).unwrap();
        let back: ResolvedScenario =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            serde_json::to_string_pretty(&back).unwrap(),
            text,
            "{}",
            path.display()
        );
        seen += 1;
    }
    assert!(
        seen >= 30,
        "only {seen} scenarios found in {}",
        root.display()
    );
}

fn written_folder() -> tempfile::TempDir {
    let scenario = common::scenario(common::FOUR_UAVS);
    let run = simulate(&scenario).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path(), &scenario, &run, &compute(&scenario, &run)).unwrap();
    dir
}

fn malformed(err: ReadError) -> (String, u64, String) {
    match err {
        ReadError::Malformed { path, line, reason } => (
            path.file_name().unwrap().to_string_lossy().into_owned(),
            line,
            reason,
        ),
        other => panic!("not a malformed-file error: {other}"),
    }
}

#[test]
fn a_malformed_file_is_an_error_naming_the_file_line_and_column() {
    let dir = written_folder();
    let traj = dir.path().join(files::TRAJECTORY);
    let text = std::fs::read_to_string(&traj).unwrap();
    // Line 3 is the second agent's first row; its `vy` is the 9th field.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut fields: Vec<&str> = lines[2].split(',').collect();
    fields[8] = "fast";
    lines[2] = fields.join(",");
    std::fs::write(&traj, lines.join("\n") + "\n").unwrap();
    let (file, line, reason) = malformed(read_trajectory(&traj).unwrap_err());
    assert_eq!((file.as_str(), line), (files::TRAJECTORY, 3));
    assert!(
        reason.contains("`vy`") && reason.contains("`fast`"),
        "{reason}"
    );

    // A column gone is named.
    let cut = text.replacen("mvx,", "", 1);
    std::fs::write(&traj, cut).unwrap();
    let (_, line, reason) = malformed(read_trajectory(&traj).unwrap_err());
    assert_eq!(line, 1);
    assert!(reason.contains("`mvx`"), "{reason}");

    // An event line that is not an event.
    let events = dir.path().join(files::EVENTS);
    let mut text = std::fs::read_to_string(&events).unwrap();
    text.push_str("{\"t\": 1.0, \"tick\": 20, \"kind\": \"teleported\"}\n");
    std::fs::write(&events, &text).unwrap();
    let (file, line, reason) = malformed(read_events(&events).unwrap_err());
    assert_eq!(
        (file.as_str(), line),
        (files::EVENTS, text.lines().count() as u64)
    );
    assert!(reason.contains("teleported"), "{reason}");

    // resolved.json with a field of the wrong type.
    let resolved = dir.path().join(files::RESOLVED);
    let text = std::fs::read_to_string(&resolved).unwrap();
    let broken = text.replacen("\"seed\": ", "\"seed\": \"many\", \"was\": ", 1);
    std::fs::write(&resolved, broken).unwrap();
    let (file, _, reason) = malformed(read_resolved(&resolved).unwrap_err());
    assert_eq!(file, files::RESOLVED);
    assert!(reason.contains("many"), "{reason}");
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let dir = written_folder();
    std::fs::remove_file(dir.path().join(files::SERIES)).unwrap();
    let err = RunFolder::open(dir.path()).unwrap_err();
    assert!(matches!(err, ReadError::Io { .. }), "{err}");
    assert!(err.to_string().contains(files::SERIES), "{err}");
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    out.sort();
    out
}

#[test]
fn a_staged_folder_appears_only_when_committed_and_replaces_the_old_one_whole() {
    let parent = tempfile::tempdir().unwrap();
    let target = parent.path().join("run");
    let scenario = common::scenario(common::TWO_UAVS);
    let run = simulate(&scenario).unwrap();
    let metrics = compute(&scenario, &run);

    // First run: into an absent folder.
    let stage = Staged::begin(&target, false).unwrap();
    let pid = std::process::id();
    assert_eq!(
        stage.dir(),
        parent.path().join(format!("run.partial-{pid}"))
    );
    write_run(stage.dir(), &scenario, &run, &metrics).unwrap();
    assert!(!target.exists(), "visible before it is complete");
    assert!(matches!(
        RunFolder::open(stage.dir()).unwrap_err(),
        ReadError::Incomplete { .. }
    ));
    assert_eq!(stage.commit().unwrap(), target);
    RunFolder::open(&target).unwrap();
    assert!(!target.join(INCOMPLETE).exists());
    assert_eq!(names(parent.path()), ["run"]);

    // A second run is refused without replace, before anything is created.
    std::fs::write(target.join("stale.png"), "old").unwrap();
    let err = Staged::begin(&target, false).unwrap_err();
    assert!(matches!(err, StageError::NotEmpty { .. }), "{err}");
    assert_eq!(names(parent.path()), ["run"]);

    // With replace: nothing of the first run remains.
    let stage = Staged::begin(&target, true).unwrap();
    std::fs::write(stage.dir().join("new.txt"), "new").unwrap();
    stage.commit().unwrap();
    assert_eq!(names(&target), ["new.txt"]);
    assert_eq!(names(parent.path()), ["run"]);
}

#[test]
fn a_stage_dropped_before_commit_says_the_run_stopped() {
    let parent = tempfile::tempdir().unwrap();
    let target = parent.path().join("run");
    let stage = Staged::begin(&target, false).unwrap();
    let partial = stage.dir().to_path_buf();
    drop(stage);
    assert!(!target.exists());
    let marker = std::fs::read_to_string(partial.join(INCOMPLETE)).unwrap();
    assert!(
        marker.contains(&format!("pid = {}", std::process::id())),
        "{marker}"
    );
    assert!(marker.contains("stopped_unix_s = "), "{marker}");
    let err = RunFolder::open(&partial).unwrap_err().to_string();
    assert!(err.contains("an incomplete run folder"), "{err}");
    assert!(err.contains("stopped_unix_s"), "{err}");

    // A file where the folder should be is refused by name.
    std::fs::write(&target, "a file").unwrap();
    let err = Staged::begin(&target, true).unwrap_err();
    assert!(matches!(err, StageError::NotAFolder { .. }), "{err}");
}
