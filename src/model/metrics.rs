//! Ride-comfort and safety metrics over the evaluation window (docs/model.md "Evaluation window
//! and metrics"): root mean squares of samples taken after every integration step, and the
//! ISO 2631-1 comfort and safety figures of [`super::comfort`].

use super::comfort::{
    ComfortAccumulator, ComfortMetrics, RideSample, SafetyMetrics, SeatPositions,
};
use super::steady::{Extrapolation, SteadyWatch, Tally};
use serde::{Deserialize, Serialize};

/// What the simulation shows an observer after each step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t_s: f64,
    /// Body displacement x_b (m).
    pub body_displacement_m: f64,
    /// Body pitch θ (rad, nose-down positive).
    pub pitch_rad: f64,
    /// Front suspension deflection x_b − l_f sin θ − x_f (m).
    pub deflection_front_m: f64,
    /// Rear suspension deflection x_b + l_r sin θ − x_r (m).
    pub deflection_rear_m: f64,
    /// Front dynamic tyre load F_f1 − (m_bf + m_f)g (N).
    pub tyre_load_front_n: f64,
    /// Rear dynamic tyre load F_r1 − (m_br + m_r)g (N).
    pub tyre_load_rear_n: f64,
    /// Body acceleration ẍ_b (m/s²).
    pub body_acceleration_mps2: f64,
    /// Pitch rate θ̇ (rad/s).
    pub pitch_rate_radps: f64,
    /// Pitch acceleration θ̈ (rad/s²).
    pub pitch_acceleration_radps2: f64,
    /// Front tyre force over its static load, F_f1 / ((m_bf + m_f) g) (-).
    pub tyre_load_ratio_front: f64,
    /// Rear tyre force over its static load, F_r1 / ((m_br + m_r) g) (-).
    pub tyre_load_ratio_rear: f64,
    /// Whether a tyre force is 0 (the wheel has left the road).
    pub wheel_lift: bool,
}

impl Sample {
    /// The sample as lane 0 of a [`RideSample`].
    #[inline(always)]
    pub fn ride(&self) -> RideSample<1> {
        RideSample {
            body_acceleration_mps2: [self.body_acceleration_mps2],
            pitch_rad: [self.pitch_rad],
            pitch_rate_radps: [self.pitch_rate_radps],
            pitch_acceleration_radps2: [self.pitch_acceleration_radps2],
            tyre_load_ratio_front: [self.tyre_load_ratio_front],
            tyre_load_ratio_rear: [self.tyre_load_ratio_rear],
            deflection_front_m: [self.deflection_front_m],
            deflection_rear_m: [self.deflection_rear_m],
        }
    }
}

/// Receives every sample of a simulation. Generic, so the metrics-only path costs nothing.
pub trait Observer {
    /// Called once per step, in time order.
    fn observe(&mut self, sample: &Sample);

    /// Whether the run may end after `samples` samples, the rest extrapolated (the opt-in
    /// steady-state shortcut of [`super::steady`]): never, unless the observer says so.
    #[inline(always)]
    fn settled(&mut self, _samples: u64) -> bool {
        false
    }
}

impl<T: Observer + ?Sized> Observer for &mut T {
    #[inline(always)]
    fn observe(&mut self, sample: &Sample) {
        (**self).observe(sample);
    }

    #[inline(always)]
    fn settled(&mut self, samples: u64) -> bool {
        (**self).settled(samples)
    }
}

impl<A: Observer, B: Observer> Observer for (A, B) {
    #[inline(always)]
    fn observe(&mut self, sample: &Sample) {
        self.0.observe(sample);
        self.1.observe(sample);
    }
}

/// The six rms metrics of docs/model.md, in SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RmsMetrics {
    /// rms of body displacement x_b (m).
    pub body_displacement_m: f64,
    /// rms of front suspension deflection (m).
    pub deflection_front_m: f64,
    /// rms of rear suspension deflection (m).
    pub deflection_rear_m: f64,
    /// rms of front dynamic tyre load (N).
    pub tyre_load_front_n: f64,
    /// rms of rear dynamic tyre load (N).
    pub tyre_load_rear_n: f64,
    /// rms of body acceleration (m/s²); reported, not part of the objective.
    pub body_acceleration_mps2: f64,
}

impl RmsMetrics {
    /// Metrics 1–5 of docs/model.md, the ones the objective weighs, in that order.
    pub fn objective_terms(&self) -> [f64; 5] {
        [
            self.body_displacement_m,
            self.deflection_front_m,
            self.deflection_rear_m,
            self.tyre_load_front_n,
            self.tyre_load_rear_n,
        ]
    }

    /// All six rms values, the objective's five then body acceleration (m, m, m, N, N,
    /// m/s²).
    pub fn values(&self) -> [f64; 6] {
        let [x, df, dr, lf, lr] = self.objective_terms();
        [x, df, dr, lf, lr, self.body_acceleration_mps2]
    }
}

/// The outcome of one simulated run over its evaluation window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// The rms values.
    pub rms: RmsMetrics,
    /// Whether any tyre force hit 0 at a sample.
    pub wheel_lift: bool,
    /// ISO 2631-1 comfort at the seats.
    pub comfort: ComfortMetrics,
    /// Tyre-load and deflection margins.
    pub safety: SafetyMetrics,
    /// The window's length T (s).
    pub window_s: f64,
    /// Number of samples (integration steps) of the window: all taken, except that a run the
    /// opt-in steady-state shortcut ended early counts the samples it was extrapolated to.
    pub samples: u64,
}

/// Which of a run's [`Metrics`] are computed. The rms metrics always are; the comfort and
/// safety figures cost 15–25 % of a step (BENCHMARKS.md, issue 12), so a search whose
/// objective does not read them (the paper's F) skips them, and whatever is published is
/// evaluated again with them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Figures {
    /// The rms metrics and the wheel-lift flag only (what F reads): `comfort` and `safety`
    /// are left at their defaults, which are not the run's figures.
    Paper,
    /// Every metric, the ISO 2631-1 comfort and the safety margins included.
    #[default]
    Comfort,
}

/// Accumulates the sums of squares of the rms metrics (and whether a wheel lifted).
#[derive(Clone, Copy, Debug, Default)]
pub struct RmsAccumulator {
    sum_sq: [f64; 6],
    count: u64,
    wheel_lift: bool,
}

impl Observer for RmsAccumulator {
    #[inline(always)]
    fn observe(&mut self, s: &Sample) {
        let values = [
            s.body_displacement_m,
            s.deflection_front_m,
            s.deflection_rear_m,
            s.tyre_load_front_n,
            s.tyre_load_rear_n,
            s.body_acceleration_mps2,
        ];
        for (acc, v) in self.sum_sq.iter_mut().zip(values) {
            *acc += v * v;
        }
        self.count += 1;
        self.wheel_lift |= s.wheel_lift;
    }
}

impl RmsAccumulator {
    /// A lower bound of the objective Σ ω_i · rms_i / ref_i over metrics 1–5 (positive
    /// weights only, as `Objective::score` sums them) that the run will reach once it has
    /// taken `total_samples` samples: sums of squares only grow, so the rms over the full
    /// window is at least √(partial sum / total samples). Exact in floating point too, since
    /// every operation in it is monotone. With `total_samples` = [`Self::samples`] it is the
    /// objective of the samples so far.
    pub fn objective_lower_bound(
        &self,
        total_samples: u64,
        weights: &[f64; 5],
        reference: &[f64; 5],
    ) -> f64 {
        let n = total_samples.max(1) as f64;
        (0..5)
            .filter(|&i| weights[i] > 0.0)
            .map(|i| weights[i] * (self.sum_sq[i] / n).sqrt() / reference[i])
            .sum()
    }

    /// The sums of squares, in the order of [`RmsMetrics`]' fields.
    pub fn sums(&self) -> [f64; 6] {
        self.sum_sq
    }

    /// These sums (taken when the run settled) extended to its window by `e`.
    pub fn extrapolated(&self, e: &Extrapolation) -> Self {
        Self {
            sum_sq: e.tested(&self.sum_sq),
            count: e.total_samples,
            wheel_lift: self.wheel_lift,
        }
    }

    /// Number of samples seen.
    pub fn samples(&self) -> u64 {
        self.count
    }

    /// The rms metrics over all samples seen.
    pub fn rms(&self) -> RmsMetrics {
        let n = self.count.max(1) as f64;
        let rms = self.sum_sq.map(|s| (s / n).sqrt());
        RmsMetrics {
            body_displacement_m: rms[0],
            deflection_front_m: rms[1],
            deflection_rear_m: rms[2],
            tyre_load_front_n: rms[3],
            tyre_load_rear_n: rms[4],
            body_acceleration_mps2: rms[5],
        }
    }

    /// Whether a wheel lifted at any sample seen.
    pub fn wheel_lift(&self) -> bool {
        self.wheel_lift
    }

    /// The [`Metrics`] of a run that has ended with these sums and lane `l` of `ride`, over a
    /// window of `window_s` seconds: extended to the window by `steady` if the run settled
    /// (the steady-state shortcut), else as they stand. One rule for the scalar path and
    /// every batch lane.
    pub fn finish_run<const L: usize>(
        &self,
        ride: &ComfortAccumulator<L>,
        l: usize,
        steady: Option<&SteadyWatch>,
        window_s: f64,
    ) -> Metrics {
        match steady.and_then(SteadyWatch::settled) {
            Some(e) => self.extrapolated(e).finish(e.ride(ride, l), window_s),
            None => self.finish(ride.finish(l, self.samples()), window_s),
        }
    }

    /// The [`Metrics`] of a run with these sums, its comfort figures and its window.
    pub fn finish(
        &self,
        (comfort, safety): (ComfortMetrics, SafetyMetrics),
        window_s: f64,
    ) -> Metrics {
        Metrics {
            rms: self.rms(),
            wheel_lift: self.wheel_lift,
            comfort,
            safety,
            window_s,
            samples: self.count,
        }
    }
}

/// [`RmsAccumulator`]s of `N` lanes at once, as structure-of-arrays so that the sums
/// vectorise (the batch path). Each lane sums exactly what a `RmsAccumulator` fed the same
/// samples sums, in the same order: [`RmsLanes::lane`] is bit-identical to it.
#[derive(Clone, Copy, Debug)]
pub struct RmsLanes<const N: usize> {
    /// Sums of squares, in the order of `RmsAccumulator::sum_sq`, per lane.
    sum_sq: [[f64; N]; 6],
    count: [u64; N],
    wheel_lift: [bool; N],
}

/// One sample of every lane, in SI units (see [`Sample`] for each quantity).
#[derive(Clone, Copy, Debug)]
pub struct RmsSample<'a, const N: usize> {
    /// Body displacement x_b (m).
    pub body_displacement_m: &'a [f64; N],
    /// Front suspension deflection (m).
    pub deflection_front_m: &'a [f64; N],
    /// Rear suspension deflection (m).
    pub deflection_rear_m: &'a [f64; N],
    /// Front dynamic tyre load (N).
    pub tyre_load_front_n: &'a [f64; N],
    /// Rear dynamic tyre load (N).
    pub tyre_load_rear_n: &'a [f64; N],
    /// Body acceleration (m/s²).
    pub body_acceleration_mps2: &'a [f64; N],
    /// Whether a tyre force is 0.
    pub wheel_lift: &'a [bool; N],
}

impl<const N: usize> Default for RmsLanes<N> {
    fn default() -> Self {
        Self {
            sum_sq: [[0.0; N]; 6],
            count: [0; N],
            wheel_lift: [false; N],
        }
    }
}

// Index loops over lanes: the structure-of-arrays idiom the vectoriser turns into SIMD.
#[allow(clippy::needless_range_loop)]
impl<const N: usize> RmsLanes<N> {
    /// Adds the sample to the lanes where `active` holds. An inactive lane adds +0.0, which
    /// leaves its sums (all ≥ +0.0) exactly as they are: no branch per lane.
    #[inline(always)]
    pub fn observe(&mut self, s: &RmsSample<N>, active: &[bool; N]) {
        // One lane loop per quantity, each on its own arrays: with the six inputs in an array
        // of references, LLVM vectorised across the quantities instead (with gathers and
        // scatters, a third of the AVX-512 kernel's time; BENCHMARKS.md, session 14).
        #[inline(always)]
        fn add_squares<const N: usize>(sums: &mut [f64; N], x: &[f64; N], active: &[bool; N]) {
            for l in 0..N {
                let square = x[l] * x[l];
                sums[l] += if active[l] { square } else { 0.0 };
            }
        }
        let [b, df, dr, tf, tr, a] = &mut self.sum_sq;
        add_squares(b, s.body_displacement_m, active);
        add_squares(df, s.deflection_front_m, active);
        add_squares(dr, s.deflection_rear_m, active);
        add_squares(tf, s.tyre_load_front_n, active);
        add_squares(tr, s.tyre_load_rear_n, active);
        add_squares(a, s.body_acceleration_mps2, active);
        for l in 0..N {
            self.count[l] += u64::from(active[l]);
            self.wheel_lift[l] |= active[l] & s.wheel_lift[l];
        }
    }

    /// Lane `l` empty again (a new run in it), the other lanes unchanged.
    pub fn restart_lane(&mut self, l: usize) {
        for sums in &mut self.sum_sq {
            sums[l] = 0.0;
        }
        self.count[l] = 0;
        self.wheel_lift[l] = false;
    }

    /// Lane `l`'s sums as a [`RmsAccumulator`].
    pub fn lane(&self, l: usize) -> RmsAccumulator {
        RmsAccumulator {
            sum_sq: std::array::from_fn(|i| self.sum_sq[i][l]),
            count: self.count[l],
            wheel_lift: self.wheel_lift[l],
        }
    }
}

/// Every metric of one run: the rms sums and the comfort and safety figures.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    rms: RmsAccumulator,
    ride: ComfortAccumulator<1>,
    steady: Option<SteadyWatch>,
}

impl MetricsAccumulator {
    /// An accumulator for a run sampled every `dt_s` seconds, comfort taken at `seats`.
    pub fn new(seats: SeatPositions, dt_s: f64) -> Self {
        Self {
            rms: RmsAccumulator::default(),
            ride: ComfortAccumulator::new(seats, dt_s),
            steady: None,
        }
    }

    /// The accumulator with the steady-state shortcut's `watch` (`None`: the exact path).
    pub fn with_steady(self, watch: Option<SteadyWatch>) -> Self {
        Self {
            steady: watch,
            ..self
        }
    }

    /// The metrics of the samples seen, for a window of `window_s` seconds (extrapolated to
    /// it when the run settled).
    pub fn finish(&self, window_s: f64) -> Metrics {
        self.rms
            .finish_run(&self.ride, 0, self.steady.as_ref(), window_s)
    }
}

impl Observer for MetricsAccumulator {
    #[inline(always)]
    fn observe(&mut self, s: &Sample) {
        self.rms.observe(s);
        self.ride.observe(&s.ride());
    }

    #[inline(always)]
    fn settled(&mut self, samples: u64) -> bool {
        match &mut self.steady {
            Some(watch) => {
                if watch.is_due(samples) {
                    watch.check(samples, Tally::of(&self.rms, &self.ride, 0));
                }
                watch.stops_at(samples)
            }
            None => false,
        }
    }
}

/// Records every `stride`-th sample, for plots.
#[derive(Clone, Debug)]
pub struct TimeSeries {
    /// Keep one sample in `stride` (≥ 1).
    pub stride: u64,
    seen: u64,
    /// The kept samples, in time order.
    pub samples: Vec<Sample>,
}

impl TimeSeries {
    /// A recorder keeping one sample in `stride` (0 is taken as 1).
    pub fn new(stride: u64) -> Self {
        Self {
            stride: stride.max(1),
            seen: 0,
            samples: Vec::new(),
        }
    }
}

impl Observer for TimeSeries {
    fn observe(&mut self, sample: &Sample) {
        if self.seen.is_multiple_of(self.stride) {
            self.samples.push(*sample);
        }
        self.seen += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_of_known_samples() {
        let mut acc = RmsAccumulator::default();
        for v in [3.0, -4.0] {
            acc.observe(&Sample {
                body_displacement_m: v,
                ..Sample::default()
            });
        }
        assert!((acc.rms().body_displacement_m - (12.5f64).sqrt()).abs() < 1e-15);
        assert_eq!(acc.samples(), 2);
        assert!(!acc.wheel_lift());
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn rms_lanes_sum_as_one_accumulator_per_lane() {
        let mut lanes = RmsLanes::<3>::default();
        let mut single = [RmsAccumulator::default(); 3];
        for step in 0..50 {
            let v = |l: usize, i: usize| ((step * 7 + l * 3 + i) as f64 * 0.37).sin() * 1e3;
            let values: [[f64; 3]; 6] = std::array::from_fn(|i| std::array::from_fn(|l| v(l, i)));
            let lift = [step == 20, false, step % 9 == 0];
            // Lane 1 stops at step 30 (its window ends), lane 2 never stops.
            let active = [true, step < 30, true];
            lanes.observe(
                &RmsSample {
                    body_displacement_m: &values[0],
                    deflection_front_m: &values[1],
                    deflection_rear_m: &values[2],
                    tyre_load_front_n: &values[3],
                    tyre_load_rear_n: &values[4],
                    body_acceleration_mps2: &values[5],
                    wheel_lift: &lift,
                },
                &active,
            );
            for l in 0..3 {
                if active[l] {
                    single[l].observe(&Sample {
                        body_displacement_m: values[0][l],
                        deflection_front_m: values[1][l],
                        deflection_rear_m: values[2][l],
                        tyre_load_front_n: values[3][l],
                        tyre_load_rear_n: values[4][l],
                        body_acceleration_mps2: values[5][l],
                        wheel_lift: lift[l],
                        ..Sample::default()
                    });
                }
            }
        }
        for l in 0..3 {
            let (a, b) = (lanes.lane(l), single[l]);
            assert_eq!(a.sum_sq, b.sum_sq, "lane {l}");
            assert_eq!(a.samples(), b.samples());
            assert_eq!(a.wheel_lift(), b.wheel_lift());
        }
        assert_eq!(lanes.lane(1).samples(), 30);
        assert!(lanes.lane(0).wheel_lift() && !lanes.lane(1).wheel_lift());
    }

    #[test]
    fn time_series_strides() {
        let mut ts = TimeSeries::new(3);
        for i in 0..10 {
            ts.observe(&Sample {
                t_s: i as f64,
                ..Sample::default()
            });
        }
        let times: Vec<f64> = ts.samples.iter().map(|s| s.t_s).collect();
        assert_eq!(times, vec![0.0, 3.0, 6.0, 9.0]);
    }
}
