//! The `flockmesh-simbridge` binary end to end.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use flockmesh_simbridge::run_folder::{files, ReadError, RunFolder, INCOMPLETE};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flockmesh-simbridge"))
}

#[test]
fn run_writes_the_run_folder_and_prints_the_summary() {
    let (dir, scenario) = common::write_temp("four.toml", common::FOUR_UAVS);
    let out = dir.path().join("out");
    let output = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--out")
        .arg(&out)
        .args(["--no-plots", "--duration", "0.5", "--seed", "11"])
        .output()
        .expect("run the binary");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for name in [
        "trajectory.csv",
        "series.csv",
        "resolved.json",
        "events.jsonl",
        "metrics.json",
    ] {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("read"))
            .expect("metrics.json parses");
    assert_eq!(metrics["ticks"], 25);
    let checks = metrics["checks"].as_array().expect("checks");
    assert_eq!(checks.len(), 2);
    assert_eq!(checks[0]["name"], "goal_error_final_max_m");
    assert_eq!(checks[0]["passed"], true);
    // min_inter_agent_distance_min_m = 1000 cannot hold: printed, not fatal.
    assert_eq!(checks[1]["passed"], false);
    assert!(stdout.contains("PASS goal_error_final_max_m"), "{stdout}");
    assert!(
        stdout.contains("FAIL min_inter_agent_distance_min_m"),
        "{stdout}"
    );
    assert!(stdout.contains("real-time factor"), "{stdout}");
    // The overrides reached the resolved scenario.
    let resolved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("resolved.json")).expect("read"))
            .expect("resolved.json parses");
    assert_eq!(resolved["scenario"]["seed"], 11);
    assert_eq!(resolved["scenario"]["ticks"], 25);
}

/// Every file under `dir`, as paths relative to it, sorted.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("read_dir") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).expect("under dir");
                out.push(rel.display().to_string());
            }
        }
    }
    out.sort();
    out
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    out.sort();
    out
}

#[test]
fn run_refuses_a_non_empty_folder_unless_forced_and_force_replaces_all_of_it() {
    let (dir, scenario) = common::write_temp("two.toml", common::TWO_UAVS);
    let out = dir.path().join("out");
    // A previous (mesh) run's folder, with files a pure run does not write.
    std::fs::create_dir_all(out.join("agents")).expect("mkdir");
    std::fs::create_dir_all(out.join("logs")).expect("mkdir");
    let stale = [
        "keep.txt",
        "paths.png",
        "timing.json",
        "trajectory.csv",
        "agents/uav9.toml",
        "logs/uav9.log",
        "logs/pids",
    ];
    for name in stale {
        std::fs::write(out.join(name), "stale").expect("write");
    }
    let refused = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--out")
        .arg(&out)
        .arg("--no-plots")
        .output()
        .expect("run");
    assert_eq!(refused.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("is not empty"));
    // Refused before anything was written: the folder as it was, no sibling.
    assert_eq!(tree(&out).len(), stale.len());
    assert_eq!(names(dir.path()), ["out", "two.toml"]);

    let forced = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--out")
        .arg(&out)
        .args(["--force", "--duration", "0.5"])
        .output()
        .expect("run");
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    // Nothing of the old run remains: only the new run's files and plots.
    let all = tree(&out);
    let (plots, data): (Vec<&String>, Vec<&String>) = all.iter().partition(|n| n.ends_with(".png"));
    assert_eq!(
        data,
        [
            "events.jsonl",
            "metrics.json",
            "resolved.json",
            "run.mcap",
            "series.csv",
            "trajectory.csv"
        ]
    );
    assert!(plots.iter().any(|p| *p == "paths.png"), "{all:?}");
    for plot in plots {
        let bytes = std::fs::read(out.join(plot)).expect("png");
        assert!(
            bytes.starts_with(b"\x89PNG"),
            "{plot} is not the new run's plot"
        );
    }
    // No partial or set-aside folder is left beside it.
    assert_eq!(names(dir.path()), ["out", "two.toml"]);
    RunFolder::open(&out).expect("the new run folder reads");
}

#[test]
fn a_killed_run_leaves_a_folder_that_says_it_is_incomplete() {
    let (dir, scenario) = common::write_temp("four.toml", common::FOUR_UAVS);
    let out = dir.path().join("out");
    // Long enough (5 x 10^5 ticks) that it is still writing when it is killed.
    let mut child = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure", "--no-plots", "--duration", "10000"])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the binary");
    let partial = dir.path().join(format!("out.partial-{}", child.id()));
    let trajectory = partial.join(files::TRAJECTORY);
    // The event: trajectory.csv has rows on disk (its 64 KiB buffer was
    // flushed at least once), so the run is writing.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let written = std::fs::metadata(&trajectory).map_or(0, |m| m.len());
        if written > 64 * 1024 {
            break;
        }
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("the run ended ({status}) before it was seen writing");
        }
        assert!(
            Instant::now() < deadline,
            "{} not written within 60 s",
            trajectory.display()
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert!(!status.success(), "killed, not finished: {status}");

    // The run folder itself never appeared; the partial one says what it is.
    assert!(!out.exists(), "{} exists after a killed run", out.display());
    let marker = std::fs::read_to_string(partial.join(INCOMPLETE)).expect("marker");
    assert!(
        marker.contains(&format!("pid = {}", child.id())),
        "{marker}"
    );
    assert!(marker.contains("started_unix_s = "), "{marker}");
    // The CSV is cut wherever the kill landed; the marker says not to trust it.
    assert!(!partial.join(files::METRICS).exists());

    let err = RunFolder::open(&partial).expect_err("an incomplete folder is refused");
    assert!(matches!(err, ReadError::Incomplete { .. }), "{err}");
    let text = err.to_string();
    assert!(text.contains("an incomplete run folder"), "{text}");
    assert!(text.contains(&format!("pid = {}", child.id())), "{text}");
    let report = flockmesh_simbridge::report::render(&partial).expect_err("report refuses");
    assert!(
        format!("{report:#}").contains("an incomplete run folder"),
        "{report:#}"
    );

    // A new run to the same folder is not confused by the killed one.
    let rerun = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure", "--no-plots", "--duration", "0.2"])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(rerun.status.success());
    RunFolder::open(&out).expect("the rerun is complete");
    assert!(
        partial.join(INCOMPLETE).is_file(),
        "the killed run's folder is left as evidence"
    );
}

#[test]
fn check_flag_turns_failed_expectations_into_exit_code_3() {
    let (dir, scenario) = common::write_temp("four.toml", common::FOUR_UAVS);
    let output = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--out")
        .arg(dir.path().join("out"))
        .args(["--no-plots", "--duration", "0.2", "--check"])
        .output()
        .expect("run");
    assert_eq!(output.status.code(), Some(3));
}

#[test]
fn default_run_folder_is_runs_name_seed_under_the_current_dir() {
    let (dir, scenario) = common::write_temp("two.toml", common::TWO_UAVS);
    let output = bin()
        .current_dir(dir.path())
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--no-plots")
        .output()
        .expect("run");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(dir.path().join("runs/two-0/trajectory.csv").is_file());
}

#[test]
fn validate_reports_the_field_and_exits_non_zero() {
    let bad = common::TWO_UAVS.replace("id = \"b\"", "id = \"b b\"");
    let (dir, bad_path) = common::write_temp("bad.toml", &bad);
    let good_path = dir.path().join("good.toml");
    std::fs::write(&good_path, common::TWO_UAVS).expect("write");
    let output = bin()
        .arg("validate")
        .arg(&good_path)
        .arg(&bad_path)
        .output()
        .expect("run");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("ok    "), "{stdout}");
    assert!(
        stdout.contains("agents[0].id = \"b b\": not a valid id"),
        "{stdout}"
    );

    let ok = bin().arg("validate").arg(&good_path).output().expect("run");
    assert!(ok.status.success());
}

#[test]
fn unknown_mode_is_a_usage_error() {
    let (_dir, scenario) = common::write_temp("two.toml", common::TWO_UAVS);
    let output = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .args(["--mode", "realtime"])
        .output()
        .expect("run");
    assert_eq!(output.status.code(), Some(2));
}

/// `--law` flies a thesis file under the product law: its α gains dropped
/// (the product law's defaults in resolved.json), everything else kept;
/// `study --law` takes the same option.
#[test]
fn law_flag_flies_the_other_law_with_its_own_alpha_gains() {
    let dir = tempfile::tempdir().unwrap();
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/6.1.5-uav-ugv.toml"
    );
    let resolved = |extra: &[&str], name: &str| -> serde_json::Value {
        let out = dir.path().join(name);
        let output = bin()
            .args([
                "run",
                file,
                "--mode",
                "pure",
                "--no-plots",
                "--duration",
                "0.2",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .expect("run the binary");
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        serde_json::from_str(&std::fs::read_to_string(out.join("resolved.json")).unwrap()).unwrap()
    };
    let thesis = resolved(&[], "thesis");
    let product = resolved(&["--law", "flockmesh"], "product");
    for kind in ["uav", "ugv"] {
        let (t, p) = (&thesis["gains"][kind], &product["gains"][kind]);
        assert_eq!(t["law"], "thesis", "{kind}");
        assert_eq!(p["law"], "flockmesh", "{kind}");
        assert_eq!(p["c1_alpha"], 0.5, "{kind}");
        assert_eq!(p["c3_alpha"], 0.0, "{kind}");
        for kept in [
            "c1_gamma", "c2_gamma", "k", "d", "c1_beta", "c1_delta", "d_obs",
        ] {
            assert_eq!(p[kept], t[kept], "{kind}.{kept}");
        }
    }
    let study = bin()
        .args([
            "study",
            file,
            "--delays-ms",
            "0",
            "--losses",
            "0",
            "--law",
            "flockmesh",
        ])
        .output()
        .expect("run the binary");
    assert!(
        study.status.success(),
        "{}",
        String::from_utf8_lossy(&study.stderr)
    );
    let bad = bin()
        .args(["run", file, "--law", "olfati"])
        .output()
        .expect("run the binary");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("flockmesh"));
}
