//! Pictures: optimiser convergence and response curves over time (plotters; SVG or PNG by
//! the file's extension).

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use speed_advisor::optimiser::GenerationTrace;
use speed_advisor::units::mps_to_kmh;
use std::path::Path;

/// One curve: a label, a colour and its (x, y) points.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// One panel: a title, axis labels and its curves.
pub struct Panel<'a> {
    pub title: String,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series>,
}

fn bounds_of(panel: &Panel) -> (f64, f64, f64, f64) {
    let pts = panel.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-12 + y1.abs() * 1e-6);
    (x0, if x1 > x0 { x1 } else { x0 + 1.0 }, y0 - pad, y1 + pad)
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| anyhow!("{e}"))?;
    let cols = if panels.len() > 1 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    for (panel, area) in panels.iter().zip(areas) {
        let (x0, x1, y0, y1) = bounds_of(panel);
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for s in &panel.series {
            let color = s.color;
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| anyhow!("{e}"))?
                .label(s.label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                });
        }
        if panel.series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    root.present().map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Draws `panels` in a grid of two columns into `path` (.svg, else PNG).
pub fn panels(path: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    let size = (1200, 400 * panels.len().div_ceil(2) as u32 + 40);
    if is_svg(path) {
        draw_panels(
            SVGBackend::new(path, size).into_drawing_area(),
            title,
            panels,
        )
    } else {
        draw_panels(
            BitMapBackend::new(path, size).into_drawing_area(),
            title,
            panels,
        )
    }
}

/// The paper's convergence figure: best affinity, v (km/h), C_f2 and C_r2 per generation.
pub fn convergence(path: &Path, title: &str, trace: &[GenerationTrace]) -> Result<()> {
    let series = |label: &str, color, f: &dyn Fn(&GenerationTrace) -> f64| Series {
        label: label.to_string(),
        color,
        points: trace.iter().map(|t| (t.generation as f64, f(t))).collect(),
    };
    let blue = RGBColor(31, 119, 180);
    let list = [
        Panel {
            title: "(a) affinity 1/F".into(),
            x_label: "generation",
            y_label: "affinity",
            series: vec![
                series("best", blue, &|t| t.best.affinity),
                series("population mean", RGBColor(255, 127, 14), &|t| {
                    t.mean_affinity
                }),
            ],
        },
        Panel {
            title: "(b) speed v of the best".into(),
            x_label: "generation",
            y_label: "v (km/h)",
            series: vec![series("v", blue, &|t| mps_to_kmh(t.best.point.speed_mps))],
        },
        Panel {
            title: "(c) front damping C_f2 of the best".into(),
            x_label: "generation",
            y_label: "C_f2 (N s/m)",
            series: vec![series("C_f2", blue, &|t| {
                t.best.point.damping_front_ns_per_m
            })],
        },
        Panel {
            title: "(d) rear damping C_r2 of the best".into(),
            x_label: "generation",
            y_label: "C_r2 (N s/m)",
            series: vec![series("C_r2", blue, &|t| {
                t.best.point.damping_rear_ns_per_m
            })],
        },
    ];
    panels(path, title, &list)
}

/// A labelled interval of x, drawn as a background stripe and as its own labelled bar.
pub struct Band {
    pub label: String,
    /// Lower end of x (the axis' start when below it).
    pub from: f64,
    /// Upper end of x (`f64::INFINITY` for an open band).
    pub to: f64,
    pub color: RGBColor,
}

/// One chart of curves (lines with dots) over `bands`, plus `crosses` (points drawn as ×,
/// not joined), x over `x_range`, y from 0. Bands may overlap: each is shaded lightly over
/// the whole height (overlaps look darker) and gets its own labelled bar in a row above the
/// curves, so that every band's exact extent stays readable.
pub struct BandedChart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x_range: (f64, f64),
    pub series: Vec<Series>,
    pub crosses: Vec<Series>,
    pub bands: Vec<Band>,
}

fn draw_banded<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, c: &BandedChart) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    root.fill(&WHITE).map_err(e)?;
    let (x0, x1) = c.x_range;
    let y_max = c
        .series
        .iter()
        .chain(&c.crosses)
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(1.0_f64, f64::max);
    // The curves use the lower part; the band rows sit above them.
    let row_h = y_max * 0.08;
    let rows_y0 = y_max * 1.08;
    let top = rows_y0 + row_h * c.bands.len() as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(c.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, 0.0..top)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(c.x_label)
        .y_desc(c.y_label)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    for (i, b) in c.bands.iter().enumerate() {
        let (a, z) = (b.from.max(x0), b.to.min(x1));
        if a >= z {
            continue;
        }
        let y = rows_y0 + row_h * i as f64;
        chart
            .draw_series([
                Rectangle::new([(a, 0.0), (z, rows_y0)], b.color.mix(0.10).filled()),
                Rectangle::new(
                    [(a, y + 0.1 * row_h), (z, y + 0.9 * row_h)],
                    b.color.mix(0.45).filled(),
                ),
            ])
            .map_err(e)?;
        chart
            .draw_series(std::iter::once(Text::new(
                b.label.clone(),
                (a + (x1 - x0) * 0.005, y + 0.75 * row_h),
                ("sans-serif", 13),
            )))
            .map_err(e)?;
    }
    for s in &c.series {
        let color = s.color;
        chart
            .draw_series(LineSeries::new(
                s.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(e)?
            .label(s.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
        chart
            .draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))
            .map_err(e)?;
    }
    for s in &c.crosses {
        let color = s.color;
        chart
            .draw_series(
                s.points
                    .iter()
                    .map(|&p| Cross::new(p, 5, color.stroke_width(2))),
            )
            .map_err(e)?
            .label(s.label.as_str())
            .legend(move |(x, y)| Cross::new((x + 8, y), 5, color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Draws `chart` into `path` (.svg, else PNG), 1000 × 640.
pub fn banded(path: &Path, chart: &BandedChart) -> Result<()> {
    let size = (1000, 640);
    if is_svg(path) {
        draw_banded(SVGBackend::new(path, size).into_drawing_area(), chart)
    } else {
        draw_banded(BitMapBackend::new(path, size).into_drawing_area(), chart)
    }
}

/// Whether `path` names an SVG file (else PNG is written).
fn is_svg(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"))
}
