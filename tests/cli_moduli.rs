//! The `whirl moduli` command as a user runs it: the JSON keys, the table, bad input.

use std::process::Command;

fn whirl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_whirl"))
        .args(args)
        .output()
        .expect("whirl runs")
}

#[test]
fn moduli_json_has_the_documented_keys_and_the_papers_values() {
    let out = whirl(&["moduli", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let a = v["bend_modulus_per_s0_cm3"].as_f64().unwrap();
    let c = v["twist_modulus_per_s0_cm3"].as_f64().unwrap();
    assert!((a / 6.1278e-18 - 1.0).abs() < 0.01);
    assert!((c / 3.9753e-18 - 1.0).abs() < 0.02);
    assert_eq!(v["points"], 1178);
    assert_eq!(v["links"], 9921);
    let w = v["omega_c_per_s"]["231.4nm"].as_f64().unwrap();
    assert!((w / 62.0299 - 1.0).abs() < 0.01, "omega_c(231.4 nm) = {w}");
    assert!(v["omega_c_per_s"]["278.2nm"].as_f64().unwrap() < w);
    assert!(v["bend_fit_range_per_cm"][1].as_f64().unwrap() > 0.0);
    assert!(v["twist_fit_range_rad_per_cm"][1].as_f64().unwrap() > 0.0);
}

#[test]
fn moduli_table_names_both_values() {
    let out = whirl(&["moduli"]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("A / S0") && text.contains("6.1278e-18") && text.contains("C / S0"),
        "{text}"
    );
}

#[test]
fn moduli_writes_fig8_csv_and_png() {
    let dir = std::env::temp_dir().join(format!("whirl-fig8-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let out = whirl(&["moduli", "--csv", d, "--png", d]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("fig8_bend.csv")).unwrap();
    assert_eq!(csv.lines().count(), 22, "a header and 21 samples");
    // Each sample beside the fitted parabola E = (modulus / 2) x^2 L_f: one parabola through the
    // origin (E / x^2 the same at every sample), and within 1 % of the lattice's energy (the
    // misfit measured: 1e-6 relative for the bend, 0.3 % for the twist at its largest x).
    for (name, header) in [
        (
            "fig8_bend.csv",
            "curvature_per_cm,energy_erg,fit_energy_erg",
        ),
        (
            "fig8_twist.csv",
            "twist_density_rad_per_cm,energy_erg,fit_energy_erg",
        ),
    ] {
        let text = std::fs::read_to_string(dir.join(name)).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(header), "{name}");
        let rows: Vec<[f64; 3]> = lines
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        let curvature = rows.last().map(|r| r[2] / (r[0] * r[0])).unwrap();
        assert!(curvature > 0.0, "{name}: {rows:?}");
        for [x, energy, fit] in rows {
            if x == 0.0 {
                assert_eq!(fit, 0.0, "{name}");
                continue;
            }
            assert!(
                (fit / (x * x) / curvature - 1.0).abs() < 1e-12,
                "{name}: at {x}: {fit}"
            );
            assert!(
                (fit / energy - 1.0).abs() < 0.01,
                "{name}: at {x}: {fit} vs {energy}"
            );
        }
    }
    let png = std::fs::read(dir.join("fig8_twist.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_lattice_parameters_exit_2_with_a_message_naming_them() {
    for (flag, value, name) in [
        ("--inner-radius-nm", "12", "inner_radius_nm"),
        ("--outer-radius-nm", "0", "outer_radius_nm"),
        ("--rise-nm", "-0.5", "rise_nm"),
        ("--subunits-per-layer", "50", "subunits_per_layer"),
        ("--samples", "1", "samples"),
    ] {
        let out = whirl(&["moduli", &format!("{flag}={value}")]);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name) && err.contains("must"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
