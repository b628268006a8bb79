//! `flockmesh-simbridge bench --quick` runs every part over real sessions
//! and processes and writes its JSON. Timings are not asserted (they
//! belong to the benchmark); what is asserted is what the figures must be
//! whatever the machine: the flat layout delivers every other pose, the
//! sharded one fewer, and each measurement produced samples.

use std::time::Duration;

use flockmesh_tests::{bin, command, run};

#[test]
fn the_quick_bench_runs_every_part_and_writes_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let mut cmd = command("flockmesh-simbridge").unwrap();
    cmd.args(["bench", "--quick", "--json"])
        .arg(&json)
        .arg("--work-dir")
        .arg(dir.path().join("runs"))
        .arg("--agent-bin")
        .arg(bin("flockmesh-agent").unwrap());
    let out = run(cmd, Duration::from_secs(300)).unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("| latency p50"), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["latency"]["raw"]["n"], 300, "{r}");
    assert_eq!(r["latency"]["mesh"]["n"], 300, "{r}");
    let rows = r["fan_in"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    for row in rows {
        let n = row["n"].as_f64().unwrap();
        // Flat: every other agent's pose, every tick, exactly.
        assert_eq!(row["flat_mean"].as_f64().unwrap(), n - 1.0, "{row}");
        // Sharded: at most the 9 cells' 36 UAVs.
        assert!(row["sharded_max"].as_f64().unwrap() <= 35.0, "{row}");
    }
    let big = &rows[2];
    assert!(big["sharded_mean"].as_f64().unwrap() < 0.25 * big["flat_mean"].as_f64().unwrap());
    for row in r["lockstep"].as_array().unwrap() {
        assert!(row["ticks"].as_u64().unwrap() > 0, "{row}");
        assert!(row["ticks_per_s"].as_f64().unwrap() > 0.0, "{row}");
    }
    // The scale rows: the spread fleet in every layout, side by side.
    let scale: Vec<&serde_json::Value> = r["lockstep"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|row| row["fleet"] == "groups")
        .collect();
    let layouts = |rows: &[&serde_json::Value]| -> Vec<(u64, bool)> {
        rows.iter()
            .map(|row| {
                (
                    row["layout"]["agents_per_process"].as_u64().unwrap(),
                    row["layout"]["sharded"].as_bool().unwrap(),
                )
            })
            .collect()
    };
    assert_eq!(
        layouts(&scale),
        [(1, false), (1, true), (10, false), (10, true)]
    );
    for row in &scale {
        assert_eq!(row["n"], 40, "{row}");
    }
    let realtime: Vec<&serde_json::Value> = r["realtime"].as_array().unwrap().iter().collect();
    assert_eq!(
        layouts(&realtime),
        [(1, false), (1, true), (10, false), (10, true)]
    );
    for row in &realtime {
        // 40 agents at 50 Hz for 3 s: about 6,000 periods.
        assert!(row["samples"].as_u64().unwrap() > 1000, "{row}");
    }
    let rss = r["agent"]["rss_max_mb"].as_f64().unwrap();
    assert!(rss > 1.0 && rss < 1000.0, "agent RSS {rss} MB");
}
