//! The assembled IB model on small scenes: the scheme switches, shift invariance, the rotational
//! drag of the filament, relaxation of a bend, and the stability estimate against reality.

mod support;

use whirl::physics::diagnostics;
use whirl::physics::elastic::elastic_energy;
use whirl::physics::fluid::{FluidParams, FluidSolver};
use whirl::physics::ib::Stencils;
use whirl::physics::lattice::LatticeParams;
use whirl::physics::model::{Model, State};
use whirl::physics::scene::Scene;
use whirl::physics::stability;

/// A short filament (120 subunits, 56 nm; motor 24 subunits) in a 230 nm box on a 32^3 grid:
/// the paper's mesh width h = 7.1875 nm, at a fraction of the cost.
fn small_scene() -> Scene {
    Scene {
        grid: 32,
        box_nm: 230.0,
        lattice: LatticeParams {
            subunits_per_layer: 120,
            motor_subunits: 24,
            ..Default::default()
        },
        motor_force_dyne: 2.3e-12,
        initial_bend_per_nm: 2e-3,
        diagnostics_every: 50,
        ..Scene::default()
    }
}

fn run(model: &mut Model, state: &mut State, steps: u64) {
    for _ in 0..steps {
        model.step(state).expect("the step stays within the guard");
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

/// At the paper's Re (about 1e-9) the inertial and advective terms are negligible: dropping
/// advection, and dropping inertia altogether (steady Stokes), moves the filament's trajectory
/// by less than 1e-6 of the distance the points travel.
#[test]
fn dropping_advection_or_inertia_changes_the_trajectory_negligibly() {
    let steps = 300;
    let trajectory = |inertia: bool, advection: bool| {
        let mut model = Model::new(&Scene {
            inertia,
            advection,
            ..small_scene()
        })
        .unwrap();
        let mut state = model.initial_state();
        assert_eq!(
            state.velocity.is_some(),
            inertia,
            "velocity is state only with inertia"
        );
        let start = state.positions.clone();
        run(&mut model, &mut state, steps);
        (start, state.positions)
    };
    let (start, paper) = trajectory(true, true);
    let (_, no_advection) = trajectory(true, false);
    let (_, stokes) = trajectory(false, false);
    let travelled = max_distance(&start, &paper);
    assert!(travelled > 1e-8, "the filament moved: {travelled:e} cm");
    let d_adv = max_distance(&paper, &no_advection) / travelled;
    let d_stokes = max_distance(&paper, &stokes) / travelled;
    eprintln!("relative trajectory change: no advection {d_adv:e}, Stokes {d_stokes:e}");
    assert!(
        d_adv < 1e-6,
        "advection changed the trajectory by {d_adv:e} of the travel"
    );
    assert!(
        d_stokes < 1e-6,
        "inertia changed the trajectory by {d_stokes:e} of the travel"
    );
    assert!(d_stokes > 0.0, "the two schemes are distinct computations");
}

/// Moving the whole scene by whole grid cells gives the same trajectory to round-off.
#[test]
fn whole_cell_shift_gives_the_same_trajectory() {
    let h_nm = 230.0 / 32.0;
    let shift_cells = [3.0, -5.0, 7.0];
    let base = small_scene();
    let shifted = Scene {
        offset_nm: shift_cells.map(|c| c * h_nm),
        ..base.clone()
    };
    let mut m1 = Model::new(&base).unwrap();
    let mut m2 = Model::new(&shifted).unwrap();
    let (mut s1, mut s2) = (m1.initial_state(), m2.initial_state());
    run(&mut m1, &mut s1, 100);
    run(&mut m2, &mut s2, 100);
    let shift = shift_cells.map(|c| c * m1.grid.h);
    let back: Vec<[f64; 3]> = s2
        .positions
        .iter()
        .map(|p| [p[0] - shift[0], p[1] - shift[1], p[2] - shift[2]])
        .collect();
    let travelled = max_distance(&m1.initial_state().positions, &s1.positions);
    let d = max_distance(&s1.positions, &back);
    assert!(
        d < 1e-9 * travelled.max(m1.grid.h),
        "shifted trajectory differs by {d:e} cm"
    );
}

/// A filament that lies across the periodic boundary (its axis on the box's x face, its tip
/// past the top face) moves like the same filament in the box's middle: the offset is 16 whole
/// cells, so the trajectories agree to round-off.
#[test]
fn filament_across_the_periodic_boundary_moves_like_its_image() {
    let base = small_scene();
    let offset_nm = [115.0, 0.0, 115.0];
    let across = Scene {
        offset_nm,
        ..base.clone()
    };
    let (mut m1, mut m2) = (Model::new(&base).unwrap(), Model::new(&across).unwrap());
    let (mut s1, mut s2) = (m1.initial_state(), m2.initial_state());
    let top = s2.positions.iter().map(|p| p[2]).fold(f64::MIN, f64::max);
    assert!(
        top > m2.grid.box_length() && m2.axis()[0] == m2.grid.box_length(),
        "the filament crosses the boundary"
    );
    run(&mut m1, &mut s1, 50);
    run(&mut m2, &mut s2, 50);
    let offset = offset_nm.map(|c| c * 1e-7);
    let worst = s1
        .positions
        .iter()
        .zip(&s2.positions)
        .flat_map(|(p, q)| (0..3).map(move |c| (q[c] - p[c] - offset[c]).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-16, "periodic image differs by {worst:e} cm");
}

/// The hydrodynamic radius of the straight filament of the paper's scene under a spread torque,
/// as measured (nm).
const A_EFF_NM: f64 = 15.53;

/// The rotational drag of the IB filament: a torque spread uniformly along the straight filament
/// (an azimuthal force proportional to the distance from the axis on every point) gives a rigid
/// rotation rate omega with torque / omega = 4 pi mu a_eff^2 L. The IB filament's hydrodynamic
/// radius a_eff is larger than its 11.5 nm outer radius (the kernel's support is 4 h wide).
#[test]
fn rigid_rotation_gives_the_hydrodynamic_radius() {
    let scene = Scene {
        initial_bend_per_nm: 0.0,
        ..Scene::stokes()
    };
    let model = Model::new(&scene).unwrap();
    let state = model.initial_state();
    let grid = model.grid;
    let mut solver = FluidSolver::new(
        grid,
        FluidParams {
            mu: 0.01,
            rho: 0.0,
            dt: 0.0,
            inertia: false,
            advection: false,
            precision: whirl::physics::fluid::Precision::Double,
        },
    )
    .unwrap();
    let mut stencils = Stencils::new(grid);
    stencils.update(&state.positions);
    let axis = model.axis();
    let mut omega_per_torque = |scale: f64| {
        let forces: Vec<[f64; 3]> = state
            .positions
            .iter()
            .map(|p| [-(p[1] - axis[1]) * scale, (p[0] - axis[0]) * scale, 0.0])
            .collect();
        let torque: f64 = state
            .positions
            .iter()
            .zip(&forces)
            .map(|(p, f)| (p[0] - axis[0]) * f[1] - (p[1] - axis[1]) * f[0])
            .sum();
        let mut field = [
            vec![0.0; grid.len()],
            vec![0.0; grid.len()],
            vec![0.0; grid.len()],
        ];
        let mut u = field.clone();
        let mut vel = vec![[0.0; 3]; state.positions.len()];
        stencils.spread(&forces, &mut field);
        solver.solve(&field, &mut u);
        stencils.interpolate(&u, &mut vel);
        // omega as the least-squares rigid rotation rate: sum(r x v) / sum(r^2).
        let (num, den) = state
            .positions
            .iter()
            .zip(&vel)
            .fold((0.0, 0.0), |(n, d), (p, v)| {
                let (rx, ry) = (p[0] - axis[0], p[1] - axis[1]);
                (n + rx * v[1] - ry * v[0], d + rx * rx + ry * ry)
            });
        (torque, num / den)
    };
    let (t1, w1) = omega_per_torque(1.0);
    let (t2, w2) = omega_per_torque(3.0);
    assert!(
        ((w2 / w1) / (t2 / t1) - 1.0).abs() < 1e-9,
        "omega is linear in torque"
    );
    let length = model.lattice.length();
    let a_eff = (t1 / w1 / (4.0 * std::f64::consts::PI * 0.01 * length)).sqrt();
    let a_nm = a_eff * 1e7;
    eprintln!("hydrodynamic radius a_eff = {a_nm:.5} nm (outer radius 11.5 nm, h = 7.1875 nm)");
    // As measured (2026-12-18): 15.53 nm, to 1 % (2 % in the drag, which goes as a_eff^2).
    // One linear solve, deterministic: the torque-to-rate ratio is reproduced to 1e-9 (above).
    assert!((a_nm / A_EFF_NM - 1.0).abs() < 0.01, "a_eff = {a_nm} nm");
}

/// A bent filament with no motor relaxes toward straight, its elastic energy decreasing.
#[test]
fn bent_filament_relaxes_with_decreasing_energy() {
    let scene = Scene {
        motor_force_dyne: 0.0,
        initial_bend_per_nm: 4e-3,
        ..small_scene()
    };
    let mut model = Model::new(&scene).unwrap();
    let mut state = model.initial_state();
    let (links, axis) = model.springs();
    let energy = |s: &State| elastic_energy(model.spring_law(), links, axis, &s.positions).unwrap();
    let e0 = energy(&state);
    let b0 = diagnostics::sample(&model, &mut state.clone()).bend_angle_deg;
    let mut energies = vec![e0];
    for _ in 0..10 {
        run(&mut model, &mut state, 100);
        let (links, axis) = model.springs();
        energies.push(elastic_energy(model.spring_law(), links, axis, &state.positions).unwrap());
    }
    for w in energies.windows(2) {
        assert!(w[1] < w[0], "energy rose: {energies:?}");
    }
    let b1 = diagnostics::sample(&model, &mut state).bend_angle_deg;
    assert!(
        energies[10] < 0.9 * e0 && b1 < b0,
        "bend {b0} -> {b1} deg, energy {e0:e} -> {:e}",
        energies[10]
    );
}

/// The stability estimate and the real limit: with stiff axis springs (100 S0) the estimated
/// largest stable dt is 3.5929e-6 s (as measured, to 1 %: 40 and 80 power iterations differ by
/// 6e-4); a run at 0.98 of it stays bounded and its energy falls, at 1.02 of it the perturbation
/// grows a thousandfold in 400 steps (the estimate within 2 %, as docs/results/stability.md states; measured:
/// energy ratio 0.62 at 0.99, 5.4e3 at 1.01, 2.8e3 at 1.02, the guard stops the run at 1.03).
#[test]
fn stability_estimate_brackets_the_real_limit() {
    let stiff = Scene {
        motor_force_dyne: 0.0,
        initial_bend_per_nm: 0.0,
        inertia: false,
        advection: false,
        lattice: LatticeParams {
            axis_stiffness_per_s0: 100.0,
            ..small_scene().lattice
        },
        ..small_scene()
    };
    let model = Model::new(&stiff).unwrap();
    let state = model.initial_state();
    let est = stability::estimate(&model, &state, 80).unwrap();
    assert!(
        est.stiffest[0].description.contains("axis spring"),
        "{:?}",
        est.stiffest
    );
    let energy_after = |factor: f64, steps: u64| {
        support::perturbed_energy_growth(
            &Scene {
                dt_s: factor * est.max_stable_dt_s,
                ..stiff.clone()
            },
            steps,
        )
    };
    let dt_max = est.max_stable_dt_s;
    assert!(
        (dt_max / 3.5929e-6 - 1.0).abs() < 0.01,
        "dt_max = {dt_max:e} s"
    );
    let below = energy_after(0.98, 400);
    let above = energy_after(1.02, 400);
    eprintln!("dt_max = {dt_max:e} s; energy ratio after 400 steps: 0.98 dt_max {below:e}, 1.02 dt_max {above:e}");
    assert!(below < 1.0, "stable run grew: {below}");
    assert!(above > 1e3, "unstable run did not grow: {above}");
}

/// Fluid markers exist only when the scene asks for them, and move with the fluid: around the
/// turning filament they circle counterclockwise (seen from the tip), the near ones faster.
#[test]
fn markers_are_carried_by_the_flow_around_the_turning_filament() {
    let plain = Model::new(&small_scene()).unwrap();
    assert!(plain.initial_state().markers.is_none());
    let scene = Scene {
        initial_bend_per_nm: 0.0,
        motor_force_dyne: 2e-11,
        markers: Some(whirl::physics::scene::MarkerParams {
            radius_nm: 20.0,
            around: 8,
            along: 1,
        }),
        ..small_scene()
    };
    let far = Scene {
        markers: Some(whirl::physics::scene::MarkerParams {
            radius_nm: 60.0,
            around: 8,
            along: 1,
        }),
        ..scene.clone()
    };
    let turned = |scene: &Scene| {
        let mut model = Model::new(scene).unwrap();
        let mut state = model.initial_state();
        let start = state.markers.clone().unwrap();
        assert_eq!(start.len(), 8);
        run(&mut model, &mut state, 200);
        let axis = model.axis();
        let angle = |p: &[f64; 3]| (p[1] - axis[1]).atan2(p[0] - axis[0]);
        let end = state.markers.unwrap();
        start
            .iter()
            .zip(&end)
            .map(|(a, b)| whirl::physics::diagnostics::unwrap_angle(0.0, angle(b) - angle(a)))
            .sum::<f64>()
            / 8.0
    };
    let (near_turn, far_turn) = (turned(&scene), turned(&far));
    eprintln!("markers turned by {near_turn:e} rad at 20 nm, {far_turn:e} rad at 60 nm");
    assert!(near_turn > 0.0 && far_turn > 0.0, "counterclockwise");
    assert!(
        near_turn > 2.0 * far_turn,
        "the flow decays away from the filament"
    );
}

/// `Model::velocity_at` is the velocity a step moves with: in a Stokes scene, at the IB points,
/// the steady Stokes flow of F^n at X^n equals (X^{n+1} - X^n) / dt of the step from the same
/// state; with inertia it is the state's own u^n, which the next step's u^{n+1} differs from.
#[test]
fn velocity_at_the_points_is_the_velocity_the_step_moves_them_with() {
    let stokes = Scene {
        inertia: false,
        advection: false,
        ..small_scene()
    };
    let mut model = Model::new(&stokes).unwrap();
    let mut state = model.initial_state();
    run(&mut model, &mut state, 20);
    let before = state.clone();
    let u = model.velocity_at(&before, &before.positions).unwrap();
    assert_eq!(state, before, "velocity_at leaves the state alone");
    run(&mut model, &mut state, 1);
    let dt = stokes.dt_s;
    let speed = u
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .fold(0.0, f64::max);
    assert!(speed > 0.0);
    for ((v, x0), x1) in u.iter().zip(&before.positions).zip(&state.positions) {
        for c in 0..3 {
            let moved = (x1[c] - x0[c]) / dt;
            assert!((v[c] - moved).abs() < 1e-9 * speed, "{} vs {moved}", v[c]);
        }
    }

    let mut model = Model::new(&small_scene()).unwrap();
    let mut state = model.initial_state();
    run(&mut model, &mut state, 20);
    let probe = [[
        0.3 * model.grid.box_length(),
        0.5 * model.grid.box_length(),
        0.4 * model.grid.box_length(),
    ]];
    let u = model.velocity_at(&state, &probe).unwrap();
    let mut stencils = Stencils::new(model.grid);
    stencils.update(&probe);
    let mut expected = [[0.0; 3]];
    stencils.interpolate(state.velocity.as_ref().unwrap(), &mut expected);
    assert!(
        u[0].iter().any(|&c| c != 0.0),
        "the fluid moves at the probe"
    );
    assert_eq!(u, expected.to_vec());
}

/// The magnitude of the motor's net force at `positions` (dyne), and the force on each point.
fn net_motor_force(model: &Model, positions: &[[f64; 3]]) -> (f64, Vec<[f64; 3]>) {
    let mut forces = vec![[0.0; 3]; positions.len()];
    model.add_motor_force(positions, &mut forces);
    let sum = forces
        .iter()
        .fold([0.0; 3], |a, f| [a[0] + f[0], a[1] + f[1], a[2] + f[2]]);
    (sum[0].hypot(sum[1]).hypot(sum[2]), forces)
}

/// The motor is a couple (2.2), (4.7): its net force vanishes to round-off whether or not the
/// motor part is a whole number of turns of the 11 protofilaments (the paper's 100 subunits are
/// 9 turns and one subunit), at the straight lattice and after the filament has turned and
/// bent; its torque about the axis is c R_out (N - |S|^2 / N), with S = sum_n e^(i theta_n) the
/// subunits' leftover phase (|S| = 1 for N = 100, 0 for N = 99).
#[test]
fn the_motor_is_a_couple_without_net_force() {
    let c = 2.3e-12;
    for motor_subunits in [100usize, 99, 24] {
        let scene = Scene {
            grid: 32,
            lattice: LatticeParams {
                motor_subunits,
                ..Default::default()
            },
            motor_force_dyne: c,
            initial_bend_per_nm: 2e-3,
            dt_s: 1e-5,
            ..Scene::default()
        };
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        let (straight, forces) = net_motor_force(&model, &state.positions);
        let per_point = forces.iter().map(|f| f[0].hypot(f[1])).fold(0.0, f64::max);
        assert!(
            per_point > 0.9 * c,
            "N = {motor_subunits}: the motor pushes ({per_point:e} dyne)"
        );
        assert!(
            straight < 1e-12 * c * motor_subunits as f64,
            "N = {motor_subunits}: net motor force {straight:e} dyne at the straight lattice"
        );
        let (s_re, s_im) = (0..motor_subunits).fold((0.0f64, 0.0f64), |(a, b), k| {
            let theta = k as f64 * 4.0 * std::f64::consts::PI / 11.0;
            (a + theta.cos(), b + theta.sin())
        });
        let big_n = motor_subunits as f64;
        let expected = c * 11.5e-7 * (big_n - (s_re * s_re + s_im * s_im) / big_n);
        let torque = model.motor_torque(&state.positions);
        assert!(
            (torque / expected - 1.0).abs() < 1e-9,
            "N = {motor_subunits}: torque {torque:e} against {expected:e} dyne cm"
        );
        run(&mut model, &mut state, 200);
        let (moved, _) = net_motor_force(&model, &state.positions);
        assert!(
            moved < 1e-12 * c * big_n,
            "N = {motor_subunits}: net motor force {moved:e} dyne after 200 steps"
        );
    }
}
