//! What the integration tests share.

use speed_advisor::model::Metrics;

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
