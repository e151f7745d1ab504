//! Key derivation: the key of each stage, and the scene as keys and checkpoints record it.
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

use serde_json::json;

use super::ending::node_end;
use super::{Output, Runner};
use crate::flow;
use crate::model::State;
use crate::scene::Scene;
use crate::stages;
use crate::store::Key;
use crate::study::{BisectDecide, Node, RunEnd, Study, Task};
use crate::Error;

/// The key format version: bumped when what goes into keys changes.
pub const KEY_VERSION: u32 = 1;
/// The solver format version: bumped when the numerics change, so old results are not reused.
pub const SOLVER_VERSION: u32 = 2;

/// The scene as it enters keys and checkpoints: without the switches that are not physics.
fn key_scene(scene: &Scene) -> Scene {
    Scene {
        allow_unstable_dt: false,
        ..scene.clone()
    }
}

/// The key of `value`: blake3 of its canonical JSON beside the key and solver format versions.
fn key_of(value: serde_json::Value) -> Result<Key, Error> {
    Ok(Key::of(
        &json!({"whirl": KEY_VERSION, "solver": SOLVER_VERSION, "what": value}),
    )?)
}

/// The key of a run trajectory of `scene` from the state with content digest `initial`: the same
/// for a run stage and a bisect probe, so they share trajectories.
pub(super) fn run_key(scene: &Scene, initial: Option<&str>) -> Result<Key, Error> {
    let mut fields = json!({"kind": "run", "scene": key_scene(scene), "initial": initial});
    if let Some(revision) = scene.integrator.revision() {
        fields["integrator_revision"] = revision.into();
    }
    key_of(fields)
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

/// The checkpoint cadence (steps) of the run that analyze node `node` reads, if that run's scene
/// has fluid markers: then the analysis also measures the mean flow over the run's checkpoints
/// in its window, and the cadence, which picks those checkpoints, enters its key.
pub(super) fn mean_flow_cadence(study: &Study, node: &Node) -> Option<u64> {
    let (p, _) = node.input?;
    let run = &study.nodes[p];
    match run.task {
        Task::Run {
            checkpoint_every, ..
        } if run.scene.markers.is_some() => Some(checkpoint_every),
        _ => None,
    }
}

impl Runner<'_> {
    /// The key of node `i`, given its input's output.
    pub(super) fn key(
        study: &Study,
        i: usize,
        input: Option<(&Output, String)>,
    ) -> Result<Key, Error> {
        let node = &study.nodes[i];
        let input_digest = input.as_ref().map(|(_, d)| d.clone());
        match &node.task {
            Task::Lattice => key_of(json!({"kind": "lattice", "lattice": node.scene.lattice})),
            Task::Moduli(p) => key_of(json!({"kind": "moduli", "fit": p, "input": input_digest})),
            Task::Run { .. } => run_key(&node.scene, input_digest.as_deref()),
            Task::Bisect(b) => {
                let mut fields = json!({
                    "kind": "bisect",
                    "analysis": crate::analysis::ANALYSIS_VERSION,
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
                    fields["growth_sign"] = json!(crate::analysis::GROWTH_SIGN_VERSION);
                }
                key_of(fields)
            }
            Task::Perturb { bend_per_nm } => key_of(
                json!({"kind": "perturb", "bend_per_nm": bend_per_nm, "scene": key_scene(&node.scene), "input": input_digest}),
            ),
            Task::Analyze { window_s } => {
                let (out, _) = input.expect("analyze has an input");
                let end = node_end(&study.nodes[node.input.expect("checked").0]);
                let mut fields = json!({"kind": "analyze", "analysis": crate::analysis::ANALYSIS_VERSION, "window_s": window_s, "run": out.key.as_str(), "steps": end.steps});
                end_fields(&mut fields, &end);
                if let Some(every) = mean_flow_cadence(study, node) {
                    fields["mean_flow"] =
                        json!({"version": flow::MEAN_FLOW_VERSION, "checkpoint_every": every});
                }
                key_of(fields)
            }
        }
    }

    pub(super) fn attrs(node: &Node, state: &State, wall_s: f64) -> stages::StateAttrs {
        stages::StateAttrs::new(&node.id, &key_scene(&node.scene), state, wall_s)
    }
}
