//! Runs a study's DAG against the store: computes what is missing, resumes what is partial,
//! reuses what is done. Reports what it does as [`Event`]s; the command line renders them.
//!
//! # Keys: what goes in, what stays out
//!
//! | stage   | in the key (blake3 of canonical JSON)                                      |
//! |---------|----------------------------------------------------------------------------|
//! | all     | `whirl` key version, stage kind, `solver` format version                   |
//! | lattice | the lattice parameters                                                     |
//! | moduli  | the fit parameters, the lattice output's content digest                    |
//! | run     | the whole scene (physics, grid, scheme, guard, diagnostics cadence), the content digest of the initial state (the lattice output, a perturb output, or a checkpoint of another run) |
//! | perturb | the bend, the scene, the input state's content digest                      |
//! | analyze | the analysis version, the window, the run's key and its last step; for a run with markers the mean-flow version and the run's checkpoint cadence |
//! | bisect  | the analysis version, the parameter, bracket, iterations, probe steps and window, the scene, the input state's content digest |
//!
//! Never in a key: paths, times of day, thread counts, verbosity, a run's duration (a run is a
//! trajectory: lengthening it continues it) or its checkpoint cadence. Inputs enter by the
//! digest of their bytes, not by their keys, so a recomputed input with identical bytes changes
//! nothing downstream (early cutoff).

use std::collections::{HashMap, HashSet};

use serde::Serialize;
use serde_json::json;

use crate::flow;
use crate::model::{Model, State};
use crate::scene::Scene;
use crate::stability::{self, StabilityEstimate};
use crate::stages::{self, Outcome};
use crate::store::{
    ArrayData, Checkpoint, Key, LockOptions, LockStatus, Lookup, Remedy, Repair, Store, StoreError,
    TimeSeries,
};
use crate::study::{
    At, BisectDecide, BisectParameter, Bisection, Ending, Node, RunEnd, Study, Task,
};
use crate::Error;

/// The checkpoint cadence (steps) of the run that analyze node `node` reads, if that run's scene
/// has fluid markers: then the analysis also measures the mean flow over the run's checkpoints
/// in its window, and the cadence, which picks those checkpoints, enters its key.
fn mean_flow_cadence(study: &Study, node: &Node) -> Option<u64> {
    let (p, _) = node.input?;
    let run = &study.nodes[p];
    match run.task {
        Task::Run {
            checkpoint_every, ..
        } if run.scene.markers.is_some() => Some(checkpoint_every),
        _ => None,
    }
}

/// Power iterations of the stability estimates of `whirl plan` and `whirl run`: the value
/// converges long before the vector (see [`stability::estimate`]).
pub const STABILITY_ITERATIONS: usize = 40;

/// The key format version: bumped when what goes into keys changes.
pub const KEY_VERSION: u32 = 1;
/// The solver format version: bumped when the numerics change, so old results are not reused.
pub const SOLVER_VERSION: u32 = 2;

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
        /// The outcome: twirling or a steady whirl.
        outcome: Outcome,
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
    /// `whirl run` retries any other run from it (which the guard stops again, or the stability
    /// check refuses at the stopped state, unless its scene changes).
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
    pub probe_keys: Vec<String>,
    /// For a bisect stage not done whose probes the store holds in part: its result as far as
    /// they go (the bracket so far, status "in progress: ..."), as `whirl run` would write it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bisection: Option<serde_json::Value>,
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
    if wanted && matches!(node.task, Task::Run { .. }) {
        node.scene.warnings()
    } else {
        Vec::new()
    }
}

/// The scene as it enters keys and checkpoints: without the switches that are not physics.
fn key_scene(scene: &Scene) -> Scene {
    Scene {
        allow_unstable_dt: false,
        ..scene.clone()
    }
}

/// Refuses (bad input, exit code 2) a run whose dt exceeds the stability estimate at its start
/// state, unless its scene allows it; the message names the stage, the estimate, the stiffest
/// springs and the fix.
fn check_stable_dt(node: &Node, est: &StabilityEstimate, step: u64) -> Result<(), Error> {
    if est.dt_ratio <= 1.0 || node.scene.allow_unstable_dt {
        return Ok(());
    }
    let names: Vec<String> = est
        .stiffest
        .iter()
        .take(3)
        .map(|s| format!("{} ({:.0} %)", s.description, 100.0 * s.energy_share))
        .collect();
    Err(Error::Input(format!(
        "run stage `{}`: dt_s = {:e} s is {:.2} times the estimated largest stable dt {:.3e} s (lambda_max {:.3e} /s at step {step}); the stiffest springs: {}; lower dt_s below {:.3e} s or the stiffness (lattice.axis_stiffness_per_s0, lattice.stiffness_dyne_per_cm), or set allow_unstable_dt = true in the stage's scene to run it anyway (see `whirl plan`)",
        node.id,
        node.scene.dt_s,
        est.dt_ratio,
        est.max_stable_dt_s,
        est.lambda_max_per_s,
        names.join("; "),
        est.max_stable_dt_s,
    )))
}

/// The remaining time of a partial run, for `whirl plan`: `steps` more at `wall_per_step`
/// seconds each, the wall time per step its checkpoints record so far (it varies with the
/// thread count and the machine's load, so an estimate; an `end_at_overwhirling` run may end
/// sooner).
fn remaining_time(wall_per_step: f64, steps: u64) -> String {
    let s = wall_per_step * steps as f64;
    let (value, unit) = if s >= 7200.0 {
        (s / 3600.0, "h")
    } else if s >= 120.0 {
        (s / 60.0, "min")
    } else {
        (s, "s")
    };
    format!(
        ", about {value:.1} {unit} more at the {:.2} ms of wall time per step it has taken (an estimate)",
        1e3 * wall_per_step
    )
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

/// A node's output, as far as later nodes need it.
#[derive(Debug, Clone)]
struct Output {
    key: Key,
    /// The content digest of the result (for runs: of the last step's checkpoint).
    digest: String,
}

/// What a bisect node probes: its node, the start state, and its task (what it varies, how
/// each probe runs).
struct Probe<'n> {
    node: &'n Node,
    initial: &'n State,
    /// The content digest of the input, as a run stage from the same input would have it.
    input_digest: &'n str,
    task: Bisection,
}

impl<'n> Probe<'n> {
    /// The probes of bisect node `node`, from its input state `initial` (content digest
    /// `input_digest`).
    fn of(node: &'n Node, initial: &'n State, input_digest: &'n str) -> Probe<'n> {
        let Task::Bisect(task) = node.task else {
            unreachable!("a bisect node")
        };
        Probe {
            node,
            initial,
            input_digest,
            task,
        }
    }
}

/// One probe's outcome.
#[derive(Debug, Clone, Serialize)]
struct ProbeResult {
    /// The parameter's value.
    value: f64,
    /// `twirling`, `overwhirling`, `undecided`, or `failed` (the guard stopped the run).
    outcome: String,
    /// The guard's message, if it stopped the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<String>,
    /// The analysis of the probe's run (as an analyze stage writes it).
    analysis: serde_json::Value,
    /// The key of the probe's run trajectory.
    run_key: String,
}

impl ProbeResult {
    /// The bend's growth rate over the window (1/s), if the analysis has one.
    fn growth_rate(&self) -> Option<f64> {
        self.analysis["growth_rate_per_s"].as_f64()
    }

    /// The growth rates over the window's halves (1/s), where the analysis has them.
    fn growth_rate_halves(&self) -> [Option<f64>; 2] {
        let halves = &self.analysis["growth_rate_halves_per_s"];
        [halves[0].as_f64(), halves[1].as_f64()]
    }

    /// Whether the bend grows (`Some(true)`) or relaxes over the window, where the window
    /// fixes the sign of its growth rate ([`stages::recorded_growth_sign`]).
    fn grows(&self) -> Option<bool> {
        stages::recorded_growth_sign(&self.analysis)
    }

    /// Whether the probe lies below the boundary (`Some(true)`), above it (`Some(false)`), or
    /// neither (`None`: undecided, failed, or a growth rate whose sign the window does not fix),
    /// as `decide` reads it.
    fn below(&self, decide: BisectDecide) -> Option<bool> {
        match (decide, self.failure.is_some()) {
            (_, true) => None,
            (BisectDecide::Outcome, false) => match self.outcome.as_str() {
                "twirling" => Some(true),
                o => Outcome::left_twirling(o).then_some(false),
            },
            (BisectDecide::GrowthRate, false) => match self.grows() {
                Some(grows) => Some(!grows),
                // Where the window does not fix the sign, a decided outcome does.
                None => self.below(BisectDecide::Outcome),
            },
        }
    }

    /// What the probe is, in the words of `decide`: its outcome, or its growth rate.
    fn describe(&self, decide: BisectDecide) -> String {
        match (decide, self.growth_rate()) {
            (BisectDecide::GrowthRate, Some(sigma)) if self.failure.is_none() => {
                let [first, second] = self
                    .growth_rate_halves()
                    .map(|h| h.map_or("-".to_string(), |h| format!("{h:+.3}")));
                let rates = format!(
                    "growth rate {sigma:+.3} /s, {first} and {second} over the window's halves"
                );
                match self.grows() {
                    Some(grows) => {
                        format!("{} ({rates})", if grows { "growing" } else { "relaxing" })
                    }
                    None => format!(
                        "{} with a growth rate of a sign the window does not fix ({rates})",
                        self.outcome
                    ),
                }
            }
            (BisectDecide::GrowthRate, None) if self.failure.is_none() => format!(
                "{} without a growth rate (fewer than two samples in `window_s`)",
                self.outcome
            ),
            _ => self.outcome.clone(),
        }
    }
}

impl BisectDecide {
    /// What the probes below and above the boundary are.
    fn sides(self) -> [&'static str; 2] {
        match self {
            BisectDecide::Outcome => ["twirling", "overwhirling or whirling"],
            BisectDecide::GrowthRate => [
                "relaxing (growth rate < 0 over the window and both its halves)",
                "growing (growth rate >= 0 over the window and both its halves)",
            ],
        }
    }

    /// What decides a probe that this reading leaves on neither side: a longer run.
    fn longer(self) -> &'static str {
        match self {
            BisectDecide::Outcome => "run longer (`duration_s`)",
            BisectDecide::GrowthRate => "lengthen the window (`window_s` and `duration_s`)",
        }
    }
}

/// How a bisection stands: its probes so far, in the order probed; the indices of the probes
/// below and above the boundary once the ends straddle it (the bracket so far); and either its
/// status, when it has ended, or the value of the probe it needs next and the store does not
/// hold.
struct Walk {
    probes: Vec<ProbeResult>,
    sides: Option<[usize; 2]>,
    end: Result<String, f64>,
}

/// The bisection of `task`'s parameter over its bracket: both ends (low must lie below the
/// boundary, high above, as its `decide` reads a probe: [`ProbeResult::below`]), then
/// `iterations` midpoints, keeping the probe below at the low end and the one above at the high
/// end. It ends early, saying why, when an end lies on the wrong side or a probe on neither
/// (undecided, its run too short to tell, or its window too short to fix its growth rate's
/// sign; failed, the guard stopped it). `get` gives the probe
/// at a value: runs it (`whirl run`), or reads it from the store, `None` when not there
/// (`whirl plan`).
fn walk(
    task: Bisection,
    mut get: impl FnMut(f64) -> Result<Option<ProbeResult>, Error>,
) -> Result<Walk, Error> {
    let Bisection {
        parameter,
        bracket,
        iterations,
        decide,
        ..
    } = task;
    let name = parameter.name();
    let [below, above] = decide.sides();
    let longer = decide.longer();
    let mut probes = Vec::new();
    for value in bracket {
        match get(value)? {
            Some(p) => probes.push(p),
            None => {
                return Ok(Walk {
                    probes,
                    sides: None,
                    end: Err(value),
                })
            }
        }
    }
    let ends = [
        ("low", true, below, "lower"),
        ("high", false, above, "raise"),
    ];
    for (i, (end, is_below, side, fix)) in ends.into_iter().enumerate() {
        if probes[i].below(decide) != Some(is_below) {
            let status = format!(
                "the {end} end {name} = {:e} is {}, not {side}: {fix} it or {longer}",
                bracket[i],
                probes[i].describe(decide)
            );
            return Ok(Walk {
                probes,
                sides: None,
                end: Ok(status),
            });
        }
    }
    let (mut low, mut high) = (0, 1);
    let mut status = "bracketed".to_string();
    for _ in 0..iterations {
        let mid = 0.5 * (probes[low].value + probes[high].value);
        let Some(p) = get(mid)? else {
            return Ok(Walk {
                probes,
                sides: Some([low, high]),
                end: Err(mid),
            });
        };
        let side = p.below(decide);
        let what = p.describe(decide);
        probes.push(p);
        match side {
            Some(true) => low = probes.len() - 1,
            Some(false) => high = probes.len() - 1,
            None => {
                status = format!(
                    "stopped: {name} = {mid:e} is {what}; the boundary lies between the decided probes around it; {longer} to narrow it"
                );
                break;
            }
        }
    }
    Ok(Walk {
        probes,
        sides: Some([low, high]),
        end: Ok(status),
    })
}

/// The probes bisection `task` needs after the one at `next` that its walk `w` waits for:
/// while at its ends, the high end (after the low one) and the first midpoint; then the
/// midpoints of both halves `next` splits the bracket so far into (which one it needs depends
/// on `next`'s side), none when `next` is its last midpoint. The values are the exact floats
/// [`walk`] computes, so the probes' keys are the ones it will look for.
fn after_next(task: Bisection, w: &Walk, next: f64) -> Vec<f64> {
    let [low, high] = task.bracket;
    let Some([lo, hi]) = w.sides else {
        let first_mid = 0.5 * (low + high);
        return if next == low {
            vec![high, first_mid]
        } else {
            vec![first_mid]
        };
    };
    // Midpoints so far: every probe after the two ends.
    if w.probes.len() - 2 + 1 >= task.iterations as usize {
        return Vec::new();
    }
    let (a, b) = (w.probes[lo].value, w.probes[hi].value);
    vec![0.5 * (a + next), 0.5 * (next + b)]
}

/// A bisection as far as the store holds it ([`Runner::stored_bisection`]): the run keys of
/// its probes (the last one's run not yet at its end when the walk is pending), the walk, and
/// the bisect node's task.
struct StoredBisection {
    keys: Vec<Key>,
    walk: Walk,
    task: Bisection,
    /// What its result would be now ([`bisect_result`]): the final one when every probe it
    /// needs is in the store, else the bracket so far with status "in progress: ...".
    result: serde_json::Value,
}

/// The id of bisect node `bisect`'s probe at `value` of `parameter`, e.g.
/// `critical[scene.motor_force_dyne=1.5e-11]`: in progress lines and the report's runs table.
pub fn probe_id(bisect: &str, parameter: BisectParameter, value: f64) -> String {
    format!("{bisect}[{}={value:e}]", parameter.name())
}

/// A bisect stage's result: every probe of `walk`, its bracket (the probe below the boundary,
/// the probe above) if the ends straddled it, what decided the sides, and `status`. Also what
/// `whirl plan` and the report show of a bisection in progress (the bracket so far).
fn bisect_result(probe: &Probe, walk: &Walk, status: &str) -> Checkpoint {
    let freq = |p: &ProbeResult| p.analysis["motor_frequency_hz"].as_f64();
    let bracket = walk
        .sides
        .map(|[lo, hi]| [&walk.probes[lo], &walk.probes[hi]]);
    Checkpoint::new(json!({
        "parameter": probe.task.parameter,
        "decide": probe.task.decide,
        "requested_bracket": probe.task.bracket,
        "status": status,
        "bracket": bracket.map(|[lo, hi]| [lo.value, hi.value]),
        "frequency_bracket_hz": bracket.map(|[lo, hi]| [freq(lo), freq(hi)]),
        "probes": walk.probes,
        "window_s": probe.task.window_s,
        "run_steps": probe.task.end.steps,
        "run_s": probe.task.end.steps as f64 * probe.node.scene.dt_s,
    }))
    .with(
        "values",
        ArrayData::f64_1d(walk.probes.iter().map(|p| p.value).collect()),
    )
}

/// Where [`Runner::advance`] brought a trajectory.
enum Reached {
    /// The target step, with its checkpoint's content digest.
    Target(String),
    /// The guard stopped a run whose scene allows an unstable dt, at this last good step
    /// (just now or in an earlier session): its recorded outcome.
    Stopped(u64),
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
    /// Threads of the fluid solve of each run (1 or 2); default [`crate::fluid::default_threads`].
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
}

/// The fields of a run's end rule in the key of a stage that reads where the run ends (analyze,
/// bisect), beside its `steps`: absent for the defaults, so keys made before a field existed
/// stay as they were.
fn end_fields(fields: &mut serde_json::Value, end: &RunEnd) {
    if end.end_at_overwhirling {
        fields["end_at_overwhirling"] = json!(true);
    }
    if let Some(u) = end.until_decided {
        fields["until_decided"] = json!(u);
    }
}

fn key_of(value: serde_json::Value) -> Result<Key, Error> {
    Ok(Key::of(
        &json!({"whirl": KEY_VERSION, "solver": SOLVER_VERSION, "what": value}),
    )?)
}

/// The key of a run trajectory of `scene` from the state with content digest `initial`: the same
/// for a run stage and a bisect probe, so they share trajectories.
fn run_key(scene: &Scene, initial: Option<&str>) -> Result<Key, Error> {
    let mut fields = json!({"kind": "run", "scene": key_scene(scene), "initial": initial});
    if let Some(revision) = scene.integrator.revision() {
        fields["integrator_revision"] = revision.into();
    }
    key_of(fields)
}

/// Where a run ending by `end` on the trajectory `key` ends, as far as the store knows, and why
/// ([`RunEnd::end_of`] on its stored series): without a series to look at (none yet, or a
/// damaged one, which resuming repairs), [`RunEnd::last_step`].
fn end_step(store: &Store, key: &Key, end: &RunEnd) -> Result<(u64, Ending), Error> {
    if !end.ends_at_overwhirling() {
        return Ok((end.steps, Ending::Duration));
    }
    match store.trajectory(key).series(Some(end.last_step())) {
        Ok(series) => Ok(end.end_of(&series)),
        // A damaged series tells nothing; resuming repairs it and meets the end again.
        Err(StoreError::Corrupt(_)) => Ok(end.end_of(&TimeSeries::new(stages::series_names())?)),
        Err(e) => Err(e.into()),
    }
}

/// How run node `node` ends.
fn node_end(node: &Node) -> RunEnd {
    let Task::Run { end, .. } = node.task else {
        unreachable!("a run node")
    };
    end
}

/// The step run node `node` (trajectory `key`) ends at, as far as the store knows, and why
/// ([`end_step`]).
pub(crate) fn run_end(store: &Store, node: &Node, key: &Key) -> Result<(u64, Ending), Error> {
    end_step(store, key, &node_end(node))
}

/// Where finished run node `node` (trajectory `key`) ends ([`run_end`]), why, and its stored
/// series up to there, read once: what the stages that read a finished run (analyze, a
/// bisection's probes) need. Fails with [`StoreError::Corrupt`] if the series is damaged.
fn ended_series(store: &Store, node: &Node, key: &Key) -> Result<(u64, Ending, TimeSeries), Error> {
    let end = node_end(node);
    let mut series = store.trajectory(key).series(Some(end.last_step()))?;
    let (last, ending) = end.end_of(&series);
    series.truncate_after(last);
    Ok((last, ending, series))
}

/// The analysis of a run that ended as `ending` ([`stages::analyze`]), with why it ended there.
fn run_analysis(
    series: &TimeSeries,
    window_s: [f64; 2],
    ending: Ending,
) -> Result<Checkpoint, Error> {
    let mut analysis = stages::analyze(series, window_s)?;
    analysis.attrs["ending"] = json!(ending);
    Ok(analysis)
}

/// The steps at which a run of `steps` steps saves a checkpoint, and must: every
/// `checkpoint_every`, and the last.
fn is_checkpoint_step(step: u64, steps: u64, checkpoint_every: u64) -> bool {
    step == steps || step % checkpoint_every == 0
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
            threads: crate::fluid::default_threads(),
            share: false,
            busy: Vec::new(),
            speculate: false,
            reads: Vec::new(),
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
        let all: Vec<usize> = (0..study.nodes.len()).collect();
        let order = study.closure(if targets.is_empty() { &all } else { targets });
        let outputs = self.compute_in_order(study, &order)?;
        if self.share {
            self.speculate_on_left_bisections(study, &order, outputs)?;
        }
        Ok(())
    }

    /// With `share`, once nothing certain is left to compute: each bisect node of `order` left
    /// because another process computes its next probe gets this process's core for the probes
    /// it may need after that one ([`Runner::bisect`]); a bisection whose walk ends here is
    /// done here, the others stay in [`Runner::busy`]. On two cores this takes a bisection's wall time to
    /// about 2/3 (an estimate: the probe run beside the awaited one is the one needed next
    /// half the time).
    fn speculate_on_left_bisections(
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
    fn compute_in_order(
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
                Err(e) => return Err(e),
            }
        }
        Ok(outputs)
    }

    /// The key of node `i`, given its input's output.
    fn key(study: &Study, i: usize, input: Option<(&Output, String)>) -> Result<Key, Error> {
        let node = &study.nodes[i];
        let input_digest = input.as_ref().map(|(_, d)| d.clone());
        match &node.task {
            Task::Lattice => key_of(json!({"kind": "lattice", "lattice": node.scene.lattice})),
            Task::Moduli(p) => key_of(json!({"kind": "moduli", "fit": p, "input": input_digest})),
            Task::Run { .. } => run_key(&node.scene, input_digest.as_deref()),
            Task::Bisect(b) => {
                let mut fields = json!({
                    "kind": "bisect",
                    "analysis": stages::ANALYSIS_VERSION,
                    "parameter": b.parameter,
                    "bracket": b.bracket,
                    "iterations": b.iterations,
                    "steps": b.end.steps,
                    "window_s": b.window_s,
                    "scene": key_scene(&node.scene),
                    "input": input_digest,
                });
                end_fields(&mut fields, &b.end);
                // Absent for the default, so outcome bisections keep the keys they had.
                if b.decide == BisectDecide::GrowthRate {
                    fields["decide"] = json!(b.decide);
                    fields["growth_sign"] = json!(stages::GROWTH_SIGN_VERSION);
                }
                key_of(fields)
            }
            Task::Perturb { bend_per_nm } => key_of(
                json!({"kind": "perturb", "bend_per_nm": bend_per_nm, "scene": key_scene(&node.scene), "input": input_digest}),
            ),
            Task::Analyze { window_s } => {
                let (out, _) = input.expect("analyze has an input");
                let end = node_end(&study.nodes[node.input.expect("checked").0]);
                let mut fields = json!({"kind": "analyze", "analysis": stages::ANALYSIS_VERSION, "window_s": window_s, "run": out.key.as_str(), "steps": end.steps});
                end_fields(&mut fields, &end);
                if let Some(every) = mean_flow_cadence(study, node) {
                    fields["mean_flow"] =
                        json!({"version": flow::MEAN_FLOW_VERSION, "checkpoint_every": every});
                }
                key_of(fields)
            }
        }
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
                    None => analysis,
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
    fn input_step(&self, input: &Node, key: &Key, at: At) -> Result<u64, Error> {
        match at {
            At::Step(s) => Ok(s),
            At::Result => Ok(run_end(self.store, input, key)?.0),
        }
    }

    /// The state node `consumer` starts from: from a lattice, the initial state of the
    /// consumer's own scene (with its initial bend); a perturb's result; or a run's checkpoint.
    fn input_state(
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

    /// The checkpoint at `step` of run node `p` (with output `out`), computing it from the
    /// latest verified checkpoint before it if it is not saved.
    fn run_checkpoint(
        &mut self,
        study: &Study,
        p: usize,
        out: &Output,
        step: u64,
    ) -> Result<Checkpoint, Error> {
        let traj = self.store.trajectory(&out.key);
        if let Ok(cp) = traj.load(step) {
            return Ok(cp);
        }
        let node = &study.nodes[p];
        let Task::Run {
            checkpoint_every, ..
        } = node.task
        else {
            unreachable!("a run")
        };
        let (q, _) = node.input.expect("runs have inputs");
        let q_out = self.output_of(study, q)?;
        let initial = self.input_state(study, node, &q_out)?;
        match self.advance(node, &out.key, initial, step, checkpoint_every)? {
            Reached::Target(_) if traj.load(step).is_err() => {
                let (end, ending) = run_end(self.store, node, &out.key)?;
                Err(Error::Input(format!(
                    "step {step} of `{}` cannot be reached: the run {}; start from an earlier step, or change how `{}` ends (`end_at_overwhirling`, `until_decided`)",
                    node.id,
                    node_end(node).why(end, ending, node.scene.dt_s),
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

    /// Recomputes (or finds) the output of node `q` from scratch, for a deep restart.
    fn output_of(&mut self, study: &Study, q: usize) -> Result<Output, Error> {
        let outputs = self.compute_in_order(study, &study.closure(&[q]))?;
        outputs[q].clone().ok_or_else(|| {
            Error::Input(format!(
                "`{}` cannot be computed: a run it needs was stopped by the guard",
                study.nodes[q].id
            ))
        })
    }

    /// Brings the trajectory `key` of run `node` to step `target`: resumes from the latest
    /// verified checkpoint at or before it (or from `initial`), integrates, samples the
    /// diagnostics, saves checkpoints; returns the content digest of the checkpoint at `target`.
    ///
    /// A fresh trajectory's step-0 checkpoint records the stability estimate at its start state.
    /// When the guard stops the run, the last good state is saved with the series up to it and
    /// the stop ([`stages::StopAttrs`]) in its checkpoint; then a run whose scene allows an
    /// unstable dt returns [`Reached::Stopped`] (and does so again, without stepping, when it
    /// resumes from that checkpoint), any other run fails with the guard's error.
    ///
    /// A run that ends at overwhirling stops at its first overwhirled sample at or before
    /// `target` ([`end_step`]), saving its checkpoint there, and returns that checkpoint's digest.
    ///
    /// A stored trajectory is reused only if every group up to `target` verifies
    /// ([`crate::store::Trajectory::check`]); otherwise each damaged group is repaired as its
    /// [`Remedy`] says (the same words `whirl verify` prints), which ends bitwise equal to an
    /// undamaged run.
    fn advance(
        &mut self,
        node: &Node,
        key: &Key,
        initial: State,
        target: u64,
        checkpoint_every: u64,
    ) -> Result<Reached, Error> {
        let traj = self.store.trajectory(key);
        let target = target.min(run_end(self.store, node, key)?.0);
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
                        self.integrate(node, key, initial.clone(), step, checkpoint_every)?
                    {
                        return Ok(Reached::Stopped(s));
                    }
                }
            }
        }
        self.integrate(node, key, initial, target, checkpoint_every)
    }

    /// Integrates the trajectory `key` of run `node` to step `target` (already [`end_step`]),
    /// under its lock: repairs the entry's metadata ([`crate::store::Trajectory::create`]),
    /// resumes ([`crate::store::Trajectory::resume`]) and steps, as [`Runner::advance`] says.
    fn integrate(
        &mut self,
        node: &Node,
        key: &Key,
        initial: State,
        mut target: u64,
        checkpoint_every: u64,
    ) -> Result<Reached, Error> {
        let traj = self.store.trajectory(key);
        let end = node_end(node);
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
        let mut model = Model::with_threads(&node.scene, self.threads)?;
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
        // tip heights and bend angles stored up to the resume step, then each new sample's.
        let mut decision_series = match (&resume.from, end.until_decided) {
            (Some((step, _)), Some(_)) => {
                let stored = traj.series(Some(*step))?;
                let col = |name| stored.column(name).unwrap_or(&[]).to_vec();
                (col("tip_height_nm"), col("bend_angle_deg"))
            }
            _ => (Vec::new(), Vec::new()),
        };
        for w in node.scene.warnings() {
            self.emit(Event::Warning(format!("run stage `{}`: {w}", node.id)));
        }
        // Refuse a dt beyond the stability estimate before anything is written.
        let est = stability::estimate(&model, &state, STABILITY_ITERATIONS)?;
        if let Err(e) = check_stable_dt(node, &est, state.step) {
            lock.release()?;
            return Err(e);
        }
        if est.dt_ratio > 1.0 {
            self.emit(Event::Warning(format!(
                "run stage `{}`: dt_s = {:e} s is {:.2} times the estimated largest stable dt {:.3e} s; running anyway (allow_unstable_dt = true); the guard stops it if it blows up, and the stop is its recorded outcome",
                node.id, node.scene.dt_s, est.dt_ratio, est.max_stable_dt_s
            )));
        }
        // The step-0 checkpoint carries the estimate at the start state (also when a stop at
        // step 0 rewrites it).
        let start_stability = (state.step == 0).then(|| stages::StabilityAttrs::new(&est));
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
            let sample = crate::diagnostics::sample(&model, &mut state);
            rows.push(0, 0.0, &sample.values()[2..])?;
            decision_series.0.push(sample.tip_height_nm);
            decision_series.1.push(sample.bend_angle_deg);
            if end.ends_at_overwhirling() && stages::overwhirled(sample.tip_height_nm) {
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
        let every = node.scene.sample_every();
        let mut last_beat = std::time::Instant::now();
        // The step of the last checkpoint saved or resumed from: the current state, if equal.
        let mut saved = state.step;
        while state.step < target {
            if let Some(signal) = crate::interrupt::requested() {
                // Stop cleanly at this step boundary: save the state and the series rows since
                // the last save, so that rerunning continues from here with nothing lost.
                if saved != state.step {
                    let cp = stages::state_to_checkpoint(&state, &attrs(&state));
                    traj.save(&lock, state.step, &cp, &rows)?;
                }
                lock.release()?;
                return Err(Error::Interrupted {
                    signal,
                    stage: Some(node.id.clone()),
                    step: state.step,
                });
            }
            if let Err(e) = model.step(&mut state) {
                // Keep what was computed: the series up to the failure and the last good state,
                // with what stopped it.
                let stop = stages::StopAttrs::new(target, &e);
                let cp = stages::state_to_checkpoint(
                    &state,
                    &stages::StateAttrs {
                        stopped: Some(stop.clone()),
                        ..attrs(&state)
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
            self.steps_executed += 1;
            if state.step % every == 0 {
                let sample = crate::diagnostics::sample(&model, &mut state);
                rows.push(state.step, state.time, &sample.values()[2..])?;
                self.emit(Event::Progress {
                    node: node.id.clone(),
                    step: state.step,
                    total: target,
                    time: state.time,
                });
                if end.until_decided.is_some() {
                    decision_series.0.push(sample.tip_height_nm);
                    decision_series.1.push(sample.bend_angle_deg);
                }
                if end.ends_at_overwhirling() && stages::overwhirled(sample.tip_height_nm) {
                    // The outcome is decided: end here, with a checkpoint at this step.
                    self.emit(Event::Overwhirled {
                        node: node.id.clone(),
                        step: state.step,
                        total: target,
                        time: state.time,
                    });
                    target = state.step;
                } else if let Some(Ending::Decided { outcome }) =
                    end.decide(state.step, &decision_series.0, &decision_series.1)
                {
                    // `until_decided`: end at this decision point, with a checkpoint here.
                    self.emit(Event::Decided {
                        node: node.id.clone(),
                        step: state.step,
                        outcome,
                        time: state.time,
                    });
                    target = state.step;
                }
            }
            if is_checkpoint_step(state.step, target, checkpoint_every) {
                let cp = stages::state_to_checkpoint(&state, &attrs(&state));
                traj.save(&lock, state.step, &cp, &rows)?;
                rows.clear();
                saved = state.step;
            }
            if last_beat.elapsed().as_secs() >= 60 {
                lock.heartbeat()?;
                last_beat = std::time::Instant::now();
            }
        }
        lock.release()?;
        self.computed += 1;
        self.emit(Event::Done {
            node: node.id.clone(),
        });
        Ok(Reached::Target(traj.load(target)?.content_digest()))
    }

    /// Bisects the boundary in the probe's parameter ([`walk`]), running each probe to its end.
    ///
    /// While speculating ([`Runner::speculate_on_left_bisections`]), a probe another process
    /// holds does not fail the bisection at once: this process runs, one after the other, the
    /// probes the bisection may need after it ([`after_next`]) that it has not yet run or
    /// found here, replaying the walk after each (the other process may have finished its
    /// probe meanwhile); when none is left, the held probe's error is returned (the node stays
    /// left to the other process).
    fn bisect(&mut self, probe: &Probe) -> Result<Checkpoint, Error> {
        let mut tried: HashSet<u64> = HashSet::new();
        loop {
            let speculate = self.speculate;
            let mut held = None;
            let w = walk(probe.task, |value| match self.probe(probe, value) {
                Err(e @ Error::Store(StoreError::Locked { .. })) if speculate => {
                    held = Some(e);
                    Ok(None)
                }
                r => r.map(Some),
            })?;
            let next = match &w.end {
                Ok(status) => return Ok(bisect_result(probe, &w, status)),
                Err(next) => *next,
            };
            let held = held.expect("a probe is missing only while speculating, when held");
            let parameter = probe.task.parameter;
            let Some(value) = after_next(probe.task, &w, next)
                .into_iter()
                .find(|v| tried.insert(v.to_bits()))
            else {
                return Err(held);
            };
            self.emit(Event::Speculating {
                node: probe.node.id.clone(),
                waits_for: probe_id(&probe.node.id, parameter, next),
                probe: probe_id(&probe.node.id, parameter, value),
            });
            match self.probe(probe, value) {
                Ok(_) | Err(Error::Store(StoreError::Locked { .. })) => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// The run of a bisection's probe at `value`: its node, its key (the one a run stage of
    /// that scene and start state would have, so trajectories are shared) and its start state:
    /// the bisect's input (motor force), or that state bent as a perturb stage would (bend).
    fn probe_run(probe: &Probe, value: f64) -> Result<(Node, Key, State), Error> {
        let node = probe.node;
        let mut scene = node.scene.clone();
        let (state, digest) = match probe.task.parameter {
            BisectParameter::MotorForce => {
                scene.motor_force_dyne = value;
                (probe.initial.clone(), probe.input_digest.to_string())
            }
            BisectParameter::Bend => {
                let bent = stages::perturb(&Model::new(&node.scene)?, probe.initial, value);
                let digest = stages::state_to_checkpoint(&bent, &Self::attrs(node, &bent, 0.0))
                    .content_digest();
                (bent, digest)
            }
        };
        scene.validate()?;
        let key = run_key(&scene, Some(&digest))?;
        let run = Node {
            id: probe_id(&node.id, probe.task.parameter, value),
            stage: node.stage.clone(),
            kind: crate::study::StageKind::Run,
            scene,
            task: Task::Run {
                end: probe.task.end,
                checkpoint_every: probe.task.checkpoint_every,
            },
            input: None,
        };
        Ok((run, key, state))
    }

    /// One probe of a bisection: the run at `value` (in the store under a run's key), run to
    /// its end, analysed.
    fn probe(&mut self, probe: &Probe, value: f64) -> Result<ProbeResult, Error> {
        let (run, key, state) = Self::probe_run(probe, value)?;
        let failure = match self.advance(
            &run,
            &key,
            state,
            probe.task.end.last_step(),
            probe.task.checkpoint_every,
        ) {
            Ok(Reached::Target(_)) => None,
            Ok(Reached::Stopped(step)) => Some(format!("stopped by the guard at step {step}")),
            Err(Error::Step(e)) => Some(e.to_string()),
            Err(e) => return Err(e),
        };
        let (_, ending, series) = ended_series(self.store, &run, &key)?;
        Self::analysed_probe(probe, value, &key, &series, ending, failure)
    }

    /// The probe at `value` from the `series` of its run (trajectory `key`) up to its end, or
    /// to where the guard stopped it (`failure`).
    fn analysed_probe(
        probe: &Probe,
        value: f64,
        key: &Key,
        series: &TimeSeries,
        ending: Ending,
        failure: Option<String>,
    ) -> Result<ProbeResult, Error> {
        let analysis = run_analysis(series, probe.task.window_s, ending)?.attrs;
        Ok(ProbeResult {
            value,
            outcome: match &failure {
                Some(_) => "failed".to_string(),
                None => analysis["outcome"]
                    .as_str()
                    .unwrap_or("undecided")
                    .to_string(),
            },
            failure,
            analysis,
            run_key: key.as_str().to_string(),
        })
    }

    /// How far the store holds bisect node `node`'s probes, computing nothing: the bisection
    /// replayed on the probes whose runs have reached their end, up to the first that has not
    /// (a probe the guard stopped counts as not at its end; `whirl run` records it as failed).
    /// `None` when its input state is not in the store.
    fn stored_bisection(
        &self,
        study: &Study,
        node: &Node,
        input: &Output,
        input_digest: &str,
    ) -> Result<Option<StoredBisection>, Error> {
        let Some(initial) = self.stored_start_state(study, node, input)? else {
            return Ok(None);
        };
        let probe = Probe::of(node, &initial, input_digest);
        let mut keys = Vec::new();
        let walk = walk(probe.task, |value| {
            let (run, key, _) = Self::probe_run(&probe, value)?;
            keys.push(key.clone());
            // The series read once, for where the run ends and for its analysis; a damaged
            // one counts as not at its end: resuming the bisection repairs it.
            let (end, ending, series) = match ended_series(self.store, &run, &key) {
                Ok(ended) => ended,
                Err(Error::Store(StoreError::Corrupt(_))) => return Ok(None),
                Err(e) => return Err(e),
            };
            if self.store.trajectory(&key).load(end).is_err() {
                return Ok(None);
            }
            Self::analysed_probe(&probe, value, &key, &series, ending, None).map(Some)
        })?;
        let status = match &walk.end {
            Ok(status) => status.clone(),
            Err(next) => format!(
                "in progress: {} probe(s) run to their end; the next at {} = {next:e}",
                walk.probes.len(),
                probe.task.parameter.name()
            ),
        };
        let result = bisect_result(&probe, &walk, &status).attrs;
        Ok(Some(StoredBisection {
            keys,
            walk,
            task: probe.task,
            result,
        }))
    }

    fn attrs(node: &Node, state: &State, wall_s: f64) -> stages::StateAttrs {
        stages::StateAttrs::new(&node.id, &key_scene(&node.scene), state, wall_s)
    }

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

    /// The start state of run `node` if its input `out` is in the store (never computing).
    fn stored_start_state(
        &self,
        study: &Study,
        node: &Node,
        out: &Output,
    ) -> Result<Option<State>, Error> {
        let (p, at) = node.input.expect("runs have inputs");
        let input = &study.nodes[p];
        let cp = match (&input.task, at) {
            (Task::Lattice, _) => return Ok(Some(Model::new(&node.scene)?.initial_state())),
            (Task::Run { .. }, at) => {
                let step = self.input_step(input, &out.key, at)?;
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
            if !with_stability || !matches!(node.task, Task::Run { .. }) {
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
            let input = match node.input {
                None => Some(None),
                Some((p, at)) => match &outputs[p] {
                    None => None,
                    Some(out) => {
                        let digest = match (at, &study.nodes[p].task) {
                            (At::Step(s), Task::Run { .. }) => self
                                .store
                                .trajectory(&out.key)
                                .load(s)
                                .ok()
                                .map(|cp| cp.content_digest()),
                            _ => Some(out.digest.clone()),
                        };
                        digest.map(|d| Some((out.clone(), d)))
                    }
                },
            };
            let Some(input) = input else {
                let p = node.input.expect("a node without an input has one").0;
                let why = match &rows[p].state {
                    NodeState::Stopped { .. } => format!(
                        "waits for its input `{}`, which the guard stopped",
                        study.nodes[p].id
                    ),
                    _ => "waits for its input".to_string(),
                };
                rows.push(PlanRow {
                    node: node.id.clone(),
                    kind: node.kind.name().into(),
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
                Task::Run { end: run, .. } => {
                    let steps = run.last_step();
                    let traj = self.store.trajectory(&key);
                    let (last, ending) = run_end(self.store, node, &key)?;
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
                        if matches!(node.task, Task::Bisect(_)) {
                            probe_keys = cp.attrs["probes"]
                                .as_array()
                                .into_iter()
                                .flatten()
                                .filter_map(|p| p["run_key"].as_str().map(str::to_string))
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
            if let (Task::Bisect(_), NodeState::Missing, Some((out, digest))) =
                (&node.task, &state, &input)
            {
                if let Some(b) = self.stored_bisection(study, node, out, digest)? {
                    probe_keys = b.keys.iter().map(|k| k.as_str().to_string()).collect();
                    bisection_why = self.bisection_why(&b)?;
                    bisection = (!b.walk.probes.is_empty()).then_some(b.result);
                }
            }
            let why = match &state {
                NodeState::Done => match (end, &node.task) {
                    (Some((e, ending)), Task::Run { end: run, .. })
                        if ending != Ending::Duration =>
                    {
                        format!("done: {}", run.why(e, ending, node.scene.dt_s))
                    }
                    _ => "done: reused".to_string(),
                },
                NodeState::Partial { step, total } => {
                    self.partial_why(&key, *step, *total, wall_per_step)?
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
                kind: node.kind.name().into(),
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
    /// the time its rest takes at `wall_per_step`, when known (an estimate).
    fn partial_why(
        &self,
        key: &Key,
        step: u64,
        total: u64,
        wall_per_step: Option<f64>,
    ) -> Result<String, Error> {
        let rest = wall_per_step.map_or(String::new(), |w| remaining_time(w, total - step));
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

    /// Why bisect node `node`, not done, is where `b` says: its probes in the store and the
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
            .map(|p| format!("{:e} {}", p.value, p.describe(decide)))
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
                        self.partial_why(key, step, steps, wall)?
                    }
                    _ => "not started".to_string(),
                };
                format!(
                    "in progress: {held}; the next, at {} = {next:e}: {state}",
                    parameter.name()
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
            .flat_map(|r| r.key.into_iter().chain(r.probe_keys))
            .filter_map(|k| k.parse().ok())
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A probe with `outcome`, growth rate `growth_rate` over the window and the same over
    /// each of its halves, and `failure`.
    fn probe(outcome: &str, growth_rate: Option<f64>, failure: Option<&str>) -> ProbeResult {
        with_halves(outcome, growth_rate, [growth_rate; 2], failure)
    }

    fn with_halves(
        outcome: &str,
        growth_rate: Option<f64>,
        halves: [Option<f64>; 2],
        failure: Option<&str>,
    ) -> ProbeResult {
        ProbeResult {
            value: 1e-12,
            outcome: outcome.to_string(),
            failure: failure.map(str::to_string),
            analysis: json!({ "growth_rate_per_s": growth_rate, "growth_rate_halves_per_s": halves }),
            run_key: String::new(),
        }
    }

    #[test]
    fn a_probe_side_is_its_outcome_or_the_sign_of_its_growth_rate() {
        let (by_outcome, by_rate) = (BisectDecide::Outcome, BisectDecide::GrowthRate);
        // An undecided run whose bend relaxes, or grows: no side by its outcome, one by its rate.
        let relaxing = probe("undecided", Some(-0.2), None);
        let growing = probe("undecided", Some(0.1), None);
        assert_eq!(relaxing.below(by_outcome), None);
        assert_eq!(relaxing.below(by_rate), Some(true));
        assert_eq!(growing.below(by_rate), Some(false));
        assert_eq!(
            probe("undecided", Some(0.0), None).below(by_rate),
            Some(false)
        );
        assert!(relaxing.describe(by_rate).contains(
            "relaxing (growth rate -0.200 /s, -0.200 and -0.200 over the window's halves)"
        ));
        // A rate whose halves have the other sign (the 0.877 c_c probe of the paper's scene),
        // or only one of them: the window does not fix its sign, so no side.
        let sawtooth = with_halves(
            "undecided",
            Some(0.0365),
            [Some(-0.0147), Some(-0.0131)],
            None,
        );
        assert_eq!(sawtooth.below(by_rate), None);
        assert!(sawtooth
            .describe(by_rate)
            .starts_with("undecided with a growth rate of a sign the window does not fix (growth rate +0.036 /s, -0.015 and -0.013"));
        let one_half = with_halves("undecided", Some(0.05), [Some(0.07), Some(-0.01)], None);
        assert_eq!(one_half.below(by_rate), None);
        // ... unless its outcome is decided: overwhirling puts it above, twirling below (the
        // 0.605 c_c case of the paper's scene: the bend relaxes to the small whirl's floor,
        // -0.483 and +0.011 /s over the halves of 2-10 s).
        let overwhirled = with_halves("overwhirling", Some(0.05), [Some(0.07), Some(-0.01)], None);
        assert_eq!(overwhirled.below(by_rate), Some(false));
        let twirled = with_halves("twirling", Some(-0.219), [Some(-0.483), Some(0.011)], None);
        assert_eq!(twirled.below(by_rate), Some(true));
        let whirled = with_halves("whirling", Some(0.01), [Some(0.02), Some(-0.01)], None);
        assert_eq!(whirled.below(by_rate), Some(false));
        // By the outcome: twirling below, overwhirling or a steady whirl above.
        assert_eq!(
            probe("twirling", Some(0.1), None).below(by_outcome),
            Some(true)
        );
        assert_eq!(probe("whirling", None, None).below(by_outcome), Some(false));
        assert_eq!(
            probe("overwhirling", None, None).below(by_outcome),
            Some(false)
        );
        // Without a rate (the run overwhirled before its window) an overwhirled probe grew.
        assert_eq!(
            probe("overwhirling", None, None).below(by_rate),
            Some(false)
        );
        assert_eq!(probe("undecided", None, None).below(by_rate), None);
        // A run the guard stopped lies on no side, whatever its analysis says.
        let failed = probe("failed", Some(-0.2), Some("stopped by the guard at step 7"));
        assert_eq!(failed.below(by_rate), None);
        assert_eq!(failed.below(by_outcome), None);
        assert_eq!(failed.describe(by_rate), "failed");
    }

    #[test]
    fn the_probes_after_the_awaited_one_are_both_halves_midpoints_until_the_last_iteration() {
        let task = |iterations| Bisection {
            parameter: BisectParameter::MotorForce,
            bracket: [1.0, 2.0],
            iterations,
            decide: BisectDecide::Outcome,
            end: RunEnd {
                steps: 10,
                end_at_overwhirling: true,
                until_decided: None,
            },
            checkpoint_every: 10,
            window_s: [2.0, 6.0],
        };
        let at = |probes: &[f64], sides| Walk {
            probes: probes
                .iter()
                .map(|&value| ProbeResult {
                    value,
                    ..probe("twirling", None, None)
                })
                .collect(),
            sides,
            end: Ok(String::new()),
        };
        // Awaiting the low end: the high end, then the first midpoint; the high end: the midpoint.
        assert_eq!(after_next(task(3), &at(&[], None), 1.0), [2.0, 1.5]);
        assert_eq!(after_next(task(3), &at(&[1.0], None), 2.0), [1.5]);
        // Awaiting a midpoint: the midpoints of [low, it] and [it, high], as `walk` computes them.
        let w = at(&[1.0, 2.0, 1.5], Some([2, 1]));
        assert_eq!(
            after_next(task(3), &w, 1.75),
            [0.5 * (1.5 + 1.75), 0.5 * (1.75 + 2.0)]
        );
        // ... none after the last one.
        assert!(after_next(task(2), &w, 1.75).is_empty());
    }

    #[test]
    fn a_growth_rate_bisection_stops_at_a_probe_whose_window_does_not_fix_the_sign() {
        let task = Bisection {
            parameter: BisectParameter::MotorForce,
            bracket: [1.0, 2.0],
            iterations: 3,
            decide: BisectDecide::GrowthRate,
            end: RunEnd {
                steps: 10,
                end_at_overwhirling: true,
                until_decided: None,
            },
            checkpoint_every: 10,
            window_s: [2.0, 6.0],
        };
        // Relaxing below 1.25, growing above 1.75, and in between a whole window's slope the
        // halves contradict.
        let at = |value: f64| {
            let p = match value {
                v if v < 1.3 => probe("undecided", Some(-0.1), None),
                v if v > 1.7 => probe("undecided", Some(0.1), None),
                _ => with_halves("undecided", Some(0.03), [Some(-0.01), Some(-0.02)], None),
            };
            Ok(Some(ProbeResult { value, ..p }))
        };
        let w = walk(task, at).unwrap();
        let values: Vec<f64> = w.probes.iter().map(|p| p.value).collect();
        assert_eq!(values, [1.0, 2.0, 1.5]);
        assert_eq!(w.sides, Some([0, 1]));
        let status = w.end.unwrap();
        assert!(
            status.starts_with("stopped: scene.motor_force_dyne = 1.5e0 is undecided with a growth rate of a sign the window does not fix")
                && status.ends_with("lengthen the window (`window_s` and `duration_s`) to narrow it"),
            "{status}"
        );
        // The same probes with the sign of sigma alone would have gone on: a midpoint whose
        // halves agree is decided, and the walk narrows past it.
        let w = walk(task, |value| {
            let sigma = if value < 1.6 { -0.1 } else { 0.1 };
            Ok(Some(ProbeResult {
                value,
                ..probe("undecided", Some(sigma), None)
            }))
        })
        .unwrap();
        assert_eq!(w.probes.len(), 5);
        assert_eq!(w.end.unwrap(), "bracketed");
        // An end on the wrong side ends the walk there, saying which way to move it.
        for (sigma, end) in [(0.1, "the low end"), (-0.1, "the high end")] {
            let w = walk(task, |value| {
                Ok(Some(ProbeResult {
                    value,
                    ..probe("undecided", Some(sigma), None)
                }))
            })
            .unwrap();
            let status = w.end.unwrap();
            assert_eq!((w.probes.len(), w.sides), (2, None));
            let fix = if sigma > 0.0 { "lower it" } else { "raise it" };
            assert!(
                status.starts_with(&format!("{end} scene.motor_force_dyne = "))
                    && status.ends_with(&format!(
                        ": {fix} or lengthen the window (`window_s` and `duration_s`)"
                    )),
                "{status}"
            );
        }
    }
}
