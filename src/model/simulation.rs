//! One simulated run: the half-car driven over the road at constant speed, integrated by RK4
//! over the evaluation window, with every sample handed to an [`Observer`].

use super::batch::KernelChoice;
use super::comfort::SeatPositions;
use super::dynamics::{HalfCar, LibmTrig, PitchTrig, SmallAngleTrig, State, BODY, PITCH};
use super::integrator::rk4_step;
use super::metrics::{Metrics, MetricsAccumulator, Observer, Sample};
use super::road::{
    with_profile, BumpProfile, PhaseRotor, Road, RoadError, RoadSampler, WheelInputs,
};
use super::steady::SteadyWatch;
use super::vehicle::{with_powers, Power, Vehicle};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Integration step and evaluation window settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationConfig {
    /// RK4 step (s).
    pub dt_s: f64,
    /// Window length for an unbounded bump field (s).
    pub horizon_s: f64,
    /// Time added after the rear wheel leaves the last bump of a counted field (s).
    pub settle_s: f64,
    /// Where ISO 2631-1 comfort is taken (m forward of the CG).
    pub seats: SeatPositions,
    /// Relative tolerance of the opt-in steady-state shortcut of an unbounded field (-):
    /// 0 (the default) is off, the exact path (see [`super::steady`]).
    #[serde(default)]
    pub steady_state_tolerance: f64,
    /// The batch path's kernel: `auto` (the default) or one by name; all give the same
    /// results bit for bit (see [`KernelChoice`]).
    #[serde(default)]
    pub kernel: KernelChoice,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            horizon_s: 120.0,
            settle_s: 2.0,
            seats: SeatPositions::default(),
            steady_state_tolerance: 0.0,
            kernel: KernelChoice::default(),
        }
    }
}

/// Most steps one run may take, so that an absurd window fails fast instead of hanging.
pub const MAX_STEPS: u64 = 100_000_000;

/// Highest speed a run may be simulated at (m/s, 540 km/h): far above any road vehicle, and
/// low enough that the road's rate inputs (v·dy/ds) cannot overflow the integration.
pub const MAX_SPEED_MPS: f64 = 150.0;

impl SimulationConfig {
    /// The window T (s) for `road` at `speed_mps` with wheelbase L: the horizon for an
    /// unbounded field, else until the rear wheel has left the last bump, plus settle.
    pub fn window_s(&self, road: &Road, speed_mps: f64, wheelbase_m: f64) -> f64 {
        if road.count == 0 {
            self.horizon_s
        } else {
            let n = f64::from(road.count);
            ((n - 1.0) * road.period_m() + road.width_m + wheelbase_m) / speed_mps + self.settle_s
        }
    }

    /// Number of steps (and samples) for a window of `window_s`: samples at dt, 2dt, … ≤ T.
    pub fn steps(&self, window_s: f64) -> u64 {
        // The small tolerance keeps T/dt = 120000 from rounding down to 119999.
        (window_s / self.dt_s + 1e-9).floor() as u64
    }
}

/// The controls under optimisation: speed and the two rebound damping coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// Constant vehicle speed v (m/s).
    pub speed_mps: f64,
    /// Front damper coefficient C_f2 in rebound (N s/m).
    pub damping_front_ns_per_m: f64,
    /// Rear damper coefficient C_r2 in rebound (N s/m).
    pub damping_rear_ns_per_m: f64,
}

impl OperatingPoint {
    /// The paper's "before" point: 40 km/h, 500/500 N s/m.
    pub fn paper_reference() -> Self {
        Self {
            speed_mps: 40.0 / 3.6,
            damping_front_ns_per_m: 500.0,
            damping_rear_ns_per_m: 500.0,
        }
    }
}

/// Why a run cannot be simulated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimulationError {
    /// The road is invalid.
    #[error("invalid road: {0}")]
    Road(#[from] RoadError),
    /// An operating point or configuration value is out of range.
    #[error("{field} must be {rule}, got {value}")]
    OutOfRange {
        /// Name of the value (`speed`, `damping_front`, `dt`, ...).
        field: &'static str,
        /// What it must be.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
    /// The window would take more than [`MAX_STEPS`] steps.
    #[error("window of {window_s} s at dt {dt_s} s needs more than {MAX_STEPS} steps")]
    TooManySteps {
        /// Window (s).
        window_s: f64,
        /// Step (s).
        dt_s: f64,
    },
}

fn positive(field: &'static str, value: f64) -> Result<(), SimulationError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimulationError::OutOfRange {
            field,
            rule: "a finite number > 0",
            value,
        })
    }
}

/// Validates everything a run depends on; returns the window T (s).
pub fn check_run(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
) -> Result<f64, SimulationError> {
    road.validate()?;
    positive("speed", point.speed_mps)?;
    if point.speed_mps > MAX_SPEED_MPS {
        return Err(SimulationError::OutOfRange {
            field: "speed",
            rule: "at most 150 m/s (540 km/h)",
            value: point.speed_mps,
        });
    }
    positive("damping_front", point.damping_front_ns_per_m)?;
    positive("damping_rear", point.damping_rear_ns_per_m)?;
    positive("dt", config.dt_s)?;
    positive("horizon", config.horizon_s)?;
    if !(config.settle_s.is_finite() && config.settle_s >= 0.0) {
        return Err(SimulationError::OutOfRange {
            field: "settle",
            rule: "a finite number >= 0",
            value: config.settle_s,
        });
    }
    let window_s = config.window_s(road, point.speed_mps, vehicle.wheelbase_m);
    if config.steps(window_s) > MAX_STEPS {
        return Err(SimulationError::TooManySteps {
            window_s,
            dt_s: config.dt_s,
        });
    }
    Ok(window_s)
}

/// Simulates one run and returns its metrics (ended early and extrapolated when the opt-in
/// steady-state shortcut applies, see [`super::steady`]).
pub fn simulate(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
) -> Result<Metrics, SimulationError> {
    let mut metrics = metrics_for(vehicle, road, point, config)?;
    let window_s = simulate_observed(vehicle, road, point, config, &mut metrics)?;
    Ok(metrics.finish(window_s))
}

/// The accumulator of a run's metrics, with the steady-state watch when the shortcut applies.
fn metrics_for(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
) -> Result<MetricsAccumulator, SimulationError> {
    let steps = config.steps(check_run(vehicle, road, point, config)?);
    let watch = SteadyWatch::for_run(road, point.speed_mps, config, steps);
    Ok(MetricsAccumulator::new(config.seats, config.dt_s).with_steady(watch))
}

/// Simulates one run, handing every sample to `observer`; returns the window T (s).
pub fn simulate_observed<O: Observer>(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
    observer: &mut O,
) -> Result<f64, SimulationError> {
    simulate_with::<FastPath, O>(vehicle, road, point, config, observer)
}

/// The same run by the straightforward scalar path: `powf` for every spring, libm for every
/// sine, road inputs evaluated afresh at each stage. It is the baseline that benchmarks
/// compare against and the reference that the fast paths must match (to 1e-9 relative).
pub fn simulate_baseline(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
) -> Result<Metrics, SimulationError> {
    let mut metrics = metrics_for(vehicle, road, point, config)?;
    let window_s = simulate_with::<BaselinePath, _>(vehicle, road, point, config, &mut metrics)?;
    Ok(metrics.finish(window_s))
}

/// A way of computing a run: how the loop gets road inputs and trigonometry, and whether it
/// specialises the spring exponents.
trait Path {
    /// Pitch trigonometry.
    type Trig: PitchTrig;
    /// Whether Table 2's exponents get square-root powers (else `powf` for all).
    const SPECIALISE_POWERS: bool;
    /// The road input source for a run.
    type Inputs<B: BumpProfile>: InputSource;
    /// Makes the input source for half-steps of `half_dt_s`.
    fn inputs<B: BumpProfile>(road: RoadSampler<B>, half_dt_s: f64) -> Self::Inputs<B>;
}

/// Road inputs at successive half steps t = dt/2, dt, 3dt/2, ...
trait InputSource {
    /// Inputs at the next half step, whose time is `t_s`.
    fn next(&mut self, t_s: f64) -> WheelInputs;
}

struct FastPath;
struct BaselinePath;

/// Unevenness phase by rotation (see [`PhaseRotor`]).
struct RotorInputs<B: BumpProfile> {
    road: RoadSampler<B>,
    phase: PhaseRotor,
}

impl<B: BumpProfile> InputSource for RotorInputs<B> {
    #[inline(always)]
    fn next(&mut self, t_s: f64) -> WheelInputs {
        let (sin, cos) = self.phase.advance();
        self.road.inputs_with_phase(t_s, sin, cos)
    }
}

/// Every input from its formula.
struct ExactInputs<B: BumpProfile>(RoadSampler<B>);

impl<B: BumpProfile> InputSource for ExactInputs<B> {
    #[inline(always)]
    fn next(&mut self, t_s: f64) -> WheelInputs {
        self.0.inputs(t_s)
    }
}

impl Path for FastPath {
    type Trig = SmallAngleTrig;
    const SPECIALISE_POWERS: bool = true;
    type Inputs<B: BumpProfile> = RotorInputs<B>;
    fn inputs<B: BumpProfile>(road: RoadSampler<B>, half_dt_s: f64) -> RotorInputs<B> {
        RotorInputs {
            phase: road.phase(half_dt_s),
            road,
        }
    }
}

impl Path for BaselinePath {
    type Trig = LibmTrig;
    const SPECIALISE_POWERS: bool = false;
    type Inputs<B: BumpProfile> = ExactInputs<B>;
    fn inputs<B: BumpProfile>(road: RoadSampler<B>, _half_dt_s: f64) -> ExactInputs<B> {
        ExactInputs(road)
    }
}

fn simulate_with<P: Path, O: Observer>(
    vehicle: &Vehicle,
    road: &Road,
    point: &OperatingPoint,
    config: &SimulationConfig,
    observer: &mut O,
) -> Result<f64, SimulationError> {
    let window_s = check_run(vehicle, road, point, config)?;
    let steps = config.steps(window_s);
    with_profile!(road, |bump| {
        let sampler = road.sampler_with(bump, point.speed_mps, vehicle.wheelbase_m);
        run_resolved::<P, _, _>(vehicle, point, sampler, config.dt_s, steps, observer)
    });
    Ok(window_s)
}

fn run_resolved<P: Path, B: BumpProfile, O: Observer>(
    vehicle: &Vehicle,
    point: &OperatingPoint,
    road: RoadSampler<B>,
    dt_s: f64,
    steps: u64,
    observer: &mut O,
) {
    let first = road.inputs(0.0);
    let mut inputs = P::inputs(road, 0.5 * dt_s);
    with_powers!(
        P::SPECIALISE_POWERS,
        vehicle.front_tyre,
        vehicle.rear_tyre,
        |tyres| {
            with_powers!(
                P::SPECIALISE_POWERS,
                vehicle.front_spring,
                vehicle.rear_spring,
                |springs| {
                    let car: HalfCar<_, _, P::Trig> = HalfCar::new(
                        vehicle,
                        point.damping_front_ns_per_m,
                        point.damping_rear_ns_per_m,
                        tyres,
                        springs,
                    );
                    run(vehicle, &car, first, &mut inputs, dt_s, steps, observer)
                }
            )
        }
    )
}

/// The integration loop: `steps` RK4 steps from rest at equilibrium.
#[inline(never)]
fn run<PT: Power, PS: Power, T: PitchTrig, I: InputSource, O: Observer>(
    vehicle: &Vehicle,
    car: &HalfCar<PT, PS, T>,
    first: WheelInputs,
    inputs: &mut I,
    dt_s: f64,
    steps: u64,
    observer: &mut O,
) {
    let static_front_n = vehicle.static_tyre_load_front_n;
    let static_rear_n = vehicle.static_tyre_load_rear_n;
    let mut x = State::zeros();
    let (mut k1, _) = car.derivative(&x, &first);
    for step in 0..steps {
        let t = step as f64 * dt_s;
        let t_next = (step + 1) as f64 * dt_s;
        let mid = inputs.next(t + 0.5 * dt_s);
        let end = inputs.next(t_next);
        x = rk4_step(
            &x,
            &k1,
            dt_s,
            |s| car.derivative(s, &mid).0,
            |s| car.derivative(s, &end).0,
        );
        // f at the new state: the sample's acceleration and forces, and the next step's k1.
        let (derivative, forces) = car.derivative(&x, &end);
        observer.observe(&Sample {
            t_s: t_next,
            body_displacement_m: x[BODY],
            pitch_rad: x[PITCH],
            deflection_front_m: forces.deflection_front_m,
            deflection_rear_m: forces.deflection_rear_m,
            tyre_load_front_n: forces.tyre_front_n - static_front_n,
            tyre_load_rear_n: forces.tyre_rear_n - static_rear_n,
            body_acceleration_mps2: derivative[1],
            pitch_rate_radps: x[PITCH + 1],
            pitch_acceleration_radps2: derivative[PITCH + 1],
            tyre_load_ratio_front: forces.tyre_front_n / static_front_n,
            tyre_load_ratio_rear: forces.tyre_rear_n / static_rear_n,
            wheel_lift: forces.tyre_front_n <= 0.0 || forces.tyre_rear_n <= 0.0,
        });
        if observer.settled(step + 1) {
            break;
        }
        k1 = derivative;
    }
}
