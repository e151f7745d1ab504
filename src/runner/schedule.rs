//! Scheduling: the nodes computed in dependency order, each reused from the store or computed
//! from its input's output, the states and digests nodes read from their inputs, and, with
//! `share`, speculation on the bisections other processes hold.

use super::bisect::Probe;
use super::ending::{ended_series, run_analysis, run_end};
use super::keys::mean_flow_cadence;
use super::trajectory::Reached;
use super::{Event, Output, Runner};
use crate::flow;
use crate::model::{Model, State};
use crate::stages;
use crate::store::{Key, Lookup, StoreError};
use crate::study::{At, Node, Study, Task};
use crate::Error;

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
        mut outputs: Vec<Option<Output>>,
    ) -> Result<(), Error> {
        self.speculate = true;
        for &i in order {
            let node = &study.nodes[i];
            if !matches!(node.task, Task::Bisect(_)) || !self.busy.contains(&node.id) {
                continue;
            }
            match self.compute(study, i, &outputs) {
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

    /// Computes the nodes `order` (in dependency order); the outputs, `None` for a stopped run
    /// and the nodes below it.
    pub(super) fn compute_in_order(
        &mut self,
        study: &Study,
        order: &[usize],
    ) -> Result<Vec<Option<Output>>, Error> {
        let mut outputs: Vec<Option<Output>> = vec![None; study.nodes.len()];
        // Why a node without an output has none, for the messages of the nodes below it.
        let mut missing: Vec<Option<&str>> = vec![None; study.nodes.len()];
        for &i in order {
            let node = &study.nodes[i];
            if let Some((p, _)) = node.input {
                if outputs[p].is_none() {
                    let why = missing[p].unwrap_or(
                        "is not computed (a run above it was stopped by the guard, or is being computed by another whirl)",
                    );
                    self.blocked.push(node.id.clone());
                    self.emit(Event::Warning(format!(
                        "`{}` is not computed: its input `{}` {why}",
                        node.id, study.nodes[p].id
                    )));
                    continue;
                }
            }
            match self.compute(study, i, &outputs) {
                Ok(out) => {
                    missing[i] = out.is_none().then_some("was stopped by the guard");
                    if let Some(o) = &out {
                        if !self.reads.contains(&o.key) {
                            self.reads.push(o.key.clone());
                        }
                    }
                    outputs[i] = out;
                }
                Err(Error::Store(StoreError::Locked { holder, .. })) if self.share => {
                    self.busy.push(node.id.clone());
                    self.emit(Event::Warning(format!(
                        "`{}` needs a trajectory that pid {} on {} is computing: left to it (--share)",
                        node.id, holder.pid, holder.host
                    )));
                    missing[i] = Some("is being computed by another whirl");
                }
                // The guard stopped a run (its last good state is kept): the branches that do
                // not need it go on, and the run fails at the end.
                Err(e @ Error::Step(_)) => {
                    self.emit(Event::Warning(format!(
                        "`{}`: {e}; the study goes on without the stages below it, and `whirl run` fails at the end",
                        node.id
                    )));
                    missing[i] = Some("was stopped by the guard");
                    self.failed.get_or_insert(e);
                }
                Err(e) => return Err(e),
            }
        }
        Ok(outputs)
    }

    /// The mean flow ([`flow::MeanFlow`]) of run node `p` over its checkpoints (every `every`
    /// steps, up to `steps`) whose times lie in `window_s`; a checkpoint missing from the store
    /// is recomputed.
    fn mean_flow(
        &mut self,
        study: &Study,
        p: usize,
        run: &Output,
        window_s: [f64; 2],
        steps: u64,
        every: u64,
    ) -> Result<flow::MeanFlow, Error> {
        let node = &study.nodes[p];
        let mut model = Model::with_threads(&node.scene, self.threads)?;
        let mut mean = flow::MeanFlow::new(&model);
        let dt = node.scene.dt_s;
        for step in (0..=steps).step_by(every.max(1) as usize) {
            let t = step as f64 * dt;
            if t < window_s[0] || t > window_s[1] {
                continue;
            }
            let cp = self.run_checkpoint(study, p, run, step)?;
            let what = format!("checkpoint {step} of `{}`", node.id);
            let state = stages::checkpoint_to_state(&model, &cp, &what)?;
            mean.add(&mut model, &state)
                .map_err(|e| Error::Input(format!("{what}: {e}")))?;
        }
        Ok(mean)
    }

    /// The digest of node `p`'s output at `at`, computing a run's step if it is not saved.
    fn input_digest(
        &mut self,
        study: &Study,
        p: usize,
        at: At,
        out: &Output,
    ) -> Result<String, Error> {
        match (at, &study.nodes[p].task) {
            (At::Step(s), Task::Run { .. }) => {
                let cp = self.run_checkpoint(study, p, out, s)?;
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
        let input = match node.input {
            Some((p, at)) => {
                let out = outputs[p].clone().expect("inputs are computed first");
                let digest = self.input_digest(study, p, at, &out)?;
                Some((out, digest))
            }
            None => None,
        };
        let key = Self::key(study, i, input.as_ref().map(|(o, d)| (o, d.clone())))?;
        if let Task::Run {
            end,
            checkpoint_every,
        } = node.task
        {
            let initial =
                self.input_state(study, node, &input.as_ref().expect("runs have inputs").0)?;
            return Ok(
                match self.advance(node, &key, initial, end.last_step(), checkpoint_every)? {
                    Reached::Target(digest) => Some(Output { key, digest }),
                    Reached::Stopped(_) => None,
                },
            );
        }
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
        let cp = match &node.task {
            Task::Lattice => stages::lattice_output(&node.scene.lattice)?,
            Task::Moduli(p) => stages::moduli_output(&node.scene.lattice, p)?,
            Task::Perturb { bend_per_nm } => {
                let state = self.input_state(study, node, &input.as_ref().expect("checked").0)?;
                let model = Model::new(&node.scene)?;
                {
                    let bent = stages::perturb(&model, &state, *bend_per_nm);
                    stages::state_to_checkpoint(
                        &bent,
                        &stages::StateAttrs::new(&node.id, &node.scene, &bent, 0.0),
                    )
                }
            }
            Task::Analyze { window_s } => {
                let (p, _) = node.input.expect("checked");
                let run = &input.as_ref().expect("checked").0;
                let (end, ending, series) = ended_series(self.store, &study.nodes[p], &run.key)?;
                let analysis = run_analysis(&series, *window_s, ending)?;
                match mean_flow_cadence(study, node) {
                    Some(every) => {
                        let flow = self.mean_flow(study, p, run, *window_s, end, every)?;
                        stages::with_mean_flow(analysis, flow)
                    }
                    None => analysis.to_checkpoint(),
                }
            }
            Task::Bisect(_) => {
                let (input_out, input_digest) = input.as_ref().expect("checked");
                let initial = self.input_state(study, node, input_out)?;
                self.bisect(&Probe::of(node, &initial, input_digest))?
            }
            Task::Run { .. } => unreachable!("handled above"),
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

    /// The step of run node `input` (trajectory `key`) that a consumer reading it `at` starts
    /// from: the step named, or the run's end ([`run_end`]).
    pub(super) fn input_step(&self, input: &Node, key: &Key, at: At) -> Result<u64, Error> {
        match at {
            At::Step(s) => Ok(s),
            At::Result => Ok(run_end(self.store, input, key)?.0),
        }
    }

    /// The state node `consumer` starts from: from a lattice, the initial state of the
    /// consumer's own scene (with its initial bend); a perturb's result; or a run's checkpoint.
    pub(super) fn input_state(
        &mut self,
        study: &Study,
        consumer: &Node,
        out: &Output,
    ) -> Result<State, Error> {
        let (p, at) = consumer.input.expect("a node with a state input");
        let input = &study.nodes[p];
        let model = Model::new(&input.scene)?;
        match (&input.task, at) {
            (Task::Lattice, _) => Ok(Model::new(&consumer.scene)?.initial_state()),
            (Task::Run { .. }, at) => {
                let step = self.input_step(input, &out.key, at)?;
                let cp = self.run_checkpoint(study, p, out, step)?;
                Ok(stages::checkpoint_to_state(
                    &model,
                    &cp,
                    &format!("checkpoint {step} of `{}`", input.id),
                )?)
            }
            (Task::Perturb { .. }, _) => match self.store.load_result(&out.key)? {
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
            _ => unreachable!("validated: states come from lattice, run or perturb stages"),
        }
    }

    /// Recomputes (or finds) the output of node `q` from scratch, for a deep restart.
    pub(super) fn output_of(&mut self, study: &Study, q: usize) -> Result<Output, Error> {
        let outputs = self.compute_in_order(study, &study.closure(&[q]))?;
        outputs[q].clone().ok_or_else(|| {
            Error::Input(format!(
                "`{}` cannot be computed: a run it needs was stopped by the guard",
                study.nodes[q].id
            ))
        })
    }
}
