//! What each stage kind computes and stores, apart from the orchestration ([`crate::workflow::runner`]):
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

use crate::physics::analysis::{overwhirled, Analysis, Columns, Outcome};
use crate::physics::diagnostics;
use crate::physics::elastic::moduli::{bend_point, measure, ModuliParams};
use crate::physics::flow::MeanFlow;
use crate::physics::lattice::{Lattice, LatticeParams};
use crate::physics::model::{Model, State};
use crate::store::{ArrayData, Checkpoint, Key, StoreError, TimeSeries};
use crate::workflow::study::{BisectDecide, BisectParameter, Ending};

/// The time-series columns of a run (step and time are the series' own).
pub fn series_names() -> &'static [&'static str] {
    &diagnostics::NAMES[2..]
}

/// The lattice stage's output: the geometry of the straight lattice.
pub fn lattice_output(params: &LatticeParams) -> Result<Checkpoint, crate::Error> {
    let lat = Lattice::build(params)?;
    let column = |f: fn(&crate::physics::lattice::Link) -> u32| {
        ArrayData::u32_1d(lat.links.iter().map(f).collect())
    };
    Ok(Checkpoint::new(json!({
        "points": lat.point_count(),
        "links": lat.links.len(),
        "length_nm": crate::physics::units::to_nm(lat.length()),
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
    let samples = |f: &crate::physics::elastic::moduli::EnergyFit, i: usize| {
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
    pub scene: crate::physics::scene::Scene,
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

/// A stability estimate (`physics::stability::estimate`) as stored and shown: the largest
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
    pub fn new(est: &crate::physics::stability::StabilityEstimate) -> StabilityAttrs {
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

/// Why a run stopped before its target: the guard's check (`physics::model::Tripped`) at the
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
    pub fn new(target_step: u64, err: &crate::physics::model::StepError) -> StopAttrs {
        use crate::physics::model::Tripped;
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
    pub fn new(
        node: &str,
        scene: &crate::physics::scene::Scene,
        state: &State,
        wall_s: f64,
    ) -> StateAttrs {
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
    let kappa = bend_per_nm / crate::physics::units::nm(1.0);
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

/// The step of the first overwhirled sample of `series` ([`overwhirled`]), if any.
pub fn overwhirl_step(series: &TimeSeries) -> Option<u64> {
    let height = series.column("tip_height_nm")?;
    let first = height.iter().position(|&h| overwhirled(h))?;
    Some(series.steps()[first])
}

/// The [`Analysis`] of a run's time series over the requested window `window_s` (s).
pub fn analyze(series: &TimeSeries, window_s: [f64; 2]) -> Result<Analysis, StoreError> {
    let col = |name: &str| {
        series
            .column(name)
            .ok_or_else(|| StoreError::BadInput(format!("the run's time series has no `{name}`")))
    };
    let columns = Columns {
        time_s: series.times(),
        motor_angle_rad: col("motor_angle_rad")?,
        tip_azimuth_rad: col("tip_azimuth_rad")?,
        tip_height_nm: col("tip_height_nm")?,
        bend_angle_deg: col("bend_angle_deg")?,
        tip_distance_from_axis_nm: col("tip_distance_from_axis_nm")?,
    };
    Ok(Analysis::of(&columns, window_s))
}

/// An analyze stage's result, and a bisection probe's analysis: the [`Analysis`] of the run's
/// series up to where it ended, why it ended there, and, where the stage measures the mean flow
/// ([`with_mean_flow`]), how many saved states it averages and the units of its arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunAnalysis {
    /// The analysis of the series.
    #[serde(flatten)]
    pub analysis: Analysis,
    /// Why the run ended where it did.
    pub ending: Ending,
    /// The number of saved states the mean flow averages (0: no checkpoint in the window).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow_states: Option<usize>,
    /// The units of the mean flow's arrays, by array name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<BTreeMap<String, String>>,
}

impl RunAnalysis {
    /// The stored result: these attributes, and the array `summary` (motor frequency, crankshaft
    /// rate, lowest tip height, largest and final bend; NaN where there is none).
    pub fn to_checkpoint(&self) -> Checkpoint {
        let a = &self.analysis;
        Checkpoint::new(serde_json::to_value(self).expect("an analysis serializes")).with(
            "summary",
            ArrayData::f64_1d(vec![
                a.motor_frequency_hz.unwrap_or(f64::NAN),
                a.crankshaft_rate_rad_per_s.unwrap_or(f64::NAN),
                a.min_tip_height_nm,
                a.max_bend_angle_deg,
                a.final_bend_angle_deg,
            ]),
        )
    }

    /// The analysis stored in a result's attributes `attrs`.
    pub fn from_attrs(attrs: &serde_json::Value) -> Result<RunAnalysis, StoreError> {
        RunAnalysis::deserialize(attrs).map_err(|e| {
            StoreError::BadInput(format!(
                "a stored analysis result does not read as one: {e}"
            ))
        })
    }
}

/// What a bisection's probe came to: its run's outcome, or `failed` (the guard stopped it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProbeOutcome {
    /// Twirling ([`Outcome::Twirling`]).
    Twirling,
    /// Overwhirling ([`Outcome::Overwhirling`]).
    Overwhirling,
    /// A steady whirl ([`Outcome::Whirling`]).
    Whirling,
    /// Undecided ([`Outcome::Undecided`]).
    Undecided,
    /// The guard stopped the probe's run.
    Failed,
}

impl ProbeOutcome {
    /// The outcome's name, as stored.
    pub fn name(self) -> &'static str {
        match self {
            ProbeOutcome::Failed => "failed",
            ProbeOutcome::Twirling => Outcome::Twirling.name(),
            ProbeOutcome::Overwhirling => Outcome::Overwhirling.name(),
            ProbeOutcome::Whirling => Outcome::Whirling.name(),
            ProbeOutcome::Undecided => Outcome::Undecided.name(),
        }
    }
}

impl From<Outcome> for ProbeOutcome {
    fn from(o: Outcome) -> ProbeOutcome {
        match o {
            Outcome::Twirling => ProbeOutcome::Twirling,
            Outcome::Overwhirling => ProbeOutcome::Overwhirling,
            Outcome::Whirling => ProbeOutcome::Whirling,
            Outcome::Undecided => ProbeOutcome::Undecided,
        }
    }
}

/// One probe of a bisection, as its result stores it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeResult {
    /// The parameter's value.
    pub value: f64,
    /// Its run's outcome, or failed.
    pub outcome: ProbeOutcome,
    /// The guard's message, if it stopped the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// The analysis of the probe's run (as an analyze stage stores it).
    pub analysis: RunAnalysis,
    /// The key of the probe's run trajectory.
    pub run_key: Key,
}

impl ProbeResult {
    /// Why the probe's run stopped, in a few words: the guard, or its end ([`Ending::short`]).
    pub fn why_stopped(&self) -> String {
        match self.failure {
            Some(_) => "stopped by the guard".to_string(),
            None => self.analysis.ending.short(),
        }
    }
}

/// A bisect stage's result, and a bisection in progress as far as the store holds its probes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BisectionResult {
    /// The parameter varied.
    pub parameter: BisectParameter,
    /// What decided a probe's side.
    pub decide: BisectDecide,
    /// The stage's bracket [low, high].
    pub requested_bracket: [f64; 2],
    /// How the bisection ended ("bracketed", "stopped: ...", the wrong side of an end), or
    /// "in progress: ..." for one the store holds in part.
    pub status: String,
    /// The values of the probes below and above the boundary, once the ends straddle it.
    pub bracket: Option<[f64; 2]>,
    /// The motor frequencies of those two probes (Hz).
    pub frequency_bracket_hz: Option<[Option<f64>; 2]>,
    /// Every probe, in the order probed.
    pub probes: Vec<ProbeResult>,
    /// The analysis window of each probe (s).
    pub window_s: [f64; 2],
    /// The steps of a probe's run (its duration).
    pub run_steps: u64,
    /// The duration of a probe's run (s).
    pub run_s: f64,
}

impl BisectionResult {
    /// The stored result: these attributes and the array `values` (the probes' values).
    pub fn to_checkpoint(&self) -> Checkpoint {
        Checkpoint::new(serde_json::to_value(self).expect("a bisection serializes")).with(
            "values",
            ArrayData::f64_1d(self.probes.iter().map(|p| p.value).collect()),
        )
    }

    /// The bisection stored in a result's attributes `attrs`.
    pub fn from_attrs(attrs: &serde_json::Value) -> Result<BisectionResult, StoreError> {
        BisectionResult::deserialize(attrs).map_err(|e| {
            StoreError::BadInput(format!(
                "a stored bisection result does not read as one: {e}"
            ))
        })
    }
}

/// The analysis `analysis` with the mean flow around the filament over its window added: arrays
/// `flow_radius` [radii] and `flow_height` [heights] (cm, the height above the top of the motor
/// part), `flow_axial_velocity` and `flow_radial_velocity` [heights, radii] (cm/s), and the
/// attribute `flow_states`, the number of saved states averaged (0: no checkpoint in the
/// window, and no arrays).
pub fn with_mean_flow(mut analysis: RunAnalysis, flow: MeanFlow) -> Checkpoint {
    analysis.flow_states = Some(flow.states);
    if flow.states == 0 {
        return analysis.to_checkpoint();
    }
    analysis.units = Some(
        [
            ("flow_radius", "cm"),
            ("flow_height", "cm"),
            ("flow_axial_velocity", "cm/s"),
            ("flow_radial_velocity", "cm/s"),
        ]
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .into(),
    );
    analysis
        .to_checkpoint()
        .with("flow_radius", ArrayData::f64_1d(flow.radius))
        .with("flow_height", ArrayData::f64_1d(flow.height))
        .with("flow_axial_velocity", flow.axial.into())
        .with("flow_radial_velocity", flow.radial.into())
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
