//! `speed-advisor replay FILE.mcap|BAG_DIR`: a recorded run through the advisor on a simulated clock
//! (table of advisories; `--check` against the recorded ones), or `--publish`ed onto DDS.

use anyhow::{bail, Context as _, Result};
use clap::Args;
use speed_advisor::bag::read_bag;
use speed_advisor::msgs::SpeedAdvisory;
use speed_advisor::node::play::{self, PlayOptions, PLAYER_NODE_NAME};
use speed_advisor::node::{self, ros_args::RosArgs, DEFAULT_NODE_NAME};
use speed_advisor::params::{Config, ParamFile};
use speed_advisor::replay::{self, ReplayOptions};
use std::path::PathBuf;
use std::process::ExitCode;

const AFTER_HELP: &str = "\
Parameters: those recorded in the file (MCAP metadata speed_advisor.parameters), so that a
replay reproduces the run; then --params-file; then the ROS arguments (-p, --params-file).

Simulated clock: each detection happens at its log time; the worker runs one job at a
time, each taking --job-time simulated seconds (default 0: every detection's work is done
before the next detection, and all its advice is issued at its log time). The time_s column
is the issue time, s since the bag's first message. Deterministic: the same file and
parameters always give the same advisories.

--check rule, per bump id (the live node's timing cannot be reproduced, so only what must
agree is compared):
  - REJECTED advisories: the same number, with the same reasons;
  - if either side has optimised advice (OPTIMAL/PROVISIONAL), both have; the final one's
    objective F agrees within --tolerance (relative, %); speed and dampings of both are inside
    the bounds (speed capped at node.road_speed_limit_mps); when the two F agree to 1e-6
    (the same optimum), wheel_lift is equal; when they agree to 1e-9 (the same run), the
    advised speed and dampings agree to 1e-9 (relative) too.
FALLBACK advisories, compute times and the final status are not compared. Exit 1 and one
line per mismatch when they disagree.";

/// Arguments of `replay`.
#[derive(Debug, Args, Clone)]
#[command(after_long_help = AFTER_HELP)]
pub struct ReplayArgs {
    /// The run log: an MCAP file, or a run's bag directory (as the node writes into
    /// node.log_directory; all its files in rotation order).
    pub file: PathBuf,
    /// ROS 2 parameter file applied over the recorded parameters; each recorded value it
    /// changes is named on stderr (or that it changes none).
    #[arg(long)]
    pub params_file: Option<PathBuf>,
    /// Compare the replayed advisories with the recorded ones (rule: see --help); exit 1 on a
    /// mismatch.
    #[arg(long, conflicts_with = "publish")]
    pub check: bool,
    /// Relative tolerance on the final objective F for --check (%).
    #[arg(long, default_value_t = 100.0 * replay::DEFAULT_TOLERANCE, value_name = "PERCENT")]
    pub tolerance: f64,
    /// Print one JSON object per advisory (one per line, SI keys) instead of the table; with
    /// --check, the check's summary goes to stderr.
    #[arg(long, conflicts_with = "publish")]
    pub json: bool,
    /// Simulated time each optimiser job takes (s).
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub job_time: f64,
    /// Also write the replay as a run log (SpeedBumps, replayed advisories, parameters) into
    /// this directory.
    #[arg(long, value_name = "DIR", conflicts_with = "publish")]
    pub record: Option<PathBuf>,
    /// Instead of replaying: publish the SpeedBump messages onto DDS at the recorded rate (as
    /// `ros2 bag play`), on node.input_topic after the ROS arguments' remaps; ROS_DOMAIN_ID
    /// is honoured.
    #[arg(long)]
    pub publish: bool,
    /// With --publish: playback speed (1 = recorded rate).
    #[arg(long, default_value_t = 1.0, requires = "publish")]
    pub rate: f64,
    /// With --publish: longest wait for a subscriber before playing (s).
    #[arg(long, default_value_t = 10.0, value_name = "S", requires = "publish")]
    pub wait_for_subscriber: f64,
    /// With --publish: also publish /clock (rosgraph_msgs/msg/Clock) HZ times a second, as
    /// `ros2 bag play --clock`: the recorded time, for a node run with use_sim_time:=true
    /// (HZ 40 if not given).
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40", requires = "publish")]
    pub clock: Option<f64>,
    /// ROS arguments, as for `run`: --ros-args [-p name:=value] [--params-file FILE] [-r from:=to] ...
    #[arg(
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "ROS_ARGS"
    )]
    pub ros_args: Vec<String>,
}

/// Runs `replay`.
pub fn run(args: ReplayArgs) -> Result<ExitCode> {
    if !(args.tolerance.is_finite() && args.tolerance >= 0.0) {
        bail!(
            "--tolerance: must be a finite number >= 0 %, got {}",
            args.tolerance
        );
    }
    let ros = RosArgs::parse(&args.ros_args, DEFAULT_NODE_NAME)?;
    let contents =
        read_bag(&args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let bumps = contents
        .speed_bumps()
        .with_context(|| format!("{}: SpeedBump messages", args.file.display()))?;
    if bumps.is_empty() {
        bail!("{}: no SpeedBump messages to replay", args.file.display());
    }

    if args.publish {
        // The player's topic is the node's input topic as the parameters and remaps give it.
        let node_name = ros.node_name(DEFAULT_NODE_NAME).to_string();
        let config = config_of(&args, &contents, &ros, &node_name)?;
        let options = PlayOptions {
            rate: args.rate,
            wait_for_subscriber_s: args.wait_for_subscriber,
            clock_hz: args.clock,
            ..PlayOptions::default()
        };
        // Checked before any DDS, naming the flag.
        options.check().map_err(|e| {
            let flag = match e.field {
                "rate" => "--rate",
                "wait_for_subscriber_s" => "--wait-for-subscriber",
                "clock_hz" => "--clock",
                other => other,
            };
            anyhow::anyhow!("{flag}: must be {}, got {}", e.rule, e.value)
        })?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .context("cannot start the tokio runtime")?;
        let report =
            runtime.block_on(play::play(&bumps, &config.node.input_topic, &ros, &options))?;
        runtime.shutdown_timeout(std::time::Duration::from_secs(1));
        if !report.matched {
            eprintln!(
                "warning: no subscriber on {} matched within {} s; played anyway",
                report.topic, args.wait_for_subscriber
            );
        }
        if let Some(clock) = report.clock.as_ref().filter(|c| !c.matched) {
            eprintln!(
                "warning: no subscriber on {} matched (is the node run with use_sim_time:=true?)",
                clock.topic
            );
        }
        let mut out = format!(
            "published {} SpeedBump messages on {} (domain {}, node {PLAYER_NODE_NAME})\n",
            report.published, report.topic, report.domain_id
        );
        if let Some(clock) = &report.clock {
            out += &format!(
                "published {} clock messages on {}, {:.3} s to {:.3} s\n",
                clock.ticks,
                clock.topic,
                clock.first_ns as f64 * 1e-9,
                clock.last_ns as f64 * 1e-9
            );
        }
        super::print_out(&out)?;
        return Ok(ExitCode::SUCCESS);
    }

    let node_name = ros.node_name(DEFAULT_NODE_NAME).to_string();
    let config = config_of(&args, &contents, &ros, &node_name)?;
    let settings = node::settings_of(&config)?;
    let bounds = settings.bounds;
    let mut result = replay::replay(
        &bumps,
        settings,
        ReplayOptions {
            job_time_s: args.job_time,
        },
    )?;
    if let Some(dir) = &args.record {
        let files = replay::record(dir, &config, &bumps, &result)
            .with_context(|| format!("--record {}", dir.display()))?;
        for f in files {
            eprintln!("recorded the replay in {}", f.display());
        }
    }
    // Times in the bag, from its first message (after --record, which keeps log times).
    if let Some(origin_ns) = contents.start_ns() {
        replay::measure_times_from(&mut result.advisories, origin_ns);
    }
    let text = if args.json {
        replay::json_lines(&result.advisories)?
    } else {
        replay::table(&result.advisories)
    };
    super::print_out(&text)?;
    if !args.check {
        return Ok(ExitCode::SUCCESS);
    }
    let recorded: Vec<SpeedAdvisory> = contents
        .advisories()
        .with_context(|| format!("{}: SpeedAdvisory messages", args.file.display()))?
        .into_iter()
        .map(|(_, a)| a)
        .collect();
    let replayed: Vec<SpeedAdvisory> = result
        .advisories
        .iter()
        .map(|t| t.advisory.clone())
        .collect();
    let mismatches = replay::check(&recorded, &replayed, &bounds, args.tolerance / 100.0);
    if mismatches.is_empty() {
        let summary = format!(
            "check: OK: {} recorded and {} replayed advisories agree (tolerance {} % on F)",
            recorded.len(),
            replayed.len(),
            args.tolerance
        );
        // With --json, stdout holds only the JSON lines.
        if args.json {
            eprintln!("{summary}");
        } else {
            super::print_out(&format!("{summary}\n"))?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    for m in &mismatches {
        eprintln!("mismatch: {m}");
    }
    eprintln!(
        "check: FAILED: {} mismatches between the recorded and the replayed advisories",
        mismatches.len()
    );
    Ok(ExitCode::from(1))
}

/// The configuration: recorded parameters, then --params-file, then the ROS arguments.
fn config_of(
    args: &ReplayArgs,
    contents: &speed_advisor::bag::LogContents,
    ros: &RosArgs,
    node_name: &str,
) -> Result<Config> {
    let (mut config, unknown) = replay::recorded_config(contents, &Config::default())
        .with_context(|| format!("{}: recorded parameters", args.file.display()))?;
    if !unknown.is_empty() {
        eprintln!(
            "warning: {}: recorded parameters unknown to this build, ignored: {}",
            args.file.display(),
            unknown.join(", ")
        );
    }
    if let Some(path) = &args.params_file {
        let recorded = config.clone();
        let file = ParamFile::read(path)?;
        if let Some(missing) = file.missing_section(node_name) {
            eprintln!("warning: --params-file {}: {missing}", path.display());
        }
        let set = file.for_node(node_name)?.unwrap_or_default();
        config.apply(&set)?;
        // Say what the file changes, so that a replay never silently departs from the run.
        let changed: Vec<(&String, String, String)> = set
            .values
            .keys()
            .filter_map(|name| {
                let before = recorded.get(name)?;
                let after = config.get(name)?;
                (before != after).then(|| (name, before.to_string(), after.to_string()))
            })
            .collect();
        if changed.is_empty() {
            eprintln!(
                "--params-file {}: overrides none of the recorded parameters",
                path.display()
            );
        }
        for (name, before, after) in changed {
            eprintln!(
                "--params-file {}: overrides {name}: recorded {before}, now {after}",
                path.display()
            );
        }
    }
    for warning in ros.param_files_without_section(node_name) {
        eprintln!("warning: {warning}");
    }
    Ok(ros.apply(&config, node_name)?)
}
