//! The `flockmesh-simbridge` binary end to end.

mod common;

use std::process::Command;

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

#[test]
fn run_refuses_a_non_empty_folder_unless_forced() {
    let (dir, scenario) = common::write_temp("two.toml", common::TWO_UAVS);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("keep.txt"), "user file").expect("write");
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
    assert!(!out.join("trajectory.csv").exists());

    let forced = bin()
        .arg("run")
        .arg(&scenario)
        .args(["--mode", "pure"])
        .arg("--out")
        .arg(&out)
        .args(["--no-plots", "--force"])
        .output()
        .expect("run");
    assert!(forced.status.success());
    assert!(out.join("trajectory.csv").is_file());
    // --force replaces the run's own files only.
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).expect("kept"),
        "user file"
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
