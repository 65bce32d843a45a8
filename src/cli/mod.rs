//! Command-line interface: argument definitions and the dispatch to each subcommand.

mod bag;
mod evaluate;
mod optimize;
mod paper;
mod plot;
mod replay;
pub mod report;
mod run;
mod tradeoff;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use speed_advisor::model::road::{defaults, BumpShape};
use speed_advisor::model::{OperatingPoint, Road};
use speed_advisor::optimiser::{ImmuneConfig, Range};
use speed_advisor::params::Config;
use speed_advisor::units::kmh_to_mps;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// speed-advisor: optimal speed and damper settings over speed bumps.
#[derive(Debug, Parser)]
#[command(name = "speed-advisor", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// MCAP run logs: `info`, `recover`, `reindex`.
    Bag(bag::BagArgs),
    /// Simulate one operating point over a bump field and print its metrics and objective.
    Evaluate(evaluate::EvaluateArgs),
    /// Optimise speed and damping over a bump field with the immune algorithm.
    Optimize(optimize::OptimizeArgs),
    /// Run the paper's experiment for the three shapes: Table 3 and its figures.
    Paper(paper::PaperArgs),
    /// Print the default parameter file (ROS 2 layout) with every parameter.
    Params {
        /// Print a Markdown table (name, type, default, rule, description) instead.
        #[arg(long)]
        markdown: bool,
    },
    /// Replay a recorded run (MCAP) through the advisor: table of advisories, --check against
    /// the recorded ones, or --publish the SpeedBumps onto DDS.
    Replay(replay::ReplayArgs),
    /// Run the ROS 2 node: speed_bump in, speed_advisory out.
    Run(run::RunArgs),
    /// Fastest feasible speed for each worst-seat MTVV limit, with optimised and with passive
    /// dampers: a table, --json, or --plot.
    Tradeoff(tradeoff::TradeoffArgs),
}

/// The bump field and road unevenness (docs/model.md "The road"); defaults are docs/model.md's.
#[derive(Debug, Args, Clone)]
pub struct RoadArgs {
    /// Bump shape: trapezoid, half-sine (half_sine) or rectangular.
    #[arg(long, default_value = "trapezoid")]
    pub shape: BumpShape,
    /// Bump height h (m).
    #[arg(long, default_value_t = defaults::HEIGHT_M, allow_negative_numbers = true)]
    pub height: f64,
    /// Bump width w along the road (m).
    #[arg(long, default_value_t = defaults::WIDTH_M, allow_negative_numbers = true)]
    pub width: f64,
    /// Flat gap d between bumps (m).
    #[arg(long, default_value_t = defaults::SPACING_M, allow_negative_numbers = true)]
    pub spacing: f64,
    /// Trapezoid ramp length r (m); 0 = w/3.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub ramp: f64,
    /// Number of bumps; 0 = unbounded field.
    #[arg(long, default_value_t = 0)]
    pub count: u32,
    /// Unevenness amplitude A (m).
    #[arg(long, default_value_t = defaults::UNEVENNESS_AMPLITUDE_M, allow_negative_numbers = true)]
    pub unevenness_amplitude: f64,
    /// Unevenness wavelength λ (m).
    #[arg(long, default_value_t = defaults::UNEVENNESS_WAVELENGTH_M, allow_negative_numbers = true)]
    pub unevenness_wavelength: f64,
}

impl RoadArgs {
    /// The road these flags describe (not yet validated).
    pub fn road(&self) -> Road {
        Road {
            shape: self.shape,
            height_m: self.height,
            width_m: self.width,
            spacing_m: self.spacing,
            ramp_m: self.ramp,
            count: self.count,
            unevenness_amplitude_m: self.unevenness_amplitude,
            unevenness_wavelength_m: self.unevenness_wavelength,
        }
    }
}

/// Parameter file and integration overrides shared by the simulating subcommands.
#[derive(Debug, Args, Clone)]
pub struct SimArgs {
    /// Evaluation window for an unbounded field (s); default from the parameters (120).
    #[arg(long, allow_negative_numbers = true)]
    pub horizon: Option<f64>,
    /// RK4 step (s); default from the parameters (0.001).
    #[arg(long, allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// ROS 2 parameter file (`speed_advisor: ros__parameters: ...`); default: built-in
    /// defaults, the same as params/default.yaml.
    #[arg(long)]
    pub params_file: Option<PathBuf>,
    /// Objective: comfort (fastest crossing within the comfort and safety limits) or paper
    /// (Eq. 19); default from the parameters (objective.mode: comfort). `tradeoff` takes only
    /// comfort, `paper` only paper.
    #[arg(long, value_name = "comfort|paper")]
    pub objective: Option<speed_advisor::objective::ObjectiveMode>,
    /// Batch kernel: auto, baseline, avx2 or avx512 (the same results, only the speed
    /// differs); default from the parameters (simulation.kernel: auto). Not for `evaluate`,
    /// whose one point runs on the scalar path.
    #[arg(long, value_name = "auto|baseline|avx2|avx512")]
    pub kernel: Option<speed_advisor::model::batch::KernelChoice>,
}

impl SimArgs {
    /// The configuration: parameter file (or defaults) with the command-line overrides.
    pub fn config(&self) -> Result<Config> {
        let mut config = match &self.params_file {
            Some(path) => Config::from_file(path)?,
            None => Config::default(),
        };
        if let Some(h) = self.horizon {
            config.simulation.horizon_s = h;
        }
        if let Some(dt) = self.dt {
            config.simulation.dt_s = dt;
        }
        if let Some(mode) = self.objective {
            config.objective.mode = mode;
        }
        if let Some(kernel) = self.kernel {
            kernel
                .check()
                .map_err(|e| anyhow::anyhow!("--kernel: {e}"))?;
            config.simulation.kernel = kernel;
        }
        Ok(config)
    }
}

/// The immune algorithm's run flags shared by `optimize`, `tradeoff` and `paper`; each unset one
/// keeps the parameters' value.
#[derive(Debug, Args)]
pub struct SearchArgs {
    /// RNG seed (default from the parameters).
    #[arg(long)]
    seed: Option<u64>,
    /// Population size N.
    #[arg(long)]
    population: Option<usize>,
    /// Generations G of each run.
    #[arg(long)]
    generations: Option<usize>,
}

impl SearchArgs {
    /// `optimiser` with these flags' values where given.
    pub fn apply(&self, optimiser: &mut ImmuneConfig) {
        optimiser.seed = self.seed.unwrap_or(optimiser.seed);
        optimiser.population = self.population.unwrap_or(optimiser.population);
        optimiser.generations = self.generations.unwrap_or(optimiser.generations);
    }
}

/// The flag that sets a validated field, for error messages that name the argument.
pub fn flag_of(field: &str) -> String {
    format!("--{}", field.replace('_', "-"))
}

/// The speed (m/s) given by an m/s flag or by its km/h twin `kmh_flag` (clap makes the two
/// mutually exclusive); `None` when neither is given. A km/h value is checked here, where its
/// flag is known: it must be finite and > 0 (m/s values are checked where they are used).
pub fn speed_mps(
    kmh_flag: &str,
    speed_mps: Option<f64>,
    speed_kmh: Option<f64>,
) -> Result<Option<f64>> {
    match (speed_mps, speed_kmh) {
        (Some(_), Some(_)) => {
            anyhow::bail!("{kmh_flag}: give the speed in m/s or in km/h, not both")
        }
        (Some(v), None) => Ok(Some(v)),
        (None, Some(kmh)) if kmh.is_finite() && kmh > 0.0 => Ok(Some(kmh_to_mps(kmh))),
        (None, Some(kmh)) => {
            anyhow::bail!("{kmh_flag}: must be a finite number > 0 km/h, got {kmh}")
        }
        (None, None) => Ok(None),
    }
}

/// The speed range of `evaluate` and `optimize`, each end in m/s or in km/h: the optimiser's
/// speed bounds, which are also v_lo and v_hi of the comfort objective J.
#[derive(Args, Debug)]
pub struct SpeedRangeArgs {
    /// Lowest speed (m/s): the optimiser's bound and v_lo of the comfort objective J; default
    /// bounds.speed_min_mps.
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "M_PER_S",
        conflicts_with = "speed_min_kmh"
    )]
    speed_min: Option<f64>,
    /// Lowest speed (km/h), instead of --speed-min.
    #[arg(long, allow_negative_numbers = true, value_name = "KM_PER_H")]
    speed_min_kmh: Option<f64>,
    /// Highest speed (m/s): the optimiser's bound and v_hi of the comfort objective J;
    /// default bounds.speed_max_mps.
    #[arg(
        long,
        allow_negative_numbers = true,
        value_name = "M_PER_S",
        conflicts_with = "speed_max_kmh"
    )]
    speed_max: Option<f64>,
    /// Highest speed (km/h), instead of --speed-max.
    #[arg(long, allow_negative_numbers = true, value_name = "KM_PER_H")]
    speed_max_kmh: Option<f64>,
}

impl SpeedRangeArgs {
    /// Puts the ends given on the command line into `range` (m/s); the others stay.
    pub fn apply(&self, range: &mut Range) -> Result<()> {
        let min = speed_mps("--speed-min-kmh", self.speed_min, self.speed_min_kmh)?;
        let max = speed_mps("--speed-max-kmh", self.speed_max, self.speed_max_kmh)?;
        range.min = min.unwrap_or(range.min);
        range.max = max.unwrap_or(range.max);
        Ok(())
    }
}

/// The operating point of the `--speed`, `--damping-front`, `--damping-rear` flags.
pub fn point_from(speed: f64, front: f64, rear: f64) -> OperatingPoint {
    OperatingPoint {
        speed_mps: speed,
        damping_front_ns_per_m: front,
        damping_rear_ns_per_m: rear,
    }
}

/// Writes `text` to stdout, the one way every command prints its results. A closed pipe
/// (`| head`) is the reader's choice, not an error: the rest of the text is dropped.
pub fn print_out(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.context("writing to stdout"),
    }
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Bag(args) => bag::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        Command::Optimize(args) => optimize::run(args),
        Command::Paper(args) => paper::run(args),
        Command::Params { markdown } => {
            let config = Config::default();
            print_out(&if markdown {
                config.to_markdown()
            } else {
                config.to_yaml()
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Replay(args) => replay::run(args),
        Command::Run(args) => run::run(args),
        Command::Tradeoff(args) => tradeoff::run(args),
    }
}
