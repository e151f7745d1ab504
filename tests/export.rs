//! `whirl export --vtk` read back by VTK's own reader (tests/python/read_vtk.py) and checked
//! here too; `examples/read_store.py` (zarr-python) against `whirl show --json`; `whirl
//! completions`; the examples of `whirl --help`. The Python parts fail when `.ci/run` requires
//! them (`WHIRL_REQUIRE_PYTHON`); elsewhere they skip when their packages are missing, saying
//! so and recording the skip for `make test`'s count (`support::python_has`).

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{json, Value};
use support::{python_has, snapshot, whirl, Dir, Skip};

/// The tiny scene of tests/support (16^3 grid, a 28 nm filament, 8 markers; steady Stokes) as a
/// study: the lattice, a run swept over the motor force (two branches, checkpoints every 4
/// steps and at the end) and an unswept run.
const STUDY: &str = r#"
version = 1
name = "export"

[scene]
grid = 16
box_nm = 115.0
inertia = false
advection = false
initial_bend_per_nm = 2e-3
diagnostics_every = 2
markers = { radius_nm = 20.0, around = 4, along = 2 }

[scene.lattice]
subunits_per_layer = 60
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "spin"
kind = "run"
from = "filament"
duration_s = 5e-5
checkpoint_every_s = 2e-5
sweep = { "scene.motor_force_dyne" = [2e-12, 3e-12] }

[[stage]]
id = "short"
kind = "run"
from = "filament"
duration_s = 1e-5
checkpoint_every_s = 5e-6
"#;

fn ok(out: &std::process::Output) -> String {
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// `whirl show STUDY STAGE --json`.
fn show(store: &Path, study: &Path, stage: &str) -> Vec<Value> {
    let out = whirl(store, &["show", study.to_str().unwrap(), stage, "--json"]);
    serde_json::from_str::<Value>(&ok(&out))
        .unwrap()
        .as_array()
        .unwrap()
        .clone()
}

/// Runs a Python script with `args`; its standard output as JSON.
fn python_json(script: &str, args: &[&Path]) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(script);
    let out = Command::new("python3")
        .arg(path)
        .args(args)
        .output()
        .unwrap();
    serde_json::from_str(&ok(&out)).unwrap_or_else(|e| {
        panic!(
            "{script} printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// The (timestep, file) entries of a .pvd collection, parsed here without an XML library.
fn pvd(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains("<VTKFile type=\"Collection\""), "{text}");
    let attr = |line: &str, name: &str| {
        let start = line.find(&format!("{name}=\"")).unwrap() + name.len() + 2;
        line[start..start + line[start..].find('"').unwrap()].to_string()
    };
    text.lines()
        .filter(|l| l.contains("<DataSet "))
        .map(|l| (attr(l, "timestep").parse().unwrap(), attr(l, "file")))
        .collect()
}

/// The value of the FieldData array `name` of a .vtp: its appended bytes at its offset.
fn vtp_field_f64(bytes: &[u8], name: &str) -> f64 {
    let text = String::from_utf8_lossy(bytes);
    let decl = text
        .find(&format!("Name=\"{name}\""))
        .unwrap_or_else(|| panic!("no array {name}"));
    let rest = &text[decl..];
    let off_at = rest.find("offset=\"").unwrap() + 8;
    let offset: usize = rest[off_at..off_at + rest[off_at..].find('"').unwrap()]
        .parse()
        .unwrap();
    let data = bytes
        .windows(32)
        .position(|w| w.starts_with(b"<AppendedData encoding=\"raw\">"))
        .unwrap();
    let underscore = data + bytes[data..].iter().position(|&b| b == b'_').unwrap() + 1;
    let at = underscore + offset;
    assert_eq!(&bytes[at..at + 8], &8u64.to_le_bytes(), "{name}: one f64");
    f64::from_le_bytes(bytes[at + 8..at + 16].try_into().unwrap())
}

#[test]
fn export_writes_what_vtk_reads_and_only_reads_the_store() {
    let d = Dir::new("export");
    let study = d.study(STUDY);
    let s = study.to_str().unwrap();
    let store = d.store();
    ok(&whirl(&store, &["run", s]));
    let spin = show(&store, &study, "spin");
    let short = show(&store, &study, "short");
    let lattice = show(&store, &study, "filament");
    let links = lattice[0]["result"]["links"].as_u64().unwrap();
    let points = lattice[0]["result"]["points"].as_u64().unwrap();
    assert_eq!(points, 120);

    let before = snapshot(&store);
    let vtk = d.0.join("vtk");
    let out = ok(&whirl(
        &store,
        &["export", s, "spin", "--vtk", vtk.to_str().unwrap()],
    ));
    assert!(out.contains("whirl export: 2 branches"), "{out}");
    let vtk_short = d.0.join("vtk-short");
    ok(&whirl(
        &store,
        &["export", s, "short", "--vtk", vtk_short.to_str().unwrap()],
    ));
    assert!(before == snapshot(&store), "export changed the store");

    // One subfolder per branch, named by its sweep value; the unswept stage in the folder itself.
    let mut branches = Vec::new();
    for (b, dir) in spin
        .iter()
        .map(|b| {
            let node = b["node"].as_str().unwrap();
            (
                b,
                vtk.join(whirl::output::export::branch_folder(node, "spin")),
            )
        })
        .chain(short.iter().map(|b| (b, vtk_short.clone())))
    {
        let steps: Vec<u64> = serde_json::from_value(b["checkpoints"].clone()).unwrap();
        assert!(steps.len() >= 3 && steps[0] == 0, "{steps:?}");
        let fil = pvd(&dir.join("filament.pvd"));
        let files: Vec<String> = steps
            .iter()
            .map(|s| format!("filament_{s:012}.vtp"))
            .collect();
        assert_eq!(fil.iter().map(|f| f.1.clone()).collect::<Vec<_>>(), files);
        assert!(fil.windows(2).all(|w| w[0].0 < w[1].0), "times increase");
        let dt = 5e-6;
        for ((t, file), s) in fil.iter().zip(&steps) {
            assert!((t - *s as f64 * dt).abs() < 1e-12 * dt, "{file}: t = {t}");
            let bytes = std::fs::read(dir.join(file)).unwrap();
            assert!(bytes.starts_with(b"<?xml"));
            let text = String::from_utf8_lossy(&bytes);
            assert!(text.contains(&format!(
                "NumberOfPoints=\"{points}\" NumberOfVerts=\"0\" NumberOfLines=\"{links}\""
            )));
            assert_eq!(vtp_field_f64(&bytes, "TimeValue"), *t);
        }
        let markers = pvd(&dir.join("markers.pvd"));
        assert_eq!(
            markers.iter().map(|m| m.0).collect::<Vec<_>>(),
            fil.iter().map(|f| f.0).collect::<Vec<_>>()
        );
        // Nothing else: no temporary files left behind.
        let count = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(count, 2 + 2 * steps.len(), "{}", dir.display());
        branches.push(json!({
            "node": b["node"], "dir": dir, "trajectory": b["path"], "checkpoints": steps,
        }));
    }

    // Exporting again gives the same bytes.
    let first = snapshot(&vtk);
    ok(&whirl(
        &store,
        &["export", s, "spin", "--vtk", vtk.to_str().unwrap()],
    ));
    assert!(first == snapshot(&vtk), "a second export differs");

    // VTK's reader, against the store read by zarr-python.
    if !python_has(
        "vtkmodules.vtkIOXML, zarr, numpy",
        "export: VTK's reader against the store (tests/python/read_vtk.py)",
        Skip::Part,
    ) {
        return;
    }
    let manifest = d.0.join("manifest.json");
    std::fs::write(
        &manifest,
        json!({"lattice": lattice[0]["path"], "branches": branches}).to_string(),
    )
    .unwrap();
    let read = python_json("tests/python/read_vtk.py", &[&manifest]);
    let read = read["branches"].as_array().unwrap();
    assert_eq!(read.len(), 3);
    for (r, b) in read.iter().zip(&branches) {
        assert_eq!(r["node"], b["node"]);
        assert_eq!(r["steps"], b["checkpoints"]);
        assert_eq!(r["points"], points);
        assert_eq!(r["lines"], links);
        assert_eq!(r["markers"], b["checkpoints"].as_array().unwrap().len());
        // The bent filament is under strain: the elastic force is not zero.
        for f in r["max_elastic_force_dyne"].as_array().unwrap() {
            assert!(f.as_f64().unwrap() > 1e-14, "{f}");
        }
    }
}

#[test]
fn export_refuses_bad_input_with_exit_2() {
    let d = Dir::new("export-bad");
    let study = d.study(STUDY);
    let s = study.to_str().unwrap();
    let store = d.store();
    let vtk = d.0.join("vtk");
    let v = vtk.to_str().unwrap();

    // No store yet: named, and none is created.
    let out = whirl(&store, &["export", s, "spin", "--vtk", v]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("store.json") && !store.exists(), "{err}");

    ok(&whirl(&store, &["run", s, "--stage", "filament"]));
    let before = snapshot(&store);
    let cases: [(&[&str], &[&str]); 4] = [
        (
            &["export", s, "spin", "--vtk", v],
            &["`spin[", "missing", "whirl run", "--stage spin"],
        ),
        (
            &["export", s, "filament", "--vtk", v],
            &["`filament` is a lattice stage", "spin, short"],
        ),
        (
            &["export", s, "spinn", "--vtk", v],
            &["no stage `spinn`", "filament, spin, short"],
        ),
        (&["export", s, "spin"], &["--vtk"]),
    ];
    for (args, wants) in cases {
        let out = whirl(&store, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        for w in wants {
            assert!(err.contains(w), "{args:?}: `{w}` not in: {err}");
        }
    }
    assert!(!vtk.exists(), "nothing written");

    // An export folder inside the store is refused.
    ok(&whirl(&store, &["run", s, "--stage", "short"]));
    let before_inside = snapshot(&store);
    let inside: PathBuf = store.join("entries").join("vtk");
    let out = whirl(
        &store,
        &["export", s, "short", "--vtk", inside.to_str().unwrap()],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("inside the store"), "{err}");
    assert!(before_inside == snapshot(&store) && !inside.exists());
    assert!(before.len() < before_inside.len());
}

#[test]
fn the_python_example_reads_what_whirl_show_reports() {
    if !python_has(
        "zarr, numpy",
        "export: examples/read_store.py against `whirl show`",
        Skip::WholeTest,
    ) {
        return;
    }
    let d = Dir::new("read-store");
    let study = d.study(STUDY);
    let store = d.store();
    ok(&whirl(&store, &["run", study.to_str().unwrap()]));
    let read = python_json("examples/read_store.py", &[&store, Path::new("--json")]);
    let entries = read["entries"].as_array().unwrap();
    // The lattice and three trajectories.
    assert_eq!(entries.len(), 4, "{read}");
    let s = whirl::store::Store::open_existing(&store).unwrap();
    let mut runs = 0;
    for stage in ["spin", "short"] {
        for b in show(&store, &study, stage) {
            runs += 1;
            let e = entries
                .iter()
                .find(|e| e["key"] == b["key"])
                .unwrap_or_else(|| panic!("{} not listed", b["node"]));
            assert_eq!(e["kind"], "trajectory");
            assert_eq!(e["node"], b["node"]);
            assert_eq!(e["checkpoints"], b["checkpoints"]);
            // The last time-series sample, column by column, bit for bit.
            let last = b["last_sample"].as_object().unwrap();
            assert!(last.len() >= 10);
            let cols = &e["series"]["columns"];
            for (name, want) in last {
                assert_eq!(
                    cols[name]["last"].as_f64(),
                    want.as_f64(),
                    "{}: {name}",
                    b["node"]
                );
            }
            assert_eq!(cols["tip_height_nm"]["unit"], "nm");
            assert_eq!(cols["motor_torque_dyne_cm"]["unit"], "dyne cm");
            assert_eq!(e["series"]["last_step"], b["steps"]);
            // The last checkpoint's positions, against whirl's own reader.
            let key: whirl::store::Key = b["key"].as_str().unwrap().parse().unwrap();
            let step = b["steps"].as_u64().unwrap();
            let cp = s.trajectory(&key).load(step).unwrap();
            let x = cp.array("positions").unwrap().to_vec3().unwrap();
            let c = &e["last_checkpoint"];
            assert_eq!(c["step"], step);
            assert_eq!(c["positions_unit"], "cm");
            assert_eq!(c["positions_shape"], json!([x.len(), 3]));
            assert_eq!(c["markers"], 8);
            // Who wrote it: the record `whirl show` reports, this build.
            assert_eq!(c["provenance"], b["provenance"], "{}", b["node"]);
            assert_eq!(c["provenance"]["commit"], whirl::store::provenance::COMMIT);
            assert_eq!(e["builds"].as_array().map(Vec::len), Some(1), "{e}");
            for (got, want) in [
                (&c["first_point_nm"], x[0]),
                (&c["last_point_nm"], x[x.len() - 1]),
            ] {
                let want: Vec<f64> = want
                    .iter()
                    .map(|&v| whirl::physics::units::to_nm(v))
                    .collect();
                assert_eq!(got, &json!(want), "{}", b["node"]);
            }
        }
    }
    assert_eq!(runs, 3);
    // The text form runs too and names every node.
    let out = Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/read_store.py"))
        .arg(&store)
        .output()
        .unwrap();
    let text = ok(&out);
    assert!(text.contains("spin[motor_force_dyne=3e-12]") && text.contains("motor frequency"));
    assert!(
        text.contains(&format!("written by whirl {}", env!("CARGO_PKG_VERSION"))),
        "{text}"
    );
}

#[test]
fn completions_and_help_list_the_subcommands() {
    let none = Path::new("unused-store");
    let bash = ok(&whirl(none, &["completions", "bash"]));
    for sub in [
        "moduli",
        "simulate",
        "run",
        "plan",
        "show",
        "verify",
        "gc",
        "schema",
        "bench",
        "report",
        "export",
        "completions",
    ] {
        assert!(bash.contains(sub), "bash completions lack `{sub}`");
    }
    assert!(bash.contains("complete -F") && bash.contains("--vtk"));
    for shell in ["zsh", "fish"] {
        assert!(ok(&whirl(none, &["completions", shell])).contains("export"));
    }
    let out = whirl(none, &["completions", "tcsh"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bash"));

    let help = ok(&whirl(none, &["--help"]));
    assert!(
        help.contains("Examples:") && help.contains("whirl export "),
        "{help}"
    );
    // Every subcommand's own help has an example.
    for sub in [
        "moduli",
        "simulate",
        "run",
        "plan",
        "show",
        "verify",
        "gc",
        "schema",
        "bench",
        "report",
        "export",
        "completions",
    ] {
        let h = ok(&whirl(none, &[sub, "--help"]));
        assert!(
            h.contains("Example"),
            "`whirl {sub} --help` has no example:\n{h}"
        );
    }
    assert!(!none.exists(), "help creates no store");
}
