//! Validation of `SpeedBump` detections: the plausibility limits and the model's rules.

use crate::model::{BumpShape, Road};
use crate::msgs::SpeedBump;
use crate::params::NodeConfig;
use thiserror::Error;

/// Highest plausible ego speed (m/s, 360 km/h): anything above is a sensor fault.
pub const MAX_EGO_SPEED_MPS: f64 = 100.0;

/// Longest `header.frame_id` accepted (bytes): the advisory echoes it, so an absurd one from
/// the wire would be copied into every advisory and run-log record of that bump.
pub const MAX_FRAME_ID_BYTES: usize = 256;

/// Why a detection was rejected: the message field at fault and the rule it breaks.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {reason}")]
pub struct Rejection {
    /// Field name as in the `SpeedBump` message.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

fn reject(field: &'static str, reason: String) -> Rejection {
    Rejection { field, reason }
}

/// The shape of a `SpeedBump.shape` code (`SHAPE_*`), or None for an unknown code.
pub fn shape_of(code: u8) -> Option<BumpShape> {
    match code {
        SpeedBump::SHAPE_TRAPEZOID => Some(BumpShape::Trapezoid),
        SpeedBump::SHAPE_HALF_SINE => Some(BumpShape::HalfSine),
        SpeedBump::SHAPE_RECTANGULAR => Some(BumpShape::Rectangular),
        _ => None,
    }
}

/// Validates a detection against the plausibility limits of `node` and maps it to the road
/// the objective simulates (unevenness from the parameters).
pub fn validate(bump: &SpeedBump, node: &NodeConfig) -> Result<Road, Rejection> {
    // builtin_interfaces/Time keeps nanosec below one second; more is a broken stamp.
    if bump.header.stamp.nanosec >= 1_000_000_000 {
        return Err(reject(
            "header.stamp.nanosec",
            format!("must be below 1e9 ns, got {}", bump.header.stamp.nanosec),
        ));
    }
    if bump.header.frame_id.len() > MAX_FRAME_ID_BYTES {
        return Err(reject(
            "header.frame_id",
            format!(
                "must be at most {MAX_FRAME_ID_BYTES} bytes, got {}",
                bump.header.frame_id.len()
            ),
        ));
    }
    let shape = shape_of(bump.shape).ok_or_else(|| {
        reject(
            "shape",
            format!(
                "unknown shape code {} (expected 0 trapezoid, 1 half-sine, 2 rectangular)",
                bump.shape
            ),
        )
    })?;
    let finite = |field: &'static str, v: f64| {
        if v.is_finite() {
            Ok(())
        } else {
            Err(reject(field, format!("must be a finite number, got {v}")))
        }
    };
    finite("height", bump.height)?;
    if !(bump.height > 0.0 && bump.height <= node.max_height_m) {
        return Err(reject(
            "height",
            format!(
                "must be in (0, {}] m (node.max_height_m), got {}",
                node.max_height_m, bump.height
            ),
        ));
    }
    for (field, v, zero_ok) in [
        ("width", bump.width, false),
        ("spacing", bump.spacing, true),
        ("ramp", bump.ramp, true),
    ] {
        finite(field, v)?;
        let low_ok = if zero_ok { v >= 0.0 } else { v > 0.0 };
        if !(low_ok && v <= node.max_length_m) {
            let low = if zero_ok { "[0" } else { "(0" };
            return Err(reject(
                field,
                format!(
                    "must be in {low}, {}] m (node.max_length_m), got {v}",
                    node.max_length_m
                ),
            ));
        }
    }
    if bump.count > node.max_count {
        return Err(reject(
            "count",
            format!(
                "must be at most {} (node.max_count; 0 = unbounded), got {}",
                node.max_count, bump.count
            ),
        ));
    }
    if bump.count > 0 {
        // The simulated window grows with the field's length (over speed): a long counted
        // field would make every evaluation, and so every job, take minutes.
        let length_m = f64::from(bump.count - 1) * (bump.width + bump.spacing) + bump.width;
        if length_m > node.max_field_length_m {
            return Err(reject(
                "count",
                format!(
                    "field of {} bumps is {length_m} m long (count x (width + spacing)), over node.max_field_length_m ({} m)",
                    bump.count, node.max_field_length_m
                ),
            ));
        }
    }
    finite("distance", bump.distance)?;
    if bump.distance < 0.0 {
        return Err(reject(
            "distance",
            format!(
                "the field starts behind the front axle ({} m)",
                bump.distance
            ),
        ));
    }
    if bump.distance > node.max_distance_m {
        return Err(reject(
            "distance",
            format!(
                "must be at most {} m (node.max_distance_m), got {}",
                node.max_distance_m, bump.distance
            ),
        ));
    }
    finite("ego_speed", bump.ego_speed)?;
    if !(0.0..=MAX_EGO_SPEED_MPS).contains(&bump.ego_speed) {
        return Err(reject(
            "ego_speed",
            format!(
                "must be in [0, {MAX_EGO_SPEED_MPS}] m/s, got {}",
                bump.ego_speed
            ),
        ));
    }
    let confidence = f64::from(bump.confidence);
    if !(confidence.is_finite() && (0.0..=1.0).contains(&confidence)) {
        return Err(reject(
            "confidence",
            format!("must be in [0, 1], got {}", bump.confidence),
        ));
    }
    let road = Road {
        shape,
        height_m: bump.height,
        width_m: bump.width,
        spacing_m: bump.spacing,
        ramp_m: bump.ramp,
        count: bump.count,
        unevenness_amplitude_m: node.unevenness_amplitude_m,
        unevenness_wavelength_m: node.unevenness_wavelength_m,
    };
    // The model's own rules (e.g. ramp ≤ width/2) as the last word.
    road.validate()
        .map_err(|e| reject(e.field, format!("must be {}, got {}", e.rule, e.value)))?;
    Ok(road)
}
