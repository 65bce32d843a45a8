//! The advisor without DDS: validation reasons, bounds and speed-limit invariants, statuses,
//! warm starts, fallbacks, expiry. Time is simulated: every call takes it as an argument.

use speed_advisor::advisor::{
    required_deceleration_mps2, validate, Advisor, AdvisorSettings, CacheEntry, WarmStartCache,
};
use speed_advisor::model::{BumpShape, OperatingPoint, Road};
use speed_advisor::msgs::{SpeedAdvisory, SpeedBump, Time};
use speed_advisor::optimiser::{Bounds, ImmuneConfig};
use speed_advisor::params::Config;

fn config() -> Config {
    let mut c = Config::default();
    // A coarse step keeps the tests fast; the advisor's logic does not depend on it.
    c.simulation.dt_s = 0.005;
    c.node.road_speed_limit_mps = 6.0;
    c.node.provisional_period_s = 0.0;
    c
}

fn settings(c: &Config) -> AdvisorSettings {
    let immune = ImmuneConfig {
        population: 6,
        generations: 3,
        clones: 3,
        ..ImmuneConfig::default()
    };
    AdvisorSettings::new(c, Bounds::paper(), immune).unwrap()
}

fn bump(id: u32) -> SpeedBump {
    SpeedBump {
        id,
        shape: SpeedBump::SHAPE_TRAPEZOID,
        height: 0.015,
        width: 0.5,
        spacing: 0.5,
        count: 2,
        distance: 30.0,
        ego_speed: 10.0,
        confidence: 0.9,
        ..SpeedBump::default()
    }
}

/// Runs every job available, the clock advancing `step_s` per job; returns the advisories.
fn drain(advisor: &mut Advisor, now_s: &mut f64, step_s: f64) -> Vec<SpeedAdvisory> {
    let mut out = Vec::new();
    for _ in 0..1000 {
        let Some(job) = advisor.next_job(*now_s) else {
            break;
        };
        let result = job.run();
        *now_s += step_s;
        out.extend(advisor.complete(result, *now_s, step_s));
    }
    out
}

fn check_invariants(a: &SpeedAdvisory, s: &AdvisorSettings) {
    let b = &s.bounds;
    assert!(
        a.speed >= b.speed_mps.min && a.speed <= s.node.road_speed_limit_mps.min(b.speed_mps.max),
        "{a:?}"
    );
    assert!(
        (b.damping_front_ns_per_m.min..=b.damping_front_ns_per_m.max).contains(&a.damping_front),
        "{a:?}"
    );
    assert!(
        (b.damping_rear_ns_per_m.min..=b.damping_rear_ns_per_m.max).contains(&a.damping_rear),
        "{a:?}"
    );
    for x in [
        a.speed,
        a.damping_front,
        a.damping_rear,
        a.objective,
        a.improvement,
        a.required_deceleration,
        a.distance_to_bump,
        a.compute_time,
    ] {
        assert!(!x.is_nan(), "{a:?}");
    }
    let expected = required_deceleration_mps2(10.0, a.speed, a.distance_to_bump);
    assert!((a.required_deceleration - expected).abs() < 1e-9, "{a:?}");
}

#[test]
fn invalid_detections_are_rejected_naming_the_field() {
    let c = config();
    let cases: Vec<(&str, SpeedBump)> = vec![
        (
            "height",
            SpeedBump {
                height: f64::NAN,
                ..bump(1)
            },
        ),
        (
            "height",
            SpeedBump {
                height: 0.0,
                ..bump(1)
            },
        ),
        (
            "height",
            SpeedBump {
                height: 1.5,
                ..bump(1)
            },
        ),
        (
            "width",
            SpeedBump {
                width: -0.5,
                ..bump(1)
            },
        ),
        (
            "width",
            SpeedBump {
                width: f64::INFINITY,
                ..bump(1)
            },
        ),
        (
            "spacing",
            SpeedBump {
                spacing: -1.0,
                ..bump(1)
            },
        ),
        (
            "ramp",
            SpeedBump {
                ramp: 0.4,
                ..bump(1)
            },
        ),
        (
            "shape",
            SpeedBump {
                shape: 9,
                ..bump(1)
            },
        ),
        (
            "count",
            SpeedBump {
                count: 1_000_000,
                ..bump(1)
            },
        ),
        (
            "distance",
            SpeedBump {
                distance: -3.0,
                ..bump(1)
            },
        ),
        (
            "distance",
            SpeedBump {
                distance: f64::NAN,
                ..bump(1)
            },
        ),
        (
            "ego_speed",
            SpeedBump {
                ego_speed: -1.0,
                ..bump(1)
            },
        ),
        (
            "confidence",
            SpeedBump {
                confidence: 2.0,
                ..bump(1)
            },
        ),
    ];
    let mut advisor = Advisor::new(settings(&c));
    for (field, b) in cases {
        let e = validate(&b, &c.node).expect_err(field);
        assert_eq!(e.field, field, "{e}");
        let a = advisor
            .on_detection(&b, 0.0, Time::default())
            .expect("a REJECTED advisory");
        assert_eq!(a.status, SpeedAdvisory::STATUS_REJECTED);
        assert!(a.reason.contains(field), "{}", a.reason);
        assert_eq!((a.speed, a.bump_id), (0.0, 1));
    }
    assert_eq!(advisor.tracks(), 0, "rejected detections leave no state");
    assert_eq!(advisor.stats().rejected, 13);
    let road = validate(&bump(1), &c.node).unwrap();
    assert_eq!(
        (road.shape, road.count, road.unevenness_amplitude_m),
        (BumpShape::Trapezoid, 2, 0.001)
    );
}

#[test]
fn provisional_then_optimal_within_bounds_and_limit() {
    let c = config();
    let s = settings(&c);
    let mut advisor = Advisor::new(s.clone());
    assert!(advisor
        .on_detection(&bump(7), 0.0, Time::default())
        .is_none());
    let mut now = 0.0;
    let out = drain(&mut advisor, &mut now, 0.01);
    assert!(out.len() >= 2, "{out:?}");
    assert_eq!(out[0].status, SpeedAdvisory::STATUS_PROVISIONAL);
    assert!(!out[0].warm_started);
    let last = out.last().unwrap();
    assert_eq!(last.status, SpeedAdvisory::STATUS_OPTIMAL, "{last:?}");
    assert_eq!(last.generations, 3);
    assert!(last.reason.is_empty());
    for a in &out {
        assert_eq!(a.bump_id, 7);
        check_invariants(a, &s);
    }
    // Solved: nothing more to do until the estimate moves.
    assert!(!advisor.has_work());
    assert_eq!(advisor.cache().len(), 1);
    assert!(advisor
        .on_detection(&bump(7), now, Time::default())
        .is_none());
    assert!(!advisor.has_work(), "the same estimate again needs no work");
    assert!(advisor
        .on_detection(
            &SpeedBump {
                height: 0.02,
                ..bump(7)
            },
            now,
            Time::default()
        )
        .is_none());
    let again = drain(&mut advisor, &mut now, 0.01);
    assert!(!again.is_empty(), "a moved estimate is optimised again");
    assert!(again.iter().all(|a| a.bump_id == 7));
}

#[test]
fn speed_limit_below_the_optimum_caps_the_advice() {
    let mut c = config();
    c.node.road_speed_limit_mps = 0.5;
    let s = settings(&c);
    assert_eq!(s.bounds.speed_mps.max, 0.5);
    let mut advisor = Advisor::new(s.clone());
    advisor.on_detection(&bump(1), 0.0, Time::default());
    let mut now = 0.0;
    for a in drain(&mut advisor, &mut now, 0.01) {
        assert!(a.speed <= 0.5, "{a:?}");
        check_invariants(&a, &s);
    }
    c.node.road_speed_limit_mps = 0.1;
    assert!(
        AdvisorSettings::new(&c, Bounds::paper(), ImmuneConfig::default()).is_err(),
        "a limit below the speed bound is refused"
    );
}

#[test]
fn similar_bump_is_warm_started_from_the_nearest_solution() {
    let c = config();
    let mut advisor = Advisor::new(settings(&c));
    let mut now = 0.0;
    advisor.on_detection(&bump(1), now, Time::default());
    let first = drain(&mut advisor, &mut now, 0.01);
    let solved = first.last().unwrap().clone();
    advisor.on_detection(
        &SpeedBump {
            height: 0.016,
            ..bump(2)
        },
        now,
        Time::default(),
    );
    let second = drain(&mut advisor, &mut now, 0.01);
    assert!(second[0].warm_started, "{:?}", second[0]);
    assert_eq!(advisor.stats().warm_starts, 1);
    // The seeded population holds the earlier optimum, so the first advice is no worse than
    // that point evaluated on the new (nearly equal) road would be: in particular it exists
    // at once, from the first (initial-population) job.
    assert_eq!(
        (second[0].generations, second[0].evaluations),
        (0, 1),
        "the preview: one evaluation"
    );
    assert!(second.len() >= 2 && second.last().unwrap().status == SpeedAdvisory::STATUS_OPTIMAL);
    assert!(
        second[0].objective <= solved.objective * 1.2,
        "{:?} vs {:?}",
        second[0],
        solved
    );
    // A field still being refined already seeds the next one: its cache entry is refreshed
    // by every result.
    advisor.on_detection(
        &SpeedBump {
            height: 0.03,
            ..bump(8)
        },
        now,
        Time::default(),
    );
    for _ in 0..2 {
        // The preview, then the start (initial population).
        let r = advisor.next_job(now).unwrap().run();
        advisor.complete(r, now, 0.01);
    }
    assert_eq!(
        advisor.cache().len(),
        3,
        "bumps 1, 2 and 8 (not finished) each have an entry"
    );
    // Another shape has no solution to start from.
    advisor.on_detection(
        &SpeedBump {
            shape: SpeedBump::SHAPE_HALF_SINE,
            ..bump(3)
        },
        now,
        Time::default(),
    );
    let third = drain(&mut advisor, &mut now, 0.01);
    assert!(!third[0].warm_started);
}

#[test]
fn cache_orders_seeds_by_nearness_and_is_bounded() {
    let p = |v: f64| OperatingPoint {
        speed_mps: v,
        damping_front_ns_per_m: 1000.0,
        damping_rear_ns_per_m: 1000.0,
    };
    let road = |h: f64| Road {
        height_m: h,
        count: 6,
        ..Road::new(BumpShape::Trapezoid)
    };
    let mut cache = WarmStartCache::new(2);
    cache.insert(CacheEntry {
        road: road(0.05),
        points: vec![p(1.0)],
    });
    cache.insert(CacheEntry {
        road: road(0.015),
        points: vec![p(2.0), p(2.5)],
    });
    assert_eq!(cache.seeds(&road(0.016), 2), vec![p(2.0), p(2.5)]);
    assert_eq!(cache.seeds(&road(0.04), 1), vec![p(1.0)]);
    assert!(cache
        .seeds(&Road::new(BumpShape::Rectangular), 5)
        .is_empty());
    assert_eq!(cache.lowest_optimum(BumpShape::Trapezoid), Some(p(1.0)));
    cache.insert(CacheEntry {
        road: road(0.1),
        points: vec![p(3.0)],
    });
    assert_eq!(cache.len(), 2, "the oldest entry goes");
    assert_eq!(cache.lowest_optimum(BumpShape::Trapezoid), Some(p(2.0)));
}

#[test]
fn fallback_when_the_first_budget_passes_then_optimised_advice() {
    let c = config();
    let s = settings(&c);
    let budget = c.node.first_advice_budget_s;
    let mut advisor = Advisor::new(s.clone());
    advisor.on_detection(&bump(5), 0.0, Time::default());
    assert!(advisor.overdue(budget * 0.5).is_empty());
    assert_eq!(advisor.next_deadline_s(), Some(budget));
    let fallback = advisor.overdue(budget + 0.01);
    assert_eq!(fallback.len(), 1);
    let f = &fallback[0];
    assert_eq!(f.status, SpeedAdvisory::STATUS_FALLBACK);
    assert!(
        f.reason.contains("node.first_advice_budget_s"),
        "{}",
        f.reason
    );
    assert!(
        (f.speed - c.node.fallback_speed_mps).abs() < 1e-12,
        "no earlier optimum: the fallback parameter"
    );
    check_invariants(f, &s);
    assert!(
        advisor.overdue(budget + 1.0).is_empty(),
        "one fallback per bump"
    );
    let mut now = budget + 0.02;
    let out = drain(&mut advisor, &mut now, 0.01);
    assert_eq!(
        out[0].status,
        SpeedAdvisory::STATUS_PROVISIONAL,
        "optimised advice follows the fallback"
    );
    assert_eq!(advisor.stats().deadline_misses, 1);
}

#[test]
fn required_deceleration_formula() {
    assert_eq!(
        required_deceleration_mps2(10.0, 4.0, 21.0),
        (100.0 - 16.0) / 42.0
    );
    assert_eq!(required_deceleration_mps2(3.0, 4.0, 10.0), 0.0);
    assert_eq!(required_deceleration_mps2(5.0, 4.0, 0.0), f64::INFINITY);
}

#[test]
fn state_expires_and_is_bounded() {
    let mut c = config();
    c.node.max_tracks = 3;
    c.node.track_expiry_s = 10.0;
    let mut advisor = Advisor::new(settings(&c));
    for id in 0..10 {
        advisor.on_detection(&bump(id), f64::from(id), Time::default());
        assert!(advisor.tracks() <= 3);
    }
    advisor.expire(15.0);
    assert_eq!(advisor.tracks(), 3, "seen at 7, 8, 9: within 10 s");
    advisor.expire(18.5);
    assert_eq!(advisor.tracks(), 1);
    advisor.expire(100.0);
    assert_eq!(advisor.tracks(), 0);
}

#[test]
fn first_advice_lane_takes_only_new_bumps() {
    use speed_advisor::advisor::Lane;
    let c = config();
    let mut advisor = Advisor::new(settings(&c));
    advisor.on_detection(&bump(1), 0.0, Time::default());
    let start = advisor
        .next_job_in(0.0, Lane::FirstAdvice)
        .expect("a new bump's start");
    advisor.complete(start.run(), 0.01, 0.01);
    assert!(advisor.has_work(), "refinement is due");
    assert!(
        advisor.next_job_in(0.01, Lane::FirstAdvice).is_none(),
        "refinement is not first advice"
    );
    let step = advisor
        .next_job_in(0.01, Lane::Any)
        .expect("the refinement step");
    // While bump 1's generation runs, a new bump gets its first advice on the other lane.
    advisor.on_detection(&bump(2), 0.02, Time::default());
    let other = advisor
        .next_job_in(0.02, Lane::FirstAdvice)
        .expect("bump 2's first advice");
    assert_eq!(other.id(), 2);
    assert!(!advisor.complete(other.run(), 0.03, 0.01).is_empty());
    assert!(!advisor.complete(step.run(), 0.04, 0.01).is_empty() || advisor.has_work());
    // Bump 2 was warm (bump 1's solution was cached): that was its preview, the first advice.
    // Its population's start, with that advice out, is refinement.
    assert_eq!(advisor.phase_of(2), Some("previewed"));
    assert!(
        advisor.next_job_in(0.04, Lane::FirstAdvice).is_none(),
        "a previewed bump's start is refinement"
    );
    let start = advisor
        .next_job_in(0.04, Lane::Any)
        .expect("bump 2's start");
    assert_eq!(start.id(), 2);
    assert_eq!(advisor.phase_of(2), Some("starting"));
}

#[test]
fn only_a_change_that_moves_results_restarts_the_searches() {
    use speed_advisor::advisor::search_settings_differ;
    use speed_advisor::model::batch::{Kernel, KernelChoice};
    let c = config();
    let before = settings(&c);
    // Another batch kernel: the same results bit for bit, so the searches go on.
    let mut kernel = c.clone();
    kernel.simulation.kernel = KernelChoice(Some(Kernel::Baseline));
    assert!(!search_settings_differ(&before, &settings(&kernel)));
    // Another step: other results, so every search starts again.
    let mut step = c.clone();
    step.simulation.dt_s = 0.0025;
    assert!(search_settings_differ(&before, &settings(&step)));
}

/// `bump(id)` stamped at ROS time `stamp_s` (s).
fn stamped(id: u32, stamp_s: f64) -> SpeedBump {
    let mut b = bump(id);
    b.header.stamp = Time::from_secs_f64(stamp_s);
    b
}

#[test]
fn the_distance_counts_from_the_detections_stamp() {
    // 30 m ahead at 10 m/s, measured 0.25 s before it arrived at ROS time 1000 s: the car
    // is 2.5 m nearer by then. Arrival at advisor time 5 s; first advice 0.01 s later.
    let c = config();
    let ros_now = Time::from_secs_f64(1000.0);
    let first_distance = |b: SpeedBump, max_latency_s: f64| {
        let mut c = c.clone();
        c.node.max_detection_latency_s = max_latency_s;
        let mut advisor = Advisor::new(settings(&c));
        assert!(advisor.on_detection(&b, 5.0, ros_now).is_none());
        let mut now = 5.0;
        let out = drain(&mut advisor, &mut now, 0.01);
        let stats = advisor.stats();
        (
            out[0].distance_to_bump,
            stats.stamps_unused,
            stats.last_stamp_unused.clone(),
        )
    };
    let travel_m = |s: f64| 10.0 * s;
    let (d, unused, _) = first_distance(stamped(1, 999.75), 1.0);
    assert!((d - (30.0 - travel_m(0.26))).abs() < 1e-9, "{d}");
    assert_eq!(unused, 0);
    // A stamp a little after the arrival (clocks slightly out of step): from the arrival.
    let (d, unused, _) = first_distance(stamped(1, 1000.2), 1.0);
    assert!((d - (30.0 - travel_m(0.01))).abs() < 1e-9, "{d}");
    assert_eq!(unused, 0);
    // No stamp, one too old, one too far ahead, or compensation off: from the arrival; the
    // first three are counted, with the reason.
    for (b, max_latency_s, why) in [
        (bump(1), 1.0, Some("bump 1: header.stamp is not set")),
        (
            stamped(1, 998.5),
            1.0,
            Some("bump 1: header.stamp is 1.500 s before the arrival"),
        ),
        (
            stamped(1, 1003.0),
            1.0,
            Some("bump 1: header.stamp is 3.000 s after the arrival"),
        ),
        (stamped(1, 999.75), 0.0, None),
    ] {
        let (d, unused, last) = first_distance(b, max_latency_s);
        assert!((d - (30.0 - travel_m(0.01))).abs() < 1e-9, "{d}");
        assert_eq!(unused, u64::from(why.is_some()));
        assert!(last.starts_with(why.unwrap_or("")), "{last}");
    }
}

#[test]
fn a_new_detection_moves_the_dead_reckonings_origin_to_its_stamp() {
    let c = config();
    let mut advisor = Advisor::new(settings(&c));
    let mut now = 0.0;
    advisor.on_detection(&stamped(1, 100.0), now, Time::from_secs_f64(100.0));
    drain(&mut advisor, &mut now, 0.01);
    // 2 s later, 20 m nearer (the same field), measured 0.5 s before it arrived; the
    // estimate moves (a new height), so it is advised again.
    let again = SpeedBump {
        distance: 10.0,
        height: 0.02,
        ..stamped(1, 101.5)
    };
    advisor.on_detection(&again, 2.0, Time::from_secs_f64(102.0));
    let mut now = 2.0;
    let out = drain(&mut advisor, &mut now, 0.01);
    assert!(
        (out[0].distance_to_bump - (10.0 - 10.0 * 0.51)).abs() < 1e-9,
        "{:?}",
        out[0]
    );
}
