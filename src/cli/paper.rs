//! `speed-advisor paper`: the paper's experiment (its §4, Table 3 and Figs. 6, 7, 9, 10, 12,
//! 13) for the three bump shapes: before (40 km/h, 500/500 N s/m) and after optimisation.

use super::optimize::{optimise, write_trace_csv};
use super::plot::{self, Panel, Series};
use super::SimArgs;
use anyhow::{Context, Result};
use clap::Args;
use plotters::style::RGBColor;
use speed_advisor::model::metrics::{Observer, RmsAccumulator, Sample};
use speed_advisor::model::{simulate_observed, BumpShape, Road, TimeSeries};
use speed_advisor::objective::{Evaluation, Objective};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Folder for the table (table.md), traces (CSV) and pictures.
    #[arg(long, default_value = "docs/paper")]
    out: PathBuf,
    /// Generations G (default from the parameters: the paper's 200).
    #[arg(long)]
    generations: Option<usize>,
    /// RNG seed (default from the parameters).
    #[arg(long)]
    seed: Option<u64>,
    /// Picture format: svg or png.
    #[arg(long, default_value = "png")]
    format: String,
    /// Seconds of response shown in the before/after pictures.
    #[arg(long, default_value_t = 10.0)]
    response_s: f64,
    #[command(flatten)]
    sim: SimArgs,
}

/// One shape's outcome.
struct ShapeResult {
    shape: BumpShape,
    before: Evaluation,
    after: Evaluation,
}

/// The running objective F(t): the weighted rms ratios over the samples up to t.
struct RunningObjective<'a> {
    objective: &'a Objective,
    sums: RmsAccumulator,
    stride: u64,
    until_s: f64,
    points: Vec<(f64, f64)>,
}

impl Observer for RunningObjective<'_> {
    fn observe(&mut self, s: &Sample) {
        let seen = self.sums.samples();
        self.sums.observe(s);
        if s.t_s <= self.until_s && seen.is_multiple_of(self.stride) {
            // The objective of the samples so far: the bound over n samples is F at n.
            let f = self.sums.objective_lower_bound(
                self.sums.samples(),
                &self.objective.config.weights,
                &self.objective.reference.rms.objective_terms(),
            );
            self.points.push((s.t_s, f));
        }
    }
}

/// Samples of a run and its running objective F(t) as (t s, F).
type Responses = (Vec<Sample>, Vec<(f64, f64)>);

/// Time series of `e`'s run: every `stride`-th sample up to `until_s`, and F(t).
fn responses(
    objective: &Objective,
    e: &Evaluation,
    until_s: f64,
    stride: u64,
) -> Result<Responses> {
    let mut series = TimeSeries::new(stride);
    let mut running = RunningObjective {
        objective,
        sums: RmsAccumulator::default(),
        stride,
        until_s,
        points: Vec::new(),
    };
    let mut both = (&mut series, &mut running);
    simulate_observed(
        &objective.vehicle,
        &objective.road,
        &e.point,
        &objective.simulation,
        &mut both,
    )?;
    let samples = series
        .samples
        .into_iter()
        .filter(|s| s.t_s <= until_s)
        .collect();
    Ok((samples, running.points))
}

fn response_figure(
    path: &Path,
    shape: BumpShape,
    objective: &Objective,
    r: &ShapeResult,
    until_s: f64,
) -> Result<()> {
    let stride = 5;
    let (before, f_before) = responses(objective, &r.before, until_s, stride)?;
    let (after, f_after) = responses(objective, &r.after, until_s, stride)?;
    let grey = RGBColor(140, 140, 140);
    let blue = RGBColor(31, 119, 180);
    let label_before = "before (40 km/h, 500/500)".to_string();
    let label_after = format!(
        "after ({:.2} km/h, {:.0}/{:.0})",
        r.after.point.speed_mps * 3.6,
        r.after.point.damping_front_ns_per_m,
        r.after.point.damping_rear_ns_per_m
    );
    let curve = |label: &str, color, samples: &[Sample], f: fn(&Sample) -> f64| Series {
        label: label.to_string(),
        color,
        points: samples.iter().map(|s| (s.t_s, f(s))).collect(),
    };
    let panels = [
        Panel {
            title: "(a) objective F(t) over the samples so far".into(),
            x_label: "t (s)",
            y_label: "F",
            series: vec![
                Series {
                    label: label_before.clone(),
                    color: grey,
                    points: f_before,
                },
                Series {
                    label: label_after.clone(),
                    color: blue,
                    points: f_after,
                },
            ],
        },
        Panel {
            title: "(b) body displacement x_b".into(),
            x_label: "t (s)",
            y_label: "x_b (m)",
            series: vec![
                curve(&label_before, grey, &before, |s| s.body_displacement_m),
                curve(&label_after, blue, &after, |s| s.body_displacement_m),
            ],
        },
        Panel {
            title: "(c) front suspension deflection".into(),
            x_label: "t (s)",
            y_label: "deflection (m)",
            series: vec![
                curve(&label_before, grey, &before, |s| s.deflection_front_m),
                curve(&label_after, blue, &after, |s| s.deflection_front_m),
            ],
        },
        Panel {
            title: "(d) front dynamic tyre load".into(),
            x_label: "t (s)",
            y_label: "load (N)",
            series: vec![
                curve(&label_before, grey, &before, |s| s.tyre_load_front_n),
                curve(&label_after, blue, &after, |s| s.tyre_load_front_n),
            ],
        },
    ];
    plot::panels(
        path,
        &format!("{shape} bumps: response before and after optimisation"),
        &panels,
    )
}

/// Table 3's layout: one column pair (before, after) per shape.
fn table(results: &[ShapeResult]) -> String {
    let mut out = String::from("| parameter |");
    for r in results {
        out += &format!(" {} before | {} after |", r.shape, r.shape);
    }
    out += "\n|---|";
    out += &"---|---|".repeat(results.len());
    out += "\n";
    type Row = (&'static str, fn(&Evaluation) -> String);
    let rows: [Row; 11] = [
        ("v (km/h)", |e| format!("{:.2}", e.point.speed_mps * 3.6)),
        ("C_f2 (N s/m)", |e| {
            format!("{:.0}", e.point.damping_front_ns_per_m)
        }),
        ("C_r2 (N s/m)", |e| {
            format!("{:.0}", e.point.damping_rear_ns_per_m)
        }),
        ("rms x_b (m)", |e| {
            format!("{:.4}", e.metrics.rms.body_displacement_m)
        }),
        ("rms front deflection (m)", |e| {
            format!("{:.4}", e.metrics.rms.deflection_front_m)
        }),
        ("rms rear deflection (m)", |e| {
            format!("{:.4}", e.metrics.rms.deflection_rear_m)
        }),
        ("rms front tyre load (N)", |e| {
            format!("{:.1}", e.metrics.rms.tyre_load_front_n)
        }),
        ("rms rear tyre load (N)", |e| {
            format!("{:.1}", e.metrics.rms.tyre_load_rear_n)
        }),
        ("rms body acceleration (m/s²)", |e| {
            format!("{:.4}", e.metrics.rms.body_acceleration_mps2)
        }),
        ("objective F", |e| format!("{:.4}", e.objective)),
        ("improvement (%)", |e| {
            format!("{:.2}", 100.0 * (1.0 - e.objective))
        }),
    ];
    for (name, cell) in rows {
        out += &format!("| {name} |");
        for r in results {
            out += &format!(" {} | {} |", cell(&r.before), cell(&r.after));
        }
        out += "\n";
    }
    out
}

pub fn run(args: PaperArgs) -> Result<ExitCode> {
    let mut config = args.sim.config()?;
    // The paper's experiment is an optimisation of its own objective, Eq. 19.
    config.objective.mode = speed_advisor::objective::ObjectiveMode::Paper;
    if let Some(g) = args.generations {
        config.optimiser.generations = g;
    }
    if let Some(seed) = args.seed {
        config.optimiser.seed = seed;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ext = if args.format.eq_ignore_ascii_case("svg") {
        "svg"
    } else {
        "png"
    };
    let mut results = Vec::new();
    let mut timing = String::new();
    for shape in BumpShape::ALL {
        let road = Road::new(shape);
        let (optimiser, elapsed_s) = optimise(&config, &road, &format!("{shape}: "))?;
        let objective = optimiser.objective().clone();
        let before = objective.evaluate(&config.objective.reference)?;
        let result = ShapeResult {
            shape,
            before,
            after: *optimiser.best(),
        };
        write_trace_csv(
            &args.out.join(format!("{shape}_trace.csv")),
            optimiser.trace(),
        )?;
        plot::convergence(
            &args.out.join(format!("{shape}_convergence.{ext}")),
            &format!("{shape} bumps: immune algorithm convergence"),
            optimiser.trace(),
        )?;
        response_figure(
            &args.out.join(format!("{shape}_response.{ext}")),
            shape,
            &objective,
            &result,
            args.response_s,
        )?;
        timing += &format!(
            "| {shape} | {} | {} | {:.1} |\n",
            optimiser.generation(),
            optimiser.evaluations(),
            elapsed_s
        );
        results.push(result);
    }
    let mut md = table(&results);
    md += &format!(
        "\nRun: N {}, G {}, seed {}, horizon {} s, dt {} s, unbounded fields with MODEL.md's default road.\n\n| shape | generations | evaluations | wall time (s) |\n|---|---|---|---|\n{timing}",
        config.optimiser.population,
        config.optimiser.generations,
        config.optimiser.seed,
        config.simulation.horizon_s,
        config.simulation.dt_s
    );
    std::fs::write(args.out.join("table.md"), &md)?;
    print!("{md}");
    Ok(ExitCode::SUCCESS)
}
