//! Runs a study's DAG against the store: computes what is missing, resumes what is partial,
//! reuses what is done. Reports what it does as [`Event`]s; the command line renders them.
//!
//! # Where each job lives
//!
//! - `mod.rs`: the [`Runner`] (its settings and counters), [`Runner::run`], the [`Event`]s it
//!   reports, and a node's `Output` as later nodes read it.
//! - `keys.rs`: what goes into each stage's key (the table of what goes in and what stays out),
//!   [`KEY_VERSION`], [`SOLVER_VERSION`], and the scene as keys and checkpoints record it.
//! - `schedule.rs`: the nodes computed in dependency order, each reused or computed from its
//!   input (the states and digests it reads), and, with `share`, speculation on the bisections
//!   other processes hold.
//! - `trajectory.rs`: a run's trajectory brought to a step: resumed or repaired from the
//!   store, refused when its dt is beyond the stability estimate, stepped with its checkpoints
//!   and series, stopped by the guard or an interrupt.
//! - `ending.rs`: where a run ends (its duration, overwhirling, a decision) as far as the store
//!   knows, and the analysis of a run up to its end.
//! - `bisect.rs`: bisections: the walk over the bracket, its probes (runs that share
//!   trajectories with run stages), their results, and how far the store holds them.
//! - `plan.rs`: `whirl plan` ([`PlanRow`], [`NodeState`]): each node's key and state, why it
//!   would run, the stability estimates, and the keys `whirl gc` keeps.

mod bisect;
mod ending;
mod keys;
mod plan;
mod schedule;
mod trajectory;

use std::collections::HashSet;

use crate::store::{Key, Store};
use crate::workflow::study::{Ending, Study};
use crate::Error;

pub use bisect::probe_id;
pub use keys::{KEY_VERSION, SOLVER_VERSION};
pub use plan::{NodeState, PlanRow, PlanStability};
use schedule::Pass;
pub use trajectory::STABILITY_ITERATIONS;

/// What the runner is doing, for progress display.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A node's output is in the store and is used as it is.
    Reused {
        /// The node's id.
        node: String,
    },
    /// A node is being computed; for runs, from which step.
    Computing {
        /// The node's id.
        node: String,
        /// A run's start and target step.
        steps: Option<(u64, u64)>,
    },
    /// A run's progress.
    Progress {
        /// The node's id.
        node: String,
        /// Steps done.
        step: u64,
        /// The target.
        total: u64,
        /// Simulated time (s).
        time: f64,
    },
    /// A run that ends at overwhirling (`end_at_overwhirling`) reached its first overwhirled
    /// sample: it ends at this step, short of its target.
    Overwhirled {
        /// The node's id.
        node: String,
        /// The step it ends at.
        step: u64,
        /// The step it was heading for.
        total: u64,
        /// Simulated time (s).
        time: f64,
    },
    /// A run that lasts until it is decided (`until_decided`) was decided at a decision point:
    /// it ends at this step.
    Decided {
        /// The node's id.
        node: String,
        /// The step it ends at.
        step: u64,
        /// What decided it: its outcome, or the sign its window fixed.
        ending: Ending,
        /// Simulated time (s).
        time: f64,
    },
    /// A node is done.
    Done {
        /// The node's id.
        node: String,
    },
    /// A run whose scene allows an unstable dt (`allow_unstable_dt`) was stopped by the guard:
    /// the stop is its recorded outcome (in its last good checkpoint), and the study goes on
    /// without the nodes below it.
    Stopped {
        /// The node's id.
        node: String,
        /// The last good step.
        step: u64,
        /// The step it was heading for.
        total: u64,
        /// The guard's message.
        message: String,
        /// Found in the store (true) or stopped just now (false).
        recorded: bool,
    },
    /// With `share`: a bisection's next probe is another process's, so this one runs a probe
    /// the bisection may need after it ([`Runner::bisect`]).
    Speculating {
        /// The bisect node's id.
        node: String,
        /// The id of the probe it waits for.
        waits_for: String,
        /// The id of the probe run now.
        probe: String,
    },
    /// Something in the store was damaged or stale, reported and worked around.
    Warning(String),
}

/// A node's output, as far as later nodes need it.
#[derive(Debug, Clone)]
struct Output {
    key: Key,
    /// The content digest of the result (for runs: of the last step's checkpoint).
    digest: String,
}

/// Runs studies against a store.
pub struct Runner<'a> {
    store: &'a Store,
    on_event: &'a mut dyn FnMut(Event),
    /// Steps executed by this runner (all runs), for reports and tests.
    pub steps_executed: u64,
    /// Nodes computed (not reused).
    pub computed: usize,
    /// Nodes reused.
    pub reused: usize,
    /// Runs the guard stopped whose scene allows an unstable dt: their stop is their recorded
    /// outcome ([`NodeState::Stopped`]); now or in an earlier session.
    pub stopped: Vec<String>,
    /// Nodes not computed because a run they need was stopped (or, with `share`, is busy).
    pub blocked: Vec<String>,
    /// The first run the guard stopped whose scene does not allow an unstable dt: the study goes
    /// on without the nodes below it, and [`Runner::run`] returns this error at the end.
    failed: Option<Error>,
    /// Threads of the fluid solve of each run (1 or 2); default [`crate::physics::pool::default_threads`].
    pub threads: usize,
    /// Leave a node whose trajectory another live process holds locked to that process and go
    /// on with the rest (the nodes below it are left too), instead of failing: several runners
    /// sharing one study's runs ([`Runner::busy`] lists what was left).
    pub share: bool,
    /// With `share`: the nodes left because another process held a trajectory they need.
    pub busy: Vec<String>,
    /// Set while [`Runner::run`]'s last pass (with `share`) gives the bisections left to other
    /// processes this process's core for their possible next probes.
    speculate: bool,
    /// The keys of the outputs computed or reused so far: what the runs still to come may read,
    /// recorded in their locks so that `whirl gc` leaves them alone meanwhile.
    reads: Vec<Key>,
    /// The warnings given, each once over the passes that wait for another process.
    told: HashSet<String>,
}

impl<'a> Runner<'a> {
    /// A runner on `store`, reporting to `on_event`.
    pub fn new(store: &'a Store, on_event: &'a mut dyn FnMut(Event)) -> Runner<'a> {
        Runner {
            store,
            on_event,
            steps_executed: 0,
            computed: 0,
            reused: 0,
            stopped: Vec::new(),
            blocked: Vec::new(),
            failed: None,
            threads: crate::physics::pool::default_threads(),
            share: false,
            busy: Vec::new(),
            speculate: false,
            reads: Vec::new(),
            told: HashSet::new(),
        }
    }

    fn emit(&mut self, e: Event) {
        (self.on_event)(e)
    }

    /// Computes the nodes `targets` of `study` and everything they need (all nodes if empty).
    ///
    /// A run the guard stops fails the whole call (exit code 1), unless its scene allows an
    /// unstable dt (`allow_unstable_dt`): then the stop is recorded as its outcome
    /// ([`Event::Stopped`], [`Runner::stopped`]), the nodes below it are left out
    /// ([`Runner::blocked`], with a warning each), and the other nodes are computed.
    pub fn run(&mut self, study: &Study, targets: &[usize]) -> Result<(), Error> {
        self.run_studies(&[(study, targets)])
    }

    /// [`Runner::run`] over several studies, each with its targets. With `share`, every pass
    /// first computes what is certain in each study in turn, then gives the bisections left
    /// to other processes this one's core ([`Runner::speculate_on_left_bisections`]), and
    /// only then waits for another process: a process whose study has only another's runs left
    /// goes on with the next study instead of idling (`make paper JOBS=2`). [`Runner::busy`]
    /// names a node left to another process as `study: node` when there are several studies.
    pub fn run_studies(&mut self, studies: &[(&Study, &[usize])]) -> Result<(), Error> {
        let orders: Vec<Vec<usize>> = studies
            .iter()
            .map(|(study, targets)| {
                let all: Vec<usize> = (0..study.nodes.len()).collect();
                study.closure(if targets.is_empty() { &all } else { targets })
            })
            .collect();
        let mut passes: Vec<Pass> = studies
            .iter()
            .map(|(study, _)| Pass::new(study.nodes.len()))
            .collect();
        let mut busy: Vec<Vec<String>> = vec![Vec::new(); studies.len()];
        let mut open: Vec<usize> = (0..studies.len()).collect();
        loop {
            for &s in &open {
                passes[s].waiting = false;
                self.compute_in_order(studies[s].0, &orders[s], &mut passes[s])?;
                busy[s] = std::mem::take(&mut self.busy);
            }
            if !self.share {
                break;
            }
            for &s in &open {
                self.busy = std::mem::take(&mut busy[s]);
                self.speculate_on_left_bisections(
                    studies[s].0,
                    &orders[s],
                    &mut passes[s].outputs,
                )?;
                busy[s] = std::mem::take(&mut self.busy);
            }
            // Stages left because an input they need is another process's: wait for it, then
            // take what it leaves (with two processes, the branches of a shared warm-up).
            open.retain(|&s| passes[s].waiting);
            if open.is_empty() {
                break;
            }
            let held: Vec<std::path::PathBuf> = open
                .iter()
                .flat_map(|&s| passes[s].held.iter().cloned())
                .collect();
            let waits_for: Vec<&str> = open
                .iter()
                .flat_map(|&s| busy[s].iter().map(String::as_str))
                .collect();
            self.wait_for_held(&held, &waits_for.join(", "))?;
        }
        self.busy = if studies.len() == 1 {
            busy.concat()
        } else {
            studies
                .iter()
                .zip(&busy)
                .flat_map(|((study, _), ids)| ids.iter().map(|id| format!("{}: {id}", study.name)))
                .collect()
        };
        self.failed.take().map_or(Ok(()), Err)
    }
}
