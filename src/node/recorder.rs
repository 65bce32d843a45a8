//! The node's run log, kept alive through faults: a log directory that cannot be created or
//! written (read-only, missing parent, a file in its place, disk full) never stops the
//! advice. The fault is reported (an [`Event`] for rosout, and the ERROR level of
//! [`Recorder::status`] on /diagnostics) and a new run-log file is tried every
//! [`RETRY_INTERVAL_NS`] until one can be written: logging resumes by itself.

use super::diagnostics::{DiagnosticStatus, KeyValue};
use crate::bag::{BagError, RunLog, RunLogOptions};
use std::path::PathBuf;

/// Time between two attempts to start a new run-log file after a fault (ns).
pub const RETRY_INTERVAL_NS: u64 = 2_000_000_000;

/// Name of the run log's entry in the /diagnostics array.
pub const STATUS_NAME: &str = "speed_advisor: run log";

/// Something the node should say on rosout.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Logging stopped: the cause.
    Failed(String),
    /// Logging (re)started in this file.
    Resumed(PathBuf),
}

/// The run log with its fault state.
pub struct Recorder {
    /// None: no run log configured (empty `node.log_directory`).
    options: Option<RunLogOptions>,
    parameters: Vec<(String, String)>,
    log: Option<RunLog>,
    /// The last fault, while logging is down.
    error: Option<String>,
    /// When to try again (ns since the Unix epoch).
    retry_at_ns: u64,
    /// Messages that could not be recorded.
    lost: u64,
    /// Messages recorded (all files of all attempts).
    recorded: u64,
    /// Files finished after a fault (their messages are counted in `recorded`).
    finished: Vec<PathBuf>,
}

impl Recorder {
    /// Starts the run log in `options.dir` (None: no logging). A failure is no error here: it
    /// is returned as the event to report, and retried later.
    pub fn new(
        options: Option<RunLogOptions>,
        parameters: Vec<(String, String)>,
        now_ns: u64,
    ) -> (Self, Option<Event>) {
        let mut r = Self {
            options,
            parameters,
            log: None,
            error: None,
            retry_at_ns: now_ns,
            lost: 0,
            recorded: 0,
            finished: Vec::new(),
        };
        let event = r.try_start(now_ns);
        (r, event)
    }

    /// Whether messages are being recorded now.
    pub fn is_logging(&self) -> bool {
        self.log.is_some()
    }

    /// Messages that could not be recorded since the start.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// The current fault, if logging is down.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn try_start(&mut self, now_ns: u64) -> Option<Event> {
        let options = self.options.as_ref()?;
        match RunLog::create(options, &self.parameters, now_ns) {
            Ok(log) => {
                let path = log.current_path().map(PathBuf::from).unwrap_or_default();
                self.log = Some(log);
                self.error = None;
                Some(Event::Resumed(path))
            }
            Err(e) => self.fail(format!("cannot start a run log: {e}"), now_ns),
        }
    }

    /// Logging is down: remember why and when to retry. Reported once per fault.
    fn fail(&mut self, cause: String, now_ns: u64) -> Option<Event> {
        self.retry_at_ns = now_ns.saturating_add(RETRY_INTERVAL_NS);
        if let Some(log) = self.log.take() {
            // Close what can be closed; the file keeps its whole chunks whatever happens.
            self.recorded += log.messages();
            if let Ok(files) = log.finish() {
                self.finished.extend(files);
            }
        }
        let first = self.error.is_none();
        self.error = Some(cause.clone());
        first.then_some(Event::Failed(cause))
    }

    /// Records one message with `f`; a failure drops the message (counted) and takes logging
    /// down until the next retry.
    pub fn record(
        &mut self,
        now_ns: u64,
        what: &str,
        f: impl FnOnce(&mut RunLog) -> Result<(), BagError>,
    ) -> Option<Event> {
        // No run log configured: nothing to record, nothing lost.
        self.options.as_ref()?;
        let Some(log) = self.log.as_mut() else {
            self.lost += 1;
            return None;
        };
        match f(log) {
            Ok(()) => None,
            Err(e) => {
                self.lost += 1;
                self.fail(format!("cannot {what}: {e}"), now_ns)
            }
        }
    }

    /// Records the parameters now in force (also the first record of any later file).
    pub fn set_parameters(
        &mut self,
        parameters: Vec<(String, String)>,
        now_ns: u64,
    ) -> Option<Event> {
        self.parameters = parameters;
        let parameters = self.parameters.clone();
        let log = self.log.as_mut()?;
        match log.set_parameters(&parameters) {
            Ok(()) => None,
            Err(e) => self.fail(format!("cannot record the parameters: {e}"), now_ns),
        }
    }

    /// From a timer: writes the open chunk when due, or retries a downed log when due.
    pub fn tick(&mut self, now_ns: u64) -> Option<Event> {
        match self.log.as_mut() {
            Some(log) => match log.flush_if_due(now_ns) {
                Ok(_) => None,
                Err(e) => self.fail(format!("cannot flush: {e}"), now_ns),
            },
            None if self.options.is_some() && now_ns >= self.retry_at_ns => {
                let event = self.try_start(now_ns);
                // Only a success is news: the fault was reported when it happened.
                event.filter(|e| matches!(e, Event::Resumed(_)))
            }
            None => None,
        }
    }

    /// The run log's /diagnostics entry: ERROR with the cause while logging is down.
    pub fn status(&self) -> DiagnosticStatus {
        let (level, message) = match (&self.options, &self.error) {
            (None, _) => (
                DiagnosticStatus::OK,
                "no run log (node.log_directory empty)".to_string(),
            ),
            (Some(_), Some(cause)) => (DiagnosticStatus::ERROR, format!("not logging: {cause}")),
            (Some(_), None) => (DiagnosticStatus::OK, "logging".to_string()),
        };
        let recorded = self.recorded + self.log.as_ref().map_or(0, RunLog::messages);
        let file = self
            .log
            .as_ref()
            .and_then(|l| l.current_path())
            .map(|p| p.display().to_string())
            .unwrap_or_default();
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
                kv("recorded_messages", recorded.to_string()),
                kv("lost_messages", self.lost.to_string()),
                kv("file", file),
            ],
        }
    }

    /// Finishes the open file; returns every file this recorder finished, in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, BagError> {
        if let Some(log) = self.log.take() {
            self.finished.extend(log.finish()?);
        }
        Ok(self.finished)
    }
}
