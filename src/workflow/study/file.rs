//! The study file: its Rust types, which are also the source of `schemas/study.schema.json`.
//!
//! A study is a TOML file with a format version, a `[scene]` of defaults every stage inherits,
//! and a list of `[[stage]]` tables, each with an id, a kind, kind-specific parameters, where its
//! input comes from, optional scene overrides, and an optional sweep.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::physics::elastic::moduli::ModuliParams;
use crate::physics::scene::Scene;

/// The study file format this version of whirl reads.
pub const FORMAT_VERSION: i64 = 1;

/// A study file.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// The study file format; must be 1.
    #[schemars(with = "i64")]
    pub version: Spanned<i64>,
    /// The study's name.
    pub name: String,
    /// What the study is for.
    #[serde(default)]
    pub description: Option<String>,
    /// Scene defaults every stage inherits (the paper's scene where absent).
    #[serde(default)]
    pub scene: Option<Scene>,
    /// The section of `whirl report` this study feeds, besides the table of its runs that every
    /// study gets.
    #[serde(default)]
    pub report: Option<ReportKind>,
    /// The stages, in any order: the DAG follows their `from`.
    #[serde(rename = "stage", default)]
    pub stages: Vec<StageSpec>,
}

/// The sections of `whirl report` a study can feed; each reads the stages it needs by their ids
/// (documented on each variant) and says what is missing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum ReportKind {
    /// Section 5 and Fig. 8: the `moduli` stage beside (5.12)-(5.13).
    Moduli,
    /// Table 2: the swept `outcome` analyses, the `critical` bisection on the motor force,
    /// and an optional `onset` bisection on it decided by the growth rate's sign.
    Table2,
    /// Subcritical bistability: the `critical` bisection on the initial bend after the warm-up.
    Bistability,
    /// The nonlinear springs (6.5), (6.6): the swept `outcome` analyses.
    Nonlinear,
    /// Pumping (Fig. 12): the fluid markers of the run stages.
    Pumping,
    /// Error against run time: the dt and grid ladders.
    Precision,
    /// Predicted against observed stability limits.
    Stability,
    /// What the onset depends on: every bisect stage decided by the growth rate's sign, each
    /// with its grid, box, axis springs or initial bend.
    Convergence,
}

/// The kinds of stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum StageKind {
    /// Build the filament lattice of the scene (section 3).
    Lattice,
    /// Measure the bending and twist moduli (section 5); from a lattice.
    Moduli,
    /// Integrate the scene in time: a trajectory with checkpoints; from a lattice (the scene's
    /// initial state), a perturb stage, or a saved step of another run.
    Run,
    /// Bend the filament of a saved state (the free part, with the bend map of section 5); from
    /// a saved step of a run, or from a lattice.
    Perturb,
    /// Results of a run: motor frequency over a window, twirling / overwhirling; for a run
    /// whose scene has fluid markers also the mean flow around the filament (the fluid's axial
    /// and radial velocity averaged over the azimuth and the run's checkpoints in the window).
    Analyze,
    /// Bisection on one parameter (the motor force, or the initial bend) for the boundary
    /// between twirling and overwhirling: runs of `duration_s` from its input state, each
    /// analysed over `window_s`, at the bracket's ends and then at midpoints. Each probe is an
    /// ordinary run trajectory in the store (with the key a run stage of that scene and start
    /// would have), so an interrupted bisection resumes and probes are shared between studies.
    Bisect,
}

/// The parameter a bisect stage varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum BisectParameter {
    /// The motor force c per outer motor point (dyne), (2.2); overwhirling above the boundary.
    #[serde(rename = "scene.motor_force_dyne")]
    MotorForce,
    /// The curvature of the bend applied to the input state (1/nm), as a perturb stage does;
    /// overwhirling above the boundary (the subcritical bistability).
    #[serde(rename = "bend_per_nm")]
    Bend,
}

/// What puts a bisect probe on one side of the boundary or the other.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BisectDecide {
    /// The probe's outcome (`physics::analysis::OUTCOME_CRITERION`): twirling below the
    /// boundary, overwhirling or steady whirling above. A probe still undecided at its longest
    /// duration (`until_decided`) is placed by where its bend was going: growing over the run's
    /// last half above, relaxing below, where both halves of that half share the sign
    /// (`physics::analysis::Analysis::grows_late`); any other undecided probe (its run too
    /// short to tell) stops the bisection. The paper's bracket of the critical frequency.
    #[default]
    Outcome,
    /// The sign of the bend's growth rate sigma over `window_s`
    /// (`physics::analysis::growth_rate`, d ~ e^(sigma t) for the tip's distance d from the motor
    /// axis): relaxing (sigma < 0) below, growing (sigma >= 0) above, where the rates over both
    /// halves of the window have sigma's sign (`physics::analysis::growth_sign`); a probe whose
    /// window does not fix the sign, or without a rate (its run overwhirled before the window),
    /// is placed by its outcome where that is decided (twirling below, overwhirling or a steady
    /// whirl above) and else stops the bisection, unless `until_decided` lets it run on until
    /// its window, growing with the run, fixes the sign; one still undecided at its longest
    /// duration is placed by its bend's growth over the run's last half, as for `outcome`.
    /// This brackets the onset of the whirl from the
    /// probes' initial bend with runs of the window's length, where the outcome near onset can
    /// take longer than 15 s to tell; the bifurcation is subcritical, so that onset lies lower
    /// from a larger bend (docs/results/convergence.md), and the outcome's boundary from a given
    /// bend can lie below it.
    GrowthRate,
}

impl BisectParameter {
    /// The name in study files.
    pub fn name(self) -> &'static str {
        match self {
            BisectParameter::MotorForce => "scene.motor_force_dyne",
            BisectParameter::Bend => "bend_per_nm",
        }
    }
}

impl StageKind {
    /// All kinds, for messages.
    pub const ALL: [StageKind; 6] = [
        StageKind::Lattice,
        StageKind::Moduli,
        StageKind::Run,
        StageKind::Perturb,
        StageKind::Analyze,
        StageKind::Bisect,
    ];

    /// The kind's name in study files.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Lattice => "lattice",
            StageKind::Moduli => "moduli",
            StageKind::Run => "run",
            StageKind::Perturb => "perturb",
            StageKind::Analyze => "analyze",
            StageKind::Bisect => "bisect",
        }
    }

    /// The kinds a stage of this kind may start from.
    pub fn inputs(self) -> &'static [StageKind] {
        match self {
            StageKind::Lattice => &[],
            StageKind::Moduli => &[StageKind::Lattice],
            StageKind::Run => &[StageKind::Lattice, StageKind::Perturb, StageKind::Run],
            StageKind::Perturb => &[StageKind::Run, StageKind::Lattice],
            StageKind::Analyze => &[StageKind::Run],
            StageKind::Bisect => &[StageKind::Lattice, StageKind::Perturb, StageKind::Run],
        }
    }
}

/// Where a stage's input comes from: another stage's result (a run's last step), or a saved step
/// of a run, by step number or simulated time.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(untagged)]
pub enum FromSpec {
    /// Another stage's id.
    Stage(String),
    /// A saved step of a run stage.
    At(FromAt),
}

/// A saved step of a run: `{ stage = "warmup", time_s = 0.01 }` or `{ stage = "warmup", step = 2000 }`.
#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FromAt {
    /// The run stage.
    pub stage: String,
    /// Simulated time of the step (s); rounded to the nearest step.
    #[serde(default)]
    pub time_s: Option<f64>,
    /// The step number.
    #[serde(default)]
    pub step: Option<u64>,
}

impl FromSpec {
    /// The stage it names.
    pub fn stage(&self) -> &str {
        match self {
            FromSpec::Stage(s) => s,
            FromSpec::At(a) => &a.stage,
        }
    }
}

/// One `[[stage]]` table.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    /// The stage's id: letters, digits, `_` and `-`.
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// What the stage does.
    pub kind: StageKind,
    /// Where its input comes from (every kind but `lattice`).
    #[serde(default)]
    #[schemars(with = "Option<FromSpec>")]
    pub from: Option<Spanned<FromSpec>>,
    /// Scene overrides for this stage (merged over the study's `[scene]`).
    #[serde(default)]
    pub scene: Option<Scene>,
    /// A sweep: parameter name (a field of this stage, or `scene.<field>`, or
    /// `scene.lattice.<field>`) to a list of values; the stage expands into one branch per
    /// combination, and each stage below it follows every branch.
    #[serde(default)]
    #[schemars(with = "Option<BTreeMap<String, Vec<serde_json::Value>>>")]
    pub sweep: Option<Spanned<BTreeMap<String, Vec<toml::Value>>>>,
    /// `run`, `bisect`: simulated time to integrate (s). Not part of a run's key: lengthening a
    /// run continues it.
    #[serde(default)]
    pub duration_s: Option<f64>,
    /// `run`, `bisect`: simulated time between checkpoints (s). Default: 10 checkpoints over the
    /// duration.
    #[serde(default)]
    pub checkpoint_every_s: Option<f64>,
    /// `run`, `bisect`: end a run at the first sample where the tip is below the top of the
    /// motor part: the outcome is then overwhirling whatever follows, so the rest of
    /// `duration_s` is not computed. The run's result is its checkpoint at that sample. Not part
    /// of a run's key: the trajectory is shared with runs that go on. Default false.
    #[serde(default)]
    pub end_at_overwhirling: Option<bool>,
    /// `run`, `bisect`: go on past `duration_s` until decided, looked at on each checkpoint
    /// from `duration_s` on, and at most to `longest_duration_s`; ends at an overwhirl. A run,
    /// or a probe deciding by outcome, is decided by the criterion the analysis applies
    /// (overwhirling, twirling or a steady whirl); a probe deciding by `growth_rate` once its
    /// window, whose end then follows the run (`window_s`'s end must be `duration_s`), fixes
    /// the sign of the growth rate (the rate over the window and over both its halves share
    /// it). Not part of a run's key: a run that goes on continues the shorter one. Default
    /// false.
    #[serde(default)]
    pub until_decided: Option<bool>,
    /// `run`, `bisect` with `until_decided = true`: the longest the run may go on (s).
    #[serde(default)]
    pub longest_duration_s: Option<f64>,
    /// `perturb`: curvature of the bend applied to the free part (1/nm).
    #[serde(default)]
    pub bend_per_nm: Option<f64>,
    /// `analyze`, `bisect`: the window [start, end] (s) of the motor-frequency fit (Fig. 9),
    /// and of the mean flow of a run with markers.
    #[serde(default)]
    pub window_s: Option<[f64; 2]>,
    /// `bisect`: the parameter varied.
    #[serde(default)]
    pub parameter: Option<BisectParameter>,
    /// `bisect`: [low, high] values of the parameter; low should twirl and high overwhirl.
    #[serde(default)]
    pub bracket: Option<[f64; 2]>,
    /// `bisect`: midpoint probes after the two ends (each halves the bracket).
    #[serde(default)]
    pub iterations: Option<u32>,
    /// `bisect`: what decides a probe's side of the boundary: `outcome` (twirling below,
    /// overwhirling above; the default) or `growth_rate` (the sign of the bend's growth rate
    /// over `window_s`, where both of its halves share it).
    #[serde(default)]
    pub decide: Option<BisectDecide>,
    /// `moduli`: the sampling of the energy curves.
    #[serde(default)]
    pub moduli: Option<ModuliParams>,
}
