//! `speed-advisor paper`: the paper's experiment (its §4, Table 3 and Figs. 6-14) for the
//! three bump shapes: before (40 km/h, 500/500 N s/m) and after optimisation, plus the ISO
//! 2631-1 comfort figures of both points.

use super::optimize::{optimise, write_trace_csv};
use super::plot::{self, Panel, Series};
use super::{SearchArgs, SimArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use plotters::style::RGBColor;
use speed_advisor::model::comfort::ComfortAccumulator;
use speed_advisor::model::metrics::{Observer, RmsAccumulator, Sample};
use speed_advisor::model::{simulate_observed, BumpShape, OperatingPoint, Road, TimeSeries};
use speed_advisor::objective::{Evaluation, Objective, ObjectiveMode};
use speed_advisor::units::mps_to_kmh;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Folder for the table (table.md), traces (CSV) and pictures.
    #[arg(long, default_value = "docs/paper")]
    out: PathBuf,
    #[command(flatten)]
    search: SearchArgs,
    /// Picture format.
    #[arg(long, default_value = "png", value_name = "png|svg")]
    format: PictureFormat,
    /// Seconds of response shown in the before/after pictures.
    #[arg(long, default_value_t = 10.0)]
    response_s: f64,
    /// Do not optimise: take each shape's "after" point from the last row of
    /// `<out>/<shape>_trace.csv` (an earlier run's trace) and write only the comfort figures
    /// (`<shape>_comfort.<format>`) and `comfort.md`, leaving the earlier run's files as
    /// they are.
    #[arg(long)]
    comfort_from_traces: bool,
    #[command(flatten)]
    sim: SimArgs,
}

/// The format of `paper`'s pictures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PictureFormat {
    Png,
    Svg,
}

// By hand rather than clap's ValueEnum: a bad value gets one line, as every other flag's.
impl std::str::FromStr for PictureFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "png" => Ok(PictureFormat::Png),
            "svg" => Ok(PictureFormat::Svg),
            _ => Err(format!(
                "unknown picture format '{s}' (expected png or svg)"
            )),
        }
    }
}

impl PictureFormat {
    /// The file name extension, without the dot.
    fn extension(self) -> &'static str {
        match self {
            PictureFormat::Png => "png",
            PictureFormat::Svg => "svg",
        }
    }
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

/// The "before" (grey) and "after" (blue) curves of one shape's figures, labelled with each
/// point's speed (km/h) and dampers (N s/m), so that every figure of a shape reads alike.
fn before_after(r: &ShapeResult, before: Vec<(f64, f64)>, after: Vec<(f64, f64)>) -> Vec<Series> {
    let label = |name: &str, p: &OperatingPoint| {
        format!(
            "{name} ({:.2} km/h, {:.0}/{:.0})",
            mps_to_kmh(p.speed_mps),
            p.damping_front_ns_per_m,
            p.damping_rear_ns_per_m
        )
    };
    vec![
        Series {
            label: label("before", &r.before.point),
            color: RGBColor(140, 140, 140),
            points: before,
        },
        Series {
            label: label("after", &r.after.point),
            color: RGBColor(31, 119, 180),
            points: after,
        },
    ]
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
    let curves = |f: fn(&Sample) -> f64| {
        let points = |samples: &[Sample]| samples.iter().map(|s| (s.t_s, f(s))).collect();
        before_after(r, points(&before), points(&after))
    };
    let panels = [
        Panel {
            title: "(a) objective F(t) over the samples so far".into(),
            x_label: "t (s)",
            y_label: "F",
            series: before_after(r, f_before, f_after),
        },
        Panel {
            title: "(b) body displacement x_b".into(),
            x_label: "t (s)",
            y_label: "x_b (m)",
            series: curves(|s| s.body_displacement_m),
        },
        Panel {
            title: "(c) front suspension deflection".into(),
            x_label: "t (s)",
            y_label: "deflection (m)",
            series: curves(|s| s.deflection_front_m),
        },
        Panel {
            title: "(d) front dynamic tyre load".into(),
            x_label: "t (s)",
            y_label: "load (N)",
            series: curves(|s| s.tyre_load_front_n),
        },
    ];
    plot::panels(
        path,
        &format!("{shape} bumps: response before and after optimisation"),
        &panels,
    )
}

/// Body acceleration and the Wk-weighted vertical acceleration a_wz of one seat over time.
struct SeatResponse {
    comfort: ComfortAccumulator<1>,
    seat: usize,
    stride: u64,
    until_s: f64,
    seen: u64,
    body_mps2: Vec<(f64, f64)>,
    weighted_mps2: Vec<(f64, f64)>,
}

impl Observer for SeatResponse {
    fn observe(&mut self, s: &Sample) {
        // Every sample goes through the filters; only every stride-th is kept for the plot.
        self.comfort.observe(&s.ride());
        if s.t_s <= self.until_s && self.seen.is_multiple_of(self.stride) {
            self.body_mps2.push((s.t_s, s.body_acceleration_mps2));
            self.weighted_mps2
                .push((s.t_s, self.comfort.weighted_vertical_mps2(self.seat)[0]));
        }
        self.seen += 1;
    }
}

/// The rearmost seat: index and position (m forward of the CG).
fn rear_seat(objective: &Objective) -> (usize, f64) {
    objective
        .simulation
        .seats
        .as_slice()
        .iter()
        .copied()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |best, (i, p)| {
                if p < best.1 {
                    (i, p)
                } else {
                    best
                }
            },
        )
}

/// (body acceleration, a_wz at `seat`) of `point`'s run up to `until_s`, as (t s, m/s²).
type SeatCurves = (Vec<(f64, f64)>, Vec<(f64, f64)>);

fn seat_response(
    objective: &Objective,
    point: &OperatingPoint,
    seat: usize,
    until_s: f64,
    stride: u64,
) -> Result<SeatCurves> {
    let mut r = SeatResponse {
        comfort: ComfortAccumulator::new(objective.simulation.seats, objective.simulation.dt_s),
        seat,
        stride,
        until_s,
        seen: 0,
        body_mps2: Vec::new(),
        weighted_mps2: Vec::new(),
    };
    simulate_observed(
        &objective.vehicle,
        &objective.road,
        point,
        &objective.simulation,
        &mut r,
    )?;
    Ok((r.body_mps2, r.weighted_mps2))
}

/// The paper's Figs. 8, 11 and 14 (body acceleration before and after) and the Wk-weighted
/// rear-seat acceleration a_wz of the same runs.
fn comfort_figure(
    path: &Path,
    shape: BumpShape,
    objective: &Objective,
    r: &ShapeResult,
    until_s: f64,
) -> Result<()> {
    let stride = 5;
    let (seat, position_m) = rear_seat(objective);
    let (body_before, wk_before) =
        seat_response(objective, &r.before.point, seat, until_s, stride)?;
    let (body_after, wk_after) = seat_response(objective, &r.after.point, seat, until_s, stride)?;
    let mtvv = |e: &Evaluation| e.metrics.comfort.worst_mtvv_mps2;
    let panels = [
        Panel {
            title: "(a) body acceleration at the CG".into(),
            x_label: "t (s)",
            y_label: "acceleration (m/s^2)",
            series: before_after(r, body_before, body_after),
        },
        Panel {
            title: format!(
                "(b) Wk-weighted vertical a_wz, rear seat ({position_m:+.2} m); worst-seat MTVV {:.2} before, {:.2} after",
                mtvv(&r.before),
                mtvv(&r.after)
            ),
            x_label: "t (s)",
            y_label: "a_wz (m/s^2)",
            series: before_after(r, wk_before, wk_after),
        },
    ];
    plot::panels(
        path,
        &format!("{shape} bumps: acceleration and ISO 2631-1 comfort before and after"),
        &panels,
    )
}

/// The comfort and safety view of the before and after points, against the limits in force.
fn comfort_table(results: &[ShapeResult], objective: &Objective) -> String {
    let mut out = table_head("figure", results);
    type Row = (&'static str, fn(&Evaluation) -> String);
    let rows: [Row; 8] = [
        ("v (km/h)", |e| {
            format!("{:.2}", mps_to_kmh(e.point.speed_mps))
        }),
        ("worst-seat MTVV (m/s²)", |e| {
            format!("{:.3}", e.metrics.comfort.worst_mtvv_mps2)
        }),
        ("worst-seat VDV (m/s^1.75)", |e| {
            format!("{:.3}", e.metrics.comfort.worst_vdv_mps1_75)
        }),
        ("least tyre load ratio", |e| {
            let s = &e.metrics.safety;
            format!(
                "{:.3}",
                s.min_tyre_load_ratio_front.min(s.min_tyre_load_ratio_rear)
            )
        }),
        ("largest deflection (m)", |e| {
            let s = &e.metrics.safety;
            format!(
                "{:.4}",
                s.max_deflection_front_m.max(s.max_deflection_rear_m)
            )
        }),
        ("violation V", |e| format!("{:.3}", e.violation)),
        ("feasible", |e| {
            if e.feasible { "yes" } else { "no" }.to_string()
        }),
        ("paper F", |e| format!("{:.4}", e.paper_objective)),
    ];
    for (name, cell) in rows {
        out += &format!("| {name} |");
        for r in results {
            out += &format!(" {} | {} |", cell(&r.before), cell(&r.after));
        }
        out += "\n";
    }
    let l = &objective.config.limits;
    out += &format!(
        "\nLimits: worst-seat MTVV <= {} m/s², least tyre load ratio >= {}, largest |deflection| <= {} m; seats at {:?} m from the CG.\n",
        l.mtvv_limit_mps2,
        l.min_tyre_load_ratio,
        l.max_deflection_m,
        objective.simulation.seats.as_slice()
    );
    out
}

/// The "after" point of an earlier run: the best antibody of the last row of its trace CSV
/// (written by [`write_trace_csv`]).
fn after_from_trace(path: &Path) -> Result<OperatingPoint> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--comfort-from-traces: reading {}", path.display()))?;
    let last = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .last()
        .with_context(|| format!("--comfort-from-traces: {} has no rows", path.display()))?;
    let cells: Vec<&str> = last.split(',').collect();
    let number = |i: usize| -> Result<f64> {
        cells
            .get(i)
            .and_then(|c| c.trim().parse::<f64>().ok())
            .with_context(|| {
                format!(
                    "--comfort-from-traces: {}: column {} of the last row is not a number",
                    path.display(),
                    i + 1
                )
            })
    };
    Ok(OperatingPoint {
        speed_mps: number(3)?,
        damping_front_ns_per_m: number(4)?,
        damping_rear_ns_per_m: number(5)?,
    })
}

/// The head of a markdown table with a first column `first` and one column pair (before,
/// after) per shape.
fn table_head(first: &str, results: &[ShapeResult]) -> String {
    let mut out = format!("| {first} |");
    for r in results {
        out += &format!(" {} before | {} after |", r.shape, r.shape);
    }
    out += "\n|---|";
    out += &"---|---|".repeat(results.len());
    out += "\n";
    out
}

/// Table 3's layout: one column pair (before, after) per shape.
fn table(results: &[ShapeResult]) -> String {
    let mut out = table_head("parameter", results);
    type Row = (&'static str, fn(&Evaluation) -> String);
    let rows: [Row; 11] = [
        ("v (km/h)", |e| {
            format!("{:.2}", mps_to_kmh(e.point.speed_mps))
        }),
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
    // The paper's experiment is an optimisation of its own objective, Eq. 19: another
    // objective asked for here would be silently replaced, so it is refused.
    if args.sim.objective == Some(ObjectiveMode::Comfort) {
        bail!(
            "--objective comfort: paper runs the paper's objective (Eq. 19); for the comfort \
             objective use optimize or tradeoff --objective comfort"
        );
    }
    let mut config = args.sim.config()?;
    config.objective.mode = ObjectiveMode::Paper;
    args.search.apply(&mut config.optimiser);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ext = args.format.extension();
    let mut results = Vec::new();
    let mut timing = String::new();
    let mut last_objective = None;
    for shape in BumpShape::ALL {
        let road = Road::new(shape);
        if args.comfort_from_traces {
            let vehicle = speed_advisor::model::Vehicle::new(config.vehicle.clone())?;
            let objective = Objective::new(
                vehicle,
                road,
                config.simulation,
                config.objective_config(config.bounds.speed_mps.max),
            )?;
            let after = after_from_trace(&args.out.join(format!("{shape}_trace.csv")))?;
            let result = ShapeResult {
                shape,
                before: objective.evaluate(&config.objective.reference)?,
                after: objective.evaluate(&after)?,
            };
            comfort_figure(
                &args.out.join(format!("{shape}_comfort.{ext}")),
                shape,
                &objective,
                &result,
                args.response_s,
            )?;
            results.push(result);
            last_objective = Some(objective);
            continue;
        }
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
        comfort_figure(
            &args.out.join(format!("{shape}_comfort.{ext}")),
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
        last_objective = Some((*objective).clone());
    }
    if let Some(objective) = &last_objective {
        let comfort = comfort_table(&results, objective);
        std::fs::write(args.out.join("comfort.md"), &comfort)?;
        if args.comfort_from_traces {
            super::print_out(&comfort)?;
            return Ok(ExitCode::SUCCESS);
        }
    }
    let mut md = table(&results);
    md += &format!(
        "\nRun: N {}, G {}, seed {}, horizon {} s, dt {} s, unbounded fields with docs/model.md's default road.\n\n| shape | generations | evaluations | wall time (s) |\n|---|---|---|---|\n{timing}",
        config.optimiser.population,
        config.optimiser.generations,
        config.optimiser.seed,
        config.simulation.horizon_s,
        config.simulation.dt_s
    );
    std::fs::write(args.out.join("table.md"), &md)?;
    super::print_out(&md)?;
    Ok(ExitCode::SUCCESS)
}
