//! The pumping section (Fig. 12): fluid markers around a filament near the critical initial
//! bend; while it whirls the markers drift along the axis. Reads the run stage `pumping` (with
//! markers) and the analysis `outcome` of it, if any.

use super::figures::{marker_trails, RunRef};
use super::table2::fmt_opt;
use super::{Report, StudyView};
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
        // Mean axial displacement of the markers (nm) at each saved step.
        let mut drift: Vec<(f64, f64)> = Vec::new();
        let mut start: Option<Vec<[f64; 3]>> = None;
        for step in view.checkpoint_steps(i)? {
            let Some(cp) = view.checkpoint(i, step)? else {
                continue;
            };
            let Some(m) = cp.array("markers").and_then(|a| a.to_vec3()) else {
                continue;
            };
            let m0 = start.get_or_insert_with(|| m.clone());
            let dz = m
                .iter()
                .zip(m0.iter())
                .map(|(p, q)| to_nm(p[2] - q[2]))
                .sum::<f64>()
                / m.len().max(1) as f64;
            drift.push((step as f64 * node.scene.dt_s, dz));
        }
        if drift.len() < 2 {
            report.paragraph(&format!(
                "`{}` has no markers in its checkpoints; give its scene `markers`.",
                node.id
            ));
            continue;
        }
        let n = drift.len() as f64;
        let (mt, mz) = drift
            .iter()
            .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
        let sxx: f64 = drift.iter().map(|p| (p.0 - mt).powi(2)).sum();
        let rate = drift.iter().map(|p| (p.0 - mt) * (p.1 - mz)).sum::<f64>() / sxx;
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
