//! Golden digests: one per numerical path of the step (the explicit Stokes step, inertia, the
//! paper's full scheme with advection, f32 transforms, each integrator, each spring law), the
//! store's content digest of the state after a few steps of the tiny scene (16^3 grid, a 28 nm
//! filament, 8 markers): positions, step, time and angles, and the fluid velocity and markers
//! where the path carries them. The digest is what a run stage stores and what
//! the keys of the stages below it are made of.
//!
//! A refactor that keeps the bits passes. A change of the numbers fails, and then `SOLVER_VERSION`
//! (src/workflow/runner/keys.rs; for a change confined to an implicit integrator, its `Integrator::revision`)
//! must be bumped, so that stores do not mix the old and the new numbers under the same keys,
//! together with [`GOLDEN`] (and [`PINNED_SOLVER_VERSION`]) here, in the same commit.
//!
//! The digests are bitwise and the solver is bitwise independent of its thread count (checked
//! here on 1 and 2 threads), but not of the FFT code rustfft picks at run time for the CPU: they
//! were pinned on x86_64 with AVX and FMA (rustfft's AVX algorithms, what CI machines have), and
//! elsewhere the test is skipped and says so (and records the skip for `make test`'s count).

mod support;

use whirl::physics::elastic::SpringLaw;
use whirl::physics::fluid::Precision;
use whirl::physics::integrator::Integrator;
use whirl::physics::model::Model;
use whirl::physics::scene::Scene;
use whirl::workflow::stages::{state_to_checkpoint, StateAttrs};

/// The steps run from the initial (bent) state: enough for every force and the fluid velocity to
/// be nonzero and to feed back into the positions.
const STEPS: usize = 6;

/// The `SOLVER_VERSION` whose numbers [`GOLDEN`] pins.
const PINNED_SOLVER_VERSION: u32 = 2;

/// Each path's content digest after [`STEPS`] steps of [`scene`] (pinned 2026-12-21 on x86_64 with
/// AVX-512, AVX2 and FMA, at SOLVER_VERSION 2).
const GOLDEN: [(&str, &str); 12] = [
    (
        "explicit-stokes",
        "b86e10b1ee15a8146003aa337974f7dd9f15fc6dbbae286dffb1774264384526",
    ),
    (
        "inertia",
        "4464c7b9fb3214ed75daff70ce1a38ed605b9d15e8e8e2de796fc288dac1e120",
    ),
    (
        "paper-scheme",
        "39367db0c7f5cf0160a0982b94a1d6eb5ca2fe7c72b197291b0ce8145507ddac",
    ),
    (
        "f32-stokes",
        "b4444290f4e3f7e76020aaab3a5f00d69aab4f094393de97c0374421369c1a98",
    ),
    (
        "f32-paper-scheme",
        "7144a829627a941aceea31ed867c9806c37ef8fc1fa7b7c745706b8a2d43711d",
    ),
    (
        "implicit-tethers-stokes",
        "4c09f505767bacf87af1c8307814d8d970defcc7150eda54ea9292d527e638b4",
    ),
    (
        "implicit-tethers-paper-scheme",
        "6edcfde0f4bf3194355e98243db741e9c9dbc235f60d17a5f2861a11c7d6c541",
    ),
    (
        "ros2-stokes",
        "802b461468487f2f6101425214226f9699d53789c733a0ed3fdd8fb70f7a23a1",
    ),
    (
        "ros2-stokes-bent",
        "924ae994d4558833b47f9eedae201ca81035a7eb2b7112c589356c6e6b322786",
    ),
    (
        "tan-spring",
        "1574b2158bd3ad3a169ad9ad1b09a29e6650a767120287917aefad1a25293d33",
    ),
    (
        "exp-spring",
        "6dca2da1e852a0ac25e221a300b6df206e6a4986b71415e4f06cceb527795544",
    ),
    (
        "paper-scheme-exp-spring",
        "d2ad96d70482e2c5c089c5a2bb372a3b6a1de7c223670ea8f1b6926fa5cce3c2",
    ),
];

/// The tiny scene of `path`.
fn scene(path: &str) -> Scene {
    let stokes = support::tiny_scene(false, false);
    let paper = support::tiny_scene(true, true);
    match path {
        "explicit-stokes" => stokes,
        "inertia" => support::tiny_scene(true, false),
        "paper-scheme" => paper,
        "f32-stokes" => Scene {
            transform_precision: Precision::Single,
            ..stokes
        },
        "f32-paper-scheme" => Scene {
            transform_precision: Precision::Single,
            ..paper
        },
        "implicit-tethers-stokes" => Scene {
            integrator: Integrator::ImplicitTethers,
            ..stokes
        },
        "implicit-tethers-paper-scheme" => Scene {
            integrator: Integrator::ImplicitTethers,
            ..paper
        },
        "ros2-stokes" => Scene {
            integrator: Integrator::Ros2,
            ..stokes
        },
        // Bent so far (the tip 8 nm off the axis, h = 7.2 nm) that ROS2 measures W anew at the
        // bent state: the checkpoint then carries its reference.
        "ros2-stokes-bent" => Scene {
            integrator: Integrator::Ros2,
            initial_bend_per_nm: 5e-2,
            ..stokes
        },
        "tan-spring" => Scene {
            spring: SpringLaw::Tan { lambda_nm: 5.0 },
            ..stokes
        },
        "exp-spring" => Scene {
            spring: SpringLaw::Exp { lambda_nm: 5.0 },
            ..stokes
        },
        "paper-scheme-exp-spring" => Scene {
            spring: SpringLaw::Exp { lambda_nm: 5.0 },
            ..paper
        },
        other => panic!("no golden path `{other}`"),
    }
}

/// The content digest of the state after [`STEPS`] steps of `scene` on `threads` threads.
fn digest(scene: &Scene, threads: usize) -> String {
    let mut model = Model::with_threads(scene, threads).unwrap();
    let mut state = model.initial_state();
    let start = state_to_checkpoint(&state, &StateAttrs::new("golden", scene, &state, 0.0));
    for _ in 0..STEPS {
        model.step(&mut state).unwrap();
    }
    let end = state_to_checkpoint(&state, &StateAttrs::new("golden", scene, &state, 0.0));
    assert_ne!(
        end.array("positions"),
        start.array("positions"),
        "the points moved"
    );
    end.content_digest()
}

/// Whether rustfft runs the algorithms the digests were pinned with (x86_64, AVX and FMA).
fn pinned_fft() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Checks the path `path` against its pinned digest, on 1 and 2 threads.
fn check(path: &str) {
    if !pinned_fft() {
        support::record_skip(
            &format!("golden digest `{path}`"),
            "pinned on x86_64 with AVX and FMA; this CPU runs other FFT algorithms",
            support::Skip::WholeTest,
        );
        return;
    }
    let pinned = GOLDEN
        .iter()
        .find(|(p, _)| *p == path)
        .map(|(_, d)| *d)
        .unwrap();
    let scene = scene(path);
    let one = digest(&scene, 1);
    assert_eq!(
        one,
        digest(&scene, 2),
        "`{path}`: 1 and 2 threads differ: the solver must be bitwise independent of its \
         thread count (src/physics/pool.rs); this is a bug, not a change of the numbers"
    );
    assert!(
        one == pinned,
        "the numbers of `{path}` changed: its content digest after {STEPS} steps is now {one}, \
         pinned {pinned}.\nIf the change is meant, bump SOLVER_VERSION in src/workflow/runner/keys.rs (stores \
         would otherwise mix old and new numbers under the same keys; for a change confined \
         to an implicit integrator, its `Integrator::revision` instead) and, in the same commit, \
         set the digest of `{path}` (and of every other path that changed: run `cargo test \
         --test golden`) in GOLDEN and PINNED_SOLVER_VERSION in tests/golden.rs. If it is not \
         meant, a refactor changed the bits: find the operation whose order or rounding moved."
    );
}

#[test]
fn the_pins_are_of_this_solver_version_and_each_path_is_its_own() {
    assert_eq!(
        whirl::workflow::runner::SOLVER_VERSION,
        PINNED_SOLVER_VERSION,
        "SOLVER_VERSION changed: update GOLDEN in tests/golden.rs to the new numbers (the failing \
         golden tests print them) and PINNED_SOLVER_VERSION to it, in the same commit"
    );
    // Distinct digests: every path's setting reaches the numbers.
    let mut digests: Vec<&str> = GOLDEN.iter().map(|(_, d)| *d).collect();
    digests.sort_unstable();
    digests.dedup();
    assert_eq!(digests.len(), GOLDEN.len(), "{GOLDEN:?}");
}

#[test]
fn golden_explicit_stokes() {
    check("explicit-stokes");
}

#[test]
fn golden_inertia() {
    check("inertia");
}

#[test]
fn golden_paper_scheme() {
    check("paper-scheme");
}

#[test]
fn golden_f32_stokes() {
    check("f32-stokes");
}

#[test]
fn golden_f32_paper_scheme() {
    check("f32-paper-scheme");
}

#[test]
fn golden_implicit_tethers_stokes() {
    check("implicit-tethers-stokes");
}

#[test]
fn golden_implicit_tethers_paper_scheme() {
    check("implicit-tethers-paper-scheme");
}

#[test]
fn golden_ros2_stokes() {
    check("ros2-stokes");
}

#[test]
fn golden_ros2_stokes_bent() {
    let scene = scene("ros2-stokes-bent");
    let mut model = Model::new(&scene).unwrap();
    let mut state = model.initial_state();
    model.step(&mut state).unwrap();
    assert!(state.tether_reference.is_some(), "W measured anew");
    check("ros2-stokes-bent");
}

#[test]
fn golden_tan_spring() {
    check("tan-spring");
}

#[test]
fn golden_exp_spring() {
    check("exp-spring");
}

#[test]
fn golden_paper_scheme_exp_spring() {
    check("paper-scheme-exp-spring");
}
