//! `speed-advisor tradeoff`: for one road, the fastest feasible crossing at each worst-seat
//! MTVV limit, with optimised dampers and with fixed passive ones: what the semi-active
//! dampers buy in speed at equal comfort.

use super::evaluate::explain;
use super::optimize::optimise_seeded;
use super::plot::{self, Band, BandedChart, Series};
use super::{RoadArgs, SearchArgs, SimArgs};
use anyhow::{bail, Result};
use clap::Args;
use plotters::style::RGBColor;
use serde::Serialize;
use speed_advisor::model::OperatingPoint;
use speed_advisor::objective::ObjectiveMode;
use speed_advisor::optimiser::{ImmuneOptimiser, Range};
use speed_advisor::params::Config;
use speed_advisor::units::mps_to_kmh;
use std::path::PathBuf;
use std::process::ExitCode;

/// ISO 2631-1:1997 Annex C, likely reactions to an overall weighted acceleration (m/s²):
/// (from, to, reaction). The bands overlap as the standard gives them.
pub const COMFORT_REACTIONS: [(f64, f64, &str); 6] = [
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, f64::INFINITY, "extremely uncomfortable"),
];

/// Arguments of `tradeoff`.
#[derive(Debug, Args)]
pub struct TradeoffArgs {
    #[command(flatten)]
    road: RoadArgs,
    /// Worst-seat MTVV limits to sweep (m/s^2), comma-separated; default 1.0 to 5.0 by 0.5.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_name = "M1,M2,..."
    )]
    limits: Option<Vec<f64>>,
    /// Damping of the passive dampers, front and rear (N s/m); inside the damping bounds.
    #[arg(long, default_value_t = 1200.0, allow_negative_numbers = true)]
    passive_damping: f64,
    #[command(flatten)]
    search: SearchArgs,
    #[command(flatten)]
    sim: SimArgs,
    /// Print a JSON array of rows instead of a table.
    #[arg(long)]
    json: bool,
    /// Plot speed against the limit, both curves, over the ISO 2631-1 reaction bands, to an
    /// .svg or .png file.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// The advice of one run: its best point and what stops a faster one.
#[derive(Clone, Copy, Debug, Serialize)]
struct Advice {
    speed_mps: f64,
    damping_front_ns_per_m: f64,
    damping_rear_ns_per_m: f64,
    /// Worst-seat MTVV (m/s²).
    worst_mtvv_mps2: f64,
    /// Worst-seat VDV (m/s^1.75).
    worst_vdv_mps1_75: f64,
    /// V of docs/model.md.
    violation: f64,
    feasible: bool,
    /// J.
    objective: f64,
    limited_by: &'static str,
}

/// One limit's row.
#[derive(Clone, Copy, Debug, Serialize)]
struct Row {
    mtvv_limit_mps2: f64,
    optimised: Advice,
    passive: Advice,
    /// Optimised minus passive speed (m/s); null unless both are feasible.
    gain_mps: Option<f64>,
}

/// The default sweep: 1.0 to 5.0 m/s² by 0.5.
fn default_limits() -> Vec<f64> {
    (2..=10).map(|i| f64::from(i) * 0.5).collect()
}

/// The limits in increasing order (the warm start relies on it), checked.
fn checked_limits(given: Option<&[f64]>) -> Result<Vec<f64>> {
    let mut limits = given.map_or_else(default_limits, <[f64]>::to_vec);
    if let Some(bad) = limits.iter().find(|m| !(m.is_finite() && **m > 0.0)) {
        bail!("--limits: every MTVV limit must be a finite number > 0 (m/s^2), got {bad}");
    }
    if limits.is_empty() {
        bail!("--limits: give at least one MTVV limit");
    }
    limits.sort_by(f64::total_cmp);
    limits.dedup();
    Ok(limits)
}

impl TradeoffArgs {
    fn config(&self) -> Result<Config> {
        if self.sim.objective == Some(ObjectiveMode::Paper) {
            bail!("--objective: tradeoff sweeps the comfort objective's MTVV limit; paper does not apply");
        }
        let mut c = self.sim.config()?;
        // The sweep is over the comfort objective's limit, whatever the parameter file says.
        c.objective.mode = ObjectiveMode::Comfort;
        self.search.apply(&mut c.optimiser);
        let d = self.passive_damping;
        for (axle, r) in [
            ("front", c.bounds.damping_front_ns_per_m),
            ("rear", c.bounds.damping_rear_ns_per_m),
        ] {
            // Inside the box, the passive point is one the optimised run may take too.
            if !(d >= r.min && d <= r.max) {
                bail!(
                    "--passive-damping: must lie within the {axle} damping bounds [{}, {}] N s/m, got {d}",
                    r.min,
                    r.max
                );
            }
        }
        Ok(c)
    }
}

fn advice(optimiser: &ImmuneOptimiser) -> Result<Advice> {
    let best = optimiser.best();
    let limited_by = optimiser.objective().limited_by(best).map_err(explain)?;
    Ok(Advice {
        speed_mps: best.point.speed_mps,
        damping_front_ns_per_m: best.point.damping_front_ns_per_m,
        damping_rear_ns_per_m: best.point.damping_rear_ns_per_m,
        worst_mtvv_mps2: best.metrics.comfort.worst_mtvv_mps2,
        worst_vdv_mps1_75: best.metrics.comfort.worst_vdv_mps1_75,
        violation: best.violation,
        feasible: best.feasible,
        objective: best.objective,
        limited_by: limited_by.name(),
    })
}

/// The warm start a run hands to the next limit: its best first, then its population.
fn warm_seeds(optimiser: &ImmuneOptimiser) -> Vec<OperatingPoint> {
    let mut seeds = vec![optimiser.best().point];
    seeds.extend(optimiser.population());
    seeds
}

/// Runs the sweep. Each limit's runs start from the previous limit's best and population,
/// and the optimised run also from this limit's passive optimum, so that (the limits rising)
/// each run's best J is at most that of a point feasible under its limit.
fn sweep(config: &Config, args: &TradeoffArgs, limits: &[f64]) -> Result<Vec<Row>> {
    let road = args.road.road();
    let mut rows = Vec::with_capacity(limits.len());
    let mut passive_seeds = Vec::new();
    let mut optimised_seeds = Vec::new();
    for (i, &limit) in limits.iter().enumerate() {
        let mut optimised_config = config.clone();
        optimised_config.objective.limits.mtvv_limit_mps2 = limit;
        let mut passive_config = optimised_config.clone();
        let fixed = Range::new(args.passive_damping, args.passive_damping);
        passive_config.bounds.damping_front_ns_per_m = fixed;
        passive_config.bounds.damping_rear_ns_per_m = fixed;
        let label = |kind| format!("limit {limit} m/s^2 ({}/{}) {kind}: ", i + 1, limits.len());
        let (passive, _) =
            optimise_seeded(&passive_config, &road, &label("passive"), &passive_seeds)?;
        let mut seeds = vec![passive.best().point];
        seeds.append(&mut optimised_seeds);
        let (optimised, _) =
            optimise_seeded(&optimised_config, &road, &label("optimised"), &seeds)?;
        let (p, o) = (advice(&passive)?, advice(&optimised)?);
        rows.push(Row {
            mtvv_limit_mps2: limit,
            optimised: o,
            passive: p,
            gain_mps: (o.feasible && p.feasible).then_some(o.speed_mps - p.speed_mps),
        });
        passive_seeds = warm_seeds(&passive);
        optimised_seeds = warm_seeds(&optimised);
    }
    Ok(rows)
}

fn table(rows: &[Row], passive_damping: f64) -> String {
    let mut out = format!(
        "{:>13}  {:>21}  {:>7}  {:>7}  {:>11}  {:>21}  {:>11}  {:>9}\n",
        "MTVV limit",
        "optimised km/h (m/s)",
        "C_f2",
        "C_r2",
        "limited by",
        format!("passive {passive_damping:.0} km/h (m/s)"),
        "limited by",
        "gain km/h"
    );
    out += &format!(
        "{:>13}  {:>21}  {:>7}  {:>7}  {:>11}  {:>21}  {:>11}  {:>9}\n",
        "(m/s^2)", "", "(N s/m)", "(N s/m)", "", "", "", ""
    );
    let speed = |a: &Advice| format!("{:.2} ({:.3})", mps_to_kmh(a.speed_mps), a.speed_mps);
    for r in rows {
        out += &format!(
            "{:>13.3}  {:>21}  {:>7.0}  {:>7.0}  {:>11}  {:>21}  {:>11}  {:>9}\n",
            r.mtvv_limit_mps2,
            speed(&r.optimised),
            r.optimised.damping_front_ns_per_m,
            r.optimised.damping_rear_ns_per_m,
            r.optimised.limited_by,
            speed(&r.passive),
            r.passive.limited_by,
            r.gain_mps
                .map_or_else(|| "-".to_string(), |g| format!("{:+.2}", mps_to_kmh(g))),
        );
    }
    out
}

fn picture(path: &std::path::Path, args: &TradeoffArgs, rows: &[Row]) -> Result<()> {
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let points = |pick: fn(&Row) -> &Advice, feasible: bool| -> Vec<(f64, f64)> {
        rows.iter()
            .filter(|r| pick(r).feasible == feasible)
            .map(|r| (r.mtvv_limit_mps2, mps_to_kmh(pick(r).speed_mps)))
            .collect()
    };
    let optimised: fn(&Row) -> &Advice = |r| &r.optimised;
    let passive: fn(&Row) -> &Advice = |r| &r.passive;
    let passive_label = format!("passive dampers ({:.0} N s/m)", args.passive_damping);
    let band_colors = [
        RGBColor(44, 160, 44),
        RGBColor(150, 200, 60),
        RGBColor(230, 200, 40),
        RGBColor(250, 150, 30),
        RGBColor(230, 80, 40),
        RGBColor(180, 20, 40),
    ];
    let bands = COMFORT_REACTIONS
        .iter()
        .zip(band_colors)
        .map(|(&(from, to, reaction), color)| Band {
            label: if to.is_finite() {
                format!("{reaction} {from}-{to}")
            } else {
                format!("{reaction} > {from}")
            },
            from,
            to,
            color,
        })
        .collect();
    let x_max = rows.iter().map(|r| r.mtvv_limit_mps2).fold(0.0, f64::max);
    let road = args.road.road();
    let title = format!(
        "{} h {} m w {} m, {}: fastest feasible speed per MTVV limit",
        road.shape.name(),
        road.height_m,
        road.width_m,
        if road.count == 0 {
            "unbounded field".to_string()
        } else {
            format!("{} bump(s)", road.count)
        }
    );
    let mut crosses = Vec::new();
    for (label, pick, color) in [
        ("optimised: infeasible (least violating)", optimised, blue),
        ("passive: infeasible (least violating)", passive, orange),
    ] {
        let pts = points(pick, false);
        if !pts.is_empty() {
            crosses.push(Series {
                label: label.to_string(),
                color,
                points: pts,
            });
        }
    }
    plot::banded(
        path,
        &BandedChart {
            title: &title,
            x_label: "worst-seat MTVV limit (m/s^2); bands: ISO 2631-1 Annex C reactions",
            y_label: "speed (km/h)",
            x_range: (0.0, x_max * 1.05 + 0.05),
            series: vec![
                Series {
                    label: "optimised dampers".into(),
                    color: blue,
                    points: points(optimised, true),
                },
                Series {
                    label: passive_label,
                    color: orange,
                    points: points(passive, true),
                },
            ],
            crosses,
            bands,
        },
    )
}

pub fn run(args: TradeoffArgs) -> Result<ExitCode> {
    let limits = checked_limits(args.limits.as_deref())?;
    let config = args.config()?;
    let road = args.road.road();
    road.validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", super::flag_of(e.field)))?;
    let rows = sweep(&config, &args, &limits)?;
    if let Some(path) = &args.plot {
        picture(path, &args, &rows)?;
    }
    if args.json {
        super::print_out(&format!("{}\n", serde_json::to_string(&rows)?))?;
    } else {
        super::print_out(&format!(
            "{}optimiser   N {}, G {} per run, seed {}; two runs per limit, warm-started\n",
            table(&rows, args.passive_damping),
            config.optimiser.population,
            config.optimiser.generations,
            config.optimiser.seed
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_limits_are_one_to_five_by_half() {
        assert_eq!(
            default_limits(),
            vec![1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
        );
    }

    #[test]
    fn limits_are_sorted_and_checked() {
        assert_eq!(
            checked_limits(Some(&[3.0, 1.0, 3.0])).unwrap(),
            vec![1.0, 3.0]
        );
        assert!(checked_limits(Some(&[1.0, 0.0])).is_err());
        assert!(checked_limits(Some(&[f64::NAN])).is_err());
        assert!(checked_limits(Some(&[])).is_err());
    }
}
