//! Replay of a recorded run: the [`Advisor`] driven over the SpeedBump messages of a run log,
//! in recorded order, on a simulated clock taken from the recorded log times; and the check
//! of the replayed advisories against the recorded ones.
//!
//! Pure: no DDS, no wall clock, no threads of its own. The same messages and the same
//! settings always give the same advisories (the optimiser is seeded, see
//! [`crate::optimiser`]).
//!
//! # The simulated clock
//!
//! Time 0 is the log time of the first SpeedBump; a detection happens at its log time. The
//! worker is simulated: one job at a time, each taking [`ReplayOptions::job_time_s`] of
//! simulated time (0 by default: an infinitely fast worker, so every detection's work is done
//! before the next detection). Detections due at or before a moment are taken before the work
//! of that moment; first-advice deadlines ([`Advisor::overdue`]) and track expiry are checked
//! at every event. After the last detection the work goes on until nothing is left.
//!
//! # The check ([`check`])
//!
//! The live node's timing (compute times, the generation at which an advice went out, which
//! detections arrived while a job ran, FALLBACKs for missed deadlines) cannot be reproduced by
//! a simulated clock. What must agree, per bump id:
//! - the REJECTED advisories: the same number, with the same reasons;
//! - if either side has optimised advice (OPTIMAL or PROVISIONAL), both have, and the final
//!   one's objective F agrees within a relative tolerance (default 2 %); the speed and
//!   dampings of both are inside the bounds (speed capped at the road limit); and when the two
//!   F agree closely (relative difference ≤ [`SAME_OPTIMUM`]: the same optimum), wheel_lift
//!   is equal; and when they agree to [`SAME_POINT`] (the same run: the advisor is
//!   deterministic, ties broken by bump id), the advised speed and dampings are equal too
//!   (relative difference ≤ [`SAME_POINT`]).
//!
//! FALLBACK advisories and the status of the final advice (OPTIMAL, or PROVISIONAL when the
//! live node's wall-time budget ran out) are not compared.

use crate::advisor::{Advisor, AdvisorSettings, SettingsError};
use crate::bag::{BagError, LogContents};
use crate::msgs::{OptimiserTrace, SpeedAdvisory, SpeedBump, Time};
use crate::optimiser::Bounds;
use crate::params::{Config, ParamError, ParamSet, ParamValue};
use crate::units::mps_to_kmh;
use serde::Serialize;
use std::collections::BTreeMap;
use thiserror::Error;

/// Relative difference of F under which two advisories are taken for the same optimum, and
/// their `wheel_lift` must be equal (-).
pub const SAME_OPTIMUM: f64 = 1e-6;

/// Relative difference of F under which two advisories are taken for the same run, and their
/// advised points must agree to the same relative difference (-).
pub const SAME_POINT: f64 = 1e-9;

/// Default relative tolerance on the final objective F in [`check`] (-, 2 %).
pub const DEFAULT_TOLERANCE: f64 = 0.02;

/// Most jobs one replay may run: a guard against a configuration that never finishes.
const MAX_JOBS: usize = 1_000_000;

/// Why a run cannot be replayed.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// The run log cannot be read or decoded.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A recorded or given parameter is invalid.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The parameters cannot drive the advisor.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The replay options make no sense.
    #[error("invalid replay option: {0}")]
    Option(String),
    /// The work did not end.
    #[error("the replay ran {0} jobs without finishing (optimiser.generations too high?)")]
    Runaway(usize),
}

/// How the replay simulates the worker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayOptions {
    /// Simulated time each job (one optimiser start, re-target or generation) takes (s, ≥ 0).
    pub job_time_s: f64,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self { job_time_s: 0.0 }
    }
}

/// One advisory of a replay (or of a recording, see [`recorded`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TimedAdvisory {
    /// When it was issued (ns since the Unix epoch, on the recorded clock).
    pub log_time_ns: u64,
    /// When it was issued (s since the first SpeedBump).
    pub time_s: f64,
    /// The bump's last detection before it (`None` if there was none).
    pub detection: Option<Detection>,
    /// The advisory.
    pub advisory: SpeedAdvisory,
}

/// What a bump's last detection said, as the replay table shows it beside the advice.
#[derive(Clone, Copy, Debug)]
pub struct Detection {
    /// Shape code (`SpeedBump::SHAPE_*`).
    pub shape: u8,
    /// Estimated bump height h (m).
    pub height_m: f64,
    /// Estimated bump width w (m).
    pub width_m: f64,
    /// Vehicle speed at the detection (m/s).
    pub ego_speed_mps: f64,
}

/// Equal when every figure has the same bits: a rejected detection's NaN equals itself, so
/// that a replay compares equal to its repetition.
impl PartialEq for Detection {
    fn eq(&self, other: &Self) -> bool {
        self.shape == other.shape
            && self.height_m.to_bits() == other.height_m.to_bits()
            && self.width_m.to_bits() == other.width_m.to_bits()
            && self.ego_speed_mps.to_bits() == other.ego_speed_mps.to_bits()
    }
}

impl Detection {
    /// The figures of one SpeedBump.
    pub fn of(bump: &SpeedBump) -> Self {
        Self {
            shape: bump.shape,
            height_m: bump.height,
            width_m: bump.width,
            ego_speed_mps: bump.ego_speed,
        }
    }
}

/// What a replay produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Replay {
    /// Log time of the first SpeedBump: time 0 (ns since the Unix epoch).
    pub start_ns: u64,
    /// Detections replayed.
    pub detections: usize,
    /// The advisories, in issue order.
    pub advisories: Vec<TimedAdvisory>,
    /// The optimiser traces (one per generation), with their log times (ns), in order.
    pub traces: Vec<(u64, OptimiserTrace)>,
}

/// The configuration a run log was recorded with: `base` with every parameter recorded in
/// the file's last `speed_advisor.parameters` metadata record. Names this build does not
/// know are skipped and returned (a log of another version); a known name with a bad value is
/// an error naming it. `simulation.kernel` is `base`'s: it belongs to the machine that
/// replays (the recording's may not run here), and it changes no result.
pub fn recorded_config(
    contents: &LogContents,
    base: &Config,
) -> Result<(Config, Vec<String>), ReplayError> {
    let mut set = ParamSet::default();
    let mut unknown = Vec::new();
    if let Some(recorded) = contents.parameters() {
        for (name, text) in recorded {
            // The kernel is chosen per machine; use_sim_time names the clock that stamped
            // the log, and a replay runs on its own simulated clock.
            if name == "simulation.kernel" || name == crate::params::USE_SIM_TIME {
                continue;
            }
            if base.get(name).is_none() {
                unknown.push(name.clone());
                continue;
            }
            let value = ParamValue::parse(text)?;
            set.values.insert(name.clone(), value);
        }
    }
    let mut config = base.clone();
    config.apply(&set)?;
    Ok((config, unknown))
}

fn secs_to_ns(seconds: f64) -> u64 {
    (seconds * 1e9).round().clamp(0.0, u64::MAX as f64) as u64
}

/// The simulation's state: the advisor, the clock and what it issued.
struct Sim<'a> {
    bumps: &'a [(u64, SpeedBump)],
    /// Index of the next detection.
    next: usize,
    start_ns: u64,
    advisor: Advisor,
    detections: BTreeMap<u32, Detection>,
    out: Vec<TimedAdvisory>,
    traces: Vec<(u64, OptimiserTrace)>,
}

impl Sim<'_> {
    fn seconds(&self, ns: u64) -> f64 {
        ns.saturating_sub(self.start_ns) as f64 * 1e-9
    }

    fn emit(&mut self, advisories: Vec<SpeedAdvisory>, now_ns: u64) {
        for mut advisory in advisories {
            advisory.header.stamp = Time::from_unix_ns(now_ns);
            self.out.push(TimedAdvisory {
                log_time_ns: now_ns,
                time_s: self.seconds(now_ns),
                detection: self.detections.get(&advisory.bump_id).copied(),
                advisory,
            });
        }
    }

    /// Log time of the next detection, if any.
    fn next_detection_ns(&self) -> Option<u64> {
        self.bumps.get(self.next).map(|(t, _)| *t)
    }

    /// When the next first-advice deadline falls (ns), if any.
    fn next_deadline_ns(&self) -> Option<u64> {
        // 1 µs late, so that `overdue` at that time surely sees the budget passed.
        self.advisor
            .next_deadline_s()
            .map(|s| self.start_ns.saturating_add(secs_to_ns(s) + 1_000))
    }

    /// Takes the next detection at `now_ns` (its log time, or later if the clock has passed
    /// it).
    fn detect(&mut self, now_ns: u64) {
        let (_, bump) = &self.bumps[self.next];
        self.next += 1;
        self.detections.insert(bump.id, Detection::of(bump));
        let now_s = self.seconds(now_ns);
        // The live node reads the stamp against its ROS time, the system clock that gave the
        // log times (a log recorded under use_sim_time was stamped on the simulated clock:
        // its detections count from their arrival here).
        let ros_now = Time::from_unix_ns(now_ns);
        if let Some(rejected) = self.advisor.on_detection(bump, now_s, ros_now) {
            self.emit(vec![rejected], now_ns);
        }
    }

    /// Deadlines and expiry at `now_ns`.
    fn timers(&mut self, now_ns: u64) {
        let now_s = self.seconds(now_ns);
        self.advisor.expire(now_s);
        // In bump-id order (the advisor's own).
        let due = self.advisor.overdue(now_s);
        self.emit(due, now_ns);
    }

    /// Every detection and deadline after `from_ns` and before `until_ns`, in time order
    /// (detections first at a tie).
    fn events_until(&mut self, from_ns: u64, until_ns: u64) {
        loop {
            let detection = self.next_detection_ns().filter(|t| *t < until_ns);
            let deadline = self
                .next_deadline_ns()
                .filter(|t| *t > from_ns && *t < until_ns);
            match (detection, deadline) {
                (Some(d), Some(l)) if l < d => self.timers(l),
                (Some(d), _) => {
                    let at = d.max(from_ns);
                    self.detect(at);
                }
                (None, Some(l)) => self.timers(l),
                (None, None) => break,
            }
        }
    }
}

/// Replays `bumps` (log time in ns, message), in the given order, through a fresh advisor
/// with `settings`. Advisories are stamped with their simulated issue time.
pub fn replay(
    bumps: &[(u64, SpeedBump)],
    settings: AdvisorSettings,
    options: ReplayOptions,
) -> Result<Replay, ReplayError> {
    if !(options.job_time_s.is_finite() && options.job_time_s >= 0.0) {
        return Err(ReplayError::Option(format!(
            "job time must be a finite number >= 0 s, got {}",
            options.job_time_s
        )));
    }
    let job_ns = secs_to_ns(options.job_time_s);
    let start_ns = bumps.first().map_or(0, |(t, _)| *t);
    let mut sim = Sim {
        bumps,
        next: 0,
        start_ns,
        advisor: Advisor::new(settings),
        detections: BTreeMap::new(),
        out: Vec::new(),
        traces: Vec::new(),
    };
    let mut clock_ns = start_ns;
    let mut jobs = 0usize;
    loop {
        // Detections due now (recorded order; a log time before the clock counts as now).
        while sim.next_detection_ns().is_some_and(|t| t <= clock_ns) {
            sim.detect(clock_ns);
        }
        sim.timers(clock_ns);
        if sim.advisor.has_work() {
            let now_s = sim.seconds(clock_ns);
            if let Some(job) = sim.advisor.next_job(now_s) {
                jobs += 1;
                if jobs > MAX_JOBS {
                    return Err(ReplayError::Runaway(jobs));
                }
                let result = job.run();
                // What happens while the job runs reaches the advisor before its result.
                let done_ns = clock_ns.saturating_add(job_ns);
                sim.events_until(clock_ns, done_ns);
                clock_ns = done_ns;
                let done_s = sim.seconds(clock_ns);
                let advisories = sim.advisor.complete(result, done_s, options.job_time_s);
                sim.emit(advisories, clock_ns);
                for mut trace in sim.advisor.take_traces() {
                    trace.header.stamp = Time::from_unix_ns(clock_ns);
                    sim.traces.push((clock_ns, trace));
                }
            }
            // Without a job, next_job marked a track finished: look again at this moment.
            continue;
        }
        // Idle: on to the next detection or deadline.
        let deadline = sim.next_deadline_ns().filter(|t| *t > clock_ns);
        clock_ns = match (sim.next_detection_ns(), deadline) {
            (None, None) => break,
            (Some(a), Some(b)) => a.min(b).max(clock_ns),
            (Some(a), None) | (None, Some(a)) => a.max(clock_ns),
        };
    }
    Ok(Replay {
        start_ns,
        detections: bumps.len(),
        advisories: sim.out,
        traces: sim.traces,
    })
}

/// The recorded advisories of a run log, timed as a replay's (time 0 = the first
/// SpeedBump's log time); the shape is that of the bump's last detection recorded before.
pub fn recorded(contents: &LogContents) -> Result<Vec<TimedAdvisory>, BagError> {
    let bumps = contents.speed_bumps()?;
    let start_ns = bumps.first().map_or(0, |(t, _)| *t);
    let mut detections: BTreeMap<u32, Detection> = BTreeMap::new();
    let mut bump_iter = bumps.iter().peekable();
    let mut out = Vec::new();
    for (t, advisory) in contents.advisories()? {
        while let Some((tb, b)) = bump_iter.peek() {
            if *tb > t {
                break;
            }
            detections.insert(b.id, Detection::of(b));
            bump_iter.next();
        }
        out.push(TimedAdvisory {
            log_time_ns: t,
            time_s: t.saturating_sub(start_ns) as f64 * 1e-9,
            detection: detections.get(&advisory.bump_id).copied(),
            advisory,
        });
    }
    Ok(out)
}

/// Writes a run log of a replay into `dir`, as the node would have recorded it: the
/// parameters of `config`, every SpeedBump of `bumps` and every replayed advisory, at their
/// (simulated) log times, detections first at equal times. Returns the files written.
/// Replaying such a file gives exactly its advisories again (see `tests/replay.rs`).
pub fn record(
    dir: &std::path::Path,
    config: &Config,
    bumps: &[(u64, SpeedBump)],
    replayed: &Replay,
) -> Result<Vec<std::path::PathBuf>, BagError> {
    let options = crate::bag::RunLogOptions {
        dir: dir.to_path_buf(),
        prefix: "speed_advisor_replay".to_string(),
        ..crate::bag::RunLogOptions::default()
    };
    let mut log = crate::bag::RunLog::create(
        &options,
        &crate::bag::parameters_of(config),
        replayed.start_ns,
    )?;
    let mut advisories = replayed.advisories.iter().peekable();
    let mut traces = replayed.traces.iter().peekable();
    let mut outputs_before = |log: &mut crate::bag::RunLog, t: u64| -> Result<(), BagError> {
        while let Some(a) = advisories.next_if(|a| a.log_time_ns < t) {
            while let Some((tt, trace)) = traces.next_if(|(tt, _)| *tt <= a.log_time_ns) {
                log.write_trace(trace, *tt)?;
            }
            log.write_advisory(&a.advisory, a.log_time_ns)?;
        }
        while let Some((tt, trace)) = traces.next_if(|(tt, _)| *tt < t) {
            log.write_trace(trace, *tt)?;
        }
        Ok(())
    };
    for (t, bump) in bumps {
        outputs_before(&mut log, *t)?;
        log.write_bump(bump, *t)?;
    }
    outputs_before(&mut log, u64::MAX)?;
    log.finish()
}

/// Measures every advisory's `time_s` from `origin_ns` (ns since the Unix epoch) instead of
/// the first SpeedBump: the replay table gives times in the bag, from its first message
/// ([`LogContents::start_ns`]), whatever topic that is.
pub fn measure_times_from(advisories: &mut [TimedAdvisory], origin_ns: u64) {
    for t in advisories {
        t.time_s = t.log_time_ns.saturating_sub(origin_ns) as f64 * 1e-9;
    }
}

/// One disagreement found by [`check`].
#[derive(Clone, Debug, PartialEq, Error)]
#[error("bump {bump_id}: {what}")]
pub struct Mismatch {
    /// The bump id.
    pub bump_id: u32,
    /// What differs.
    pub what: String,
}

/// Per bump id: REJECTED reasons (sorted), and the last optimised advisory.
#[derive(Default)]
struct Summary<'a> {
    rejected: Vec<&'a str>,
    last_optimised: Option<&'a SpeedAdvisory>,
}

fn summarise<'a>(
    advisories: impl Iterator<Item = &'a SpeedAdvisory>,
) -> BTreeMap<u32, Summary<'a>> {
    let mut map: BTreeMap<u32, Summary<'a>> = BTreeMap::new();
    for a in advisories {
        let s = map.entry(a.bump_id).or_default();
        match a.status {
            SpeedAdvisory::STATUS_REJECTED => s.rejected.push(&a.reason),
            SpeedAdvisory::STATUS_OPTIMAL | SpeedAdvisory::STATUS_PROVISIONAL => {
                s.last_optimised = Some(a)
            }
            _ => {}
        }
    }
    for s in map.values_mut() {
        s.rejected.sort_unstable();
    }
    map
}

fn outside_bounds(a: &SpeedAdvisory, bounds: &Bounds) -> Option<String> {
    let slack = 1e-9;
    let inside = |x: f64, r: crate::optimiser::Range| {
        x.is_finite() && x >= r.min - slack * r.min.abs() && x <= r.max + slack * r.max.abs()
    };
    let mut out = Vec::new();
    if !inside(a.speed, bounds.speed_mps) {
        out.push(format!(
            "speed {} m/s outside [{}, {}]",
            a.speed, bounds.speed_mps.min, bounds.speed_mps.max
        ));
    }
    if !inside(a.damping_front, bounds.damping_front_ns_per_m) {
        out.push(format!(
            "damping_front {} N s/m outside [{}, {}]",
            a.damping_front, bounds.damping_front_ns_per_m.min, bounds.damping_front_ns_per_m.max
        ));
    }
    if !inside(a.damping_rear, bounds.damping_rear_ns_per_m) {
        out.push(format!(
            "damping_rear {} N s/m outside [{}, {}]",
            a.damping_rear, bounds.damping_rear_ns_per_m.min, bounds.damping_rear_ns_per_m.max
        ));
    }
    (!out.is_empty()).then(|| out.join(", "))
}

/// Compares `replayed` with `recorded` advisories by the rule in the [module
/// documentation](self): `bounds` is the search box (speed already capped at the road limit,
/// as in [`AdvisorSettings::bounds`]), `tolerance` the relative tolerance on the final F (-).
/// Returns every mismatch, by bump id; empty when they agree.
pub fn check(
    recorded: &[SpeedAdvisory],
    replayed: &[SpeedAdvisory],
    bounds: &Bounds,
    tolerance: f64,
) -> Vec<Mismatch> {
    let rec = summarise(recorded.iter());
    let rep = summarise(replayed.iter());
    let empty = Summary::default();
    let mut ids: Vec<u32> = rec.keys().chain(rep.keys()).copied().collect();
    ids.sort_unstable();
    ids.dedup();
    let mut out = Vec::new();
    for id in ids {
        let mismatch = |what: String| Mismatch { bump_id: id, what };
        let a = rec.get(&id).unwrap_or(&empty);
        let b = rep.get(&id).unwrap_or(&empty);
        if a.rejected != b.rejected {
            out.push(mismatch(format!(
                "REJECTED advisories differ: recorded {:?}, replayed {:?}",
                a.rejected, b.rejected
            )));
        }
        match (a.last_optimised, b.last_optimised) {
            (None, None) => {}
            (Some(_), None) => out.push(mismatch(
                "recorded optimised advice, the replay gave none".to_string(),
            )),
            (None, Some(_)) => out.push(mismatch(
                "the replay gave optimised advice, the recording has none".to_string(),
            )),
            (Some(x), Some(y)) => {
                for (side, adv) in [("recorded", x), ("replayed", y)] {
                    if let Some(why) = outside_bounds(adv, bounds) {
                        out.push(mismatch(format!("{side} final advice: {why}")));
                    }
                }
                let scale = x.objective.abs().max(y.objective.abs()).max(1e-12);
                let rel = (x.objective - y.objective).abs() / scale;
                if rel.is_nan() || rel > tolerance {
                    out.push(mismatch(format!(
                        "final objective F differs by {:.3} % (recorded {:.6}, replayed {:.6}; tolerance {} %)",
                        rel * 100.0,
                        x.objective,
                        y.objective,
                        tolerance * 100.0
                    )));
                } else if rel <= SAME_OPTIMUM && x.wheel_lift != y.wheel_lift {
                    out.push(mismatch(format!(
                        "same optimum (F {:.6}) but wheel_lift recorded {}, replayed {}",
                        x.objective, x.wheel_lift, y.wheel_lift
                    )));
                }
                if rel <= SAME_POINT {
                    let differs = |p: f64, q: f64| {
                        let d = (p - q).abs();
                        d.is_nan() || d > SAME_POINT * p.abs().max(q.abs()).max(1e-12)
                    };
                    if differs(x.speed, y.speed)
                        || differs(x.damping_front, y.damping_front)
                        || differs(x.damping_rear, y.damping_rear)
                    {
                        out.push(mismatch(format!(
                            "same F ({:.9}) but the advised point differs: recorded ({} m/s, {} N s/m, {} N s/m), replayed ({} m/s, {} N s/m, {} N s/m)",
                            x.objective, x.speed, x.damping_front, x.damping_rear, y.speed, y.damping_front, y.damping_rear
                        )));
                    }
                }
            }
        }
    }
    out
}

/// Name of a shape code, as the table prints it.
pub fn shape_name(code: u8) -> String {
    match crate::advisor::shape_of(code) {
        Some(shape) => shape.to_string(),
        None => format!("code {code}"),
    }
}

/// Name of a status code.
pub fn status_name(code: u8) -> &'static str {
    match code {
        SpeedAdvisory::STATUS_OPTIMAL => "OPTIMAL",
        SpeedAdvisory::STATUS_PROVISIONAL => "PROVISIONAL",
        SpeedAdvisory::STATUS_FALLBACK => "FALLBACK",
        SpeedAdvisory::STATUS_REJECTED => "REJECTED",
        _ => "?",
    }
}

/// What the table's columns mean, printed below it.
pub const TABLE_LEGEND: &str = "\
legend: time_s: when the advice was issued, s since the bag's first message, on the replay's
  simulated clock: a detection is received at its log time and, with --job-time 0 (default),
  all its advice (PROVISIONAL, OPTIMAL) is issued at that time; with --job-time S each job
  (an optimiser start, re-target or generation) takes S, so advice is issued S per job
  later, after the jobs queued before it; h, w: the bump's last detected height and width;
  dist: front axle to the first bump, dead-reckoned; ego: speed at the last detection; v:
  advised speed, to reach at the first bump and hold over the field; c_f, c_r: dampers in
  rebound; decel: constant deceleration from ego to v within dist (inf: no distance left);
  obj: the objective minimised (J in comfort mode, F in paper mode); improv: 1 - the paper's
  F, against 40 km/h with 500/500 N s/m on the same road; lift: a tyre leaves the road;
  feas: every comfort and safety limit met; limited_by: what stops a faster crossing; -: not
  computed (FALLBACK, REJECTED).
";

/// The table's name of a detection's shape (`?` when no detection preceded the advisory).
fn detection_shape(d: Option<&Detection>) -> String {
    d.map_or_else(|| "?".to_string(), |d| shape_name(d.shape))
}

/// The advisories as a text table, one row per advisory, then [`TABLE_LEGEND`]: time (s
/// since the first SpeedBump), bump id, shape, status, the detection's h and w (m), distance
/// to the bump (m), ego speed and advised speed (m/s and km/h), front and rear damping
/// (N s/m), required deceleration (m/s²), objective, improvement (1 − F, %), wheel lift,
/// feasible, limited_by, and the reason where there is one. Figures not computed are `-`.
pub fn table(advisories: &[TimedAdvisory]) -> String {
    const HEAD: [&str; 20] = [
        "time_s",
        "bump",
        "shape",
        "status",
        "h",
        "w",
        "dist",
        "ego",
        "ego",
        "v",
        "v",
        "c_f",
        "c_r",
        "decel",
        "obj",
        "improv",
        "lift",
        "feas",
        "limited_by",
        "reason",
    ];
    const UNITS: [&str; 20] = [
        "", "", "", "", "m", "m", "m", "m/s", "km/h", "m/s", "km/h", "N s/m", "N s/m", "m/s2", "",
        "%", "", "", "", "",
    ];
    let line = |c: &[String]| {
        let row = format!(
            "{:>8}  {:>5}  {:<11}  {:<11}  {:>6}  {:>5}  {:>7}  {:>5}  {:>6}  {:>5}  {:>6}  {:>6}  {:>6}  {:>6}  {:>7}  {:>6}  {:<4}  {:<4}  {:<15}  {}",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12],
            c[13], c[14], c[15], c[16], c[17], c[18], c[19]
        );
        format!("{}\n", row.trim_end())
    };
    let strings = |c: [&str; 20]| c.map(str::to_string);
    let mut out = line(&strings(HEAD));
    out.push_str(&line(&strings(UNITS)));
    let dash = || "-".to_string();
    let yes_no = |b: bool| if b { "yes" } else { "no" }.to_string();
    for t in advisories {
        let a = &t.advisory;
        let d = t.detection.as_ref();
        let (h, w, ego, ego_kmh) = match d {
            Some(d) => (
                format!("{:.4}", d.height_m),
                format!("{:.3}", d.width_m),
                format!("{:.2}", d.ego_speed_mps),
                format!("{:.1}", mps_to_kmh(d.ego_speed_mps)),
            ),
            None => (dash(), dash(), dash(), dash()),
        };
        let advised = a.status != SpeedAdvisory::STATUS_REJECTED;
        let (v, v_kmh, cf, cr, decel) = if advised {
            (
                format!("{:.2}", a.speed),
                format!("{:.2}", mps_to_kmh(a.speed)),
                format!("{:.0}", a.damping_front),
                format!("{:.0}", a.damping_rear),
                format!("{:.2}", a.required_deceleration),
            )
        } else {
            (dash(), dash(), dash(), dash(), dash())
        };
        let (obj, imp, lift, feas, limited) = if a.metrics_computed {
            (
                format!("{:.4}", a.objective),
                format!("{:.1}", a.improvement * 100.0),
                yes_no(a.wheel_lift),
                yes_no(a.feasible),
                limited_by_name(a.limited_by).to_string(),
            )
        } else {
            (dash(), dash(), dash(), dash(), dash())
        };
        out.push_str(&line(&[
            format!("{:.3}", t.time_s),
            a.bump_id.to_string(),
            detection_shape(d),
            status_name(a.status).to_string(),
            h,
            w,
            format!("{:.1}", a.distance_to_bump),
            ego,
            ego_kmh,
            v,
            v_kmh,
            cf,
            cr,
            decel,
            obj,
            imp,
            lift,
            feas,
            limited,
            a.reason.clone(),
        ]));
    }
    out.push_str(TABLE_LEGEND);
    out
}

/// Name of a `LIMITED_BY_*` code, as the table and the JSON print it.
pub fn limited_by_name(code: u8) -> &'static str {
    match crate::advisor::advisory::limited_by_of_code(code) {
        Some(l) => l.name(),
        None if code == SpeedAdvisory::LIMITED_BY_NOT_COMPUTED => "not_computed",
        None => "?",
    }
}

/// One advisory of a replay as `replay --json` prints it: SI units, keys carry them; `null`
/// where a figure is not computed (FALLBACK and REJECTED: `metrics_computed` false; no speed,
/// dampings or deceleration for REJECTED), where no detection preceded it, and where a value
/// is not finite (a required deceleration with no distance left, a NaN estimate of a rejected
/// detection).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AdvisoryRow {
    /// When it was issued (s since the first SpeedBump).
    pub time_s: f64,
    /// The SpeedBump id it is for.
    pub bump_id: u32,
    /// Shape of the bump's last detection (`trapezoid`, `half_sine`, `rectangular`).
    pub shape: Option<String>,
    /// `OPTIMAL`, `PROVISIONAL`, `FALLBACK` or `REJECTED`.
    pub status: &'static str,
    /// The last detection's height estimate (m).
    pub height_m: Option<f64>,
    /// The last detection's width estimate (m).
    pub width_m: Option<f64>,
    /// The vehicle speed at the last detection (m/s).
    pub ego_speed_mps: Option<f64>,
    /// Front axle to the first bump, dead-reckoned (m).
    pub distance_to_bump_m: f64,
    /// Advised speed (m/s).
    pub speed_mps: Option<f64>,
    /// Advised front damper coefficient in rebound (N s/m).
    pub damping_front_ns_per_m: Option<f64>,
    /// Advised rear damper coefficient in rebound (N s/m).
    pub damping_rear_ns_per_m: Option<f64>,
    /// Constant deceleration from the ego speed to the advised one within the distance (m/s²).
    pub required_deceleration_mps2: Option<f64>,
    /// Whether the figures below were computed (simulated at the advised point).
    pub metrics_computed: bool,
    /// The objective minimised (J in comfort mode, F in paper mode).
    pub objective: Option<f64>,
    /// The paper's F at the advice (1 = the reference point).
    pub paper_objective: Option<f64>,
    /// 1 − the paper's F (a fraction, not %).
    pub improvement: Option<f64>,
    /// Whether a tyre leaves the road at the advice.
    pub wheel_lift: Option<bool>,
    /// Whether every comfort and safety limit is met.
    pub feasible: Option<bool>,
    /// What stops a faster crossing (`speed_limit`, `comfort`, ...).
    pub limited_by: Option<&'static str>,
    /// Why rejected, fallback or stopped; empty otherwise.
    pub reason: String,
}

impl AdvisoryRow {
    /// The row of one replayed (or recorded) advisory.
    pub fn of(t: &TimedAdvisory) -> Self {
        let a = &t.advisory;
        let finite = |x: f64| x.is_finite().then_some(x);
        let advised = a.status != SpeedAdvisory::STATUS_REJECTED;
        let given = |x: f64| if advised { finite(x) } else { None };
        let computed = |x: f64| if a.metrics_computed { finite(x) } else { None };
        let d = t.detection.as_ref();
        Self {
            time_s: t.time_s,
            bump_id: a.bump_id,
            shape: d.map(|d| shape_name(d.shape)),
            status: status_name(a.status),
            height_m: d.and_then(|d| finite(d.height_m)),
            width_m: d.and_then(|d| finite(d.width_m)),
            ego_speed_mps: d.and_then(|d| finite(d.ego_speed_mps)),
            distance_to_bump_m: a.distance_to_bump,
            speed_mps: given(a.speed),
            damping_front_ns_per_m: given(a.damping_front),
            damping_rear_ns_per_m: given(a.damping_rear),
            required_deceleration_mps2: given(a.required_deceleration),
            metrics_computed: a.metrics_computed,
            objective: computed(a.objective),
            paper_objective: computed(a.paper_objective),
            improvement: computed(a.improvement),
            wheel_lift: a.metrics_computed.then_some(a.wheel_lift),
            feasible: a.metrics_computed.then_some(a.feasible),
            limited_by: a.metrics_computed.then(|| limited_by_name(a.limited_by)),
            reason: a.reason.clone(),
        }
    }
}

/// The advisories as JSON lines: one [`AdvisoryRow`] object per line, in issue order.
pub fn json_lines(advisories: &[TimedAdvisory]) -> Result<String, serde_json::Error> {
    let mut out = String::new();
    for t in advisories {
        out.push_str(&serde_json::to_string(&AdvisoryRow::of(t))?);
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::settings_of;

    fn fast_config() -> Config {
        let mut c = Config::default();
        c.optimiser.population = 6;
        c.optimiser.generations = 2;
        c.optimiser.clones = 2;
        c.simulation.dt_s = 0.005;
        c
    }

    fn bump(id: u32, height: f64) -> SpeedBump {
        SpeedBump {
            id,
            shape: SpeedBump::SHAPE_HALF_SINE,
            height,
            width: 0.5,
            spacing: 0.5,
            count: 2,
            distance: 50.0,
            ego_speed: 10.0,
            confidence: 0.9,
            ..SpeedBump::default()
        }
    }

    fn stream() -> Vec<(u64, SpeedBump)> {
        let t0 = 1_700_000_000_000_000_000u64;
        vec![
            (t0, bump(1, 0.015)),
            (t0 + 100_000_000, bump(1, 0.0152)),
            (t0 + 200_000_000, bump(9, f64::NAN)),
            // Another distance: equal urgency ties are broken by the advisor's HashMap order.
            (
                t0 + 300_000_000,
                SpeedBump {
                    distance: 60.0,
                    ..bump(2, 0.03)
                },
            ),
        ]
    }

    #[test]
    fn replay_is_deterministic_and_checks_against_itself() {
        let settings = settings_of(&fast_config()).unwrap();
        let bounds = settings.bounds;
        let a = replay(&stream(), settings.clone(), ReplayOptions::default()).unwrap();
        let b = replay(&stream(), settings, ReplayOptions::default()).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.detections, 4);
        let ads: Vec<SpeedAdvisory> = a.advisories.iter().map(|t| t.advisory.clone()).collect();
        assert!(check(&ads, &ads, &bounds, DEFAULT_TOLERANCE).is_empty());
        // Every valid id ends OPTIMAL; the invalid one is REJECTED at its detection time.
        for id in [1, 2] {
            let last = ads.iter().rev().find(|x| x.bump_id == id).unwrap();
            assert_eq!(last.status, SpeedAdvisory::STATUS_OPTIMAL, "{last:?}");
        }
        let rejected = a
            .advisories
            .iter()
            .find(|t| t.advisory.bump_id == 9)
            .unwrap();
        assert_eq!(rejected.advisory.status, SpeedAdvisory::STATUS_REJECTED);
        assert!((rejected.time_s - 0.2).abs() < 1e-9);
        assert!(table(&a.advisories).contains("REJECTED"));
    }

    #[test]
    fn check_reports_each_kind_of_mismatch() {
        let settings = settings_of(&fast_config()).unwrap();
        let bounds = settings.bounds;
        let r = replay(&stream(), settings, ReplayOptions::default()).unwrap();
        let ads: Vec<SpeedAdvisory> = r.advisories.iter().map(|t| t.advisory.clone()).collect();
        let mut other = ads.clone();
        for a in other.iter_mut() {
            if a.bump_id == 1 && a.status == SpeedAdvisory::STATUS_OPTIMAL {
                a.objective *= 1.1;
            }
            if a.bump_id == 9 {
                a.reason = "invalid input: something else".into();
            }
            if a.bump_id == 2 && a.status == SpeedAdvisory::STATUS_OPTIMAL {
                a.speed = 1000.0;
            }
        }
        let m = check(&other, &ads, &bounds, DEFAULT_TOLERANCE);
        let text: Vec<String> = m.iter().map(|m| m.to_string()).collect();
        assert!(
            text.iter()
                .any(|t| t.starts_with("bump 1: final objective F differs")),
            "{text:?}"
        );
        assert!(
            text.iter().any(|t| t.starts_with("bump 9: REJECTED")),
            "{text:?}"
        );
        assert!(
            text.iter()
                .any(|t| t.starts_with("bump 2: recorded final advice: speed")),
            "{text:?}"
        );
        // Within the tolerance: accepted.
        assert!(check(&other, &ads, &bounds, 0.2)
            .iter()
            .all(|m| m.bump_id != 1));
        // A missing side.
        let only_rejected: Vec<SpeedAdvisory> =
            ads.iter().filter(|a| a.bump_id != 2).cloned().collect();
        let m = check(&only_rejected, &ads, &bounds, DEFAULT_TOLERANCE);
        assert!(
            m.iter()
                .any(|m| m.bump_id == 2 && m.what.contains("recording has none")),
            "{m:?}"
        );
    }

    #[test]
    fn equal_urgencies_with_a_slow_worker_are_deterministic() {
        // Two bumps detected together, same distance and speed: every urgency ties, and the
        // order is bump id's, so every run of the replay gives the same advisories.
        let t0 = 1_700_000_000_000_000_000u64;
        let mut bumps = Vec::new();
        for k in 0..4u64 {
            for id in [7, 3] {
                let mut b = bump(id, 0.015 + 0.01 * f64::from(id));
                b.distance = 50.0 - 2.0 * k as f64;
                bumps.push((t0 + k * 200_000_000, b));
            }
        }
        let settings = settings_of(&fast_config()).unwrap();
        let options = ReplayOptions { job_time_s: 0.15 };
        let a = replay(&bumps, settings.clone(), options).unwrap();
        for _ in 0..3 {
            assert_eq!(a, replay(&bumps, settings.clone(), options).unwrap());
        }
        // The tie goes to the lower id: bump 3's first trace precedes bump 7's.
        let first = |id: u32| a.traces.iter().position(|(_, t)| t.bump_id == id).unwrap();
        assert!(first(3) < first(7), "{:?}", a.traces);
        for id in [3, 7] {
            let last = a
                .advisories
                .iter()
                .rev()
                .find(|t| t.advisory.bump_id == id)
                .unwrap();
            assert_eq!(
                last.advisory.status,
                SpeedAdvisory::STATUS_OPTIMAL,
                "{last:?}"
            );
        }
    }

    #[test]
    fn a_slow_worker_gets_fallbacks_and_stays_deterministic() {
        let mut c = fast_config();
        c.node.first_advice_budget_s = 0.05;
        let settings = settings_of(&c).unwrap();
        let options = ReplayOptions { job_time_s: 0.2 };
        let a = replay(&stream(), settings.clone(), options).unwrap();
        assert_eq!(a, replay(&stream(), settings, options).unwrap());
        // Bump 2 arrives while bump 1's work runs: its first budget passes first.
        assert!(a.advisories.iter().any(
            |t| t.advisory.bump_id == 2 && t.advisory.status == SpeedAdvisory::STATUS_FALLBACK
        ));
        let bad = replay(
            &stream(),
            settings_of(&c).unwrap(),
            ReplayOptions { job_time_s: -1.0 },
        );
        assert!(matches!(bad, Err(ReplayError::Option(_))));
    }
}
