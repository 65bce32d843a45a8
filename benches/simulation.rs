//! Benchmark: one 120 s unbounded-field evaluation at dt = 1 ms, per shape.
//! Run: `cargo bench --bench simulation` (prints ns per RK4 step and ms per evaluation,
//! median of the repeats, in the thread's CPU time: see `now_s`; the row on every thread in
//! wall time). Every path takes its turn within each repeat, so every ratio is to a
//! baseline measured alongside it.

use speed_advisor::model::batch::{simulate_batch_on, Kernel, LANES};
use speed_advisor::model::{
    simulate, simulate_baseline, BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle,
};
mod common;

use common::{median, now_s, repeats};

type Sim = fn(
    &Vehicle,
    &Road,
    &OperatingPoint,
    &SimulationConfig,
) -> Result<speed_advisor::model::Metrics, speed_advisor::model::SimulationError>;

fn main() {
    let repeats = repeats(9);
    let vehicle = Vehicle::default();
    let config = SimulationConfig::default();
    let point = OperatingPoint::paper_reference();
    println!(
        "| shape | path | steps | ns per RK4 step | ms per evaluation | vs baseline | vs core |"
    );
    println!("|---|---|---|---|---|---|---|");
    for shape in BumpShape::ALL {
        let road = Road::new(shape);
        // The batch path: LANES points at once; per-antibody figures.
        let points: Vec<OperatingPoint> = (0..LANES)
            .map(|l| OperatingPoint {
                damping_front_ns_per_m: 500.0 + 100.0 * l as f64,
                ..point
            })
            .collect();
        let steps = config.steps(config.horizon_s);
        // Every one-thread path: the two one-point paths, every kernel this processor has
        // with the comfort figures (as the optimiser runs them) and, for the best kernel,
        // without them. Each repeat runs every path once, in turn, so that a change in the
        // shared machine's speed falls on all alike; each row is the median of its repeats,
        // and the comfort figures' price is the median of the repeats' paired ratios.
        let best = Kernel::best();
        let one_point = |path: Sim| {
            let start = now_s();
            let m = path(&vehicle, &road, &point, &config).expect("valid run");
            let t = now_s() - start;
            assert_eq!(m.samples, steps, "a run of the whole horizon");
            std::hint::black_box(m);
            t
        };
        let batch = |kernel: Kernel, comfort: bool| {
            let start = now_s();
            let m = simulate_batch_on(kernel, comfort, &vehicle, &road, &points, &config);
            let t = (now_s() - start) / LANES as f64;
            std::hint::black_box(m);
            t
        };
        let kernels = Kernel::available();
        let best_index = kernels.iter().position(|&k| k == best).unwrap_or(0);
        // Both cores: the runs of 4 batches on the global pool, in wall time (which counts a
        // moment's wait for a core on the shared machine, so it can only read worse). They
        // take their turn in each repeat too, and the speed-up is the median of the repeats'
        // paired ratios: timed apart, after all the one-thread runs, a spell of the shared
        // machine's slowness fell on a row of its own (BENCHMARKS.md, session 16).
        let threads = rayon::current_num_threads();
        let many: Vec<OperatingPoint> = (0..4 * LANES)
            .map(|l| OperatingPoint {
                damping_front_ns_per_m: 400.0 + 40.0 * l as f64,
                ..point
            })
            .collect();
        let on_every_thread = || {
            let start = std::time::Instant::now();
            let m = simulate_batch_on(best, true, &vehicle, &road, &many, &config);
            let t = start.elapsed().as_secs_f64() / many.len() as f64;
            std::hint::black_box(m);
            t
        };
        // One untimed run first: a core that has been idle comes back slowly (measured here:
        // the first two runs on a fresh pool took 1.3-1.4x as long).
        on_every_thread();
        let (mut baseline, mut core) = (Vec::new(), Vec::new());
        let mut with: Vec<Vec<f64>> = vec![Vec::new(); kernels.len()];
        let (mut without, mut walls) = (Vec::new(), Vec::new());
        for _ in 0..repeats {
            baseline.push(one_point(simulate_baseline));
            core.push(one_point(simulate));
            for (k, &kernel) in kernels.iter().enumerate() {
                with[k].push(batch(kernel, true));
            }
            without.push(batch(best, false));
            walls.push(on_every_thread());
        }
        // The core path's time over the two-thread wall time, repeat by repeat.
        let speedups: Vec<f64> = core.iter().zip(&walls).map(|(c, w)| c / w).collect();
        // The best kernel's time with the comfort figures over its time without, repeat by
        // repeat (each pair ran one after the other).
        let ratios: Vec<f64> = with[best_index]
            .iter()
            .zip(&without)
            .map(|(a, b)| a / b)
            .collect();
        let (baseline_s, core_s) = (median(baseline), median(core));
        let row = |name: String, t: f64, vs_core: String| {
            println!(
                "| {shape} | {name} | {steps} | {:.1} | {:.2} | {:.2}x | {vs_core} |",
                t * 1e9 / steps as f64,
                t * 1e3,
                baseline_s / t,
            );
        };
        row(
            "baseline (scalar, powf, libm)".into(),
            baseline_s,
            "-".into(),
        );
        row("core".into(), core_s, "1.00x".into());
        let mut rows: Vec<(Kernel, String, f64)> = kernels
            .iter()
            .zip(with)
            .map(|(&kernel, times)| (kernel, String::new(), median(times)))
            .collect();
        rows.push((
            best,
            format!(
                ", no comfort figures (comfort costs {:.1} %, median of {repeats} paired runs)",
                (median(ratios) - 1.0) * 100.0
            ),
            median(without),
        ));
        for (kernel, extra, t) in rows {
            row(
                format!("core, {LANES} lanes, {kernel:?} (per antibody){extra}"),
                t,
                format!("{:.2}x", core_s / t),
            );
        }
        row(
            format!(
                "core, {LANES} lanes, {best:?} (per antibody), {} runs on {threads} threads, wall time (vs core: median of {repeats} paired runs)",
                many.len()
            ),
            median(walls),
            format!("{:.2}x", median(speedups)),
        );
    }
}
