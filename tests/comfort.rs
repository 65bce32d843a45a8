//! ISO 2631-1 comfort figures (docs/model.md "Two objectives"): the discretised Wk and We
//! against their analog formulas, MTVV, VDV, rms and crest factor of known signals against a
//! brute-force computation, and the order of the comfort objective J.

use speed_advisor::model::comfort::{
    analog_magnitude, we_sections, wk_sections, ComfortAccumulator, RideSample, SeatPositions,
    Weighting,
};
use speed_advisor::model::{
    BumpShape, Metrics, OperatingPoint, Road, SafetyMetrics, SimulationConfig, Vehicle,
};
use speed_advisor::objective::{Objective, ObjectiveConfig, ObjectiveMode, SpeedRange};
use std::f64::consts::PI;

mod common;

use common::points_along;

const DT: f64 = 1e-3;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn analog_wk_has_model_md_check_values() {
    // docs/model.md prints three decimals, truncated (|Wk(16 Hz)| = 0.76870 is printed 0.768).
    for (f, printed) in [(1.0, 0.482), (4.0, 0.967), (6.31, 1.054), (16.0, 0.768)] {
        let v = analog_magnitude(&wk_sections(), f);
        assert!(
            v >= printed - 5e-4 && v < printed + 1e-3,
            "|Wk({f} Hz)| = {v}, docs/model.md {printed}"
        );
    }
}

#[test]
fn discretised_weightings_follow_the_analog_ones() {
    let wk = Weighting::new(&wk_sections(), DT);
    let we = Weighting::new(&we_sections(), DT);
    let mut f = 0.5;
    while f <= 20.0 {
        let k = wk.response(f, DT).norm();
        let e = we.response(f, DT).norm();
        let (ka, ea) = (
            analog_magnitude(&wk_sections(), f),
            analog_magnitude(&we_sections(), f),
        );
        assert!(rel(k, ka) < 5e-3, "Wk at {f} Hz: {k} vs analog {ka}");
        assert!(rel(e, ea) < 5e-3, "We at {f} Hz: {e} vs analog {ea}");
        f *= 1.1;
    }
}

/// Feeds `a_z(t)` as the body acceleration (a seat on the CG, no pitch) for `seconds`.
fn accumulate(signal: &dyn Fn(f64) -> f64, seconds: f64) -> (ComfortAccumulator<1>, u64) {
    let mut acc = ComfortAccumulator::<1>::new(SeatPositions::new(&[0.0]).unwrap(), DT);
    let steps = (seconds / DT).round() as u64;
    for k in 1..=steps {
        acc.observe(&vertical(signal(k as f64 * DT)));
    }
    (acc, steps)
}

fn vertical(a_z: f64) -> RideSample<1> {
    RideSample {
        body_acceleration_mps2: [a_z],
        pitch_rad: [0.0],
        pitch_rate_radps: [0.0],
        pitch_acceleration_radps2: [0.0],
        tyre_load_ratio_front: [1.0],
        tyre_load_ratio_rear: [1.0],
        deflection_front_m: [0.0],
        deflection_rear_m: [0.0],
    }
}

/// A sine of `f_hz` faded in over its first 8 s, so that the 0.4 Hz band limit's start
/// transient does not dominate the worst second.
fn faded_sine(f_hz: f64, amplitude: f64) -> impl Fn(f64) -> f64 {
    move |t: f64| {
        let fade = if t < 8.0 {
            0.5 - 0.5 * (PI * t / 8.0).cos()
        } else {
            1.0
        };
        fade * amplitude * (2.0 * PI * f_hz * t).sin()
    }
}

#[test]
fn a_steady_sine_through_wk_has_the_weighted_rms() {
    for f in [1.0, 4.0, 8.0, 16.0] {
        let amplitude = 0.7;
        let signal = faded_sine(f, amplitude);
        let expected = analog_magnitude(&wk_sections(), f) * amplitude / 2f64.sqrt();
        // The weighted signal itself, in steady state (the last 10 s of 30).
        let mut acc = ComfortAccumulator::<1>::new(SeatPositions::new(&[0.0]).unwrap(), DT);
        let mut sum_sq = 0.0;
        let mut n = 0;
        for k in 1..=30_000u64 {
            let t = k as f64 * DT;
            acc.observe(&vertical(signal(t)));
            if t > 20.0 {
                sum_sq += acc.weighted_vertical_mps2(0)[0].powi(2);
                n += 1;
            }
        }
        let rms = (sum_sq / n as f64).sqrt();
        assert!(rel(rms, expected) < 5e-3, "{f} Hz: rms {rms} vs {expected}");
        // MTVV takes the worst second: the steady value.
        let seat = acc.finish(0, 30_000).0.seats()[0];
        assert!(
            rel(seat.mtvv_mps2, expected) < 0.01,
            "{f} Hz: MTVV {} vs {expected}",
            seat.mtvv_mps2
        );
    }
}

#[test]
fn crest_factor_of_a_sine_is_root_two() {
    // Faded in (no start transient above the steady peak) and long, so that the fade's share
    // of the mean square is known: ∫ fade² over the 8 s fade is 3 s, so over 300 s the mean
    // square is 295/300 of the steady sine's.
    let (acc, steps) = accumulate(&faded_sine(8.0, 1.0), 300.0);
    let crest = acc.finish(0, steps).0.seats()[0].crest_factor;
    let expected = 2f64.sqrt() * (300.0f64 / 295.0).sqrt();
    assert!(rel(crest, expected) < 5e-3, "crest {crest} vs {expected}");
}

/// An independent computation of the figures from the stored weighted series: direct form I
/// biquads from the same analog sections, then MTVV by brute force over every 1 s window.
fn brute_force(signal: &[f64]) -> (f64, f64, f64, f64) {
    let wk = Weighting::new(&wk_sections(), DT);
    let mut y: Vec<f64> = signal.to_vec();
    for s in wk.sections {
        let (mut x1, mut x2, mut y1, mut y2) = (0.0, 0.0, 0.0, 0.0);
        for v in y.iter_mut() {
            let x0 = *v;
            let y0 = s.b[0] * x0 + s.b[1] * x1 + s.b[2] * x2 - s.a[0] * y1 - s.a[1] * y2;
            (x2, x1, y2, y1) = (x1, x0, y1, y0);
            *v = y0;
        }
    }
    let n = (1.0 / DT).round() as usize;
    let mut mtvv: f64 = 0.0;
    for k in 0..y.len() {
        let from = (k + 1).saturating_sub(n);
        let sum: f64 = y[from..=k].iter().map(|v| v * v).sum();
        mtvv = mtvv.max((sum / n as f64).sqrt());
    }
    let count = y.len() as f64;
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / count).sqrt();
    let vdv = (y.iter().map(|v| v.powi(4)).sum::<f64>() * DT).powf(0.25);
    let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    (mtvv, vdv, rms, peak / rms)
}

fn check_against_brute_force(signal: &dyn Fn(f64) -> f64, seconds: f64) {
    let (acc, steps) = accumulate(signal, seconds);
    let samples: Vec<f64> = (1..=steps).map(|k| signal(k as f64 * DT)).collect();
    let (mtvv, vdv, rms, crest) = brute_force(&samples);
    let seat = acc.finish(0, steps).0.seats()[0];
    for (what, streamed, brute) in [
        ("MTVV", seat.mtvv_mps2, mtvv),
        ("VDV", seat.vdv_mps1_75, vdv),
        ("rms", seat.rms_mps2, rms),
        ("crest", seat.crest_factor, crest),
    ] {
        assert!(
            rel(streamed, brute) < 1e-9,
            "{what}: streamed {streamed} vs brute force {brute}"
        );
    }
}

#[test]
fn mtvv_of_a_one_second_burst() {
    let f = 6.31;
    let burst = move |t: f64| {
        if (2.0..3.0).contains(&t) {
            (2.0 * PI * f * t).sin()
        } else {
            0.0
        }
    };
    check_against_brute_force(&burst, 8.0);
    // The burst fills one window: MTVV is close to the burst's weighted rms.
    let (acc, steps) = accumulate(&burst, 8.0);
    let mtvv = acc.finish(0, steps).0.seats()[0].mtvv_mps2;
    let steady = analog_magnitude(&wk_sections(), f) / 2f64.sqrt();
    assert!(rel(mtvv, steady) < 0.05, "burst MTVV {mtvv} vs {steady}");
    // Half a second of it: the window also holds half a second of silence.
    let half = move |t: f64| {
        if (2.0..2.5).contains(&t) {
            (2.0 * PI * f * t).sin()
        } else {
            0.0
        }
    };
    let (acc, steps) = accumulate(&half, 8.0);
    let mtvv_half = acc.finish(0, steps).0.seats()[0].mtvv_mps2;
    assert!(
        rel(mtvv_half, steady * 0.5f64.sqrt()) < 0.06,
        "half-burst MTVV {mtvv_half}"
    );
}

#[test]
fn mtvv_of_a_step_and_samples_before_the_window() {
    // A step in acceleration at 0.3 s: the first window is mostly before the run (zeros).
    check_against_brute_force(&|t| if t >= 0.3 { 1.5 } else { 0.0 }, 5.0);
    // A longer, irregular signal exercises the running window over many passes.
    check_against_brute_force(
        &|t| (3.1 * t).sin() * (2.0 * PI * 5.0 * t).sin() + 0.3 * (2.0 * PI * 11.0 * t).cos(),
        12.5,
    );
}

#[test]
fn vdv_adds_as_the_fourth_power() {
    let f = 5.0;
    let event = move |from: f64| {
        move |t: f64| {
            if (from..from + 1.0).contains(&t) {
                (2.0 * PI * f * t).sin()
            } else {
                0.0
            }
        }
    };
    let (first, second) = (event(1.0), event(9.0));
    let vdv = |s: &dyn Fn(f64) -> f64| {
        let (acc, steps) = accumulate(s, 20.0);
        acc.finish(0, steps).0.seats()[0].vdv_mps1_75
    };
    let both = vdv(&|t| first(t) + second(t));
    let sum4 = vdv(&first).powi(4) + vdv(&second).powi(4);
    assert!(
        rel(both.powi(4), sum4) < 1e-3,
        "VDV^4 {} vs sum {sum4}",
        both.powi(4)
    );
    // Doubling the amplitude doubles VDV (a fourth-power dose, fourth root).
    let double = vdv(&|t| 2.0 * first(t));
    assert!(rel(double, 2.0 * vdv(&first)) < 1e-12);
}

#[test]
fn pitch_enters_through_we_and_the_seat_arm() {
    // A pure pitch oscillation: a seat on the CG feels only k_θ·We(θ̈); a seat 1 m ahead
    // feels the vertical part −p·θ̈ as well, so more.
    let seats = SeatPositions::new(&[0.0, 1.0]).unwrap();
    let mut acc = ComfortAccumulator::<1>::new(seats, DT);
    let f = 1.0;
    let steps = 30_000;
    for k in 1..=steps {
        let t = k as f64 * DT;
        // θ̈ is a faded sine; θ and θ̇ only enter through the small θ̇² sin θ term.
        let w = 2.0 * PI * f;
        let theta_dd = faded_sine(f, 0.01 * w * w)(t);
        acc.observe(&RideSample {
            pitch_rad: [-theta_dd / (w * w)],
            pitch_rate_radps: [0.01 * w * (w * t).cos()],
            pitch_acceleration_radps2: [theta_dd],
            ..vertical(0.0)
        });
    }
    let c = acc.finish(0, steps).0;
    let (on_cg, ahead) = (c.seats()[0], c.seats()[1]);
    let amplitude = 0.01 * (2.0 * PI * f).powi(2);
    let expected_cg = 0.4 * analog_magnitude(&we_sections(), f) * amplitude / 2f64.sqrt();
    assert!(
        rel(on_cg.mtvv_mps2, expected_cg) < 0.02,
        "{} vs {expected_cg}",
        on_cg.mtvv_mps2
    );
    assert!(ahead.mtvv_mps2 > on_cg.mtvv_mps2 * 1.5);
}

fn objective(mode: ObjectiveMode) -> Objective {
    let config = ObjectiveConfig {
        mode,
        speed_range: SpeedRange {
            low_mps: 2.0,
            high_mps: 16.0,
        },
        ..ObjectiveConfig::default()
    };
    Objective::new(
        Vehicle::default(),
        // Round-top humps: gentle at walking pace, over the limits well below v_hi.
        Road {
            height_m: 0.07,
            width_m: 3.0,
            spacing_m: 5.0,
            count: 2,
            ..Road::new(BumpShape::HalfSine)
        },
        SimulationConfig::default(),
        config,
    )
    .unwrap()
}

fn synthetic(worst_mtvv: f64, ratio: f64, deflection: f64) -> Metrics {
    let mut m = Metrics::default();
    m.comfort.worst_mtvv_mps2 = worst_mtvv;
    m.safety = SafetyMetrics {
        min_tyre_load_ratio_front: ratio,
        min_tyre_load_ratio_rear: 1.0,
        max_deflection_front_m: deflection,
        max_deflection_rear_m: 0.0,
    };
    m.rms.body_displacement_m = 1e-3;
    m
}

#[test]
fn every_feasible_point_beats_every_infeasible_one_and_faster_wins() {
    let o = objective(ObjectiveMode::Comfort);
    let at = |v: f64| OperatingPoint {
        speed_mps: v,
        damping_front_ns_per_m: 800.0,
        damping_rear_ns_per_m: 800.0,
    };
    let mut feasible = Vec::new();
    let mut infeasible = Vec::new();
    // Synthetic figures over the whole speed box, each limit broken in turn and by a hair.
    for v in [2.0, 2.01, 5.0, 9.0, 15.99, 16.0] {
        for (mtvv, ratio, defl) in [
            (0.1, 1.0, 0.0),
            (3.0, 0.1, 0.08),
            (3.0 + 1e-9, 1.0, 0.0),
            (0.1, 0.1 - 1e-9, 0.0),
            (0.1, 1.0, 0.08 + 1e-9),
            (50.0, 0.0, 0.5),
        ] {
            let e = o.evaluation(at(v), synthetic(mtvv, ratio, defl));
            assert_eq!(e.feasible, e.violation == 0.0);
            if e.feasible {
                feasible.push(e);
            } else {
                infeasible.push(e);
            }
        }
    }
    assert!(!feasible.is_empty() && !infeasible.is_empty());
    let worst_feasible = feasible
        .iter()
        .map(|e| e.objective)
        .fold(f64::MIN, f64::max);
    let best_infeasible = infeasible
        .iter()
        .map(|e| e.objective)
        .fold(f64::MAX, f64::min);
    assert!(
        worst_feasible < best_infeasible,
        "{worst_feasible} vs {best_infeasible}"
    );
    // Of two feasible points the faster wins, even against much better comfort.
    let slow = o.evaluation(at(8.0), synthetic(0.01, 1.0, 0.0));
    let fast = o.evaluation(at(8.1), synthetic(2.99, 0.11, 0.079));
    assert!(fast.objective < slow.objective);
    // Equally fast: the more comfortable wins.
    let calm = o.evaluation(at(8.0), synthetic(1.0, 1.0, 0.0));
    let rough = o.evaluation(at(8.0), synthetic(2.0, 1.0, 0.0));
    assert!(calm.objective < rough.objective);
    // Among infeasible points, the less violating wins.
    let bad = o.evaluation(at(8.0), synthetic(6.0, 1.0, 0.0));
    let worse = o.evaluation(at(8.0), synthetic(9.0, 1.0, 0.0));
    assert!(bad.objective < worse.objective);
    // The same on simulated points of a real road.
    let points = points_along(12, [2.0, 1.2], [300.0, 140.0], [1800.0, -120.0]);
    let evaluated: Vec<_> = o
        .evaluate_many(&points)
        .into_iter()
        .map(|e| e.unwrap())
        .collect();
    let (f, i): (Vec<&speed_advisor::objective::Evaluation>, Vec<_>) =
        evaluated.iter().partition(|e| e.feasible);
    assert!(
        !f.is_empty() && !i.is_empty(),
        "the test road must give both kinds"
    );
    for a in &f {
        for b in &i {
            assert!(a.objective < b.objective);
        }
        for b in &f {
            if a.point.speed_mps > b.point.speed_mps {
                assert!(a.objective < b.objective);
            }
        }
    }
}

#[test]
fn paper_mode_is_eq_19_unchanged() {
    let paper = objective(ObjectiveMode::Paper);
    let comfort = objective(ObjectiveMode::Comfort);
    let p = OperatingPoint {
        speed_mps: 7.0,
        damping_front_ns_per_m: 900.0,
        damping_rear_ns_per_m: 600.0,
    };
    let e = paper.evaluate(&p).unwrap();
    let w = paper.config.weights;
    let r = paper.reference.rms.objective_terms();
    let v = e.metrics.rms.objective_terms();
    let f: f64 = (0..5).map(|i| w[i] * v[i] / r[i]).sum();
    assert!(rel(e.objective, f) < 1e-15);
    assert_eq!(e.objective, e.paper_objective);
    assert!((e.affinity - 1.0 / f).abs() < 1e-15);
    // The reference point scores 1; comfort mode reports the same F beside its J.
    let reference = paper.evaluate(&paper.config.reference).unwrap();
    assert!((reference.objective - 1.0).abs() < 1e-12);
    let c = comfort.evaluate(&p).unwrap();
    assert_eq!(c.paper_objective, e.paper_objective);
    assert_ne!(c.objective, e.objective);
}
