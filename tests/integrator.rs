//! The implicit axis springs (`integrator = "implicit-tethers"` and `"ros2"`): stable far beyond
//! the explicit limit and up to the lattice's own, converging to the explicit trajectory at
//! first and second order, and resumable bit for bit on any thread count.

mod support;

use whirl::physics::integrator::Integrator;
use whirl::physics::lattice::LatticeParams;
use whirl::physics::model::{Model, State};
use whirl::physics::scene::Scene;
use whirl::physics::stability;
use whirl::workflow::stages;

/// A short filament (120 subunits, 56 nm; motor 24 subunits) in a 230 nm box on a 32^3 grid
/// (the paper's h), steady Stokes.
fn small_scene(integrator: Integrator) -> Scene {
    Scene {
        grid: 32,
        box_nm: 230.0,
        inertia: false,
        advection: false,
        lattice: LatticeParams {
            subunits_per_layer: 120,
            motor_subunits: 24,
            ..Default::default()
        },
        motor_force_dyne: 2.3e-12,
        initial_bend_per_nm: 2e-3,
        integrator,
        ..Scene::default()
    }
}

fn max_distance(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// The state after `duration` (s) at `dt` (s), or the step that failed.
fn run_for(scene: &Scene, dt: f64, duration: f64) -> Result<State, u64> {
    let mut model = Model::new(&Scene {
        dt_s: dt,
        ..scene.clone()
    })
    .unwrap();
    let mut state = model.initial_state();
    let steps = (duration / dt).round() as u64;
    for _ in 0..steps {
        model.step(&mut state).map_err(|e| e.step)?;
    }
    Ok(state)
}

/// The integrators with implicit axis springs.
const IMPLICIT: [Integrator; 2] = [Integrator::ImplicitTethers, Integrator::Ros2];

/// With axis springs of 100 S0 the explicit limit is set by them; the implicit integrators'
/// estimate leaves them out and is many times larger, and it is the real limit of both implicit
/// steps: a perturbed filament relaxes at 0.8 times it and blows up at 1.25 times it, while the
/// explicit step blows up at the same 0.8.
#[test]
fn implicit_tethers_are_stable_up_to_the_lattice_limit() {
    let stiff = |integrator| Scene {
        motor_force_dyne: 0.0,
        initial_bend_per_nm: 0.0,
        lattice: LatticeParams {
            axis_stiffness_per_s0: 100.0,
            ..small_scene(integrator).lattice
        },
        ..small_scene(integrator)
    };
    let estimate = |integrator| {
        let model = Model::new(&stiff(integrator)).unwrap();
        let state = model.initial_state();
        stability::estimate(&model, &state, 80).unwrap()
    };
    let (explicit, implicit) = (
        estimate(Integrator::Explicit),
        estimate(Integrator::ImplicitTethers),
    );
    assert!(
        explicit.stiffest[0].description.contains("axis spring"),
        "{:?}",
        explicit.stiffest
    );
    assert!(
        !implicit.stiffest[0].description.contains("axis spring"),
        "{:?}",
        implicit.stiffest
    );
    assert!(
        implicit.max_stable_dt_s > 10.0 * explicit.max_stable_dt_s,
        "explicit {:e} s, implicit {:e} s",
        explicit.max_stable_dt_s,
        implicit.max_stable_dt_s
    );
    let energy_after = |integrator, dt: f64, steps: u64| {
        support::perturbed_energy_growth(
            &Scene {
                dt_s: dt,
                ..stiff(integrator)
            },
            steps,
        )
    };
    let dt = implicit.max_stable_dt_s;
    assert_eq!(estimate(Integrator::Ros2).max_stable_dt_s, dt);
    for integrator in IMPLICIT {
        let below = energy_after(integrator, 0.8 * dt, 400);
        let above = energy_after(integrator, 1.25 * dt, 400);
        eprintln!("{} dt_max = {dt:e} s (explicit {:e} s); energy ratio after 400 steps: 0.8 dt_max {below:e}, 1.25 dt_max {above:e}", integrator.name(), explicit.max_stable_dt_s);
        assert!(
            below < 1.0,
            "{} grew below its limit: {below}",
            integrator.name()
        );
        assert!(
            above > 1e3,
            "{} did not grow above its limit: {above}",
            integrator.name()
        );
    }
    let explicit_below = energy_after(Integrator::Explicit, 0.8 * dt, 400);
    assert!(
        explicit_below > 1e3,
        "the explicit step did not blow up: {explicit_below}"
    );
}

/// Both implicit steps solve the same equations as the explicit one. implicit-tethers is first
/// order: its distance from a fine explicit reference halves with dt (observed order within 0.7
/// to 1.4) and is a small fraction of the distance the points travel. ROS2 is second order:
/// on 1 S0 tethers the distances between its runs at dt, dt/2 and dt/4 fall by about 4
/// (observed order within 1.6 to 2.4; on the stiffer 10 S0 tethers about 1.5 at these dt), and
/// at dt = 1e-4 s it is at most a tenth as far from the reference as implicit-tethers (about
/// 0.03: at the reference's own error).
#[test]
fn implicit_steps_converge_to_the_explicit_trajectory() {
    let duration = 0.008;
    let reference = run_for(&small_scene(Integrator::Explicit), 2.5e-6, duration).unwrap();
    let start = Model::new(&small_scene(Integrator::Explicit))
        .unwrap()
        .initial_state();
    let travel = max_distance(&reference.positions, &start.positions);
    let error = |integrator, dt| {
        let state = run_for(&small_scene(integrator), dt, duration).unwrap();
        max_distance(&state.positions, &reference.positions)
    };
    let (coarse, fine) = (
        error(Integrator::ImplicitTethers, 1e-4),
        error(Integrator::ImplicitTethers, 5e-5),
    );
    let order = (coarse / fine).log2();
    let ros2_error = error(Integrator::Ros2, 1e-4);
    let soft = Scene {
        lattice: LatticeParams {
            axis_stiffness_per_s0: 1.0,
            ..small_scene(Integrator::Ros2).lattice
        },
        ..small_scene(Integrator::Ros2)
    };
    let ros2: Vec<State> = [2.5e-5, 1.25e-5, 6.25e-6]
        .iter()
        .map(|&dt| run_for(&soft, dt, duration).unwrap())
        .collect();
    let (step_1, step_2) = (
        max_distance(&ros2[0].positions, &ros2[1].positions),
        max_distance(&ros2[1].positions, &ros2[2].positions),
    );
    let ros2_order = (step_1 / step_2).log2();
    eprintln!(
        "travel {travel:e} cm; implicit-tethers error at dt 1e-4 s {coarse:e} cm, at 5e-5 s {fine:e} cm, order {order:.3}; ros2 error at 1e-4 s {ros2_error:e} cm; ros2 on 1 S0 tethers: differences {step_1:e}, {step_2:e} cm, order {ros2_order:.3}"
    );
    assert!((0.7..1.4).contains(&order), "observed order {order}");
    assert!(
        coarse < 0.05 * travel,
        "error {coarse:e} of travel {travel:e}"
    );
    assert!(
        (1.6..2.4).contains(&ros2_order),
        "ros2 observed order {ros2_order}"
    );
    assert!(
        ros2_error < 0.1 * coarse,
        "ros2 error {ros2_error:e} against implicit-tethers {coarse:e} at 1e-4 s"
    );
}

/// The implicit steps keep no memory beyond the state (their mobility is measured at the
/// straight lattice by each new model): a run continued through a checkpoint by a new model
/// (as a resume builds one) on another thread count equals the straight run, bit for bit.
#[test]
fn implicit_steps_resume_bitwise_on_any_thread_count() {
    for integrator in IMPLICIT {
        resumes_bitwise(Scene {
            dt_s: 1e-4,
            ..small_scene(integrator)
        });
    }
}

/// A filament bent far enough that its tip is more than a mesh width from the straight lattice
/// (1e-2 /nm over the 45 nm free part: 10 nm against h = 7.2 nm): the implicit integrators
/// measure W anew at its first step, and a checkpoint carries that reference, so a resumed run
/// repeats the same W (without it, the resumed run would measure W at the resumed state).
#[test]
fn implicit_steps_measure_w_anew_as_the_filament_bends_and_resume_it_bitwise() {
    for integrator in IMPLICIT {
        let scene = Scene {
            dt_s: 1e-4,
            initial_bend_per_nm: 1e-2,
            ..small_scene(integrator)
        };
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        assert_eq!(state.tether_reference, None);
        let start = state.positions.clone();
        model.step(&mut state).unwrap();
        assert_eq!(
            state.tether_reference.as_ref(),
            Some(&start),
            "{}",
            integrator.name()
        );
        resumes_bitwise(scene);
    }
}

fn resumes_bitwise(scene: Scene) {
    let steps = 300;
    let straight = {
        let mut model = Model::with_threads(&scene, 1).unwrap();
        let mut state = model.initial_state();
        for _ in 0..steps {
            model.step(&mut state).unwrap();
        }
        state
    };
    let resumed = {
        let mut model = Model::with_threads(&scene, 2).unwrap();
        let mut state = model.initial_state();
        for _ in 0..steps / 2 {
            model.step(&mut state).unwrap();
        }
        let cp = stages::state_to_checkpoint(
            &state,
            &stages::StateAttrs::new("test", &scene, &state, 0.0),
        );
        assert_eq!(
            cp.array("tether_reference").is_some(),
            state.tether_reference.is_some()
        );
        let mut model = Model::with_threads(&scene, 2).unwrap();
        let mut state = stages::checkpoint_to_state(&model, &cp, "test").unwrap();
        while state.step < steps {
            model.step(&mut state).unwrap();
        }
        state
    };
    let bits =
        |s: &State| -> Vec<u64> { s.positions.iter().flatten().map(|x| x.to_bits()).collect() };
    assert_eq!(
        bits(&straight),
        bits(&resumed),
        "{}",
        scene.integrator.name()
    );
    let start = Model::new(&scene).unwrap().initial_state();
    assert!(max_distance(&straight.positions, &start.positions) > 1e-8);
}

/// ROS2 advances the points only: a scene with inertia (whose fluid velocity is part of the
/// state) is refused with the field and the fix named.
#[test]
fn ros2_refuses_a_scene_with_inertia() {
    let scene = Scene {
        inertia: true,
        ..small_scene(Integrator::Ros2)
    };
    let e = scene.validate().unwrap_err().to_string();
    assert!(
        e.contains("integrator") && e.contains("inertia = false") && e.contains("implicit-tethers"),
        "{e}"
    );
    assert!(Model::new(&scene).is_err());
}

/// ROS2 moves the fluid markers by Heun's step in the same flow as the points: after 8 ms their
/// distance from an explicit dt = 2.5e-6 s reference is below that of implicit-tethers' forward
/// Euler at the same dt = 1e-4 s (0.76 of it; the markers feel the stiff tethers' force, which
/// W leaves out of their rows, so their order is reduced to about 1.2), and small against how
/// far they moved.
#[test]
fn ros2_moves_markers_with_the_flow() {
    let with_markers = |integrator| Scene {
        markers: Some(whirl::physics::scene::MarkerParams {
            radius_nm: 20.0,
            around: 4,
            along: 3,
        }),
        ..small_scene(integrator)
    };
    let duration = 0.008;
    let markers = |integrator, dt| {
        run_for(&with_markers(integrator), dt, duration)
            .unwrap()
            .markers
            .unwrap()
    };
    let reference = markers(Integrator::Explicit, 2.5e-6);
    let start = Model::new(&with_markers(Integrator::Explicit))
        .unwrap()
        .initial_state()
        .markers
        .unwrap();
    let travel = max_distance(&reference, &start);
    let euler = max_distance(&markers(Integrator::ImplicitTethers, 1e-4), &reference);
    let ros2 = max_distance(&markers(Integrator::Ros2, 1e-4), &reference);
    eprintln!("marker travel {travel:e} cm; error at 1e-4 s: implicit-tethers {euler:e} cm, ros2 {ros2:e} cm");
    assert!(
        ros2 < 0.85 * euler,
        "ros2 {ros2:e}, implicit-tethers {euler:e}"
    );
    assert!(
        euler < 0.05 * travel,
        "implicit-tethers {euler:e} of {travel:e}"
    );
}
