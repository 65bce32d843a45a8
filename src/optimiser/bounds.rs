//! The search box of the optimiser: bounds on speed and on the two damper coefficients.

use crate::model::OperatingPoint;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A closed interval [min, max] of one coordinate, in that coordinate's unit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

impl Range {
    /// [min, max].
    pub fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// max − min.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    /// The nearest value inside the range.
    pub fn clamp(&self, x: f64) -> f64 {
        x.clamp(self.min, self.max)
    }
}

/// Bounds of an antibody (v, C_f2, C_r2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Speed (m/s).
    pub speed_mps: Range,
    /// Front rebound damping (N s/m).
    pub damping_front_ns_per_m: Range,
    /// Rear rebound damping (N s/m).
    pub damping_rear_ns_per_m: Range,
}

/// Bounds that cannot hold a valid operating point.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("bounds of {coordinate} must satisfy 0 < min <= max (finite), got [{min}, {max}]")]
pub struct BoundsError {
    /// `speed`, `damping_front` or `damping_rear`.
    pub coordinate: &'static str,
    /// Lower bound given.
    pub min: f64,
    /// Upper bound given.
    pub max: f64,
}

impl Bounds {
    /// The paper's box: v ∈ (0, 60 km/h], C ∈ (0, 2000] N s/m. The open lower ends are
    /// closed at 1 km/h and 100 N s/m: below those the window or the damping degenerates.
    pub fn paper() -> Self {
        Self {
            speed_mps: Range::new(1.0 / 3.6, 60.0 / 3.6),
            damping_front_ns_per_m: Range::new(100.0, 2000.0),
            damping_rear_ns_per_m: Range::new(100.0, 2000.0),
        }
    }

    /// Checks that every range is finite with 0 < min ≤ max.
    pub fn validate(&self) -> Result<(), BoundsError> {
        for (coordinate, r) in self.named() {
            if !(r.min.is_finite() && r.max.is_finite() && r.min > 0.0 && r.min <= r.max) {
                return Err(BoundsError {
                    coordinate,
                    min: r.min,
                    max: r.max,
                });
            }
        }
        Ok(())
    }

    fn named(&self) -> [(&'static str, Range); 3] {
        [
            ("speed", self.speed_mps),
            ("damping_front", self.damping_front_ns_per_m),
            ("damping_rear", self.damping_rear_ns_per_m),
        ]
    }

    /// The three ranges in antibody order (v, C_f2, C_r2).
    pub fn ranges(&self) -> [Range; 3] {
        [
            self.speed_mps,
            self.damping_front_ns_per_m,
            self.damping_rear_ns_per_m,
        ]
    }

    /// Whether `p` lies inside (bounds included).
    pub fn contains(&self, p: &OperatingPoint) -> bool {
        self.ranges()
            .iter()
            .zip(coordinates(p))
            .all(|(r, x)| (r.min..=r.max).contains(&x))
    }

    /// The nearest point inside.
    pub fn clamp(&self, p: &OperatingPoint) -> OperatingPoint {
        let [v, f, r] = coordinates(p);
        point([
            self.speed_mps.clamp(v),
            self.damping_front_ns_per_m.clamp(f),
            self.damping_rear_ns_per_m.clamp(r),
        ])
    }

    /// `p` scaled to the unit cube: each coordinate minus its min, over its range (a zero
    /// range maps to 0), so that distances weigh the three coordinates alike.
    pub fn to_unit(&self, p: &OperatingPoint) -> Vector3<f64> {
        let mut u = Vector3::zeros();
        for (i, (r, x)) in self.ranges().iter().zip(coordinates(p)).enumerate() {
            u[i] = if r.width() > 0.0 {
                (x - r.min) / r.width()
            } else {
                0.0
            };
        }
        u
    }
}

/// (v, C_f2, C_r2) of a point.
pub fn coordinates(p: &OperatingPoint) -> [f64; 3] {
    [
        p.speed_mps,
        p.damping_front_ns_per_m,
        p.damping_rear_ns_per_m,
    ]
}

/// The point of coordinates (v, C_f2, C_r2).
pub fn point(x: [f64; 3]) -> OperatingPoint {
    OperatingPoint {
        speed_mps: x[0],
        damping_front_ns_per_m: x[1],
        damping_rear_ns_per_m: x[2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_cube_and_clamp() {
        let b = Bounds::paper();
        let p = point([b.speed_mps.max, 100.0, 2000.0]);
        assert!(b.contains(&p));
        assert_eq!(b.to_unit(&p), Vector3::new(1.0, 0.0, 1.0));
        let outside = point([100.0, 0.0, 5000.0]);
        assert!(!b.contains(&outside));
        assert!(b.contains(&b.clamp(&outside)));
    }

    #[test]
    fn rejects_empty_or_non_positive() {
        let mut b = Bounds::paper();
        b.speed_mps.min = 0.0;
        assert_eq!(b.validate().unwrap_err().coordinate, "speed");
        let mut b = Bounds::paper();
        b.damping_rear_ns_per_m = Range::new(500.0, 400.0);
        assert_eq!(b.validate().unwrap_err().coordinate, "damping_rear");
        assert!(Bounds::paper().validate().is_ok());
    }
}
