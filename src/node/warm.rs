//! Warm start across restarts: the warm-start cache rebuilt from the previous run's log, so
//! that a node restarted after a crash (kill -9 included: every whole chunk survives) starts
//! new bumps from the solutions it had found before.

use crate::advisor::{validate, CacheEntry};
use crate::bag::reader::{scan_log, Item};
use crate::bag::{bag_files, cdr, RecordedMessage};
use crate::model::OperatingPoint;
use crate::msgs::{SpeedAdvisory, SpeedBump};
use crate::params::NodeConfig;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The storage files of a run given as a file (itself) or a bag directory (its `.mcap`
/// files in rotation order). Empty if it is neither.
pub fn run_files(path: &Path) -> Vec<PathBuf> {
    if path.is_dir() {
        bag_files(path).unwrap_or_default()
    } else if path.is_file() {
        vec![path.to_path_buf()]
    } else {
        Vec::new()
    }
}

/// The files of the newest run in the log directory `dir` whose name starts with `prefix`:
/// a bag directory `PREFIX_STAMP/` (its files in rotation order), or, from an older layout,
/// the files `PREFIX_STAMP_N.mcap` directly in `dir`. Empty if there is none.
pub fn newest_run_files(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    // (stem, index, path); stems hold a UTC stamp, so the newest run sorts last.
    let mut files: Vec<(String, u32, PathBuf)> = Vec::new();
    for path in entries.filter_map(Result::ok).map(|e| e.path()) {
        let Some(name) = path
            .file_name()
            .and_then(|n| n.to_str())
            .map(str::to_string)
        else {
            continue;
        };
        let Some(rest) = name.strip_prefix(prefix).and_then(|r| r.strip_prefix('_')) else {
            continue;
        };
        if path.is_dir() {
            files.extend(
                run_files(&path)
                    .into_iter()
                    .enumerate()
                    .map(|(k, f)| (rest.to_string(), k as u32, f)),
            );
        } else if let Some((stem, index)) =
            rest.strip_suffix(".mcap").and_then(|r| r.rsplit_once('_'))
        {
            if let Ok(index) = index.parse() {
                files.push((stem.to_string(), index, path.clone()));
            }
        }
    }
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

/// The newest `capacity` entries of a map keyed by bump id, in arrival order: what keeps the
/// warm-start read's memory bounded whatever the log's length.
struct Newest<V> {
    capacity: usize,
    next: u64,
    by_id: HashMap<u32, (u64, V)>,
    order: BTreeMap<u64, u32>,
}

impl<V> Newest<V> {
    fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            next: 0,
            by_id: HashMap::new(),
            order: BTreeMap::new(),
        }
    }

    fn insert(&mut self, id: u32, value: V) {
        if let Some((old, _)) = self.by_id.remove(&id) {
            self.order.remove(&old);
        }
        self.next += 1;
        self.by_id.insert(id, (self.next, value));
        self.order.insert(self.next, id);
        while self.by_id.len() > self.capacity {
            let Some((_, oldest)) = self.order.pop_first() else {
                break;
            };
            self.by_id.remove(&oldest);
        }
    }

    fn get(&self, id: u32) -> Option<&V> {
        self.by_id.get(&id).map(|(_, v)| v)
    }

    /// The values, oldest first.
    fn into_values(mut self) -> Vec<V> {
        let order = std::mem::take(&mut self.order);
        order
            .into_values()
            .filter_map(|id| self.by_id.remove(&id).map(|(_, v)| v))
            .collect()
    }
}

/// Cache entries from run-log files, read as a stream (one chunk in memory at a time): for
/// each bump id, its last optimised advice (OPTIMAL or PROVISIONAL; FALLBACK and REJECTED
/// carry no solution) paired with the last detection of that id logged before it, validated
/// against `node` as a live detection would be. At most `node.warm_start_cache_size`
/// entries, oldest first, so that inserting them in order keeps the newest. Files, records
/// or messages that cannot be read are skipped: a warm start is an optimisation, never a
/// reason not to start.
pub fn cache_from_run_logs(files: &[PathBuf], node: &NodeConfig) -> Vec<CacheEntry> {
    // Detections of ids not advised yet: as many as the node tracks, and some.
    let mut last_bump: Newest<SpeedBump> = Newest::new(node.max_tracks.saturating_mul(4));
    let mut solved: Newest<CacheEntry> = Newest::new(node.warm_start_cache_size);
    for file in files {
        // The type of each channel, from the schemas: messages are decoded by type.
        let mut schema_names: HashMap<u16, String> = HashMap::new();
        let mut channel_types: HashMap<u16, String> = HashMap::new();
        let mut take =
            |m: RecordedMessage, channel_types: &HashMap<u16, String>| match channel_types
                .get(&m.channel_id)
                .map(String::as_str)
            {
                Some(SpeedBump::TYPE_NAME) => {
                    if let Ok(b) = cdr::decode::<SpeedBump>(&m.data) {
                        last_bump.insert(b.id, b);
                    }
                }
                Some(SpeedAdvisory::TYPE_NAME) => {
                    if let Ok(a) = cdr::decode::<SpeedAdvisory>(&m.data) {
                        if let Some(entry) = entry_of(&a, last_bump.get(a.bump_id), node) {
                            solved.insert(a.bump_id, entry);
                        }
                    }
                }
                _ => {}
            };
        // A file that cannot be read gives what it gave until then.
        let _ = scan_log(file, &mut |item| match item {
            Item::Schema(s) => {
                schema_names.insert(s.id, s.name);
            }
            Item::Channel(c) => {
                if let Some(name) = schema_names.get(&c.schema_id) {
                    channel_types.insert(c.id, name.clone());
                }
            }
            Item::Message(m) => take(m, &channel_types),
            _ => {}
        });
    }
    solved.into_values()
}

/// The cache entry of an advice and the detection it answered, if it carries a solution.
fn entry_of(a: &SpeedAdvisory, bump: Option<&SpeedBump>, node: &NodeConfig) -> Option<CacheEntry> {
    let optimised = matches!(
        a.status,
        SpeedAdvisory::STATUS_OPTIMAL | SpeedAdvisory::STATUS_PROVISIONAL
    );
    let finite = a.speed.is_finite() && a.damping_front.is_finite() && a.damping_rear.is_finite();
    if !(optimised && finite) {
        return None;
    }
    let road = validate(bump?, node).ok()?;
    Some(CacheEntry {
        road,
        points: vec![OperatingPoint {
            speed_mps: a.speed,
            damping_front_ns_per_m: a.damping_front,
            damping_rear_ns_per_m: a.damping_rear,
        }],
    })
}
