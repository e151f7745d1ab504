//! `whirl simulate` as a user runs it: a short run from a scene file, the stability refusal,
//! and bad input.

use std::process::Command;

fn whirl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_whirl"))
        .args(args)
        .output()
        .expect("whirl runs")
}

/// A small scene (32^3, a 56 nm filament) as a user would write it.
const SMALL_SCENE: &str = r#"
grid = 32
box_nm = 230.0
initial_bend_per_nm = 2e-3
diagnostics_every = 10

[lattice]
subunits_per_layer = 120
motor_subunits = 24
"#;

fn scene_file(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("whirl-{name}-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn simulate_runs_a_scene_and_writes_its_diagnostics() {
    let scene = scene_file("small", SMALL_SCENE);
    let csv = scene.with_extension("csv");
    let out = whirl(&[
        "simulate",
        "--scene",
        scene.to_str().unwrap(),
        "--steps",
        "40",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("largest stable dt") && stdout.contains("done: 40 steps"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("step,time_s,motor_angle_rad"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5, "samples at steps 0, 10, 20, 30, 40");
    assert!(
        rows[4][2] > rows[1][2] && rows[1][2] > 0.0,
        "the motor turns counterclockwise"
    );
    std::fs::remove_file(scene).unwrap();
    std::fs::remove_file(csv).unwrap();
}

#[test]
fn simulate_refuses_a_dt_beyond_the_stability_estimate() {
    let scene = scene_file("unstable", SMALL_SCENE);
    let out = whirl(&[
        "simulate",
        "--scene",
        scene.to_str().unwrap(),
        "--steps",
        "10",
        "--dt-s",
        "1e-4",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("dt_s")
            && err.contains("largest stable dt")
            && err.contains("axis spring")
            && err.contains("--force"),
        "{err}"
    );
    // Forced, the run starts and the guard stops it with the step, the check and the point.
    let out = whirl(&[
        "simulate",
        "--scene",
        scene.to_str().unwrap(),
        "--steps",
        "200",
        "--dt-s",
        "1e-4",
        "--force",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("step ") && err.contains("point ") && !err.contains("panicked"),
        "{err}"
    );
    std::fs::remove_file(scene).unwrap();
}

#[test]
fn bad_scene_input_exits_2_naming_the_problem() {
    let cases = [
        ("zero-dt", format!("dt_s = 0.0\n{SMALL_SCENE}"), "dt_s"),
        (
            "negative-viscosity",
            format!("viscosity_poise = -1.0\n{SMALL_SCENE}"),
            "viscosity_poise",
        ),
        (
            "unknown-key",
            format!("motor_frequency_hz = 3.0\n{SMALL_SCENE}"),
            "motor_frequency_hz",
        ),
        (
            "odd-grid",
            SMALL_SCENE.replace("grid = 32", "grid = 33"),
            "grid",
        ),
        (
            "advection-without-inertia",
            format!("inertia = false\n{SMALL_SCENE}"),
            "advection",
        ),
        (
            "tiny-box",
            SMALL_SCENE.replace("box_nm = 230.0", "box_nm = 40.0"),
            "box_nm",
        ),
        (
            "bad-lambda",
            format!("spring = {{ law = \"tan\", lambda_nm = 0.0 }}\n{SMALL_SCENE}"),
            "lambda_nm",
        ),
    ];
    for (name, text, needle) in cases {
        let scene = scene_file(name, &text);
        let out = whirl(&[
            "simulate",
            "--scene",
            scene.to_str().unwrap(),
            "--steps",
            "1",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{name}: {err}"
        );
        std::fs::remove_file(scene).unwrap();
    }
}

#[test]
fn bench_prints_both_schemes_and_precisions_against_the_fft_floor() {
    let out = whirl(&["bench", "--grid", "32", "--repetitions", "3"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("FFT floor"), "{text}");
    // Both schemes, each in f64 and with f32 transforms, then each integrator per simulated
    // second from two bends.
    assert_eq!(text.matches("ms per step").count(), 10, "{text}");
    for integrator in ["explicit ", "implicit-tethers ", "ros2 "] {
        assert_eq!(
            text.lines()
                .filter(
                    |l| l.starts_with(integrator) && l.contains(" s per simulated s, a 15 s run ")
                )
                .count(),
            2,
            "{text}"
        );
    }
    assert_eq!(text.matches("3e6 steps").count(), 4, "{text}");
    assert_eq!(text.matches(", f32 transforms: ").count(), 2, "{text}");
}

#[test]
fn simulate_refuses_what_cannot_fit_or_end_and_an_unwritable_csv_before_running() {
    let cases: [(&str, Vec<&str>, &str); 5] = [
        ("huge grid", vec!["--grid", "4096"], "GiB"),
        ("grid 1024", vec!["--grid", "1024", "--stokes"], "MemTotal"),
        (
            "huge duration",
            vec!["--duration-s", "1e300", "--stokes"],
            "999999999999 steps",
        ),
        (
            "tiny dt",
            vec!["--dt-s", "1e-300", "--duration-s", "0.01", "--stokes"],
            "999999999999 steps",
        ),
        (
            "csv in a missing folder",
            vec!["--csv", "/nonexistent/dir/x.csv", "--steps", "100000000"],
            "/nonexistent/dir",
        ),
    ];
    for (name, args, needle) in cases {
        // Each would run for a long time (or abort) if not refused first.
        let out = whirl(&[&["simulate"], args.as_slice()].concat());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{name}: {err}"
        );
        assert!(
            String::from_utf8_lossy(&out.stdout).is_empty(),
            "{name}: nothing ran"
        );
    }
    assert!(!std::path::Path::new("/nonexistent/dir").exists());
}
