//! The bistability section: at one sub-critical motor force, restarts from the twirl warm-up's
//! checkpoint with initial bends of increasing amplitude; small ones relax, large ones
//! overwhirl (section 6, the subcritical bifurcation). Reads the stages `moduli` (optional, for
//! the theory), `warmup` (the run), `outcome` (the analyses of the bent branches) and
//! `critical` (the bisection on the bend).

use super::table2::{
    case_figures, cases, cases_run, fmt_num, fmt_opt, outcomes_found, probes_table, theory_of,
    values_of, GROWTH_RATE_NOTE, OUTCOME_COLUMNS,
};
use super::{paper, Report, StudyView};
use crate::physics::analysis::{Outcome, TWIRL_MAX_BEND_DEG};
use crate::physics::units::value_text;
use crate::workflow::study::{Study, Task};
use crate::Error;

/// The bend (1/nm) of the perturb stage run node `p` starts from (0 if none).
fn bend_of(study: &Study, p: usize) -> f64 {
    match study.nodes[p]
        .input()
        .map(|from| &study.nodes[from.node].task)
    {
        Some(Task::Perturb { bend_per_nm, .. }) => *bend_per_nm,
        _ => 0.0,
    }
}

/// The section.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(
        3,
        "Bistability: the initial bend at a sub-critical motor force",
    );
    let Some(&w) = view.nodes("warmup").first() else {
        report.paragraph("The study has no stage `warmup`.");
        return Ok(());
    };
    let scene = view.study.nodes[w].scene.clone();
    let theory = theory_of(view, &scene)?;
    match view.series(w)? {
        Some(series) => {
            let t = series.times();
            let end = t.last().copied().unwrap_or(0.0);
            let f = series.column("motor_angle_rad").and_then(|a| {
                crate::physics::diagnostics::slope(t, a, [0.5 * end, end])
                    .map(|w| w / std::f64::consts::TAU)
            });
            report.paragraph(&format!(
                "Warm-up `{}`: c = {:e} dyne per outer motor point{}, from the straight filament for {end:.3} s; motor frequency over its second half {} Hz (the paper's case: {} Hz, just below its critical frequency).",
                view.study.nodes[w].id,
                scene.motor_force_dyne,
                theory.map_or(String::new(), |t| format!(
                    " (torque {:.3e} dyne cm = {:.3} M_c of the theory)",
                    t.torque(scene.motor_force_dyne),
                    t.torque(scene.motor_force_dyne) / t.critical_torque()
                )),
                fmt_opt(f, 4),
                paper::BISTABILITY_FREQUENCY_HZ
            ));
        }
        None => report.paragraph(&view.missing(w)),
    }
    let (cases, missing) = cases(view, "outcome", bend_of)?;
    for m in &missing {
        report.paragraph(m);
    }
    let rows: Vec<Vec<String>> = cases
        .iter()
        .map(|c| {
            let mut row = vec![
                format!("{:.4e}", c.value),
                fmt_num(c.analysis.initial_bend_angle_deg, 1),
            ];
            row.extend(c.outcome_cells());
            row
        })
        .collect();
    let header: Vec<&str> = ["bend (1/nm)", "initial bend angle (deg)"]
        .into_iter()
        .chain(OUTCOME_COLUMNS)
        .collect();
    report.table(&header, &rows);
    report.paragraph(GROWTH_RATE_NOTE);
    let (relax, over, whirl) = (
        values_of(&cases, Outcome::Twirling),
        values_of(&cases, Outcome::Overwhirling),
        values_of(&cases, Outcome::Whirling),
    );
    // Two end states from one warm-up at one force: the small bend near straight (twirling, or
    // at least not leaving it), the large one in a large-amplitude motion.
    let near_straight: Vec<f64> = cases
        .iter()
        .filter(|c| {
            c.outcome() == Outcome::Twirling
                || (c.outcome() == Outcome::Undecided
                    && c.analysis.final_bend_angle_deg < 2.0 * TWIRL_MAX_BEND_DEG)
        })
        .map(|c| c.value)
        .collect();
    // Some bend of `small` below some bend of `large`.
    let below = |small: &[f64], large: &[f64]| small.iter().any(|r| large.iter().any(|o| r < o));
    report.finding(&format!(
        "Bistability, study `{}` (c = {:e} dyne; {}): {}; {}.",
        view.study.name,
        scene.motor_force_dyne,
        cases_run(&cases, &missing),
        outcomes_found(&cases, |values| format!("bend {values} /nm")),
        if below(&relax, &over) {
            "small bends relax and large ones overwhirl at the same force, reproduced"
        } else if below(&near_straight, &over) {
            "small bends stay near straight and large ones overwhirl at the same force: the paper's bistability, except that the small bends were not seen to relax to half their bend within the run"
        } else if below(&near_straight, &whirl) {
            "two end states at one force (small bends stay near straight, large ones whirl steadily): bistability, but not the paper's relax-or-overwhirl"
        } else {
            "two end states at one force are not shown by these runs"
        }
    ));
    if let Some(&i) = view.nodes("critical").first() {
        if view.done_key(i).is_none() {
            report.paragraph(&view.missing(i));
        }
        if let Some(r) = view.bisection(i)? {
            probes_table(report, &r, "bend (1/nm)");
            if let Some([lo, hi]) = r.bracket {
                report.paragraph(&format!(
                    "The critical initial bend lies between {lo:.4e} and {hi:.4e} per nm (the paper states bistability, not the critical bend).",
                ));
            }
        }
    }
    case_figures(
        view,
        report,
        &cases,
        ("bistability", "motor angle of the bent branches"),
        |c| match c.analysis.initial_bend_angle_deg {
            deg if deg.is_finite() => format!("bend {} /nm ({deg:.1} deg)", value_text(c.value)),
            _ => format!("bend {} /nm", value_text(c.value)),
        },
    )?;
    Ok(())
}
