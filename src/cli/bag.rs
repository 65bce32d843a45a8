//! `speed-advisor bag`: run logs, as files or rosbag2 bag directories. `info` shows one as
//! `ros2 bag info` does, `recover` makes a complete file of one cut short (or a whole bag
//! directory complete again), `reindex` rebuilds a bag directory's `metadata.yaml`, and the
//! hidden `write-demo` writes a log of made-up messages without DDS, for the tests (one of
//! them kills it mid-run).

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use speed_advisor::bag::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
use speed_advisor::bag::{self, parameters_of, RunLog, RunLogOptions};
use speed_advisor::msgs::{Header, OptimiserTrace, SpeedAdvisory, SpeedBump, Time};
use speed_advisor::params::{Config, PARAMETERS};
use speed_advisor::replay;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `bag`.
#[derive(Debug, Args)]
pub struct BagArgs {
    #[command(subcommand)]
    command: BagCommand,
}

#[derive(Debug, Subcommand)]
enum BagCommand {
    /// Topics, types, message counts, duration, start and end of an MCAP run log.
    Info {
        /// An MCAP file, a bag directory (one run: all its files), or a log directory (then
        /// each run in it).
        file: PathBuf,
        /// Print instead the parameters the run was recorded with, as the parameter file
        /// `speed-advisor params` prints (replay uses the same ones), for one run only.
        #[arg(long)]
        params: bool,
    },
    /// Write a complete MCAP file (summary, footer) from what survives of a file cut short;
    /// of a bag directory, recover each file cut short in place (the original kept as
    /// `NAME.mcap.damaged`) and rebuild its metadata.yaml.
    Recover {
        /// The damaged MCAP file, or a bag directory.
        file: PathBuf,
        /// Output file (for a file only); default FILE's name with `.recovered.mcap`, beside it.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Rebuild a bag directory's metadata.yaml from its MCAP files (e.g. after a crash).
    Reindex {
        /// The bag directory.
        dir: PathBuf,
    },
    /// Write a run log of made-up messages (for tests; no DDS).
    #[command(hide = true)]
    WriteDemo(DemoArgs),
}

/// Arguments of `bag write-demo`.
#[derive(Debug, Args)]
struct DemoArgs {
    /// Log directory.
    dir: PathBuf,
    /// Rounds to write; each is a SpeedBump, a SpeedAdvisory and an OptimiserTrace, and every
    /// tenth also a DiagnosticArray.
    #[arg(long, default_value_t = 100)]
    messages: u64,
    /// Wall time to sleep between rounds (ms).
    #[arg(long, default_value_t = 0)]
    interval_ms: u64,
    /// Chunk flush interval (s).
    #[arg(long, default_value_t = 1.0)]
    flush_interval: f64,
    /// Rotate before a file would pass this size (bytes; 0 = never).
    #[arg(long, default_value_t = 0)]
    max_file_bytes: u64,
    /// Rotate when a file spans this long (s; 0 = never).
    #[arg(long, default_value_t = 0.0)]
    max_file_duration: f64,
    /// Log time of round i = 1.7e9 s + i × 100 ms instead of the wall clock.
    #[arg(long)]
    simulated_clock: bool,
}

/// Runs `bag`.
pub fn run(args: BagArgs) -> Result<ExitCode> {
    match args.command {
        BagCommand::Info { file, params: true } => recorded_params(&file),
        BagCommand::Info {
            file,
            params: false,
        } => {
            for path in bags_of(&file)? {
                super::print_out(&bag::info(&path)?.to_string())?;
            }
            Ok(ExitCode::SUCCESS)
        }
        BagCommand::Recover { file, output } if file.is_dir() => {
            if output.is_some() {
                bail!("--output: a bag directory is recovered in place");
            }
            let reports = bag::recover_bag(&file)?;
            for report in &reports {
                super::print_out(&format!(
                    "recovered {} messages ({} chunks) into {}\n",
                    report.messages,
                    report.chunks,
                    report.output.display()
                ))?;
            }
            super::print_out(&format!(
                "{}: {} file(s) recovered, {} rebuilt\n",
                file.display(),
                reports.len(),
                bag::METADATA_FILE
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        BagCommand::Reindex { dir } => {
            if !dir.is_dir() {
                bail!("{}: not a directory", dir.display());
            }
            let metadata = bag::reindex(&dir)?;
            super::print_out(&format!(
                "{}: {} rebuilt: {} files, {} messages\n",
                dir.display(),
                bag::METADATA_FILE,
                metadata.files.len(),
                metadata.message_count()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        BagCommand::Recover { file, output } => {
            let output = output.unwrap_or_else(|| bag::default_output(&file));
            let report = bag::recover(&file, &output)?;
            let state = match (&report.damage, report.input_was_complete) {
                (_, true) => "input was complete".to_string(),
                (Some(why), false) => format!("input cut short: {why}"),
                (None, false) => "input had no summary".to_string(),
            };
            super::print_out(&format!(
                "recovered {} messages ({} chunks) into {} ({state})\n",
                report.messages,
                report.chunks,
                report.output.display()
            ))?;
            Ok(ExitCode::SUCCESS)
        }
        BagCommand::WriteDemo(args) => write_demo(&args),
    }
}

/// `bag info --params PATH`: the recorded parameters of one run as a parameter file on
/// stdout; on stderr, the recorded names this build does not know and the parameters the run
/// did not record (shown at this build's defaults, as replay takes them).
fn recorded_params(path: &Path) -> Result<ExitCode> {
    let runs = bags_of(path)?;
    if runs.len() != 1 {
        bail!(
            "{}: a log directory of {} runs; --params needs one run (an MCAP file or a bag directory)",
            path.display(),
            runs.len()
        );
    }
    let contents = bag::read_bag(path).with_context(|| format!("reading {}", path.display()))?;
    let Some(recorded) = contents.parameters() else {
        bail!(
            "{}: no recorded parameters (no {} metadata record)",
            path.display(),
            bag::PARAMETERS_METADATA
        );
    };
    let (config, unknown) = replay::recorded_config(&contents, &Config::default())
        .with_context(|| format!("{}: recorded parameters", path.display()))?;
    if !unknown.is_empty() {
        eprintln!(
            "warning: {}: recorded parameters unknown to this build, left out: {}",
            path.display(),
            unknown.join(", ")
        );
    }
    let missing: Vec<&str> = PARAMETERS
        .iter()
        .map(|spec| spec.name)
        .filter(|name| !recorded.contains_key(*name))
        .collect();
    if !missing.is_empty() {
        eprintln!(
            "note: {}: not recorded, shown at this build's defaults: {}",
            path.display(),
            missing.join(", ")
        );
    }
    super::print_out(&config.to_yaml())?;
    Ok(ExitCode::SUCCESS)
}

/// What `bag info PATH` shows, in order: a file or a bag directory (a directory with `.mcap`
/// files) itself; of a log directory, each run in it (bag directories and single files) in
/// name order, i.e. oldest first.
fn bags_of(path: &Path) -> Result<Vec<PathBuf>> {
    if !path.is_dir() || !bag::bag_files(path)?.is_empty() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut runs = Vec::new();
    for entry in std::fs::read_dir(path).with_context(|| format!("{}", path.display()))? {
        let p = entry.with_context(|| format!("{}", path.display()))?.path();
        let is_bag = p.is_dir() && !bag::bag_files(&p)?.is_empty();
        if is_bag || p.extension().is_some_and(|e| e == "mcap") {
            runs.push(p);
        }
    }
    if runs.is_empty() {
        bail!(
            "{}: neither a bag directory nor a log directory (no .mcap files, no runs)",
            path.display()
        );
    }
    runs.sort();
    Ok(runs)
}

/// Round `i` of the demo, with stamp `t_ns`. tests/mcap/test_mcap_logs.py checks these
/// values field by field: keep the two in step.
fn demo_round(
    i: u64,
    t_ns: u64,
) -> (
    SpeedBump,
    SpeedAdvisory,
    OptimiserTrace,
    Option<DiagnosticArray>,
) {
    // Exact split of the log time, so that a reader can compare stamp and log time.
    let stamp = Time::from_unix_ns(t_ns);
    let header = Header {
        stamp,
        frame_id: "base_link".to_string(),
    };
    let k = (i % 10) as f64;
    let id = (i / 10 + 1) as u32;
    let bump = SpeedBump {
        header: header.clone(),
        id,
        shape: (i / 10 % 3) as u8,
        height: 0.01 + 0.001 * k,
        width: 0.5,
        spacing: 0.5,
        ramp: 0.0,
        count: 3,
        distance: 60.0 - k,
        ego_speed: 12.5,
        confidence: 0.75,
    };
    let advisory = SpeedAdvisory {
        header: header.clone(),
        bump_id: id,
        status: (i % 4) as u8,
        speed: 4.0 + 0.01 * i as f64,
        damping_front: 1997.0,
        damping_rear: 1575.0,
        objective_mode: SpeedAdvisory::OBJECTIVE_COMFORT,
        objective: 0.8,
        paper_objective: 0.8,
        improvement: 0.2,
        rms_body_displacement_m: 0.001,
        rms_deflection_front_m: 0.002,
        rms_deflection_rear_m: 0.003,
        rms_tyre_load_front_n: 400.0,
        rms_tyre_load_rear_n: 350.0,
        rms_body_acceleration_mps2: 0.9,
        wheel_lift: i % 2 == 1,
        metrics_computed: true,
        worst_mtvv_mps2: 1.5,
        worst_vdv_mps1_75: 2.5,
        min_tyre_load_ratio: 0.4,
        max_deflection_m: 0.03,
        feasible: true,
        limited_by: SpeedAdvisory::LIMITED_BY_COMFORT,
        distance_to_bump: 60.0 - k,
        required_deceleration: 0.5,
        generations: i as u32,
        evaluations: 30 * i as u32,
        compute_time: 0.01,
        warm_started: i.is_multiple_of(3),
        reason: format!("demo {i}"),
    };
    let trace = OptimiserTrace {
        header: header.clone(),
        bump_id: id,
        generation: (i + 1) as u32,
        best_affinity: 1.25,
        best_speed: 4.74,
        best_damping_front: 1997.0,
        best_damping_rear: 1575.0,
        mean_affinity: 1.0,
        evaluations: 30 * (i + 1) as u32,
    };
    let diagnostics = i.is_multiple_of(10).then(|| DiagnosticArray {
        header,
        status: vec![DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: "speed_advisor".to_string(),
            message: "ok".to_string(),
            hardware_id: String::new(),
            values: vec![KeyValue {
                key: "round".to_string(),
                value: i.to_string(),
            }],
        }],
    });
    (bump, advisory, trace, diagnostics)
}

/// Writes the demo log; prints `file PATH` for each file started and `flushed N` whenever the
/// number of messages safe on disk changes, so a test knows what a kill must not lose.
fn write_demo(args: &DemoArgs) -> Result<ExitCode> {
    if !(args.flush_interval.is_finite() && args.flush_interval > 0.0) {
        bail!(
            "--flush-interval: must be a finite number > 0 s, got {}",
            args.flush_interval
        );
    }
    let options = RunLogOptions {
        dir: args.dir.clone(),
        chunk_flush_interval_s: args.flush_interval,
        max_file_bytes: args.max_file_bytes,
        max_file_duration_s: args.max_file_duration,
        ..RunLogOptions::default()
    };
    let clock = |i: u64| {
        if args.simulated_clock {
            1_700_000_000_000_000_000 + i * 100_000_000
        } else {
            speed_advisor::node::clock::unix_ns()
        }
    };
    let mut log = RunLog::create(&options, &parameters_of(&Config::default()), clock(0))
        .context("creating the run log")?;
    let mut announced_file = None;
    let mut announced_flushed = 0;
    let mut report = |log: &RunLog| -> Result<()> {
        let current = log.current_path().map(|p| p.to_path_buf());
        if current.is_some() && current != announced_file {
            if let Some(path) = &current {
                super::print_out(&format!("file {}\n", path.display()))?;
            }
            announced_file = current;
        }
        if log.flushed_messages() != announced_flushed {
            announced_flushed = log.flushed_messages();
            super::print_out(&format!("flushed {announced_flushed}\n"))?;
        }
        Ok(())
    };
    report(&log)?;
    for i in 0..args.messages {
        let t = clock(i);
        let (bump, advisory, trace, diagnostics) = demo_round(i, t);
        log.write_bump(&bump, t)?;
        log.write_advisory(&advisory, t)?;
        log.write_trace(&trace, t)?;
        if let Some(d) = diagnostics {
            log.write_diagnostics(&d, t)?;
        }
        report(&log)?;
        if args.interval_ms > 0 {
            std::thread::sleep(Duration::from_millis(args.interval_ms));
            log.flush_if_due(clock(i))?;
            report(&log)?;
        }
    }
    let total = log.messages();
    let files = log.finish()?;
    super::print_out(&format!(
        "finished {total} messages in {} files\n",
        files.len()
    ))?;
    Ok(ExitCode::SUCCESS)
}
