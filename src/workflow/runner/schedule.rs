//! Scheduling: the nodes computed in dependency order, each reused from the store or computed
//! from its input's output, the states and digests nodes read from their inputs, and, with
//! `share`, speculation on the bisections other processes hold.

use super::bisect::Probe;
use super::ending::{ended_series, run_analysis, run_end};
use super::keys::mean_flow_cadence;
use super::trajectory::Reached;
use super::{Event, Output, Runner};
use crate::physics::flow;
use crate::physics::model::{Model, State};
use crate::store::{Key, LockOptions, LockStatus, Lookup, StoreError};
use crate::workflow::stages;
use crate::workflow::study::{At, Input, Node, RunEnd, RunTask, Study, Task};
use crate::Error;

/// How often a `share` runner whose remaining stages wait for another process's looks at that
/// process's locks again.
const SHARE_POLL: std::time::Duration = std::time::Duration::from_secs(2);
/// The slices of [`SHARE_POLL`] between which a stop request is looked for.
const SHARE_POLL_SLICES: u32 = 10;

/// What the passes over a study's nodes have settled so far ([`Runner::compute_in_order`]).
pub(super) struct Pass {
    /// Each node's output, once computed or reused (`None` also for a stopped run).
    pub(super) outputs: Vec<Option<Output>>,
    /// Whether a node is done with: computed, reused, stopped, or below a stopped run.
    pub(super) settled: Vec<bool>,
    /// Why a node without an output has none, for the messages of the nodes below it.
    missing: Vec<Option<&'static str>>,
    /// The lock files of the nodes the last pass left to other processes.
    pub(super) held: Vec<std::path::PathBuf>,
    /// Whether the last pass left a node because an input it needs is another process's.
    pub(super) waiting: bool,
}

impl Pass {
    /// No node settled, of a study of `n` nodes.
    pub(super) fn new(n: usize) -> Pass {
        Pass {
            outputs: vec![None; n],
            settled: vec![false; n],
            missing: vec![None; n],
            held: Vec::new(),
            waiting: false,
        }
    }
}

/// The output of the node `from` reads: the schedule computes every input before its readers.
fn read(outputs: &[Option<Output>], from: Input) -> &Output {
    outputs[from.node]
        .as_ref()
        .expect("inputs are computed first")
}

impl Runner<'_> {
    /// With `share`, once nothing certain is left to compute: each bisect node of `order` left
    /// because another process computes its next probe gets this process's core for the probes
    /// it may need after that one ([`Runner::bisect`]); a bisection whose walk ends here is
    /// done here, the others stay in [`Runner::busy`]. On two cores this takes a bisection's wall time to
    /// about 2/3 (an estimate: the probe run beside the awaited one is the one needed next
    /// half the time).
    pub(super) fn speculate_on_left_bisections(
        &mut self,
        study: &Study,
        order: &[usize],
        outputs: &mut [Option<Output>],
    ) -> Result<(), Error> {
        self.speculate = true;
        for &i in order {
            let node = &study.nodes[i];
            if !matches!(node.task, Task::Bisect { .. }) || !self.busy.contains(&node.id) {
                continue;
            }
            match self.compute(study, i, outputs) {
                Ok(out) => {
                    self.busy.retain(|id| id != &node.id);
                    outputs[i] = out;
                }
                Err(Error::Store(StoreError::Locked { .. })) => {}
                Err(e) => {
                    self.speculate = false;
                    return Err(e);
                }
            }
        }
        self.speculate = false;
        Ok(())
    }

    /// One pass over the nodes `order` (in dependency order) that `pass` has not settled:
    /// each is computed or reused into `pass.outputs` (`None` for a stopped run and the nodes
    /// below it), and settled, unless (with `share`) another process holds it or an input it
    /// needs: then it is left for a later pass ([`Pass::held`] has the locks to wait on), and
    /// its warning is given once.
    pub(super) fn compute_in_order(
        &mut self,
        study: &Study,
        order: &[usize],
        pass: &mut Pass,
    ) -> Result<(), Error> {
        pass.held.clear();
        self.busy.clear();
        for &i in order {
            if pass.settled[i] {
                continue;
            }
            let node = &study.nodes[i];
            if let Some(Input { node: p, .. }) = node.input() {
                if pass.outputs[p].is_none() {
                    let input = &study.nodes[p].id;
                    if pass.settled[p] {
                        pass.settled[i] = true;
                        self.blocked.push(node.id.clone());
                        let why = pass.missing[p].unwrap_or("is not computed");
                        self.emit(Event::Warning(format!(
                            "`{}` is not computed: its input `{input}` {why}",
                            node.id
                        )));
                    } else {
                        pass.waiting = true;
                        self.warn_once(format!(
                            "`{}` waits for its input `{input}`, which another whirl is computing (--share)",
                            node.id
                        ));
                    }
                    continue;
                }
            }
            match self.compute(study, i, &pass.outputs) {
                Ok(out) => {
                    pass.missing[i] = out.is_none().then_some("was stopped by the guard");
                    if let Some(o) = &out {
                        if !self.reads.contains(&o.key) {
                            self.reads.push(o.key.clone());
                        }
                    }
                    pass.outputs[i] = out;
                    pass.settled[i] = true;
                }
                Err(Error::Store(StoreError::Locked { holder, path })) if self.share => {
                    self.busy.push(node.id.clone());
                    self.warn_once(format!(
                        "`{}` needs a trajectory that pid {} on {} is computing: left to it (--share)",
                        node.id, holder.pid, holder.host
                    ));
                    pass.missing[i] = Some("is being computed by another whirl");
                    pass.held.push(path);
                }
                // The guard stopped a run (its last good state is kept): the branches that do
                // not need it go on, and the run fails at the end.
                Err(e @ Error::Step(_)) => {
                    self.emit(Event::Warning(format!(
                        "`{}`: {e}; the study goes on without the stages below it, and `whirl run` fails at the end",
                        node.id
                    )));
                    pass.missing[i] = Some("was stopped by the guard");
                    pass.settled[i] = true;
                    self.failed.get_or_insert(e);
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Gives warning `text` the first time only (a node left to another process is met again
    /// by every pass that waits for it).
    fn warn_once(&mut self, text: String) {
        if self.told.insert(text.clone()) {
            self.emit(Event::Warning(text));
        }
    }

    /// Waits, with `share`, until one of the locks `held` (found held by other live processes
    /// in the last passes, [`Pass::held`]) is released or goes stale, polling every
    /// [`SHARE_POLL`]; returns [`Error::InterruptedWaiting`] on a stop request.
    pub(super) fn wait_for_held(
        &mut self,
        held: &[std::path::PathBuf],
        waits_for: &str,
    ) -> Result<(), Error> {
        let still_held = |path: &std::path::PathBuf| {
            matches!(
                crate::store::lock::status(path, LockOptions::default().stale_after),
                Ok(LockStatus::Held(_))
            )
        };
        while !held.is_empty() && held.iter().all(still_held) {
            for _ in 0..SHARE_POLL_SLICES {
                if let Some(signal) = crate::workflow::interrupt::requested() {
                    return Err(Error::InterruptedWaiting {
                        signal,
                        waits_for: waits_for.to_string(),
                    });
                }
                std::thread::sleep(SHARE_POLL / SHARE_POLL_SLICES);
            }
        }
        Ok(())
    }

    /// The mean flow ([`flow::MeanFlow`]) of run node `p` (task `run`, output `out`) over its
    /// checkpoints up to `steps` whose times lie in `window_s`; a checkpoint missing from the
    /// store is recomputed.
    fn mean_flow(
        &mut self,
        study: &Study,
        p: usize,
        run: &RunTask,
        out: &Output,
        window_s: [f64; 2],
        steps: u64,
    ) -> Result<flow::MeanFlow, Error> {
        let node = &study.nodes[p];
        let mut model = Model::with_threads(&node.scene, self.threads)?;
        let mut mean = flow::MeanFlow::new(&model);
        let dt = node.scene.dt_s;
        for step in (0..=steps).step_by(run.checkpoint_every.max(1) as usize) {
            let t = step as f64 * dt;
            if t < window_s[0] || t > window_s[1] {
                continue;
            }
            let cp = self.run_checkpoint(study, p, run, out, step)?;
            let what = format!("checkpoint {step} of `{}`", node.id);
            let state = stages::checkpoint_to_state(&model, &cp, &what)?;
            mean.add(&mut model, &state)
                .map_err(|e| Error::Input(format!("{what}: {e}")))?;
        }
        Ok(mean)
    }

    /// The digest of what a node reads `from` (output `out`), computing a run's step if it is
    /// not saved.
    fn input_digest(&mut self, study: &Study, from: Input, out: &Output) -> Result<String, Error> {
        match (from.at, &study.nodes[from.node].task) {
            (At::Step(s), Task::Run(run)) => {
                let cp = self.run_checkpoint(study, from.node, run, out, s)?;
                Ok(cp.content_digest())
            }
            _ => Ok(out.digest.clone()),
        }
    }

    /// Computes (or reuses) node `i`; `None` for a run stopped by the guard whose scene allows
    /// an unstable dt.
    fn compute(
        &mut self,
        study: &Study,
        i: usize,
        outputs: &[Option<Output>],
    ) -> Result<Option<Output>, Error> {
        let node = &study.nodes[i];
        // The input's output, and the digest of the state (or result) read from it.
        let input = match node.input() {
            Some(from) => {
                let out = read(outputs, from);
                Some((out, self.input_digest(study, from, out)?))
            }
            None => None,
        };
        let key = Self::key(study, i, input)?;
        // A run reuses its trajectory as far as it is stored ([`Runner::advance`]); the other
        // kinds reuse their stored result.
        if !matches!(node.task, Task::Run(_)) {
            if let Lookup::Found(cp) = self.store.load_result(&key)? {
                self.reused += 1;
                self.emit(Event::Reused {
                    node: node.id.clone(),
                });
                return Ok(Some(Output {
                    key,
                    digest: cp.content_digest(),
                }));
            }
            self.emit(Event::Computing {
                node: node.id.clone(),
                steps: None,
            });
        }
        let cp = match &node.task {
            Task::Run(run) => {
                let initial = self.input_state(study, node, run.from, read(outputs, run.from))?;
                return Ok(
                    match self.advance(node, run, &key, initial, run.end.last_step())? {
                        Reached::Target(digest) => Some(Output { key, digest }),
                        Reached::Stopped(_) => None,
                    },
                );
            }
            Task::Lattice => stages::lattice_output(&node.scene.lattice)?,
            Task::Moduli { params, .. } => stages::moduli_output(&node.scene.lattice, params)?,
            Task::Perturb { from, bend_per_nm } => {
                let state = self.input_state(study, node, *from, read(outputs, *from))?;
                let model = Model::new(&node.scene)?;
                let bent = stages::perturb(&model, &state, *bend_per_nm);
                stages::state_to_checkpoint(
                    &bent,
                    &stages::StateAttrs::new(&node.id, &node.scene, &bent, 0.0),
                )
            }
            Task::Analyze {
                from,
                window_s,
                run,
            } => {
                let out = read(outputs, *from);
                let (end, ending, series) = ended_series(self.store, &out.key, &run.end)?;
                let analysis = run_analysis(&series, *window_s, ending)?;
                if mean_flow_cadence(study, node).is_some() {
                    let flow = self.mean_flow(study, from.node, run, out, *window_s, end)?;
                    stages::with_mean_flow(analysis, flow)
                } else {
                    analysis.to_checkpoint()
                }
            }
            Task::Bisect { from, bisection } => {
                let out = read(outputs, *from);
                let initial = self.input_state(study, node, *from, out)?;
                // What the key was derived from: a name for the probes' start state.
                let input_digest = self.input_digest(study, *from, out)?;
                self.bisect(&Probe::of(
                    node,
                    (*from, *bisection),
                    &initial,
                    &input_digest,
                ))?
            }
        };
        self.store.write_result(&key, &cp)?;
        self.computed += 1;
        self.emit(Event::Done {
            node: node.id.clone(),
        });
        Ok(Some(Output {
            key,
            digest: cp.content_digest(),
        }))
    }

    /// The step of a run ending by `end` (trajectory `key`) that a consumer reading it `at`
    /// starts from: the step named, or the run's end ([`run_end`]).
    pub(super) fn input_step(&self, end: &RunEnd, key: &Key, at: At) -> Result<u64, Error> {
        match at {
            At::Step(s) => Ok(s),
            At::Result => Ok(run_end(self.store, key, end)?.0),
        }
    }

    /// The state node `consumer` starts from, read `from` its input (output `out`): from a
    /// lattice, the initial state of the consumer's own scene (with its initial bend); a run's
    /// checkpoint; or a perturb's result (the study lets no other kind be read as a state, and
    /// another kind's result would fail to decode as one).
    pub(super) fn input_state(
        &mut self,
        study: &Study,
        consumer: &Node,
        from: Input,
        out: &Output,
    ) -> Result<State, Error> {
        let (p, at) = (from.node, from.at);
        let input = &study.nodes[p];
        let model = Model::new(&input.scene)?;
        match (&input.task, at) {
            (Task::Lattice, _) => Ok(Model::new(&consumer.scene)?.initial_state()),
            (Task::Run(run), at) => {
                let step = self.input_step(&run.end, &out.key, at)?;
                let cp = self.run_checkpoint(study, p, run, out, step)?;
                Ok(stages::checkpoint_to_state(
                    &model,
                    &cp,
                    &format!("checkpoint {step} of `{}`", input.id),
                )?)
            }
            _ => match self.store.load_result(&out.key)? {
                Lookup::Found(cp) => Ok(stages::checkpoint_to_state(
                    &model,
                    &cp,
                    &format!("the state of `{}`", input.id),
                )?),
                _ => Err(StoreError::BadInput(format!(
                    "the output of `{}` vanished from the store",
                    input.id
                ))
                .into()),
            },
        }
    }

    /// Recomputes (or finds) the output of node `q` from scratch, for a deep restart.
    pub(super) fn output_of(&mut self, study: &Study, q: usize) -> Result<Output, Error> {
        let mut pass = Pass::new(study.nodes.len());
        self.compute_in_order(study, &study.closure(&[q]), &mut pass)?;
        pass.outputs[q].clone().ok_or_else(|| {
            Error::Input(format!(
                "`{}` cannot be computed: a run it needs was stopped by the guard",
                study.nodes[q].id
            ))
        })
    }
}
