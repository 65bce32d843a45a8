//! Reading a run log: every record that survives in an MCAP file, complete or cut short by a
//! crash, and the decoding of its messages back into the Rust message structs.
//!
//! The file is scanned from the start, record by record, as a non-seeking reader would; the
//! summary at the end is not needed. Reading stops at the first record that is cut short or
//! damaged: everything before it is kept, a chunk only if it is whole.

use super::diagnostics::DiagnosticArray;
use super::{cdr, BagError, PARAMETERS_METADATA};
use crate::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump};
use mcap::read::ChunkReader;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// A schema record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SchemaRecord {
    /// Schema id (> 0).
    pub id: u16,
    /// Type name, e.g. `speed_advisor_msgs/msg/SpeedBump`.
    pub name: String,
    /// Schema encoding, `ros2msg` in a run log.
    pub encoding: String,
    /// The definition text.
    pub data: Vec<u8>,
}

/// A channel record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelRecord {
    /// Channel id.
    pub id: u16,
    /// Its schema's id (0 = none).
    pub schema_id: u16,
    /// Topic, e.g. `/speed_bump`.
    pub topic: String,
    /// Message encoding, `cdr` in a run log.
    pub message_encoding: String,
    /// Channel metadata (rosbag2: `offered_qos_profiles`).
    pub metadata: BTreeMap<String, String>,
}

/// A metadata record.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Record name, e.g. [`PARAMETERS_METADATA`].
    pub name: String,
    /// Its key-value pairs.
    pub metadata: BTreeMap<String, String>,
}

/// One recorded message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Its channel id.
    pub channel_id: u16,
    /// Its channel's topic (empty if the channel record did not survive).
    pub topic: String,
    /// Per-channel sequence number.
    pub sequence: u32,
    /// When it was logged (ns since the Unix epoch).
    pub log_time_ns: u64,
    /// When it was published (ns since the Unix epoch).
    pub publish_time_ns: u64,
    /// The serialized message (CDR with encapsulation header in a run log).
    pub data: Vec<u8>,
}

/// Types a run log carries, by their ROS 2 type name.
pub trait RosMessage: DeserializeOwned {
    /// `package/msg/Type`.
    const ROS_TYPE: &'static str;
}

impl RosMessage for SpeedBump {
    const ROS_TYPE: &'static str = SpeedBump::TYPE_NAME;
}
impl RosMessage for SpeedAdvisory {
    const ROS_TYPE: &'static str = SpeedAdvisory::TYPE_NAME;
}
impl RosMessage for OptimiserTrace {
    const ROS_TYPE: &'static str = OptimiserTrace::TYPE_NAME;
}
impl RosMessage for DiagnosticArray {
    const ROS_TYPE: &'static str = super::schema::DIAGNOSTIC_ARRAY;
}

/// Everything that survives in a run log file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LogContents {
    /// Header profile (`ros2`).
    pub profile: String,
    /// Header library: what wrote the file.
    pub library: String,
    /// Schemas, by first appearance.
    pub schemas: Vec<SchemaRecord>,
    /// Channels, by first appearance.
    pub channels: Vec<ChannelRecord>,
    /// Metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
    /// Messages in file order.
    pub messages: Vec<RecordedMessage>,
    /// Whole chunks read.
    pub chunks: usize,
    /// Whether the file ends properly (data end, summary, footer, magic).
    pub complete: bool,
    /// Why reading stopped before the end of the data section, if it did.
    pub damage: Option<String>,
}

impl LogContents {
    /// The schema of a channel.
    pub fn schema_of(&self, channel: &ChannelRecord) -> Option<&SchemaRecord> {
        self.schemas.iter().find(|s| s.id == channel.schema_id)
    }

    /// The channel of `topic`.
    pub fn channel(&self, topic: &str) -> Option<&ChannelRecord> {
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// Log time of the earliest message (ns since the Unix epoch): the run's start as
    /// `bag info` shows it; `None` without messages.
    pub fn start_ns(&self) -> Option<u64> {
        self.messages.iter().map(|m| m.log_time_ns).min()
    }

    /// The last parameters recorded (name -> value), if any survive.
    pub fn parameters(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .rev()
            .find(|m| m.name == PARAMETERS_METADATA)
            .map(|m| &m.metadata)
    }

    /// Every message on `topic`, decoded as `M`, with its log time (ns), in file order. Fails
    /// if the topic's schema is not `M`'s type or a message does not decode.
    pub fn decode_topic<M: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, M)>, BagError> {
        let Some(channel) = self.channel(topic) else {
            return Ok(Vec::new());
        };
        let actual = self
            .schema_of(channel)
            .map(|s| s.name.as_str())
            .unwrap_or("");
        if actual != M::ROS_TYPE {
            return Err(BagError::WrongType {
                topic: topic.to_string(),
                expected: M::ROS_TYPE.to_string(),
                actual: actual.to_string(),
            });
        }
        self.messages
            .iter()
            .filter(|m| m.channel_id == channel.id)
            .map(|m| cdr::decode::<M>(&m.data).map(|msg| (m.log_time_ns, msg)))
            .collect()
    }

    /// Every message of type `M`, whatever its topic, decoded, with its log time (ns), in
    /// file order.
    pub fn decode_type<M: RosMessage>(&self) -> Result<Vec<(u64, M)>, BagError> {
        let ids: Vec<u16> = self
            .channels
            .iter()
            .filter(|c| self.schema_of(c).is_some_and(|s| s.name == M::ROS_TYPE))
            .map(|c| c.id)
            .collect();
        self.messages
            .iter()
            .filter(|m| ids.contains(&m.channel_id))
            .map(|m| cdr::decode::<M>(&m.data).map(|msg| (m.log_time_ns, msg)))
            .collect()
    }

    /// The SpeedBump messages (any topic), with log times (ns), in file order.
    pub fn speed_bumps(&self) -> Result<Vec<(u64, SpeedBump)>, BagError> {
        self.decode_type()
    }

    /// The SpeedAdvisory messages (any topic), with log times (ns), in file order.
    pub fn advisories(&self) -> Result<Vec<(u64, SpeedAdvisory)>, BagError> {
        self.decode_type()
    }

    /// The OptimiserTrace messages (any topic), with log times (ns), in file order.
    pub fn traces(&self) -> Result<Vec<(u64, OptimiserTrace)>, BagError> {
        self.decode_type()
    }

    /// Takes one item of a scan.
    fn take(&mut self, item: Item) {
        match item {
            Item::Header { profile, library } => {
                self.profile = profile;
                self.library = library;
            }
            Item::Schema(s) => {
                if !self.schemas.iter().any(|x| x.id == s.id) {
                    self.schemas.push(s);
                }
            }
            Item::Channel(c) => {
                if !self.channels.iter().any(|x| x.id == c.id) {
                    self.channels.push(c);
                }
            }
            Item::Metadata(m) => self.metadata.push(m),
            Item::Message(m) => self.messages.push(m),
        }
    }

    /// Appends the contents of the next file of the same bag: its messages, metadata and any
    /// schema or channel not seen yet (a run's files share their ids). The bag is complete
    /// only if every file is; the first damage is kept.
    pub fn append(&mut self, next: LogContents) {
        if self.profile.is_empty() {
            self.profile = next.profile;
            self.library = next.library;
        }
        for s in next.schemas {
            self.take(Item::Schema(s));
        }
        for c in next.channels {
            self.take(Item::Channel(c));
        }
        self.metadata.extend(next.metadata);
        self.messages.extend(next.messages);
        self.chunks += next.chunks;
        self.complete &= next.complete;
        if self.damage.is_none() {
            self.damage = next.damage;
        }
    }
}

/// One record of a run log, as a streaming scan hands it over.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Item {
    /// The header: profile and library.
    Header {
        /// MCAP profile (`ros2`).
        profile: String,
        /// What wrote the file.
        library: String,
    },
    /// A schema record (also each repetition; ids tell them apart).
    Schema(SchemaRecord),
    /// A channel record.
    Channel(ChannelRecord),
    /// A metadata record.
    Metadata(MetadataRecord),
    /// A message, with its channel's topic.
    Message(RecordedMessage),
}

/// How a scan ended.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ScanEnd {
    /// Whole chunks read.
    pub chunks: usize,
    /// Whether the file ends properly (data end, summary, footer, magic).
    pub complete: bool,
    /// Why reading stopped before the end of the data section, if it did.
    pub damage: Option<String>,
}

/// The scanner's own state: the topic of each channel, for the messages.
#[derive(Default)]
struct Scanner {
    topics: BTreeMap<u16, String>,
    chunks: usize,
}

impl Scanner {
    /// Hands over a record of the data section (or of a chunk); false for the data end record.
    fn take(&mut self, record: Record<'_>, on_item: &mut dyn FnMut(Item)) -> Result<bool, String> {
        match record {
            Record::Header(h) => on_item(Item::Header {
                profile: h.profile,
                library: h.library,
            }),
            Record::Schema { header, data } => on_item(Item::Schema(SchemaRecord {
                id: header.id,
                name: header.name,
                encoding: header.encoding,
                data: data.into_owned(),
            })),
            Record::Channel(c) => {
                self.topics.entry(c.id).or_insert_with(|| c.topic.clone());
                on_item(Item::Channel(ChannelRecord {
                    id: c.id,
                    schema_id: c.schema_id,
                    topic: c.topic,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                }))
            }
            Record::Metadata(m) => on_item(Item::Metadata(MetadataRecord {
                name: m.name,
                metadata: m.metadata,
            })),
            Record::Message { header, data } => on_item(Item::Message(RecordedMessage {
                channel_id: header.channel_id,
                topic: self
                    .topics
                    .get(&header.channel_id)
                    .cloned()
                    .unwrap_or_default(),
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: data.into_owned(),
            })),
            Record::Chunk { header, data } => {
                // A chunk counts only whole: parse all of it before handing over any of it.
                let mut records = Vec::new();
                for record in ChunkReader::new(header, &data).map_err(|e| format!("chunk: {e}"))? {
                    records.push(record.map_err(|e| format!("chunk: {e}"))?.into_owned());
                }
                for record in records {
                    self.take(record, on_item)?;
                }
                self.chunks += 1;
            }
            Record::DataEnd(_) => return Ok(false),
            // Indexes, attachments and unknown records carry nothing a run log needs.
            _ => {}
        }
        Ok(true)
    }
}

/// Scans the MCAP data in `source` (of `len` bytes) from the start, handing each record to
/// `on_item` as it is read: memory holds one chunk at a time, whatever the file's size.
/// Stops at the data end record or at the first record cut short or damaged (a chunk is
/// handed over only whole); then reads on to the footer to tell whether the file is complete.
/// Err (the reason) only when the data is not an MCAP file: no magic or no header.
pub fn scan(
    source: &mut dyn Read,
    len: u64,
    on_item: &mut dyn FnMut(Item),
) -> Result<ScanEnd, String> {
    let options = LinearReaderOptions::default().with_emit_chunks(true);
    let mut reader = LinearReader::new_with_options(options);
    let mut scanner = Scanner::default();
    let mut consumed: u64 = 0;
    let mut seen_header = false;
    let mut reached_end = false;
    let mut seen_footer = false;
    let mut damage: Option<String> = None;
    let mut clean_eof = false;
    loop {
        let event = match reader.next_event() {
            None => {
                clean_eof = true;
                break;
            }
            Some(Err(e)) => {
                if !seen_header {
                    return Err(match e {
                        mcap::McapError::BadMagic => "no MCAP magic at the start".to_string(),
                        e => e.to_string(),
                    });
                }
                if !reached_end {
                    damage = Some(match e {
                        mcap::McapError::UnexpectedEof => {
                            "the file ends inside a record".to_string()
                        }
                        e => e.to_string(),
                    });
                }
                break;
            }
            Some(Ok(event)) => event,
        };
        match event {
            LinearReadEvent::ReadRequest(n) => {
                // A damaged length must not make the reader allocate more than the file holds.
                let left = len.saturating_sub(consumed);
                let want = (n as u64).min(left).min(1 << 20) as usize;
                if want == 0 {
                    reader.notify_read(0);
                    continue;
                }
                let buf = reader.insert(want);
                let read = loop {
                    match source.read(buf) {
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                        other => break other,
                    }
                };
                match read {
                    Ok(read) => {
                        consumed += read as u64;
                        reader.notify_read(read);
                    }
                    Err(e) => {
                        reader.notify_read(0);
                        if !reached_end {
                            damage = Some(format!("read error: {e}"));
                        }
                        break;
                    }
                }
            }
            LinearReadEvent::Record { data, opcode } => {
                if reached_end {
                    seen_footer |= opcode == mcap::records::op::FOOTER;
                    continue;
                }
                let record = match mcap::parse_record(opcode, data) {
                    Ok(r) => r.into_owned(),
                    Err(e) => {
                        damage = Some(e.to_string());
                        break;
                    }
                };
                if !seen_header && !matches!(record, Record::Header(_)) {
                    return Err("no header record".to_string());
                }
                seen_header = true;
                match scanner.take(record, on_item) {
                    Ok(true) => {}
                    Ok(false) => reached_end = true,
                    Err(e) => {
                        damage = Some(e);
                        break;
                    }
                }
            }
        }
    }
    if !seen_header {
        return Err(damage.unwrap_or_else(|| "no header record".to_string()));
    }
    if !reached_end && damage.is_none() {
        damage = Some("the file ends before its data end record".to_string());
    }
    Ok(ScanEnd {
        chunks: scanner.chunks,
        complete: reached_end && seen_footer && clean_eof,
        damage,
    })
}

/// Scans the run log at `path` record by record (see [`scan`]): bounded memory, for files of
/// any size.
pub fn scan_log(path: &Path, on_item: &mut dyn FnMut(Item)) -> Result<ScanEnd, BagError> {
    let file = File::open(path).map_err(|e| BagError::io(path, e))?;
    let len = file.metadata().map_err(|e| BagError::io(path, e))?.len();
    let mut source = BufReader::new(file);
    scan(&mut source, len, on_item).map_err(|reason| BagError::NotMcap {
        path: path.to_path_buf(),
        reason,
    })
}

/// Collects a whole scan into memory.
fn collect(
    f: impl FnOnce(&mut dyn FnMut(Item)) -> Result<ScanEnd, BagError>,
) -> Result<LogContents, BagError> {
    let mut contents = LogContents::default();
    let end = f(&mut |item| contents.take(item))?;
    contents.chunks = end.chunks;
    contents.complete = end.complete;
    contents.damage = end.damage;
    Ok(contents)
}

/// Reads what survives of the run log at `path` into memory (see [`scan`]).
pub fn read_log(path: &Path) -> Result<LogContents, BagError> {
    collect(|on_item| scan_log(path, on_item))
}

/// Reads what survives of a run log in memory: all records up to the data end record or up
/// to the first record that is cut short or damaged. Err (the reason) only when the bytes are
/// not an MCAP file: no magic or no header.
pub fn read_log_bytes(bytes: &[u8]) -> Result<LogContents, String> {
    let mut source = bytes;
    collect(|on_item| {
        scan(&mut source, bytes.len() as u64, on_item).map_err(|reason| BagError::NotMcap {
            path: PathBuf::new(),
            reason,
        })
    })
    .map_err(|e| match e {
        BagError::NotMcap { reason, .. } => reason,
        e => e.to_string(),
    })
}

/// Reads a run log given as a file or as a bag directory (its `.mcap` files in rotation
/// order, appended: see [`LogContents::append`]) into memory.
pub fn read_bag(path: &Path) -> Result<LogContents, BagError> {
    if !path.is_dir() {
        return read_log(path);
    }
    let files = super::metadata::bag_files(path)?;
    let Some((first, rest)) = files.split_first() else {
        return Err(BagError::InvalidOption(format!(
            "{}: no .mcap files: not a bag directory",
            path.display()
        )));
    };
    let mut contents = read_log(first)?;
    for file in rest {
        contents.append(read_log(file)?);
    }
    Ok(contents)
}
