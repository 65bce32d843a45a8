//! The advisor: from detected bump fields to speed and damper advice. Pure: no ROS, no
//! clocks, no threads. Time enters as arguments (seconds on any monotonic clock), and the
//! CPU-heavy part is a [`Job`] that the caller runs where it likes (a worker thread in the
//! node), so that the state is never locked while an optimisation runs.
//!
//! The cycle: [`Advisor::on_detection`] validates a `SpeedBump` (a REJECTED advisory at once
//! if invalid) and records it; [`Advisor::next_job`] hands out the most urgent piece of work
//! (start, re-target or step one bump's optimisation); [`Job::run`] does it;
//! [`Advisor::complete`] takes the result back and says which advisories to publish;
//! [`Advisor::overdue`] gives a FALLBACK for every new bump whose first budget has passed
//! without advice.

use crate::model::{BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle, VehicleError};
use crate::msgs::{Header, OptimiserTrace, SpeedAdvisory, SpeedBump};
use crate::objective::{Evaluation, Objective, ObjectiveConfig, ObjectiveError};
use crate::optimiser::{Bounds, ImmuneConfig, ImmuneOptimiser, OptimiserError, Range};
use crate::params::{Config, NodeConfig};
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use thiserror::Error;

/// Highest plausible ego speed (m/s, 360 km/h): anything above is a sensor fault.
pub const MAX_EGO_SPEED_MPS: f64 = 100.0;

/// Longest `header.frame_id` accepted (bytes): the advisory echoes it, so an absurd one from
/// the wire would be copied into every advisory and run-log record of that bump.
pub const MAX_FRAME_ID_BYTES: usize = 256;

/// Why a detection was rejected: the message field at fault and the rule it breaks.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {reason}")]
pub struct Rejection {
    /// Field name as in the `SpeedBump` message.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

fn reject(field: &'static str, reason: String) -> Rejection {
    Rejection { field, reason }
}

/// The shape of a `SpeedBump.shape` code (`SHAPE_*`), or None for an unknown code.
pub fn shape_of(code: u8) -> Option<BumpShape> {
    match code {
        SpeedBump::SHAPE_TRAPEZOID => Some(BumpShape::Trapezoid),
        SpeedBump::SHAPE_HALF_SINE => Some(BumpShape::HalfSine),
        SpeedBump::SHAPE_RECTANGULAR => Some(BumpShape::Rectangular),
        _ => None,
    }
}

/// Validates a detection against the plausibility limits of `node` and maps it to the road
/// the objective simulates (unevenness from the parameters).
pub fn validate(bump: &SpeedBump, node: &NodeConfig) -> Result<Road, Rejection> {
    // builtin_interfaces/Time keeps nanosec below one second; more is a broken stamp.
    if bump.header.stamp.nanosec >= 1_000_000_000 {
        return Err(reject(
            "header.stamp.nanosec",
            format!("must be below 1e9 ns, got {}", bump.header.stamp.nanosec),
        ));
    }
    if bump.header.frame_id.len() > MAX_FRAME_ID_BYTES {
        return Err(reject(
            "header.frame_id",
            format!(
                "must be at most {MAX_FRAME_ID_BYTES} bytes, got {}",
                bump.header.frame_id.len()
            ),
        ));
    }
    let shape = shape_of(bump.shape).ok_or_else(|| {
        reject(
            "shape",
            format!(
                "unknown shape code {} (expected 0 trapezoid, 1 half-sine, 2 rectangular)",
                bump.shape
            ),
        )
    })?;
    let finite = |field: &'static str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(reject(field, format!("must be a finite number, got {v}")))
        }
    };
    finite("height", bump.height)?;
    if !(bump.height > 0.0 && bump.height <= node.max_height_m) {
        return Err(reject(
            "height",
            format!(
                "must be in (0, {}] m (node.max_height_m), got {}",
                node.max_height_m, bump.height
            ),
        ));
    }
    for (field, v, zero_ok) in [
        ("width", bump.width, false),
        ("spacing", bump.spacing, true),
        ("ramp", bump.ramp, true),
    ] {
        finite(field, v)?;
        let low_ok = if zero_ok { v >= 0.0 } else { v > 0.0 };
        if !(low_ok && v <= node.max_length_m) {
            let low = if zero_ok { "[0" } else { "(0" };
            return Err(reject(
                field,
                format!(
                    "must be in {low}, {}] m (node.max_length_m), got {v}",
                    node.max_length_m
                ),
            ));
        }
    }
    if bump.count > node.max_count {
        return Err(reject(
            "count",
            format!(
                "must be at most {} (node.max_count; 0 = unbounded), got {}",
                node.max_count, bump.count
            ),
        ));
    }
    if bump.count > 0 {
        // The simulated window grows with the field's length (over speed): a long counted
        // field would make every evaluation, and so every job, take minutes.
        let length_m = f64::from(bump.count - 1) * (bump.width + bump.spacing) + bump.width;
        if length_m > node.max_field_length_m {
            return Err(reject(
                "count",
                format!(
                    "field of {} bumps is {length_m} m long (count x (width + spacing)), over node.max_field_length_m ({} m)",
                    bump.count, node.max_field_length_m
                ),
            ));
        }
    }
    finite("distance", bump.distance)?;
    if bump.distance < 0.0 {
        return Err(reject(
            "distance",
            format!(
                "the field starts behind the front axle ({} m)",
                bump.distance
            ),
        ));
    }
    if bump.distance > node.max_distance_m {
        return Err(reject(
            "distance",
            format!(
                "must be at most {} m (node.max_distance_m), got {}",
                node.max_distance_m, bump.distance
            ),
        ));
    }
    finite("ego_speed", bump.ego_speed)?;
    if !(0.0..=MAX_EGO_SPEED_MPS).contains(&bump.ego_speed) {
        return Err(reject(
            "ego_speed",
            format!(
                "must be in [0, {MAX_EGO_SPEED_MPS}] m/s, got {}",
                bump.ego_speed
            ),
        ));
    }
    let confidence = f64::from(bump.confidence);
    if !(confidence.is_finite() && (0.0..=1.0).contains(&confidence)) {
        return Err(reject(
            "confidence",
            format!("must be in [0, 1], got {}", bump.confidence),
        ));
    }
    let road = Road {
        shape,
        height_m: bump.height,
        width_m: bump.width,
        spacing_m: bump.spacing,
        ramp_m: bump.ramp,
        count: bump.count,
        unevenness_amplitude_m: node.unevenness_amplitude_m,
        unevenness_wavelength_m: node.unevenness_wavelength_m,
    };
    // The model's own rules (e.g. ramp ≤ width/2) as the last word.
    road.validate()
        .map_err(|e| reject(e.field, format!("must be {}, got {}", e.rule, e.value)))?;
    Ok(road)
}

/// Constant deceleration (m/s², ≥ 0) that takes the car from `ego_speed_mps` to `speed_mps`
/// within `distance_m`: max(0, (ego² − v²) / (2·distance)). Infinite when braking is needed
/// and no distance is left (the advice cannot be reached).
pub fn required_deceleration_mps2(ego_speed_mps: f64, speed_mps: f64, distance_m: f64) -> f64 {
    let dv2 = ego_speed_mps * ego_speed_mps - speed_mps * speed_mps;
    if dv2 <= 0.0 {
        0.0
    } else if distance_m <= 0.0 {
        f64::INFINITY
    } else {
        dv2 / (2.0 * distance_m)
    }
}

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

/// One solved bump field kept for warm starts.
#[derive(Clone, Debug, PartialEq)]
pub struct CacheEntry {
    /// The field solved.
    pub road: Road,
    /// Its solution: the best point first, then the rest of the final population.
    pub points: Vec<OperatingPoint>,
}

/// Solved bump fields, oldest first, at most `capacity` of them.
#[derive(Clone, Debug, Default)]
pub struct WarmStartCache {
    entries: VecDeque<CacheEntry>,
    capacity: usize,
}

/// How far apart two fields of the same shape are for warm starts: the sum of |ln ratio| of
/// height, width and period (dimensionless; ratios, so that a 10 % change weighs the same at
/// any size, and the period so that a zero spacing is no singularity).
pub fn field_distance(a: &Road, b: &Road) -> f64 {
    let lr = |x: f64, y: f64| (x / y).ln().abs();
    lr(a.height_m, b.height_m) + lr(a.width_m, b.width_m) + lr(a.period_m(), b.period_m())
}

impl WarmStartCache {
    /// An empty cache holding at most `capacity` entries.
    pub fn new(capacity: usize) -> Self {
        Self {
            entries: VecDeque::new(),
            capacity,
        }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Changes the capacity, dropping the oldest entries beyond it.
    pub fn set_capacity(&mut self, capacity: usize) {
        self.capacity = capacity;
        while self.entries.len() > capacity {
            self.entries.pop_front();
        }
    }

    /// Adds a solution; an entry for the same field (same shape, same h, w, d, count) is
    /// replaced; the oldest entry goes when full.
    pub fn insert(&mut self, entry: CacheEntry) {
        if self.capacity == 0 || entry.points.is_empty() {
            return;
        }
        self.entries.retain(|e| {
            !(e.road.shape == entry.road.shape
                && e.road.count == entry.road.count
                && field_distance(&e.road, &entry.road) < 1e-9)
        });
        while self.entries.len() >= self.capacity {
            self.entries.pop_front();
        }
        self.entries.push_back(entry);
    }

    /// Up to `n` seeds for `road`: the points of the same-shape entries, nearest field first.
    pub fn seeds(&self, road: &Road, n: usize) -> Vec<OperatingPoint> {
        let mut near: Vec<(f64, &CacheEntry)> = self
            .entries
            .iter()
            .filter(|e| e.road.shape == road.shape)
            .map(|e| (field_distance(&e.road, road), e))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        near.iter()
            .flat_map(|(_, e)| e.points.iter().copied())
            .take(n)
            .collect()
    }

    /// The conservative point for `shape`: among the best points solved for that shape, the
    /// one with the lowest speed.
    pub fn lowest_optimum(&self, shape: BumpShape) -> Option<OperatingPoint> {
        self.entries
            .iter()
            .filter(|e| e.road.shape == shape)
            .filter_map(|e| e.points.first().copied())
            .min_by(|a, b| a.speed_mps.total_cmp(&b.speed_mps))
    }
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
    /// Bump ids dropped (expired or evicted).
    pub dropped_tracks: u64,
    /// CPU wall time spent in jobs (s).
    pub compute_s: f64,
}

/// The state of one bump id.
struct Track {
    bump: SpeedBump,
    road: Road,
    first_seen_s: f64,
    last_seen_s: f64,
    /// The optimisation; None before it starts and while a job has it.
    search: Option<Box<ImmuneOptimiser>>,
    /// A job for this track is out.
    busy: bool,
    /// Re-targeting to `road` is due.
    retarget: bool,
    started: bool,
    warm_started: bool,
    /// Any advice (fallback included) published.
    advised: bool,
    /// A fallback published (and no optimised advice since).
    fallback_sent: bool,
    /// Nothing more to do until the estimates move.
    finished: bool,
    compute_s: f64,
    last_provisional_s: f64,
    last_objective: f64,
    /// Wall time (same clock as the detections) at which refinement started.
    refine_start_s: f64,
    /// The warm-start preview (the nearest earlier solution evaluated alone) was run or
    /// skipped.
    previewed: bool,
    /// The objective built by the preview, for the start to reuse.
    objective: Option<Arc<Objective>>,
    /// Generation of the last trace handed out.
    traced_generation: Option<usize>,
}

/// Which jobs a worker takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lane {
    /// Only the first advice of new bumps (preview and start).
    FirstAdvice,
    /// Anything, most urgent first.
    Any,
}

/// One piece of CPU work, run without the advisor's state.
pub struct Job {
    id: u32,
    kind: JobKind,
}

enum JobKind {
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
    id: u32,
    outcome: Result<Outcome, String>,
}

enum Outcome {
    /// The optimisation, started or advanced.
    Search(Box<ImmuneOptimiser>),
    /// The nearest earlier solution evaluated on the new road, and that road's objective.
    Preview(Arc<Objective>, Box<Evaluation>),
}

impl Job {
    /// The bump id it works for.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Does the work: builds the objective (one reference simulation) and the optimiser
    /// (its initial population evaluated, in parallel), re-targets it, or steps it one
    /// generation. CPU-heavy: run it off any async runtime.
    pub fn run(self) -> JobResult {
        let start = |objective: Option<Arc<Objective>>,
                     road: Road,
                     seeds: &[OperatingPoint],
                     s: &AdvisorSettings|
         -> Result<Outcome, String> {
            let objective = match objective {
                Some(objective) => objective,
                None => objective_for(road, s).map_err(|e| e.to_string())?,
            };
            ImmuneOptimiser::new(objective, s.bounds, s.immune, seeds)
                .map(|search| Outcome::Search(Box::new(search)))
                .map_err(|e| e.to_string())
        };
        let outcome = match self.kind {
            JobKind::Preview {
                road,
                seed,
                settings,
            } => objective_for(road, &settings)
                .and_then(|objective| {
                    let evaluation = objective.evaluate(&settings.bounds.clamp(&seed))?;
                    Ok(Outcome::Preview(objective, Box::new(evaluation)))
                })
                .map_err(|e| e.to_string()),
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
            } => objective_for(road, &settings)
                .map_err(|e| e.to_string())
                .map(|objective| {
                    search.retarget(objective);
                    Outcome::Search(search)
                }),
            JobKind::Step { mut search } => {
                search.step();
                Ok(Outcome::Search(search))
            }
        };
        JobResult {
            id: self.id,
            outcome,
        }
    }
}

fn objective_for(road: Road, s: &AdvisorSettings) -> Result<Arc<Objective>, ObjectiveError> {
    Objective::new(s.vehicle.clone(), road, s.simulation, s.objective).map(Arc::new)
}

/// Whether two estimates of one field differ by more than `tolerance` (relative) in h, w or d.
fn moved(a: &Road, b: &Road, tolerance: f64) -> bool {
    let rel = |x: f64, y: f64| (x - y).abs() > tolerance * x.abs().max(y.abs()).max(1e-9);
    a.shape != b.shape
        || a.count != b.count
        || rel(a.height_m, b.height_m)
        || rel(a.width_m, b.width_m)
        || rel(a.spacing_m, b.spacing_m)
        || rel(a.ramp_m, b.ramp_m)
}

/// The advisor's state: settings, warm-start cache, one track per bump id, counters.
pub struct Advisor {
    settings: AdvisorSettings,
    cache: WarmStartCache,
    tracks: HashMap<u32, Track>,
    stats: Stats,
    /// One trace per generation completed, until taken.
    traces: Vec<OptimiserTrace>,
}

impl Advisor {
    /// A fresh advisor.
    pub fn new(settings: AdvisorSettings) -> Self {
        let cache = WarmStartCache::new(settings.node.warm_start_cache_size);
        Self {
            settings,
            cache,
            tracks: HashMap::new(),
            stats: Stats::default(),
            traces: Vec::new(),
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &AdvisorSettings {
        &self.settings
    }

    /// Replaces the settings (a parameter changed). Running optimisations go on; new ones
    /// and every advice from now on use the new settings.
    pub fn set_settings(&mut self, settings: AdvisorSettings) {
        self.cache.set_capacity(settings.node.warm_start_cache_size);
        self.settings = settings;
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

    /// Takes one detection at time `now_s` (s). Returns a REJECTED advisory if it is invalid;
    /// otherwise records it (a new id, or a new estimate of a known one) and returns None:
    /// the work follows through [`Advisor::next_job`].
    pub fn on_detection(&mut self, bump: &SpeedBump, now_s: f64) -> Option<SpeedAdvisory> {
        self.stats.detections += 1;
        let road = match validate(bump, &self.settings.node) {
            Ok(road) => road,
            Err(rejection) => {
                self.stats.rejected += 1;
                self.stats.last_rejection = format!("bump {}: {rejection}", bump.id);
                return Some(rejected_advisory(bump, &rejection));
            }
        };
        let tolerance = self.settings.node.retarget_tolerance;
        if let Some(track) = self.tracks.get_mut(&bump.id) {
            let retarget = moved(&track.road, &road, tolerance);
            track.bump = bump.clone();
            track.last_seen_s = now_s;
            if retarget {
                track.road = road;
                if track.started {
                    track.retarget = true;
                    track.finished = false;
                    track.refine_start_s = now_s;
                }
            }
            return None;
        }
        while self.tracks.len() >= self.settings.node.max_tracks.max(1) {
            let oldest = self
                .tracks
                .iter()
                .min_by(|a, b| a.1.last_seen_s.total_cmp(&b.1.last_seen_s))
                .map(|(id, _)| *id);
            match oldest {
                Some(id) => {
                    self.tracks.remove(&id);
                    self.stats.dropped_tracks += 1;
                }
                None => break,
            }
        }
        self.tracks.insert(
            bump.id,
            Track {
                bump: bump.clone(),
                road,
                first_seen_s: now_s,
                last_seen_s: now_s,
                search: None,
                busy: false,
                retarget: false,
                started: false,
                warm_started: false,
                advised: false,
                fallback_sent: false,
                finished: false,
                compute_s: 0.0,
                last_provisional_s: f64::NEG_INFINITY,
                last_objective: f64::INFINITY,
                refine_start_s: now_s,
                previewed: false,
                objective: None,
                traced_generation: None,
            },
        );
        None
    }

    /// Whether some work is waiting.
    pub fn has_work(&self) -> bool {
        self.tracks.values().any(|t| !t.busy && !t.finished)
    }

    /// The most urgent piece of work at `now_s`, taken out of the state: new bumps first
    /// (oldest detection first), then re-targets, then refinement of the bump the car
    /// reaches first. None when there is nothing to do.
    pub fn next_job(&mut self, now_s: f64) -> Option<Job> {
        self.next_job_in(now_s, Lane::Any)
    }

    /// Like [`Advisor::next_job`], restricted to `lane`: a worker on [`Lane::FirstAdvice`]
    /// is never held up by another bump's refinement.
    pub fn next_job_in(&mut self, now_s: f64, lane: Lane) -> Option<Job> {
        let budget_s = self.settings.node.optimisation_budget_s;
        let urgency = |t: &Track| {
            let class = if !t.started {
                0
            } else if t.retarget {
                1
            } else {
                2
            };
            let key = if class == 0 {
                t.first_seen_s
            } else {
                // Time until the car reaches the field at its current speed.
                t.bump.distance / t.bump.ego_speed.max(0.1)
            };
            (class, key)
        };
        let id = self
            .tracks
            .iter()
            .filter(|(_, t)| !t.busy && !t.finished && (lane == Lane::Any || !t.started))
            .min_by(|a, b| {
                let (ca, ka) = urgency(a.1);
                let (cb, kb) = urgency(b.1);
                ca.cmp(&cb).then(ka.total_cmp(&kb))
            })
            .map(|(id, _)| *id)?;
        let settings = Box::new(self.settings.clone());
        let seeds_n = self.settings.node.warm_start_seeds;
        let track = self.tracks.get_mut(&id)?;
        let kind = if !track.started {
            let seeds = self.cache.seeds(&track.road, seeds_n);
            if !track.previewed {
                track.previewed = true;
                if let Some(&seed) = seeds.first() {
                    // Warm: the nearest earlier solution alone on the new road gives a first
                    // advice at the cost of one evaluation, before the population's.
                    track.warm_started = true;
                    track.busy = true;
                    return Some(Job {
                        id,
                        kind: JobKind::Preview {
                            road: track.road.clone(),
                            seed,
                            settings,
                        },
                    });
                }
            }
            track.warm_started = !seeds.is_empty();
            if track.warm_started {
                self.stats.warm_starts += 1;
            } else {
                self.stats.cold_starts += 1;
            }
            JobKind::Start {
                road: track.road.clone(),
                seeds,
                objective: track.objective.take(),
                settings,
            }
        } else if let Some(search) = track.search.take() {
            if track.retarget {
                track.retarget = false;
                if search.is_done().is_some() {
                    // The finished run cannot go on: start anew from its population and the
                    // cache (re-seeded), as a new run on the new estimate.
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
            } else if now_s - track.refine_start_s > budget_s || search.is_done().is_some() {
                // Nothing to step (should have been marked finished): put it back.
                track.search = Some(search);
                track.finished = true;
                return None;
            } else {
                JobKind::Step { search }
            }
        } else {
            // Started but no search (its start failed): nothing to do.
            track.finished = true;
            return None;
        };
        track.busy = true;
        track.started = true;
        Some(Job { id, kind })
    }

    /// Takes a job's result back; `now_s` is the time it finished, `compute_s` its duration
    /// (s). Returns the advisories to publish.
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
        // A track dropped while its job ran: the result is discarded.
        let Some(track) = self.tracks.get_mut(&result.id) else {
            return Vec::new();
        };
        track.busy = false;
        track.compute_s += compute_s;
        let search = match result.outcome {
            Ok(Outcome::Search(search)) => search,
            Ok(Outcome::Preview(objective, evaluation)) => {
                track.objective = Some(objective);
                if !track.advised && now_s - track.first_seen_s > first_budget_s {
                    self.stats.deadline_misses += 1;
                }
                track.last_objective = evaluation.objective;
                track.last_provisional_s = now_s;
                track.advised = true;
                track.fallback_sent = false;
                let advisory = optimised_advisory(
                    track,
                    &self.settings,
                    (0, 1),
                    &evaluation,
                    now_s,
                    SpeedAdvisory::STATUS_PROVISIONAL,
                    String::new(),
                );
                self.stats.provisional += 1;
                if advisory.required_deceleration > self.settings.node.comfortable_deceleration_mps2
                {
                    self.stats.uncomfortable += 1;
                }
                return vec![advisory];
            }
            Err(e) => {
                track.finished = true;
                self.stats.optimiser_failures += 1;
                self.stats.last_failure = format!("bump {}: {e}", result.id);
                let reason = format!("optimisation failed: {e}");
                let advisory =
                    fallback_advisory(track, &self.settings, &self.cache, now_s, &reason);
                track.advised = true;
                track.fallback_sent = true;
                self.stats.fallbacks += 1;
                return vec![advisory];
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
                    bump_id: result.id,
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
        let done = search.is_done().is_some();
        let first = !track.advised || track.fallback_sent;
        if !track.advised && now_s - track.first_seen_s > first_budget_s {
            self.stats.deadline_misses += 1;
        }
        let out_of_time = now_s - track.refine_start_s > budget_s;
        let improved = best.objective < track.last_objective;
        let mut out = Vec::new();
        // Every result refreshes this field's cache entry, so that bumps detected while it
        // is still being refined start from its best so far.
        let mut points = vec![best.point];
        points.extend(search.population().into_iter().filter(|p| *p != best.point));
        self.cache.insert(CacheEntry {
            road: track.road.clone(),
            points,
        });
        if done || out_of_time {
            track.finished = true;
            let (status, reason) = if done {
                (SpeedAdvisory::STATUS_OPTIMAL, String::new())
            } else {
                (
                    SpeedAdvisory::STATUS_PROVISIONAL,
                    format!(
                        "refinement stopped: node.optimisation_budget_s ({budget_s} s) spent after {} generations without convergence",
                        search.generation()
                    ),
                )
            };
            out.push(optimised_advisory(
                track,
                &self.settings,
                (search.generation(), search.evaluations()),
                &best,
                now_s,
                status,
                reason,
            ));
        } else if first || (improved && now_s - track.last_provisional_s >= period_s) {
            track.last_provisional_s = now_s;
            out.push(optimised_advisory(
                track,
                &self.settings,
                (search.generation(), search.evaluations()),
                &best,
                now_s,
                SpeedAdvisory::STATUS_PROVISIONAL,
                String::new(),
            ));
        }
        track.last_objective = best.objective;
        if !out.is_empty() {
            track.advised = true;
            track.fallback_sent = false;
        }
        track.search = Some(search);
        for a in &out {
            match a.status {
                SpeedAdvisory::STATUS_OPTIMAL => self.stats.optimal += 1,
                _ => self.stats.provisional += 1,
            }
            if a.required_deceleration > self.settings.node.comfortable_deceleration_mps2 {
                self.stats.uncomfortable += 1;
            }
        }
        out
    }

    /// The traces of the generations completed since the last call (one per generation,
    /// the initial population as generation 0), oldest first.
    pub fn take_traces(&mut self) -> Vec<OptimiserTrace> {
        std::mem::take(&mut self.traces)
    }

    /// FALLBACK advisories for every bump without advice whose first budget has passed at
    /// `now_s` (each bump gets at most one).
    pub fn overdue(&mut self, now_s: f64) -> Vec<SpeedAdvisory> {
        let budget_s = self.settings.node.first_advice_budget_s;
        let mut out = Vec::new();
        for track in self.tracks.values_mut() {
            if !track.advised && now_s - track.first_seen_s >= budget_s {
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
                track.advised = true;
                track.fallback_sent = true;
                self.stats.fallbacks += 1;
                self.stats.deadline_misses += 1;
            }
        }
        out
    }

    /// The earliest time (s) at which [`Advisor::overdue`] may have something to say.
    pub fn next_deadline_s(&self) -> Option<f64> {
        let budget_s = self.settings.node.first_advice_budget_s;
        self.tracks
            .values()
            .filter(|t| !t.advised)
            .map(|t| t.first_seen_s + budget_s)
            .min_by(f64::total_cmp)
    }

    /// Drops the tracks not detected for `node.track_expiry_s` at `now_s`.
    pub fn expire(&mut self, now_s: f64) {
        let expiry_s = self.settings.node.track_expiry_s;
        let before = self.tracks.len();
        self.tracks.retain(|_, t| now_s - t.last_seen_s <= expiry_s);
        self.stats.dropped_tracks += (before - self.tracks.len()) as u64;
    }
}

/// The distance left to the field at `now_s`, dead-reckoned from the last detection at the
/// ego speed then (m, ≥ 0).
fn distance_now_m(track: &Track, now_s: f64) -> f64 {
    (track.bump.distance - track.bump.ego_speed * (now_s - track.last_seen_s).max(0.0)).max(0.0)
}

/// Clamps a point into the bounds (whose speed maximum is already the road limit).
fn safe_point(p: &OperatingPoint, settings: &AdvisorSettings) -> OperatingPoint {
    let p = settings.bounds.clamp(p);
    // NaN survives clamp; a NaN coordinate becomes its bound's minimum (the cautious end).
    let fix = |x: f64, r: Range| if x.is_finite() { x } else { r.min };
    OperatingPoint {
        speed_mps: fix(p.speed_mps, settings.bounds.speed_mps),
        damping_front_ns_per_m: fix(
            p.damping_front_ns_per_m,
            settings.bounds.damping_front_ns_per_m,
        ),
        damping_rear_ns_per_m: fix(
            p.damping_rear_ns_per_m,
            settings.bounds.damping_rear_ns_per_m,
        ),
    }
}

fn base_advisory(bump: &SpeedBump, status: u8, reason: String) -> SpeedAdvisory {
    SpeedAdvisory {
        header: Header {
            stamp: bump.header.stamp,
            frame_id: bump.header.frame_id.clone(),
        },
        bump_id: bump.id,
        status,
        reason,
        distance_to_bump: if bump.distance.is_finite() {
            bump.distance
        } else {
            0.0
        },
        ..SpeedAdvisory::default()
    }
}

/// The REJECTED advisory for an invalid detection: no advice (speed and dampings 0), the
/// reason names the field.
pub fn rejected_advisory(bump: &SpeedBump, rejection: &Rejection) -> SpeedAdvisory {
    base_advisory(
        bump,
        SpeedAdvisory::STATUS_REJECTED,
        format!("invalid input: {rejection}"),
    )
}

fn with_point(
    mut a: SpeedAdvisory,
    track: &Track,
    p: &OperatingPoint,
    now_s: f64,
) -> SpeedAdvisory {
    a.speed = p.speed_mps;
    a.damping_front = p.damping_front_ns_per_m;
    a.damping_rear = p.damping_rear_ns_per_m;
    a.distance_to_bump = distance_now_m(track, now_s);
    a.required_deceleration =
        required_deceleration_mps2(track.bump.ego_speed, p.speed_mps, a.distance_to_bump);
    a.compute_time = track.compute_s;
    a.warm_started = track.warm_started;
    a
}

fn fallback_advisory(
    track: &Track,
    settings: &AdvisorSettings,
    cache: &WarmStartCache,
    now_s: f64,
    reason: &str,
) -> SpeedAdvisory {
    let n = &settings.node;
    let (point, rule) = match cache.lowest_optimum(track.road.shape) {
        Some(p) => (
            p,
            format!("lowest optimal speed seen for {}", track.road.shape),
        ),
        None => (
            OperatingPoint {
                speed_mps: n.fallback_speed_mps,
                damping_front_ns_per_m: n.fallback_damping_ns_per_m,
                damping_rear_ns_per_m: n.fallback_damping_ns_per_m,
            },
            "node.fallback_speed_mps / node.fallback_damping_ns_per_m".to_string(),
        ),
    };
    let point = safe_point(&point, settings);
    let mut a = base_advisory(
        &track.bump,
        SpeedAdvisory::STATUS_FALLBACK,
        format!("{reason} (rule: {rule})"),
    );
    a.objective = 0.0;
    a.improvement = 0.0;
    with_point(a, track, &point, now_s)
}

fn optimised_advisory(
    track: &Track,
    settings: &AdvisorSettings,
    (generations, evaluations): (usize, u64),
    best: &Evaluation,
    now_s: f64,
    status: u8,
    reason: String,
) -> SpeedAdvisory {
    let point = safe_point(&best.point, settings);
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let mut a = base_advisory(&track.bump, status, reason);
    a.objective = finite(best.objective);
    a.improvement = finite(1.0 - best.objective);
    let rms = &best.metrics.rms;
    a.rms_body_displacement_m = finite(rms.body_displacement_m);
    a.rms_deflection_front_m = finite(rms.deflection_front_m);
    a.rms_deflection_rear_m = finite(rms.deflection_rear_m);
    a.rms_tyre_load_front_n = finite(rms.tyre_load_front_n);
    a.rms_tyre_load_rear_n = finite(rms.tyre_load_rear_n);
    a.rms_body_acceleration_mps2 = finite(rms.body_acceleration_mps2);
    a.wheel_lift = best.metrics.wheel_lift;
    a.generations = u32::try_from(generations).unwrap_or(u32::MAX);
    a.evaluations = u32::try_from(evaluations).unwrap_or(u32::MAX);
    with_point(a, track, &point, now_s)
}
