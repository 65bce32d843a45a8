//! The simulation core against docs/model.md's own checks: equilibrium, static compressions, the
//! linear limit's frequency response, step-size convergence, wheel lift, and the fast path
//! against the straightforward one.

use nalgebra::{Complex, Matrix4, Vector4};
use speed_advisor::model::metrics::{Observer, Sample};
use speed_advisor::model::{
    simulate, simulate_baseline, simulate_observed, BumpShape, Metrics, OperatingPoint, Road,
    SimulationConfig, Vehicle, VehicleParams,
};
use speed_advisor::objective::{Objective, ObjectiveConfig};
use std::f64::consts::PI;

mod common;

use common::{every_figure, points_along};

fn point(speed_mps: f64, front: f64, rear: f64) -> OperatingPoint {
    OperatingPoint {
        speed_mps,
        damping_front_ns_per_m: front,
        damping_rear_ns_per_m: rear,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn flat_road_stays_at_equilibrium() {
    let config = SimulationConfig {
        horizon_s: 10.0,
        ..SimulationConfig::default()
    };
    let m = simulate(
        &Vehicle::default(),
        &Road::flat(),
        &point(15.0, 500.0, 500.0),
        &config,
    )
    .unwrap();
    for v in m.rms.values() {
        assert!(v < 1e-9, "metric {v} on a flat road");
    }
    assert!(!m.wheel_lift);
    assert_eq!(m.samples, 10_000);
}

#[test]
fn static_compressions_match_model_md() {
    let s = Vehicle::default().static_compressions;
    let want = [0.066774, 0.066782, 0.035685, 0.030493];
    let got = [
        s.front_spring_m,
        s.rear_spring_m,
        s.front_tyre_m,
        s.rear_tyre_m,
    ];
    for (g, w) in got.iter().zip(want) {
        assert!(
            (g - w).abs() < 1e-6,
            "static compression {g} vs docs/model.md {w}"
        );
    }
}

/// rms of x_b and of both dynamic tyre loads over t > skip.
#[derive(Default)]
struct SteadyState {
    skip_s: f64,
    n: f64,
    sum: [f64; 3],
}

impl Observer for SteadyState {
    fn observe(&mut self, s: &Sample) {
        if s.t_s > self.skip_s {
            self.n += 1.0;
            for (acc, v) in self.sum.iter_mut().zip([
                s.body_displacement_m,
                s.tyre_load_front_n,
                s.tyre_load_rear_n,
            ]) {
                *acc += v * v;
            }
        }
    }
}

/// Complex amplitudes of x_b and the two dynamic tyre loads of the linearised half-car under
/// unevenness of amplitude A, wavelength λ, at speed v.
fn frequency_response(
    v: &Vehicle,
    c_f: f64,
    c_r: f64,
    speed: f64,
    a: f64,
    wavelength: f64,
) -> [f64; 3] {
    let p = &v.params;
    let omega = 2.0 * PI * speed / wavelength;
    let s = Complex::new(0.0, omega);
    let (l_f, l_r) = (p.cg_to_front_axle_m, p.cg_to_rear_axle_m);
    let af = Complex::from(p.front_spring_stiffness_n_per_m) + s * c_f;
    let ar = Complex::from(p.rear_spring_stiffness_n_per_m) + s * c_r;
    let tf = Complex::from(p.front_tyre_stiffness_n_per_m) + s * p.front_tyre_damping_ns_per_m;
    let tr = Complex::from(p.rear_tyre_stiffness_n_per_m) + s * p.rear_tyre_damping_ns_per_m;
    let s2 = s * s;
    // Unknowns [x_b, θ, x_f, x_r]; F_f2 = af (x_f − x_b + l_f θ), F_r2 = ar (x_r − x_b − l_r θ).
    let m = Matrix4::new(
        s2 * p.body_mass_kg + af + ar,
        -af * l_f + ar * l_r,
        -af,
        -ar,
        -af * l_f + ar * l_r,
        s2 * p.body_pitch_inertia_kg_m2 + af * l_f * l_f + ar * l_r * l_r,
        af * l_f,
        -ar * l_r,
        -af,
        af * l_f,
        s2 * p.front_unsprung_mass_kg + af + tf,
        Complex::from(0.0),
        -ar,
        -ar * l_r,
        Complex::from(0.0),
        s2 * p.rear_unsprung_mass_kg + ar + tr,
    );
    let y_f = Complex::from(a);
    let y_r = Complex::from_polar(a, -2.0 * PI * v.wheelbase_m / wavelength);
    let rhs = Vector4::new(Complex::from(0.0), Complex::from(0.0), tf * y_f, tr * y_r);
    let x = m.lu().solve(&rhs).expect("non-singular");
    let load_f = tf * (y_f - x[2]);
    let load_r = tr * (y_r - x[3]);
    [x[0].norm(), load_f.norm(), load_r.norm()]
}

#[test]
fn linear_limit_matches_frequency_response() {
    let params = VehicleParams {
        front_tyre_exponent: 1.0,
        rear_tyre_exponent: 1.0,
        front_spring_exponent: 1.0,
        rear_spring_exponent: 1.0,
        compression_ratio: 1.0,
        ..VehicleParams::default()
    };
    let vehicle = Vehicle::new(params).unwrap();
    let a = 1e-4;
    let wavelength = 2.0;
    // Near the body resonance (1 Hz), between the modes (4 Hz) and near wheel hop (10 Hz).
    for speed in [2.0, 8.0, 20.0] {
        let (c_f, c_r) = (1500.0, 1200.0);
        let road = Road {
            height_m: 0.0,
            unevenness_amplitude_m: a,
            unevenness_wavelength_m: wavelength,
            ..Road::new(BumpShape::Rectangular)
        };
        // Skip 15 s of transient, then 20 s: an integer number of periods at each speed.
        let config = SimulationConfig {
            horizon_s: 35.0,
            ..SimulationConfig::default()
        };
        let mut steady = SteadyState {
            skip_s: 15.0,
            ..SteadyState::default()
        };
        simulate_observed(
            &vehicle,
            &road,
            &point(speed, c_f, c_r),
            &config,
            &mut steady,
        )
        .unwrap();
        let rms = steady.sum.map(|s| (s / steady.n).sqrt());
        let amplitude = frequency_response(&vehicle, c_f, c_r, speed, a, wavelength);
        for (what, (sim, amp)) in ["x_b", "tyre load front", "tyre load rear"]
            .iter()
            .zip(rms.iter().zip(amplitude))
        {
            let analytic = amp / 2f64.sqrt();
            assert!(
                rel(*sim, analytic) < 0.01,
                "{what} at {speed} m/s: simulated {sim}, analytic {analytic}"
            );
        }
    }
}

/// The roads of the agreement tests: each shape counted and unbounded, and tall blocks that
/// lift a wheel.
fn agreement_roads() -> Vec<Road> {
    let mut roads = Vec::new();
    for shape in BumpShape::ALL {
        for count in [0, 5] {
            roads.push(Road {
                count,
                ..Road::new(shape)
            });
        }
    }
    roads.push(Road {
        height_m: 0.1,
        count: 4,
        ..Road::new(BumpShape::Rectangular)
    });
    roads
}

/// Largest relative difference of the six metrics between dt = 1 ms and dt = 0.25 ms.
fn step_size_sensitivity(road: &Road, p: &OperatingPoint) -> f64 {
    let vehicle = Vehicle::default();
    let coarse = SimulationConfig {
        horizon_s: 20.0,
        ..SimulationConfig::default()
    };
    let fine = SimulationConfig {
        dt_s: 0.25e-3,
        ..coarse
    };
    let a = simulate(&vehicle, road, p, &coarse).unwrap();
    let b = simulate(&vehicle, road, p, &fine).unwrap();
    a.rms
        .values()
        .iter()
        .zip(b.rms.values())
        .map(|(x, y)| rel(*x, y))
        .fold(0.0, f64::max)
}

#[test]
fn step_size_converges() {
    let points = [point(5.0, 900.0, 700.0), OperatingPoint::paper_reference()];
    for shape in BumpShape::ALL {
        for count in [0, 6] {
            let road = Road {
                count,
                ..Road::new(shape)
            };
            for p in &points {
                let worst = step_size_sensitivity(&road, p);
                // The figure docs/model.md quotes (`-- --nocapture` prints it).
                eprintln!(
                    "step size: {shape} count {count} at {:.2} m/s: worst metric moves {:.3} % \
                     between dt 1 ms and 0.25 ms",
                    p.speed_mps,
                    100.0 * worst
                );
                // A rectangular block is a jump in the road height and so in the tyre force,
                // which docs/model.md's fixed-step RK4 integrates to first order only: its tyre
                // loads move by up to ~0.9 % between 1 ms and 0.25 ms (docs/model.md, "Accuracy").
                let tolerance = if shape == BumpShape::Rectangular {
                    0.02
                } else {
                    0.005
                };
                assert!(worst < tolerance, "{shape} count {count} at {p:?}: metrics move {worst:.4} between dt 1 ms and 0.25 ms");
            }
        }
    }
}

#[test]
fn tall_fast_rectangles_lift_a_wheel_paper_bumps_do_not() {
    let vehicle = Vehicle::default();
    let config = SimulationConfig::default();
    let tall = Road {
        height_m: 0.1,
        count: 4,
        ..Road::new(BumpShape::Rectangular)
    };
    let m = simulate(&vehicle, &tall, &point(20.0, 500.0, 500.0), &config).unwrap();
    assert!(m.wheel_lift, "10 cm blocks at 72 km/h must lift a wheel");
    for shape in BumpShape::ALL {
        let m = simulate(
            &vehicle,
            &Road::new(shape),
            &point(10.0 / 3.6, 500.0, 500.0),
            &config,
        )
        .unwrap();
        assert!(
            !m.wheel_lift,
            "paper's 15 mm {shape} bumps at 10 km/h lifted a wheel"
        );
    }
}

#[test]
fn fast_path_matches_straightforward_path() {
    let vehicle = Vehicle::default();
    let config = SimulationConfig {
        horizon_s: 30.0,
        ..SimulationConfig::default()
    };
    let mut lifted = false;
    for road in agreement_roads() {
        for p in [point(6.5, 1300.0, 800.0), point(20.0, 500.0, 500.0)] {
            let fast = simulate(&vehicle, &road, &p, &config).unwrap();
            let slow = simulate_baseline(&vehicle, &road, &p, &config).unwrap();
            let (f, s) = (every_figure(&fast), every_figure(&slow));
            assert_eq!(f.len(), s.len());
            for (i, (x, y)) in f.iter().zip(&s).enumerate() {
                assert!(
                    rel(*x, *y) < 1e-9,
                    "{} count {} {p:?}: figure {i}: fast {x} vs baseline {y}",
                    road.shape,
                    road.count
                );
            }
            assert_eq!(fast.wheel_lift, slow.wheel_lift);
            lifted |= fast.wheel_lift;
        }
    }
    assert!(lifted, "the agreement roads must include a wheel lift");
}

#[test]
fn batch_path_matches_straightforward_path() {
    let vehicle = Vehicle::default();
    let config = SimulationConfig {
        horizon_s: 12.0,
        ..SimulationConfig::default()
    };
    // Eleven points: a full batch of 8 and a partial one, speeds (so windows) all different,
    // one invalid point that must come back as an error without disturbing the others.
    let mut points = points_along(11, [1.5, 1.8], [300.0, 150.0], [1900.0, -120.0]);
    points[4].speed_mps = -1.0;
    let mut lifted = false;
    for road in agreement_roads() {
        let batch = speed_advisor::model::simulate_batch(&vehicle, &road, &points, &config);
        assert_eq!(batch.len(), points.len());
        for (p, b) in points.iter().zip(&batch) {
            let slow = simulate_baseline(&vehicle, &road, p, &config);
            match (b, slow) {
                (Ok(b), Ok(s)) => {
                    for (i, (x, y)) in every_figure(b).iter().zip(every_figure(&s)).enumerate() {
                        assert!(
                            rel(*x, y) < 1e-9,
                            "{} count {} {p:?}: figure {i}: batch {x} vs baseline {y}",
                            road.shape,
                            road.count
                        );
                    }
                    assert_eq!(b.wheel_lift, s.wheel_lift);
                    assert_eq!(b.samples, s.samples);
                    assert!((b.window_s - s.window_s).abs() < 1e-12);
                    lifted |= b.wheel_lift;
                }
                (Err(_), Err(_)) => {}
                (b, s) => panic!("{p:?}: batch {b:?} vs baseline {s:?}"),
            }
        }
    }
    assert!(lifted, "the agreement roads must include a wheel lift");
}

#[test]
fn counted_window_covers_the_crossing() {
    let vehicle = Vehicle::default();
    let road = Road {
        count: 6,
        ..Road::new(BumpShape::HalfSine)
    };
    let config = SimulationConfig::default();
    let m = simulate(&vehicle, &road, &point(5.0, 500.0, 500.0), &config).unwrap();
    let want = (5.0 * 1.0 + 0.5 + vehicle.wheelbase_m) / 5.0 + 2.0;
    assert!((m.window_s - want).abs() < 1e-12);
    assert_eq!(m.samples, (want / 1e-3 + 1e-9).floor() as u64);
}

#[test]
fn objective_is_one_at_the_reference_and_lower_when_better() {
    let obj = Objective::new(
        Vehicle::default(),
        Road {
            count: 6,
            ..Road::new(BumpShape::Trapezoid)
        },
        SimulationConfig::default(),
        ObjectiveConfig {
            mode: speed_advisor::objective::ObjectiveMode::Paper,
            ..ObjectiveConfig::default()
        },
    )
    .unwrap();
    let reference = obj.evaluate(&OperatingPoint::paper_reference()).unwrap();
    assert!((reference.objective - 1.0).abs() < 1e-12);
    let harsh = obj.evaluate(&point(16.0, 200.0, 200.0)).unwrap();
    assert!(
        harsh.objective > 1.0,
        "faster and softer should be worse: {}",
        harsh.objective
    );
}

// ---------------------------------------------------------------------------------------------
// Performance (issue 12): every batch kernel against the straightforward path, comfort and
// safety figures included, with and without wheel lift.

/// Relative difference that treats two exact zeros (e.g. a lifted wheel's least load) as equal.
fn rel_or_zero(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        rel(a, b)
    }
}

#[test]
fn every_batch_kernel_matches_straightforward_path() {
    use speed_advisor::model::batch::{simulate_batch_on, Kernel};
    let vehicle = Vehicle::default();
    let config = SimulationConfig {
        horizon_s: 6.0,
        ..SimulationConfig::default()
    };
    let kernels = Kernel::available();
    assert!(kernels.contains(&Kernel::Baseline));
    // Nine points: a full batch and one more, different speeds (so windows) and dampers.
    let points = points_along(9, [2.0, 2.1], [250.0, 190.0], [1950.0, -170.0]);
    let mut lifted = 0;
    for shape in BumpShape::ALL {
        // The paper's bumps (no lift), and 10 cm ones that lift a wheel at speed.
        for (count, height_m) in [(0, None), (3, None), (3, Some(0.1))] {
            let mut road = Road {
                count,
                ..Road::new(shape)
            };
            if let Some(h) = height_m {
                road.height_m = h;
            }
            let slow: Vec<Metrics> = points
                .iter()
                .map(|p| simulate_baseline(&vehicle, &road, p, &config).unwrap())
                .collect();
            lifted += slow.iter().filter(|m| m.wheel_lift).count();
            let mut first: Option<Vec<Metrics>> = None;
            for &kernel in &kernels {
                let fast: Vec<Metrics> =
                    simulate_batch_on(kernel, true, &vehicle, &road, &points, &config)
                        .into_iter()
                        .map(|r| r.unwrap())
                        .collect();
                for ((p, f), s) in points.iter().zip(&fast).zip(&slow) {
                    for (x, y) in every_figure(f).iter().zip(every_figure(s)) {
                        assert!(
                            rel_or_zero(*x, y) < 1e-9,
                            "{kernel:?} {shape} count {count} h {height_m:?} {p:?}: {x} vs baseline {y}"
                        );
                    }
                    assert_eq!(f.wheel_lift, s.wheel_lift);
                    assert_eq!(f.samples, s.samples);
                }
                // The kernels do the same arithmetic: bit-identical results.
                match &first {
                    None => first = Some(fast),
                    Some(reference) => {
                        assert_eq!(&fast, reference, "{kernel:?} vs baseline kernel")
                    }
                }
            }
        }
    }
    assert!(
        lifted > 0,
        "no case lifted a wheel: the wheel-lift branch went untested"
    );
}

#[test]
fn batch_without_comfort_changes_only_the_comfort_figures() {
    use speed_advisor::model::batch::{simulate_batch_on, Kernel};
    let vehicle = Vehicle::default();
    let config = SimulationConfig {
        horizon_s: 3.0,
        ..SimulationConfig::default()
    };
    let road = Road::new(BumpShape::HalfSine);
    let points = [point(4.0, 900.0, 700.0), point(9.0, 400.0, 1500.0)];
    let with = simulate_batch_on(Kernel::best(), true, &vehicle, &road, &points, &config);
    let without = simulate_batch_on(Kernel::best(), false, &vehicle, &road, &points, &config);
    for (a, b) in with.iter().zip(&without) {
        let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
        assert_eq!(a.rms, b.rms);
        assert!(a.comfort.worst_mtvv_mps2 > 0.0);
        assert_eq!(b.comfort.worst_mtvv_mps2, 0.0);
    }
}

#[test]
fn absurd_speeds_are_refused_not_simulated() {
    // Found by tests/properties.rs: at 2e89 m/s the road's rate input overflowed the run.
    let road = Road {
        unevenness_amplitude_m: 0.0075,
        unevenness_wavelength_m: 506.0,
        ..Road::new(BumpShape::Trapezoid)
    };
    let config = SimulationConfig::default();
    for speed in [150.5, 2.3e89, f64::INFINITY] {
        let err = simulate(
            &Vehicle::default(),
            &road,
            &point(speed, 800.0, 600.0),
            &config,
        )
        .unwrap_err();
        assert!(err.to_string().contains("speed"), "{err}");
    }
    assert!(simulate(
        &Vehicle::default(),
        &road,
        &point(150.0, 800.0, 600.0),
        &config
    )
    .is_ok());
}

/// `f` run on a pool of `threads` threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

#[test]
fn a_run_is_the_same_alone_and_among_others_in_the_lanes() {
    use speed_advisor::model::batch::{simulate_batch_on, Kernel, LANES};
    let vehicle = Vehicle::default();
    // Nineteen points of different speeds: on a counted field their windows all differ, so
    // the lanes come free at different steps and take the queued runs at different times;
    // one worker runs 19 jobs in 8 lanes, two run them in 16.
    let points = points_along(19, [2.0, 0.9], [300.0, 80.0], [1800.0, -60.0]);
    assert!(points.len() > 2 * LANES);
    let exact = SimulationConfig {
        horizon_s: 4.0,
        ..SimulationConfig::default()
    };
    // An unbounded field under the steady-state shortcut: lanes that settle end early.
    let steady = SimulationConfig {
        horizon_s: 12.0,
        steady_state_tolerance: 1e-3,
        ..SimulationConfig::default()
    };
    let mut lifted = false;
    let mut settled = false;
    for shape in BumpShape::ALL {
        for (count, height_m, config) in [
            (3, None, exact),
            (3, Some(0.1), exact),
            (0, None, exact),
            (0, None, steady),
        ] {
            let mut road = Road {
                count,
                ..Road::new(shape)
            };
            if let Some(h) = height_m {
                road.height_m = h;
            }
            for comfort in [true, false] {
                let alone: Vec<Metrics> = points
                    .iter()
                    .map(|p| {
                        let m = simulate_batch_on(
                            Kernel::best(),
                            comfort,
                            &vehicle,
                            &road,
                            &[*p],
                            &config,
                        );
                        m.into_iter().next().unwrap().unwrap()
                    })
                    .collect();
                for threads in [1, 2] {
                    let together = on_threads(threads, || {
                        simulate_batch_on(
                            Kernel::best(),
                            comfort,
                            &vehicle,
                            &road,
                            &points,
                            &config,
                        )
                    });
                    for ((p, t), a) in points.iter().zip(together).zip(&alone) {
                        assert_eq!(
                            &t.unwrap(),
                            a,
                            "{shape} count {count} h {height_m:?} comfort {comfort} {threads} threads {p:?}"
                        );
                    }
                }
                lifted |= alone.iter().any(|m| m.wheel_lift);
                if config.steady_state_tolerance > 0.0 {
                    // A settled run's extrapolated sums differ from the exact run's.
                    let off = SimulationConfig {
                        steady_state_tolerance: 0.0,
                        ..config
                    };
                    let full =
                        simulate_batch_on(Kernel::best(), comfort, &vehicle, &road, &points, &off);
                    settled |= full
                        .iter()
                        .zip(&alone)
                        .any(|(f, a)| f.as_ref().unwrap() != a);
                }
            }
        }
    }
    assert!(lifted, "no run lifted a wheel");
    assert!(settled, "no run settled under the steady-state shortcut");
}
