//! Benchmark: the error and the saving of the opt-in steady-state shortcut
//! (`simulation.steady_state_tolerance`) against the exact path, on the paper's roads (each
//! shape, unbounded default field, 120 s horizon, dt 1 ms) over a grid covering the paper's
//! box: speed 1–60 km/h, dampers 100–2000 N s/m.
//!
//! Run: `cargo bench --bench steady` (environment: STEADY_TOLERANCES, comma-separated,
//! default `1e-3,1e-4,1e-5`). Prints one Markdown table row per shape and tolerance: the
//! largest relative error of F, of each rms figure and of the comfort figures, the share of
//! runs that settled, the wall and user-CPU time of the grid's batch evaluations (paper
//! figures, as a paper-mode search runs them), and the wall time of the same points evaluated
//! one by one on the scalar path (where no lane waits for a slower one).

use speed_advisor::model::{
    BumpShape, Figures, Metrics, OperatingPoint, Road, SimulationConfig, Vehicle,
};
use speed_advisor::objective::{Evaluation, Objective, ObjectiveConfig, ObjectiveMode};
use std::time::Instant;

const SPEEDS_KMH: [f64; 10] = [1.0, 1.02, 2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0];
const DAMPERS_NS_PER_M: [f64; 4] = [100.0, 500.0, 1000.0, 2000.0];

fn grid() -> Vec<OperatingPoint> {
    let mut out = Vec::new();
    for v in SPEEDS_KMH {
        for f in DAMPERS_NS_PER_M {
            for r in DAMPERS_NS_PER_M {
                out.push(OperatingPoint {
                    speed_mps: v / 3.6,
                    damping_front_ns_per_m: f,
                    damping_rear_ns_per_m: r,
                });
            }
        }
    }
    out
}

/// User CPU time of this process (s), from /proc/self/stat (clock ticks of 10 ms).
fn user_cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let ticks: f64 = after
        .split_whitespace()
        .nth(11)
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    ticks / 100.0
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs().max(1e-300)
    }
}

fn comfort(m: &Metrics) -> [f64; 3] {
    let s = m.comfort.seats();
    [
        m.comfort.worst_mtvv_mps2,
        m.comfort.worst_vdv_mps1_75,
        s[0].rms_mps2,
    ]
}

/// Wall time (s) of the grid's evaluations one by one on the scalar path (every figure).
fn scalar_wall_s(objective: &Objective, points: &[OperatingPoint]) -> f64 {
    let start = Instant::now();
    for p in points {
        objective.evaluate(p).expect("valid point");
    }
    start.elapsed().as_secs_f64()
}

/// The grid's evaluations in the paper search's mode (batch, rms figures only), timed, and
/// again with every figure.
fn run(
    objective: &Objective,
    points: &[OperatingPoint],
) -> (Vec<Evaluation>, f64, f64, Vec<Evaluation>) {
    let none = vec![f64::INFINITY; points.len()];
    let (wall0, cpu0) = (Instant::now(), user_cpu_s());
    let paper: Vec<Evaluation> = objective
        .evaluate_many_below(points, &none, Figures::Paper)
        .into_iter()
        .map(|r| r.expect("valid point").expect("no cutoff"))
        .collect();
    let (wall, cpu) = (wall0.elapsed().as_secs_f64(), user_cpu_s() - cpu0);
    let full: Vec<Evaluation> = objective
        .evaluate_many(points)
        .into_iter()
        .map(|r| r.expect("valid point"))
        .collect();
    (paper, wall, cpu, full)
}

fn main() {
    let tolerances: Vec<f64> = std::env::var("STEADY_TOLERANCES")
        .unwrap_or_else(|_| "1e-3,1e-4,1e-5".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let points = grid();
    let config = ObjectiveConfig {
        mode: ObjectiveMode::Paper,
        ..ObjectiveConfig::default()
    };
    println!(
        "{} points per shape: speeds {SPEEDS_KMH:?} km/h x dampers {DAMPERS_NS_PER_M:?} N s/m front and rear; F's reference simulated with the same setting\n",
        points.len()
    );
    println!("| shape | tolerance | max rel err F | at (km/h, Cf, Cr) | max rel err rms x_b, def f, def r, load f, load r, acc | max rel err worst MTVV, worst VDV, seat-1 rms | settled | batch wall s | batch user CPU s | batch wall / exact | scalar wall s | scalar wall / exact |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for shape in BumpShape::ALL {
        let road = Road::new(shape);
        let objective = |tol: f64| {
            let sim = SimulationConfig {
                steady_state_tolerance: tol,
                ..SimulationConfig::default()
            };
            Objective::new(Vehicle::default(), road.clone(), sim, config).expect("objective")
        };
        let (exact, exact_wall, exact_cpu, exact_full) = run(&objective(0.0), &points);
        let exact_scalar = scalar_wall_s(&objective(0.0), &points);
        println!(
            "| {shape} | 0 (exact) | - | - | - | - | - | {exact_wall:.2} | {exact_cpu:.2} | 1 | {exact_scalar:.2} | 1 |"
        );
        for &tol in &tolerances {
            let (fast, wall, cpu, fast_full) = run(&objective(tol), &points);
            let scalar = scalar_wall_s(&objective(tol), &points);
            let mut worst_f = (0.0, points[0]);
            let mut worst_rms = [0.0f64; 6];
            let mut worst_comfort = [0.0f64; 3];
            let mut settled = 0;
            for ((e, f), (ef, ff)) in exact
                .iter()
                .zip(&fast)
                .zip(exact_full.iter().zip(&fast_full))
            {
                let err = rel(f.paper_objective, e.paper_objective);
                if err > worst_f.0 {
                    worst_f = (err, e.point);
                }
                for (w, (a, b)) in worst_rms
                    .iter_mut()
                    .zip(f.metrics.rms.values().iter().zip(e.metrics.rms.values()))
                {
                    *w = w.max(rel(*a, b));
                }
                for (w, (a, b)) in worst_comfort
                    .iter_mut()
                    .zip(comfort(&ff.metrics).iter().zip(comfort(&ef.metrics)))
                {
                    *w = w.max(rel(*a, b));
                }
                settled += usize::from(f.metrics.rms != e.metrics.rms);
            }
            let p = worst_f.1;
            println!(
                "| {shape} | {tol:e} | {:.2e} | {:.2}, {}, {} | {} | {} | {settled}/{} | {wall:.2} | {cpu:.2} | {:.2} | {scalar:.2} | {:.2} |",
                worst_f.0,
                p.speed_mps * 3.6,
                p.damping_front_ns_per_m,
                p.damping_rear_ns_per_m,
                worst_rms.map(|e| format!("{e:.1e}")).join(", "),
                worst_comfort.map(|e| format!("{e:.1e}")).join(", "),
                points.len(),
                wall / exact_wall,
                scalar / exact_scalar,
            );
        }
    }
}
