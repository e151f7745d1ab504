//! The report's figures drawn from runs in the store: the motor angle against time with the
//! fitted window (Fig. 9), side and top views of the filament over time (Figs. 10-11), and
//! fluid-marker trails (Fig. 12).

use super::Report;
use crate::plot::{line_plot, Axes, Series};
use crate::scene::Scene;
use crate::store::{Key, Store, TimeSeries};
use crate::units::to_nm;
use crate::Error;

/// A run trajectory to draw: a label, its key and scene.
pub struct RunRef {
    /// Legend label, e.g. "c = 2.5e-12 dyne".
    pub label: String,
    /// The trajectory's key.
    pub key: Key,
    /// Its scene.
    pub scene: Scene,
}

/// One run's motor angle curve for [`motor_angle_figure`].
pub struct AngleCurve<'a> {
    /// Legend label.
    pub label: &'a str,
    /// The run's time series.
    pub series: &'a TimeSeries,
    /// The fitted window (s) and the fitted frequency (Hz), if any.
    pub fit: Option<([f64; 2], f64)>,
}

/// Fig. 9: the unwrapped motor angle (rad) against time (s) of each run, with the straight line
/// of the fitted frequency over its window.
pub fn motor_angle_figure(
    report: &mut Report,
    file: &str,
    caption: &str,
    curves: &[AngleCurve],
) -> Result<(), Error> {
    // (label, points, drawn as markers)
    type Curve = (String, Vec<(f64, f64)>, bool);
    let mut data: Vec<Curve> = Vec::new();
    for c in curves {
        let Some(angle) = c.series.column("motor_angle_rad") else {
            continue;
        };
        let t = c.series.times();
        data.push((
            c.label.to_string(),
            t.iter().copied().zip(angle.iter().copied()).collect(),
            false,
        ));
        if let Some((w, f)) = c.fit {
            // The fitted line through the window's mean point.
            let inside: Vec<(f64, f64)> = t
                .iter()
                .zip(angle)
                .filter(|(&t, _)| t >= w[0] && t <= w[1])
                .map(|(&t, &a)| (t, a))
                .collect();
            if inside.is_empty() {
                continue;
            }
            let n = inside.len() as f64;
            let (mt, ma) = inside
                .iter()
                .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
            let w_rad = f * std::f64::consts::TAU;
            data.push((
                format!(
                    "{}: fit {f:.4} Hz over [{:.3}, {:.3}] s",
                    c.label, w[0], w[1]
                ),
                [w[0], w[1]]
                    .iter()
                    .map(|&t| (t, ma + w_rad * (t - mt)))
                    .collect(),
                true,
            ));
        }
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(l, p, m)| Series {
            label: l,
            points: p,
            markers: *m,
        })
        .collect();
    let path = report.figure(file, caption);
    line_plot(
        &path,
        &Axes {
            title: "motor angle (Fig. 9)",
            x: "time (s)",
            y: "unwrapped motor angle (rad)",
            equal_aspect: false,
        },
        &series,
    )
    .map_err(Error::Output)
}

/// The bend angle (deg) against time (s) of each run, the quantity the outcome criterion reads
/// (with the tip height): one curve per `(label, series)`.
pub fn bend_angle_figure(
    report: &mut Report,
    file: &str,
    caption: &str,
    curves: &[(&str, &TimeSeries)],
) -> Result<(), Error> {
    let data: Vec<(&str, Vec<(f64, f64)>)> = curves
        .iter()
        .filter_map(|&(label, series)| {
            let bend = series.column("bend_angle_deg")?;
            Some((
                label,
                series
                    .times()
                    .iter()
                    .copied()
                    .zip(bend.iter().copied())
                    .collect(),
            ))
        })
        .collect();
    if data.is_empty() {
        return Ok(());
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(label, points)| Series {
            label,
            points,
            markers: false,
        })
        .collect();
    let path = report.figure(file, caption);
    line_plot(
        &path,
        &Axes {
            title: "bend angle of the free part",
            x: "time (s)",
            y: "bend angle (deg)",
            equal_aspect: false,
        },
        &series,
    )
    .map_err(Error::Output)
}

/// The centre line of the filament (nm, relative to the axis at the base): the mean of each
/// run of 11 consecutive outer subunits (two turns of the 1-start helix, a full ring).
fn centre_line(scene: &Scene, positions: &[[f64; 3]], base: [f64; 3]) -> Vec<[f64; 3]> {
    let n = scene.lattice.subunits_per_layer.min(positions.len());
    let ring = scene.lattice.protofilaments;
    (0..n.saturating_sub(ring - 1))
        .step_by(ring)
        .map(|j| {
            let mut c = [0.0; 3];
            for p in &positions[j..j + ring] {
                for k in 0..3 {
                    c[k] += to_nm(p[k] - base[k]) / ring as f64;
                }
            }
            c
        })
        .collect()
}

/// Figs. 10-11: side (x-z) and top (x-y) views of the filament's centre line at up to `count`
/// saved steps of `run`, evenly spread, in nm relative to the motor axis at the base.
pub fn filament_views(
    report: &mut Report,
    store: &Store,
    run: &RunRef,
    file_prefix: &str,
    count: usize,
) -> Result<(), Error> {
    let traj = store.trajectory(&run.key);
    let steps = traj.steps()?;
    if steps.is_empty() {
        return Ok(());
    }
    let picks: Vec<u64> = (0..count.min(steps.len()))
        .map(|i| steps[i * (steps.len() - 1) / (count.min(steps.len()) - 1).max(1)])
        .collect();
    let mut lines: Vec<(String, Vec<[f64; 3]>)> = Vec::new();
    let mut base = None;
    for step in picks {
        let cp = traj.load(step)?;
        let Some(pos) = cp.array("positions").and_then(|a| a.to_vec3()) else {
            continue;
        };
        // The axis at the base: the centre of the first ring at the first pick.
        let b = *base.get_or_insert_with(|| {
            let ring = &pos[..run.scene.lattice.protofilaments];
            let mut c = [0.0; 3];
            for p in ring {
                for k in 0..3 {
                    c[k] += p[k] / ring.len() as f64;
                }
            }
            c
        });
        let t = step as f64 * run.scene.dt_s;
        lines.push((format!("t = {t:.3} s"), centre_line(&run.scene, &pos, b)));
    }
    for (suffix, title, (i, j), y) in [
        ("side", "side view (x-z)", (0, 2), "z above the base (nm)"),
        ("top", "top view (x-y), from the tip", (0, 1), "y (nm)"),
    ] {
        let pts: Vec<Vec<(f64, f64)>> = lines
            .iter()
            .map(|(_, l)| l.iter().map(|p| (p[i], p[j])).collect())
            .collect();
        let series: Vec<Series> = lines
            .iter()
            .zip(&pts)
            .map(|((label, _), p)| Series {
                label,
                points: p,
                markers: false,
            })
            .collect();
        let path = report.figure(
            &format!("{file_prefix}_{suffix}.png"),
            &format!("{}: {title} of the centre line", run.label),
        );
        line_plot(
            &path,
            &Axes {
                title: &format!("{}: {title}", run.label),
                x: "x (nm)",
                y,
                equal_aspect: true,
            },
            &series,
        )
        .map_err(Error::Output)?;
    }
    Ok(())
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
            markers: false,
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
            x: "x (nm)",
            y: "z (nm)",
            equal_aspect: true,
        },
        &series,
    )
    .map_err(Error::Output)
}
