//! What the integration tests share.
// Each test file uses part of this module.
#![allow(dead_code)]

use speed_advisor::model::{Metrics, OperatingPoint};

/// `n` operating points on a line: point i at speed `speed_mps[0] + speed_mps[1]·i` (m/s),
/// front and rear damping likewise from `front_ns_per_m` and `rear_ns_per_m` (N s/m).
pub fn points_along(
    n: usize,
    speed_mps: [f64; 2],
    front_ns_per_m: [f64; 2],
    rear_ns_per_m: [f64; 2],
) -> Vec<OperatingPoint> {
    (0..n)
        .map(|i| {
            let at = |[start, step]: [f64; 2]| start + step * i as f64;
            OperatingPoint {
                speed_mps: at(speed_mps),
                damping_front_ns_per_m: at(front_ns_per_m),
                damping_rear_ns_per_m: at(rear_ns_per_m),
            }
        })
        .collect()
}

/// Every figure of a run: the rms metrics, each seat's comfort figures and the safety margins.
pub fn every_figure(m: &Metrics) -> Vec<f64> {
    let mut out = m.rms.values().to_vec();
    for seat in m.comfort.seats() {
        out.extend([
            seat.mtvv_mps2,
            seat.vdv_mps1_75,
            seat.rms_mps2,
            seat.crest_factor,
        ]);
    }
    let s = m.safety;
    out.extend([
        m.comfort.worst_mtvv_mps2,
        s.min_tyre_load_ratio_front,
        s.min_tyre_load_ratio_rear,
        s.max_deflection_front_m,
        s.max_deflection_rear_m,
    ]);
    out
}
