//! The node's `/diagnostics` report. The `diagnostic_msgs` types are the run log's
//! (`crate::bag::diagnostics`), wire-identical to ROS 2's; see docs/ros2.md
//! ("Standard message types") for why they are not taken from ros2-interfaces-jazzy.

pub use crate::bag::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};

/// The node's status from the advisor's counters now and at the previous report: WARN when
/// deadlines were missed, an optimisation failed or a detection's stamp could not be used
/// since then, OK otherwise. `kernel` is the
/// batch kernel the simulations run on.
pub fn advisor_status(
    now: &crate::advisor::Stats,
    previous: &crate::advisor::Stats,
    tracks: usize,
    cache_entries: usize,
    kernel: crate::model::batch::Kernel,
) -> DiagnosticStatus {
    // How many more since the previous report (0 if the counter went back).
    let since =
        |count: fn(&crate::advisor::Stats) -> u64| count(now).saturating_sub(count(previous));
    let misses = since(|s| s.deadline_misses);
    let failures = since(|s| s.optimiser_failures);
    let rejected = since(|s| s.rejected);
    let stamps_unused = since(|s| s.stamps_unused);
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
    } else if stamps_unused > 0 {
        // The advice's distances then lag the car by the perception latency.
        (
            DiagnosticStatus::WARN,
            format!(
                "{stamps_unused} detection stamp(s) not used, distances counted from the arrival: {}",
                now.last_stamp_unused
            ),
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
            kv("stamps_unused", now.stamps_unused.to_string()),
            kv("last_stamp_unused", now.last_stamp_unused.clone()),
            kv("stale_results", now.stale_results.to_string()),
            kv("passed_fields", now.passed.to_string()),
            kv("non_finite_results", now.non_finite.to_string()),
            kv("compute_time_s", format!("{:.3}", now.compute_s)),
            kv("batch_kernel", kernel.name().to_string()),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::advisor::Stats;
    use crate::model::batch::Kernel;

    #[test]
    fn an_unused_stamp_since_the_last_report_warns_with_its_reason() {
        let before = Stats::default();
        let now = Stats {
            stamps_unused: 2,
            last_stamp_unused: "bump 4: header.stamp is not set".to_string(),
            ..Stats::default()
        };
        let status = advisor_status(&now, &before, 1, 0, Kernel::Baseline);
        assert_eq!(status.level, DiagnosticStatus::WARN);
        assert_eq!(
            status.message,
            "2 detection stamp(s) not used, distances counted from the arrival: bump 4: header.stamp is not set"
        );
        let value = |key: &str| {
            status
                .values
                .iter()
                .find(|kv| kv.key == key)
                .map(|kv| kv.value.clone())
        };
        assert_eq!(value("stamps_unused").as_deref(), Some("2"));
        // None since: OK again, the count kept.
        let later = advisor_status(&now, &now, 1, 0, Kernel::Baseline);
        assert_eq!(later.level, DiagnosticStatus::OK);
        assert_eq!(later.values, status.values);
    }
}
