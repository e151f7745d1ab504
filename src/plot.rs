//! PNG line plots (plotters' bitmap backend). Text is drawn with the DejaVu Sans font of the
//! system (Debian package `fonts-dejavu-core`), loaded once.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

/// Where the font is looked for.
const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// One curve of a plot.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// The points (x, y).
    pub points: &'a [(f64, f64)],
    /// Drawn as markers (true) or as a line (false).
    pub markers: bool,
}

/// A plot's labels.
pub struct Axes<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// Label of the x axis, with its unit.
    pub x: &'a str,
    /// Label of the y axis, with its unit.
    pub y: &'a str,
    /// Same length per unit on both axes (shapes, e.g. a filament seen from the side), with
    /// both in the same unit (`line_plot` only).
    pub equal_aspect: bool,
}

fn register_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes = FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).ok_or_else(|| {
            format!("no font for plot labels at {FONT_PATHS:?}; install it with `apt-get install fonts-dejavu-core`")
        })?;
        plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into_boxed_slice()))
            .map_err(|_| "the DejaVu Sans font file could not be parsed".to_string())
    })
    .clone()
}

/// The power of ten that brings the largest magnitude of `values` into [1, 10), or 0.
fn decade(values: impl Iterator<Item = f64>) -> i32 {
    let max = values.fold(0.0f64, |a, v| a.max(v.abs()));
    if max > 0.0 && max.is_finite() {
        max.log10().floor() as i32
    } else {
        0
    }
}

/// An axis label with the scale factor the values were divided by, e.g. "energy (erg) [x 1e-17]".
fn scaled_label(label: &str, exp: i32) -> String {
    if exp == 0 {
        label.to_string()
    } else {
        format!("{label}  [x 1e{exp}]")
    }
}

/// Writes a 900 x 600 PNG line plot of `series` to `path`. Each axis is scaled by a power of ten
/// shown in its label, so tick labels stay readable for quantities like 1e-17 erg.
pub fn line_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), String> {
    register_font()?;
    let ex = decade(series.iter().flat_map(|s| s.points).map(|p| p.0));
    let ey = if axes.equal_aspect {
        ex
    } else {
        decade(series.iter().flat_map(|s| s.points).map(|p| p.1))
    };
    let (sx, sy) = (10f64.powi(-ex), 10f64.powi(-ey));
    let scaled: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| s.points.iter().map(|p| (p.0 * sx, p.1 * sy)).collect())
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in scaled.iter().flatten() {
        (x0, x1, y0, y1) = (x0.min(p.0), x1.max(p.0), y0.min(p.1), y1.max(p.1));
    }
    if x0.is_nan() || x0 >= x1 {
        (x0, x1) = (x0 - 1.0, x1 + 1.0);
    }
    if y0.is_nan() || y0 >= y1 {
        (y0, y1) = (y0 - 1.0, y1 + 1.0);
    }
    if axes.equal_aspect {
        // The plot area is about 780 x 490 pixels: widen the narrower range about its middle.
        let (w, h) = (780.0, 490.0);
        let per_pixel = ((x1 - x0) / w).max((y1 - y0) / h);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        (x0, x1) = (cx - 0.5 * per_pixel * w, cx + 0.5 * per_pixel * w);
        (y0, y1) = (cy - 0.5 * per_pixel * h, cy + 0.5 * per_pixel * h);
    }
    let pad = 0.05 * (y1 - y0);
    let err = |e: &dyn std::fmt::Display| format!("writing plot {}: {e}", path.display());
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(axes.title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(scaled_label(axes.x, ex))
        .y_desc(scaled_label(axes.y, ey))
        .draw()
        .map_err(|e| err(&e))?;
    draw_series(&mut chart, series, &scaled, false).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Writes a 900 x 600 PNG plot of `series` on logarithmic x and y axes to `path` (for
/// work-precision diagrams: error against run time). Every series is drawn as a line through
/// its points, with markers where `markers` is set; points with x <= 0 or y <= 0 (which a log
/// axis cannot show) are left out. The axes span the points' decades.
pub fn log_log_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), String> {
    register_font()?;
    let kept: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                .collect()
        })
        .collect();
    let span = |f: fn(&(f64, f64)) -> f64| {
        let (lo, hi) = kept
            .iter()
            .flatten()
            .map(f)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        if lo.is_finite() && hi > 0.0 {
            (
                10f64.powf(lo.log10().floor()),
                10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
            )
        } else {
            (1.0, 10.0)
        }
    };
    let (x0, x1) = span(|p| p.0);
    let (y0, y1) = span(|p| p.1);
    let err = |e: &dyn std::fmt::Display| format!("writing plot {}: {e}", path.display());
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(axes.title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(axes.x)
        .y_desc(axes.y)
        .x_label_formatter(&|v| log_tick(*v))
        .y_label_formatter(&|v| log_tick(*v))
        .draw()
        .map_err(|e| err(&e))?;
    draw_series(&mut chart, series, &kept, true).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// A log axis' tick label: plain for 0.01 to 1e4 ("0.5", "20"), else "1e-5".
fn log_tick(v: f64) -> String {
    if (0.01..1e4).contains(&v) {
        format!("{}", (v * 1e3).round() / 1e3)
    } else {
        format!("{v:.0e}")
    }
}

/// Draws `series` (with their `points` in the chart's coordinates) and the legend: markers
/// where a series has them, a line where it has none or where `lines` is set; series with an
/// empty label have no legend entry (no legend at all if none has a label).
fn draw_series<'a, X, Y>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    series: &[Series],
    points: &[Vec<(f64, f64)>],
    lines: bool,
) -> Result<(), String>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let err = |e: &dyn std::fmt::Display| e.to_string();
    for (i, (s, points)) in series.iter().zip(points).enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if s.markers {
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(|e| err(&e))?;
        }
        if lines || !s.markers {
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| err(&e))?;
        }
        if s.label.is_empty() {
            continue;
        }
        // The legend entry, on an empty series of the same colour.
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(|e| err(&e))?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    if series.iter().all(|s| s.label.is_empty()) {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))
}
