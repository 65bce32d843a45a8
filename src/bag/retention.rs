//! The runs of a log directory and their sizes, for the retention limit: a node running for
//! weeks keeps the directory under a total size by deleting its oldest runs.
//!
//! Only entries named like a run (`PREFIX_…`: a bag directory, or a single `.mcap` file of
//! an older layout) are counted or deleted; nothing else in the directory is touched.

use super::BagError;
use std::path::{Path, PathBuf};

/// One run in a log directory.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunEntry {
    /// The bag directory (or single file).
    pub path: PathBuf,
    /// Its size on disk, all files included (bytes).
    pub size_bytes: u64,
}

/// Size of a file, or of a directory and everything under it (bytes); symbolic links are
/// not followed. Entries that vanish meanwhile count 0.
pub fn size_on_disk_bytes(path: &Path) -> u64 {
    let Ok(meta) = std::fs::symlink_metadata(path) else {
        return 0;
    };
    if !meta.is_dir() {
        return meta.len();
    }
    let Ok(entries) = std::fs::read_dir(path) else {
        return 0;
    };
    entries
        .filter_map(Result::ok)
        .map(|e| size_on_disk_bytes(&e.path()))
        .sum()
}

/// The runs in `dir` whose names start with `PREFIX_`, oldest first (names carry the UTC
/// start, so name order is time order). A missing directory has none.
pub fn runs(dir: &Path, prefix: &str) -> Vec<RunEntry> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let lead = format!("{prefix}_");
    let mut runs: Vec<RunEntry> = entries
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name();
            let Some(name) = name.to_str() else {
                return false;
            };
            let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
            name.starts_with(&lead) && (is_dir || name.ends_with(".mcap"))
        })
        .map(|e| {
            let path = e.path();
            RunEntry {
                size_bytes: size_on_disk_bytes(&path),
                path,
            }
        })
        .collect();
    runs.sort_by(|a, b| a.path.cmp(&b.path));
    runs
}

/// Deletes a run (directory or file).
pub fn remove_run(path: &Path) -> Result<(), BagError> {
    let result = if path.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    };
    result.map_err(|e| BagError::io(path, e))
}
