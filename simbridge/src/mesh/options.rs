//! What a mesh run is asked for (mode, agents, timing) and where its
//! agent binary and ports come from.

use super::*;

/// Lockstep or realtime (`"lockstep"` / `"realtime"` in `timing.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshMode {
    /// Deterministic, one tick at a time.
    Lockstep,
    /// On the wall clock.
    Realtime,
}

/// Who starts the agents.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Agents {
    /// Spawn `flockmesh-agent` (this binary, or the path given).
    Spawn {
        /// The agent binary.
        binary: PathBuf,
    },
    /// Spawn nothing; wait for the scenario's ids to appear.
    External,
}

/// Options of [`run_mesh`].
#[derive(Clone, Debug)]
pub struct MeshOptions {
    /// Run folder and progress.
    pub run: RunOptions,
    /// Lockstep or realtime.
    pub mode: MeshMode,
    /// Spawned or external agents.
    pub agents: Agents,
    /// Peer mode for everyone (explicit loopback endpoints) instead of a
    /// router with client agents.
    pub peer: bool,
    /// The simbridge's listen endpoint; default `tcp/127.0.0.1:<free>`.
    pub listen: Option<String>,
    /// Lab mode for the simbridge's session and the agents it spawns: a
    /// `listen` endpoint off loopback makes the mesh open to other hosts,
    /// which Flockmesh refuses without it.
    pub lab: bool,
    /// How long to wait for every `alive/<id>` token.
    pub ready_timeout: Duration,
    /// Lockstep: how long a tick may go without progress (no pose and no
    /// command of the tick arriving) before the run fails.
    pub tick_timeout: Duration,
    /// SIGINT → SIGKILL grace period for children.
    pub grace: Duration,
    /// Zenoh link lease (ms) of the simbridge and the agents it spawns;
    /// `None`: [`DEFAULT_LEASE_MS`] in realtime, [`LOCKSTEP_LEASE_MS`] in
    /// lockstep.
    pub lease_ms: Option<u64>,
    /// Sharded pose keys with this cell size (m) in every agent file
    /// (`pose_cell_m`; in lockstep the clock names every UAV's cell);
    /// `None`: the flat layout.
    pub pose_cell_m: Option<f64>,
    /// How many agents each spawned process runs: 1, one `flockmesh-agent
    /// run` per robot (the field layout); more, `flockmesh-agent host`
    /// processes of K agents each (docs/hosts.md).
    pub agents_per_process: AgentsPerProcess,
}

/// `--agents-per-process K` or `auto`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentsPerProcess {
    /// K agents per process (1: one `run` per robot).
    Fixed(usize),
    /// Chosen for the machine: [`AgentsPerProcess::resolve`].
    Auto,
}

impl std::str::FromStr for AgentsPerProcess {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(AgentsPerProcess::Auto),
            _ => match s.parse::<usize>() {
                Ok(k) if k >= 1 => Ok(AgentsPerProcess::Fixed(k)),
                _ => Err(format!("{s:?}: a count of at least 1, or `auto`")),
            },
        }
    }
}

impl AgentsPerProcess {
    /// K for `agents` agents on a machine of `cores` cores. `auto`: about
    /// two host processes per core (so each core has a second process to
    /// run while one waits), K = ceil(agents / (2 × cores)), at least 1.
    pub fn resolve(self, agents: usize, cores: usize) -> usize {
        match self {
            AgentsPerProcess::Fixed(k) => k.max(1),
            AgentsPerProcess::Auto => agents.div_ceil(2 * cores.max(1)).max(1),
        }
    }
}

/// The scenario's agents in order, in chunks of `k`: one process each.
pub fn group<T: Clone>(agents: &[T], k: usize) -> Vec<Vec<T>> {
    agents.chunks(k.max(1)).map(<[T]>::to_vec).collect()
}

/// The field configuration's lease: a paused or cut-off agent loses its
/// liveliness tokens (its neighbours drop it, a coordinator is replaced)
/// within about a second, as on robots.
pub const DEFAULT_LEASE_MS: u64 = 1000;

/// Lockstep's lease: the roster changes only at the scenario's faults, so
/// a lease serves only to notice a link that is really gone. A short one
/// would let a starved machine (keep-alives not sent in time) take a live
/// agent off the roster and change the run.
pub const LOCKSTEP_LEASE_MS: u64 = 30_000;

impl MeshOptions {
    /// Defaults: 30 s to get ready, 30 s without progress in a tick, 2 s
    /// grace, router mode.
    pub fn new(run: RunOptions, mode: MeshMode, agents: Agents) -> Self {
        MeshOptions {
            run,
            mode,
            agents,
            peer: false,
            listen: None,
            lab: false,
            ready_timeout: Duration::from_secs(30),
            tick_timeout: Duration::from_secs(30),
            grace: Duration::from_secs(2),
            lease_ms: None,
            pose_cell_m: None,
            agents_per_process: AgentsPerProcess::Fixed(1),
        }
    }

    /// The lease in force: the one given, else the mode's default.
    pub fn lease(&self) -> u64 {
        self.lease_ms.unwrap_or(match self.mode {
            MeshMode::Lockstep => LOCKSTEP_LEASE_MS,
            MeshMode::Realtime => DEFAULT_LEASE_MS,
        })
    }
}

/// A free TCP port on 127.0.0.1 (bound, read, released).
pub fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("cannot bind a loopback port")?;
    Ok(l.local_addr()?.port())
}

/// The agent binary next to the current executable (`flockmesh-agent`),
/// also looking one folder up (test executables live in `deps/`).
pub fn default_agent_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the current executable")?;
    let mut dir = exe.parent().map(Path::to_path_buf);
    for _ in 0..2 {
        let Some(d) = dir else { break };
        let candidate = d.join("flockmesh-agent");
        if candidate.is_file() {
            return Ok(candidate);
        }
        dir = d.parent().map(Path::to_path_buf);
    }
    bail!(
        "flockmesh-agent not found next to {} (build it with `cargo build --workspace --bins`, \
         or pass --agent-bin PATH)",
        exe.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agents_per_process_parses_and_resolves() {
        assert_eq!("3".parse(), Ok(AgentsPerProcess::Fixed(3)));
        assert_eq!("auto".parse(), Ok(AgentsPerProcess::Auto));
        assert!("0".parse::<AgentsPerProcess>().is_err());
        assert!("many".parse::<AgentsPerProcess>().is_err());
        assert_eq!(AgentsPerProcess::Fixed(3).resolve(10, 2), 3);
        // About 2 x cores hosts, at least one agent each.
        assert_eq!(AgentsPerProcess::Auto.resolve(200, 2), 50);
        assert_eq!(AgentsPerProcess::Auto.resolve(6, 2), 2);
        assert_eq!(AgentsPerProcess::Auto.resolve(3, 2), 1);
        assert_eq!(AgentsPerProcess::Auto.resolve(0, 0), 1);
    }

    #[test]
    fn hosts_take_the_agents_in_order_in_chunks() {
        let ids: Vec<String> = (1..=7).map(|i| format!("uav{i}")).collect();
        // As the launcher groups them: (id, file) pairs in scenario order.
        let groups = group(&ids, 3);
        assert_eq!(groups.len(), 3);
        assert_eq!(groups[0], ["uav1", "uav2", "uav3"]);
        assert_eq!(groups[2], ["uav7"]);
        assert_eq!(group(&ids, 1).len(), 7);
        assert_eq!(group(&ids, 10), vec![ids.clone()]);
    }
}
