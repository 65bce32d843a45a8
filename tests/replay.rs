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

#[test]
fn a_bag_made_by_replay_replays_identically() {
    let bag = &bags()[0];
    let contents = read_log(bag).unwrap();
    let (config, _) = recorded_config(&contents, &Config::default()).unwrap();
    let bumps = contents.speed_bumps().unwrap();
    let first = replay::replay(
        &bumps,
        settings_of(&config).unwrap(),
        ReplayOptions::default(),
    )
    .unwrap();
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
