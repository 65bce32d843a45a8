//! MCAP run logs: CDR bytes, schema text, write -> read round trip, rotation, flushing,
//! crash survival and recovery.

use speed_advisor::bag::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
use speed_advisor::bag::metadata::offered_qos_profiles;
use speed_advisor::bag::schema::{self, Channel, DELIMITER};
use speed_advisor::bag::{
    cdr, info, parameters_of, read_log, recover, BagError, RunLog, RunLogOptions,
    PARAMETERS_METADATA, ROSBAG2_METADATA,
};
use speed_advisor::msgs::{Header, OptimiserTrace, SpeedAdvisory, SpeedBump, Time};
use speed_advisor::params::Config;
use std::path::{Path, PathBuf};

/// 2023-11-14T22:13:20Z, the start of every test run (ns).
const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;

fn header(t_ns: u64) -> Header {
    Header {
        stamp: Time {
            sec: (t_ns / 1_000_000_000) as i32,
            nanosec: (t_ns % 1_000_000_000) as u32,
        },
        frame_id: "base_link".to_string(),
    }
}

fn bump(i: u32, t_ns: u64) -> SpeedBump {
    SpeedBump {
        header: header(t_ns),
        id: i,
        shape: (i % 3) as u8,
        height: 0.01 + 0.0001 * f64::from(i),
        width: 0.5 + 0.01 * f64::from(i),
        spacing: 0.75,
        ramp: 0.125,
        count: i % 7,
        distance: 80.0 - f64::from(i) * 0.1,
        ego_speed: 13.9,
        confidence: 0.5 + (i % 5) as f32 * 0.1,
    }
}

fn advisory(i: u32, t_ns: u64) -> SpeedAdvisory {
    SpeedAdvisory {
        header: header(t_ns),
        bump_id: i,
        status: (i % 4) as u8,
        speed: 4.74 + f64::from(i) * 1e-3,
        damping_front: 1997.0 - f64::from(i),
        damping_rear: 1575.0 + f64::from(i),
        objective_mode: (i % 2) as u8,
        objective: 0.81,
        paper_objective: 0.82,
        improvement: 0.18,
        rms_body_displacement_m: 1.5e-3,
        rms_deflection_front_m: 2.5e-3,
        rms_deflection_rear_m: 3.5e-3,
        rms_tyre_load_front_n: 401.5,
        rms_tyre_load_rear_n: 352.25,
        rms_body_acceleration_mps2: 0.93,
        wheel_lift: i.is_multiple_of(2),
        metrics_computed: !i.is_multiple_of(3),
        worst_mtvv_mps2: 1.25 + f64::from(i) * 1e-2,
        worst_vdv_mps1_75: 2.5,
        min_tyre_load_ratio: 0.375,
        max_deflection_m: 0.03125,
        feasible: !i.is_multiple_of(5),
        limited_by: (i % 7) as u8,
        distance_to_bump: 42.0,
        required_deceleration: 0.8,
        generations: i * 2,
        evaluations: i * 60,
        compute_time: 0.0125,
        warm_started: i % 3 == 1,
        // Odd and even lengths, and non-ASCII, to exercise string padding.
        reason: "é".repeat((i % 4) as usize) + &"x".repeat(i as usize % 5),
    }
}

fn trace(i: u32, t_ns: u64) -> OptimiserTrace {
    OptimiserTrace {
        header: header(t_ns),
        bump_id: i / 5,
        generation: i,
        best_affinity: 1.0 + f64::from(i) * 0.01,
        best_speed: 4.0,
        best_damping_front: 2000.0,
        best_damping_rear: 1500.0,
        mean_affinity: 0.9,
        evaluations: i * 30,
    }
}

fn diagnostics(i: u32, t_ns: u64) -> DiagnosticArray {
    DiagnosticArray {
        header: header(t_ns),
        status: vec![
            DiagnosticStatus {
                level: DiagnosticStatus::WARN,
                name: "speed_advisor: optimiser".into(),
                message: format!("late {i}"),
                hardware_id: String::new(),
                values: vec![
                    KeyValue {
                        key: "a".into(),
                        value: "1".into(),
                    },
                    KeyValue {
                        key: "bb".into(),
                        value: i.to_string(),
                    },
                ],
            },
            DiagnosticStatus {
                level: DiagnosticStatus::OK,
                name: "io".into(),
                ..Default::default()
            },
        ],
    }
}

fn options(dir: &Path) -> RunLogOptions {
    RunLogOptions {
        dir: dir.to_path_buf(),
        ..RunLogOptions::default()
    }
}

fn params() -> Vec<(String, String)> {
    parameters_of(&Config::default())
}

/// Little-endian CDR layout of a SpeedBump, byte by byte, from the XCDR1 rules: offsets
/// relative to the body start, each primitive aligned to its size, strings as
/// uint32 length (with NUL) + bytes + NUL.
#[test]
fn cdr_bytes_of_a_speed_bump_match_the_hand_layout() {
    let msg = SpeedBump {
        header: Header {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789,
            },
            frame_id: "base_link".into(),
        },
        id: 7,
        shape: SpeedBump::SHAPE_HALF_SINE,
        height: 0.015,
        width: 0.5,
        spacing: 0.5,
        ramp: 0.0,
        count: 6,
        distance: 35.25,
        ego_speed: 13.9,
        confidence: 0.875,
    };
    let mut want: Vec<u8> = vec![0x00, 0x01, 0x00, 0x00]; // CDR_LE encapsulation
    want.extend(1_700_000_000i32.to_le_bytes()); // body 0: stamp.sec
    want.extend(123_456_789u32.to_le_bytes()); // 4: stamp.nanosec
    want.extend(10u32.to_le_bytes()); // 8: frame_id length, 9 chars + NUL
    want.extend(b"base_link\0"); // 12..22
    want.extend([0, 0]); // 22: pad to 24
    want.extend(7u32.to_le_bytes()); // 24: id
    want.push(1); // 28: shape
    want.extend([0, 0, 0]); // 29: pad to 32
    for v in [0.015f64, 0.5, 0.5, 0.0] {
        want.extend(v.to_le_bytes()); // 32, 40, 48, 56: height, width, spacing, ramp
    }
    want.extend(6u32.to_le_bytes()); // 64: count
    want.extend([0, 0, 0, 0]); // 68: pad to 72
    want.extend(35.25f64.to_le_bytes()); // 72: distance
    want.extend(13.9f64.to_le_bytes()); // 80: ego_speed
    want.extend(0.875f32.to_le_bytes()); // 88: confidence; body is 92 bytes
    assert_eq!(want.len(), 96);
    let got = cdr::encode(&msg).unwrap();
    assert_eq!(got, want);
    assert_eq!(cdr::decode::<SpeedBump>(&got).unwrap(), msg);
}

/// The tail of a SpeedAdvisory: bool, f64 after a bool, and the string at the end.
#[test]
fn cdr_bytes_of_a_speed_advisory_tail_match_the_hand_layout() {
    let msg = SpeedAdvisory {
        header: Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: String::new(),
        },
        objective_mode: SpeedAdvisory::OBJECTIVE_PAPER,
        feasible: true,
        limited_by: SpeedAdvisory::LIMITED_BY_INFEASIBLE,
        worst_mtvv_mps2: 1.5,
        warm_started: true,
        reason: "ab".into(),
        compute_time: 0.25,
        ..Default::default()
    };
    let got = cdr::encode(&msg).unwrap();
    // Body: sec 0, nanosec 4, frame_id len 8 (=1) + NUL at 12, bump_id at 16, status at 20,
    // speed and dampings at 24..48, objective_mode 48, 9 f64 at 56..128 (objective .. rms),
    // wheel_lift 128, metrics_computed 129, 4 f64 at 136..168 (worst_mtvv first), feasible
    // 168, limited_by 169, distance_to_bump 176, required_deceleration 184, generations 192,
    // evaluations 196, compute_time 200, warm_started 208, reason length at 212 (=3), "ab\0"
    // at 216..219.
    let body = &got[4..];
    assert_eq!(body.len(), 219);
    assert_eq!(&body[8..13], &[1, 0, 0, 0, 0]);
    assert_eq!(body[48], 1);
    assert_eq!(&body[136..144], &1.5f64.to_le_bytes());
    assert_eq!(&body[168..170], &[1, 5]);
    assert_eq!(&body[200..208], &0.25f64.to_le_bytes());
    assert_eq!(body[208], 1);
    assert_eq!(&body[209..212], &[0, 0, 0]);
    assert_eq!(&body[212..216], &3u32.to_le_bytes());
    assert_eq!(&body[216..], b"ab\0");
    assert_eq!(cdr::decode::<SpeedAdvisory>(&got).unwrap(), msg);
}

#[test]
fn schema_text_is_rosbag2_layout() {
    let text = schema::definition(SpeedBump::TYPE_NAME).unwrap();
    let root =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("msg/SpeedBump.msg"))
            .unwrap();
    assert!(text.starts_with(&root), "root text first");
    assert_eq!(DELIMITER, "=".repeat(80));
    let header_at = text
        .find(&format!("\n{DELIMITER}\nMSG: std_msgs/Header\n"))
        .expect("Header dependency");
    let time_at = text
        .find(&format!("\n{DELIMITER}\nMSG: builtin_interfaces/Time\n"))
        .expect("Time dependency");
    assert!(root.len() <= header_at && header_at < time_at);
    assert_eq!(text.matches(DELIMITER).count(), 2, "each dependency once");
    let diag = schema::definition(schema::DIAGNOSTIC_ARRAY).unwrap();
    for dep in [
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "diagnostic_msgs/DiagnosticStatus",
        "diagnostic_msgs/KeyValue",
    ] {
        assert_eq!(diag.matches(&format!("MSG: {dep}\n")).count(), 1, "{dep}");
    }
    for channel in Channel::ALL {
        let ty = channel.type_name();
        assert!(schema::definition(ty).is_some(), "{ty}");
    }
}

#[test]
fn round_trip_keeps_every_field() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = RunLog::create(&options(dir.path()), &params(), T0).unwrap();
    let n = 40u32;
    let (mut bumps, mut advs, mut traces, mut diags) = (vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let t = T0 + u64::from(i) * 100 * MS;
        bumps.push((t, bump(i, t)));
        advs.push((t + MS, advisory(i, t)));
        traces.push((t + 2 * MS, trace(i, t)));
        log.write_bump(&bumps.last().unwrap().1, t).unwrap();
        log.write_advisory(&advs.last().unwrap().1, t + MS).unwrap();
        log.write_trace(&traces.last().unwrap().1, t + 2 * MS)
            .unwrap();
        if i % 8 == 0 {
            diags.push((t + 3 * MS, diagnostics(i, t)));
            log.write_diagnostics(&diags.last().unwrap().1, t + 3 * MS)
                .unwrap();
        }
    }
    let files = log.finish().unwrap();
    assert_eq!(files.len(), 1);
    let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(name, "speed_advisor_20231114T221320Z_0.mcap");

    let contents = read_log(&files[0]).unwrap();
    assert!(contents.complete, "{:?}", contents.damage);
    assert_eq!(contents.damage, None);
    assert_eq!(contents.profile, "ros2");
    assert_eq!(contents.speed_bumps().unwrap(), bumps);
    assert_eq!(contents.advisories().unwrap(), advs);
    assert_eq!(contents.traces().unwrap(), traces);
    assert_eq!(
        contents
            .decode_topic::<DiagnosticArray>(schema::TOPIC_DIAGNOSTICS)
            .unwrap(),
        diags
    );
    // Schemas and channels as rosbag2 writes them.
    for kind in Channel::ALL {
        let (topic, ty) = (kind.default_topic(), kind.type_name());
        let channel = contents.channel(topic).unwrap_or_else(|| panic!("{topic}"));
        assert_eq!(channel.message_encoding, "cdr");
        assert_eq!(
            channel.metadata.get("offered_qos_profiles"),
            Some(&offered_qos_profiles(kind.qos())),
            "{topic}"
        );
        let schema = contents.schema_of(channel).unwrap();
        assert_eq!(schema.name, ty);
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(schema.data, schema::definition(ty).unwrap().into_bytes());
    }
    let recorded = contents.parameters().unwrap();
    assert_eq!(recorded.len(), params().len());
    for (name, value) in params() {
        assert_eq!(recorded.get(&name), Some(&value), "{name}");
    }
    // A type mismatch is refused, not misdecoded.
    assert!(matches!(
        contents.decode_topic::<SpeedBump>(schema::TOPIC_TRACE),
        Err(BagError::WrongType { .. })
    ));
    // Sequence numbers count per channel from 1.
    let seqs: Vec<u32> = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/speed_bump")
        .map(|m| m.sequence)
        .collect();
    assert_eq!(seqs, (1..=n).collect::<Vec<_>>());

    let summary = info(&files[0]).unwrap();
    assert_eq!(summary.messages, u64::from(3 * n) + diags.len() as u64);
    assert_eq!(
        summary.topics.iter().map(|t| t.count).collect::<Vec<_>>(),
        vec![40, 40, 5, 40]
    );
    assert!(
        (summary.duration_s() - 3.902).abs() < 1e-9,
        "last trace at 3.9 s + 2 ms"
    );
    let text = summary.to_string();
    assert!(text.contains("Topic: /speed_bump"), "{text}");
    assert!(text.contains("Count: 40"), "{text}");
}

/// Log with flushes at known places: returns the path, and after each flush the file size and
/// the number of messages then safe on disk. The log is leaked, not finished, as a kill -9
/// would leave it.
fn crashed_log(dir: &Path) -> (PathBuf, Vec<(u64, u64)>) {
    let mut opts = options(dir);
    opts.chunk_flush_interval_s = 0.5;
    let mut log = RunLog::create(&opts, &params(), T0).unwrap();
    let path = log.current_path().unwrap().to_path_buf();
    let mut marks = vec![(std::fs::metadata(&path).unwrap().len(), 0)];
    for i in 0..50u32 {
        let t = T0 + u64::from(i) * 100 * MS;
        log.write_bump(&bump(i, t), t).unwrap();
        log.write_advisory(&advisory(i, t), t).unwrap();
        let size = std::fs::metadata(&path).unwrap().len();
        if size != marks.last().unwrap().0 {
            marks.push((size, log.flushed_messages()));
        }
    }
    // Messages since the last flush are in the open chunk only: a crash loses them.
    assert!(log.messages() > log.flushed_messages());
    std::mem::forget(log);
    (path, marks)
}

#[test]
fn chunks_are_flushed_by_the_interval_and_survive_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let (path, marks) = crashed_log(dir.path());
    // Every 0.5 s of log time at 10 Hz: a chunk per 5 or 6 rounds.
    assert!(marks.len() >= 9, "{marks:?}");
    let contents = read_log(&path).unwrap();
    assert!(!contents.complete);
    let flushed = marks.last().unwrap().1;
    assert_eq!(contents.messages.len() as u64, flushed);
    // One chunk per flush, and the first one holding the schemas and channels.
    assert_eq!(contents.chunks, marks.len(), "{marks:?}");
    let bumps = contents.speed_bumps().unwrap();
    for (k, (t, b)) in bumps.iter().enumerate() {
        let i = k as u32;
        assert_eq!(*t, T0 + u64::from(i) * 100 * MS);
        assert_eq!(*b, bump(i, *t));
    }
    assert!(contents.parameters().is_some());
}

#[test]
fn recover_keeps_all_complete_chunks_of_a_truncated_file() {
    let dir = tempfile::tempdir().unwrap();
    let (path, marks) = crashed_log(dir.path());
    let whole = std::fs::read(&path).unwrap();
    // Cut inside each chunk, and at and just before the end of what each flush wrote (the
    // chunk is followed by its message indexes, which a reader does not need): what
    // survives is what was flushed before the cut.
    for window in marks.windows(2) {
        let ((size_a, flushed_a), (size_b, flushed_b)) = (window[0], window[1]);
        for (cut, want) in [
            (size_a + (size_b - size_a) / 2, flushed_a),
            (size_b, flushed_b),
            (size_b - 1, flushed_b),
        ] {
            let cut_path = dir.path().join(format!("cut_{cut}.mcap"));
            std::fs::write(&cut_path, &whole[..cut as usize]).unwrap();
            let damaged = read_log(&cut_path).unwrap();
            assert_eq!(damaged.messages.len() as u64, want, "cut at {cut}");
            let out = dir.path().join(format!("cut_{cut}.recovered.mcap"));
            let report = recover(&cut_path, &out).unwrap();
            assert_eq!(report.messages as u64, want);
            let recovered = read_log(&out).unwrap();
            assert!(recovered.complete, "cut at {cut}: {:?}", recovered.damage);
            assert_eq!(recovered.messages, damaged.messages);
            assert_eq!(recovered.schemas, damaged.schemas);
            assert_eq!(recovered.channels, damaged.channels);
            assert_eq!(recovered.metadata, damaged.metadata);
            assert_eq!(recovered.profile, "ros2");
            assert_eq!(info(&out).unwrap().messages, want);
        }
    }
    // Not even a header: not an MCAP file, and nothing to recover.
    let stub = dir.path().join("stub.mcap");
    std::fs::write(&stub, &whole[..12]).unwrap();
    assert!(matches!(read_log(&stub), Err(BagError::NotMcap { .. })));
    assert!(recover(&stub, &dir.path().join("stub.out.mcap")).is_err());
    assert!(!dir.path().join("stub.out.mcap").exists(), "no half output");
    // A recovered copy of a complete file is the same content.
    let full_dir = tempfile::tempdir().unwrap();
    let mut log = RunLog::create(&options(full_dir.path()), &params(), T0).unwrap();
    for i in 0..10u32 {
        log.write_bump(&bump(i, T0 + u64::from(i)), T0 + u64::from(i))
            .unwrap();
    }
    let file = log.finish().unwrap().remove(0);
    let out = full_dir.path().join("copy.mcap");
    let report = recover(&file, &out).unwrap();
    assert!(report.input_was_complete);
    assert_eq!(
        read_log(&out).unwrap().messages,
        read_log(&file).unwrap().messages
    );
    // Refuses to overwrite its input.
    assert!(recover(&file, &file).is_err());
}

#[test]
fn rotation_by_size() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path());
    opts.max_file_bytes = 24_000;
    let mut log = RunLog::create(&opts, &params(), T0).unwrap();
    let n = 400u32;
    for i in 0..n {
        let t = T0 + u64::from(i) * 10 * MS;
        log.write_bump(&bump(i, t), t).unwrap();
    }
    let files = log.finish().unwrap();
    assert!(files.len() >= 3, "{files:?}");
    let mut all = Vec::new();
    for (k, file) in files.iter().enumerate() {
        assert!(
            file.to_string_lossy().ends_with(&format!("_{k}.mcap")),
            "{}",
            file.display()
        );
        let contents = read_log(file).unwrap();
        assert!(contents.complete);
        assert!(
            contents.parameters().is_some(),
            "every file has the parameters"
        );
        assert_eq!(contents.schemas.len(), Channel::ALL.len());
        // The limit holds for the data; the summary repeats the schemas (a few kB).
        let data_bytes: u64 = contents
            .messages
            .iter()
            .map(|m| m.data.len() as u64 + 47)
            .sum();
        assert!(
            data_bytes <= opts.max_file_bytes,
            "{}: {data_bytes}",
            file.display()
        );
        assert!(std::fs::metadata(file).unwrap().len() <= opts.max_file_bytes + 16_384);
        all.extend(contents.speed_bumps().unwrap());
    }
    assert_eq!(all.len(), n as usize);
    for (i, (t, b)) in all.iter().enumerate() {
        assert_eq!(*b, bump(i as u32, *t));
    }
}

#[test]
fn rotation_by_duration() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path());
    opts.max_file_duration_s = 1.0;
    let mut log = RunLog::create(&opts, &params(), T0).unwrap();
    for i in 0..35u32 {
        let t = T0 + u64::from(i) * 100 * MS;
        log.write_advisory(&advisory(i, t), t).unwrap();
    }
    let files = log.finish().unwrap();
    assert_eq!(files.len(), 4, "3.4 s of messages in 1 s files");
    let counts: Vec<usize> = files
        .iter()
        .map(|f| read_log(f).unwrap().messages.len())
        .collect();
    assert_eq!(counts, vec![10, 10, 10, 5]);
    for f in &files {
        assert!(info(f).unwrap().duration_s() < 1.0);
    }
}

#[test]
fn flush_if_due_follows_the_callers_clock() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = RunLog::create(&options(dir.path()), &params(), T0).unwrap();
    log.write_bump(&bump(1, T0), T0).unwrap();
    assert!(!log.flush_if_due(T0 + 999 * MS).unwrap());
    assert_eq!(log.flushed_messages(), 0);
    assert!(log.flush_if_due(T0 + 1000 * MS).unwrap());
    assert_eq!(log.flushed_messages(), 1);
    assert!(
        !log.flush_if_due(T0 + 5000 * MS).unwrap(),
        "nothing pending"
    );
    // The flushed message is readable while the log is still open.
    let path = log.current_path().unwrap().to_path_buf();
    assert_eq!(read_log(&path).unwrap().speed_bumps().unwrap().len(), 1);
    log.finish().unwrap();
}

#[test]
fn remapped_topics_are_recorded_and_found_by_type() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path());
    opts.topics.speed_bump = "/perception/bumps".into();
    opts.topics.speed_advisory = "/planning/advice".into();
    let mut log = RunLog::create(&opts, &params(), T0).unwrap();
    log.write_bump(&bump(3, T0), T0).unwrap();
    log.write_advisory(&advisory(3, T0), T0).unwrap();
    assert!(matches!(
        log.write_cdr(
            schema::TOPIC_SPEED_BUMP,
            &cdr::encode(&bump(1, T0)).unwrap(),
            T0
        ),
        Err(BagError::UnknownTopic(_))
    ));
    let file = log.finish().unwrap().remove(0);
    let contents = read_log(&file).unwrap();
    assert_eq!(contents.messages[0].topic, "/perception/bumps");
    assert_eq!(contents.speed_bumps().unwrap(), vec![(T0, bump(3, T0))]);
    assert_eq!(
        contents
            .decode_topic::<SpeedAdvisory>("/planning/advice")
            .unwrap(),
        vec![(T0, advisory(3, T0))]
    );
    // Two types on one topic is refused.
    opts.topics.trace = "/planning/advice".into();
    assert!(matches!(
        RunLog::create(&opts, &params(), T0),
        Err(BagError::InvalidOption(_))
    ));
}

#[test]
fn changed_parameters_are_recorded_and_carried_into_later_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = options(dir.path());
    opts.max_file_duration_s = 1.0;
    opts.sync_on_flush = true;
    let mut log = RunLog::create(&opts, &params(), T0).unwrap();
    log.write_bump(&bump(0, T0), T0).unwrap();
    let mut changed = params();
    changed[0].1 = "changed".to_string();
    log.set_parameters(&changed).unwrap();
    assert_eq!(
        log.flushed_messages(),
        1,
        "the open chunk is written before the metadata"
    );
    log.write_bump(&bump(1, T0 + 1500 * MS), T0 + 1500 * MS)
        .unwrap();
    let files = log.finish().unwrap();
    assert_eq!(files.len(), 2);
    // Per file: the rosbag2 record once, then each set of parameters in force.
    let names = |c: &speed_advisor::bag::LogContents| -> Vec<String> {
        c.metadata.iter().map(|m| m.name.clone()).collect()
    };
    let first = read_log(&files[0]).unwrap();
    assert_eq!(
        names(&first),
        [ROSBAG2_METADATA, PARAMETERS_METADATA, PARAMETERS_METADATA]
    );
    assert_eq!(
        first.parameters().unwrap().get(&changed[0].0),
        Some(&"changed".to_string())
    );
    let second = read_log(&files[1]).unwrap();
    assert_eq!(names(&second), [ROSBAG2_METADATA, PARAMETERS_METADATA]);
    assert_eq!(
        second.parameters().unwrap().get(&changed[0].0),
        Some(&"changed".to_string())
    );
}

#[test]
fn run_log_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<RunLog>();
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    assert!(matches!(read_log(&junk), Err(BagError::NotMcap { .. })));
    assert!(matches!(
        read_log(&dir.path().join("missing.mcap")),
        Err(BagError::Io { .. })
    ));
    let mut opts = options(dir.path());
    opts.chunk_flush_interval_s = 0.0;
    assert!(matches!(
        RunLog::create(&opts, &params(), T0),
        Err(BagError::InvalidOption(_))
    ));
    let mut log = RunLog::create(&options(dir.path()), &params(), T0).unwrap();
    assert!(matches!(
        log.write_cdr("/nope", &[0, 1, 0, 0], T0),
        Err(BagError::UnknownTopic(_))
    ));
    // CDR without its encapsulation header is refused.
    assert!(matches!(
        log.write_diagnostics_cdr(&[7, 0, 0, 0, 0], T0),
        Err(BagError::Cdr(_))
    ));
    assert!(matches!(
        log.write_diagnostics_cdr(&[0, 1], T0),
        Err(BagError::Cdr(_))
    ));
    assert!(
        matches!(
            cdr::decode::<SpeedBump>(&[0, 1, 0, 0, 1]),
            Err(BagError::Cdr(_))
        ),
        "short body"
    );
    // A second run in the same second gets its own file.
    let other = RunLog::create(&options(dir.path()), &params(), T0).unwrap();
    assert_ne!(other.current_path(), log.current_path());
    assert_eq!(PARAMETERS_METADATA, "speed_advisor.parameters");
}
