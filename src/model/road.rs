//! The road under the wheels (docs/model.md "The road"): a field of speed bumps plus sinusoidal
//! unevenness, written in space (position s along the road, m).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// The cross-section of one speed bump.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BumpShape {
    /// Linear ramps up and down with a flat top (ramp length `ramp_m`).
    Trapezoid,
    /// h·sin(π p / w).
    HalfSine,
    /// A block of height h (the step's impulse is neglected).
    Rectangular,
}

impl BumpShape {
    /// All shapes, in the order of the ROS message constants.
    pub const ALL: [BumpShape; 3] = [
        BumpShape::Trapezoid,
        BumpShape::HalfSine,
        BumpShape::Rectangular,
    ];

    /// The snake_case name used in JSON, parameters and logs.
    pub fn name(self) -> &'static str {
        match self {
            BumpShape::Trapezoid => "trapezoid",
            BumpShape::HalfSine => "half_sine",
            BumpShape::Rectangular => "rectangular",
        }
    }
}

impl fmt::Display for BumpShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A shape name that is none of the known ones.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("unknown bump shape '{0}' (expected trapezoid, half_sine or rectangular)")]
pub struct UnknownShape(pub String);

impl FromStr for BumpShape {
    type Err = UnknownShape;
    /// Accepts `trapezoid`, `half_sine` (or `half-sine`), `rectangular`, case-insensitively.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().replace('-', "_").as_str() {
            "trapezoid" | "trapezoidal" => Ok(BumpShape::Trapezoid),
            "half_sine" | "halfsine" => Ok(BumpShape::HalfSine),
            "rectangular" | "rectangle" => Ok(BumpShape::Rectangular),
            _ => Err(UnknownShape(s.to_string())),
        }
    }
}

/// Defaults of docs/model.md for what a detection does not give.
pub mod defaults {
    /// Bump height h (m).
    pub const HEIGHT_M: f64 = 0.015;
    /// Bump width w (m).
    pub const WIDTH_M: f64 = 0.5;
    /// Gap between bumps d (m).
    pub const SPACING_M: f64 = 0.5;
    /// Unevenness amplitude A (m).
    pub const UNEVENNESS_AMPLITUDE_M: f64 = 0.001;
    /// Unevenness wavelength λ (m).
    pub const UNEVENNESS_WAVELENGTH_M: f64 = 2.0;
}

/// A speed-bump field and the road's unevenness, as given (before validation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Road {
    /// Bump cross-section.
    pub shape: BumpShape,
    /// Bump height h (m).
    pub height_m: f64,
    /// Bump width w along the road (m).
    pub width_m: f64,
    /// Flat gap d between two bumps (m); the field's period is P = w + d.
    pub spacing_m: f64,
    /// Ramp length r of a trapezoid (m); 0 means the default w/3. Ignored by other shapes.
    pub ramp_m: f64,
    /// Number of bumps; 0 means an unbounded field.
    pub count: u32,
    /// Unevenness amplitude A (m).
    pub unevenness_amplitude_m: f64,
    /// Unevenness wavelength λ (m).
    pub unevenness_wavelength_m: f64,
}

impl Road {
    /// A field of `shape` with every other value at its docs/model.md default, unbounded.
    pub fn new(shape: BumpShape) -> Self {
        Self {
            shape,
            height_m: defaults::HEIGHT_M,
            width_m: defaults::WIDTH_M,
            spacing_m: defaults::SPACING_M,
            ramp_m: 0.0,
            count: 0,
            unevenness_amplitude_m: defaults::UNEVENNESS_AMPLITUDE_M,
            unevenness_wavelength_m: defaults::UNEVENNESS_WAVELENGTH_M,
        }
    }

    /// A flat road: no bumps (height 0) and no unevenness.
    pub fn flat() -> Self {
        Self {
            height_m: 0.0,
            unevenness_amplitude_m: 0.0,
            ..Road::new(BumpShape::Rectangular)
        }
    }

    /// The ramp length actually used (m): `ramp_m`, or w/3 when it is 0.
    pub fn effective_ramp_m(&self) -> f64 {
        if self.ramp_m == 0.0 {
            self.width_m / 3.0
        } else {
            self.ramp_m
        }
    }

    /// The field's period P = w + d (m).
    pub fn period_m(&self) -> f64 {
        self.width_m + self.spacing_m
    }

    /// Checks every field; the error names the field (as in the ROS message) and the rule.
    ///
    /// Height 0 (no bumps, unevenness only) is allowed; negative sizes, NaN and infinities
    /// are not.
    pub fn validate(&self) -> Result<(), RoadError> {
        let check = |field: &'static str, value: f64, ok: bool, rule: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(RoadError { field, rule, value })
            }
        };
        check(
            "height",
            self.height_m,
            self.height_m >= 0.0,
            "a finite number >= 0 m",
        )?;
        check(
            "width",
            self.width_m,
            self.width_m > 0.0,
            "a finite number > 0 m",
        )?;
        check(
            "spacing",
            self.spacing_m,
            self.spacing_m >= 0.0,
            "a finite number >= 0 m",
        )?;
        check(
            "ramp",
            self.ramp_m,
            self.ramp_m >= 0.0 && self.ramp_m <= self.width_m / 2.0,
            "0 (default w/3) or in (0, width/2] m",
        )?;
        check(
            "unevenness_amplitude",
            self.unevenness_amplitude_m,
            self.unevenness_amplitude_m >= 0.0,
            "a finite number >= 0 m",
        )?;
        check(
            "unevenness_wavelength",
            self.unevenness_wavelength_m,
            self.unevenness_wavelength_m > 0.0,
            "a finite number > 0 m",
        )?;
        Ok(())
    }
}

/// A road field outside its valid range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} must be {rule}, got {value}")]
pub struct RoadError {
    /// Field name as in the `SpeedBump` message (`height`, `width`, ...).
    pub field: &'static str,
    /// What it must be.
    pub rule: &'static str,
    /// The value given.
    pub value: f64,
}

/// Height (m) and slope dy/ds (dimensionless) of one bump at phase p ∈ [0, w) (m).
///
/// Implemented once per shape so that the simulation loop is monomorphised over the shape
/// and never branches on it per step.
pub trait BumpProfile: Copy + Send + Sync {
    /// Whether the profile is a function of the angle k·p (the half-sine): a sampler that
    /// steps through time can then advance sin and cos of that angle by rotation instead of
    /// calling libm at every stage (see [`LaneSampler`]).
    const ANGULAR: bool = false;

    /// (height m, slope) at phase `p_m` inside the bump.
    fn at(&self, p_m: f64) -> (f64, f64);

    /// k (rad/m) of an [`BumpProfile::ANGULAR`] profile; 0 for the others.
    fn angle_wavenumber_per_m(&self) -> f64 {
        0.0
    }

    /// [`BumpProfile::at`] given sin and cos of k·p for an [`BumpProfile::ANGULAR`] profile
    /// (the others ignore them).
    #[inline(always)]
    fn at_angle(&self, p_m: f64, _sin: f64, _cos: f64) -> (f64, f64) {
        self.at(p_m)
    }
}

/// Trapezoid: ramps of length r, flat top of height h.
#[derive(Clone, Copy, Debug)]
pub struct TrapezoidProfile {
    height_m: f64,
    width_m: f64,
    ramp_m: f64,
}

/// Half-sine: h·sin(πp/w).
#[derive(Clone, Copy, Debug)]
pub struct HalfSineProfile {
    height_m: f64,
    wavenumber_per_m: f64,
}

/// Rectangular block of height h.
#[derive(Clone, Copy, Debug)]
pub struct RectangularProfile {
    height_m: f64,
}

impl BumpProfile for TrapezoidProfile {
    #[inline(always)]
    fn at(&self, p: f64) -> (f64, f64) {
        // All three pieces computed, then chosen: selects, not branches, so that the lane
        // loop of `LaneSampler` vectorises (the values are those of the piecewise formula).
        let slope = self.height_m / self.ramp_m;
        let up = (slope * p, slope);
        let top = (self.height_m, 0.0);
        let down = (slope * (self.width_m - p), -slope);
        let upper = if p < self.width_m - self.ramp_m {
            top
        } else {
            down
        };
        if p < self.ramp_m {
            up
        } else {
            upper
        }
    }
}

impl BumpProfile for HalfSineProfile {
    const ANGULAR: bool = true;

    #[inline(always)]
    fn at(&self, p: f64) -> (f64, f64) {
        let (sin, cos) = (self.wavenumber_per_m * p).sin_cos();
        self.at_angle(p, sin, cos)
    }

    fn angle_wavenumber_per_m(&self) -> f64 {
        self.wavenumber_per_m
    }

    #[inline(always)]
    fn at_angle(&self, _p: f64, sin: f64, cos: f64) -> (f64, f64) {
        (
            self.height_m * sin,
            self.height_m * self.wavenumber_per_m * cos,
        )
    }
}

impl BumpProfile for RectangularProfile {
    #[inline(always)]
    fn at(&self, _p: f64) -> (f64, f64) {
        (self.height_m, 0.0)
    }
}

/// Road height y (m) and its rate ẏ (m/s) under the front and rear wheels at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelInputs {
    /// Road height under the front wheel (m).
    pub y_front_m: f64,
    /// Its rate of change (m/s).
    pub ydot_front_mps: f64,
    /// Road height under the rear wheel (m).
    pub y_rear_m: f64,
    /// Its rate of change (m/s).
    pub ydot_rear_mps: f64,
}

/// A validated road, ready to be sampled at speed v with wheelbase L.
#[derive(Clone, Copy, Debug)]
pub struct RoadSampler<B: BumpProfile> {
    bump: B,
    width_m: f64,
    period_m: f64,
    /// Number of bumps as f64; +∞ for an unbounded field (no branch on the field kind).
    count_limit: f64,
    amplitude_m: f64,
    wavenumber_per_m: f64,
    speed_mps: f64,
    wheelbase_m: f64,
    /// sin and cos of the unevenness phase lag 2πL/λ of the rear wheel.
    lag_sin: f64,
    lag_cos: f64,
}

impl<B: BumpProfile> RoadSampler<B> {
    /// Bump height and slope at road position s (m).
    #[inline(always)]
    fn bump_at(&self, s_m: f64) -> (f64, f64) {
        let index = floor_non_negative(s_m / self.period_m);
        let phase = s_m - index * self.period_m;
        if (s_m >= 0.0) & (index < self.count_limit) & (phase < self.width_m) {
            self.bump.at(phase)
        } else {
            (0.0, 0.0)
        }
    }

    /// Road inputs at time t (s): front wheel at s = v·t, rear at v·t − L.
    #[inline(always)]
    pub fn inputs(&self, t_s: f64) -> WheelInputs {
        let (sin_f, cos_f) = (self.wavenumber_per_m * self.speed_mps * t_s).sin_cos();
        self.inputs_with_phase(t_s, sin_f, cos_f)
    }

    /// The unevenness phase of the front wheel, 2π·v·t/λ, advanced in steps of `dt_s`.
    pub fn phase(&self, dt_s: f64) -> PhaseRotor {
        PhaseRotor::new(self.wavenumber_per_m * self.speed_mps, dt_s)
    }

    /// [`RoadSampler::inputs`] with sin and cos of the front wheel's unevenness phase
    /// 2π·v·t/λ given (from a [`PhaseRotor`]).
    #[inline(always)]
    pub fn inputs_with_phase(&self, t_s: f64, sin_f: f64, cos_f: f64) -> WheelInputs {
        self.inputs_at_speed(self.speed_mps, t_s, sin_f, cos_f)
    }

    /// [`RoadSampler::inputs_with_phase`] for a vehicle at `speed_mps` instead of the
    /// sampler's own ([`LaneSampler`] computes the same for many speeds at once).
    #[inline(always)]
    pub fn inputs_at_speed(&self, speed_mps: f64, t_s: f64, sin_f: f64, cos_f: f64) -> WheelInputs {
        let s_front = speed_mps * t_s;
        let s_rear = s_front - self.wheelbase_m;
        // One sin_cos serves both wheels: the rear phase is the front phase minus a fixed lag.
        let sin_r = sin_f * self.lag_cos - cos_f * self.lag_sin;
        let cos_r = cos_f * self.lag_cos + sin_f * self.lag_sin;
        let a = self.amplitude_m;
        let ak = a * self.wavenumber_per_m;
        let (bump_f, slope_f) = self.bump_at(s_front);
        let (bump_r, slope_r) = self.bump_at(s_rear);
        WheelInputs {
            y_front_m: bump_f + a * sin_f,
            ydot_front_mps: speed_mps * (slope_f + ak * cos_f),
            y_rear_m: bump_r + a * sin_r,
            ydot_rear_mps: speed_mps * (slope_r + ak * cos_r),
        }
    }

    /// The speed this sampler was made for (m/s).
    pub fn speed(&self) -> f64 {
        self.speed_mps
    }

    /// The unevenness wavenumber 2π/λ (rad/m): the phase rate at speed v is v·2π/λ.
    pub fn wavenumber_per_m(&self) -> f64 {
        self.wavenumber_per_m
    }
}

/// Road inputs of `N` lanes at one instant, as structure-of-arrays (see [`WheelInputs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneInputs<const N: usize> {
    /// Road height under the front wheel (m).
    pub y_front_m: [f64; N],
    /// Its rate of change (m/s).
    pub ydot_front_mps: [f64; N],
    /// Road height under the rear wheel (m).
    pub y_rear_m: [f64; N],
    /// Its rate of change (m/s).
    pub ydot_rear_mps: [f64; N],
}

impl<const N: usize> LaneInputs<N> {
    /// Every input 0.
    #[inline(always)]
    pub fn zero() -> Self {
        Self {
            y_front_m: [0.0; N],
            ydot_front_mps: [0.0; N],
            y_rear_m: [0.0; N],
            ydot_rear_mps: [0.0; N],
        }
    }
}

/// sin and cos of the angle k·p of the bump under one wheel, per lane, advanced by rotation
/// and recomputed exactly whenever the lane's bump index changes.
#[derive(Clone, Copy, Debug)]
struct BumpAngle<const N: usize> {
    /// The bump index ⌊s/P⌋ the angle belongs to.
    index: [f64; N],
    sin: [f64; N],
    cos: [f64; N],
    /// sin and cos of the angle advanced per stage, k·v·Δt.
    step_sin: [f64; N],
    step_cos: [f64; N],
}

/// One road under `N` vehicles, each at its own speed, sampled at stages Δt apart (the
/// batch path's RK4 half steps), all lanes together and branch-free so that it vectorises.
///
/// The values are those of [`RoadSampler::inputs`] at each lane's speed, computed the same
/// way, except for the phases: the unevenness phase by a [`PhaseRotor`], and the half-sine's
/// bump angle by rotation too, recomputed exactly (libm) when a lane enters a new bump period
/// and every [`LaneSampler::RESYNC`] stages, so that the rotation's rounding stays at a few
/// ulp (tested against the exact sampler in this module).
#[derive(Clone, Copy, Debug)]
pub struct LaneSampler<B: BumpProfile, const N: usize> {
    road: RoadSampler<B>,
    stage_s: f64,
    speed_mps: [f64; N],
    unevenness: PhaseRotor<N>,
    front: BumpAngle<N>,
    rear: BumpAngle<N>,
    stages: u64,
}

// Index loops over lanes that address several arrays at once: the structure-of-arrays idiom
// the vectoriser turns into SIMD (iterator chains obscure it, and their closures would not be
// inlined into the batch kernels).
#[allow(clippy::needless_range_loop)]
impl<B: BumpProfile, const N: usize> LaneSampler<B, N> {
    /// Stages between exact re-evaluations of the bump angles.
    pub const RESYNC: u64 = 64;

    /// The sampler of `road`'s geometry for vehicles at `speed_mps` (m/s), at t = 0, to be
    /// advanced in stages of `stage_s` (s).
    pub fn new(road: &RoadSampler<B>, speed_mps: [f64; N], stage_s: f64) -> Self {
        let k = road.bump.angle_wavenumber_per_m();
        let step = speed_mps.map(|v| (k * v * stage_s).sin_cos());
        let angle = BumpAngle {
            // No bump index yet: the first stage computes every angle exactly.
            index: [f64::NAN; N],
            sin: [0.0; N],
            cos: [1.0; N],
            step_sin: step.map(|s| s.0),
            step_cos: step.map(|s| s.1),
        };
        Self {
            road: *road,
            stage_s,
            speed_mps,
            unevenness: PhaseRotor::for_rates(
                speed_mps.map(|v| v * road.wavenumber_per_m),
                stage_s,
            ),
            front: angle,
            rear: angle,
            stages: 0,
        }
    }

    /// The inputs at t = 0 (before the first [`LaneSampler::advance`]).
    pub fn start(&mut self) -> LaneInputs<N> {
        self.sample(&[0.0; N], true)
    }

    /// Moves one stage on and returns the inputs at `t_s` (s), the time of that stage (the
    /// caller computes it from the step count, so that it carries no accumulated rounding).
    #[inline(always)]
    pub fn advance(&mut self, t_s: f64) -> LaneInputs<N> {
        self.advance_lanes(&[t_s; N])
    }

    /// [`LaneSampler::advance`] with each lane at its own time `t_s` (s): lanes restarted
    /// with [`LaneSampler::restart_lane`] count their time from their restart.
    #[inline(always)]
    pub fn advance_lanes(&mut self, t_s: &[f64; N]) -> LaneInputs<N> {
        self.unevenness.advance_all();
        self.stages += 1;
        self.sample(t_s, self.stages.is_multiple_of(Self::RESYNC))
    }

    /// Whether a lane can be restarted now: at a multiple of [`LaneSampler::RESYNC`] stages,
    /// where a restarted lane's re-evaluations fall on the stages of a fresh sampler's.
    pub fn can_restart(&self) -> bool {
        self.stages.is_multiple_of(Self::RESYNC)
    }

    /// Lane `l` at t = 0 again, for a vehicle at `speed_mps` (m/s), the other lanes going on:
    /// from here lane `l` computes, bit for bit, what lane 0 of a fresh sampler at that speed
    /// would, its time (in [`LaneSampler::advance_lanes`]) counted from now. Returns its
    /// inputs at t = 0. Only where [`LaneSampler::can_restart`] holds.
    pub fn restart_lane(&mut self, l: usize, speed_mps: f64) -> WheelInputs {
        debug_assert!(self.can_restart(), "a lane restarts on a resync stage only");
        let mut fresh = Self::new(&self.road, [speed_mps; N], self.stage_s);
        let start = fresh.start();
        self.speed_mps[l] = speed_mps;
        self.unevenness.restart_lane(l, &fresh.unevenness);
        for (mine, theirs) in [
            (&mut self.front, &fresh.front),
            (&mut self.rear, &fresh.rear),
        ] {
            mine.index[l] = theirs.index[0];
            mine.sin[l] = theirs.sin[0];
            mine.cos[l] = theirs.cos[0];
            mine.step_sin[l] = theirs.step_sin[0];
            mine.step_cos[l] = theirs.step_cos[0];
        }
        WheelInputs {
            y_front_m: start.y_front_m[0],
            ydot_front_mps: start.ydot_front_mps[0],
            y_rear_m: start.y_rear_m[0],
            ydot_rear_mps: start.ydot_rear_mps[0],
        }
    }

    #[inline(always)]
    fn sample(&mut self, t_s: &[f64; N], resync: bool) -> LaneInputs<N> {
        let r = &self.road;
        let mut s_front = [0.0; N];
        let mut s_rear = [0.0; N];
        for l in 0..N {
            s_front[l] = self.speed_mps[l] * t_s[l];
            s_rear[l] = s_front[l] - r.wheelbase_m;
        }
        let (bump_f, slope_f) = Self::bump_lanes(r, &s_front, &mut self.front, resync);
        let (bump_r, slope_r) = Self::bump_lanes(r, &s_rear, &mut self.rear, resync);
        let (sin_f, cos_f) = (&self.unevenness.sin, &self.unevenness.cos);
        let a = r.amplitude_m;
        let ak = a * r.wavenumber_per_m;
        let mut out = LaneInputs::zero();
        // The arithmetic of `RoadSampler::inputs_at_speed`, lane by lane.
        for l in 0..N {
            let v = self.speed_mps[l];
            let sin_r = sin_f[l] * r.lag_cos - cos_f[l] * r.lag_sin;
            let cos_r = cos_f[l] * r.lag_cos + sin_f[l] * r.lag_sin;
            out.y_front_m[l] = bump_f[l] + a * sin_f[l];
            out.ydot_front_mps[l] = v * (slope_f[l] + ak * cos_f[l]);
            out.y_rear_m[l] = bump_r[l] + a * sin_r;
            out.ydot_rear_mps[l] = v * (slope_r[l] + ak * cos_r);
        }
        out
    }

    /// Bump height and slope at road positions `s_m`, lane by lane (`RoadSampler::bump_at`).
    #[inline(always)]
    fn bump_lanes(
        r: &RoadSampler<B>,
        s_m: &[f64; N],
        angle: &mut BumpAngle<N>,
        resync: bool,
    ) -> ([f64; N], [f64; N]) {
        let mut index = [0.0; N];
        let mut phase = [0.0; N];
        for l in 0..N {
            index[l] = floor_non_negative(s_m[l] / r.period_m);
            phase[l] = s_m[l] - index[l] * r.period_m;
        }
        if B::ANGULAR {
            let mut exact = resync;
            for l in 0..N {
                let (s, c) = (angle.sin[l], angle.cos[l]);
                angle.sin[l] = s * angle.step_cos[l] + c * angle.step_sin[l];
                angle.cos[l] = c * angle.step_cos[l] - s * angle.step_sin[l];
                // `!=` is also true for the NaN index of a fresh sampler.
                exact |= index[l] != angle.index[l];
            }
            if exact {
                let k = r.bump.angle_wavenumber_per_m();
                for l in 0..N {
                    if resync || index[l] != angle.index[l] {
                        (angle.sin[l], angle.cos[l]) = (k * phase[l]).sin_cos();
                    }
                }
                angle.index = index;
            }
        }
        let mut height = [0.0; N];
        let mut slope = [0.0; N];
        for l in 0..N {
            let (h, d) = r.bump.at_angle(phase[l], angle.sin[l], angle.cos[l]);
            let inside = (s_m[l] >= 0.0) & (index[l] < r.count_limit) & (phase[l] < r.width_m);
            (height[l], slope[l]) = if inside { (h, d) } else { (0.0, 0.0) };
        }
        (height, slope)
    }
}

/// ⌊x⌋ for 0 ≤ x < 2⁵², by the round-to-nearest of adding 2⁵² (branch-free, so it
/// vectorises, and no libm call on targets without a rounding instruction). Any finite
/// value for negative x, which the callers never use.
#[inline(always)]
fn floor_non_negative(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let rounded = (x + TWO_52) - TWO_52;
    if rounded > x {
        rounded - 1.0
    } else {
        rounded
    }
}

/// sin and cos of a phase ω·k·dt at k = 0, 1, 2, ..., for `N` rates ω at once, by rotation
/// through ω·dt, with an exact `sin_cos` every [`PhaseRotor::RESYNC`] steps of each rotor
/// (counted from its own phase 0) so rounding cannot accumulate: it stays within
/// 4·RESYNC·ε, plus ε times the phase ω·k·dt (rad) that both it and `sin_cos(ω·k·dt)` round,
/// of `sin_cos(ω·k·dt)` (tested), at a fraction of the cost. `N` = 1 for one run; the batch
/// path has one rate per lane.
#[derive(Clone, Copy, Debug)]
pub struct PhaseRotor<const N: usize = 1> {
    omega_dt: [f64; N],
    step_sin: [f64; N],
    step_cos: [f64; N],
    k: u64,
    /// The step each rotor's phase 0 fell on (0, or where it was restarted).
    origin: [u64; N],
    /// The next step at which some rotor is due for its exact re-evaluation.
    next_resync: u64,
    /// sin of the current phase, per rate.
    pub sin: [f64; N],
    /// cos of the current phase, per rate.
    pub cos: [f64; N],
}

impl<const N: usize> PhaseRotor<N> {
    /// Steps between a rotor's exact re-evaluations (each a libm `sin_cos`).
    pub const RESYNC: u64 = 64;

    /// Rotors at phase 0, advancing ω·dt (rad) per step, for each ω (rad/s).
    pub fn for_rates(omega_per_s: [f64; N], dt_s: f64) -> Self {
        let omega_dt = omega_per_s.map(|w| w * dt_s);
        Self {
            omega_dt,
            step_sin: omega_dt.map(f64::sin),
            step_cos: omega_dt.map(f64::cos),
            k: 0,
            origin: [0; N],
            next_resync: Self::RESYNC,
            sin: [0.0; N],
            cos: [1.0; N],
        }
    }

    /// Rotor `i` at phase 0 again, from here on computing what rotor 0 of `fresh` (a rotor
    /// at step 0) does: its exact re-evaluations fall every [`PhaseRotor::RESYNC`] steps
    /// from now, where `fresh`'s would. The others go on.
    fn restart_lane<const M: usize>(&mut self, i: usize, fresh: &PhaseRotor<M>) {
        debug_assert!(fresh.k == 0);
        self.omega_dt[i] = fresh.omega_dt[0];
        self.step_sin[i] = fresh.step_sin[0];
        self.step_cos[i] = fresh.step_cos[0];
        self.sin[i] = fresh.sin[0];
        self.cos[i] = fresh.cos[0];
        // Its first re-evaluation, RESYNC steps from now, needs no new schedule: the one
        // due next is at most RESYNC steps away, and it reschedules every rotor.
        self.origin[i] = self.k;
    }

    /// Advances every rotor one step; the new phases are in `sin` and `cos`.
    #[inline(always)]
    pub fn advance_all(&mut self) {
        self.k += 1;
        for i in 0..N {
            let (s, c) = (self.sin[i], self.cos[i]);
            self.sin[i] = s * self.step_cos[i] + c * self.step_sin[i];
            self.cos[i] = c * self.step_cos[i] - s * self.step_sin[i];
        }
        if self.k == self.next_resync {
            self.resync_due();
        }
    }

    /// The exact phase of every rotor due at this step (the rotation just computed for it
    /// discarded), and the step at which the next one is due. Out of line, and called at
    /// most N times in RESYNC steps: inlined into the batch kernel, the lanes' libm calls
    /// had cost it about a tenth of its time (BENCHMARKS.md, session 25).
    #[cold]
    #[inline(never)]
    fn resync_due(&mut self) {
        let mut next = u64::MAX;
        for i in 0..N {
            let k = self.k - self.origin[i];
            if k.is_multiple_of(Self::RESYNC) {
                (self.sin[i], self.cos[i]) = (self.omega_dt[i] * k as f64).sin_cos();
            }
            next = next.min(self.k + Self::RESYNC - k % Self::RESYNC);
        }
        self.next_resync = next;
    }
}

impl PhaseRotor<1> {
    /// A rotor at phase 0, advancing ω·dt (rad) per step.
    pub fn new(omega_per_s: f64, dt_s: f64) -> Self {
        Self::for_rates([omega_per_s], dt_s)
    }

    /// Advances one step and returns (sin, cos) of the new phase.
    #[inline(always)]
    pub fn advance(&mut self) -> (f64, f64) {
        self.advance_all();
        (self.sin[0], self.cos[0])
    }
}

impl TrapezoidProfile {
    /// The trapezoid of `road` (its ramp resolved).
    pub fn of(road: &Road) -> Self {
        Self {
            height_m: road.height_m,
            width_m: road.width_m,
            ramp_m: road.effective_ramp_m(),
        }
    }
}

impl HalfSineProfile {
    /// The half-sine of `road`.
    pub fn of(road: &Road) -> Self {
        Self {
            height_m: road.height_m,
            wavenumber_per_m: PI / road.width_m,
        }
    }
}

impl RectangularProfile {
    /// The block of `road`.
    pub fn of(road: &Road) -> Self {
        Self {
            height_m: road.height_m,
        }
    }
}

/// Evaluates `$body` with `$bump` bound to the road's bump profile as its concrete type, so
/// that the code in `$body` is monomorphised per shape.
macro_rules! with_profile {
    ($road:expr, |$bump:ident| $body:expr) => {{
        use $crate::model::road::{
            BumpShape, HalfSineProfile, RectangularProfile, TrapezoidProfile,
        };
        let road: &$crate::model::road::Road = $road;
        match road.shape {
            BumpShape::Trapezoid => {
                let $bump = TrapezoidProfile::of(road);
                $body
            }
            BumpShape::HalfSine => {
                let $bump = HalfSineProfile::of(road);
                $body
            }
            BumpShape::Rectangular => {
                let $bump = RectangularProfile::of(road);
                $body
            }
        }
    }};
}
pub(crate) use with_profile;

impl Road {
    /// The sampler of this road, with bump profile `bump` (see `with_profile!`), for a vehicle
    /// at `speed_mps` with wheelbase `wheelbase_m`. The road should have passed
    /// [`Road::validate`].
    pub fn sampler_with<B: BumpProfile>(
        &self,
        bump: B,
        speed_mps: f64,
        wheelbase_m: f64,
    ) -> RoadSampler<B> {
        let wavenumber = 2.0 * PI / self.unevenness_wavelength_m;
        let (lag_sin, lag_cos) = (wavenumber * wheelbase_m).sin_cos();
        RoadSampler {
            bump,
            width_m: self.width_m,
            period_m: self.period_m(),
            count_limit: if self.count == 0 {
                f64::INFINITY
            } else {
                f64::from(self.count)
            },
            amplitude_m: self.unevenness_amplitude_m,
            wavenumber_per_m: wavenumber,
            speed_mps,
            wheelbase_m,
            lag_sin,
            lag_cos,
        }
    }

    /// Road height (m) at position s (m), by the plain formula of docs/model.md; for plots and
    /// tests (the simulation uses [`Road::sampler`]).
    pub fn height_at_m(&self, s_m: f64) -> f64 {
        let p_len = self.period_m();
        let index = (s_m / p_len).floor();
        let p = s_m - index * p_len;
        let in_field = s_m >= 0.0 && (self.count == 0 || index < f64::from(self.count));
        let (h, w) = (self.height_m, self.width_m);
        let bump = if in_field && p < w {
            match self.shape {
                BumpShape::Trapezoid => {
                    let r = self.effective_ramp_m();
                    if p < r {
                        h * p / r
                    } else if p < w - r {
                        h
                    } else {
                        h * (w - p) / r
                    }
                }
                BumpShape::HalfSine => h * (PI * p / w).sin(),
                BumpShape::Rectangular => h,
            }
        } else {
            0.0
        };
        bump + self.unevenness_amplitude_m * (2.0 * PI * s_m / self.unevenness_wavelength_m).sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Road inputs of `road` at time t for speed v and wheelbase 2.5 m.
    fn inputs(road: &Road, speed: f64, t: f64) -> WheelInputs {
        with_profile!(road, |bump| road.sampler_with(bump, speed, 2.5).inputs(t))
    }

    fn front_height(road: &Road, s: f64) -> f64 {
        inputs(road, 1.0, s).y_front_m
    }

    #[test]
    fn sampler_matches_plain_formula() {
        for shape in BumpShape::ALL {
            let road = Road {
                count: 3,
                ..Road::new(shape)
            };
            for i in -300..4000 {
                let s = i as f64 * 0.001 + 0.0003;
                let a = front_height(&road, s);
                let b = road.height_at_m(s);
                assert!((a - b).abs() < 1e-12, "{shape} at {s}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn rear_wheel_lags_by_wheelbase() {
        let road = Road::new(BumpShape::HalfSine);
        for i in 0..100 {
            let t = i as f64 * 0.0137;
            let inp = inputs(&road, 10.0, t);
            let want = road.height_at_m(10.0 * t - 2.5);
            assert!((inp.y_rear_m - want).abs() < 1e-12);
        }
    }

    #[test]
    fn slope_is_derivative_of_height() {
        for shape in [BumpShape::Trapezoid, BumpShape::HalfSine] {
            let road = Road {
                count: 2,
                ..Road::new(shape)
            };
            let speed = 7.0;
            let ydot = |t: f64| inputs(&road, speed, t).ydot_front_mps;
            for t in [0.01, 0.031, 0.07, 0.1] {
                let h = 1e-7;
                let fd = (road.height_at_m(speed * (t + h)) - road.height_at_m(speed * (t - h)))
                    / (2.0 * h);
                assert!(
                    (ydot(t) - fd).abs() < 1e-5,
                    "{shape} t={t}: {} vs {fd}",
                    ydot(t)
                );
            }
        }
    }

    #[test]
    fn phase_rotor_tracks_sin_cos() {
        // Each rotation rounds by an ulp or so, and the step's own sin and cos are off by
        // half an ulp: between two exact re-evaluations the error grows at most linearly.
        // Both the last re-evaluation and the reference round their phase ω·dt·k, by up to
        // half an ulp of it each.
        let rotations = 4.0 * PhaseRotor::<1>::RESYNC as f64 * f64::EPSILON;
        for omega_per_s in [2.0 * PI * 11.1 / 2.0, 0.37, 55.0] {
            let mut rotor = PhaseRotor::new(omega_per_s, 0.0005);
            for k in 1..=20_000u64 {
                let (s, c) = rotor.advance();
                let phase_rad = omega_per_s * 0.0005 * k as f64;
                let (es, ec) = phase_rad.sin_cos();
                let bound = rotations + phase_rad * f64::EPSILON;
                assert!(
                    (s - es).abs() <= bound && (c - ec).abs() <= bound,
                    "omega {omega_per_s}, k={k}: {s} vs {es}"
                );
                if k.is_multiple_of(PhaseRotor::<1>::RESYNC) {
                    assert_eq!((s, c), (es, ec), "k={k}: re-evaluated exactly");
                }
            }
        }
    }

    #[test]
    fn a_restarted_rotor_computes_what_a_fresh_one_does() {
        // Restarted at steps that are not multiples of RESYNC: its re-evaluations fall
        // RESYNC steps from its restart, so it matches a fresh rotor bit for bit, while the
        // rotor beside it keeps its own schedule.
        let (dt, omegas) = (0.0005, [3.3, 41.0]);
        let mut pair = PhaseRotor::for_rates(omegas, dt);
        let mut alone = PhaseRotor::new(omegas[0], dt);
        let mut fresh: Option<PhaseRotor> = None;
        for k in 1..=5_000u64 {
            if k % 1_300 == 7 {
                let rotor = PhaseRotor::new(omegas[1], dt);
                pair.restart_lane(1, &rotor);
                fresh = Some(rotor);
            }
            pair.advance_all();
            assert_eq!(
                (pair.sin[0], pair.cos[0]),
                alone.advance(),
                "k={k}, rotor 0"
            );
            if let Some(rotor) = &mut fresh {
                assert_eq!(
                    (pair.sin[1], pair.cos[1]),
                    rotor.advance(),
                    "k={k}, rotor 1"
                );
            }
        }
    }

    #[test]
    fn lane_sampler_matches_exact_sampler() {
        // Speeds from a crawl to past the optimiser's range, a stage of dt/2 at dt = 1 ms,
        // 10 s: hundreds of bump entries per lane, counted fields ending, the rear wheel
        // starting behind the field.
        let speeds = [0.3, 1.7, 4.0, 8.33, 11.1, 16.0, 25.0, 38.0];
        let stage_s = 0.5e-3;
        for shape in BumpShape::ALL {
            for count in [0, 3] {
                let road = Road {
                    count,
                    ..Road::new(shape)
                };
                with_profile!(&road, |bump| {
                    let samplers = speeds.map(|v| road.sampler_with(bump, v, 2.5));
                    let mut lanes = LaneSampler::new(&samplers[0], speeds, stage_s);
                    // The half-sine's angle k·(s − iP) is only as exact as s = v·t: a few
                    // ulp of s, times k, which the exact sampler carries too (it grows with
                    // the distance driven). Within that and 1e-12, the two agree.
                    let k = bump.angle_wavenumber_per_m();
                    let check = |got: &LaneInputs<8>, t: f64| {
                        for l in 0..8 {
                            let want = samplers[l].inputs(t);
                            let angle_rad = 8.0 * f64::EPSILON * (speeds[l] * t + 2.5) * k;
                            let angular =
                                angle_rad * road.height_m * k.max(1.0) * (1.0 + speeds[l]);
                            for (g, w) in [
                                (got.y_front_m[l], want.y_front_m),
                                (got.ydot_front_mps[l], want.ydot_front_mps),
                                (got.y_rear_m[l], want.y_rear_m),
                                (got.ydot_rear_mps[l], want.ydot_rear_mps),
                            ] {
                                assert!(
                                    (g - w).abs() <= 1e-12 * (1.0 + w.abs()) + angular,
                                    "{shape} count {count} lane {l} t {t}: {g} vs {w}"
                                );
                            }
                        }
                    };
                    check(&lanes.start(), 0.0);
                    for k in 1..=20_000u64 {
                        let t = k as f64 * stage_s;
                        check(&lanes.advance(t), t);
                    }
                });
            }
        }
    }

    #[test]
    fn floor_matches_std() {
        for x in [
            0.0,
            0.3,
            0.999_999_999,
            1.0,
            1.5,
            2.0 - 1e-15,
            7.25,
            123_456.5,
            1e9 + 0.75,
        ] {
            assert_eq!(floor_non_negative(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn counted_field_ends() {
        let road = Road {
            count: 2,
            unevenness_amplitude_m: 0.0,
            ..Road::new(BumpShape::Rectangular)
        };
        assert_eq!(road.height_at_m(0.25), 0.015);
        assert_eq!(road.height_at_m(1.25), 0.015);
        assert_eq!(road.height_at_m(2.25), 0.0);
        assert_eq!(road.height_at_m(-0.75), 0.0);
    }

    #[test]
    fn shape_names_parse() {
        assert_eq!(
            "half-sine".parse::<BumpShape>().unwrap(),
            BumpShape::HalfSine
        );
        assert_eq!(
            "half_sine".parse::<BumpShape>().unwrap(),
            BumpShape::HalfSine
        );
        assert_eq!(
            "Trapezoid".parse::<BumpShape>().unwrap(),
            BumpShape::Trapezoid
        );
        assert!("triangle".parse::<BumpShape>().is_err());
    }

    #[test]
    fn validation_names_the_field() {
        let bad = Road {
            height_m: f64::NAN,
            ..Road::new(BumpShape::Trapezoid)
        };
        assert_eq!(bad.validate().unwrap_err().field, "height");
        let bad = Road {
            width_m: -1.0,
            ..Road::new(BumpShape::Trapezoid)
        };
        assert_eq!(bad.validate().unwrap_err().field, "width");
        let bad = Road {
            ramp_m: 0.4,
            ..Road::new(BumpShape::Trapezoid)
        };
        assert_eq!(bad.validate().unwrap_err().field, "ramp");
        assert!(Road::new(BumpShape::HalfSine).validate().is_ok());
    }
}
