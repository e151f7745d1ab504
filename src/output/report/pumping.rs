//! The pumping section (Fig. 12): fluid markers around a filament near the critical initial
//! bend; while it whirls the markers drift along the axis. Reads the run stage `pumping` (with
//! markers) and the analysis `outcome` of it, if any, with the mean flow (src/flow.rs) that the
//! analysis of a run with markers measures: the fluid's own axial velocity beside the filament.

use super::figures::{marker_trails, run_label, Family, RunRef};
use super::table2::{fmt_num, fmt_opt};
use super::{Report, StudyView};
use crate::output::plot::{line_plot, Axes, Axis, Series, Style};
use crate::physics::analysis::Outcome;
use crate::physics::diagnostics::slope;
use crate::physics::flow::flow_rate;
use crate::physics::lattice::Lattice;
use crate::physics::units::to_nm;
use crate::store::Checkpoint;
use crate::workflow::stages::RunAnalysis;
use crate::workflow::study::Node;
use crate::Error;

/// The section.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Pumping: fluid markers and the mean flow (Fig. 12)");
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
        let outcome = view.analysis_of(i)?;
        let stored = match &outcome {
            Some(cp) => Some(RunAnalysis::from_attrs(&cp.attrs)?),
            None => None,
        };
        let analysis = stored.as_ref().map(|s| &s.analysis);
        report.finding(&format!(
            "Pumping, study `{}`, `{}`: mean axial marker drift {rate:.1} nm/s ({}).",
            view.study.name,
            node.id,
            if rate > 0.0 {
                "toward the free end, as the paper's Fig. 12 shows"
            } else {
                "toward the motor; in the paper's Fig. 12 the markers move up along the filament toward its free end"
            }
        ));
        report.paragraph(&format!(
            "`{}`: {} markers; mean axial displacement {} nm after {:.3} s, least-squares drift rate {rate:.1} nm/s (positive: toward the tip){}.",
            node.id,
            node.scene.markers.as_ref().map_or(0, |m| m.around * m.along),
            fmt_opt(drift.last().map(|d| d.1), 2),
            drift.last().map_or(0.0, |d| d.0),
            analysis.map_or(String::new(), |a| format!(
                "; the filament: {} (largest bend {} deg)",
                a.outcome.name(),
                fmt_num(a.max_bend_angle_deg, 1)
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
        if let (Some(cp), Some(stored)) = (&outcome, &stored) {
            let states = stored.flow_states.unwrap_or(0);
            mean_flow(report, &view.study.name, node, (cp, states), rate, i)?;
        }
        // The run in its physics, for the figures: its motor force, initial bend and outcome.
        let label = run_label(
            &format!(
                "c = {:e} dyne, bend {:e} /nm",
                node.scene.motor_force_dyne, node.scene.initial_bend_per_nm
            ),
            analysis,
        );
        let path = report.figure(
            &format!("pumping_drift_{i}.png"),
            &format!("{label}: mean axial marker displacement"),
        );
        line_plot(
            &path,
            &Axes {
                title: "mean axial displacement of the markers",
                x: Axis {
                    name: "time",
                    unit: "s",
                },
                y: Axis {
                    name: "mean z displacement",
                    unit: "nm",
                },
                equal_aspect: false,
            },
            &[Series {
                label: &label,
                points: &drift,
                style: Style::Markers,
                colour: None,
            }],
        )
        .map_err(Error::Output)?;
        marker_trails(
            report,
            view.store,
            &RunRef {
                label,
                key,
                scene: node.scene.clone(),
                family: Family::of(analysis.map_or(Outcome::Undecided, |a| a.outcome)),
            },
            &format!("pumping_trails_{i}.png"),
            48,
        )?;
    }
    Ok(())
}

/// The mean flow of the stored analysis `analysis` of run node `node` of study `study`, with the
/// number of saved states it averages (src/flow.rs):
/// its radial profile averaged over the height of the free part, as a finding (the band of
/// radii around the fastest flow toward the free end where the flow runs that way, the fastest
/// flow each way, and the flow at the markers' radius beside the markers' drift `marker_rate`,
/// nm/s), a table at multiples of the filament radius and a figure.
fn mean_flow(
    report: &mut Report,
    study: &str,
    node: &Node,
    (analysis, states): (&Checkpoint, usize),
    marker_rate: f64,
    i: usize,
) -> Result<(), Error> {
    let array = |name: &str| analysis.array(name).and_then(|a| a.as_f64());
    let (Some(radius), Some(height), Some(axial)) = (
        array("flow_radius"),
        array("flow_height"),
        analysis
            .array("flow_axial_velocity")
            .and_then(|a| a.view2::<f64>()),
    ) else {
        report.paragraph(&format!(
            "The analysis of `{}` has no mean flow: it averages the checkpoints inside its window; give the run a `checkpoint_every_s` shorter than the window.",
            node.id
        ));
        return Ok(());
    };
    let lattice = Lattice::build(&node.scene.lattice)?;
    let free = lattice.free_length();
    let radius: Vec<f64> = radius.iter().map(|&r| to_nm(r)).collect();
    // <u_z>(r) averaged over the probe heights 0 <= z <= free length (nm/s).
    let rows: Vec<_> = axial
        .rows()
        .into_iter()
        .zip(height)
        .filter(|(_, &z)| (0.0..=free).contains(&z))
        .map(|(row, _)| row)
        .collect();
    let profile: Vec<f64> = (0..radius.len())
        .map(|j| to_nm(rows.iter().map(|row| row[j]).sum::<f64>()) / rows.len().max(1) as f64)
        .collect();
    let rate = flow_rate(&radius, &profile);
    let at = |j: usize| (radius[j], profile[j]);
    let extreme = |better: fn(f64, f64) -> bool| {
        (1..profile.len()).fold(0, |b, j| if better(profile[j], profile[b]) { j } else { b })
    };
    let j_up = extreme(|a, b| a > b);
    let (r_up, up) = at(j_up);
    let (r_down, down) = at(extreme(|a, b| a < b));
    let nearest = |r: f64| {
        (0..radius.len())
            .min_by(|&a, &b| (radius[a] - r).abs().total_cmp(&(radius[b] - r).abs()))
            .unwrap_or(0)
    };
    let a = node.scene.lattice.outer_radius_nm;
    let markers_r = node.scene.markers.as_ref().map_or(0.0, |m| m.radius_nm);
    let (_, at_markers) = at(nearest(markers_r));
    // The band of radii around j_up where the flow runs toward the free end.
    let lo = (0..=j_up).rev().take_while(|&j| profile[j] > 0.0).last();
    let hi = (j_up..radius.len())
        .take_while(|&j| profile[j] > 0.0)
        .last();
    let upward = match (lo, hi) {
        (Some(lo), Some(hi)) => format!(
            "toward the free end, the paper's direction (Fig. 12), from {:.0} to {:.0} nm from the axis (up to {up:+.1} nm/s at r = {r_up:.0} nm)",
            radius[lo], radius[hi]
        ),
        _ => "nowhere toward the free end, against the paper's Fig. 12".to_string(),
    };
    report.finding(&format!(
        "Pumping, study `{study}`, `{}`: the mean flow (the fluid's own velocity averaged over the azimuth, {} saved states and the free part's height) runs {upward}, and toward the motor elsewhere, fastest {down:+.1} nm/s at r = {r_down:.0} nm (the filament's radius is {a} nm). At the markers' radius ({markers_r:.0} nm) it is {at_markers:+.1} nm/s, while the markers drift {marker_rate:+.1} nm/s: a marker's drift is its own path through the flow, not the mean flow.",
        node.id,
        states,
    ));
    let table: Vec<Vec<String>> = (0..)
        .map(|k| k as f64 * a)
        .take_while(|&r| r <= radius[radius.len() - 1])
        .map(|r| {
            let j = nearest(r);
            vec![
                format!("{:.1}", radius[j]),
                format!("{:.2}", radius[j] / a),
                format!("{:+.2}", profile[j]),
                format!("{:+.3e}", rate[j]),
            ]
        })
        .collect();
    report.table(
        &[
            "r (nm)",
            "r / filament radius",
            "mean axial flow over the free part (nm/s, + toward the free end)",
            "flow rate through the disc of radius r (nm^3/s)",
        ],
        &table,
    );
    let points: Vec<(f64, f64)> = radius.iter().copied().zip(profile).collect();
    let path = report.figure(
        &format!("pumping_mean_flow_{i}.png"),
        &format!(
            "{}: mean axial flow against the distance from the axis, averaged over the free part",
            node.id
        ),
    );
    line_plot(
        &path,
        &Axes {
            title: "mean axial flow over the free part",
            x: Axis {
                name: "distance from the motor axis",
                unit: "nm",
            },
            y: Axis {
                name: "mean u_z, + toward the free end",
                unit: "nm/s",
            },
            equal_aspect: false,
        },
        &[Series {
            label: "",
            points: &points,
            style: Style::Markers,
            colour: None,
        }],
    )
    .map_err(Error::Output)
}
