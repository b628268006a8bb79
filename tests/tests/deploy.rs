//! The `deploy/` material as a user installs it: every agent config with
//! every Zenoh config through `flockmesh-agent check-config`, and the
//! systemd units' command lines run for real against the repo's files.

use std::path::{Path, PathBuf};
use std::time::Duration;

use flockmesh_tests::{command, describe, run, workspace_root, write_file};

const TIMEOUT: Duration = Duration::from_secs(30);

fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(workspace_root().join(dir))
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no *.{ext} in {dir}");
    v
}

fn check(agent: &Path, zenoh: &Path) -> std::process::Output {
    let mut cmd = command("flockmesh-agent").unwrap();
    cmd.arg("check-config")
        .arg(agent)
        .arg("--config")
        .arg(zenoh);
    run(cmd, TIMEOUT).unwrap()
}

/// Every agent file validates with every Zenoh file; the TLS files are
/// refused only because their certificates are not installed here, and
/// the message names the missing file.
#[test]
fn every_deploy_config_passes_check_config() {
    for agent in files("deploy/agents", "toml") {
        for zenoh in files("deploy/zenoh", "json5") {
            let out = check(&agent, &zenoh);
            let name = zenoh.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("tls-") {
                assert!(!out.status.success(), "{name}: {}", describe(&out));
                let err = String::from_utf8_lossy(&out.stderr);
                assert!(
                    err.contains("/etc/flockmesh/certs/") && err.contains("do not exist"),
                    "{name}: {err}"
                );
            } else {
                assert!(
                    out.status.success(),
                    "{} with {name}: {}",
                    agent.display(),
                    describe(&out)
                );
                let text = String::from_utf8_lossy(&out.stdout);
                assert!(text.contains("lease 1000 ms"), "{name}: {text}");
            }
        }
    }
}

/// A TLS file whose certificates exist passes; a bad agent value is refused
/// with the field and the value.
#[test]
fn check_config_names_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let certs = ["ca.pem", "robot.pem", "robot.key"];
    for c in certs {
        write_file(dir.path(), c, "placeholder").unwrap();
    }
    let tls = std::fs::read_to_string(workspace_root().join("deploy/zenoh/tls-client.json5"))
        .unwrap()
        .replace("/etc/flockmesh/certs", &dir.path().display().to_string());
    let tls = write_file(dir.path(), "tls.json5", &tls).unwrap();
    let uav = workspace_root().join("deploy/agents/uav.toml");
    let out = check(&uav, &tls);
    assert!(out.status.success(), "{}", describe(&out));

    let bad = std::fs::read_to_string(&uav)
        .unwrap()
        .replace("rate_hz = 50.0", "rate_hz = -3.0");
    let bad = write_file(dir.path(), "bad.toml", &bad).unwrap();
    let out = check(&bad, &workspace_root().join("deploy/zenoh/peer-wifi.json5"));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("rate_hz") && err.contains("-3"), "{err}");
}

/// The agent unit's `ExecStartPre` (check-config) runs as written, with the
/// repo's files in place of /etc/flockmesh; `ExecStart` is `run` with the
/// same arguments; both units stop with SIGINT and restart on failure.
#[test]
fn the_systemd_units_run_what_they_say() {
    let unit =
        std::fs::read_to_string(workspace_root().join("deploy/systemd/flockmesh-agent@.service"))
            .unwrap();
    let line = |key: &str| -> Vec<String> {
        unit.lines()
            .find_map(|l| l.strip_prefix(&format!("{key}=")))
            .unwrap_or_else(|| panic!("no {key}"))
            .split_whitespace()
            .map(str::to_owned)
            .collect()
    };
    let pre = line("ExecStartPre");
    let start = line("ExecStart");
    assert_eq!(pre[0], "/usr/local/bin/flockmesh-agent");
    assert_eq!(pre[1], "check-config");
    assert_eq!(start[1], "run");
    assert_eq!(
        pre[2..],
        start[2..],
        "check-config and run see the same files"
    );
    let args: Vec<String> = pre[2..]
        .iter()
        .map(|a| {
            a.replace(
                "/etc/flockmesh/agents/%i.toml",
                &workspace_root()
                    .join("deploy/agents/uav.toml")
                    .display()
                    .to_string(),
            )
            .replace(
                "/etc/flockmesh/zenoh.json5",
                &workspace_root()
                    .join("deploy/zenoh/peer-wifi.json5")
                    .display()
                    .to_string(),
            )
        })
        .collect();
    let mut cmd = command("flockmesh-agent").unwrap();
    cmd.arg("check-config").args(&args);
    let out = run(cmd, TIMEOUT).unwrap();
    assert!(out.status.success(), "{}", describe(&out));
    for file in ["flockmesh-agent@.service", "flockmesh-ground.service"] {
        let text =
            std::fs::read_to_string(workspace_root().join("deploy/systemd").join(file)).unwrap();
        for must in [
            "KillSignal=SIGINT",
            "Restart=on-failure",
            "WantedBy=multi-user.target",
        ] {
            assert!(text.contains(must), "{file} lacks {must}");
        }
    }
    // The ground unit's command line parses (`--help` after it would
    // exit 0 only if every flag before it is known).
    let ground =
        std::fs::read_to_string(workspace_root().join("deploy/systemd/flockmesh-ground.service"))
            .unwrap();
    let exec: Vec<&str> = ground
        .lines()
        .find_map(|l| l.strip_prefix("ExecStart="))
        .unwrap()
        .split_whitespace()
        .collect();
    assert_eq!(exec[0], "/usr/local/bin/flockmesh-coordinator");
    let mut cmd = command("flockmesh-coordinator").unwrap();
    cmd.args(&exec[1..]).arg("--help");
    let out = run(cmd, TIMEOUT).unwrap();
    assert!(out.status.success(), "{}", describe(&out));
}
