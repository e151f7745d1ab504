//! Studies run through the real `whirl` binary against real stores: bitwise resume after
//! SIGKILL, prefix sharing, reuse and early cutoff, damage detection and recovery, bad studies
//! leaving the store untouched, two runs at once, and runs shared between processes.

mod support;

use std::path::Path;
use std::process::Command;

use support::{run_steps, snapshot, whirl, Dir};

use whirl::store::{Key, Store};

/// A small study (32^3 grid, a 56 nm filament, the paper's scheme with inertia, so checkpoints
/// hold the fluid velocity): a warm-up, two bend branches, runs and analyses.
const STUDY: &str = r#"
version = 1
name = "small"

[scene]
grid = 32
box_nm = 230.0
diagnostics_every = 10
motor_force_dyne = 2.3e-12

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "moduli"
kind = "moduli"
from = "filament"

[[stage]]
id = "warmup"
kind = "run"
from = "filament"
duration_s = 0.001
checkpoint_every_s = 0.00025

[[stage]]
id = "bent"
kind = "perturb"
from = { stage = "warmup", time_s = 0.001 }
sweep = { bend_per_nm = [2e-3, 5e-3] }

[[stage]]
id = "after"
kind = "run"
from = "bent"
duration_s = 0.0005

[[stage]]
id = "outcome"
kind = "analyze"
from = "after"
window_s = [0.0, 0.0005]
"#;

/// The plan as (node, key, state) rows.
fn plan(store: &Path, study: &Path) -> Vec<(String, Option<String>, String)> {
    let out = whirl(store, &["plan", study.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["node"].as_str().unwrap().to_string(),
                r["key"].as_str().map(String::from),
                r["state"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

fn key_of(rows: &[(String, Option<String>, String)], node: &str) -> Key {
    rows.iter()
        .find(|r| r.0 == node)
        .and_then(|r| r.1.clone())
        .unwrap()
        .parse()
        .unwrap()
}

/// Everything a run's trajectory holds at its last step: the checkpoint's content digest (all
/// arrays: positions, velocity, scalars) and the time series.
fn trajectory_at(store: &Path, key: &Key, step: u64) -> (String, whirl::store::TimeSeries) {
    let s = Store::open_existing(store).unwrap();
    let t = s.trajectory(key);
    (
        t.load(step).unwrap().content_digest(),
        t.series(Some(step)).unwrap(),
    )
}

/// The steps of the checkpoints of trajectory `key` in `store` (none before the run starts).
fn checkpoint_steps(store: &Path, key: &Key) -> Vec<u64> {
    Store::open_existing(store)
        .ok()
        .and_then(|s| s.trajectory(key).steps().ok())
        .unwrap_or_default()
}

#[test]
fn a_run_killed_after_its_checkpoints_resumes_from_them_bit_for_bit() {
    let long = STUDY.replace(
        "duration_s = 0.001\ncheckpoint_every_s = 0.00025",
        "duration_s = 0.003\ncheckpoint_every_s = 0.0002",
    );
    let straight = Dir::new("straight");
    let study = straight.study(&long);
    let steps = run_steps(&straight.store(), &[study.to_str().unwrap()]);
    assert_eq!(steps, 600 + 2 * 100);
    let key = key_of(&plan(&straight.store(), &study), "warmup");
    let reference = trajectory_at(&straight.store(), &key, 600);

    // SIGKILL as soon as the warm-up's checkpoint at or past each of these steps is on disk
    // (checkpoints every 40 steps): the store is watched, not a clock. Each rerun must start
    // from the latest checkpoint the killed one left, which is past step 0 and before the end.
    let killed = Dir::new("killed");
    let study = killed.study(&long);
    let mut resumed_from = 0;
    for target in [40, 200, 440] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_whirl"))
            .arg("--store")
            .arg(killed.store())
            .args(["run", study.to_str().unwrap()])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let mut stdout = child.stdout.take().unwrap();
        let reader = std::thread::spawn(move || {
            let mut text = String::new();
            std::io::Read::read_to_string(&mut stdout, &mut text).unwrap();
            text
        });
        while checkpoint_steps(&killed.store(), &key).last() < Some(&target) {
            assert!(
                child.try_wait().unwrap().is_none(),
                "the run ended before its checkpoint at step {target}"
            );
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        // SIGKILL: no chance to clean up.
        child.kill().unwrap();
        child.wait().unwrap();
        let said = reader.join().unwrap();
        assert!(
            said.contains(&format!("warmup: running steps {resumed_from}..600")),
            "the run started from the last kill's checkpoint, step {resumed_from}: {said}"
        );
        let latest = *checkpoint_steps(&killed.store(), &key).last().unwrap();
        assert!(
            (target..600).contains(&latest) && latest % 40 == 0,
            "killed after the checkpoint at {target}, before the end: {latest}"
        );
        resumed_from = latest;
    }
    let rows = plan(&killed.store(), &study);
    let warmup = rows.iter().find(|r| r.0 == "warmup").unwrap();
    assert_eq!(warmup.2, "partial", "{rows:?}");
    // The rerun computes the rest of the warm-up from the last kill's checkpoint, and the two
    // branches.
    assert_eq!(
        run_steps(&killed.store(), &[study.to_str().unwrap()]),
        600 - resumed_from + 2 * 100,
        "from step {resumed_from}"
    );
    assert_eq!(
        trajectory_at(&killed.store(), &key, 600),
        reference,
        "resumed trajectory equals the uninterrupted one"
    );
    for node in ["after[bend_per_nm=0.002]", "after[bend_per_nm=0.005]"] {
        let k = key_of(&plan(&straight.store(), &study), node);
        assert_eq!(
            trajectory_at(&killed.store(), &k, 100),
            trajectory_at(&straight.store(), &k, 100),
            "{node}"
        );
    }
    let verify = whirl(&killed.store(), &["verify"]);
    assert!(
        verify.status.success(),
        "{}",
        String::from_utf8_lossy(&verify.stdout)
    );
}

#[test]
fn branches_share_the_warmup_and_lengthening_computes_only_the_added_steps() {
    let d = Dir::new("prefix");
    let study = d.study(STUDY);
    assert_eq!(
        run_steps(&d.store(), &[study.to_str().unwrap()]),
        200 + 2 * 100,
        "the warm-up's 200 steps once, 100 per branch"
    );
    assert_eq!(
        run_steps(&d.store(), &[study.to_str().unwrap()]),
        0,
        "a finished study executes zero steps"
    );
    // Lengthen the warm-up: the branches start from its step 200, which is unchanged.
    let longer = d.study(&STUDY.replace("duration_s = 0.001\n", "duration_s = 0.0015\n"));
    assert_eq!(
        run_steps(&d.store(), &[longer.to_str().unwrap()]),
        100,
        "only the added steps"
    );
    assert!(plan(&d.store(), &longer).iter().all(|r| r.2 == "done"));
}

/// The checkpoint cadence is not in any key: a study that differs only in it plans the same
/// keys, finds everything done and computes nothing; computed afresh with the other cadence,
/// the runs end bit for bit where the first ones did, with their checkpoints where the new
/// cadence puts them.
#[test]
fn the_checkpoint_cadence_stays_out_of_the_keys() {
    let d = Dir::new("cadence");
    let study = d.study(STUDY);
    assert_eq!(run_steps(&d.store(), &[study.to_str().unwrap()]), 400);
    let before = plan(&d.store(), &study);
    let other = STUDY.replace(
        "checkpoint_every_s = 0.00025",
        "checkpoint_every_s = 0.0001",
    );
    assert_ne!(other, STUDY);
    let changed = d.study(&other);
    assert_eq!(
        plan(&d.store(), &changed),
        before,
        "the same keys, all done"
    );
    assert_eq!(run_steps(&d.store(), &[changed.to_str().unwrap()]), 0);

    let fresh = Dir::new("cadence-fresh");
    let changed = fresh.study(&other);
    assert_eq!(run_steps(&fresh.store(), &[changed.to_str().unwrap()]), 400);
    assert_eq!(plan(&fresh.store(), &changed), before);
    let key = key_of(&before, "warmup");
    assert_eq!(
        checkpoint_steps(&d.store(), &key),
        [0, 50, 100, 150, 200],
        "every 0.00025 s = 50 steps"
    );
    assert_eq!(
        checkpoint_steps(&fresh.store(), &key),
        [0, 20, 40, 60, 80, 100, 120, 140, 160, 180, 200],
        "every 0.0001 s = 20 steps"
    );
    assert_eq!(
        trajectory_at(&fresh.store(), &key, 200),
        trajectory_at(&d.store(), &key, 200)
    );
    for node in ["after[bend_per_nm=0.002]", "after[bend_per_nm=0.005]"] {
        let k = key_of(&before, node);
        assert_eq!(
            trajectory_at(&fresh.store(), &k, 100),
            trajectory_at(&d.store(), &k, 100),
            "{node}"
        );
    }
}

#[test]
fn a_changed_parameter_reruns_only_its_stage_and_those_below() {
    let d = Dir::new("rerun");
    let study = d.study(STUDY);
    run_steps(&d.store(), &[study.to_str().unwrap()]);
    let before = plan(&d.store(), &study);
    // A new motor force for the branches only.
    let changed = d.study(&STUDY.replace(
        "duration_s = 0.0005\n",
        "duration_s = 0.0005\nscene = { motor_force_dyne = 3e-12 }\n",
    ));
    let rows = plan(&d.store(), &changed);
    let state = |n: &str| rows.iter().find(|r| r.0 == n).unwrap().2.clone();
    for n in ["filament", "moduli", "warmup", "bent[bend_per_nm=0.002]"] {
        assert_eq!(state(n), "done", "{n} is upstream of the change");
    }
    assert_eq!(state("after[bend_per_nm=0.002]"), "missing");
    assert_eq!(state("outcome[bend_per_nm=0.005]"), "waiting");
    assert_eq!(
        run_steps(&d.store(), &[changed.to_str().unwrap()]),
        2 * 100,
        "only the two branch runs"
    );
    // Early cutoff: the lattice stage's own stiffness changes its key, but its output holds
    // geometry only, so its bytes, and everything below, are unchanged.
    let cutoff = d.study(&STUDY.replace(
        "kind = \"lattice\"\n",
        "kind = \"lattice\"\nscene = { lattice = { stiffness_dyne_per_cm = 2e-4 } }\n",
    ));
    let out = whirl(&d.store(), &["run", cutoff.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("whirl run: 0 steps executed, 1 stages computed"),
        "{text}"
    );
    let after = plan(&d.store(), &cutoff);
    assert_ne!(after[0].1, before[0].1, "the lattice's key changed");
    assert_eq!(after[1..], before[1..], "nothing below it changed");
}

#[test]
fn a_flipped_byte_is_detected_and_recomputed_from_the_last_good_checkpoint() {
    let d = Dir::new("flip");
    let study = d.study(STUDY);
    run_steps(&d.store(), &[study.to_str().unwrap()]);
    let key = key_of(&plan(&d.store(), &study), "warmup");
    let good = trajectory_at(&d.store(), &key, 200);
    let chunk = d
        .store()
        .join("entries")
        .join(key.as_str())
        .join("checkpoints/000000000200/positions/c/0/0");
    let mut bytes = std::fs::read(&chunk).unwrap();
    bytes[100] ^= 0x01;
    std::fs::write(&chunk, bytes).unwrap();
    let verify = whirl(&d.store(), &["verify"]);
    let text = String::from_utf8_lossy(&verify.stdout);
    assert_eq!(verify.status.code(), Some(2), "{text}");
    assert!(
        text.contains("000000000200") && text.contains("positions"),
        "{text}"
    );
    // The run recomputes the damaged checkpoint from the one before it (step 150).
    let executed = run_steps(&d.store(), &[study.to_str().unwrap()]);
    assert_eq!(executed, 50, "from the last good checkpoint");
    assert_eq!(trajectory_at(&d.store(), &key, 200), good);
    assert!(whirl(&d.store(), &["verify"]).status.success());
}

#[test]
fn bad_studies_exit_2_and_leave_the_store_untouched() {
    let d = Dir::new("bad");
    let study = d.study(STUDY);
    run_steps(&d.store(), &[study.to_str().unwrap()]);
    let before = snapshot(&d.store());
    // Each bad study, where its error is (line, column) and a fragment of the message.
    for (name, text, (line, column), fragment) in [
        (
            "unknown key",
            STUDY.replace("duration_s = 0.0005", "duraton_s = 0.0005"),
            (41, 1),
            "unknown field `duraton_s`",
        ),
        (
            "cycle",
            STUDY.replace(
                "from = \"filament\"\nduration_s",
                "from = \"after\"\nduration_s",
            ),
            (25, 6),
            "cycle",
        ),
        (
            "bad value",
            STUDY.replace("grid = 32", "grid = 31"),
            (6, 1),
            "grid",
        ),
        (
            "unknown kind",
            STUDY.replace("kind = \"analyze\"", "kind = \"analyse\""),
            (45, 8),
            "unknown variant `analyse`",
        ),
    ] {
        let bad = d.study(&text);
        let out = whirl(&d.store(), &["run", bad.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        let at = format!("{}:{line}:{column}: ", bad.display());
        assert!(
            err.contains(&at) && err.contains(fragment) && !err.contains("panicked"),
            "{name}: {at} in {err}"
        );
    }
    assert!(before == snapshot(&d.store()), "the store is unchanged");
}

#[test]
fn two_runs_at_once_keep_the_store_consistent() {
    let d = Dir::new("concurrent");
    let study = d.study(STUDY);
    let spawn = || {
        Command::new(env!("CARGO_BIN_EXE_whirl"))
            .arg("--store")
            .arg(d.store())
            .args(["run", study.to_str().unwrap()])
            .output()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(spawn);
        let b = s.spawn(spawn);
        (a.join().unwrap().unwrap(), b.join().unwrap().unwrap())
    });
    for o in [&a, &b] {
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success() || err.contains("lock"),
            "either finishes or refuses on the lock: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(
        a.status.success() || b.status.success(),
        "one of them finishes"
    );
    // Whatever happened, finishing the study now gives a verified, complete store.
    run_steps(&d.store(), &[study.to_str().unwrap()]);
    assert!(plan(&d.store(), &study).iter().all(|r| r.2 == "done"));
    assert!(whirl(&d.store(), &["verify"]).status.success());
}

#[test]
fn share_leaves_a_run_another_process_holds_to_it_and_computes_the_rest() {
    let d = Dir::new("share");
    let study = d.study(STUDY);
    let f = study.to_str().unwrap();
    assert_eq!(run_steps(&d.store(), &[f, "--stage", "bent"]), 200);
    // This test process holds the first branch's trajectory, as a whirl computing it would.
    let key = key_of(&plan(&d.store(), &study), "after[bend_per_nm=0.002]");
    let store = Store::open_existing(d.store()).unwrap();
    let held = store.lock(&key, &Default::default()).unwrap();
    let out = whirl(&d.store(), &["run", "--share", "--threads", "1", f]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    let summary = text.lines().find(|l| l.starts_with("whirl run:")).unwrap();
    assert!(
        summary.starts_with("whirl run: 100 steps executed"),
        "{summary}"
    );
    assert!(
        summary.contains("left to the other whirl processes")
            && summary.contains("after[bend_per_nm=0.002]"),
        "{summary}"
    );
    let states: Vec<(String, String)> = plan(&d.store(), &study)
        .into_iter()
        .map(|r| (r.0, r.2))
        .collect();
    for (node, state) in [
        ("after[bend_per_nm=0.002]", "missing"),
        ("outcome[bend_per_nm=0.002]", "waiting"),
        ("after[bend_per_nm=0.005]", "done"),
        ("outcome[bend_per_nm=0.005]", "done"),
    ] {
        assert!(states.contains(&(node.into(), state.into())), "{states:?}");
    }
    // Without --share the held run is an error that says what to do.
    let out = whirl(&d.store(), &["run", f]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("--share"), "{err}");
    // Released, the branch left is computed, and only it.
    held.release().unwrap();
    assert_eq!(run_steps(&d.store(), &[f]), 100);
    assert!(plan(&d.store(), &study).iter().all(|r| r.2 == "done"));
}

/// A bisection by the growth rate on a small filament whose ends (0.002 and 2 times a force
/// that would whirl it) relax and grow within 1000 steps, and a run stage at its first
/// midpoint, `MID`: the probe's key, which the test holds.
const BISECTION: &str = r#"
version = 1
name = "bisection"

[scene]
grid = 32
box_nm = 230.0
inertia = false
advection = false
diagnostics_every = 10
initial_bend_per_nm = 5e-3

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "midpoint"
kind = "run"
from = "filament"
duration_s = 0.005
checkpoint_every_s = 0.005
sweep = { "scene.motor_force_dyne" = [MID] }

[[stage]]
id = "onset"
kind = "bisect"
from = "filament"
parameter = "scene.motor_force_dyne"
decide = "growth_rate"
bracket = [1e-13, 1e-10]
iterations = 2
duration_s = 0.005
checkpoint_every_s = 0.005
window_s = [0.001, 0.005]
"#;

#[test]
fn share_runs_the_probes_a_bisection_may_need_next_while_another_process_holds_its_next() {
    let d = Dir::new("share-bisection");
    let (low, high) = (1e-13, 1e-10);
    let mid = 0.5 * (low + high);
    let study = d.study(&BISECTION.replace("MID", &format!("{mid:e}")));
    let f = study.to_str().unwrap();
    assert_eq!(run_steps(&d.store(), &[f, "--stage", "filament"]), 0);
    // This test process holds the first midpoint's run, as a whirl computing it would.
    let rows = plan(&d.store(), &study);
    let held_node = rows.iter().find(|r| r.0.starts_with("midpoint")).unwrap();
    let key = key_of(&rows, &held_node.0);
    let store = Store::open_existing(d.store()).unwrap();
    let held = store.lock(&key, &Default::default()).unwrap();
    let out = whirl(
        &d.store(),
        &["run", "--share", "--threads", "1", f, "--stage", "onset"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    // The two ends, then the midpoints of both halves the held probe splits the bracket into:
    // the one the bisection needs next, whichever side the held probe falls on.
    let probe = |v: f64| format!("onset[scene.motor_force_dyne={v:e}]");
    assert!(
        text.contains(&format!(
            "onset: its next probe `{}` is another whirl's (--share)",
            probe(mid)
        )),
        "{text}"
    );
    for v in [0.5 * (low + mid), 0.5 * (mid + high)] {
        assert!(text.contains(&format!("running `{}`", probe(v))), "{text}");
    }
    let summary = text.lines().find(|l| l.starts_with("whirl run:")).unwrap();
    assert!(
        summary.starts_with("whirl run: 4000 steps executed")
            && summary.contains("left to the other whirl processes")
            && summary.ends_with(": onset"),
        "{summary}"
    );
    // Released, the bisection runs the held probe alone: the one after it is in the store.
    held.release().unwrap();
    assert_eq!(run_steps(&d.store(), &[f, "--stage", "onset"]), 1000);
    let shown = whirl(&d.store(), &["show", f, "onset", "--json"]);
    let result: serde_json::Value = serde_json::from_slice(&shown.stdout).unwrap();
    let result = &result[0]["result"];
    assert_eq!(result["status"], "bracketed", "{result}");
    let values: Vec<f64> = result["probes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["value"].as_f64().unwrap())
        .collect();
    assert_eq!(values.len(), 4, "{result}");
    assert_eq!(values[..3], [low, high, mid]);
    assert!(
        [0.5 * (low + mid), 0.5 * (mid + high)].contains(&values[3]),
        "{result}"
    );
}

#[test]
fn checkpoints_match_the_committed_layout_schema() {
    let committed = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas/checkpoint.schema.json"),
    )
    .unwrap();
    assert!(
        committed == whirl::stages::checkpoint_schema_text(),
        "schemas/checkpoint.schema.json is out of date: run `make schemas`"
    );
    let d = Dir::new("layout");
    let study = d.study(STUDY);
    let out = whirl(
        &d.store(),
        &["run", study.to_str().unwrap(), "--stage", "warmup"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let key = key_of(&plan(&d.store(), &study), "warmup");
    let meta = d
        .store()
        .join("entries")
        .join(key.as_str())
        .join("checkpoints/000000000200/zarr.json");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(meta).unwrap()).unwrap();
    let attrs = &json["attributes"];
    let parsed: whirl::stages::CheckpointAttributes =
        serde_json::from_value(attrs.clone()).expect("the attributes follow the schema's type");
    assert_eq!(
        &serde_json::to_value(&parsed).unwrap(),
        attrs,
        "no attribute outside the schema"
    );
    assert_eq!(parsed.state.step, 200);
    let arrays: Vec<&str> = parsed.digests.keys().map(String::as_str).collect();
    assert_eq!(
        arrays,
        ["positions", "scalars", "step", "velocity"],
        "inertia: the velocity is saved; no markers"
    );
}
