//! The agent processes the launcher spawned, and the guarantee that none
//! outlives it: [`Children`] stops every child (SIGINT, a grace period,
//! then SIGKILL, then reaps it) on [`Children::shutdown`] and again in its
//! `Drop`, so an error, a panic unwinding or the launcher's own SIGINT /
//! SIGTERM handling (which returns through the normal path) all clean up.
//!
//! An agent is either a process of its own (`flockmesh-agent run`, the
//! default) or one of the K agents of a host process (`flockmesh-agent
//! host`, [`host`]); every method takes an agent id and does the same to
//! either: a signal to a lone agent's process is a command on its host's
//! stdin (SIGSTOP → `pause`, SIGCONT → `resume`), answered before it
//! returns.

mod host;

pub use host::{HostCommand, REPLY_TIMEOUT};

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
    /// Host processes, and which of them carries each hosted agent.
    hosts: Vec<host::HostProcess>,
    hosted: BTreeMap<String, usize>,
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
            hosts: Vec::new(),
            hosted: BTreeMap::new(),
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
        self.log_pid(&[id.to_string()], pid)?;
        self.running.insert(id.to_string(), child);
        self.commands.insert(id.to_string(), command);
        Ok(pid)
    }

    /// Spawns a host of `command.ids` (stderr to its log); the pid log
    /// gets one `id pid` line for each of its agents.
    pub fn spawn_host(&mut self, command: HostCommand) -> Result<u32> {
        let process = host::HostProcess::spawn(command)?;
        let pid = process.pid();
        self.log_pid(&process.command.ids, pid)?;
        for id in &process.command.ids {
            self.hosted.insert(id.clone(), self.hosts.len());
        }
        self.hosts.push(process);
        Ok(pid)
    }

    fn log_pid(&self, ids: &[String], pid: u32) -> Result<()> {
        let mut pids = OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.pid_log)
            .with_context(|| format!("cannot open {}", self.pid_log.display()))?;
        for id in ids {
            writeln!(pids, "{id} {pid}")?;
        }
        Ok(())
    }

    /// Respawns `id` with the command it was first started with (a hosted
    /// agent: its host stops it gently and starts it again); returns the
    /// pid of its process.
    pub fn restart(&mut self, id: &str) -> Result<u32> {
        if let Some(&k) = self.hosted.get(id) {
            self.hosts[k].request("restart", id)?;
            return Ok(self.hosts[k].pid());
        }
        self.stop_one(id, true);
        let command = self
            .commands
            .get(id)
            .cloned()
            .with_context(|| format!("agent {id} was never spawned"))?;
        self.spawn(id, command)
    }

    /// Sends `sig` to `id`'s process; false when it is not running. A
    /// hosted agent: SIGSTOP is `pause`, SIGCONT `resume` (others: false).
    pub fn signal(&mut self, id: &str, sig: Signal) -> bool {
        if let Some(&k) = self.hosted.get(id) {
            let verb = match sig {
                Signal::SIGSTOP => "pause",
                Signal::SIGCONT => "resume",
                _ => return false,
            };
            return match self.hosts[k].request(verb, id) {
                Ok(()) => true,
                Err(e) => {
                    tracing::warn!(agent = %id, "{e:#}");
                    false
                }
            };
        }
        match self.running.get(id) {
            Some(child) => signal(child, sig),
            None => false,
        }
    }

    /// SIGKILLs `id` and reaps it (the `kill` fault).
    pub fn kill_now(&mut self, id: &str) {
        if let Some(&k) = self.hosted.get(id) {
            if let Err(e) = self.hosts[k].request("kill", id) {
                tracing::warn!(agent = %id, "{e:#}");
            }
            return;
        }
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
        for host in &mut self.hosts {
            out.extend(host.exited());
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
        for host in &mut self.hosts {
            host.begin_stop();
        }
        let deadline = Instant::now() + self.grace;
        while Instant::now() < deadline
            && !(self.running.is_empty() && self.hosts.iter_mut().all(|h| h.stopped()))
        {
            self.running
                .retain(|_, child| !matches!(child.try_wait(), Ok(Some(_))));
            std::thread::sleep(Duration::from_millis(20));
        }
        for host in &mut self.hosts {
            host.kill();
        }
        for (id, mut child) in std::mem::take(&mut self.running) {
            tracing::warn!(agent = %id, "did not stop after SIGINT: SIGKILL");
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// The log file of `id`.
    pub fn log_of(&self, id: &str) -> Option<&Path> {
        if let Some(&k) = self.hosted.get(id) {
            return Some(self.hosts[k].command.log.as_path());
        }
        self.commands.get(id).map(|c| c.log.as_path())
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.shutdown();
    }
}
