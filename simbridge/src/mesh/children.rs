//! The agent processes the launcher spawned, and the guarantee that none
//! outlives it: [`Children`] stops every child (SIGINT, a grace period,
//! then SIGKILL, then reaps it) on [`Children::shutdown`] and again in its
//! `Drop`, so an error, a panic unwinding or the launcher's own SIGINT /
//! SIGTERM handling (which returns through the normal path) all clean up.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// How to start one agent (kept so a `restart` fault respawns it).
#[derive(Clone, Debug)]
pub struct AgentCommand {
    /// The agent binary.
    pub program: PathBuf,
    /// Its arguments (`run FILE --mode ... --connect ...`).
    pub args: Vec<String>,
    /// `<run>/logs/<id>.log` (appended to).
    pub log: PathBuf,
    /// The run's seal, handed over in the agent's environment.
    pub seal: Option<flockmesh_coordinator::seal::Seal>,
}

/// The spawned agents, by id.
#[derive(Debug)]
pub struct Children {
    commands: BTreeMap<String, AgentCommand>,
    running: BTreeMap<String, Child>,
    grace: Duration,
    pid_log: PathBuf,
}

fn signal(child: &Child, sig: Signal) -> bool {
    let Ok(raw) = i32::try_from(child.id()) else {
        return false;
    };
    kill(Pid::from_raw(raw), sig).is_ok()
}

impl Children {
    /// No children yet; `pid_log` receives one `id pid` line per spawn.
    pub fn new(grace: Duration, pid_log: PathBuf) -> Self {
        Children {
            commands: BTreeMap::new(),
            running: BTreeMap::new(),
            grace,
            pid_log,
        }
    }

    /// Spawns `id` with `command` (stdout and stderr to its log).
    pub fn spawn(&mut self, id: &str, command: AgentCommand) -> Result<u32> {
        let log = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&command.log)
            .with_context(|| format!("cannot open {}", command.log.display()))?;
        let err = log.try_clone()?;
        let mut cmd = Command::new(&command.program);
        match &command.seal {
            Some(seal) => cmd.env(flockmesh_coordinator::seal::SEAL_ENV, seal.to_hex()),
            None => cmd.env_remove(flockmesh_coordinator::seal::SEAL_ENV),
        };
        let child = cmd
            .args(&command.args)
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            .spawn()
            .with_context(|| format!("cannot start agent {id} ({})", command.program.display()))?;
        let pid = child.id();
        let mut pids = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.pid_log)
            .with_context(|| format!("cannot open {}", self.pid_log.display()))?;
        writeln!(pids, "{id} {pid}")?;
        self.running.insert(id.to_string(), child);
        self.commands.insert(id.to_string(), command);
        Ok(pid)
    }

    /// Respawns `id` with the command it was first started with.
    pub fn restart(&mut self, id: &str) -> Result<u32> {
        self.stop_one(id, true);
        let command = self
            .commands
            .get(id)
            .cloned()
            .with_context(|| format!("agent {id} was never spawned"))?;
        self.spawn(id, command)
    }

    /// Sends `sig` to `id`'s process; false when it is not running.
    pub fn signal(&mut self, id: &str, sig: Signal) -> bool {
        match self.running.get(id) {
            Some(child) => signal(child, sig),
            None => false,
        }
    }

    /// SIGKILLs `id` and reaps it (the `kill` fault).
    pub fn kill_now(&mut self, id: &str) {
        self.stop_one(id, false);
    }

    /// The ids whose process has exited, with their status (reaped).
    pub fn exited(&mut self) -> Vec<(String, String)> {
        let mut out = Vec::new();
        for (id, child) in &mut self.running {
            if let Ok(Some(status)) = child.try_wait() {
                out.push((id.clone(), status.to_string()));
            }
        }
        for (id, _) in &out {
            self.running.remove(id);
        }
        out
    }

    fn stop_one(&mut self, id: &str, gently: bool) {
        if let Some(mut child) = self.running.remove(id) {
            if gently {
                // A paused process cannot act on SIGINT.
                signal(&child, Signal::SIGCONT);
                signal(&child, Signal::SIGINT);
                let deadline = Instant::now() + self.grace;
                while Instant::now() < deadline {
                    if let Ok(Some(_)) = child.try_wait() {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Stops every child: SIGCONT + SIGINT to all, wait up to the grace
    /// period, SIGKILL whatever is left, reap all.
    pub fn shutdown(&mut self) {
        for child in self.running.values() {
            signal(child, Signal::SIGCONT);
            signal(child, Signal::SIGINT);
        }
        let deadline = Instant::now() + self.grace;
        while Instant::now() < deadline && !self.running.is_empty() {
            self.running
                .retain(|_, child| !matches!(child.try_wait(), Ok(Some(_))));
            std::thread::sleep(Duration::from_millis(20));
        }
        for (id, mut child) in std::mem::take(&mut self.running) {
            tracing::warn!(agent = %id, "did not stop after SIGINT: SIGKILL");
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// The log file of `id`.
    pub fn log_of(&self, id: &str) -> Option<&Path> {
        self.commands.get(id).map(|c| c.log.as_path())
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.shutdown();
    }
}
