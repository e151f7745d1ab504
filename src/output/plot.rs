//! Figures: line plots, log-log plots and panels of coloured points, each written as a PNG and
//! an SVG twin (`name.png` and `name.svg`, for a paper) from one drawing generic over plotters'
//! backends; and animations of panels as GIFs. Every file is written under a temporary name
//! (`name.tmp.png`) and renamed into place, so a reader never sees half a figure. Text is drawn
//! with the DejaVu Sans font of the system (Debian package `fonts-dejavu-core`), loaded once.
//!
//! Axes read in their unit: plotters puts the ticks at 1, 2 or 5 x 10^k, and their labels are
//! plain ("0.05", "20") or, for values far from 1, scientific ("2.5e-17"), never a decade factor
//! beside the axis label ([`tick_label`]); a unit with smaller or larger forms of its name reads
//! in the one that fits its values (ms for a run of 2 ms, 1/µm for 1e5 /cm: [`prefixed`]).

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
pub use plotters::style::RGBColor;

/// Where the font is looked for.
const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// The size (pixels) of a line plot.
const PLOT_SIZE: (u32, u32) = (900, 600);

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A solid line through the points.
    Line,
    /// A dashed line through the points (e.g. a fit over its window).
    Dashed,
    /// A marker at each point.
    Markers,
    /// A line through the points with a marker at each.
    MarkedLine,
}

/// One curve of a plot.
pub struct Series<'a> {
    /// Legend label; an empty label has no legend entry.
    pub label: &'a str,
    /// The points (x, y), in the axes' units.
    pub points: &'a [(f64, f64)],
    /// How it is drawn.
    pub style: Style,
    /// Its colour; `None`: the next colour of plotters' palette (by the series' index).
    pub colour: Option<RGBColor>,
}

/// An axis: the quantity and the unit its values are given in, e.g. `time`, `s`. The label
/// reads "time (s)", or "time (ms)" when [`prefixed`] rescales the values.
#[derive(Debug, Clone, Copy)]
pub struct Axis<'a> {
    /// The quantity, e.g. "time" or "z above the base".
    pub name: &'a str,
    /// The unit of the values, e.g. "s", "nm", "1/cm"; empty for a pure number.
    pub unit: &'a str,
}

impl Axis<'_> {
    /// The label with `unit` (the axis' unit or its prefixed form): "time (ms)".
    fn label(&self, unit: &str) -> String {
        if unit.is_empty() {
            self.name.to_string()
        } else {
            format!("{} ({unit})", self.name)
        }
    }
}

/// A plot's title and axes.
pub struct Axes<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// The x axis.
    pub x: Axis<'a>,
    /// The y axis.
    pub y: Axis<'a>,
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

/// The factor values in `unit` are divided by, and the unit they then read in, for an axis
/// whose largest magnitude is `max`: a unit with smaller or larger forms of its own name (s:
/// ms, µs; 1/cm: 1/µm, 1/nm; rad/cm: rad/µm, rad/nm) moves to the one that brings `max` into
/// [1, 1000) where it is below 0.01 or from 1e4 up in the unit itself; other units stay as
/// they are (their tick labels go scientific where needed, [`tick_label`]).
pub fn prefixed(unit: &str, max: f64) -> (f64, String) {
    // Each unit's forms, largest factor first.
    let forms: &[(f64, &str)] = match unit {
        "s" => &[(1.0, "s"), (1e-3, "ms"), (1e-6, "µs")],
        "1/cm" => &[(1e7, "1/nm"), (1e4, "1/µm"), (1.0, "1/cm")],
        "rad/cm" => &[(1e7, "rad/nm"), (1e4, "rad/µm"), (1.0, "rad/cm")],
        _ => &[],
    };
    if forms.is_empty() || !(max > 0.0 && max.is_finite()) || (1e-2..1e4).contains(&max) {
        return (1.0, unit.to_string());
    }
    let &(f, u) = forms
        .iter()
        .find(|(f, _)| max >= *f)
        .unwrap_or(&forms[forms.len() - 1]);
    (f, u.to_string())
}

/// The power of ten that brings the largest magnitude of `values` into [1, 10), or 0: the
/// scale a chart is drawn at internally (plotters places no ticks on a span below 2e-16), its
/// tick labels still reading the values themselves.
fn decade(values: impl Iterator<Item = f64>) -> i32 {
    let max = values
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    if max > 0.0 {
        max.log10().floor() as i32
    } else {
        0
    }
}

/// A time `t` (s) as read beside others up to `max` (s): "0.125 s", or "1.500 ms" where
/// [`prefixed`] reads such times in ms.
pub fn time_label(t: f64, max: f64) -> String {
    let (f, unit) = prefixed("s", max);
    format!("{:.3} {unit}", t / f)
}

/// The label of tick `v` on an axis whose ticks are multiples of `resolution` (or coarser) and
/// whose largest magnitude is `max`: plain decimals with no trailing zeros for 1e-3 <= max <
/// 1e5 ("0.05", "20", "-2.5"), else scientific ("2.5e-17", "1e6"); "0" at zero.
pub fn tick_label(v: f64, max: f64, resolution: f64) -> String {
    if !v.is_finite() || !resolution.is_finite() || resolution <= 0.0 {
        return format!("{v}");
    }
    if v.abs() < 0.5 * resolution {
        return "0".into();
    }
    let digits = |from: f64| (from - resolution.log10().floor()).max(0.0) as usize;
    if (1e-3..1e5).contains(&max) {
        let text = format!("{v:.*}", digits(0.0));
        trim_zeros(&text).to_string()
    } else {
        let text = format!("{v:.*e}", digits(v.abs().log10().floor()));
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exponent}", trim_zeros(mantissa))
    }
}

/// `text` (a decimal number) without trailing zeros after its point, nor a trailing point.
fn trim_zeros(text: &str) -> &str {
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.')
    } else {
        text
    }
}

/// The tick labeller of a linear axis drawn over `range` at `scale` (a drawn value v is the
/// value v * scale, [`decade`]): ticks (1, 2 or 5 x 10^k, plotters' choice) are multiples of a
/// hundredth of the span's decade.
fn linear_ticks((lo, hi): (f64, f64), scale: f64) -> impl Fn(&f64) -> String {
    let resolution = 10f64.powf((hi - lo).abs().log10().floor() - 2.0) * scale;
    let max = lo.abs().max(hi.abs()) * scale;
    move |v| tick_label(*v * scale, max, resolution)
}

/// A log axis' tick label: each tick read on its own, to three digits ("0.5", "20", "1e-5").
fn log_tick(v: &f64) -> String {
    tick_label(*v, v.abs(), v.abs() * 1e-2)
}

/// The ranges `x` and `y` widened about their middles so that a unit has the same length on
/// both in a plot area of `w` x `h` pixels.
fn equal_aspect(x: (f64, f64), y: (f64, f64), (w, h): (f64, f64)) -> ((f64, f64), (f64, f64)) {
    let per_pixel = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
    (
        (cx - 0.5 * per_pixel * w, cx + 0.5 * per_pixel * w),
        (cy - 0.5 * per_pixel * h, cy + 0.5 * per_pixel * h),
    )
}

/// `(lo, hi)` of the finite values, widened by 1 either way when they are all equal (or there
/// are none), so that an axis always spans something.
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo < hi {
        (lo, hi)
    } else if lo.is_finite() {
        (lo - 1.0, hi + 1.0)
    } else {
        (-1.0, 1.0)
    }
}

/// Something drawn on any plotters backend: the PNG and the SVG of a figure are one drawing.
trait Figure {
    /// Draws the figure on `root` (already filled white).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// `fig.png` -> `fig.tmp.png`: the name a file is written under before it is renamed into
/// place (the extension kept, the bitmap backend encodes by it).
fn temporary(path: &Path) -> PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let ext = path.extension().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!("{stem}.tmp.{ext}"))
}

/// Renames the temporary file of `path` ([`temporary`]) into place.
fn commit(path: &Path) -> Result<(), String> {
    std::fs::rename(temporary(path), path)
        .map_err(|e| format!("writing plot {}: {e}", path.display()))
}

/// Writes `figure` (`size` pixels) to `path` (a `.png`) and its SVG twin beside it.
fn write_figure(path: &Path, size: (u32, u32), figure: &impl Figure) -> Result<(), String> {
    register_font()?;
    let svg = path.with_extension("svg");
    let err = |e: &dyn Display| format!("writing plot {}: {e}", path.display());
    {
        let tmp = temporary(path);
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        figure.draw(&root).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    {
        let tmp = temporary(&svg);
        let root = SVGBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        figure.draw(&root).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    commit(path)?;
    commit(&svg)
}

/// The chart builder of a line or log-log plot on `root`: its title, margin and label areas.
fn plot_builder<'a, 'b, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90);
    builder
}

/// A line plot, its points already in the units its axis labels name.
struct LinePlot<'a> {
    title: &'a str,
    labels: (String, String),
    /// The x and y ranges as drawn, and the scales they are drawn at ([`decade`]).
    ranges: ((f64, f64), (f64, f64)),
    scales: (f64, f64),
    series: &'a [Series<'a>],
    points: Vec<Vec<(f64, f64)>>,
}

impl Figure for LinePlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ((x0, x1), (y0, y1)) = self.ranges;
        let mut chart = plot_builder(root, self.title)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        let (xt, yt) = (
            linear_ticks((x0, x1), self.scales.0),
            linear_ticks((y0, y1), self.scales.1),
        );
        chart
            .configure_mesh()
            .x_desc(&self.labels.0)
            .y_desc(&self.labels.1)
            .x_label_formatter(&xt)
            .y_label_formatter(&yt)
            .draw()
            .map_err(|e| e.to_string())?;
        draw_series(&mut chart, self.series, &self.points)
    }
}

/// Writes a 900 x 600 line plot of `series` to `path` (PNG) and its SVG twin. The axes read in
/// their units ([`prefixed`], [`tick_label`]).
pub fn line_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), String> {
    let max_abs = |coord: fn(&(f64, f64)) -> f64| {
        series
            .iter()
            .flat_map(|s| s.points)
            .map(coord)
            .filter(|v| v.is_finite())
            .fold(0.0f64, |a, v| a.max(v.abs()))
    };
    let (fx, ux) = prefixed(axes.x.unit, max_abs(|p| p.0));
    let (fy, uy) = if axes.equal_aspect {
        (fx, ux.clone())
    } else {
        prefixed(axes.y.unit, max_abs(|p| p.1))
    };
    // Drawn at the scales that bring the values near 1 ([`decade`]).
    let (sx, sy) = {
        let ex = decade(series.iter().flat_map(|s| s.points).map(|p| p.0 / fx));
        let ey = if axes.equal_aspect {
            ex
        } else {
            decade(series.iter().flat_map(|s| s.points).map(|p| p.1 / fy))
        };
        (10f64.powi(ex), 10f64.powi(ey))
    };
    let points: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .map(|p| (p.0 / fx / sx, p.1 / fy / sy))
                .collect()
        })
        .collect();
    let x = span(points.iter().flatten().map(|p| p.0));
    let y = span(points.iter().flatten().map(|p| p.1));
    // The plot area is about 780 x 490 pixels.
    let (x, y) = if axes.equal_aspect {
        equal_aspect(x, y, (780.0, 490.0))
    } else {
        (x, y)
    };
    let pad = 0.05 * (y.1 - y.0);
    write_figure(
        path,
        PLOT_SIZE,
        &LinePlot {
            title: axes.title,
            labels: (axes.x.label(&ux), axes.y.label(&uy)),
            ranges: (x, (y.0 - pad, y.1 + pad)),
            scales: (sx, sy),
            series,
            points,
        },
    )
}

/// A log-log plot, its points positive.
struct LogLogPlot<'a> {
    axes: &'a Axes<'a>,
    ranges: ((f64, f64), (f64, f64)),
    series: &'a [Series<'a>],
    points: Vec<Vec<(f64, f64)>>,
}

impl Figure for LogLogPlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ((x0, x1), (y0, y1)) = self.ranges;
        let mut chart = plot_builder(root, self.axes.title)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(self.axes.x.label(self.axes.x.unit))
            .y_desc(self.axes.y.label(self.axes.y.unit))
            .x_label_formatter(&log_tick)
            .y_label_formatter(&log_tick)
            .draw()
            .map_err(|e| e.to_string())?;
        draw_series(&mut chart, self.series, &self.points)
    }
}

/// Writes a 900 x 600 plot of `series` on logarithmic x and y axes to `path` (PNG) and its SVG
/// twin (for work-precision diagrams: error against run time). Points with x <= 0 or y <= 0
/// (which a log axis cannot show) are left out. The axes span the points' decades.
pub fn log_log_plot(path: &Path, axes: &Axes, series: &[Series]) -> Result<(), String> {
    let points: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                .collect()
        })
        .collect();
    let decades = |coord: fn(&(f64, f64)) -> f64| {
        let (lo, hi) = span(points.iter().flatten().map(|p| coord(p).log10()));
        (
            10f64.powf(lo.floor()),
            10f64.powf(hi.ceil().max(lo.floor() + 1.0)),
        )
    };
    write_figure(
        path,
        PLOT_SIZE,
        &LogLogPlot {
            axes,
            ranges: (decades(|p| p.0), decades(|p| p.1)),
            series,
            points,
        },
    )
}

/// Draws `series` (with their `points` in the chart's coordinates) and the legend; series with
/// an empty label have no legend entry (no legend at all if none has a label).
fn draw_series<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    series: &[Series],
    points: &[Vec<(f64, f64)>],
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let err = |e: &dyn Display| e.to_string();
    for (i, (s, points)) in series.iter().zip(points).enumerate() {
        let colour = s.colour.unwrap_or_else(|| {
            let (r, g, b) = Palette99::pick(i).rgb();
            RGBColor(r, g, b)
        });
        let line = colour.stroke_width(2);
        let markers = matches!(s.style, Style::Markers | Style::MarkedLine);
        if markers {
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| err(&e))?;
        }
        match s.style {
            Style::Line | Style::MarkedLine => {
                chart
                    .draw_series(LineSeries::new(points.iter().copied(), line))
                    .map_err(|e| err(&e))?;
            }
            Style::Dashed => {
                chart
                    .draw_series(DashedLineSeries::new(points.iter().copied(), 10, 6, line))
                    .map_err(|e| err(&e))?;
            }
            Style::Markers => {}
        }
        if s.label.is_empty() {
            continue;
        }
        // The legend entry, on an empty series: two dashes (joined unless dashed) and a
        // marker (transparent without markers), one element type for every style.
        let gap = if s.style == Style::Dashed { 4 } else { 0 };
        let dot = if markers {
            colour.filled()
        } else {
            TRANSPARENT.filled()
        };
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(|e| err(&e))?
            .label(s.label)
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (10 - gap, 0)], colour.stroke_width(3))
                    + PathElement::new(vec![(10 + gap, 0), (20, 0)], colour.stroke_width(3))
                    + Circle::new((10, 0), 4, dot)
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

/// One panel of a [`Frame`]: coloured points in fixed ranges, with the same length per unit on
/// both axes (a shape seen from one side). The points are drawn in their order, later ones on
/// top (give them far to near for a view shaded by depth).
pub struct Panel<'a> {
    /// Title above the panel.
    pub title: &'a str,
    /// The x axis.
    pub x: Axis<'a>,
    /// The y axis, in the unit of x.
    pub y: Axis<'a>,
    /// The x and y ranges to show at least (widened to the panel's aspect), the same in every
    /// frame of an animation so that the view stays still.
    pub ranges: ((f64, f64), (f64, f64)),
    /// The points (x, y) and their colours.
    pub points: &'a [((f64, f64), RGBColor)],
    /// The radius of a point (pixels).
    pub radius: u32,
}

/// Panels side by side under a title of their own (e.g. the views of one run).
pub struct Group<'a> {
    /// The title above the group's panels; empty for none.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<Panel<'a>>,
}

/// Groups of panels side by side under a caption: one figure, or one frame of an animation.
pub struct Frame<'a> {
    /// The caption above the groups, e.g. the time of a frame.
    pub caption: String,
    /// The groups, left to right.
    pub groups: Vec<Group<'a>>,
}

impl Figure for Frame<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: &dyn Display| e.to_string();
        let area = root
            .titled(&self.caption, ("sans-serif", 22))
            .map_err(|e| err(&e))?;
        for (group, cell) in self
            .groups
            .iter()
            .zip(area.split_evenly((1, self.groups.len().max(1))))
        {
            let cell = if group.title.is_empty() {
                cell
            } else {
                cell.titled(&group.title, ("sans-serif", 17))
                    .map_err(|e| err(&e))?
            };
            for (panel, cell) in group
                .panels
                .iter()
                .zip(cell.split_evenly((1, group.panels.len().max(1))))
            {
                draw_panel(&cell, panel)?;
            }
        }
        Ok(())
    }
}

/// Draws `panel` on `area`.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), String> {
    let err = |e: &dyn Display| e.to_string();
    let (w, h) = area.dim_in_pixel();
    // The plot area: the cell less its margins (2 x 8), labels (55, 40) and title (~30).
    let pixels = ((w as f64 - 71.0).max(1.0), (h as f64 - 86.0).max(1.0));
    let ((x0, x1), (y0, y1)) = equal_aspect(panel.ranges.0, panel.ranges.1, pixels);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let (xt, yt) = (linear_ticks((x0, x1), 1.0), linear_ticks((y0, y1), 1.0));
    chart
        .configure_mesh()
        .x_desc(panel.x.label(panel.x.unit))
        .y_desc(panel.y.label(panel.y.unit))
        .x_labels(5)
        .y_labels(8)
        .x_label_formatter(&xt)
        .y_label_formatter(&yt)
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(
            panel
                .points
                .iter()
                .map(|&(p, c)| Circle::new(p, panel.radius, c.filled())),
        )
        .map_err(|e| err(&e))?;
    Ok(())
}

/// Writes `frame` (`size` pixels) to `path` (PNG) and its SVG twin.
pub fn panels_figure(path: &Path, size: (u32, u32), frame: &Frame) -> Result<(), String> {
    write_figure(path, size, frame)
}

/// Writes `frames` as an animated GIF (`size` pixels, `delay_ms` per frame, looping) to
/// `path`.
pub fn animation(
    path: &Path,
    size: (u32, u32),
    delay_ms: u32,
    frames: &[Frame],
) -> Result<(), String> {
    register_font()?;
    let err = |e: &dyn Display| format!("writing animation {}: {e}", path.display());
    {
        let root = BitMapBackend::gif(temporary(path), size, delay_ms)
            .map_err(|e| err(&e))?
            .into_drawing_area();
        for frame in frames {
            root.fill(&WHITE).map_err(|e| err(&e))?;
            frame.draw(&root).map_err(|e| err(&e))?;
            root.present().map_err(|e| err(&e))?;
        }
    }
    commit(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_read_in_the_unit_without_a_decade_factor() {
        // Seconds over a quarter second: 0.05 steps; degrees to 100; large and tiny values.
        assert_eq!(tick_label(0.05, 0.25, 1e-3), "0.05");
        assert_eq!(tick_label(0.15000000000000002, 0.25, 1e-3), "0.15");
        assert_eq!(tick_label(40.0, 100.0, 1.0), "40");
        assert_eq!(tick_label(-2.5, 14.0, 0.1), "-2.5");
        assert_eq!(tick_label(1e-21, 5e-17, 1e-19), "0");
        assert_eq!(tick_label(2.5e-17, 5e-17, 1e-19), "2.5e-17");
        assert_eq!(tick_label(3e5, 1e6, 1e3), "3e5");
        assert_eq!(log_tick(&0.5), "0.5");
        assert_eq!(log_tick(&2e-5), "2e-5");
        assert_eq!(log_tick(&20.0), "20");
        // The labeller of a range finds its resolution.
        assert_eq!(linear_ticks((0.0, 0.25), 1.0)(&0.05), "0.05");
        assert_eq!(linear_ticks((0.0, 4e-17), 1.0)(&1e-17), "1e-17");
        // Drawn at a scale, the labels read the values.
        assert_eq!(linear_ticks((0.0, 4.0), 1e-17)(&1.5), "1.5e-17");
        assert_eq!(decade([2e-17, -5e-17].into_iter()), -17);
    }

    #[test]
    fn short_times_read_in_ms_and_other_units_stay() {
        assert_eq!(prefixed("s", 0.25), (1.0, "s".to_string()));
        assert_eq!(prefixed("s", 0.002), (1e-3, "ms".to_string()));
        assert_eq!(prefixed("s", 4e-6), (1e-6, "µs".to_string()));
        assert_eq!(prefixed("s", 1e-9), (1e-6, "µs".to_string()));
        assert_eq!(prefixed("s", 0.0), (1.0, "s".to_string()));
        assert_eq!(prefixed("nm", 1e-3), (1.0, "nm".to_string()));
        assert_eq!(prefixed("1/cm", 1e5), (1e4, "1/µm".to_string()));
        assert_eq!(prefixed("rad/cm", 3e7), (1e7, "rad/nm".to_string()));
        assert_eq!(prefixed("1/cm", 500.0), (1.0, "1/cm".to_string()));
        assert_eq!(time_label(0.125, 0.25), "0.125 s");
        assert_eq!(time_label(0.0015, 0.002), "1.500 ms");
    }

    #[test]
    fn a_plot_has_an_svg_twin_and_leaves_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("whirl-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.png");
        let points = [(0.0, 0.0), (0.001, 2e-17), (0.002, 4e-17)];
        line_plot(
            &path,
            &Axes {
                title: "t",
                x: Axis {
                    name: "time",
                    unit: "s",
                },
                y: Axis {
                    name: "energy",
                    unit: "erg",
                },
                equal_aspect: false,
            },
            &[Series {
                label: "a",
                points: &points,
                style: Style::MarkedLine,
                colour: None,
            }],
        )
        .unwrap();
        let svg = std::fs::read_to_string(dir.join("p.svg")).unwrap();
        assert!(svg.contains("time (ms)") && svg.contains("energy (erg)"));
        assert!(svg.contains("2e-17") && !svg.contains("[x 1e"), "{svg}");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["p.png", "p.svg"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
