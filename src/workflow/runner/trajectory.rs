//! The trajectory loop: brings a run's trajectory to a step, resuming, repairing or reusing
//! what the store holds; refuses a dt beyond the stability estimate; steps, samples and saves
//! checkpoints, under the trajectory's lock, until the target, the guard, an interrupt or the
//! run's end.

use super::ending::run_end;
use super::{Event, Output, Runner};
use crate::physics::analysis::Motion;
use crate::physics::diagnostics::Sample;
use crate::physics::model::{Model, State};
use crate::physics::simulation::{Callbacks, Control, Ended, Simulation};
use crate::physics::stability::{self, StabilityEstimate};
use crate::store::{Checkpoint, Key, LockOptions, Remedy, StoreLock, TimeSeries, Trajectory};
use crate::workflow::stages;
use crate::workflow::study::{Node, RunEnd, RunTask, Study};
use crate::Error;

/// Power iterations of the stability estimates of `whirl plan` and `whirl run`: the value
/// converges long before the vector (see [`stability::estimate`]).
pub const STABILITY_ITERATIONS: usize = 40;

/// Where [`Runner::advance`] brought a trajectory.
pub(super) enum Reached {
    /// The target step, with its checkpoint's content digest.
    Target(String),
    /// The guard stopped a run whose scene allows an unstable dt, at this last good step
    /// (just now or in an earlier session): its recorded outcome.
    Stopped(u64),
}

/// Refuses (bad input, exit code 2) a run whose dt exceeds the stability estimate at its start
/// state (step 0), unless its scene allows it ([`StabilityEstimate::refuse_unstable`]).
fn check_stable_dt(node: &Node, est: &StabilityEstimate) -> Result<(), Error> {
    if node.scene.allow_unstable_dt {
        return Ok(());
    }
    est.refuse_unstable(
        node.scene.dt_s,
        "set allow_unstable_dt = true in the stage's scene to run it anyway (see `whirl plan`)",
    )
    .map_err(|e| Error::Input(format!("run stage `{}`: {e}", node.id)))
}

/// CPU seconds this process has used, all threads (`CLOCK_PROCESS_CPUTIME_ID`); 0 where the
/// clock cannot be read. Unlike wall time it does not count the time other processes hold the
/// cores, so it is the cost measure of a run on a shared machine.
fn process_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64
    } else {
        0.0
    }
}

/// The steps at which a run of `steps` steps saves a checkpoint, and must: every
/// `checkpoint_every`, and the last.
fn is_checkpoint_step(step: u64, steps: u64, checkpoint_every: u64) -> bool {
    step == steps || step % checkpoint_every == 0
}

/// The columns a run that lasts until decided is judged by ([`Motion`]), one value per sample
/// so far.
#[derive(Default)]
struct DecisionSeries {
    time_s: Vec<f64>,
    tip_height_nm: Vec<f64>,
    bend_angle_deg: Vec<f64>,
    tip_distance_nm: Vec<f64>,
}

impl DecisionSeries {
    /// The columns of a stored series.
    fn of(series: &TimeSeries) -> DecisionSeries {
        let col = |name| series.column(name).unwrap_or(&[]).to_vec();
        DecisionSeries {
            time_s: series.times().to_vec(),
            tip_height_nm: col("tip_height_nm"),
            bend_angle_deg: col("bend_angle_deg"),
            tip_distance_nm: col("tip_distance_from_axis_nm"),
        }
    }

    /// Appends the sample taken at `time_s` (s).
    fn push(&mut self, time_s: f64, sample: &Sample) {
        self.time_s.push(time_s);
        self.tip_height_nm.push(sample.tip_height_nm);
        self.bend_angle_deg.push(sample.bend_angle_deg);
        self.tip_distance_nm.push(sample.tip_distance_from_axis_nm);
    }

    /// The columns as [`RunEnd::decide`] reads them.
    fn motion(&self) -> Motion<'_> {
        Motion {
            time_s: &self.time_s,
            tip_height_nm: &self.tip_height_nm,
            bend_angle_deg: &self.bend_angle_deg,
            tip_distance_nm: &self.tip_distance_nm,
        }
    }
}

/// The callbacks of a run's trajectory: stop cleanly at an interrupt request; after each step,
/// sample the series, end the run at its overwhirl or once decided, save the checkpoints and
/// beat the lock's heart.
struct Saver<'r, 'a, 'n, A: Fn(&State) -> stages::StateAttrs> {
    runner: &'r mut Runner<'a>,
    node: &'n Node,
    /// How the run ends.
    end: RunEnd,
    traj: &'n Trajectory,
    lock: &'n mut StoreLock,
    /// The checkpoint attributes of a state.
    attrs: &'n A,
    /// The series rows since the last save.
    rows: TimeSeries,
    /// A run that lasts until decided judges its whole series at each decision point.
    decision_series: DecisionSeries,
    /// The step the run ends at: its end, or where it was decided.
    target: u64,
    checkpoint_every: u64,
    /// The step of the last checkpoint saved or resumed from.
    saved: u64,
    last_beat: std::time::Instant,
}

impl<A: Fn(&State) -> stages::StateAttrs> Callbacks for Saver<'_, '_, '_, A> {
    type Error = Error;

    fn before_step(&mut self, state: &State) -> Result<(), Error> {
        let Some(signal) = crate::workflow::interrupt::requested() else {
            return Ok(());
        };
        // Stop cleanly at this step boundary: save the state and the series rows since the last
        // save, so that rerunning continues from here with nothing lost.
        if self.saved != state.step {
            let cp = stages::state_to_checkpoint(state, &(self.attrs)(state));
            self.traj.save(self.lock, state.step, &cp, &self.rows)?;
        }
        Err(Error::Interrupted {
            signal,
            stage: Some(self.node.id.clone()),
            step: state.step,
        })
    }

    fn after_step(&mut self, state: &State, sample: Option<&Sample>) -> Result<Control, Error> {
        self.runner.steps_executed += 1;
        let node = self.node;
        if let Some(sample) = sample {
            self.rows
                .push(state.step, state.time, &sample.values()[2..])?;
            self.runner.emit(Event::Progress {
                node: node.id.clone(),
                step: state.step,
                total: self.target,
                time: state.time,
            });
            let end = &self.end;
            if end.until_decided.is_some() {
                self.decision_series.push(state.time, sample);
            }
            if end.ends_at_overwhirling()
                && crate::physics::analysis::overwhirled(sample.tip_height_nm)
            {
                // The outcome is decided: end here, with a checkpoint at this step.
                self.runner.emit(Event::Overwhirled {
                    node: node.id.clone(),
                    step: state.step,
                    total: self.target,
                    time: state.time,
                });
                self.target = state.step;
            } else if let Some(ending) = end.decide(state.step, &self.decision_series.motion()) {
                // `until_decided`: end at this decision point, with a checkpoint here.
                self.runner.emit(Event::Decided {
                    node: node.id.clone(),
                    step: state.step,
                    ending,
                    time: state.time,
                });
                self.target = state.step;
            }
        }
        if is_checkpoint_step(state.step, self.target, self.checkpoint_every) {
            let cp = stages::state_to_checkpoint(state, &(self.attrs)(state));
            self.traj.save(self.lock, state.step, &cp, &self.rows)?;
            self.rows.clear();
            self.saved = state.step;
        }
        if self.last_beat.elapsed().as_secs() >= 60 {
            self.lock.heartbeat()?;
            self.last_beat = std::time::Instant::now();
        }
        Ok(if state.step == self.target {
            Control::End
        } else {
            Control::Continue
        })
    }
}

impl Runner<'_> {
    /// The checkpoint at `step` of run node `p` (task `run`, output `out`), computing it from
    /// the latest verified checkpoint before it if it is not saved.
    pub(super) fn run_checkpoint(
        &mut self,
        study: &Study,
        p: usize,
        run: &RunTask,
        out: &Output,
        step: u64,
    ) -> Result<Checkpoint, Error> {
        let traj = self.store.trajectory(&out.key);
        if let Ok(cp) = traj.load(step) {
            return Ok(cp);
        }
        let node = &study.nodes[p];
        let q_out = self.output_of(study, run.from.node)?;
        let initial = self.input_state(study, node, run.from, &q_out)?;
        match self.advance(node, run, &out.key, initial, step)? {
            Reached::Target(_) if traj.load(step).is_err() => {
                let (end, ending) = run_end(self.store, &out.key, &run.end)?;
                Err(Error::Input(format!(
                    "step {step} of `{}` cannot be reached: the run {}; start from an earlier step, or change how `{}` ends (`end_at_overwhirling`, `until_decided`)",
                    node.id,
                    run.end.why(end, ending, node.scene.dt_s),
                    node.stage
                )))
            }
            Reached::Target(_) => Ok(traj.load(step)?),
            Reached::Stopped(s) => Err(Error::Input(format!(
                "step {step} of `{}` cannot be reached: the guard stopped the run at step {s}; start from an earlier step",
                node.id
            ))),
        }
    }

    /// Brings the trajectory `key` of run `node` (task `run`) to step `target`: resumes from
    /// the latest verified checkpoint at or before it (or from `initial`), integrates, samples
    /// the diagnostics, saves checkpoints; returns the content digest of the checkpoint at
    /// `target`.
    ///
    /// A fresh trajectory's step-0 checkpoint records the stability estimate at its start state.
    /// When the guard stops the run, the last good state is saved with the series up to it and
    /// the stop ([`stages::StopAttrs`]) in its checkpoint; then a run whose scene allows an
    /// unstable dt returns [`Reached::Stopped`] (and does so again, without stepping, when it
    /// resumes from that checkpoint), any other run fails with the guard's error.
    ///
    /// A run that ends at overwhirling stops at its first overwhirled sample at or before
    /// `target` ([`run_end`]), saving its checkpoint there, and returns that checkpoint's digest.
    ///
    /// A stored trajectory is reused only if every group up to `target` verifies
    /// ([`crate::store::Trajectory::check`]); otherwise each damaged group is repaired as its
    /// [`Remedy`] says (the same words `whirl verify` prints), which ends bitwise equal to an
    /// undamaged run.
    pub(super) fn advance(
        &mut self,
        node: &Node,
        run: &RunTask,
        key: &Key,
        initial: State,
        target: u64,
    ) -> Result<Reached, Error> {
        let traj = self.store.trajectory(key);
        let target = target.min(run_end(self.store, key, &run.end)?.0);
        // Reused only if every group up to the target verifies: what `whirl verify` reports
        // damaged is repaired here, as its remedy says.
        let check = traj.check(Some(target))?;
        if check.damaged.is_empty() {
            if let Ok(cp) = traj.load(target) {
                self.reused += 1;
                self.emit(Event::Reused {
                    node: node.id.clone(),
                });
                return Ok(Reached::Target(cp.content_digest()));
            }
        }
        for r in &check.damaged {
            self.emit(Event::Warning(format!("`{}`: {r}", node.id)));
        }
        // A damaged checkpoint before the target is recomputed on its own, from the one before
        // it (the trajectory beyond it stays); a broken series, damaged metadata and a damaged
        // target are repaired on the way to the target.
        for r in &check.damaged {
            if let Remedy::Recompute { step, .. } = r.remedy {
                if step < target {
                    if let Reached::Stopped(s) =
                        self.integrate(node, run, key, initial.clone(), step)?
                    {
                        return Ok(Reached::Stopped(s));
                    }
                }
            }
        }
        self.integrate(node, run, key, initial, target)
    }

    /// Integrates the trajectory `key` of run `node` to step `target` (already [`run_end`]),
    /// under its lock: repairs the entry's metadata ([`crate::store::Trajectory::create`]),
    /// resumes ([`crate::store::Trajectory::resume`]) and steps, as [`Runner::advance`] says.
    fn integrate(
        &mut self,
        node: &Node,
        run: &RunTask,
        key: &Key,
        initial: State,
        mut target: u64,
    ) -> Result<Reached, Error> {
        let traj = self.store.trajectory(key);
        let RunTask {
            end,
            checkpoint_every,
            ..
        } = *run;
        let mut lock = self.store.lock_reading(
            key,
            &LockOptions {
                break_stale: true,
                ..LockOptions::default()
            },
            &self.reads,
        )?;
        if let Some((info, why)) = lock.broke() {
            self.emit(Event::Warning(format!(
                "broke a stale lock on `{}` held by pid {} on {}: {why:?}",
                node.id, info.pid, info.host
            )));
        }
        if traj.dir().exists() {
            traj.create(&lock)?;
        }
        let resume = traj.resume(&lock, target)?;
        if let Some((step, stop)) = resume
            .from
            .as_ref()
            .and_then(|(s, cp)| Some((*s, stages::StopAttrs::of(cp)?)))
        {
            if node.scene.allow_unstable_dt {
                lock.release()?;
                self.reused += 1;
                self.stopped.push(node.id.clone());
                self.emit(Event::Stopped {
                    node: node.id.clone(),
                    step,
                    total: target,
                    message: stop.message,
                    recorded: true,
                });
                return Ok(Reached::Stopped(step));
            }
        }
        if let Some((step, cp)) = &resume.from {
            if *step == target && stages::StopAttrs::of(cp).is_none() {
                // Only metadata was repaired: the target checkpoint is there and verified.
                lock.release()?;
                self.reused += 1;
                self.emit(Event::Reused {
                    node: node.id.clone(),
                });
                return Ok(Reached::Target(cp.content_digest()));
            }
        }
        let model = Model::with_threads(&node.scene, self.threads)?;
        let names = stages::series_names();
        let mut rows = TimeSeries::new(names)?;
        let mut state = match &resume.from {
            Some((step, cp)) => stages::checkpoint_to_state(
                &model,
                cp,
                &format!("checkpoint {step} of `{}`", node.id),
            )?,
            None => State {
                step: 0,
                time: 0.0,
                ..initial
            },
        };
        // A run that lasts until decided judges its whole series at each decision point: the
        // samples stored up to the resume step, then each new one.
        let mut decision_series = match (&resume.from, end.until_decided) {
            (Some((step, _)), Some(_)) => DecisionSeries::of(&traj.series(Some(*step))?),
            _ => DecisionSeries::default(),
        };
        for w in node.scene.warnings() {
            self.emit(Event::Warning(format!("run stage `{}`: {w}", node.id)));
        }
        // The stability estimate judges the trajectory's start state only, before anything is
        // written: a resumed run goes on as the uninterrupted one would, although springs that
        // stiffen as they stretch (the exp and tan laws) may have raised the estimate on the way;
        // the guard is the check along the run. The step-0 checkpoint carries the estimate (also
        // when a stop at step 0 rewrites it).
        let start_stability = if state.step == 0 {
            let est = stability::estimate(&model, &state, STABILITY_ITERATIONS)?;
            if let Err(e) = check_stable_dt(node, &est) {
                lock.release()?;
                return Err(e);
            }
            if est.dt_ratio > 1.0 {
                self.emit(Event::Warning(format!(
                    "run stage `{}`: dt_s = {:e} s is {:.2} times the estimated largest stable dt {:.3e} s; running anyway (allow_unstable_dt = true); the guard stops it if it blows up, and the stop is its recorded outcome",
                    node.id, node.scene.dt_s, est.dt_ratio, est.max_stable_dt_s
                )));
            }
            Some(stages::StabilityAttrs::new(&est))
        } else {
            None
        };
        // Wall and CPU time spent on this trajectory: what the checkpoint resumed from records,
        // plus this session's from here on (the stepping, sampling and saving).
        let spent = |name: &str| {
            resume.from.as_ref().map_or(0.0, |(_, cp)| {
                cp.attrs.get(name).and_then(|w| w.as_f64()).unwrap_or(0.0)
            })
        };
        let (wall_before, cpu_before) = (spent("wall_s"), spent("cpu_s"));
        let (started, cpu_started) = (std::time::Instant::now(), process_cpu_s());
        let attrs = |state: &State| stages::StateAttrs {
            stability: start_stability.clone().filter(|_| state.step == 0),
            cpu_s: cpu_before + (process_cpu_s() - cpu_started),
            ..Self::attrs(node, state, wall_before + started.elapsed().as_secs_f64())
        };
        if resume.from.is_none() {
            // A fresh trajectory: step 0 is the initial state, sampled and saved.
            let sample = crate::physics::diagnostics::sample(&model, &mut state);
            rows.push(0, 0.0, &sample.values()[2..])?;
            decision_series.push(state.time, &sample);
            if end.ends_at_overwhirling()
                && crate::physics::analysis::overwhirled(sample.tip_height_nm)
            {
                target = 0;
            }
            traj.save(
                &lock,
                0,
                &stages::state_to_checkpoint(&state, &attrs(&state)),
                &rows,
            )?;
            rows.clear();
        }
        self.emit(Event::Computing {
            node: node.id.clone(),
            steps: Some((state.step, target)),
        });
        let saved = state.step;
        let mut sim = Simulation::new(model, state);
        let mut saver = Saver {
            runner: self,
            node,
            end,
            traj: &traj,
            lock: &mut lock,
            attrs: &attrs,
            rows,
            decision_series,
            target,
            checkpoint_every,
            saved,
            last_beat: std::time::Instant::now(),
        };
        let ended = sim.run_until(target, &mut saver);
        let (target, rows) = (saver.target, saver.rows);
        match ended {
            Ok(Ended::Target | Ended::Early) => {}
            Err(e @ Error::Interrupted { .. }) => {
                lock.release()?;
                return Err(e);
            }
            Err(e) => return Err(e),
            Ok(Ended::Failed(e)) => {
                // Keep what was computed: the series up to the failure and the last good state,
                // with what stopped it.
                let state = &sim.state;
                let stop = stages::StopAttrs::new(target, &e);
                let cp = stages::state_to_checkpoint(
                    state,
                    &stages::StateAttrs {
                        stopped: Some(stop.clone()),
                        ..attrs(state)
                    },
                );
                traj.save(&lock, state.step, &cp, &rows)?;
                if !node.scene.allow_unstable_dt {
                    return Err(e.into());
                }
                lock.release()?;
                self.computed += 1;
                self.stopped.push(node.id.clone());
                self.emit(Event::Stopped {
                    node: node.id.clone(),
                    step: state.step,
                    total: target,
                    message: stop.message,
                    recorded: false,
                });
                return Ok(Reached::Stopped(state.step));
            }
        }
        lock.release()?;
        self.computed += 1;
        self.emit(Event::Done {
            node: node.id.clone(),
        });
        Ok(Reached::Target(traj.load(target)?.content_digest()))
    }
}
