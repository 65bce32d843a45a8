//! Pictures: optimiser convergence and response curves over time (plotters; SVG or PNG by
//! the file's extension).

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use speed_advisor::optimiser::GenerationTrace;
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
    let is_svg = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if is_svg {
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
            series: vec![series("v", blue, &|t| t.best.point.speed_mps * 3.6)],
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
