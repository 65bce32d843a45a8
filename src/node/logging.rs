//! The process's sink for the `log` facade (used by the node and by ros2-client and RustDDS):
//! every record at or above its level goes to stderr as `[LEVEL] [name]: message`, and the
//! node's own records also go to `/rosout` once the node exists ([`attach_rosout`]).
//!
//! Levels (`--log-level`, as rcl spells them: debug, info, warn, error, fatal): the node's
//! records are shown from the level given (default info); the DDS stack's from the same
//! level when one is given, else from warn (its info records are chatter about discovery).
//! `--log-level NAME:=LEVEL` sets one logger's level, as in rcl: the node's logger is its
//! name in its namespace with dots (`speed_advisor`, `car.speed_advisor`), and a name
//! above it (`car`) reaches it too; the DDS stack's loggers are its crates' module paths
//! with dots (`rustdds`, `ros2_client.node`). A logger's own level wins over the default.

use log::{Level, LevelFilter, Metadata, Record};
use ros2_client::log::LogLevel;
use ros2_client::{NodeLoggingHandle, RosoutRaw};
use std::cell::Cell;
use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock, RwLock};

/// Target of the node's own records (the crate's module path root).
pub const NODE_TARGET: &str = "speed_advisor";

/// DDS-stack records that are routine on a ROS 2 graph, shown at debug level instead:
/// (`log` target, text in the message). RustDDS warns of every UDP datagram over 1500 bytes,
/// and discovery announcements carrying ROS 2's type names and QoS are larger at every start;
/// IP fragments them, on loopback as on a LAN.
const ROUTINE: &[(&str, &str)] = &[("rustdds::network::udp_sender", ": Message size = ")];

/// The level a record is shown at: its own, or debug for a [`ROUTINE`] one.
fn shown_level(target: &str, level: Level, message: &str) -> Level {
    let routine = ROUTINE
        .iter()
        .any(|(t, text)| target == *t && message.contains(text));
    if routine {
        Level::Debug.max(level)
    } else {
        level
    }
}

/// The levels in force: the node's and everyone else's.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Levels {
    /// For records of this crate.
    pub node: LevelFilter,
    /// For records of other crates (the DDS stack).
    pub others: LevelFilter,
    /// Other loggers' own levels: (`log` target prefix, level); the longest prefix wins.
    pub named: Vec<(String, LevelFilter)>,
}

impl Levels {
    /// The level for records of `target` (a `log` target: a module path).
    fn level_for(&self, target: &str) -> LevelFilter {
        if target.starts_with(NODE_TARGET) {
            return self.node;
        }
        self.named
            .iter()
            .filter(|(prefix, _)| {
                target == prefix
                    || target
                        .strip_prefix(prefix.as_str())
                        .is_some_and(|rest| rest.starts_with("::"))
            })
            .max_by_key(|(prefix, _)| prefix.len())
            .map_or(self.others, |(_, level)| *level)
    }

    /// The most verbose level any record may have.
    fn max(&self) -> LevelFilter {
        self.named
            .iter()
            .map(|(_, l)| *l)
            .fold(self.node.max(self.others), Ord::max)
    }
}

/// The rcl logger name of the node `name` in `namespace`: the namespace's tokens and the
/// name joined by dots (`/car`, `speed_advisor`: `car.speed_advisor`).
pub fn logger_name(namespace: &str, name: &str) -> String {
    namespace
        .split('/')
        .filter(|t| !t.is_empty())
        .chain(std::iter::once(name))
        .collect::<Vec<_>>()
        .join(".")
}

/// One `--log-level` value's level. An unknown level is an error naming the accepted ones.
fn level_of(text: &str) -> Result<LevelFilter, String> {
    Ok(match text.trim().to_ascii_lowercase().as_str() {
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
    })
}

/// The levels of the `--log-level` values in order, (logger name or None for the default,
/// level), for the node whose logger is `node_logger` ([`logger_name`]). Later values win;
/// a level set for the node's logger (or a name above it) wins over the default.
pub fn levels_of(args: &[(Option<String>, String)], node_logger: &str) -> Result<Levels, String> {
    let mut default = None;
    let mut node = None;
    let mut named: Vec<(String, LevelFilter)> = Vec::new();
    for (name, text) in args {
        let level = level_of(text)?;
        match name.as_deref() {
            None => default = Some(level),
            // The node's logger, or one above it in rcl's dotted hierarchy.
            Some(n) if n == node_logger || node_logger.starts_with(&format!("{n}.")) => {
                node = Some(level)
            }
            Some(n) => {
                let prefix = n.replace('.', "::");
                named.retain(|(p, _)| *p != prefix);
                named.push((prefix, level));
            }
        }
    }
    Ok(Levels {
        node: node.or(default).unwrap_or(LevelFilter::Info),
        others: default.unwrap_or(LevelFilter::Warn),
        named,
    })
}

struct Sink {
    levels: RwLock<Levels>,
    /// Records go to stderr (`--disable-stdout-logs` clears it; rosout copies go on).
    console: AtomicBool,
    /// The node's rosout handle and name, while the node exists.
    rosout: Mutex<Option<(NodeLoggingHandle, String)>>,
}

static SINK: OnceLock<Sink> = OnceLock::new();

thread_local! {
    /// Set while a record is being published to rosout: a record logged by the DDS stack
    /// during that publication goes to stderr only (no recursion).
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
}

impl Sink {
    fn level_for(&self, target: &str) -> LevelFilter {
        self.levels
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .level_for(target)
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
        let message = record.args().to_string();
        let level = shown_level(record.target(), record.level(), &message);
        if level > self.level_for(record.target()) {
            return;
        }
        let label = match level {
            Level::Error => "ERROR",
            Level::Warn => "WARN",
            Level::Info => "INFO",
            Level::Debug => "DEBUG",
            Level::Trace => "TRACE",
        };
        let own = record.target().starts_with(NODE_TARGET);
        if IN_ROSOUT.with(Cell::get) {
            // Logged by the DDS stack while publishing a record to rosout: stderr only, and
            // without the lock this thread already holds.
            if !self.console.load(Ordering::Relaxed) {
                return;
            }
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
        if self.console.load(Ordering::Relaxed) {
            // One write per line, so that lines of several threads do not interleave.
            let _ = writeln!(std::io::stderr().lock(), "[{label}] [{name}]: {message}");
        }
        if own {
            if let Some((handle, name)) = &*guard {
                IN_ROSOUT.with(|f| f.set(true));
                let level = match level {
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

/// Installs the sink (once per process; later calls only change the levels and `console`):
/// records at their levels go to stderr if `console`, the node's to rosout once attached.
pub fn install(levels: Levels, console: bool) {
    let max = levels.max();
    let sink = SINK.get_or_init(|| Sink {
        levels: RwLock::new(levels.clone()),
        console: AtomicBool::new(console),
        rosout: Mutex::new(None),
    });
    sink.console.store(console, Ordering::Relaxed);
    *sink.levels.write().unwrap_or_else(|p| p.into_inner()) = levels;
    // Fails only if another logger is installed already (a test harness): keep that one.
    let _ = log::set_logger(sink);
    log::set_max_level(max);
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

    /// The levels of `--log-level` values for the node `/car/speed_advisor`.
    fn given(args: &[(Option<&str>, &str)]) -> Result<Levels, String> {
        let args: Vec<(Option<String>, String)> = args
            .iter()
            .map(|(n, l)| (n.map(str::to_string), l.to_string()))
            .collect();
        levels_of(&args, "car.speed_advisor")
    }

    #[test]
    fn levels_as_rcl_spells_them() {
        let d = given(&[]).unwrap();
        assert_eq!((d.node, d.others), (LevelFilter::Info, LevelFilter::Warn));
        assert_eq!(
            given(&[(None, "DEBUG")]).unwrap().others,
            LevelFilter::Debug
        );
        assert_eq!(given(&[(None, "fatal")]).unwrap().node, LevelFilter::Error);
        let e = given(&[(None, "loud")]).unwrap_err();
        assert!(e.contains("loud") && e.contains("debug"), "{e}");
        let e = given(&[(Some("rustdds"), "loud")]).unwrap_err();
        assert!(e.contains("loud"), "{e}");
    }

    #[test]
    fn routine_dds_records_are_debug() {
        let udp = "rustdds::network::udp_sender";
        let size = "try_send_to_locator: Message size = 2464";
        assert_eq!(shown_level(udp, Level::Warn, size), Level::Debug);
        assert_eq!(shown_level(udp, Level::Trace, size), Level::Trace);
        // Anything else keeps its level: another message, another module, the node.
        assert_eq!(shown_level(udp, Level::Warn, "send failed"), Level::Warn);
        assert_eq!(
            shown_level("rustdds::network::udp_listener", Level::Warn, size),
            Level::Warn
        );
        assert_eq!(shown_level(NODE_TARGET, Level::Error, size), Level::Error);
    }

    #[test]
    fn a_named_level_sets_that_logger_only() {
        // The node's logger, or a name above it; the default does not override it.
        for name in ["car.speed_advisor", "car"] {
            let l = given(&[(Some(name), "debug"), (None, "error")]).unwrap();
            assert_eq!((l.node, l.others), (LevelFilter::Debug, LevelFilter::Error));
            assert_eq!(l.level_for("speed_advisor::node"), LevelFilter::Debug);
        }
        // Another node's name, or one that only begins like it, is not the node's.
        for name in ["speed_advisor", "ca", "car.speed"] {
            let l = given(&[(Some(name), "debug")]).unwrap();
            assert_eq!(l.node, LevelFilter::Info, "{name}");
        }
        // The DDS stack by crate and module, the longest name winning.
        let l = given(&[
            (Some("rustdds"), "debug"),
            (Some("rustdds.discovery"), "error"),
        ])
        .unwrap();
        assert_eq!(l.level_for("rustdds::rtps::writer"), LevelFilter::Debug);
        assert_eq!(l.level_for("rustdds::discovery::sedp"), LevelFilter::Error);
        assert_eq!(l.level_for("rustdds_other"), LevelFilter::Warn);
        assert_eq!(l.level_for("ros2_client::node"), LevelFilter::Warn);
        assert_eq!(l.level_for("speed_advisor::node"), LevelFilter::Info);
        assert_eq!(l.max(), LevelFilter::Debug);
        // A later value for one name replaces the earlier.
        let l = given(&[(Some("rustdds"), "debug"), (Some("rustdds"), "error")]).unwrap();
        assert_eq!(l.level_for("rustdds::x"), LevelFilter::Error);
    }

    #[test]
    fn logger_names_are_rcls() {
        assert_eq!(logger_name("/", "speed_advisor"), "speed_advisor");
        assert_eq!(logger_name("/car", "speed_advisor"), "car.speed_advisor");
        assert_eq!(logger_name("/a/b/", "n"), "a.b.n");
    }
}
