//! Stability probes through the binary: runs whose scene allows an unstable dt are probes; one
//! at half the estimated limit runs to the end, one at twice it is stopped by the guard, the
//! stop is recorded in the store and the study goes on without what depends on it; the report's
//! stability table shows the estimate each run recorded beside both fates.

mod support;

use std::path::Path;

use support::{whirl, Dir};

use whirl::physics::model::Model;
use whirl::physics::stability;
use whirl::store::Store;

/// The small scene (32^3, a 56 nm filament, steady Stokes, bent, the motor on); `{DT}` is
/// replaced by the dt sweep and `{DURATION}` by the duration.
const PROBES: &str = r#"
version = 1
name = "probes"
report = "stability"

[scene]
grid = 32
box_nm = 230.0
inertia = false
advection = false
motor_force_dyne = 2.3e-12
initial_bend_per_nm = 8.6e-4
diagnostics_every = 5
allow_unstable_dt = true

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "axis_10"
kind = "run"
from = "filament"
duration_s = {DURATION}
sweep = { "scene.dt_s" = [{DT}] }

[[stage]]
id = "outcome"
kind = "analyze"
from = "axis_10"
window_s = [0.0, {DURATION}]
"#;

fn text(out: &std::process::Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn plan(store: &Path, study: &Path) -> Vec<serde_json::Value> {
    let out = whirl(store, &["plan", study.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_probe_below_the_estimate_runs_one_twice_above_is_stopped_and_the_report_shows_both() {
    // The estimate at the scene's initial state, as the runner computes it at the start.
    let d = Dir::new("stability-probes");
    let draft = d.study(&PROBES.replace("{DT}", "5e-6").replace("{DURATION}", "1e-4"));
    let scene = whirl::workflow::study::load(&draft).unwrap().nodes[1]
        .scene
        .clone();
    let model = Model::new(&scene).unwrap();
    let est = stability::estimate(
        &model,
        &model.initial_state(),
        whirl::workflow::runner::STABILITY_ITERATIONS,
    )
    .unwrap();
    let limit = est.max_stable_dt_s;
    let (below, above) = (0.5 * limit, 2.0 * limit);
    let study = d.study(
        &PROBES
            .replace("{DT}", &format!("{below:e}, {above:e}"))
            .replace("{DURATION}", &format!("{:e}", 200.0 * limit)),
    );
    let store = d.store();
    let study_arg = study.to_str().unwrap();

    // The study runs to its end (exit 0): the probe above is stopped and recorded, and the
    // analysis of it is left out with a warning; the one below and its analysis are computed.
    let out = whirl(&store, &["run", study_arg]);
    let t = text(&out);
    eprintln!("{t}");
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("stopped by the guard after step")
            && t.contains("1 runs stopped by the guard")
            && t.contains("1 stages not computed below them")
            && t.contains("its input `axis_10[dt_s=")
            && !t.contains("panicked"),
        "{t}"
    );
    let rows = plan(&store, &study);
    let row = |node: &str| rows.iter().find(|r| r["node"] == node).unwrap().clone();
    let ran = row(&format!("axis_10[dt_s={below:?}]"));
    let stopped = row(&format!("axis_10[dt_s={above:?}]"));
    assert_eq!(ran["state"], "done", "{ran}");
    assert_eq!(stopped["state"], "stopped", "{stopped}");
    let stop_step = stopped["step"].as_u64().unwrap();
    assert!(
        stop_step < 100 && stopped["total"] == 100,
        "twice the limit grows by 3 per step: {stopped}"
    );
    assert!(
        stopped["reason"].as_str().unwrap().contains("moved")
            && stopped["why"]
                .as_str()
                .unwrap()
                .contains("recorded outcome"),
        "{stopped}"
    );
    assert_eq!(row(&format!("outcome[dt_s={below:?}]"))["state"], "done");
    let blocked = row(&format!("outcome[dt_s={above:?}]"));
    assert_eq!(blocked["state"], "waiting");
    assert!(
        blocked["why"]
            .as_str()
            .unwrap()
            .contains("the guard stopped"),
        "{blocked}"
    );

    // The store holds the stop in the last good checkpoint, with the series up to it, and the
    // estimate at the start state in step 0.
    let s = Store::open_existing(&store).unwrap();
    let traj = s.trajectory(&stopped["key"].as_str().unwrap().parse().unwrap());
    let cp = traj.load(stop_step).unwrap();
    let stop = whirl::workflow::stages::StopAttrs::of(&cp).expect("the stop is recorded");
    assert_eq!((stop.target_step, stop.check.as_str()), (100, "fast_point"));
    let recorded = whirl::workflow::stages::StabilityAttrs::of(&traj.load(0).unwrap()).unwrap();
    assert!(
        (recorded.max_stable_dt_s / limit - 1.0).abs() < 1e-12,
        "{} vs {limit}",
        recorded.max_stable_dt_s
    );
    assert!((recorded.dt_ratio - 2.0).abs() < 1e-9);
    assert_eq!(
        *traj.series(None).unwrap().steps().last().unwrap(),
        stop_step / 5 * 5
    );
    let out = whirl(&store, &["verify"]);
    assert!(out.status.success(), "{}", text(&out));

    // A second run computes nothing: the stop is the probe's outcome.
    let out = whirl(&store, &["run", study_arg]);
    let t = text(&out);
    assert!(
        out.status.success() && t.contains("0 steps executed") && t.contains("recorded earlier"),
        "{t}"
    );

    // The report: the recorded estimate, the bracket around it, each probe's fate.
    let out_dir = d.0.join("report");
    let out = whirl(
        &store,
        &["report", study_arg, "--out", out_dir.to_str().unwrap()],
    );
    assert!(out.status.success(), "{}", text(&out));
    let md = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    eprintln!("{md}");
    assert!(
        md.contains("lies within the observed bracket (largest dt that ran, smallest stopped) for 1 of 1 stiffnesses."),
        "{md}"
    );
    // Before any run the estimate is placed for no stiffness, and the finding says why.
    let empty = d.0.join("empty-store");
    let out = whirl(
        &empty,
        &[
            "report",
            study_arg,
            "--out",
            d.0.join("empty-report").to_str().unwrap(),
        ],
    );
    assert!(out.status.success(), "{}", text(&out));
    let md_empty = std::fs::read_to_string(d.0.join("empty-report/report.md")).unwrap();
    assert!(
        md_empty.contains("for 0 of 0 stiffnesses (1 of 1 not placed by their runs: not run yet, or no run on one side of it)."),
        "{md_empty}"
    );
    let summary = md
        .lines()
        .find(|l| l.starts_with("| `axis_10` |"))
        .expect("a summary row");
    assert!(
        summary.contains(&format!("{limit:.4e} s"))
            && summary.contains(&format!("{below:.4e} s (0.500)"))
            && summary.contains(&format!("{above:.4e} s (2.000)"))
            && summary.contains("within"),
        "{summary}"
    );
    let probe = |dt: f64| {
        md.lines()
            .find(|l| l.starts_with(&format!("| `axis_10[dt_s={dt:?}]` |")))
            .unwrap_or_else(|| panic!("a row for {dt}: {md}"))
            .to_string()
    };
    assert!(probe(below).contains("ran all 400 steps"), "{md}");
    assert!(
        probe(above).contains(&format!(
            "stopped after step {stop_step} of 100 (fast_point)"
        )),
        "{md}"
    );
}
