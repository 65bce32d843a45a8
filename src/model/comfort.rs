//! ISO 2631-1 ride comfort at the seats and the safety margins of a run (docs/model.md "Evaluation
//! window and metrics"), computed while the run goes: the Wk and We frequency weightings as cascades of
//! biquads (the analog sections of ISO 2631-1 / ISO 8041, bilinear transform without
//! prewarping), the maximum 1 s running rms (MTVV), the vibration dose value (VDV), rms and
//! crest factor per seat, and the least tyre load ratio and largest |deflection| per axle.
//!
//! One accumulator serves every path: it holds `L` independent runs in lanes (L = 1 for the
//! scalar paths, [`super::batch::LANES`] for the SIMD batch), so that every path does the same
//! arithmetic in the same order and the fast paths agree with the straightforward one.

// Loops over a lane index that address several arrays at once are the structure-of-arrays
// idiom the vectoriser turns into SIMD.
#![allow(clippy::needless_range_loop)]

use super::dynamics::small_angle_sin_cos;
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_1_SQRT_2, PI};
use thiserror::Error;

/// Most seats one run evaluates (a fixed capacity keeps the metrics `Copy` and the loop free
/// of allocation).
pub const MAX_SEATS: usize = 4;

/// ISO 2631-1 multiplying factor for pitch at the seat (m/rad): a_wθ = k_θ · We(θ̈).
pub const PITCH_SEAT_FACTOR_M_PER_RAD: f64 = 0.4;

/// Length of the MTVV running window (s).
pub const MTVV_WINDOW_S: f64 = 1.0;

/// Why a seat list is unusable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SeatError {
    /// No seat, or more than [`MAX_SEATS`].
    #[error("must list 1 to {MAX_SEATS} seat positions, got {0}")]
    Count(usize),
    /// A position is not a finite number.
    #[error("seat position {index} must be a finite number (m), got {value}")]
    NotFinite {
        /// 0-based index.
        index: usize,
        /// The value given.
        value: f64,
    },
}

/// Forward distances of the seats from the centre of gravity (m, positive towards the front
/// axle): 1 to [`MAX_SEATS`] of them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeatPositions {
    positions_m: [f64; MAX_SEATS],
    len: usize,
}

impl Default for SeatPositions {
    /// docs/model.md's seats: front row 0.10 m ahead of the CG, rear row 0.80 m behind it.
    fn default() -> Self {
        Self {
            positions_m: [0.10, -0.80, 0.0, 0.0],
            len: 2,
        }
    }
}

impl SeatPositions {
    /// Seats at `positions_m` (m forward of the CG).
    pub fn new(positions_m: &[f64]) -> Result<Self, SeatError> {
        if positions_m.is_empty() || positions_m.len() > MAX_SEATS {
            return Err(SeatError::Count(positions_m.len()));
        }
        let mut out = [0.0; MAX_SEATS];
        for (index, (&value, slot)) in positions_m.iter().zip(&mut out).enumerate() {
            if !value.is_finite() {
                return Err(SeatError::NotFinite { index, value });
            }
            *slot = value;
        }
        Ok(Self {
            positions_m: out,
            len: positions_m.len(),
        })
    }

    /// The positions (m).
    pub fn as_slice(&self) -> &[f64] {
        &self.positions_m[..self.len]
    }

    /// Number of seats.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a seat list has at least one seat.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// One analog second-order section (b0 + b1 s + b2 s²) / (a0 + a1 s + a2 s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalogSection {
    /// Numerator coefficients of s⁰, s¹, s².
    pub num: [f64; 3],
    /// Denominator coefficients of s⁰, s¹, s².
    pub den: [f64; 3],
}

impl AnalogSection {
    /// H(j2πf).
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, 2.0 * PI * f_hz);
        let poly = |c: &[f64; 3]| Complex::new(c[0], 0.0) + s * c[1] + s * s * c[2];
        poly(&self.num) / poly(&self.den)
    }

    /// The section discretised at step `dt_s` by the bilinear transform
    /// s = (2/dt)(1 − z⁻¹)/(1 + z⁻¹), without prewarping.
    pub fn bilinear(&self, dt_s: f64) -> Biquad {
        let k = 2.0 / dt_s;
        let k2 = k * k;
        let z = |c: &[f64; 3]| {
            [
                c[0] + c[1] * k + c[2] * k2,
                2.0 * c[0] - 2.0 * c[2] * k2,
                c[0] - c[1] * k + c[2] * k2,
            ]
        };
        let (b, a) = (z(&self.num), z(&self.den));
        Biquad {
            b: [b[0] / a[0], b[1] / a[0], b[2] / a[0]],
            a: [a[1] / a[0], a[2] / a[0]],
        }
    }
}

/// A digital biquad (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²), run in transposed direct
/// form II.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// b0, b1, b2.
    pub b: [f64; 3],
    /// a1, a2.
    pub a: [f64; 2],
}

impl Biquad {
    /// H(e^{j2πf·dt}).
    pub fn response(&self, f_hz: f64, dt_s: f64) -> Complex<f64> {
        let zi = Complex::from_polar(1.0, -2.0 * PI * f_hz * dt_s);
        (Complex::new(self.b[0], 0.0) + zi * self.b[1] + zi * zi * self.b[2])
            / (Complex::new(1.0, 0.0) + zi * self.a[0] + zi * zi * self.a[1])
    }
}

fn omega(f_hz: f64) -> f64 {
    2.0 * PI * f_hz
}

/// Band-limiting high-pass s²/(s² + ω1 s/Q1 + ω1²), f1 = 0.4 Hz.
fn high_pass() -> AnalogSection {
    let w = omega(0.4);
    AnalogSection {
        num: [0.0, 0.0, 1.0],
        den: [w * w, w / FRAC_1_SQRT_2, 1.0],
    }
}

/// Band-limiting low-pass ω2²/(s² + ω2 s/Q2 + ω2²), f2 = 100 Hz.
fn low_pass() -> AnalogSection {
    let w = omega(100.0);
    AnalogSection {
        num: [w * w, 0.0, 0.0],
        den: [w * w, w / FRAC_1_SQRT_2, 1.0],
    }
}

/// Acceleration-velocity transition (1 + s/ω3)/(1 + s/(Q4 ω4) + s²/ω4²).
fn transition(f3_hz: f64, f4_hz: f64, q4: f64) -> AnalogSection {
    let (w3, w4) = (omega(f3_hz), omega(f4_hz));
    AnalogSection {
        num: [1.0, 1.0 / w3, 0.0],
        den: [1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)],
    }
}

/// Upward step (ω5/ω6)²·(1 + s/(Q5 ω5) + s²/ω5²)/(1 + s/(Q6 ω6) + s²/ω6²).
fn upward_step() -> AnalogSection {
    let (w5, q5, w6, q6) = (omega(2.37), 0.91, omega(3.35), 0.91);
    let gain = (w5 / w6) * (w5 / w6);
    AnalogSection {
        num: [gain, gain / (q5 * w5), gain / (w5 * w5)],
        den: [1.0, 1.0 / (q6 * w6), 1.0 / (w6 * w6)],
    }
}

/// The analog sections of Wk (vertical, seated), in the order h, l, t, s.
pub fn wk_sections() -> [AnalogSection; 4] {
    [
        high_pass(),
        low_pass(),
        transition(12.5, 12.5, 0.63),
        upward_step(),
    ]
}

/// The analog sections of We (rotational), in the order h, l, t.
pub fn we_sections() -> [AnalogSection; 3] {
    [high_pass(), low_pass(), transition(1.0, 1.0, 0.63)]
}

/// A frequency weighting as a cascade of `N` biquads at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weighting<const N: usize> {
    /// The sections, applied first to last.
    pub sections: [Biquad; N],
}

impl<const N: usize> Weighting<N> {
    /// The analog `sections` discretised at `dt_s`.
    pub fn new(sections: &[AnalogSection; N], dt_s: f64) -> Self {
        Self {
            sections: sections.map(|s| s.bilinear(dt_s)),
        }
    }

    /// Digital frequency response at `f_hz`.
    pub fn response(&self, f_hz: f64, dt_s: f64) -> Complex<f64> {
        self.sections
            .iter()
            .fold(Complex::new(1.0, 0.0), |h, s| h * s.response(f_hz, dt_s))
    }
}

/// |H(j2πf)| of a cascade of analog sections.
pub fn analog_magnitude(sections: &[AnalogSection], f_hz: f64) -> f64 {
    sections
        .iter()
        .fold(Complex::new(1.0, 0.0), |h, s| h * s.response(f_hz))
        .norm()
}

type Lanes<const L: usize> = [f64; L];

/// The larger of a running maximum `max` and a new value `v`: what `max.max(v)` gives for a
/// `max` that is not NaN (a NaN `v` is ignored; of two equal values, `max` is kept), but one
/// instruction (`maxpd`) where `f64::max` takes three (its NaN test on `max`). A running
/// maximum that starts at a number never becomes NaN, so the results are bit-identical.
#[inline(always)]
fn running_max(max: f64, v: f64) -> f64 {
    if v > max {
        v
    } else {
        max
    }
}

/// The smaller of a running minimum and a new value, as [`running_max`] (`minpd`).
#[inline(always)]
fn running_min(min: f64, v: f64) -> f64 {
    if v < min {
        v
    } else {
        min
    }
}

/// The delay registers of a cascade of `N` biquads, for `L` lanes.
#[derive(Clone, Copy, Debug)]
struct CascadeState<const N: usize, const L: usize> {
    z1: [Lanes<L>; N],
    z2: [Lanes<L>; N],
}

impl<const N: usize, const L: usize> CascadeState<N, L> {
    fn zero() -> Self {
        Self {
            z1: [[0.0; L]; N],
            z2: [[0.0; L]; N],
        }
    }

    /// Lane `l` at rest again.
    fn zero_lane(&mut self, l: usize) {
        for s in 0..N {
            self.z1[s][l] = 0.0;
            self.z2[s][l] = 0.0;
        }
    }

    /// Filters one sample of every lane through the cascade.
    #[inline(always)]
    fn filter(&mut self, w: &Weighting<N>, mut x: Lanes<L>) -> Lanes<L> {
        for s in 0..N {
            let Biquad { b, a } = w.sections[s];
            for l in 0..L {
                let y = b[0] * x[l] + self.z1[s][l];
                self.z1[s][l] = b[1] * x[l] - a[0] * y + self.z2[s][l];
                self.z2[s][l] = b[2] * x[l] - a[1] * y;
                x[l] = y;
            }
        }
        x
    }
}

/// What one sample of `L` lanes shows the comfort and safety metrics (SI units).
#[derive(Clone, Copy, Debug)]
pub struct RideSample<const L: usize> {
    /// Body vertical acceleration ẍ_b (m/s²).
    pub body_acceleration_mps2: Lanes<L>,
    /// Pitch θ (rad).
    pub pitch_rad: Lanes<L>,
    /// Pitch rate θ̇ (rad/s).
    pub pitch_rate_radps: Lanes<L>,
    /// Pitch acceleration θ̈ (rad/s²).
    pub pitch_acceleration_radps2: Lanes<L>,
    /// Front tyre force over its static load (-); for an accumulator made
    /// [`ComfortAccumulator::with_tyre_forces`], the force itself (N).
    pub tyre_load_ratio_front: Lanes<L>,
    /// Rear tyre force over its static load (-), or the force (N) as the front one.
    pub tyre_load_ratio_rear: Lanes<L>,
    /// Front suspension deflection (m).
    pub deflection_front_m: Lanes<L>,
    /// Rear suspension deflection (m).
    pub deflection_rear_m: Lanes<L>,
}

/// ISO 2631-1 figures at one seat over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SeatComfort {
    /// Seat position, forward of the CG (m).
    pub position_m: f64,
    /// Maximum transient vibration value: the largest 1 s running rms of the weighted
    /// acceleration (m/s²).
    pub mtvv_mps2: f64,
    /// Vibration dose value (m/s^1.75).
    pub vdv_mps1_75: f64,
    /// rms of the weighted acceleration over the window (m/s²).
    pub rms_mps2: f64,
    /// Peak |a_wz| over the rms of a_wz (-).
    pub crest_factor: f64,
}

/// The comfort figures of every seat of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ComfortMetrics {
    seats: [SeatComfort; MAX_SEATS],
    seat_count: usize,
    /// The largest MTVV over the seats (m/s²).
    pub worst_mtvv_mps2: f64,
    /// The largest VDV over the seats (m/s^1.75).
    pub worst_vdv_mps1_75: f64,
}

impl ComfortMetrics {
    /// The seats, in the order of their positions.
    pub fn seats(&self) -> &[SeatComfort] {
        &self.seats[..self.seat_count]
    }
}

/// The safety margins of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SafetyMetrics {
    /// Least front tyre force over its static load (-; 0 while the wheel is off the road).
    pub min_tyre_load_ratio_front: f64,
    /// Least rear tyre force over its static load (-).
    pub min_tyre_load_ratio_rear: f64,
    /// Largest |front suspension deflection| (m).
    pub max_deflection_front_m: f64,
    /// Largest |rear suspension deflection| (m).
    pub max_deflection_rear_m: f64,
}

/// What the samples so far prove about a run's final comfort and safety: its final worst MTVV
/// is at least `worst_mtvv_mps2`, its least tyre ratios at most, its largest deflections at
/// least those given (each is a running max or min).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RideSoFar {
    /// Worst seat MTVV so far (m/s²).
    pub worst_mtvv_mps2: f64,
    /// Margins so far.
    pub safety: SafetyMetrics,
}

/// Streams the comfort and safety metrics of `L` runs that share one step and seat list.
#[derive(Clone, Debug)]
pub struct ComfortAccumulator<const L: usize> {
    seats: SeatPositions,
    dt_s: f64,
    wk: Weighting<4>,
    we: Weighting<3>,
    we_state: CascadeState<3, L>,
    wk_state: [CascadeState<4, L>; MAX_SEATS],
    /// The MTVV window's samples of e = a_wz² + a_wθ², per seat: `window` entries each.
    ring: Vec<Lanes<L>>,
    window: usize,
    ring_pos: usize,
    /// The ring position of each lane's first sample (0, or where the lane was restarted):
    /// a lane's window is re-summed whenever `ring_pos` comes back to it.
    origin: [usize; L],
    window_sum: [Lanes<L>; MAX_SEATS],
    /// Each lane's e summed from 0 over its samples since its window was last re-summed (or
    /// since its start): when the window comes round, this is the window's re-sum, oldest
    /// sample first, the same additions in the same order as summing the ring then.
    fresh_sum: [Lanes<L>; MAX_SEATS],
    max_window_sum: [Lanes<L>; MAX_SEATS],
    sum_e: [Lanes<L>; MAX_SEATS],
    sum_awz2: [Lanes<L>; MAX_SEATS],
    max_abs_awz: [Lanes<L>; MAX_SEATS],
    sum_fourth: [Lanes<L>; MAX_SEATS],
    /// The least tyre figure given (ratio, or force if `tyre_divisors` are the static loads).
    min_ratio_front: Lanes<L>,
    min_ratio_rear: Lanes<L>,
    /// What the least tyre figures are divided by to give ratios: 1, or the static loads (N).
    tyre_divisors: [f64; 2],
    max_deflection_front: Lanes<L>,
    max_deflection_rear: Lanes<L>,
    last_awz: [Lanes<L>; MAX_SEATS],
}

impl<const L: usize> ComfortAccumulator<L> {
    /// An accumulator for runs sampled every `dt_s` seconds, at `seats`.
    pub fn new(seats: SeatPositions, dt_s: f64) -> Self {
        // n = round(1 s / dt) samples in the running window, at least one.
        let window = ((MTVV_WINDOW_S / dt_s).round() as usize).max(1);
        Self {
            seats,
            dt_s,
            wk: Weighting::new(&wk_sections(), dt_s),
            we: Weighting::new(&we_sections(), dt_s),
            we_state: CascadeState::zero(),
            wk_state: [CascadeState::zero(); MAX_SEATS],
            ring: vec![[0.0; L]; window * seats.len()],
            window,
            ring_pos: 0,
            origin: [0; L],
            window_sum: [[0.0; L]; MAX_SEATS],
            fresh_sum: [[0.0; L]; MAX_SEATS],
            max_window_sum: [[0.0; L]; MAX_SEATS],
            sum_e: [[0.0; L]; MAX_SEATS],
            sum_awz2: [[0.0; L]; MAX_SEATS],
            max_abs_awz: [[0.0; L]; MAX_SEATS],
            sum_fourth: [[0.0; L]; MAX_SEATS],
            min_ratio_front: [f64::INFINITY; L],
            min_ratio_rear: [f64::INFINITY; L],
            tyre_divisors: [1.0, 1.0],
            max_deflection_front: [0.0; L],
            max_deflection_rear: [0.0; L],
            last_awz: [[0.0; L]; MAX_SEATS],
        }
    }

    /// The accumulator, taking the tyre forces (N) in [`RideSample`]'s tyre fields instead of
    /// their ratios to the static loads `static_front_n` and `static_rear_n`: only the least
    /// force is divided, when the figures are read. The ratios are the same, bit for bit
    /// (rounding is monotonic, so the least quotient is the quotient of the least force), and
    /// the batch kernel saves two divisions per step.
    pub fn with_tyre_forces(mut self, static_front_n: f64, static_rear_n: f64) -> Self {
        self.tyre_divisors = [static_front_n, static_rear_n];
        self
    }

    /// The Wk-weighted vertical acceleration a_wz of seat `seat` at the last sample (m/s²),
    /// for plots.
    pub fn weighted_vertical_mps2(&self, seat: usize) -> Lanes<L> {
        self.last_awz[seat]
    }

    /// Takes one sample of every lane.
    #[inline(always)]
    pub fn observe(&mut self, s: &RideSample<L>) {
        let mut sin = [0.0; L];
        let mut cos = [0.0; L];
        for l in 0..L {
            (sin[l], cos[l]) = small_angle_sin_cos(s.pitch_rad[l]);
        }
        self.observe_with_trig(s, &sin, &cos);
    }

    /// [`Self::observe`] with sin θ and cos θ of the sample's pitch given, exactly as
    /// [`small_angle_sin_cos`] computes them: the batch path has them from its derivative
    /// already, and a branch-free loop here vectorises.
    #[inline(always)]
    pub fn observe_with_trig(&mut self, s: &RideSample<L>, sin: &Lanes<L>, cos: &Lanes<L>) {
        self.observe_block::<1>(&[(*s, *sin, *cos)]);
    }

    /// Takes the samples of `block` (at most `B`, each with sin θ and cos θ of its pitch as in
    /// [`Self::observe_with_trig`]) in order: the figures are bit for bit those of taking
    /// them one at a time. Each filter runs over the whole block with its state in locals
    /// (so in registers, where there are enough), then each seat's sums over the block: one
    /// sample at a time, every state went through memory at every sample (BENCHMARKS.md,
    /// session 14).
    #[inline(always)]
    fn observe_block<const B: usize>(&mut self, block: &[(RideSample<L>, Lanes<L>, Lanes<L>)]) {
        debug_assert!(block.len() <= B);
        for (s, _, _) in block {
            for l in 0..L {
                self.min_ratio_front[l] =
                    running_min(self.min_ratio_front[l], s.tyre_load_ratio_front[l]);
                self.min_ratio_rear[l] =
                    running_min(self.min_ratio_rear[l], s.tyre_load_ratio_rear[l]);
                self.max_deflection_front[l] =
                    running_max(self.max_deflection_front[l], s.deflection_front_m[l].abs());
                self.max_deflection_rear[l] =
                    running_max(self.max_deflection_rear[l], s.deflection_rear_m[l].abs());
            }
        }
        let mut a_wtheta2 = [[0.0; L]; B];
        let mut a_wtheta4 = [[0.0; L]; B];
        // θ̈ cos θ − θ̇² sin θ: the rotational part of a seat's vertical acceleration.
        let mut rotation = [[0.0; L]; B];
        let mut we_state = self.we_state;
        for (t, (s, sin, cos)) in block.iter().enumerate() {
            let weighted_pitch = we_state.filter(&self.we, s.pitch_acceleration_radps2);
            for l in 0..L {
                let a_wtheta = PITCH_SEAT_FACTOR_M_PER_RAD * weighted_pitch[l];
                a_wtheta2[t][l] = a_wtheta * a_wtheta;
                a_wtheta4[t][l] = a_wtheta2[t][l] * a_wtheta2[t][l];
                let rate = s.pitch_rate_radps[l];
                rotation[t][l] = s.pitch_acceleration_radps2[l] * cos[l] - rate * rate * sin[l];
            }
        }
        self.we_state = we_state;
        let n = self.window;
        let first_pos = self.ring_pos;
        // Which lanes' windows come round after which sample of the block, found once for
        // the block (bit l of `due[t]`: the ring position after sample t is lane l's origin)
        // instead of every lane's origin compared at every sample of every seat.
        const { assert!(L <= 32, "a block's due lanes are bits of a u32") };
        let mut due = [0u32; B];
        for l in 0..L {
            let mut t = (self.origin[l] + n - (first_pos + 1) % n) % n;
            while t < block.len() {
                due[t] |= 1 << l;
                t += n;
            }
        }
        for seat in 0..self.seats.len() {
            let p = self.seats.positions_m[seat];
            let mut wk_state = self.wk_state[seat];
            let mut a_wz = self.last_awz[seat];
            let mut sum_e = self.sum_e[seat];
            let mut sum_awz2 = self.sum_awz2[seat];
            let mut max_abs_awz = self.max_abs_awz[seat];
            let mut sum_fourth = self.sum_fourth[seat];
            let mut window_sum = self.window_sum[seat];
            let mut fresh_sum = self.fresh_sum[seat];
            let mut max_window_sum = self.max_window_sum[seat];
            let ring = &mut self.ring[seat * n..(seat + 1) * n];
            let mut pos = first_pos;
            for (t, (s, _, _)) in block.iter().enumerate() {
                let mut a_z = [0.0; L];
                for l in 0..L {
                    a_z[l] = s.body_acceleration_mps2[l] - p * rotation[t][l];
                }
                a_wz = wk_state.filter(&self.wk, a_z);
                let old = ring[pos];
                let mut e = [0.0; L];
                for l in 0..L {
                    let awz2 = a_wz[l] * a_wz[l];
                    e[l] = awz2 + a_wtheta2[t][l];
                    sum_e[l] += e[l];
                    sum_awz2[l] += awz2;
                    max_abs_awz[l] = running_max(max_abs_awz[l], a_wz[l].abs());
                    sum_fourth[l] += awz2 * awz2 + a_wtheta4[t][l];
                    window_sum[l] = window_sum[l] - old[l] + e[l];
                    max_window_sum[l] = running_max(max_window_sum[l], window_sum[l]);
                    fresh_sum[l] += e[l];
                }
                ring[pos] = e;
                pos += 1;
                if pos == n {
                    pos = 0;
                }
                // Re-sum a lane's window after each n of its samples, so that the running
                // sum's rounding cannot drift: the window's n samples, oldest first, summed
                // as they came (`fresh_sum`; summing the ring here instead, 1000 dependent
                // additions, took 9 % of an optimiser run: BENCHMARKS.md, session 15).
                if due[t] != 0 {
                    for l in 0..L {
                        if due[t] & (1 << l) != 0 {
                            window_sum[l] = fresh_sum[l];
                            fresh_sum[l] = 0.0;
                        }
                    }
                }
            }
            self.wk_state[seat] = wk_state;
            self.last_awz[seat] = a_wz;
            self.sum_e[seat] = sum_e;
            self.sum_awz2[seat] = sum_awz2;
            self.max_abs_awz[seat] = max_abs_awz;
            self.sum_fourth[seat] = sum_fourth;
            self.window_sum[seat] = window_sum;
            self.fresh_sum[seat] = fresh_sum;
            self.max_window_sum[seat] = max_window_sum;
        }
        self.ring_pos = (first_pos + block.len()) % n;
    }

    /// Lane `l` with no sample again (a new run in it), the other lanes unchanged: from here
    /// on it computes, bit for bit, what a fresh accumulator's lane would.
    pub fn restart_lane(&mut self, l: usize) {
        self.we_state.zero_lane(l);
        for state in &mut self.wk_state {
            state.zero_lane(l);
        }
        for entry in &mut self.ring {
            entry[l] = 0.0;
        }
        self.origin[l] = self.ring_pos;
        for seat in 0..MAX_SEATS {
            self.window_sum[seat][l] = 0.0;
            self.fresh_sum[seat][l] = 0.0;
            self.max_window_sum[seat][l] = 0.0;
            self.sum_e[seat][l] = 0.0;
            self.sum_awz2[seat][l] = 0.0;
            self.max_abs_awz[seat][l] = 0.0;
            self.sum_fourth[seat][l] = 0.0;
            self.last_awz[seat][l] = 0.0;
        }
        self.min_ratio_front[l] = f64::INFINITY;
        self.min_ratio_rear[l] = f64::INFINITY;
        self.max_deflection_front[l] = 0.0;
        self.max_deflection_rear[l] = 0.0;
    }

    /// What lane `l`'s samples so far prove (see [`RideSoFar`]).
    pub fn so_far(&self, l: usize) -> RideSoFar {
        let n = self.window as f64;
        let worst = (0..self.seats.len())
            .map(|seat| (self.max_window_sum[seat][l] / n).sqrt())
            .fold(0.0, f64::max);
        RideSoFar {
            worst_mtvv_mps2: worst,
            safety: self.safety(l),
        }
    }

    fn safety(&self, l: usize) -> SafetyMetrics {
        // Before any sample the running minima are +∞: a run of no samples has full loads.
        let finite_or_one = |v: f64| if v.is_finite() { v } else { 1.0 };
        SafetyMetrics {
            min_tyre_load_ratio_front: finite_or_one(
                self.min_ratio_front[l] / self.tyre_divisors[0],
            ),
            min_tyre_load_ratio_rear: finite_or_one(self.min_ratio_rear[l] / self.tyre_divisors[1]),
            max_deflection_front_m: self.max_deflection_front[l],
            max_deflection_rear_m: self.max_deflection_rear[l],
        }
    }

    /// Lane `l`'s comfort and safety metrics after `samples` samples (its whole window).
    pub fn finish(&self, l: usize, samples: u64) -> (ComfortMetrics, SafetyMetrics) {
        self.finish_with_sums(l, samples, &self.lane_sums(l))
    }

    /// Lane `l`'s running sums, three per seat (Σe, Σa_wz², Σ fourth powers; zero past the
    /// seat list): what grows linearly in a periodic steady state (see [`super::steady`]).
    pub fn lane_sums(&self, l: usize) -> [f64; 3 * MAX_SEATS] {
        let mut sums = [0.0; 3 * MAX_SEATS];
        for seat in 0..self.seats.len() {
            sums[3 * seat] = self.sum_e[seat][l];
            sums[3 * seat + 1] = self.sum_awz2[seat][l];
            sums[3 * seat + 2] = self.sum_fourth[seat][l];
        }
        sums
    }

    /// [`Self::finish`] with the running sums `sums` (in [`Self::lane_sums`]' order) in place
    /// of the lane's own, over `samples` samples: a steady-state run's extrapolated figures,
    /// its running maxima and minima as they stand.
    pub fn finish_with_sums(
        &self,
        l: usize,
        samples: u64,
        sums: &[f64; 3 * MAX_SEATS],
    ) -> (ComfortMetrics, SafetyMetrics) {
        let count = samples.max(1) as f64;
        let n = self.window as f64;
        let mut comfort = ComfortMetrics {
            seat_count: self.seats.len(),
            ..ComfortMetrics::default()
        };
        for seat in 0..self.seats.len() {
            let [sum_e, sum_awz2, sum_fourth] = [0, 1, 2].map(|i| sums[3 * seat + i]);
            let rms_awz = (sum_awz2 / count).sqrt();
            let c = SeatComfort {
                position_m: self.seats.positions_m[seat],
                mtvv_mps2: (self.max_window_sum[seat][l] / n).sqrt(),
                vdv_mps1_75: (sum_fourth * self.dt_s).sqrt().sqrt(),
                rms_mps2: (sum_e / count).sqrt(),
                crest_factor: if rms_awz > 0.0 {
                    self.max_abs_awz[seat][l] / rms_awz
                } else {
                    0.0
                },
            };
            comfort.worst_mtvv_mps2 = comfort.worst_mtvv_mps2.max(c.mtvv_mps2);
            comfort.worst_vdv_mps1_75 = comfort.worst_vdv_mps1_75.max(c.vdv_mps1_75);
            comfort.seats[seat] = c;
        }
        (comfort, self.safety(l))
    }
}

/// A [`ComfortAccumulator`] that holds its samples back and takes them `N` at a time, in order,
/// or at once when its figures are read: they can be read only through
/// [`HeldRide::flushed`], so no figure is ever read without every sample so far. The calls
/// are the same and in the same order, so every figure is bit for bit that of taking each
/// sample at once. Why: the batch path takes one sample per step, between two steps'
/// derivatives, where the accumulator's long chains of dependent filter sections held up the
/// processor's reordering window; back to back, a block of samples costs less.
#[derive(Clone, Debug)]
pub struct HeldRide<const L: usize, const N: usize> {
    ride: ComfortAccumulator<L>,
    held: [(RideSample<L>, Lanes<L>, Lanes<L>); N],
    len: usize,
}

impl<const L: usize, const N: usize> HeldRide<L, N> {
    /// `ride`, holding nothing yet.
    pub fn new(ride: ComfortAccumulator<L>) -> Self {
        let zero = [0.0; L];
        let sample = RideSample {
            body_acceleration_mps2: zero,
            pitch_rad: zero,
            pitch_rate_radps: zero,
            pitch_acceleration_radps2: zero,
            tyre_load_ratio_front: zero,
            tyre_load_ratio_rear: zero,
            deflection_front_m: zero,
            deflection_rear_m: zero,
        };
        Self {
            ride,
            held: [(sample, zero, zero); N],
            len: 0,
        }
    }

    /// Takes one sample, with sin θ and cos θ of its pitch, as
    /// [`ComfortAccumulator::observe_with_trig`] does (later, with the next ones).
    #[inline(always)]
    pub fn push(&mut self, sample: RideSample<L>, sin: Lanes<L>, cos: Lanes<L>) {
        self.held[self.len] = (sample, sin, cos);
        self.len += 1;
        if self.len == N {
            self.take_held();
        }
    }

    #[inline(always)]
    fn take_held(&mut self) {
        self.ride.observe_block::<N>(&self.held[..self.len]);
        self.len = 0;
    }

    /// The accumulator, every sample so far taken.
    #[inline(always)]
    pub fn flushed(&mut self) -> &mut ComfortAccumulator<L> {
        self.take_held();
        &mut self.ride
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seat_list_is_checked() {
        assert!(SeatPositions::new(&[]).is_err());
        assert!(SeatPositions::new(&[0.0; MAX_SEATS + 1]).is_err());
        assert!(SeatPositions::new(&[f64::NAN]).is_err());
        assert_eq!(
            SeatPositions::new(&[0.1, -0.8]).unwrap(),
            SeatPositions::default()
        );
    }

    #[test]
    fn running_max_and_min_are_f64_max_and_min_from_a_number() {
        let values = [
            0.5,
            f64::NAN,
            -1.0,
            2.0,
            2.0,
            7.5,
            f64::NAN,
            -3.0,
            f64::INFINITY,
        ];
        let (mut max, mut run_max) = (0.0_f64, 0.0_f64);
        let (mut min, mut run_min) = (f64::INFINITY, f64::INFINITY);
        for v in values {
            (max, run_max) = (max.max(v), running_max(run_max, v));
            (min, run_min) = (min.min(v), running_min(run_min, v));
            assert_eq!(max.to_bits(), run_max.to_bits(), "max after {v}");
            assert_eq!(min.to_bits(), run_min.to_bits(), "min after {v}");
        }
        assert_eq!((run_max, run_min), (f64::INFINITY, -3.0));
    }

    #[test]
    fn tyre_forces_give_the_ratios_bit_for_bit() {
        let (static_front_n, static_rear_n) = (3923.7, 3101.9);
        let seats = SeatPositions::default();
        let mut by_ratio = ComfortAccumulator::<2>::new(seats, 1e-3);
        let mut by_force = ComfortAccumulator::<2>::new(seats, 1e-3)
            .with_tyre_forces(static_front_n, static_rear_n);
        let sample = |front: [f64; 2], rear: [f64; 2]| RideSample {
            body_acceleration_mps2: [0.1, -0.2],
            pitch_rad: [0.0; 2],
            pitch_rate_radps: [0.0; 2],
            pitch_acceleration_radps2: [0.0; 2],
            tyre_load_ratio_front: front,
            tyre_load_ratio_rear: rear,
            deflection_front_m: [0.0; 2],
            deflection_rear_m: [0.0; 2],
        };
        // Forces from a logistic map: irregular, lane 0 lifting off now and then (force 0).
        let mut x = 0.1234_f64;
        for k in 1..=3000_u64 {
            x = 3.9 * x * (1.0 - x);
            let front = [
                (x - 0.2).max(0.0) * 2.0 * static_front_n,
                (0.3 + x) * static_front_n,
            ];
            let rear = [(1.3 - x) * static_rear_n, (0.2 + 0.9 * x) * static_rear_n];
            by_ratio.observe(&sample(
                [front[0] / static_front_n, front[1] / static_front_n],
                [rear[0] / static_rear_n, rear[1] / static_rear_n],
            ));
            by_force.observe(&sample(front, rear));
            if k % 250 == 0 {
                for l in 0..2 {
                    let (a, b) = (by_ratio.so_far(l).safety, by_force.so_far(l).safety);
                    for (u, v) in [
                        (a.min_tyre_load_ratio_front, b.min_tyre_load_ratio_front),
                        (a.min_tyre_load_ratio_rear, b.min_tyre_load_ratio_rear),
                    ] {
                        assert_eq!(u.to_bits(), v.to_bits(), "lane {l} step {k}: {u} vs {v}");
                    }
                }
            }
        }
        for l in 0..2 {
            assert_eq!(by_ratio.finish(l, 3000), by_force.finish(l, 3000));
        }
        // Lane 0 lifted off; lane 1 kept its least ratio 0.3 + min x (the map stays above 0.09).
        let (lifted, kept) = (by_force.finish(0, 3000).1, by_force.finish(1, 3000).1);
        assert_eq!(lifted.min_tyre_load_ratio_front, 0.0);
        let least = kept.min_tyre_load_ratio_front;
        assert!(least > 0.35 && least < 0.5, "{least}");
    }

    #[test]
    fn bilinear_keeps_dc_gain() {
        // At s = 0 (z = 1) the digital section has the analog gain exactly.
        for s in wk_sections().iter().chain(&we_sections()) {
            let analog = s.response(0.0).norm();
            let digital = s.bilinear(1e-3).response(0.0, 1e-3).norm();
            assert!((analog - digital).abs() < 1e-9, "{analog} vs {digital}");
        }
    }

    #[test]
    fn held_samples_give_every_figure_bit_for_bit() {
        let seats = SeatPositions::default();
        let mut direct = ComfortAccumulator::<2>::new(seats, 1e-3);
        let mut held = HeldRide::<2, 5>::new(ComfortAccumulator::<2>::new(seats, 1e-3));
        let mut x = 0.377_f64;
        for k in 1..=2500_u64 {
            // A logistic map: irregular input, and a restart of lane 1 now and then.
            x = 3.9 * x * (1.0 - x);
            let s = RideSample {
                body_acceleration_mps2: [x - 0.5, 0.5 - x * x],
                pitch_rad: [0.01 * x, -0.02 * x],
                pitch_rate_radps: [0.3 * x, 0.1 - x],
                pitch_acceleration_radps2: [2.0 * x - 1.0, x],
                tyre_load_ratio_front: [1.0 + x, 1.5 - x],
                tyre_load_ratio_rear: [0.5 + x, 1.0 - x * 0.5],
                deflection_front_m: [0.02 * x, -0.03 * x],
                deflection_rear_m: [-0.01 * x, 0.04 * x],
            };
            let trig = s.pitch_rad.map(small_angle_sin_cos);
            direct.observe(&s);
            held.push(s, trig.map(|t| t.0), trig.map(|t| t.1));
            // Read at steps that are and are not multiples of the held count.
            if k % 7 == 0 || k % 500 == 0 {
                let ride = held.flushed();
                // As printed: `{:?}` tells -0 from +0, where `==` would not.
                let figures = |r: &ComfortAccumulator<2>, l: usize| {
                    format!("{:?}", (r.so_far(l), r.finish(l, k), r.lane_sums(l)))
                };
                for l in 0..2 {
                    assert_eq!(figures(ride, l), figures(&direct, l), "step {k} lane {l}");
                }
            }
            if k % 613 == 0 {
                held.flushed().restart_lane(1);
                direct.restart_lane(1);
            }
        }
    }

    #[test]
    fn each_lane_window_is_resummed_after_each_n_of_its_samples() {
        // The rule, from its definition and not from the ring's arithmetic: after every n-th
        // sample of a lane since its start, its window sum is the n samples' e summed from 0,
        // oldest first; after any other, the last sum less the sample leaving plus the one
        // coming in. A re-sum one sample early or late gives the same sums to rounding, so
        // the check is bit for bit, at the end of blocks of every length, with lanes
        // restarted at other phases so that their windows come round mid-block.
        const L: usize = 3;
        let mut ride = ComfortAccumulator::<L>::new(SeatPositions::default(), 0.1);
        let n = ride.window;
        assert_eq!(n, 10);
        let seats = ride.seats.len();
        // Per seat and lane: each e since the lane's start, the expected window and fresh sums.
        let mut history = vec![[Vec::<f64>::new(), Vec::new(), Vec::new()]; seats];
        let mut expected = vec![[(0.0_f64, 0.0_f64); L]; seats];
        let mut x = 0.6180_f64;
        let mut samples = 0_usize;
        let mut resums = [0_usize; L];
        for (b, len) in (0..120).map(|b| (b, 1 + b % 8)) {
            let block: Vec<_> = (0..len)
                .map(|_| {
                    x = 3.9 * x * (1.0 - x);
                    let lanes = [x - 0.4, 0.7 * x * x - 0.2, 0.9 - 1.3 * x];
                    let s = RideSample {
                        body_acceleration_mps2: lanes.map(|a| 7.0 * a),
                        pitch_rad: lanes.map(|a| 0.02 * a),
                        pitch_rate_radps: lanes.map(|a| 0.5 * a),
                        pitch_acceleration_radps2: lanes.map(|a| 3.0 * a * a - 1.0),
                        tyre_load_ratio_front: [1.0; L],
                        tyre_load_ratio_rear: [1.0; L],
                        deflection_front_m: [0.0; L],
                        deflection_rear_m: [0.0; L],
                    };
                    let trig = s.pitch_rad.map(small_angle_sin_cos);
                    (s, trig.map(|t| t.0), trig.map(|t| t.1))
                })
                .collect();
            let first_pos = ride.ring_pos;
            ride.observe_block::<8>(&block);
            samples += len;
            for seat in 0..seats {
                for t in 0..len {
                    let e = ride.ring[seat * n + (first_pos + t) % n];
                    for l in 0..L {
                        let h = &mut history[seat][l];
                        h.push(e[l]);
                        let k = h.len();
                        let old = if k > n { h[k - 1 - n] } else { 0.0 };
                        let (window, fresh) = &mut expected[seat][l];
                        *window = *window - old + e[l];
                        *fresh += e[l];
                        if k.is_multiple_of(n) {
                            *window = h[k - n..].iter().fold(0.0, |sum, e| sum + e);
                            assert_eq!(window.to_bits(), fresh.to_bits());
                            *fresh = 0.0;
                            resums[l] += usize::from(seat == 0);
                        }
                    }
                }
                for l in 0..L {
                    let (window, fresh) = expected[seat][l];
                    let got = (ride.window_sum[seat][l], ride.fresh_sum[seat][l]);
                    assert_eq!(
                        (got.0.to_bits(), got.1.to_bits()),
                        (window.to_bits(), fresh.to_bits()),
                        "block {b}, {samples} samples, seat {seat}, lane {l}: {got:?}, expected \
                         {:?}",
                        (window, fresh)
                    );
                }
            }
            // Lanes 1 and 2 restarted now and then, at other phases of lane 0's window.
            for (l, every) in [(1, 23), (2, 37)] {
                if b % every == every - 1 {
                    ride.restart_lane(l);
                    for h in &mut history {
                        h[l].clear();
                    }
                    for e in &mut expected {
                        e[l] = (0.0, 0.0);
                    }
                }
            }
        }
        assert!(resums.iter().all(|&r| r > 30), "{resums:?}");
    }
}
