//! The precision section: error against run time. The study runs the paper's scene on ladders
//! of settings for one simulated time per ladder, and this section reads, for every rung, the
//! quantities the paper reports and the run's wall time, and compares each with the ladder's
//! reference, its finest rung:
//!
//! - the motor frequency f (Hz) at the study's motor force, from a slightly bent start: the
//!   `analyze` stage's least-squares slope of the motor angle over its window, over 2 pi (as in
//!   Fig. 9); error |f - f_ref| / |f_ref|;
//! - the tip position x (nm) after a bent filament relaxed with the motor off for the run's
//!   duration T: the last sample of the run's series; error |x - x_ref| (nm), and as a fraction
//!   of the reference's tip displacement |x_ref(T) - x_ref(0)|;
//! - the outcome of the analysis (twirling, overwhirling, undecided): the same as the
//!   reference's or not.
//!
//! The observed order p at a rung comes from it and its two neighbours (step sizes
//! s_- > s > s_+, dt or the mesh width h = box_nm / grid): it solves
//! (s_-^p - s^p) / (s^p - s_+^p) = |q_- - q| / |q - q_+|, which is exact for q(s) = q_0 + C s^p
//! and needs no reference (for a ladder of halves, p = log2 of the ratio of successive
//! differences). Errors against the finest rung instead would overstate p near it.
//!
//! The stages, by id: `motor_dt`, `outcome_dt` and `relax_dt` (the dt ladder: runs swept over
//! `scene.dt_s`, the analysis of the motor runs), `motor_grid`, `outcome_grid` and `relax_grid`
//! (the grid ladder: swept over `scene.grid`), and optionally `motor_full` with `outcome_full`
//! (a motor run in the paper's full scheme, with inertia and advection, compared with the
//! dt-ladder rung of the same dt and grid), and optionally `motor_f32` with `outcome_f32` and
//! `relax_f32` (the same motor and relaxation runs with f32 transforms, compared with the f64
//! dt-ladder rungs of the same setting), and optionally `motor_implicit`, `outcome_implicit`
//! and `relax_implicit` (a dt ladder of the implicit-tethers integrator, swept over
//! `scene.dt_s`, whose reference is the explicit dt ladder's: its errors are against the
//! paper's scheme refined), and the same for the ROS2 integrator, `motor_ros2`, `outcome_ros2`
//! and `relax_ros2`. Nothing is computed here but differences, norms and orders of
//! stored values.

use super::{Report, StudyView};
use crate::output::plot::{log_log_plot, Axes, Axis, Series, Style};
use crate::physics::analysis::Outcome;
use crate::workflow::runner::NodeState;
use crate::workflow::stages::RunAnalysis;
use crate::workflow::study::Input;
use crate::Error;

/// The relative error budgets of the recommendation.
pub const BUDGETS: [f64; 3] = [1e-1, 1e-2, 1e-3];

/// A ladder of the study: the ids of its stages, and what it varies.
struct Ladder {
    /// "dt" or "grid".
    name: &'static str,
    /// The analyses of the motor runs.
    outcome: &'static str,
    /// The relaxation runs (motor off, swept).
    relax: &'static str,
    /// It varies the grid (true) or dt (false).
    grid: bool,
    /// The ladder whose reference (finest rung) this one is measured against, if not its own
    /// finest rung: the implicit integrator's dt ladder ends at the explicit one's reference.
    reference: Option<&'static str>,
}

const LADDERS: [Ladder; 4] = [
    Ladder {
        name: "dt",
        outcome: "outcome_dt",
        relax: "relax_dt",
        grid: false,
        reference: None,
    },
    Ladder {
        name: "grid",
        outcome: "outcome_grid",
        relax: "relax_grid",
        grid: true,
        reference: None,
    },
    Ladder {
        name: "implicit-tethers dt",
        outcome: "outcome_implicit",
        relax: "relax_implicit",
        grid: false,
        reference: Some("dt"),
    },
    Ladder {
        name: "ros2 dt",
        outcome: "outcome_ros2",
        relax: "relax_ros2",
        grid: false,
        reference: Some("dt"),
    },
];

/// The order p with (a^p - b^p) / (b^p - c^p) = `ratio` for step sizes `s` = [a, b, c],
/// a > b > c > 0: the observed order of convergence from three rungs whose successive
/// differences have that ratio. Bisection over p in [0.05, 12] (the left side grows with p);
/// `None` if the ratio lies outside what that range gives (e.g. differences that do not
/// shrink), or the step sizes are not decreasing.
pub fn observed_order(s: [f64; 3], ratio: f64) -> Option<f64> {
    let [a, b, c] = s;
    if !(a > b && b > c && c > 0.0 && ratio.is_finite() && ratio > 0.0) {
        return None;
    }
    let g = |p: f64| (a.powf(p) - b.powf(p)) / (b.powf(p) - c.powf(p));
    let (mut lo, mut hi) = (0.05, 12.0);
    if !(g(lo) <= ratio && ratio <= g(hi)) {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < ratio {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Errors and observed orders of one quantity along a ladder.
#[derive(Debug, Clone, PartialEq)]
pub struct Convergence {
    /// |q_i - q_ref| (Euclidean norm over the components), q_ref the last (finest) rung's.
    pub error: Vec<f64>,
    /// The observed order at each rung from it and its neighbours ([`observed_order`]); `None`
    /// at the ends or where it is not defined.
    pub order: Vec<Option<f64>>,
}

/// The convergence of `values` (one vector per rung) on the rungs of step sizes `step_sizes`,
/// ordered from the coarsest to the finest, which is the reference.
pub fn convergence(step_sizes: &[f64], values: &[Vec<f64>]) -> Convergence {
    let dist = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    let n = values.len();
    let error = values
        .iter()
        .map(|v| n.checked_sub(1).map_or(f64::NAN, |r| dist(v, &values[r])))
        .collect();
    let order = (0..n)
        .map(|i| {
            if i == 0 || i + 1 >= n {
                return None;
            }
            let (d1, d2) = (
                dist(&values[i - 1], &values[i]),
                dist(&values[i], &values[i + 1]),
            );
            observed_order(
                [step_sizes[i - 1], step_sizes[i], step_sizes[i + 1]],
                d1 / d2,
            )
        })
        .collect();
    Convergence { error, order }
}

/// One rung of a ladder as stored: its setting, cost and measured quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct Rung {
    /// The step size: dt (s) or the mesh width h (nm).
    pub step_size: f64,
    /// "m = 64, dt = 5e-6 s".
    pub setting: String,
    /// Steps of the run.
    pub steps: u64,
    /// Wall seconds of the run.
    pub wall_s: f64,
    /// CPU seconds (all threads): the cost measure, unlike wall time not inflated by the other
    /// processes on a shared machine.
    pub cpu_s: f64,
    /// The frequency [f] (Hz) or the tip [x, y, z] (nm).
    pub value: Vec<f64>,
    /// The outcome of the analysis (frequency rungs).
    pub outcome: Option<Outcome>,
    /// The tip at step 0 (tip rungs).
    pub start: Vec<f64>,
}

fn step_size(view: &StudyView, i: usize, grid: bool) -> f64 {
    let scene = &view.study.nodes[i].scene;
    if grid {
        scene.box_nm / scene.grid as f64
    } else {
        scene.dt_s
    }
}

fn setting(view: &StudyView, i: usize) -> String {
    let scene = &view.study.nodes[i].scene;
    let integrator = if scene.integrator.is_explicit() {
        String::new()
    } else {
        format!(", {}", scene.integrator.name())
    };
    format!("m = {}, dt = {:e} s{integrator}", scene.grid, scene.dt_s)
}

/// The frequency rung of the analysis node `j` (of a motor run), or what is missing.
fn frequency_rung(view: &StudyView, j: usize, grid: bool) -> Result<Result<Rung, String>, Error> {
    let Some(Input { node: p, .. }) = view.study.nodes[j].input() else {
        return Ok(Err(format!(
            "`{}` has no input run",
            view.study.nodes[j].id
        )));
    };
    let (Some(cp), Some(info)) = (view.result(j)?, view.run_info(p)?) else {
        return Ok(Err(view.missing(j)));
    };
    let analysis = RunAnalysis::from_attrs(&cp.attrs)?.analysis;
    let Some(f) = analysis.motor_frequency_hz else {
        return Ok(Err(format!(
            "`{}` has no motor frequency (too few samples in its window)",
            view.study.nodes[j].id
        )));
    };
    Ok(Ok(Rung {
        step_size: step_size(view, p, grid),
        setting: setting(view, p),
        steps: info.steps,
        wall_s: info.wall_s,
        cpu_s: info.cpu_s,
        value: vec![f],
        outcome: Some(analysis.outcome),
        start: Vec::new(),
    }))
}

/// The tip rung of the relaxation run node `i`, or what is missing.
fn tip_rung(view: &StudyView, i: usize, grid: bool) -> Result<Result<Rung, String>, Error> {
    let info = match view.state(i) {
        NodeState::Done => view.run_info(i)?,
        _ => None,
    };
    let (Some(info), Some(series)) = (info, view.series(i)?) else {
        return Ok(Err(view.missing(i)));
    };
    let columns: Option<Vec<&[f64]>> = ["tip_x_nm", "tip_y_nm", "tip_z_nm"]
        .iter()
        .map(|c| series.column(c))
        .collect();
    let Some(columns) = columns.filter(|c| !c[0].is_empty()) else {
        return Ok(Err(format!(
            "`{}` has no tip samples",
            view.study.nodes[i].id
        )));
    };
    Ok(Ok(Rung {
        step_size: step_size(view, i, grid),
        setting: setting(view, i),
        steps: info.steps,
        wall_s: info.wall_s,
        cpu_s: info.cpu_s,
        value: columns.iter().map(|c| c[c.len() - 1]).collect(),
        outcome: None,
        start: columns.iter().map(|c| c[0]).collect(),
    }))
}

/// The rungs `read` finds on the nodes of stage `id` (coarse to fine); what is missing goes to
/// `missing`.
fn rungs(
    view: &StudyView,
    id: &str,
    missing: &mut Vec<String>,
    read: impl Fn(usize) -> Result<Result<Rung, String>, Error>,
) -> Result<Vec<Rung>, Error> {
    let mut rungs = Vec::new();
    for node in view.nodes(id) {
        match read(node)? {
            Ok(rung) => rungs.push(rung),
            Err(message) => missing.push(message),
        }
    }
    rungs.sort_by(|a, b| b.step_size.total_cmp(&a.step_size));
    Ok(rungs)
}

/// A ladder's measurements of one quantity: the rungs (coarse to fine), their relative errors
/// (the plot's and the recommendation's measure) and the convergence.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// The rungs, the reference last.
    pub rungs: Vec<Rung>,
    /// The error relative to |f_ref| (frequency) or to the reference's tip displacement (tip).
    pub relative: Vec<f64>,
    /// What `relative` divides by: |f_ref|, or the reference's tip displacement.
    pub scale: f64,
    /// Absolute errors and observed orders.
    pub conv: Convergence,
}

/// One ladder of the study, measured.
#[derive(Debug, Clone, PartialEq)]
pub struct LadderResult {
    /// "dt" or "grid".
    pub name: &'static str,
    /// It varies the grid.
    pub grid: bool,
    /// The motor frequency of its motor runs' analyses.
    pub frequency: Measured,
    /// The tip position at the end of its relaxation runs.
    pub tip: Measured,
}

/// The ladders of the study as the store holds them, and what is missing (one message each).
pub fn ladders(view: &StudyView) -> Result<(Vec<LadderResult>, Vec<String>), Error> {
    let mut missing = Vec::new();
    let mut out: Vec<LadderResult> = Vec::new();
    for ladder in &LADDERS {
        let grid = ladder.grid;
        let mut frequency = rungs(view, ladder.outcome, &mut missing, |j| {
            frequency_rung(view, j, grid)
        })?;
        let mut tip = rungs(view, ladder.relax, &mut missing, |i| {
            tip_rung(view, i, grid)
        })?;
        // A ladder measured against another's reference ends with that rung (when it has rungs
        // of its own: a study without the ladder's stages leaves it empty).
        if let Some(other) = ladder
            .reference
            .and_then(|r| out.iter().find(|l| l.name == r))
        {
            for (own, theirs) in [(&mut frequency, &other.frequency), (&mut tip, &other.tip)] {
                if let (false, Some(last)) = (own.is_empty(), theirs.rungs.last()) {
                    own.push(last.clone());
                }
            }
        }
        let (frequency, tip) = (measure(frequency, false), measure(tip, true));
        out.push(LadderResult {
            name: ladder.name,
            grid: ladder.grid,
            frequency,
            tip,
        });
    }
    Ok((out, missing))
}

fn measure(rungs: Vec<Rung>, tip: bool) -> Measured {
    let sizes: Vec<f64> = rungs.iter().map(|r| r.step_size).collect();
    let values: Vec<Vec<f64>> = rungs.iter().map(|r| r.value.clone()).collect();
    let conv = convergence(&sizes, &values);
    let scale = rungs.last().map_or(f64::NAN, |r| {
        if tip {
            r.value
                .iter()
                .zip(&r.start)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        } else {
            r.value[0].abs()
        }
    });
    let relative = conv.error.iter().map(|e| e / scale).collect();
    Measured {
        rungs,
        relative,
        scale,
        conv,
    }
}

fn order_text(p: Option<f64>) -> String {
    p.map_or("-".to_string(), |p| format!("{p:.2}"))
}

/// The cheapest rung (by CPU time) of `m` within relative error `budget`, the reference (whose
/// error is zero by construction) excepted.
fn cheapest(m: &Measured, budget: f64) -> Option<usize> {
    let n = m.rungs.len();
    (0..n.saturating_sub(1))
        .filter(|&i| m.relative[i] < budget)
        .min_by(|&a, &b| m.rungs[a].cpu_s.total_cmp(&m.rungs[b].cpu_s))
}

/// The section; reads the stages listed in the module's documentation.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Error against run time");
    let scene = view.study.nodes.first().map(|n| &n.scene);
    report.paragraph(&format!(
        "Each ladder runs the same scene for the same simulated time on every rung and compares every rung with its finest (the reference). Scheme: {}. Frequency: the motor frequency of the analysis window at the study's motor force from a slightly bent start; tip: the tip position after a bent filament relaxes with the motor off, its error also as a fraction of the reference's tip displacement. Observed order: from each rung and its two neighbours (successive differences, no reference needed; 1 for forward Euler in dt). Cost: the CPU seconds (all threads) each run recorded in its checkpoints, on this machine; the wall seconds beside them also count the time other processes held the shared cores.",
        match scene {
            Some(s) if !s.inertia => "steady Stokes (inertia and advection off), the paper's regime at Re ~ 1e-9",
            Some(_) => "the paper's full scheme (inertia, advection)",
            None => "-",
        }
    ));
    let (found, missing) = ladders(view)?;
    let mut rows = Vec::new();
    let mut lines: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for ladder in &found {
        let (freq, tip) = (&ladder.frequency, &ladder.tip);
        // One row per setting, the frequency and tip rungs matched by their step size.
        let mut sizes: Vec<f64> = freq
            .rungs
            .iter()
            .chain(&tip.rungs)
            .map(|r| r.step_size)
            .collect();
        sizes.sort_by(|a, b| b.total_cmp(a));
        sizes.dedup();
        let reference_outcome = freq.rungs.last().and_then(|r| r.outcome);
        for s in sizes {
            let f = freq.rungs.iter().position(|r| r.step_size == s);
            let t = tip.rungs.iter().position(|r| r.step_size == s);
            let any = f.map(|k| &freq.rungs[k]).or(t.map(|k| &tip.rungs[k]));
            let Some(any) = any else { continue };
            let cell = |k: Option<usize>, text: &dyn Fn(usize) -> String| {
                k.map_or("missing".to_string(), text)
            };
            let reference = |m: &Measured, k: usize| k + 1 == m.rungs.len();
            rows.push(vec![
                ladder.name.to_string(),
                any.setting.clone(),
                any.steps.to_string(),
                format!(
                    "{} / {}",
                    cell(f, &|k| format!(
                        "{:.1} ({:.1})",
                        freq.rungs[k].cpu_s, freq.rungs[k].wall_s
                    )),
                    cell(t, &|k| format!(
                        "{:.1} ({:.1})",
                        tip.rungs[k].cpu_s, tip.rungs[k].wall_s
                    ))
                ),
                cell(f, &|k| format!("{:.6}", freq.rungs[k].value[0])),
                cell(f, &|k| {
                    if reference(freq, k) {
                        "reference".into()
                    } else {
                        format!("{:.2e}", freq.relative[k])
                    }
                }),
                cell(f, &|k| order_text(freq.conv.order[k])),
                cell(t, &|k| {
                    if reference(tip, k) {
                        "reference".into()
                    } else {
                        format!("{:.2e} ({:.2e})", tip.conv.error[k], tip.relative[k])
                    }
                }),
                cell(t, &|k| order_text(tip.conv.order[k])),
                cell(f, &|k| {
                    let o = freq.rungs[k].outcome.map_or("-", Outcome::name);
                    if reference(freq, k) || freq.rungs[k].outcome == reference_outcome {
                        o.to_string()
                    } else {
                        format!("{o} (differs)")
                    }
                }),
            ]);
        }
        for (m, quantity) in [(freq, "frequency"), (tip, "tip")] {
            let points: Vec<(f64, f64)> = (0..m.rungs.len().saturating_sub(1))
                .map(|k| (m.rungs[k].cpu_s, m.relative[k]))
                .collect();
            if !points.is_empty() {
                lines.push((format!("{} ladder: {quantity}", ladder.name), points));
            }
        }
    }
    if !rows.is_empty() {
        report.table(
            &[
                "ladder",
                "setting",
                "steps",
                "CPU s (wall s): motor / relax",
                "frequency (Hz)",
                "frequency error (relative)",
                "order",
                "tip error nm (of displacement)",
                "order",
                "outcome",
            ],
            &rows,
        );
    }
    for m in &missing {
        report.paragraph(&format!("Missing: {m}."));
    }
    if !lines.is_empty() {
        let path = report.figure(
            "precision_work.png",
            "Relative error against CPU time, one line per ladder and quantity (the references left out)",
        );
        let series: Vec<Series> = lines
            .iter()
            .map(|(label, points)| Series {
                label,
                points,
                style: Style::MarkedLine,
                colour: None,
            })
            .collect();
        log_log_plot(
            &path,
            &Axes {
                title: "Work-precision: error against the finest rung",
                x: Axis {
                    name: "CPU time of the run, all threads",
                    unit: "s",
                },
                y: Axis {
                    name: "relative error",
                    unit: "",
                },
                equal_aspect: false,
            },
            &series,
        )
        .map_err(Error::Output)?;
    }
    recommendation(&found, report);
    refinement(&found, report);
    full_scheme(view, &found, report)?;
    mixed_precision(view, &found, report)?;
    Ok(())
}

/// The error f32 transforms add is called negligible when it is below this fraction of the
/// scheme's own error at the same setting (the dt ladder's error of that rung).
pub const NEGLIGIBLE_FRACTION: f64 = 0.1;

/// The f32-transform runs `outcome_f32` (of `motor_f32`) and `relax_f32` against the f64
/// dt-ladder rungs of the same setting: the difference they make, beside the scheme's own error
/// there, and their cost.
fn mixed_precision(
    view: &StudyView,
    found: &[LadderResult],
    report: &mut Report,
) -> Result<(), Error> {
    if view.nodes("outcome_f32").is_empty() && view.nodes("relax_f32").is_empty() {
        return Ok(());
    }
    let mut missing = Vec::new();
    let frequency = rungs(view, "outcome_f32", &mut missing, |j| {
        frequency_rung(view, j, false)
    })?;
    let tip = rungs(view, "relax_f32", &mut missing, |i| {
        tip_rung(view, i, false)
    })?;
    let Some(dt) = found.iter().find(|l| !l.grid) else {
        return Ok(());
    };
    let grid = found.iter().find(|l| l.grid);
    let mut text = Vec::new();
    let mut rows = Vec::new();
    for (single, ladder, grid_ladder, quantity) in [
        (
            frequency.first(),
            &dt.frequency,
            grid.map(|g| &g.frequency),
            "frequency",
        ),
        (tip.first(), &dt.tip, grid.map(|g| &g.tip), "tip"),
    ] {
        let Some(single) = single else { continue };
        let Some(k) = ladder
            .rungs
            .iter()
            .position(|r| r.setting == single.setting)
        else {
            text.push(format!(
                "{quantity}: no f64 dt-ladder rung at {} to compare with",
                single.setting
            ));
            continue;
        };
        let double = &ladder.rungs[k];
        let difference = single
            .value
            .iter()
            .zip(&double.value)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        // Relative as the ladder's errors are: to |f| or to the tip's displacement.
        let added = difference / ladder.scale;
        let own = ladder.relative[k];
        let reference = k + 1 == ladder.rungs.len();
        // The grid ladder's error of the same setting, unless that rung is its reference.
        let grid_error = grid_ladder.and_then(|g| {
            let i = g.rungs.iter().position(|r| r.setting == single.setting)?;
            (i + 1 < g.rungs.len()).then(|| g.relative[i])
        });
        rows.push(vec![
            quantity.to_string(),
            single.setting.clone(),
            format!("{added:.2e}"),
            if reference {
                "reference rung (0 by construction)".to_string()
            } else {
                format!("{own:.2e}")
            },
            if reference || own == 0.0 {
                "-".to_string()
            } else {
                format!("{:.1e}", added / own)
            },
            grid_error.map_or("-".to_string(), |e| format!("{e:.2e}")),
            format!("{:.1} / {:.1}", single.cpu_s, double.cpu_s),
        ]);
        if !reference && own > 0.0 {
            text.push(format!(
                "{quantity}: f32 adds {} of the scheme's own error at {} ({})",
                pct(added / own),
                single.setting,
                if added < NEGLIGIBLE_FRACTION * own {
                    "negligible"
                } else {
                    "not negligible"
                }
            ));
        }
    }
    report.heading(4, "Mixed precision: f32 transforms");
    report.paragraph(&format!(
        "The same runs with `transform_precision = \"f32\"` (the fluid solver transforms and projects in f32; grid fields, forces and positions stay f64), against the f64 dt-ladder rung of the same setting. Added error: |q_f32 - q_f64|, relative as in the ladder table; the scheme's own error: that rung's dt-ladder error against the finest rung (the stricter measure: the grid error of the same setting, where the grid ladder has one, is larger). Negligible means below {} of the dt error.",
        pct(NEGLIGIBLE_FRACTION)
    ));
    if !rows.is_empty() {
        report.table(
            &[
                "quantity",
                "setting",
                "added by f32 (relative)",
                "dt error there (relative)",
                "ratio",
                "grid error there (relative)",
                "CPU s: f32 / f64",
            ],
            &rows,
        );
    }
    if !text.is_empty() {
        report.paragraph(&format!("Measured: {}.", text.join("; ")));
    }
    for m in &missing {
        report.paragraph(&format!("Missing: {m}."));
    }
    Ok(())
}

/// The recommendation, from the measured errors: per quantity and budget, the cheapest rung of
/// each ladder within it.
fn recommendation(found: &[LadderResult], report: &mut Report) {
    let mut rows = Vec::new();
    for budget in BUDGETS {
        for (quantity, pick) in [("frequency", 0usize), ("tip", 1)] {
            let mut cells = vec![format!("{quantity} error < {} %", 100.0 * budget)];
            for ladder in found {
                let m = if pick == 0 {
                    &ladder.frequency
                } else {
                    &ladder.tip
                };
                cells.push(if m.rungs.len() < 2 {
                    "not measured".into()
                } else {
                    match cheapest(m, budget) {
                        Some(k) => format!(
                            "{} ({:.1} CPU s, error {})",
                            m.rungs[k].setting,
                            m.rungs[k].cpu_s,
                            pct(m.relative[k])
                        ),
                        None => "none measured but the reference".into(),
                    }
                });
            }
            rows.push(cells);
        }
    }
    if found
        .iter()
        .all(|l| l.frequency.rungs.len() < 2 && l.tip.rungs.len() < 2)
    {
        return;
    }
    report.heading(4, "Recommended settings (measured)");
    report.paragraph("For each error budget, the cheapest measured rung of each ladder whose error against its reference is within it (the reference itself cannot be judged against itself). The two ladders vary one setting each around the paper's (m = 64, dt = 5e-6 s); a setting that meets a budget in both, e.g. the dt of the dt ladder on the grid of the grid ladder, is an estimate (their errors add, roughly), not a measurement.");
    let mut header = vec!["budget".to_string()];
    header.extend(found.iter().map(|l| format!("{} ladder", l.name)));
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    report.table(&header, &rows);
    // What the table says, ladder by ladder: a quantity that the coarsest rung already gets
    // within the tightest budget, or one that no rung gets within the loosest.
    let (tight, loose) = (BUDGETS[BUDGETS.len() - 1], BUDGETS[0]);
    let mut notes = Vec::new();
    for ladder in found {
        for (quantity, m) in [("frequency", &ladder.frequency), ("tip", &ladder.tip)] {
            let n = m.rungs.len();
            if n < 2 {
                continue;
            }
            if m.relative[0] < tight {
                notes.push(format!(
                    "the {} ladder's coarsest rung ({}) is within {} % for the {quantity} ({}): {} does not limit this quantity over the ladder, so its coarsest setting is the cheapest",
                    ladder.name,
                    m.rungs[0].setting,
                    100.0 * tight,
                    pct(m.relative[0]),
                    ladder.name
                ));
            } else if cheapest(m, loose).is_none() {
                notes.push(format!(
                    "no rung of the {} ladder but its reference is within {} % for the {quantity}: the next finest ({}) is {} off, so the {quantity} has not converged over the ladder",
                    ladder.name,
                    100.0 * loose,
                    m.rungs[n - 2].setting,
                    pct(m.relative[n - 2])
                ));
            }
        }
    }
    if !notes.is_empty() {
        report.paragraph(&format!("Measured: {}.", notes.join("; ")));
    }
    // The summary: the error of the coarsest rung of each ladder, per quantity.
    let coarsest: Vec<String> = found
        .iter()
        .flat_map(|ladder| {
            [("frequency", &ladder.frequency), ("tip", &ladder.tip)]
                .into_iter()
                .filter(|(_, m)| m.rungs.len() >= 2)
                .map(move |(quantity, m)| {
                    format!(
                        "{} ladder, {quantity}: {} off at {}",
                        ladder.name,
                        pct(m.relative[0]),
                        m.rungs[0].setting
                    )
                })
        })
        .collect();
    if !coarsest.is_empty() {
        report.finding(&format!(
            "Error against run time (the paper could not refine past 64^3): the coarsest rung of each ladder against its reference: {}.",
            coarsest.join("; ")
        ));
    }
}

fn pct(x: f64) -> String {
    if x.abs() >= 1e-2 {
        format!("{:.2} %", 100.0 * x)
    } else {
        format!("{:.2e} %", 100.0 * x)
    }
}

/// What refining the grid past the paper's 64^3 changes, from the grid ladder.
fn refinement(found: &[LadderResult], report: &mut Report) {
    let Some(ladder) = found.iter().find(|l| l.grid) else {
        return;
    };
    let (freq, tip) = (&ladder.frequency, &ladder.tip);
    let at = |m: &Measured, m_cells: usize| {
        m.rungs
            .iter()
            .position(|r| r.setting.starts_with(&format!("m = {m_cells},")))
    };
    let mut text = Vec::new();
    if let (Some(k), Some(last)) = (at(freq, 64), freq.rungs.last()) {
        if k + 1 < freq.rungs.len() {
            text.push(format!(
                "the motor frequency at the same motor force changes from {:.5} Hz at 64^3 (the paper's grid) to {:.5} Hz at the finest grid, {} (by {} of the 64^3 value; the coarsest grid gives {:.5} Hz)",
                freq.rungs[k].value[0],
                last.value[0],
                last.setting,
                pct((last.value[0] - freq.rungs[k].value[0]) / freq.rungs[k].value[0]),
                freq.rungs[0].value[0]
            ));
        }
    }
    if let Some(k) = at(tip, 64) {
        if k + 1 < tip.rungs.len() {
            text.push(format!(
                "the tip after relaxing ends {:.3} nm away from where 64^3 puts it ({} of the finest grid's tip displacement over the run, {:.3} nm)",
                tip.conv.error[k],
                pct(tip.relative[k]),
                tip.conv.error[k] / tip.relative[k]
            ));
        }
    }
    if !text.is_empty() {
        report.paragraph(&format!(
            "Refining past the paper's grid (measured): {}. The 4-point kernel spreads each point over 4 h, so the filament's hydrodynamic radius (and with it the drag, the frequency at a given motor force and the critical frequency, which scales as 1 / a_eff^2) follows h: part of a grid \"error\" is a change of the modelled filament, not only of the accuracy.",
            text.join("; ")
        ));
    }
}

/// The full scheme's motor run against the Stokes dt-ladder rung of the same dt and grid.
fn full_scheme(view: &StudyView, found: &[LadderResult], report: &mut Report) -> Result<(), Error> {
    let outcome = view.nodes("outcome_full");
    let Some(&j) = outcome.first() else {
        return Ok(());
    };
    let Some(Input { node: p, .. }) = view.study.nodes[j].input() else {
        return Ok(());
    };
    let (Some(cp), Some(info)) = (view.result(j)?, view.run_info(p)?) else {
        report.paragraph(&format!("Full scheme: {}.", view.missing(j)));
        return Ok(());
    };
    let analysis = RunAnalysis::from_attrs(&cp.attrs)?.analysis;
    let f = analysis.motor_frequency_hz.unwrap_or(f64::NAN);
    let label = setting(view, p);
    let stokes = found
        .iter()
        .find(|l| !l.grid)
        .and_then(|l| l.frequency.rungs.iter().find(|r| r.setting == label));
    let Some(stokes) = stokes else {
        report.paragraph(&format!(
            "Full scheme ({label}): {f:.6} Hz in {:.1} CPU s; no Stokes rung of the same setting to compare with.",
            info.cpu_s
        ));
        return Ok(());
    };
    report.paragraph(&format!(
        "The paper's full scheme (inertia and upwind advection, (4.11)) at {label}: motor frequency {f:.6} Hz, {} from steady Stokes at the same setting ({:.6} Hz), outcome {}; CPU time {:.1} s against {:.1} s ({:.2} times).",
        pct((f - stokes.value[0]).abs() / stokes.value[0].abs()),
        stokes.value[0],
        analysis.outcome.name(),
        info.cpu_s,
        stokes.cpu_s,
        info.cpu_s / stokes.cpu_s
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q = 3 + 2 s: order 1 on a ladder of halves; q = 1 + s^2 on the uneven grid ladder's
    /// mesh widths (460 / m for m = 32, 48, 64): order 2.
    #[test]
    fn the_observed_order_of_a_power_law_is_its_power() {
        let dts = [4.0, 2.0, 1.0, 0.5];
        let values: Vec<Vec<f64>> = dts.iter().map(|s| vec![3.0 + 2.0 * s]).collect();
        let c = convergence(&dts, &values);
        assert_eq!(c.error, vec![7.0, 3.0, 1.0, 0.0]);
        assert_eq!(c.order[0], None);
        assert_eq!(c.order[3], None);
        for p in &c.order[1..3] {
            assert!((p.unwrap() - 1.0).abs() < 1e-9, "{p:?}");
        }
        let hs: Vec<f64> = [32.0, 48.0, 64.0].iter().map(|m| 460.0 / m).collect();
        let p = observed_order(
            [hs[0], hs[1], hs[2]],
            (hs[0].powi(2) - hs[1].powi(2)) / (hs[1].powi(2) - hs[2].powi(2)),
        )
        .unwrap();
        assert!((p - 2.0).abs() < 1e-9, "{p}");
    }

    /// Differences that grow, or step sizes that do not decrease, have no order.
    #[test]
    fn no_order_without_convergence() {
        assert_eq!(observed_order([4.0, 2.0, 1.0], 0.5), None);
        assert_eq!(observed_order([1.0, 2.0, 4.0], 2.0), None);
        assert_eq!(observed_order([4.0, 2.0, 1.0], f64::NAN), None);
    }
}
