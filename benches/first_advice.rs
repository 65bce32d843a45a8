//! Benchmark: the node's first advice in process, without DDS, on the fields that
//! `bench/dds_latency.py` sends (six-bump trapezoid fields, 0.5 m wide and apart, heights
//! 1.2-1.8 cm), with the node's default settings (`params/default.yaml`) and both cores; each
//! job timed by the wall clock (its work is on several threads), its phases too.
//!
//! - *Cold* (no earlier solution cached): the start job. The field's objective is built (its
//!   reference run), then the optimiser (its initial population's runs, in the batch lanes on
//!   every thread), then the best's limit probe ([`ImmuneOptimiser::update_best_limited_by`]).
//! - *Warm*: the preview job, the nearest earlier solution (here the best of a 1.5 cm field)
//!   alone on the new field: [`Objective::new_evaluating`], its three runs side by side,
//!   alternated within each repeat with the same three runs one after another
//!   ([`Objective::new`], [`Objective::evaluate`], [`Objective::limited_by`]); both must give
//!   the same results, bit for bit (checked on every run).
//!
//! Run: `BENCH_REPEATS=21 cargo bench -q --locked --bench first_advice`

use speed_advisor::advisor::validation::validate;
use speed_advisor::advisor::{objective_for, AdvisorSettings};
use speed_advisor::msgs::SpeedBump;
use speed_advisor::objective::Objective;
use speed_advisor::optimiser::ImmuneOptimiser;
use speed_advisor::params::Config;
use std::time::Instant;

mod common;

use common::{median, repeats};

/// The bench's fields: those of `bench/dds_latency.py`.
fn field(i: u32) -> SpeedBump {
    SpeedBump {
        id: i,
        shape: SpeedBump::SHAPE_TRAPEZOID,
        height: 0.012 + 0.006 * f64::from(i % 7) / 6.0,
        width: 0.5,
        spacing: 0.5,
        count: 6,
        distance: 60.0,
        ego_speed: 12.0,
        confidence: 0.9,
        ..SpeedBump::default()
    }
}

/// The value at quantile `q` of `v` (nearest rank).
fn quantile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Median, 90th percentile and maximum of `v`, in ms, as table cells.
fn cells(v: &[f64]) -> String {
    let ms = |q: f64| quantile(v.to_vec(), q) * 1e3;
    format!(
        "{:.2} | {:.2} | {:.2}",
        median(v.to_vec()) * 1e3,
        ms(0.9),
        ms(1.0)
    )
}

fn main() {
    let repeats = repeats(11);
    let config = Config::default();
    let s = AdvisorSettings::new(&config, config.bounds, config.optimiser)
        .expect("the default settings are valid");
    let road_of = |bump: &SpeedBump| validate(bump, &s.node).expect("the bench's fields are valid");
    let roads: Vec<_> = (0..7).map(|i| road_of(&field(i))).collect();
    // The cache's solution, as the DDS bench primes it: a 1.5 cm field solved.
    let solved = {
        let primer = SpeedBump {
            height: 0.015,
            ..field(1000)
        };
        let objective = objective_for(road_of(&primer), &s).expect("a valid objective");
        let mut search =
            ImmuneOptimiser::new(objective, s.bounds, s.immune, &[]).expect("valid settings");
        search.run(|_| true);
        s.bounds.clamp(&search.best().point)
    };

    let mut cold = [(); 4].map(|_| Vec::new());
    let mut warm = [(); 2].map(|_| Vec::new());
    for repeat in 0..repeats.max(1) {
        for (i, road) in roads.iter().enumerate() {
            let t0 = Instant::now();
            let objective = objective_for(road.clone(), &s).expect("a valid objective");
            let t1 = Instant::now();
            let mut search =
                ImmuneOptimiser::new(objective, s.bounds, s.immune, &[]).expect("valid settings");
            let t2 = Instant::now();
            search.update_best_limited_by();
            let t3 = Instant::now();
            for (v, d) in cold.iter_mut().zip([t3 - t0, t1 - t0, t2 - t1, t3 - t2]) {
                v.push(d.as_secs_f64());
            }

            let side_by_side = |out: &mut Vec<f64>| {
                let t0 = Instant::now();
                let r = Objective::new_evaluating(
                    s.vehicle.clone(),
                    road.clone(),
                    s.simulation,
                    s.objective,
                    &solved,
                )
                .expect("a valid objective and point");
                out.push(t0.elapsed().as_secs_f64());
                format!("{:?} {:?} {:?}", r.0.reference, r.1, r.2)
            };
            let one_by_one = |out: &mut Vec<f64>| {
                let t0 = Instant::now();
                let objective =
                    Objective::new(s.vehicle.clone(), road.clone(), s.simulation, s.objective)
                        .expect("a valid objective");
                let evaluation = objective.evaluate(&solved).expect("a valid point");
                let limit = objective.limited_by(&evaluation);
                out.push(t0.elapsed().as_secs_f64());
                format!("{:?} {:?} {:?}", objective.reference, evaluation, limit)
            };
            // Alternate which goes first, so that neither always follows the other.
            let [a, b] = &mut warm;
            let (x, y) = if (repeat + i) % 2 == 0 {
                let x = side_by_side(a);
                (x, one_by_one(b))
            } else {
                let y = one_by_one(b);
                (side_by_side(a), y)
            };
            assert_eq!(
                x, y,
                "field {i}: the preview must not depend on how it runs"
            );
        }
    }
    println!(
        "first advice in process: {} jobs of each kind ({repeats} repeats of 7 fields), {} threads",
        cold[0].len(),
        rayon::current_num_threads()
    );
    println!();
    println!("| job | p50 (ms) | p90 (ms) | max (ms) |");
    println!("|---|---|---|---|");
    let names = [
        "cold start: all",
        "cold start: the reference run",
        "cold start: the population's runs",
        "cold start: the limit probe",
        "warm preview: three runs side by side (the node's)",
        "warm preview: the same runs one after another",
    ];
    for (name, v) in names.iter().zip(cold.iter().chain(&warm)) {
        println!("| {name} | {} |", cells(v));
    }
}
