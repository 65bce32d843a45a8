//! `speed-advisor optimize`: the immune algorithm over one road.

use super::evaluate::explain;
use super::plot;
use super::report::EvaluationReport;
use super::{RoadArgs, SearchArgs, SimArgs, SpeedRangeArgs};
use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use speed_advisor::model::{OperatingPoint, Road, Vehicle};
use speed_advisor::objective::Objective;
use speed_advisor::optimiser::{GenerationTrace, ImmuneOptimiser};
use speed_advisor::params::Config;
use speed_advisor::units::mps_to_kmh;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

/// Arguments of `optimize`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    #[command(flatten)]
    road: RoadArgs,
    #[command(flatten)]
    search: SearchArgs,
    #[command(flatten)]
    speed_range: SpeedRangeArgs,
    /// Lowest damping, front and rear (N s/m).
    #[arg(long, allow_negative_numbers = true)]
    damping_min: Option<f64>,
    /// Highest damping, front and rear (N s/m).
    #[arg(long, allow_negative_numbers = true)]
    damping_max: Option<f64>,
    #[command(flatten)]
    sim: SimArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Write the per-generation trace as CSV.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Plot the convergence (affinity, v, C_f2, C_r2 per generation) to an .svg or .png file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// `optimize --json`: the evaluation of the best antibody plus run facts.
#[derive(Debug, Serialize)]
struct OptimizeReport {
    #[serde(flatten)]
    best: EvaluationReport,
    /// What stops a faster crossing (speed_limit, comfort, tyre_load, deflection,
    /// infeasible; paper_objective in paper mode).
    limited_by: &'static str,
    generations: usize,
    evaluations: u64,
    elapsed_s: f64,
    seed: u64,
}

impl OptimizeArgs {
    fn config(&self) -> Result<Config> {
        let mut c = self.sim.config()?;
        self.search.apply(&mut c.optimiser);
        let b = &mut c.bounds;
        self.speed_range.apply(&mut b.speed_mps)?;
        for r in [&mut b.damping_front_ns_per_m, &mut b.damping_rear_ns_per_m] {
            r.min = self.damping_min.unwrap_or(r.min);
            r.max = self.damping_max.unwrap_or(r.max);
        }
        Ok(c)
    }
}

/// Sets up the objective for `road` under `config` and runs the immune algorithm to the
/// end, printing a progress line to stderr when it is a terminal. Returns the optimiser and
/// the wall time (s).
pub fn optimise(config: &Config, road: &Road, label: &str) -> Result<(ImmuneOptimiser, f64)> {
    optimise_seeded(config, road, label, &[])
}

/// [`optimise`] with a warm start: the initial population begins with `seeds` (clamped into
/// `config.bounds`, at most N of them), the rest random.
pub fn optimise_seeded(
    config: &Config,
    road: &Road,
    label: &str,
    seeds: &[OperatingPoint],
) -> Result<(ImmuneOptimiser, f64)> {
    let vehicle = Vehicle::new(config.vehicle.clone())?;
    let objective_config = config.objective_config(config.bounds.speed_mps.max);
    let objective = Objective::new(vehicle, road.clone(), config.simulation, objective_config)
        .map_err(explain)?;
    let start = Instant::now();
    let mut optimiser =
        ImmuneOptimiser::new(Arc::new(objective), config.bounds, config.optimiser, seeds)?;
    let terminal = std::io::stderr().is_terminal();
    let total = config.optimiser.generations;
    optimiser.run(|t: &GenerationTrace| {
        if terminal {
            eprint!(
                "\r{label}generation {:>4}/{total}  best {} {:.4}  v {:.2} km/h  evaluations {}   ",
                t.generation,
                config.objective.mode,
                t.best.objective,
                mps_to_kmh(t.best.point.speed_mps),
                t.evaluations
            );
            let _ = std::io::stderr().flush();
        }
        true
    });
    if terminal {
        eprintln!();
    }
    Ok((optimiser, start.elapsed().as_secs_f64()))
}

/// Writes the trace as CSV: generation, best F and affinity, best antibody, mean affinity,
/// evaluations.
pub fn write_trace_csv(path: &Path, trace: &[GenerationTrace]) -> Result<()> {
    let mut out = String::from(
        "generation,best_objective,best_affinity,best_speed_mps,best_damping_front_ns_per_m,best_damping_rear_ns_per_m,mean_affinity,evaluations\n",
    );
    for t in trace {
        let p = t.best.point;
        out += &format!(
            "{},{},{},{},{},{},{},{}\n",
            t.generation,
            t.best.objective,
            t.best.affinity,
            p.speed_mps,
            p.damping_front_ns_per_m,
            p.damping_rear_ns_per_m,
            t.mean_affinity,
            t.evaluations
        );
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

pub fn run(args: OptimizeArgs) -> Result<ExitCode> {
    let config = args.config()?;
    let road = args.road.road();
    road.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", super::flag_of(e.field)))?;
    let (optimiser, elapsed_s) = optimise(&config, &road, "")?;
    if let Some(path) = &args.trace {
        write_trace_csv(path, optimiser.trace())?;
    }
    if let Some(path) = &args.plot {
        plot::convergence(path, "immune algorithm convergence", optimiser.trace())?;
    }
    let limited_by = optimiser
        .objective()
        .limited_by(optimiser.best())
        .map_err(explain)?
        .name();
    let best = EvaluationReport::new(&road, config.objective.mode, optimiser.best());
    if args.json {
        let report = OptimizeReport {
            best,
            limited_by,
            generations: optimiser.generation(),
            evaluations: optimiser.evaluations(),
            elapsed_s,
            seed: config.optimiser.seed,
        };
        super::print_out(&format!("{}\n", serde_json::to_string(&report)?))?;
    } else {
        super::print_out(&format!(
            "{}limited by  {limited_by}\noptimiser   {} generations, {} evaluations, {:.2} s, seed {}\n",
            best.table(),
            optimiser.generation(),
            optimiser.evaluations(),
            elapsed_s,
            config.optimiser.seed
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}
