//! The Table 2 section: twirling against overwhirling as the motor force grows, the critical
//! frequency bracket from the bisection, and the theory of (6.1) and of the critical torque
//! beside the paper's numbers. Reads the stages `moduli` (for A and C), `outcome` (the analyses
//! of the swept runs) and `critical` (the bisection on the motor force).

use super::figures::{
    bend_angle_figure, case_colours, filament_views, motor_angle_figure, movie, run_label,
    CaseCurve, Family, RunRef,
};
use super::{paper, Report, StudyView};
use crate::physics::analysis::{Analysis, Outcome, OUTCOME_CRITERION};
use crate::physics::elastic::moduli::critical_frequencies;
use crate::physics::scene::Scene;
use crate::physics::units::{nm, value_text};
use crate::store::{Key, TimeSeries};
use crate::workflow::stages::{BisectionResult, RunAnalysis};
use crate::workflow::study::{BisectDecide, RunTask, Task};
use crate::Error;

/// The theory the runs are compared with, for one scene and the measured moduli.
#[derive(Debug, Clone, Copy)]
pub struct Theory {
    /// Bending modulus A = (A / S0) S0 (erg cm).
    pub bend_modulus: f64,
    /// Twist modulus C = (C / S0) S0 (erg cm).
    pub twist_modulus: f64,
    /// Length of the free part above the motor (cm).
    pub free_length_cm: f64,
    /// Length of the whole filament (cm).
    pub total_length_cm: f64,
    /// Outer radius (cm).
    pub radius_cm: f64,
    /// Viscosity (poise).
    pub viscosity: f64,
    /// Outer motor points: the motor torque is c R N (dyne cm).
    pub motor_points: usize,
}

/// The critical base torque of the re-derived resistive-force stability analysis, in units of
/// A / L (docs/model.md, "The critical torque and frequency").
pub const CRITICAL_TORQUE_A_OVER_L: f64 = 8.865;

/// The base-to-tip twist at onset, in units of A / C: half the torque's number, for the torque
/// falling linearly from M_c at the base to 0 at the tip.
pub const CRITICAL_TWIST_A_OVER_C: f64 = 4.43;

impl Theory {
    /// The theory of `scene` with the moduli per unit S0 of the `moduli` stage (cm^3).
    pub fn new(scene: &Scene, bend_per_s0: f64, twist_per_s0: f64) -> Theory {
        let l = &scene.lattice;
        Theory {
            bend_modulus: bend_per_s0 * l.stiffness_dyne_per_cm,
            twist_modulus: twist_per_s0 * l.stiffness_dyne_per_cm,
            free_length_cm: nm((l.subunits_per_layer - l.motor_subunits) as f64 * l.rise_nm),
            total_length_cm: nm(l.subunits_per_layer as f64 * l.rise_nm),
            radius_cm: nm(l.outer_radius_nm),
            viscosity: scene.viscosity_poise,
            motor_points: l.motor_subunits,
        }
    }

    /// The motor torque c R N (dyne cm) of motor force `c` (dyne per outer motor point).
    pub fn torque(&self, c: f64) -> f64 {
        c * self.radius_cm * self.motor_points as f64
    }

    /// The critical base torque M_c = 8.865 A / L of the re-derived resistive-force stability
    /// analysis (docs/model.md), with L the free length (dyne cm). It does not depend on the
    /// drag coefficient.
    pub fn critical_torque(&self) -> f64 {
        CRITICAL_TORQUE_A_OVER_L * self.bend_modulus / self.free_length_cm
    }

    /// The base-to-tip twist at onset, 4.43 A / C (rad): M_c L / (2 C) for the torque falling
    /// linearly from M_c at the base to 0 at the tip in steady twirling.
    pub fn critical_twist(&self) -> f64 {
        CRITICAL_TWIST_A_OVER_C * self.bend_modulus / self.twist_modulus
    }

    /// omega_c of (6.1) (rad/s) with radius `a` and length `l` (cm).
    pub fn omega_c(&self, a: f64, l: f64) -> f64 {
        critical_frequencies(self.bend_modulus, a, l, self.viscosity).0
    }

    /// The hydrodynamic radius (cm) that a rigidly rotating cylinder of the whole length needs
    /// for torque M at angular frequency omega: M / omega = 4 pi mu a^2 L.
    pub fn hydrodynamic_radius(&self, torque: f64, omega: f64) -> f64 {
        (torque / (omega * 4.0 * std::f64::consts::PI * self.viscosity * self.total_length_cm))
            .sqrt()
    }
}

/// The theory of `scene` from the study's `moduli` stage, if it is done.
pub fn theory_of(view: &StudyView, scene: &Scene) -> Result<Option<Theory>, Error> {
    let Some(&i) = view.nodes("moduli").first() else {
        return Ok(None);
    };
    let Some(cp) = view.result(i)? else {
        return Ok(None);
    };
    let num = |k: &str| cp.attrs.get(k).and_then(|v| v.as_f64());
    Ok(
        match (
            num("bend_modulus_per_s0_cm3"),
            num("twist_modulus_per_s0_cm3"),
        ) {
            (Some(a), Some(c)) => Some(Theory::new(scene, a, c)),
            _ => None,
        },
    )
}

/// The columns of a case table after those that name the case ([`Case::outcome_cells`]).
pub const OUTCOME_COLUMNS: [&str; 8] = [
    "outcome",
    GROWTH_RATE_COLUMN,
    "motor frequency (Hz)",
    "largest bend (deg)",
    "final bend (deg)",
    "tip below motor at (s)",
    "run (s)",
    "why it stopped",
];

/// The header of the growth rate column of a case table ([`growth_rate_cell`]).
pub const GROWTH_RATE_COLUMN: &str = "growth rate (1/s) (over the window's halves)";

/// What the growth rate column of a case table is ([`crate::physics::analysis::growth_rate`],
/// [`crate::physics::analysis::growth_rate_halves`]).
pub const GROWTH_RATE_NOTE: &str = "Growth rate: the least-squares slope of ln(the tip's distance from the motor axis) over the fitted window, sigma in d ~ e^(sigma t); positive while the whirl grows, negative while the bend relaxes. In brackets the same slope over the first and over the second half of the window: where either has the other sign than sigma, the window does not fix sigma's sign, and a bisection decided by the growth rate leaves the probe on neither side.";

/// A growth rate cell: sigma over the window of `analysis`, and over its halves, e.g.
/// `+0.079 (-0.110, +0.240)`; `-` without a rate.
pub fn growth_rate_cell(analysis: &Analysis) -> String {
    rate_cell(
        analysis.growth_rate_per_s,
        analysis.growth_rate_halves_per_s,
    )
}

/// A growth rate `sigma` with the rates over its window's `halves`, e.g. `+0.079 (-0.110,
/// +0.240)`; `-` without a rate.
fn rate_cell(sigma: Option<f64>, halves: Option<[Option<f64>; 2]>) -> String {
    match (sigma, halves) {
        (Some(_), Some([first, second])) => format!(
            "{} ({}, {})",
            fmt_opt(sigma, 3),
            fmt_opt(first, 3),
            fmt_opt(second, 3)
        ),
        _ => fmt_opt(sigma, 3),
    }
}

/// The values (see [`cases`]) of the cases whose outcome is `outcome`.
pub fn values_of(cases: &[Case], outcome: Outcome) -> Vec<f64> {
    cases
        .iter()
        .filter(|c| c.outcome() == outcome)
        .map(|c| c.value)
        .collect()
}

/// How many of a section's cases have run to their end, for its finding: "1 of 5 cases run
/// to their end, the others listed below with why: ...", or "5 of 5 cases run to their end".
pub fn cases_run(cases: &[Case], missing: &[String]) -> String {
    format!(
        "{} of {} cases run to their end{}",
        cases.len(),
        cases.len() + missing.len(),
        if missing.is_empty() {
            ""
        } else {
            ", the others listed below with why: the command that runs them, or where the guard stopped their run"
        }
    )
}

/// The outcomes that occur among `cases`, each with the values of its cases (`at` places the
/// list, e.g. "c = 2.5e-12, 3e-12 dyne"): "twirling at c = 2.5e-12 dyne, undecided at c = 3e-12
/// dyne"; "no outcome yet" without cases.
pub fn outcomes_found(cases: &[Case], at: impl Fn(&str) -> String) -> String {
    let found: Vec<String> = [
        (Outcome::Twirling, "twirling"),
        (Outcome::Overwhirling, "overwhirling"),
        (
            Outcome::Whirling,
            "steady whirling (never seen in the paper)",
        ),
        (Outcome::Undecided, "undecided"),
    ]
    .iter()
    .map(|&(outcome, name)| (name, values_of(cases, outcome)))
    .filter(|(_, values)| !values.is_empty())
    .map(|(name, values)| format!("{name} at {}", at(&list_e(&values))))
    .collect();
    if found.is_empty() {
        "no outcome yet".into()
    } else {
        found.join(", ")
    }
}

/// One analysed run: its motor force, the value that orders it, its analysis and trajectory.
pub struct Case {
    /// Motor force c (dyne per outer motor point).
    pub force: f64,
    /// The value the cases are ordered by (see [`cases`]).
    pub value: f64,
    /// The run's scene.
    pub scene: Scene,
    /// The analysis (as an analyze stage or a bisect probe stores it).
    pub analysis: Analysis,
    /// The run's trajectory key.
    pub key: Key,
    /// The run's time series.
    pub series: TimeSeries,
    /// The last step of its run (its target, or where it ended at overwhirling, or was
    /// decided).
    pub end_step: u64,
    /// Why its run stopped there ([`crate::workflow::study::RunEnd::why`]).
    pub why_stopped: String,
}

impl Case {
    /// The outcome.
    pub fn outcome(&self) -> Outcome {
        self.analysis.outcome
    }

    /// The cells of [`OUTCOME_COLUMNS`] for this case.
    pub fn outcome_cells(&self) -> Vec<String> {
        let a = &self.analysis;
        vec![
            a.outcome.name().to_string(),
            growth_rate_cell(a),
            fmt_opt(a.motor_frequency_hz, 4),
            fmt_num(a.max_bend_angle_deg, 1),
            fmt_num(a.final_bend_angle_deg, 1),
            fmt_opt(a.overwhirl_time_s, 3),
            fmt_num(a.run_end_s, 3),
            self.why_stopped.clone(),
        ]
    }

    /// The fitted frequency window and frequency, for Fig. 9.
    pub fn fit(&self) -> Option<([f64; 2], f64)> {
        Some((
            self.analysis.frequency_window_s?,
            self.analysis.motor_frequency_hz?,
        ))
    }
}

/// The cases of the analyze stage `stage` (each from its run), ordered by `value_of` the run
/// node (e.g. its motor force, or the bend of the perturb stage it starts from); and the nodes
/// that are not done, as messages.
pub fn cases(
    view: &StudyView,
    stage: &str,
    value_of: impl Fn(&crate::workflow::study::Study, usize) -> f64,
) -> Result<(Vec<Case>, Vec<String>), Error> {
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for i in view.nodes(stage) {
        let node = &view.study.nodes[i];
        let Task::Analyze {
            from,
            run: RunTask { end, .. },
            ..
        } = node.task
        else {
            continue;
        };
        let p = from.node;
        let (Some(cp), Some(key), Some(series), Some(end_step)) = (
            view.result(i)?,
            view.done_key(p),
            view.series(p)?,
            view.run_end(p),
        ) else {
            missing.push(view.missing(i));
            continue;
        };
        let scene = view.study.nodes[p].scene.clone();
        let RunAnalysis {
            analysis, ending, ..
        } = RunAnalysis::from_attrs(&cp.attrs)?;
        let why_stopped = end.why(end_step, ending, scene.dt_s);
        out.push(Case {
            force: scene.motor_force_dyne,
            value: value_of(view.study, p),
            scene,
            analysis,
            key,
            series,
            end_step,
            why_stopped,
        });
    }
    out.sort_by(|a, b| a.value.total_cmp(&b.value));
    Ok((out, missing))
}

/// The values as `2.5e-12, 1.5e-11` (the callers list only outcomes that occur).
fn list_e(values: &[f64]) -> String {
    values
        .iter()
        .map(|&v| value_text(v))
        .collect::<Vec<_>>()
        .join(", ")
}

/// `v` with `digits` decimals, or `-`.
pub fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{v:.digits$}"))
}

/// `v` with `digits` decimals, or `-` where it is not finite (a value stored as null).
pub fn fmt_num(v: f64, digits: usize) -> String {
    fmt_opt(v.is_finite().then_some(v), digits)
}

/// The section.
pub fn section(view: &StudyView, report: &mut Report) -> Result<(), Error> {
    report.heading(
        3,
        "Table 2: twirling and overwhirling against the motor force",
    );
    let (cases, missing) = cases(view, "outcome", |s, p| s.nodes[p].scene.motor_force_dyne)?;
    for m in &missing {
        report.paragraph(m);
    }
    let scene = view
        .nodes("outcome")
        .first()
        .and_then(|&i| view.study.nodes[i].input())
        .map(|from| view.study.nodes[from.node].scene.clone())
        .unwrap_or_default();
    let theory = theory_of(view, &scene)?;
    let mc = theory.map(|t| t.critical_torque());
    report.paragraph(&format!(
        "Study `{}`: grid {}^3, box {} nm, dt {:e} s, {}, {} subunits per layer, spring law {}. Outcome criterion: {}. Motor frequency: the slope of the unwrapped motor angle over the fitted window (Fig. 9), divided by 2 pi.",
        view.study.name,
        scene.grid,
        scene.box_nm,
        scene.dt_s,
        if scene.inertia { "the paper's scheme (inertia and advection)" } else { "steady Stokes each step (the paper's regime, Re ~ 5e-9)" },
        scene.lattice.subunits_per_layer,
        serde_json::to_string(&scene.spring).unwrap_or_default(),
        OUTCOME_CRITERION
    ));
    let rows: Vec<Vec<String>> = cases
        .iter()
        .map(|c| {
            let torque = theory.map(|t| t.torque(c.force));
            vec![
                format!("{:.4e}", c.force),
                fmt_opt(torque.map(|m| m * 1e16), 3),
                fmt_opt(torque.zip(mc).map(|(m, mc)| m / mc), 3),
                fmt_opt(c.analysis.motor_frequency_hz, 4),
                c.fit()
                    .map_or("-".into(), |(w, _)| format!("[{:.3}, {:.3}]", w[0], w[1])),
                c.outcome().name().to_string(),
                growth_rate_cell(&c.analysis),
                fmt_opt(c.analysis.overwhirl_time_s, 3),
                fmt_num(c.analysis.max_bend_angle_deg, 1),
                fmt_num(c.analysis.run_end_s, 3),
                c.why_stopped.clone(),
            ]
        })
        .collect();
    report.table(
        &[
            "c (dyne)",
            "torque M (1e-16 dyne cm)",
            "M / M_c",
            "motor frequency (Hz)",
            "window (s)",
            "outcome",
            GROWTH_RATE_COLUMN,
            "tip below motor at (s)",
            "largest bend (deg)",
            "run (s)",
            "why it stopped",
        ],
        &rows,
    );
    report.paragraph(GROWTH_RATE_NOTE);
    let paper_rows: Vec<Vec<String>> = paper::TABLE2
        .iter()
        .map(|r| {
            vec![
                format!("{:.4}", r.frequency_hz),
                if r.overwhirling {
                    "overwhirling"
                } else {
                    "twirling"
                }
                .into(),
            ]
        })
        .collect();
    // The cases are ordered by their motor force.
    let of = |outcome| values_of(&cases, outcome);
    let (tw, ow, wh) = (
        of(Outcome::Twirling),
        of(Outcome::Overwhirling),
        of(Outcome::Whirling),
    );
    let ordered = !tw.is_empty()
        && !ow.is_empty()
        && tw.iter().copied().fold(f64::MIN, f64::max)
            < ow.iter().chain(&wh).copied().fold(f64::MAX, f64::min);
    report.finding(&format!(
        "Table 2, study `{}` ({}): {}; twirling below and overwhirling above a critical force {}.",
        view.study.name,
        cases_run(&cases, &missing),
        outcomes_found(&cases, |values| format!("c = {values} dyne")),
        if ordered {
            "is reproduced"
        } else {
            "is not shown by these runs"
        }
    ));
    report.paragraph("The paper's Table 2 (its motor force is not stated; its frequencies are outputs, as ours are):");
    report.table(
        &["paper: motor frequency (Hz)", "paper: motion"],
        &paper_rows,
    );
    if let Some(onset) = onset_finding(&rates_of(view, &cases)?, theory) {
        report.finding(&format!("Onset, study `{}`: {onset}", view.study.name));
    }
    critical(view, report, theory, &cases)?;
    case_figures(
        view,
        report,
        &cases,
        (
            "table2",
            "Fig. 9: motor angle against time, with the fitted windows",
        ),
        |c| match theory {
            Some(t) => format!(
                "c = {} dyne ({:.2} M_c)",
                value_text(c.force),
                t.torque(c.force) / t.critical_torque()
            ),
            None => format!("c = {} dyne", value_text(c.force)),
        },
    )?;
    Ok(())
}

/// The figures of a set of cases, each named `name(case)` (its physics, e.g. "c = 2.5e-12 dyne
/// (0.51 M_c)") and labelled with its outcome and frequency, in the colour of its outcome
/// ([`case_colours`]): their motor angles (Fig. 9) in `<prefix>_motor_angle.png` with
/// `caption`, their bend angles, and for each outcome that occurs (the first twirling case, the
/// last case of any other outcome) side and top views of the filament (Figs. 10-11), and those
/// runs side by side in a movie (`<prefix>_movie.gif`).
pub fn case_figures(
    view: &StudyView,
    report: &mut Report,
    cases: &[Case],
    (prefix, caption): (&str, &str),
    name: impl Fn(&Case) -> String,
) -> Result<(), Error> {
    let labels: Vec<String> = cases
        .iter()
        .map(|c| run_label(&name(c), Some(&c.analysis)))
        .collect();
    let outcomes: Vec<Outcome> = cases.iter().map(Case::outcome).collect();
    let colours = case_colours(&outcomes);
    let curves: Vec<CaseCurve> = cases
        .iter()
        .zip(&labels)
        .zip(&colours)
        .map(|((c, label), &colour)| CaseCurve {
            label,
            colour,
            series: &c.series,
            fit: c.fit(),
        })
        .collect();
    if !curves.is_empty() {
        motor_angle_figure(
            report,
            &format!("{prefix}_motor_angle.png"),
            caption,
            &curves,
        )?;
    }
    bend_angle_figure(
        report,
        &format!("{prefix}_bend_angle.png"),
        "bend angle against time (with the tip height, what the outcome criterion reads)",
        &curves,
    )?;
    let mut distinct: Vec<Outcome> = Vec::new();
    for &o in &outcomes {
        if !distinct.contains(&o) {
            distinct.push(o);
        }
    }
    let mut picked = Vec::new();
    for outcome in distinct {
        // The first twirling case; the last of any other outcome (the furthest from twirling).
        let same = |o: &Outcome| *o == outcome;
        let pick = if outcome == Outcome::Twirling {
            outcomes.iter().position(same)
        } else {
            outcomes.iter().rposition(same)
        };
        let Some(k) = pick else { continue };
        let c = &cases[k];
        let run = RunRef {
            label: labels[k].clone(),
            key: c.key.clone(),
            scene: c.scene.clone(),
            family: Family::of(outcome),
        };
        let prefix = format!("{prefix}_{}", outcome.name());
        filament_views(report, view.store, &run, &prefix, 6)?;
        picked.push((run, c.end_step));
    }
    if !picked.is_empty() {
        let path = report.figure(
            &format!("{prefix}_movie.gif"),
            &format!(
                "The runs above as a movie, side by side in time (side and top views, {MOVIE_FRAMES} frames at most)"
            ),
        );
        movie(view.store, &picked, &path, MOVIE_FRAMES)?;
    }
    Ok(())
}

/// The frames of a report's movie at most (evenly spread over the runs' checkpoints).
pub const MOVIE_FRAMES: usize = 60;

/// The status and the probes of a bisect stage's result `r`, the parameter labelled `name`.
pub fn probes_table(report: &mut Report, r: &BisectionResult, name: &str) {
    let probes: Vec<Vec<String>> = r
        .probes
        .iter()
        .map(|p| {
            let a = &p.analysis.analysis;
            vec![
                format!("{:.4e}", p.value),
                fmt_num(a.initial_bend_angle_deg, 1),
                fmt_opt(a.motor_frequency_hz, 4),
                p.outcome.name().to_string(),
                growth_rate_cell(a),
                rate_cell(
                    a.late_growth_rate_per_s,
                    Some(a.late_growth_rate_halves_per_s),
                ),
                fmt_num(a.max_bend_angle_deg, 1),
                fmt_num(a.run_end_s, 3),
                p.why_stopped(),
            ]
        })
        .collect();
    report.paragraph(&format!(
        "Bisection on `{}`, {}: {}.",
        r.parameter.name(),
        if r.decide == BisectDecide::GrowthRate {
            "each probe's side decided by the sign of its growth rate, where both halves of the window share it"
        } else {
            "each probe's side decided by its outcome, or, for a probe still undecided at its longest duration, by the sign of its bend's growth rate over the run's last half where both halves of that share it (growing: the overwhirling side)"
        },
        r.status
    ));
    let header = format!("probe {name}");
    report.table(
        &[
            &header,
            "initial bend (deg)",
            "motor frequency (Hz)",
            "outcome",
            GROWTH_RATE_COLUMN,
            "growth rate over the run's last half (1/s) (over its halves)",
            "largest bend (deg)",
            "run (s)",
            "why it stopped",
        ],
        &probes,
    );
}

/// One case's motor force c (dyne), growth rate sigma (1/s), motor frequency (Hz), and
/// whether its window fixes sigma's sign ([`crate::physics::analysis::growth_sign`]).
type Rate = (f64, f64, Option<f64>, bool);

/// The [`Rate`] of the run at motor force `force` from its `analysis`; `None` without a
/// growth rate.
fn rate(force: f64, analysis: &Analysis) -> Option<Rate> {
    Some((
        force,
        analysis.growth_rate_per_s?,
        analysis.motor_frequency_hz,
        analysis.grows().is_some(),
    ))
}

/// Where the growth rate vanishes, from the two runs nearest the onset: the first pair
/// adjacent in force whose rates change sign (one relaxes, the next grows), else the two runs
/// of smallest |sigma|. Returns the zero c* of the line sigma(c) through them, the motor
/// frequency at c* in proportion to the force from the pair's lower-force run (`None`
/// without its frequency: the frequency of a twirl is proportional to the torque, Stokes flow,
/// and the higher-force run's window may fall in its start-up, while the twist loads), and
/// whether c* lies between them (interpolated) or outside (extrapolated). Local, because
/// sigma is linear in c near onset only (far from it the decay of a twirl levels off at the
/// grid's small whirl, and strong forces bend the filament within the window). `None` with
/// fewer than two rates, or a pair (at two forces) whose rate does not rise with the force.
fn growth_onset(rates: &[Rate]) -> Option<(f64, Option<f64>, bool)> {
    let mut by_force = rates.to_vec();
    by_force.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (a, b) = match by_force.windows(2).find(|w| w[0].1 < 0.0 && w[1].1 >= 0.0) {
        Some(w) => (w[0], w[1]),
        None => {
            let mut by_rate = by_force;
            by_rate.sort_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
            let (&a, &b) = (by_rate.first()?, by_rate.get(1)?);
            if a.0 < b.0 {
                (a, b)
            } else {
                (b, a)
            }
        }
    };
    let slope = (b.1 - a.1) / (b.0 - a.0);
    if !slope.is_finite() || slope <= 0.0 {
        return None;
    }
    let onset = a.0 - a.1 / slope;
    let frequency = a.2.map(|fa| fa * onset / a.0);
    Some((onset, frequency, a.1 < 0.0 && b.1 >= 0.0))
}

/// The growth rates of the cases and of the probes of the bisections (`critical`, `onset`)
/// in the store, each motor force once (a bisection's ends are the sweep's own runs).
fn rates_of(view: &StudyView, cases: &[Case]) -> Result<Vec<Rate>, Error> {
    let mut rates: Vec<Rate> = cases
        .iter()
        .filter_map(|c| rate(c.force, &c.analysis))
        .collect();
    for stage in ["critical", "onset"] {
        for &i in &view.nodes(stage) {
            let Some(r) = view.bisection(i)? else {
                continue;
            };
            for p in &r.probes {
                let Some(probe) = rate(p.value, &p.analysis.analysis) else {
                    continue;
                };
                if !rates.iter().any(|r| r.0 == probe.0) {
                    rates.push(probe);
                }
            }
        }
    }
    Ok(rates)
}

/// The finding of [`growth_onset`] over the runs' `rates` ([`rates_of`]): an estimate that
/// needs no run to reach its outcome, so it speaks where runs near onset are undecided (it
/// names the runs whose window does not fix the sign of their rate); `None` with fewer than
/// two growth rates.
fn onset_finding(rates: &[Rate], theory: Option<Theory>) -> Option<String> {
    if rates.len() < 2 {
        return None;
    }
    let Some((onset, frequency, between)) = growth_onset(rates) else {
        return Some(format!(
            "the growth rates of the {} runs do not rise with the motor force, so they give no onset.",
            rates.len()
        ));
    };
    Some(format!(
        "the growth rate of the bend vanishes at c = {onset:.4e} dyne{}, a motor frequency of {} Hz, on the line through the growth rates of the two runs nearest it, of the {} runs of the sweep and the bisections ({}; an estimate from the rates, not a bracket); the paper's critical frequency: [{}, {}] Hz.",
        theory.map_or(String::new(), |t| format!(
            " (M / M_c = {:.3})",
            t.torque(onset) / t.critical_torque()
        )),
        fmt_opt(frequency, 3),
        rates.len(),
        if between {
            "interpolated between a run that relaxes and one that grows"
        } else if rates.iter().all(|r| r.1 >= 0.0) {
            "extrapolated: every run's bend grows"
        } else if rates.iter().all(|r| r.1 < 0.0) {
            "extrapolated: every run's bend relaxes"
        } else {
            "extrapolated from the two slowest runs: no run that relaxes lies next below one that grows"
        },
        paper::CRITICAL_BRACKET_HZ[0],
        paper::CRITICAL_BRACKET_HZ[1]
    ) + &unfixed_signs(rates))
}

/// The sentence naming the `rates` whose window does not fix their sign (their halves
/// disagree with sigma: [`crate::physics::analysis::growth_sign`]), empty when there are none.
fn unfixed_signs(rates: &[Rate]) -> String {
    let mut forces: Vec<f64> = rates.iter().filter(|r| !r.3).map(|r| r.0).collect();
    if forces.is_empty() {
        return String::new();
    }
    forces.sort_by(f64::total_cmp);
    let list: Vec<String> = forces.iter().map(|c| format!("{c:.4e}")).collect();
    format!(
        " The window does not fix the sign of the rate at c = {} dyne (its halves disagree with it).",
        list.join(", ")
    )
}

/// The critical frequency: the bisection's bracket (when it has run) against the paper's, the
/// bracket of the onset from the initial bend by the optional `onset` bisection (decided by the growth
/// rate's sign), and the theory (6.1) with the filament's radius and with the hydrodynamic
/// radius the twirling cases measure (when one has run).
fn critical(
    view: &StudyView,
    report: &mut Report,
    theory: Option<Theory>,
    cases: &[Case],
) -> Result<(), Error> {
    report.heading(4, "The critical frequency");
    if view.nodes("critical").is_empty() {
        report.paragraph("The study has no `critical` bisection.");
    }
    let mut lines = Vec::new();
    for stage in ["critical", "onset"] {
        let Some(&i) = view.nodes(stage).first() else {
            continue;
        };
        if view.done_key(i).is_none() {
            report.paragraph(&view.missing(i));
        }
        if let Some(r) = view.bisection(i)? {
            lines.extend(bracket_lines(view, report, theory, &r));
        }
    }
    if let Some(t) = theory {
        let a = t.radius_cm;
        lines.push(format!(
            "- theory (6.1) with a = {:.1} nm: omega_c = {:.2} /s ({:.3} Hz) with the free length {:.1} nm, {:.2} /s ({:.3} Hz) with the whole length {:.1} nm (the paper's (6.3): {} /s = {:.4} Hz, which it evaluates with L = 231.4 nm)",
            a * 1e7,
            t.omega_c(a, t.free_length_cm),
            t.omega_c(a, t.free_length_cm) / std::f64::consts::TAU,
            t.free_length_cm * 1e7,
            t.omega_c(a, t.total_length_cm),
            t.omega_c(a, t.total_length_cm) / std::f64::consts::TAU,
            t.total_length_cm * 1e7,
            paper::THEORY_OMEGA_C_PER_S,
            paper::THEORY_OMEGA_C_PER_S / std::f64::consts::TAU,
        ));
        // The drag of steady twirling, measured: torque / omega of the twirling cases.
        let drags: Vec<(f64, f64)> = cases
            .iter()
            .filter(|c| c.outcome() == Outcome::Twirling)
            .filter_map(|c| {
                let w = c.analysis.motor_frequency_hz? * std::f64::consts::TAU;
                let m = t.torque(c.force);
                Some((m / w, t.hydrodynamic_radius(m, w)))
            })
            .collect();
        if !drags.is_empty() {
            let n = drags.len() as f64;
            let drag = drags.iter().map(|d| d.0).sum::<f64>() / n;
            let a_eff = drags.iter().map(|d| d.1).sum::<f64>() / n;
            let f_pred = t.critical_torque() / drag / std::f64::consts::TAU;
            lines.push(format!(
                "- measured rotational drag of the twirling runs: M / omega = {drag:.3e} dyne cm s, i.e. a hydrodynamic radius a_eff = {:.1} nm for a rigid cylinder of the whole length (outer radius {:.1} nm); (6.1) with a_eff: omega_c = {:.2} /s ({:.3} Hz) with the free length; the theory's critical torque M_c at this drag: {f_pred:.3} Hz",
                a_eff * 1e7,
                a * 1e7,
                t.omega_c(a_eff, t.free_length_cm),
                t.omega_c(a_eff, t.free_length_cm) / std::f64::consts::TAU,
            ));
        }
    }
    if !lines.is_empty() {
        report.paragraph(&lines.join("\n"));
    }
    Ok(())
}

/// The bisection `r`: its probes as a table, its bracket as a finding beside the paper's, and
/// the lines that put the bracket in force, torque, twist and frequency.
fn bracket_lines(
    view: &StudyView,
    report: &mut Report,
    theory: Option<Theory>,
    r: &BisectionResult,
) -> Vec<String> {
    probes_table(report, r, "c (dyne)");
    let c_bracket = r.bracket;
    let f_bracket = r.frequency_bracket_hz;
    let status = &r.status;
    let by_rate = r.decide == BisectDecide::GrowthRate;
    report.finding(&format!(
        "{}, study `{}`: {}; the paper's critical frequency: [{}, {}] Hz.",
        if by_rate {
            "Onset bracket (the sign of the bend's growth rate)"
        } else {
            "Critical frequency"
        },
        view.study.name,
        match f_bracket {
            Some([lo, hi]) => format!(
                "ours in [{}, {}] Hz (motor force in [{}, {}] dyne; {status})",
                fmt_opt(lo, 4),
                fmt_opt(hi, 4),
                value_text(c_bracket.map_or(f64::NAN, |b| b[0])),
                value_text(c_bracket.map_or(f64::NAN, |b| b[1]))
            ),
            None => format!("not bracketed by these runs ({status})"),
        },
        paper::CRITICAL_BRACKET_HZ[0],
        paper::CRITICAL_BRACKET_HZ[1]
    ));
    let mut lines = Vec::new();
    if let Some([lo, hi]) = c_bracket {
        lines.push(if by_rate {
            format!("- the growth rate of the bend changes sign for a motor force in [{lo:.4e}, {hi:.4e}] dyne per outer motor point")
        } else {
            format!("- our critical motor force lies in [{lo:.4e}, {hi:.4e}] dyne per outer motor point")
        });
        if let Some(t) = theory {
            let mc = t.critical_torque();
            lines.push(format!(
                "- {} base torque: ours in [{:.3e}, {:.3e}] dyne cm, i.e. [{:.3}, {:.3}] M_c, against the theory's M_c = 8.865 A / L = {mc:.3e} dyne cm (L = free length {:.1} nm); the base-to-tip twist at onset for the linear torque profile, M L / (2 C), is then [{:.2}, {:.2}] rad against 4.43 A / C = {:.2} rad",
                if by_rate { "onset" } else { "critical" },
                t.torque(lo), t.torque(hi), t.torque(lo) / mc, t.torque(hi) / mc,
                t.free_length_cm * 1e7,
                t.torque(lo) * t.free_length_cm / (2.0 * t.twist_modulus),
                t.torque(hi) * t.free_length_cm / (2.0 * t.twist_modulus),
                t.critical_twist()
            ));
        }
    }
    if let Some([lo, hi]) = f_bracket {
        lines.push(format!(
            "- our {} motor frequency lies in [{}, {}] Hz (the frequencies of the bracket's {} probes); paper: [{}, {}] Hz",
            if by_rate { "onset" } else { "critical" },
            fmt_opt(lo, 4),
            fmt_opt(hi, 4),
            if by_rate {
                "relaxing and growing"
            } else {
                "twirling and overwhirling"
            },
            paper::CRITICAL_BRACKET_HZ[0],
            paper::CRITICAL_BRACKET_HZ[1]
        ));
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_onset_is_the_zero_of_the_growth_rate_between_the_cases_nearest_it() {
        // Far from onset the rates level off; the sign change is between 1.9 and 2.1e-12.
        let rates = [
            (1.2e-12, -0.5, Some(1.7), true),
            (2.1e-12, 0.1, Some(2.9), true),
            (1.9e-12, -0.3, Some(2.6), true),
            (2.5e-12, 0.4, None, true),
        ];
        let (onset, f, between) = growth_onset(&rates).unwrap();
        assert!((onset / 2.05e-12 - 1.0).abs() < 1e-12, "{onset}");
        assert!((f.unwrap() - 2.6 * 2.05 / 1.9).abs() < 1e-12, "{f:?}");
        assert!(between);
        // Every case grows: the line through the two slowest, extrapolated below them.
        let (onset, f, between) = growth_onset(&[
            (3e-12, 0.9, None, true),
            (2.5e-12, 0.4, Some(3.4), true),
            (2e-12, 0.2, Some(2.8), true),
        ])
        .unwrap();
        assert!((onset / 1.5e-12 - 1.0).abs() < 1e-12, "{onset}");
        assert!(
            (f.unwrap() - 2.8 * 1.5 / 2.0).abs() < 1e-12 && !between,
            "{f:?}"
        );
        // One rate, or rates that fall with the force: no onset.
        assert_eq!(growth_onset(&rates[..1]), None);
        assert_eq!(
            growth_onset(&[(1e-12, 0.4, None, true), (2e-12, 0.2, None, true)]),
            None
        );
        assert_eq!(
            growth_onset(&[(1e-12, 0.4, None, true), (1e-12, -0.4, None, true)]),
            None
        );
        // The finding names the rates whose window does not fix their sign.
        let mut noisy = rates;
        noisy[1].3 = false;
        let finding = onset_finding(&noisy, None).unwrap();
        assert!(
            finding.ends_with(" The window does not fix the sign of the rate at c = 2.1000e-12 dyne (its halves disagree with it)."),
            "{finding}"
        );
        assert!(!onset_finding(&rates, None)
            .unwrap()
            .contains("does not fix"));
    }
}
