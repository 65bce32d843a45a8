//! Reading a run log: every record that survives in an MCAP file, complete or cut short by a
//! crash, and the decoding of its messages back into the Rust message structs.
//!
//! The file is scanned from the start, record by record, as a non-seeking reader would; the
//! summary at the end is not needed. Reading stops at the first record that is cut short or
//! damaged: everything before it is kept, a chunk only if it is whole.

use super::diagnostics::DiagnosticArray;
use super::{cdr, BagError, PARAMETERS_METADATA};
use crate::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump};
use mcap::read::{ChunkReader, LinearReader, Options};
use mcap::records::Record;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::Path;

/// The magic bytes at both ends of an MCAP file.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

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

    fn add_schema(&mut self, schema: SchemaRecord) {
        if !self.schemas.iter().any(|s| s.id == schema.id) {
            self.schemas.push(schema);
        }
    }

    fn add_channel(&mut self, channel: ChannelRecord) {
        if !self.channels.iter().any(|c| c.id == channel.id) {
            self.channels.push(channel);
        }
    }

    fn add_message(&mut self, header: mcap::records::MessageHeader, data: &[u8]) {
        let topic = self
            .channels
            .iter()
            .find(|c| c.id == header.channel_id)
            .map(|c| c.topic.clone())
            .unwrap_or_default();
        self.messages.push(RecordedMessage {
            channel_id: header.channel_id,
            topic,
            sequence: header.sequence,
            log_time_ns: header.log_time,
            publish_time_ns: header.publish_time,
            data: data.to_vec(),
        });
    }

    /// Takes a record of the data section (or of a chunk); false for the data end record.
    fn take(&mut self, record: Record<'_>) -> Result<bool, String> {
        match record {
            Record::Header(h) => {
                self.profile = h.profile;
                self.library = h.library;
            }
            Record::Schema { header, data } => self.add_schema(SchemaRecord {
                id: header.id,
                name: header.name,
                encoding: header.encoding,
                data: data.into_owned(),
            }),
            Record::Channel(c) => self.add_channel(ChannelRecord {
                id: c.id,
                schema_id: c.schema_id,
                topic: c.topic,
                message_encoding: c.message_encoding,
                metadata: c.metadata,
            }),
            Record::Metadata(m) => self.metadata.push(MetadataRecord {
                name: m.name,
                metadata: m.metadata,
            }),
            Record::Message { header, data } => self.add_message(header, &data),
            Record::Chunk { header, data } => {
                // A chunk counts only whole: parse all of it before keeping any of it.
                let mut records = Vec::new();
                for record in ChunkReader::new(header, &data).map_err(|e| format!("chunk: {e}"))? {
                    records.push(record.map_err(|e| format!("chunk: {e}"))?.into_owned());
                }
                for record in records {
                    self.take(record)?;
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

/// Reads what survives of the run log at `path` (see [`read_log_bytes`]).
pub fn read_log(path: &Path) -> Result<LogContents, BagError> {
    let bytes = std::fs::read(path).map_err(|e| BagError::io(path, e))?;
    read_log_bytes(&bytes).map_err(|reason| BagError::NotMcap {
        path: path.to_path_buf(),
        reason,
    })
}

/// Reads what survives of a run log in memory: all records up to the data end record or up
/// to the first record that is cut short or damaged. Err (the reason) only when the bytes are
/// not an MCAP file: no magic or no header.
pub fn read_log_bytes(bytes: &[u8]) -> Result<LogContents, String> {
    if !bytes.starts_with(MAGIC) {
        return Err("no MCAP magic at the start".to_string());
    }
    let mut contents = LogContents::default();
    let reader = LinearReader::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| e.to_string())?;
    let mut seen_header = false;
    let mut reached_end = false;
    for record in reader {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                contents.damage = Some(e.to_string());
                break;
            }
        };
        seen_header |= matches!(record, Record::Header(_));
        match contents.take(record) {
            Ok(true) => {}
            Ok(false) => {
                reached_end = true;
                break;
            }
            Err(e) => {
                contents.damage = Some(e);
                break;
            }
        }
    }
    if !seen_header {
        return Err(contents
            .damage
            .unwrap_or_else(|| "no header record".to_string()));
    }
    if !reached_end && contents.damage.is_none() {
        contents.damage = Some("the file ends before its data end record".to_string());
    }
    // Complete means a valid footer before the closing magic.
    contents.complete = reached_end && bytes.ends_with(MAGIC) && mcap::read::footer(bytes).is_ok();
    Ok(contents)
}
