//! `speed-advisor evaluate`: one operating point over one road.

use super::report::EvaluationReport;
use super::{flag_of, point_from, speed_mps, RoadArgs, SimArgs, SpeedRangeArgs};
use anyhow::{anyhow, bail, Result};
use clap::{ArgGroup, Args};
use speed_advisor::model::{SimulationError, Vehicle};
use speed_advisor::objective::{Objective, ObjectiveError};
use std::process::ExitCode;

/// Arguments of `evaluate`.
#[derive(Debug, Args)]
// Exactly one of the two speed flags.
#[command(group(ArgGroup::new("vehicle_speed").required(true).args(["speed", "speed_kmh"])))]
pub struct EvaluateArgs {
    #[command(flatten)]
    road: RoadArgs,
    /// Vehicle speed v (m/s).
    #[arg(long, allow_negative_numbers = true, value_name = "M_PER_S")]
    speed: Option<f64>,
    /// Vehicle speed v (km/h), instead of --speed.
    #[arg(long, allow_negative_numbers = true, value_name = "KM_PER_H")]
    speed_kmh: Option<f64>,
    /// Front damper coefficient C_f2 in rebound (N s/m).
    #[arg(long, allow_negative_numbers = true)]
    damping_front: f64,
    /// Rear damper coefficient C_r2 in rebound (N s/m).
    #[arg(long, allow_negative_numbers = true)]
    damping_rear: f64,
    #[command(flatten)]
    speed_range: SpeedRangeArgs,
    #[command(flatten)]
    sim: SimArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Turns a validation error into one line that names the command-line argument.
pub fn explain(e: ObjectiveError) -> anyhow::Error {
    match &e {
        ObjectiveError::Simulation(SimulationError::Road(r)) => {
            anyhow!("{}: {r}", flag_of(r.field))
        }
        ObjectiveError::Simulation(SimulationError::OutOfRange { field, .. }) => {
            anyhow!("{}: {e}", flag_of(field))
        }
        ObjectiveError::Limit { name, .. } if name.starts_with("speed range") => {
            anyhow!("--speed-min/--speed-max: {e}")
        }
        _ => anyhow!(e),
    }
}

pub fn run(args: EvaluateArgs) -> Result<ExitCode> {
    if args.sim.kernel.is_some() {
        // Refused rather than ignored, as `paper --objective comfort` is.
        bail!(
            "--kernel: evaluate runs its one point on the scalar path, which has no batch \
             kernel; the flag applies to optimize, tradeoff and paper"
        );
    }
    let speed = speed_mps("--speed-kmh", args.speed, args.speed_kmh)?
        .ok_or_else(|| anyhow!("--speed or --speed-kmh: the vehicle speed is required"))?;
    let mut config = args.sim.config()?;
    args.speed_range.apply(&mut config.bounds.speed_mps)?;
    let objective_config = config.objective_config(config.bounds.speed_mps.max);
    let road = args.road.road();
    let point = point_from(speed, args.damping_front, args.damping_rear);
    let vehicle = Vehicle::new(config.vehicle.clone())?;
    // Check the point before the (longer) reference run, so bad input fails at once.
    speed_advisor::model::simulation::check_run(&vehicle, &road, &point, &config.simulation)
        .map_err(|e| explain(e.into()))?;
    let objective = Objective::new(vehicle, road.clone(), config.simulation, objective_config)
        .map_err(explain)?;
    let evaluation = objective.evaluate(&point).map_err(explain)?;
    let report = EvaluationReport::new(&road, objective_config.mode, &evaluation);
    if args.json {
        super::print_out(&format!("{}\n", serde_json::to_string(&report)?))?;
    } else {
        super::print_out(&report.table())?;
    }
    Ok(ExitCode::SUCCESS)
}
