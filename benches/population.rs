//! Benchmark: one population of operating points evaluated by each path of the simulation
//! core, on one and on two threads; prints one JSON object (timings and every point's rms
//! metrics) for `bench/side_by_side.py`, which runs the Python peer on the same points.
//!
//! Run: `cargo bench --bench population -- [--population N] [--horizon S] [--count N]
//!       [--shape NAME] [--seed N] [--repeats N] [--skip-baseline]`

use serde_json::json;
use speed_advisor::model::{
    simulate, simulate_baseline, simulate_batch, BumpShape, Metrics, OperatingPoint, Road,
    SimulationConfig, Vehicle,
};
use speed_advisor::optimiser::search::random_points;
use speed_advisor::optimiser::Bounds;
use std::time::Instant;

mod common;

use common::median;

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        out = Some(f());
        times.push(start.elapsed().as_secs_f64());
    }
    (median(times), out.expect("at least one repeat"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let population: usize = arg(&args, "--population", 30);
    let horizon: f64 = arg(&args, "--horizon", 120.0);
    let count: u32 = arg(&args, "--count", 0);
    let shape: BumpShape = arg(&args, "--shape", BumpShape::Trapezoid);
    let seed: u64 = arg(&args, "--seed", 1);
    let repeats: usize = arg(&args, "--repeats", 3);
    let skip_baseline = args.iter().any(|a| a == "--skip-baseline");

    let vehicle = Vehicle::default();
    let road = Road {
        count,
        ..Road::new(shape)
    };
    let config = SimulationConfig {
        horizon_s: horizon,
        ..SimulationConfig::default()
    };
    let points: Vec<OperatingPoint> = random_points(&Bounds::paper(), population, seed);
    let steps: u64 = points
        .iter()
        .map(|p| config.steps(config.window_s(&road, p.speed_mps, vehicle.wheelbase_m)))
        .sum();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");

    type Path = fn(
        &Vehicle,
        &Road,
        &OperatingPoint,
        &SimulationConfig,
    ) -> Result<Metrics, speed_advisor::model::SimulationError>;
    let (vehicle, road, points) = (&vehicle, &road, &points);
    let run_scalar = |f: Path| {
        move || -> Vec<Metrics> {
            points
                .iter()
                .map(|p| f(vehicle, road, p, &config))
                .collect::<Result<Vec<Metrics>, _>>()
                .expect("valid points")
        }
    };
    // The whole population at once, as the optimiser hands over a generation: the batch
    // path spreads it over the pool's threads, each keeping its lanes busy.
    let batch = |points: &[OperatingPoint]| -> Vec<Metrics> {
        simulate_batch(vehicle, road, points, &config)
            .into_iter()
            .collect::<Result<Vec<Metrics>, _>>()
            .expect("valid points")
    };
    let baseline_s = if skip_baseline {
        None
    } else {
        Some(
            one.install(|| time(repeats, run_scalar(simulate_baseline)))
                .0,
        )
    };
    let (scalar_s, _) = one.install(|| time(repeats, run_scalar(simulate)));
    let (batch1_s, metrics) = one.install(|| time(repeats, || batch(points)));
    let (batch2_s, metrics2) = two.install(|| time(repeats, || batch(points)));
    assert_eq!(metrics, metrics2, "thread count changed a result");

    let ns = |s: f64| s * 1e9 / steps as f64;
    let out = json!({
        "shape": shape.name(), "count": count, "horizon_s": horizon, "population": population, "seed": seed,
        "steps_total": steps,
        "points": points.iter().map(|p| [p.speed_mps, p.damping_front_ns_per_m, p.damping_rear_ns_per_m]).collect::<Vec<_>>(),
        "rms": metrics.iter().map(|m| m.rms).collect::<Vec<_>>(),
        "wall_s": { "baseline_1thread": baseline_s, "core_scalar_1thread": scalar_s, "core_batch_1thread": batch1_s, "core_batch_2threads": batch2_s },
        "ns_per_step_per_antibody": {
            "baseline_1thread": baseline_s.map(ns), "core_scalar_1thread": ns(scalar_s),
            "core_batch_1thread": ns(batch1_s), "core_batch_2threads": ns(batch2_s)
        },
        "speedup_batch_vs_baseline_1thread": baseline_s.map(|b| b / batch1_s),
        "two_thread_scaling": batch1_s / batch2_s,
    });
    println!("{out}");
}
