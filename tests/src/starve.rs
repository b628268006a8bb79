//! A CPU-starved machine, for the tests that prove a lockstep run does not
//! depend on how fast the machine is.
//!
//! [`Starvation::start`] pins busy threads ("hogs") to one core, and
//! [`Starvation::launch`] starts a run whose every process (the simbridge
//! and, by inheritance, each agent it spawns) is pinned to that same core:
//! the whole mesh shares a fraction of one core with the hogs. Nothing here
//! waits on the clock; the hogs stop when the guard drops.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use anyhow::{Context, Result};
use nix::sched::{sched_getaffinity, sched_setaffinity, CpuSet};
use nix::unistd::Pid;

use crate::Process;

/// Busy threads on one core, and a way to run processes on that core.
#[derive(Debug)]
pub struct Starvation {
    cpu: usize,
    stop: Arc<AtomicBool>,
    hogs: Vec<JoinHandle<()>>,
}

impl Starvation {
    /// Starts `hogs` busy threads pinned to the first core this process
    /// may run on.
    pub fn start(hogs: usize) -> Result<Self> {
        let mine = sched_getaffinity(Pid::from_raw(0)).context("reading the CPU affinity")?;
        let cpu = (0..CpuSet::count())
            .find(|&c| mine.is_set(c).unwrap_or(false))
            .context("no CPU in this process's affinity mask")?;
        let stop = Arc::new(AtomicBool::new(false));
        let hogs = (0..hogs)
            .map(|i| {
                let stop = stop.clone();
                std::thread::Builder::new()
                    .name(format!("cpu-hog-{i}"))
                    .spawn(move || {
                        // A hog that cannot pin itself would load the
                        // wrong core: it stops instead (the test then
                        // sees no starvation in `pinned`, below).
                        if pin_current_thread(cpu).is_err() {
                            return;
                        }
                        let mut x = 0u64;
                        while !stop.load(Ordering::Relaxed) {
                            for _ in 0..10_000 {
                                x = std::hint::black_box(
                                    x.wrapping_mul(6364136223846793005).wrapping_add(1),
                                );
                            }
                        }
                    })
                    .context("spawning a CPU hog")
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Starvation { cpu, stop, hogs })
    }

    /// The core the hogs and the launched runs share.
    pub fn cpu(&self) -> usize {
        self.cpu
    }

    /// Like [`crate::launch`], with the simbridge (and so every agent it
    /// spawns) pinned to the starved core. The calling thread is pinned
    /// for the spawn only (a child inherits its parent thread's mask).
    pub fn launch(
        &self,
        scenario: &Path,
        mode: &str,
        run_dir: &Path,
        extra: &[&str],
    ) -> Result<Process> {
        let before = sched_getaffinity(Pid::from_raw(0)).context("reading the CPU affinity")?;
        pin_current_thread(self.cpu)?;
        let launched = crate::launch(scenario, mode, run_dir, extra);
        sched_setaffinity(Pid::from_raw(0), &before).context("restoring the CPU affinity")?;
        launched
    }

    /// Whether `pid` runs on the starved core only (read back from the
    /// kernel, so a test can assert the starvation it claims).
    pub fn pinned(&self, pid: u32) -> Result<bool> {
        let pid = i32::try_from(pid).context("pid out of range")?;
        let set = sched_getaffinity(Pid::from_raw(pid)).context("reading a child's affinity")?;
        let cpus: Vec<usize> = (0..CpuSet::count())
            .filter(|&c| set.is_set(c).unwrap_or(false))
            .collect();
        Ok(cpus == [self.cpu] && self.hogs.iter().all(|h| !h.is_finished()))
    }
}

impl Drop for Starvation {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for h in self.hogs.drain(..) {
            let _ = h.join();
        }
    }
}

fn pin_current_thread(cpu: usize) -> Result<()> {
    let mut set = CpuSet::new();
    set.set(cpu).context("CPU index out of range")?;
    sched_setaffinity(Pid::from_raw(0), &set).context("pinning to one CPU")
}
