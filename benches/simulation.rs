//! Benchmark: one 120 s unbounded-field evaluation at dt = 1 ms, per shape.
//! Run: `cargo bench --bench simulation` (prints ns per RK4 step and ms per evaluation,
//! median of the repeats, in the thread's CPU time: see `now_s`; the row on every thread in
//! wall time).

use speed_advisor::model::batch::{simulate_batch_on, Kernel, LANES};
use speed_advisor::model::{
    simulate, simulate_baseline, BumpShape, OperatingPoint, Road, SimulationConfig, Vehicle,
};
mod common;

use common::{median, now_s};

type Sim = fn(
    &Vehicle,
    &Road,
    &OperatingPoint,
    &SimulationConfig,
) -> Result<speed_advisor::model::Metrics, speed_advisor::model::SimulationError>;

fn main() {
    let repeats: usize = std::env::var("BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let vehicle = Vehicle::default();
    let config = SimulationConfig::default();
    let point = OperatingPoint::paper_reference();
    println!(
        "| shape | path | steps | ns per RK4 step | ms per evaluation | vs baseline | vs core |"
    );
    println!("|---|---|---|---|---|---|---|");
    for shape in BumpShape::ALL {
        let road = Road::new(shape);
        let mut baseline_s = 0.0;
        let mut core_s = 0.0;
        for (name, path) in [
            ("baseline (scalar, powf, libm)", simulate_baseline as Sim),
            ("core", simulate as Sim),
        ] {
            let mut times = Vec::new();
            let mut steps = 0;
            for _ in 0..repeats {
                let start = now_s();
                let m = path(&vehicle, &road, &point, &config).expect("valid run");
                times.push(now_s() - start);
                steps = m.samples;
                std::hint::black_box(m);
            }
            let t = median(times);
            if baseline_s == 0.0 {
                baseline_s = t;
            } else {
                core_s = t;
            }
            println!(
                "| {shape} | {name} | {steps} | {:.1} | {:.2} | {:.2}x | {} |",
                t * 1e9 / steps as f64,
                t * 1e3,
                baseline_s / t,
                if core_s == 0.0 {
                    String::from("-")
                } else {
                    format!("{:.2}x", core_s / t)
                }
            );
        }
        // The batch path: LANES points at once; per-antibody figures.
        let points: Vec<OperatingPoint> = (0..LANES)
            .map(|l| OperatingPoint {
                damping_front_ns_per_m: 500.0 + 100.0 * l as f64,
                ..point
            })
            .collect();
        let steps = config.steps(config.horizon_s);
        // Every kernel this processor has, with the comfort figures (as the optimiser runs
        // them) and, for the best kernel, without them: their price per step. The best
        // kernel's two variants run alternately, one of each per repeat, so that a change in
        // the shared machine's speed falls on both alike; the price is the median of the
        // repeats' ratios.
        let best = Kernel::best();
        let time = |kernel: Kernel, comfort: bool| {
            let start = now_s();
            let m = simulate_batch_on(kernel, comfort, &vehicle, &road, &points, &config);
            let t = (now_s() - start) / LANES as f64;
            std::hint::black_box(m);
            t
        };
        let mut rows: Vec<(Kernel, String, f64)> = Vec::new();
        for kernel in Kernel::available().into_iter().filter(|&k| k != best) {
            let times = (0..repeats).map(|_| time(kernel, true)).collect();
            rows.push((kernel, String::new(), median(times)));
        }
        let (mut with, mut without, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..repeats {
            let (a, b) = (time(best, true), time(best, false));
            with.push(a);
            without.push(b);
            ratios.push(a / b);
        }
        rows.push((best, String::new(), median(with)));
        rows.push((
            best,
            format!(
                ", no comfort figures (comfort costs {:.1} %, median of {repeats} paired runs)",
                (median(ratios) - 1.0) * 100.0
            ),
            median(without),
        ));
        // Both cores: the runs of 4 batches on the global pool, in wall time (which counts a
        // moment's wait for a core on the shared machine, so it can only read worse).
        let threads = rayon::current_num_threads();
        let many: Vec<OperatingPoint> = (0..4 * LANES)
            .map(|l| OperatingPoint {
                damping_front_ns_per_m: 400.0 + 40.0 * l as f64,
                ..point
            })
            .collect();
        // One untimed run first: a core that has been idle comes back slowly (measured here:
        // the first two runs on a fresh pool took 1.3-1.4x as long), which would otherwise
        // fall on the first shape's two-thread row only.
        std::hint::black_box(simulate_batch_on(
            best, true, &vehicle, &road, &many, &config,
        ));
        let walls = (0..repeats)
            .map(|_| {
                let start = std::time::Instant::now();
                let m = simulate_batch_on(best, true, &vehicle, &road, &many, &config);
                let t = start.elapsed().as_secs_f64() / many.len() as f64;
                std::hint::black_box(m);
                t
            })
            .collect();
        rows.push((
            best,
            format!(", {} runs on {threads} threads, wall time", many.len()),
            median(walls),
        ));
        for (kernel, extra, t) in rows {
            println!(
                "| {shape} | core, {LANES} lanes, {kernel:?} (per antibody){extra} | {steps} | {:.1} | {:.2} | {:.2}x | {:.2}x |",
                t * 1e9 / steps as f64,
                t * 1e3,
                baseline_s / t,
                core_s / t
            );
        }
    }
}
