//! Benchmark: how good the immune algorithm's answer is, against plain random search with
//! the same number of evaluations and against the optimum of an exhaustive grid.
//!
//! Run: `cargo bench --bench quality` (environment: QUALITY_SEEDS, default 3;
//! QUALITY_GENERATIONS, default 60; QUALITY_GRID, points per axis, default 21 for speed and
//! 13 for each damping). Prints one Markdown table per bounds setting.

use speed_advisor::model::{BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle};
use speed_advisor::objective::{Objective, ObjectiveConfig};
use speed_advisor::optimiser::search::random_points;
use speed_advisor::optimiser::{Bounds, ImmuneConfig, ImmuneOptimiser, Range};
use std::sync::Arc;

mod common;

use common::median;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// Grid with `nv` speeds and `nc` values per damping, bounds included.
fn grid(bounds: &Bounds, nv: usize, nc: usize) -> Vec<OperatingPoint> {
    let axis = |r: Range, n: usize| -> Vec<f64> {
        (0..n)
            .map(|k| r.min + r.width() * k as f64 / (n - 1) as f64)
            .collect()
    };
    let mut out = Vec::new();
    for v in axis(bounds.speed_mps, nv) {
        for f in axis(bounds.damping_front_ns_per_m, nc) {
            for r in axis(bounds.damping_rear_ns_per_m, nc) {
                out.push(OperatingPoint {
                    speed_mps: v,
                    damping_front_ns_per_m: f,
                    damping_rear_ns_per_m: r,
                });
            }
        }
    }
    out
}

/// Best F among evaluations, and the first evaluation count at which the running best came
/// within 1 % of `target`.
fn running_best(objectives: &[f64], target: f64) -> (f64, Option<usize>) {
    let mut best = f64::INFINITY;
    let mut hit = None;
    for (i, &f) in objectives.iter().enumerate() {
        best = best.min(f);
        if hit.is_none() && best <= target * 1.01 {
            hit = Some(i + 1);
        }
    }
    (best, hit)
}

fn fmt_hit(hits: &[Option<usize>]) -> String {
    let found: Vec<f64> = hits.iter().flatten().map(|&h| h as f64).collect();
    if found.is_empty() {
        format!("never (0/{})", hits.len())
    } else {
        format!(
            "{:.0} ({}/{})",
            median(found.clone()),
            found.len(),
            hits.len()
        )
    }
}

fn main() {
    let seeds = env("QUALITY_SEEDS", 3) as u64;
    let generations = env("QUALITY_GENERATIONS", 60);
    let nv = env("QUALITY_GRID", 21);
    let nc = (nv * 13).div_ceil(21).max(2);
    let sim = SimulationConfig {
        horizon_s: 20.0,
        ..SimulationConfig::default()
    };
    let settings = [
        ("paper bounds: 1-60 km/h, 100-2000 N s/m", Bounds::paper()),
        (
            "speed floor 10 km/h: 10-60 km/h, 100-2000 N s/m",
            Bounds {
                speed_mps: Range::new(10.0 / 3.6, 60.0 / 3.6),
                ..Bounds::paper()
            },
        ),
    ];
    for (title, bounds) in settings {
        println!("\n### {title}\n");
        println!("IA: N 30, G {generations}, {seeds} seeds; random search: as many evaluations, same seeds; grid: {nv}x{nc}x{nc}. Unbounded fields over a 20 s horizon.\n");
        println!("| road | grid F (evals) | grid optimum | IA F median (worst) | random F median (worst) | IA evals to 1 % of grid | random evals to 1 % of grid |");
        println!("|---|---|---|---|---|---|---|");
        for shape in BumpShape::ALL {
            for count in [6, 0] {
                let road = Road {
                    count,
                    ..Road::new(shape)
                };
                let objective = Arc::new(
                    Objective::new(Vehicle::default(), road, sim, ObjectiveConfig::default())
                        .expect("valid road"),
                );
                let points = grid(&bounds, nv, nc);
                let grid_best = objective
                    .evaluate_many(&points)
                    .into_iter()
                    .flatten()
                    .min_by(|a, b| a.objective.total_cmp(&b.objective))
                    .expect("a valid grid point");
                let (mut ia_f, mut rs_f, mut ia_hit, mut rs_hit) = (vec![], vec![], vec![], vec![]);
                for seed in 1..=seeds {
                    let config = ImmuneConfig {
                        generations,
                        seed,
                        ..ImmuneConfig::default()
                    };
                    let mut ia = ImmuneOptimiser::new(objective.clone(), bounds, config, &[])
                        .expect("valid settings");
                    ia.run(|_| true);
                    let f = ia.best().objective;
                    let hit = ia
                        .trace()
                        .iter()
                        .find(|t| t.best.objective <= grid_best.objective * 1.01)
                        .map(|t| t.evaluations as usize);
                    ia_f.push(f);
                    ia_hit.push(hit);
                    let random = random_points(&bounds, ia.evaluations() as usize, seed);
                    let fs: Vec<f64> = objective
                        .evaluate_many(&random)
                        .into_iter()
                        .map(|e| e.map_or(f64::INFINITY, |e| e.objective))
                        .collect();
                    let (best, hit) = running_best(&fs, grid_best.objective);
                    rs_f.push(best);
                    rs_hit.push(hit);
                }
                let worst = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
                let p = grid_best.point;
                println!(
                    "| {shape} {} | {:.4} ({}) | {:.1} km/h, {:.0}/{:.0} | {:.4} ({:.4}) | {:.4} ({:.4}) | {} | {} |",
                    if count == 0 { "unbounded".to_string() } else { format!("x{count}") },
                    grid_best.objective,
                    points.len(),
                    p.speed_mps * 3.6,
                    p.damping_front_ns_per_m,
                    p.damping_rear_ns_per_m,
                    median(ia_f.clone()),
                    worst(&ia_f),
                    median(rs_f.clone()),
                    worst(&rs_f),
                    fmt_hit(&ia_hit),
                    fmt_hit(&rs_hit),
                );
            }
        }
    }
}
