//! The half-car's parameters (docs/model.md "The vehicle", paper Table 2) and the nonlinear spring law.

use thiserror::Error;

/// The physical parameters of the 4-DOF half-car, all in SI units.
///
/// Defaults are the paper's Table 2. Static compressions are not parameters: [`Vehicle::new`]
/// derives them from the spring law and the static loads.
#[derive(Clone, Debug, PartialEq)]
pub struct VehicleParams {
    /// Distance from the centre of gravity to the front axle, l_f (m).
    pub cg_to_front_axle_m: f64,
    /// Distance from the centre of gravity to the rear axle, l_r (m).
    pub cg_to_rear_axle_m: f64,
    /// Sprung (body) mass m_b (kg).
    pub body_mass_kg: f64,
    /// Body pitch inertia J about the centre of gravity (kg m²).
    pub body_pitch_inertia_kg_m2: f64,
    /// Front unsprung mass m_f (kg).
    pub front_unsprung_mass_kg: f64,
    /// Rear unsprung mass m_r (kg).
    pub rear_unsprung_mass_kg: f64,
    /// Front tyre spring constant k_f1 (N/m, see the spring law for its scaling).
    pub front_tyre_stiffness_n_per_m: f64,
    /// Rear tyre spring constant k_r1 (N/m).
    pub rear_tyre_stiffness_n_per_m: f64,
    /// Front tyre spring exponent n_f1 (dimensionless).
    pub front_tyre_exponent: f64,
    /// Rear tyre spring exponent n_r1 (dimensionless).
    pub rear_tyre_exponent: f64,
    /// Front suspension spring constant k_f2 (N/m).
    pub front_spring_stiffness_n_per_m: f64,
    /// Rear suspension spring constant k_r2 (N/m).
    pub rear_spring_stiffness_n_per_m: f64,
    /// Front suspension spring exponent n_f2 (dimensionless).
    pub front_spring_exponent: f64,
    /// Rear suspension spring exponent n_r2 (dimensionless).
    pub rear_spring_exponent: f64,
    /// Front tyre damping c_f1 (N s/m).
    pub front_tyre_damping_ns_per_m: f64,
    /// Rear tyre damping c_r1 (N s/m).
    pub rear_tyre_damping_ns_per_m: f64,
    /// Damper compression coefficient ρ: compression damping = ρ · rebound damping (dimensionless).
    pub compression_ratio: f64,
    /// Gravitational acceleration g (m/s²).
    pub gravity_mps2: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            cg_to_front_axle_m: 1.123,
            cg_to_rear_axle_m: 1.377,
            body_mass_kg: 1180.0,
            body_pitch_inertia_kg_m2: 633.615,
            front_unsprung_mass_kg: 50.0,
            rear_unsprung_mass_kg: 45.0,
            front_tyre_stiffness_n_per_m: 140_000.0,
            rear_tyre_stiffness_n_per_m: 140_000.0,
            front_tyre_exponent: 1.25,
            rear_tyre_exponent: 1.25,
            front_spring_stiffness_n_per_m: 36_952.0,
            rear_spring_stiffness_n_per_m: 30_130.0,
            front_spring_exponent: 1.5,
            rear_spring_exponent: 1.5,
            front_tyre_damping_ns_per_m: 10.0,
            rear_tyre_damping_ns_per_m: 10.0,
            compression_ratio: 359.7 / 500.0,
            gravity_mps2: 9.81,
        }
    }
}

/// A vehicle parameter outside its physical range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("vehicle parameter {name} must be {rule}, got {value}")]
pub struct VehicleError {
    /// The offending field of [`VehicleParams`].
    pub name: &'static str,
    /// What the value must be.
    pub rule: &'static str,
    /// The value given.
    pub value: f64,
}

/// The exponent n of a spring law, with the exponents of Table 2 recognised so that the hot
/// loop computes |δ|^n with square roots instead of `powf` (same value to the last bits).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exponent {
    /// n = 1: a linear spring.
    One,
    /// n = 1.25 (the paper's tyres).
    FiveQuarters,
    /// n = 1.5 (the paper's suspension springs).
    ThreeHalves,
    /// Any other n > 0.
    General(f64),
}

impl Exponent {
    /// Classifies n.
    pub fn new(n: f64) -> Self {
        if n == 1.0 {
            Exponent::One
        } else if n == 1.25 {
            Exponent::FiveQuarters
        } else if n == 1.5 {
            Exponent::ThreeHalves
        } else {
            Exponent::General(n)
        }
    }

    /// The exponent as a number.
    pub fn value(self) -> f64 {
        match self {
            Exponent::One => 1.0,
            Exponent::FiveQuarters => 1.25,
            Exponent::ThreeHalves => 1.5,
            Exponent::General(n) => n,
        }
    }
}

/// |x|^n for one fixed exponent, chosen once per simulation so that the inner loop does not
/// branch on the exponent (see `model::simulation`).
pub trait Power: Copy + Send + Sync {
    /// `a^n` for `a >= 0`.
    fn pow(self, a: f64) -> f64;
}

/// n = 1.
#[derive(Clone, Copy, Debug)]
pub struct PowOne;
/// n = 5/4.
#[derive(Clone, Copy, Debug)]
pub struct PowFiveQuarters;
/// n = 3/2.
#[derive(Clone, Copy, Debug)]
pub struct PowThreeHalves;
/// Any n, by `powf`.
#[derive(Clone, Copy, Debug)]
pub struct PowGeneral(pub f64);

impl Power for PowOne {
    #[inline(always)]
    fn pow(self, a: f64) -> f64 {
        a
    }
}
impl Power for PowFiveQuarters {
    #[inline(always)]
    fn pow(self, a: f64) -> f64 {
        a * a.sqrt().sqrt()
    }
}
impl Power for PowThreeHalves {
    #[inline(always)]
    fn pow(self, a: f64) -> f64 {
        a * a.sqrt()
    }
}
impl Power for PowGeneral {
    #[inline(always)]
    fn pow(self, a: f64) -> f64 {
        a.powf(self.0)
    }
}

/// Evaluates `$body` with `$p` bound to (front, rear) [`Power`]s for the exponents of the
/// two spring laws: the square-root forms when both have the same Table 2 exponent and
/// `$specialise` holds, `powf` otherwise.
///
/// `with_powers!(only Variant => PowType, front, rear, |p| body)` knows one exponent only
/// (`Exponent::Variant`, as `PowType`) and sends every other to `powf`: two copies of
/// `$body` instead of four, for the batch kernels, which are compiled for so many
/// combinations that each copy costs build time (the paper's exponents keep their fast form).
macro_rules! with_powers {
    (only $variant:ident => $power:ident, $front:expr, $rear:expr, |$p:ident| $body:expr) => {{
        use $crate::model::vehicle::{$power, Exponent, PowGeneral};
        let (front, rear) = ($front.exponent, $rear.exponent);
        match (front, rear) {
            (Exponent::$variant, Exponent::$variant) => {
                let $p = ($power, $power);
                $body
            }
            _ => {
                let $p = (PowGeneral(front.value()), PowGeneral(rear.value()));
                $body
            }
        }
    }};
    ($specialise:expr, $front:expr, $rear:expr, |$p:ident| $body:expr) => {{
        use $crate::model::vehicle::{
            Exponent, PowFiveQuarters, PowGeneral, PowOne, PowThreeHalves,
        };
        let (front, rear) = ($front.exponent, $rear.exponent);
        match (front, rear) {
            _ if !$specialise => {
                let $p = (PowGeneral(front.value()), PowGeneral(rear.value()));
                $body
            }
            (Exponent::One, Exponent::One) => {
                let $p = (PowOne, PowOne);
                $body
            }
            (Exponent::FiveQuarters, Exponent::FiveQuarters) => {
                let $p = (PowFiveQuarters, PowFiveQuarters);
                $body
            }
            (Exponent::ThreeHalves, Exponent::ThreeHalves) => {
                let $p = (PowThreeHalves, PowThreeHalves);
                $body
            }
            _ => {
                let $p = (PowGeneral(front.value()), PowGeneral(rear.value()));
                $body
            }
        }
    }};
}
pub(crate) use with_powers;

/// The spring law of docs/model.md (paper Eq. 3): `F(δ) = sgn(δ) · 100^(n−1) · k · |δ|^n`, δ in m,
/// compression positive, F in N.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringLaw {
    /// k (N/m).
    pub stiffness_n_per_m: f64,
    /// n.
    pub exponent: Exponent,
    /// 100^(n−1) · k, precomputed.
    pub coefficient: f64,
}

impl SpringLaw {
    /// The law for stiffness k (N/m) and exponent n.
    pub fn new(stiffness_n_per_m: f64, exponent: f64) -> Self {
        Self {
            stiffness_n_per_m,
            exponent: Exponent::new(exponent),
            coefficient: 100f64.powf(exponent - 1.0) * stiffness_n_per_m,
        }
    }

    /// Force (N) at deflection δ (m), by the general formula (`powf`); the hot loop uses
    /// [`SpringLaw::force_with`] with a specialised [`Power`].
    pub fn force_n(&self, deflection_m: f64) -> f64 {
        self.force_with(PowGeneral(self.exponent.value()), deflection_m)
    }

    /// Force (N) at deflection δ (m), computing |δ|^n with `power`.
    #[inline(always)]
    pub fn force_with<P: Power>(&self, power: P, deflection_m: f64) -> f64 {
        (self.coefficient * power.pow(deflection_m.abs())).copysign(deflection_m)
    }

    /// The compression Δ (m) at which the spring carries `load_n` (N): the inverse of the law.
    pub fn static_compression_m(&self, load_n: f64) -> f64 {
        (load_n / self.coefficient).powf(1.0 / self.exponent.value())
    }
}

/// The static compressions (m) of the four springs at equilibrium on a flat road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticCompressions {
    /// Front suspension spring Δ_f2 (m).
    pub front_spring_m: f64,
    /// Rear suspension spring Δ_r2 (m).
    pub rear_spring_m: f64,
    /// Front tyre Δ_f1 (m).
    pub front_tyre_m: f64,
    /// Rear tyre Δ_r1 (m).
    pub rear_tyre_m: f64,
}

/// A validated vehicle with its derived quantities: wheelbase, static loads and compressions.
#[derive(Clone, Debug, PartialEq)]
pub struct Vehicle {
    /// The parameters it was built from.
    pub params: VehicleParams,
    /// Wheelbase L = l_f + l_r (m).
    pub wheelbase_m: f64,
    /// Share of the body mass on the front axle, m_bf = m_b·l_r/L (kg).
    pub body_mass_front_kg: f64,
    /// Share of the body mass on the rear axle, m_br = m_b·l_f/L (kg).
    pub body_mass_rear_kg: f64,
    /// Front tyre spring law.
    pub front_tyre: SpringLaw,
    /// Rear tyre spring law.
    pub rear_tyre: SpringLaw,
    /// Front suspension spring law.
    pub front_spring: SpringLaw,
    /// Rear suspension spring law.
    pub rear_spring: SpringLaw,
    /// Static compressions solving F(Δ) = static load for each spring.
    pub static_compressions: StaticCompressions,
    /// Static front tyre load (m_bf + m_f)·g (N).
    pub static_tyre_load_front_n: f64,
    /// Static rear tyre load (m_br + m_r)·g (N).
    pub static_tyre_load_rear_n: f64,
}

impl Vehicle {
    /// Validates `params` and derives the static state.
    pub fn new(params: VehicleParams) -> Result<Self, VehicleError> {
        let p = &params;
        let positive = [
            ("cg_to_front_axle_m", p.cg_to_front_axle_m),
            ("cg_to_rear_axle_m", p.cg_to_rear_axle_m),
            ("body_mass_kg", p.body_mass_kg),
            ("body_pitch_inertia_kg_m2", p.body_pitch_inertia_kg_m2),
            ("front_unsprung_mass_kg", p.front_unsprung_mass_kg),
            ("rear_unsprung_mass_kg", p.rear_unsprung_mass_kg),
            (
                "front_tyre_stiffness_n_per_m",
                p.front_tyre_stiffness_n_per_m,
            ),
            ("rear_tyre_stiffness_n_per_m", p.rear_tyre_stiffness_n_per_m),
            ("front_tyre_exponent", p.front_tyre_exponent),
            ("rear_tyre_exponent", p.rear_tyre_exponent),
            (
                "front_spring_stiffness_n_per_m",
                p.front_spring_stiffness_n_per_m,
            ),
            (
                "rear_spring_stiffness_n_per_m",
                p.rear_spring_stiffness_n_per_m,
            ),
            ("front_spring_exponent", p.front_spring_exponent),
            ("rear_spring_exponent", p.rear_spring_exponent),
            ("compression_ratio", p.compression_ratio),
            ("gravity_mps2", p.gravity_mps2),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(VehicleError {
                    name,
                    rule: "finite and > 0",
                    value,
                });
            }
        }
        for (name, value) in [
            ("front_tyre_damping_ns_per_m", p.front_tyre_damping_ns_per_m),
            ("rear_tyre_damping_ns_per_m", p.rear_tyre_damping_ns_per_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(VehicleError {
                    name,
                    rule: "finite and >= 0",
                    value,
                });
            }
        }
        let wheelbase_m = p.cg_to_front_axle_m + p.cg_to_rear_axle_m;
        let body_mass_front_kg = p.body_mass_kg * p.cg_to_rear_axle_m / wheelbase_m;
        let body_mass_rear_kg = p.body_mass_kg * p.cg_to_front_axle_m / wheelbase_m;
        let g = p.gravity_mps2;
        let front_tyre = SpringLaw::new(p.front_tyre_stiffness_n_per_m, p.front_tyre_exponent);
        let rear_tyre = SpringLaw::new(p.rear_tyre_stiffness_n_per_m, p.rear_tyre_exponent);
        let front_spring =
            SpringLaw::new(p.front_spring_stiffness_n_per_m, p.front_spring_exponent);
        let rear_spring = SpringLaw::new(p.rear_spring_stiffness_n_per_m, p.rear_spring_exponent);
        let static_tyre_load_front_n = (body_mass_front_kg + p.front_unsprung_mass_kg) * g;
        let static_tyre_load_rear_n = (body_mass_rear_kg + p.rear_unsprung_mass_kg) * g;
        let static_compressions = StaticCompressions {
            front_spring_m: front_spring.static_compression_m(body_mass_front_kg * g),
            rear_spring_m: rear_spring.static_compression_m(body_mass_rear_kg * g),
            front_tyre_m: front_tyre.static_compression_m(static_tyre_load_front_n),
            rear_tyre_m: rear_tyre.static_compression_m(static_tyre_load_rear_n),
        };
        Ok(Self {
            params,
            wheelbase_m,
            body_mass_front_kg,
            body_mass_rear_kg,
            front_tyre,
            rear_tyre,
            front_spring,
            rear_spring,
            static_compressions,
            static_tyre_load_front_n,
            static_tyre_load_rear_n,
        })
    }
}

impl Default for Vehicle {
    fn default() -> Self {
        Vehicle::new(VehicleParams::default()).expect("Table 2 parameters are valid")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn static_compressions_match_model_md() {
        let v = Vehicle::default();
        let s = v.static_compressions;
        // docs/model.md: 0.066774, 0.066782, 0.035685, 0.030493 m
        for (got, want) in [
            (s.front_spring_m, 0.066774),
            (s.rear_spring_m, 0.066782),
            (s.front_tyre_m, 0.035685),
            (s.rear_tyre_m, 0.030493),
        ] {
            assert!((got - want).abs() < 1e-6, "got {got}, want {want}");
        }
        // and the law gives back the static loads
        let g = v.params.gravity_mps2;
        let f = v.front_spring.force_n(s.front_spring_m);
        assert!((f - v.body_mass_front_kg * g).abs() < 1e-6);
    }

    #[test]
    fn specialised_powers_match_powf() {
        for a in [0.0, 1e-6, 0.01, 0.0668, 0.5, 3.0] {
            let five = PowFiveQuarters.pow(a);
            let three = PowThreeHalves.pow(a);
            assert!((five - a.powf(1.25)).abs() <= 1e-15 * (1.0 + five));
            assert!((three - a.powf(1.5)).abs() <= 1e-15 * (1.0 + three));
        }
    }

    #[test]
    fn spring_law_is_odd() {
        let law = SpringLaw::new(36_952.0, 1.5);
        assert_eq!(law.force_n(-0.01), -law.force_n(0.01));
        assert_eq!(law.force_n(0.0), 0.0);
    }

    #[test]
    fn rejects_non_positive_mass() {
        let params = VehicleParams {
            body_mass_kg: -1.0,
            ..VehicleParams::default()
        };
        let err = Vehicle::new(params).unwrap_err();
        assert_eq!(err.name, "body_mass_kg");
        let params = VehicleParams {
            gravity_mps2: f64::NAN,
            ..VehicleParams::default()
        };
        assert!(Vehicle::new(params).is_err());
    }
}
