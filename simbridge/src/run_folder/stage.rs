//! Honest run folders: a run is written into a fresh sibling folder and
//! renamed into place only when it is complete, so a reader never mistakes
//! a killed or failed run for a finished one.
//!
//! [`Staged::begin`] creates `<out>.partial-<pid>` next to the run folder
//! `<out>` and writes the [`INCOMPLETE`] marker into it first (the pid, the
//! start time, the folder it is meant for). Every file of the run — the CSV
//! files, the JSON files, a mesh run's `agents/`, `logs/` and
//! `timing.json`, the plots — goes into that folder. [`Staged::commit`]
//! removes the marker and renames the folder to `<out>`.
//!
//! What is atomic on Linux, and so what is guaranteed: `rename(2)` of a
//! directory onto a path that is absent or an *empty* directory replaces it
//! in one step. Onto a non-empty directory it fails (`ENOTEMPTY`), so
//! replacing a previous run (`--force`) takes three steps: rename the old
//! run aside (`<out>.old-<pid>`), rename the new one in, remove the old one.
//! A crash at any point therefore leaves `<out>` as exactly one of: the
//! previous complete run, absent (between the two renames, with the old run
//! at `<out>.old-<pid>` and the new complete one at `<out>.partial-<pid>`),
//! or the new complete run. It is never half-written, and never a mix of
//! two runs: `--force` replaces the whole folder. A run that was killed
//! (even by SIGKILL) or failed is left as `<out>.partial-<pid>` holding the
//! marker, which [`RunFolder::open`](super::RunFolder::open) — and so the
//! report and the study — refuses to read; a run that failed cleanly also
//! appends when it stopped. The guarantee is against a process that dies,
//! not a machine that loses power: the files are not `fsync`ed.
//!
//! Without `replace`, a non-empty `<out>` is refused before the run starts
//! (and again at the rename, which never overwrites a non-empty folder).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// The marker a folder holds while it is being written. It is created
/// before anything else and removed only when the run is complete.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// How many `<out>.partial-<pid>[.<n>]` names are tried (a leftover folder
/// of a dead process that had the same pid takes one).
const NAME_ATTEMPTS: u32 = 100;

/// The run folder could not be staged or put in place.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// The output folder holds files and replacing it was not asked for.
    #[error(
        "the output folder {} is not empty (use --force to replace it, or --out DIR)",
        path.display()
    )]
    NotEmpty {
        /// The output folder.
        path: PathBuf,
    },
    /// The output path exists and is not a folder.
    #[error("the output path {} exists and is not a folder", path.display())]
    NotAFolder {
        /// The output path.
        path: PathBuf,
    },
    /// The output path has no last component to name a sibling after.
    #[error("the output path {} does not name a folder (give --out DIR)", path.display())]
    NoName {
        /// The output path.
        path: PathBuf,
    },
    /// A file system operation failed.
    #[error("{what} {}: {error}", path.display())]
    Io {
        /// What was being done.
        what: &'static str,
        /// The path it was done to.
        path: PathBuf,
        /// The IO error.
        error: std::io::Error,
    },
}

fn io<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> StageError + 'a {
    move |error| StageError::Io {
        what,
        path: path.to_path_buf(),
        error,
    }
}

fn unix_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// Whether `dir` exists and holds at least one entry.
fn non_empty(dir: &Path) -> Result<bool, StageError> {
    match fs::read_dir(dir) {
        Ok(mut entries) => Ok(entries.next().is_some()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(error) => Err(StageError::Io {
            what: "cannot read the output folder",
            path: dir.to_path_buf(),
            error,
        }),
    }
}

/// The partial folder a run this process starts for `target` writes into
/// (the first name [`Staged::begin`] tries): for a caller that watches its
/// own run's files while it goes, as the bench does with the agents' pids.
pub fn partial_dir(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    target.with_file_name(format!("{name}.partial-{}", std::process::id()))
}

/// A run being written: its folder under a partial name, with the
/// [`INCOMPLETE`] marker, until [`Staged::commit`].
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    partial: PathBuf,
    replace: bool,
    committed: bool,
}

impl Staged {
    /// Refuses a non-empty `target` unless `replace`, then creates the
    /// partial sibling folder and its marker.
    pub fn begin(target: &Path, replace: bool) -> Result<Staged, StageError> {
        let name = target
            .file_name()
            .ok_or_else(|| StageError::NoName {
                path: target.to_path_buf(),
            })?
            .to_string_lossy()
            .into_owned();
        if target.exists() && !target.is_dir() {
            return Err(StageError::NotAFolder {
                path: target.to_path_buf(),
            });
        }
        if !replace && non_empty(target)? {
            return Err(StageError::NotEmpty {
                path: target.to_path_buf(),
            });
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        fs::create_dir_all(&parent).map_err(io("cannot create", &parent))?;
        let pid = std::process::id();
        let mut attempt = 0;
        let partial = loop {
            let candidate = match attempt {
                0 => parent.join(format!("{name}.partial-{pid}")),
                n => parent.join(format!("{name}.partial-{pid}.{n}")),
            };
            match fs::create_dir(&candidate) {
                Ok(()) => break candidate,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    attempt += 1;
                    if attempt == NAME_ATTEMPTS {
                        return Err(io("cannot create", &candidate)(e));
                    }
                }
                Err(e) => return Err(io("cannot create", &candidate)(e)),
            }
        };
        let staged = Staged {
            target: target.to_path_buf(),
            partial,
            replace,
            committed: false,
        };
        staged.write_marker(&format!(
            "# This run folder is incomplete: a run is writing it, or it was killed or\n\
             # failed before it finished. Nothing here is a result.\n\
             pid = {pid}\n\
             started_unix_s = {}\n\
             target = {:?}\n",
            unix_s(),
            target.display().to_string()
        ))?;
        Ok(staged)
    }

    /// The folder the run writes into.
    pub fn dir(&self) -> &Path {
        &self.partial
    }

    /// The folder the run will be at once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn marker(&self) -> PathBuf {
        self.partial.join(INCOMPLETE)
    }

    fn write_marker(&self, text: &str) -> Result<(), StageError> {
        let path = self.marker();
        fs::write(&path, text).map_err(io("cannot write", &path))
    }

    /// Removes the marker and puts the complete run at its target,
    /// replacing a previous run as a whole when `replace` was given.
    /// Returns the target. On failure the marker is written back, so the
    /// partial folder still says what it is.
    pub fn commit(mut self) -> Result<PathBuf, StageError> {
        if !self.replace && non_empty(&self.target)? {
            return Err(StageError::NotEmpty {
                path: self.target.clone(),
            });
        }
        let marker = self.marker();
        let text = fs::read_to_string(&marker).unwrap_or_default();
        fs::remove_file(&marker).map_err(io("cannot remove", &marker))?;
        match self.put_in_place() {
            Ok(()) => {
                self.committed = true;
                Ok(self.target.clone())
            }
            Err(e) => {
                let _ = self.write_marker(&format!("{text}commit_failed = {:?}\n", e.to_string()));
                Err(e)
            }
        }
    }

    fn put_in_place(&self) -> Result<(), StageError> {
        match fs::rename(&self.partial, &self.target) {
            Ok(()) => return Ok(()),
            // Anything but "the target is a non-empty folder" is an error.
            Err(e) if !(self.replace && non_empty(&self.target)?) => {
                return Err(io("cannot rename the run folder to", &self.target)(e))
            }
            Err(_) => {}
        }
        let name = self
            .target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let old = self
            .target
            .with_file_name(format!("{name}.old-{}", std::process::id()));
        if old.exists() {
            fs::remove_dir_all(&old).map_err(io("cannot remove", &old))?;
        }
        fs::rename(&self.target, &old).map_err(io("cannot move the previous run to", &old))?;
        fs::rename(&self.partial, &self.target)
            .map_err(io("cannot rename the run folder to", &self.target))?;
        fs::remove_dir_all(&old).map_err(io("cannot remove the previous run", &old))
    }
}

impl Drop for Staged {
    /// A run that stopped without committing (an error, an interrupt) says
    /// so in its marker; one killed outright keeps the marker as written.
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        tracing::warn!(
            folder = %self.partial.display(),
            "the run stopped before it was complete; its folder is left, marked {INCOMPLETE}"
        );
        if let Ok(mut f) = fs::OpenOptions::new().append(true).open(self.marker()) {
            let _ = writeln!(
                f,
                "stopped_unix_s = {}\n# The run stopped before it was complete.",
                unix_s()
            );
        }
    }
}
