//! Warm start across restarts: the warm-start cache rebuilt from the previous run's log, so
//! that a node restarted after a crash (kill -9 included: every whole chunk survives) starts
//! new bumps from the solutions it had found before.

use crate::advisor::{validate, CacheEntry};
use crate::bag::read_log;
use crate::model::OperatingPoint;
use crate::msgs::{SpeedAdvisory, SpeedBump};
use crate::params::NodeConfig;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The files of the newest run in `dir` whose names start with `prefix` (`PREFIX_STAMP_N.mcap`,
/// the stem `PREFIX_STAMP` being the run), in rotation order. Empty if there is none.
pub fn newest_run_files(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    // (stem, index, path); stems hold a UTC stamp, so the newest run sorts last.
    let mut files: Vec<(String, u32, PathBuf)> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter_map(|path| {
            let name = path
                .file_name()?
                .to_str()?
                .strip_suffix(".mcap")?
                .to_string();
            let rest = name.strip_prefix(prefix)?.strip_prefix('_')?;
            let (stem, index) = rest.rsplit_once('_')?;
            Some((stem.to_string(), index.parse().ok()?, path))
        })
        .collect();
    files.sort();
    let Some(newest) = files.last().map(|f| f.0.clone()) else {
        return Vec::new();
    };
    files
        .into_iter()
        .filter(|f| f.0 == newest)
        .map(|f| f.2)
        .collect()
}

/// Cache entries from run-log files: for each bump id, its last optimised advice (OPTIMAL or
/// PROVISIONAL; FALLBACK and REJECTED carry no solution) paired with the last detection of
/// that id logged before it, validated against `node` as a live detection would be. Oldest
/// first, so that inserting them in order keeps the newest when the cache is small. Files
/// that cannot be read are skipped: a warm start is an optimisation, never a reason not to
/// start.
pub fn cache_from_run_logs(files: &[PathBuf], node: &NodeConfig) -> Vec<CacheEntry> {
    enum Item {
        Bump(SpeedBump),
        Advice(SpeedAdvisory),
    }
    let mut items: Vec<(u64, Item)> = Vec::new();
    for file in files {
        let Ok(contents) = read_log(file) else {
            continue;
        };
        if let Ok(bumps) = contents.speed_bumps() {
            items.extend(bumps.into_iter().map(|(t, b)| (t, Item::Bump(b))));
        }
        if let Ok(advice) = contents.advisories() {
            items.extend(advice.into_iter().map(|(t, a)| (t, Item::Advice(a))));
        }
    }
    // Stable: a bump and the advice logged at the same instant keep bump-first file order.
    items.sort_by_key(|(t, _)| *t);
    let mut last_bump: HashMap<u32, SpeedBump> = HashMap::new();
    // bump id -> (order of the advice, entry)
    let mut solved: HashMap<u32, (usize, CacheEntry)> = HashMap::new();
    for (order, (_, item)) in items.into_iter().enumerate() {
        match item {
            Item::Bump(b) => {
                last_bump.insert(b.id, b);
            }
            Item::Advice(a) => {
                let optimised = matches!(
                    a.status,
                    SpeedAdvisory::STATUS_OPTIMAL | SpeedAdvisory::STATUS_PROVISIONAL
                );
                let finite = a.speed.is_finite()
                    && a.damping_front.is_finite()
                    && a.damping_rear.is_finite();
                let Some(bump) = last_bump.get(&a.bump_id) else {
                    continue;
                };
                if !(optimised && finite) {
                    continue;
                }
                let Ok(road) = validate(bump, node) else {
                    continue;
                };
                let point = OperatingPoint {
                    speed_mps: a.speed,
                    damping_front_ns_per_m: a.damping_front,
                    damping_rear_ns_per_m: a.damping_rear,
                };
                solved.insert(
                    a.bump_id,
                    (
                        order,
                        CacheEntry {
                            road,
                            points: vec![point],
                        },
                    ),
                );
            }
        }
    }
    let mut entries: Vec<(usize, CacheEntry)> = solved.into_values().collect();
    entries.sort_by_key(|(order, _)| *order);
    entries.into_iter().map(|(_, e)| e).collect()
}
