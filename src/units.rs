//! Speed units: the model and the messages are in m/s, people read and type km/h.

/// km/h in one m/s (exact: 3600 s/h over 1000 m/km).
pub const KMH_PER_MPS: f64 = 3.6;

/// A speed in m/s given in km/h.
pub fn kmh_to_mps(speed_kmh: f64) -> f64 {
    speed_kmh / KMH_PER_MPS
}

/// A speed in km/h given in m/s.
pub fn mps_to_kmh(speed_mps: f64) -> f64 {
    speed_mps * KMH_PER_MPS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_metres_a_second_is_thirty_six_km_h() {
        assert_eq!(mps_to_kmh(10.0), 36.0);
        assert_eq!(kmh_to_mps(36.0), 10.0);
        assert!((kmh_to_mps(mps_to_kmh(4.74)) - 4.74).abs() < 1e-15);
    }
}
