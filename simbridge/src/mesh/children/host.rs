//! One `flockmesh-agent host` process (K agents on one Zenoh session) and
//! its control line: a command goes to its stdin, and the caller waits for
//! the host's `ok` / `error` line on its stdout (read by a thread of its
//! own), so a lockstep kill has landed before the next tick.

use std::collections::BTreeSet;
use std::io::{BufRead as _, BufReader, Write as _};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use flockmesh_agent::host::command::{parse_reply, Reply};

/// How long a command may take before the launcher gives up on it: a
/// `restart` stops the agent gently (up to the host's 5 s grace) first;
/// the rest are immediate, but a loaded machine may be slow to schedule.
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(60);

/// How to start one host (kept so its agents can be named and logged).
#[derive(Clone, Debug)]
pub struct HostCommand {
    /// The agent binary.
    pub program: PathBuf,
    /// Its arguments (`host FILE... --mode ... --connect ...`).
    pub args: Vec<String>,
    /// The agents it carries, in order.
    pub ids: Vec<String>,
    /// `<run>/logs/host-<k>.log` (stderr, appended to).
    pub log: PathBuf,
    /// The run's seal, handed over in the host's environment.
    pub seal: Option<flockmesh_coordinator::seal::Seal>,
}

/// A spawned host.
#[derive(Debug)]
pub(super) struct HostProcess {
    pub(super) command: HostCommand,
    pub(super) child: Option<Child>,
    stdin: Option<ChildStdin>,
    replies: mpsc::Receiver<Reply>,
    /// Its agents that have not ended.
    pub(super) running: BTreeSet<String>,
    /// `exited` lines read while waiting for a reply.
    ended: Vec<(String, String)>,
}

impl HostProcess {
    pub(super) fn spawn(command: HostCommand) -> Result<Self> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&command.log)
            .with_context(|| format!("cannot open {}", command.log.display()))?;
        let mut cmd = std::process::Command::new(&command.program);
        match &command.seal {
            Some(seal) => cmd.env(flockmesh_coordinator::seal::SEAL_ENV, seal.to_hex()),
            None => cmd.env_remove(flockmesh_coordinator::seal::SEAL_ENV),
        };
        let mut child = cmd
            .args(&command.args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .with_context(|| {
                format!(
                    "cannot start the host of {} ({})",
                    command.ids.join(", "),
                    command.program.display()
                )
            })?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().context("the host's stdout")?;
        let (tx, replies) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if let Some(reply) = parse_reply(&line) {
                    if tx.send(reply).is_err() {
                        break;
                    }
                }
            }
        });
        Ok(HostProcess {
            running: command.ids.iter().cloned().collect(),
            command,
            child: Some(child),
            stdin,
            replies,
            ended: Vec::new(),
        })
    }

    pub(super) fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Sends `verb id` and waits for the host's reply to it.
    pub(super) fn request(&mut self, verb: &str, id: &str) -> Result<()> {
        let line = format!("{verb} {id}");
        let log = self.command.log.display().to_string();
        let stdin = self.stdin.as_mut().context("the host's stdin is closed")?;
        writeln!(stdin, "{line}")
            .and_then(|()| stdin.flush())
            .with_context(|| format!("`{line}`: the host is gone; see {log}"))?;
        let deadline = Instant::now() + REPLY_TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.replies.recv_timeout(left) {
                Ok(Reply::Ok(what)) if what == line => break,
                Ok(Reply::Error(what)) if what.starts_with(&line) => {
                    bail!("the host refused `{line}`: {what}; see {log}")
                }
                Ok(Reply::Exited(agent, why)) => self.ended.push((agent, why)),
                Ok(_) => {}
                Err(mpsc::RecvTimeoutError::Timeout) => bail!(
                    "`{line}`: no reply from the host within {} s; see {log}",
                    REPLY_TIMEOUT.as_secs()
                ),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    bail!("`{line}`: the host exited before it replied; see {log}")
                }
            }
        }
        match verb {
            "kill" => {
                self.running.remove(id);
            }
            "restart" => {
                self.running.insert(id.to_string());
            }
            _ => {}
        }
        Ok(())
    }

    /// Its agents that ended since the last call: those it reported, and
    /// every one it still carried if the process itself exited (reaped).
    pub(super) fn exited(&mut self) -> Vec<(String, String)> {
        while let Ok(reply) = self.replies.try_recv() {
            if let Reply::Exited(agent, why) = reply {
                self.ended.push((agent, why));
            }
        }
        let mut out: Vec<(String, String)> = std::mem::take(&mut self.ended)
            .into_iter()
            .filter(|(agent, _)| self.running.remove(agent))
            .collect();
        if let Some(child) = self.child.as_mut() {
            if let Ok(Some(status)) = child.try_wait() {
                for agent in std::mem::take(&mut self.running) {
                    out.push((agent, format!("its host exited ({status})")));
                }
                self.child = None;
                self.stdin = None;
            }
        }
        out
    }

    /// Asks the host to stop (its stdin closes, SIGINT): every agent stops
    /// gently, then the process exits.
    pub(super) fn begin_stop(&mut self) {
        self.stdin = None;
        if let Some(child) = &self.child {
            super::signal(child, nix::sys::signal::Signal::SIGINT);
        }
    }

    /// Whether the process has exited (reaped).
    pub(super) fn stopped(&mut self) -> bool {
        match self.child.as_mut() {
            Some(c) => matches!(c.try_wait(), Ok(Some(_))),
            None => true,
        }
    }

    /// SIGKILLs and reaps the process if it still runs.
    pub(super) fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            if !matches!(child.try_wait(), Ok(Some(_))) {
                tracing::warn!(
                    agents = %self.command.ids.join(","),
                    "host did not stop after SIGINT: SIGKILL"
                );
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}
