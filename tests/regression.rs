//! Regression values of quick runs, through the binary as a study runs them: the motor frequency
//! and the bend's growth rate of a relaxing and of a growing bend on the small filament (32^3,
//! a 56 nm filament, steady Stokes, 2000 steps each). What is pinned is what was measured
//! (2026-12-21, with the motor a couple: zero net force), to 1 % relative: the values' reproducibility, measured
//! on the same runs, is 1e-7 relative between f32 and f64 transforms and 1e-14 when the whole
//! scene is moved by whole grid cells, while a 3 % change in the motor force or the viscosity
//! moves the frequencies by about 3 %. A value that leaves its tolerance is a change in the
//! physics, to be explained (and the value re-measured) before the test is changed.

mod support;

use serde_json::Value;
use support::{run_steps, whirl, Dir};

/// The small filament (120 subunits per layer, 24 in the motor) in a 230 nm box on a 32^3 grid
/// (the paper's h = 7.1875 nm), steady Stokes, bent by 5e-3 /nm (11.6 degrees at the tip), at a
/// motor force where the bend relaxes (1e-12 dyne) and one where it grows (1e-10 dyne).
const STUDY: &str = r#"
version = 1
name = "regression"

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
id = "run"
kind = "run"
from = "filament"
duration_s = 0.01
checkpoint_every_s = 0.01
sweep = { "scene.motor_force_dyne" = [1e-12, 1e-10] }

[[stage]]
id = "outcome"
kind = "analyze"
from = "run"
window_s = [0.001, 0.01]
"#;

/// The tolerance of every pinned value, relative.
const TOLERANCE: f64 = 0.01;

/// Asserts `got` is within [`TOLERANCE`] of `measured`.
fn pinned(what: &str, got: f64, measured: f64) {
    let off = got / measured - 1.0;
    assert!(
        off.abs() < TOLERANCE,
        "{what}: {got} against the measured {measured} ({:+.2} %)",
        100.0 * off
    );
}

#[test]
fn a_relaxing_and_a_growing_bend_keep_their_frequencies_and_growth_rates() {
    let d = Dir::new("regression");
    let study = d.study(STUDY);
    let f = study.to_str().unwrap();
    assert_eq!(run_steps(&d.store(), &[f]), 2 * 2000);
    let out = whirl(&d.store(), &["show", f, "outcome", "--json"]);
    assert!(out.status.success());
    let rows: Value = serde_json::from_slice(&out.stdout).unwrap();
    let analysis = |force: &str| {
        rows.as_array()
            .unwrap()
            .iter()
            .find(|r| r["node"] == format!("outcome[motor_force_dyne={force}]"))
            .map(|r| r["result"].clone())
            .unwrap_or_else(|| panic!("no {force} in {rows}"))
    };
    let num = |a: &Value, k: &str| a[k].as_f64().unwrap_or_else(|| panic!("{k} in {a}"));
    let (relaxing, growing) = (analysis("1e-12"), analysis("1e-10"));
    // Both start from the same bend, and neither run is decided in 0.01 s.
    for a in [&relaxing, &growing] {
        pinned(
            "initial bend (deg)",
            num(a, "initial_bend_angle_deg"),
            11.5776,
        );
        assert_eq!(a["outcome"], "undecided", "{a}");
    }
    // While the bend relaxes, the motor turns at a frequency proportional to its force (Stokes):
    // 100 times the force, 106.9 times the frequency (the growing bend's whirl drags less).
    pinned(
        "motor frequency at 1e-12 dyne (Hz)",
        num(&relaxing, "motor_frequency_hz"),
        1.899343,
    );
    pinned(
        "motor frequency at 1e-10 dyne (Hz)",
        num(&growing, "motor_frequency_hz"),
        203.0894,
    );
    // The bend's growth rate over the window, and its halves (both of its sign: the window
    // fixes it).
    pinned(
        "growth rate at 1e-12 dyne (/s)",
        num(&relaxing, "growth_rate_per_s"),
        -2.966373,
    );
    pinned(
        "growth rate at 1e-10 dyne (/s)",
        num(&growing, "growth_rate_per_s"),
        24.22583,
    );
    let halves = |a: &Value| [0, 1].map(|k| a["growth_rate_halves_per_s"][k].as_f64().unwrap());
    let [r0, r1] = halves(&relaxing);
    pinned("first half's rate at 1e-12 dyne (/s)", r0, -1.345752);
    pinned("second half's rate at 1e-12 dyne (/s)", r1, -4.364033);
    let [g0, g1] = halves(&growing);
    pinned("first half's rate at 1e-10 dyne (/s)", g0, 0.9221168);
    pinned("second half's rate at 1e-10 dyne (/s)", g1, 48.83769);
    // The bends at the end.
    pinned(
        "final bend at 1e-12 dyne (deg)",
        num(&relaxing, "final_bend_angle_deg"),
        9.078353,
    );
    pinned(
        "largest bend at 1e-10 dyne (deg)",
        num(&growing, "max_bend_angle_deg"),
        13.11445,
    );
}
