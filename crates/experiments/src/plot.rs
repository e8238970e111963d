//! SVG plots with `plotters`: learning curves (raw and moving average, optionally a CI band).

use std::path::Path;

use plotters::prelude::*;

/// One line of a plot: points, an optional ±band around them, a label and a colour index.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Half-width of a band around each point (same length as `points`), or empty.
    pub band: Vec<f64>,
    /// Palette index.
    pub color: usize,
    /// Draw thin and light (raw data under a moving average).
    pub faint: bool,
}

/// Errors while drawing.
#[derive(Debug, thiserror::Error)]
#[error("{path}: drawing failed: {reason}")]
pub struct PlotError {
    /// The output file.
    pub path: std::path::PathBuf,
    /// What plotters reported.
    pub reason: String,
}

/// Moving average of `ys` over the last `w` values (shorter at the start).
pub fn moving_average(ys: &[f64], w: usize) -> Vec<f64> {
    let w = w.max(1);
    let mut out = Vec::with_capacity(ys.len());
    let mut sum = 0.0;
    for (i, &y) in ys.iter().enumerate() {
        sum += y;
        if i >= w {
            sum -= ys[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

/// Draws `series` into an SVG file at `path`.
pub fn line_chart_svg(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.into(),
        reason: e.to_string(),
    };
    let pts = series.iter().flat_map(|s| {
        s.points.iter().enumerate().map(move |(i, p)| {
            let b = s.band.get(i).copied().unwrap_or(0.0);
            (p.0, p.1 - b, p.1 + b)
        })
    });
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, lo, hi) in pts {
        if x.is_finite() && lo.is_finite() && hi.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(lo);
            y1 = y1.max(hi);
        }
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-9 {
        x1 = x0 + 1.0;
    }
    if y1 - y0 < 1e-9 {
        y1 = y0 + 1.0;
    }
    let pad = (y1 - y0) * 0.05;
    let root = SVGBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    for s in series {
        let c = Palette99::pick(s.color).to_rgba();
        if !s.band.is_empty() {
            let upper = s.points.iter().zip(&s.band).map(|(p, b)| (p.0, p.1 + b));
            let lower: Vec<(f64, f64)> = s
                .points
                .iter()
                .zip(&s.band)
                .map(|(p, b)| (p.0, p.1 - b))
                .collect();
            let poly: Vec<(f64, f64)> = upper.chain(lower.into_iter().rev()).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))
                .map_err(|e| err(&e))?;
        }
        let style = if s.faint {
            c.mix(0.3).stroke_width(1)
        } else {
            c.stroke_width(2)
        };
        let line = chart
            .draw_series(LineSeries::new(s.points.iter().copied(), style))
            .map_err(|e| err(&e))?;
        if !s.faint {
            line.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
