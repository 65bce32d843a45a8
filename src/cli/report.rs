//! The JSON and table forms of an evaluation, shared by `evaluate` and `optimize`.

use serde::Serialize;
use speed_advisor::model::{RmsMetrics, Road, SafetyMetrics, SeatComfort};
use speed_advisor::objective::{Evaluation, ObjectiveMode};
use speed_advisor::units::mps_to_kmh;

/// The road as printed: shape name and sizes in m, the trapezoid ramp resolved.
#[derive(Debug, Serialize)]
pub struct RoadReport {
    pub shape: String,
    pub height_m: f64,
    pub width_m: f64,
    pub spacing_m: f64,
    pub ramp_m: f64,
    pub count: u32,
    pub unevenness_amplitude_m: f64,
    pub unevenness_wavelength_m: f64,
}

/// One evaluated point as printed by `evaluate --json`.
#[derive(Debug, Serialize)]
pub struct EvaluationReport {
    pub road: RoadReport,
    pub speed_mps: f64,
    pub damping_front_ns_per_m: f64,
    pub damping_rear_ns_per_m: f64,
    pub window_s: f64,
    pub rms: RmsMetrics,
    pub wheel_lift: bool,
    /// "comfort" or "paper": which objective `objective` is.
    pub objective_mode: ObjectiveMode,
    /// J (comfort mode) or F (paper mode).
    pub objective: f64,
    pub affinity: f64,
    /// Eq. 19's F, whatever the mode.
    pub paper_objective: f64,
    pub comfort: ComfortReport,
    pub safety: SafetyMetrics,
    /// V of docs/model.md (0 inside every limit).
    pub violation: f64,
    pub feasible: bool,
}

/// ISO 2631-1 comfort at each seat and the worst seat's MTVV.
#[derive(Debug, Serialize)]
pub struct ComfortReport {
    pub seats: Vec<SeatComfort>,
    pub worst_mtvv_mps2: f64,
    pub worst_vdv_mps1_75: f64,
}

impl EvaluationReport {
    pub fn new(road: &Road, mode: ObjectiveMode, e: &Evaluation) -> Self {
        let c = &e.metrics.comfort;
        Self {
            road: RoadReport {
                shape: road.shape.name().to_string(),
                height_m: road.height_m,
                width_m: road.width_m,
                spacing_m: road.spacing_m,
                ramp_m: road.effective_ramp_m(),
                count: road.count,
                unevenness_amplitude_m: road.unevenness_amplitude_m,
                unevenness_wavelength_m: road.unevenness_wavelength_m,
            },
            speed_mps: e.point.speed_mps,
            damping_front_ns_per_m: e.point.damping_front_ns_per_m,
            damping_rear_ns_per_m: e.point.damping_rear_ns_per_m,
            window_s: e.metrics.window_s,
            rms: e.metrics.rms,
            wheel_lift: e.metrics.wheel_lift,
            objective_mode: mode,
            objective: e.objective,
            affinity: e.affinity,
            paper_objective: e.paper_objective,
            comfort: ComfortReport {
                seats: c.seats().to_vec(),
                worst_mtvv_mps2: c.worst_mtvv_mps2,
                worst_vdv_mps1_75: c.worst_vdv_mps1_75,
            },
            safety: e.metrics.safety,
            violation: e.violation,
            feasible: e.feasible,
        }
    }

    /// A short human-readable table.
    pub fn table(&self) -> String {
        let r = &self.road;
        let m = &self.rms;
        let field = if r.count == 0 {
            "unbounded".to_string()
        } else {
            format!("{} bumps", r.count)
        };
        let mut out = String::new();
        out += &format!(
            "road        {} h={} m w={} m d={} m ramp={:.4} m, {field}, unevenness A={} m λ={} m\n",
            r.shape,
            r.height_m,
            r.width_m,
            r.spacing_m,
            r.ramp_m,
            r.unevenness_amplitude_m,
            r.unevenness_wavelength_m
        );
        out += &format!(
            "point       v={:.3} m/s ({:.2} km/h)  C_f2={:.1} N s/m  C_r2={:.1} N s/m\n",
            self.speed_mps,
            mps_to_kmh(self.speed_mps),
            self.damping_front_ns_per_m,
            self.damping_rear_ns_per_m
        );
        out += &format!("window      {:.3} s\n", self.window_s);
        out += "rms         value\n";
        out += &format!("  x_b                 {:.6} m\n", m.body_displacement_m);
        out += &format!("  deflection front    {:.6} m\n", m.deflection_front_m);
        out += &format!("  deflection rear     {:.6} m\n", m.deflection_rear_m);
        out += &format!("  tyre load front     {:.2} N\n", m.tyre_load_front_n);
        out += &format!("  tyre load rear      {:.2} N\n", m.tyre_load_rear_n);
        out += &format!(
            "  body acceleration   {:.5} m/s^2\n",
            m.body_acceleration_mps2
        );
        out += &format!(
            "wheel lift  {}\n",
            if self.wheel_lift { "YES" } else { "no" }
        );
        out += "comfort     seat (m)   MTVV (m/s^2)  VDV (m/s^1.75)  rms (m/s^2)  crest\n";
        for seat in &self.comfort.seats {
            out += &format!(
                "            {:>+7.2}   {:>12.4}  {:>14.4}  {:>11.4}  {:>5.2}\n",
                seat.position_m, seat.mtvv_mps2, seat.vdv_mps1_75, seat.rms_mps2, seat.crest_factor
            );
        }
        let s = &self.safety;
        out += &format!(
            "safety      least tyre load ratio front {:.3} rear {:.3}; largest |deflection| front {:.4} m rear {:.4} m\n",
            s.min_tyre_load_ratio_front,
            s.min_tyre_load_ratio_rear,
            s.max_deflection_front_m,
            s.max_deflection_rear_m
        );
        out += &format!(
            "limits      violation V {:.4} ({})\n",
            self.violation,
            if self.feasible {
                "feasible"
            } else {
                "INFEASIBLE"
            }
        );
        out += &format!("paper F     {:.4}\n", self.paper_objective);
        let name = match self.objective_mode {
            ObjectiveMode::Comfort => "J",
            ObjectiveMode::Paper => "F",
        };
        out += &format!(
            "objective   {} {name} {:.4}   affinity 1/{name} {:.4}\n",
            self.objective_mode, self.objective, self.affinity
        );
        out
    }
}
