//! Reliability and safety (issue 7), without DDS: every SpeedBump field checked, decoders and
//! parsers fed garbage (property tests and the committed corpus under `tests/corpus/`), the
//! safety invariant over random detections and parameters, start-up parameter errors through
//! the binary, runtime parameter refusals, an unwritable log directory, the optimiser over
//! its budget, and the warm-start cache surviving a restart. RELIABILITY.md lists each case.

use proptest::prelude::*;
use speed_advisor::advisor::{validate, Advisor, AdvisorSettings, MAX_FRAME_ID_BYTES};
use speed_advisor::bag::reader::read_log_bytes;
use speed_advisor::bag::{cdr, parameters_of, read_log, RunLog, RunLogOptions};
use speed_advisor::msgs::{Header, SpeedAdvisory, SpeedBump, Time};
use speed_advisor::node::recorder::{Event, Recorder, RETRY_INTERVAL_NS};
use speed_advisor::node::ros_args::RosArgs;
use speed_advisor::node::warm::{cache_from_run_logs, newest_run_files};
use speed_advisor::node::wire::decode_speed_bump;
use speed_advisor::node::{check_change, diagnostics::DiagnosticStatus};
use speed_advisor::optimiser::{Bounds, ImmuneConfig, Range};
use speed_advisor::params::{Config, NodeConfig, PARAMETERS};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const T0_NS: u64 = 1_765_000_000_000_000_000;

fn bump(id: u32) -> SpeedBump {
    SpeedBump {
        header: Header {
            stamp: Time {
                sec: 10,
                nanosec: 5,
            },
            frame_id: "base_link".into(),
        },
        id,
        shape: SpeedBump::SHAPE_TRAPEZOID,
        height: 0.015,
        width: 0.5,
        spacing: 0.5,
        ramp: 0.0,
        count: 2,
        distance: 30.0,
        ego_speed: 10.0,
        confidence: 0.9,
    }
}

/// A small, fast problem: what the advisor does does not depend on the problem's size.
fn small_config() -> Config {
    let mut c = Config::default();
    c.simulation.dt_s = 0.005;
    c.simulation.horizon_s = 2.0;
    c.simulation.settle_s = 0.2;
    c.node.provisional_period_s = 0.0;
    c.optimiser = ImmuneConfig {
        population: 4,
        generations: 2,
        clones: 2,
        ..ImmuneConfig::default()
    };
    c
}

fn settings(c: &Config) -> AdvisorSettings {
    AdvisorSettings::new(c, c.bounds, c.optimiser).expect("valid settings")
}

// ---------------------------------------------------------------------------------------
// 1. Every SpeedBump field is checked.

/// One invalid detection per rule: (field the rejection must name, the detection).
fn invalid_detections(node: &NodeConfig) -> Vec<(&'static str, SpeedBump)> {
    let b = bump(1);
    let with = |f: &dyn Fn(&mut SpeedBump)| {
        let mut x = b.clone();
        f(&mut x);
        x
    };
    vec![
        (
            "header.stamp.nanosec",
            with(&|x| x.header.stamp.nanosec = 1_000_000_000),
        ),
        (
            "header.frame_id",
            with(&|x| x.header.frame_id = "f".repeat(MAX_FRAME_ID_BYTES + 1)),
        ),
        ("shape", with(&|x| x.shape = 3)),
        ("shape", with(&|x| x.shape = 255)),
        ("height", with(&|x| x.height = f64::NAN)),
        ("height", with(&|x| x.height = f64::INFINITY)),
        ("height", with(&|x| x.height = -0.01)),
        ("height", with(&|x| x.height = 0.0)),
        ("height", with(&|x| x.height = node.max_height_m * 1.01)),
        ("width", with(&|x| x.width = f64::NEG_INFINITY)),
        ("width", with(&|x| x.width = 0.0)),
        ("width", with(&|x| x.width = -0.5)),
        ("width", with(&|x| x.width = node.max_length_m + 1.0)),
        ("spacing", with(&|x| x.spacing = f64::NAN)),
        ("spacing", with(&|x| x.spacing = -0.1)),
        ("spacing", with(&|x| x.spacing = node.max_length_m + 1.0)),
        ("ramp", with(&|x| x.ramp = f64::NAN)),
        ("ramp", with(&|x| x.ramp = -0.1)),
        ("ramp", with(&|x| x.ramp = 0.3)), // over width / 2
        ("count", with(&|x| x.count = node.max_count + 1)),
        ("count", with(&|x| x.count = u32::MAX)),
        (
            "count",
            with(&|x| {
                // Within max_count, but the field is longer than node.max_field_length_m.
                x.count = node.max_count;
                x.width = 2.0;
                x.spacing = 5.0;
            }),
        ),
        ("distance", with(&|x| x.distance = f64::NAN)),
        ("distance", with(&|x| x.distance = f64::INFINITY)),
        ("distance", with(&|x| x.distance = -0.5)),
        (
            "distance",
            with(&|x| x.distance = node.max_distance_m + 1.0),
        ),
        ("ego_speed", with(&|x| x.ego_speed = f64::NAN)),
        ("ego_speed", with(&|x| x.ego_speed = f64::INFINITY)),
        ("ego_speed", with(&|x| x.ego_speed = -1.0)),
        ("ego_speed", with(&|x| x.ego_speed = 101.0)),
        ("confidence", with(&|x| x.confidence = f32::NAN)),
        ("confidence", with(&|x| x.confidence = f32::INFINITY)),
        ("confidence", with(&|x| x.confidence = -0.1)),
        ("confidence", with(&|x| x.confidence = 1.5)),
    ]
}

#[test]
fn every_speed_bump_field_is_checked() {
    let c = small_config();
    let mut advisor = Advisor::new(settings(&c));
    let cases = invalid_detections(&c.node);
    for (field, b) in &cases {
        let e = validate(b, &c.node).expect_err(field);
        assert_eq!(e.field, *field, "{e}");
        let a = advisor
            .on_detection(b, 0.0, Time::default())
            .expect("a REJECTED advisory");
        assert_eq!(a.status, SpeedAdvisory::STATUS_REJECTED);
        assert!(
            a.reason.contains(field),
            "reason '{}' does not name {field}",
            a.reason
        );
        assert_eq!((a.speed, a.damping_front, a.damping_rear), (0.0, 0.0, 0.0));
        assert!(!a.distance_to_bump.is_nan());
    }
    assert_eq!(advisor.tracks(), 0, "rejected detections leave no state");
    // The node keeps serving: a valid detection after all of them is taken.
    assert!(advisor
        .on_detection(&bump(2), 0.0, Time::default())
        .is_none());
    assert_eq!(advisor.tracks(), 1);
    // Every field of the message (save the free-form track id) has at least one rule tried.
    for (_, name) in SpeedBump::FIELDS {
        if *name == "id" {
            continue;
        }
        assert!(
            cases
                .iter()
                .any(|(f, _)| f.split('.').next() == Some(*name)),
            "no invalid case for SpeedBump.{name}"
        );
    }
    // The limits are parameters: a lower node.max_height_m rejects what the default takes.
    let mut node = c.node.clone();
    node.max_height_m = 0.01;
    assert_eq!(validate(&bump(3), &node).unwrap_err().field, "height");
}

#[test]
fn boundary_values_are_accepted() {
    let c = small_config();
    let n = &c.node;
    for b in [
        SpeedBump {
            height: n.max_height_m,
            ..bump(1)
        },
        SpeedBump {
            spacing: 0.0,
            ramp: 0.25,
            ..bump(1)
        },
        SpeedBump {
            count: 0,
            ..bump(1)
        }, // unbounded
        SpeedBump {
            distance: 0.0,
            ego_speed: 0.0,
            confidence: 0.0,
            ..bump(1)
        },
        SpeedBump {
            distance: n.max_distance_m,
            confidence: 1.0,
            ..bump(1)
        },
        SpeedBump {
            shape: SpeedBump::SHAPE_RECTANGULAR,
            ..bump(1)
        },
        SpeedBump {
            header: Header {
                stamp: Time {
                    sec: -1,
                    nanosec: 999_999_999,
                },
                frame_id: "f".repeat(MAX_FRAME_ID_BYTES),
            },
            ..bump(1)
        },
    ] {
        assert!(validate(&b, n).is_ok(), "{b:?}: {:?}", validate(&b, n));
    }
}

// ---------------------------------------------------------------------------------------
// 2a. SpeedBump CDR from arbitrary bytes: the node's deserializer, then validation.

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/speed_bump")
}

/// The corpus: (file name, bytes). A `valid_` file decodes and validates, a `reject_` file
/// decodes and is rejected, a `bad_` file does not decode.
fn corpus_cases() -> Vec<(String, Vec<u8>)> {
    let good = cdr::encode(&bump(7)).unwrap();
    let mut be = vec![0x00, 0x00, 0x00, 0x00];
    // Big-endian body: the same fields, byte-swapped, as a big-endian peer sends them.
    be.extend(cdr_encoding::to_vec::<SpeedBump, byteorder::BigEndian>(&bump(8)).unwrap());
    let nan = cdr::encode(&SpeedBump {
        height: f64::NAN,
        ..bump(9)
    })
    .unwrap();
    let shape = cdr::encode(&SpeedBump {
        shape: 200,
        ..bump(10)
    })
    .unwrap();
    let mut huge_string = good.clone();
    // frame_id's length field (after sec and nanosec) claims 4 GiB.
    huge_string[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    let mut cases = vec![
        ("valid_le.cdr".to_string(), good.clone()),
        ("valid_be.cdr".to_string(), be),
        (
            "valid_trailing_bytes.cdr".to_string(),
            [good.clone(), vec![0xAB; 16]].concat(),
        ),
        ("reject_nan_height.cdr".to_string(), nan),
        ("reject_shape_200.cdr".to_string(), shape),
        ("bad_empty.cdr".to_string(), Vec::new()),
        (
            "bad_header_only.cdr".to_string(),
            vec![0x00, 0x01, 0x00, 0x00],
        ),
        (
            "bad_xcdr2_encapsulation.cdr".to_string(),
            [vec![0x00, 0x07, 0x00, 0x00], good[4..].to_vec()].concat(),
        ),
        ("bad_huge_string_length.cdr".to_string(), huge_string),
        (
            "bad_garbage.cdr".to_string(),
            (0u8..64).map(|i| i.wrapping_mul(37) ^ 0x5A).collect(),
        ),
    ];
    for cut in [2, 5, 13, 20, good.len() / 2, good.len() - 1] {
        cases.push((format!("bad_truncated_{cut}.cdr"), good[..cut].to_vec()));
    }
    cases
}

#[test]
fn speed_bump_corpus_replays() {
    let dir = corpus_dir();
    if std::env::var_os("REGENERATE_CORPUS").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for (name, bytes) in corpus_cases() {
            std::fs::write(dir.join(name), bytes).unwrap();
        }
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/corpus/speed_bump (REGENERATE_CORPUS=1 makes it)")
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 10, "corpus too small: {files:?}");
    let node = NodeConfig::default();
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let bytes = std::fs::read(&path).unwrap();
        let decoded = decode_speed_bump(&bytes);
        let validated = decoded.as_ref().map(|b| validate(b, &node));
        if name.starts_with("valid_") {
            assert!(matches!(validated, Ok(Ok(_))), "{name}: {validated:?}");
        } else if name.starts_with("reject_") {
            assert!(matches!(validated, Ok(Err(_))), "{name}: {validated:?}");
        } else if name.starts_with("bad_") {
            assert!(decoded.is_err(), "{name}: decoded {decoded:?}");
        }
    }
}

fn encapsulation() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        Just(vec![0x00, 0x01, 0x00, 0x00]),
        Just(vec![0x00, 0x00, 0x00, 0x00]),
        Just(vec![0x00, 0x03, 0x00, 0x00]), // PL_CDR_LE: accepted by the adapter
        proptest::collection::vec(any::<u8>(), 0..4),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn speed_bump_bytes_never_panic(head in encapsulation(), body in proptest::collection::vec(any::<u8>(), 0..160)) {
        let bytes = [head, body].concat();
        if let Ok(b) = decode_speed_bump(&bytes) {
            let _ = validate(&b, &NodeConfig::default());
        }
    }

    #[test]
    fn damaged_speed_bumps_never_panic(cut in 0usize..120, flips in proptest::collection::vec((0usize..120, any::<u8>()), 0..6)) {
        let mut bytes = cdr::encode(&bump(3)).unwrap();
        for (at, x) in flips {
            let n = bytes.len();
            bytes[at % n] ^= x;
        }
        bytes.truncate(cut.min(bytes.len()));
        if let Ok(b) = decode_speed_bump(&bytes) {
            let _ = validate(&b, &NodeConfig::default());
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2b. The safety invariant over random detections and random parameters.

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => 0.0..1.0f64,
        2 => -1.0..60.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => any::<f64>(),
    ]
}

prop_compose! {
    fn any_bump()(id in 0u32..4, shape in 0u8..4, height in 0.005..0.1f64, width in 0.1..1.5f64,
                  spacing in 0.0..2.0f64, count in 0u32..4, distance in -1.0..60.0f64,
                  ego_speed in 0.0..30.0f64, confidence in 0.0f32..1.0,
                  garbage in proptest::option::weighted(0.15, (0usize..4, any_f64()))) -> SpeedBump {
        let mut b = SpeedBump { id, shape, height, width, spacing, count, distance, ego_speed, confidence, ..SpeedBump::default() };
        if let Some((field, v)) = garbage {
            match field { 0 => b.height = v, 1 => b.width = v, 2 => b.distance = v, _ => b.ego_speed = v }
        }
        b
    }
}

prop_compose! {
    /// Random but valid parameters: the box, the road limit, the fallback rule (which may lie
    /// outside the box), budgets from tiny to ample.
    fn any_config()(v_min in 0.2..5.0f64, v_span in 0.0..20.0f64, limit in 0.2..30.0f64,
                    c_min in 50.0..1500.0f64, c_span in 0.0..2500.0f64,
                    fallback_v in 0.01..50.0f64, fallback_c in 1.0..10_000.0f64,
                    first_budget in 0.001..0.5f64, budget in 0.001..1.0f64, seed in any::<u64>()) -> Config {
        let mut c = small_config();
        c.bounds = Bounds {
            speed_mps: Range::new(v_min, v_min + v_span),
            damping_front_ns_per_m: Range::new(c_min, c_min + c_span),
            damping_rear_ns_per_m: Range::new(c_min, c_min + 0.7 * c_span),
        };
        c.node.road_speed_limit_mps = limit.max(v_min);
        c.node.fallback_speed_mps = fallback_v;
        c.node.fallback_damping_ns_per_m = fallback_c;
        c.node.first_advice_budget_s = first_budget;
        c.node.optimisation_budget_s = budget;
        c.optimiser.seed = seed;
        c
    }
}

fn assert_safe(a: &SpeedAdvisory, c: &Config) -> Result<(), TestCaseError> {
    let floats = [
        a.speed,
        a.damping_front,
        a.damping_rear,
        a.objective,
        a.improvement,
        a.rms_body_displacement_m,
        a.rms_deflection_front_m,
        a.rms_deflection_rear_m,
        a.rms_tyre_load_front_n,
        a.rms_tyre_load_rear_n,
        a.rms_body_acceleration_mps2,
        a.distance_to_bump,
        a.required_deceleration,
        a.compute_time,
    ];
    prop_assert!(floats.iter().all(|x| !x.is_nan()), "NaN in {:?}", a);
    if a.status == SpeedAdvisory::STATUS_REJECTED {
        prop_assert_eq!((a.speed, a.damping_front, a.damping_rear), (0.0, 0.0, 0.0));
        return Ok(());
    }
    let b = &c.bounds;
    let top = c.node.road_speed_limit_mps.min(b.speed_mps.max);
    prop_assert!(
        a.speed >= b.speed_mps.min && a.speed <= top,
        "speed {} outside [{}, {}]: {:?}",
        a.speed,
        b.speed_mps.min,
        top,
        a
    );
    prop_assert!(
        b.damping_front_ns_per_m.min <= a.damping_front
            && a.damping_front <= b.damping_front_ns_per_m.max,
        "{:?}",
        a
    );
    prop_assert!(
        b.damping_rear_ns_per_m.min <= a.damping_rear
            && a.damping_rear <= b.damping_rear_ns_per_m.max,
        "{:?}",
        a
    );
    prop_assert!(a.required_deceleration >= 0.0);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn every_advisory_is_within_the_bounds_and_limit(
        config in any_config(),
        events in proptest::collection::vec((any_bump(), 0.0..0.3f64, 0usize..3), 1..5),
    ) {
        let mut advisor = Advisor::new(settings(&config));
        let mut now = 0.0;
        let mut out = Vec::new();
        for (b, dt, jobs) in events {
            now += dt;
            out.extend(advisor.on_detection(&b, now, Time::default()));
            out.extend(advisor.overdue(now));
            for _ in 0..jobs {
                let Some(job) = advisor.next_job(now) else { break };
                let result = job.run();
                now += 0.05;
                out.extend(advisor.complete(result, now, 0.05));
                out.extend(advisor.overdue(now));
            }
        }
        // Run out the rest (bounded), so that OPTIMAL and budget-stopped advice are seen too.
        for _ in 0..12 {
            let Some(job) = advisor.next_job(now) else { break };
            let result = job.run();
            now += 0.1;
            out.extend(advisor.complete(result, now, 0.1));
            out.extend(advisor.overdue(now));
        }
        for a in &out {
            assert_safe(a, &config)?;
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2c. ROS arguments and MCAP replay input never panic.

fn ros_token() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("--ros-args".to_string()),
        Just("--".to_string()),
        Just("-p".to_string()),
        Just("--param".to_string()),
        Just("-r".to_string()),
        Just("--remap".to_string()),
        Just("--params-file".to_string()),
        Just("--log-level".to_string()),
        Just("-e".to_string()),
        Just("--disable-rosout-logs".to_string()),
        Just("node.max_count:=5".to_string()),
        Just("speed_advisor:node.max_height_m:=0.2".to_string()),
        Just("__node:=other".to_string()),
        Just("__ns:=/car".to_string()),
        Just(":=".to_string()),
        Just("a:b:c:=[1,".to_string()),
        Just("bounds.speed_min_mps:=1e309".to_string()),
        "[-_:=a-z./\\[\\]0-9]{0,16}",
        "(?s).{0,10}",
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn ros_arguments_never_panic(args in proptest::collection::vec(ros_token(), 0..10)) {
        if let Ok(parsed) = RosArgs::parse(&args, "speed_advisor") {
            let name = parsed.node_name("speed_advisor").to_string();
            let _ = parsed.apply(&Config::default(), &name);
            let _ = parsed.remap_topic("speed_bump", parsed.namespace.as_deref().unwrap_or("/"));
        }
    }

    #[test]
    fn mcap_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300), magic in any::<bool>()) {
        let bytes = if magic { [b"\x89MCAP0\r\n".to_vec(), bytes].concat() } else { bytes };
        if let Ok(contents) = read_log_bytes(&bytes) {
            let _ = contents.speed_bumps();
            let _ = contents.advisories();
            let _ = contents.parameters();
        }
    }

    #[test]
    fn damaged_run_logs_never_panic(cut in 0usize..4000, flips in proptest::collection::vec((0usize..4000, any::<u8>()), 0..4)) {
        let mut bytes = small_run_log().to_vec();
        for (at, x) in flips {
            let n = bytes.len();
            bytes[at % n] ^= x;
        }
        bytes.truncate(cut.min(bytes.len()));
        if let Ok(contents) = read_log_bytes(&bytes) {
            let _ = contents.speed_bumps();
            let _ = contents.advisories();
        }
    }
}

/// A finished run log with a few messages, made once.
fn small_run_log() -> &'static [u8] {
    static LOG: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    LOG.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let options = RunLogOptions {
            dir: tmp.path().to_path_buf(),
            ..RunLogOptions::default()
        };
        let mut log = RunLog::create(&options, &parameters_of(&Config::default()), T0_NS).unwrap();
        for i in 0..3 {
            log.write_bump(&bump(i), T0_NS + u64::from(i)).unwrap();
            log.flush().unwrap();
        }
        let files = log.finish().unwrap();
        std::fs::read(&files[0]).unwrap()
    })
}

// ---------------------------------------------------------------------------------------
// 3. Parameters: start-up errors through the binary, runtime refusals.

/// Runs `speed-advisor run ARGS`, bounded in time; returns (exit code, stderr, duration).
fn run_binary(args: &[&str]) -> (Option<i32>, String, Duration) {
    let t0 = Instant::now();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_speed-advisor"))
        .arg("run")
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code(), err, t0.elapsed());
        }
        if t0.elapsed() > Duration::from_secs(10) {
            // It started (touched DDS): the test fails, and must not leave it running.
            child.kill().ok();
            child.wait().ok();
            return (None, "still running after 10 s".into(), t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn bad_parameters_stop_the_start_naming_the_parameter() {
    let tmp = tempfile::tempdir().unwrap();
    let file = |name: &str, text: &str| {
        let p = tmp.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().to_string()
    };
    let unknown_file = file(
        "unknown.yaml",
        "speed_advisor:\n  ros__parameters:\n    node:\n      max_heigth_m: 0.2\n",
    );
    let type_file = file(
        "type.yaml",
        "/**:\n  ros__parameters:\n    node:\n      max_count: many\n",
    );
    let range_file = file(
        "range.yaml",
        "speed_advisor:\n  ros__parameters:\n    optimiser:\n      population: 1\n",
    );
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--ros-args", "-p", "foo:=1"], "foo"),
        (
            vec!["--ros-args", "-p", "node.max_height_m:=high"],
            "node.max_height_m",
        ),
        (
            vec!["--ros-args", "-p", "node.max_height_m:=-0.1"],
            "node.max_height_m",
        ),
        (
            vec!["--ros-args", "-p", "node.max_count:=1.5"],
            "node.max_count",
        ),
        (
            vec!["--ros-args", "-p", "node.max_tracks:=-3"],
            "node.max_tracks",
        ),
        (
            vec!["--ros-args", "-p", "node.road_speed_limit_mps:=0.1"],
            "node.road_speed_limit_mps",
        ),
        (
            vec![
                "--ros-args",
                "-p",
                "bounds.damping_front_min_ns_per_m:=200.0",
                "-p",
                "bounds.speed_max_mps:=0.1",
            ],
            "bounds.speed_max_mps",
        ),
        (
            vec![
                "--ros-args",
                "-p",
                "bounds.speed_min_mps:=3.0",
                "-p",
                "bounds.speed_max_mps:=2.9",
            ],
            "'bounds.speed_max_mps', 'bounds.speed_min_mps'",
        ),
        (
            vec!["--ros-args", "--params-file", &unknown_file],
            "node.max_heigth_m",
        ),
        (
            vec!["--ros-args", "--params-file", &type_file],
            "node.max_count",
        ),
        (
            vec!["--ros-args", "--params-file", &range_file],
            "optimiser.population",
        ),
        (
            vec!["--ros-args", "--params-file", "/nonexistent/p.yaml"],
            "/nonexistent/p.yaml",
        ),
        (vec!["--ros-args", "--bogus"], "--bogus"),
    ];
    for (args, name) in cases {
        let (code, err, took) = run_binary(&args);
        assert!(
            matches!(code, Some(c) if c != 0),
            "{args:?}: exit {code:?}; {err}"
        );
        assert!(
            err.contains(name),
            "{args:?}: stderr does not name {name}: {err}"
        );
        assert!(took < Duration::from_secs(5), "{args:?}: took {took:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// What the parameter services call (ros2-client's validator, then the set action): a
    /// refused change names the parameter and the configuration in force is left as it was.
    #[test]
    fn refused_runtime_changes_keep_the_old_value(index in 0..PARAMETERS.len(), value in prop_oneof![
        any::<bool>().prop_map(ros2_client::ParameterValue::Boolean),
        any::<i64>().prop_map(ros2_client::ParameterValue::Integer),
        any_f64().prop_map(ros2_client::ParameterValue::Double),
        "[a-z_/]{0,8}".prop_map(ros2_client::ParameterValue::String),
        proptest::collection::vec(any::<u8>(), 0..3).prop_map(ros2_client::ParameterValue::ByteArray),
    ]) {
        let name = PARAMETERS[index].name;
        let shared = Mutex::new(Config::default());
        let before = shared.lock().unwrap().clone();
        let outcome = {
            let mut config = shared.lock().unwrap();
            check_change(&config, name, &value).map(|next| *config = next)
        };
        match outcome {
            Err(reason) => {
                prop_assert!(reason.contains(name), "'{}' does not name {}", reason, name);
                prop_assert_eq!(&*shared.lock().unwrap(), &before);
            }
            Ok(()) => {
                let config = shared.lock().unwrap().clone();
                prop_assert!(speed_advisor::node::settings_of(&config).is_ok());
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// 4. Faults.

#[test]
fn unwritable_log_directory_is_reported_and_logging_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    // A file where the directory should be: nothing can be created under it.
    let blocker = tmp.path().join("runlogs");
    std::fs::write(&blocker, "not a directory").unwrap();
    let options = RunLogOptions {
        dir: blocker.join("inner"),
        ..RunLogOptions::default()
    };
    let (mut recorder, event) = Recorder::new(
        Some(options.clone()),
        parameters_of(&Config::default()),
        T0_NS,
    );
    let Some(Event::Failed(cause)) = event else {
        panic!("no failure reported: {event:?}")
    };
    assert!(cause.contains("runlogs"), "{cause}");
    let status = recorder.status();
    assert_eq!(status.level, DiagnosticStatus::ERROR);
    assert!(status.message.contains("runlogs"), "{}", status.message);
    // Messages meanwhile are dropped and counted, nothing panics, the fault is said once.
    for i in 0..5 {
        assert_eq!(
            recorder.record(T0_NS + i, "record a SpeedBump", |l| l
                .write_bump(&bump(1), T0_NS)),
            None
        );
    }
    // The run log has its own thread: wait (bounded) until it has taken the queue.
    let idle = Duration::from_secs(10);
    assert!(recorder.wait_idle(idle));
    assert_eq!(recorder.lost(), 5);
    assert_eq!(
        recorder.tick(T0_NS + RETRY_INTERVAL_NS / 2),
        None,
        "no retry before the interval"
    );
    assert!(recorder.wait_idle(idle));
    assert_eq!(recorder.poll_event(), None);
    assert!(!recorder.is_logging());
    // Still blocked at the retry: still down, not reported again.
    assert_eq!(recorder.tick(T0_NS + RETRY_INTERVAL_NS), None);
    assert!(recorder.wait_idle(idle));
    assert_eq!(recorder.poll_event(), None);
    assert!(!recorder.is_logging());
    // The fault goes away: the next retry resumes logging.
    std::fs::remove_file(&blocker).unwrap();
    let now = T0_NS + 3 * RETRY_INTERVAL_NS;
    // The writer thread reports the new file once it has opened it: the tick itself may
    // already return the event (a fast thread), else it comes later; wait for it, bounded.
    let mut event = recorder.tick(now);
    assert!(recorder.wait_idle(idle));
    let deadline = std::time::Instant::now() + idle;
    if event.is_none() {
        event = recorder.poll_event();
    }
    while event.is_none() && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(5));
        event = recorder.poll_event();
    }
    assert!(matches!(event, Some(Event::Resumed(_))), "{event:?}");
    assert_eq!(recorder.status().level, DiagnosticStatus::OK);
    for i in 0..3 {
        assert_eq!(
            recorder.record(now + i, "record a SpeedBump", |l| l
                .write_bump(&bump(i as u32), now + i)),
            None
        );
    }
    let files = recorder.finish().unwrap();
    let bumps = read_log(&files[0]).unwrap().speed_bumps().unwrap();
    assert_eq!(bumps.len(), 3);
}

#[test]
fn fallback_arrives_within_the_deadline_while_the_optimiser_runs() {
    // The node's arrangement: a worker runs the job unlocked, a 10 ms timer calls overdue().
    let mut c = small_config();
    // A first job far beyond the first budget: a big initial population on a fine step and
    // a long horizon (with 5 s, session 15's kernels finished it as the fallback came due).
    c.simulation.dt_s = 0.0005;
    c.simulation.horizon_s = 120.0;
    c.optimiser.population = 200;
    c.node.first_advice_budget_s = 0.05;
    let s = settings(&c);
    let advisor = Arc::new(Mutex::new(Advisor::new(s)));
    let origin = Instant::now();
    let now = move || origin.elapsed().as_secs_f64();
    advisor.lock().unwrap().on_detection(
        &SpeedBump {
            count: 0,
            ..bump(4)
        },
        now(),
        Time::default(),
    );
    let job = advisor.lock().unwrap().next_job(now()).unwrap();
    let worker = std::thread::spawn(move || job.run());
    let mut fallback = None;
    while fallback.is_none() && now() < 2.0 {
        std::thread::sleep(Duration::from_millis(10));
        fallback = advisor
            .lock()
            .unwrap()
            .overdue(now())
            .into_iter()
            .next()
            .map(|a| (a, now()));
    }
    let (a, at) = fallback.expect("a FALLBACK");
    assert!(
        !worker.is_finished(),
        "the job should still be running: make it heavier"
    );
    assert_eq!(a.status, SpeedAdvisory::STATUS_FALLBACK);
    assert!(
        a.reason.contains("node.first_advice_budget_s"),
        "{}",
        a.reason
    );
    assert!(at < 0.05 + 0.05, "FALLBACK at {at} s, deadline 0.05 s");
    assert_safe(&a, &c).unwrap();
    let result = worker.join().unwrap();
    let out = advisor.lock().unwrap().complete(result, now(), 0.0);
    // The optimised advice follows the FALLBACK.
    assert!(
        !out.is_empty()
            && out.iter().all(|a| matches!(
                a.status,
                SpeedAdvisory::STATUS_PROVISIONAL | SpeedAdvisory::STATUS_OPTIMAL
            )),
        "{out:?}"
    );
    assert!(advisor.lock().unwrap().stats().deadline_misses >= 1);
}

#[test]
fn refinement_over_its_budget_stops_with_a_reason() {
    let mut c = small_config();
    c.optimiser.generations = 1000;
    c.node.optimisation_budget_s = 0.01;
    let mut advisor = Advisor::new(settings(&c));
    advisor.on_detection(&bump(5), 0.0, Time::default());
    let mut now = 0.0;
    let mut out = Vec::new();
    while let Some(job) = advisor.next_job(now) {
        let r = job.run();
        now += 0.02;
        out.extend(advisor.complete(r, now, 0.02));
        assert!(now < 1.0, "refinement did not stop");
    }
    let last = out.last().expect("advice");
    assert_eq!(last.status, SpeedAdvisory::STATUS_PROVISIONAL);
    assert!(
        last.reason.contains("node.optimisation_budget_s"),
        "{}",
        last.reason
    );
    assert!(!advisor.has_work());
}

#[test]
fn warm_start_cache_survives_a_restart_even_after_kill_9() {
    let c = small_config();
    let tmp = tempfile::tempdir().unwrap();
    let options = RunLogOptions {
        dir: tmp.path().to_path_buf(),
        ..RunLogOptions::default()
    };
    // An older run, with another solution: only the newest run counts.
    let mut old = RunLog::create(&options, &parameters_of(&c), T0_NS - 3_600_000_000_000).unwrap();
    old.write_bump(
        &SpeedBump {
            shape: SpeedBump::SHAPE_HALF_SINE,
            ..bump(1)
        },
        T0_NS - 3_000_000_000_000,
    )
    .unwrap();
    old.finish().unwrap();
    // The previous run: solve bump 1 for real and log it as the node does.
    let mut advisor = Advisor::new(settings(&c));
    let mut log = RunLog::create(&options, &parameters_of(&c), T0_NS).unwrap();
    let mut t = T0_NS;
    log.write_bump(&bump(1), t).unwrap();
    advisor.on_detection(&bump(1), 0.0, Time::default());
    let mut now = 0.0;
    let mut last = None;
    while let Some(job) = advisor.next_job(now) {
        let r = job.run();
        now += 0.01;
        for a in advisor.complete(r, now, 0.01) {
            t += 1_000_000;
            log.write_advisory(&a, t).unwrap();
            last = Some(a);
        }
    }
    let last = last.unwrap();
    assert_eq!(last.status, SpeedAdvisory::STATUS_OPTIMAL);
    log.write_advisory(
        &SpeedAdvisory {
            bump_id: 1,
            status: SpeedAdvisory::STATUS_REJECTED,
            ..SpeedAdvisory::default()
        },
        t + 1,
    )
    .unwrap();
    // A FALLBACK is no solution either, whatever its point.
    log.write_advisory(
        &SpeedAdvisory {
            bump_id: 1,
            status: SpeedAdvisory::STATUS_FALLBACK,
            speed: last.speed * 0.5,
            damping_front: last.damping_front,
            damping_rear: last.damping_rear,
            ..SpeedAdvisory::default()
        },
        t + 2,
    )
    .unwrap();
    log.flush().unwrap();
    // kill -9: the process vanishes without finishing the file (no summary, no footer).
    std::mem::forget(log);

    let files = newest_run_files(tmp.path(), &options.prefix);
    assert_eq!(files.len(), 1, "{files:?}");
    let entries = cache_from_run_logs(&files, &c.node);
    assert_eq!(entries.len(), 1, "{entries:?}");
    assert_eq!(entries[0].road, validate(&bump(1), &c.node).unwrap());
    assert_eq!(
        entries[0].points[0].speed_mps, last.speed,
        "the last optimised advice, not the REJECTED or FALLBACK one"
    );
    // The restarted node: a similar bump is warm-started at once.
    let mut restarted = Advisor::new(settings(&c));
    restarted.warm_cache(entries);
    restarted.on_detection(
        &SpeedBump {
            height: 0.016,
            ..bump(9)
        },
        0.0,
        Time::default(),
    );
    let job = restarted.next_job(0.0).unwrap();
    let out = restarted.complete(job.run(), 0.01, 0.01);
    // (The first job may be the one-evaluation preview of the nearest solution: the advice
    // says it is warm either way.)
    assert!(out[0].warm_started, "{:?}", out[0]);
    // Nothing readable: no entries, no error.
    assert!(cache_from_run_logs(&[tmp.path().join("missing.mcap")], &c.node).is_empty());
    assert!(newest_run_files(&tmp.path().join("nope"), "speed_advisor").is_empty());
}
