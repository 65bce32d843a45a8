//! Several runs integrated at once: one operating point per lane, the state stored as
//! structure-of-arrays so that the compiler turns each line of the derivative into SIMD
//! instructions, and the lanes' independent dependency chains hide each other's latency.
//!
//! Each lane computes exactly what [`super::simulate`] computes for its point, operation for
//! operation: the results agree with the one-point path to rounding (tested against the
//! straightforward path to 1e-9 relative in `tests/model.rs`).

// Loops over a lane index that address several arrays at once are the structure-of-arrays
// idiom the vectoriser turns into SIMD; iterator chains over zipped arrays obscure it. The
// helpers of the step loop are plain loops and `#[inline(always)]`: closures (as in
// `std::array::from_fn`) are not inlined there, so they would run as separate functions
// compiled for the baseline instruction set.
#![allow(clippy::needless_range_loop)]

use super::comfort::{ComfortAccumulator, HeldRide, RideSample, RideSoFar};
use super::dynamics::{
    small_angle_polynomial, small_angle_sin_cos, HalfCar, SmallAngleTrig, Suspension,
    SMALL_ANGLE_LIMIT_RAD,
};
use super::metrics::{Figures, Metrics, RmsAccumulator, RmsLanes, RmsSample};
use super::road::{with_profile, BumpProfile, LaneInputs, LaneSampler, Road, RoadSampler};
use super::simulation::{check_run, OperatingPoint, SimulationConfig, SimulationError};
use super::steady::{SteadyWatch, Tally};
use super::vehicle::{with_powers, Power, Vehicle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};
use thiserror::Error;

/// Points per batch. Eight f64 lanes fill two AVX2 registers and give enough independent work
/// to hide the latency of the square roots.
pub const LANES: usize = 8;

type Lanes = [f64; LANES];

/// Road inputs of every lane at one instant.
type BatchInputs = LaneInputs<LANES>;

/// Forces and deflections of every lane (see [`super::dynamics::Forces`]).
#[derive(Clone, Copy)]
struct BatchForces {
    tyre_front: Lanes,
    tyre_rear: Lanes,
    deflection_front: Lanes,
    deflection_rear: Lanes,
    /// sin θ and cos θ of the state's pitch, as the derivative computed them; the comfort
    /// figures reuse them (the same values `small_angle_sin_cos` gives).
    pitch_sin: Lanes,
    pitch_cos: Lanes,
}

/// The half-car with one damper setting per lane: everything but the damping is shared.
struct BatchCar<PT: Power, PS: Power> {
    /// The car of lane 0; its dampers are replaced lane by lane.
    car: HalfCar<PT, PS, SmallAngleTrig>,
    /// Each lane's rebound damping (N s/m), front and rear; compression damping is ρ times it.
    rebound: (Lanes, Lanes),
}

type BatchState = [Lanes; 8];

impl<PT: Power, PS: Power> BatchCar<PT, PS> {
    /// The car with every lane's dampers those of `point` (a lane's are set again when it
    /// takes a run: [`BatchCar::set_lane`]).
    fn new(
        vehicle: &Vehicle,
        point: &OperatingPoint,
        tyre_powers: (PT, PT),
        spring_powers: (PS, PS),
    ) -> Self {
        let (front, rear) = (point.damping_front_ns_per_m, point.damping_rear_ns_per_m);
        let mut car = Self {
            car: HalfCar::new(vehicle, front, rear, tyre_powers, spring_powers),
            rebound: ([0.0; LANES], [0.0; LANES]),
        };
        for l in 0..LANES {
            car.set_lane(l, point);
        }
        car
    }

    /// Lane `l` with the dampers of `point`.
    fn set_lane(&mut self, l: usize, point: &OperatingPoint) {
        self.rebound.0[l] = point.damping_front_ns_per_m;
        self.rebound.1[l] = point.damping_rear_ns_per_m;
    }

    /// ẋ = f(x, road) for every lane, the same arithmetic as `HalfCar::derivative`.
    #[inline(always)]
    fn derivative(&self, x: &BatchState, road: &BatchInputs) -> (BatchState, BatchForces) {
        let mut d = [[0.0; LANES]; 8];
        let mut forces = BatchForces {
            tyre_front: [0.0; LANES],
            tyre_rear: [0.0; LANES],
            deflection_front: [0.0; LANES],
            deflection_rear: [0.0; LANES],
            pitch_sin: [0.0; LANES],
            pitch_cos: [0.0; LANES],
        };
        let c = &self.car;
        let (l_f, l_r) = (c.cg_to_front_m, c.cg_to_rear_m);
        // Pitch trigonometry first, branch-free so that it vectorises; a lane past the
        // polynomial's range (never seen in practice) is redone with libm.
        let mut sin = [0.0; LANES];
        let mut cos = [0.0; LANES];
        for l in 0..LANES {
            (sin[l], cos[l]) = small_angle_polynomial(x[2][l]);
        }
        let mut large = false;
        for l in 0..LANES {
            large |= x[2][l].abs() >= SMALL_ANGLE_LIMIT_RAD;
        }
        if large {
            for l in 0..LANES {
                (sin[l], cos[l]) = small_angle_sin_cos(x[2][l]);
            }
        }
        for l in 0..LANES {
            let (x_b, v_b, omega) = (x[0][l], x[1][l], x[3][l]);
            let (x_f, v_f, x_r, v_r) = (x[4][l], x[5][l], x[6][l], x[7][l]);
            let (sin, cos) = (sin[l], cos[l]);
            let z_bf = x_b - l_f * sin;
            let z_br = x_b + l_r * sin;
            let zdot_bf = v_b - l_f * cos * omega;
            let zdot_br = v_b + l_r * cos * omega;

            let front = Suspension {
                rebound_damping_ns_per_m: self.rebound.0[l],
                ..c.front_suspension
            };
            let rear = Suspension {
                rebound_damping_ns_per_m: self.rebound.1[l],
                ..c.rear_suspension
            };
            let f_f2 = front.force_n(x_f - z_bf, v_f - zdot_bf);
            let f_r2 = rear.force_n(x_r - z_br, v_r - zdot_br);
            let f_f1 = c
                .front_tyre
                .force_n(road.y_front_m[l] - x_f, road.ydot_front_mps[l] - v_f);
            let f_r1 = c
                .rear_tyre
                .force_n(road.y_rear_m[l] - x_r, road.ydot_rear_mps[l] - v_r);

            let g = c.gravity_mps2;
            d[0][l] = v_b;
            d[1][l] = (f_f2 + f_r2) * c.inv_body_mass - g;
            d[2][l] = omega;
            d[3][l] = cos * (l_r * f_r2 - l_f * f_f2) * c.inv_pitch_inertia;
            d[4][l] = v_f;
            d[5][l] = (f_f1 - f_f2) * c.inv_front_wheel_mass - g;
            d[6][l] = v_r;
            d[7][l] = (f_r1 - f_r2) * c.inv_rear_wheel_mass - g;
            forces.tyre_front[l] = f_f1;
            forces.tyre_rear[l] = f_r1;
            forces.deflection_front[l] = z_bf - x_f;
            forces.deflection_rear[l] = z_br - x_r;
        }
        forces.pitch_sin = sin;
        forces.pitch_cos = cos;
        (d, forces)
    }
}

/// x + k·h, lane by lane.
#[inline(always)]
fn axpy(x: &BatchState, k: &BatchState, h: f64) -> BatchState {
    let mut out = [[0.0; LANES]; 8];
    // One flat loop over the 64 values: as a nest over (state, lane), some builds vectorised
    // across the states, gathering every vector from eight rows.
    let (o, x, k) = (out.as_flattened_mut(), x.as_flattened(), k.as_flattened());
    for j in 0..8 * LANES {
        o[j] = x[j] + k[j] * h;
    }
    out
}

/// The RK4 update x += (k1 + 2 k2 + 2 k3 + k4) · h/6, lane by lane, as one flat loop (see
/// [`axpy`]).
#[inline(always)]
fn rk4_update(x: &mut BatchState, k: [&BatchState; 4], sixth: f64) {
    let x = x.as_flattened_mut();
    let (k1, k2) = (k[0].as_flattened(), k[1].as_flattened());
    let (k3, k4) = (k[2].as_flattened(), k[3].as_flattened());
    for j in 0..8 * LANES {
        x[j] += (k1[j] + (k2[j] + k3[j]) * 2.0 + k4[j]) * sixth;
    }
}

/// Simulates every point and returns its metrics (or why it cannot be simulated), in order.
/// The same results as calling [`super::simulate`] on each point.
pub fn simulate_batch(
    vehicle: &Vehicle,
    road: &Road,
    points: &[OperatingPoint],
    config: &SimulationConfig,
) -> Vec<Result<Metrics, SimulationError>> {
    let none = vec![f64::INFINITY; points.len()];
    simulate_batch_below(
        vehicle,
        road,
        points,
        config,
        Figures::Comfort,
        &NoBound,
        &none,
    )
    .into_iter()
    .map(|r| r.map(|m| m.expect("an infinite threshold never abandons a run")))
    .collect()
}

/// A rule that proves from a run's first samples how low its final objective can still be,
/// so that a run that cannot beat its threshold is abandoned. The bound must hold exactly, in
/// floating point: a run is only abandoned when it provably loses.
pub trait RunBound: Sync {
    /// A lower bound of the objective of the run at `speed_mps` that will have taken
    /// `total_samples` samples, given its rms sums and comfort and safety so far.
    fn lower_bound(
        &self,
        speed_mps: f64,
        rms: &RmsAccumulator,
        total_samples: u64,
        ride: &RideSoFar,
    ) -> f64;
}

/// The bound that proves nothing: every run goes to the end.
pub struct NoBound;

impl RunBound for NoBound {
    fn lower_bound(&self, _: f64, _: &RmsAccumulator, _: u64, _: &RideSoFar) -> f64 {
        f64::NEG_INFINITY
    }
}

/// Steps between two checks of the cutoff.
const CUTOFF_CHECK_STEPS: u64 = 512;

/// Samples the batch's comfort accumulator holds back and takes at once (see [`HeldRide`]):
/// measured here, 16 gave about the same as 32, and 8 less (BENCHMARKS.md, session 8).
const HELD_SAMPLES: usize = 32;

/// [`simulate_batch`] with a cutoff: `Ok(None)` for a run abandoned because `bound` proves
/// that its objective would exceed its entry of `thresholds` (+∞ never abandons). Whether a
/// run is abandoned depends on that run alone (the check falls on the same steps in any
/// batch), so results do not depend on the batching. `figures` says whether the comfort and
/// safety figures are computed; with [`Figures::Paper`] they are left at their defaults and
/// `bound` must not read them.
pub fn simulate_batch_below<R: RunBound>(
    vehicle: &Vehicle,
    road: &Road,
    points: &[OperatingPoint],
    config: &SimulationConfig,
    figures: Figures,
    bound: &R,
    thresholds: &[f64],
) -> Vec<Result<Option<Metrics>, SimulationError>> {
    let run = match figures {
        Figures::Comfort => simulate_batch_with::<R, true>,
        Figures::Paper => simulate_batch_with::<R, false>,
    };
    run(
        config.kernel.kernel(),
        vehicle,
        road,
        points,
        config,
        bound,
        thresholds,
    )
}

/// The instruction sets the batch loop is compiled for; the best one present is chosen at
/// run time. Every kernel does the same arithmetic in the same order (no fused multiply-add
/// is enabled), so all give the same results.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The target's baseline (SSE2 on x86_64: 2 lanes of f64 per instruction).
    Baseline,
    /// AVX2 (4 lanes per instruction).
    Avx2,
    /// AVX-512 F, VL and DQ (8 lanes, one register per quantity). On a Zen 5 (AMD EPYC, CPU
    /// family 26) it takes 38-41 % less time than AVX2 (BENCHMARKS.md, session 14). On the
    /// Skylake-SP Xeon of sessions 9 and 12 an AVX-512 kernel was no faster than AVX2, but
    /// that was before the rms sums stopped vectorising across their six quantities
    /// ([`crate::model::metrics::RmsLanes::observe`]); it has not been measured there since.
    Avx512,
}

impl Kernel {
    /// Every kernel compiled in, baseline first.
    pub const ALL: [Kernel; 3] = [Kernel::Baseline, Kernel::Avx2, Kernel::Avx512];

    /// Every kernel this processor can run, baseline first.
    pub fn available() -> Vec<Kernel> {
        Kernel::ALL
            .into_iter()
            .filter(|k| k.is_available())
            .collect()
    }

    /// Whether this processor can run the kernel.
    pub fn is_available(self) -> bool {
        match self {
            Kernel::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The widest kernel this processor can run.
    pub fn best() -> Kernel {
        // Detected once: the feature checks are cached by std, but the order is fixed here.
        *Kernel::available().last().unwrap_or(&Kernel::Baseline)
    }

    /// The kernel's name in parameters and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Baseline => "baseline",
            Kernel::Avx2 => "avx2",
            Kernel::Avx512 => "avx512",
        }
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which kernel the batch path runs: `auto` (the default, [`Kernel::best`]) or one kernel by
/// name. Every kernel gives the same results bit for bit, so the choice sets only the speed:
/// it is there to compare them on one machine (where, say, 512-bit work lowers the clock).
/// A kernel this processor cannot run is refused by the parameters
/// ([`KernelChoice::check`]); where one reaches the batch path anyway, the best one runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct KernelChoice(pub Option<Kernel>);

/// A kernel name that is none of `auto`, `baseline`, `avx2` and `avx512`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown batch kernel {0:?} (expected auto, baseline, avx2 or avx512)")]
pub struct UnknownKernel(pub String);

/// A kernel asked for that this processor cannot run.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("the {kernel} batch kernel cannot run on this processor (it can run: auto, {available})")]
pub struct KernelUnavailable {
    /// The kernel asked for.
    pub kernel: Kernel,
    /// The kernels it can run, by name.
    pub available: String,
}

impl KernelChoice {
    /// The kernel that runs: the one chosen if this processor can run it, else the best.
    pub fn kernel(self) -> Kernel {
        self.0
            .filter(|k| k.is_available())
            .unwrap_or_else(Kernel::best)
    }

    /// Whether this processor can run the choice.
    pub fn check(self) -> Result<(), KernelUnavailable> {
        match self.0 {
            Some(kernel) if !kernel.is_available() => Err(KernelUnavailable {
                kernel,
                available: Kernel::available()
                    .iter()
                    .map(|k| k.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
            _ => Ok(()),
        }
    }
}

impl std::str::FromStr for KernelChoice {
    type Err = UnknownKernel;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "auto" {
            return Ok(KernelChoice(None));
        }
        Kernel::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .map(|k| KernelChoice(Some(k)))
            .ok_or_else(|| UnknownKernel(s.to_string()))
    }
}

impl std::fmt::Display for KernelChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0.map_or("auto", Kernel::name))
    }
}

impl TryFrom<String> for KernelChoice {
    type Error = UnknownKernel;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<KernelChoice> for String {
    fn from(choice: KernelChoice) -> String {
        choice.to_string()
    }
}

/// [`simulate_batch`] on the given kernel (falling back to the baseline one if the processor
/// lacks it), with or without the comfort figures (`comfort` = false leaves them zero): for
/// the tests that compare kernels and the benchmarks that price the comfort figures.
#[doc(hidden)]
pub fn simulate_batch_on(
    kernel: Kernel,
    comfort: bool,
    vehicle: &Vehicle,
    road: &Road,
    points: &[OperatingPoint],
    config: &SimulationConfig,
) -> Vec<Result<Metrics, SimulationError>> {
    let kernel = if kernel.is_available() {
        kernel
    } else {
        Kernel::Baseline
    };
    let none = vec![f64::INFINITY; points.len()];
    let run = if comfort {
        simulate_batch_with::<NoBound, true>
    } else {
        simulate_batch_with::<NoBound, false>
    };
    run(kernel, vehicle, road, points, config, &NoBound, &none)
        .into_iter()
        .map(|r| r.map(|m| m.expect("an infinite threshold never abandons a run")))
        .collect()
}

/// One run handed to the lanes: its point, its cutoff threshold and its window.
#[derive(Clone, Copy, Debug)]
struct Job {
    /// Its position in the caller's list.
    index: usize,
    point: OperatingPoint,
    threshold: f64,
    window_s: f64,
    steps: u64,
}

/// The runs still to start, shared by the workers: each lane that comes free takes the next.
struct JobQueue<'a> {
    jobs: &'a [Job],
    next: AtomicUsize,
}

impl JobQueue<'_> {
    fn take(&self) -> Option<&Job> {
        self.jobs.get(self.next.fetch_add(1, Ordering::Relaxed))
    }
}

/// [`simulate_batch_below`] on `kernel` (which the caller has checked is available);
/// `COMFORT` = false skips the comfort accumulator ([`Figures::Paper`]).
///
/// The valid points are queued longest run first, and as many workers as there are threads
/// (and batches' worth of runs) each keep [`LANES`] lanes busy: a lane whose run ends (or is
/// abandoned) takes the next run from the queue. A lane computes its run exactly as it would
/// alone in a fresh batch, so neither the queue's order, nor the other lanes, nor the thread
/// count changes any result.
fn simulate_batch_with<R: RunBound, const COMFORT: bool>(
    kernel: Kernel,
    vehicle: &Vehicle,
    road: &Road,
    points: &[OperatingPoint],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64],
) -> Vec<Result<Option<Metrics>, SimulationError>> {
    let checks: Vec<_> = points
        .iter()
        .map(|p| check_run(vehicle, road, p, config))
        .collect();
    let mut jobs: Vec<Job> = points
        .iter()
        .zip(&checks)
        .enumerate()
        .filter(|(_, (_, check))| check.is_ok())
        .map(|(index, (point, _))| {
            let window_s = config.window_s(road, point.speed_mps, vehicle.wheelbase_m);
            Job {
                index,
                point: *point,
                threshold: thresholds.get(index).copied().unwrap_or(f64::INFINITY),
                window_s,
                steps: config.steps(window_s),
            }
        })
        .collect();
    // Longest first (stable), and of equal windows those that cannot be abandoned: the runs
    // still going when the queue is empty are then short ones.
    jobs.sort_by(|a, b| {
        let may_stop = |j: &Job| j.threshold < f64::INFINITY;
        b.steps.cmp(&a.steps).then(may_stop(a).cmp(&may_stop(b)))
    });
    let queue = JobQueue {
        jobs: &jobs,
        next: AtomicUsize::new(0),
    };
    let workers = rayon::current_num_threads().min(jobs.len().div_ceil(LANES));
    let worker = |_| {
        with_profile!(road, |bump| {
            // Table 2's exponents in their square-root forms, any other by `powf` (see
            // `with_powers!`: fewer copies of the kernels to compile).
            with_powers!(only FiveQuarters => PowFiveQuarters, vehicle.front_tyre, vehicle.rear_tyre, |tyres| {
                with_powers!(only ThreeHalves => PowThreeHalves, vehicle.front_spring, vehicle.rear_spring, |springs| {
                    let sampler = road.sampler_with(bump, jobs[0].point.speed_mps, vehicle.wheelbase_m);
                    let batch = Batch {
                        vehicle,
                        road,
                        car: BatchCar::new(vehicle, &jobs[0].point, tyres, springs),
                        sampler,
                        config,
                        bound,
                        queue: &queue,
                    };
                    run_batch_on::<_, _, _, _, COMFORT>(kernel, batch)
                })
            })
        })
    };
    // One batch's worth runs on the caller's thread: no hand-over to the pool.
    let finished: Vec<(usize, Option<Metrics>)> = match workers {
        0 => Vec::new(),
        1 => worker(0),
        _ => (0..workers).into_par_iter().flat_map_iter(worker).collect(),
    };
    let mut metrics: Vec<Option<Metrics>> = vec![None; points.len()];
    for (index, m) in finished {
        metrics[index] = m;
    }
    checks
        .into_iter()
        .zip(metrics)
        .map(|(check, m)| check.map(|_| m))
        .collect()
}

/// What one worker's batch loop runs on: the vehicle and road, its lanes' car, the road's
/// sampler, the configuration, the cutoff rule and the queue its lanes take runs from.
struct Batch<'a, PT: Power, PS: Power, B: BumpProfile, R: RunBound> {
    vehicle: &'a Vehicle,
    road: &'a Road,
    car: BatchCar<PT, PS>,
    sampler: RoadSampler<B>,
    config: &'a SimulationConfig,
    bound: &'a R,
    queue: &'a JobQueue<'a>,
}

/// [`run_batch`] compiled for `kernel`'s instruction set. The arithmetic is the same in
/// every kernel, so the results are too (no fused multiply-add is enabled).
fn run_batch_on<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
    kernel: Kernel,
    batch: Batch<PT, PS, B, R>,
) -> Vec<(usize, Option<Metrics>)> {
    #[cfg(target_arch = "x86_64")]
    if kernel.is_available() {
        // SAFETY (both calls): `Kernel::is_available` has found the processor's support for
        // the kernel's instruction set.
        match kernel {
            Kernel::Avx512 => return unsafe { run_batch_avx512::<_, _, _, _, COMFORT>(batch) },
            Kernel::Avx2 => return unsafe { run_batch_avx2::<_, _, _, _, COMFORT>(batch) },
            Kernel::Baseline => {}
        }
    }
    let _ = kernel;
    run_batch::<_, _, _, _, COMFORT>(batch)
}

/// Defines `$name`: [`run_batch`] compiled with the target features `$features`.
macro_rules! kernel_with_features {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
            batch: Batch<PT, PS, B, R>,
        ) -> Vec<(usize, Option<Metrics>)> {
            run_batch::<_, _, _, _, COMFORT>(batch)
        }
    };
}

kernel_with_features!(run_batch_avx2, "avx2");
kernel_with_features!(run_batch_avx512, "avx512f,avx512vl,avx512dq");

/// A lane of the batch: free, or running one job.
// Eight of these live in one array for the batch's lifetime: boxing the large variant would
// only add an allocation per run.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
enum Lane {
    /// No run: its arithmetic goes on, unread, until it is given one.
    Free,
    /// Running `job`.
    Running {
        job: Job,
        /// Where the run ends: its window's step count, or earlier if it settled.
        stop_at: u64,
        /// The steady-state shortcut's watch, if it applies.
        watch: Option<SteadyWatch>,
    },
}

/// Which lanes run a job, and the steps from now until the first step after which some
/// running lane has bookkeeping to do: its run's end, a cutoff check (for a run that can be
/// abandoned) or its steady-state watch's next block end, each lane at `taken` steps so far
/// (`u64::MAX` when no lane runs). The per-lane pass after a step finds nothing to do before
/// then, so [`run_batch`] skips it. Both change only where a lane starts or ends.
fn lane_schedule(lanes: &[Lane; LANES], taken: &[u64; LANES]) -> ([bool; LANES], u64) {
    let mut running = [false; LANES];
    let mut next = u64::MAX;
    for ((lane, &taken), running) in lanes.iter().zip(taken).zip(&mut running) {
        if let Lane::Running {
            job,
            stop_at,
            watch,
        } = lane
        {
            *running = true;
            next = next.min(stop_at - taken);
            if job.threshold < f64::INFINITY {
                next = next.min(CUTOFF_CHECK_STEPS - taken % CUTOFF_CHECK_STEPS);
            }
            if let Some(w) = watch {
                next = next.min(w.next_due().saturating_sub(taken));
            }
        }
    }
    (running, next)
}

/// The batch integration loop: each lane runs jobs from `queue`, one after another, every run
/// from rest and sampled over its own window; returns each job's index and metrics (`None`
/// for a run abandoned because `bound` proved it exceeds its threshold).
///
/// A lane's state changes in two places only: at a restart point, where a free lane takes a
/// run (or finishes at once one that has no step or loses on its speed alone), and after a
/// step, where a running lane ends or is abandoned. Restart points are where the road sampler
/// can restart a lane, every [`LaneSampler::RESYNC`] stages (32 steps: a free lane waits 31
/// steps at most).
#[inline(always)]
fn run_batch<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
    batch: Batch<PT, PS, B, R>,
) -> Vec<(usize, Option<Metrics>)> {
    let Batch {
        vehicle,
        road: road_spec,
        mut car,
        sampler,
        config,
        bound,
        queue,
    } = batch;
    let dt = config.dt_s;
    let half = 0.5 * dt;
    let static_front = vehicle.static_tyre_load_front_n;
    let static_rear = vehicle.static_tyre_load_rear_n;
    let mut road = LaneSampler::new(&sampler, [sampler.speed(); LANES], half);
    let mut acc = RmsLanes::<LANES>::default();
    let mut ride = HeldRide::<LANES, HELD_SAMPLES>::new(
        ComfortAccumulator::<LANES>::new(config.seats, dt)
            .with_tyre_forces(static_front, static_rear),
    );
    let mut lanes_state = [Lane::Free; LANES];
    // Each lane's steps since its run started (an integer, exact in f64: its time is
    // `elapsed · dt`, as in a fresh batch's `step as f64 · dt`).
    let mut elapsed: Lanes = [0.0; LANES];
    // The same count as an integer (converting the f64 each step would cost more).
    let mut taken = [0u64; LANES];
    let mut x: BatchState = [[0.0; LANES]; 8];
    let mut k1: BatchState = [[0.0; LANES]; 8];
    let mut out = Vec::new();
    let mut queue_empty = false;
    // Which lanes run, and steps until the per-lane pass after a step has work.
    let (mut active, mut steps_to_event) = lane_schedule(&lanes_state, &taken);

    let loses = |acc: &RmsLanes<LANES>, ride: &ComfortAccumulator<LANES>, l: usize, job: &Job| {
        job.threshold < f64::INFINITY
            && bound.lower_bound(
                job.point.speed_mps,
                &acc.lane(l),
                job.steps,
                &ride.so_far(l),
            ) > job.threshold
    };

    loop {
        if !queue_empty && road.can_restart() {
            // Free lanes take the next runs: each from rest, at its own t = 0.
            let mut started = [false; LANES];
            let mut first = LaneInputs::zero();
            for l in 0..LANES {
                while matches!(lanes_state[l], Lane::Free) {
                    let Some(job) = queue.take() else {
                        queue_empty = true;
                        break;
                    };
                    acc.restart_lane(l);
                    let ride = ride.flushed();
                    ride.restart_lane(l);
                    // A run with no sample is its empty metrics; one that loses before its
                    // first sample (in the comfort objective, on its speed alone) is not
                    // simulated at all.
                    if job.steps == 0 {
                        let metrics = acc.lane(l).finish_run(ride, l, None, job.window_s);
                        out.push((job.index, Some(metrics)));
                    } else if loses(&acc, ride, l, job) {
                        out.push((job.index, None));
                    } else {
                        let inputs = road.restart_lane(l, job.point.speed_mps);
                        first.y_front_m[l] = inputs.y_front_m;
                        first.ydot_front_mps[l] = inputs.ydot_front_mps;
                        first.y_rear_m[l] = inputs.y_rear_m;
                        first.ydot_rear_mps[l] = inputs.ydot_rear_mps;
                        car.set_lane(l, &job.point);
                        for state in &mut x {
                            state[l] = 0.0;
                        }
                        elapsed[l] = 0.0;
                        taken[l] = 0;
                        started[l] = true;
                        lanes_state[l] = Lane::Running {
                            job: *job,
                            stop_at: job.steps,
                            watch: SteadyWatch::for_run(
                                road_spec,
                                job.point.speed_mps,
                                config,
                                job.steps,
                            ),
                        };
                    }
                }
            }
            if started.contains(&true) {
                (active, steps_to_event) = lane_schedule(&lanes_state, &taken);
                let (k, _) = car.derivative(&x, &first);
                for l in 0..LANES {
                    if started[l] {
                        for i in 0..8 {
                            k1[i][l] = k[i][l];
                        }
                    }
                }
            }
        }
        // Every lane free: done, or (runs still queued) until the next restart stage.
        if queue_empty && !active.contains(&true) {
            break;
        }
        let mut t = [0.0; LANES];
        let mut t_mid = [0.0; LANES];
        let mut t_next = [0.0; LANES];
        for l in 0..LANES {
            t[l] = elapsed[l] * dt;
            t_mid[l] = t[l] + half;
            t_next[l] = (elapsed[l] + 1.0) * dt;
        }
        let mid = road.advance_lanes(&t_mid);
        let end = road.advance_lanes(&t_next);
        let (k2, _) = car.derivative(&axpy(&x, &k1, half), &mid);
        let (k3, _) = car.derivative(&axpy(&x, &k2, half), &mid);
        let (k4, _) = car.derivative(&axpy(&x, &k3, dt), &end);
        rk4_update(&mut x, [&k1, &k2, &k3, &k4], dt / 6.0);
        let (derivative, forces) = car.derivative(&x, &end);
        let mut lift = [false; LANES];
        let mut load_front = [0.0; LANES];
        let mut load_rear = [0.0; LANES];
        for l in 0..LANES {
            lift[l] = (forces.tyre_front[l] <= 0.0) | (forces.tyre_rear[l] <= 0.0);
            load_front[l] = forces.tyre_front[l] - static_front;
            load_rear[l] = forces.tyre_rear[l] - static_rear;
        }
        acc.observe(
            &RmsSample {
                body_displacement_m: &x[0],
                deflection_front_m: &forces.deflection_front,
                deflection_rear_m: &forces.deflection_rear,
                tyre_load_front_n: &load_front,
                tyre_load_rear_n: &load_rear,
                body_acceleration_mps2: &derivative[1],
                wheel_lift: &lift,
            },
            &active,
        );
        if COMFORT {
            ride.push(
                RideSample {
                    body_acceleration_mps2: derivative[1],
                    pitch_rad: x[2],
                    pitch_rate_radps: x[3],
                    pitch_acceleration_radps2: derivative[3],
                    tyre_load_ratio_front: forces.tyre_front,
                    tyre_load_ratio_rear: forces.tyre_rear,
                    deflection_front_m: forces.deflection_front,
                    deflection_rear_m: forces.deflection_rear,
                },
                forces.pitch_sin,
                forces.pitch_cos,
            );
        }
        for l in 0..LANES {
            elapsed[l] += 1.0;
            taken[l] += 1;
        }
        steps_to_event -= 1;
        if steps_to_event > 0 {
            k1 = derivative;
            continue;
        }
        for l in 0..LANES {
            let Lane::Running {
                job,
                stop_at,
                watch,
            } = &mut lanes_state[l]
            else {
                continue;
            };
            let samples = taken[l];
            if let Some(w) = watch {
                if w.is_due(samples) && w.check(samples, Tally::of(&acc.lane(l), ride.flushed(), l))
                {
                    *stop_at = w.settled().map_or(*stop_at, |e| e.samples);
                }
            }
            // The run's end; else the cutoff, tested on the run's own fixed steps.
            let index = job.index;
            let ended = if samples == *stop_at {
                Some(Some(acc.lane(l).finish_run(
                    ride.flushed(),
                    l,
                    watch.as_ref(),
                    job.window_s,
                )))
            } else if samples.is_multiple_of(CUTOFF_CHECK_STEPS)
                && loses(&acc, ride.flushed(), l, job)
            {
                Some(None)
            } else {
                None
            };
            if let Some(metrics) = ended {
                out.push((index, metrics));
                lanes_state[l] = Lane::Free;
            }
        }
        (active, steps_to_event) = lane_schedule(&lanes_state, &taken);
        k1 = derivative;
    }
    out
}
