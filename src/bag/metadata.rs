//! rosbag2's `metadata.yaml`: what makes a directory of MCAP files one bag for `ros2 bag
//! info DIR`, `ros2 bag play DIR` and rosbags. Written by the run log when a file rotates and
//! at the end of the run, and rebuilt from the files themselves by [`reindex`] after a crash.
//!
//! The layout is rosbag2's version 5 (Humble): `version`, `storage_identifier`, `duration`,
//! `starting_time`, `message_count`, `topics_with_message_count` (each with its
//! `topic_metadata`: `name`, `type`, `serialization_format`, `offered_qos_profiles`),
//! `compression_format`, `compression_mode`, `relative_file_paths` and `files` (per file:
//! `path`, `starting_time`, `duration`, `message_count`). Later rosbag2 versions read it.

use super::reader::{scan_log, Item};
use super::BagError;
use crate::msgs::{Durability, TopicQos};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use yaml_rust2::{Yaml, YamlLoader};

/// The file name of a bag's metadata, in its directory.
pub const METADATA_FILE: &str = "metadata.yaml";

/// The rosbag2 metadata version written (Humble's).
pub const METADATA_VERSION: u64 = 5;

/// One topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicStats {
    /// Topic name, e.g. `/speed_bump`.
    pub name: String,
    /// Type name, e.g. `speed_advisor_msgs/msg/SpeedBump`.
    pub type_name: String,
    /// Message encoding (`cdr`).
    pub serialization_format: String,
    /// The offered QoS profiles as rosbag2 keeps them (a YAML text; empty = the defaults).
    pub offered_qos_profiles: String,
    /// Messages on it, over every file listed.
    pub message_count: u64,
}

/// One storage file of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileStats {
    /// File name, relative to the bag directory.
    pub path: String,
    /// Log time of its first message (ns since the Unix epoch; 0 if it has none).
    pub starting_time_ns: u64,
    /// From its first to its last message (ns).
    pub duration_ns: u64,
    /// Messages in it.
    pub message_count: u64,
}

/// The contents of a bag's `metadata.yaml`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BagMetadata {
    /// Storage files, in order.
    pub files: Vec<FileStats>,
    /// Topics, in channel order, each with its count (0 included).
    pub topics: Vec<TopicStats>,
}

impl BagMetadata {
    /// Messages in all files.
    pub fn message_count(&self) -> u64 {
        self.files.iter().map(|f| f.message_count).sum()
    }

    /// Log time of the bag's first message (ns since the Unix epoch; 0 if it has none).
    pub fn starting_time_ns(&self) -> u64 {
        self.files
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.starting_time_ns)
            .min()
            .unwrap_or(0)
    }

    /// From the bag's first to its last message (ns).
    pub fn duration_ns(&self) -> u64 {
        let end = self
            .files
            .iter()
            .filter(|f| f.message_count > 0)
            .map(|f| f.starting_time_ns.saturating_add(f.duration_ns))
            .max()
            .unwrap_or(0);
        end.saturating_sub(self.starting_time_ns())
    }

    /// The YAML text, as rosbag2 writes it.
    pub fn to_yaml(&self) -> String {
        let mut y = String::new();
        // Writing into a String cannot fail.
        let _ = self.write_yaml(&mut y);
        y
    }

    fn write_yaml(&self, y: &mut String) -> std::fmt::Result {
        writeln!(y, "rosbag2_bagfile_information:")?;
        writeln!(y, "  version: {METADATA_VERSION}")?;
        writeln!(y, "  storage_identifier: mcap")?;
        writeln!(y, "  duration:")?;
        writeln!(y, "    nanoseconds: {}", self.duration_ns())?;
        writeln!(y, "  starting_time:")?;
        writeln!(
            y,
            "    nanoseconds_since_epoch: {}",
            self.starting_time_ns()
        )?;
        writeln!(y, "  message_count: {}", self.message_count())?;
        if self.topics.is_empty() {
            writeln!(y, "  topics_with_message_count: []")?;
        } else {
            writeln!(y, "  topics_with_message_count:")?;
        }
        for t in &self.topics {
            writeln!(y, "    - topic_metadata:")?;
            writeln!(y, "        name: {}", quote(&t.name))?;
            writeln!(y, "        type: {}", quote(&t.type_name))?;
            writeln!(
                y,
                "        serialization_format: {}",
                quote(&t.serialization_format)
            )?;
            writeln!(
                y,
                "        offered_qos_profiles: {}",
                quote(&t.offered_qos_profiles)
            )?;
            writeln!(y, "      message_count: {}", t.message_count)?;
        }
        writeln!(y, "  compression_format: \"\"")?;
        writeln!(y, "  compression_mode: \"\"")?;
        if self.files.is_empty() {
            writeln!(y, "  relative_file_paths: []")?;
            writeln!(y, "  files: []")?;
            return Ok(());
        }
        writeln!(y, "  relative_file_paths:")?;
        for f in &self.files {
            writeln!(y, "    - {}", quote(&f.path))?;
        }
        writeln!(y, "  files:")?;
        for f in &self.files {
            writeln!(y, "    - path: {}", quote(&f.path))?;
            writeln!(y, "      starting_time:")?;
            writeln!(y, "        nanoseconds_since_epoch: {}", f.starting_time_ns)?;
            writeln!(y, "      duration:")?;
            writeln!(y, "        nanoseconds: {}", f.duration_ns)?;
            writeln!(y, "      message_count: {}", f.message_count)?;
        }
        Ok(())
    }

    /// Writes `DIR/metadata.yaml`, beside itself first and renamed into place, so that a
    /// crash leaves the old one or the new one, never half of one.
    pub fn write(&self, dir: &Path) -> Result<(), BagError> {
        let path = dir.join(METADATA_FILE);
        let tmp = dir.join(format!("{METADATA_FILE}.partial"));
        std::fs::write(&tmp, self.to_yaml()).map_err(|e| BagError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| BagError::io(&path, e))
    }

    /// Reads `DIR/metadata.yaml`.
    pub fn read(dir: &Path) -> Result<Self, BagError> {
        let path = dir.join(METADATA_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| BagError::io(&path, e))?;
        Self::parse(&text).map_err(|reason| BagError::Metadata { path, reason })
    }

    /// Parses a `metadata.yaml` text; Err says which key is missing or wrong.
    pub fn parse(text: &str) -> Result<Self, String> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| e.to_string())?;
        let root = docs
            .first()
            .map(|d| &d["rosbag2_bagfile_information"])
            .filter(|d| !d.is_badvalue())
            .ok_or("no rosbag2_bagfile_information")?;
        let storage = root["storage_identifier"].as_str().unwrap_or("");
        if storage != "mcap" {
            return Err(format!("storage_identifier is {storage:?}, not mcap"));
        }
        let int = |y: &Yaml, what: &str| -> Result<u64, String> {
            y.as_i64()
                .and_then(|v| u64::try_from(v).ok())
                .ok_or_else(|| format!("{what}: not a count"))
        };
        let text = |y: &Yaml, what: &str| -> Result<String, String> {
            y.as_str()
                .map(str::to_string)
                .ok_or_else(|| format!("{what}: not a string"))
        };
        let mut topics = Vec::new();
        for t in root["topics_with_message_count"]
            .as_vec()
            .ok_or("no topics")?
        {
            let m = &t["topic_metadata"];
            topics.push(TopicStats {
                name: text(&m["name"], "topic name")?,
                type_name: text(&m["type"], "topic type")?,
                serialization_format: text(&m["serialization_format"], "serialization_format")?,
                offered_qos_profiles: m["offered_qos_profiles"].as_str().unwrap_or("").to_string(),
                message_count: int(&t["message_count"], "topic message_count")?,
            });
        }
        let mut files = Vec::new();
        for f in root["files"].as_vec().ok_or("no files")? {
            files.push(FileStats {
                path: text(&f["path"], "file path")?,
                starting_time_ns: int(
                    &f["starting_time"]["nanoseconds_since_epoch"],
                    "file starting_time",
                )?,
                duration_ns: int(&f["duration"]["nanoseconds"], "file duration")?,
                message_count: int(&f["message_count"], "file message_count")?,
            });
        }
        let relative: Vec<String> = root["relative_file_paths"]
            .as_vec()
            .ok_or("no relative_file_paths")?
            .iter()
            .map(|p| text(p, "relative_file_paths"))
            .collect::<Result<_, _>>()?;
        if relative != files.iter().map(|f| f.path.clone()).collect::<Vec<_>>() {
            return Err("relative_file_paths and files differ".to_string());
        }
        Ok(Self { files, topics })
    }
}

/// rmw's infinite duration (`RMW_DURATION_INFINITE`) as rosbag2 writes a duration of a QoS
/// profile: seconds, then nanoseconds.
const INFINITE_DURATION: &str = "    sec: 9223372036\n    nsec: 854775807\n";

/// `offered_qos_profiles` of a topic written with `qos`, as rosbag2 records it (a YAML list
/// of one profile; the metadata version written, 5, has rmw's enum values as integers:
/// history keep last 1, reliability reliable 1, durability transient local 1 or volatile 2,
/// liveliness automatic 1; no deadline, lifespan or lease). `ros2 bag play` offers this
/// profile, so that the node's transient-local readers still match a replay.
pub fn offered_qos_profiles(qos: TopicQos) -> String {
    let durability = match qos.durability {
        Durability::TransientLocal => 1,
        Durability::Volatile => 2,
    };
    let (depth, inf) = (qos.depth, INFINITE_DURATION);
    format!(
        "- history: 1\n  depth: {depth}\n  reliability: 1\n  durability: {durability}\n  \
         deadline:\n{inf}  lifespan:\n{inf}  liveliness: 1\n  liveliness_lease_duration:\n{inf}  \
         avoid_ros_namespace_conventions: false"
    )
}

/// A YAML double-quoted scalar.
fn quote(s: &str) -> String {
    let mut q = String::with_capacity(s.len() + 2);
    q.push('"');
    for c in s.chars() {
        match c {
            '"' => q.push_str("\\\""),
            '\\' => q.push_str("\\\\"),
            // Escaped as rosbag2 writes the newlines of a topic's QoS profiles.
            '\n' => q.push_str("\\n"),
            c if c.is_control() => {
                let _ = write!(q, "\\u{:04x}", c as u32);
            }
            c => q.push(c),
        }
    }
    q.push('"');
    q
}

/// The rotation index of a bag file, the `N` of `NAME_N.mcap`.
fn rotation_index(path: &Path) -> Option<u64> {
    let stem = path.file_name()?.to_str()?.strip_suffix(".mcap")?;
    stem.rsplit_once('_')?.1.parse().ok()
}

/// The storage files of the bag directory `dir`: its `.mcap` files, in rotation order
/// (`NAME_0.mcap`, `NAME_1.mcap`, … ; files without an index after them, by name).
pub fn bag_files(dir: &Path) -> Result<Vec<PathBuf>, BagError> {
    let mut files: Vec<(Option<u64>, PathBuf)> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| BagError::io(dir, e))? {
        let path = entry.map_err(|e| BagError::io(dir, e))?.path();
        if path.extension().is_some_and(|e| e == "mcap") && path.is_file() {
            files.push((rotation_index(&path), path));
        }
    }
    // None sorts first; put the unindexed ones after the indexed ones.
    files.sort_by(|a, b| match (a.0, b.0) {
        (Some(x), Some(y)) => x.cmp(&y).then_with(|| a.1.cmp(&b.1)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.1.cmp(&b.1),
    });
    Ok(files.into_iter().map(|f| f.1).collect())
}

/// The metadata of `files` (all in one directory), from a streaming scan of each: what
/// survives in a file cut short counts, as a reader would see it.
pub fn metadata_of_files(files: &[PathBuf]) -> Result<BagMetadata, BagError> {
    // topic -> (type, encoding, qos, count), in first-seen order.
    let mut order: Vec<String> = Vec::new();
    let mut topics: BTreeMap<String, TopicStats> = BTreeMap::new();
    let mut stats = Vec::new();
    for path in files {
        let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
        let mut first: Option<u64> = None;
        let mut last: u64 = 0;
        let mut count: u64 = 0;
        scan_log(path, &mut |item| match item {
            Item::Schema(s) => {
                schemas.insert(s.id, s.name);
            }
            Item::Channel(c) if !topics.contains_key(&c.topic) => {
                order.push(c.topic.clone());
                topics.insert(
                    c.topic.clone(),
                    TopicStats {
                        name: c.topic.clone(),
                        type_name: schemas.get(&c.schema_id).cloned().unwrap_or_default(),
                        serialization_format: c.message_encoding.clone(),
                        offered_qos_profiles: c
                            .metadata
                            .get("offered_qos_profiles")
                            .cloned()
                            .unwrap_or_default(),
                        message_count: 0,
                    },
                );
            }
            Item::Message(m) => {
                count += 1;
                first = Some(first.map_or(m.log_time_ns, |f| f.min(m.log_time_ns)));
                last = last.max(m.log_time_ns);
                if let Some(t) = topics.get_mut(&m.topic) {
                    t.message_count += 1;
                }
            }
            _ => {}
        })?;
        stats.push(FileStats {
            path: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            starting_time_ns: first.unwrap_or(0),
            duration_ns: first.map_or(0, |f| last - f),
            message_count: count,
        });
    }
    let topics = order
        .into_iter()
        .filter_map(|t| topics.remove(&t))
        .collect();
    Ok(BagMetadata {
        files: stats,
        topics,
    })
}

/// Rebuilds `DIR/metadata.yaml` from the bag's files (e.g. after a crash, when the last file
/// has no summary and the metadata, if any, lists what was there at the last rotation).
pub fn reindex(dir: &Path) -> Result<BagMetadata, BagError> {
    let files = bag_files(dir)?;
    if files.is_empty() {
        return Err(BagError::InvalidOption(format!(
            "{}: no .mcap files: not a bag directory",
            dir.display()
        )));
    }
    let metadata = metadata_of_files(&files)?;
    metadata.write(dir)?;
    Ok(metadata)
}
