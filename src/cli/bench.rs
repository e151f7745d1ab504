//! `whirl bench`: what a step of the paper's scene costs on this machine, in both schemes:
//! median step time, a breakdown by phase, the ratio to a full FFT round trip (the "FFT floor":
//! 3 forward and 3 inverse real 3-D transforms of the grid), steps per second, and the time a
//! paper-length run of 3e6 steps would take; then, for each integrator at its dt, the wall time
//! per simulated second and the projected time of a 15 s run, from the start's slight bend and
//! from a strong one (the Stokes step's footprint grows as the filament bends). Medians,
//! because machines are noisy.

use std::time::Instant;

use clap::Args;
use rustfft::num_complex::Complex;

use crate::physics::fluid::{Fft3, FluidSolver, Precision};
use crate::physics::ib::Stencils;
use crate::physics::integrator::Integrator;
use crate::physics::model::Model;
use crate::physics::scene::Scene;
use crate::Error;

/// Arguments of `whirl bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Grid cells per side (the paper's box and filament).
    #[arg(long, default_value_t = 64)]
    grid: usize,
    /// Timed repetitions of each measurement (the median is printed).
    #[arg(long, default_value_t = 30)]
    repetitions: usize,
    #[command(flatten)]
    threads: super::ThreadsArg,
}

/// The median (ms) of `n` timed calls of `f`, after one untimed call: the timing of `whirl
/// bench` and of the developer benches (`benches/`).
pub fn median_ms(n: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..n.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Runs `whirl bench`.
pub fn run(args: BenchArgs) -> Result<(), Error> {
    let n = args.repetitions;
    let threads = args.threads.get();
    let grid_len = {
        let scene = Scene {
            grid: args.grid,
            ..Scene::default()
        };
        scene.validate()?;
        args.grid.pow(3)
    };
    let mut fft = Fft3::new(args.grid);
    let field: Vec<f64> = (0..grid_len).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut spectrum = vec![Complex::default(); fft.spectrum_len()];
    let mut back = vec![0.0; grid_len];
    let floor = median_ms(n, || {
        for _ in 0..3 {
            fft.forward(&field, &mut spectrum);
            fft.inverse(&mut spectrum, &mut back);
        }
    });
    println!("whirl bench: {}^3 grid, the paper's filament (1178 points, 9921 springs), {threads} thread(s), median of {n}", args.grid);
    println!("FFT floor (3 r2c + 3 c2r, one thread): {floor:.3} ms");
    println!("(the Stokes step prunes its transforms to the filament's footprint; the paper's scheme needs the whole grid)");
    let stokes = Scene {
        grid: args.grid,
        initial_bend_per_nm: 8.6e-4,
        ..Scene::stokes()
    };
    let paper = Scene {
        grid: args.grid,
        initial_bend_per_nm: 8.6e-4,
        ..Scene::default()
    };
    let single = |scene: &Scene| Scene {
        transform_precision: Precision::Single,
        ..scene.clone()
    };
    for (name, scene) in [
        ("Stokes (inertia and advection off)", stokes.clone()),
        ("Stokes, f32 transforms", single(&stokes)),
        ("paper's scheme (inertia and advection)", paper.clone()),
        ("paper's scheme, f32 transforms", single(&paper)),
    ] {
        let mut model = Model::with_threads(&scene, threads)?;
        let mut state = model.initial_state();
        model.step(&mut state)?;
        // The scene was stable for its first step; a later failure would stop the count early,
        // so it is checked once more after the timing.
        let mut failed = None;
        let step = median_ms(n, || {
            if let Err(e) = model.step(&mut state) {
                failed.get_or_insert(e);
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        // The phases, each timed alone on the same configuration.
        let mut forces = vec![[0.0; 3]; state.positions.len()];
        let force_ms = median_ms(n, || {
            model
                .total_force(&state.positions, &mut forces)
                .expect("linear springs");
        });
        let mut stencils = Stencils::new(model.grid);
        let mut f: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid_len]);
        let spread_ms = median_ms(n, || {
            stencils.update(&state.positions);
            stencils.spread(&forces, &mut f);
        });
        let mut solver = FluidSolver::with_threads(model.grid, scene.fluid_params(), threads)?;
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid_len]);
        let solve_ms = median_ms(n, || solver.solve(&f, &mut u));
        let mut velocities = vec![[0.0; 3]; state.positions.len()];
        let interp_ms = median_ms(n, || stencils.interpolate(&u, &mut velocities));
        println!();
        println!(
            "{name}: {step:.3} ms per step ({:.0} steps/s), {:.2} x the FFT floor",
            1e3 / step,
            step / floor
        );
        println!("  phases alone: forces {force_ms:.3} ms, spread {spread_ms:.3} ms, full fluid solve {solve_ms:.3} ms, interpolate {interp_ms:.3} ms");
        println!(
            "  3e6 steps (15 s simulated, a paper-length run): {:.1} h",
            3e6 * step / 3.6e6
        );
    }
    println!();
    println!("integrators (Stokes, f64): wall time per simulated second, and a 15 s run, from the start's bend and from an overwhirl's (tip 85 degrees off the axis: a larger footprint)");
    for (integrator, (shape, bend_per_nm)) in Integrator::ALL
        .into_iter()
        .flat_map(|i| [(i, ("start", 8.6e-4)), (i, ("overwhirl", 7.4e-3))])
    {
        let dt = integrator.paper_scene_dt_s();
        let scene = Scene {
            integrator,
            dt_s: dt,
            initial_bend_per_nm: bend_per_nm,
            ..stokes.clone()
        };
        // The set-up includes the first step, which measures the tethers' mobility.
        let setup = Instant::now();
        let mut model = Model::with_threads(&scene, threads)?;
        let mut state = model.initial_state();
        model.step(&mut state)?;
        let setup_s = setup.elapsed().as_secs_f64();
        let mut failed = None;
        let step = median_ms(n, || {
            if let Err(e) = model.step(&mut state) {
                failed.get_or_insert(e);
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        let per_second = step * 1e-3 / dt;
        println!(
            "{:<17} {shape:<9} dt {dt:.3e} s: {step:.3} ms per step, {per_second:.1} s per simulated s, a 15 s run {:.1} min (model set-up and first step {setup_s:.2} s)",
            integrator.name(),
            15.0 * per_second / 60.0
        );
    }
    Ok(())
}
