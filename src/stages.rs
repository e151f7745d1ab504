//! What each stage kind computes and stores, apart from the orchestration ([`crate::runner`]):
//! the lattice's geometry, the moduli, the conversion of a model [`State`] to and from a
//! checkpoint, the perturbation, and the analysis of a run.
//!
//! Stored outputs hold only what determines them: the lattice stage stores geometry (positions,
//! link topology, rest lengths, motor and axis points), not stiffness, and the moduli stage
//! stores A / S0 and C / S0 measured at S0 = 1, so a change of S0 reruns the (cheap) lattice
//! stage, finds the same bytes, and reuses the moduli (early cutoff).

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::diagnostics;
use crate::elastic::moduli::{bend_point, measure, ModuliParams};
use crate::flow::MeanFlow;
use crate::lattice::{Lattice, LatticeParams};
use crate::model::{Model, State};
use crate::store::{ArrayData, Checkpoint, StoreError, TimeSeries};

/// The time-series columns of a run (step and time are the series' own).
pub fn series_names() -> &'static [&'static str] {
    &diagnostics::NAMES[2..]
}

/// The lattice stage's output: the geometry of the straight lattice.
pub fn lattice_output(params: &LatticeParams) -> Result<Checkpoint, crate::Error> {
    let lat = Lattice::build(params)?;
    let column =
        |f: fn(&crate::lattice::Link) -> u32| ArrayData::u32_1d(lat.links.iter().map(f).collect());
    Ok(Checkpoint::new(json!({
        "points": lat.point_count(),
        "links": lat.links.len(),
        "length_nm": crate::units::to_nm(lat.length()),
        "units": {"positions": "cm", "rest_length": "cm", "axis_anchor": "cm"},
    }))
    .with("positions", ArrayData::vec3(&lat.positions))
    .with("link_k1", column(|l| l.k1))
    .with("link_k2", column(|l| l.k2))
    .with(
        "rest_length",
        ArrayData::f64_1d(lat.links.iter().map(|l| l.rest_length).collect()),
    )
    .with("motor_points", ArrayData::u32_1d(lat.motor_points.clone()))
    .with(
        "axis_points",
        ArrayData::u32_1d(lat.axis_springs.iter().map(|a| a.point).collect()),
    )
    .with(
        "axis_anchor",
        ArrayData::vec3(
            &lat.axis_springs
                .iter()
                .map(|a| a.anchor)
                .collect::<Vec<_>>(),
        ),
    )
    .with(
        "axis_rest_length",
        ArrayData::f64_1d(lat.axis_springs.iter().map(|a| a.rest_length).collect()),
    ))
}

/// The moduli stage's output, measured at S0 = 1 so it does not depend on S0.
pub fn moduli_output(
    lattice: &LatticeParams,
    params: &ModuliParams,
) -> Result<Checkpoint, crate::Error> {
    let lat = Lattice::build(&LatticeParams {
        stiffness_dyne_per_cm: 1.0,
        ..lattice.clone()
    })?;
    let m = measure(&lat, params)?;
    let samples = |f: &crate::elastic::moduli::EnergyFit, i: usize| {
        ArrayData::f64_1d(f.samples.iter().map(|s| s[i]).collect())
    };
    Ok(Checkpoint::new(json!({
        "bend_modulus_per_s0_cm3": m.bend.modulus_per_s0_cm3,
        "twist_modulus_per_s0_cm3": m.twist.modulus_per_s0_cm3,
        "bend_fit_range_per_cm": m.bend.range_per_cm,
        "twist_fit_range_rad_per_cm": m.twist.range_per_cm,
        "bend_fit_relative_rms_residual": m.bend.relative_rms_residual,
        "twist_fit_relative_rms_residual": m.twist.relative_rms_residual,
        "length_cm": m.length_cm,
        "units": {"curvature": "1/cm", "twist_density": "rad/cm", "energy_per_s0": "cm^2 (erg per dyne/cm)"},
    }))
    .with("curvature", samples(&m.bend, 0))
    .with("bend_energy_per_s0", samples(&m.bend, 1))
    .with("twist_density", samples(&m.twist, 0))
    .with("twist_energy_per_s0", samples(&m.twist, 1)))
}

/// The units of a run checkpoint's arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StateUnits {
    /// `positions` [points, 3].
    pub positions: String,
    /// `velocity` [3, m^3], the fluid velocity on the grid (with inertia only).
    pub velocity: String,
    /// `markers` [markers, 3] (with markers only), and `tether_reference` [points, 3] (with an
    /// implicit integrator, once it has measured the tethers' mobility anew).
    pub markers: String,
    /// `scalars`: [time, unwrapped motor angle, unwrapped tip azimuth].
    pub scalars: Vec<String>,
}

/// The attributes whirl gives a run checkpoint (beside the store's `whirl` and `digests`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StateAttrs {
    /// The study node that wrote it, e.g. `warmup` or `after[bend_per_nm=0.002]`.
    pub node: String,
    /// The step.
    pub step: u64,
    /// The simulated time (s) since the start of the run.
    pub time_s: f64,
    /// Wall-clock seconds spent computing this trajectory up to this step (summed over resumed
    /// sessions; not physics: outside the content digest). 0 for a state no run computed.
    #[serde(default)]
    pub wall_s: f64,
    /// CPU seconds (all threads of the process) spent computing this trajectory up to this step,
    /// summed over sessions: the run's cost without the time other processes held the cores.
    /// Not physics: outside the content digest. 0 for a state no run computed.
    #[serde(default)]
    pub cpu_s: f64,
    /// The run's scene.
    pub scene: crate::scene::Scene,
    /// The units of the arrays.
    pub units: StateUnits,
    /// The stability estimate at the state the run started from: only in the step-0
    /// checkpoint of a run (what `whirl plan` shows; the stability report reads it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stability: Option<StabilityAttrs>,
    /// Only in the last good checkpoint of a run the guard stopped: what stopped it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<StopAttrs>,
}

/// A stability estimate ([`crate::stability::estimate`]) as stored and shown: the largest
/// eigenvalue lambda_max of M K (the IB mobility times the springs' Hessian) and the largest
/// stable dt of forward Euler, 2 / lambda_max.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StabilityAttrs {
    /// The largest stable dt (s), 2 / lambda_max(M K).
    pub max_stable_dt_s: f64,
    /// The scene's dt over it: above 1, `whirl run` refuses the stage unless the scene sets
    /// `allow_unstable_dt`.
    pub dt_ratio: f64,
    /// lambda_max(M K) (1/s).
    pub lambda_max_per_s: f64,
    /// Power iterations of the estimate.
    pub iterations: usize,
    /// The springs carrying most of the fastest mode's energy, largest first, with their share
    /// ("axis spring of point 640 (stiffness 1.000e-3 dyne/cm) 12 %").
    pub stiffest_springs: Vec<String>,
}

impl StabilityAttrs {
    /// The estimate stored in checkpoint `cp`'s attributes, if any.
    pub fn of(cp: &Checkpoint) -> Option<StabilityAttrs> {
        serde_json::from_value(cp.attrs.get("stability")?.clone()).ok()
    }

    /// The estimate `est`, with its three stiffest springs.
    pub fn new(est: &crate::stability::StabilityEstimate) -> StabilityAttrs {
        StabilityAttrs {
            max_stable_dt_s: est.max_stable_dt_s,
            dt_ratio: est.dt_ratio,
            lambda_max_per_s: est.lambda_max_per_s,
            iterations: est.iterations,
            stiffest_springs: est
                .stiffest
                .iter()
                .take(3)
                .map(|s| format!("{} {:.0} %", s.description, 100.0 * s.energy_share))
                .collect(),
        }
    }
}

/// Why a run stopped before its target: the guard's check ([`crate::model::Tripped`]) at the
/// step after the checkpoint that carries this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StopAttrs {
    /// The step the run was heading for.
    pub target_step: u64,
    /// The check that tripped: `non_finite`, `fast_point`, `fast_fluid`, `runaway_energy` or
    /// `spring`.
    pub check: String,
    /// The guard's message (the step, the check, the worst point, what to change).
    pub message: String,
}

impl StopAttrs {
    /// The stop recorded in checkpoint `cp`'s attributes, if any.
    pub fn of(cp: &Checkpoint) -> Option<StopAttrs> {
        serde_json::from_value(cp.attrs.get("stopped")?.clone()).ok()
    }

    /// The stop of a run heading for `target_step` by `err`.
    pub fn new(target_step: u64, err: &crate::model::StepError) -> StopAttrs {
        use crate::model::Tripped;
        StopAttrs {
            target_step,
            check: match err.tripped {
                Tripped::NonFinite { .. } => "non_finite",
                Tripped::FastPoint { .. } => "fast_point",
                Tripped::FastFluid { .. } => "fast_fluid",
                Tripped::RunawayEnergy { .. } => "runaway_energy",
                Tripped::Spring(_) => "spring",
                Tripped::Tethers(_) => "tethers",
            }
            .to_string(),
            message: err.to_string(),
        }
    }
}

impl StateAttrs {
    /// The attributes of `state`'s checkpoint in the run of `node` with `scene`, `wall_s` seconds
    /// of computing into the trajectory.
    pub fn new(node: &str, scene: &crate::scene::Scene, state: &State, wall_s: f64) -> StateAttrs {
        StateAttrs {
            node: node.to_string(),
            step: state.step,
            time_s: state.time,
            wall_s,
            cpu_s: 0.0,
            scene: scene.clone(),
            units: StateUnits {
                positions: "cm".into(),
                velocity: "cm/s".into(),
                markers: "cm".into(),
                scalars: vec!["s".into(), "rad".into(), "rad".into()],
            },
            stability: None,
            stopped: None,
        }
    }
}

/// The store's tag of every group: its format, kind, provenance and attribute digest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GroupTag {
    /// The group format (2).
    pub format: u32,
    /// `checkpoint`, `result`, `series-segment`, `trajectory`, ...
    pub kind: String,
    /// Who wrote the group: the build and the invocation (absent in groups of a whirl before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<crate::store::Provenance>,
    /// blake3 (hex) of `whirl-attributes-v1\n` and the canonical JSON of the group's whole
    /// attributes object without this member: every attribute value is covered.
    pub attributes_blake3: String,
}

/// The digest record of one array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DigestRecord {
    /// blake3 of the array's raw little-endian C-order bytes (hex).
    pub blake3: String,
    /// `float64`, `uint32`, `uint64`, `int64` or `uint8`.
    pub dtype: String,
    /// The array's shape.
    pub shape: Vec<u64>,
}

/// The `attributes` of a run checkpoint's `zarr.json`: the layout `schemas/checkpoint.schema.json`
/// describes (generated from this type; a test reads a real checkpoint back through it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CheckpointAttributes {
    /// The group's format, kind, provenance and attribute digest.
    pub whirl: GroupTag,
    /// One digest record per array: `positions`, `step`, `scalars`, and `velocity` / `markers`
    /// / `tether_reference` where the state has them.
    pub digests: BTreeMap<String, DigestRecord>,
    /// whirl's own attributes.
    #[serde(flatten)]
    pub state: StateAttrs,
}

/// The JSON Schema of a run checkpoint's attributes, as written to `schemas/checkpoint.schema.json`.
pub fn checkpoint_schema_text() -> String {
    serde_json::to_string_pretty(&schemars::schema_for!(CheckpointAttributes))
        .expect("a schema is JSON")
        + "\n"
}

/// A model state as a checkpoint: positions always; the fluid velocity only with inertia;
/// markers only with markers; the tether reference only where an implicit integrator measured
/// the tethers' mobility anew; and the scalars later steps depend on (time, the unwrapped motor
/// angle and tip azimuth).
pub fn state_to_checkpoint(state: &State, attrs: &StateAttrs) -> Checkpoint {
    let mut cp = Checkpoint::new(serde_json::to_value(attrs).expect("attributes are JSON"))
        .with("positions", ArrayData::vec3(&state.positions))
        .with("step", ArrayData::u64_1d(vec![state.step]))
        .with(
            "scalars",
            ArrayData::f64_1d(vec![state.time, state.motor_angle, state.tip_azimuth]),
        );
    if let Some(u) = &state.velocity {
        // One copy of the three component fields (the model steps them as three flat slices).
        let views = u.each_ref().map(|c| ndarray::aview1(c));
        let velocity = ndarray::stack(ndarray::Axis(0), &views).expect("equal components");
        cp = cp.with("velocity", velocity.into());
    }
    if let Some(m) = &state.markers {
        cp = cp.with("markers", ArrayData::vec3(m));
    }
    if let Some(r) = &state.tether_reference {
        cp = cp.with("tether_reference", ArrayData::vec3(r));
    }
    cp
}

/// The state of a checkpoint, checked against what `model`'s scene needs.
pub fn checkpoint_to_state(
    model: &Model,
    cp: &Checkpoint,
    what: &str,
) -> Result<State, StoreError> {
    let bad = |msg: String| StoreError::BadInput(format!("{what}: {msg}"));
    let positions = cp
        .array("positions")
        .and_then(|a| a.to_vec3())
        .ok_or_else(|| bad("no `positions` array of shape [n, 3]".into()))?;
    if positions.len() != model.lattice.point_count() {
        return Err(bad(format!(
            "{} positions, but the scene's lattice has {} points",
            positions.len(),
            model.lattice.point_count()
        )));
    }
    let step = cp
        .array("step")
        .and_then(|a| a.as_slice::<u64>())
        .and_then(|s| s.first().copied())
        .ok_or_else(|| bad("no `step`".into()))?;
    let scalars = cp
        .array("scalars")
        .and_then(|a| a.as_f64())
        .filter(|s| s.len() == 3)
        .ok_or_else(|| bad("no `scalars` [time, motor angle, tip azimuth]".into()))?;
    let velocity = match cp.array("velocity").and_then(|a| a.view2::<f64>()) {
        _ if !model.scene.inertia => None,
        // One copy of each component, into the flat fields the model steps.
        Some(v) if v.dim() == (3, model.grid.len()) => Some([0, 1, 2].map(|c| v.row(c).to_vec())),
        _ => {
            return Err(bad(
                "the scene has inertia but the checkpoint holds no fluid velocity \
                 [3, m^3] of the scene's grid"
                    .into(),
            ))
        }
    };
    let markers = match (
        &model.scene.markers,
        cp.array("markers").and_then(|a| a.to_vec3()),
    ) {
        (None, _) => None,
        (Some(_), Some(m)) => Some(m),
        (Some(_), None) => {
            return Err(bad(
                "the scene has markers but the checkpoint holds none".into()
            ))
        }
    };
    let tether_reference = match cp.array("tether_reference") {
        None => None,
        Some(a) => Some(
            a.to_vec3()
                .filter(|r| r.len() == positions.len())
                .ok_or_else(|| {
                    bad(format!(
                        "`tether_reference` is not of shape [{}, 3]",
                        positions.len()
                    ))
                })?,
        ),
    };
    Ok(State {
        step,
        time: scalars[0],
        positions,
        velocity,
        markers,
        motor_angle: scalars[1],
        tip_azimuth: scalars[2],
        tether_reference,
    })
}

/// Bends the free part of the filament of `state` by curvature `bend_per_nm` (1/nm), with the
/// bend map of section 5 about the motor axis, above the top of the motor part (which stays as
/// it is). The fluid and the markers are left as they are.
pub fn perturb(model: &Model, state: &State, bend_per_nm: f64) -> State {
    let kappa = bend_per_nm / crate::units::nm(1.0);
    let axis = model.axis();
    let z_m = model.motor_top_z();
    let mut out = state.clone();
    for p in out.positions.iter_mut() {
        if p[2] > z_m {
            let b = bend_point([p[0] - axis[0], p[1] - axis[1], p[2] - z_m], kappa);
            *p = [b[0] + axis[0], b[1] + axis[1], b[2] + z_m];
        }
    }
    out
}

/// The outcome of a run, by the criterion of the paper's section 6 ([`classify`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The tip fell below the top of the motor part at some time: overwhirling (Fig. 11).
    Overwhirling,
    /// The bend relaxed: over the last quarter of the run the bend angle stayed below half its
    /// initial value and below [`TWIRL_MAX_BEND_DEG`] (Fig. 10).
    Twirling,
    /// A steady large-amplitude whirl, which the paper never saw: the tip stayed above the
    /// motor, over the last half of the run the bend angle stayed above [`WHIRL_MIN_BEND_DEG`],
    /// and the mean bend of the last quarter is within [`WHIRL_STEADY_FRACTION`] of the mean of
    /// the quarter before.
    Whirling,
    /// None of these yet: the run was too short to tell.
    Undecided,
}

/// The version of the analysis ([`analyze`], [`classify`], [`frequency_window`]): in the keys of
/// analyze and bisect stages, bumped when what they compute changes, so old results are not reused.
pub const ANALYSIS_VERSION: u32 = 6;

/// The criterion [`classify`] applies, as stored with every analysis.
pub const OUTCOME_CRITERION: &str = "overwhirling if the tip falls below the top of the motor part (tip height < 0) at any sample; twirling if, over the last quarter of the run, the bend angle stays below half its initial value and below 10 degrees; whirling (steady, large amplitude) if, over the last half, the bend angle stays above 45 degrees and the mean bend of the last quarter is within 10 % of the mean of the quarter before; otherwise undecided";

/// The largest bend angle (deg) a twirling filament may keep over the last quarter of its run.
pub const TWIRL_MAX_BEND_DEG: f64 = 10.0;

/// The smallest bend angle (deg) of a steady whirl over the last half of its run.
pub const WHIRL_MIN_BEND_DEG: f64 = 45.0;

/// How far (relative) the last quarter's mean bend of a steady whirl may be from the mean of the
/// quarter before.
pub const WHIRL_STEADY_FRACTION: f64 = 0.1;

/// The bend angle (deg) past which the motion has changed "big" (Fig. 9): the frequency window
/// ends before the bend first exceeds the larger of this and twice the initial bend.
pub const BIG_CHANGE_BEND_DEG: f64 = 30.0;

/// Whether a sample is overwhirled: the tip (its height above the top of the motor part, nm)
/// has fallen below the motor (Fig. 11). One sample decides the outcome ([`classify`]).
pub fn overwhirled(tip_height_nm: f64) -> bool {
    tip_height_nm < 0.0
}

/// The step of the first overwhirled sample of `series` ([`overwhirled`]), if any.
pub fn overwhirl_step(series: &TimeSeries) -> Option<u64> {
    let height = series.column("tip_height_nm")?;
    let first = height.iter().position(|&h| overwhirled(h))?;
    Some(series.steps()[first])
}

/// Twirling, overwhirling, whirling or undecided from the tip height above the motor top (nm)
/// and the bend angle (deg) at each sample, by [`OUTCOME_CRITERION`].
pub fn classify(tip_height_nm: &[f64], bend_angle_deg: &[f64]) -> Outcome {
    let n = bend_angle_deg.len();
    if tip_height_nm.iter().any(|&h| overwhirled(h)) {
        return Outcome::Overwhirling;
    }
    if n < 4 {
        return Outcome::Undecided;
    }
    let limit = (0.5 * bend_angle_deg[0]).min(TWIRL_MAX_BEND_DEG);
    let quarter = n / 4;
    let last_quarter = &bend_angle_deg[n - quarter..];
    let third_quarter = &bend_angle_deg[n - 2 * quarter..n - quarter];
    let mean = |b: &[f64]| b.iter().sum::<f64>() / b.len() as f64;
    let (late, before) = (mean(last_quarter), mean(third_quarter));
    if last_quarter.iter().all(|&b| b < limit) {
        Outcome::Twirling
    } else if bend_angle_deg[n - 2 * quarter..]
        .iter()
        .all(|&b| b > WHIRL_MIN_BEND_DEG)
        && (late - before).abs() < WHIRL_STEADY_FRACTION * before
    {
        Outcome::Whirling
    } else {
        Outcome::Undecided
    }
}

impl Outcome {
    /// The outcome's name, as stored in analyses.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Overwhirling => "overwhirling",
            Outcome::Twirling => "twirling",
            Outcome::Whirling => "whirling",
            Outcome::Undecided => "undecided",
        }
    }

    /// The motion left twirling: overwhirling or a steady whirl (the side of the boundary a
    /// bisection keeps above).
    pub fn left_twirling(name: &str) -> bool {
        name == "overwhirling" || name == "whirling"
    }
}

/// The motor-frequency window of Fig. 9, "after the start-up and before big changes": `window_s`,
/// ending early at the first sample where the bend angle exceeds max([`BIG_CHANGE_BEND_DEG`],
/// twice the initial bend). When that leaves less than a tenth of the requested window (a
/// strongly super-critical run changes during its start-up), the window is the second half of
/// the time before the big change; `None` if the change comes at the first sample.
pub fn frequency_window(t: &[f64], bend_angle_deg: &[f64], window_s: [f64; 2]) -> Option<[f64; 2]> {
    let big = BIG_CHANGE_BEND_DEG.max(2.0 * bend_angle_deg.first().copied().unwrap_or(0.0));
    let end = t
        .iter()
        .zip(bend_angle_deg)
        .find(|(_, &b)| b > big)
        .map_or(window_s[1], |(&t, _)| t.min(window_s[1]));
    if end - window_s[0] >= 0.1 * (window_s[1] - window_s[0]) {
        Some([window_s[0], end])
    } else {
        (end > 0.0).then_some([0.5 * end, end])
    }
}

/// The growth rate sigma (1/s) of the bend over `window`: the least-squares slope of ln d
/// against t, where d (nm) is the tip's distance from the motor axis, so that d ~ e^(sigma t).
/// Positive while the whirl grows (toward overwhirling), negative while the bend relaxes
/// (toward twirling), so its zero over the motor force marks the onset without waiting for
/// either outcome. `None` when the window holds fewer than two samples or a tip on the axis.
pub fn growth_rate(t: &[f64], distance_nm: &[f64], window: [f64; 2]) -> Option<f64> {
    let ln_d: Vec<f64> = distance_nm.iter().map(|&d| d.ln()).collect();
    // A tip on the axis in the window (ln 0 = -inf) makes the slope NaN.
    diagnostics::slope(t, &ln_d, window).filter(|s| s.is_finite())
}

/// The [`growth_rate`] over the first and over the second half of `window` (1/s): how well the
/// window determines sigma ([`growth_sign`]).
pub fn growth_rate_halves(t: &[f64], distance_nm: &[f64], window: [f64; 2]) -> [Option<f64>; 2] {
    let mid = 0.5 * (window[0] + window[1]);
    [
        growth_rate(t, distance_nm, [window[0], mid]),
        growth_rate(t, distance_nm, [mid, window[1]]),
    ]
}

/// The sign of the growth rate `sigma` over a window, where the window fixes it: `Some(true)`
/// growing (sigma >= 0) or `Some(false)` relaxing (sigma < 0) when the rates over both of its
/// halves ([`growth_rate_halves`]) have sigma's sign; `None` when a half has the other sign or
/// no rate. Then ln d over the window is no straight line whose slope's sign a fit could trust:
/// near onset |sigma| is a few hundredths per second, and the tip's distance d from the axis
/// fluctuates by about 10 % on a scale of a second (the paper's scene), so a window of a few
/// seconds can give sigma > 0 with both halves relaxing. [`GROWTH_SIGN_VERSION`] names this rule.
pub fn growth_sign(sigma: f64, halves: [Option<f64>; 2]) -> Option<bool> {
    let grows = sigma >= 0.0;
    halves
        .iter()
        .all(|h| h.is_some_and(|h| (h >= 0.0) == grows))
        .then_some(grows)
}

/// The [`growth_sign`] of the growth rate an [`analyze`] result records (its
/// `growth_rate_per_s` and `growth_rate_halves_per_s`); `None` without a rate.
pub fn recorded_growth_sign(analysis: &serde_json::Value) -> Option<bool> {
    let halves = &analysis["growth_rate_halves_per_s"];
    growth_sign(
        analysis["growth_rate_per_s"].as_f64()?,
        [halves[0].as_f64(), halves[1].as_f64()],
    )
}

/// The version of [`growth_sign`]'s rule, in the keys of bisections decided by the growth rate
/// (so their results are recomputed, from the stored runs, when it changes): 1, the sign of
/// sigma alone; 2, sigma and both halves of the window agreeing; 3, and where they do not, the
/// probe's decided outcome (twirling below, overwhirling or a steady whirl above).
pub const GROWTH_SIGN_VERSION: u32 = 3;

/// The analysis of a run's time series: the motor frequency (Hz) as the slope of the unwrapped
/// motor angle over the [`frequency_window`] divided by 2 pi (Fig. 9), the crankshaft rate chi
/// (slope of the tip azimuth, rad/s), the bend's [`growth_rate`] over the same window and over
/// its halves ([`growth_rate_halves`]),
/// extremes of tip height and bend, and the [`Outcome`].
pub fn analyze(series: &TimeSeries, window_s: [f64; 2]) -> Result<Checkpoint, StoreError> {
    let col = |name: &str| {
        series
            .column(name)
            .ok_or_else(|| StoreError::BadInput(format!("the run's time series has no `{name}`")))
    };
    let t = series.times();
    let angle = col("motor_angle_rad")?;
    let azimuth = col("tip_azimuth_rad")?;
    let height = col("tip_height_nm")?;
    let bend = col("bend_angle_deg")?;
    let distance = col("tip_distance_from_axis_nm")?;
    let window = frequency_window(t, bend, window_s);
    let freq = window
        .and_then(|w| diagnostics::slope(t, angle, w))
        .map(|w| w / std::f64::consts::TAU);
    let chi = window.and_then(|w| diagnostics::slope(t, azimuth, w));
    let growth = window.and_then(|w| growth_rate(t, distance, w));
    let growth_halves = window.map(|w| growth_rate_halves(t, distance, w));
    let min_height = height.iter().copied().fold(f64::INFINITY, f64::min);
    let max_bend = bend.iter().copied().fold(0.0, f64::max);
    let n = bend.len();
    let end_bend = bend.last().copied().unwrap_or(0.0);
    let outcome = classify(height, bend);
    let overwhirl_s = t
        .iter()
        .zip(height)
        .find(|(_, &h)| overwhirled(h))
        .map(|(&t, _)| t);
    Ok(Checkpoint::new(json!({
        "window_s": window_s,
        "frequency_window_s": window,
        "motor_frequency_hz": freq,
        "crankshaft_rate_rad_per_s": chi,
        "growth_rate_per_s": growth,
        "growth_rate_halves_per_s": growth_halves,
        "min_tip_height_nm": min_height,
        "initial_bend_angle_deg": bend.first().copied().unwrap_or(0.0),
        "max_bend_angle_deg": max_bend,
        "final_bend_angle_deg": end_bend,
        "overwhirl_time_s": overwhirl_s,
        "outcome": outcome,
        "samples": n,
        "run_end_s": t.last().copied().unwrap_or(0.0),
        "criterion": OUTCOME_CRITERION,
    }))
    .with(
        "summary",
        ArrayData::f64_1d(vec![
            freq.unwrap_or(f64::NAN),
            chi.unwrap_or(f64::NAN),
            min_height,
            max_bend,
            end_bend,
        ]),
    ))
}

/// The analysis `analysis` with the mean flow around the filament over its window added: arrays
/// `flow_radius` [radii] and `flow_height` [heights] (cm, the height above the top of the motor
/// part), `flow_axial_velocity` and `flow_radial_velocity` [heights, radii] (cm/s), and the
/// attribute `flow_states`, the number of saved states averaged (0: no checkpoint in the
/// window, and no arrays).
pub fn with_mean_flow(analysis: Checkpoint, flow: MeanFlow) -> Checkpoint {
    let mut cp = analysis;
    cp.attrs["flow_states"] = json!(flow.states);
    if flow.states == 0 {
        return cp;
    }
    cp.attrs["units"] = json!({
        "flow_radius": "cm", "flow_height": "cm",
        "flow_axial_velocity": "cm/s", "flow_radial_velocity": "cm/s",
    });
    cp.with("flow_radius", ArrayData::f64_1d(flow.radius))
        .with("flow_height", ArrayData::f64_1d(flow.height))
        .with("flow_axial_velocity", flow.axial.into())
        .with("flow_radial_velocity", flow.radial.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tip_below_the_motor_is_overwhirling_whatever_the_bend() {
        let height = [90.0, 40.0, -1.0, 5.0];
        assert_eq!(
            classify(&height, &[10.0, 50.0, 120.0, 1.0]),
            Outcome::Overwhirling
        );
    }

    #[test]
    fn the_overwhirl_step_is_the_first_sample_below_the_motor() {
        let mut series = TimeSeries::new(&["tip_height_nm"]).unwrap();
        for (i, h) in [90.0, 3.0, 0.0, -0.5, 2.0, -4.0].into_iter().enumerate() {
            series.push(200 * i as u64, 1e-3 * i as f64, &[h]).unwrap();
        }
        assert_eq!(overwhirl_step(&series), Some(600));
        series.truncate_after(400);
        assert_eq!(overwhirl_step(&series), None);
    }

    #[test]
    fn a_bend_that_stays_below_half_its_start_over_the_last_quarter_is_twirling() {
        let height = [90.0; 8];
        let relaxed = [10.0, 8.0, 6.0, 5.0, 4.0, 4.0, 4.5, 4.2];
        assert_eq!(classify(&height, &relaxed), Outcome::Twirling);
        // Not yet below half of the initial 10 degrees at one sample of the last quarter.
        let slow = [10.0, 8.0, 6.0, 5.0, 4.0, 4.0, 5.5, 4.2];
        assert_eq!(classify(&height, &slow), Outcome::Undecided);
        // A bend that grows without the tip falling is undecided.
        let growing = [10.0, 12.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0];
        assert_eq!(classify(&height, &growing), Outcome::Undecided);
        // A large initial bend must also end below 10 degrees.
        let large = [60.0, 50.0, 40.0, 30.0, 25.0, 20.0, 15.0, 12.0];
        assert_eq!(classify(&height, &large), Outcome::Undecided);
    }

    #[test]
    fn a_large_bend_that_holds_steady_over_the_last_half_is_whirling() {
        let height = [30.0; 8];
        let steady = [130.0, 90.0, 85.0, 82.0, 80.0, 81.0, 83.0, 82.0];
        assert_eq!(classify(&height, &steady), Outcome::Whirling);
        // Still decaying: the last quarter's mean is 15 % below the quarter before.
        let decaying = [130.0, 90.0, 80.0, 75.0, 70.0, 68.0, 60.0, 57.0];
        assert_eq!(classify(&height, &decaying), Outcome::Undecided);
        // Steady but small is not a large-amplitude whirl.
        let small = [10.0, 9.0, 8.0, 9.0, 8.0, 9.0, 8.0, 9.0];
        assert_eq!(classify(&height, &small), Outcome::Undecided);
        // One sample of the last half below 45 degrees.
        let dip = [130.0, 90.0, 85.0, 82.0, 44.0, 81.0, 83.0, 82.0];
        assert_eq!(classify(&height, &dip), Outcome::Undecided);
        // A fall below the motor is overwhirling, steady or not.
        let mut fallen = height;
        fallen[5] = -2.0;
        assert_eq!(classify(&fallen, &steady), Outcome::Overwhirling);
        assert!(Outcome::left_twirling("whirling") && Outcome::left_twirling("overwhirling"));
        assert!(!Outcome::left_twirling("twirling") && !Outcome::left_twirling("undecided"));
    }

    #[test]
    fn the_frequency_window_ends_before_the_big_change() {
        let t: Vec<f64> = (0..11).map(|i| 0.1 * i as f64).collect();
        let calm = [10.0; 11];
        assert_eq!(frequency_window(&t, &calm, [0.2, 1.0]), Some([0.2, 1.0]));
        let mut change = calm;
        change[7] = 45.0;
        let w = frequency_window(&t, &change, [0.2, 1.0]).unwrap();
        assert!((w[1] - 0.7).abs() < 1e-12 && w[0] == 0.2);
        // A change during the start-up: the second half of the time before it.
        change[3] = 45.0;
        let w = frequency_window(&t, &change, [0.3, 1.0]).unwrap();
        assert!((w[0] - 0.15).abs() < 1e-12 && (w[1] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_growth_rate_is_the_exponent_of_the_tip_distance_over_the_window() {
        let t: Vec<f64> = (0..41).map(|i| 0.1 * i as f64).collect();
        // Relaxing until 1 s (not in the window), then growing as 20 nm e^(0.4 t).
        let d: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 1.0 {
                    30.0 - 5.0 * t
                } else {
                    20.0 * (0.4 * t).exp()
                }
            })
            .collect();
        let sigma = growth_rate(&t, &d, [1.0, 4.0]).unwrap();
        assert!((sigma - 0.4).abs() < 1e-12, "{sigma}");
        let decaying: Vec<f64> = t.iter().map(|&t| 20.0 * (-0.7 * t).exp()).collect();
        assert!((growth_rate(&t, &decaying, [0.0, 4.0]).unwrap() + 0.7).abs() < 1e-12);
        // A tip on the axis in the window has no logarithm; one sample is no slope.
        let mut on_axis = d.clone();
        on_axis[20] = 0.0;
        assert_eq!(growth_rate(&t, &on_axis, [1.0, 4.0]), None);
        assert!(growth_rate(&t, &on_axis, [2.5, 4.0]).is_some());
        assert_eq!(growth_rate(&t, &d, [1.0, 1.05]), None);
        // An exponential has the same rate over both halves; a fluctuation shows as two rates.
        let [a, b] = growth_rate_halves(&t, &d, [1.0, 4.0]).map(Option::unwrap);
        assert!(
            (a - 0.4).abs() < 1e-12 && (b - 0.4).abs() < 1e-12,
            "{a} {b}"
        );
        let wobbly: Vec<f64> = t.iter().map(|&t| 20.0 + (t - 2.5).abs()).collect();
        let [a, b] = growth_rate_halves(&t, &wobbly, [1.0, 4.0]).map(Option::unwrap);
        assert!(a < 0.0 && b > 0.0, "{a} {b}");
    }

    #[test]
    fn the_window_fixes_the_growth_rate_sign_only_where_both_halves_share_it() {
        let t: Vec<f64> = (0..41).map(|i| 0.1 * i as f64).collect();
        let sign = |d: &[f64]| {
            let sigma = growth_rate(&t, d, [1.0, 4.0]).unwrap();
            (
                sigma,
                growth_sign(sigma, growth_rate_halves(&t, d, [1.0, 4.0])),
            )
        };
        let growing: Vec<f64> = t.iter().map(|&t| 20.0 * (0.4 * t).exp()).collect();
        let relaxing: Vec<f64> = t.iter().map(|&t| 20.0 * (-0.7 * t).exp()).collect();
        assert_eq!(sign(&growing).1, Some(true));
        assert_eq!(sign(&relaxing).1, Some(false));
        // Each half relaxes, the second from higher up: the whole window's slope is positive,
        // a sign the window does not fix (the 0.877 c_c probe of the paper's scene).
        let sawtooth: Vec<f64> = t
            .iter()
            .map(|&t| if t < 2.5 { 20.0 } else { 24.0 } * (-0.05 * t).exp())
            .collect();
        let (sigma, fixed) = sign(&sawtooth);
        assert!(sigma > 0.0, "{sigma}");
        assert_eq!(fixed, None);
        // A half without a rate fixes nothing.
        assert_eq!(growth_sign(0.1, [Some(0.1), None]), None);
        assert_eq!(growth_sign(-0.1, [Some(-0.2), Some(-0.05)]), Some(false));
    }
}
