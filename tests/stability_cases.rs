//! Stiff and extreme scenes: each is refused before it starts (validation or the stability
//! estimate) or runs with bounded energy, or the guard stops it with a message naming what
//! tripped, where and what to change.

use whirl::physics::elastic::{elastic_energy, SpringLaw};
use whirl::physics::lattice::LatticeParams;
use whirl::physics::model::{Model, State, StepError, Tripped};
use whirl::physics::scene::{MarkerParams, Scene};
use whirl::physics::stability;

/// The small scene of tests/model.rs (32^3, a 56 nm filament, h = 7.1875 nm) in steady Stokes.
fn small_scene() -> Scene {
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
        initial_bend_per_nm: 2e-3,
        diagnostics_every: 50,
        ..Scene::default()
    }
}

/// Steps until the guard trips or `steps` are done; the error, and the largest elastic energy
/// seen as a fraction of the guard's limit.
fn run(scene: &Scene, steps: u64) -> (Model, State, Option<StepError>, f64) {
    let mut model = Model::new(scene).unwrap();
    let mut state = model.initial_state();
    let mut worst = 0.0f64;
    for _ in 0..steps {
        if let Err(e) = model.step(&mut state) {
            return (model, state, Some(e), worst);
        }
        worst = worst.max(model.last_step().elastic_energy);
    }
    (model, state, None, worst)
}

fn energy(model: &Model, state: &State) -> f64 {
    let (links, axis) = model.springs();
    elastic_energy(model.spring_law(), links, axis, &state.positions).unwrap()
}

/// The guard's energy limit: every link strained by 50 %.
fn energy_limit(model: &Model) -> f64 {
    let (links, _) = model.springs();
    links
        .iter()
        .map(|l| 0.5 * l.stiffness * (0.5 * l.rest_length).powi(2))
        .sum()
}

fn with_s0(factor: f64) -> Scene {
    let base = small_scene();
    Scene {
        lattice: LatticeParams {
            stiffness_dyne_per_cm: factor * base.lattice.stiffness_dyne_per_cm,
            ..base.lattice.clone()
        },
        ..base
    }
}

/// S0 ten and a hundred times the paper's: every spring (the axis springs are in units of S0)
/// scales, so lambda_max scales exactly and the largest stable dt falls by 10 and 100 (small
/// scene: 3.47e-5 s, 3.47e-6 s, 3.47e-7 s). At the paper's dt = 5e-6 s both are beyond the
/// estimate (1.44 and 14.4 times it), so `whirl run` refuses both; forced, the bent filament's
/// fastest mode grows and the guard stops both with FastPoint, the stiffer one sooner.
#[test]
fn stiffer_s0_scales_the_estimate_and_forced_runs_trip_fast_point() {
    let estimate = |scene: &Scene| {
        let m = Model::new(scene).unwrap();
        stability::estimate(&m, &m.initial_state(), 40).unwrap()
    };
    let e1 = estimate(&with_s0(1.0));
    assert!(
        e1.dt_ratio < 0.2,
        "the paper's S0 is stable: {}",
        e1.dt_ratio
    );
    let mut trip_steps = Vec::new();
    for factor in [10.0, 100.0] {
        let scene = with_s0(factor);
        let e = estimate(&scene);
        eprintln!(
            "S0 x{factor}: largest stable dt {:e} s, ratio {}",
            e.max_stable_dt_s, e.dt_ratio
        );
        assert!(
            (e.max_stable_dt_s * factor / e1.max_stable_dt_s - 1.0).abs() < 1e-9,
            "the estimate scales as 1 / S0"
        );
        assert!(e.dt_ratio > 1.0, "refused by the estimate: {}", e.dt_ratio);
        let (_, state, err, _) = run(&scene, 400);
        let err = err.expect("the guard stops the forced run");
        assert!(matches!(err.tripped, Tripped::FastPoint { .. }), "{err}");
        let text = err.to_string();
        assert!(
            text.contains("point ") && text.contains("reduce dt_s or the stiffness"),
            "{text}"
        );
        assert!(state.positions.iter().flatten().all(|c| c.is_finite()));
        trip_steps.push(err.step);
    }
    eprintln!("forced runs trip at steps {trip_steps:?}");
    assert!(
        trip_steps[1] < trip_steps[0] && trip_steps[0] < 50,
        "{trip_steps:?}"
    );
}

/// Axis springs of 1000 S0 (the default is 10) at the paper's dt: the estimate is far below dt
/// (3.6e-7 s, ratio 13.9) and names axis springs as the stiffest; forced, the guard stops the
/// run within a few steps with FastPoint.
#[test]
fn stiff_axis_springs_are_refused_by_the_estimate_and_stopped_by_the_guard() {
    let base = small_scene();
    let scene = Scene {
        lattice: LatticeParams {
            axis_stiffness_per_s0: 1000.0,
            ..base.lattice.clone()
        },
        ..base
    };
    let m = Model::new(&scene).unwrap();
    let e = stability::estimate(&m, &m.initial_state(), 40).unwrap();
    eprintln!(
        "axis 1000 S0: largest stable dt {:e} s, ratio {}",
        e.max_stable_dt_s, e.dt_ratio
    );
    assert!(e.dt_ratio > 10.0, "{}", e.dt_ratio);
    assert!(
        e.stiffest
            .iter()
            .all(|s| s.description.contains("axis spring")),
        "{:?}",
        e.stiffest
    );
    let (_, _, err, _) = run(&scene, 100);
    let err = err.expect("the guard stops it");
    assert!(matches!(err.tripped, Tripped::FastPoint { .. }), "{err}");
    assert!(err.step < 10, "{err}");
}

/// The tan law with lambda = 0.2 nm under a motor ten times the paper's: the motor strains the
/// links toward lambda / 2 = 0.1 nm, and the guard stops the run with the Spring error naming
/// the link and the fix, before any value is NaN; the state kept is inside the law's domain.
/// With lambda = 0.5 nm the same run stays inside it.
#[test]
fn tan_law_driven_to_half_lambda_stops_with_the_spring_error() {
    let tan = |lambda_nm: f64| Scene {
        spring: SpringLaw::Tan { lambda_nm },
        motor_force_dyne: 2.3e-11,
        initial_bend_per_nm: 0.0,
        ..small_scene()
    };
    let (model, state, err, _) = run(&tan(0.2), 300);
    let err = err.expect("the tan law's domain is left");
    let Tripped::Spring(spring) = &err.tripped else {
        panic!("expected the Spring error: {err}")
    };
    eprintln!("tan 0.2 nm: {err}");
    assert!(spring.stretch_nm.abs() >= spring.limit_nm && spring.limit_nm == 0.1);
    let text = err.to_string();
    assert!(
        text.contains(&format!("link {}", spring.link))
            && text.contains("larger lambda_nm")
            && text.contains("motor_force_dyne"),
        "{text}"
    );
    assert_eq!(err.step, state.step);
    assert!(state.positions.iter().flatten().all(|c| c.is_finite()));
    assert!(
        energy(&model, &state).is_finite(),
        "the kept state is in the domain"
    );
    let (_, _, err, _) = run(&tan(0.5), 300);
    assert!(err.is_none(), "{err:?}");
}

/// A motor force ten times the critical one (2.3e-11 dyne): 1000 steps with bounded energy,
/// about 1 % of the guard's limit (1.5e-16 of 1.5e-14 erg).
#[test]
fn ten_times_the_critical_motor_force_runs_with_bounded_energy() {
    let scene = Scene {
        motor_force_dyne: 2.3e-11,
        ..small_scene()
    };
    let (model, state, err, worst) = run(&scene, 1000);
    assert!(err.is_none(), "{err:?}");
    let limit = energy_limit(&model);
    eprintln!("10x motor: largest energy {worst:e} erg, limit {limit:e} erg");
    assert!(
        worst.is_finite() && worst < 0.05 * limit,
        "{worst:e} vs {limit:e}"
    );
    assert!(energy(&model, &state) <= worst * 1.01);
}

/// A very large fluid density (1e8 g/cm^3: the fluid keeps its momentum for about 1000 steps
/// instead of losing it within one): a fast shear flow far from the filament, |u| dt / h = 2,
/// does not move any point but is beyond the explicit advection's CFL limit, and the guard
/// stops the step with FastFluid naming the cell and the fix. At the paper's density the same
/// flow dissipates within the step and the run goes on.
#[test]
fn fast_fluid_at_a_large_density_trips_the_advective_cfl_check() {
    let scene = |density_g_per_cm3: f64| Scene {
        inertia: true,
        advection: true,
        density_g_per_cm3,
        ..small_scene()
    };
    let start = |model: &Model| {
        let mut state = model.initial_state();
        let (m, h, dt) = (model.grid.m, model.grid.h, model.scene.dt_s);
        let u = &mut state.velocity.as_mut().unwrap()[0];
        // u_x(y) = +-2 h/dt in two slabs of 4 cells at y < 8 h, zero mean and divergence-free;
        // the filament's axis is at y = 16 h, its kernel reaches 11.5 nm + 2 h < 4 h.
        for i in 0..m {
            for j in 0..8 {
                for k in 0..m {
                    u[(i * m + j) * m + k] = if j < 4 { 2.0 } else { -2.0 } * h / dt;
                }
            }
        }
        state
    };
    let mut heavy = Model::new(&scene(1e8)).unwrap();
    let mut state = start(&heavy);
    let err = heavy.step(&mut state).expect_err("the CFL check trips");
    let Tripped::FastFluid { cell, cfl, limit_h } = err.tripped else {
        panic!("expected FastFluid: {err}")
    };
    eprintln!("rho 1e8: {err}");
    assert!(
        cell[1] < 8 && cfl > 1.5 && limit_h == whirl::physics::model::MAX_CFL,
        "{err}"
    );
    let text = err.to_string();
    assert!(
        text.contains("grid cell") && text.contains("density_g_per_cm3") && text.contains("step 0"),
        "{text}"
    );
    assert_eq!(state.step, 0, "the state is kept");
    let mut paper = Model::new(&scene(1.0)).unwrap();
    let mut state = start(&paper);
    for _ in 0..5 {
        paper
            .step(&mut state)
            .expect("the flow dissipates at rho = 1");
    }
}

/// h = box_nm / grid above the filament's outer radius (230 nm on 16 cells: h = 14.4 nm >
/// 11.5 nm) is allowed (quick studies use 32^3 in the paper's box) but warned about, naming the
/// grid, why, and the smallest grid that resolves the filament; 20 cells (h = 11.5 nm) are not.
#[test]
fn a_grid_coarser_than_the_filament_radius_is_warned_about() {
    let coarse = Scene {
        grid: 16,
        ..small_scene()
    };
    coarse.validate().unwrap();
    let w = coarse.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("grid = 16") && w[0].contains("outer radius") && w[0].contains("grid >= 20"),
        "{w:?}"
    );
    let (_, _, err, _) = run(&coarse, 20);
    assert!(err.is_none(), "a coarse grid still runs: {err:?}");
    let fine = Scene {
        grid: 20,
        ..small_scene()
    };
    assert!(fine.warnings().is_empty());
    assert!(small_scene().warnings().is_empty() && Scene::default().warnings().is_empty());
}

/// An initial bend so large that the free part folds (0.1 /nm > 1 / outer radius: the inner
/// side passes through the centre of curvature) is refused at validation, naming
/// initial_bend_per_nm and the points; a large bend that does not fold (0.02 /nm) runs
/// bounded.
#[test]
fn an_initial_bend_that_folds_the_filament_is_refused() {
    for kappa in [0.1, -0.1, 0.06] {
        let err = Scene {
            initial_bend_per_nm: kappa,
            ..small_scene()
        }
        .validate()
        .unwrap_err();
        eprintln!("{err}");
        assert_eq!(err.name, "initial_bend_per_nm");
        assert!(
            err.allowed.contains("folds the filament") && err.allowed.contains("points "),
            "{err}"
        );
    }
    // A perturb stage's bend is checked the same way, at the study's line.
    let study = r#"
version = 1
name = "fold"

[scene]
grid = 32
box_nm = 230.0

[scene.lattice]
subunits_per_layer = 120
motor_subunits = 24

[[stage]]
id = "filament"
kind = "lattice"

[[stage]]
id = "bent"
kind = "perturb"
from = "filament"
bend_per_nm = 0.1
"#;
    let err = whirl::workflow::study::parse(std::path::Path::new("fold.toml"), study).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("stage `bent`")
            && text.contains("`bend_per_nm`")
            && text.contains("folds the filament")
            && err.line == 21,
        "{text}"
    );
    whirl::workflow::study::parse(
        std::path::Path::new("fold.toml"),
        &study.replace("bend_per_nm = 0.1", "bend_per_nm = 0.02"),
    )
    .unwrap();
    let bent = Scene {
        initial_bend_per_nm: 0.02,
        motor_force_dyne: 0.0,
        ..small_scene()
    };
    let (model, state, err, worst) = run(&bent, 200);
    assert!(err.is_none(), "{err:?}");
    assert!(worst < energy_limit(&model) && energy(&model, &state) < worst);
}

/// Every f64 field of a scene (found by walking the serialised scene, so a new field cannot be
/// missed), set to NaN, +inf or -inf, is refused at validation with an error naming it; the
/// fields that must be positive are refused at 0 and -1 too.
#[test]
fn every_non_finite_or_out_of_range_f64_field_is_refused() {
    let scene = Scene {
        spring: SpringLaw::Tan { lambda_nm: 2.0 },
        markers: Some(MarkerParams {
            radius_nm: 20.0,
            around: 4,
            along: 2,
        }),
        diagnostics_every_s: Some(2.5e-4),
        ..small_scene()
    };
    scene.validate().unwrap();
    let table = toml::Value::try_from(&scene).unwrap();
    // (path, name) of every float leaf; arrays by the name of their field.
    fn floats(v: &toml::Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, String)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    path.push(k.clone());
                    floats(v, path, out);
                    path.pop();
                }
            }
            toml::Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    path.push(i.to_string());
                    floats(v, path, out);
                    path.pop();
                }
            }
            toml::Value::Float(_) => {
                let name = path
                    .iter()
                    .rev()
                    .find(|p| p.parse::<usize>().is_err())
                    .unwrap()
                    .clone();
                out.push((path.clone(), name));
            }
            _ => {}
        }
    }
    let mut leaves = Vec::new();
    floats(&table, &mut Vec::new(), &mut leaves);
    let names: Vec<&str> = leaves.iter().map(|(_, n)| n.as_str()).collect();
    eprintln!("f64 fields: {names:?}");
    assert_eq!(leaves.len(), 18, "{names:?}");
    let set = |path: &[String], x: f64| {
        let mut v = table.clone();
        let mut slot = &mut v;
        for p in path {
            slot = match slot {
                toml::Value::Table(t) => t.get_mut(p).unwrap(),
                toml::Value::Array(a) => &mut a[p.parse::<usize>().unwrap()],
                _ => unreachable!(),
            };
        }
        *slot = toml::Value::Float(x);
        let s: Scene = v.try_into().unwrap();
        s
    };
    let positive = [
        "box_nm",
        "dt_s",
        "viscosity_poise",
        "density_g_per_cm3",
        "max_step_fraction_of_h",
        "diagnostics_every_s",
        "outer_radius_nm",
        "inner_radius_nm",
        "rise_nm",
        "stiffness_dyne_per_cm",
        "axis_stiffness_per_s0",
        "lambda_nm",
    ];
    for (path, name) in &leaves {
        let mut bad = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        if positive.contains(&name.as_str()) {
            bad.extend([0.0, -1.0]);
        }
        if name == "radius_nm" {
            bad.push(-1.0);
        }
        for x in bad {
            let err = set(path, x)
                .validate()
                .expect_err(&format!("{path:?} = {x} is refused"));
            assert!(
                err.name.ends_with(name.as_str()),
                "{path:?} = {x}: the error names `{}`: {err}",
                err.name
            );
        }
    }
}
