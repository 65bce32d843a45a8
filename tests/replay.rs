//! Replay of the bundled bags through the library: the check passes on each; and a run log
//! written by the replay itself replays to exactly its recorded advisories (both sides are
//! the same deterministic simulation, so here "agree" means "identical", field for field).

use speed_advisor::bag::read_log;
use speed_advisor::msgs::SpeedAdvisory;
use speed_advisor::node::settings_of;
use speed_advisor::params::Config;
use speed_advisor::replay::{self, check, recorded, recorded_config, ReplayOptions};
use std::path::{Path, PathBuf};

fn bags() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("bags");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("bags/ exists")
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    out.sort();
    assert!(out.len() >= 3, "{out:?}");
    out
}

fn advisories(t: &[replay::TimedAdvisory]) -> Vec<SpeedAdvisory> {
    t.iter().map(|t| t.advisory.clone()).collect()
}

#[test]
fn every_bag_passes_the_check_with_its_recorded_parameters() {
    for bag in bags() {
        let contents = read_log(&bag).unwrap();
        let (config, unknown) = recorded_config(&contents, &Config::default()).unwrap();
        assert!(unknown.is_empty(), "{unknown:?}");
        assert_eq!(config.optimiser.generations, 8, "{}", bag.display());
        let settings = settings_of(&config).unwrap();
        let bounds = settings.bounds;
        let bumps = contents.speed_bumps().unwrap();
        let r = replay::replay(&bumps, settings, ReplayOptions::default()).unwrap();
        let rec = advisories(&recorded(&contents).unwrap());
        let m = check(
            &rec,
            &advisories(&r.advisories),
            &bounds,
            replay::DEFAULT_TOLERANCE,
        );
        assert!(m.is_empty(), "{}: {m:?}", bag.display());
    }
}

/// The first bag's recorded parameters, its SpeedBumps, and their replay with those.
fn first_bag() -> (
    Config,
    Vec<(u64, speed_advisor::msgs::SpeedBump)>,
    replay::Replay,
) {
    let contents = read_log(&bags()[0]).unwrap();
    let (config, _) = recorded_config(&contents, &Config::default()).unwrap();
    let bumps = contents.speed_bumps().unwrap();
    let r = replay::replay(
        &bumps,
        settings_of(&config).unwrap(),
        ReplayOptions::default(),
    )
    .unwrap();
    (config, bumps, r)
}

#[test]
fn a_bag_made_by_replay_replays_identically() {
    let (config, bumps, first) = first_bag();
    let tmp = tempfile::tempdir().unwrap();
    let files = replay::record(tmp.path(), &config, &bumps, &first).unwrap();
    assert_eq!(files.len(), 1);

    let made = read_log(&files[0]).unwrap();
    assert!(made.complete);
    let (config2, _) = recorded_config(&made, &Config::default()).unwrap();
    assert_eq!(config2, config, "the recorded parameters round-trip");
    let bumps2 = made.speed_bumps().unwrap();
    // Debug text, as the invalid detection's NaN height is not equal to itself.
    assert_eq!(format!("{bumps2:?}"), format!("{bumps:?}"));
    let second = replay::replay(
        &bumps2,
        settings_of(&config2).unwrap(),
        ReplayOptions::default(),
    )
    .unwrap();
    // Identical: every field of every advisory, its time and order.
    assert_eq!(second, first);
    let rec = recorded(&made).unwrap();
    assert_eq!(rec, first.advisories);
    let bounds = settings_of(&config2).unwrap().bounds;
    assert!(check(
        &advisories(&rec),
        &advisories(&second.advisories),
        &bounds,
        0.0
    )
    .is_empty());
}

#[test]
fn a_recorded_batch_kernel_is_not_replayed() {
    use speed_advisor::model::batch::{Kernel, KernelChoice};
    let (mut config, bumps, first) = first_bag();
    // Recorded on a machine that ran the baseline kernel; replayed with this one's choice.
    config.simulation.kernel = KernelChoice(Some(Kernel::Baseline));
    let tmp = tempfile::tempdir().unwrap();
    let files = replay::record(tmp.path(), &config, &bumps, &first).unwrap();
    let made = read_log(&files[0]).unwrap();
    let text = made.parameters().unwrap();
    assert_eq!(
        text.get("simulation.kernel").map(String::as_str),
        Some("\"baseline\""),
        "the log records the kernel parameter: {text:?}"
    );
    let mut base = Config::default();
    base.simulation.kernel = KernelChoice(Some(Kernel::best()));
    let (replayed, unknown) = recorded_config(&made, &base).unwrap();
    assert!(unknown.is_empty(), "{unknown:?}");
    assert_eq!(replayed.simulation.kernel, base.simulation.kernel);
    config.simulation.kernel = base.simulation.kernel;
    assert_eq!(
        replayed, config,
        "every other parameter is the recorded one"
    );
}

/// The replay of the first bag with its recorded parameters, with the SpeedBumps it read.
fn first_bag_replay() -> (
    Vec<(u64, speed_advisor::msgs::SpeedBump)>,
    Vec<replay::TimedAdvisory>,
) {
    let (_, bumps, r) = first_bag();
    (bumps, r.advisories)
}

/// The last SpeedBump of `id` logged at or before `log_time_ns`, found from the input alone.
fn last_detection(
    bumps: &[(u64, speed_advisor::msgs::SpeedBump)],
    id: u32,
    log_time_ns: u64,
) -> &speed_advisor::msgs::SpeedBump {
    bumps
        .iter()
        .rev()
        .find(|(t, b)| b.id == id && *t <= log_time_ns)
        .map(|(_, b)| b)
        .expect("a detection before each advisory")
}

#[test]
fn table_shows_detection_distance_speeds_in_both_units_and_a_legend() {
    let (bumps, advisories) = first_bag_replay();
    let text = replay::table(&advisories);
    let lines: Vec<&str> = text.lines().collect();
    let head: Vec<&str> = lines[0].split_whitespace().collect();
    for col in [
        "h",
        "w",
        "dist",
        "ego",
        "v",
        "decel",
        "lift",
        "feas",
        "limited_by",
    ] {
        assert!(head.contains(&col), "column {col}: {}", lines[0]);
    }
    assert!(lines[1].contains("km/h") && lines[1].contains("m/s"));
    let rows: Vec<Vec<&str>> = lines[2..2 + advisories.len()]
        .iter()
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert!(
        lines[2 + advisories.len()].starts_with("legend: "),
        "{text}"
    );
    let mut seen_rejected = false;
    for (row, t) in rows.iter().zip(&advisories) {
        let a = &t.advisory;
        let b = last_detection(&bumps, a.bump_id, t.log_time_ns);
        assert_eq!(row[1], a.bump_id.to_string());
        assert_eq!(row[4], format!("{:.4}", b.height), "{row:?}");
        assert_eq!(row[5], format!("{:.3}", b.width), "{row:?}");
        assert_eq!(row[6], format!("{:.1}", a.distance_to_bump), "{row:?}");
        assert_eq!(row[7], format!("{:.2}", b.ego_speed), "{row:?}");
        assert_eq!(row[8], format!("{:.1}", b.ego_speed * 3.6), "{row:?}");
        if a.status == SpeedAdvisory::STATUS_REJECTED {
            seen_rejected = true;
            assert!(row[9..19].iter().all(|c| *c == "-"), "{row:?}");
            assert!(
                row[19..].join(" ").starts_with("invalid input: "),
                "{row:?}"
            );
        } else {
            assert_eq!(row[9], format!("{:.2}", a.speed), "{row:?}");
            assert_eq!(row[10], format!("{:.2}", a.speed * 3.6), "{row:?}");
            assert_eq!(row[13], format!("{:.2}", a.required_deceleration));
            assert!(a.metrics_computed, "{row:?}");
            assert_eq!(row[16], if a.wheel_lift { "yes" } else { "no" });
            assert_eq!(row[17], if a.feasible { "yes" } else { "no" });
            assert_eq!(row[18], replay::limited_by_name(a.limited_by));
            assert_ne!(row[18], "not_computed");
        }
    }
    assert!(seen_rejected, "the bag holds an invalid detection: {text}");
}

/// A JSON number equals `x` up to the last bit or two (serde_json's parser rounds).
fn assert_close(v: &serde_json::Value, x: f64) {
    let got = v
        .as_f64()
        .unwrap_or_else(|| panic!("{v} is no number, want {x}"));
    assert!((got - x).abs() <= 1e-12 * x.abs().max(1.0), "{got} != {x}");
}

#[test]
fn json_is_one_object_per_advisory_with_si_keys() {
    let (bumps, advisories) = first_bag_replay();
    let text = replay::json_lines(&advisories).unwrap();
    let objects: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line one JSON object"))
        .collect();
    assert_eq!(objects.len(), advisories.len());
    for (o, t) in objects.iter().zip(&advisories) {
        let a = &t.advisory;
        let b = last_detection(&bumps, a.bump_id, t.log_time_ns);
        assert_eq!(o["bump_id"], a.bump_id);
        assert_close(&o["time_s"], t.time_s);
        assert_close(&o["distance_to_bump_m"], a.distance_to_bump);
        assert_close(&o["ego_speed_mps"], b.ego_speed);
        assert_close(&o["width_m"], b.width);
        assert_eq!(o["metrics_computed"], a.metrics_computed);
        if a.status == SpeedAdvisory::STATUS_REJECTED {
            assert_eq!(o["status"], "REJECTED");
            // The rejected detection's NaN height is no number: null.
            assert!(o["speed_mps"].is_null() && o["objective"].is_null(), "{o}");
            assert_eq!(o["height_m"].is_null(), !b.height.is_finite(), "{o}");
        } else {
            assert_close(&o["height_m"], b.height);
            assert_close(&o["speed_mps"], a.speed);
            assert_close(&o["damping_front_ns_per_m"], a.damping_front);
            assert_close(&o["damping_rear_ns_per_m"], a.damping_rear);
            assert_close(&o["required_deceleration_mps2"], a.required_deceleration);
            assert_close(&o["objective"], a.objective);
            assert_close(&o["paper_objective"], a.paper_objective);
            assert_close(&o["improvement"], a.improvement);
            assert_eq!(o["feasible"], a.feasible);
            assert_eq!(o["wheel_lift"], a.wheel_lift);
            assert_eq!(o["limited_by"], replay::limited_by_name(a.limited_by));
        }
    }
}
