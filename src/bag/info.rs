//! `bag info`: what `ros2 bag info` shows of a run log file: size, duration, start and end,
//! message count, and per topic its type, count and serialization format.

use super::datetime::UtcTime;
use super::reader::read_log;
use super::BagError;
use std::fmt;
use std::path::{Path, PathBuf};

/// One topic of a file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Type name (the schema name).
    pub type_name: String,
    /// Message encoding (`cdr`).
    pub serialization_format: String,
    /// Messages on it.
    pub count: u64,
}

/// What `ros2 bag info` shows of one file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagInfo {
    /// The file.
    pub path: PathBuf,
    /// Its size (bytes).
    pub size_bytes: u64,
    /// MCAP profile.
    pub profile: String,
    /// First and last log time (ns since the Unix epoch), if it has messages.
    pub start_end_ns: Option<(u64, u64)>,
    /// All messages.
    pub messages: u64,
    /// Every channel, in channel order, with its count (0 included, as ros2 bag info does).
    pub topics: Vec<TopicInfo>,
    /// Whether the file ends properly; false for a file cut short.
    pub complete: bool,
    /// Why reading stopped early, if it did.
    pub damage: Option<String>,
    /// Names of the metadata records.
    pub metadata_names: Vec<String>,
}

impl BagInfo {
    /// Duration from first to last message (s).
    pub fn duration_s(&self) -> f64 {
        self.start_end_ns
            .map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9)
    }
}

/// The summary of the run log at `path`, from a full scan (so also of a truncated file).
pub fn info(path: &Path) -> Result<BagInfo, BagError> {
    let size_bytes = std::fs::metadata(path)
        .map_err(|e| BagError::io(path, e))?
        .len();
    let contents = read_log(path)?;
    let topics = contents
        .channels
        .iter()
        .map(|c| TopicInfo {
            topic: c.topic.clone(),
            type_name: contents
                .schema_of(c)
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            serialization_format: c.message_encoding.clone(),
            count: contents
                .messages
                .iter()
                .filter(|m| m.channel_id == c.id)
                .count() as u64,
        })
        .collect();
    let start = contents.messages.iter().map(|m| m.log_time_ns).min();
    let end = contents.messages.iter().map(|m| m.log_time_ns).max();
    Ok(BagInfo {
        path: path.to_path_buf(),
        size_bytes,
        profile: contents.profile.clone(),
        start_end_ns: start.zip(end),
        messages: contents.messages.len() as u64,
        topics,
        complete: contents.complete,
        damage: contents.damage.clone(),
        metadata_names: contents.metadata.iter().map(|m| m.name.clone()).collect(),
    })
}

/// Bytes as ros2 bag info prints them: `512 B`, `19.4 KiB`, `3.2 MiB`.
fn human_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit < UNITS.len() - 1 {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// A time as `Mon DD YYYY HH:MM:SS.mmm (SECONDS.mmm)`, UTC.
fn human_time(ns: u64) -> String {
    format!(
        "{} ({}.{:03})",
        UtcTime::from_unix_ns(ns).human(),
        ns / 1_000_000_000,
        ns % 1_000_000_000 / 1_000_000
    )
}

impl fmt::Display for BagInfo {
    /// The layout of `ros2 bag info` (times in UTC), plus the file's state when it is not
    /// complete.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        writeln!(f)?;
        writeln!(f, "Files:             {name}")?;
        writeln!(f, "Bag size:          {}", human_size(self.size_bytes))?;
        writeln!(f, "Storage id:        mcap")?;
        writeln!(f, "Profile:           {}", self.profile)?;
        writeln!(f, "Duration:          {:.3}s", self.duration_s())?;
        if let Some((start, end)) = self.start_end_ns {
            writeln!(f, "Start:             {}", human_time(start))?;
            writeln!(f, "End:               {}", human_time(end))?;
        }
        writeln!(f, "Messages:          {}", self.messages)?;
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(0);
        let type_width = self
            .topics
            .iter()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(0);
        let count_width = self
            .topics
            .iter()
            .map(|t| t.count.to_string().len())
            .max()
            .unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            let lead = if i == 0 {
                "Topic information: "
            } else {
                "                   "
            };
            writeln!(
                f,
                "{lead}Topic: {:<width$} | Type: {:<type_width$} | Count: {:<count_width$} | Serialization Format: {}",
                t.topic, t.type_name, t.count, t.serialization_format
            )?;
        }
        if self.topics.is_empty() {
            writeln!(f, "Topic information: ")?;
        }
        if !self.metadata_names.is_empty() {
            writeln!(f, "Metadata:          {}", self.metadata_names.join(", "))?;
        }
        if !self.complete {
            let why = self.damage.as_deref().unwrap_or("no summary or footer");
            writeln!(f, "State:             incomplete ({why}); `speed-advisor bag recover` writes a complete copy")?;
        }
        Ok(())
    }
}
