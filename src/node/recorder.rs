//! The node's run log, written by its own thread behind a bounded queue, and kept alive
//! through faults.
//!
//! The DDS event loop only encodes a message (microseconds) and offers it to the queue: a
//! slow or stalled disk never delays advice. A full queue drops the message and counts it as
//! lost. The writer thread owns the [`RunLog`]: it writes, flushes chunks when they are due,
//! rotates and applies the retention limit.
//!
//! A log directory that cannot be created or written (read-only, missing parent, a file in
//! its place, disk full) never stops the advice. The fault is reported (an [`Event`] for
//! rosout, and the ERROR level of [`Recorder::status`] on /diagnostics) and a new run is
//! tried every [`RETRY_INTERVAL_NS`] until one can be written: logging resumes by itself.
//! Messages lost with a chunk that could not be written count as lost, not recorded.

use super::diagnostics::{DiagnosticStatus, KeyValue};
use crate::bag::{cdr, parameters_of, BagError, LogTopics, RunLog, RunLogOptions};
use crate::params::{Config, NodeConfig, ParamValue, USE_SIM_TIME};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Time between two attempts to start a new run-log file after a fault (ns).
pub const RETRY_INTERVAL_NS: u64 = 2_000_000_000;

/// Messages the queue to the writer thread holds; more are dropped (and counted as lost).
/// At the node's rates (10 Hz detections, a few advisories and traces per detection) this
/// is seconds of a stalled disk.
pub const QUEUE_CAPACITY: usize = 4096;

/// Name of the run log's entry in the /diagnostics array.
pub const STATUS_NAME: &str = "speed_advisor: run log";

/// `node.log_directory` as a path: a leading `$ROS_HOME` is `ros_home` if set and non-empty,
/// else `HOME/.ros` (as ROS 2 resolves it); a leading `~` is `home`. None for the empty text
/// (no run log); Err says what is missing.
pub fn resolve_log_directory(
    text: &str,
    ros_home: Option<&str>,
    home: Option<&str>,
) -> Result<Option<PathBuf>, String> {
    if text.is_empty() {
        return Ok(None);
    }
    let home_dir = || -> Result<PathBuf, String> {
        match home {
            Some(h) if !h.is_empty() => Ok(PathBuf::from(h)),
            _ => Err(format!(
                "node.log_directory '{text}' needs HOME (or ROS_HOME), which is not set"
            )),
        }
    };
    let split = |lead: &str| -> Option<String> {
        let rest = text.strip_prefix(lead)?;
        (rest.is_empty() || rest.starts_with('/')).then(|| rest.trim_start_matches('/').to_string())
    };
    let path = if let Some(rest) = split("$ROS_HOME").or_else(|| split("${ROS_HOME}")) {
        let base = match ros_home {
            Some(r) if !r.is_empty() => PathBuf::from(r),
            _ => home_dir()?.join(".ros"),
        };
        base.join(rest)
    } else if let Some(rest) = split("~") {
        home_dir()?.join(rest)
    } else {
        PathBuf::from(text)
    };
    Ok(Some(path))
}

/// The run log's options from the node's parameters and the topics as the node names them:
/// `node.log_directory` resolved with the environment's ROS_HOME and HOME, rotation and
/// retention. None when the directory is empty (no run log).
pub fn run_log_options(
    node: &NodeConfig,
    topics: LogTopics,
) -> Result<Option<RunLogOptions>, String> {
    let ros_home = std::env::var("ROS_HOME").ok();
    let home = std::env::var("HOME").ok();
    let dir = resolve_log_directory(&node.log_directory, ros_home.as_deref(), home.as_deref())?;
    Ok(dir.map(|dir| RunLogOptions {
        dir,
        max_file_bytes: node.log_max_file_size_bytes,
        max_file_duration_s: node.log_max_file_duration_s,
        retention_bytes: node.log_retention_bytes,
        topics,
        ..RunLogOptions::default()
    }))
}

/// The parameters the run log records: the configuration's, and ROS 2's `use_sim_time` (kept
/// by ros2-client), so that a reader of the log knows which clock stamped its messages.
pub fn recorded_parameters(config: &Config, use_sim_time: bool) -> Vec<(String, String)> {
    let mut parameters = parameters_of(config);
    parameters.push((
        USE_SIM_TIME.to_string(),
        ParamValue::Bool(use_sim_time).to_string(),
    ));
    parameters
}

/// Something the node should say on rosout.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Logging stopped: the cause.
    Failed(String),
    /// Logging (re)started in this file.
    Resumed(PathBuf),
}

/// One message made ready for the writer thread by the event loop: encoded, on its topic.
#[derive(Debug, Clone, PartialEq)]
struct Encoded {
    /// Which of the run log's topics.
    topic: Topic,
    /// CDR bytes with the encapsulation header.
    cdr: Vec<u8>,
    /// Log time (ns since the Unix epoch).
    log_time_ns: u64,
}

/// The run log's topics, as the event loop names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topic {
    SpeedBump,
    SpeedAdvisory,
    Trace,
    Diagnostics,
}

/// What [`Recorder::record`] hands its closure: the writing calls of [`RunLog`], which here
/// only encode the message (on the caller's thread) for the writer thread.
#[derive(Debug, Default)]
pub struct Entry {
    encoded: Option<Encoded>,
}

impl Entry {
    fn put<M: Serialize>(
        &mut self,
        topic: Topic,
        message: &M,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        self.encoded = Some(Encoded {
            topic,
            cdr: cdr::encode(message)?,
            log_time_ns,
        });
        Ok(())
    }

    /// Records a received SpeedBump at `log_time_ns` (ns since the Unix epoch).
    pub fn write_bump(
        &mut self,
        bump: &crate::msgs::SpeedBump,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        self.put(Topic::SpeedBump, bump, log_time_ns)
    }

    /// Records a published SpeedAdvisory at `log_time_ns` (ns since the Unix epoch).
    pub fn write_advisory(
        &mut self,
        advisory: &crate::msgs::SpeedAdvisory,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        self.put(Topic::SpeedAdvisory, advisory, log_time_ns)
    }

    /// Records one optimiser generation at `log_time_ns` (ns since the Unix epoch).
    pub fn write_trace(
        &mut self,
        trace: &crate::msgs::OptimiserTrace,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        self.put(Topic::Trace, trace, log_time_ns)
    }

    /// Records a diagnostics report (wire-identical to `diagnostic_msgs/msg/DiagnosticArray`)
    /// at `log_time_ns` (ns since the Unix epoch).
    pub fn write_diagnostics<M: Serialize>(
        &mut self,
        diagnostics: &M,
        log_time_ns: u64,
    ) -> Result<(), BagError> {
        self.put(Topic::Diagnostics, diagnostics, log_time_ns)
    }
}

/// Work for the writer thread.
enum Command {
    Message(Encoded),
    Parameters(Vec<(String, String)>, u64),
    Tick(u64),
    /// Finish the run and end the thread.
    Finish,
    /// Say when everything queued before has been handled.
    Sync(SyncSender<()>),
    /// Tests: say so on the first channel, then hold the thread until the second one's
    /// sender is dropped (a stalled disk).
    #[cfg(test)]
    Stall(SyncSender<()>, Receiver<()>),
}

/// What the writer thread shows the event loop.
#[derive(Debug, Default)]
struct Status {
    /// The last fault, while logging is down.
    error: Option<String>,
    /// Messages recorded: written in whole chunks, or in the open chunk of a healthy file.
    recorded: u64,
    /// The file being written.
    file: Option<PathBuf>,
    /// Runs and files deleted by the retention limit.
    removed: u64,
    /// Whether a run log is open.
    logging: bool,
}

/// State shared by the event loop and the writer thread.
#[derive(Debug, Default)]
struct Shared {
    status: Mutex<Status>,
    /// Messages lost: dropped at a full queue, not written, or lost with a failed chunk.
    lost: AtomicU64,
    events: Mutex<Vec<Event>>,
}

impl Shared {
    fn status(&self) -> std::sync::MutexGuard<'_, Status> {
        // A panic while the lock was held leaves plain counters: still usable.
        self.status.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn push_event(&self, event: Option<Event>) {
        if let Some(e) = event {
            self.events
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .push(e);
        }
    }
}

/// The run log seen from the event loop: a bounded queue to the writer thread.
pub struct Recorder {
    /// False: no run log configured (empty `node.log_directory`).
    configured: bool,
    queue: Option<SyncSender<Command>>,
    thread: Option<JoinHandle<Result<Vec<PathBuf>, BagError>>>,
    shared: Arc<Shared>,
    /// Parameters that found the queue full, sent at the next chance.
    pending_parameters: Option<(Vec<(String, String)>, u64)>,
}

impl Recorder {
    /// Starts the run log in `options.dir` (None: no logging) with the writer thread. The
    /// first run is created here, so that its outcome is the returned event; a failure is no
    /// error: it is reported and retried by the thread.
    pub fn new(
        options: Option<RunLogOptions>,
        parameters: Vec<(String, String)>,
        now_ns: u64,
    ) -> (Self, Option<Event>) {
        Self::with_capacity(options, parameters, now_ns, QUEUE_CAPACITY)
    }

    /// [`Recorder::new`] with a queue of `capacity` messages (at least 1).
    pub fn with_capacity(
        options: Option<RunLogOptions>,
        parameters: Vec<(String, String)>,
        now_ns: u64,
        capacity: usize,
    ) -> (Self, Option<Event>) {
        let shared = Arc::new(Shared::default());
        let Some(options) = options else {
            let r = Self {
                configured: false,
                queue: None,
                thread: None,
                shared,
                pending_parameters: None,
            };
            return (r, None);
        };
        let mut writer = Writer {
            options,
            parameters,
            log: None,
            retry_at_ns: now_ns,
            shared: shared.clone(),
            finished: Vec::new(),
        };
        let event = writer.try_start(now_ns);
        let (queue, rx) = mpsc::sync_channel(capacity.max(1));
        let thread = std::thread::Builder::new()
            .name("run-log".to_string())
            .spawn(move || writer.run(rx));
        let mut r = Self {
            configured: true,
            queue: None,
            thread: None,
            shared,
            pending_parameters: None,
        };
        match thread {
            Ok(handle) => {
                r.queue = Some(queue);
                r.thread = Some(handle);
                (r, event)
            }
            Err(e) => {
                let cause = format!("cannot start the run-log thread: {e}");
                r.shared.status().error = Some(cause.clone());
                r.shared.status().logging = false;
                (r, Some(Event::Failed(cause)))
            }
        }
    }

    /// Whether messages are being recorded now.
    pub fn is_logging(&self) -> bool {
        self.shared.status().logging
    }

    /// Messages that could not be recorded since the start.
    pub fn lost(&self) -> u64 {
        self.shared.lost.load(Ordering::Relaxed)
    }

    /// Messages recorded since the start.
    pub fn recorded(&self) -> u64 {
        self.shared.status().recorded
    }

    /// The current fault, if logging is down.
    pub fn error(&self) -> Option<String> {
        self.shared.status().error.clone()
    }

    /// Waits, at most `timeout`, until the writer thread has handled everything queued so far;
    /// false on time-out. For tests and shutdown paths: the event loop never waits.
    pub fn wait_idle(&self, timeout: std::time::Duration) -> bool {
        let (done, wait) = mpsc::sync_channel(1);
        let Some(q) = &self.queue else {
            return true;
        };
        if q.send(Command::Sync(done)).is_err() {
            return false;
        }
        wait.recv_timeout(timeout).is_ok()
    }

    /// The oldest event of the writer thread not reported yet (also returned by
    /// [`Recorder::record`], [`Recorder::tick`] and [`Recorder::set_parameters`]).
    pub fn poll_event(&mut self) -> Option<Event> {
        self.next_event()
    }

    /// The oldest event of the writer thread not reported yet.
    fn next_event(&self) -> Option<Event> {
        let mut events = self.shared.events.lock().unwrap_or_else(|p| p.into_inner());
        (!events.is_empty()).then(|| events.remove(0))
    }

    /// Offers a command to the queue; false if it is full or the thread is gone.
    fn offer(&self, command: Command) -> Result<(), Command> {
        match &self.queue {
            Some(q) => q.try_send(command).map_err(|e| match e {
                TrySendError::Full(c) | TrySendError::Disconnected(c) => c,
            }),
            None => Err(command),
        }
    }

    /// Records one message: `f` encodes it (with the same calls as on a [`RunLog`]) and it is
    /// queued for the writer thread. A full queue or an encoding failure drops the message,
    /// counted as lost. Returns the next event to report, if any.
    pub fn record(
        &mut self,
        _now_ns: u64,
        what: &str,
        f: impl FnOnce(&mut Entry) -> Result<(), BagError>,
    ) -> Option<Event> {
        // No run log configured: nothing to record, nothing lost.
        if !self.configured {
            return None;
        }
        let mut entry = Entry::default();
        match f(&mut entry) {
            Ok(()) => {
                if let Some(encoded) = entry.encoded {
                    if self.offer(Command::Message(encoded)).is_err() {
                        self.shared.lost.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            Err(e) => {
                self.shared.lost.fetch_add(1, Ordering::Relaxed);
                self.shared
                    .push_event(Some(Event::Failed(format!("cannot {what}: {e}"))));
            }
        }
        self.next_event()
    }

    /// Records the parameters now in force (also the first record of any later file). A full
    /// queue keeps them for the next call or tick: parameters are never dropped.
    pub fn set_parameters(
        &mut self,
        parameters: Vec<(String, String)>,
        now_ns: u64,
    ) -> Option<Event> {
        if self.configured {
            self.pending_parameters = Some((parameters, now_ns));
            self.send_pending_parameters();
        }
        self.next_event()
    }

    fn send_pending_parameters(&mut self) {
        if let Some((p, t)) = self.pending_parameters.take() {
            if let Err(Command::Parameters(p, t)) = self.offer(Command::Parameters(p, t)) {
                self.pending_parameters = Some((p, t));
            }
        }
    }

    /// From a timer: lets the writer thread write the open chunk when due, or retry a downed
    /// log when due. Returns the next event to report, if any.
    pub fn tick(&mut self, now_ns: u64) -> Option<Event> {
        if self.configured {
            self.send_pending_parameters();
            // A full queue means the thread has work anyway: the tick can go.
            let _ = self.offer(Command::Tick(now_ns));
        }
        self.next_event()
    }

    /// The run log's /diagnostics entry: ERROR with the cause while logging is down.
    pub fn status(&self) -> DiagnosticStatus {
        let status = self.shared.status();
        let (level, message) = match (self.configured, &status.error) {
            (false, _) => (
                DiagnosticStatus::OK,
                "no run log (node.log_directory empty)".to_string(),
            ),
            (true, Some(cause)) => (DiagnosticStatus::ERROR, format!("not logging: {cause}")),
            (true, None) => (DiagnosticStatus::OK, "logging".to_string()),
        };
        let kv = |key: &str, value: String| KeyValue {
            key: key.to_string(),
            value,
        };
        DiagnosticStatus {
            level,
            name: STATUS_NAME.to_string(),
            message,
            hardware_id: String::new(),
            values: vec![
                kv("recorded_messages", status.recorded.to_string()),
                kv("lost_messages", self.lost().to_string()),
                kv(
                    "file",
                    status
                        .file
                        .as_ref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default(),
                ),
                kv("removed_by_retention", status.removed.to_string()),
            ],
        }
    }

    /// Writes what is queued, finishes the open file and the run's `metadata.yaml`, and ends
    /// the thread; returns every file the recorder finished, in order. Blocks until the
    /// queue is written: call it at shutdown.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, BagError> {
        self.stop()
    }

    fn stop(&mut self) -> Result<Vec<PathBuf>, BagError> {
        if let Some(q) = self.queue.take() {
            if let Some((p, t)) = self.pending_parameters.take() {
                let _ = q.send(Command::Parameters(p, t));
            }
            // A blocking send: the thread takes it once it has written the queue.
            let _ = q.send(Command::Finish);
        }
        match self.thread.take() {
            Some(handle) => handle.join().unwrap_or_else(|_| {
                Err(BagError::InvalidOption(
                    "the run-log thread panicked".to_string(),
                ))
            }),
            None => Ok(Vec::new()),
        }
    }

    /// Tests: stalls the writer thread (as a disk that stopped answering) until the returned
    /// sender is dropped.
    #[cfg(test)]
    fn stall(&self) -> SyncSender<()> {
        let (tx, rx) = mpsc::sync_channel(0);
        let (stalled_tx, stalled_rx) = mpsc::sync_channel(1);
        if let Some(q) = &self.queue {
            q.send(Command::Stall(stalled_tx, rx)).ok();
            // Once the thread holds, the queue is empty.
            stalled_rx.recv().ok();
        }
        tx
    }
}

impl Drop for Recorder {
    /// Without [`Recorder::finish`] the thread still finishes the run, without reporting.
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// The writer thread's side: the run log and its fault state.
struct Writer {
    options: RunLogOptions,
    parameters: Vec<(String, String)>,
    log: Option<RunLog>,
    /// When to try again (ns since the Unix epoch).
    retry_at_ns: u64,
    shared: Arc<Shared>,
    /// Files finished so far (by faults and at the end), in order.
    finished: Vec<PathBuf>,
}

impl Writer {
    /// Finishes `log`. If that fails, the messages of its open chunk were never written: they
    /// move from recorded to lost.
    fn close(&mut self, log: RunLog) -> Result<(), BagError> {
        let unflushed = log.messages() - log.flushed_messages();
        match log.finish() {
            Ok(files) => {
                self.finished.extend(files);
                Ok(())
            }
            Err(e) => {
                self.shared.lost.fetch_add(unflushed, Ordering::Relaxed);
                let mut status = self.shared.status();
                status.recorded = status.recorded.saturating_sub(unflushed);
                Err(e)
            }
        }
    }

    fn run(mut self, rx: Receiver<Command>) -> Result<Vec<PathBuf>, BagError> {
        loop {
            let command = match rx.recv() {
                Ok(c) => c,
                // The recorder is gone without a Finish: finish anyway.
                Err(_) => Command::Finish,
            };
            match command {
                Command::Message(m) => self.write(m),
                Command::Parameters(p, now_ns) => self.set_parameters(p, now_ns),
                Command::Tick(now_ns) => self.tick(now_ns),
                Command::Sync(done) => {
                    let _ = done.send(());
                }
                #[cfg(test)]
                Command::Stall(stalled, until) => {
                    let _ = stalled.send(());
                    let _ = until.recv();
                }
                Command::Finish => {
                    // Anything still queued behind the finish is written first.
                    loop {
                        match rx.try_recv() {
                            Ok(Command::Message(m)) => self.write(m),
                            Ok(Command::Parameters(p, t)) => self.set_parameters(p, t),
                            Ok(_) => {}
                            Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
                        }
                    }
                    let result = match self.log.take() {
                        Some(log) => self.close(log),
                        None => Ok(()),
                    };
                    let mut status = self.shared.status();
                    status.logging = false;
                    status.file = None;
                    drop(status);
                    return result.map(|()| std::mem::take(&mut self.finished));
                }
            }
        }
    }

    fn try_start(&mut self, now_ns: u64) -> Option<Event> {
        match RunLog::create(&self.options, &self.parameters, now_ns) {
            Ok(log) => {
                let path = log.current_path().map(PathBuf::from).unwrap_or_default();
                let mut status = self.shared.status();
                status.error = None;
                status.logging = true;
                status.file = Some(path.clone());
                status.removed += log.removed().len() as u64;
                drop(status);
                self.log = Some(log);
                Some(Event::Resumed(path))
            }
            Err(e) => self.fail(format!("cannot start a run log: {e}"), now_ns),
        }
    }

    /// Logging is down: remember why and when to retry. Reported once per fault. The
    /// messages of a chunk that could not be written move from recorded to lost.
    fn fail(&mut self, cause: String, now_ns: u64) -> Option<Event> {
        self.retry_at_ns = now_ns.saturating_add(RETRY_INTERVAL_NS);
        if let Some(log) = self.log.take() {
            // Close what can be closed; the file keeps its whole chunks whatever happens.
            let _ = self.close(log);
        }
        let mut status = self.shared.status();
        status.logging = false;
        status.file = None;
        let first = status.error.is_none();
        status.error = Some(cause.clone());
        first.then_some(Event::Failed(cause))
    }

    fn write(&mut self, m: Encoded) {
        let Some(log) = self.log.as_mut() else {
            self.shared.lost.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let topics = &self.options.topics;
        let topic = match m.topic {
            Topic::SpeedBump => &topics.speed_bump,
            Topic::SpeedAdvisory => &topics.speed_advisory,
            Topic::Trace => &topics.trace,
            Topic::Diagnostics => &topics.diagnostics,
        }
        .clone();
        let removed_before = log.removed().len();
        let messages_before = log.messages();
        match log.write_cdr(&topic, &m.cdr, m.log_time_ns) {
            Ok(()) => {
                let removed = (log.removed().len() - removed_before) as u64;
                let file = log.current_path().map(PathBuf::from);
                let mut status = self.shared.status();
                status.recorded += 1;
                status.removed += removed;
                status.file = file;
            }
            Err(e) => {
                if log.messages() > messages_before {
                    // In the open chunk, which failed: `fail` counts it lost with the chunk.
                    self.shared.status().recorded += 1;
                } else {
                    self.shared.lost.fetch_add(1, Ordering::Relaxed);
                }
                let event = self.fail(
                    format!("cannot record a message on {topic}: {e}"),
                    m.log_time_ns,
                );
                self.shared.push_event(event);
            }
        }
    }

    fn set_parameters(&mut self, parameters: Vec<(String, String)>, now_ns: u64) {
        self.parameters = parameters;
        let Some(log) = self.log.as_mut() else {
            return;
        };
        if let Err(e) = log.set_parameters(&self.parameters) {
            let event = self.fail(format!("cannot record the parameters: {e}"), now_ns);
            self.shared.push_event(event);
        }
    }

    fn tick(&mut self, now_ns: u64) {
        match self.log.as_mut() {
            Some(log) => {
                if let Err(e) = log.flush_if_due(now_ns) {
                    let event = self.fail(format!("cannot flush: {e}"), now_ns);
                    self.shared.push_event(event);
                }
            }
            None if now_ns >= self.retry_at_ns => {
                // Only a success is news: the fault was reported when it happened.
                let event = self
                    .try_start(now_ns)
                    .filter(|e| matches!(e, Event::Resumed(_)));
                self.shared.push_event(event);
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::{read_bag, RunLogOptions};
    use crate::msgs::SpeedBump;

    const T0: u64 = 1_700_000_000_000_000_000;

    fn options(dir: &std::path::Path) -> RunLogOptions {
        RunLogOptions {
            dir: dir.to_path_buf(),
            ..RunLogOptions::default()
        }
    }

    #[test]
    fn the_log_records_use_sim_time_and_a_replay_takes_it_as_known() {
        let tmp = tempfile::tempdir().unwrap();
        let config = Config::default();
        let parameters = recorded_parameters(&config, true);
        let (r, _) = Recorder::new(Some(options(tmp.path())), parameters, T0);
        let files = r.finish().unwrap();
        let contents = read_bag(files[0].parent().unwrap()).unwrap();
        let recorded = contents.parameters().unwrap();
        assert_eq!(recorded.get(USE_SIM_TIME).map(String::as_str), Some("true"));
        assert_eq!(recorded.len(), config.to_params().len() + 1);
        let (replayed, unknown) = crate::replay::recorded_config(&contents, &config).unwrap();
        assert!(unknown.is_empty(), "{unknown:?}");
        assert_eq!(replayed, config);
    }

    #[test]
    fn a_full_queue_drops_and_counts_never_blocks() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut r, event) = Recorder::with_capacity(Some(options(tmp.path())), vec![], T0, 4);
        assert!(matches!(event, Some(Event::Resumed(_))), "{event:?}");
        let release = r.stall();
        let started = std::time::Instant::now();
        for i in 0..10u32 {
            let bump = SpeedBump {
                id: i,
                ..SpeedBump::default()
            };
            r.record(T0 + u64::from(i), "record a SpeedBump", |l| {
                l.write_bump(&bump, T0 + u64::from(i))
            });
        }
        // The event loop side never waits for the stalled writer.
        assert!(started.elapsed() < std::time::Duration::from_secs(1));
        assert_eq!(r.lost(), 6, "4 queued, 6 dropped");
        drop(release);
        let files = r.finish().unwrap();
        let bumps = read_bag(files[0].parent().unwrap())
            .unwrap()
            .speed_bumps()
            .unwrap();
        let ids: Vec<u32> = bumps.iter().map(|(_, b)| b.id).collect();
        assert_eq!(ids, vec![0, 1, 2, 3], "the first four, in order");
    }

    #[test]
    fn counts_and_status_follow_the_writer_thread() {
        let tmp = tempfile::tempdir().unwrap();
        let (mut r, _) = Recorder::new(Some(options(tmp.path())), vec![], T0);
        for i in 0..25u32 {
            let bump = SpeedBump {
                id: i,
                ..SpeedBump::default()
            };
            r.record(T0, "record", |l| l.write_bump(&bump, T0 + u64::from(i)));
        }
        r.tick(T0 + 5_000_000_000);
        // Bounded wait for the thread to take the queue.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while r.recorded() < 25 && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert_eq!(r.recorded(), 25);
        let status = r.status();
        assert_eq!(status.level, DiagnosticStatus::OK);
        assert!(status
            .values
            .iter()
            .any(|kv| kv.key == "recorded_messages" && kv.value == "25"));
        assert!(r.is_logging());
        let files = r.finish().unwrap();
        assert_eq!(files.len(), 1);
        assert!(files[0]
            .parent()
            .unwrap()
            .join(crate::bag::METADATA_FILE)
            .is_file());
    }

    #[test]
    fn an_unwritable_directory_is_reported_and_its_messages_lost() {
        let tmp = tempfile::tempdir().unwrap();
        let blocker = tmp.path().join("a_file");
        std::fs::write(&blocker, b"not a directory").unwrap();
        let (mut r, event) = Recorder::new(Some(options(&blocker)), vec![], T0);
        assert!(matches!(event, Some(Event::Failed(_))), "{event:?}");
        for _ in 0..3 {
            r.record(T0, "record", |l| l.write_bump(&SpeedBump::default(), T0));
        }
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while r.lost() < 3 && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert_eq!(r.lost(), 3);
        assert_eq!(r.recorded(), 0);
        assert_eq!(r.status().level, DiagnosticStatus::ERROR);
        assert!(!r.is_logging());
    }

    #[test]
    fn no_directory_means_no_log_and_nothing_lost() {
        let (mut r, event) = Recorder::new(None, vec![], T0);
        assert_eq!(event, None);
        assert_eq!(
            r.record(T0, "record", |l| l.write_bump(&SpeedBump::default(), T0)),
            None
        );
        assert_eq!(r.lost(), 0);
        assert!(r.finish().unwrap().is_empty());
    }

    #[test]
    fn log_directory_resolution_follows_ros_home_then_home() {
        let d = crate::params::DEFAULT_LOG_DIRECTORY;
        let p = |s: &str| Some(PathBuf::from(s));
        assert_eq!(
            resolve_log_directory(d, Some("/r"), Some("/h")),
            Ok(p("/r/speed_advisor"))
        );
        assert_eq!(
            resolve_log_directory(d, None, Some("/h")),
            Ok(p("/h/.ros/speed_advisor"))
        );
        assert_eq!(
            resolve_log_directory(d, Some(""), Some("/h")),
            Ok(p("/h/.ros/speed_advisor"))
        );
        assert_eq!(
            resolve_log_directory("${ROS_HOME}/x", Some("/r"), None),
            Ok(p("/r/x"))
        );
        assert_eq!(
            resolve_log_directory("~/logs", None, Some("/h")),
            Ok(p("/h/logs"))
        );
        assert_eq!(
            resolve_log_directory("/abs/logs", None, None),
            Ok(p("/abs/logs"))
        );
        // Not a prefix of a longer name.
        assert_eq!(
            resolve_log_directory("$ROS_HOMEX/a", Some("/r"), None),
            Ok(p("$ROS_HOMEX/a"))
        );
        assert_eq!(resolve_log_directory("", Some("/r"), Some("/h")), Ok(None));
        let err = resolve_log_directory(d, None, None).unwrap_err();
        assert!(err.contains("HOME"), "{err}");
    }
}
