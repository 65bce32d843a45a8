//! Building the advisories: REJECTED (invalid input), FALLBACK (conservative, no
//! optimisation result) and optimised (PROVISIONAL or OPTIMAL). Each optimised or fallback
//! advisory describes one point: the figures published are those of the [`Evaluation`] (or
//! rule) of exactly the point published.

use super::cache::WarmStartCache;
use super::track::Track;
use super::validation::Rejection;
use super::AdvisorSettings;
use crate::model::OperatingPoint;
use crate::msgs::{Header, SpeedAdvisory, SpeedBump};
use crate::objective::{Evaluation, LimitedBy, ObjectiveMode};
use crate::optimiser::Range;

/// Constant deceleration (m/s², ≥ 0) that takes the car from `ego_speed_mps` to `speed_mps`
/// within `distance_m`: max(0, (ego² − v²) / (2·distance)). Infinite when braking is needed
/// and no distance is left (the advice cannot be reached).
pub fn required_deceleration_mps2(ego_speed_mps: f64, speed_mps: f64, distance_m: f64) -> f64 {
    let dv2 = ego_speed_mps * ego_speed_mps - speed_mps * speed_mps;
    if dv2 <= 0.0 {
        0.0
    } else if distance_m <= 0.0 {
        f64::INFINITY
    } else {
        dv2 / (2.0 * distance_m)
    }
}

/// The `OBJECTIVE_*` code of a mode.
pub fn objective_mode_code(mode: ObjectiveMode) -> u8 {
    match mode {
        ObjectiveMode::Comfort => SpeedAdvisory::OBJECTIVE_COMFORT,
        ObjectiveMode::Paper => SpeedAdvisory::OBJECTIVE_PAPER,
    }
}

/// The `LIMITED_BY_*` code of a limit.
pub fn limited_by_code(limit: LimitedBy) -> u8 {
    match limit {
        LimitedBy::SpeedLimit => SpeedAdvisory::LIMITED_BY_SPEED_LIMIT,
        LimitedBy::Comfort => SpeedAdvisory::LIMITED_BY_COMFORT,
        LimitedBy::TyreLoad => SpeedAdvisory::LIMITED_BY_TYRE_LOAD,
        LimitedBy::Deflection => SpeedAdvisory::LIMITED_BY_DEFLECTION,
        LimitedBy::Infeasible => SpeedAdvisory::LIMITED_BY_INFEASIBLE,
        LimitedBy::PaperObjective => SpeedAdvisory::LIMITED_BY_PAPER_OBJECTIVE,
    }
}

/// The limit of a `LIMITED_BY_*` code; `None` for NOT_COMPUTED or an unknown code.
pub fn limited_by_of_code(code: u8) -> Option<LimitedBy> {
    [
        LimitedBy::SpeedLimit,
        LimitedBy::Comfort,
        LimitedBy::TyreLoad,
        LimitedBy::Deflection,
        LimitedBy::Infeasible,
        LimitedBy::PaperObjective,
    ]
    .into_iter()
    .find(|l| limited_by_code(*l) == code)
}

/// Whether every figure an optimised advisory would publish from `e` is finite: a diverged
/// simulation or a NaN metric must never be advised (it would read as objective 0, perfect).
pub fn is_finite_evaluation(e: &Evaluation) -> bool {
    [
        e.objective,
        e.paper_objective,
        e.metrics.comfort.worst_mtvv_mps2,
        e.metrics.comfort.worst_vdv_mps1_75,
        e.metrics.safety.min_tyre_load_ratio_front,
        e.metrics.safety.min_tyre_load_ratio_rear,
        e.metrics.safety.max_deflection_front_m,
        e.metrics.safety.max_deflection_rear_m,
        e.point.speed_mps,
        e.point.damping_front_ns_per_m,
        e.point.damping_rear_ns_per_m,
    ]
    .iter()
    .chain(&e.metrics.rms.values())
    .all(|x| x.is_finite())
}

/// Whether `p` lies inside the bounds in force (speed maximum already the road limit).
pub fn inside_bounds(p: &OperatingPoint, settings: &AdvisorSettings) -> bool {
    let b = &settings.bounds;
    let inside = |x: f64, r: Range| x.is_finite() && x >= r.min && x <= r.max;
    inside(p.speed_mps, b.speed_mps)
        && inside(p.damping_front_ns_per_m, b.damping_front_ns_per_m)
        && inside(p.damping_rear_ns_per_m, b.damping_rear_ns_per_m)
}

/// Clamps a point into the bounds (whose speed maximum is already the road limit).
fn safe_point(p: &OperatingPoint, settings: &AdvisorSettings) -> OperatingPoint {
    let p = settings.bounds.clamp(p);
    // NaN survives clamp; a NaN coordinate becomes its bound's minimum (the cautious end).
    let fix = |x: f64, r: Range| if x.is_finite() { x } else { r.min };
    OperatingPoint {
        speed_mps: fix(p.speed_mps, settings.bounds.speed_mps),
        damping_front_ns_per_m: fix(
            p.damping_front_ns_per_m,
            settings.bounds.damping_front_ns_per_m,
        ),
        damping_rear_ns_per_m: fix(
            p.damping_rear_ns_per_m,
            settings.bounds.damping_rear_ns_per_m,
        ),
    }
}

fn base_advisory(bump: &SpeedBump, status: u8, reason: String) -> SpeedAdvisory {
    SpeedAdvisory {
        header: Header {
            stamp: bump.header.stamp,
            frame_id: bump.header.frame_id.clone(),
        },
        bump_id: bump.id,
        status,
        reason,
        distance_to_bump: if bump.distance.is_finite() {
            bump.distance
        } else {
            0.0
        },
        ..SpeedAdvisory::default()
    }
}

/// The REJECTED advisory for an invalid detection: no advice (speed and dampings 0), the
/// reason names the field.
pub fn rejected_advisory(bump: &SpeedBump, rejection: &Rejection) -> SpeedAdvisory {
    base_advisory(
        bump,
        SpeedAdvisory::STATUS_REJECTED,
        format!("invalid input: {rejection}"),
    )
}

fn with_point(
    mut a: SpeedAdvisory,
    track: &Track,
    p: &OperatingPoint,
    now_s: f64,
) -> SpeedAdvisory {
    a.speed = p.speed_mps;
    a.damping_front = p.damping_front_ns_per_m;
    a.damping_rear = p.damping_rear_ns_per_m;
    a.distance_to_bump = track.distance_now_m(now_s);
    a.required_deceleration =
        required_deceleration_mps2(track.bump.ego_speed, p.speed_mps, a.distance_to_bump);
    a.compute_time = track.compute_s;
    a.warm_started = track.warm_started;
    a
}

/// The FALLBACK advisory of `track`: the lowest optimal speed solved for its shape (from
/// `cache`), else the node's fallback point; clamped into the bounds in force. No objective
/// (0): no evaluation stands behind it.
pub fn fallback_advisory(
    track: &Track,
    settings: &AdvisorSettings,
    cache: &WarmStartCache,
    now_s: f64,
    reason: &str,
) -> SpeedAdvisory {
    let n = &settings.node;
    let (point, rule) = match cache.lowest_optimum(track.road.shape) {
        Some(p) => (
            p,
            format!("lowest optimal speed seen for {}", track.road.shape),
        ),
        None => (
            OperatingPoint {
                speed_mps: n.fallback_speed_mps,
                damping_front_ns_per_m: n.fallback_damping_ns_per_m,
                damping_rear_ns_per_m: n.fallback_damping_ns_per_m,
            },
            "node.fallback_speed_mps / node.fallback_damping_ns_per_m".to_string(),
        ),
    };
    let point = safe_point(&point, settings);
    let mut a = base_advisory(
        &track.bump,
        SpeedAdvisory::STATUS_FALLBACK,
        format!("{reason} (rule: {rule})"),
    );
    // Nothing simulated: every figure stays 0, metrics_computed false, limited_by
    // NOT_COMPUTED; the mode says what the optimised advice that follows will minimise.
    a.objective_mode = objective_mode_code(settings.objective.mode);
    with_point(a, track, &point, now_s)
}

/// The optimised advisory (`status` PROVISIONAL or OPTIMAL) publishing `best`: its point,
/// objective and metrics, with the search's `(generations, evaluations)` so far. The caller
/// guarantees `best` is finite and inside the bounds in force (see [`is_finite_evaluation`],
/// [`inside_bounds`]), so that the figures describe exactly the published point; the clamp
/// here is the last line of defence only.
pub fn optimised_advisory(
    track: &Track,
    settings: &AdvisorSettings,
    (generations, evaluations): (usize, u64),
    (best, limited_by): (&Evaluation, Option<LimitedBy>),
    now_s: f64,
    status: u8,
    reason: String,
) -> SpeedAdvisory {
    let point = safe_point(&best.point, settings);
    let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
    let mut a = base_advisory(&track.bump, status, reason);
    a.objective_mode = objective_mode_code(settings.objective.mode);
    a.objective = finite(best.objective);
    a.paper_objective = finite(best.paper_objective);
    a.improvement = finite(1.0 - best.paper_objective);
    let rms = &best.metrics.rms;
    a.rms_body_displacement_m = finite(rms.body_displacement_m);
    a.rms_deflection_front_m = finite(rms.deflection_front_m);
    a.rms_deflection_rear_m = finite(rms.deflection_rear_m);
    a.rms_tyre_load_front_n = finite(rms.tyre_load_front_n);
    a.rms_tyre_load_rear_n = finite(rms.tyre_load_rear_n);
    a.rms_body_acceleration_mps2 = finite(rms.body_acceleration_mps2);
    a.wheel_lift = best.metrics.wheel_lift;
    a.metrics_computed = true;
    let (comfort, safety) = (&best.metrics.comfort, &best.metrics.safety);
    a.worst_mtvv_mps2 = finite(comfort.worst_mtvv_mps2);
    a.worst_vdv_mps1_75 = finite(comfort.worst_vdv_mps1_75);
    a.min_tyre_load_ratio = finite(
        safety
            .min_tyre_load_ratio_front
            .min(safety.min_tyre_load_ratio_rear),
    );
    a.max_deflection_m = finite(
        safety
            .max_deflection_front_m
            .max(safety.max_deflection_rear_m),
    );
    a.feasible = best.feasible;
    a.limited_by = limited_by.map_or(SpeedAdvisory::LIMITED_BY_NOT_COMPUTED, limited_by_code);
    a.generations = u32::try_from(generations).unwrap_or(u32::MAX);
    a.evaluations = u32::try_from(evaluations).unwrap_or(u32::MAX);
    with_point(a, track, &point, now_s)
}
