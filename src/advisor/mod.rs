//! The advisor: from detected bump fields to speed and damper advice. Pure: no ROS, no
//! clocks, no threads. Time enters as arguments (seconds on any monotonic clock), and the
//! CPU-heavy part is a [`Job`] that the caller runs where it likes (a worker thread in the
//! node), so that the state is never locked while an optimisation runs.
//!
//! The cycle: [`Advisor::on_detection`] validates a `SpeedBump` (a REJECTED advisory at once
//! if invalid) and records it; [`Advisor::next_job`] hands out the most urgent piece of work
//! (preview, start, re-target or step one bump's optimisation); [`Job::run`] does it;
//! [`Advisor::complete`] takes the result back and says which advisories to publish;
//! [`Advisor::overdue`] gives a FALLBACK for every new bump whose first budget has passed
//! without advice, and the final PROVISIONAL of a bump whose budget ran out while it waited.
//!
//! Each bump id has a [`track`] with an explicit phase and an epoch that every job carries:
//! a result for a superseded estimate or settings, or for a track since replaced, is never
//! published (see the transition table in [`track`]). The parts: [`validation`] of the
//! detections, the warm-start [`cache`], the [`track`]s, [`schedule`] (jobs and their order),
//! and [`advisory`] building.
//!
//! # The contract
//! 1. Once the estimates stop changing, every bump's last advisory is OPTIMAL (or PROVISIONAL
//!    with a budget reason) for its latest estimate, and its objective and metrics are exactly
//!    those of [`crate::objective::Objective::evaluate`] on that estimate at the advised point.
//! 2. The same detections in the same order (same times) give the same advisories: tracks
//!    are kept in id order and every tie (urgency, eviction, deadlines) is broken by bump id.
//! 3. Nothing non-finite is ever best or published.
//! 4. Advice respects the settings in force when published: a change of the bounds (e.g. the
//!    road speed limit), the vehicle, the simulation or the objective restarts every search
//!    on the new settings, and the figures of an advisory are those of its published point.

pub mod advisory;
pub mod cache;
pub mod limit;
pub mod schedule;
pub mod track;
pub mod validation;

pub use advisory::{
    fallback_advisory, inside_bounds, is_finite_evaluation, optimised_advisory, rejected_advisory,
    required_deceleration_mps2,
};
pub use cache::{field_distance, CacheEntry, WarmStartCache};
pub use limit::{braking_distance_m, FieldApproach, LimitCommand, VelocityLimiter};
pub use schedule::{objective_for, Job, JobResult, Lane};
pub use track::{field_length_m, measured_at_s, moved, Advised, Phase, StampUnused, Ticket, Track};
pub use validation::{shape_of, validate, Rejection, MAX_EGO_SPEED_MPS, MAX_FRAME_ID_BYTES};

use crate::model::batch::KernelChoice;
use crate::model::{SimulationConfig, Vehicle, VehicleError};
use crate::msgs::{Header, OptimiserTrace, SpeedAdvisory, SpeedBump, Time};
use crate::objective::ObjectiveConfig;
use crate::optimiser::{Bounds, ImmuneConfig, OptimiserError, Range};
use crate::params::{Config, NodeConfig};
use schedule::{by_urgency, JobKind, Outcome};
use std::collections::BTreeMap;
use thiserror::Error;

/// Why the advisor's settings are unusable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SettingsError {
    /// The vehicle parameters are invalid.
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
    /// The optimiser settings or bounds are invalid.
    #[error(transparent)]
    Optimiser(#[from] OptimiserError),
    /// The road speed limit is below the lowest speed the optimiser may advise.
    #[error("node.road_speed_limit_mps ({limit_mps} m/s) is below the lowest advisable speed ({min_mps} m/s)")]
    SpeedLimit {
        /// The limit (m/s).
        limit_mps: f64,
        /// The speed bound's minimum (m/s).
        min_mps: f64,
    },
}

/// Everything the advisor needs, derived from the parameters once per change.
#[derive(Clone, Debug)]
pub struct AdvisorSettings {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// Integration and evaluation window.
    pub simulation: SimulationConfig,
    /// Objective weights and reference.
    pub objective: ObjectiveConfig,
    /// The search box, its speed maximum already lowered to the road speed limit.
    pub bounds: Bounds,
    /// Immune algorithm settings.
    pub immune: ImmuneConfig,
    /// The node's own settings.
    pub node: NodeConfig,
}

impl AdvisorSettings {
    /// Builds the settings from `config` and the optimiser's `bounds` and `immune` settings:
    /// the advised speed is capped at min(road limit, bound max).
    pub fn new(
        config: &Config,
        bounds: Bounds,
        immune: ImmuneConfig,
    ) -> Result<Self, SettingsError> {
        let vehicle = Vehicle::new(config.vehicle.clone())?;
        bounds.validate().map_err(OptimiserError::from)?;
        immune.validate()?;
        let limit_mps = config.node.road_speed_limit_mps;
        if limit_mps < bounds.speed_mps.min {
            return Err(SettingsError::SpeedLimit {
                limit_mps,
                min_mps: bounds.speed_mps.min,
            });
        }
        let capped = Bounds {
            speed_mps: Range {
                min: bounds.speed_mps.min,
                max: bounds.speed_mps.max.min(limit_mps),
            },
            ..bounds
        };
        Ok(Self {
            vehicle,
            simulation: config.simulation,
            // J's v_hi is the advised speed's cap: the bound's maximum or the road limit.
            objective: config.objective_config(capped.speed_mps.max),
            bounds: capped,
            immune,
            node: config.node.clone(),
        })
    }
}

/// Whether two settings differ in anything a search or its objective depends on (vehicle,
/// simulation, objective, bounds, optimiser, the road's unevenness): if so, every search is
/// rebuilt on the new settings. The batch kernel is not among them: it changes no result,
/// only the speed, so a running search goes on with the kernel it has.
pub fn search_settings_differ(a: &AdvisorSettings, b: &AdvisorSettings) -> bool {
    let any_kernel = |s: &SimulationConfig| SimulationConfig {
        kernel: KernelChoice::default(),
        ..*s
    };
    a.vehicle != b.vehicle
        || any_kernel(&a.simulation) != any_kernel(&b.simulation)
        || a.objective != b.objective
        || a.bounds != b.bounds
        || a.immune != b.immune
        || a.node.unevenness_amplitude_m != b.node.unevenness_amplitude_m
        || a.node.unevenness_wavelength_m != b.node.unevenness_wavelength_m
}

/// Counters for diagnostics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stats {
    /// Detections received.
    pub detections: u64,
    /// Detections rejected as invalid.
    pub rejected: u64,
    /// The last rejection's reason.
    pub last_rejection: String,
    /// FALLBACK advisories sent.
    pub fallbacks: u64,
    /// New bumps whose first advice missed the first budget.
    pub deadline_misses: u64,
    /// Optimisations that could not start or failed.
    pub optimiser_failures: u64,
    /// The last optimiser failure.
    pub last_failure: String,
    /// PROVISIONAL advisories sent.
    pub provisional: u64,
    /// OPTIMAL advisories sent.
    pub optimal: u64,
    /// Advisories whose required deceleration exceeds the comfortable one.
    pub uncomfortable: u64,
    /// Warm-started optimisations.
    pub warm_starts: u64,
    /// Cold-started optimisations.
    pub cold_starts: u64,
    /// Job results discarded: for a superseded estimate or settings, or a replaced track.
    pub stale_results: u64,
    /// Fields the car has passed (their work stopped).
    pub passed: u64,
    /// Optimisation results rejected as non-finite.
    pub non_finite: u64,
    /// Bump ids dropped (expired or evicted).
    pub dropped_tracks: u64,
    /// Valid detections whose `header.stamp` could not give the measurement time: counted
    /// from their arrival instead ([`track::measured_at_s`]).
    pub stamps_unused: u64,
    /// Why the last of them was not used.
    pub last_stamp_unused: String,
    /// CPU wall time spent in jobs (s).
    pub compute_s: f64,
}

/// The advisor's state: settings, warm-start cache, one track per bump id (in id order),
/// counters.
pub struct Advisor {
    settings: AdvisorSettings,
    cache: WarmStartCache,
    tracks: BTreeMap<u32, Track>,
    stats: Stats,
    /// One trace per generation completed, until taken.
    traces: Vec<OptimiserTrace>,
    /// Advisories decided outside [`Advisor::complete`] (a budget spent while waiting), until
    /// [`Advisor::overdue`] hands them out.
    outbox: Vec<SpeedAdvisory>,
    /// Serial of the next track created.
    next_serial: u64,
}

impl Advisor {
    /// A fresh advisor.
    pub fn new(settings: AdvisorSettings) -> Self {
        let cache = WarmStartCache::new(settings.node.warm_start_cache_size);
        Self {
            settings,
            cache,
            tracks: BTreeMap::new(),
            stats: Stats::default(),
            traces: Vec::new(),
            outbox: Vec::new(),
            next_serial: 0,
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &AdvisorSettings {
        &self.settings
    }

    /// Replaces the settings at `now_s` (a parameter changed). When anything a search
    /// depends on changed (see [`search_settings_differ`]), every track's work is superseded:
    /// its search is rebuilt on the new settings (from its population, clamped into the new
    /// bounds), and results of jobs already out are discarded. Every advice from now on uses
    /// the new settings.
    pub fn set_settings(&mut self, settings: AdvisorSettings, now_s: f64) {
        self.cache.set_capacity(settings.node.warm_start_cache_size);
        let restart = search_settings_differ(&self.settings, &settings);
        self.settings = settings;
        if restart {
            let node = &self.settings.node;
            for track in self.tracks.values_mut() {
                if matches!(track.phase, Phase::Passed) {
                    continue;
                }
                let mut road = track.road.clone();
                road.unevenness_amplitude_m = node.unevenness_amplitude_m;
                road.unevenness_wavelength_m = node.unevenness_wavelength_m;
                track.supersede(road, true, now_s);
            }
        }
    }

    /// The counters.
    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// The warm-start cache.
    pub fn cache(&self) -> &WarmStartCache {
        &self.cache
    }

    /// Fills the warm-start cache with earlier solutions (e.g. from the previous run's log,
    /// see [`crate::node::warm`]), oldest first; the cache's capacity still holds.
    pub fn warm_cache(&mut self, entries: impl IntoIterator<Item = CacheEntry>) {
        for entry in entries {
            self.cache.insert(entry);
        }
    }

    /// Number of bump ids tracked.
    pub fn tracks(&self) -> usize {
        self.tracks.len()
    }

    /// The phase name of bump `id`'s track (see [`Phase::name`]), if tracked.
    pub fn phase_of(&self, id: u32) -> Option<&'static str> {
        self.tracks.get(&id).map(|t| t.phase.name())
    }

    /// Where the car is at `now_s` relative to every tracked field, dead-reckoned from each
    /// field's latest detection, in bump-id order (for [`VelocityLimiter::update`]).
    pub fn approaches(&self, now_s: f64) -> Vec<FieldApproach> {
        let wheelbase_m = self.settings.vehicle.wheelbase_m;
        self.tracks
            .iter()
            .map(|(id, t)| FieldApproach {
                bump_id: *id,
                distance_m: t.distance_now_m(now_s),
                ego_speed_mps: t.bump.ego_speed,
                passed: matches!(t.phase, Phase::Passed) || t.is_passed(now_s, wheelbase_m),
            })
            .collect()
    }

    /// The latest valid estimate of bump `id`, if tracked.
    pub fn road_of(&self, id: u32) -> Option<&crate::model::Road> {
        self.tracks.get(&id).map(|t| &t.road)
    }

    /// Takes one detection arrived at time `now_s` (s), when the ROS time was `ros_now` (the
    /// clock its `header.stamp` is read against: the distance was measured at the stamp,
    /// [`track::measured_at_s`]). Returns a REJECTED advisory if it is invalid; otherwise
    /// records it (a new id, or a new estimate of a known one) and returns None: the work
    /// follows through [`Advisor::next_job`].
    pub fn on_detection(
        &mut self,
        bump: &SpeedBump,
        now_s: f64,
        ros_now: Time,
    ) -> Option<SpeedAdvisory> {
        self.stats.detections += 1;
        let road = match validate(bump, &self.settings.node) {
            Ok(road) => road,
            Err(rejection) => {
                self.stats.rejected += 1;
                self.stats.last_rejection = format!("bump {}: {rejection}", bump.id);
                return Some(rejected_advisory(bump, &rejection));
            }
        };
        let (measured_s, unused) = measured_at_s(
            bump,
            now_s,
            ros_now,
            self.settings.node.max_detection_latency_s,
        );
        if let Some(why) = unused {
            self.stats.stamps_unused += 1;
            self.stats.last_stamp_unused = format!("bump {}: {why}", bump.id);
        }
        let tolerance = self.settings.node.retarget_tolerance;
        if let Some(track) = self.tracks.get_mut(&bump.id) {
            let changed = moved(&track.road, &road, tolerance);
            // Detected again: the field is ahead after all, whatever the dead reckoning said.
            let again = matches!(track.phase, Phase::Passed);
            track.bump = bump.clone();
            track.last_seen_s = now_s;
            track.measured_s = measured_s;
            if changed || again {
                track.supersede(road, false, now_s);
            }
            return None;
        }
        while self.tracks.len() >= self.settings.node.max_tracks.max(1) {
            // The longest unseen goes; ties by bump id.
            let oldest = self
                .tracks
                .iter()
                .min_by(|a, b| {
                    a.1.last_seen_s
                        .total_cmp(&b.1.last_seen_s)
                        .then(a.0.cmp(b.0))
                })
                .map(|(id, _)| *id);
            match oldest {
                Some(id) => {
                    self.tracks.remove(&id);
                    self.stats.dropped_tracks += 1;
                }
                None => break,
            }
        }
        let serial = self.next_serial;
        self.next_serial += 1;
        self.tracks
            .insert(bump.id, Track::new(bump, road, serial, now_s, measured_s));
        None
    }

    /// Whether some work is waiting.
    pub fn has_work(&self) -> bool {
        self.tracks.values().any(|t| t.phase.has_work())
    }

    /// The most urgent piece of work at `now_s`, taken out of the state: new bumps first
    /// (oldest detection first), then re-targets, then refinement of the bump the car
    /// reaches first; ties by bump id. None when there is nothing to do. On the way, fields
    /// the car has passed stop, and searches whose budget is spent finish (their final
    /// PROVISIONAL goes out through [`Advisor::overdue`]).
    pub fn next_job(&mut self, now_s: f64) -> Option<Job> {
        self.next_job_in(now_s, Lane::Any)
    }

    /// Like [`Advisor::next_job`], restricted to `lane`: a worker on [`Lane::FirstAdvice`]
    /// is never held up by another bump's refinement.
    pub fn next_job_in(&mut self, now_s: f64, lane: Lane) -> Option<Job> {
        let budget_s = self.settings.node.optimisation_budget_s;
        let seeds_n = self.settings.node.warm_start_seeds;
        let wheelbase_m = self.settings.vehicle.wheelbase_m;
        loop {
            let id = self
                .tracks
                .iter()
                .filter(|(_, t)| {
                    t.phase.has_work() && (lane == Lane::Any || t.phase.awaits_first_advice())
                })
                .min_by(|a, b| by_urgency(*a, *b, now_s))
                .map(|(id, _)| *id)?;
            let settings = Box::new(self.settings.clone());
            let track = self.tracks.get_mut(&id)?;
            if track.is_passed(now_s, wheelbase_m) {
                track.pass();
                self.stats.passed += 1;
                continue;
            }
            let ticket = track.ticket();
            let kind = match &track.phase {
                Phase::New | Phase::Previewed { .. } => {
                    let seeds = self.cache.seeds(&track.road, seeds_n);
                    match seeds.first() {
                        Some(&seed) if !track.previewed => {
                            // Warm: the nearest earlier solution alone on the new road gives a
                            // first advice at the cost of one evaluation, before the
                            // population's.
                            track.warm_started = true;
                            track.preview_out();
                            JobKind::Preview {
                                road: track.road.clone(),
                                seed,
                                settings,
                            }
                        }
                        _ => {
                            track.warm_started = !seeds.is_empty();
                            if track.warm_started {
                                self.stats.warm_starts += 1;
                            } else {
                                self.stats.cold_starts += 1;
                            }
                            let objective = track.start_out();
                            JobKind::Start {
                                road: track.road.clone(),
                                seeds,
                                objective,
                                settings,
                            }
                        }
                    }
                }
                Phase::Optimising { .. } if now_s - track.refine_start_s > budget_s => {
                    track.finish();
                    let advisory = budget_advisory(track, &self.settings, now_s);
                    self.count(&advisory);
                    self.outbox.push(advisory);
                    continue;
                }
                Phase::Optimising { .. } => JobKind::Step {
                    search: track.step_out()?,
                },
                Phase::RetargetDue { .. } => {
                    let (search, restart) = track.retarget_out()?;
                    if restart {
                        // A finished run cannot go on, and new settings need a new search:
                        // start anew from its population and the cache, as a new run.
                        let mut seeds = search.population();
                        seeds.extend(self.cache.seeds(&track.road, seeds_n));
                        JobKind::Restart {
                            road: track.road.clone(),
                            seeds,
                            settings,
                        }
                    } else {
                        JobKind::Retarget {
                            road: track.road.clone(),
                            search,
                            settings,
                        }
                    }
                }
                // Filtered out above: no work.
                _ => return None,
            };
            return Some(Job { id, ticket, kind });
        }
    }

    /// Counts a published optimised advisory.
    fn count(&mut self, a: &SpeedAdvisory) {
        match a.status {
            SpeedAdvisory::STATUS_OPTIMAL => self.stats.optimal += 1,
            SpeedAdvisory::STATUS_PROVISIONAL => self.stats.provisional += 1,
            SpeedAdvisory::STATUS_FALLBACK => self.stats.fallbacks += 1,
            _ => {}
        }
        if a.status != SpeedAdvisory::STATUS_FALLBACK
            && a.required_deceleration > self.settings.node.comfortable_deceleration_mps2
        {
            self.stats.uncomfortable += 1;
        }
    }

    /// Takes a job's result back; `now_s` is the time it finished, `compute_s` its duration
    /// (s). Returns the advisories to publish: none for a result that is stale (its track
    /// moved on to another estimate or settings, or was replaced) or for a field passed.
    pub fn complete(
        &mut self,
        result: JobResult,
        now_s: f64,
        compute_s: f64,
    ) -> Vec<SpeedAdvisory> {
        self.stats.compute_s += compute_s;
        let first_budget_s = self.settings.node.first_advice_budget_s;
        let budget_s = self.settings.node.optimisation_budget_s;
        let period_s = self.settings.node.provisional_period_s;
        let wheelbase_m = self.settings.vehicle.wheelbase_m;
        let id = result.id;
        // A track dropped (or dropped and re-created) while its job ran: the result is not
        // its own.
        let Some(track) = self
            .tracks
            .get_mut(&id)
            .filter(|t| t.serial == result.ticket.serial && t.phase.busy())
        else {
            self.stats.stale_results += 1;
            return Vec::new();
        };
        track.compute_s += compute_s;
        if track.is_passed(now_s, wheelbase_m) {
            track.pass();
            self.stats.passed += 1;
            return Vec::new();
        }
        if result.ticket.epoch != track.epoch {
            // The estimate or the settings changed while it ran: never published; the
            // change is picked up by the next job.
            self.stats.stale_results += 1;
            let search = match result.outcome {
                Ok(Outcome::Search(search)) => Some(search),
                Ok(Outcome::Preview(..)) => None,
                Err(failure) => failure.search,
            };
            track.stale_back(search);
            return Vec::new();
        }
        let first_miss =
            track.advised == Advised::Nothing && now_s - track.first_seen_s > first_budget_s;
        let search = match result.outcome {
            Ok(Outcome::Search(search)) => search,
            Ok(Outcome::Preview(objective, evaluation, limit)) => {
                track.preview_back(objective);
                if !is_finite_evaluation(&evaluation)
                    || !inside_bounds(&evaluation.point, &self.settings)
                {
                    // Not advisable; the start follows anyway.
                    self.stats.non_finite += 1;
                    return Vec::new();
                }
                if first_miss {
                    self.stats.deadline_misses += 1;
                }
                let advisory = optimised_advisory(
                    track,
                    &self.settings,
                    (0, 1),
                    (&evaluation, limit),
                    now_s,
                    SpeedAdvisory::STATUS_PROVISIONAL,
                    String::new(),
                );
                track.last_objective = evaluation.objective;
                track.last_provisional_s = now_s;
                track.advised = Advised::Optimised { epoch: track.epoch };
                self.count(&advisory);
                return vec![advisory];
            }
            Err(failure) => {
                let reason = format!("optimisation failed: {}", failure.reason);
                return self.fail(id, &reason, now_s, first_miss);
            }
        };
        if let Some(trace) = search.trace().last() {
            if track.traced_generation != Some(trace.generation) {
                track.traced_generation = Some(trace.generation);
                self.traces.push(OptimiserTrace {
                    header: Header {
                        stamp: track.bump.header.stamp,
                        frame_id: track.bump.header.frame_id.clone(),
                    },
                    bump_id: id,
                    generation: u32::try_from(trace.generation).unwrap_or(u32::MAX),
                    best_affinity: trace.best.affinity,
                    best_speed: trace.best.point.speed_mps,
                    best_damping_front: trace.best.point.damping_front_ns_per_m,
                    best_damping_rear: trace.best.point.damping_rear_ns_per_m,
                    mean_affinity: trace.mean_affinity,
                    evaluations: u32::try_from(trace.evaluations).unwrap_or(u32::MAX),
                });
            }
        }
        let best = *search.best();
        if !is_finite_evaluation(&best) || !inside_bounds(&best.point, &self.settings) {
            self.stats.non_finite += 1;
            let reason =
                "optimisation gave no finite result inside the bounds (a diverged simulation?)";
            return self.fail(id, reason, now_s, first_miss);
        }
        // Every result refreshes this field's cache entry, so that bumps detected while it
        // is still being refined start from its best so far.
        self.cache.insert(CacheEntry {
            road: track.road.clone(),
            points: track::solution_points(&search),
        });
        let done = search.is_done().is_some();
        let out_of_time = now_s - track.refine_start_s > budget_s;
        let first = !track.advised_now();
        let improved = best.objective < track.last_objective;
        let progress = (search.generation(), search.evaluations());
        let limit = search.best_limited_by();
        let advisory = if done || out_of_time {
            let (status, reason) = if done {
                (SpeedAdvisory::STATUS_OPTIMAL, String::new())
            } else {
                (
                    SpeedAdvisory::STATUS_PROVISIONAL,
                    budget_reason(budget_s, search.generation()),
                )
            };
            track.search_back(search, true);
            Some(optimised_advisory(
                track,
                &self.settings,
                progress,
                (&best, limit),
                now_s,
                status,
                reason,
            ))
        } else {
            track.search_back(search, false);
            (first || (improved && now_s - track.last_provisional_s >= period_s)).then(|| {
                track.last_provisional_s = now_s;
                optimised_advisory(
                    track,
                    &self.settings,
                    progress,
                    (&best, limit),
                    now_s,
                    SpeedAdvisory::STATUS_PROVISIONAL,
                    String::new(),
                )
            })
        };
        let Some(advisory) = advisory else {
            return Vec::new();
        };
        if first_miss {
            self.stats.deadline_misses += 1;
        }
        track.last_objective = best.objective;
        track.advised = Advised::Optimised { epoch: track.epoch };
        self.count(&advisory);
        vec![advisory]
    }

    /// The current estimate's work failed for `reason`: the track is finished and gets a
    /// FALLBACK.
    fn fail(&mut self, id: u32, reason: &str, now_s: f64, first_miss: bool) -> Vec<SpeedAdvisory> {
        let Some(track) = self.tracks.get_mut(&id) else {
            return Vec::new();
        };
        track.failed();
        self.stats.optimiser_failures += 1;
        self.stats.last_failure = format!("bump {id}: {reason}");
        if first_miss {
            self.stats.deadline_misses += 1;
        }
        let advisory = fallback_advisory(track, &self.settings, &self.cache, now_s, reason);
        track.advised = Advised::Fallback;
        self.count(&advisory);
        vec![advisory]
    }

    /// The traces of the generations completed since the last call (one per generation,
    /// the initial population as generation 0), oldest first.
    pub fn take_traces(&mut self) -> Vec<OptimiserTrace> {
        std::mem::take(&mut self.traces)
    }

    /// The advisories due at `now_s` outside a job's completion, in bump-id order: the final
    /// PROVISIONAL of every search whose budget ran out while it waited (decided by
    /// [`Advisor::next_job`]), and a FALLBACK for every bump without advice whose first
    /// budget has passed (each bump gets at most one).
    pub fn overdue(&mut self, now_s: f64) -> Vec<SpeedAdvisory> {
        let budget_s = self.settings.node.first_advice_budget_s;
        let wheelbase_m = self.settings.vehicle.wheelbase_m;
        let mut out = std::mem::take(&mut self.outbox);
        for track in self.tracks.values_mut() {
            if track.advised == Advised::Nothing
                && !matches!(track.phase, Phase::Passed)
                && !track.is_passed(now_s, wheelbase_m)
                && now_s - track.first_seen_s >= budget_s
            {
                let reason = format!(
                    "no optimisation result within node.first_advice_budget_s ({budget_s} s): conservative advice, refinement continues"
                );
                out.push(fallback_advisory(
                    track,
                    &self.settings,
                    &self.cache,
                    now_s,
                    &reason,
                ));
                track.advised = Advised::Fallback;
                self.stats.fallbacks += 1;
                self.stats.deadline_misses += 1;
            }
        }
        out.sort_by_key(|a| a.bump_id);
        out
    }

    /// The earliest time (s) at which [`Advisor::overdue`] may have something to say.
    pub fn next_deadline_s(&self) -> Option<f64> {
        let budget_s = self.settings.node.first_advice_budget_s;
        self.tracks
            .values()
            .filter(|t| t.advised == Advised::Nothing && !matches!(t.phase, Phase::Passed))
            .map(|t| t.first_seen_s + budget_s)
            .min_by(f64::total_cmp)
    }

    /// At `now_s`: drops the tracks not detected for `node.track_expiry_s`, and stops the
    /// work of every idle field the car has passed (a busy one stops when its job returns).
    pub fn expire(&mut self, now_s: f64) {
        let expiry_s = self.settings.node.track_expiry_s;
        let wheelbase_m = self.settings.vehicle.wheelbase_m;
        let before = self.tracks.len();
        self.tracks.retain(|_, t| now_s - t.last_seen_s <= expiry_s);
        self.stats.dropped_tracks += (before - self.tracks.len()) as u64;
        for track in self.tracks.values_mut() {
            if !track.phase.busy()
                && !matches!(track.phase, Phase::Passed)
                && track.is_passed(now_s, wheelbase_m)
            {
                track.pass();
                self.stats.passed += 1;
            }
        }
    }
}

/// The reason of a final PROVISIONAL: the budget ran out before convergence.
fn budget_reason(budget_s: f64, generations: usize) -> String {
    format!(
        "refinement stopped: node.optimisation_budget_s ({budget_s} s) spent after {generations} generations without convergence"
    )
}

/// The final PROVISIONAL of a finished track whose budget ran out while it waited: its best,
/// which may improve on the last (rate-limited) advisory.
fn budget_advisory(track: &Track, settings: &AdvisorSettings, now_s: f64) -> SpeedAdvisory {
    let Phase::Finished {
        search: Some(search),
    } = &track.phase
    else {
        return fallback_advisory(
            track,
            settings,
            &WarmStartCache::default(),
            now_s,
            "refinement stopped without a result",
        );
    };
    optimised_advisory(
        track,
        settings,
        (search.generation(), search.evaluations()),
        (search.best(), search.best_limited_by()),
        now_s,
        SpeedAdvisory::STATUS_PROVISIONAL,
        budget_reason(settings.node.optimisation_budget_s, search.generation()),
    )
}
