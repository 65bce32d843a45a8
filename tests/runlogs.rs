//! Run logs as rosbag2 bag directories: rotation by size and duration and the retention
//! limit on a long synthetic run, metadata.yaml at rotation and finish, and its rebuild after
//! a crash.

use speed_advisor::bag::metadata::metadata_of_files;
use speed_advisor::bag::{
    bag_files, info, read_bag, read_log, recover_bag, reindex, BagMetadata, RunLog, RunLogOptions,
    METADATA_FILE,
};
use speed_advisor::msgs::{SpeedAdvisory, SpeedBump};
use std::path::{Path, PathBuf};

const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn bump(i: u32) -> SpeedBump {
    SpeedBump {
        id: i,
        height: 0.01 + 1e-5 * f64::from(i % 100),
        distance: 50.0,
        ..SpeedBump::default()
    }
}

fn advisory(i: u32) -> SpeedAdvisory {
    SpeedAdvisory {
        bump_id: i,
        speed: 4.0 + 1e-3 * f64::from(i % 100),
        reason: "x".repeat((i % 7) as usize),
        ..SpeedAdvisory::default()
    }
}

fn dir_size(path: &Path) -> u64 {
    speed_advisor::bag::retention::size_on_disk_bytes(path)
}

/// Writes `rounds` rounds (a bump and an advisory, 100 ms apart) from `start_ns`.
fn write_rounds(log: &mut RunLog, start_ns: u64, rounds: u32) -> u64 {
    let mut t = start_ns;
    for i in 0..rounds {
        t = start_ns + u64::from(i) * 100 * MS;
        log.write_bump(&bump(i), t).unwrap();
        log.write_advisory(&advisory(i), t + MS).unwrap();
    }
    t
}

#[test]
fn rotation_and_retention_hold_on_a_long_synthetic_run() {
    let tmp = tempfile::tempdir().unwrap();
    let max_file = 48 * 1024;
    let retention = 400 * 1024;
    let options = RunLogOptions {
        dir: tmp.path().to_path_buf(),
        max_file_bytes: max_file,
        max_file_duration_s: 60.0,
        retention_bytes: retention,
        ..RunLogOptions::default()
    };
    // Something that is not a run: never counted, never deleted.
    std::fs::write(tmp.path().join("notes.txt"), vec![b'n'; 100_000]).unwrap();
    // Three earlier runs of about 150 kB each, one hour apart.
    let mut old_runs = Vec::new();
    let unlimited = RunLogOptions {
        retention_bytes: 0,
        ..options.clone()
    };
    for k in 0..3u64 {
        let mut log = RunLog::create(&unlimited, &[], T0 + k * 3600 * S).unwrap();
        write_rounds(&mut log, T0 + k * 3600 * S, 1500);
        old_runs.push(log.run_dir().to_path_buf());
        log.finish().unwrap();
    }
    assert!(
        dir_size(tmp.path()) - 100_000 > retention,
        "the old runs pass the limit"
    );
    // The long run: two hours of simulated time at 10 Hz, in pieces.
    let start = T0 + 10 * 3600 * S;
    let mut log = RunLog::create(&options, &[], start).unwrap();
    let run_dir = log.run_dir().to_path_buf();
    let mut biggest_seen = 0;
    for hour in 0..2u64 {
        let mut t = start + hour * 3600 * S;
        for i in 0..36_000u32 {
            t = start + hour * 3600 * S + u64::from(i) * 100 * MS;
            log.write_bump(&bump(i), t).unwrap();
            if i % 10 == 0 {
                log.write_advisory(&advisory(i), t + MS).unwrap();
            }
            if i % 1000 == 0 {
                let total = dir_size(tmp.path()) - 100_000;
                biggest_seen = biggest_seen.max(total);
                // The open file, never deleted.
                assert!(log.current_path().unwrap().is_file());
            }
        }
        log.flush_if_due(t + 2 * S).unwrap();
    }
    let removed = log.removed().to_vec();
    let files = log.finish().unwrap();

    // The limit holds, up to the growth of one open file and its summary.
    assert!(
        biggest_seen <= retention + max_file + 16 * 1024,
        "directory reached {biggest_seen} bytes"
    );
    // At the last rotation the directory was within the limit; since then only the open file
    // grew (to its final size, summary included) and metadata.yaml was rewritten.
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    let grown = size(files.last().unwrap()) + size(&run_dir.join(METADATA_FILE));
    let end = dir_size(tmp.path()) - 100_000;
    assert!(
        end <= retention + grown,
        "directory ended at {end} bytes, over {retention} + {grown}"
    );
    // The old runs went first, oldest first, then the oldest files of this run.
    assert_eq!(
        &removed[..3],
        &old_runs[..],
        "{:?}",
        &removed[..5.min(removed.len())]
    );
    assert!(removed[3..]
        .iter()
        .all(|p| p.parent() == Some(run_dir.as_path())));
    assert!(old_runs.iter().all(|r| !r.exists()));
    assert!(tmp.path().join("notes.txt").is_file());
    // Every file rotated by size or duration.
    for f in &files {
        let i = info(f).unwrap();
        assert!(i.complete, "{f:?}");
        assert!(
            i.size_bytes <= max_file + 16 * 1024,
            "{f:?}: {}",
            i.size_bytes
        );
        assert!(i.duration_s() < 60.0, "{f:?}: {} s", i.duration_s());
    }
    // metadata.yaml lists exactly the files left, with the counts a scan finds.
    let metadata = BagMetadata::read(&run_dir).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        metadata
            .files
            .iter()
            .map(|f| f.path.clone())
            .collect::<Vec<_>>(),
        names
    );
    assert_eq!(bag_files(&run_dir).unwrap(), files);
    assert_eq!(metadata, metadata_of_files(&files).unwrap());
    let last = files.last().unwrap();
    let stem = run_dir.file_name().unwrap().to_string_lossy().into_owned();
    assert!(last
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with(&format!("{stem}_")));
}

#[test]
fn metadata_is_written_at_rotation_and_finish_and_rebuilt_after_a_crash() {
    let tmp = tempfile::tempdir().unwrap();
    let options = RunLogOptions {
        dir: tmp.path().to_path_buf(),
        max_file_duration_s: 10.0,
        ..RunLogOptions::default()
    };
    let mut log = RunLog::create(&options, &[], T0).unwrap();
    let run_dir = log.run_dir().to_path_buf();
    let name = run_dir.file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(name, "speed_advisor_20231114T221320Z");
    // No metadata before the first rotation.
    write_rounds(&mut log, T0, 50);
    assert!(!run_dir.join(METADATA_FILE).exists());
    // 25 s of rounds: files _0 (0..10 s), _1 (10..20 s), _2 open.
    write_rounds(&mut log, T0 + 5 * S, 200);
    let at_rotation = BagMetadata::read(&run_dir).unwrap();
    assert_eq!(
        at_rotation
            .files
            .iter()
            .map(|f| f.path.as_str())
            .collect::<Vec<_>>(),
        vec![format!("{name}_0.mcap"), format!("{name}_1.mcap")]
    );
    log.flush().unwrap();
    let open = log.current_path().unwrap().to_path_buf();
    let total = log.messages();
    // kill -9.
    std::mem::forget(log);
    assert!(!read_log(&open).unwrap().complete);
    let rebuilt = reindex(&run_dir).unwrap();
    assert_eq!(rebuilt.files.len(), 3);
    assert_eq!(rebuilt.message_count(), total);
    assert_eq!(BagMetadata::read(&run_dir).unwrap(), rebuilt);
    let counts: u64 = rebuilt.topics.iter().map(|t| t.message_count).sum();
    assert_eq!(counts, total);
    assert_eq!(rebuilt.starting_time_ns(), T0);
    assert_eq!(rebuilt.duration_ns(), 5 * S + 199 * 100 * MS + MS);
    // recover DIR makes every file complete and keeps the damaged original.
    let reports = recover_bag(&run_dir).unwrap();
    assert_eq!(reports.len(), 1);
    assert!(read_log(&open).unwrap().complete);
    let mut damaged = open.clone().into_os_string();
    damaged.push(".damaged");
    assert!(PathBuf::from(damaged).is_file());
    assert_eq!(BagMetadata::read(&run_dir).unwrap(), rebuilt);
    // The directory reads as one log: every message, in order.
    let contents = read_bag(&run_dir).unwrap();
    assert_eq!(contents.messages.len() as u64, total);
    assert!(contents.complete);
    assert!(contents
        .messages
        .windows(2)
        .all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    let i = info(&run_dir).unwrap();
    assert_eq!(i.messages, total);
    assert_eq!(i.files.len(), 3);
    assert!(i.complete);
}

#[test]
fn metadata_yaml_text_is_rosbag2s_layout() {
    let tmp = tempfile::tempdir().unwrap();
    let options = RunLogOptions {
        dir: tmp.path().to_path_buf(),
        ..RunLogOptions::default()
    };
    let mut log = RunLog::create(&options, &[], T0).unwrap();
    write_rounds(&mut log, T0, 3);
    let dir = log.run_dir().to_path_buf();
    log.finish().unwrap();
    let text = std::fs::read_to_string(dir.join(METADATA_FILE)).unwrap();
    for line in [
        "rosbag2_bagfile_information:",
        "  version: 5",
        "  storage_identifier: mcap",
        "    nanoseconds: 201000000",
        &format!("    nanoseconds_since_epoch: {T0}"),
        "  message_count: 6",
        "        name: \"/speed_bump\"",
        "        type: \"speed_advisor_msgs/msg/SpeedBump\"",
        "        serialization_format: \"cdr\"",
        "      message_count: 3",
        "      message_count: 0",
        "  relative_file_paths:",
        "    - \"speed_advisor_20231114T221320Z_0.mcap\"",
    ] {
        assert!(
            text.lines().any(|l| l == line),
            "no line {line:?} in\n{text}"
        );
    }
    // Each topic's QoS, as rosbag2's version 5 writes it (rmw's enums as integers): volatile
    // (2) for the input, transient local (1) for the advisories, volatile for the rest.
    let qos = |durability: u8| {
        format!(
            "        offered_qos_profiles: \"- history: 1\\n  depth: 10\\n  reliability: 1\\n  \
             durability: {durability}\\n  deadline:\\n    sec: 9223372036\\n    nsec: 854775807\\n  \
             lifespan:\\n    sec: 9223372036\\n    nsec: 854775807\\n  liveliness: 1\\n  \
             liveliness_lease_duration:\\n    sec: 9223372036\\n    nsec: 854775807\\n  \
             avoid_ros_namespace_conventions: false\""
        )
    };
    let recorded: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("offered_qos_profiles"))
        .collect();
    assert_eq!(recorded, [qos(2), qos(1), qos(2), qos(2)], "{text}");
    // Bad metadata is an error that names the problem, not a panic.
    for (bad, want) in [
        ("", "rosbag2_bagfile_information"),
        (
            "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n",
            "sqlite3",
        ),
        ("rosbag2_bagfile_information: [1, 2", "while"),
    ] {
        let err = BagMetadata::parse(bad).unwrap_err();
        assert!(err.contains(want), "{bad:?}: {err}");
    }
}
