//! One bump id's track: its latest estimate, its explicit [`Phase`], and the epoch that
//! tells a current job result from a superseded one.
//!
//! # Phases and transitions
//!
//! Every change of [`Track::phase`] is made by a method of the `impl Track` block marked
//! "Transitions" below, and nowhere else:
//!
//! | from | event | to |
//! |---|---|---|
//! | New | preview handed out ([`Track::preview_out`]) | Previewing |
//! | New, Previewed | start handed out ([`Track::start_out`]) | Starting |
//! | Optimising | step handed out ([`Track::step_out`]) | Stepping |
//! | RetargetDue | re-target or restart handed out ([`Track::retarget_out`]) | Retargeting |
//! | Previewing | preview back, same epoch ([`Track::preview_back`]) | Previewed |
//! | Starting, Stepping, Retargeting | search back, same epoch ([`Track::search_back`]) | Optimising, or Finished when converged / budget spent |
//! | any job out | result back, epoch moved on ([`Track::stale_back`]) | RetargetDue (a search came back) or New |
//! | any job out | failure back, same epoch ([`Track::failed`]) | Finished (no search) |
//! | Optimising | budget spent while waiting ([`Track::finish`]) | Finished |
//! | idle, or a job back | the car's rear axle has left the field ([`Track::pass`]) | Passed |
//! | any | new estimate or search settings ([`Track::supersede`]) | New / RetargetDue; a job out stays out, its result will be stale |
//! | Passed | detected again ([`Track::supersede`]) | New |
//!
//! Expiry and eviction remove the track; the id's next detection makes a new track with a
//! new serial, so that a job still out for the old one is recognised as foreign.

use crate::model::{OperatingPoint, Road};
use crate::msgs::{SpeedBump, Time};
use crate::objective::Objective;
use crate::optimiser::ImmuneOptimiser;
use std::sync::Arc;

/// Identifies the work a job was given: the track (serial, unique over the advisor's life)
/// and its estimate-and-settings epoch at hand-out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ticket {
    /// The track's serial.
    pub serial: u64,
    /// The track's epoch.
    pub epoch: u64,
}

/// Where a track's work stands.
pub enum Phase {
    /// Detected; nothing computed for the current estimate yet: a preview or start is due.
    New,
    /// The warm-start preview job is out.
    Previewing,
    /// The preview ran on the current estimate: its objective is kept for the start.
    Previewed {
        /// The current estimate's objective.
        objective: Arc<Objective>,
    },
    /// The start job is out.
    Starting,
    /// A search on the current estimate and settings waits for its next generation.
    Optimising {
        /// The search.
        search: Box<ImmuneOptimiser>,
    },
    /// A step job (one generation) is out.
    Stepping,
    /// A search built for an older estimate (or older settings) waits to be re-targeted.
    RetargetDue {
        /// The search.
        search: Box<ImmuneOptimiser>,
    },
    /// A re-target or restart job is out.
    Retargeting,
    /// Nothing more to do for the current estimate: converged, budget spent, or failed.
    Finished {
        /// The search, kept for a later re-target (None when it failed).
        search: Option<Box<ImmuneOptimiser>>,
    },
    /// The car's rear axle has left the field: no more work, no more advice.
    Passed,
}

impl Phase {
    /// Whether a job for this track is out.
    pub fn busy(&self) -> bool {
        matches!(
            self,
            Phase::Previewing | Phase::Starting | Phase::Stepping | Phase::Retargeting
        )
    }

    /// Whether no optimisation has run on this track yet (the first-advice lane's work).
    pub fn unstarted(&self) -> bool {
        matches!(self, Phase::New | Phase::Previewed { .. })
    }

    /// Whether the track waits for its first advice: the first-advice lane's work. A
    /// previewed track has had it (the preview's), so its start is refinement.
    pub fn awaits_first_advice(&self) -> bool {
        matches!(self, Phase::New)
    }

    /// Whether a job is due.
    pub fn has_work(&self) -> bool {
        matches!(
            self,
            Phase::New
                | Phase::Previewed { .. }
                | Phase::Optimising { .. }
                | Phase::RetargetDue { .. }
        )
    }

    /// A short name, for diagnostics and tests.
    pub fn name(&self) -> &'static str {
        match self {
            Phase::New => "new",
            Phase::Previewing => "previewing",
            Phase::Previewed { .. } => "previewed",
            Phase::Starting => "starting",
            Phase::Optimising { .. } => "optimising",
            Phase::Stepping => "stepping",
            Phase::RetargetDue { .. } => "retarget-due",
            Phase::Retargeting => "retargeting",
            Phase::Finished { .. } => "finished",
            Phase::Passed => "passed",
        }
    }
}

/// What advice a track has had.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Advised {
    /// None yet.
    Nothing,
    /// A FALLBACK, and no optimised advice since.
    Fallback,
    /// Optimised advice for the estimate of this epoch (the latest such advisory).
    Optimised {
        /// The epoch it was computed for.
        epoch: u64,
    },
}

/// The state of one bump id.
pub struct Track {
    /// The latest detection.
    pub bump: SpeedBump,
    /// The latest estimate, as the objective simulates it.
    pub road: Road,
    /// Serial of this track (unique: a re-created id gets a new one).
    pub serial: u64,
    /// Bumped on every change of estimate or of search settings.
    pub epoch: u64,
    /// When first detected (s).
    pub first_seen_s: f64,
    /// When last detected (s): its arrival.
    pub last_seen_s: f64,
    /// When the last detection's distance was measured (s, ≤ `last_seen_s`): the origin of
    /// the dead reckoning ([`measured_at_s`]).
    pub measured_s: f64,
    /// Where its work stands.
    pub phase: Phase,
    /// What advice it has had.
    pub advised: Advised,
    /// The next re-target must rebuild the search (the bounds or optimiser settings changed).
    pub restart_due: bool,
    /// The warm-start preview ran or was skipped for the current estimate.
    pub previewed: bool,
    /// The optimisation was warm-started.
    pub warm_started: bool,
    /// CPU time spent in its jobs (s).
    pub compute_s: f64,
    /// When the last PROVISIONAL advisory went out (s).
    pub last_provisional_s: f64,
    /// F of the last published optimised advice, on the current estimate (∞ after a change).
    pub last_objective: f64,
    /// When refinement of the current estimate started (s): the budget's origin.
    pub refine_start_s: f64,
    /// Generation of the last trace handed out.
    pub traced_generation: Option<usize>,
}

/// Whether two estimates of one field differ by more than `tolerance` (relative) in h, w, d
/// or ramp, or in shape or count.
pub fn moved(a: &Road, b: &Road, tolerance: f64) -> bool {
    let rel = |x: f64, y: f64| (x - y).abs() > tolerance * x.abs().max(y.abs()).max(1e-9);
    a.shape != b.shape
        || a.count != b.count
        || rel(a.height_m, b.height_m)
        || rel(a.width_m, b.width_m)
        || rel(a.spacing_m, b.spacing_m)
        || rel(a.ramp_m, b.ramp_m)
}

/// Length of a bump field along the road (m): count × width plus the gaps; infinite for an
/// unbounded field (count 0).
pub fn field_length_m(road: &Road) -> f64 {
    if road.count == 0 {
        f64::INFINITY
    } else {
        f64::from(road.count - 1) * (road.width_m + road.spacing_m) + road.width_m
    }
}

/// Why a detection's `header.stamp` was not used for its measurement time.
#[derive(Clone, Debug, PartialEq)]
pub enum StampUnused {
    /// The stamp is zero: the publisher did not set it.
    Unset,
    /// The stamp is further from the ROS time of the arrival than
    /// `node.max_detection_latency_s`: positive `age_s` is older, negative is in the future
    /// (s). A clock not in step with the node's, or a detection held up somewhere.
    OutOfRange {
        /// ROS time at arrival minus the stamp (s).
        age_s: f64,
    },
}

impl std::fmt::Display for StampUnused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StampUnused::Unset => f.write_str("header.stamp is not set"),
            StampUnused::OutOfRange { age_s } if *age_s >= 0.0 => write!(
                f,
                "header.stamp is {age_s:.3} s before the arrival, more than node.max_detection_latency_s"
            ),
            StampUnused::OutOfRange { age_s } => write!(
                f,
                "header.stamp is {:.3} s after the arrival, more than node.max_detection_latency_s",
                -age_s
            ),
        }
    }
}

/// When `bump`'s distance was measured, on the advisor's clock (s): its arrival `now_s`
/// less the perception latency, read from its `header.stamp` against `ros_now` (the ROS
/// time of the arrival, on the clock the stamps come from). A stamp at most
/// `max_latency_s` before `ros_now` counts from the stamp; one at most that far after it
/// from the arrival (clocks a little out of step); any other stamp, or none, from the
/// arrival, with the reason. With `max_latency_s` 0 every detection counts from its arrival.
pub fn measured_at_s(
    bump: &SpeedBump,
    now_s: f64,
    ros_now: Time,
    max_latency_s: f64,
) -> (f64, Option<StampUnused>) {
    let stamp = bump.header.stamp;
    if max_latency_s <= 0.0 {
        return (now_s, None);
    }
    if stamp == Time::default() {
        return (now_s, Some(StampUnused::Unset));
    }
    // Each side exact in i64 ns; the difference is a latency, small.
    let age_s = (ros_now.as_nanos() - stamp.as_nanos()) as f64 * 1e-9;
    if age_s.abs() > max_latency_s {
        return (now_s, Some(StampUnused::OutOfRange { age_s }));
    }
    (now_s - age_s.max(0.0), None)
}

impl Track {
    /// A new track for a first detection arrived at `now_s`, measured at `measured_s`.
    pub fn new(bump: &SpeedBump, road: Road, serial: u64, now_s: f64, measured_s: f64) -> Self {
        Self {
            bump: bump.clone(),
            road,
            serial,
            epoch: 0,
            first_seen_s: now_s,
            last_seen_s: now_s,
            measured_s,
            phase: Phase::New,
            advised: Advised::Nothing,
            restart_due: false,
            previewed: false,
            warm_started: false,
            compute_s: 0.0,
            last_provisional_s: f64::NEG_INFINITY,
            last_objective: f64::INFINITY,
            refine_start_s: now_s,
            traced_generation: None,
        }
    }

    /// The ticket of a job handed out now.
    pub fn ticket(&self) -> Ticket {
        Ticket {
            serial: self.serial,
            epoch: self.epoch,
        }
    }

    /// The distance from the front axle to the field at `now_s`, dead-reckoned from the last
    /// detection's measurement at the ego speed then (m, ≥ 0).
    pub fn distance_now_m(&self, now_s: f64) -> f64 {
        (self.bump.distance - self.travelled_m(now_s)).max(0.0)
    }

    /// Distance driven since the last detection's measurement, at its ego speed (m).
    fn travelled_m(&self, now_s: f64) -> f64 {
        self.bump.ego_speed * (now_s - self.measured_s).max(0.0)
    }

    /// Whether at `now_s` the dead-reckoned rear axle (`wheelbase_m` behind the front one)
    /// has left the field.
    pub fn is_passed(&self, now_s: f64, wheelbase_m: f64) -> bool {
        self.travelled_m(now_s) > self.bump.distance + field_length_m(&self.road) + wheelbase_m
    }

    /// Whether the optimised advice published is for the current estimate.
    pub fn advised_now(&self) -> bool {
        self.advised == Advised::Optimised { epoch: self.epoch }
    }

    // ---- Transitions: the only code that changes `phase`. ----

    /// A new estimate (`moved`), or new search settings (`restart`), or both, at `now_s`: the
    /// work done so far is superseded. A job out stays out; its result will carry an old
    /// epoch. `road` is the estimate now in force.
    pub fn supersede(&mut self, road: Road, restart: bool, now_s: f64) {
        self.road = road;
        self.epoch += 1;
        self.restart_due |= restart;
        self.last_objective = f64::INFINITY;
        self.refine_start_s = now_s;
        self.phase = match std::mem::replace(&mut self.phase, Phase::New) {
            Phase::Optimising { search }
            | Phase::RetargetDue { search }
            | Phase::Finished {
                search: Some(search),
            } => Phase::RetargetDue { search },
            busy if busy.busy() => busy,
            // New, Previewed (its objective is for the old estimate), Finished without a
            // search, Passed (detected again, so ahead of the car after all).
            _ => {
                self.previewed = false;
                Phase::New
            }
        };
    }

    /// A preview job was handed out.
    pub fn preview_out(&mut self) {
        debug_assert!(matches!(self.phase, Phase::New));
        self.previewed = true;
        self.phase = Phase::Previewing;
    }

    /// A start job was handed out; returns the preview's objective to reuse, if any.
    pub fn start_out(&mut self) -> Option<Arc<Objective>> {
        self.previewed = true;
        match std::mem::replace(&mut self.phase, Phase::Starting) {
            Phase::Previewed { objective } => Some(objective),
            _ => None,
        }
    }

    /// A step job was handed out; returns its search.
    pub fn step_out(&mut self) -> Option<Box<ImmuneOptimiser>> {
        match std::mem::replace(&mut self.phase, Phase::Stepping) {
            Phase::Optimising { search } => Some(search),
            other => {
                self.phase = other;
                None
            }
        }
    }

    /// A re-target (or restart) job was handed out; returns the search and whether it must be
    /// rebuilt rather than re-targeted.
    pub fn retarget_out(&mut self) -> Option<(Box<ImmuneOptimiser>, bool)> {
        match std::mem::replace(&mut self.phase, Phase::Retargeting) {
            Phase::RetargetDue { search } => {
                let restart = std::mem::take(&mut self.restart_due) || search.is_done().is_some();
                Some((search, restart))
            }
            other => {
                self.phase = other;
                None
            }
        }
    }

    /// The preview on the current estimate came back.
    pub fn preview_back(&mut self, objective: Arc<Objective>) {
        self.phase = Phase::Previewed { objective };
    }

    /// A search on the current estimate came back; `finished` when it converged or the
    /// budget is spent.
    pub fn search_back(&mut self, search: Box<ImmuneOptimiser>, finished: bool) {
        self.phase = if finished {
            Phase::Finished {
                search: Some(search),
            }
        } else {
            Phase::Optimising { search }
        };
    }

    /// A result for an older epoch came back: the search (if any) is re-targeted next, else
    /// the work starts again on the current estimate.
    pub fn stale_back(&mut self, search: Option<Box<ImmuneOptimiser>>) {
        self.phase = match search {
            Some(search) => Phase::RetargetDue { search },
            None => {
                self.previewed = false;
                Phase::New
            }
        };
    }

    /// The current estimate's job failed.
    pub fn failed(&mut self) {
        self.phase = Phase::Finished { search: None };
    }

    /// The budget ran out while the search waited for its next generation.
    pub fn finish(&mut self) {
        self.phase = match std::mem::replace(&mut self.phase, Phase::New) {
            Phase::Optimising { search } => Phase::Finished {
                search: Some(search),
            },
            other => other,
        };
    }

    /// The car has passed the field: its work stops (a job out is dropped when it returns).
    pub fn pass(&mut self) {
        self.phase = Phase::Passed;
    }
}

/// The points of a search's final population, its best first (for the warm-start cache).
pub fn solution_points(search: &ImmuneOptimiser) -> Vec<OperatingPoint> {
    let best = search.best().point;
    let mut points = vec![best];
    points.extend(search.population().into_iter().filter(|p| *p != best));
    points
}
