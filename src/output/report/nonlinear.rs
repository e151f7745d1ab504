//! The nonlinear springs section: the tan (6.5) and exp (6.6) length-tension laws beside the
//! linear one at the same motor forces. The paper's finding: they can turn an overwhirling case
//! into twirling but never stabilise whirling. Reads the stage `outcome` (analyses of runs
//! swept over `scene.spring` and the motor force).

use super::table2::{cases, cases_run, fmt_num, GROWTH_RATE_NOTE, OUTCOME_COLUMNS};
use super::{Report, StudyView};
use crate::physics::analysis::Outcome;
use crate::physics::elastic::SpringLaw;
use crate::Error;

/// The section.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(3, "Nonlinear springs (6.5), (6.6)");
    let (mut cases, missing) = cases(view, "outcome", |s, p| s.nodes[p].scene.motor_force_dyne)?;
    for m in &missing {
        report.paragraph(m);
    }
    let law = |s: &SpringLaw| serde_json::to_string(s).unwrap_or_default();
    cases.sort_by(|a, b| {
        a.force
            .total_cmp(&b.force)
            .then(law(&a.scene.spring).cmp(&law(&b.scene.spring)))
    });
    let rows: Vec<Vec<String>> = cases
        .iter()
        .map(|c| {
            let mut row = vec![format!("{:.4e}", c.force), law(&c.scene.spring)];
            row.extend(c.outcome_cells());
            row
        })
        .collect();
    let header: Vec<&str> = ["c (dyne)", "spring law"]
        .into_iter()
        .chain(OUTCOME_COLUMNS)
        .collect();
    report.table(&header, &rows);
    report.paragraph(GROWTH_RATE_NOTE);
    // What the runs say about the paper's two claims.
    let mut turned = Vec::new();
    for c in cases.iter().filter(|c| c.outcome() == Outcome::Twirling) {
        let linear_overwhirls = cases.iter().any(|l| {
            l.force == c.force
                && l.scene.spring == SpringLaw::Linear
                && l.outcome() == Outcome::Overwhirling
        });
        if linear_overwhirls && c.scene.spring != SpringLaw::Linear {
            turned.push(format!("{} at c = {:e}", law(&c.scene.spring), c.force));
        }
    }
    let of = |outcome: Outcome| -> Vec<String> {
        cases
            .iter()
            .filter(|c| c.outcome() == outcome)
            .map(|c| {
                format!(
                    "{} at c = {:e} (final bend {} deg)",
                    law(&c.scene.spring),
                    c.force,
                    fmt_num(c.analysis.final_bend_angle_deg, 1)
                )
            })
            .collect()
    };
    let (undecided, whirling) = (of(Outcome::Undecided), of(Outcome::Whirling));
    report.finding(&format!(
        "Nonlinear springs, study `{}` ({}): overwhirling turned into twirling by {}; steady whirling (the paper: never stabilised) {}; runs undecided: {}.",
        view.study.name,
        cases_run(&cases, &missing),
        if turned.is_empty() { "no nonlinear law in these runs".to_string() } else { turned.join("; ") },
        if whirling.is_empty() { "in no run".to_string() } else { whirling.join("; ") },
        undecided.len()
    ));
    report.paragraph(&format!(
        "Overwhirling with linear springs turned into twirling by a nonlinear law: {}. Runs neither twirling nor overwhirling by the end (candidates for a stabilised whirl, or too short to tell): {}.",
        if turned.is_empty() { "none in these runs".to_string() } else { turned.join("; ") },
        if undecided.is_empty() { "none".to_string() } else { undecided.join("; ") },
    ));
    Ok(())
}
