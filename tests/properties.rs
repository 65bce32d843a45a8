//! Property tests over random inputs: parsers never panic, refused parameter changes leave
//! the configuration as it was, any road either fails validation with a reason or simulates
//! to finite metrics, and the optimiser's answer always lies inside its bounds.

use proptest::prelude::*;
use speed_advisor::model::{simulate, BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle};
use speed_advisor::objective::{Objective, ObjectiveConfig};
use speed_advisor::optimiser::{Bounds, ImmuneConfig, ImmuneOptimiser, Range};
use speed_advisor::params::{Config, ParamSet, ParamValue, NODE_NAME, PARAMETERS};
use std::sync::Arc;

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1.0e3..1.0e3f64,
        2 => 0.0..1.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => any::<f64>(),
    ]
}

fn any_value() -> impl Strategy<Value = ParamValue> {
    prop_oneof![
        any::<bool>().prop_map(ParamValue::Bool),
        any::<i64>().prop_map(ParamValue::Integer),
        any_f64().prop_map(ParamValue::Double),
        ".{0,12}".prop_map(ParamValue::String),
        proptest::collection::vec(any_f64(), 0..7).prop_map(ParamValue::DoubleArray),
    ]
}

fn shape() -> impl Strategy<Value = BumpShape> {
    prop_oneof![
        Just(BumpShape::Trapezoid),
        Just(BumpShape::HalfSine),
        Just(BumpShape::Rectangular)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn parameter_files_never_panic(text in "(?s).{0,400}") {
        let _ = ParamSet::from_yaml_str(&text, NODE_NAME);
    }

    #[test]
    fn parameter_like_files_never_panic(
        key in "[a-z_.]{1,30}",
        value in "[-0-9.eE\\[\\], a-z\"]{0,20}",
        wildcard in any::<bool>(),
    ) {
        let node = if wildcard { "/**" } else { NODE_NAME };
        let text = format!("{node}:\n  ros__parameters:\n    {key}: {value}\n");
        if let Ok(set) = ParamSet::from_yaml_str(&text, NODE_NAME) {
            let mut config = Config::default();
            let before = config.clone();
            if config.apply(&set).is_err() {
                prop_assert_eq!(config, before);
            }
        }
    }

    #[test]
    fn command_line_values_never_panic(text in "(?s).{0,60}") {
        let _ = ParamValue::parse(&text);
    }

    #[test]
    fn refused_sets_change_nothing(index in 0..PARAMETERS.len(), value in any_value(), unknown in any::<bool>()) {
        let mut config = Config::default();
        let name = if unknown { format!("{}x", PARAMETERS[index].name) } else { PARAMETERS[index].name.to_string() };
        let before = config.clone();
        match config.set(&name, &value) {
            Err(e) => {
                prop_assert_eq!(&config, &before);
                prop_assert!(e.to_string().contains(&name), "error '{}' does not name {}", e, name);
            }
            Ok(()) => {
                // Integers are accepted for doubles, and read back as doubles.
                let expected = match (&value, config.get(&name)) {
                    (ParamValue::Integer(i), Some(ParamValue::Double(_))) => ParamValue::Double(*i as f64),
                    _ => value.clone(),
                };
                prop_assert_eq!(config.get(&name), Some(expected));
            }
        }
    }

    #[test]
    fn any_road_is_refused_or_finite(
        shape in shape(),
        height in any_f64(), width in any_f64(), spacing in any_f64(), ramp in any_f64(),
        count in 0u32..5, amplitude in any_f64(), wavelength in any_f64(),
        speed in any_f64(),
    ) {
        let road = Road { shape, height_m: height * 1e-3, width_m: width, spacing_m: spacing, ramp_m: ramp,
            count, unevenness_amplitude_m: amplitude * 1e-5, unevenness_wavelength_m: wavelength };
        let point = OperatingPoint { speed_mps: speed, damping_front_ns_per_m: 800.0, damping_rear_ns_per_m: 600.0 };
        let config = SimulationConfig { horizon_s: 0.5, settle_s: 0.2, ..SimulationConfig::default() };
        // Keep windows short: very slow speeds over long fields take long, not wrong.
        prop_assume!(!(speed.is_finite() && speed > 0.0 && speed < 1.0));
        prop_assume!(!(road.validate().is_ok() && width.is_finite() && (width + spacing) * f64::from(count) > 200.0));
        match simulate(&Vehicle::default(), &road, &point, &config) {
            Err(e) => prop_assert!(!e.to_string().is_empty()),
            Ok(m) => {
                let (c, sf) = (m.comfort, m.safety);
                for v in m.rms.values().into_iter().chain([
                          c.worst_mtvv_mps2, c.worst_vdv_mps1_75, sf.min_tyre_load_ratio_front,
                          sf.min_tyre_load_ratio_rear, sf.max_deflection_front_m, sf.max_deflection_rear_m]) {
                    prop_assert!(v.is_finite(), "non-finite metric for {:?} at {}", road, speed);
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn optimum_always_inside_the_bounds(
        shape in shape(),
        height in 0.005..0.12f64, width in 0.1..1.5f64, spacing in 0.0..3.0f64, count in 1u32..6,
        v_lo in 1.0..8.0f64, v_span in 0.0..12.0f64,
        c_lo in 50.0..1500.0f64, c_span in 0.0..3000.0f64,
        seed in any::<u64>(),
    ) {
        let road = Road { count, height_m: height, width_m: width, spacing_m: spacing, ..Road::new(shape) };
        let sim = SimulationConfig { horizon_s: 3.0, settle_s: 0.5, ..SimulationConfig::default() };
        let objective = Arc::new(Objective::new(Vehicle::default(), road, sim, ObjectiveConfig::default()).unwrap());
        let bounds = Bounds {
            speed_mps: Range::new(v_lo, v_lo + v_span),
            damping_front_ns_per_m: Range::new(c_lo, c_lo + c_span),
            damping_rear_ns_per_m: Range::new(c_lo, c_lo + 0.5 * c_span),
        };
        let config = ImmuneConfig { population: 8, generations: 3, seed, ..ImmuneConfig::default() };
        let mut ia = ImmuneOptimiser::new(objective, bounds, config, &[]).unwrap();
        ia.run(|_| true);
        let best = ia.best();
        prop_assert!(bounds.contains(&best.point), "{:?} outside {:?}", best.point, bounds);
        prop_assert!(best.objective.is_finite() && best.objective > 0.0);
        prop_assert!(best.affinity.is_finite());
    }
}
