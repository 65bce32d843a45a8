//! Scheduling: the jobs (CPU work run without the advisor's state), their results, and the
//! urgency order in which tracks get them. Every tie is broken by bump id, so that the same
//! detections in the same order always give the same work in the same order.

use super::track::{Ticket, Track};
use super::AdvisorSettings;
use crate::model::{OperatingPoint, Road};
use crate::objective::{Evaluation, LimitedBy, Objective, ObjectiveError};
use crate::optimiser::ImmuneOptimiser;
use std::cmp::Ordering;
use std::sync::Arc;

/// Which jobs a worker takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// Only the first advice of new bumps: a warm bump's preview, a cold bump's start (a
    /// previewed bump's start is refinement, for [`Lane::Any`]).
    FirstAdvice,
    /// Anything, most urgent first.
    Any,
}

/// One piece of CPU work, run without the advisor's state. It carries the ticket (track
/// serial and epoch) of the work it was given, so that its result is recognised as stale
/// when the track moved on meanwhile.
pub struct Job {
    pub(super) id: u32,
    pub(super) ticket: Ticket,
    pub(super) kind: JobKind,
}

pub(super) enum JobKind {
    Preview {
        road: Road,
        seed: OperatingPoint,
        settings: Box<AdvisorSettings>,
    },
    Start {
        road: Road,
        seeds: Vec<OperatingPoint>,
        objective: Option<Arc<Objective>>,
        settings: Box<AdvisorSettings>,
    },
    Restart {
        road: Road,
        seeds: Vec<OperatingPoint>,
        settings: Box<AdvisorSettings>,
    },
    Retarget {
        road: Road,
        search: Box<ImmuneOptimiser>,
        settings: Box<AdvisorSettings>,
    },
    Step {
        search: Box<ImmuneOptimiser>,
    },
}

/// What a job produced.
pub struct JobResult {
    pub(super) id: u32,
    pub(super) ticket: Ticket,
    pub(super) outcome: Result<Outcome, Failure>,
}

/// A job's failure; the search, when there was one, comes back with it.
pub(super) struct Failure {
    pub(super) reason: String,
    pub(super) search: Option<Box<ImmuneOptimiser>>,
}

pub(super) enum Outcome {
    /// The optimisation, started or advanced.
    Search(Box<ImmuneOptimiser>),
    /// The nearest earlier solution evaluated on the new road, that road's objective, and
    /// what limits the point.
    Preview(Arc<Objective>, Box<Evaluation>, Option<LimitedBy>),
}

fn failure(e: impl ToString) -> Failure {
    Failure {
        reason: e.to_string(),
        search: None,
    }
}

impl Job {
    /// The bump id it works for.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// The ticket of the work it was given (track serial and epoch).
    pub fn ticket(&self) -> Ticket {
        self.ticket
    }

    /// Whether it is a first-advice job (preview or start).
    pub fn is_first_advice(&self) -> bool {
        matches!(self.kind, JobKind::Preview { .. } | JobKind::Start { .. })
    }

    /// Does the work: builds the objective (one reference simulation) and the optimiser
    /// (its initial population evaluated, in parallel), re-targets it, or steps it one
    /// generation. CPU-heavy: run it off any async runtime.
    pub fn run(self) -> JobResult {
        let start = |objective: Option<Arc<Objective>>,
                     road: Road,
                     seeds: &[OperatingPoint],
                     s: &AdvisorSettings|
         -> Result<Outcome, Failure> {
            let objective = match objective {
                Some(objective) => objective,
                None => objective_for(road, s).map_err(failure)?,
            };
            ImmuneOptimiser::new(objective, s.bounds, s.immune, seeds)
                .map(|mut search| {
                    search.update_best_limited_by();
                    Outcome::Search(Box::new(search))
                })
                .map_err(failure)
        };
        let outcome = match self.kind {
            JobKind::Preview {
                road,
                seed,
                settings,
            } => objective_evaluating(road, &settings, &settings.bounds.clamp(&seed))
                .map(|(objective, evaluation, limit)| {
                    Outcome::Preview(Arc::new(objective), Box::new(evaluation), limit.ok())
                })
                .map_err(failure),
            JobKind::Start {
                road,
                seeds,
                objective,
                settings,
            } => start(objective, road, &seeds, &settings),
            JobKind::Restart {
                road,
                seeds,
                settings,
            } => start(None, road, &seeds, &settings),
            JobKind::Retarget {
                road,
                mut search,
                settings,
            } => match objective_for(road, &settings) {
                Ok(objective) => {
                    search.retarget(objective);
                    search.update_best_limited_by();
                    Ok(Outcome::Search(search))
                }
                Err(e) => Err(Failure {
                    reason: e.to_string(),
                    search: Some(search),
                }),
            },
            JobKind::Step { mut search } => {
                search.step();
                search.update_best_limited_by();
                Ok(Outcome::Search(search))
            }
        };
        JobResult {
            id: self.id,
            ticket: self.ticket,
            outcome,
        }
    }
}

impl JobResult {
    /// The bump id it was for.
    pub fn id(&self) -> u32 {
        self.id
    }
}

/// The objective of `road` under the settings `s`: the one function that builds it, so that
/// the advice's F is the F `evaluate` computes for the same road and settings.
pub fn objective_for(road: Road, s: &AdvisorSettings) -> Result<Arc<Objective>, ObjectiveError> {
    Objective::new(s.vehicle.clone(), road, s.simulation, s.objective).map(Arc::new)
}

/// [`objective_for`] with `point` evaluated on it and what limits it
/// ([`Objective::new_evaluating`]: the three runs side by side).
fn objective_evaluating(
    road: Road,
    s: &AdvisorSettings,
    point: &OperatingPoint,
) -> Result<(Objective, Evaluation, Result<LimitedBy, ObjectiveError>), ObjectiveError> {
    Objective::new_evaluating(s.vehicle.clone(), road, s.simulation, s.objective, point)
}

/// Urgency of a track at `now_s` (lower is more urgent): first new bumps (oldest detection
/// first), then re-targets, then refinement of the field the car reaches first.
fn urgency(t: &Track, now_s: f64) -> (u8, f64) {
    if t.phase.unstarted() {
        (0, t.first_seen_s)
    } else if matches!(t.phase, super::track::Phase::RetargetDue { .. }) {
        (1, t.distance_now_m(now_s) / t.bump.ego_speed.max(0.1))
    } else {
        (2, t.distance_now_m(now_s) / t.bump.ego_speed.max(0.1))
    }
}

/// Orders two tracks by urgency at `now_s`, ties broken by bump id.
pub(super) fn by_urgency(a: (&u32, &Track), b: (&u32, &Track), now_s: f64) -> Ordering {
    let (ca, ka) = urgency(a.1, now_s);
    let (cb, kb) = urgency(b.1, now_s);
    ca.cmp(&cb).then(ka.total_cmp(&kb)).then(a.0.cmp(b.0))
}
