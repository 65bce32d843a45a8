//! The advisor as a state machine, without DDS: random interleavings of detections, jobs
//! started and completed in any order, evictions, expiries and parameter changes keep the
//! invariants at every step and the contract after quiescence (docs/ros2.md, "The contract");
//! and the cases of issue 11 one by one (A -> B -> A during a job, a replaced track, a budget
//! spent while waiting, a passed field, a lowered speed limit, a diverging simulation).

use proptest::prelude::*;
use speed_advisor::advisor::{Advisor, AdvisorSettings, Job, Lane, Ticket};
use speed_advisor::model::{OperatingPoint, Road};
use speed_advisor::msgs::{SpeedAdvisory, SpeedBump, Time};
use speed_advisor::objective::Objective;
use speed_advisor::optimiser::{Bounds, ImmuneConfig};
use speed_advisor::params::{Config, ParamValue};

fn config() -> Config {
    let mut c = Config::default();
    // A coarse step and a tiny optimiser keep every job at a few milliseconds.
    c.simulation.dt_s = 0.005;
    c.simulation.settle_s = 0.5;
    c.node.provisional_period_s = 0.1;
    c.node.max_tracks = 3;
    c.node.track_expiry_s = 5.0;
    c
}

fn immune() -> ImmuneConfig {
    ImmuneConfig {
        population: 5,
        generations: 3,
        clones: 2,
        ..ImmuneConfig::default()
    }
}

fn settings(c: &Config) -> AdvisorSettings {
    AdvisorSettings::new(c, Bounds::paper(), immune()).unwrap()
}

/// Estimate `variant` of bump `id`: a counted field (bounded window), far ahead and slow, so
/// that the car never reaches it during a test unless the test means it to.
fn bump(id: u32, variant: u8) -> SpeedBump {
    SpeedBump {
        id,
        shape: (id % 3) as u8,
        height: 0.02 + 0.01 * f64::from(variant),
        width: 0.5 + 0.1 * f64::from(variant),
        spacing: 0.5,
        count: 1 + u32::from(variant % 2),
        distance: 1500.0,
        ego_speed: 2.0,
        confidence: 0.9,
        ..SpeedBump::default()
    }
}

/// Every figure finite, the point inside the bounds in force (speed capped at the limit).
fn check_advisory(a: &SpeedAdvisory, s: &AdvisorSettings) -> Result<(), String> {
    let fields = [
        a.speed,
        a.damping_front,
        a.damping_rear,
        a.objective,
        a.improvement,
        a.distance_to_bump,
        a.rms_body_displacement_m,
        a.rms_deflection_front_m,
        a.rms_deflection_rear_m,
        a.rms_tyre_load_front_n,
        a.rms_tyre_load_rear_n,
        a.rms_body_acceleration_mps2,
        a.compute_time,
    ];
    if fields.iter().any(|x| !x.is_finite()) {
        return Err(format!("non-finite field: {a:?}"));
    }
    // Documented as +inf when braking is needed and no distance is left (SpeedAdvisory.msg);
    // never NaN or negative.
    if a.required_deceleration.is_nan() || a.required_deceleration < 0.0 {
        return Err(format!("required_deceleration: {a:?}"));
    }
    if a.status == SpeedAdvisory::STATUS_REJECTED {
        return Ok(());
    }
    let b = &s.bounds;
    let inside = |x: f64, r: speed_advisor::optimiser::Range| x >= r.min && x <= r.max;
    if !(inside(a.speed, b.speed_mps)
        && a.speed <= s.node.road_speed_limit_mps
        && inside(a.damping_front, b.damping_front_ns_per_m)
        && inside(a.damping_rear, b.damping_rear_ns_per_m))
    {
        return Err(format!("outside the bounds in force {b:?}: {a:?}"));
    }
    if matches!(
        a.status,
        SpeedAdvisory::STATUS_OPTIMAL | SpeedAdvisory::STATUS_PROVISIONAL
    ) && a.objective <= 0.0
    {
        return Err(format!("optimised advice without a positive F: {a:?}"));
    }
    Ok(())
}

/// Contract (1) for one bump: its last advisory is OPTIMAL (or PROVISIONAL with a budget
/// reason) and its F and metrics are those of `evaluate` on `road` at its point, to 1e-9
/// relative: the advisor's figures come from the SIMD batch, which for a half-sine road
/// advances the bump angle by rotation and so may differ from the scalar path in the last
/// bits (the agreement the model tests hold it to). A stale road moves F by far more.
fn check_final(a: &SpeedAdvisory, road: &Road, s: &AdvisorSettings) -> Result<(), String> {
    let budget = a.status == SpeedAdvisory::STATUS_PROVISIONAL
        && a.reason.contains("node.optimisation_budget_s");
    if !(a.status == SpeedAdvisory::STATUS_OPTIMAL || budget) {
        return Err(format!("last advisory not final: {a:?}"));
    }
    let objective = Objective::new(s.vehicle.clone(), road.clone(), s.simulation, s.objective)
        .map_err(|e| e.to_string())?;
    let point = OperatingPoint {
        speed_mps: a.speed,
        damping_front_ns_per_m: a.damping_front,
        damping_rear_ns_per_m: a.damping_rear,
    };
    let e = objective.evaluate(&point).map_err(|e| e.to_string())?;
    let rms = &e.metrics.rms;
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs());
    let pairs = [
        ("F", e.objective, a.objective),
        (
            "rms x_b",
            rms.body_displacement_m,
            a.rms_body_displacement_m,
        ),
        (
            "rms deflection front",
            rms.deflection_front_m,
            a.rms_deflection_front_m,
        ),
        (
            "rms deflection rear",
            rms.deflection_rear_m,
            a.rms_deflection_rear_m,
        ),
        (
            "rms tyre load front",
            rms.tyre_load_front_n,
            a.rms_tyre_load_front_n,
        ),
        (
            "rms tyre load rear",
            rms.tyre_load_rear_n,
            a.rms_tyre_load_rear_n,
        ),
        (
            "rms body acceleration",
            rms.body_acceleration_mps2,
            a.rms_body_acceleration_mps2,
        ),
    ];
    if let Some((name, evaluated, advised)) = pairs.iter().find(|(_, x, y)| !close(*x, *y)) {
        return Err(format!(
            "bump {}: advised {name} {advised} but evaluate gives {evaluated} on the latest estimate {road:?}",
            a.bump_id
        ));
    }
    if e.metrics.wheel_lift != a.wheel_lift {
        return Err(format!(
            "bump {}: advised wheel_lift {} but evaluate gives {} on the latest estimate {road:?}",
            a.bump_id, a.wheel_lift, e.metrics.wheel_lift
        ));
    }
    Ok(())
}

/// A driver holding the jobs handed out, like the node's workers, but in any order.
struct Driver {
    advisor: Advisor,
    config: Config,
    now_s: f64,
    out: Vec<(Job, f64)>,
    published: Vec<SpeedAdvisory>,
}

impl Driver {
    fn new(config: Config) -> Self {
        Self {
            advisor: Advisor::new(settings(&config)),
            config,
            now_s: 0.0,
            out: Vec::new(),
            published: Vec::new(),
        }
    }

    fn publish(&mut self, advisories: Vec<SpeedAdvisory>) -> Result<(), String> {
        for a in advisories {
            check_advisory(&a, self.advisor.settings())?;
            self.published.push(a);
        }
        Ok(())
    }

    fn detect(&mut self, b: &SpeedBump) -> Result<(), String> {
        let r = self.advisor.on_detection(b, self.now_s, Time::default());
        self.publish(r.into_iter().collect())
    }

    fn start(&mut self, lane: Lane) -> Result<bool, String> {
        let Some(job) = self.advisor.next_job_in(self.now_s, lane) else {
            return Ok(false);
        };
        let t = job.ticket();
        if self.out.iter().any(|(j, _)| j.ticket().serial == t.serial) {
            return Err(format!("two jobs out for one track: {t:?}"));
        }
        self.out.push((job, self.now_s));
        Ok(true)
    }

    fn complete(&mut self, index: usize) -> Result<(), String> {
        if self.out.is_empty() {
            return Ok(());
        }
        let (job, started_s) = self.out.remove(index % self.out.len());
        let result = job.run();
        let advisories = self
            .advisor
            .complete(result, self.now_s, self.now_s - started_s);
        self.publish(advisories)
    }

    fn timers(&mut self) -> Result<(), String> {
        self.advisor.expire(self.now_s);
        let due = self.advisor.overdue(self.now_s);
        self.publish(due)
    }

    fn set(&mut self, name: &str, value: ParamValue) {
        let mut next = self.config.clone();
        if next.set(name, &value).is_ok() {
            if let Ok(s) = AdvisorSettings::new(&next, Bounds::paper(), immune()) {
                self.config = next;
                self.advisor.set_settings(s, self.now_s);
            }
        }
    }

    /// Finishes every job out, then runs the work to its end; bounded.
    fn quiesce(&mut self) -> Result<(), String> {
        while !self.out.is_empty() {
            self.now_s += 0.01;
            self.complete(0)?;
        }
        for _ in 0..2000 {
            self.timers()?;
            if !self.advisor.has_work() {
                return Ok(());
            }
            if self.start(Lane::Any)? {
                self.now_s += 0.01;
                self.complete(0)?;
            }
        }
        Err("no quiescence within 2000 jobs".into())
    }

    fn last_for(&self, id: u32) -> Option<&SpeedAdvisory> {
        self.published.iter().rev().find(|a| a.bump_id == id)
    }

    /// Contract (1) for every bump still tracked.
    fn check_contract(&self) -> Result<(), String> {
        for id in 0..8 {
            if let Some(road) = self.advisor.road_of(id) {
                let last = self
                    .last_for(id)
                    .ok_or_else(|| format!("bump {id}: no advice at all"))?;
                check_final(last, road, self.advisor.settings())?;
            }
        }
        Ok(())
    }
}

#[derive(Clone, Debug)]
enum Op {
    Detect { id: u32, variant: u8 },
    Start { any_lane: bool },
    Complete { index: usize },
    Wait { dt_s: f64 },
    SpeedLimit { mps: f64 },
    Provisional { period_s: f64 },
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        5 => (0u32..5, 0u8..3).prop_map(|(id, variant)| Op::Detect { id, variant }),
        4 => any::<bool>().prop_map(|any_lane| Op::Start { any_lane }),
        4 => (0usize..8).prop_map(|index| Op::Complete { index }),
        2 => prop_oneof![Just(0.01), Just(0.3), Just(6.0)].prop_map(|dt_s| Op::Wait { dt_s }),
        1 => prop_oneof![Just(4.0), Just(8.0), Just(13.9)].prop_map(|mps| Op::SpeedLimit { mps }),
        1 => prop_oneof![Just(0.0), Just(0.5)].prop_map(|period_s| Op::Provisional { period_s }),
    ]
}

fn drive(ops: &[Op]) -> Result<Driver, String> {
    let mut d = Driver::new(config());
    for op in ops {
        match *op {
            Op::Detect { id, variant } => d.detect(&bump(id, variant))?,
            Op::Start { any_lane } => {
                d.start(if any_lane {
                    Lane::Any
                } else {
                    Lane::FirstAdvice
                })?;
            }
            Op::Complete { index } => d.complete(index)?,
            Op::Wait { dt_s } => d.now_s += dt_s,
            Op::SpeedLimit { mps } => d.set("node.road_speed_limit_mps", ParamValue::Double(mps)),
            Op::Provisional { period_s } => {
                d.set("node.provisional_period_s", ParamValue::Double(period_s))
            }
        }
        d.timers()?;
        if d.advisor.tracks() > d.config.node.max_tracks {
            return Err(format!("{} tracks over the limit", d.advisor.tracks()));
        }
    }
    d.quiesce()?;
    d.check_contract()?;
    Ok(d)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn random_interleavings_keep_the_invariants_and_the_contract(
        ops in proptest::collection::vec(op(), 10..60)
    ) {
        let a = drive(&ops).map_err(TestCaseError::fail)?;
        // Contract (2): the same inputs in the same order give the same advisories.
        let b = drive(&ops).map_err(TestCaseError::fail)?;
        prop_assert_eq!(a.published, b.published);
    }
}

fn drain(d: &mut Driver) {
    d.quiesce().unwrap();
}

#[test]
fn a_change_during_a_job_is_picked_up_next_a_b_a() {
    let mut d = Driver::new(config());
    let a = bump(1, 0);
    let b = bump(1, 2);
    d.detect(&a).unwrap();
    drain(&mut d);
    assert_eq!(d.last_for(1).unwrap().status, SpeedAdvisory::STATUS_OPTIMAL);
    d.detect(&b).unwrap();
    assert!(d.start(Lane::Any).unwrap(), "the re-target to B is due");
    // A again while the job on B runs, and again and again (the perception's 10 Hz).
    d.detect(&a).unwrap();
    let before = d.published.len();
    d.complete(0).unwrap();
    assert_eq!(
        d.published.len(),
        before,
        "a result for the superseded estimate B is not published"
    );
    for _ in 0..3 {
        d.now_s += 0.1;
        d.detect(&a).unwrap();
    }
    drain(&mut d);
    assert_eq!(d.advisor.phase_of(1), Some("finished"));
    assert!(d.advisor.stats().stale_results >= 1);
    d.check_contract().unwrap();
    let road_a = speed_advisor::advisor::validate(&a, &config().node).unwrap();
    assert_eq!(d.advisor.road_of(1), Some(&road_a));
}

#[test]
fn a_replaced_track_never_takes_the_old_tracks_result() {
    let mut c = config();
    c.node.max_tracks = 1;
    let mut d = Driver::new(c);
    d.detect(&bump(1, 0)).unwrap();
    assert!(d.start(Lane::Any).unwrap());
    let old: Ticket = d.out[0].0.ticket();
    // Bump 2 evicts bump 1; bump 1 again evicts bump 2: a new track with the same id.
    d.detect(&bump(2, 0)).unwrap();
    d.detect(&bump(1, 1)).unwrap();
    assert!(
        d.start(Lane::Any).unwrap(),
        "the new track gets its own job"
    );
    assert_ne!(d.out[1].0.ticket().serial, old.serial);
    let before = d.published.len();
    d.complete(0).unwrap();
    assert_eq!(d.published.len(), before, "the old job's result is foreign");
    assert_eq!(
        d.advisor.phase_of(1),
        Some("starting"),
        "the new job still out"
    );
    drain(&mut d);
    d.check_contract().unwrap();
}

#[test]
fn a_budget_spent_while_waiting_publishes_the_final_provisional() {
    let mut c = config();
    c.node.optimisation_budget_s = 0.05;
    c.node.provisional_period_s = 100.0;
    let mut d = Driver::new(c);
    d.detect(&bump(1, 0)).unwrap();
    assert!(d.start(Lane::Any).unwrap());
    d.now_s += 0.01;
    d.complete(0).unwrap();
    assert_eq!(
        d.last_for(1).unwrap().status,
        SpeedAdvisory::STATUS_PROVISIONAL
    );
    // The budget passes while no worker takes the step.
    d.now_s += 1.0;
    assert!(!d.start(Lane::Any).unwrap(), "no step after the budget");
    d.timers().unwrap();
    let last = d.last_for(1).unwrap();
    assert_eq!(last.status, SpeedAdvisory::STATUS_PROVISIONAL);
    assert!(
        last.reason.contains("node.optimisation_budget_s"),
        "{last:?}"
    );
    assert_eq!(d.advisor.phase_of(1), Some("finished"));
    d.check_contract().unwrap();
}

#[test]
fn a_passed_field_stops_its_work() {
    let mut d = Driver::new(config());
    let near = SpeedBump {
        distance: 5.0,
        ego_speed: 10.0,
        count: 1,
        ..bump(1, 0)
    };
    d.detect(&near).unwrap();
    assert!(d.start(Lane::Any).unwrap());
    d.now_s += 0.01;
    d.complete(0).unwrap();
    assert!(d.advisor.has_work());
    // 1 s at 10 m/s: 10 m, past 5 m + 0.5 m field + the wheelbase (2.5 m).
    d.now_s += 1.0;
    assert!(!d.start(Lane::Any).unwrap());
    assert_eq!(d.advisor.phase_of(1), Some("passed"));
    assert!(!d.advisor.has_work());
    let n = d.published.len();
    d.timers().unwrap();
    assert_eq!(d.published.len(), n, "no advice for a passed field");
    assert_eq!(d.advisor.stats().passed, 1);
    // Still ahead at 0.5 s (5 m): not passed.
    let mut e = Driver::new(config());
    e.detect(&near).unwrap();
    e.now_s += 0.5;
    e.timers().unwrap();
    assert_ne!(e.advisor.phase_of(1), Some("passed"));
}

#[test]
fn a_lowered_speed_limit_retargets_to_the_new_bounds() {
    let mut d = Driver::new(config());
    d.detect(&bump(1, 0)).unwrap();
    drain(&mut d);
    let before = d.last_for(1).unwrap().clone();
    assert!(
        before.speed > 4.0,
        "the test needs an optimum above 4 m/s: {before:?}"
    );
    d.set("node.road_speed_limit_mps", ParamValue::Double(4.0));
    assert_eq!(d.advisor.settings().bounds.speed_mps.max, 4.0);
    drain(&mut d);
    let after = d.last_for(1).unwrap();
    assert!(after.speed <= 4.0, "{after:?}");
    // Its F is that of the published point (not the old point's F with a clamped speed).
    d.check_contract().unwrap();
    assert_ne!(after.objective, before.objective);
}

#[test]
fn a_diverging_simulation_is_never_published_as_optimised() {
    let mut c = config();
    // A tyre so stiff that the step is far outside RK4's stability region. Config::validate
    // refuses it; the advisor must still not publish what comes out of it.
    c.vehicle.front_tyre_stiffness_n_per_m = 1e12;
    c.vehicle.rear_tyre_stiffness_n_per_m = 1e12;
    let refused = Config::default()
        .set(
            "vehicle.front_tyre_stiffness_n_per_m",
            &ParamValue::Double(1e12),
        )
        .unwrap_err()
        .to_string();
    assert!(refused.contains("RK4"), "{refused}");
    let s = AdvisorSettings::new(&c, Bounds::paper(), immune()).unwrap();
    let mut advisor = Advisor::new(s.clone());
    advisor.on_detection(&bump(1, 0), 0.0, Time::default());
    let mut published = Vec::new();
    for i in 0..50 {
        let Some(job) = advisor.next_job(0.0) else {
            break;
        };
        published.extend(advisor.complete(job.run(), 0.01 * f64::from(i), 0.01));
    }
    assert!(!published.is_empty());
    for a in &published {
        check_advisory(a, &s).unwrap();
        assert_eq!(a.status, SpeedAdvisory::STATUS_FALLBACK, "{a:?}");
    }
}

#[test]
fn rk4_step_rule_passes_the_shipped_configurations_and_refuses_unstable_ones() {
    let c = Config::default();
    assert!(c.stiffest_rate_per_s() * c.simulation.dt_s < 0.2);
    for file in ["params/default.yaml", "params/paper-bounds.yaml"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
        Config::from_file(&path).unwrap_or_else(|e| panic!("{file}: {e}"));
    }
    let mut c = Config::default();
    let e = c
        .set("simulation.dt_s", &ParamValue::Double(0.01))
        .unwrap_err()
        .to_string();
    assert!(e.contains("simulation.dt_s") && e.contains("RK4"), "{e}");
    assert!(c.set("simulation.dt_s", &ParamValue::Double(0.005)).is_ok());
    let mut c = Config::default();
    c.set("simulation.dt_s", &ParamValue::Double(0.005))
        .unwrap();
    // At 5 ms a damper bound of 20 000 N s/m on a 45 kg wheel is too fast for the step.
    let e = c
        .set(
            "bounds.damping_rear_max_ns_per_m",
            &ParamValue::Double(20000.0),
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("bounds.damping_rear_max_ns_per_m"), "{e}");
}
