//! The report's figures drawn from runs in the store: the motor angle against time with the
//! fitted line over its window (Fig. 9), the bend angle, side and top views of the filament's
//! outer layer at several times (Figs. 10-11), fluid-marker trails (Fig. 12), and runs as a
//! movie (an animated GIF of their side and top views side by side in time, [`movie`], also
//! `whirl movie`).
//!
//! Curves are labelled and coloured by their physics, not by store node: the colour says the
//! outcome (twirling in blues, overwhirling in reds and oranges, steady whirling in purples,
//! undecided in greys; [`Family`]), the same case has the same colour in every figure of a study
//! ([`case_colours`]), and the shapes of one run are shaded from light to dark in its family.

use std::path::Path;

use crate::physics::analysis::{Analysis, Outcome};

use super::Report;
use crate::output::plot::{
    animation, line_plot, panels_figure, time_label, Axes, Axis, Frame, Group, Panel, RGBColor,
    Series, Style,
};
use crate::physics::scene::Scene;
use crate::physics::units::to_nm;
use crate::store::{Key, Store, TimeSeries};
use crate::Error;

/// The colour family of an outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Twirling: blues.
    Twirling,
    /// Overwhirling: oranges to dark red.
    Overwhirling,
    /// Steady whirling (never seen in the paper): purples.
    Whirling,
    /// Undecided, or no outcome: greys.
    Undecided,
}

impl Family {
    /// The family of an outcome.
    pub fn of(outcome: Outcome) -> Family {
        match outcome {
            Outcome::Twirling => Family::Twirling,
            Outcome::Overwhirling => Family::Overwhirling,
            Outcome::Whirling => Family::Whirling,
            Outcome::Undecided => Family::Undecided,
        }
    }

    /// The shade at `t` from 0 (light) to 1 (dark), clamped.
    pub fn shade(self, t: f64) -> RGBColor {
        let (light, dark) = match self {
            Family::Twirling => ([158, 202, 225], [8, 48, 107]),
            Family::Overwhirling => ([253, 174, 97], [165, 15, 21]),
            Family::Whirling => ([188, 189, 220], [74, 20, 134]),
            Family::Undecided => ([204, 204, 204], [64, 64, 64]),
        };
        let t = t.clamp(0.0, 1.0);
        let mix =
            |k: usize| (light[k] as f64 + t * (dark[k] as f64 - light[k] as f64)).round() as u8;
        RGBColor(mix(0), mix(1), mix(2))
    }
}

/// The colour of each of a study's cases (ordered by their value) from their `outcomes`: its
/// outcome's family, from a middle shade for the first case of an outcome to the darkest for
/// the last, so that the same case has the same colour in every figure of the study.
pub fn case_colours(outcomes: &[Outcome]) -> Vec<RGBColor> {
    outcomes
        .iter()
        .enumerate()
        .map(|(i, &o)| {
            let same = |j: &usize| outcomes[*j] == o;
            let (rank, count) = (
                (0..i).filter(same).count(),
                (0..outcomes.len()).filter(same).count(),
            );
            let t = if count > 1 {
                rank as f64 / (count - 1) as f64
            } else {
                1.0
            };
            Family::of(o).shade(0.4 + 0.6 * t)
        })
        .collect()
}

/// A run's label: its `name` (its physics, e.g. "c = 2.5e-12 dyne (0.51 M_c)") with the
/// outcome and motor frequency of its `analysis`, where it has them: "c = 2.5e-12 dyne (0.51
/// M_c): twirling, 6.22 Hz".
pub fn run_label(name: &str, analysis: Option<&Analysis>) -> String {
    match analysis.map(|a| (a.outcome.name(), a.motor_frequency_hz)) {
        Some((o, Some(f))) => format!("{name}: {o}, {f:.2} Hz"),
        Some((o, None)) => format!("{name}: {o}"),
        None => name.to_string(),
    }
}

/// A run trajectory to draw: a label, its key, scene and colour family.
pub struct RunRef {
    /// Label, e.g. "c = 2.5e-12 dyne (0.51 M_c): twirling, 6.22 Hz".
    pub label: String,
    /// The trajectory's key.
    pub key: Key,
    /// Its scene.
    pub scene: Scene,
    /// The colours its shapes are shaded in (its outcome's).
    pub family: Family,
}

/// One case's curves for [`motor_angle_figure`] and [`bend_angle_figure`].
pub struct CaseCurve<'a> {
    /// Legend label, e.g. "c = 2.5e-12 dyne (0.51 M_c): twirling, 6.22 Hz".
    pub label: &'a str,
    /// Its colour ([`case_colours`]).
    pub colour: RGBColor,
    /// The run's time series.
    pub series: &'a TimeSeries,
    /// The fitted window (s) and the fitted frequency (Hz), if any.
    pub fit: Option<([f64; 2], f64)>,
}

/// The points (t, value) of column `name` of `series`.
fn column_points(series: &TimeSeries, name: &str) -> Option<Vec<(f64, f64)>> {
    let column = series.column(name)?;
    Some(
        series
            .times()
            .iter()
            .copied()
            .zip(column.iter().copied())
            .collect(),
    )
}

/// The fitted line of Fig. 9 over window `w` (s) of frequency `f` (Hz) through the mean point
/// of `curve` (t, angle) inside the window: its two ends; `None` with no point inside.
fn fit_line(curve: &[(f64, f64)], w: [f64; 2], f: f64) -> Option<Vec<(f64, f64)>> {
    let inside: Vec<&(f64, f64)> = curve
        .iter()
        .filter(|p| p.0 >= w[0] && p.0 <= w[1])
        .collect();
    if inside.is_empty() {
        return None;
    }
    let n = inside.len() as f64;
    let (mt, ma) = inside
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    let w_rad = f * std::f64::consts::TAU;
    Some(w.iter().map(|&t| (t, ma + w_rad * (t - mt))).collect())
}

/// Fig. 9: the unwrapped motor angle (rad) against time (s) of each case, with the straight
/// line of its fitted frequency over its window, dashed in black.
pub fn motor_angle_figure(
    report: &mut Report,
    file: &str,
    caption: &str,
    curves: &[CaseCurve],
) -> Result<(), Error> {
    let angles: Vec<(&CaseCurve, Vec<(f64, f64)>)> = curves
        .iter()
        .filter_map(|c| Some((c, column_points(c.series, "motor_angle_rad")?)))
        .collect();
    let fits: Vec<Vec<(f64, f64)>> = angles
        .iter()
        .filter_map(|(c, points)| c.fit.and_then(|(w, f)| fit_line(points, w, f)))
        .collect();
    let curve_series = angles.iter().map(|(c, points)| Series {
        label: c.label,
        points,
        style: Style::Line,
        colour: Some(c.colour),
    });
    // The fitted lines over the curves, with one legend entry for all.
    let fit_series = fits.iter().enumerate().map(|(k, line)| Series {
        label: if k == 0 {
            "fitted line over the window (slope = 2 pi f)"
        } else {
            ""
        },
        points: line,
        style: Style::Dashed,
        colour: Some(RGBColor(0, 0, 0)),
    });
    let series: Vec<Series> = curve_series.chain(fit_series).collect();
    let path = report.figure(file, caption);
    line_plot(
        &path,
        &Axes {
            title: "motor angle (Fig. 9)",
            x: Axis {
                name: "time",
                unit: "s",
            },
            y: Axis {
                name: "unwrapped motor angle",
                unit: "rad",
            },
            equal_aspect: false,
        },
        &series,
    )
    .map_err(Error::Output)
}

/// The bend angle (deg) against time (s) of each case, the quantity the outcome criterion reads
/// (with the tip height); no figure when no case has one.
pub fn bend_angle_figure(
    report: &mut Report,
    file: &str,
    caption: &str,
    curves: &[CaseCurve],
) -> Result<(), Error> {
    let data: Vec<(&CaseCurve, Vec<(f64, f64)>)> = curves
        .iter()
        .filter_map(|c| Some((c, column_points(c.series, "bend_angle_deg")?)))
        .collect();
    if data.is_empty() {
        return Ok(());
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(c, points)| Series {
            label: c.label,
            points,
            style: Style::Line,
            colour: Some(c.colour),
        })
        .collect();
    let path = report.figure(file, caption);
    line_plot(
        &path,
        &Axes {
            title: "bend angle of the free part",
            x: Axis {
                name: "time",
                unit: "s",
            },
            y: Axis {
                name: "bend angle",
                unit: "deg",
            },
            equal_aspect: false,
        },
        &series,
    )
    .map_err(Error::Output)
}

/// A saved state of a run, as drawn: its time, motor angle, and the points of the outer layer
/// (the filament's surface) in nm relative to the motor axis at the base.
struct Shape {
    time_s: f64,
    motor_angle_rad: f64,
    outer: Vec<[f64; 3]>,
}

/// Up to `count` of `steps`, evenly spread, the first and the last among them.
fn evenly<T: Copy>(steps: &[T], count: usize) -> Vec<T> {
    let n = count.min(steps.len());
    (0..n)
        .map(|i| steps[i * (steps.len() - 1) / (n - 1).max(1)])
        .collect()
}

/// The shapes of `run` at `steps` (checkpoints without positions or scalars left out), relative
/// to the axis at the base: the centre of the first ring of the first shape.
fn shapes(store: &Store, run: &RunRef, steps: &[u64]) -> Result<Vec<Shape>, Error> {
    let traj = store.trajectory(&run.key);
    let outer_count = run.scene.lattice.subunits_per_layer;
    let ring = run.scene.lattice.protofilaments;
    let mut base = None;
    let mut out = Vec::new();
    for &step in steps {
        let cp = traj.load(step)?;
        let (Some(pos), Some(scalars)) = (
            cp.array("positions").and_then(|a| a.to_vec3()),
            cp.array("scalars").and_then(|a| a.as_f64()),
        ) else {
            continue;
        };
        if pos.len() < outer_count || outer_count < ring || scalars.len() < 2 {
            continue;
        }
        let b = *base.get_or_insert_with(|| {
            let mut c = [0.0; 3];
            for p in &pos[..ring] {
                for k in 0..3 {
                    c[k] += p[k] / ring as f64;
                }
            }
            c
        });
        out.push(Shape {
            time_s: scalars[0],
            motor_angle_rad: scalars[1],
            outer: pos[..outer_count]
                .iter()
                .map(|p| [to_nm(p[0] - b[0]), to_nm(p[1] - b[1]), to_nm(p[2] - b[2])])
                .collect(),
        });
    }
    Ok(out)
}

/// A view of the filament: the plane it is seen in and the depth toward the viewer.
struct View {
    /// Its name, e.g. "side view (x-z)".
    title: &'static str,
    /// The coordinates drawn across and up.
    across: usize,
    up: usize,
    /// The axis labels.
    axes: (Axis<'static>, Axis<'static>),
    /// The coordinate toward the viewer and its sign (+1: larger is nearer).
    depth: (usize, f64),
    /// The height (pixels) of its panels in [`filament_views`]: a side view is tall.
    height: u32,
}

/// The side view (x-z, seen from -y) and the top view (x-y, seen from the tip, above).
const VIEWS: [View; 2] = [
    View {
        title: "side view (x-z)",
        across: 0,
        up: 2,
        axes: (
            Axis {
                name: "x",
                unit: "nm",
            },
            Axis {
                name: "z above the base",
                unit: "nm",
            },
        ),
        depth: (1, -1.0),
        height: 560,
    },
    View {
        title: "top view (x-y), from the tip",
        across: 0,
        up: 1,
        axes: (
            Axis {
                name: "x",
                unit: "nm",
            },
            Axis {
                name: "y",
                unit: "nm",
            },
        ),
        depth: (2, 1.0),
        height: 330,
    },
];

impl View {
    /// The ranges that hold every shape of `shapes` in this view.
    fn ranges<'a>(&self, shapes: impl Iterator<Item = &'a Shape>) -> ((f64, f64), (f64, f64)) {
        let mut r = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for p in shapes.flat_map(|s| &s.outer) {
            let (a, u) = (p[self.across], p[self.up]);
            r = (
                (r.0 .0.min(a), r.0 .1.max(a)),
                (r.1 .0.min(u), r.1 .1.max(u)),
            );
        }
        r
    }

    /// The points of `shape` in this view, far to near, shaded in `family` from light (the
    /// farthest) to dark (the nearest).
    fn points(&self, shape: &Shape, family: Family) -> Vec<((f64, f64), RGBColor)> {
        let (k, sign) = self.depth;
        let mut pts: Vec<&[f64; 3]> = shape.outer.iter().collect();
        pts.sort_by(|a, b| (sign * a[k]).total_cmp(&(sign * b[k])));
        let (Some(far), Some(near)) = (pts.first(), pts.last()) else {
            return Vec::new();
        };
        let (far, span) = (sign * far[k], (sign * (near[k] - far[k])).max(1e-12));
        pts.iter()
            .map(|p| {
                let nearness = (sign * p[k] - far) / span;
                (
                    (p[self.across], p[self.up]),
                    family.shade(0.1 + 0.9 * nearness),
                )
            })
            .collect()
    }

    /// The panel of this view showing `points` in `ranges`, titled `title`.
    fn panel<'a>(
        &self,
        title: &'a str,
        ranges: ((f64, f64), (f64, f64)),
        points: &'a [((f64, f64), RGBColor)],
    ) -> Panel<'a> {
        Panel {
            title,
            x: self.axes.0,
            y: self.axes.1,
            ranges,
            points,
            radius: 3,
        }
    }
}

/// Figs. 10-11: side (x-z) and top (x-y) views of the filament's outer layer (its surface)
/// at up to `count` saved steps of `run`, evenly spread, one panel per time, shaded by depth, in
/// nm relative to the motor axis at the base; one figure per view.
pub fn filament_views(
    report: &mut Report,
    store: &Store,
    run: &RunRef,
    file_prefix: &str,
    count: usize,
) -> Result<(), Error> {
    let steps = evenly(&store.trajectory(&run.key).steps()?, count);
    let shapes = shapes(store, run, &steps)?;
    let Some(last) = shapes.last() else {
        return Ok(());
    };
    let titles: Vec<String> = shapes
        .iter()
        .map(|s| format!("t = {}", time_label(s.time_s, last.time_s)))
        .collect();
    for (view, suffix) in VIEWS.iter().zip(["side", "top"]) {
        let ranges = view.ranges(shapes.iter());
        let points: Vec<_> = shapes.iter().map(|s| view.points(s, run.family)).collect();
        let frame = Frame {
            caption: format!("{}: {}", run.label, view.title),
            groups: vec![Group {
                title: String::new(),
                panels: titles
                    .iter()
                    .zip(&points)
                    .map(|(title, points)| view.panel(title, ranges, points))
                    .collect(),
            }],
        };
        let path = report.figure(
            &format!("{file_prefix}_{suffix}.png"),
            &format!(
                "{}: {} of the filament's outer layer, shaded by depth (darker is nearer)",
                run.label, view.title
            ),
        );
        panels_figure(
            &path,
            (220 * shapes.len().max(2) as u32, view.height),
            &frame,
        )
        .map_err(Error::Output)?;
    }
    Ok(())
}

/// Writes `runs` (each with the last step to draw) side by side in time as an animated GIF to
/// `path`: per run the side and top views of its outer layer, shaded by depth, under its label
/// and its motor angle; the time above. The frames are the times of up to `max_frames` of each
/// run's checkpoints (evenly spread), each run shown at its latest checkpoint by then (a run that
/// ended earlier, e.g. at overwhirling, keeps its last shape); every view keeps one scale over
/// all runs and frames. Returns the number of frames. An input error (exit code 2) names a run
/// with no checkpoint to draw.
pub fn movie(
    store: &Store,
    runs: &[(RunRef, u64)],
    path: &Path,
    max_frames: usize,
) -> Result<usize, Error> {
    let mut shapes_of = Vec::new();
    for (run, end) in runs {
        let steps: Vec<u64> = store
            .trajectory(&run.key)
            .steps()?
            .into_iter()
            .filter(|s| s <= end)
            .collect();
        let shapes = shapes(store, run, &evenly(&steps, max_frames.max(1)))?;
        if shapes.is_empty() {
            return Err(Error::Input(format!(
                "{}: the run has no checkpoint with positions up to step {end}; give its stage a `checkpoint_every_s` and run it",
                run.label
            )));
        }
        shapes_of.push(shapes);
    }
    let mut times: Vec<f64> = shapes_of.iter().flatten().map(|s| s.time_s).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let times = evenly(&times, max_frames.max(1));
    let t_max = times.last().copied().unwrap_or(0.0);
    let ranges: Vec<_> = VIEWS
        .iter()
        .map(|v| v.ranges(shapes_of.iter().flatten()))
        .collect();
    // Per frame and run: the shape shown (the latest by then) and its points in each view.
    let shown: Vec<Vec<&Shape>> = times
        .iter()
        .map(|&t| {
            shapes_of
                .iter()
                .map(|shapes| {
                    shapes
                        .iter()
                        .rev()
                        .find(|s| s.time_s <= t)
                        .unwrap_or(&shapes[0])
                })
                .collect()
        })
        .collect();
    let points: Vec<Vec<Vec<_>>> = shown
        .iter()
        .map(|frame| {
            frame
                .iter()
                .zip(runs)
                .map(|(s, (run, _))| VIEWS.iter().map(|v| v.points(s, run.family)).collect())
                .collect()
        })
        .collect();
    let frames: Vec<Frame> = times
        .iter()
        .zip(&shown)
        .zip(&points)
        .map(|((&t, frame), points)| Frame {
            caption: format!("t = {}", time_label(t, t_max)),
            groups: frame
                .iter()
                .zip(runs)
                .zip(points)
                .map(|((s, (run, _)), points)| Group {
                    title: format!(
                        "{}: motor angle {:.1} rad{}",
                        run.label,
                        s.motor_angle_rad,
                        if s.time_s < t {
                            format!(" (ended at {})", time_label(s.time_s, t_max))
                        } else {
                            String::new()
                        }
                    ),
                    panels: VIEWS
                        .iter()
                        .zip(&ranges)
                        .zip(points)
                        .map(|((v, &r), points)| v.panel(v.title, r, points))
                        .collect(),
                })
                .collect(),
        })
        .collect();
    animation(path, (600 * runs.len().max(1) as u32, 560), 200, &frames).map_err(Error::Output)?;
    Ok(frames.len())
}

/// Fig. 12: the trails of the fluid markers of `run` over its saved steps, side view (x-z), in
/// nm relative to the axis at the base; `max_markers` trails at most, evenly picked.
pub fn marker_trails(
    report: &mut Report,
    store: &Store,
    run: &RunRef,
    file: &str,
    max_markers: usize,
) -> Result<(), Error> {
    let traj = store.trajectory(&run.key);
    let mut trails: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut base = None;
    for step in traj.steps()? {
        let cp = traj.load(step)?;
        let (Some(m), Some(pos)) = (
            cp.array("markers").and_then(|a| a.to_vec3()),
            cp.array("positions").and_then(|a| a.to_vec3()),
        ) else {
            continue;
        };
        let b: [f64; 3] = *base.get_or_insert(pos[0]);
        let every = (m.len() / max_markers.max(1)).max(1);
        if trails.is_empty() {
            trails = vec![Vec::new(); m.len().div_ceil(every)];
        }
        for (k, p) in m.iter().step_by(every).enumerate() {
            trails[k].push((to_nm(p[0] - b[0]), to_nm(p[2] - b[2])));
        }
    }
    let series: Vec<Series> = trails
        .iter()
        .map(|t| Series {
            label: "",
            points: t,
            style: Style::Line,
            colour: None,
        })
        .collect();
    let path = report.figure(
        file,
        &format!("{}: fluid marker trails (side view)", run.label),
    );
    line_plot(
        &path,
        &Axes {
            title: &format!("{}: marker trails", run.label),
            x: Axis {
                name: "x",
                unit: "nm",
            },
            y: Axis {
                name: "z",
                unit: "nm",
            },
            equal_aspect: true,
        },
        &series,
    )
    .map_err(Error::Output)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_keeps_its_colour_and_the_colour_says_its_outcome() {
        use Outcome::{Overwhirling, Twirling, Undecided};
        let outcomes = [Twirling, Twirling, Overwhirling, Undecided];
        let colours = case_colours(&outcomes);
        let blue = |c: &RGBColor| c.2 > c.0;
        let red = |c: &RGBColor| c.0 > c.2;
        assert!(blue(&colours[0]) && blue(&colours[1]) && colours[0] != colours[1]);
        assert!(red(&colours[2]), "{:?}", colours[2]);
        let grey = colours[3];
        assert!(grey.0 == grey.1 && grey.1 == grey.2, "{grey:?}");
        // The same outcomes give the same colours: one case, one colour in every figure.
        assert_eq!(colours, case_colours(&outcomes));
    }

    #[test]
    fn the_fitted_line_spans_its_window_with_the_fitted_slope() {
        let curve: Vec<(f64, f64)> = (0..=10).map(|i| (0.1 * i as f64, 3.0 * i as f64)).collect();
        let f = 30.0 / std::f64::consts::TAU;
        let line = fit_line(&curve, [0.2, 0.8], f).unwrap();
        assert_eq!(line.len(), 2);
        assert_eq!((line[0].0, line[1].0), (0.2, 0.8));
        assert!(
            (line[0].1 - 6.0).abs() < 1e-9 && (line[1].1 - 24.0).abs() < 1e-9,
            "{line:?}"
        );
        assert_eq!(fit_line(&curve, [2.0, 3.0], f), None);
    }

    #[test]
    fn evenly_spread_steps_keep_the_first_and_the_last() {
        assert_eq!(evenly(&[0, 10, 20, 30, 40], 3), [0, 20, 40]);
        assert_eq!(evenly(&[0, 10], 6), [0, 10]);
        assert_eq!(evenly(&[5], 6), [5]);
        assert!(evenly::<u64>(&[], 6).is_empty());
    }
}
