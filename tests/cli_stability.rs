//! The stability estimate through the binary: `whirl plan` reports it for every run stage,
//! `whirl run` refuses a run stage beyond it, a forced run that blows up keeps its last good
//! checkpoint and its time series up to the failure with the stop recorded as its outcome, and a
//! run that was not forced fails (exit 1) when the guard stops it, again on every rerun.

mod support;

use std::path::Path;
use std::process::Output;

use support::{whirl, Dir};

use whirl::store::Store;

/// The small scene (32^3, a 56 nm filament, steady Stokes, bent) with S0 ten times the paper's:
/// at the paper's dt it is 1.44 times the largest stable dt.
const STUDY: &str = r#"
version = 1
name = "stiff"

[scene]
grid = 32
box_nm = 230.0
inertia = false
advection = false
initial_bend_per_nm = 2e-3
diagnostics_every = 2

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24
stiffness_dyne_per_cm = 1e-3

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "wild"
kind = "run"
from = "filament"
duration_s = 0.0002
checkpoint_every_s = 0.00002
"#;

fn text(out: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn plan_row(store: &Path, study: &Path, node: &str) -> serde_json::Value {
    let out = whirl(store, &["plan", study.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    rows.into_iter().find(|r| r["node"] == node).unwrap()
}

#[test]
fn run_refuses_an_unstable_stage_and_a_forced_one_records_its_stop() {
    let d = Dir::new("stiff-study");
    let store = d.0.join("store");
    let study = d.0.join("study.toml");
    std::fs::write(&study, STUDY).unwrap();

    // The plan reports the estimate, at the scene's initial state until the lattice exists.
    let row = plan_row(&store, &study, "wild");
    let ratio = row["dt_ratio"].as_f64().unwrap();
    let dt_max = row["max_stable_dt_s"].as_f64().unwrap();
    assert!(ratio > 1.3 && ratio < 1.6, "{row}");
    assert!((dt_max * ratio - 5e-6).abs() < 1e-15, "{row}");
    assert_eq!(row["stability_at"], "scene_initial_state");
    assert!(!row["stiffest_springs"].as_array().unwrap().is_empty());
    let table = whirl(&store, &["plan", study.to_str().unwrap()]);
    let t = text(&table);
    assert!(
        t.contains("UNSTABLE") && t.contains("refuses wild") && t.contains("initial state"),
        "{t}"
    );

    // Refused: exit 2, naming the stage, the estimate, the springs and the fix; nothing of
    // the run is written.
    let out = whirl(&store, &["run", study.to_str().unwrap()]);
    let t = text(&out);
    assert_eq!(out.status.code(), Some(2), "{t}");
    assert!(
        t.contains("run stage `wild`")
            && t.contains("largest stable dt")
            && t.contains("stiffest springs")
            && t.contains("allow_unstable_dt = true")
            && t.contains("lower dt_s"),
        "{t}"
    );
    let row = plan_row(&store, &study, "wild");
    assert_eq!(row["state"], "missing", "{row}");
    assert_eq!(row["stability_at"], "start_state");
    let refused_key = row["key"].as_str().unwrap().to_string();

    // Forced: the guard stops it, and the stop is its recorded outcome (exit 0), with the step
    // and the check.
    let forced = STUDY.replace(
        "checkpoint_every_s = 0.00002",
        "checkpoint_every_s = 0.00002\nscene = { allow_unstable_dt = true }",
    );
    std::fs::write(&study, forced).unwrap();
    let row = plan_row(&store, &study, "wild");
    let key = row["key"].as_str().unwrap().to_string();
    assert_eq!(row["allow_unstable_dt"], true);
    assert_eq!(
        key, refused_key,
        "the override is not physics: not in the key"
    );
    let out = whirl(&store, &["run", study.to_str().unwrap()]);
    let t = text(&out);
    eprintln!("{t}");
    assert_eq!(out.status.code(), Some(0), "{t}");
    assert!(
        t.contains("running anyway")
            && t.contains("wild: stopped by the guard after step ")
            && t.contains("point ")
            && t.contains("reduce dt_s")
            && t.contains("1 runs stopped by the guard")
            && !t.contains("panicked"),
        "{t}"
    );
    let failed_at: u64 = t
        .split("stopped by the guard after step ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .expect("the message names the step");

    // The store is clean; the run is stopped at the last good step, with its series.
    let out = whirl(&store, &["verify"]);
    assert!(out.status.success(), "{}", text(&out));
    let out = whirl(&store, &["show", study.to_str().unwrap(), "wild", "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let shown: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(shown[0]["state"]["state"], "stopped", "{shown:?}");
    assert_eq!(shown[0]["state"]["step"], failed_at, "{shown:?}");
    let traj = Store::open(&store)
        .unwrap()
        .trajectory(&key.parse().unwrap());
    let steps = traj.steps().unwrap();
    assert!(
        steps.contains(&0) && steps.contains(&failed_at),
        "{steps:?}"
    );
    let series = traj.series(None).unwrap();
    assert_eq!(series.steps().first(), Some(&0));
    let last = *series.steps().last().unwrap();
    assert!(
        last <= failed_at && last + 2 > failed_at,
        "{:?}",
        series.steps()
    );
}

/// `whirl simulate` on a grid coarser than the filament (the paper's box on 32^3: h = 14.4 nm)
/// runs, and warns naming the grid and the fix.
#[test]
fn simulate_warns_about_a_grid_coarser_than_the_filament() {
    let d = Dir::new("coarse-simulate");
    let out = whirl(
        &d.0.join("store"),
        &["simulate", "--grid", "32", "--stokes", "--steps", "2"],
    );
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains("whirl: warning: grid = 32 is coarser than the filament")
            && t.contains("use grid >= 40"),
        "{t}"
    );
}

/// A run that is not forced (its dt is within the estimate) but that the guard stops: the tan
/// law (6.5) with lambda = 0.2 nm under ten times the motor force leaves its domain. `whirl run`
/// fails (exit 1) naming the check, and `whirl plan` shows the run stopped at the last good
/// step. A rerun retries from there and is not refused by the stability check (which judges the
/// start state only), although the tan springs are stiff there: the guard stops it again at its
/// first step (exit 1, the same check), and the stop stays as it was. Only a run whose scene
/// allows an unstable dt keeps a stop as its outcome and succeeds.
#[test]
fn a_run_that_is_not_forced_fails_when_the_guard_stops_it() {
    let d = Dir::new("stopped-unforced");
    let store = d.store();
    let study = d.study(
        &STUDY
            .replace("stiffness_dyne_per_cm = 1e-3", "")
            .replace(
                "diagnostics_every = 2",
                "diagnostics_every = 2\nmotor_force_dyne = 2.3e-11\nspring = { law = \"tan\", lambda_nm = 0.2 }",
            )
            .replace("initial_bend_per_nm = 2e-3\n", "")
            .replace("duration_s = 0.0002", "duration_s = 0.0015"),
    );
    let row = plan_row(&store, &study, "wild");
    assert!(row["dt_ratio"].as_f64().unwrap() < 1.0, "{row}");
    let out = whirl(&store, &["run", study.to_str().unwrap()]);
    let t = text(&out);
    eprintln!("{t}");
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(
        t.contains("whirl: error: step ") && t.contains("lambda"),
        "{t}"
    );
    let row = plan_row(&store, &study, "wild");
    assert_eq!(row["state"], "stopped", "{row}");
    assert!(row["why"].as_str().unwrap().contains("retries"), "{row}");
    let stopped_at = row["step"].as_u64().unwrap();
    assert!(row["reason"].as_str().unwrap().contains("lambda"), "{row}");

    let out = whirl(&store, &["run", study.to_str().unwrap()]);
    let t = text(&out);
    eprintln!("{t}");
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(
        t.contains(&format!("wild: running steps {stopped_at}..300"))
            && t.contains(&format!("whirl: error: step {stopped_at} "))
            && t.contains("lambda")
            && !t.contains("largest stable dt"),
        "{t}"
    );
    let row = plan_row(&store, &study, "wild");
    assert_eq!(
        (row["state"].as_str(), row["step"].as_u64()),
        (Some("stopped"), Some(stopped_at))
    );

    // The same scene as a probe: the stop is its outcome, and the rerun succeeds without
    // computing.
    let probe = std::fs::read_to_string(&study).unwrap().replace(
        "duration_s = 0.0015",
        "duration_s = 0.0015\nscene = { allow_unstable_dt = true }",
    );
    std::fs::write(&study, probe).unwrap();
    let out = whirl(&store, &["run", study.to_str().unwrap()]);
    let t = text(&out);
    assert!(
        out.status.success() && t.contains("0 steps executed") && t.contains("recorded earlier"),
        "{t}"
    );
}
