//! The immune optimiser: determinism across thread counts, quality against an exhaustive
//! grid, bounds, warm start and the stopping rules.

use speed_advisor::model::{BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle};
use speed_advisor::objective::{Objective, ObjectiveConfig, ObjectiveMode};
use speed_advisor::optimiser::search::{best_of_points, grid_points};
use speed_advisor::optimiser::{Bounds, ImmuneConfig, ImmuneOptimiser, Range, StopReason};
use std::sync::Arc;

fn objective(road: Road) -> Arc<Objective> {
    let sim = SimulationConfig {
        horizon_s: 8.0,
        ..SimulationConfig::default()
    };
    Arc::new(Objective::new(Vehicle::default(), road, sim, ObjectiveConfig::default()).unwrap())
}

fn bounds() -> Bounds {
    Bounds {
        speed_mps: Range::new(2.0, 16.0),
        damping_front_ns_per_m: Range::new(200.0, 2000.0),
        damping_rear_ns_per_m: Range::new(200.0, 2000.0),
    }
}

fn small(seed: u64, generations: usize) -> ImmuneConfig {
    ImmuneConfig {
        generations,
        seed,
        ..ImmuneConfig::default()
    }
}

fn run_in_pool(
    threads: usize,
    obj: Arc<Objective>,
    cfg: ImmuneConfig,
) -> (OperatingPoint, f64, u64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut ia = ImmuneOptimiser::new(obj, bounds(), cfg, &[]).unwrap();
        ia.run(|_| true);
        (ia.best().point, ia.best().objective, ia.evaluations())
    })
}

#[test]
fn same_seed_same_result_whatever_the_threads() {
    let obj = objective(Road {
        count: 3,
        ..Road::new(BumpShape::HalfSine)
    });
    let one = run_in_pool(1, obj.clone(), small(7, 8));
    let two = run_in_pool(2, obj.clone(), small(7, 8));
    let four = run_in_pool(4, obj.clone(), small(7, 8));
    assert_eq!(one, two, "1 vs 2 threads");
    assert_eq!(one, four, "1 vs 4 threads");
    let other = run_in_pool(2, obj, small(8, 8));
    assert_ne!(one.0, other.0, "another seed explores elsewhere");
}

#[test]
fn finds_the_grid_optimum_on_a_coarse_problem() {
    for road in [
        Road {
            count: 3,
            ..Road::new(BumpShape::Trapezoid)
        },
        Road {
            count: 0,
            ..Road::new(BumpShape::Rectangular)
        },
    ] {
        let obj = objective(road.clone());
        let grid = best_of_points(&obj, &grid_points(&bounds(), 9)).unwrap();
        let mut ia = ImmuneOptimiser::new(obj, bounds(), small(3, 40), &[]).unwrap();
        ia.run(|_| true);
        let f = ia.best().objective;
        assert!(
            f <= grid.objective * 1.01,
            "{:?}: IA F {f} vs grid F {} at {:?}",
            road.shape,
            grid.objective,
            grid.point
        );
    }
}

#[test]
fn every_antibody_stays_inside_the_bounds() {
    let obj = objective(Road {
        count: 2,
        ..Road::new(BumpShape::Rectangular)
    });
    let mut ia = ImmuneOptimiser::new(obj, bounds(), small(11, 6), &[]).unwrap();
    ia.run(|_| true);
    for p in ia.population() {
        assert!(bounds().contains(&p), "{p:?}");
    }
    for t in ia.trace() {
        assert!(bounds().contains(&t.best.point));
    }
    assert_eq!(ia.trace().len(), 7, "initial population plus 6 generations");
}

#[test]
fn warm_start_keeps_its_seeds_and_never_gets_worse() {
    let obj = objective(Road {
        count: 3,
        ..Road::new(BumpShape::HalfSine)
    });
    let mut cold = ImmuneOptimiser::new(obj.clone(), bounds(), small(5, 10), &[]).unwrap();
    cold.run(|_| true);
    let seed = cold.best().point;
    let warm = ImmuneOptimiser::new(obj.clone(), bounds(), small(99, 10), &[seed]).unwrap();
    assert_eq!(warm.population()[0], seed);
    assert!(
        warm.best().objective <= cold.best().objective,
        "a warm start begins at the seed's F"
    );
    // Seeds outside the bounds are clamped in.
    let outside = OperatingPoint {
        speed_mps: 100.0,
        damping_front_ns_per_m: 1.0,
        damping_rear_ns_per_m: 5000.0,
    };
    let clamped = ImmuneOptimiser::new(obj, bounds(), small(1, 1), &[outside]).unwrap();
    assert!(bounds().contains(&clamped.population()[0]));
}

#[test]
fn continuing_a_run_equals_running_it_at_once() {
    let obj = objective(Road {
        count: 3,
        ..Road::new(BumpShape::Trapezoid)
    });
    let mut once = ImmuneOptimiser::new(obj.clone(), bounds(), small(4, 8), &[]).unwrap();
    once.run(|_| true);
    let mut split = ImmuneOptimiser::new(obj, bounds(), small(4, 8), &[]).unwrap();
    let mut n = 0;
    assert_eq!(
        split.run(|_| {
            n += 1;
            n < 3
        }),
        StopReason::Stopped
    );
    assert_eq!(split.generation(), 3);
    assert_eq!(split.run(|_| true), StopReason::Generations);
    assert_eq!(once.best(), split.best());
    assert_eq!(once.evaluations(), split.evaluations());
}

#[test]
fn convergence_rule_stops_early() {
    let obj = objective(Road {
        count: 2,
        ..Road::new(BumpShape::HalfSine)
    });
    let cfg = ImmuneConfig {
        convergence_generations: 3,
        ..small(2, 500)
    };
    let mut ia = ImmuneOptimiser::new(obj, bounds(), cfg, &[]).unwrap();
    assert_eq!(ia.run(|_| true), StopReason::Converged);
    assert!(ia.generation() < 500);
    let trace = ia.trace();
    let last = trace.len() - 1;
    assert_eq!(trace[last].best.affinity, trace[last - 3].best.affinity);
}

#[test]
fn abandoning_losing_mutants_changes_no_result() {
    for road in [
        Road {
            count: 3,
            ..Road::new(BumpShape::HalfSine)
        },
        Road {
            count: 0,
            ..Road::new(BumpShape::Trapezoid)
        },
    ] {
        for mode in [ObjectiveMode::Comfort, ObjectiveMode::Paper] {
            let sim = SimulationConfig {
                horizon_s: 8.0,
                ..SimulationConfig::default()
            };
            let config = ObjectiveConfig {
                mode,
                ..ObjectiveConfig::default()
            };
            let obj =
                Arc::new(Objective::new(Vehicle::default(), road.clone(), sim, config).unwrap());
            let run = |abandon| {
                let cfg = ImmuneConfig {
                    abandon_losing_mutants: abandon,
                    ..small(21, 12)
                };
                let mut ia = ImmuneOptimiser::new(obj.clone(), bounds(), cfg, &[]).unwrap();
                ia.run(|_| true);
                (ia.trace().to_vec(), ia.population())
            };
            assert_eq!(run(true), run(false), "{mode:?}");
        }
    }
}

#[test]
fn a_run_is_abandoned_only_when_it_must_lose() {
    let obj = objective(Road {
        count: 0,
        ..Road::new(BumpShape::Trapezoid)
    });
    let points = [
        OperatingPoint {
            speed_mps: 9.0,
            damping_front_ns_per_m: 700.0,
            damping_rear_ns_per_m: 900.0,
        },
        OperatingPoint {
            speed_mps: 15.0,
            damping_front_ns_per_m: 300.0,
            damping_rear_ns_per_m: 300.0,
        },
    ];
    let full: Vec<f64> = obj
        .evaluate_many(&points)
        .into_iter()
        .map(|e| e.unwrap().objective)
        .collect();
    // Far below its own F: abandoned. Just above: completes, with the same F.
    let low: Vec<_> = obj.evaluate_many_below(&points, &[full[0] * 0.5, full[1] * 0.5]);
    assert!(low.iter().all(|r| matches!(r, Ok(None))));
    let high = obj.evaluate_many_below(&points, &[full[0] * 1.000001, full[1] * 1.000001]);
    for (r, f) in high.into_iter().zip(&full) {
        assert_eq!(r.unwrap().unwrap().objective, *f);
    }
}

#[test]
fn rejects_bad_settings() {
    let obj = objective(Road::new(BumpShape::HalfSine));
    let bad = ImmuneConfig {
        population: 1,
        ..ImmuneConfig::default()
    };
    assert!(ImmuneOptimiser::new(obj.clone(), bounds(), bad, &[]).is_err());
    let mut b = bounds();
    b.speed_mps = Range::new(0.0, 10.0);
    assert!(ImmuneOptimiser::new(obj, b, ImmuneConfig::default(), &[]).is_err());
}
