//! The objectives that score a simulated run: the product's `comfort` objective (docs/model.md
//! "Comfort and safety": the fastest crossing within an ISO 2631-1 comfort limit and the
//! tyre-load and travel margins) and the paper's weighted objective F (Eq. 19, `paper`), with
//! affinity 1/objective for the optimiser.

use crate::model::batch::{simulate_batch_below, RunBound};
use crate::model::comfort::RideSoFar;
use crate::model::metrics::RmsAccumulator;
use crate::model::{
    simulate, Figures, Metrics, OperatingPoint, Road, SafetyMetrics, SimulationConfig,
    SimulationError, Vehicle,
};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Which objective the optimiser minimises.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveMode {
    /// J of docs/model.md: the fastest crossing within the comfort and safety limits.
    #[default]
    Comfort,
    /// F of the paper's Eq. 19: weighted rms ratios against the reference point.
    Paper,
}

impl ObjectiveMode {
    /// The figures a search under this objective needs for every point it tries: F reads
    /// the rms metrics only, J the comfort and safety figures too.
    pub fn search_figures(self) -> Figures {
        match self {
            ObjectiveMode::Comfort => Figures::Comfort,
            ObjectiveMode::Paper => Figures::Paper,
        }
    }

    /// The name used in parameters, on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            ObjectiveMode::Comfort => "comfort",
            ObjectiveMode::Paper => "paper",
        }
    }
}

impl fmt::Display for ObjectiveMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An objective mode name that is neither `comfort` nor `paper`.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("unknown objective mode {0:?} (expected comfort or paper)")]
pub struct UnknownMode(pub String);

impl FromStr for ObjectiveMode {
    type Err = UnknownMode;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "comfort" => Ok(ObjectiveMode::Comfort),
            "paper" => Ok(ObjectiveMode::Paper),
            other => Err(UnknownMode(other.to_string())),
        }
    }
}

/// The limits of the comfort objective (docs/model.md "Two objectives").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComfortLimits {
    /// Highest worst-seat MTVV M (m/s²).
    pub mtvv_limit_mps2: f64,
    /// Least tyre load ratio r, either axle (-).
    pub min_tyre_load_ratio: f64,
    /// Largest |suspension deflection| δ, either axle (m).
    pub max_deflection_m: f64,
}

impl Default for ComfortLimits {
    fn default() -> Self {
        Self {
            mtvv_limit_mps2: 3.0,
            min_tyre_load_ratio: 0.1,
            max_deflection_m: 0.08,
        }
    }
}

/// The speed bounds in force, v_lo and v_hi of J (m/s; v_hi already includes the road limit).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedRange {
    /// v_lo (m/s).
    pub low_mps: f64,
    /// v_hi (m/s).
    pub high_mps: f64,
}

impl Default for SpeedRange {
    /// The default speed bounds: 5 to 60 km/h.
    fn default() -> Self {
        Self {
            low_mps: 5.0 / 3.6,
            high_mps: 60.0 / 3.6,
        }
    }
}

/// ε of J: the weight of comfort among equally fast feasible crossings.
pub const COMFORT_EPSILON: f64 = 0.01;

/// Speed increase (relative) at which [`Objective::limited_by`] looks for the limit that
/// stops a faster crossing.
pub const LIMIT_PROBE_SPEEDUP: f64 = 0.02;

/// Everything that defines an objective besides the vehicle, the road and the integration:
/// the mode, the comfort limits and speed range of J, and the weights and reference point of
/// the paper's F (always computed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveConfig {
    /// The objective in force.
    pub mode: ObjectiveMode,
    /// Limits of J.
    pub limits: ComfortLimits,
    /// v_lo, v_hi of J.
    pub speed_range: SpeedRange,
    /// ω_1..ω_5 of F (dimensionless).
    pub weights: [f64; 5],
    /// The point at which F = 1 (the paper's "before": 40 km/h, 500/500 N s/m).
    pub reference: OperatingPoint,
}

impl Default for ObjectiveConfig {
    fn default() -> Self {
        Self {
            mode: ObjectiveMode::default(),
            limits: ComfortLimits::default(),
            speed_range: SpeedRange::default(),
            weights: [0.20, 0.15, 0.15, 0.25, 0.25],
            reference: OperatingPoint::paper_reference(),
        }
    }
}

/// What stops a faster crossing at an advised point (comfort mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LimitedBy {
    /// The advice is at v_hi (the speed bound or road limit), or within
    /// [`LIMIT_PROBE_SPEEDUP`] below it and within every limit at v_hi: only the cap holds it.
    SpeedLimit,
    /// The worst-seat MTVV limit.
    Comfort,
    /// The least tyre load ratio.
    TyreLoad,
    /// The largest suspension deflection.
    Deflection,
    /// No point in the box meets the limits: the least-violating point is advised.
    Infeasible,
    /// Paper mode: the optimum of F, not a limit.
    PaperObjective,
}

impl LimitedBy {
    /// The name used in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LimitedBy::SpeedLimit => "speed_limit",
            LimitedBy::Comfort => "comfort",
            LimitedBy::TyreLoad => "tyre_load",
            LimitedBy::Deflection => "deflection",
            LimitedBy::Infeasible => "infeasible",
            LimitedBy::PaperObjective => "paper_objective",
        }
    }
}

/// Why an objective cannot be set up or evaluated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ObjectiveError {
    /// The simulation rejected the road or a point.
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    /// A weight is negative or not finite.
    #[error("objective weight {index} must be a finite number >= 0, got {value}")]
    Weight {
        /// 0-based index of the weight.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A comfort limit or the speed range is unusable.
    #[error("{name} must be {rule}, got {value}")]
    Limit {
        /// What is wrong.
        name: &'static str,
        /// What it must be.
        rule: &'static str,
        /// The value given.
        value: f64,
    },
    /// The road does not excite a weighted metric at the reference point, so it cannot be
    /// normalised (a flat road, say).
    #[error("reference rms of metric {index} is 0: the road excites nothing to normalise by")]
    DegenerateReference {
        /// 1-based metric number of docs/model.md.
        index: usize,
    },
}

/// Reference rms values at or below this (in the metric's SI unit) count as no excitation.
pub const MIN_REFERENCE_RMS: f64 = 1e-12;

/// One point evaluated: its metrics and scores.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The point.
    pub point: OperatingPoint,
    /// Its metrics over its window.
    pub metrics: Metrics,
    /// The objective in force: J in comfort mode, F in paper mode (dimensionless, lower is
    /// better).
    pub objective: f64,
    /// 1/objective.
    pub affinity: f64,
    /// The paper's F = Σ ω_i · rms_i / rms_i,ref (1 at the reference), whatever the mode.
    pub paper_objective: f64,
    /// V of docs/model.md: how far the point is outside the comfort and safety limits (0 inside;
    /// NaN when `figures` is [`Figures::Paper`]: not computed).
    pub violation: f64,
    /// Whether V = 0 (false when `figures` is [`Figures::Paper`]).
    pub feasible: bool,
    /// Which metrics were computed: with [`Figures::Paper`] (a paper-mode search's
    /// candidates) `metrics.comfort`, `metrics.safety`, `violation` and `feasible` are not
    /// the point's; whatever is published is a [`Figures::Comfort`] evaluation.
    #[serde(skip)]
    pub figures: Figures,
}

/// The objective for one vehicle on one road: simulates a point and scores it against the
/// reference metrics computed once at construction.
#[derive(Clone, Debug)]
pub struct Objective {
    /// The vehicle.
    pub vehicle: Vehicle,
    /// The road.
    pub road: Road,
    /// Integration settings.
    pub simulation: SimulationConfig,
    /// Mode, limits, weights and reference point.
    pub config: ObjectiveConfig,
    /// Metrics at the reference point.
    pub reference: Metrics,
}

fn check_limit(name: &'static str, value: f64) -> Result<(), ObjectiveError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ObjectiveError::Limit {
            name,
            rule: "a finite number > 0",
            value,
        })
    }
}

impl ObjectiveConfig {
    /// Checks the weights, limits and speed range.
    pub fn validate(&self) -> Result<(), ObjectiveError> {
        for (index, &value) in self.weights.iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ObjectiveError::Weight { index, value });
            }
        }
        check_limit("comfort.mtvv_limit_mps2", self.limits.mtvv_limit_mps2)?;
        check_limit(
            "safety.min_tyre_load_ratio",
            self.limits.min_tyre_load_ratio,
        )?;
        check_limit("safety.max_deflection_m", self.limits.max_deflection_m)?;
        check_limit("speed range low", self.speed_range.low_mps)?;
        check_limit("speed range high", self.speed_range.high_mps)?;
        if self.speed_range.high_mps < self.speed_range.low_mps {
            return Err(ObjectiveError::Limit {
                name: "speed range high",
                rule: "at least the low end",
                value: self.speed_range.high_mps,
            });
        }
        Ok(())
    }

    /// V of docs/model.md for a worst-seat MTVV and the safety margins: the sum of the relative
    /// excesses over the limits (0 when every limit holds). Monotone in each argument, so
    /// figures of part of a run give a lower bound of the whole run's V.
    pub fn violation(&self, worst_mtvv_mps2: f64, safety: &SafetyMetrics) -> f64 {
        let l = &self.limits;
        let over = |x: f64| x.max(0.0);
        over(worst_mtvv_mps2 / l.mtvv_limit_mps2 - 1.0)
            + over(1.0 - safety.min_tyre_load_ratio_front / l.min_tyre_load_ratio)
            + over(1.0 - safety.min_tyre_load_ratio_rear / l.min_tyre_load_ratio)
            + over(safety.max_deflection_front_m / l.max_deflection_m - 1.0)
            + over(safety.max_deflection_rear_m / l.max_deflection_m - 1.0)
    }

    /// J of a feasible point at `speed_mps`: v_hi/v + ε·MTVV/M.
    pub fn feasible_comfort_objective(&self, speed_mps: f64, worst_mtvv_mps2: f64) -> f64 {
        self.speed_range.high_mps / speed_mps
            + COMFORT_EPSILON * worst_mtvv_mps2 / self.limits.mtvv_limit_mps2
    }

    /// J of an infeasible point of violation V: v_hi/v_lo + 1 + ε + V, above every feasible J.
    pub fn infeasible_comfort_objective(&self, violation: f64) -> f64 {
        self.speed_range.high_mps / self.speed_range.low_mps + 1.0 + COMFORT_EPSILON + violation
    }
}

impl Objective {
    /// Sets up the objective: validates, and simulates the reference point once.
    pub fn new(
        vehicle: Vehicle,
        road: Road,
        simulation: SimulationConfig,
        config: ObjectiveConfig,
    ) -> Result<Self, ObjectiveError> {
        config.validate()?;
        let reference = simulate(&vehicle, &road, &config.reference, &simulation)?;
        Self::with_reference(vehicle, road, simulation, config, reference)
    }

    /// [`Objective::new`], then [`Objective::evaluate`] of `point` and [`Objective::limited_by`]
    /// of that evaluation: the same results, bit for bit, but the reference run, the run of
    /// `point` and the limit's probe run (started before it is known to be needed) go side
    /// by side on threads of their own, so that a first advice costs about one run of wall
    /// time where cores are free. The outer error is the objective's or the point's; the
    /// inner one, the probe's.
    pub fn new_evaluating(
        vehicle: Vehicle,
        road: Road,
        simulation: SimulationConfig,
        config: ObjectiveConfig,
        point: &OperatingPoint,
    ) -> Result<(Self, Evaluation, Result<LimitedBy, ObjectiveError>), ObjectiveError> {
        config.validate()?;
        // The probe as it would be for a feasible `point`; unused if it is not.
        let probe = match config.limit_probe(point, true) {
            LimitProbe::Simulate(probe) => Some(probe),
            LimitProbe::Decided(_) => None,
        };
        let run = |p: &OperatingPoint| simulate(&vehicle, &road, p, &simulation);
        let run_reference = || run(&config.reference);
        let run_probe = probe.map(|probe| move || run(&probe));
        let (reference, metrics, probe_metrics) = std::thread::scope(|s| {
            let reference = side_by_side(s, &run_reference);
            let probe_metrics = run_probe.as_ref().map(|f| side_by_side(s, f));
            let metrics = run(point);
            (
                reference.join(),
                metrics,
                probe_metrics.map(SideBySide::join),
            )
        });
        let objective = Self::with_reference(vehicle, road, simulation, config, reference?)?;
        let evaluation = objective.evaluation(*point, metrics?);
        let limit = match objective.config.limit_probe(point, evaluation.feasible) {
            LimitProbe::Decided(limit) => Ok(limit),
            LimitProbe::Simulate(faster) => match probe_metrics {
                Some(m) => m
                    .map(|m| objective.config.binding_limit(&faster, &m))
                    .map_err(Into::into),
                // Not reached: a feasible point's probe is the one simulated above.
                None => objective.limited_by(&evaluation),
            },
        };
        Ok((objective, evaluation, limit))
    }

    /// The objective on the reference run's metrics `reference`; fails if one of the weighted
    /// reference rms values is too small to normalise by.
    fn with_reference(
        vehicle: Vehicle,
        road: Road,
        simulation: SimulationConfig,
        config: ObjectiveConfig,
        reference: Metrics,
    ) -> Result<Self, ObjectiveError> {
        for (i, (&r, &w)) in reference
            .rms
            .objective_terms()
            .iter()
            .zip(&config.weights)
            .enumerate()
        {
            // Numerical noise on a flat road is ~1e-17: far below any real excitation.
            if w > 0.0 && (r.is_nan() || r <= MIN_REFERENCE_RMS) {
                return Err(ObjectiveError::DegenerateReference { index: i + 1 });
            }
        }
        Ok(Self {
            vehicle,
            road,
            simulation,
            config,
            reference,
        })
    }

    /// The paper's F for metrics of a run on this road.
    pub fn paper_score(&self, metrics: &Metrics) -> f64 {
        let reference = self.reference.rms.objective_terms();
        let weights = self.config.weights;
        let values = metrics.rms.objective_terms();
        // Summed in the order of `RmsAccumulator::objective_lower_bound`, which bounds it.
        (0..5)
            .filter(|&i| weights[i] > 0.0)
            .map(|i| weights[i] * values[i] / reference[i])
            .sum()
    }

    /// Simulates `point` and scores it.
    pub fn evaluate(&self, point: &OperatingPoint) -> Result<Evaluation, ObjectiveError> {
        let metrics = simulate(&self.vehicle, &self.road, point, &self.simulation)?;
        Ok(self.evaluation(*point, metrics))
    }

    /// Simulates and scores many points at once (in SIMD lanes, on every thread of the pool,
    /// see `model::batch`); the same results as [`Objective::evaluate`] on each, in order.
    pub fn evaluate_many(
        &self,
        points: &[OperatingPoint],
    ) -> Vec<Result<Evaluation, ObjectiveError>> {
        let none = vec![f64::INFINITY; points.len()];
        self.evaluate_many_below(points, &none, Figures::Comfort)
            .into_iter()
            .map(|r| r.map(|e| e.expect("no cutoff: every run completes")))
            .collect()
    }

    /// [`Objective::evaluate_many`], except that a run is abandoned (`Ok(None)`) as soon as
    /// what it has shown proves that its objective will exceed its entry of `thresholds`: an
    /// exact shortcut for callers that only want points better than a known one. In comfort
    /// mode a point whose speed alone loses is not simulated at all. `figures` is what to
    /// compute: at least the mode's [`ObjectiveMode::search_figures`] (fewer would leave the
    /// objective reading defaults, so the mode's own figures are added).
    pub fn evaluate_many_below(
        &self,
        points: &[OperatingPoint],
        thresholds: &[f64],
        figures: Figures,
    ) -> Vec<Result<Option<Evaluation>, ObjectiveError>> {
        let figures = match (figures, self.config.mode.search_figures()) {
            (Figures::Paper, Figures::Paper) => Figures::Paper,
            _ => Figures::Comfort,
        };
        simulate_batch_below(
            &self.vehicle,
            &self.road,
            points,
            &self.simulation,
            figures,
            &Bound(self),
            thresholds,
        )
        .into_iter()
        .zip(points)
        .map(|(m, p)| Ok(m?.map(|m| self.evaluation_of(*p, m, figures))))
        .collect()
    }

    /// Builds the [`Evaluation`] of `point` from its already simulated `metrics` (every
    /// figure computed).
    pub fn evaluation(&self, point: OperatingPoint, metrics: Metrics) -> Evaluation {
        self.evaluation_of(point, metrics, Figures::Comfort)
    }

    /// [`Objective::evaluation`] of metrics that hold only `figures`.
    fn evaluation_of(
        &self,
        point: OperatingPoint,
        metrics: Metrics,
        figures: Figures,
    ) -> Evaluation {
        let c = &self.config;
        let paper_objective = self.paper_score(&metrics);
        let worst_mtvv = metrics.comfort.worst_mtvv_mps2;
        let (violation, feasible) = match figures {
            Figures::Comfort => {
                let violation = c.violation(worst_mtvv, &metrics.safety);
                (violation, violation == 0.0)
            }
            // The defaults would read as a calm, feasible ride: say "not computed" instead.
            Figures::Paper => (f64::NAN, false),
        };
        let objective = match c.mode {
            ObjectiveMode::Paper => paper_objective,
            ObjectiveMode::Comfort if feasible => {
                c.feasible_comfort_objective(point.speed_mps, worst_mtvv)
            }
            ObjectiveMode::Comfort => c.infeasible_comfort_objective(violation),
        };
        Evaluation {
            point,
            metrics,
            objective,
            affinity: 1.0 / objective,
            paper_objective,
            violation,
            feasible,
            figures,
        }
    }

    /// What stops a faster crossing than `best` (an optimiser's result on this objective):
    /// `Infeasible` when it breaks a limit (at v_hi too); `SpeedLimit` at v_hi; else the run
    /// with the speed raised by [`LIMIT_PROBE_SPEEDUP`], at most to v_hi, with the same
    /// dampers (one more simulation) decides: `SpeedLimit` if it reached v_hi within every
    /// limit, else the limit closest to binding there (largest share of its limit used). In paper mode,
    /// feasible or not: `SpeedLimit` at v_hi, else `PaperObjective`.
    pub fn limited_by(&self, best: &Evaluation) -> Result<LimitedBy, ObjectiveError> {
        match self.config.limit_probe(&best.point, best.feasible) {
            LimitProbe::Decided(limit) => Ok(limit),
            LimitProbe::Simulate(faster) => Ok(self
                .config
                .binding_limit(&faster, &self.evaluate(&faster)?.metrics)),
        }
    }
}

/// What [`Objective::limited_by`] knows without a run, or the run it needs.
enum LimitProbe {
    /// Known from the point and the mode.
    Decided(LimitedBy),
    /// Known from the run of this point: the advised one, [`LIMIT_PROBE_SPEEDUP`] faster.
    Simulate(OperatingPoint),
}

impl ObjectiveConfig {
    /// The first half of [`Objective::limited_by`] for an advised `point`, feasible or not.
    fn limit_probe(&self, point: &OperatingPoint, feasible: bool) -> LimitProbe {
        let v_hi = self.speed_range.high_mps;
        // A broken limit outranks the cap: at v_hi an infeasible advice is still infeasible,
        // not held by the speed limit.
        if self.mode == ObjectiveMode::Comfort && !feasible {
            return LimitProbe::Decided(LimitedBy::Infeasible);
        }
        if point.speed_mps >= v_hi * (1.0 - 1e-6) {
            return LimitProbe::Decided(LimitedBy::SpeedLimit);
        }
        if self.mode == ObjectiveMode::Paper {
            return LimitProbe::Decided(LimitedBy::PaperObjective);
        }
        LimitProbe::Simulate(OperatingPoint {
            speed_mps: (point.speed_mps * (1.0 + LIMIT_PROBE_SPEEDUP)).min(v_hi),
            ..*point
        })
    }

    /// The second half, from the run `m` of the `probe` point: `SpeedLimit` when the probe is
    /// at v_hi and meets every limit there (the advice is just below the cap, and only the
    /// cap stops a faster crossing); else, of the limits, the one whose largest share is used.
    fn binding_limit(&self, probe: &OperatingPoint, m: &Metrics) -> LimitedBy {
        if probe.speed_mps >= self.speed_range.high_mps
            && self.violation(m.comfort.worst_mtvv_mps2, &m.safety) == 0.0
        {
            return LimitedBy::SpeedLimit;
        }
        let l = &self.limits;
        let s = &m.safety;
        let shares = [
            (
                m.comfort.worst_mtvv_mps2 / l.mtvv_limit_mps2,
                LimitedBy::Comfort,
            ),
            (
                l.min_tyre_load_ratio
                    / s.min_tyre_load_ratio_front
                        .min(s.min_tyre_load_ratio_rear)
                        .max(f64::MIN_POSITIVE),
                LimitedBy::TyreLoad,
            ),
            (
                s.max_deflection_front_m.max(s.max_deflection_rear_m) / l.max_deflection_m,
                LimitedBy::Deflection,
            ),
        ];
        shares
            .into_iter()
            .fold((f64::NEG_INFINITY, LimitedBy::Comfort), |best, x| {
                if x.0 > best.0 {
                    x
                } else {
                    best
                }
            })
            .1
    }
}

/// A run on a thread of its own within a scope, or already done where no thread could be had.
enum SideBySide<'scope, T> {
    Thread(std::thread::ScopedJoinHandle<'scope, T>),
    Done(T),
}

impl<T> SideBySide<'_, T> {
    /// Its result; a panic in the run goes on in the caller, as if it had run there.
    fn join(self) -> T {
        match self {
            SideBySide::Thread(handle) => handle
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
            SideBySide::Done(value) => value,
        }
    }
}

/// Starts `f` on a new thread of `scope`; runs it here if the system has no thread to give.
fn side_by_side<'scope, 'env, T: Send + 'scope>(
    scope: &'scope std::thread::Scope<'scope, 'env>,
    f: &'env (impl Fn() -> T + Sync),
) -> SideBySide<'scope, T> {
    match std::thread::Builder::new().spawn_scoped(scope, f) {
        Ok(handle) => SideBySide::Thread(handle),
        Err(_) => SideBySide::Done(f()),
    }
}

/// The exact cutoff of [`Objective::evaluate_many_below`].
struct Bound<'a>(&'a Objective);

impl RunBound for Bound<'_> {
    fn lower_bound(
        &self,
        speed_mps: f64,
        rms: &RmsAccumulator,
        total_samples: u64,
        ride: &RideSoFar,
    ) -> f64 {
        let o = self.0;
        let c = &o.config;
        match c.mode {
            ObjectiveMode::Paper => rms.objective_lower_bound(
                total_samples,
                &c.weights,
                &o.reference.rms.objective_terms(),
            ),
            ObjectiveMode::Comfort => {
                // Running maxima only grow and minima only fall, so V so far bounds the final
                // V from below; a run feasible so far may still turn infeasible.
                let violation = c.violation(ride.worst_mtvv_mps2, &ride.safety);
                if violation > 0.0 {
                    c.infeasible_comfort_objective(violation)
                } else {
                    c.feasible_comfort_objective(speed_mps, ride.worst_mtvv_mps2)
                        .min(c.infeasible_comfort_objective(0.0))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BumpShape;

    fn short() -> SimulationConfig {
        SimulationConfig {
            horizon_s: 5.0,
            ..SimulationConfig::default()
        }
    }

    #[test]
    fn reference_scores_one() {
        let obj = Objective::new(
            Vehicle::default(),
            Road::new(BumpShape::Trapezoid),
            short(),
            ObjectiveConfig {
                mode: ObjectiveMode::Paper,
                ..ObjectiveConfig::default()
            },
        )
        .unwrap();
        let e = obj.evaluate(&OperatingPoint::paper_reference()).unwrap();
        assert!((e.objective - 1.0).abs() < 1e-12);
        assert!((e.affinity - 1.0).abs() < 1e-12);
    }

    /// `new_evaluating` against `new`, `evaluate` and `limited_by` one after another, bit for
    /// bit; returns the evaluation's feasibility and the limit.
    fn side_by_side_matches_one_by_one(
        config: ObjectiveConfig,
        point: OperatingPoint,
    ) -> (bool, LimitedBy) {
        let road = Road {
            count: 3,
            ..Road::new(BumpShape::Trapezoid)
        };
        let (objective, evaluation, limit) =
            Objective::new_evaluating(Vehicle::default(), road.clone(), short(), config, &point)
                .unwrap();
        let one_by_one = Objective::new(Vehicle::default(), road, short(), config).unwrap();
        let expected = one_by_one.evaluate(&point).unwrap();
        // Debug prints every f64 in its shortest exact form: equal text, equal bits.
        assert_eq!(
            format!("{:?}", objective.reference),
            format!("{:?}", one_by_one.reference)
        );
        assert_eq!(format!("{evaluation:?}"), format!("{expected:?}"));
        let limit = limit.unwrap();
        assert_eq!(limit, one_by_one.limited_by(&expected).unwrap());
        (evaluation.feasible, limit)
    }

    #[test]
    fn side_by_side_runs_give_the_one_by_one_results() {
        let comfort = ObjectiveConfig::default();
        let point = |speed_mps| OperatingPoint {
            speed_mps,
            damping_front_ns_per_m: 1200.0,
            damping_rear_ns_per_m: 900.0,
        };
        // Feasible: the probe run decides.
        let (feasible, limit) = side_by_side_matches_one_by_one(comfort, point(8.0));
        assert!(feasible);
        assert!(matches!(
            limit,
            LimitedBy::Comfort | LimitedBy::TyreLoad | LimitedBy::Deflection
        ));
        // Infeasible: the probe ran, and is not used.
        let fast = comfort.speed_range.high_mps * 0.9;
        assert_eq!(
            side_by_side_matches_one_by_one(comfort, point(fast)),
            (false, LimitedBy::Infeasible)
        );
        // At v_hi and in paper mode: decided without a probe. At v_hi the cap holds a point
        // that meets the limits; one that breaks them is infeasible, not held by the cap.
        let top = comfort.speed_range.high_mps;
        assert_eq!(
            side_by_side_matches_one_by_one(comfort, point(top)),
            (true, LimitedBy::SpeedLimit)
        );
        let strict = ObjectiveConfig {
            limits: ComfortLimits {
                mtvv_limit_mps2: 0.01,
                ..comfort.limits
            },
            ..comfort
        };
        assert_eq!(
            side_by_side_matches_one_by_one(strict, point(top)),
            (false, LimitedBy::Infeasible)
        );
        // Just below v_hi, where the probe reaches it: the cap, as the run at v_hi meets the
        // limits.
        let below = top * 0.995;
        assert_eq!(
            side_by_side_matches_one_by_one(comfort, point(below)),
            (true, LimitedBy::SpeedLimit)
        );
        // The probe's run decides: at v_hi within every limit, the cap; breaking one there,
        // or below v_hi, the limit closest to binding.
        let road = Road {
            count: 3,
            ..Road::new(BumpShape::Trapezoid)
        };
        let one = Objective::new(Vehicle::default(), road, short(), comfort).unwrap();
        let at_top = one.evaluate(&point(top)).unwrap().metrics;
        assert_eq!(
            comfort.binding_limit(&point(top), &at_top),
            LimitedBy::SpeedLimit
        );
        let tight = ObjectiveConfig {
            limits: ComfortLimits {
                mtvv_limit_mps2: 0.9 * at_top.comfort.worst_mtvv_mps2,
                ..comfort.limits
            },
            ..comfort
        };
        assert_eq!(
            tight.binding_limit(&point(top), &at_top),
            LimitedBy::Comfort
        );
        assert_ne!(
            comfort.binding_limit(&point(top * 0.999), &at_top),
            LimitedBy::SpeedLimit
        );
        let paper = ObjectiveConfig {
            mode: ObjectiveMode::Paper,
            ..comfort
        };
        assert_eq!(
            side_by_side_matches_one_by_one(paper, point(8.0)).1,
            LimitedBy::PaperObjective
        );
        // Paper mode names the cap whether or not the limits are met.
        let strict_paper = ObjectiveConfig {
            mode: ObjectiveMode::Paper,
            ..strict
        };
        assert_eq!(
            side_by_side_matches_one_by_one(strict_paper, point(top)),
            (false, LimitedBy::SpeedLimit)
        );
    }

    #[test]
    fn flat_road_cannot_be_normalised() {
        let err = Objective::new(
            Vehicle::default(),
            Road::flat(),
            short(),
            ObjectiveConfig::default(),
        )
        .unwrap_err();
        assert!(matches!(
            err,
            ObjectiveError::DegenerateReference { index: 1 }
        ));
    }
}
