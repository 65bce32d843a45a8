//! `bag info`: what `ros2 bag info` shows of a run log file or bag directory: size,
//! duration, start and end, message count, and per topic its type, count and serialization
//! format. Read as a stream, so a bag of any size takes little memory.

use super::datetime::UtcTime;
use super::metadata::bag_files;
use super::reader::{scan_log, Item};
use super::BagError;
use std::collections::BTreeMap;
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

/// What `ros2 bag info` shows of one file or bag directory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagInfo {
    /// The file or bag directory.
    pub path: PathBuf,
    /// Its storage files, in order (the file itself for a file).
    pub files: Vec<PathBuf>,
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
    /// Whether every file ends properly; false if one is cut short.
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

/// The summary of the run log at `path`, a file or a bag directory (its `.mcap` files in
/// rotation order), from a full scan (so also of a file cut short).
pub fn info(path: &Path) -> Result<BagInfo, BagError> {
    let files = if path.is_dir() {
        let files = bag_files(path)?;
        if files.is_empty() {
            return Err(BagError::InvalidOption(format!(
                "{}: no .mcap files: not a bag directory",
                path.display()
            )));
        }
        files
    } else {
        vec![path.to_path_buf()]
    };
    let mut size_bytes = 0;
    let mut profile = String::new();
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut start_end_ns: Option<(u64, u64)> = None;
    let mut messages = 0;
    let mut complete = true;
    let mut damage = None;
    let mut metadata_names = Vec::new();
    for file in &files {
        size_bytes += std::fs::metadata(file)
            .map_err(|e| BagError::io(file, e))?
            .len();
        let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
        let end = scan_log(file, &mut |item| match item {
            Item::Header { profile: p, .. } => {
                if profile.is_empty() {
                    profile = p;
                }
            }
            Item::Schema(s) => {
                schemas.insert(s.id, s.name);
            }
            Item::Channel(c) => {
                if !topics.iter().any(|t| t.topic == c.topic) {
                    topics.push(TopicInfo {
                        topic: c.topic,
                        type_name: schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                        serialization_format: c.message_encoding,
                        count: 0,
                    });
                }
            }
            Item::Metadata(m) => {
                if !metadata_names.contains(&m.name) {
                    metadata_names.push(m.name);
                }
            }
            Item::Message(m) => {
                messages += 1;
                let t = m.log_time_ns;
                start_end_ns = Some(start_end_ns.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                if let Some(topic) = topics.iter_mut().find(|x| x.topic == m.topic) {
                    topic.count += 1;
                }
            }
        })?;
        complete &= end.complete;
        if damage.is_none() {
            damage = end.damage.map(|d| {
                if files.len() > 1 {
                    format!("{}: {d}", file.display())
                } else {
                    d
                }
            });
        }
    }
    Ok(BagInfo {
        path: path.to_path_buf(),
        files,
        size_bytes,
        profile,
        start_end_ns,
        messages,
        topics,
        complete,
        damage,
        metadata_names,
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
        writeln!(f)?;
        for (i, file) in self.files.iter().enumerate() {
            let name = file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let lead = if i == 0 { "Files:" } else { "" };
            writeln!(f, "{lead:<19}{name}")?;
        }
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
            writeln!(f, "State:             incomplete ({why}); `speed-advisor bag recover` writes a complete copy (of a bag directory: in place, and rebuilds metadata.yaml)")?;
        }
        Ok(())
    }
}
