//! Recovery of a run log cut short (a `kill -9`, a power cut, a full disk): a complete,
//! valid MCAP file with everything that survives, keeping the profile, the schemas and
//! channels (with their ids) and the metadata.

use super::reader::read_log;
use super::BagError;
use mcap::records::{MessageHeader, Metadata};
use mcap::WriteOptions;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What [`recover()`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecoverReport {
    /// The file written.
    pub output: PathBuf,
    /// Messages recovered.
    pub messages: usize,
    /// Whole chunks read from the input.
    pub chunks: usize,
    /// Whether the input was already complete (then the output is a rewrite of it).
    pub input_was_complete: bool,
    /// Why reading the input stopped early, if it did.
    pub damage: Option<String>,
}

/// The default output of recovering `input`: `NAME.recovered.mcap` beside it.
pub fn default_output(input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "log".into());
    input.with_file_name(format!("{stem}.recovered.mcap"))
}

/// Reads what survives of `input` and writes it to `output` as a complete MCAP file (data,
/// summary, footer). `output` is written beside itself first and renamed into place, so a
/// failed recovery leaves no half file; it must differ from `input`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, BagError> {
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(BagError::InvalidOption(format!(
            "recover would overwrite its input {}",
            input.display()
        )));
    }
    let contents = read_log(input)?;
    let tmp = output.with_extension("mcap.partial");
    let file = File::create(&tmp).map_err(|e| BagError::io(&tmp, e))?;
    let written = (|| -> Result<(), BagError> {
        let options = WriteOptions::new()
            .profile(contents.profile.clone())
            .library(concat!(
                "speed-advisor ",
                env!("CARGO_PKG_VERSION"),
                " recover (mcap-rs)"
            ))
            .compression(None);
        let mut writer = options.create(BufWriter::new(file))?;
        for s in &contents.schemas {
            writer.add_schema_with_id(s.id, &s.name, &s.encoding, &s.data)?;
        }
        for c in &contents.channels {
            writer.add_channel_with_id(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            )?;
        }
        for m in &contents.metadata {
            writer.write_metadata(&Metadata {
                name: m.name.clone(),
                metadata: m.metadata.clone(),
            })?;
        }
        for m in &contents.messages {
            let header = MessageHeader {
                channel_id: m.channel_id,
                sequence: m.sequence,
                log_time: m.log_time_ns,
                publish_time: m.publish_time_ns,
            };
            writer.write_to_known_channel(&header, &m.data)?;
        }
        writer.finish()?;
        let mut out = writer.into_inner();
        out.flush().map_err(|e| BagError::io(&tmp, e))?;
        out.get_ref()
            .sync_all()
            .map_err(|e| BagError::io(&tmp, e))?;
        Ok(())
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, output).map_err(|e| BagError::io(output, e))?;
    Ok(RecoverReport {
        output: output.to_path_buf(),
        messages: contents.messages.len(),
        chunks: contents.chunks,
        input_was_complete: contents.complete,
        damage: contents.damage,
    })
}

/// Recovers a bag directory after a crash, in place: each file that is not complete is
/// recovered into a complete one under its own name (the damaged original kept beside it as
/// `NAME.mcap.damaged`), then `metadata.yaml` is rebuilt from the files. Returns a report per
/// file recovered (none if every file was complete).
pub fn recover_bag(dir: &Path) -> Result<Vec<RecoverReport>, BagError> {
    let mut reports = Vec::new();
    for file in super::metadata::bag_files(dir)? {
        if super::reader::scan_log(&file, &mut |_| {})?.complete {
            continue;
        }
        let mut damaged = file.clone().into_os_string();
        damaged.push(".damaged");
        let damaged = PathBuf::from(damaged);
        std::fs::rename(&file, &damaged).map_err(|e| BagError::io(&file, e))?;
        match recover(&damaged, &file) {
            Ok(report) => reports.push(report),
            Err(e) => {
                // Put the original back: nothing is lost by a failed recovery.
                let _ = std::fs::rename(&damaged, &file);
                return Err(e);
            }
        }
    }
    super::metadata::reindex(dir)?;
    Ok(reports)
}
