//! Timings of one IB step's parts at the paper's resolution: 64^3 grid, 460 nm box, the 1178
//! points of the default lattice (radius 11.5 nm) on the box's centre line. Prints the median
//! of 50 repetitions of each part in ms, then the median of whole model steps (paper scheme with
//! inertia and advection, Stokes, Stokes at 128^3) on 1 and 2 threads, and their ratio to the
//! 3-component r2c + c2r round trip measured in the same run. Run with
//! `cargo bench --bench ib_fluid`.

use std::hint::black_box;
use std::time::Instant;

use rustfft::num_complex::Complex;
use whirl::physics::fluid::{Fft3, FluidParams, FluidSolver, Precision};
use whirl::physics::ib::{Footprint, Grid, Stencils};
use whirl::physics::lattice::{Lattice, LatticeParams};
use whirl::physics::model::Model;
use whirl::physics::scene::Scene;
use whirl::physics::units::nm;

const REPETITIONS: usize = 50;

/// The median wall time (ms) of `REPETITIONS` calls of `f`, after one warm-up call.
fn median_ms(f: impl FnMut()) -> f64 {
    whirl::cli::bench::median_ms(REPETITIONS, f)
}

fn main() {
    let grid = Grid::new(64, nm(460.0)).expect("valid grid");
    let lattice = Lattice::build(&LatticeParams::default()).expect("default lattice");
    let centre = 0.5 * grid.box_length();
    let z0 = centre - 0.5 * lattice.length();
    let positions: Vec<[f64; 3]> = lattice
        .positions
        .iter()
        .map(|x| [x[0] + centre, x[1] + centre, x[2] + z0])
        .collect();
    let forces: Vec<[f64; 3]> = (0..positions.len())
        .map(|k| {
            let t = k as f64;
            [1e-12 * t.sin(), 1e-12 * t.cos(), 1e-13]
        })
        .collect();
    let field = || -> [Vec<f64>; 3] { std::array::from_fn(|_| vec![0.0; grid.len()]) };
    let mut f = field();
    let mut u = field();
    let mut velocities = vec![[0.0; 3]; positions.len()];
    let mut stencils = Stencils::new(grid);
    stencils.update(&positions);
    let params = |inertia: bool| FluidParams {
        mu: 0.01,
        rho: 1.0,
        dt: 5e-6,
        inertia,
        advection: inertia,
        precision: Precision::Double,
    };
    let mut stokes = FluidSolver::new(grid, params(false)).expect("valid parameters");
    let mut navier_stokes = FluidSolver::new(grid, params(true)).expect("valid parameters");
    let mut fft = Fft3::new(grid.m);
    let mut spectrum = vec![Complex::default(); fft.spectrum_len()];

    println!(
        "64^3 grid, {} IB points; median of {REPETITIONS} repetitions",
        positions.len()
    );
    let report = |name: &str, ms: f64| println!("{name:<40} {ms:9.3} ms");

    report(
        "stencil update",
        median_ms(|| stencils.update(black_box(&positions))),
    );
    report(
        "spread (4.9)",
        median_ms(|| stencils.spread(black_box(&forces), &mut f)),
    );
    report(
        "Stokes solve",
        median_ms(|| stokes.solve(black_box(&f), &mut u)),
    );
    report(
        "inertia + advection solve",
        median_ms(|| navier_stokes.solve(black_box(&f), &mut u)),
    );
    let mut footprint = Footprint::empty(&grid);
    stencils.add_to_footprint(&mut footprint);
    footprint.finish();
    report(
        "Stokes solve on the footprint",
        median_ms(|| stokes.solve_on(black_box(&f), &footprint, &mut u)),
    );
    let mut stokes_1 = FluidSolver::with_threads(grid, params(false), 1).expect("valid parameters");
    report(
        "Stokes solve on the footprint, 1 thread",
        median_ms(|| stokes_1.solve_on(black_box(&f), &footprint, &mut u)),
    );
    report(
        "interpolate (4.13)",
        median_ms(|| stencils.interpolate(black_box(&u), &mut velocities)),
    );
    let round_trip = median_ms(|| {
        for (component, back) in u.iter().zip(f.iter_mut()) {
            fft.forward(component, &mut spectrum);
            fft.inverse(&mut spectrum, back);
        }
    });
    report("3-component r2c + c2r FFT round trip", round_trip);
    black_box(&velocities);

    println!(
        "whole model steps (paper's lattice, initial bend 8.6e-4 /nm), median of {REPETITIONS}"
    );
    let scenes = [
        ("paper scheme (inertia + advection) 64^3", Scene::default()),
        ("Stokes 64^3", Scene::stokes()),
        (
            "Stokes 128^3",
            Scene {
                grid: 128,
                ..Scene::stokes()
            },
        ),
    ];
    for (name, scene) in scenes {
        let scene = Scene {
            initial_bend_per_nm: 8.6e-4,
            ..scene
        };
        for threads in [1, 2] {
            let mut model = Model::with_threads(&scene, threads).expect("valid scene");
            let mut state = model.initial_state();
            model.step(&mut state).expect("stable step");
            // Step and round trip interleaved, so that both see the same load on a shared
            // machine; the ratio is the median of the per-repetition ratios.
            let (mut steps, mut trips, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..REPETITIONS {
                let start = Instant::now();
                model.step(&mut state).expect("stable step");
                let step = start.elapsed().as_secs_f64() * 1e3;
                let start = Instant::now();
                for (component, back) in u.iter().zip(f.iter_mut()) {
                    fft.forward(component, &mut spectrum);
                    fft.inverse(&mut spectrum, back);
                }
                let trip = start.elapsed().as_secs_f64() * 1e3;
                steps.push(step);
                trips.push(trip);
                ratios.push(step / trip);
            }
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            println!(
                "{:<44} {:9.3} ms  round trip {:7.3} ms  ratio {:.3}",
                format!("{name}, {threads} thread(s)"),
                median(&mut steps),
                median(&mut trips),
                median(&mut ratios)
            );
        }
    }
}
