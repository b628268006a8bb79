//! `run.mcap` read back by an independent reader, the Python `mcap`
//! package (with `mcap-protobuf-support` decoding every message by the
//! schemas the file carries): the channels, schemas and counts against
//! `trajectory.csv` and `events.jsonl`, the positions value for value; and
//! a run killed mid-way leaves a file whose complete chunks a reader
//! recovers.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Context, Result};
use flockmesh_simbridge::runner::{run_pure, RunOptions};
use flockmesh_simbridge::Scenario;
use flockmesh_tests::tools::{python_modules_missing, read_mcap, MCAP_MODULES};
use flockmesh_tests::{read_events, read_trajectory, wait_until, workspace_root};
use serde_json::Value;

const MODULES: &[&str] = MCAP_MODULES.0;
const PIP: &str = MCAP_MODULES.1;

#[test]
fn run_mcap_holds_the_run_as_trajectory_csv_does() -> Result<()> {
    if python_modules_missing("run_mcap_holds_the_run", MODULES, PIP) {
        return Ok(());
    }
    let path = workspace_root().join("scenarios/6.1.5-uav-ugv.toml");
    let scenario = Scenario::load(&path)?.with_duration(10.0)?;
    let tmp = tempfile::tempdir()?;
    let summary = run_pure(&scenario, &RunOptions::new(tmp.path().join("run")))?;
    let dir = summary.run_dir;
    let rows = read_trajectory(&dir.join("trajectory.csv"))?;
    let events = read_events(&dir)?;
    let m = read_mcap("summary", &dir.join("run.mcap"))?;

    let ids: Vec<String> = {
        let mut ids: Vec<String> = rows.iter().map(|r| r.id.clone()).collect();
        ids.sort();
        ids.dedup();
        ids
    };
    assert_eq!(ids.len(), 5, "{ids:?}");
    let ticks = rows.len() / ids.len();
    assert_eq!(ticks, 500);

    // Channels and schemas: the well-known ones, a channel per robot.
    let channels = m["channels"].as_object().context("channels")?;
    let mut expected: BTreeMap<String, &str> = BTreeMap::new();
    expected.insert("/scene".into(), "foxglove.SceneUpdate");
    expected.insert("/scene/world".into(), "foxglove.SceneUpdate");
    expected.insert("/tf".into(), "foxglove.FrameTransforms");
    expected.insert("/events".into(), "foxglove.Log");
    expected.insert("/clusters".into(), "clusters.Clusters");
    for id in &ids {
        expected.insert(format!("/robot/{id}/pose"), "foxglove.PoseInFrame");
        expected.insert(format!("/robot/{id}/measured"), "foxglove.PoseInFrame");
        expected.insert(format!("/robot/{id}/state"), "robotstate.RobotState");
    }
    let got: BTreeMap<String, &str> = channels
        .iter()
        .map(|(t, c)| (t.clone(), c["schema"].as_str().unwrap_or("")))
        .collect();
    assert_eq!(got, expected);
    for (topic, c) in channels {
        assert_eq!(c["schema_encoding"], "protobuf", "{topic}");
        assert_eq!(c["message_encoding"], "protobuf", "{topic}");
        // The summary's statistics agree with what the reader found.
        assert_eq!(c["stats_count"], c["read"], "{topic}");
    }

    // Counts against the CSV: a message per robot and tick, one scene
    // update and one transform set per tick, one Log per event.
    for id in &ids {
        for ch in ["pose", "measured", "state"] {
            assert_eq!(
                channels[&format!("/robot/{id}/{ch}")]["read"],
                ticks as u64,
                "{id} {ch}"
            );
        }
    }
    // The scene's decorations at 10 Hz (every 5th tick at 50 Hz).
    assert_eq!(channels["/scene"]["read"], ticks as u64 / 5);
    assert_eq!(channels["/tf"]["read"], ticks as u64);
    assert_eq!(channels["/clusters"]["read"], ticks as u64);
    assert_eq!(channels["/events"]["read"], events.len() as u64);
    // Obstacles and goal: once a second at least, not every tick.
    let world = channels["/scene/world"]["read"].as_u64().unwrap();
    assert!((10..ticks as u64 / 4).contains(&world), "{world}");

    // Every position, value for value, at its tick's time.
    let poses = m["poses"].as_object().context("poses")?;
    for id in &ids {
        let mine: Vec<_> = rows.iter().filter(|r| &r.id == id).collect();
        let recorded = poses[id].as_array().context("pose list")?;
        assert_eq!(recorded.len(), mine.len());
        for (row, p) in mine.iter().zip(recorded) {
            let t_ns = (row.t * 1e9).round() as u64;
            assert_eq!(p[0].as_u64(), Some(t_ns), "{id} tick {}", row.tick);
            for k in 0..3 {
                assert_eq!(p[k + 1].as_f64(), Some(row.q[k]), "{id} tick {}", row.tick);
            }
        }
        // The state carries the safety correction and the neighbours.
        let states = m["states"][id].as_array().context("states")?;
        for (row, s) in mine.iter().zip(states) {
            assert_eq!(s[0].as_u64(), Some(row.tick));
            let safe = row.safe.context("safe column")?;
            assert_eq!(s[1].as_f64(), Some(safe[0]));
            assert_eq!(s[4].as_f64(), Some(row.terms.grad[0]));
            assert_eq!(s[5].as_u64(), Some(row.neighbours.len() as u64));
        }
    }

    // The scene has an entity per robot, the links and the clusters.
    let entities: Vec<&str> = m["scene_entities"]
        .as_array()
        .context("entities")?
        .iter()
        .filter_map(|e| e.as_str())
        .collect();
    let mut want: Vec<String> = ids.iter().map(|id| format!("robot/{id}")).collect();
    want.push("links".into());
    want.push("clusters".into());
    assert_eq!(entities, want);
    // Events carry their events.jsonl line.
    let first = m["events"][0]["message"].as_str().context("event")?;
    assert_eq!(
        serde_json::from_str::<Value>(first)?,
        serde_json::to_value(&events[0])?
    );
    assert_eq!(m["library"], "flockmesh 0.1.0");
    Ok(())
}

#[test]
fn a_killed_run_leaves_a_run_mcap_a_reader_recovers() -> Result<()> {
    if python_modules_missing("a_killed_run_leaves_a_run_mcap", MODULES, PIP) {
        return Ok(());
    }
    let tmp = tempfile::tempdir()?;
    let out = tmp.path().join("run");
    let scenario = workspace_root().join("scenarios/6.1.5-uav-ugv.toml");
    let run = flockmesh_tests::launch(&scenario, "pure", &out, &["--duration", "3600"])?;
    // Once a few chunks are on disk, kill it without a chance to clean up.
    let mcap = wait_until(
        Duration::from_secs(120),
        "run.mcap past a few chunks",
        || {
            let partial = flockmesh_tests::partial_run_dir(&out)?;
            let file = partial.join("run.mcap");
            let len = std::fs::metadata(&file).ok()?.len();
            (len > 600_000).then_some(file)
        },
    )?;
    run.kill()?;
    drop(run);
    let r = read_mcap("recover", &mcap)?;
    let topics = r["topics"].as_object().context("topics")?;
    let poses: Vec<u64> = topics
        .iter()
        .filter(|(t, _)| t.ends_with("/pose"))
        .map(|(_, n)| n.as_u64().unwrap_or(0))
        .collect();
    assert_eq!(poses.len(), 5, "{topics:?}");
    // Every robot's poses survive up to the last complete chunk (within a
    // tick of each other: a chunk may end mid-tick).
    let (lo, hi) = (*poses.iter().min().unwrap(), *poses.iter().max().unwrap());
    assert!(lo > 50 && hi - lo <= 1, "{poses:?}");
    // The scene at a fifth of the rate, as far.
    assert!(
        topics["/scene"].as_u64().unwrap_or(0) * 5 + 5 >= lo,
        "{topics:?}"
    );
    Ok(())
}
