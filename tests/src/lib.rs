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
