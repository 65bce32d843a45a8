//! Run logs as MCAP files in the form rosbag2 writes them (profile `ros2`, schema encoding
//! `ros2msg`, message encoding `cdr`), so that `ros2 bag`, Foxglove and the `mcap` tools read
//! them; and the reading, inspection and recovery of such files.
//!
//! Pure of ROS: this module only reads and writes files. The caller owns the clock: every
//! time is passed in as nanoseconds since the Unix epoch, so the module is testable.
//!
//! - [`writer`]: [`RunLog`], one MCAP file per run, rotated by size and duration, crash-safe.
//! - [`reader`]: [`read_log`], every record that survives in a file, truncated or not.
//! - [`mod@recover`]: [`recover()`], a complete file from what survives of a truncated one.
//! - [`mod@info`]: [`info()`], what `ros2 bag info` shows.
//! - [`cdr`]: ROS 2 CDR (XCDR1 little endian) encoding of the message structs.
//! - [`schema`]: the `ros2msg` definition texts and the topics.
//! - [`diagnostics`]: `diagnostic_msgs` structs for the `/diagnostics` topic.
//!
//! ```
//! use speed_advisor::bag::{parameters_of, read_log, RunLog, RunLogOptions};
//! use speed_advisor::msgs::SpeedBump;
//! use speed_advisor::params::Config;
//!
//! # fn main() -> Result<(), speed_advisor::bag::BagError> {
//! # let tmp = tempfile::tempdir().unwrap();
//! let options = RunLogOptions { dir: tmp.path().join("log"), max_file_duration_s: 600.0, ..Default::default() };
//! let t0: u64 = 1_700_000_000_000_000_000; // the caller's clock, ns since the Unix epoch
//! let mut log = RunLog::create(&options, &parameters_of(&Config::default()), t0)?;
//! log.write_bump(&SpeedBump { id: 7, ..Default::default() }, t0 + 1_000_000)?;
//! log.flush_if_due(t0 + 2_000_000_000)?; // from a timer: the chunk is 2 s old, so it is written
//! let files = log.finish()?; // summary and footer
//! let bumps = read_log(&files[0])?.speed_bumps()?;
//! assert_eq!(bumps[0].1.id, 7);
//! # Ok(())
//! # }
//! ```

pub mod cdr;
pub mod datetime;
pub mod diagnostics;
pub mod info;
pub mod metadata;
pub mod reader;
pub mod recover;
pub mod retention;
pub mod schema;
pub mod writer;

pub use info::{info, BagInfo};
pub use metadata::{bag_files, reindex, BagMetadata, METADATA_FILE};
pub use reader::{read_bag, read_log, LogContents, RecordedMessage};
pub use recover::{default_output, recover, recover_bag, RecoverReport};
pub use schema::Channel;
pub use writer::{parameters_of, LogTopics, RunLog, RunLogOptions};

use std::path::PathBuf;
use thiserror::Error;

/// The MCAP metadata record that holds the parameters in force (name -> value as text).
pub const PARAMETERS_METADATA: &str = "speed_advisor.parameters";

/// The MCAP metadata record rosbag2 reads for the distribution that recorded a file
/// (`ROS_DISTRO`). Written with no `serialized_metadata`, it tells rosbag2 (Iron and later)
/// that the channels' `offered_qos_profiles` are in the integer form of metadata version 8
/// and before, as written here; without it, those versions read them as version 9's names.
pub const ROSBAG2_METADATA: &str = "rosbag2";

/// What can go wrong reading or writing a run log.
#[derive(Debug, Error)]
pub enum BagError {
    /// A file or directory operation failed.
    // The cause is in the message, not the error chain, so `{:#}` does not print it twice.
    #[error("{path}: {cause}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        cause: std::io::Error,
    },
    /// The MCAP library refused a record or could not write it.
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be CDR-encoded or decoded.
    #[error("cdr: {0}")]
    Cdr(String),
    /// A topic that this log has no channel for.
    #[error("unknown topic '{0}'")]
    UnknownTopic(String),
    /// A message of one type decoded as another.
    #[error("topic '{topic}' carries {actual}, not {expected}")]
    WrongType {
        /// The topic of the message.
        topic: String,
        /// The type asked for.
        expected: String,
        /// The schema name recorded for the channel.
        actual: String,
    },
    /// The file is not an MCAP file at all (no magic, or not even a header survives).
    #[error("{path}: not an MCAP file: {reason}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A bag's `metadata.yaml` cannot be read.
    #[error("{path}: {reason}")]
    Metadata {
        /// The file.
        path: PathBuf,
        /// What is missing or wrong.
        reason: String,
    },
    /// The options make no sense (e.g. a negative flush interval).
    #[error("invalid run log option: {0}")]
    InvalidOption(String),
}

impl BagError {
    /// An I/O error on `path`.
    pub(crate) fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        BagError::Io {
            path: path.into(),
            cause,
        }
    }
}
