//! A stage's task from its spec, validated: the run end and checkpoint cadence of a run or a
//! bisection's probes, an analysis window, a perturbation's bend and a bisection's bracket.
//! Every error names the key's line and column and says what would be valid.

use super::file::{BisectDecide, BisectParameter, StageKind, StageSpec};
use super::{
    Bisection, Decides, Input, Node, RunEnd, RunTask, Source, StudyError, Task, UntilDecided,
};
use crate::physics::scene::Scene;

/// A run's (or a bisect probe's) end and checkpoint cadence from `duration_s`,
/// `checkpoint_every_s`, `end_at_overwhirling`, `until_decided` and `longest_duration_s`.
fn run_end(src: &Source, spec: &StageSpec, scene: &Scene) -> Result<(RunEnd, u64), StudyError> {
    let id = spec.id.get_ref();
    let at = |name: &str| src.key_in_block(spec.id.span().start, name);
    let to_steps = |name: &str, d: f64| -> Result<u64, StudyError> {
        if !(d.is_finite() && d >= scene.dt_s) {
            return Err(src.error(
                at(name),
                format!(
                    "stage `{id}`: `{name}` = {d} must be at least one step, dt_s = {}",
                    scene.dt_s
                ),
            ));
        }
        let steps = (d / scene.dt_s).round();
        if steps > crate::store::MAX_STEP as f64 {
            return Err(src.error(
                at(name),
                format!(
                    "stage `{id}`: `{name}` = {d:e} s is {steps:e} steps of dt_s = {:e} s, more \
                     than the {} steps a run may have (the store names checkpoints by 12-digit \
                     steps); shorten it or use a larger dt_s",
                    scene.dt_s,
                    crate::store::MAX_STEP
                ),
            ));
        }
        Ok(steps as u64)
    };
    let d = spec.duration_s.expect("checked");
    let steps = to_steps("duration_s", d)?;
    let every_s = spec.checkpoint_every_s.unwrap_or(d / 10.0);
    if !(every_s.is_finite() && every_s > 0.0) {
        return Err(src.error(
            at("checkpoint_every_s"),
            format!("stage `{id}`: `checkpoint_every_s` = {every_s} must be a finite number > 0"),
        ));
    }
    let every = ((every_s / scene.dt_s).round() as u64).max(1);
    let until_decided = match (spec.until_decided, spec.longest_duration_s) {
        (None | Some(false), None) => None,
        (None | Some(false), Some(_)) => {
            return Err(src.error(
                at("longest_duration_s"),
                format!("stage `{id}`: `longest_duration_s` is the longest run of `until_decided = true`; add `until_decided = true` or remove it"),
            ))
        }
        (Some(true), None) => {
            return Err(src.error(
                at("until_decided"),
                format!("stage `{id}`: `until_decided = true` needs `longest_duration_s`, the longest the run may go on past `duration_s` = {d} s while its outcome is undecided (for example {})", 4.0 * d),
            ))
        }
        (Some(true), Some(longest)) => {
            let longest_steps = to_steps("longest_duration_s", longest)?;
            if longest_steps <= steps {
                return Err(src.error(
                    at("longest_duration_s"),
                    format!("stage `{id}`: `longest_duration_s` = {longest} s must exceed `duration_s` = {d} s, where the run starts deciding"),
                ));
            }
            if spec.end_at_overwhirling == Some(false) {
                return Err(src.error(
                    at("end_at_overwhirling"),
                    format!("stage `{id}`: `until_decided = true` ends a run at its overwhirl (a decided outcome); remove `end_at_overwhirling = false`"),
                ));
            }
            let sample = scene.sample_every();
            if every % sample != 0 {
                return Err(src.error(
                    at("checkpoint_every_s"),
                    format!("stage `{id}`: `until_decided` decides at each checkpoint, which must be a sample: `checkpoint_every_s` = {every_s} s is {every} steps, not a multiple of the {sample} steps between samples; use a multiple of {} s", sample as f64 * scene.dt_s),
                ));
            }
            Some(UntilDecided {
                longest_steps,
                every,
                decides: Decides::Outcome,
            })
        }
    };
    let end = RunEnd {
        steps,
        end_at_overwhirling: spec.end_at_overwhirling.unwrap_or(false),
        until_decided,
    };
    Ok((end, every))
}

/// An analysis window `window_s`, checked.
fn window(src: &Source, spec: &StageSpec) -> Result<[f64; 2], StudyError> {
    let w = spec.window_s.expect("checked");
    if !(w[0].is_finite() && w[1].is_finite() && 0.0 <= w[0] && w[0] < w[1]) {
        return Err(src.error(
            src.key_in_block(spec.id.span().start, "window_s"),
            format!(
                "stage `{}`: `window_s` = {w:?} must be [start, end] with 0 <= start < end (s)",
                spec.id.get_ref()
            ),
        ));
    }
    Ok(w)
}

/// The node's task from `input` (the input and its node; present for every kind but a
/// lattice), with its parameters checked.
pub(super) fn task(
    src: &Source,
    spec: &StageSpec,
    scene: &Scene,
    input: Option<(Input, &Node)>,
) -> Result<Task, StudyError> {
    let id = spec.id.get_ref();
    let at = |name: &str| src.key_in_block(spec.id.span().start, name);
    let (from, read) = match (spec.kind, input) {
        (StageKind::Lattice, _) => return Ok(Task::Lattice),
        (_, Some(input)) => input,
        (kind, None) => {
            return Err(src.error(
                spec.id.span().start,
                format!(
                    "stage `{id}`: a {} stage reads another stage: add `from`",
                    kind.name()
                ),
            ))
        }
    };
    Ok(match spec.kind {
        StageKind::Lattice => Task::Lattice,
        StageKind::Moduli => Task::Moduli {
            from,
            params: spec.moduli.clone().unwrap_or_default(),
        },
        StageKind::Run => {
            let (end, checkpoint_every) = run_end(src, spec, scene)?;
            Task::Run(RunTask {
                from,
                end,
                checkpoint_every,
            })
        }
        StageKind::Perturb => {
            let b = spec.bend_per_nm.expect("checked");
            if !b.is_finite() {
                return Err(src.error(
                    at("bend_per_nm"),
                    format!("stage `{id}`: `bend_per_nm` = {b} must be a finite number"),
                ));
            }
            // The bend of the straight lattice stands for the bend of the input state.
            if let Err(e) = scene.check_bend_does_not_fold("bend_per_nm", b) {
                return Err(src.error(at("bend_per_nm"), format!("stage `{id}`: {e}")));
            }
            Task::Perturb {
                from,
                bend_per_nm: b,
            }
        }
        StageKind::Analyze => {
            let Task::Run(run) = read.task else {
                return Err(src.error(
                    at("from"),
                    format!(
                        "stage `{id}`: an analyze stage reads a run stage, and `{}` is a {} stage",
                        read.stage,
                        read.kind().name()
                    ),
                ));
            };
            Task::Analyze {
                from,
                window_s: window(src, spec)?,
                run,
            }
        }
        StageKind::Bisect => {
            let (mut end, checkpoint_every) = run_end(src, spec, scene)?;
            let window_s = window(src, spec)?;
            let decide = spec.decide.unwrap_or_default();
            if let (BisectDecide::GrowthRate, Some(until)) = (decide, &mut end.until_decided) {
                // The probe runs on until its window fixes the sign, the window's end following
                // it from `duration_s`, its first decision point.
                let d = spec.duration_s.expect("checked");
                if window_s[1] != d {
                    return Err(src.error(at("window_s"), format!("stage `{id}`: with `until_decided = true` a growth-rate probe's window ends where the probe is decided, from `duration_s` = {d} s on; make `window_s`'s end {d} (it is {})", window_s[1])));
                }
                until.decides = Decides::GrowthSign {
                    window_start_s: window_s[0],
                };
            }
            let parameter = spec.parameter.expect("checked");
            let [lo, hi] = spec.bracket.expect("checked");
            let name = parameter.name();
            if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
                return Err(src.error(at("bracket"), format!("stage `{id}`: `bracket` = [{lo}, {hi}] must be [low, high] with 0 <= low < high ({name})")));
            }
            if parameter == BisectParameter::Bend {
                if let Err(e) = scene.check_bend_does_not_fold("bracket", hi) {
                    return Err(src.error(at("bracket"), format!("stage `{id}`: {e}")));
                }
            }
            let iterations = spec.iterations.expect("checked");
            if iterations > 30 {
                return Err(src.error(at("iterations"), format!("stage `{id}`: `iterations` = {iterations}: at most 30 (each halves the bracket; 30 is a billionth of it)")));
            }
            Task::Bisect {
                from,
                bisection: Bisection {
                    parameter,
                    bracket: [lo, hi],
                    iterations,
                    decide,
                    end,
                    checkpoint_every,
                    window_s,
                },
            }
        }
    })
}
