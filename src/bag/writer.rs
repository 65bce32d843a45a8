//! [`RunLog`]: the run log writer. One rosbag2 bag directory per run in a log directory
//! (`PREFIX_YYYYMMDDTHHMMSSZ/`, its MCAP files `PREFIX_YYYYMMDDTHHMMSSZ_N.mcap` rotated by size
//! and by duration, and its `metadata.yaml`), crash-safe, with a retention limit on the log
//! directory's total size.
//!
//! `metadata.yaml` is written at each rotation (listing the files finished so far) and at
//! [`RunLog::finish`] (all of them); after a crash, [`crate::bag::reindex`] rebuilds it.
//!
//! Crash safety: messages collect in an in-memory chunk that is written whole to the file
//! (and handed to the kernel) when it is [`RunLogOptions::chunk_flush_interval_s`] old, when
//! it reaches [`RunLogOptions::max_chunk_bytes`], and on [`RunLog::finish`]. The file
//! therefore only ever holds complete records, save for the one being written at a kill: a
//! `kill -9` loses at most the open chunk, and [`crate::bag::recover()`] turns what is left
//! into a complete file. Schemas, channels (in a first chunk of their own, as the MCAP
//! library puts them) and the parameters are written and handed to the kernel when the file
//! is created, so they survive whatever happens later.

use super::metadata::{offered_qos_profiles, BagMetadata, FileStats, TopicStats};
use super::retention;
use super::schema::{self, Channel};
use super::{cdr, datetime::UtcTime, BagError, PARAMETERS_METADATA, ROSBAG2_METADATA};
use crate::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump, TopicQos};
use crate::params::Config;
use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// Bytes a message adds to a file beyond its data: the message record's opcode, length,
/// channel id, sequence and two times (31) and its message-index entry (16).
const MESSAGE_OVERHEAD_BYTES: u64 = 47;

/// The MCAP profile rosbag2 writes and ROS 2 tools expect.
pub const PROFILE: &str = "ros2";

/// The topic of each message type in a run log: the names on the ROS graph, which the node
/// may remap by parameter.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogTopics {
    /// SpeedBump input (default `/speed_bump`).
    pub speed_bump: String,
    /// SpeedAdvisory output (default `/speed_advisory`).
    pub speed_advisory: String,
    /// `diagnostic_msgs/msg/DiagnosticArray` output (default `/diagnostics`).
    pub diagnostics: String,
    /// OptimiserTrace output (default `/speed_advisor/trace`).
    pub trace: String,
}

impl Default for LogTopics {
    fn default() -> Self {
        Self {
            speed_bump: Channel::SpeedBump.default_topic().to_string(),
            speed_advisory: Channel::SpeedAdvisory.default_topic().to_string(),
            diagnostics: Channel::Diagnostics.default_topic().to_string(),
            trace: Channel::Trace.default_topic().to_string(),
        }
    }
}

impl LogTopics {
    /// (topic, type name, QoS) of every channel, in channel-id order ([`Channel`]).
    pub fn channels(&self) -> [(&str, &'static str, TopicQos); 4] {
        Channel::ALL.map(|channel| {
            let topic = match channel {
                Channel::SpeedBump => &self.speed_bump,
                Channel::SpeedAdvisory => &self.speed_advisory,
                Channel::Diagnostics => &self.diagnostics,
                Channel::Trace => &self.trace,
            };
            (topic.as_str(), channel.type_name(), channel.qos())
        })
    }
}

/// How and where a [`RunLog`] writes.
#[derive(Clone, Debug, PartialEq)]
pub struct RunLogOptions {
    /// The log directory; created if missing. Each run is a bag directory in it.
    pub dir: PathBuf,
    /// Name prefix: a run is the directory `PREFIX_YYYYMMDDTHHMMSSZ` (UTC start of the run)
    /// holding `PREFIX_YYYYMMDDTHHMMSSZ_N.mcap` (N the rotation index from 0).
    pub prefix: String,
    /// The open chunk is written to the file once its first message is this old (s, > 0):
    /// what a crash can lose. rosbag2's equivalent is its cache flush.
    pub chunk_flush_interval_s: f64,
    /// The open chunk is written once its messages reach this many bytes (> 0).
    pub max_chunk_bytes: u64,
    /// A new file is started before a message that would take the file's data past this many
    /// bytes (0 = no limit). The summary written at the end adds a few kB (the schemas).
    pub max_file_bytes: u64,
    /// A new file is started for a message this long (s) after the file's first message
    /// (0 = no limit).
    pub max_file_duration_s: f64,
    /// Limit on the total size of the runs in the log directory (bytes; 0 = no limit),
    /// enforced when a run starts and at each rotation: the oldest runs are deleted first, then
    /// the oldest finished files of the current run; the file being written never. The
    /// directory can pass the limit by the growth of the open file, at most one file's worth
    /// when rotation by size is on.
    pub retention_bytes: u64,
    /// Topic names of the channels.
    pub topics: LogTopics,
    /// Also fsync the file at each chunk flush: survives a power cut, not only a killed
    /// process, at the cost of a disk sync per flush.
    pub sync_on_flush: bool,
}

impl Default for RunLogOptions {
    fn default() -> Self {
        Self {
            dir: PathBuf::from("log"),
            prefix: "speed_advisor".to_string(),
            chunk_flush_interval_s: 1.0,
            max_chunk_bytes: 1024 * 1024,
            max_file_bytes: 0,
            max_file_duration_s: 0.0,
            retention_bytes: 0,
            topics: LogTopics::default(),
            sync_on_flush: false,
        }
    }
}

impl RunLogOptions {
    /// Checks the numbers, naming the bad one.
    fn validate(&self) -> Result<(), BagError> {
        if !(self.chunk_flush_interval_s.is_finite() && self.chunk_flush_interval_s > 0.0) {
            return Err(BagError::InvalidOption(format!(
                "chunk_flush_interval_s must be a finite number > 0 s, got {}",
                self.chunk_flush_interval_s
            )));
        }
        if !(self.max_file_duration_s.is_finite() && self.max_file_duration_s >= 0.0) {
            return Err(BagError::InvalidOption(format!(
                "max_file_duration_s must be a finite number >= 0 s, got {}",
                self.max_file_duration_s
            )));
        }
        if self.max_chunk_bytes == 0 {
            return Err(BagError::InvalidOption(
                "max_chunk_bytes must be > 0".to_string(),
            ));
        }
        if self.prefix.is_empty() || self.prefix.contains(['/', '\\']) {
            return Err(BagError::InvalidOption(format!(
                "prefix must be a non-empty file name part, got {:?}",
                self.prefix
            )));
        }
        let channels = self.topics.channels();
        for (k, (topic, _, _)) in channels.iter().enumerate() {
            if !topic.starts_with('/') || topic.len() < 2 {
                return Err(BagError::InvalidOption(format!(
                    "topic {topic:?} must be an absolute ROS name"
                )));
            }
            if channels[..k].iter().any(|(t, _, _)| t == topic) {
                return Err(BagError::InvalidOption(format!(
                    "topic {topic} is given for two message types"
                )));
            }
        }
        Ok(())
    }
}

/// The parameters of `config` as (name, value) text pairs, in table order: what
/// [`RunLog::create`] records as the parameters in force.
pub fn parameters_of(config: &Config) -> Vec<(String, String)> {
    config
        .to_params()
        .into_iter()
        .map(|(name, value)| (name.to_string(), value.to_string()))
        .collect()
}

/// A file sink that counts the bytes handed to it, so the log knows its file size without
/// asking the file system. Seeking is refused: the MCAP writer runs in non-seeking mode
/// (whole chunks buffered in memory), which is what makes the file crash-safe.
struct Sink {
    file: BufWriter<File>,
    written: Arc<AtomicU64>,
    /// fsync on each flush.
    sync: bool,
}

impl Write for Sink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.written.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()?;
        if self.sync {
            self.file.get_ref().sync_data()?;
        }
        Ok(())
    }
}

impl Seek for Sink {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let at = self.written.load(Ordering::Relaxed);
        match pos {
            SeekFrom::Current(0) => Ok(at),
            SeekFrom::Start(n) if n == at => Ok(at),
            _ => Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "run log files are written without seeking",
            )),
        }
    }
}

/// One open MCAP file of the run.
struct OpenFile {
    writer: Writer<Sink>,
    path: PathBuf,
    /// Bytes handed to the file so far.
    written: Arc<AtomicU64>,
    /// Channel id of each topic.
    channels: BTreeMap<String, u16>,
    /// Next sequence number of each channel.
    sequences: BTreeMap<u16, u32>,
    /// Log time of the file's first message (ns), for rotation by duration.
    first_log_ns: Option<u64>,
    /// Log time of its last message (ns).
    last_log_ns: u64,
    /// Messages of each channel id.
    counts: BTreeMap<u16, u64>,
    /// Messages in the file.
    messages: u64,
    /// Messages of the open chunk, and their bytes.
    pending_messages: u64,
    pending_bytes: u64,
    /// Log time at which the open chunk got its first message (ns).
    chunk_opened_ns: u64,
}

impl OpenFile {
    /// Creates the file and writes header, schemas, channels and parameters, and hands them
    /// to the kernel at once so they survive any later crash.
    fn create(
        path: PathBuf,
        parameters: &[(String, String)],
        options: &RunLogOptions,
    ) -> Result<Self, BagError> {
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(|e| BagError::io(&path, e))?;
        let written = Arc::new(AtomicU64::new(0));
        let sink = Sink {
            file: BufWriter::new(file),
            written: written.clone(),
            sync: options.sync_on_flush,
        };
        let mcap_options = WriteOptions::new()
            .profile(PROFILE)
            .library(concat!(
                "speed-advisor ",
                env!("CARGO_PKG_VERSION"),
                " (mcap-rs)"
            ))
            .compression(None)
            // Chunks are cut by this module (time and size), never by the library.
            .chunk_size(None)
            .disable_seeking(true);
        let mut writer = mcap_options.create(sink)?;
        let mut channels = BTreeMap::new();
        for (topic, type_name, qos) in options.topics.channels() {
            let text = schema::definition(type_name).unwrap_or_default();
            let schema_id = writer.add_schema(type_name, "ros2msg", text.as_bytes())?;
            // rosbag2 records each topic's QoS here, and `ros2 bag play` offers it.
            let metadata = BTreeMap::from([(
                "offered_qos_profiles".to_string(),
                offered_qos_profiles(qos),
            )]);
            let id = writer.add_channel(schema_id, topic, "cdr", &metadata)?;
            channels.insert(topic.to_string(), id);
        }
        writer.write_metadata(&rosbag2_metadata())?;
        writer.write_metadata(&parameters_metadata(parameters))?;
        writer.flush()?;
        Ok(Self {
            writer,
            path,
            written,
            channels,
            sequences: BTreeMap::new(),
            first_log_ns: None,
            last_log_ns: 0,
            counts: BTreeMap::new(),
            messages: 0,
            pending_messages: 0,
            pending_bytes: 0,
            chunk_opened_ns: 0,
        })
    }

    /// File size once the open chunk is written (bytes).
    fn size_bytes(&self) -> u64 {
        self.written.load(Ordering::Relaxed) + self.pending_bytes
    }

    /// Writes the open chunk and hands the file's buffer to the kernel.
    fn flush(&mut self) -> Result<(), BagError> {
        self.writer.flush()?;
        self.pending_messages = 0;
        self.pending_bytes = 0;
        Ok(())
    }

    /// The file's entry in `metadata.yaml`, with its count per topic.
    fn stats(&self) -> Done {
        let counts = self
            .channels
            .iter()
            .map(|(topic, id)| {
                (
                    topic.clone(),
                    self.counts.get(id).copied().unwrap_or_default(),
                )
            })
            .collect();
        Done {
            path: self.path.clone(),
            stats: FileStats {
                path: file_name(&self.path),
                starting_time_ns: self.first_log_ns.unwrap_or(0),
                duration_ns: self
                    .first_log_ns
                    .map_or(0, |f| self.last_log_ns.saturating_sub(f)),
                message_count: self.messages,
            },
            counts,
        }
    }

    /// Writes the last chunk, the summary and the footer, and syncs the file to disk.
    fn finish(mut self) -> Result<Done, BagError> {
        let done = self.stats();
        self.writer.finish()?;
        let mut sink = self.writer.into_inner();
        sink.file.flush().map_err(|e| BagError::io(&self.path, e))?;
        sink.file
            .get_ref()
            .sync_all()
            .map_err(|e| BagError::io(&self.path, e))?;
        Ok(done)
    }
}

/// A finished file of the run: its path, its `metadata.yaml` entry and its count per topic.
#[derive(Clone, Debug)]
struct Done {
    path: PathBuf,
    stats: FileStats,
    counts: BTreeMap<String, u64>,
}

/// The file name of `path` as text.
fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The parameters as an MCAP metadata record.
fn parameters_metadata(parameters: &[(String, String)]) -> Metadata {
    Metadata {
        name: PARAMETERS_METADATA.to_string(),
        metadata: parameters.iter().cloned().collect(),
    }
}

/// The [`ROSBAG2_METADATA`] record: `ROS_DISTRO` from the environment, as rosbag2 records it
/// (empty where it is unset).
fn rosbag2_metadata() -> Metadata {
    let distro = std::env::var("ROS_DISTRO").unwrap_or_default();
    Metadata {
        name: ROSBAG2_METADATA.to_string(),
        metadata: BTreeMap::from([("ROS_DISTRO".to_string(), distro)]),
    }
}

/// Seconds to nanoseconds, saturating.
fn secs_to_ns(seconds: f64) -> u64 {
    (seconds * 1e9).round().clamp(0.0, u64::MAX as f64) as u64
}

/// The run log: every message of a run, in a rosbag2 bag directory of MCAP files.
///
/// Times are the caller's clock, nanoseconds since the Unix epoch. Dropping the log without
/// [`RunLog::finish`] still finishes the open file, but without reporting errors and without
/// the final `metadata.yaml`.
pub struct RunLog {
    options: RunLogOptions,
    parameters: Vec<(String, String)>,
    /// Name of the run, `PREFIX_YYYYMMDDTHHMMSSZ`: its directory and its files' stem.
    stem: String,
    /// The run's bag directory.
    run_dir: PathBuf,
    /// Rotation index of the open file.
    index: u32,
    current: Option<OpenFile>,
    /// Files finished so far and still on disk.
    finished: Vec<Done>,
    /// Messages in the finished files (also those deleted by retention).
    finished_messages: u64,
    /// Runs and files deleted by the retention limit so far.
    removed: Vec<PathBuf>,
    /// The last failure to delete for the retention limit (logging goes on).
    retention_failure: Option<String>,
}

impl RunLog {
    /// Starts the run's log: creates `options.dir` if missing and the first file, named after
    /// `now_ns` (ns since the Unix epoch, UTC), with the schemas, the channels of every topic
    /// and `parameters` (name, value) as the metadata record [`PARAMETERS_METADATA`].
    pub fn create(
        options: &RunLogOptions,
        parameters: &[(String, String)],
        now_ns: u64,
    ) -> Result<Self, BagError> {
        options.validate()?;
        std::fs::create_dir_all(&options.dir).map_err(|e| BagError::io(&options.dir, e))?;
        let base = format!(
            "{}_{}",
            options.prefix,
            UtcTime::from_unix_ns(now_ns).compact()
        );
        // Two runs started within one second get distinct names rather than clobbering:
        // creating the directory claims the name.
        let mut stem = base.clone();
        let mut n = 1;
        let run_dir = loop {
            let run_dir = options.dir.join(&stem);
            match std::fs::create_dir(&run_dir) {
                Ok(()) => break run_dir,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 10_000 => {
                    n += 1;
                    stem = format!("{base}-{n}");
                }
                Err(e) => return Err(BagError::io(&run_dir, e)),
            }
        };
        let path = run_dir.join(format!("{stem}_0.mcap"));
        let current = match OpenFile::create(path, parameters, options) {
            Ok(file) => file,
            Err(e) => {
                // Leave no empty run behind.
                let _ = std::fs::remove_dir_all(&run_dir);
                return Err(e);
            }
        };
        let mut log = Self {
            options: options.clone(),
            parameters: parameters.to_vec(),
            stem,
            run_dir,
            index: 0,
            current: Some(current),
            finished: Vec::new(),
            finished_messages: 0,
            removed: Vec::new(),
            retention_failure: None,
        };
        log.enforce_retention()?;
        Ok(log)
    }

    /// The run's bag directory.
    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }

    /// Runs and files the retention limit deleted so far.
    pub fn removed(&self) -> &[PathBuf] {
        &self.removed
    }

    /// The last failure to delete an old run for the retention limit, if any.
    pub fn retention_failure(&self) -> Option<&str> {
        self.retention_failure.as_deref()
    }

    /// The metadata of the finished files, plus the open one if `with_open` (its count then
    /// includes the open chunk).
    pub fn metadata(&self, with_open: bool) -> BagMetadata {
        let open = self
            .current
            .as_ref()
            .filter(|_| with_open)
            .map(OpenFile::stats);
        let done: Vec<&Done> = self.finished.iter().chain(open.as_ref()).collect();
        let topics = self
            .options
            .topics
            .channels()
            .iter()
            .map(|(topic, type_name, qos)| TopicStats {
                name: topic.to_string(),
                type_name: type_name.to_string(),
                serialization_format: "cdr".to_string(),
                offered_qos_profiles: offered_qos_profiles(*qos),
                message_count: done
                    .iter()
                    .map(|d| d.counts.get(*topic).copied().unwrap_or_default())
                    .sum(),
            })
            .collect();
        BagMetadata {
            files: done.iter().map(|d| d.stats.clone()).collect(),
            topics,
        }
    }

    /// Deletes the oldest runs of the log directory, then the oldest finished files of this
    /// run, while the total passes [`RunLogOptions::retention_bytes`]. A failure to delete is
    /// remembered ([`RunLog::retention_failure`]), never a reason to stop logging.
    fn enforce_retention(&mut self) -> Result<(), BagError> {
        let limit = self.options.retention_bytes;
        if limit == 0 {
            return Ok(());
        }
        let others: Vec<retention::RunEntry> =
            retention::runs(&self.options.dir, &self.options.prefix)
                .into_iter()
                .filter(|r| r.path != self.run_dir)
                .collect();
        let mut total = retention::size_on_disk_bytes(&self.run_dir)
            + others.iter().map(|r| r.size_bytes).sum::<u64>();
        for run in others {
            if total <= limit {
                return Ok(());
            }
            match retention::remove_run(&run.path) {
                Ok(()) => {
                    total = total.saturating_sub(run.size_bytes);
                    self.removed.push(run.path);
                }
                Err(e) => self.retention_failure = Some(e.to_string()),
            }
        }
        let mut changed = false;
        while total > limit && !self.finished.is_empty() {
            let oldest = self.finished.remove(0);
            let size = retention::size_on_disk_bytes(&oldest.path);
            match std::fs::remove_file(&oldest.path) {
                Ok(()) => {
                    total = total.saturating_sub(size);
                    self.removed.push(oldest.path);
                    changed = true;
                }
                Err(e) => {
                    self.retention_failure = Some(BagError::io(&oldest.path, e).to_string());
                    self.finished.insert(0, oldest);
                    break;
                }
            }
        }
        if changed {
            self.metadata(false).write(&self.run_dir)?;
        }
        Ok(())
    }

    /// The file being written.
    pub fn current_path(&self) -> Option<&Path> {
        self.current.as_ref().map(|f| f.path.as_path())
    }

    /// Every file of the run so far (still on disk), the open one last.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut all: Vec<PathBuf> = self.finished.iter().map(|d| d.path.clone()).collect();
        all.extend(self.current.as_ref().map(|f| f.path.clone()));
        all
    }

    /// Messages of the run that are in written chunks (all files), i.e. that a crash now
    /// would not lose.
    pub fn flushed_messages(&self) -> u64 {
        self.finished_messages
            + self
                .current
                .as_ref()
                .map_or(0, |f| f.messages - f.pending_messages)
    }

    /// Messages written in the run so far (all files).
    pub fn messages(&self) -> u64 {
        self.finished_messages + self.current.as_ref().map_or(0, |f| f.messages)
    }

    /// Records a received SpeedBump on the SpeedBump topic at `log_time_ns`.
    pub fn write_bump(&mut self, bump: &SpeedBump, log_time_ns: u64) -> Result<(), BagError> {
        let topic = self.options.topics.speed_bump.clone();
        self.write_cdr(&topic, &cdr::encode(bump)?, log_time_ns)
    }

    /// Records a published SpeedAdvisory on the SpeedAdvisory topic at `log_time_ns`.
    pub fn write_advisory(
        &mut self,
        advisory: &SpeedAdvisory,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        let topic = self.options.topics.speed_advisory.clone();
        self.write_cdr(&topic, &cdr::encode(advisory)?, log_time_ns)
    }

    /// Records one optimiser generation on the trace topic at `log_time_ns`.
    pub fn write_trace(
        &mut self,
        trace: &OptimiserTrace,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        let topic = self.options.topics.trace.clone();
        self.write_cdr(&topic, &cdr::encode(trace)?, log_time_ns)
    }

    /// Records a diagnostics report on the diagnostics topic at `log_time_ns`. `diagnostics`
    /// is any serde struct wire-identical to `diagnostic_msgs/msg/DiagnosticArray`, such as
    /// [`crate::bag::diagnostics::DiagnosticArray`].
    pub fn write_diagnostics<M: Serialize>(
        &mut self,
        diagnostics: &M,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        let topic = self.options.topics.diagnostics.clone();
        self.write_cdr(&topic, &cdr::encode(diagnostics)?, log_time_ns)
    }

    /// Records an already serialized `diagnostic_msgs/msg/DiagnosticArray` (CDR with its
    /// 4-byte encapsulation header) on the diagnostics topic at `log_time_ns`.
    pub fn write_diagnostics_cdr(
        &mut self,
        cdr_bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        let topic = self.options.topics.diagnostics.clone();
        self.write_cdr(&topic, cdr_bytes, log_time_ns)
    }

    /// Records serialized CDR bytes (with the encapsulation header) on `topic`, one of the
    /// [`LogTopics`], at `log_time_ns`. Starts a new file first if this message would pass the
    /// size or duration limit, and writes the open chunk if it is due.
    pub fn write_cdr(
        &mut self,
        topic: &str,
        cdr_bytes: &[u8],
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        // A body without its encapsulation header would be unreadable to every ROS 2 tool:
        // refuse it here rather than record it.
        cdr::check_header(cdr_bytes)?;
        // Checked before any rotation, so that a bad call changes nothing.
        if !self
            .options
            .topics
            .channels()
            .iter()
            .any(|(t, _, _)| *t == topic)
        {
            return Err(BagError::UnknownTopic(topic.to_string()));
        }
        let size = cdr_bytes.len() as u64 + MESSAGE_OVERHEAD_BYTES;
        let max_chunk_bytes = self.options.max_chunk_bytes;
        if self.rotation_due(size, log_time_ns) {
            self.rotate()?;
        }
        let file = self.open_file()?;
        let channel_id = *file
            .channels
            .get(topic)
            .ok_or_else(|| BagError::UnknownTopic(topic.to_string()))?;
        let sequence = file.sequences.entry(channel_id).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        file.writer.write_to_known_channel(&header, cdr_bytes)?;
        if file.pending_messages == 0 {
            file.chunk_opened_ns = log_time_ns;
        }
        file.first_log_ns.get_or_insert(log_time_ns);
        file.last_log_ns = file.last_log_ns.max(log_time_ns);
        *file.counts.entry(channel_id).or_insert(0) += 1;
        file.messages += 1;
        file.pending_messages += 1;
        file.pending_bytes += size;
        if file.pending_bytes >= max_chunk_bytes {
            file.flush()?;
        }
        self.flush_if_due(log_time_ns)?;
        Ok(())
    }

    /// Records a new set of parameters in force: a further metadata record in the open file
    /// (readers take the last), and the first record of every later file.
    pub fn set_parameters(&mut self, parameters: &[(String, String)]) -> Result<(), BagError> {
        self.parameters = parameters.to_vec();
        let file = self.open_file()?;
        file.writer
            .write_metadata(&parameters_metadata(parameters))?;
        file.pending_messages = 0;
        file.pending_bytes = 0;
        file.writer.flush()?;
        Ok(())
    }

    /// Writes the open chunk if its first message is at least the flush interval older than
    /// `now_ns`. Call it from a timer (e.g. every 100 ms): the log also calls it on each
    /// write, but a quiet topic would otherwise leave a chunk open. Returns whether it wrote.
    pub fn flush_if_due(&mut self, now_ns: u64) -> Result<bool, BagError> {
        let interval = secs_to_ns(self.options.chunk_flush_interval_s);
        match self.current.as_mut() {
            Some(file)
                if file.pending_messages > 0
                    && now_ns.saturating_sub(file.chunk_opened_ns) >= interval =>
            {
                file.flush()?;
                Ok(true)
            }
            _ => Ok(false),
        }
    }

    /// Writes the open chunk now.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.open_file()?.flush()
    }

    /// Finishes the open file (last chunk, summary, footer, fsync), writes the run's
    /// `metadata.yaml` and returns every file of the run (still on disk), in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, BagError> {
        if let Some(file) = self.current.take() {
            self.finished_messages += file.messages;
            self.finished.push(file.finish()?);
        }
        self.metadata(false).write(&self.run_dir)?;
        Ok(self.finished.iter().map(|d| d.path.clone()).collect())
    }

    fn open_file(&mut self) -> Result<&mut OpenFile, BagError> {
        // Only a failed rotation leaves no file open; say so rather than panic.
        self.current.as_mut().ok_or_else(|| {
            BagError::InvalidOption("the run log has no open file (an earlier error)".into())
        })
    }

    /// Whether a message of `size` bytes at `log_time_ns` belongs in a new file. A file keeps
    /// at least one message, so one oversized message cannot make empty files forever.
    fn rotation_due(&self, size: u64, log_time_ns: u64) -> bool {
        let Some(file) = &self.current else {
            return false;
        };
        if file.messages == 0 {
            return false;
        }
        let max_bytes = self.options.max_file_bytes;
        let by_size = max_bytes > 0 && file.size_bytes() + size > max_bytes;
        let max_ns = secs_to_ns(self.options.max_file_duration_s);
        let by_time = max_ns > 0
            && file
                .first_log_ns
                .is_some_and(|first| log_time_ns.saturating_sub(first) >= max_ns);
        by_size || by_time
    }

    /// Finishes the open file, records it in `metadata.yaml`, starts the next file of the
    /// run and applies the retention limit.
    fn rotate(&mut self) -> Result<(), BagError> {
        if let Some(file) = self.current.take() {
            self.finished_messages += file.messages;
            self.finished.push(file.finish()?);
        }
        self.metadata(false).write(&self.run_dir)?;
        self.index += 1;
        let path = self
            .run_dir
            .join(format!("{}_{}.mcap", self.stem, self.index));
        self.current = Some(OpenFile::create(path, &self.parameters, &self.options)?);
        self.enforce_retention()
    }
}
