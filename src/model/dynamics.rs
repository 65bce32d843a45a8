//! The equations of motion of the 4-DOF half-car (docs/model.md "Equations of motion").

use super::road::WheelInputs;
use super::vehicle::{Power, SpringLaw, Vehicle};
use nalgebra::SVector;
use std::marker::PhantomData;

/// The state x = [x_b, ẋ_b, θ, θ̇, x_f, ẋ_f, x_r, ẋ_r]: displacements from static equilibrium
/// (m, up positive), their rates (m/s), pitch θ (rad, nose-down positive) and its rate (rad/s).
pub type State = SVector<f64, 8>;

/// Index of x_b (body heave, m) in [`State`].
pub const BODY: usize = 0;
/// Index of θ (pitch, rad) in [`State`].
pub const PITCH: usize = 2;
/// Index of x_f (front wheel, m) in [`State`].
pub const FRONT_WHEEL: usize = 4;
/// Index of x_r (rear wheel, m) in [`State`].
pub const REAR_WHEEL: usize = 6;

/// The forces and deflections found while evaluating the derivative; the metrics use them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Forces {
    /// Front tyre force F_f1 (N, ≥ 0).
    pub tyre_front_n: f64,
    /// Rear tyre force F_r1 (N, ≥ 0).
    pub tyre_rear_n: f64,
    /// Front suspension deflection x_b − l_f sin θ − x_f (m; extension positive).
    pub deflection_front_m: f64,
    /// Rear suspension deflection x_b + l_r sin θ − x_r (m).
    pub deflection_rear_m: f64,
}

/// How the derivative computes sin θ and cos θ of the pitch angle.
pub trait PitchTrig: Copy + Send + Sync + Default {
    /// (sin θ, cos θ).
    fn sin_cos(theta_rad: f64) -> (f64, f64);
}

/// libm's `sin_cos`: the straightforward way.
#[derive(Clone, Copy, Debug, Default)]
pub struct LibmTrig;

impl PitchTrig for LibmTrig {
    #[inline(always)]
    fn sin_cos(theta_rad: f64) -> (f64, f64) {
        theta_rad.sin_cos()
    }
}

/// [`small_angle_sin_cos`]: the fast way, equal to libm within 2 ulp.
#[derive(Clone, Copy, Debug, Default)]
pub struct SmallAngleTrig;

impl PitchTrig for SmallAngleTrig {
    #[inline(always)]
    fn sin_cos(theta_rad: f64) -> (f64, f64) {
        small_angle_sin_cos(theta_rad)
    }
}

/// Below this |θ| (rad) the Taylor polynomial of [`small_angle_polynomial`] is exact to
/// rounding (its next term is under 1e-18).
pub const SMALL_ANGLE_LIMIT_RAD: f64 = 0.1;

/// sin and cos of a pitch angle (rad). Pitch stays far below 0.1 rad, where a Taylor
/// polynomial is exact to rounding and much cheaper than libm; libm beyond.
#[inline(always)]
pub fn small_angle_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() < SMALL_ANGLE_LIMIT_RAD {
        small_angle_polynomial(x)
    } else {
        x.sin_cos()
    }
}

/// The Taylor polynomials of sin and cos to x⁹ and x¹⁰ (Horner form keeps the chain short);
/// valid for |x| < [`SMALL_ANGLE_LIMIT_RAD`].
#[inline(always)]
pub fn small_angle_polynomial(x: f64) -> (f64, f64) {
    const S: [f64; 4] = [-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362_880.0];
    const C: [f64; 5] = [
        -0.5,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
    ];
    let x2 = x * x;
    let sin = x + x * x2 * (S[0] + x2 * (S[1] + x2 * (S[2] + x2 * S[3])));
    let cos = 1.0 + x2 * (C[0] + x2 * (C[1] + x2 * (C[2] + x2 * (C[3] + x2 * C[4]))));
    (sin, cos)
}

/// One axle's spring and damper between body and wheel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Suspension<P: Power> {
    pub(crate) spring: SpringLaw,
    pub(crate) power: P,
    pub(crate) static_compression_m: f64,
    pub(crate) rebound_damping_ns_per_m: f64,
    /// Compression damping over rebound damping, ρ (-).
    pub(crate) compression_ratio: f64,
}

impl<P: Power> Suspension<P> {
    /// Force on the body (N, up positive) at compression δ (m) and rate δ̇ (m/s).
    #[inline(always)]
    pub(crate) fn force_n(&self, compression_m: f64, rate_mps: f64) -> f64 {
        // The damping is C·ρ in compression and C·1 (exactly C) in rebound: a choice between
        // two constants. Choosing between two stored dampings instead let the compiler turn
        // the batch kernels' choice into a gather of addresses, on the step's critical path
        // (BENCHMARKS.md, session 24).
        let ratio = if rate_mps > 0.0 {
            self.compression_ratio
        } else {
            1.0
        };
        self.spring
            .force_with(self.power, self.static_compression_m + compression_m)
            + self.rebound_damping_ns_per_m * ratio * rate_mps
    }
}

/// One tyre: a spring-damper that can push but never pull.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tyre<P: Power> {
    spring: SpringLaw,
    power: P,
    static_compression_m: f64,
    damping_ns_per_m: f64,
}

impl<P: Power> Tyre<P> {
    /// Force on the wheel (N, up positive) at compression δ = y − x_w (m) and rate (m/s).
    #[inline(always)]
    pub(crate) fn force_n(&self, compression_m: f64, rate_mps: f64) -> f64 {
        let total = self.static_compression_m + compression_m;
        if total > 0.0 {
            (self.spring.force_with(self.power, total) + self.damping_ns_per_m * rate_mps).max(0.0)
        } else {
            0.0
        }
    }
}

/// The half-car with one damper setting, its spring exponents resolved to the types `PT`
/// (tyres) and `PS` (suspension springs) and its pitch trigonometry to `T`, so that the
/// derivative has no branch on them.
#[derive(Clone, Copy, Debug)]
pub struct HalfCar<PT: Power, PS: Power, T: PitchTrig = SmallAngleTrig> {
    pub(crate) cg_to_front_m: f64,
    pub(crate) cg_to_rear_m: f64,
    pub(crate) inv_body_mass: f64,
    pub(crate) inv_pitch_inertia: f64,
    pub(crate) inv_front_wheel_mass: f64,
    pub(crate) inv_rear_wheel_mass: f64,
    pub(crate) gravity_mps2: f64,
    pub(crate) front_suspension: Suspension<PS>,
    pub(crate) rear_suspension: Suspension<PS>,
    pub(crate) front_tyre: Tyre<PT>,
    pub(crate) rear_tyre: Tyre<PT>,
    pub(crate) trig: PhantomData<T>,
}

impl<PT: Power, PS: Power, T: PitchTrig> HalfCar<PT, PS, T> {
    /// The half-car of `vehicle` with rebound damping C_f2, C_r2 (N s/m); compression
    /// damping is ρ·C. `tyre_powers` and `spring_powers` are (front, rear).
    pub fn new(
        vehicle: &Vehicle,
        damping_front_ns_per_m: f64,
        damping_rear_ns_per_m: f64,
        tyre_powers: (PT, PT),
        spring_powers: (PS, PS),
    ) -> Self {
        let p = &vehicle.params;
        let s = &vehicle.static_compressions;
        let rho = p.compression_ratio;
        Self {
            cg_to_front_m: p.cg_to_front_axle_m,
            cg_to_rear_m: p.cg_to_rear_axle_m,
            inv_body_mass: 1.0 / p.body_mass_kg,
            inv_pitch_inertia: 1.0 / p.body_pitch_inertia_kg_m2,
            inv_front_wheel_mass: 1.0 / p.front_unsprung_mass_kg,
            inv_rear_wheel_mass: 1.0 / p.rear_unsprung_mass_kg,
            gravity_mps2: p.gravity_mps2,
            front_suspension: Suspension {
                spring: vehicle.front_spring,
                power: spring_powers.0,
                static_compression_m: s.front_spring_m,
                rebound_damping_ns_per_m: damping_front_ns_per_m,
                compression_ratio: rho,
            },
            rear_suspension: Suspension {
                spring: vehicle.rear_spring,
                power: spring_powers.1,
                static_compression_m: s.rear_spring_m,
                rebound_damping_ns_per_m: damping_rear_ns_per_m,
                compression_ratio: rho,
            },
            front_tyre: Tyre {
                spring: vehicle.front_tyre,
                power: tyre_powers.0,
                static_compression_m: s.front_tyre_m,
                damping_ns_per_m: p.front_tyre_damping_ns_per_m,
            },
            rear_tyre: Tyre {
                spring: vehicle.rear_tyre,
                power: tyre_powers.1,
                static_compression_m: s.rear_tyre_m,
                damping_ns_per_m: p.rear_tyre_damping_ns_per_m,
            },
            trig: PhantomData,
        }
    }

    /// ẋ = f(x, road) and the forces behind it.
    #[inline(always)]
    pub fn derivative(&self, x: &State, road: &WheelInputs) -> (State, Forces) {
        let (x_b, v_b, theta, omega) = (x[0], x[1], x[2], x[3]);
        let (x_f, v_f, x_r, v_r) = (x[4], x[5], x[6], x[7]);
        let (sin, cos) = T::sin_cos(theta);
        let (l_f, l_r) = (self.cg_to_front_m, self.cg_to_rear_m);

        // Body attachment points and their velocities.
        let z_bf = x_b - l_f * sin;
        let z_br = x_b + l_r * sin;
        let zdot_bf = v_b - l_f * cos * omega;
        let zdot_br = v_b + l_r * cos * omega;

        let f_f2 = self.front_suspension.force_n(x_f - z_bf, v_f - zdot_bf);
        let f_r2 = self.rear_suspension.force_n(x_r - z_br, v_r - zdot_br);
        let f_f1 = self
            .front_tyre
            .force_n(road.y_front_m - x_f, road.ydot_front_mps - v_f);
        let f_r1 = self
            .rear_tyre
            .force_n(road.y_rear_m - x_r, road.ydot_rear_mps - v_r);

        let g = self.gravity_mps2;
        let derivative = State::from([
            v_b,
            (f_f2 + f_r2) * self.inv_body_mass - g,
            omega,
            cos * (l_r * f_r2 - l_f * f_f2) * self.inv_pitch_inertia,
            v_f,
            (f_f1 - f_f2) * self.inv_front_wheel_mass - g,
            v_r,
            (f_r1 - f_r2) * self.inv_rear_wheel_mass - g,
        ]);
        let forces = Forces {
            tyre_front_n: f_f1,
            tyre_rear_n: f_r1,
            deflection_front_m: z_bf - x_f,
            deflection_rear_m: z_br - x_r,
        };
        (derivative, forces)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::vehicle::{PowFiveQuarters, PowThreeHalves};

    #[test]
    fn small_angle_trig_matches_libm() {
        for i in -1000..=1000 {
            let x = i as f64 * 1.2e-4;
            let (s, c) = small_angle_sin_cos(x);
            assert!(
                (s - x.sin()).abs() <= 2.0 * f64::EPSILON * x.abs(),
                "sin {x}"
            );
            assert!((c - x.cos()).abs() <= 2.0 * f64::EPSILON, "cos {x}");
        }
        assert_eq!(small_angle_sin_cos(0.5), 0.5f64.sin_cos());
    }

    #[test]
    fn equilibrium_is_at_rest() {
        let v = Vehicle::default();
        let car: HalfCar<_, _> = HalfCar::new(
            &v,
            500.0,
            500.0,
            (PowFiveQuarters, PowFiveQuarters),
            (PowThreeHalves, PowThreeHalves),
        );
        let (d, f) = car.derivative(&State::zeros(), &WheelInputs::default());
        assert!(d.amax() < 1e-9, "{d}");
        assert!((f.tyre_front_n - v.static_tyre_load_front_n).abs() < 1e-6);
        assert!((f.tyre_rear_n - v.static_tyre_load_rear_n).abs() < 1e-6);
    }

    #[test]
    fn lifted_tyre_pulls_nothing() {
        let v = Vehicle::default();
        let car: HalfCar<_, _> = HalfCar::new(
            &v,
            500.0,
            500.0,
            (PowFiveQuarters, PowFiveQuarters),
            (PowThreeHalves, PowThreeHalves),
        );
        let mut x = State::zeros();
        x[FRONT_WHEEL] = 0.1; // wheel 10 cm above its static position: off the road
        let (_, f) = car.derivative(&x, &WheelInputs::default());
        assert_eq!(f.tyre_front_n, 0.0);
        assert!(f.tyre_rear_n > 0.0);
    }
}
