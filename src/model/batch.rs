//! Several runs integrated at once: one operating point per lane, the state stored as
//! structure-of-arrays so that the compiler turns each line of the derivative into SIMD
//! instructions, and the lanes' independent dependency chains hide each other's latency.
//!
//! Each lane computes exactly what [`super::simulate`] computes for its point, operation for
//! operation: the results agree with the one-point path to rounding (tested against the
//! straightforward path to 1e-9 relative in `tests/model.rs`).

// Loops over a lane index that address several arrays at once are the structure-of-arrays
// idiom the vectoriser turns into SIMD; iterator chains over zipped arrays obscure it.
#![allow(clippy::needless_range_loop)]

use super::comfort::{ComfortAccumulator, ComfortMetrics, RideSample, RideSoFar, SafetyMetrics};
use super::dynamics::{
    small_angle_polynomial, small_angle_sin_cos, HalfCar, SmallAngleTrig, Suspension,
    SMALL_ANGLE_LIMIT_RAD,
};
use super::metrics::{Figures, Metrics, RmsAccumulator, RmsLanes, RmsSample};
use super::road::{with_profile, BumpProfile, LaneInputs, LaneSampler, Road, RoadSampler};
use super::simulation::{check_run, OperatingPoint, SimulationConfig, SimulationError};
use super::steady::{SteadyWatch, Tally};
use super::vehicle::{with_powers, Power, Vehicle};

/// Points per batch. Eight f64 lanes fill two AVX2 registers (or one AVX-512 register) and
/// give enough independent work to hide the latency of the square roots.
pub const LANES: usize = 8;

type Lanes = [f64; LANES];

/// The lanes' values of `f`. A plain loop, not `std::array::from_fn`: that one's closures are
/// not inlined, so in a kernel they would run as separate functions compiled for the
/// baseline instruction set (the same holds for every helper of the loop below: plain loops
/// and `#[inline(always)]`, no iterator adaptors or closures in the hot path).
#[inline(always)]
fn lanes(mut f: impl FnMut(usize) -> f64) -> Lanes {
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        out[l] = f(l);
    }
    out
}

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
    rebound: (Lanes, Lanes),
    compression: (Lanes, Lanes),
}

type BatchState = [Lanes; 8];

impl<PT: Power, PS: Power> BatchCar<PT, PS> {
    fn new(
        vehicle: &Vehicle,
        points: &[OperatingPoint; LANES],
        tyre_powers: (PT, PT),
        spring_powers: (PS, PS),
    ) -> Self {
        let rho = vehicle.params.compression_ratio;
        let front = lanes(|l| points[l].damping_front_ns_per_m);
        let rear = lanes(|l| points[l].damping_rear_ns_per_m);
        Self {
            car: HalfCar::new(vehicle, front[0], rear[0], tyre_powers, spring_powers),
            rebound: (front, rear),
            compression: (lanes(|l| rho * front[l]), lanes(|l| rho * rear[l])),
        }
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
                compression_damping_ns_per_m: self.compression.0[l],
                ..c.front_suspension
            };
            let rear = Suspension {
                rebound_damping_ns_per_m: self.rebound.1[l],
                compression_damping_ns_per_m: self.compression.1[l],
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
    for i in 0..8 {
        for l in 0..LANES {
            out[i][l] = x[i][l] + k[i][l] * h;
        }
    }
    out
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
        Kernel::best(),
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
    /// AVX-512 F/DQ/VL (8 lanes per instruction: one batch per register).
    Avx512,
}

impl Kernel {
    /// Every kernel this processor can run, baseline first.
    pub fn available() -> Vec<Kernel> {
        [Kernel::Baseline, Kernel::Avx2, Kernel::Avx512]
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
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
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

/// [`simulate_batch_below`] on `kernel` (which the caller has checked is available);
/// `COMFORT` = false skips the comfort accumulator ([`Figures::Paper`]).
fn simulate_batch_with<R: RunBound, const COMFORT: bool>(
    kernel: Kernel,
    vehicle: &Vehicle,
    road: &Road,
    points: &[OperatingPoint],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64],
) -> Vec<Result<Option<Metrics>, SimulationError>> {
    let mut out = Vec::with_capacity(points.len());
    for (index, chunk) in points.chunks(LANES).enumerate() {
        let thresholds: [f64; LANES] = std::array::from_fn(|l| {
            thresholds
                .get(index * LANES + l)
                .copied()
                .filter(|_| l < chunk.len())
                .unwrap_or(f64::INFINITY)
        });
        let checks: Vec<_> = chunk
            .iter()
            .map(|p| check_run(vehicle, road, p, config))
            .collect();
        let Some(valid) = chunk
            .iter()
            .zip(&checks)
            .find(|(_, c)| c.is_ok())
            .map(|(p, _)| *p)
        else {
            out.extend(checks.into_iter().map(|c| c.map(|_| None)));
            continue;
        };
        // Fill empty or invalid lanes with a valid point; their results are dropped.
        let lane_points: [OperatingPoint; LANES] =
            std::array::from_fn(|l| match (chunk.get(l), checks.get(l)) {
                (Some(p), Some(Ok(_))) => *p,
                _ => valid,
            });
        let windows: [f64; LANES] = std::array::from_fn(|l| {
            config.window_s(road, lane_points[l].speed_mps, vehicle.wheelbase_m)
        });
        let watch: [Option<SteadyWatch>; LANES] = std::array::from_fn(|l| {
            let steps = config.steps(windows[l]);
            SteadyWatch::for_run(road, lane_points[l].speed_mps, config, steps)
        });
        let metrics = with_profile!(road, |bump| {
            // Table 2's exponents in their square-root forms, any other by `powf` (see
            // `with_powers!`: fewer copies of the kernels to compile).
            with_powers!(only FiveQuarters => PowFiveQuarters, vehicle.front_tyre, vehicle.rear_tyre, |tyres| {
                with_powers!(only ThreeHalves => PowThreeHalves, vehicle.front_spring, vehicle.rear_spring, |springs| {
                    let car = BatchCar::new(vehicle, &lane_points, tyres, springs);
                    let samplers: [RoadSampler<_>; LANES] = std::array::from_fn(|l| {
                        road.sampler_with(bump, lane_points[l].speed_mps, vehicle.wheelbase_m)
                    });
                    run_batch_on::<_, _, _, _, COMFORT>(
                        kernel,
                        vehicle,
                        &car,
                        &samplers,
                        &windows,
                        &watch,
                        config,
                        bound,
                        &thresholds,
                    )
                })
            })
        });
        for (l, check) in checks.into_iter().enumerate() {
            out.push(check.map(|_| metrics[l]));
        }
    }
    out
}

/// [`run_batch`] compiled for `kernel`'s instruction set. The arithmetic is the same in
/// every kernel, so the results are too (no fused multiply-add is enabled).
#[allow(clippy::too_many_arguments)]
fn run_batch_on<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
    kernel: Kernel,
    vehicle: &Vehicle,
    car: &BatchCar<PT, PS>,
    samplers: &[RoadSampler<B>; LANES],
    windows: &[f64; LANES],
    watch: &[Option<SteadyWatch>; LANES],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64; LANES],
) -> [Option<Metrics>; LANES] {
    #[cfg(target_arch = "x86_64")]
    match kernel {
        // SAFETY: `Kernel::is_available` has found the processor's support for it.
        Kernel::Avx512 if kernel.is_available() => {
            return unsafe {
                run_batch_avx512::<_, _, _, _, COMFORT>(
                    vehicle, car, samplers, windows, watch, config, bound, thresholds,
                )
            };
        }
        // SAFETY: as above.
        Kernel::Avx2 if kernel.is_available() => {
            return unsafe {
                run_batch_avx2::<_, _, _, _, COMFORT>(
                    vehicle, car, samplers, windows, watch, config, bound, thresholds,
                )
            };
        }
        _ => {}
    }
    let _ = kernel;
    run_batch::<_, _, _, _, COMFORT>(
        vehicle, car, samplers, windows, watch, config, bound, thresholds,
    )
}

#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
unsafe fn run_batch_avx2<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
    vehicle: &Vehicle,
    car: &BatchCar<PT, PS>,
    samplers: &[RoadSampler<B>; LANES],
    windows: &[f64; LANES],
    watch: &[Option<SteadyWatch>; LANES],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64; LANES],
) -> [Option<Metrics>; LANES] {
    run_batch::<_, _, _, _, COMFORT>(
        vehicle, car, samplers, windows, watch, config, bound, thresholds,
    )
}

// AVX-512 implies FMA in the target-feature sense, but Rust never contracts a multiply and an
// add into one, so the rounding is still that of the other kernels.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx512f,avx512dq,avx512vl")]
unsafe fn run_batch_avx512<
    PT: Power,
    PS: Power,
    B: BumpProfile,
    R: RunBound,
    const COMFORT: bool,
>(
    vehicle: &Vehicle,
    car: &BatchCar<PT, PS>,
    samplers: &[RoadSampler<B>; LANES],
    windows: &[f64; LANES],
    watch: &[Option<SteadyWatch>; LANES],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64; LANES],
) -> [Option<Metrics>; LANES] {
    run_batch::<_, _, _, _, COMFORT>(
        vehicle, car, samplers, windows, watch, config, bound, thresholds,
    )
}

/// The batch integration loop: every lane from rest, each sampled over its own window.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_batch<PT: Power, PS: Power, B: BumpProfile, R: RunBound, const COMFORT: bool>(
    vehicle: &Vehicle,
    car: &BatchCar<PT, PS>,
    samplers: &[RoadSampler<B>; LANES],
    windows: &[f64; LANES],
    watch: &[Option<SteadyWatch>; LANES],
    config: &SimulationConfig,
    bound: &R,
    thresholds: &[f64; LANES],
) -> [Option<Metrics>; LANES] {
    let dt = config.dt_s;
    let steps: [u64; LANES] = std::array::from_fn(|l| config.steps(windows[l]));
    let max_steps = steps.iter().copied().max().unwrap_or(0);
    // One road, a speed per lane: the lanes share the road's geometry (that of lane 0's
    // sampler), so that the inputs of all lanes are computed together.
    let speed: Lanes = lanes(|l| samplers[l].speed());
    let mut road = LaneSampler::new(&samplers[0], speed, 0.5 * dt);
    let first = road.start();
    let static_front = vehicle.static_tyre_load_front_n;
    let static_rear = vehicle.static_tyre_load_rear_n;
    let mut acc = RmsLanes::<LANES>::default();
    let mut ride = ComfortAccumulator::<LANES>::new(config.seats, dt)
        .with_tyre_forces(static_front, static_rear);
    // Each lane's comfort figures, taken when its window ends (the lane computes on after).
    let mut ride_done: [Option<(ComfortMetrics, SafetyMetrics)>; LANES] = [None; LANES];
    let mut abandoned = [false; LANES];
    // The steady-state shortcut: a lane that settles ends there (`stop_at`), its sums extrapolated.
    let mut watch = *watch;
    let watched = watch.iter().any(Option::is_some);
    let mut stop_at = steps;
    let check = |step: u64,
                 stop_at: &[u64; LANES],
                 acc: &RmsLanes<LANES>,
                 ride: &ComfortAccumulator<LANES>,
                 abandoned: &mut [bool; LANES]| {
        for l in 0..LANES {
            if !abandoned[l]
                && step < stop_at[l]
                && thresholds[l] < f64::INFINITY
                && bound.lower_bound(speed[l], &acc.lane(l), steps[l], &ride.so_far(l))
                    > thresholds[l]
            {
                abandoned[l] = true;
            }
        }
        (0..LANES).all(|l| abandoned[l] || step >= stop_at[l])
    };
    for l in 0..LANES {
        if steps[l] == 0 {
            ride_done[l] = Some(ride.finish(l, 0));
        }
    }
    // A run that loses before its first sample (in the comfort objective, on its speed alone)
    // is not simulated at all.
    let all_done = check(0, &stop_at, &acc, &ride, &mut abandoned);
    let mut x: BatchState = [[0.0; LANES]; 8];
    let (mut k1, _) = car.derivative(&x, &first);
    let half = 0.5 * dt;
    for step in 0..if all_done { 0 } else { max_steps } {
        let t = step as f64 * dt;
        let t_next = (step + 1) as f64 * dt;
        let mid = road.advance(t + half);
        let end = road.advance(t_next);
        let (k2, _) = car.derivative(&axpy(&x, &k1, half), &mid);
        let (k3, _) = car.derivative(&axpy(&x, &k2, half), &mid);
        let (k4, _) = car.derivative(&axpy(&x, &k3, dt), &end);
        let sixth = dt / 6.0;
        for i in 0..8 {
            for l in 0..LANES {
                x[i][l] += (k1[i][l] + (k2[i][l] + k3[i][l]) * 2.0 + k4[i][l]) * sixth;
            }
        }
        let (derivative, forces) = car.derivative(&x, &end);
        let mut active = [false; LANES];
        let mut lift = [false; LANES];
        let mut load_front = [0.0; LANES];
        let mut load_rear = [0.0; LANES];
        for l in 0..LANES {
            active[l] = step < stop_at[l];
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
            ride.observe_with_trig(
                &RideSample {
                    body_acceleration_mps2: derivative[1],
                    pitch_rad: x[2],
                    pitch_rate_radps: x[3],
                    pitch_acceleration_radps2: derivative[3],
                    tyre_load_ratio_front: forces.tyre_front,
                    tyre_load_ratio_rear: forces.tyre_rear,
                    deflection_front_m: forces.deflection_front,
                    deflection_rear_m: forces.deflection_rear,
                },
                &forces.pitch_sin,
                &forces.pitch_cos,
            );
        }
        let mut stopped = false;
        if watched {
            for l in 0..LANES {
                if let Some(w) = &mut watch[l] {
                    if step < stop_at[l]
                        && w.is_due(step + 1)
                        && w.check(step + 1, Tally::of(&acc.lane(l), &ride, l))
                    {
                        stop_at[l] = w.settled().map_or(stop_at[l], |e| e.samples);
                    }
                }
            }
        }
        for l in 0..LANES {
            if step + 1 == stop_at[l] {
                stopped |= stop_at[l] < steps[l];
                ride_done[l] = Some(match watch[l].as_ref().and_then(SteadyWatch::settled) {
                    Some(e) => e.ride(&ride, l),
                    None => ride.finish(l, steps[l]),
                });
            }
        }
        k1 = derivative;
        // A lane's stop only ends the loop early when every lane is done; the cutoff is still
        // tested on its fixed steps alone, so that whether a lane is abandoned never depends
        // on when the other lanes of its batch stop.
        if stopped && (0..LANES).all(|l| abandoned[l] || step + 1 >= stop_at[l]) {
            break;
        }
        if (step + 1).is_multiple_of(CUTOFF_CHECK_STEPS)
            && check(step + 1, &stop_at, &acc, &ride, &mut abandoned)
        {
            break;
        }
    }
    std::array::from_fn(|l| match (abandoned[l], ride_done[l]) {
        (false, Some(ride)) => {
            let sums = acc.lane(l);
            let sums = match watch[l].as_ref().and_then(SteadyWatch::settled) {
                Some(e) => sums.extrapolated(e),
                None => sums,
            };
            Some(sums.finish(ride, windows[l]))
        }
        _ => None,
    })
}
