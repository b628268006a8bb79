//! What `run.mcap` costs a pure run: the same scenarios run with and
//! without the MCAP writer, interleaved (A B A B ...) so the machine's
//! noise falls on both alike, and the median wall time of each compared.
//! Also the file sizes per minute of simulated flight.
//!
//! ```text
//! cargo bench -p flockmesh-simbridge --bench recording [-- --quick] [-- --json FILE]
//! ```
//!
//! Goal (issue: recording): with / without ≤ 1.2.

use std::path::Path;
use std::time::Instant;

use flockmesh_simbridge::runner::{run_pure, RunOptions};
use flockmesh_simbridge::Scenario;

/// A UAV lattice of `n` at 0.5 m, `seconds` long (the pure-runner bench's
/// fleet), with `ugvs` UGVs so clusters are recorded too.
fn scenario(n: usize, ugvs: usize, seconds: f64) -> Scenario {
    let mut text = format!(
        "[scenario]\nname = \"rec-{n}\"\ndt_s = 0.02\nduration_s = {seconds:?}\n\
         neighbour_delay_ticks = 1\n[limits.uav]\nmax_speed = 1.0\n\n\
         [goal]\nq = [3.0, 2.0, 1.0]\np = [0.0, 0.0, 0.0]\n\n"
    );
    if ugvs > 0 {
        text.push_str("[ugv]\nd_ugv = 0.5\n\n");
    }
    let side = (n as f64).sqrt().ceil() as usize;
    for i in 0..n {
        text.push_str(&format!(
            "[[agents]]\nid = \"uav{i:03}\"\nkind = \"uav\"\nq = [{:?}, {:?}, 1.0]\n\n",
            (i % side) as f64 * 0.5,
            (i / side) as f64 * 0.5,
        ));
    }
    for i in 0..ugvs {
        text.push_str(&format!(
            "[[agents]]\nid = \"ugv{i}\"\nkind = \"ugv\"\nq = [{:?}, -1.0, 0.0]\n\n",
            i as f64 * 1.5,
        ));
    }
    Scenario::from_toml_str(&text, "bench").expect("bench scenario")
}

fn size(path: &Path) -> u64 {
    std::fs::metadata(path).map(|m| m.len()).unwrap_or(0)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let json = args
        .iter()
        .position(|a| a == "--json")
        .and_then(|i| args.get(i + 1).cloned());
    let reps = if quick { 3 } else { 7 };
    let seconds = if quick { 20.0 } else { 60.0 };
    let work = tempfile::tempdir().expect("temp dir");
    let mut rows = Vec::new();
    println!("| fleet | simulated | without run.mcap | with | ratio (goal ≤ 1.2) | run.mcap per min | trajectory.csv per min |");
    println!("|---|---|---|---|---|---|---|");
    for (n, ugvs) in [(10usize, 2usize), (50, 0)] {
        let s = scenario(n, ugvs, seconds);
        let (mut without, mut with) = (Vec::new(), Vec::new());
        let (mut mcap_bytes, mut csv_bytes) = (0, 0);
        for rep in 0..reps {
            for mcap in [false, true] {
                let dir = work.path().join(format!("n{n}-{rep}-{mcap}"));
                let options = RunOptions {
                    mcap,
                    ..RunOptions::new(&dir)
                };
                let started = Instant::now();
                let summary = run_pure(&s, &options).expect("pure run");
                let wall = started.elapsed().as_secs_f64();
                if mcap {
                    with.push(wall);
                    mcap_bytes = size(&summary.run_dir.join("run.mcap"));
                } else {
                    without.push(wall);
                    csv_bytes = size(&summary.run_dir.join("trajectory.csv"));
                }
                std::fs::remove_dir_all(&summary.run_dir).ok();
            }
        }
        let (a, b) = (median(&mut without), median(&mut with));
        let per_min = |bytes: u64| bytes as f64 / (seconds / 60.0) / 1e6;
        println!(
            "| {n} UAVs + {ugvs} UGVs, 50 Hz | {seconds} s | {a:.3} s | {b:.3} s | {:.2} | {:.1} MB | {:.1} MB |",
            b / a,
            per_min(mcap_bytes),
            per_min(csv_bytes)
        );
        rows.push(serde_json::json!({
            "uavs": n, "ugvs": ugvs, "simulated_s": seconds, "repetitions": reps,
            "without_s_median": a, "with_s_median": b, "ratio": b / a,
            "mcap_mb_per_min": per_min(mcap_bytes), "trajectory_csv_mb_per_min": per_min(csv_bytes),
        }));
    }
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&rows).unwrap() + "\n")
            .expect("write json");
    }
}
