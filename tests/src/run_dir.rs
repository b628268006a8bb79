//! A run in progress writes `<run>.partial-<pid>/` and renames it to `<run>`
//! only when complete (`flockmesh_simbridge::run_folder::Staged`); tests that
//! watch a run's files while it goes find them here.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The folder a run in progress writes: `<run>.partial-<pid>` beside
/// `run` (the run folder appears only when the run is complete,
/// `flockmesh_simbridge::run_folder::Staged`), the newest if there are
/// several; `None` while there is none.
pub fn partial_run_dir(run: &Path) -> Option<PathBuf> {
    let name = format!("{}.partial-", run.file_name()?.to_string_lossy());
    let parent = run.parent()?;
    std::fs::read_dir(parent)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(&name))
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .max()
        .map(|(_, path)| path)
}

/// Waits, at most `timeout`, until the run in progress for `run` has
/// written `relative` (`agents/uav3.toml`, `logs/pids`) and returns its
/// path, in the partial folder or, once the run is complete, in `run`.
pub fn wait_for_run_file(run: &Path, relative: &str, timeout: Duration) -> Option<PathBuf> {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        for dir in partial_run_dir(run).into_iter().chain([run.to_path_buf()]) {
            let path = dir.join(relative);
            if path.is_file() {
                return Some(path);
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    None
}
