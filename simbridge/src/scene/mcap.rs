//! `run.mcap`: the run as a Foxglove scene, written on a thread of its own.
//!
//! The runner hands each tick over a bounded channel and goes on; the
//! thread turns it into messages and writes them, so on a machine with a
//! spare core the file costs the run almost nothing, and on a busy one the
//! bound ([`BACKLOG`] ticks) makes the runner wait rather than hold an
//! unbounded backlog — nothing is dropped.
//!
//! The file is chunked (LZ4) with small chunks ([`CHUNK_BYTES`]), each
//! written when full: a run killed mid-way leaves every complete chunk on
//! disk, which a reader recovers without the summary (the Python `mcap`
//! reader does; `mcap recover` rewrites such a file whole). A finished
//! run's file ends with its summary: the channel, schema and
//! message-count statistics and the chunk index.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use mcap::records::MessageHeader;

use super::{ChannelSpec, SceneLog, SceneSink};
use crate::record::{AgentInfo, Event, TickRecord};

/// The run folder's MCAP file.
pub const RUN_MCAP: &str = "run.mcap";
/// Ticks the runner may be ahead of the writer.
pub const BACKLOG: usize = 256;
/// Uncompressed chunk size (bytes): what a killed run can lose at most.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// `/scene`'s rate in a file (Hz): the robots move at every tick with
/// `/tf`; the decorations (colours, arrows, links) at this rate, which
/// keeps the writer to about the cost of the run itself (the recording
/// bench).
pub const SCENE_HZ: f64 = 10.0;

/// Ticks between `/scene` updates at control period `dt_s`.
pub fn scene_every(dt_s: f64) -> u64 {
    ((1.0 / SCENE_HZ) / dt_s).round().max(1.0) as u64
}

/// The MCAP file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct McapError {
    /// The file.
    pub path: PathBuf,
    /// What failed.
    pub reason: String,
}

enum Job {
    Tick(Box<TickRecord>),
    Events(Vec<Event>),
}

/// Writes a run's `run.mcap` on its own thread.
#[derive(Debug)]
pub struct McapRecorder {
    path: PathBuf,
    tx: Option<SyncSender<Job>>,
    thread: Option<JoinHandle<Result<(), String>>>,
}

impl std::fmt::Debug for Job {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Job::Tick(rec) => write!(f, "Tick({})", rec.tick),
            Job::Events(e) => write!(f, "Events({})", e.len()),
        }
    }
}

/// An MCAP file as a [`SceneSink`].
pub struct McapFile {
    writer: mcap::Writer<BufWriter<File>>,
    /// Per channel id: the next sequence number.
    sequence: Vec<u32>,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile").finish_non_exhaustive()
    }
}

impl McapFile {
    /// Creates `path`: chunked, LZ4, the summary written at [`McapFile::close`].
    pub fn create(path: &Path) -> Result<McapFile, String> {
        let file = File::create(path).map_err(|e| e.to_string())?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            // LZ4 on this thread alone: zstd (even at level 1, without its
            // worker threads, which would take the core the run needs) cost
            // a 12-robot run 1.4× its time, LZ4 ~1.0× for a file still
            // smaller than trajectory.csv (the recording bench).
            .chunk_size(Some(CHUNK_BYTES))
            .library(concat!("flockmesh ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| e.to_string())?;
        Ok(McapFile {
            writer,
            sequence: Vec::new(),
        })
    }

    /// Writes the last chunk, the summary and the footer.
    pub fn close(mut self) -> Result<(), String> {
        self.writer.finish().map_err(|e| e.to_string())?;
        let mut w = self.writer.into_inner();
        std::io::Write::flush(&mut w).map_err(|e| e.to_string())
    }
}

impl SceneSink for McapFile {
    fn channels(&mut self, channels: &[ChannelSpec]) -> Result<(), String> {
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for c in channels {
            let schema_id = match schemas.get(c.schema_name.as_str()) {
                Some(&id) => id,
                None => {
                    let id = self
                        .writer
                        .add_schema(&c.schema_name, &c.schema_encoding, &c.schema)
                        .map_err(|e| e.to_string())?;
                    schemas.insert(&c.schema_name, id);
                    id
                }
            };
            let id = self
                .writer
                .add_channel(schema_id, &c.topic, &c.message_encoding, &BTreeMap::new())
                .map_err(|e| e.to_string())?;
            if id != c.id {
                return Err(format!("channel {} got id {id}, not {}", c.topic, c.id));
            }
        }
        self.sequence = vec![0; channels.len() + 1];
        Ok(())
    }

    fn message(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) -> Result<(), String> {
        let seq = &mut self.sequence[channel as usize];
        *seq += 1;
        let header = MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| e.to_string())
    }
}

impl McapRecorder {
    /// Creates `path` and starts the writer for `agents` (id order); log
    /// times are `time_base_ns + t · 10⁹` ([`SceneLog::new`]).
    pub fn create(
        path: &Path,
        agents: &[AgentInfo],
        time_base_ns: u64,
        dt_s: f64,
    ) -> Result<McapRecorder, McapError> {
        let err = |reason: String| McapError {
            path: path.to_path_buf(),
            reason,
        };
        let file = McapFile::create(path).map_err(err)?;
        let mut log = SceneLog::new(file, agents, time_base_ns)
            .map_err(err)?
            .with_scene_every(scene_every(dt_s));
        let (tx, rx) = sync_channel::<Job>(BACKLOG);
        let thread = std::thread::Builder::new()
            .name("run.mcap".into())
            .spawn(move || {
                for job in rx {
                    match job {
                        Job::Tick(rec) => log.tick(&rec),
                        Job::Events(events) => log.events(&events),
                    }
                    if let Some(e) = log.error() {
                        return Err(e.to_string());
                    }
                }
                let (file, _) = log.into_sink();
                file.close()
            })
            .map_err(|e| err(e.to_string()))?;
        Ok(McapRecorder {
            path: path.to_path_buf(),
            tx: Some(tx),
            thread: Some(thread),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn send(&mut self, job: Job) -> Result<(), McapError> {
        let sent = self.tx.as_ref().map(|tx| tx.send(job).is_ok());
        match sent {
            Some(true) => Ok(()),
            // The thread has gone: its error says why.
            _ => Err(self.join().err().unwrap_or_else(|| McapError {
                path: self.path.clone(),
                reason: "the writer stopped".into(),
            })),
        }
    }

    /// Queues one tick.
    pub fn tick(&mut self, rec: &TickRecord) -> Result<(), McapError> {
        self.send(Job::Tick(Box::new(rec.clone())))
    }

    /// Queues events (each is logged at its own time).
    pub fn events(&mut self, events: &[Event]) -> Result<(), McapError> {
        self.send(Job::Events(events.to_vec()))
    }

    fn join(&mut self) -> Result<(), McapError> {
        self.tx = None;
        match self.thread.take() {
            None => Ok(()),
            Some(t) => match t.join() {
                Ok(Ok(())) => Ok(()),
                Ok(Err(reason)) => Err(McapError {
                    path: self.path.clone(),
                    reason,
                }),
                Err(_) => Err(McapError {
                    path: self.path.clone(),
                    reason: "the writer panicked".into(),
                }),
            },
        }
    }

    /// Writes what is queued, the summary and the footer, and closes the
    /// file.
    pub fn finish(mut self) -> Result<PathBuf, McapError> {
        self.join()?;
        Ok(self.path.clone())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // A runner that fails still leaves a finalised file of what it had.
        let _ = self.join();
    }
}
