//! `flockmesh-agent host`: K agents in one process, on one Zenoh session
//! and one tokio runtime, for the simulation harness (the field default
//! stays one agent per process, `flockmesh-agent run`). docs/hosts.md.
//!
//! Each agent is still its own agent on the wire: [`mesh::run_on`] declares
//! its own publishers, subscribers, queryables and liveliness tokens on
//! the shared session, and runs as its own task. What a host adds is the
//! per-agent control the launcher's faults need ([`command`]): `kill`
//! aborts the agent's task (its entities drop at once, as a killed
//! process's link closes), `pause` / `resume` go to the agent's loop
//! ([`mesh::control`]: it handles nothing, and its tokens go once its lease
//! has run out), `restart` stops it gently and starts it afresh from its
//! file. One agent's fatal error ends only that agent; the host lives
//! while any agent lives (or one that was killed may be restarted), and a
//! shutdown (SIGINT, SIGTERM, stdin's end) stops every agent gently
//! before the session closes.

pub mod command;

use std::collections::{BTreeMap, BTreeSet};
use std::future::Future;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context as _;
use flockmesh_coordinator::net::{zerr, ZenohArgs};
use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use tracing::{error, info, warn};

use crate::config::{AgentConfig, Overrides};
use crate::mesh::control::{Control, Controls};
use crate::mesh::{self, RunReport};
use command::{Command, Verb};

/// Zenoh's default link lease, when `--lease-ms` is not given.
pub const ZENOH_DEFAULT_LEASE: Duration = Duration::from_secs(10);

/// How long a gentle stop (restart, shutdown) may take before the agent's
/// task is aborted.
const STOP_GRACE: Duration = Duration::from_secs(5);

/// Loads every file with [`AgentConfig::load`] (no overrides); refuses two
/// files with the same agent id.
pub fn load(files: &[PathBuf]) -> anyhow::Result<Vec<(PathBuf, AgentConfig)>> {
    let mut out: Vec<(PathBuf, AgentConfig)> = Vec::new();
    for file in files {
        let config = AgentConfig::load(file, &Overrides::default())
            .with_context(|| format!("{}", file.display()))?;
        out.push((file.clone(), config));
    }
    let ids: Vec<(&str, &Path)> = out
        .iter()
        .map(|(f, c)| (c.id.as_str(), f.as_path()))
        .collect();
    if let Some((id, a, b)) = duplicate(&ids) {
        anyhow::bail!(
            "agent {id} is in two files: {} and {}",
            a.display(),
            b.display()
        );
    }
    Ok(out)
}

/// The first id given twice, with both of its files.
pub fn duplicate<'a>(ids: &[(&'a str, &'a Path)]) -> Option<(&'a str, &'a Path, &'a Path)> {
    let mut seen: BTreeMap<&str, &Path> = BTreeMap::new();
    for (id, file) in ids {
        if let Some(first) = seen.insert(id, file) {
            return Some((id, first, file));
        }
    }
    None
}

/// One running agent.
struct Slot {
    generation: u64,
    stop: oneshot::Sender<()>,
    control: mpsc::UnboundedSender<Control>,
    task: JoinHandle<()>,
}

/// Why an agent's task ended on its own.
type Done = (String, u64, anyhow::Result<RunReport>);

/// The host: its session, its agents' files, who runs.
struct Host {
    /// The agents' session and their shared subscriptions (`mesh::bus`).
    bus: std::sync::Arc<mesh::Bus>,
    lease: Duration,
    files: BTreeMap<String, PathBuf>,
    running: BTreeMap<String, Slot>,
    /// Killed by a command and not restarted since: the host waits for
    /// them (a `restart`) even when nobody else runs.
    killed: BTreeSet<String>,
    generation: u64,
    done: mpsc::UnboundedSender<Done>,
}

impl Host {
    fn start(&mut self, config: AgentConfig) {
        let id = config.id.to_string();
        let (stop, stopped) = oneshot::channel::<()>();
        let (control, controls) = mpsc::unbounded_channel();
        self.generation += 1;
        let generation = self.generation;
        let bus = self.bus.clone();
        let done = self.done.clone();
        let lease = self.lease;
        let name = id.clone();
        let task = tokio::spawn(async move {
            let shutdown = async {
                let _ = stopped.await;
            };
            let controls = Controls::new(controls, lease);
            let result = mesh::run_on(&bus, config, shutdown, controls).await;
            let _ = done.send((name, generation, result));
        });
        self.killed.remove(&id);
        self.running.insert(
            id,
            Slot {
                generation,
                stop,
                control,
                task,
            },
        );
    }

    /// Stops `id` gently (its final Stop), aborting it after the grace.
    async fn stop(&mut self, id: &str) {
        if let Some(slot) = self.running.remove(id) {
            let _ = slot.stop.send(());
            let mut task = slot.task;
            if tokio::time::timeout(STOP_GRACE, &mut task).await.is_err() {
                warn!(agent = id, "did not stop within the grace period: aborted");
                task.abort();
                let _ = task.await;
            }
        }
    }

    /// Carries out one command.
    async fn command(&mut self, c: &Command) -> Result<(), String> {
        if !self.files.contains_key(&c.id) {
            return Err(format!("no agent {} in this host", c.id));
        }
        match c.verb {
            Verb::Kill => {
                let slot = self.running.remove(&c.id).ok_or("not running")?;
                slot.task.abort();
                let _ = slot.task.await;
                self.killed.insert(c.id.clone());
                info!(agent = %c.id, "killed");
            }
            Verb::Pause | Verb::Resume => {
                let slot = self.running.get(&c.id).ok_or("not running")?;
                let control = match c.verb {
                    Verb::Pause => Control::Pause,
                    _ => Control::Resume,
                };
                slot.control.send(control).map_err(|_| "not running")?;
            }
            Verb::Restart => {
                self.stop(&c.id).await;
                let file = &self.files[&c.id];
                let config = AgentConfig::load(file, &Overrides::default())
                    .map_err(|e| format!("{}: {e}", file.display()))?;
                if config.id.as_str() != c.id {
                    return Err(format!("{} now names agent {}", file.display(), config.id));
                }
                self.start(config);
                info!(agent = %c.id, "restarted");
            }
        }
        Ok(())
    }
}

/// Runs `agents` on one session opened from `zenoh` until `shutdown`
/// completes, `commands` ends (the lines of stdin: its end closes the
/// channel), or no agent is left (and none was killed);
/// replies and `exited` lines go to `out`. Then every agent stops gently
/// and the session closes.
pub async fn run_host(
    agents: Vec<(PathBuf, AgentConfig)>,
    zenoh: &ZenohArgs,
    shutdown: impl Future<Output = ()>,
    mut commands: mpsc::UnboundedReceiver<String>,
    mut out: impl FnMut(&str),
) -> anyhow::Result<()> {
    let session = zenoh.open().await.context("opening the Zenoh session")?;
    let (done, mut finished) = mpsc::unbounded_channel::<Done>();
    let mut host = Host {
        bus: mesh::Bus::new(session.clone()),
        lease: zenoh
            .lease_ms
            .map_or(ZENOH_DEFAULT_LEASE, Duration::from_millis),
        files: BTreeMap::new(),
        running: BTreeMap::new(),
        killed: BTreeSet::new(),
        generation: 0,
        done,
    };
    info!(agents = agents.len(), "host running");
    for (file, config) in agents {
        host.files.insert(config.id.to_string(), file);
        host.start(config);
    }
    tokio::pin!(shutdown);
    while !host.running.is_empty() || !host.killed.is_empty() {
        tokio::select! {
            _ = &mut shutdown => break,
            line = commands.recv() => match line {
                Some(line) => match command::parse(&line) {
                    Ok(Some(c)) => {
                        let result = host.command(&c).await;
                        out(&command::reply(&c, &result));
                    }
                    Ok(None) => {}
                    Err(bad) => out(&bad.0),
                },
                // The launcher is gone: as a shutdown.
                None => break,
            },
            Some((id, generation, result)) = finished.recv() => {
                if host.running.get(&id).is_some_and(|s| s.generation == generation) {
                    host.running.remove(&id);
                    let why = match result {
                        Ok(report) => { info!(agent = %id, ?report, "agent ended"); "ended".to_string() }
                        Err(e) => { error!(agent = %id, "agent failed: {e:#}"); format!("failed: {e:#}") }
                    };
                    out(&format!("exited {id}: {}", why.replace('\n', " ")));
                }
            }
        }
    }
    let ids: Vec<String> = host.running.keys().cloned().collect();
    for slot in host.running.values_mut() {
        let (tx, _) = oneshot::channel();
        let _ = std::mem::replace(&mut slot.stop, tx).send(());
    }
    for id in ids {
        host.stop(&id).await;
    }
    drop(host);
    session
        .close()
        .await
        .map_err(zerr("closing the Zenoh session"))?;
    info!("host stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_duplicate_id_names_both_files() {
        let (a, b, c) = (
            Path::new("a.toml"),
            Path::new("b.toml"),
            Path::new("c.toml"),
        );
        assert_eq!(duplicate(&[("uav1", a), ("uav2", b)]), None);
        assert_eq!(
            duplicate(&[("uav1", a), ("uav2", b), ("uav1", c)]),
            Some(("uav1", a, c))
        );
    }
}
