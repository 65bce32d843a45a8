//! The node's `/diagnostics` report. The `diagnostic_msgs` types are the run log's
//! (`crate::bag::diagnostics`), wire-identical to ROS 2's; see docs/ros2.md
//! ("Standard message types") for why they are not taken from ros2-interfaces-jazzy.

pub use crate::bag::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};

/// The node's status from the advisor's counters now and at the previous report: WARN when
/// deadlines were missed or an optimisation failed since then, OK otherwise. `kernel` is the
/// batch kernel the simulations run on.
pub fn advisor_status(
    now: &crate::advisor::Stats,
    previous: &crate::advisor::Stats,
    tracks: usize,
    cache_entries: usize,
    kernel: crate::model::batch::Kernel,
) -> DiagnosticStatus {
    let misses = now.deadline_misses - previous.deadline_misses.min(now.deadline_misses);
    let failures = now.optimiser_failures - previous.optimiser_failures.min(now.optimiser_failures);
    let rejected = now.rejected - previous.rejected.min(now.rejected);
    let (level, message) = if failures > 0 {
        (
            DiagnosticStatus::WARN,
            format!("{failures} optimisation(s) failed: {}", now.last_failure),
        )
    } else if misses > 0 {
        (
            DiagnosticStatus::WARN,
            format!("{misses} first-advice deadline miss(es)"),
        )
    } else if rejected > 0 {
        (
            DiagnosticStatus::OK,
            format!(
                "{rejected} invalid detection(s) rejected: {}",
                now.last_rejection
            ),
        )
    } else {
        (DiagnosticStatus::OK, "ok".to_string())
    };
    let kv = |key: &str, value: String| KeyValue {
        key: key.to_string(),
        value,
    };
    DiagnosticStatus {
        level,
        name: "speed_advisor: optimiser".to_string(),
        message,
        hardware_id: String::new(),
        values: vec![
            kv("detections", now.detections.to_string()),
            kv("rejected_inputs", now.rejected.to_string()),
            kv("last_rejection", now.last_rejection.clone()),
            kv("deadline_misses", now.deadline_misses.to_string()),
            kv("fallbacks", now.fallbacks.to_string()),
            kv("optimiser_failures", now.optimiser_failures.to_string()),
            kv("provisional_advisories", now.provisional.to_string()),
            kv("optimal_advisories", now.optimal.to_string()),
            kv("uncomfortable_advisories", now.uncomfortable.to_string()),
            kv("warm_starts", now.warm_starts.to_string()),
            kv("cold_starts", now.cold_starts.to_string()),
            kv("tracked_bumps", tracks.to_string()),
            kv("warm_start_cache_entries", cache_entries.to_string()),
            kv("dropped_tracks", now.dropped_tracks.to_string()),
            kv("stale_results", now.stale_results.to_string()),
            kv("passed_fields", now.passed.to_string()),
            kv("non_finite_results", now.non_finite.to_string()),
            kv("compute_time_s", format!("{:.3}", now.compute_s)),
            kv("batch_kernel", kernel.name().to_string()),
        ],
    }
}
