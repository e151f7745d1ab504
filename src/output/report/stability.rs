//! The stability section: the estimated largest stable dt against what runs do. Every run stage
//! of the study is a set of probes of one scene (its branches differ in `scene.dt_s`, and their
//! scene sets `allow_unstable_dt`, so that a probe the guard stops is recorded and the study
//! goes on). For each stage:
//!
//! - predicted: the estimate dt_max = 2 / lambda_max(M K) (forward Euler on dX/dt = M F(X),
//!   docs/model.md) that each run recorded at its start state in its step-0 checkpoint;
//! - observed: the largest dt that ran to the end (the guard never tripped: no point moved more
//!   than `max_step_fraction_of_h` h in a step, the energy stayed below the runaway limit) and
//!   the smallest dt the guard stopped; the true limit lies between them.
//!
//! Per probe it also shows the growth of the largest point speed over the run (last sample over
//! the first after step 0): near 1 or below for a stable run, large for an instability the run
//! was too short to trip. Nothing is computed here.

use super::{Report, StudyView};
use crate::workflow::runner::NodeState;
use crate::workflow::stages::StopAttrs;
use crate::workflow::study::{RunTask, Task};
use crate::Error;

/// One probe as stored.
struct Probe {
    node: usize,
    dt_s: f64,
    /// Ran to the end (Some(true)), stopped (Some(false)), or not computed (None).
    ran: Option<bool>,
    fate: String,
    speed_growth: Option<f64>,
}

/// The section; reads every run stage.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Stability: the estimate against runs");
    report.paragraph("Predicted: the largest stable dt 2 / lambda_max(M K) of forward Euler on dX/dt = M F(X) (M the IB mobility, K the springs' Hessian; docs/model.md), by power iteration at each run's start state, as the run recorded it. Observed: each stage's runs differ only in dt; the largest dt that ran to the end (the guard never tripped) and the smallest the guard stopped bracket the true limit.");
    let mut stages: Vec<&str> = Vec::new();
    for n in &view.study.nodes {
        if matches!(n.task, Task::Run(_)) && !stages.contains(&n.stage.as_str()) {
            stages.push(&n.stage);
        }
    }
    let mut summary = Vec::new();
    let mut detail = Vec::new();
    let mut missing = Vec::new();
    for stage in stages {
        let nodes = view.nodes(stage);
        let mut predicted: Option<(f64, String)> = None;
        let mut probes = Vec::new();
        for &i in &nodes {
            if predicted.is_none() {
                if let Some(s) = view.start_stability(i)? {
                    predicted = Some((
                        s.max_stable_dt_s,
                        s.stiffest_springs.first().cloned().unwrap_or_default(),
                    ));
                }
            }
            probes.push(probe(view, i, &mut missing)?);
        }
        probes.sort_by(|a, b| a.dt_s.total_cmp(&b.dt_s));
        let largest_ran = probes
            .iter()
            .filter(|p| p.ran == Some(true))
            .map(|p| p.dt_s)
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.max(d))));
        let smallest_stopped = probes
            .iter()
            .filter(|p| p.ran == Some(false))
            .map(|p| p.dt_s)
            .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))));
        let scene = &view.study.nodes[nodes[0]].scene;
        let dt_max = predicted.as_ref().map(|p| p.0);
        let ratio = |dt: f64| dt_max.map_or("-".to_string(), |m| format!("{:.3}", dt / m));
        let consistent = match (largest_ran, smallest_stopped) {
            (Some(r), Some(s)) if r > s => "no: a larger dt ran than one that stopped",
            _ => "yes",
        };
        summary.push(vec![
            format!("`{stage}`"),
            format!("{}", scene.lattice.axis_stiffness_per_s0),
            format!("{}^3, box {} nm", scene.grid, scene.box_nm),
            predicted
                .as_ref()
                .map_or("not recorded".to_string(), |p| format!("{:.4e} s", p.0)),
            largest_ran.map_or("-".into(), |d| format!("{d:.4e} s ({})", ratio(d))),
            smallest_stopped.map_or("-".into(), |d| format!("{d:.4e} s ({})", ratio(d))),
            match (largest_ran, smallest_stopped, dt_max) {
                (Some(r), Some(s), Some(m)) if r <= m && m <= s => "within".into(),
                (Some(r), _, Some(m)) if m < r => "below (conservative)".into(),
                (_, Some(s), Some(m)) if s < m => "above (optimistic)".into(),
                _ => "-".into(),
            },
            consistent.into(),
            predicted.map_or(String::new(), |p| p.1),
        ]);
        for p in probes {
            detail.push(vec![
                format!("`{}`", view.study.nodes[p.node].id),
                format!("{:.4e}", p.dt_s),
                ratio(p.dt_s),
                p.fate,
                p.speed_growth.map_or("-".into(), |g| format!("{g:.3}")),
            ]);
        }
    }
    let within = summary.iter().filter(|r| r[6] == "within").count();
    // A stiffness whose runs place the prediction (within, below or above) is judged; the rest
    // have no runs yet, or none on one side of the prediction.
    let judged = summary.iter().filter(|r| r[6] != "-").count();
    let unjudged = match summary.len() - judged {
        0 => String::new(),
        n => format!(
            " ({n} of {} not placed by their runs: not run yet, or no run on one side of it)",
            summary.len()
        ),
    };
    report.finding(&format!(
        "Stability estimate, study `{}`: the predicted largest stable dt lies within the observed bracket (largest dt that ran, smallest stopped) for {within} of {judged} stiffnesses{unjudged}.",
        view.study.name,
    ));
    report.table(
        &[
            "stage",
            "axis springs (S0)",
            "scene",
            "predicted largest stable dt",
            "largest dt that ran (/ predicted)",
            "smallest dt stopped (/ predicted)",
            "prediction against the bracket",
            "monotone",
            "stiffest spring (share of the fastest mode)",
        ],
        &summary,
    );
    report.table(
        &[
            "probe",
            "dt (s)",
            "dt / predicted",
            "fate",
            "largest point speed: last / first sample",
        ],
        &detail,
    );
    for m in missing {
        report.paragraph(&format!("Missing: {m}."));
    }
    Ok(())
}

fn probe(view: &StudyView, i: usize, missing: &mut Vec<String>) -> Result<Probe, Error> {
    let node = &view.study.nodes[i];
    let growth = |view: &StudyView| -> Result<Option<f64>, Error> {
        let Some(series) = view.series(i)? else {
            return Ok(None);
        };
        Ok(series
            .column("max_speed_cm_per_s")
            .and_then(|v| (v.len() >= 3 && v[1] > 0.0).then(|| v[v.len() - 1] / v[1])))
    };
    let (ran, fate) = match view.state(i) {
        NodeState::Done => {
            let steps = match node.task {
                Task::Run(RunTask { end, .. }) => end.steps,
                _ => 0,
            };
            (Some(true), format!("ran all {steps} steps"))
        }
        NodeState::Stopped { step, total, .. } => {
            let check = view
                .last_checkpoint(i)?
                .and_then(|cp| StopAttrs::of(&cp))
                .map_or("the guard".to_string(), |s| s.check);
            (
                Some(false),
                format!("stopped after step {step} of {total} ({check})"),
            )
        }
        _ => {
            missing.push(view.missing(i));
            (None, "not run".to_string())
        }
    };
    Ok(Probe {
        node: i,
        dt_s: node.scene.dt_s,
        ran,
        fate,
        speed_growth: growth(view)?,
    })
}
