//! Mesh runs with the real binaries: `flockmesh-simbridge run --mode
//! lockstep` spawning one `flockmesh-agent` per robot over loopback Zenoh.
//!
//! `cargo test -p flockmesh-simbridge` does not build the agent binary;
//! these tests look for it in the same target folder and fail with the
//! command to run when it is missing (CI builds the bins first).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn simbridge() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_flockmesh-simbridge"))
}

/// `flockmesh-agent` next to the simbridge binary (same profile folder).
fn agent_bin() -> PathBuf {
    let dir = simbridge()
        .parent()
        .expect("the binary has a folder")
        .to_path_buf();
    let agent = dir.join("flockmesh-agent");
    assert!(
        agent.is_file(),
        "{} is missing: run `cargo build --workspace --bins` first (cargo test -p \
         flockmesh-simbridge does not build other crates' binaries)",
        agent.display()
    );
    agent
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/demo-quick.toml")
}

fn run(mode: &str, out: &Path, duration: &str) {
    run_file(&scenario(), mode, out, duration);
}

fn run_file(file: &Path, mode: &str, out: &Path, duration: &str) {
    let mut cmd = Command::new(simbridge());
    cmd.arg("run")
        .arg(file)
        .args(["--mode", mode, "--no-plots", "--duration", duration])
        .arg("--out")
        .arg(out);
    if mode != "pure" {
        cmd.arg("--agent-bin").arg(agent_bin());
    }
    let output = cmd.output().expect("run the simbridge");
    assert!(
        output.status.success(),
        "{mode} run failed: {}\n{}",
        String::from_utf8_lossy(&output.stderr),
        String::from_utf8_lossy(&output.stdout)
    );
}

fn trajectory(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("trajectory.csv")).expect("trajectory.csv")
}

/// Panics with the first differing row when the mesh run's trajectory is
/// not the pure run's.
fn assert_same_as_pure(mesh: &str, pure: &str, what: &str) {
    if mesh != pure {
        let first = mesh
            .lines()
            .zip(pure.lines())
            .find(|(x, y)| x != y)
            .map(|(x, y)| format!("mesh: {x}\npure: {y}"));
        panic!("{what} differs from pure at the first differing row:\n{first:?}");
    }
}

#[test]
fn lockstep_is_reproducible_and_equals_pure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b, pure) = (
        dir.path().join("a"),
        dir.path().join("b"),
        dir.path().join("p"),
    );
    run("lockstep", &a, "1.0");
    run("lockstep", &b, "1.0");
    run("pure", &pure, "1.0");
    let (ta, tb, tp) = (trajectory(&a), trajectory(&b), trajectory(&pure));
    // 50 ticks x 4 agents + the header.
    assert_eq!(ta.lines().count(), 201);
    assert_eq!(ta, tb, "two lockstep runs differ");
    assert_same_as_pure(&ta, &tp, "lockstep");
    // The launcher wrote one agent config per robot.
    for id in ["uav1", "uav2", "uav3", "ugv1"] {
        assert!(
            a.join("agents").join(format!("{id}.toml")).is_file(),
            "{id}.toml"
        );
        assert!(
            a.join("logs").join(format!("{id}.log")).is_file(),
            "{id}.log"
        );
    }
}

/// The delay stage of the mesh is faithful: with a neighbour delay of 12
/// ticks, the agents (reading their neighbours' poses of tick t − 12 from
/// their pose buffers) compute exactly what the pure runner computes, and
/// the delay changes the trajectory.
#[test]
fn a_longer_delay_over_the_mesh_equals_pure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(scenario()).expect("demo-quick.toml");
    assert!(text.contains("neighbour_delay_ticks = 1\n"));
    let file = dir.path().join("delay12.toml");
    std::fs::write(
        &file,
        text.replace(
            "neighbour_delay_ticks = 1\n",
            "neighbour_delay_ticks = 12\n",
        ),
    )
    .expect("write the scenario");
    let (mesh, pure, plain) = (
        dir.path().join("m"),
        dir.path().join("p"),
        dir.path().join("d1"),
    );
    run_file(&file, "lockstep", &mesh, "1.0");
    run_file(&file, "pure", &pure, "1.0");
    run("pure", &plain, "1.0");
    let agents = std::fs::read_to_string(mesh.join("agents/uav1.toml")).expect("uav1.toml");
    assert!(agents.contains("neighbour_delay_ticks = 12"), "{agents}");
    let (tm, tp) = (trajectory(&mesh), trajectory(&pure));
    assert_eq!(tm.lines().count(), 201);
    assert_same_as_pure(&tm, &tp, "delayed lockstep");
    assert_ne!(tp, trajectory(&plain), "12 ticks of delay changed nothing");
}

fn process_alive(pid: i32) -> bool {
    // A zombie (exited, not yet reaped by anyone) is not running.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// A lockstep run of the demo into `out` for `duration` seconds, in the
/// background, and the folder it writes until it is complete
/// (`<out>.partial-<pid>`).
fn spawn_lockstep(out: &Path, duration: &str) -> (std::process::Child, PathBuf) {
    let child = Command::new(simbridge())
        .arg("run")
        .arg(scenario())
        .args(["--mode", "lockstep", "--no-plots", "--duration", duration])
        .arg("--out")
        .arg(out)
        .arg("--agent-bin")
        .arg(agent_bin())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn the simbridge");
    let partial = out.with_file_name(format!("run.partial-{}", child.id()));
    (child, partial)
}

#[test]
fn sigint_leaves_no_agent_behind() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let (mut child, partial) = spawn_lockstep(&out, "60");
    let pids_file = partial.join("logs").join("pids");
    let deadline = Instant::now() + Duration::from_secs(30);
    let pids: Vec<i32> = loop {
        let pids: Vec<i32> = std::fs::read_to_string(&pids_file)
            .unwrap_or_default()
            .lines()
            .filter_map(|l| l.split_whitespace().nth(1)?.parse().ok())
            .collect();
        if pids.len() == 4 {
            break pids;
        }
        assert!(
            Instant::now() < deadline,
            "the launcher did not spawn 4 agents"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    // Let the run get going, then interrupt it.
    std::thread::sleep(Duration::from_millis(1500));
    let launcher = i32::try_from(child.id()).expect("pid fits");
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(launcher),
        nix::sys::signal::Signal::SIGINT,
    )
    .expect("signal the launcher");
    let status = child.wait().expect("wait for the launcher");
    assert!(!status.success(), "an interrupted run reports failure");
    for pid in pids {
        assert!(!process_alive(pid), "agent pid {pid} outlived the launcher");
    }
    // The interrupted run is not passed off as a run folder.
    assert!(!out.exists(), "an interrupted run left {}", out.display());
    let marker = std::fs::read_to_string(partial.join("INCOMPLETE")).expect("the marker");
    assert!(marker.contains("stopped_unix_s = "), "{marker}");
    let err = flockmesh_simbridge::run_folder::RunFolder::open(&partial).expect_err("refused");
    assert!(
        err.to_string().contains("an incomplete run folder"),
        "{err}"
    );
}

#[test]
fn a_sigkilled_mesh_run_leaves_its_agents_logs_and_rows_marked_incomplete() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let (mut child, partial) = spawn_lockstep(&out, "600");
    let trajectory = partial.join("trajectory.csv");
    // The event: ticks have reached trajectory.csv on disk (past its first
    // 64 KiB buffer), so the run is in the middle of writing.
    let deadline = Instant::now() + Duration::from_secs(120);
    while std::fs::metadata(&trajectory).map_or(0, |m| m.len()) <= 64 * 1024 {
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("the run ended ({status}) before it was seen writing");
        }
        assert!(Instant::now() < deadline, "no rows within 120 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("wait for the launcher");

    assert!(!out.exists(), "a killed run left {}", out.display());
    let marker = std::fs::read_to_string(partial.join("INCOMPLETE")).expect("the marker");
    assert!(
        marker.contains(&format!("pid = {}", child.id())),
        "{marker}"
    );
    // Killed outright: no clean stop was recorded.
    assert!(!marker.contains("stopped_unix_s"), "{marker}");
    assert!(partial.join("agents/uav1.toml").is_file());
    assert!(partial.join("logs/uav1.log").is_file());
    assert!(!partial.join("metrics.json").exists());
    assert!(!partial.join("timing.json").exists());
    let err = flockmesh_simbridge::run_folder::RunFolder::open(&partial).expect_err("refused");
    assert!(
        err.to_string().contains("an incomplete run folder"),
        "{err}"
    );
}

#[test]
fn kill_and_restart_leave_and_rejoin_the_roster() {
    let agent = agent_bin();
    let dir = tempfile::tempdir().expect("tempdir");
    let base = std::fs::read_to_string(scenario()).expect("demo-quick");
    let file = dir.path().join("faults.toml");
    std::fs::write(
        &file,
        format!(
            "{base}\n[[faults]]\nt_s = 0.4\nkind = \"garbage\"\nagent = \"uav2\"\nkey = \"pose\"\n\
             count = 50\n\n[[faults]]\nt_s = 0.5\nkind = \"kill\"\nagent = \"uav3\"\n\n\
             [[faults]]\nt_s = 1.0\nkind = \"restart\"\nagent = \"uav3\"\n"
        ),
    )
    .expect("write the scenario");
    let out = dir.path().join("run");
    let output = Command::new(simbridge())
        .arg("run")
        .arg(&file)
        .args(["--mode", "lockstep", "--no-plots", "--duration", "4"])
        .arg("--out")
        .arg(&out)
        .arg("--agent-bin")
        .arg(&agent)
        .output()
        .expect("run");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let events = std::fs::read_to_string(out.join("events.jsonl")).expect("events");
    let kinds: Vec<serde_json::Value> = events
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect();
    let has = |kind: &str, key: &str, value: &str| {
        kinds.iter().any(|e| e["kind"] == kind && e[key] == value)
    };
    assert!(has("fault", "fault", "garbage"), "{events}");
    assert!(has("fault", "fault", "kill"), "{events}");
    assert!(has("agent_left", "id", "uav3"), "{events}");
    assert!(has("fault", "fault", "restart"), "{events}");
    assert!(has("agent_joined", "id", "uav3"), "{events}");
    // The kill is at tick 25: uav3 is gone from then on, so the run has
    // at least one tick where it left, and one pid line per spawn (4 + 1).
    let pids = std::fs::read_to_string(out.join("logs").join("pids")).expect("pids");
    assert_eq!(pids.lines().count(), 5, "{pids}");
}
