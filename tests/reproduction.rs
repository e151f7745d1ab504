//! The quick variants of the reproduction studies (studies/*-quick.toml), run for real: far
//! from onset, where the outcome is decided within the quick runs. Each asserts the paper's
//! qualitative result, which would fail if the physics (motor, elasticity, fluid) broke.

mod support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::Value;
use support::{run_steps as run, whirl, Dir};
use whirl::physics::units::value_text;
use whirl::store::{Key, Lookup, Store};

/// A study file of the repository.
fn study(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("studies")
        .join(name)
}

/// `whirl show --json` of a stage: one object per node.
fn show(store: &Path, study: &Path, stage: &str) -> Vec<Value> {
    let out = whirl(store, &["show", study.to_str().unwrap(), stage, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice::<Value>(&out.stdout)
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

/// The analysis result of the node whose id contains `part`.
fn result<'a>(rows: &'a [Value], part: &str) -> &'a Value {
    let row = rows
        .iter()
        .find(|r| r["node"].as_str().unwrap().contains(part))
        .unwrap_or_else(|| panic!("no node with {part} in {rows:?}"));
    &row["result"]
}

/// The number `key` of an analysis result.
fn num(result: &Value, key: &str) -> f64 {
    result[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {result}"))
}

/// Runs `file` up to its `outcome` stage in `store` and returns the steps executed and the
/// analysis results of the branches whose ids contain `small` and `large` (one warm-up, two
/// bent restarts).
fn two_branches(store: &Path, file: &Path, small: &str, large: &str) -> (u64, Value, Value) {
    let f = file.to_str().unwrap();
    let steps = run(store, &[f, "--stage", "outcome"]);
    let rows = show(store, file, "outcome");
    (
        steps,
        result(&rows, small).clone(),
        result(&rows, large).clone(),
    )
}

/// `whirl report` of `file` from `store` into `dir`/report: the folder and its report.md.
fn report(dir: &Dir, store: &Path, file: &Path) -> (PathBuf, String) {
    let out = dir.0.join("report");
    let o = whirl(
        store,
        &[
            "report",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    (out, md)
}

#[test]
fn table2_quick_twirls_below_onset_overwhirls_above_and_the_bisection_resumes() {
    let dir = Dir::new("table2-quick");
    let store = dir.store();
    let file = study("table2-quick.toml");
    let f = file.to_str().unwrap();
    // The moduli and the overwhirling case first: the report of a store holding one of the two
    // cases says so, and compares with the theory before the bisection has run.
    assert_eq!(run(&store, &[f, "--stage", "moduli"]), 0);
    let first = run(&store, &[f, "--stage", "outcome", "--branch", "1"]);
    let (_, partial) = report(&dir, &store, &file);
    assert!(
        partial.contains("(1 of 2 cases run to their end, the others listed below")
            && partial.contains("overwhirling at c = 1.5e-11 dyne; twirling below")
            && partial.contains("is not shown by these runs")
            && !partial.contains("twirling at c =")
            && partial.contains("`critical` is missing: run `whirl run")
            && partial.contains("- theory (6.1) with a = 11.5 nm: omega_c = "),
        "{partial}"
    );
    let steps = first + run(&store, &[f, "--stage", "outcome"]);
    let rows = show(&store, &file, "outcome");
    let low = result(&rows, "2.5e-12");
    let high = result(&rows, "1.5e-11");
    // The overwhirling run ends at its first overwhirled sample (end_at_overwhirling), the
    // twirling one runs its 50000 steps.
    let ended = (num(high, "overwhirl_time_s") / 5e-6).round() as u64;
    assert!(
        ended < 50_000 && steps == 50_000 + ended,
        "{steps} steps: {high}"
    );
    assert_eq!(num(high, "run_end_s"), num(high, "overwhirl_time_s"));
    // c = 0.5 c_c: the initial bend relaxes; c = 3 c_c: the tip falls below the motor.
    assert_eq!(low["outcome"], "twirling", "{low}");
    assert!(
        low["final_bend_angle_deg"].as_f64().unwrap()
            < 0.5 * low["initial_bend_angle_deg"].as_f64().unwrap()
    );
    assert_eq!(high["outcome"], "overwhirling", "{high}");
    assert!(
        high["max_bend_angle_deg"].as_f64().unwrap() > 90.0,
        "{high}"
    );
    // While twirling the frequency is proportional to the torque (Stokes): 6x the force turns
    // the motor several times faster even during the overwhirling run's start-up.
    let (fl, fh) = (
        low["motor_frequency_hz"].as_f64().unwrap(),
        high["motor_frequency_hz"].as_f64().unwrap(),
    );
    assert!(fl > 1.0 && fh > 3.0 * fl, "{fl} Hz, {fh} Hz");
    // The bend's growth rate over the window: the relaxing bend's tip nears the axis, the
    // overwhirling one's leaves it.
    let (gl, gh) = (
        num(low, "growth_rate_per_s"),
        num(high, "growth_rate_per_s"),
    );
    assert!(gl < 0.0 && gh > 0.0, "{gl} /s, {gh} /s");
    // Regression values, as measured (2026-12-21, the motor a couple), to 1 %: their reproducibility, measured on
    // the same two runs with f32 transforms in place of f64, is 2e-7 relative (frequencies) and
    // 3e-6 (growth rates); a 3 % change in the motor force or the viscosity moves the
    // frequencies by about 3 %. The overwhirling run's window is its start-up (0.0265 to
    // 0.053 s, before the bend passes 30 degrees).
    for (what, got, measured) in [
        ("twirling: motor frequency (Hz)", fl, 6.218107),
        ("twirling: growth rate (/s)", gl, -2.459607),
        ("overwhirling: motor frequency (Hz)", fh, 44.34686),
        ("overwhirling: growth rate (/s)", gh, 24.19932),
        (
            "overwhirling: largest bend (deg)",
            num(high, "max_bend_angle_deg"),
            103.8803,
        ),
    ] {
        assert!(
            (got / measured - 1.0).abs() < 0.01,
            "{what}: {got} against the measured {measured}"
        );
    }
    // The tip falls below the motor at the sample of 0.126 s (one every 1 ms): at most one
    // sample either way.
    let fell = num(high, "overwhirl_time_s");
    assert!((fell - 0.126).abs() < 1.5e-3, "{high}");

    // The bisection reuses both ends (same keys as the sweep's runs) and probes the midpoint;
    // interrupted by SIGKILL during the probe, the rerun continues the probe's trajectory.
    let mut child = Command::new(env!("CARGO_BIN_EXE_whirl"))
        .args([
            "--store",
            store.to_str().unwrap(),
            "run",
            f,
            "--stage",
            "critical",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Progress lines go to stderr.
    let lines = BufReader::new(child.stderr.take().unwrap()).lines();
    for line in lines {
        let line = line.unwrap();
        if line.contains("step 15000/50000") {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    // `whirl plan` says how far the bisection is, and `whirl gc` keeps its partial probe's
    // run (the resume below continues it).
    let o = whirl(&store, &["plan", f]);
    let plan = String::from_utf8_lossy(&o.stdout);
    assert!(
        plan.contains("in progress: 2 probe(s) run to their end (2.5e-12 twirling, 1.5e-11 overwhirling); the next, at scene.motor_force_dyne = 8.75e-12: partial: resumes from step"),
        "{plan}"
    );
    // The report shows the bisection as far as it is: its bracket so far, and how to go on.
    let (_, in_progress) = report(&dir, &store, &file);
    assert!(
        in_progress.contains("Critical frequency, study `table2-quick`: ours in [")
            && in_progress.contains("(motor force in [2.5e-12, 1.5e-11] dyne; in progress: 2 probe(s) run to their end; the next at scene.motor_force_dyne = 8.75e-12)")
            && in_progress.contains("`critical`: in progress: 2 probe(s) run to their end"),
        "{in_progress}"
    );
    let o = whirl(&store, &["gc", f]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let resumed = run(&store, &[f, "--stage", "critical"]);
    assert!(
        (50_000 - 15_000..50_000).contains(&resumed),
        "{resumed} steps after the kill"
    );
    let bisect = &show(&store, &file, "critical")[0]["result"];
    let probes = bisect["probes"].as_array().unwrap();
    assert_eq!(probes[0]["outcome"], "twirling");
    assert_eq!(probes[1]["outcome"], "overwhirling");
    assert_eq!(
        probes[2]["value"].as_f64().unwrap(),
        0.5 * (2.5e-12 + 1.5e-11)
    );
    // The ends are the sweep's own runs.
    let sweep_keys: Vec<String> = show(&store, &file, "twirl")
        .iter()
        .map(|r| r["key"].as_str().unwrap().to_string())
        .collect();
    for p in &probes[..2] {
        assert!(sweep_keys.contains(&p["run_key"].as_str().unwrap().to_string()));
    }
    // The midpoint is too short a run to tell its outcome; the `onset` bisection over the same
    // bracket decides its probes by the sign of their growth rate instead, so it goes on (its
    // first midpoint is the same run), each decided midpoint halving the bracket. Its third
    // midpoint, 0.81 of the theory's c_c, relaxes fast over the first half of the window
    // (the start-up) and grows slowly over the second: the window does not fix its sign, so
    // the bisection stops there with the bracket of the first two.
    assert_eq!(probes[2]["outcome"], "undecided", "{bisect}");
    assert!(bisect["status"].as_str().unwrap().starts_with("stopped:"));
    let onset_steps = run(&store, &[f, "--stage", "onset"]);
    let onset = &show(&store, &file, "onset")[0]["result"];
    let onset_probes = onset["probes"].as_array().unwrap();
    assert_eq!(onset["decide"], "growth_rate", "{onset}");
    assert_eq!(onset_probes.len(), 5, "{onset}");
    assert_eq!(onset_probes[2]["run_key"], probes[2]["run_key"]);
    assert_eq!(onset_steps, 2 * 50_000);
    let rates = |p: &Value| {
        let a = &p["analysis"];
        let halves = [0, 1].map(|k| a["growth_rate_halves_per_s"][k].as_f64().unwrap());
        (num(a, "growth_rate_per_s"), halves)
    };
    let last = &onset_probes[4];
    let (sigma, halves) = rates(last);
    assert!(halves.iter().any(|&h| (h < 0.0) != (sigma < 0.0)), "{last}");
    assert!(
        onset["status"].as_str().unwrap().starts_with(&format!(
            "stopped: scene.motor_force_dyne = {} is undecided with a growth rate of a sign the window does not fix",
            value_text(num(last, "value"))
        )),
        "{onset}"
    );
    let [lo, hi] = [0, 1].map(|k| onset["bracket"][k].as_f64().unwrap());
    assert!(
        ((hi - lo) / ((1.5e-11 - 2.5e-12) / 4.0) - 1.0).abs() < 1e-9,
        "{onset}"
    );
    let rates_at = |c: f64| rates(onset_probes.iter().find(|p| p["value"] == c).unwrap());
    let ((sigma_lo, halves_lo), (sigma_hi, halves_hi)) = (rates_at(lo), rates_at(hi));
    assert!(
        sigma_lo < 0.0 && halves_lo.iter().all(|&h| h < 0.0),
        "{onset}"
    );
    assert!(
        sigma_hi >= 0.0 && halves_hi.iter().all(|&h| h >= 0.0),
        "{onset}"
    );
    // A rerun computes nothing.
    assert_eq!(run(&store, &[f]), 0);
    // A flipped byte in the overwhirled run's last series segment: the rerun recomputes it from
    // the checkpoint before (every 5000 steps) and ends at the same sample.
    let twirls = show(&store, &file, "twirl");
    let high_key = twirls
        .iter()
        .find(|r| r["node"].as_str().unwrap().contains("1.5e-11"))
        .map(|r| r["key"].as_str().unwrap())
        .unwrap();
    let chunk = store
        .join("entries")
        .join(high_key)
        .join(format!("series/{ended:012}/tip_height_nm/c/0"));
    let mut bytes = std::fs::read(&chunk).unwrap();
    bytes[10] ^= 0x01;
    std::fs::write(&chunk, bytes).unwrap();
    assert_eq!(run(&store, &[f]), ended - (ended - 1) / 5_000 * 5_000);
    assert!(whirl(&store, &["verify"]).status.success());

    // The report holds both cases, the paper's table and the figures, from the store alone.
    let (out, md) = report(&dir, &store, &file);
    for needle in [
        "(2 of 2 cases run to their end): twirling at c = 2.5e-12 dyne, overwhirling at c = 1.5e-11 dyne; twirling below and overwhirling above a critical force is reproduced.",
        "on the line through the growth rates of the two runs nearest it, of the 5 runs of the sweep and the bisections (interpolated between a run that relaxes and one that grows",
        "Onset bracket (the sign of the bend's growth rate), study `table2-quick`: ours in [",
        "| 2.5000e-12 |",
        "| 1.5000e-11 |",
        "overwhirling",
        "2.7855",
        "M_c",
    ] {
        assert!(
            md.contains(needle),
            "{needle} missing from the report:\n{md}"
        );
    }
    // The onset line names the rate whose window does not fix its sign.
    let unfixed = format!(
        "The window does not fix the sign of the rate at c = {:.4e} dyne",
        num(last, "value")
    );
    assert!(
        md.contains(&unfixed),
        "{unfixed} missing from the report:\n{md}"
    );
    // The linear onset brackets the theory's critical torque, M_c = 8.865 A / L of this lattice's
    // bending modulus: the lattice, the motor and the fluid together turn the whirl on where
    // the resistive-force theory says.
    let torque = md
        .split("- onset base torque: ours in [")
        .nth(1)
        .and_then(|rest| rest.split("i.e. [").nth(1))
        .and_then(|rest| rest.split(']').next())
        .unwrap_or_else(|| panic!("no onset torque in the report:\n{md}"));
    let m: Vec<f64> = torque.split(", ").map(|x| x.parse().unwrap()).collect();
    assert!(
        m[0] < 1.0 && 1.0 < m[1],
        "onset in [{}, {}] M_c",
        m[0],
        m[1]
    );
    for fig in [
        "table2_motor_angle.png",
        "table2_twirling_side.png",
        "table2_overwhirling_top.png",
        "table2_bend_angle.png",
    ] {
        // Each study's figures in its own subfolder, linked from the Markdown.
        let bytes = std::fs::read(out.join("table2-quick").join(fig)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{fig}");
        assert!(md.contains(&format!("](table2-quick/{fig})")), "{fig}");
    }
    assert!(md.contains(&format!(
        "| {ended} | {:.4} | overwhirled at {:.2} s (step {ended}): the tip fell below the top of the motor part |",
        ended as f64 * 5e-6,
        ended as f64 * 5e-6
    )));
    // The probes' runs are in the runs table, each trajectory once: the ends are the sweep's,
    // the shared midpoint the outcome bisection's.
    let mid = onset_probes[2]["value"].as_f64().unwrap();
    assert!(md.contains(&format!(
        "| `critical[scene.motor_force_dyne={}]` | 50000 |",
        value_text(mid)
    )));
    assert!(!md.contains(&format!(
        "`onset[scene.motor_force_dyne={}]`",
        value_text(mid)
    )));
    for p in &onset_probes[3..] {
        let v = p["value"].as_f64().unwrap();
        let line = format!(
            "| `onset[scene.motor_force_dyne={}]` | 50000 |",
            value_text(v)
        );
        assert!(md.contains(&line), "{line} missing from the report:\n{md}");
    }

    // A state after the end of the overwhirled run cannot be had: exit 2, saying why.
    let text = std::fs::read_to_string(&file).unwrap();
    let late = dir.0.join("late.toml");
    let perturb = "[[stage]]\nid = \"late\"\nkind = \"perturb\"\nfrom = { stage = \"twirl\", step = 45000 }\nbend_per_nm = 1e-3\n";
    std::fs::write(&late, format!("{text}\n{perturb}")).unwrap();
    let o = whirl(&store, &["run", late.to_str().unwrap(), "--stage", "late"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("cannot be reached: the run overwhirled at")
            && err.contains(&format!("(step {ended}): the tip fell below")),
        "{err}"
    );
    // Without end_at_overwhirling on `twirl`, the overwhirled run's trajectory continues from
    // where it ended (runs of either kind share it), and its analysis covers the whole run.
    let full = dir.0.join("full.toml");
    std::fs::write(&full, text.replacen("end_at_overwhirling = true", "", 1)).unwrap();
    let full_steps = run(&store, &[full.to_str().unwrap(), "--stage", "outcome"]);
    assert_eq!(full_steps, 50_000 - ended);
    let whole = show(&store, &full, "outcome");
    let whole = result(&whole, "1.5e-11");
    assert_eq!(whole["outcome"], "overwhirling", "{whole}");
    assert_eq!(num(whole, "run_end_s"), 0.25);
    assert_eq!(
        num(whole, "overwhirl_time_s"),
        num(high, "overwhirl_time_s")
    );
}

/// At 0.94 M_c of the theory (sub-critical by the theory) one warm-up, two restarts: the small
/// bend stays near straight (in the small steady whirl a straight start also grows into) while
/// the large one settles into a steady large-amplitude whirl (the `whirling` outcome). Two end
/// states at one force from two initial bends, with a steady whirl where the paper saw
/// overwhirling (longer filaments overwhirl: docs/results/explicit-runs.md).
#[test]
fn bistability_quick_one_warmup_small_bend_stays_straight_large_bend_whirls_steadily() {
    let dir = Dir::new("bistability-quick");
    let store = dir.store();
    let file = study("bistability-quick.toml");
    // The warm-up (20000 steps) once, then the two branches (100000 steps each) from its end.
    let (steps, small, large) = two_branches(&store, &file, "0.002", "0.026");
    assert_eq!(steps, 20_000 + 2 * 100_000);
    let (small, large) = (&small, &large);
    assert!(num(small, "initial_bend_angle_deg") < 15.0, "{small}");
    assert!(num(large, "initial_bend_angle_deg") > 120.0, "{large}");
    // The small bend neither grows nor leaves twirling.
    assert!(num(small, "max_bend_angle_deg") < 20.0, "{small}");
    assert!(num(small, "final_bend_angle_deg") < 15.0, "{small}");
    assert!(!["whirling", "overwhirling"].contains(&small["outcome"].as_str().unwrap()));
    // The large one loses part of its bend and then holds it, the tip above the motor.
    assert_eq!(large["outcome"], "whirling", "{large}");
    let final_large = num(large, "final_bend_angle_deg");
    assert!((60.0..110.0).contains(&final_large), "{large}");
    assert!(num(large, "min_tip_height_nm") > 0.0, "{large}");
    assert!(final_large > 4.0 * num(small, "final_bend_angle_deg"));
    // The same force turns the motor at nearly the same rate, bent or not.
    let (fs, fl) = (
        num(small, "motor_frequency_hz"),
        num(large, "motor_frequency_hz"),
    );
    assert!((fs - fl).abs() < 0.2 * fs, "{fs} Hz, {fl} Hz");
    // The bisection on the bend shares the two branches' runs as its ends (the bent state's
    // digest is the perturb stage's): `whirl plan` replays it from the store, computing nothing.
    let o = whirl(&store, &["plan", file.to_str().unwrap()]);
    let plan = String::from_utf8_lossy(&o.stdout);
    let ends = format!(
        "2 probe(s) run to their end (2e-3 {}, 2.6e-2 whirling)",
        small["outcome"].as_str().unwrap()
    );
    assert!(
        plan.contains(&ends),
        "{ends} missing from the plan:\n{plan}"
    );
    // The report shows it as far as it is: its probes' table and the same words as the plan.
    let (_, md) = report(&dir, &store, &file);
    assert!(
        md.contains("`critical`: ") && md.contains(&ends) && md.contains("| 2.6000e-2 |"),
        "{md}"
    );
}

/// The three-quarter-length filament at 0.95 c_c of the theory (sub-critical: a small bend does
/// not grow): one warm-up, two restarts; the small bend stays near straight while the large one
/// overwhirls, the tip falling below the motor: the paper's two outcomes at one force from two
/// initial bends (section 6), on a filament slender enough not to hold a steady whirl.
#[test]
fn bistability_three_quarter_small_bend_stays_straight_large_bend_overwhirls() {
    let dir = Dir::new("bistability-three-quarter");
    let store = dir.store();
    let file = study("bistability-three-quarter.toml");
    // The warm-up (20000 steps of 1e-5 s) once, then the two branches (140000 steps each, but
    // the overwhirling one ends at its first overwhirled sample: end_at_overwhirling).
    let (steps, small, large) = two_branches(&store, &file, "0.00106", "0.0154");
    let ended = (num(&large, "overwhirl_time_s") / 1e-5).round() as u64;
    assert_eq!(steps, 20_000 + 140_000 + ended, "{large}");
    let (small, large) = (&small, &large);
    assert!(num(small, "initial_bend_angle_deg") < 12.0, "{small}");
    assert!(num(large, "initial_bend_angle_deg") > 120.0, "{large}");
    // The small bend does not grow and does not leave the near-straight state.
    assert!(num(small, "max_bend_angle_deg") < 12.0, "{small}");
    assert!(num(small, "min_tip_height_nm") > 150.0, "{small}");
    assert!(!["whirling", "overwhirling"].contains(&small["outcome"].as_str().unwrap()));
    // The large one overwhirls: the tip below the top of the motor part, after the bend has
    // dropped to about 90 degrees and held (so not at once: the state is a transient).
    assert_eq!(large["outcome"], "overwhirling", "{large}");
    let t = num(large, "overwhirl_time_s");
    assert!((0.5..1.4).contains(&t), "{large}");
    assert!(num(large, "min_tip_height_nm") < 0.0, "{large}");

    let (_, md) = report(&dir, &store, &file);
    assert!(
        md.contains("; 2 of 2 cases run to their end): overwhirling at bend 1.54e-2 /nm, undecided at bend 1.06e-3 /nm; small bends stay near straight and large ones overwhirl at the same force"),
        "{md}"
    );
}

/// Nonlinear springs quick (c = 1.5e-11 dyne, where linear springs overwhirl): the exp law
/// (6.6) with lambda = 5 nm stiffens the links as they stretch, and the filament overwhirls
/// later, not never (the paper: the laws can delay the breakdown, never stabilise a whirl). Two
/// of the study's five branches, so the report says how many have run.
#[test]
fn nonlinear_quick_the_exp_law_delays_overwhirling() {
    let dir = Dir::new("nonlinear-quick");
    let store = dir.store();
    let file = study("nonlinear-quick.toml");
    let f = file.to_str().unwrap();
    for branch in ["0", "4"] {
        run(&store, &[f, "--stage", "outcome", "--branch", branch]);
    }
    let rows = show(&store, &file, "outcome");
    let linear = result(&rows, "law = \"linear\"");
    let exp = result(&rows, "lambda_nm = 5.0, law = \"exp\"");
    assert_eq!(linear["outcome"], "overwhirling", "{linear}");
    assert_eq!(exp["outcome"], "overwhirling", "{exp}");
    let (tl, te) = (
        num(linear, "overwhirl_time_s"),
        num(exp, "overwhirl_time_s"),
    );
    assert!(te > 1.3 * tl, "linear {tl} s, exp {te} s");
    let (_, md) = report(&dir, &store, &file);
    assert!(
        md.contains("(2 of 5 cases run to their end, the others listed below with why: the command that runs them, or where the guard stopped their run): overwhirling turned into twirling by no nonlinear law in these runs; steady whirling (the paper: never stabilised) in no run; runs undecided: 0."),
        "{md}"
    );
}

/// Pumping quick (c = 7e-12 dyne, just past onset): the markers on six rings around the
/// filament are carried along its axis while the bend grows, and the analysis measures the mean
/// flow (src/physics/flow.rs). What is asserted is what we measured (docs/results/explicit-runs.md):
/// in a band around the whirling free part (25 to 90 nm from the axis) the fluid flows toward
/// the free end (the paper's Fig. 12), while the markers, 30 nm from the axis, drift the other
/// way beside the free end: the rings beside the
/// motor part move toward the free end, those beside the free end toward the motor, faster, so
/// their mean drift is toward the motor. A change in these signs is a change in the flow the
/// filament makes, to be explained before the test is changed.
#[test]
fn pumping_quick_fluid_flows_toward_the_free_end_while_markers_sink_beside_it() {
    let dir = Dir::new("pumping-quick");
    let store = dir.store();
    let file = study("pumping-quick.toml");
    let f = file.to_str().unwrap();
    assert_eq!(run(&store, &[f]), 50_000);
    let rows = show(&store, &file, "outcome");
    let outcome = result(&rows, "outcome");
    // Past onset: the bend grows instead of relaxing.
    assert_ne!(outcome["outcome"], "twirling", "{outcome}");
    assert!(num(outcome, "final_bend_angle_deg") > 1.5 * num(outcome, "initial_bend_angle_deg"));

    // The mean flow <u_z>(r, z) (nm/s) averaged over the free part's height, where the
    // straight filament's free part lies (0 to 93.5 nm above the motor part), in bands of r.
    let key: Key = rows[0]["key"].as_str().unwrap().parse().unwrap();
    let Lookup::Found(analysis) = Store::open_existing(&store)
        .unwrap()
        .load_result(&key)
        .unwrap()
    else {
        panic!("no analysis {key}")
    };
    assert_eq!(analysis.attrs["flow_states"], 17, "{}", analysis.attrs);
    let array = |name: &str| analysis.array(name).unwrap().as_f64().unwrap().to_vec();
    let (radius, height, axial) = (
        array("flow_radius"),
        array("flow_height"),
        array("flow_axial_velocity"),
    );
    let band = |r: [f64; 2]| {
        let mut cells = Vec::new();
        for (row, &z) in axial.chunks(radius.len()).zip(&height) {
            for (&u, &rj) in row.iter().zip(&radius) {
                if (0.0..93.5e-7).contains(&z) && (r[0] * 1e-7..=r[1] * 1e-7).contains(&rj) {
                    cells.push(u * 1e7);
                }
            }
        }
        cells.iter().sum::<f64>() / cells.len() as f64
    };
    // Two to five filament radii from the axis: toward the free end (measured +2.5 nm/s); at the
    // markers' 30 nm as well (+2.8); inside the filament's radius, toward the motor (-15).
    let (beside, at_markers, inside) = (band([23.0, 57.5]), band([28.0, 32.0]), band([0.0, 11.5]));
    assert!(beside > 1.0, "{beside} nm/s");
    assert!(at_markers > 1.0, "{at_markers} nm/s");
    assert!(inside < -5.0, "{inside} nm/s");

    let (out, md) = report(&dir, &store, &file);
    assert!(
        md.contains("the mean flow (the fluid's own velocity")
            && md.contains("the paper's direction"),
        "{md}"
    );
    // The per-ring table: | ring | height / filament length | displacement (nm) | rate (nm/s) |
    let rings: Vec<(f64, f64)> = md
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            let ring = cells.first()?.parse::<usize>().ok()?;
            (cells.len() == 4).then(|| {
                let height: f64 = cells[1].parse().unwrap();
                assert!((height - (ring as f64 - 0.5) / 6.0).abs() < 1e-3, "{l}");
                (height, cells[3].parse().unwrap())
            })
        })
        .collect();
    assert_eq!(rings.len(), 6, "{md}");
    let rates: Vec<f64> = rings.iter().map(|r| r.1).collect();
    assert!(rates[0] > 0.0 && rates[1] > 0.0, "{rates:?}");
    assert!(rates[4] < 0.0 && rates[5] < 0.0, "{rates:?}");
    assert!(rates[5].abs() > 3.0 * rates[0].abs(), "{rates:?}");
    let mean = md
        .lines()
        .find_map(|l| l.split("mean axial marker drift ").nth(1))
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no mean drift in\n{md}"));
    assert!(mean < 0.0, "{mean} nm/s");
    for fig in [
        "pumping_drift_1.png",
        "pumping_trails_1.png",
        "pumping_mean_flow_1.png",
    ] {
        let bytes = std::fs::read(out.join("pumping-quick").join(fig)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{fig}");
    }
}

/// What the onset depends on, quick variant: the half-length filament's growth-rate bisection
/// on 32^3 and 48^3 in its 230 nm box, and on 48^3 in a 345 nm box (the 32^3 mesh width).
/// What is asserted is what we measured (docs/results/convergence.md): the finer mesh makes
/// the filament thinner to the fluid (the motor frequency at 2.5e-12 dyne rises 1.6 times, the
/// twirl's hydrodynamic radius falls from 20.3 to 15.9 nm) and moves the onset torque above
/// the theory's 8.865 A / L, which the coarse bracket holds; the wider box changes the
/// frequency by 0.2 %. A change here is a change in the model's grid dependence.
#[test]
fn convergence_quick_the_onset_follows_the_mesh_width_not_the_box() {
    let dir = Dir::new("convergence-quick");
    let store = dir.store();
    let file = study("convergence-quick.toml");
    let f = file.to_str().unwrap();
    // Three bisections: both ends and two midpoints each, 10000 steps a probe; on 32^3 in both
    // boxes the first midpoint's window does not fix its sign at 0.25 s, and it runs on to
    // 0.325 s, where it does (growing).
    assert_eq!(run(&store, &[f]), 12 * 10_000 + 2 * 3_000);
    let grid = show(&store, &file, "onset_grid");
    let (coarse, fine) = (result(&grid, "grid=32"), result(&grid, "grid=48"));
    let wide = &show(&store, &file, "onset_box")[0]["result"];
    for r in [coarse, wide] {
        assert_eq!(r["status"], "bracketed", "{r}");
        let p = &r["probes"][2];
        assert_eq!(num(p, "value"), 5e-12, "{r}");
        assert!(
            (num(&p["analysis"], "run_end_s") - 0.325).abs() < 1e-9,
            "{p}"
        );
        assert_eq!(p["analysis"]["ending"]["reason"], "sign_fixed", "{p}");
    }
    let low_frequency = |r: &Value| {
        let p = &r["probes"][0];
        assert_eq!(num(p, "value"), 2.5e-12, "{r}");
        num(&p["analysis"], "motor_frequency_hz")
    };
    let (fc, ff, fw) = (
        low_frequency(coarse),
        low_frequency(fine),
        low_frequency(wide),
    );
    assert!(ff > 1.4 * fc, "32^3 {fc} Hz, 48^3 {ff} Hz");
    assert!(
        (fw / fc - 1.0).abs() < 0.01,
        "230 nm box {fc} Hz, 345 nm {fw} Hz"
    );
    assert_eq!(fine["status"], "bracketed", "{fine}");

    let (out, md) = report(&dir, &store, &file);
    // The finding: "[lo, hi] at `stage` (h = .. nm, a_eff = .. nm)" per bisection.
    let finding = |stage: &str| -> ([f64; 2], f64) {
        let line = md
            .lines()
            .find(|l| l.starts_with("- What the onset depends on"))
            .unwrap_or_else(|| panic!("no finding in the report:\n{md}"));
        let part = line
            .split("; ")
            .find(|p| p.contains(&format!("at `{stage}`")))
            .unwrap_or_else(|| panic!("no {stage} in {line}"));
        let (before, after) = part.split_once(" at `").unwrap();
        let bracket = before.rsplit_once('[').unwrap().1.trim_end_matches(']');
        let m: Vec<f64> = bracket.split(", ").map(|x| x.parse().unwrap()).collect();
        let a_eff = after
            .split("a_eff = ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap();
        ([m[0], m[1]], a_eff.parse().unwrap())
    };
    let (torque_coarse, a_coarse) = finding("onset_grid[grid=32]");
    let (torque_fine, a_fine) = finding("onset_grid[grid=48]");
    assert!(
        torque_coarse[0] < 8.865 && 8.865 < torque_coarse[1],
        "{torque_coarse:?}"
    );
    assert!(torque_fine[0] > 1.2 * 8.865, "{torque_fine:?}");
    assert!(a_fine < 0.85 * a_coarse, "a_eff {a_coarse} and {a_fine} nm");
    assert!(md.contains("| `onset_box` | 48^3 | 345 | 7.19 |"), "{md}");
    assert!(out
        .join("convergence-quick")
        .join("convergence_onset_torque.png")
        .is_file());
}
