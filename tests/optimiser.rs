//! The immune optimiser: determinism across thread counts, quality against an exhaustive
//! grid, bounds, warm start and the stopping rules.

use speed_advisor::model::{BumpShape, Figures, OperatingPoint, Road, SimulationConfig, Vehicle};
use speed_advisor::objective::{Objective, ObjectiveConfig, ObjectiveMode, SpeedRange};
use speed_advisor::optimiser::search::{best_of_points, grid_points};
use speed_advisor::optimiser::{Bounds, ImmuneConfig, ImmuneOptimiser, Range, StopReason};
use std::sync::Arc;

mod common;

use common::points_along;

fn objective(road: Road) -> Arc<Objective> {
    objective_in(ObjectiveMode::Paper, road)
}

/// The objective of `mode` on `road`, J's speed range that of [`bounds`].
fn objective_in(mode: ObjectiveMode, road: Road) -> Arc<Objective> {
    let sim = SimulationConfig {
        horizon_s: 8.0,
        ..SimulationConfig::default()
    };
    let config = ObjectiveConfig {
        mode,
        speed_range: SpeedRange {
            low_mps: bounds().speed_mps.min,
            high_mps: bounds().speed_mps.max,
        },
        ..ObjectiveConfig::default()
    };
    Arc::new(Objective::new(Vehicle::default(), road, sim, config).unwrap())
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
fn counted_fields_converge_by_default_unbounded_ones_do_not() {
    let counted = objective_in(
        ObjectiveMode::Comfort,
        Road {
            count: 2,
            ..Road::new(BumpShape::Trapezoid)
        },
    );
    let run = |obj: &Arc<Objective>, cfg: ImmuneConfig| {
        let mut ia = ImmuneOptimiser::new(obj.clone(), bounds(), cfg, &[]).unwrap();
        let reason = ia.run(|_| true);
        (reason, ia)
    };
    let cfg = ImmuneConfig {
        population: 10,
        ..small(3, 100)
    };
    let patience = cfg.counted_convergence_generations;
    assert!(patience > 0, "the default stops counted fields");
    let (reason, stopped) = run(&counted, cfg);
    assert_eq!(reason, StopReason::Converged);
    assert!(stopped.generation() < 100);
    // The rule only truncates the search: the full run passes through the same generations.
    let (_, full) = run(
        &counted,
        ImmuneConfig {
            counted_convergence_generations: 0,
            ..cfg
        },
    );
    assert_eq!(full.generation(), 100);
    let n = stopped.trace().len();
    assert_eq!(stopped.trace(), &full.trace()[..n]);
    let trace = stopped.trace();
    assert_eq!(trace[n - 1].best, trace[n - 1 - patience].best);
    if n >= patience + 2 {
        assert!(trace[n - 2 - patience].best.objective > trace[n - 1].best.objective);
    }
    // An explicit convergence_generations wins; an unbounded field runs all G.
    let (_, explicit) = run(
        &counted,
        ImmuneConfig {
            convergence_generations: patience + 5,
            ..cfg
        },
    );
    assert_eq!(explicit.convergence_patience(), patience + 5);
    let unbounded = objective_in(ObjectiveMode::Comfort, Road::new(BumpShape::Trapezoid));
    let (reason, _) = run(&unbounded, small(3, 6));
    assert_eq!(reason, StopReason::Generations);
}

#[test]
fn abandoning_losing_mutants_changes_no_result() {
    let roads = [
        Road {
            count: 3,
            ..Road::new(BumpShape::HalfSine)
        },
        Road {
            count: 0,
            ..Road::new(BumpShape::Trapezoid)
        },
        // Tall enough that the comfort limits bind inside the box: feasible and infeasible
        // points, and runs abandoned on their comfort figures, not on speed alone.
        Road {
            height_m: 0.07,
            width_m: 3.0,
            spacing_m: 5.0,
            count: 2,
            ..Road::new(BumpShape::HalfSine)
        },
    ];
    for mode in [ObjectiveMode::Paper, ObjectiveMode::Comfort] {
        for road in roads.clone() {
            let obj = objective_in(mode, road);
            let run = |abandon| {
                let cfg = ImmuneConfig {
                    abandon_losing_mutants: abandon,
                    ..small(21, 12)
                };
                let mut ia = ImmuneOptimiser::new(obj.clone(), bounds(), cfg, &[]).unwrap();
                ia.run(|_| true);
                // As printed: in paper mode the trace's violation is NaN (not computed).
                format!("{:?}", (ia.trace(), ia.population(), ia.best()))
            };
            let (with, without) = (run(true), run(false));
            assert_eq!(with, without, "{mode}");
        }
    }
}

#[test]
fn skipping_unread_figures_changes_no_result() {
    let roads = [
        Road {
            count: 3,
            ..Road::new(BumpShape::HalfSine)
        },
        Road {
            count: 0,
            ..Road::new(BumpShape::Trapezoid)
        },
    ];
    for road in roads {
        let obj = objective(road);
        let run = |skip| {
            let cfg = ImmuneConfig {
                skip_unread_figures: skip,
                ..small(5, 10)
            };
            let mut ia = ImmuneOptimiser::new(obj.clone(), bounds(), cfg, &[]).unwrap();
            ia.run(|_| true);
            // What the search read of each generation: its best's point, F, affinity and
            // rms, and the mean affinity; and, apart, the figures its best carries.
            let (searched, figures): (Vec<_>, Vec<Figures>) = ia
                .trace()
                .iter()
                .map(|t| {
                    let b = t.best;
                    let read = (
                        t.generation,
                        b.point,
                        b.objective,
                        b.affinity,
                        b.metrics.rms,
                    );
                    ((read, t.mean_affinity), b.figures)
                })
                .unzip();
            let state = (searched, ia.population(), ia.evaluations());
            (state, figures, *ia.best())
        };
        let ((skipped, skipped_figures, best), (full, full_figures, full_best)) =
            (run(true), run(false));
        // The same search, bit for bit: every generation's best point, F and rms, the mean
        // affinity, the final population and the evaluation count; and the same best, every
        // figure included.
        assert_eq!(skipped, full);
        assert_eq!(best, full_best);
        // The trace keeps what each search computed; the best asked for has every figure.
        assert!(skipped_figures.iter().all(|&f| f == Figures::Paper));
        assert!(full_figures.iter().all(|&f| f == Figures::Comfort));
        assert_eq!(best.figures, Figures::Comfort);
        // What is published carries the figures of a full evaluation of its point, not the
        // defaults a skipped run leaves (zero MTVV, full tyre loads: "feasible").
        let again = obj.evaluate_many(&[best.point]).pop().unwrap().unwrap();
        assert_eq!(best, again);
        assert!(best.metrics.comfort.worst_mtvv_mps2 > 0.0);
        assert!(best.violation.is_finite());
        let scalar = obj.evaluate(&best.point).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-12);
        assert!(close(
            best.metrics.comfort.worst_mtvv_mps2,
            scalar.metrics.comfort.worst_mtvv_mps2
        ));
        assert!(close(
            best.metrics.safety.min_tyre_load_ratio_front,
            scalar.metrics.safety.min_tyre_load_ratio_front
        ));
        assert_eq!(best.feasible, scalar.feasible);
        // A candidate's run without the figures says so, and scores the same F.
        let cut = obj
            .evaluate_many_below(&[best.point], &[f64::INFINITY], Figures::Paper)
            .pop()
            .unwrap()
            .unwrap()
            .unwrap();
        assert_eq!(cut.figures, Figures::Paper);
        assert!(cut.violation.is_nan() && !cut.feasible);
        assert_eq!(
            cut.paper_objective.to_bits(),
            best.paper_objective.to_bits()
        );
        assert_eq!(cut.metrics.rms, best.metrics.rms);
    }
    // Where the objective reads the figures, asking for fewer still computes them.
    let comfort = objective_in(ObjectiveMode::Comfort, Road::new(BumpShape::Trapezoid));
    let p = [OperatingPoint::paper_reference()];
    let e = comfort
        .evaluate_many_below(&p, &[f64::INFINITY], Figures::Paper)
        .pop()
        .unwrap()
        .unwrap()
        .unwrap();
    assert_eq!(Some(e), comfort.evaluate_many(&p).pop().unwrap().ok());
}

#[test]
fn a_run_is_abandoned_only_when_it_must_lose() {
    for mode in [ObjectiveMode::Paper, ObjectiveMode::Comfort] {
        abandoned_only_when_it_must_lose(mode);
    }
}

fn abandoned_only_when_it_must_lose(mode: ObjectiveMode) {
    let obj = objective_in(
        mode,
        Road {
            count: 0,
            ..Road::new(BumpShape::Trapezoid)
        },
    );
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
    let figures = mode.search_figures();
    let low: Vec<_> = obj.evaluate_many_below(&points, &[full[0] * 0.5, full[1] * 0.5], figures);
    assert!(low.iter().all(|r| matches!(r, Ok(None))));
    let high = obj.evaluate_many_below(&points, &[full[0] * 1.000001, full[1] * 1.000001], figures);
    for (r, f) in high.into_iter().zip(&full) {
        assert_eq!(r.unwrap().unwrap().objective, *f);
    }
}

#[test]
fn a_run_is_abandoned_or_scored_the_same_alone_and_among_others() {
    // The lanes take queued runs as others end or are abandoned: whether a run is abandoned,
    // and what it scores, must not depend on which runs share its batch, nor on the threads.
    for mode in [ObjectiveMode::Paper, ObjectiveMode::Comfort] {
        for count in [0, 4] {
            let obj = objective_in(
                mode,
                Road {
                    count,
                    ..Road::new(BumpShape::Rectangular)
                },
            );
            let points = points_along(21, [2.5, 0.55], [250.0, 90.0], [2200.0, -85.0]);
            let full: Vec<f64> = obj
                .evaluate_many(&points)
                .into_iter()
                .map(|e| e.unwrap().objective)
                .collect();
            // A third abandoned (far below their own score), a third just above it, a third
            // with no cutoff.
            let thresholds: Vec<f64> = full
                .iter()
                .enumerate()
                .map(|(i, f)| match i % 3 {
                    0 => f * 0.5,
                    1 => f * 1.000001,
                    _ => f64::INFINITY,
                })
                .collect();
            let figures = mode.search_figures();
            let alone: Vec<_> = points
                .iter()
                .zip(&thresholds)
                .map(|(p, t)| {
                    obj.evaluate_many_below(&[*p], &[*t], figures)
                        .pop()
                        .unwrap()
                        .unwrap()
                })
                .collect();
            assert_eq!(alone.iter().filter(|e| e.is_none()).count(), 7, "{mode:?}");
            for threads in [1, 2] {
                let together = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| obj.evaluate_many_below(&points, &thresholds, figures));
                let together: Vec<_> = together.into_iter().map(|e| e.unwrap()).collect();
                // Compared as printed: every number to its last bit, and a figure that paper
                // mode leaves NaN (the violation) equal to itself.
                assert_eq!(
                    format!("{together:?}"),
                    format!("{alone:?}"),
                    "{mode:?} count {count} {threads} threads"
                );
            }
        }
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

#[test]
fn a_fixed_coordinate_stays_fixed_and_costs_no_evaluation() {
    let obj = objective(Road {
        count: 2,
        ..Road::new(BumpShape::Trapezoid)
    });
    // Dampers fixed (min = max): the speed alone is searched, as `tradeoff` does for passive
    // dampers.
    let fixed = Bounds {
        damping_front_ns_per_m: Range::new(1200.0, 1200.0),
        damping_rear_ns_per_m: Range::new(1200.0, 1200.0),
        ..bounds()
    };
    let cfg = ImmuneConfig {
        population: 8,
        ..small(3, 4)
    };
    let mut ia = ImmuneOptimiser::new(obj.clone(), fixed, cfg, &[]).unwrap();
    ia.run(|_| true);
    for p in ia.population() {
        assert_eq!(p.damping_front_ns_per_m, 1200.0);
        assert_eq!(p.damping_rear_ns_per_m, 1200.0);
        assert!(fixed.contains(&p));
    }
    // With every coordinate fixed no clone can differ from its parent: only the refreshed
    // antibodies are evaluated, N at the start and N − selected per generation.
    let point = Bounds {
        speed_mps: Range::new(5.0, 5.0),
        ..fixed
    };
    let mut ia = ImmuneOptimiser::new(obj, point, cfg, &[]).unwrap();
    ia.run(|_| true);
    let refresh = (cfg.population - cfg.selected()) as u64;
    assert_eq!(ia.evaluations(), cfg.population as u64 + 4 * refresh);
}
