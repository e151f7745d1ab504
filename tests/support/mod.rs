//! Shared pieces of the integration tests. Each test crate uses some of them, so unused ones
//! are allowed here.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use whirl::physics::lattice::LatticeParams;
use whirl::physics::scene::{MarkerParams, Scene};

/// The three schemes as (inertia, advection): steady Stokes, inertia without advection, the
/// paper's scheme.
pub const SCHEMES: [(bool, bool); 3] = [(false, false), (true, false), (true, true)];

/// The paper's fluid parameters (Tables 1 and 3) in the given scheme.
pub fn paper_fluid(inertia: bool, advection: bool) -> whirl::physics::fluid::FluidParams {
    Scene {
        inertia,
        advection,
        ..Scene::default()
    }
    .fluid_params()
}

/// A tiny scene (16^3 grid, a 28 nm filament, 8 markers) in the given scheme: every part of a
/// step is exercised at a negligible cost.
pub fn tiny_scene(inertia: bool, advection: bool) -> Scene {
    Scene {
        grid: 16,
        box_nm: 115.0,
        inertia,
        advection,
        initial_bend_per_nm: 2e-3,
        lattice: LatticeParams {
            subunits_per_layer: 60,
            motor_subunits: 24,
            ..Default::default()
        },
        markers: Some(MarkerParams {
            radius_nm: 20.0,
            around: 4,
            along: 2,
        }),
        ..Scene::default()
    }
}

/// A scratch folder for one test (unique per process and thread), removed when dropped.
pub struct Dir(pub PathBuf);

impl Dir {
    /// A fresh, empty folder.
    pub fn new(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!(
            "whirl-{name}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }

    /// Writes `text` as the folder's study file and returns its path.
    pub fn study(&self, text: &str) -> PathBuf {
        let p = self.0.join("study.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    /// The folder's store.
    pub fn store(&self) -> PathBuf {
        self.0.join("store")
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `whirl run` with `args` (a study, options), asserts it succeeded, and returns the steps it
/// executed, from its summary line `whirl run: N steps executed, ...`.
pub fn run_steps(store: &Path, args: &[&str]) -> u64 {
    let out = whirl(store, &[&["run"], args].concat());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("whirl run:"))
        .expect("a summary line");
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

/// Runs the `whirl` binary with `--store store` and `args`.
pub fn whirl(store: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_whirl"))
        .arg("--store")
        .arg(store)
        .args(args)
        .output()
        .expect("whirl runs")
}

/// Every file under `dir` with its bytes, for "the store is unchanged".
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The environment variable that makes the Python readers required: set (to 1) by `.ci/run`,
/// which installs them, so that a missing reader fails the test instead of skipping it.
pub const REQUIRE_PYTHON: &str = "WHIRL_REQUIRE_PYTHON";

/// The environment variable naming a file that every skipped test part appends one line to
/// (`make test` sets it and prints the lines, which `.ci/run` counts in its totals).
pub const SKIP_LOG: &str = "WHIRL_SKIP_LOG";

/// What a skip leaves out: the whole test (which the harness then counts as passed, so
/// `.ci/run` takes it off the passes) or a part of it (the rest ran and passed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// The test does nothing else.
    WholeTest,
    /// The test's other parts ran.
    Part,
}

/// Whether `python3` can import `modules` (comma-separated, as in an import statement). If it
/// cannot: with `WHIRL_REQUIRE_PYTHON` set, the test fails here; otherwise `what` (the whole
/// test or a part of it, `skip`) is skipped, which is printed and recorded in the
/// `WHIRL_SKIP_LOG` file, so that it is counted as a skip and not as a pass.
pub fn python_has(modules: &str, what: &str, skip: Skip) -> bool {
    let out = Command::new("python3")
        .args(["-c", &format!("import {modules}")])
        .output();
    let why = match &out {
        Ok(o) if o.status.success() => return true,
        Ok(o) => format!(
            "python3 cannot import {modules}: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => format!("python3 does not run: {e}"),
    };
    assert!(
        std::env::var_os(REQUIRE_PYTHON).is_none(),
        "{what}: required ({REQUIRE_PYTHON} is set) but {why}"
    );
    record_skip(what, &why, skip);
    false
}

/// Prints that `what` is skipped and why, and appends it to the `WHIRL_SKIP_LOG` file if set, as
/// `whole test: WHAT: WHY` or `part: WHAT: WHY`.
pub fn record_skip(what: &str, why: &str, skip: Skip) {
    eprintln!("skipped: {what}: {why}");
    if let Some(log) = std::env::var_os(SKIP_LOG) {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .unwrap_or_else(|e| panic!("the skip log {}: {e}", Path::new(&log).display()));
        let why = why.replace('\n', " ");
        let kind = match skip {
            Skip::WholeTest => "whole test",
            Skip::Part => "part",
        };
        writeln!(f, "{kind}: {what}: {why}").unwrap();
    }
}

/// The elastic energy after `steps` steps of `scene` from its initial state with every
/// coordinate moved by a deterministic pseudo-random amount in [-0.5, 0.5) nm, over the energy
/// before: below 1 where the step is stable, large where it is not; infinite if the guard
/// stops the run. The stability tests' measure of growth.
pub fn perturbed_energy_growth(scene: &Scene, steps: u64) -> f64 {
    use whirl::physics::elastic::elastic_energy;
    let mut model = whirl::physics::model::Model::new(scene).unwrap();
    let mut s = model.initial_state();
    let mut x = 0x9e3779b97f4a7c15u64;
    for p in s.positions.iter_mut() {
        for c in p.iter_mut() {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            *c += 1e-9 * ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
        }
    }
    let energy = |model: &whirl::physics::model::Model, positions: &[[f64; 3]]| {
        let (links, axis) = model.springs();
        elastic_energy(model.spring_law(), links, axis, positions).unwrap()
    };
    let e0 = energy(&model, &s.positions);
    for _ in 0..steps {
        if model.step(&mut s).is_err() {
            return f64::INFINITY;
        }
    }
    energy(&model, &s.positions) / e0
}

/// Rewrites the provenance of the group at `dir` (`whirl.provenance` in its `zarr.json`) with
/// `edit`, and its attribute digest to match: the group as another build of whirl would have
/// written it (what a run resumed by a new build finds).
pub fn rewrite_provenance(
    dir: &Path,
    edit: &dyn Fn(&mut serde_json::Map<String, serde_json::Value>),
) {
    let meta = dir.join("zarr.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&meta).unwrap()).unwrap();
    let attrs = v["attributes"].as_object_mut().unwrap();
    let tag = attrs["whirl"].as_object_mut().unwrap();
    tag.remove("attributes_blake3");
    edit(tag["provenance"].as_object_mut().unwrap());
    let mut h = blake3::Hasher::new();
    h.update(whirl::store::checkpoint::ATTRIBUTES_PREFIX.as_bytes());
    h.update(
        whirl::store::canonical_json_value(&serde_json::Value::Object(attrs.clone())).as_bytes(),
    );
    attrs["whirl"]["attributes_blake3"] = h.finalize().to_hex().to_string().into();
    std::fs::write(&meta, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// The `zarr.json` of a group without what differs between two writes of the same content by the
/// same build: the date and command line in its provenance, and the attribute digest covering them.
pub fn comparable_group_meta(bytes: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
    if let Some(tag) = v["attributes"]["whirl"].as_object_mut() {
        tag.remove("attributes_blake3");
        if let Some(p) = tag.get_mut("provenance").and_then(|p| p.as_object_mut()) {
            p.remove("date");
            p.remove("command");
        }
    }
    v
}
