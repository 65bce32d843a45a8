//! The periodic steady state of an unbounded field: an opt-in shortcut that ends a run early
//! once its sums verifiably grow by the same amount every road period, and extrapolates them
//! to the window (docs/model.md, "The steady-state shortcut"). Off (tolerance 0) by default:
//! the exact path, bit for bit.
//!
//! One rule for the scalar path and the batch kernels: a run's [`SteadyWatch`] sees its sums at
//! the ends of blocks of whole road periods, and [`Extrapolation`] extends them. Both depend
//! only on the run's own point and samples, so batching and thread count change nothing.

use super::comfort::{ComfortAccumulator, ComfortMetrics, SafetyMetrics};
use super::metrics::RmsAccumulator;
use super::road::Road;
use super::simulation::SimulationConfig;

/// Shortest block (s): long enough that a block's sum is not dominated by the rounding of
/// the road period to whole steps.
const MIN_BLOCK_S: f64 = 1.0;

/// Largest n tried for a common period n·λ = m·P of the bump pitch P and the wavelength λ.
const MAX_PERIOD_MULTIPLE: u32 = 8;

/// Relative mismatch under which n·λ/P counts as a whole number m.
const COMMENSURATE_TOLERANCE: f64 = 1e-9;

/// The sums a run's test reads: the six rms sums of squares, in `RmsAccumulator`'s order.
pub const TESTED_SUMS: usize = 6;

/// The space period (m) after which the road repeats: the bump pitch, the unevenness
/// wavelength, or a common multiple of both (n·λ = m·P, n ≤ 8). `None` for a counted field or
/// when the two are incommensurate.
pub fn road_period_m(road: &Road) -> Option<f64> {
    if road.count != 0 {
        return None;
    }
    let pitch_m = road.period_m();
    let wavelength_m = road.unevenness_wavelength_m;
    if road.unevenness_amplitude_m == 0.0 {
        return Some(pitch_m);
    }
    if road.height_m == 0.0 {
        return Some(wavelength_m);
    }
    (1..=MAX_PERIOD_MULTIPLE).find_map(|n| {
        let m = f64::from(n) * wavelength_m / pitch_m;
        let whole = m.round();
        (whole >= 1.0 && (m - whole).abs() <= COMMENSURATE_TOLERANCE * m)
            .then(|| f64::from(n) * wavelength_m)
    })
}

/// The block (in steps) over which a run at `speed_mps` is compared: K whole road periods,
/// K the smallest count reaching [`MIN_BLOCK_S`] or, up to twice that, the one whose length
/// is nearest a whole number of steps (a block that is not whole periods shifts the road's
/// phase from one block to the next). `None` when the shortcut cannot apply.
pub fn block_steps(road: &Road, speed_mps: f64, dt_s: f64) -> Option<u64> {
    let period_s = road_period_m(road)? / speed_mps;
    let period_steps = period_s / dt_s;
    if !(period_steps.is_finite() && period_steps > 0.0) {
        return None;
    }
    let first = (MIN_BLOCK_S / period_s).ceil().max(1.0) as u64;
    let misfit = |k: u64| {
        let steps = k as f64 * period_steps;
        (steps - steps.round()).abs() / steps
    };
    let best = (first..=2 * first).fold(
        first,
        |best, k| {
            if misfit(k) < misfit(best) {
                k
            } else {
                best
            }
        },
    );
    Some(((best as f64 * period_steps).round() as u64).max(1))
}

/// A run's sums at a block's end: what the test compares and what is extrapolated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tally {
    /// The tested sums: the rms sums of squares (see [`TESTED_SUMS`]).
    pub tested: [f64; TESTED_SUMS],
    /// Whether a wheel has lifted so far.
    pub wheel_lift: bool,
    /// Sums extrapolated but not tested (the comfort figures' sums; zero when not computed).
    pub carried: [f64; CARRIED_SUMS],
}

impl Tally {
    /// The sums before any sample.
    pub const ZERO: Self = Self {
        tested: [0.0; TESTED_SUMS],
        wheel_lift: false,
        carried: [0.0; CARRIED_SUMS],
    };

    /// Lane `l`'s sums: its rms sums and, carried, its comfort sums (zero when the comfort
    /// figures are not computed: they then stay zero, and so does their growth).
    #[inline]
    pub fn of<const L: usize>(
        rms: &RmsAccumulator,
        ride: &ComfortAccumulator<L>,
        l: usize,
    ) -> Self {
        Self {
            tested: rms.sums(),
            wheel_lift: rms.wheel_lift(),
            carried: ride.lane_sums(l),
        }
    }
}

/// Sums carried along untested: three per seat (see `ComfortAccumulator::lane_sums`).
pub const CARRIED_SUMS: usize = 3 * super::comfort::MAX_SEATS;

/// How a settled run's sums extend to its window. The blocks (of B samples) are laid out
/// backwards from the window's end N, so the run settles at a block end n with N − n = q·B
/// exactly: each sum grows by q times its growth over the last block, and the window's last
/// samples are stood for by samples of the same road phase (not by an average over a period).
/// Every growth is ≥ 0 (sums of squares only grow), so an extrapolated sum is never below the
/// partial one: a lower bound proven from partial sums (the optimiser's cutoff) holds for the
/// extrapolated result too.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extrapolation {
    /// Samples simulated: the run's stop n.
    pub samples: u64,
    /// Samples of the whole window.
    pub total_samples: u64,
    /// Growth of every sum over the last block.
    growth: Tally,
    /// Blocks not simulated: q = (N − n) / B.
    blocks_left: f64,
}

impl Extrapolation {
    /// `partial` (a tested sum at the stop) extended to the window.
    fn extend(&self, partial: f64, growth: f64) -> f64 {
        partial + growth * self.blocks_left
    }

    /// The tested sums at the stop, extended to the window.
    pub fn tested(&self, partial: &[f64; TESTED_SUMS]) -> [f64; TESTED_SUMS] {
        std::array::from_fn(|i| self.extend(partial[i], self.growth.tested[i]))
    }

    /// The carried sums at the stop, extended to the window.
    pub fn carried(&self, partial: &[f64; CARRIED_SUMS]) -> [f64; CARRIED_SUMS] {
        std::array::from_fn(|i| self.extend(partial[i], self.growth.carried[i]))
    }

    /// Lane `l`'s comfort and safety figures (taken at the stop) extended to the window: the
    /// sums extrapolated, the running maxima and minima as they stand.
    pub fn ride<const L: usize>(
        &self,
        ride: &ComfortAccumulator<L>,
        l: usize,
    ) -> (ComfortMetrics, SafetyMetrics) {
        ride.finish_with_sums(l, self.total_samples, &self.carried(&ride.lane_sums(l)))
    }
}

/// Watches one run for its periodic steady state. The test, at the end of every block of
/// whole road periods: each tested sum grew over this block by the same amount as over the
/// one before, to the relative tolerance, and the wheel-lift flag did not change.
#[derive(Clone, Copy, Debug)]
pub struct SteadyWatch {
    tolerance: f64,
    block_steps: u64,
    total_samples: u64,
    /// Sample count of the next block end.
    next_check: u64,
    /// The sums at the last block end, and their growth over the block before it.
    last: Option<(Tally, Option<Tally>)>,
    settled: Option<Extrapolation>,
}

impl SteadyWatch {
    /// The watch of a run at `speed_mps` over `total_samples` samples, or `None` when the
    /// shortcut is off (`config.steady_state_tolerance` = 0), the road is not periodic, or the
    /// window is too short for a stop before its end (two blocks after the first block end,
    /// at N mod B samples).
    pub fn for_run(
        road: &Road,
        speed_mps: f64,
        config: &SimulationConfig,
        total_samples: u64,
    ) -> Option<Self> {
        let tolerance = config.steady_state_tolerance;
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return None;
        }
        let block_steps = block_steps(road, speed_mps, config.dt_s)?;
        let offset = total_samples % block_steps;
        // A block end at 0 samples: the sums before the first sample, all zero.
        let (next_check, last) = if offset == 0 {
            (block_steps, Some((Tally::ZERO, None)))
        } else {
            (offset, None)
        };
        (offset + block_steps.saturating_mul(2) < total_samples).then_some(Self {
            tolerance,
            block_steps,
            total_samples,
            next_check,
            last,
            settled: None,
        })
    }

    /// Whether the run's sums are wanted now, after `samples` samples (a block end before the
    /// window's end, and not settled yet). Cheap: called after every sample.
    #[inline(always)]
    pub fn is_due(&self, samples: u64) -> bool {
        samples == self.next_check
    }

    /// The sample count at which [`Self::is_due`] next holds (`u64::MAX`: never again).
    #[inline(always)]
    pub fn next_due(&self) -> u64 {
        self.next_check
    }

    /// Takes the sums at a block end (after [`Self::is_due`] said so); true when the run has
    /// settled, and from then on [`Self::settled`] says where it stops and how to extend it.
    pub fn check(&mut self, samples: u64, now: Tally) -> bool {
        let growth = self.last.map(|(last, _)| Tally {
            tested: std::array::from_fn(|i| now.tested[i] - last.tested[i]),
            wheel_lift: now.wheel_lift != last.wheel_lift,
            carried: std::array::from_fn(|i| now.carried[i] - last.carried[i]),
        });
        let settled = match (growth, self.last.and_then(|(_, g)| g)) {
            (Some(g), Some(before)) => {
                !g.wheel_lift
                    && !before.wheel_lift
                    && (0..TESTED_SUMS).all(|i| {
                        (g.tested[i] - before.tested[i]).abs() <= self.tolerance * g.tested[i]
                    })
            }
            _ => false,
        };
        self.last = Some((now, growth));
        self.next_check = samples + self.block_steps;
        if settled {
            self.settled = growth.map(|g| Extrapolation {
                samples,
                total_samples: self.total_samples,
                growth: g,
                blocks_left: ((self.total_samples - samples) / self.block_steps) as f64,
            });
            // Never due again: the run stops here.
            self.next_check = u64::MAX;
        } else if self.next_check >= self.total_samples {
            self.next_check = u64::MAX;
        }
        settled
    }

    /// How the run's sums extend to the window, once it has settled.
    pub fn settled(&self) -> Option<&Extrapolation> {
        self.settled.as_ref()
    }

    /// Whether the run stops after `samples` samples (it has settled, and this is its stop).
    #[inline(always)]
    pub fn stops_at(&self, samples: u64) -> bool {
        self.settled.is_some_and(|e| e.samples == samples)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BumpShape;

    #[test]
    fn periods_of_roads() {
        let road = Road::new(BumpShape::Trapezoid);
        assert_eq!(road_period_m(&road), Some(2.0));
        let odd = Road {
            unevenness_wavelength_m: 1.5,
            ..road.clone()
        };
        assert_eq!(road_period_m(&odd), Some(3.0));
        let irrational = Road {
            unevenness_wavelength_m: std::f64::consts::SQRT_2,
            ..road.clone()
        };
        assert_eq!(road_period_m(&irrational), None);
        let counted = Road {
            count: 6,
            ..road.clone()
        };
        assert_eq!(road_period_m(&counted), None);
        // 1 km/h over 2 m: 7.2 s, 7200 steps of 1 ms; 60 km/h: 0.12 s, nine periods ≥ 1 s.
        assert_eq!(block_steps(&road, 1.0 / 3.6, 1e-3), Some(7200));
        assert_eq!(block_steps(&road, 60.0 / 3.6, 1e-3), Some(1080));
    }

    fn tally(v: f64) -> Tally {
        Tally {
            tested: [v; TESTED_SUMS],
            wheel_lift: false,
            carried: [2.0 * v; CARRIED_SUMS],
        }
    }

    #[test]
    fn settles_on_equal_growth_and_extends_linearly() {
        let config = SimulationConfig {
            steady_state_tolerance: 1e-3,
            ..SimulationConfig::default()
        };
        let road = Road::new(BumpShape::Trapezoid);
        // 100 000 samples = 13 blocks of 7 200 and 6 400: block ends at 6 400 + k·7 200.
        let mut w = SteadyWatch::for_run(&road, 1.0 / 3.6, &config, 100_000).unwrap();
        assert!(!w.is_due(7200) && w.is_due(6400));
        assert!(!w.check(6400, tally(5.0)));
        assert!(!w.check(13_600, tally(8.0)));
        // Growth 3, then 2: not settled; then 2.001, within 1e-3 of the 2 before: settled.
        assert!(!w.check(20_800, tally(10.0)));
        assert!(w.check(28_000, tally(12.001)));
        let e = *w.settled().unwrap();
        assert_eq!((e.samples, e.total_samples), (28_000, 100_000));
        assert!(w.stops_at(28_000));
        let blocks = 10.0;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b;
        assert!(close(e.tested(&[12.001; 6])[0], 12.001 + 2.001 * blocks));
        assert!(close(
            e.carried(&[24.002; CARRIED_SUMS])[0],
            24.002 + 4.002 * blocks
        ));
        assert!(!w.is_due(36_000));
    }

    #[test]
    fn off_counted_or_short_runs_are_not_watched() {
        let road = Road::new(BumpShape::Trapezoid);
        let off = SimulationConfig::default();
        assert!(SteadyWatch::for_run(&road, 5.0, &off, 120_000).is_none());
        let on = SimulationConfig {
            steady_state_tolerance: 1e-4,
            ..off
        };
        assert!(SteadyWatch::for_run(&road, 5.0, &on, 120_000).is_some());
        let counted = Road {
            count: 3,
            ..road.clone()
        };
        assert!(SteadyWatch::for_run(&counted, 5.0, &on, 120_000).is_none());
        // 1 km/h: blocks of 7.2 s; a 20 s window cannot stop before its end, a 21.6 s one can
        // (block ends at 0, 7.2 and 14.4 s).
        assert!(SteadyWatch::for_run(&road, 1.0 / 3.6, &on, 20_000).is_none());
        let w = SteadyWatch::for_run(&road, 1.0 / 3.6, &on, 21_600).unwrap();
        assert!(w.is_due(7200));
    }
}
