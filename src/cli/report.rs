//! The JSON and table forms of an evaluation, shared by `evaluate` and `optimize`.

use serde::Serialize;
use speed_advisor::model::{RmsMetrics, Road};
use speed_advisor::objective::Evaluation;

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
    pub objective: f64,
    pub affinity: f64,
}

impl EvaluationReport {
    pub fn new(road: &Road, e: &Evaluation) -> Self {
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
            objective: e.objective,
            affinity: e.affinity,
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
            self.speed_mps * 3.6,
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
        out += &format!(
            "objective F {:.4}   affinity 1/F {:.4}\n",
            self.objective, self.affinity
        );
        out
    }
}
