//! The opt-in steady-state shortcut (`simulation.steady_state_tolerance`, src/model/steady.rs):
//! off is the exact path; on, the scalar path and the batch agree to 1e-9 on every shape, with
//! and without wheel lift, in both objective modes; roads that are not periodic and runs that
//! do not settle are not shortcut; the optimiser's cutoff stays valid.

use speed_advisor::model::batch::{simulate_batch_on, Kernel};
use speed_advisor::model::steady::SteadyWatch;
use speed_advisor::model::{
    simulate, simulate_batch, BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle,
};
use speed_advisor::objective::{Objective, ObjectiveConfig, ObjectiveMode};

mod common;

use common::every_figure;

/// The recommended tolerance (BENCHMARKS.md, "Issue 12: the steady-state shortcut").
const TOLERANCE: f64 = 1e-4;

fn point(speed_kmh: f64, front: f64, rear: f64) -> OperatingPoint {
    OperatingPoint {
        speed_mps: speed_kmh / 3.6,
        damping_front_ns_per_m: front,
        damping_rear_ns_per_m: rear,
    }
}

fn config(tolerance: f64) -> SimulationConfig {
    SimulationConfig {
        horizon_s: 30.0,
        steady_state_tolerance: tolerance,
        ..SimulationConfig::default()
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs().max(1e-300)
    }
}

/// Nine points (a full batch and one more), speeds 3–60 km/h, dampers over the paper's box.
fn points() -> Vec<OperatingPoint> {
    (0..9)
        .map(|i| {
            point(
                3.0 + 7.1 * i as f64,
                150.0 + 230.0 * i as f64,
                1950.0 - 210.0 * i as f64,
            )
        })
        .collect()
}

#[test]
fn on_differs_from_off_only_within_the_measured_error() {
    let vehicle = Vehicle::default();
    let mut settled = 0;
    for shape in [BumpShape::Trapezoid, BumpShape::HalfSine] {
        let road = Road::new(shape);
        for p in points() {
            let exact = simulate(&vehicle, &road, &p, &config(0.0)).unwrap();
            let fast = simulate(&vehicle, &road, &p, &config(TOLERANCE)).unwrap();
            assert_eq!(fast.samples, exact.samples);
            settled += usize::from(fast.rms != exact.rms);
            // BENCHMARKS.md measures at most 3.4e-4 on these shapes at this tolerance.
            for (i, (a, b)) in fast.rms.values().iter().zip(exact.rms.values()).enumerate() {
                assert!(
                    rel(*a, b) < 1e-3,
                    "{shape} {p:?}: rms {i}: {a} vs exact {b}"
                );
            }
        }
    }
    assert!(
        settled >= 9,
        "only {settled} of 18 runs settled: the shortcut went untested"
    );
}

#[test]
fn batch_matches_scalar_path_with_the_shortcut_on() {
    let vehicle = Vehicle::default();
    let on = config(TOLERANCE);
    let (mut settled, mut lifted, mut chaotic) = (0, 0, 0);
    for shape in BumpShape::ALL {
        for height_m in [None, Some(0.1)] {
            let mut road = Road::new(shape);
            if let Some(h) = height_m {
                road.height_m = h;
            }
            let points = points();
            let comfort = simulate_batch(&vehicle, &road, &points, &on);
            let paper = simulate_batch_on(Kernel::best(), false, &vehicle, &road, &points, &on);
            let exact_batch = simulate_batch(&vehicle, &road, &points, &config(0.0));
            for (((p, c), r), e) in points.iter().zip(&comfort).zip(&paper).zip(&exact_batch) {
                let scalar = simulate(&vehicle, &road, p, &on).unwrap();
                let exact = simulate(&vehicle, &road, p, &config(0.0)).unwrap();
                // 10 cm bumps at speed hop the wheels chaotically on an unbounded field: there
                // the exact paths' rounding differences grow and they disagree already
                // (neither settles either); the claim is for runs where the exact paths agree.
                let e = e.as_ref().unwrap();
                if every_figure(e)
                    .iter()
                    .zip(every_figure(&exact))
                    .any(|(x, y)| rel(*x, y) > 1e-9)
                {
                    chaotic += 1;
                    assert!(
                        exact.wheel_lift,
                        "{shape} {p:?}: exact paths disagree without lift"
                    );
                    continue;
                }
                settled += usize::from(scalar.rms != exact.rms);
                lifted += usize::from(scalar.wheel_lift);
                let (c, r) = (c.as_ref().unwrap(), r.as_ref().unwrap());
                for (i, (x, y)) in every_figure(c)
                    .iter()
                    .zip(every_figure(&scalar))
                    .enumerate()
                {
                    assert!(
                        rel(*x, y) < 1e-9,
                        "{shape} h {height_m:?} {p:?}: figure {i}: batch {x} vs scalar {y}"
                    );
                }
                // The paper objective's figures (no comfort accumulator): the same stop.
                for (i, (x, y)) in r.rms.values().iter().zip(scalar.rms.values()).enumerate() {
                    assert!(
                        rel(*x, y) < 1e-9,
                        "{shape} h {height_m:?} {p:?}: paper rms {i}: batch {x} vs scalar {y}"
                    );
                }
                assert_eq!(c.wheel_lift, scalar.wheel_lift);
                assert_eq!((c.samples, r.samples), (scalar.samples, scalar.samples));
            }
        }
    }
    assert!(
        settled >= 12,
        "only {settled} runs settled: the shortcut went untested"
    );
    assert!(
        lifted > 0,
        "no run lifted a wheel: the wheel-lift case went untested"
    );
    assert!(chaotic <= 15, "{chaotic} of 54 runs left out as chaotic");
}

#[test]
fn roads_that_do_not_repeat_are_not_shortcut() {
    let vehicle = Vehicle::default();
    let trapezoid = Road::new(BumpShape::Trapezoid);
    let roads = [
        // λ = √2 m against a 1 m pitch: no common period.
        Road {
            unevenness_wavelength_m: std::f64::consts::SQRT_2,
            ..trapezoid.clone()
        },
        // A counted field ends: no steady state to extrapolate.
        Road {
            count: 30,
            ..trapezoid.clone()
        },
    ];
    for road in &roads {
        for p in points() {
            let off = simulate(&vehicle, road, &p, &config(0.0)).unwrap();
            let on = simulate(&vehicle, road, &p, &config(TOLERANCE)).unwrap();
            assert_eq!(on, off, "count {} {p:?}", road.count);
            let batch_on = simulate_batch(&vehicle, road, &[p], &config(TOLERANCE));
            let batch_off = simulate_batch(&vehicle, road, &[p], &config(0.0));
            assert_eq!(batch_on, batch_off);
        }
    }
    // The same points on the periodic road are shortcut, so the test above could fail.
    let p = points()[4];
    let off = simulate(&vehicle, &trapezoid, &p, &config(0.0)).unwrap();
    let on = simulate(&vehicle, &trapezoid, &p, &config(TOLERANCE)).unwrap();
    assert_ne!(on.rms, off.rms);
}

#[test]
fn a_run_that_does_not_settle_is_the_exact_run() {
    let vehicle = Vehicle::default();
    let road = Road::new(BumpShape::HalfSine);
    // A tolerance below the sums' rounding noise: watched at every block, never settled.
    let strict = config(1e-17);
    for p in points() {
        let steps = strict.steps(strict.horizon_s);
        assert!(SteadyWatch::for_run(&road, p.speed_mps, &strict, steps).is_some());
        let off = simulate(&vehicle, &road, &p, &config(0.0)).unwrap();
        assert_eq!(simulate(&vehicle, &road, &p, &strict).unwrap(), off);
        let batch_on = simulate_batch(&vehicle, &road, &[p], &strict);
        let batch_off = simulate_batch(&vehicle, &road, &[p], &config(0.0));
        assert_eq!(batch_on, batch_off);
    }
}

#[test]
fn the_cutoff_stays_valid_with_the_shortcut_on() {
    // Extrapolated sums are never below the partial ones, so a run the cutoff abandons could
    // not have beaten its threshold: with thresholds just above each point's own F, none is.
    for mode in [ObjectiveMode::Paper, ObjectiveMode::Comfort] {
        let objective = Objective::new(
            Vehicle::default(),
            Road::new(BumpShape::Trapezoid),
            config(TOLERANCE),
            ObjectiveConfig {
                mode,
                ..ObjectiveConfig::default()
            },
        )
        .unwrap();
        let points = points();
        let full: Vec<f64> = objective
            .evaluate_many(&points)
            .into_iter()
            .map(|e| e.unwrap().objective)
            .collect();
        let thresholds: Vec<f64> = full.iter().map(|f| f * (1.0 + 1e-9)).collect();
        let figures = mode.search_figures();
        let cut = objective.evaluate_many_below(&points, &thresholds, figures);
        for ((p, e), f) in points.iter().zip(cut).zip(&full) {
            let e = e.unwrap();
            let e = e.unwrap_or_else(|| panic!("{mode:?} {p:?} abandoned, F {f}"));
            assert!(rel(e.objective, *f) < 1e-9);
        }
        // A threshold below a point's F abandons some runs: the cutoff is in play.
        let low: Vec<f64> = full.iter().map(|f| f * 0.5).collect();
        let cut = objective.evaluate_many_below(&points, &low, figures);
        assert!(
            cut.iter().any(|e| e.as_ref().unwrap().is_none()),
            "{mode:?}"
        );
    }
}
