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

use serde::Serialize;

use super::{Output, Runner};
use crate::physics::elastic::moduli::ModuliParams;
use crate::physics::flow;
use crate::physics::lattice::LatticeParams;
use crate::physics::model::State;
use crate::physics::scene::Scene;
use crate::store::Key;
use crate::workflow::stages;
use crate::workflow::study::{
    BisectDecide, BisectParameter, Node, RunEnd, RunTask, Study, Task, UntilDecided,
};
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

/// What a key is the hash of: the key and solver format versions and the stage's fields.
#[derive(Serialize)]
struct Keyed<'a> {
    whirl: u32,
    solver: u32,
    what: Fields<'a>,
}

/// The fields of a stage's key, by kind (the table above). `input` and `initial` are content
/// digests of the input state; a field marked as skipped is absent at its default, so keys made
/// before it existed stay as they were.
#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum Fields<'a> {
    Lattice {
        lattice: &'a LatticeParams,
    },
    Moduli {
        fit: &'a ModuliParams,
        input: Option<&'a str>,
    },
    Run {
        scene: Scene,
        initial: Option<&'a str>,
        #[serde(skip_serializing_if = "Option::is_none")]
        integrator_revision: Option<u32>,
    },
    Perturb {
        bend_per_nm: f64,
        scene: Scene,
        input: Option<&'a str>,
    },
    Analyze {
        analysis: u32,
        window_s: [f64; 2],
        run: &'a str,
        steps: u64,
        #[serde(flatten)]
        end: EndFields,
        #[serde(skip_serializing_if = "Option::is_none")]
        mean_flow: Option<MeanFlowFields>,
    },
    Bisect {
        analysis: u32,
        parameter: BisectParameter,
        bracket: [f64; 2],
        iterations: u32,
        steps: u64,
        window_s: [f64; 2],
        scene: Scene,
        input: Option<&'a str>,
        #[serde(flatten)]
        end: EndFields,
        /// Only for `growth_rate`, so outcome bisections keep the keys they had.
        #[serde(skip_serializing_if = "Option::is_none")]
        decide: Option<BisectDecide>,
        #[serde(skip_serializing_if = "Option::is_none")]
        growth_sign: Option<u32>,
    },
}

/// The fields of a run's end rule in the key of a stage that reads where the run ends (analyze,
/// bisect), beside its `steps`: absent for the defaults.
#[derive(Serialize)]
struct EndFields {
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    end_at_overwhirling: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    until_decided: Option<UntilDecided>,
}

impl EndFields {
    fn of(end: &RunEnd) -> EndFields {
        EndFields {
            end_at_overwhirling: end.end_at_overwhirling,
            until_decided: end.until_decided,
        }
    }
}

/// The mean flow's fields in an analyze key: its version and the run's checkpoint cadence.
#[derive(Serialize)]
struct MeanFlowFields {
    version: u32,
    checkpoint_every: u64,
}

/// The key of a stage with `fields`: blake3 of their canonical JSON beside the key and solver
/// format versions.
fn key_of(fields: Fields) -> Result<Key, Error> {
    Ok(Key::of(&Keyed {
        whirl: KEY_VERSION,
        solver: SOLVER_VERSION,
        what: fields,
    })?)
}

/// The key of a run trajectory of `scene` from the state with content digest `initial`: the same
/// for a run stage and a bisect probe, so they share trajectories.
pub(super) fn run_key(scene: &Scene, initial: Option<&str>) -> Result<Key, Error> {
    key_of(Fields::Run {
        scene: key_scene(scene),
        initial,
        integrator_revision: scene.integrator.revision(),
    })
}

/// The checkpoint cadence (steps) of the run that analyze node `node` reads, if that run's scene
/// has fluid markers: then the analysis also measures the mean flow over the run's checkpoints
/// in its window, and the cadence, which picks those checkpoints, enters its key.
pub(super) fn mean_flow_cadence(study: &Study, node: &Node) -> Option<u64> {
    match node.task {
        Task::Analyze { from, run, .. } if study.nodes[from.node].scene.markers.is_some() => {
            Some(run.checkpoint_every)
        }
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
        let input_digest = input.as_ref().map(|(_, d)| d.as_str());
        key_of(match &node.task {
            Task::Lattice => Fields::Lattice {
                lattice: &node.scene.lattice,
            },
            Task::Moduli { params: fit, .. } => Fields::Moduli {
                fit,
                input: input_digest,
            },
            Task::Run(_) => return run_key(&node.scene, input_digest),
            Task::Bisect { bisection: b, .. } => {
                let by_rate = b.decide == BisectDecide::GrowthRate;
                Fields::Bisect {
                    analysis: crate::physics::analysis::ANALYSIS_VERSION,
                    parameter: b.parameter,
                    bracket: b.bracket,
                    iterations: b.iterations,
                    steps: b.end.steps,
                    window_s: b.window_s,
                    scene: key_scene(&node.scene),
                    input: input_digest,
                    end: EndFields::of(&b.end),
                    decide: by_rate.then_some(b.decide),
                    growth_sign: by_rate.then_some(crate::physics::analysis::GROWTH_SIGN_VERSION),
                }
            }
            Task::Perturb { bend_per_nm, .. } => Fields::Perturb {
                bend_per_nm: *bend_per_nm,
                scene: key_scene(&node.scene),
                input: input_digest,
            },
            Task::Analyze {
                window_s,
                run: RunTask { end, .. },
                ..
            } => {
                let (out, _) = input.as_ref().expect("analyze has an input");
                Fields::Analyze {
                    analysis: crate::physics::analysis::ANALYSIS_VERSION,
                    window_s: *window_s,
                    run: out.key.as_str(),
                    steps: end.steps,
                    end: EndFields::of(end),
                    mean_flow: mean_flow_cadence(study, node).map(|every| MeanFlowFields {
                        version: flow::MEAN_FLOW_VERSION,
                        checkpoint_every: every,
                    }),
                }
            }
        })
    }

    pub(super) fn attrs(node: &Node, state: &State, wall_s: f64) -> stages::StateAttrs {
        stages::StateAttrs::new(&node.id, &key_scene(&node.scene), state, wall_s)
    }
}
