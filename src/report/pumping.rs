//! The pumping section (Fig. 12): fluid markers around a filament near the critical initial
//! bend; while it whirls the markers drift along the axis. Reads the run stage `pumping` (with
//! markers) and the analysis `outcome` of it, if any.

use super::figures::{marker_trails, RunRef};
use super::table2::fmt_opt;
use super::{Report, StudyView};
use crate::diagnostics::slope;
use crate::plot::{line_plot, Axes, Series};
use crate::units::to_nm;
use crate::Error;

/// The section.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Pumping: axial drift of fluid markers (Fig. 12)");
    for i in view.nodes("pumping") {
        let node = &view.study.nodes[i];
        let Some(key) = view.done_key(i) else {
            report.paragraph(&view.missing(i));
            continue;
        };
        // The axial displacement (nm) of every marker from its first saved position, at each
        // saved step.
        let mut times: Vec<f64> = Vec::new();
        let mut displacements: Vec<Vec<f64>> = Vec::new();
        let mut start: Option<Vec<[f64; 3]>> = None;
        for step in view.checkpoint_steps(i)? {
            let Some(cp) = view.checkpoint(i, step)? else {
                continue;
            };
            let Some(m) = cp.array("markers").and_then(|a| a.to_vec3()) else {
                continue;
            };
            let m0 = start.get_or_insert_with(|| m.clone());
            if m.len() != m0.len() {
                continue; // not this scene's markers: a damaged checkpoint, left out
            }
            times.push(step as f64 * node.scene.dt_s);
            displacements.push(
                m.iter()
                    .zip(m0.iter())
                    .map(|(p, q)| to_nm(p[2] - q[2]))
                    .collect(),
            );
        }
        let whole_run = [f64::NEG_INFINITY, f64::INFINITY];
        // Mean displacement of the markers numbered `range` at each saved step, and its
        // least-squares rate over the run (nm/s).
        let drift_of = |range: std::ops::Range<usize>| {
            let mean: Vec<f64> = displacements
                .iter()
                .map(|d| d[range.clone()].iter().sum::<f64>() / range.len().max(1) as f64)
                .collect();
            let rate = slope(&times, &mean, whole_run);
            (mean, rate)
        };
        let count = displacements.first().map_or(0, Vec::len);
        let (mean, Some(rate)) = drift_of(0..count) else {
            report.paragraph(&format!(
                "`{}` has fewer than two checkpoints with markers; give its scene `markers`.",
                node.id
            ));
            continue;
        };
        let drift: Vec<(f64, f64)> = times.iter().copied().zip(mean).collect();
        let outcome = view
            .nodes("outcome")
            .into_iter()
            .find(|&a| view.study.nodes[a].input.map(|x| x.0) == Some(i))
            .map(|a| view.result(a))
            .transpose()?
            .flatten();
        report.finding(&format!(
            "Pumping, study `{}`, `{}`: mean axial marker drift {rate:.1} nm/s ({}).",
            view.study.name,
            node.id,
            if rate > 0.0 {
                "toward the free end, as the paper's Fig. 12 shows"
            } else {
                "toward the motor, opposite to the paper's Fig. 12, where the markers move up along the filament toward its free end"
            }
        ));
        report.paragraph(&format!(
            "`{}`: {} markers; mean axial displacement {} nm after {:.3} s, least-squares drift rate {rate:.1} nm/s (positive: toward the tip){}.",
            node.id,
            node.scene.markers.as_ref().map_or(0, |m| m.around * m.along),
            fmt_opt(drift.last().map(|d| d.1), 2),
            drift.last().map_or(0.0, |d| d.0),
            outcome.map_or(String::new(), |cp| format!(
                "; the filament: {} (largest bend {} deg)",
                cp.attrs["outcome"].as_str().unwrap_or("?"),
                fmt_opt(cp.attrs["max_bend_angle_deg"].as_f64(), 1)
            )),
        ));
        // Per ring (the markers are laid out ring by ring from the motor end, src/model.rs):
        // where along the filament the markers move.
        if let Some(m) = node
            .scene
            .markers
            .as_ref()
            .filter(|m| m.around * m.along == count)
        {
            let rows: Vec<Vec<String>> = (0..m.along)
                .map(|j| {
                    let (ring, rate) = drift_of(j * m.around..(j + 1) * m.around);
                    vec![
                        format!("{}", j + 1),
                        format!("{:.3}", (j as f64 + 0.5) / m.along as f64),
                        fmt_opt(ring.last().copied(), 2),
                        fmt_opt(rate, 1),
                    ]
                })
                .collect();
            report.table(
                &[
                    "ring",
                    "height / filament length",
                    "mean axial displacement (nm)",
                    "drift rate (nm/s)",
                ],
                &rows,
            );
        }
        let path = report.figure(
            &format!("pumping_drift_{i}.png"),
            &format!("{}: mean axial marker displacement", node.id),
        );
        line_plot(
            &path,
            &Axes {
                title: "mean axial displacement of the markers",
                x: "time (s)",
                y: "mean z displacement (nm)",
                equal_aspect: false,
            },
            &[Series {
                label: &node.id,
                points: &drift,
                markers: true,
            }],
        )
        .map_err(Error::Output)?;
        marker_trails(
            report,
            view.store,
            &RunRef {
                label: node.id.clone(),
                key,
                scene: node.scene.clone(),
            },
            &format!("pumping_trails_{i}.png"),
            48,
        )?;
    }
    Ok(())
}
