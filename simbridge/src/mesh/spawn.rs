//! Starting the agents of a run: one `flockmesh-agent run` per robot, or
//! (`--agents-per-process K`, K > 1) the scenario's agents in order, in
//! chunks of K, each chunk one `flockmesh-agent host` process.

use self::children::HostCommand;
use super::*;

/// Spawns every agent of `files` (in scenario order) with `binary`,
/// connected to the simbridge's `listen` endpoint.
pub(super) fn spawn_agents(
    children: &mut Children,
    binary: &Path,
    files: &[(String, PathBuf)],
    options: &MeshOptions,
    listen: &str,
    logs: &Path,
    seal: Option<&Seal>,
) -> Result<()> {
    let cores = std::thread::available_parallelism().map_or(1, usize::from);
    let k = options.agents_per_process.resolve(files.len(), cores);
    for (n, group) in options::group(files, k).into_iter().enumerate() {
        let mut args = if k == 1 {
            vec!["run".to_string()]
        } else {
            vec!["host".to_string()]
        };
        args.extend(group.iter().map(|(_, file)| file.display().to_string()));
        args.extend(zenoh_args(options, listen)?);
        let ids: Vec<String> = group.into_iter().map(|(id, _)| id).collect();
        if k == 1 {
            children.spawn(
                &ids[0],
                AgentCommand {
                    program: binary.to_path_buf(),
                    args,
                    log: logs.join(format!("{}.log", ids[0])),
                    seal: seal.cloned(),
                },
            )?;
        } else {
            children.spawn_host(HostCommand {
                program: binary.to_path_buf(),
                args,
                ids,
                log: logs.join(format!("host-{}.log", n + 1)),
                seal: seal.cloned(),
            })?;
        }
    }
    Ok(())
}

/// The Zenoh and lifetime arguments of one agent or host process.
fn zenoh_args(options: &MeshOptions, listen: &str) -> Result<Vec<String>> {
    let mut args: Vec<String> = Vec::new();
    if options.peer {
        args.extend([
            "--mode".into(),
            "peer".into(),
            "--listen".into(),
            format!("tcp/127.0.0.1:{}", free_port()?),
        ]);
    } else {
        args.extend(["--mode".into(), "client".into()]);
    }
    args.extend([
        "--connect".into(),
        listen.to_string(),
        "--no-multicast-scouting".into(),
        "--lease-ms".into(),
        options.lease().to_string(),
    ]);
    if options.lab {
        args.push("--lab".into());
    }
    // The kernel stops the agent if this process dies without cleaning up
    // (SIGKILL); see `flockmesh-agent run --help`.
    #[cfg(target_os = "linux")]
    args.extend(["--parent-pid".into(), std::process::id().to_string()]);
    Ok(args)
}
