//! The weighted comfort-and-safety objective of MODEL.md (paper Eq. 19) and its affinity.

use crate::model::batch::{simulate_batch_below, Cutoff};
use crate::model::{
    simulate, Metrics, OperatingPoint, Road, SimulationConfig, SimulationError, Vehicle,
};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Weights ω of metrics 1–5 (body displacement, front and rear deflection, front and rear
/// dynamic tyre load) and the reference operating point that normalises them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectiveConfig {
    /// ω_1..ω_5 (dimensionless).
    pub weights: [f64; 5],
    /// The point at which F = 1 (the paper's "before": 40 km/h, 500/500 N s/m).
    pub reference: OperatingPoint,
}

impl Default for ObjectiveConfig {
    fn default() -> Self {
        Self {
            weights: [0.20, 0.15, 0.15, 0.25, 0.25],
            reference: OperatingPoint::paper_reference(),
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
    /// The road does not excite a weighted metric at the reference point, so it cannot be
    /// normalised (a flat road, say).
    #[error("reference rms of metric {index} is 0: the road excites nothing to normalise by")]
    DegenerateReference {
        /// 1-based metric number of MODEL.md.
        index: usize,
    },
}

/// Reference rms values at or below this (in the metric's SI unit) count as no excitation.
pub const MIN_REFERENCE_RMS: f64 = 1e-12;

/// One point evaluated: its metrics, F and affinity 1/F.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The point.
    pub point: OperatingPoint,
    /// Its metrics over its window.
    pub metrics: Metrics,
    /// F = Σ ω_i · rms_i / rms_i,ref (dimensionless; 1 at the reference).
    pub objective: f64,
    /// 1/F.
    pub affinity: f64,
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
    /// Weights and reference point.
    pub config: ObjectiveConfig,
    /// Metrics at the reference point.
    pub reference: Metrics,
}

impl Objective {
    /// Sets up the objective: validates, and simulates the reference point once.
    pub fn new(
        vehicle: Vehicle,
        road: Road,
        simulation: SimulationConfig,
        config: ObjectiveConfig,
    ) -> Result<Self, ObjectiveError> {
        for (index, &value) in config.weights.iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ObjectiveError::Weight { index, value });
            }
        }
        let reference = simulate(&vehicle, &road, &config.reference, &simulation)?;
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

    /// F for metrics of a run on this road.
    pub fn score(&self, metrics: &Metrics) -> f64 {
        let reference = self.reference.rms.objective_terms();
        let weights = self.config.weights;
        let values = metrics.rms.objective_terms();
        // Summed in the order of `MetricsAccumulator::objective_lower_bound`, which bounds it.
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

    /// Simulates and scores many points at once (in SIMD lanes, see `model::batch`); the
    /// same results as [`Objective::evaluate`] on each, in order.
    pub fn evaluate_many(
        &self,
        points: &[OperatingPoint],
    ) -> Vec<Result<Evaluation, ObjectiveError>> {
        let none = vec![f64::INFINITY; points.len()];
        self.evaluate_many_below(points, &none)
            .into_iter()
            .map(|r| r.map(|e| e.expect("no cutoff: every run completes")))
            .collect()
    }

    /// [`Objective::evaluate_many`], except that a run is abandoned (`Ok(None)`) as soon as its
    /// partial sums prove that its F will exceed its entry of `thresholds`: an exact shortcut
    /// for callers that only want points better than a known one.
    pub fn evaluate_many_below(
        &self,
        points: &[OperatingPoint],
        thresholds: &[f64],
    ) -> Vec<Result<Option<Evaluation>, ObjectiveError>> {
        let cutoff = Cutoff {
            weights: self.config.weights,
            reference: self.reference.rms.objective_terms(),
            thresholds,
        };
        simulate_batch_below(&self.vehicle, &self.road, points, &self.simulation, &cutoff)
            .into_iter()
            .zip(points)
            .map(|(m, p)| Ok(m?.map(|m| self.evaluation(*p, m))))
            .collect()
    }

    /// Builds the [`Evaluation`] of `point` from its already simulated `metrics`.
    pub fn evaluation(&self, point: OperatingPoint, metrics: Metrics) -> Evaluation {
        let objective = self.score(&metrics);
        Evaluation {
            point,
            metrics,
            objective,
            affinity: 1.0 / objective,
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
            ObjectiveConfig::default(),
        )
        .unwrap();
        let e = obj.evaluate(&OperatingPoint::paper_reference()).unwrap();
        assert!((e.objective - 1.0).abs() < 1e-12);
        assert!((e.affinity - 1.0).abs() < 1e-12);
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
