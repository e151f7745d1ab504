//! Shared pieces of the integration tests. Each test crate uses some of them, so unused ones
//! are allowed here.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use whirl::lattice::LatticeParams;
use whirl::scene::{MarkerParams, Scene};

/// The three schemes as (inertia, advection): steady Stokes, inertia without advection, the
/// paper's scheme.
pub const SCHEMES: [(bool, bool); 3] = [(false, false), (true, false), (true, true)];

/// The paper's fluid parameters (Tables 1 and 3) in the given scheme.
pub fn paper_fluid(inertia: bool, advection: bool) -> whirl::fluid::FluidParams {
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
