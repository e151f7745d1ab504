//! The plan: each node's key and state in the store without computing anything, why it would
//! run (or not), the stability estimates of run stages, and the keys `whirl gc` keeps.

use std::collections::{HashMap, HashSet};

use serde::Serialize;

use super::bisect::StoredBisection;
use super::ending::run_end;
use super::trajectory::STABILITY_ITERATIONS;
use super::{Output, Runner};
use crate::physics::model::{Model, State};
use crate::physics::scene::Scene;
use crate::physics::stability::{self, StabilityEstimate};
use crate::physics::units::value_text;
use crate::store::{Key, LockOptions, LockStatus, Lookup, Remedy, Repair};
use crate::workflow::stages::{self, BisectionResult};
use crate::workflow::study::{At, Bisection, Ending, Input, Node, RunTask, Study, Task};
use crate::Error;

/// A node's state in the store, for `whirl plan`.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "lowercase")]
pub enum NodeState {
    /// Its output is in the store.
    Done,
    /// A run with checkpoints up to `step` of `total`.
    Partial {
        /// The last verified checkpoint.
        step: u64,
        /// The target.
        total: u64,
    },
    /// A run the guard stopped at `step` (its last good checkpoint, which records why) before
    /// its target `total`. A run whose scene sets `allow_unstable_dt` keeps this as its outcome;
    /// `whirl run` retries any other run from it (which the guard stops again unless its scene
    /// changes).
    Stopped {
        /// The last good step.
        step: u64,
        /// The target.
        total: u64,
        /// The guard's message.
        reason: String,
    },
    /// Not computed.
    Missing,
    /// Its key is not known until its input is computed.
    Waiting,
}

/// One row of `whirl plan`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanRow {
    /// The node's id.
    pub node: String,
    /// Its kind.
    pub kind: String,
    /// Its key, once its inputs are known.
    pub key: Option<String>,
    /// Its state.
    #[serde(flatten)]
    pub state: NodeState,
    /// A done run's last step: its target, the step where it ended at overwhirling
    /// (`end_at_overwhirling`), or where it was decided (`until_decided`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_step: Option<u64>,
    /// Why a done run ended at `end_step`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ending: Option<Ending>,
    /// Why it would run (or not).
    pub why: String,
    /// For run stages in [`Runner::plan_with_stability`]: the scene's warnings.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// For run stages in [`Runner::plan_with_stability`]: the stability estimate.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub stability: Option<PlanStability>,
    /// For bisect stages: the run keys of the probes the store holds (the last one possibly
    /// partial), which `whirl gc` keeps with the stage.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub probe_keys: Vec<Key>,
    /// For a bisect stage not done whose probes the store holds in part: its result as far as
    /// they go (the bracket so far, status "in progress: ..."), as `whirl run` would write it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bisection: Option<BisectionResult>,
}

/// The stability estimate of one run stage, as `whirl plan` reports it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlanStability {
    /// The estimate (as a run stores it in its step-0 checkpoint).
    #[serde(flatten)]
    pub estimate: stages::StabilityAttrs,
    /// Where it was estimated: `start_state` (the state the run starts from) or
    /// `scene_initial_state` (its input is not computed yet, so at the scene's own straight or
    /// bent lattice).
    pub stability_at: String,
    /// The scene allows a dt beyond the estimate.
    pub allow_unstable_dt: bool,
}

impl PlanStability {
    fn new(est: &StabilityEstimate, at: &str, scene: &Scene) -> PlanStability {
        PlanStability {
            estimate: stages::StabilityAttrs::new(est),
            stability_at: at.to_string(),
            allow_unstable_dt: scene.allow_unstable_dt,
        }
    }
}

/// The warnings of run node `node`'s scene, if wanted.
fn run_warnings(node: &Node, wanted: bool) -> Vec<String> {
    if wanted && matches!(node.task, Task::Run(_)) {
        node.scene.warnings()
    } else {
        Vec::new()
    }
}

/// The remaining time of a partial run, for `whirl plan`: `steps` more (to its last step) at
/// `wall_per_step` seconds each, the wall time per step its checkpoints record so far (it varies
/// with the thread count and the machine's load, so an estimate); an upper bound where the run
/// `may_end_sooner` (at an overwhirl, or once decided).
fn remaining_time(wall_per_step: f64, steps: u64, may_end_sooner: bool) -> String {
    let s = wall_per_step * steps as f64;
    let (value, unit) = if s >= 7200.0 {
        (s / 3600.0, "h")
    } else if s >= 120.0 {
        (s / 60.0, "min")
    } else {
        (s, "s")
    };
    let (bound, sooner) = if may_end_sooner {
        (
            "at most about",
            "; it may end sooner, at an overwhirl or once decided",
        )
    } else {
        ("about", "")
    };
    format!(
        ", {bound} {value:.1} {unit} more at the {:.2} ms of wall time per step it has taken (an estimate{sooner})",
        1e3 * wall_per_step
    )
}

impl Runner<'_> {
    /// Each node's key (where its inputs are done) and state, without computing anything.
    pub fn plan(&mut self, study: &Study) -> Result<Vec<PlanRow>, Error> {
        self.plan_rows(study, false)
    }

    /// [`Runner::plan`] with the stability estimate of every run stage, at the state it starts
    /// from when its input is in the store, else at its scene's own initial state
    /// ([`STABILITY_ITERATIONS`] power iterations, once per distinct scene and start state).
    pub fn plan_with_stability(&mut self, study: &Study) -> Result<Vec<PlanRow>, Error> {
        self.plan_rows(study, true)
    }

    /// The start state of `node` (a run or a bisection) if its input `out` is in the store
    /// (never computing); `None` for a lattice, which starts from nothing.
    pub(super) fn stored_start_state(
        &self,
        study: &Study,
        node: &Node,
        out: &Output,
    ) -> Result<Option<State>, Error> {
        let Some(Input { node: p, at }) = node.input() else {
            return Ok(None);
        };
        let input = &study.nodes[p];
        let cp = match (&input.task, at) {
            (Task::Lattice, _) => return Ok(Some(Model::new(&node.scene)?.initial_state())),
            (Task::Run(run), at) => {
                let step = self.input_step(&run.end, &out.key, at)?;
                self.store.trajectory(&out.key).load(step).ok()
            }
            _ => match self.store.load_result(&out.key)? {
                Lookup::Found(cp) => Some(cp),
                _ => None,
            },
        };
        let Some(cp) = cp else { return Ok(None) };
        let model = Model::new(&input.scene)?;
        Ok(Some(stages::checkpoint_to_state(
            &model,
            &cp,
            &format!("the input of `{}`", node.id),
        )?))
    }

    fn plan_rows(&mut self, study: &Study, with_stability: bool) -> Result<Vec<PlanRow>, Error> {
        let mut cache: HashMap<(String, Option<String>), PlanStability> = HashMap::new();
        let mut estimate = |this: &Self,
                            node: &Node,
                            input: Option<(&Output, &str)>|
         -> Result<Option<PlanStability>, Error> {
            if !with_stability || !matches!(node.task, Task::Run(_)) {
                return Ok(None);
            }
            let start = match input {
                Some((out, digest)) => this
                    .stored_start_state(study, node, out)?
                    .map(|s| (s, digest.to_string())),
                None => None,
            };
            let scene_json = serde_json::to_string(&node.scene).expect("scenes serialise");
            let id = (scene_json, start.as_ref().map(|(_, d)| d.clone()));
            if let Some(p) = cache.get(&id) {
                return Ok(Some(p.clone()));
            }
            let model = Model::new(&node.scene)?;
            let (state, at) = match start {
                Some((s, _)) => (s, "start_state"),
                None => (model.initial_state(), "scene_initial_state"),
            };
            let est = stability::estimate(&model, &state, STABILITY_ITERATIONS)?;
            let p = PlanStability::new(&est, at, &node.scene);
            cache.insert(id, p.clone());
            Ok(Some(p))
        };
        let mut outputs: Vec<Option<Output>> = vec![None; study.nodes.len()];
        let mut rows: Vec<PlanRow> = Vec::with_capacity(study.nodes.len());
        for (i, node) in study.nodes.iter().enumerate() {
            // The input's output and the digest read from it; `Err(p)` while input `p` (or the
            // step read from it) is not in the store.
            let input = match node.input() {
                None => Ok(None),
                Some(Input { node: p, at }) => match &outputs[p] {
                    None => Err(p),
                    Some(out) => {
                        let digest = match (at, &study.nodes[p].task) {
                            (At::Step(s), Task::Run(_)) => self
                                .store
                                .trajectory(&out.key)
                                .load(s)
                                .ok()
                                .map(|cp| cp.content_digest()),
                            _ => Some(out.digest.clone()),
                        };
                        digest.map(|d| Some((out.clone(), d))).ok_or(p)
                    }
                },
            };
            let input = match input {
                Ok(input) => input,
                Err(p) => {
                    let why = match &rows[p].state {
                        NodeState::Stopped { .. } => format!(
                            "waits for its input `{}`, which the guard stopped",
                            study.nodes[p].id
                        ),
                        _ => "waits for its input".to_string(),
                    };
                    rows.push(PlanRow {
                        node: node.id.clone(),
                        kind: node.kind().name().into(),
                        key: None,
                        state: NodeState::Waiting,
                        end_step: None,
                        ending: None,
                        why,
                        warnings: run_warnings(node, with_stability),
                        stability: estimate(self, node, None)?,
                        probe_keys: Vec::new(),
                        bisection: None,
                    });
                    continue;
                }
            };
            let stability = estimate(self, node, input.as_ref().map(|(o, d)| (o, d.as_str())))?;
            let key = Self::key(study, i, input.as_ref().map(|(o, d)| (o, d.clone())))?;
            let mut end = None;
            // A partial run's wall time per step so far, from its latest checkpoint.
            let mut wall_per_step = None;
            let mut probe_keys = Vec::new();
            // What `whirl run` repairs of a stored output (as `whirl verify` says it).
            let mut damage = Vec::new();
            let (state, digest) = match node.task {
                Task::Run(RunTask { end: run, .. }) => {
                    let steps = run.last_step();
                    let traj = self.store.trajectory(&key);
                    let (last, ending) = run_end(self.store, &key, &run)?;
                    match traj.load(last) {
                        Ok(cp) => {
                            end = Some((last, ending));
                            damage = traj.check(Some(last))?.damaged;
                            (NodeState::Done, Some(cp.content_digest()))
                        }
                        Err(_) => match traj.latest_verified(steps)?.found {
                            Some((s, cp)) => match stages::StopAttrs::of(&cp) {
                                Some(stop) => (
                                    NodeState::Stopped {
                                        step: s,
                                        total: steps,
                                        reason: stop.message,
                                    },
                                    None,
                                ),
                                None => {
                                    wall_per_step = cp
                                        .attrs
                                        .get("wall_s")
                                        .and_then(|w| w.as_f64())
                                        .filter(|_| s > 0)
                                        .map(|w| w / s as f64);
                                    (
                                        NodeState::Partial {
                                            step: s,
                                            total: steps,
                                        },
                                        None,
                                    )
                                }
                            },
                            None => (NodeState::Missing, None),
                        },
                    }
                }
                _ => match self.store.load_result(&key)? {
                    Lookup::Found(cp) => {
                        if matches!(node.task, Task::Bisect { .. }) {
                            probe_keys = BisectionResult::from_attrs(&cp.attrs)?
                                .probes
                                .into_iter()
                                .map(|p| p.run_key)
                                .collect();
                        }
                        (NodeState::Done, Some(cp.content_digest()))
                    }
                    Lookup::Damaged(d) => {
                        damage.push(Repair {
                            damage: d,
                            remedy: Remedy::Result,
                        });
                        (NodeState::Missing, None)
                    }
                    Lookup::Missing => (NodeState::Missing, None),
                },
            };
            // A bisection not done: how far the store holds its probes.
            let (mut bisection_why, mut bisection) = (None, None);
            if let (
                Task::Bisect {
                    from,
                    bisection: task,
                },
                NodeState::Missing,
                Some((out, digest)),
            ) = (&node.task, &state, &input)
            {
                if let Some(b) = self.stored_bisection(study, node, (*from, *task), out, digest)? {
                    probe_keys = b.keys.clone();
                    bisection_why = self.bisection_why(&b)?;
                    bisection = (!b.walk.probes.is_empty()).then_some(b.result);
                }
            }
            let why = match &state {
                NodeState::Done => match (end, &node.task) {
                    (Some((e, ending)), Task::Run(RunTask { end: run, .. }))
                        if ending != Ending::Duration =>
                    {
                        format!("done: {}", run.why(e, ending, node.scene.dt_s))
                    }
                    _ => "done: reused".to_string(),
                },
                NodeState::Partial { step, total } => {
                    let sooner =
                        matches!(node.task, Task::Run(RunTask { end, .. }) if end.may_end_sooner());
                    self.partial_why(&key, *step, *total, wall_per_step, sooner)?
                }
                NodeState::Stopped { step, .. } if node.scene.allow_unstable_dt => format!(
                    "stopped by the guard after step {step}: its recorded outcome (allow_unstable_dt)"
                ),
                NodeState::Stopped { step, .. } => format!(
                    "stopped by the guard after step {step}: `whirl run` retries from it (not a probe: allow_unstable_dt is off)"
                ),
                _ => bisection_why
                    .unwrap_or_else(|| "missing: no output with this key in the store".to_string()),
            };
            let why = match damage.as_slice() {
                [] => why,
                damage => {
                    let each: Vec<String> = damage.iter().map(Repair::to_string).collect();
                    match state {
                        NodeState::Done => format!("{why}; but damaged: {}", each.join("; ")),
                        _ => format!("damaged: {}", each.join("; ")),
                    }
                }
            };
            if let Some(d) = digest {
                outputs[i] = Some(Output {
                    key: key.clone(),
                    digest: d,
                });
            }
            rows.push(PlanRow {
                node: node.id.clone(),
                kind: node.kind().name().into(),
                key: Some(key.as_str().to_string()),
                state,
                end_step: end.map(|(e, _)| e),
                ending: end.map(|(_, ending)| ending),
                why,
                warnings: run_warnings(node, with_stability),
                stability,
                probe_keys,
                bisection,
            });
        }
        Ok(rows)
    }

    /// Why a partial run (trajectory `key`, its latest checkpoint at `step` of `total`) is not
    /// done: a live process holds it ("running now in process P on H"), or it resumes; with
    /// the time its rest takes at `wall_per_step`, when known (an estimate; a bound where the
    /// run `may_end_sooner`).
    fn partial_why(
        &self,
        key: &Key,
        step: u64,
        total: u64,
        wall_per_step: Option<f64>,
        may_end_sooner: bool,
    ) -> Result<String, Error> {
        let rest = wall_per_step.map_or(String::new(), |w| {
            remaining_time(w, total - step, may_end_sooner)
        });
        Ok(
            match self
                .store
                .lock_status(key, LockOptions::default().stale_after)?
            {
                LockStatus::Held(holder) => format!(
                    "running now in process {} on {}: its latest checkpoint at step {step} of {total}{rest}",
                    holder.pid, holder.host
                ),
                _ => format!("partial: resumes from step {step} to {total}{rest}"),
            },
        )
    }

    /// Why a bisection not done is where `b` says: its probes in the store and the
    /// next one's state; `None` with no probe in the store.
    fn bisection_why(&self, b: &StoredBisection) -> Result<Option<String>, Error> {
        let Bisection {
            parameter,
            decide,
            end,
            ..
        } = b.task;
        let steps = end.last_step();
        if b.keys.is_empty() {
            return Ok(None);
        }
        let done: Vec<String> = b
            .walk
            .probes
            .iter()
            .map(|p| format!("{} {}", value_text(p.value), p.describe(decide)))
            .collect();
        let held = if done.is_empty() {
            "no probe run to its end yet".to_string()
        } else {
            format!(
                "{} probe(s) run to their end ({})",
                done.len(),
                done.join(", ")
            )
        };
        Ok(Some(match b.walk.end {
            Ok(_) => format!(
                "missing: {held}, all it needs; `whirl run` writes its result without running any"
            ),
            Err(next) => {
                let key = b.keys.last().expect("the next probe's key");
                let state = match self.store.trajectory(key).latest_verified(steps)?.found {
                    Some((step, cp)) if step > 0 => {
                        let wall = cp
                            .attrs
                            .get("wall_s")
                            .and_then(|w| w.as_f64())
                            .map(|w| w / step as f64);
                        self.partial_why(key, step, steps, wall, end.may_end_sooner())?
                    }
                    _ => "not started".to_string(),
                };
                format!(
                    "in progress: {held}; the next, at {} = {}: {state}",
                    parameter.name(),
                    value_text(next)
                )
            }
        }))
    }

    /// The keys of every node whose key can be computed, and of the bisections' probe runs in
    /// the store: what `whirl gc` keeps.
    pub fn keys(&mut self, study: &Study) -> Result<HashSet<Key>, Error> {
        Ok(self
            .plan(study)?
            .into_iter()
            .flat_map(|r| {
                let key = r.key.and_then(|k| k.parse().ok());
                key.into_iter().chain(r.probe_keys)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::remaining_time;

    #[test]
    fn the_remaining_time_is_a_bound_where_the_run_may_end_sooner() {
        assert_eq!(
            remaining_time(2.5e-3, 48000, false),
            ", about 2.0 min more at the 2.50 ms of wall time per step it has taken (an estimate)"
        );
        assert_eq!(
            remaining_time(2.5e-3, 48000, true),
            ", at most about 2.0 min more at the 2.50 ms of wall time per step it has taken (an \
             estimate; it may end sooner, at an overwhirl or once decided)"
        );
        assert!(remaining_time(1e-2, 1_000_000, true).contains("at most about 2.8 h more"));
    }
}
