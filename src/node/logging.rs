//! The process's sink for the `log` facade (used by the node and by ros2-client and RustDDS):
//! every record at or above its level goes to stderr as `[LEVEL] [name]: message`, and the
//! node's own records also go to `/rosout` once the node exists ([`attach_rosout`]).
//!
//! Levels (`--log-level`, as rcl spells them: debug, info, warn, error, fatal): the node's
//! records are shown from the level given (default info); the DDS stack's from the same
//! level when one is given, else from warn (its info records are chatter about discovery).

use log::{Level, LevelFilter, Metadata, Record};
use ros2_client::log::LogLevel;
use ros2_client::{NodeLoggingHandle, RosoutRaw};
use std::cell::Cell;
use std::io::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};

/// Target of the node's own records (the crate's module path root).
pub const NODE_TARGET: &str = "speed_advisor";

/// The levels in force: the node's and everyone else's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Levels {
    /// For records of this crate.
    pub node: LevelFilter,
    /// For records of other crates (the DDS stack).
    pub others: LevelFilter,
}

/// The levels of a `--log-level` value (None: not given). An unknown level is an error
/// naming the accepted ones.
pub fn levels_of(arg: Option<&str>) -> Result<Levels, String> {
    let Some(text) = arg else {
        return Ok(Levels {
            node: LevelFilter::Info,
            others: LevelFilter::Warn,
        });
    };
    let level = match text.trim().to_ascii_lowercase().as_str() {
        "debug" => LevelFilter::Debug,
        "info" => LevelFilter::Info,
        "warn" | "warning" => LevelFilter::Warn,
        // `log` has no fatal: error is the most severe it has.
        "error" | "fatal" => LevelFilter::Error,
        "unset" | "none" => LevelFilter::Info,
        _ => {
            return Err(format!(
                "--log-level '{text}': expected debug, info, warn, error or fatal"
            ))
        }
    };
    Ok(Levels {
        node: level,
        others: level,
    })
}

struct Sink {
    node: AtomicUsize,
    others: AtomicUsize,
    /// The node's rosout handle and name, while the node exists.
    rosout: Mutex<Option<(NodeLoggingHandle, String)>>,
}

static SINK: OnceLock<Sink> = OnceLock::new();

thread_local! {
    /// Set while a record is being published to rosout: a record logged by the DDS stack
    /// during that publication goes to stderr only (no recursion).
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
}

fn filter_of(n: usize) -> LevelFilter {
    [
        LevelFilter::Off,
        LevelFilter::Error,
        LevelFilter::Warn,
        LevelFilter::Info,
        LevelFilter::Debug,
        LevelFilter::Trace,
    ]
    .get(n)
    .copied()
    .unwrap_or(LevelFilter::Trace)
}

fn rank(f: LevelFilter) -> usize {
    f as usize
}

impl Sink {
    fn level_for(&self, target: &str) -> LevelFilter {
        if target.starts_with(NODE_TARGET) {
            filter_of(self.node.load(Ordering::Relaxed))
        } else {
            filter_of(self.others.load(Ordering::Relaxed))
        }
    }
}

impl log::Log for Sink {
    fn enabled(&self, metadata: &Metadata) -> bool {
        metadata.level() <= self.level_for(metadata.target())
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let label = match record.level() {
            Level::Error => "ERROR",
            Level::Warn => "WARN",
            Level::Info => "INFO",
            Level::Debug => "DEBUG",
            Level::Trace => "TRACE",
        };
        let own = record.target().starts_with(NODE_TARGET);
        let message = record.args().to_string();
        if IN_ROSOUT.with(Cell::get) {
            // Logged by the DDS stack while publishing a record to rosout: stderr only, and
            // without the lock this thread already holds.
            let _ = writeln!(
                std::io::stderr().lock(),
                "[{label}] [{}]: {message}",
                record.target()
            );
            return;
        }
        let guard = self.rosout.lock().unwrap_or_else(|p| p.into_inner());
        let name = match (&*guard, own) {
            (Some((_, name)), true) => name.clone(),
            _ => record.target().to_string(),
        };
        // One write per line, so that lines of several threads do not interleave.
        let _ = writeln!(std::io::stderr().lock(), "[{label}] [{name}]: {message}");
        if own {
            if let Some((handle, name)) = &*guard {
                IN_ROSOUT.with(|f| f.set(true));
                let level = match record.level() {
                    Level::Error => LogLevel::Error,
                    Level::Warn => LogLevel::Warn,
                    Level::Info => LogLevel::Info,
                    Level::Debug | Level::Trace => LogLevel::Debug,
                };
                handle.rosout_raw(
                    ros2_client::builtin_interfaces::Time::now(),
                    level,
                    name,
                    &message,
                    record.file().unwrap_or(""),
                    record.module_path().unwrap_or(""),
                    record.line().unwrap_or(0),
                );
                IN_ROSOUT.with(|f| f.set(false));
            }
        }
    }

    fn flush(&self) {
        let _ = std::io::stderr().flush();
    }
}

/// Installs the sink (once per process; later calls only change the levels).
pub fn install(levels: Levels) {
    let sink = SINK.get_or_init(|| Sink {
        node: AtomicUsize::new(rank(levels.node)),
        others: AtomicUsize::new(rank(levels.others)),
        rosout: Mutex::new(None),
    });
    sink.node.store(rank(levels.node), Ordering::Relaxed);
    sink.others.store(rank(levels.others), Ordering::Relaxed);
    // Fails only if another logger is installed already (a test harness): keep that one.
    let _ = log::set_logger(sink);
    log::set_max_level(levels.node.max(levels.others));
}

/// From now on the node's records also go to rosout through `handle`, named `name`.
pub fn attach_rosout(handle: NodeLoggingHandle, name: &str) {
    if let Some(sink) = SINK.get() {
        *sink.rosout.lock().unwrap_or_else(|p| p.into_inner()) = Some((handle, name.to_string()));
    }
}

/// Stops the rosout copies (before the node goes).
pub fn detach_rosout() {
    if let Some(sink) = SINK.get() {
        *sink.rosout.lock().unwrap_or_else(|p| p.into_inner()) = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_as_rcl_spells_them() {
        let d = levels_of(None).unwrap();
        assert_eq!((d.node, d.others), (LevelFilter::Info, LevelFilter::Warn));
        assert_eq!(levels_of(Some("DEBUG")).unwrap().others, LevelFilter::Debug);
        assert_eq!(levels_of(Some("fatal")).unwrap().node, LevelFilter::Error);
        let e = levels_of(Some("loud")).unwrap_err();
        assert!(e.contains("loud") && e.contains("debug"), "{e}");
    }
}
