//! `whirl report` computes nothing and takes its numbers from the store: a value changed in (a
//! copy of) the store changes the report's number, an analysis missing from the store is
//! reported missing (not computed), and the store is left as it was.

mod support;

use std::path::{Path, PathBuf};

use serde_json::{json, Value};
use support::{run_steps, snapshot, whirl, Dir};
use whirl::store::{Key, Lookup, Store};

/// The tiny scene (16^3, a 28 nm filament, steady Stokes) with a Table 2 section: one run of
/// 400 steps and its analysis.
const STUDY: &str = r#"
version = 1
name = "report-from-store"
report = "table2"

[scene]
grid = 16
box_nm = 115.0
inertia = false
advection = false
initial_bend_per_nm = 2e-3
diagnostics_every = 10

[scene.lattice]
subunits_per_layer = 60
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "twirl"
kind = "run"
from = "filament"
duration_s = 0.002

[[stage]]
id = "outcome"
kind = "analyze"
from = "twirl"
window_s = [0.0, 0.002]
"#;

/// `whirl report STUDY` from `store` into `out`: its report.md. The store is unchanged.
fn report(store: &Path, study: &Path, out: &Path) -> String {
    let before = snapshot(store);
    let o = whirl(
        store,
        &[
            "report",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(before == snapshot(store), "the report changed the store");
    std::fs::read_to_string(out.join("report.md")).unwrap()
}

/// The cells of the Table 2 row of the run at the scene's motor force (2.3e-12 dyne).
fn table2_row(md: &str) -> Vec<String> {
    let line = md
        .lines()
        .find(|l| l.starts_with("| 2.3000e-12 |"))
        .unwrap_or_else(|| panic!("no Table 2 row in\n{md}"));
    line.trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// A copy of the folder `from` at `to`.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

#[test]
fn the_report_reads_its_numbers_from_the_store_and_computes_nothing() {
    let d = Dir::new("report-store");
    let study = d.study(STUDY);
    let f = study.to_str().unwrap();
    let store = d.store();
    // Before the run: its totals are zeros (not the -0 of an empty f64 sum).
    run_steps(&store, &[f, "--stage", "filament"]);
    let md = report(&store, &study, &d.0.join("report-before"));
    assert!(
        md.contains("0 runs done of 1; in all 0.00 s simulated in 0 s of wall time (0.00 h)"),
        "{md}"
    );
    assert_eq!(run_steps(&store, &[f]), 400);
    let shown = whirl(&store, &["show", f, "outcome", "--json"]);
    let shown: Value = serde_json::from_slice(&shown.stdout).unwrap();
    let analysis = &shown[0]["result"];
    let frequency = analysis["motor_frequency_hz"].as_f64().unwrap();
    let outcome = analysis["outcome"].as_str().unwrap().to_string();
    assert!(frequency > 0.0, "{analysis}");
    assert_ne!(outcome, "overwhirling", "{analysis}");

    // The columns: c, torque, M / M_c, motor frequency, window, outcome, ...
    let md = report(&store, &study, &d.0.join("report"));
    let row = table2_row(&md);
    assert_eq!(row[3], format!("{frequency:.4}"), "{row:?}");
    assert_eq!(row[5], outcome, "{row:?}");
    // The build that computed it, not flagged: there is only one.
    let this = whirl::store::provenance::COMMIT;
    assert!(
        md.contains("### Provenance")
            && md.contains(&format!("commit {}", this.get(..12).unwrap_or(this)))
            && !md.contains("different builds"),
        "{md}"
    );

    // In a copy of the store, the analysis rewritten through the store (so that its digests
    // are those of what it now holds) with another frequency and outcome: the report shows them.
    let copy: PathBuf = d.0.join("copy");
    copy_tree(&store, &copy);
    let key: Key = shown[0]["key"].as_str().unwrap().parse().unwrap();
    let s = Store::open_existing(&copy).unwrap();
    let Lookup::Found(mut cp) = s.load_result(&key).unwrap() else {
        panic!("no analysis {key}")
    };
    cp.attrs["motor_frequency_hz"] = json!(1234.5678);
    cp.attrs["outcome"] = json!("overwhirling");
    s.write_result(&key, &cp).unwrap();
    let verify = whirl(&copy, &["verify"]);
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
    let md = report(&copy, &study, &d.0.join("report-copy"));
    let row = table2_row(&md);
    assert_eq!(
        (row[3].as_str(), row[5].as_str()),
        ("1234.5678", "overwhirling"),
        "{row:?}"
    );
    assert!(!md.contains(&format!("{frequency:.4}")), "{md}");

    // Without the analysis in the store, the report says it is missing and how to compute it,
    // and computes nothing (`report` checks the store is unchanged).
    std::fs::remove_dir_all(s.entry_dir(&key)).unwrap();
    let md = report(&copy, &study, &d.0.join("report-missing"));
    assert!(
        !md.contains("| 2.3000e-12 |") && md.contains("`whirl run"),
        "{md}"
    );
    assert!(matches!(s.load_result(&key).unwrap(), Lookup::Missing));
}

#[test]
fn a_study_resumed_by_another_build_is_flagged_with_both_builds() {
    let d = Dir::new("report-builds");
    // The same study stopped halfway (the run's key does not depend on its length: the longer
    // run resumes the shorter one's trajectory).
    let half = d.0.join("half.toml");
    std::fs::write(
        &half,
        STUDY
            .replace("duration_s = 0.002", "duration_s = 0.001")
            .replace("window_s = [0.0, 0.002]", "window_s = [0.0, 0.001]"),
    )
    .unwrap();
    let study = d.study(STUDY);
    let store = d.store();
    assert_eq!(run_steps(&store, &[half.to_str().unwrap()]), 200);
    // As an older build would have written it.
    let older = "abcdef0123456789".repeat(3)[..40].to_string();
    let s = Store::open_existing(&store).unwrap();
    for key in s.keys().unwrap() {
        for (dir, _) in s.provenance(&key).unwrap() {
            support::rewrite_provenance(&dir, &|p| {
                p.insert("commit".into(), json!(older));
                p.insert("date".into(), json!("2020-01-01T00:00:00Z"));
            });
        }
    }
    assert!(whirl(&store, &["verify"]).status.success());
    // This build resumes the run (200 more steps) and analyses it.
    assert_eq!(run_steps(&store, &[study.to_str().unwrap()]), 200);
    let md = report(&store, &study, &d.0.join("report"));
    let this = whirl::store::provenance::COMMIT;
    assert!(
        md.contains("**Warning: this study's results come from 2 different builds of whirl.**"),
        "{md}"
    );
    for commit in [&older[..12], this.get(..12).unwrap_or(this)] {
        assert!(md.contains(&format!("commit {commit}")), "{commit}: {md}");
    }
    // `whirl show` names the build of the last checkpoint and both builds of the run.
    let shown = whirl(
        &store,
        &["show", study.to_str().unwrap(), "twirl", "--json"],
    );
    assert!(shown.status.success());
    let shown: Value = serde_json::from_slice(&shown.stdout).unwrap();
    let p = &shown[0]["provenance"];
    assert_eq!(p["commit"], this, "{p}");
    assert!(matches!(p["threads"].as_u64(), Some(1 | 2)), "{p}");
    assert_eq!(p["command"][1], "--store", "{p}");
    let builds: Vec<&str> = shown[0]["builds"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["build"]["commit"].as_str().unwrap())
        .collect();
    assert_eq!(builds, [older.as_str(), this], "{}", shown[0]["builds"]);
}

#[test]
fn the_runs_totals_count_a_trajectory_that_runs_share_once() {
    let d = Dir::new("report-shared");
    // A second run stage on the same trajectory (same scene and start), half as long: its run
    // is the first one's prefix.
    let text = STUDY.replace(
        "[[stage]]\nid = \"outcome\"",
        "[[stage]]\nid = \"short\"\nkind = \"run\"\nfrom = \"filament\"\nduration_s = 0.001\n\n[[stage]]\nid = \"outcome\"",
    );
    assert_ne!(text, STUDY);
    let study = d.study(&text);
    let store = d.store();
    assert_eq!(run_steps(&store, &[study.to_str().unwrap()]), 400);
    let md = report(&store, &study, &d.0.join("report"));
    assert!(
        md.contains("2 runs done of 2; in all") && md.contains("summed over their 1 trajectories"),
        "{md}"
    );
}
