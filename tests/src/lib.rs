//! Test harness for Flockmesh's integration tests.
//!
//! These tests drive the real binaries (`flockmesh-agent`,
//! `flockmesh-simbridge`) as separate processes, the way users and robots
//! run them. Cargo only exposes `CARGO_BIN_EXE_*` inside the package that
//! defines a binary, so this crate finds the binaries next to its own test
//! executable in the target folder (`target/<profile>/`). CI builds them
//! first with `cargo build --workspace --bins`; `cargo test --workspace`
//! also builds them because their packages have integration tests.
//!
//! Every wait has a timeout and every child is killed when its guard drops,
//! so a failing test never leaves a process behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};

pub mod netns;
mod run_dir;
pub mod starve;
pub mod tools;

pub use tools::{openssl_missing, python_zenoh_missing};

/// A test that cannot run on this machine (no root, a missing tool) says
/// why and returns; under CI (`CI=true`, where `.ci/run` installs every
/// tool and runs as root) the same condition is a failure, not a skip.
pub fn skip(test: &str, why: &str) {
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{test} cannot run under CI=true: {why}");
    }
    eprintln!("SKIPPED {test}: {why}");
}

/// The workspace root (the folder holding `scenarios/`, `deploy/`, ...).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives inside the workspace")
        .to_path_buf()
}

/// The target profile folder that holds the workspace's binaries.
fn bin_dir() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the test executable")?;
    // target/<profile>/deps/<test-binary>
    let deps = exe
        .parent()
        .context("test executable has no parent folder")?;
    let profile = deps.parent().context("deps folder has no parent folder")?;
    Ok(profile.to_path_buf())
}

/// Path of a workspace binary, e.g. `bin("flockmesh-agent")`.
///
/// Fails with a message that says how to build it when it is missing.
pub fn bin(name: &str) -> Result<PathBuf> {
    let path = bin_dir()?.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    if !path.is_file() {
        bail!(
            "binary {} not found; build it with `cargo build --workspace --bins`",
            path.display()
        );
    }
    Ok(path)
}

/// A `Command` for a workspace binary, run from the workspace root.
pub fn command(name: &str) -> Result<Command> {
    let mut cmd = Command::new(bin(name)?);
    cmd.current_dir(workspace_root());
    Ok(cmd)
}

/// A child process that is killed (and reaped) when dropped.
#[derive(Debug)]
pub struct ChildGuard {
    child: Option<Child>,
}

impl ChildGuard {
    /// Spawns `cmd` with piped stdout and stderr.
    pub fn spawn(mut cmd: Command) -> Result<Self> {
        let child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("spawning {cmd:?}"))?;
        Ok(Self { child: Some(child) })
    }

    /// The process id.
    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits for the process to exit, at most `timeout`; kills it after that.
    pub fn wait_with_timeout(mut self, timeout: Duration) -> Result<Output> {
        let mut child = self.child.take().context("child already taken")?;
        let deadline = Instant::now() + timeout;
        loop {
            if child.try_wait()?.is_some() {
                return Ok(child.wait_with_output()?);
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let out = child.wait_with_output()?;
                bail!(
                    "process did not exit within {timeout:?}; stderr:\n{}",
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Runs `cmd` to completion with a timeout and returns its output.
pub fn run(cmd: Command, timeout: Duration) -> Result<Output> {
    ChildGuard::spawn(cmd)?.wait_with_timeout(timeout)
}

/// Describes an output for assertion messages.
pub fn describe(out: &Output) -> String {
    format!(
        "status: {}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// True when the status is a success.
pub fn ok(status: &ExitStatus) -> bool {
    status.success()
}

// ---------------------------------------------------------------------------
// Mesh tests: processes, run folders, Zenoh sessions, scenarios.
// ---------------------------------------------------------------------------

/// A free TCP port on 127.0.0.1 (the launcher's own helper).
pub use flockmesh_simbridge::mesh::free_port;
pub use run_dir::{partial_run_dir, wait_for_run_file};

/// Polls `probe` every 20 ms until it returns `Some`, at most `timeout`;
/// the error names `what` was awaited.
pub fn wait_until<T>(
    timeout: Duration,
    what: &str,
    mut probe: impl FnMut() -> Option<T>,
) -> Result<T> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(v) = probe() {
            return Ok(v);
        }
        if Instant::now() >= deadline {
            bail!("timed out after {timeout:?} waiting for {what}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every process's id and command line, from `/proc/*/cmdline` (zombies
/// and kernel threads have an empty one and are left out).
pub fn processes() -> Vec<(u32, Vec<String>)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for entry in dir.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|b| *b == 0)
            .filter(|a| !a.is_empty())
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if !args.is_empty() {
            out.push((pid, args));
        }
    }
    out.sort();
    out
}

/// The `flockmesh-agent` processes whose command line mentions `needle`
/// (e.g. a run folder, so only that run's agents match).
pub fn agents_mentioning(needle: &str) -> Vec<(u32, Vec<String>)> {
    processes()
        .into_iter()
        .filter(|(_, args)| {
            args.first().is_some_and(|a| a.contains("flockmesh-agent"))
                && args.iter().any(|a| a.contains(needle))
        })
        .collect()
}

/// Sends `signal` to one process by id.
pub fn signal(pid: u32, signal: nix::sys::signal::Signal) -> Result<()> {
    let pid = i32::try_from(pid).context("pid out of range")?;
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), signal)
        .with_context(|| format!("sending {signal} to {pid}"))
}

/// Kills (SIGKILL, by id) every agent process whose command line mentions
/// `needle`: the cleanup of a failed test, never a broad kill.
pub fn kill_agents_mentioning(needle: &str) {
    for (pid, _) in agents_mentioning(needle) {
        let _ = signal(pid, nix::sys::signal::Signal::SIGKILL);
    }
}

/// A child process whose stdout and stderr go to files (so a long, chatty
/// run never blocks on a full pipe). On drop: SIGINT, a grace period,
/// SIGKILL, and then any agent that still mentions `sweep` is killed.
#[derive(Debug)]
pub struct Process {
    child: Option<Child>,
    /// The stdout file.
    pub stdout: PathBuf,
    /// The stderr file.
    pub stderr: PathBuf,
    sweep: Option<String>,
}

impl Process {
    /// Spawns `cmd` with output to `<log_dir>/<name>.stdout|stderr`.
    /// `sweep`: a string (the run folder) whose agents are killed on drop.
    pub fn spawn(
        mut cmd: Command,
        log_dir: &Path,
        name: &str,
        sweep: Option<String>,
    ) -> Result<Self> {
        std::fs::create_dir_all(log_dir)
            .with_context(|| format!("creating {}", log_dir.display()))?;
        let stdout = log_dir.join(format!("{name}.stdout"));
        let stderr = log_dir.join(format!("{name}.stderr"));
        let child = cmd
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&stdout)?)
            .stderr(std::fs::File::create(&stderr)?)
            .spawn()
            .with_context(|| format!("spawning {cmd:?}"))?;
        Ok(Self {
            child: Some(child),
            stdout,
            stderr,
            sweep,
        })
    }

    /// The process id.
    pub fn id(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// `Some(status)` once it exited.
    pub fn try_wait(&mut self) -> Result<Option<ExitStatus>> {
        match self.child.as_mut() {
            Some(c) => Ok(c.try_wait()?),
            None => bail!("child already reaped"),
        }
    }

    /// Waits for the exit, at most `timeout`.
    pub fn wait(&mut self, timeout: Duration) -> Result<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.try_wait()? {
                return Ok(status);
            }
            if Instant::now() >= deadline {
                bail!(
                    "process {} did not exit within {timeout:?}\n{}",
                    self.id(),
                    self.logs()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends SIGKILL (no clean-up runs in the process).
    pub fn kill(&self) -> Result<()> {
        signal(self.id(), nix::sys::signal::Signal::SIGKILL)
    }

    /// Sends SIGINT.
    pub fn interrupt(&self) -> Result<()> {
        signal(self.id(), nix::sys::signal::Signal::SIGINT)
    }

    /// The captured output so far, for assertion messages.
    pub fn logs(&self) -> String {
        let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
        let tail = |s: String| {
            let lines: Vec<&str> = s.lines().collect();
            let from = lines.len().saturating_sub(60);
            lines[from..].join("\n")
        };
        format!(
            "--- stdout (tail)\n{}\n--- stderr (tail)\n{}",
            tail(read(&self.stdout)),
            tail(read(&self.stderr))
        )
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if let Some(child) = self.child.as_mut() {
            if matches!(child.try_wait(), Ok(None)) {
                let _ = signal(child.id(), nix::sys::signal::Signal::SIGINT);
                let deadline = Instant::now() + Duration::from_secs(3);
                while matches!(child.try_wait(), Ok(None)) && Instant::now() < deadline {
                    std::thread::sleep(Duration::from_millis(20));
                }
                let _ = child.kill();
            }
            let _ = child.wait();
        }
        if let Some(needle) = &self.sweep {
            kill_agents_mentioning(needle);
        }
    }
}

/// `flockmesh-simbridge run SCENARIO --mode MODE --out RUN --no-plots`
/// (plus `extra`), output to `<RUN>.logs/`; agents of the run are swept on
/// drop.
pub fn launch(scenario: &Path, mode: &str, run_dir: &Path, extra: &[&str]) -> Result<Process> {
    let mut cmd = command("flockmesh-simbridge")?;
    cmd.arg("run")
        .arg(scenario)
        .args(["--mode", mode, "--no-plots", "--out"])
        .arg(run_dir)
        .args(extra);
    let logs = run_dir.with_extension("logs");
    Process::spawn(cmd, &logs, "simbridge", Some(run_dir.display().to_string()))
}

/// A realtime run whose agents are started by the test (`--agents
/// external`), its simbridge listening on `endpoint`; returns once the
/// launcher has written `agents/<last_id>.toml`. In lab mode (`--lab`):
/// the multi-host tests put the endpoint on a test network's address,
/// where agents on other hosts join over plain TCP.
pub fn launch_external(
    scenario: &Path,
    run_dir: &Path,
    endpoint: &str,
    last_id: &str,
) -> Result<Process> {
    let sim = launch(
        scenario,
        "realtime",
        run_dir,
        &["--agents", "external", "--listen", endpoint, "--lab"],
    )?;
    let file = format!("agents/{last_id}.toml");
    if wait_for_run_file(run_dir, &file, Duration::from_secs(20)).is_none() {
        anyhow::bail!("no agent files after 20 s\n{}", sim.logs());
    }
    Ok(sim)
}

/// The router endpoint of a launched run, read from its agents' command
/// lines (`--connect ENDPOINT`, as the launcher spawns them).
pub fn router_endpoint(run_dir: &Path, timeout: Duration) -> Result<String> {
    let needle = run_dir.display().to_string();
    wait_until(timeout, "an agent of the run with --connect", || {
        agents_mentioning(&needle)
            .into_iter()
            .find_map(|(_, args)| {
                args.iter()
                    .position(|a| a == "--connect")
                    .and_then(|i| args.get(i + 1).cloned())
            })
    })
}

/// One line of `events.jsonl`.
pub use flockmesh_simbridge::record::{Event, EventKind};
/// One row of `trajectory.csv`, as the run folder's reader gives it.
pub use flockmesh_simbridge::run_folder::TrajectoryRow as TrajRow;

/// Reads `trajectory.csv` with the run folder's reader.
pub fn read_trajectory(path: &Path) -> Result<Vec<TrajRow>> {
    Ok(flockmesh_simbridge::run_folder::read_trajectory(path)?)
}

/// The largest `| |q_i - q_j| - d |` over the pairs of `ids` at the last
/// tick of `rows`: how far the group is from a lattice of spacing `d`.
pub fn lattice_error(rows: &[TrajRow], ids: &[&str], d: f64) -> Result<f64> {
    let last = rows
        .iter()
        .map(|r| r.tick)
        .max()
        .context("empty trajectory")?;
    let pos = |id: &str| -> Result<flockmesh_simbridge::scenario::Vec3> {
        rows.iter()
            .find(|r| r.tick == last && r.id == id)
            .map(|r| r.q)
            .with_context(|| format!("no row for {id} at tick {last}"))
    };
    let mut worst: f64 = 0.0;
    for (i, a) in ids.iter().enumerate() {
        for b in &ids[i + 1..] {
            let dist = (pos(a)? - pos(b)?).norm();
            worst = worst.max((dist - d).abs());
        }
    }
    Ok(worst)
}

/// The events of a run folder, read with the run folder's reader (an
/// error if `events.jsonl` is missing or any line is malformed).
pub fn read_events(run_dir: &Path) -> Result<Vec<Event>> {
    let path = run_dir.join(flockmesh_simbridge::run_folder::files::EVENTS);
    Ok(flockmesh_simbridge::run_folder::read_events(&path)?)
}

/// Spacing of the UAV lattice in [`mesh_scenario`].
pub const MESH_D: f64 = 0.5;

/// A small UAV-only scenario for the mesh tests: `n` UAVs (`uav1`..)
/// near a lattice of spacing [`MESH_D`] around the goal (0, 0, 1), the
/// gains of `scenarios/demo-quick.toml` with faster navigation, measurement
/// noise (so determinism covers the noise streams), and `extra` TOML
/// appended (`[[faults]]`, `[[obstacles]]`).
pub fn mesh_scenario(name: &str, n: usize, duration_s: f64, extra: &str) -> String {
    let starts = [
        [0.3, 0.35, 1.0],
        [-0.3, 0.25, 1.0],
        [0.05, -0.35, 1.0],
        [0.45, -0.3, 1.0],
        [-0.4, -0.3, 1.0],
    ];
    let mut text = format!(
        "[scenario]\nname = \"{name}\"\ntitle = \"mesh test {name}\"\n\
         source = \"flockmesh-tests\"\nnotes = \"generated by tests/src/lib.rs\"\n\
         dt_s = 0.02\nduration_s = {duration_s:?}\nseed = 7\nneighbour_delay_ticks = 0\n\n\
         [gains.uav]\nc1_alpha = 0.4\nc3_alpha = 0.09\nc1_gamma = 0.2\nk = 7.0\nh_alpha = 0.2\n\
         a = 5.0\nb = 5.0\nepsilon = 0.1\nd = {MESH_D:?}\nh_beta = 0.9\nratio = 0.6\n\n\
         [formation]\nkind = \"lattice\"\n\n"
    );
    for (i, q) in starts.iter().cycle().take(n).enumerate() {
        let z = 1.0 + 0.1 * (i / starts.len()) as f64;
        text.push_str(&format!(
            "[[agents]]\nid = \"uav{}\"\nkind = \"uav\"\nq = [{:?}, {:?}, {:?}]\n\n",
            i + 1,
            q[0],
            q[1],
            z
        ));
    }
    text.push_str(
        "[goal]\nq = [0.0, 0.0, 1.0]\np = [0.0, 0.0, 0.0]\n\n\
         [noise]\nmean = 0.0\nstd_dev = 0.001\n\n[limits.uav]\nmax_speed = 1.0\n\n\
         [models]\nuav = \"zoh\"\n\n",
    );
    text.push_str(extra);
    text
}

/// Writes `text` to `<dir>/<name>.toml` and returns the path.
pub fn write_file(dir: &Path, name: &str, text: &str) -> Result<PathBuf> {
    let path = dir.join(name);
    std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// Opens a Zenoh session synchronously (no async runtime needed).
pub fn open_session(args: &flockmesh_coordinator::net::ZenohArgs) -> Result<zenoh::Session> {
    use zenoh::Wait;
    let config = args.to_config()?;
    args.admit(&config)?;
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("opening a Zenoh session: {e}"))
}

/// A router session listening on `tcp/127.0.0.1:<port>`, multicast off.
pub fn open_router(port: u16) -> Result<zenoh::Session> {
    open_session(&flockmesh_coordinator::net::ZenohArgs {
        mode: Some(flockmesh_coordinator::net::SessionMode::Router),
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        no_multicast_scouting: true,
        ..Default::default()
    })
}

/// A client session of the router at `endpoint`, multicast off.
pub fn open_client(endpoint: &str) -> Result<zenoh::Session> {
    open_session(&flockmesh_coordinator::net::ZenohArgs::client_of(endpoint))
}

/// A sample received by [`Recorder`]: when, on which key, the payload.
pub type Recorded = (Instant, String, Vec<u8>);

/// Records every sample on a key expression (a callback that only pushes
/// into a vector: it never blocks Zenoh).
#[derive(Debug)]
pub struct Recorder {
    samples: std::sync::Arc<std::sync::Mutex<Vec<Recorded>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Recorder {
    /// Subscribes `session` to `key_expr`.
    pub fn new(session: &zenoh::Session, key_expr: &str) -> Result<Self> {
        use zenoh::Wait;
        let samples: std::sync::Arc<std::sync::Mutex<Vec<Recorded>>> = Default::default();
        let sink = samples.clone();
        let sub = session
            .declare_subscriber(key_expr.to_string())
            .callback(move |s| {
                let item = (
                    Instant::now(),
                    s.key_expr().as_str().to_string(),
                    s.payload().to_bytes().to_vec(),
                );
                if let Ok(mut v) = sink.lock() {
                    v.push(item);
                }
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {key_expr}: {e}"))?;
        Ok(Self { samples, _sub: sub })
    }

    /// A copy of everything received so far.
    pub fn snapshot(&self) -> Vec<Recorded> {
        self.samples.lock().map(|v| v.clone()).unwrap_or_default()
    }
}

/// The `key=value` field of the last line of agent `id`'s log (in the run
/// folder `run`) that contains `marker`, as a number; panics with the log
/// when it is missing.
pub fn agent_log_field(run: &Path, id: &str, marker: &str, key: &str) -> f64 {
    let log = std::fs::read_to_string(run.join("logs").join(format!("{id}.log")))
        .unwrap_or_else(|e| panic!("{id}.log: {e}"));
    let line = log
        .lines()
        .rev()
        .find(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("{id}: no {marker:?} line in\n{log}"));
    // The value, once the terminal colours are taken out.
    let mut plain = String::new();
    let mut chars = line.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for e in chars.by_ref() {
                if e == 'm' {
                    break;
                }
            }
        } else {
            plain.push(c);
        }
    }
    let prefix = format!("{key}=");
    let field = plain
        .split_whitespace()
        .find_map(|w| w.strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("{id}: no {key} in {plain}"));
    field
        .parse()
        .unwrap_or_else(|e| panic!("{id}: {key} {field:?}: {e}"))
}
