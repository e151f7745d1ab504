//! The thread count is not physics: one and two threads give bitwise the same fluid solve and
//! the same model run, in every scheme and in both transform precisions.

mod support;

use whirl::physics::fluid::{FluidParams, FluidSolver, Precision};
use whirl::physics::ib::{Footprint, Grid, Stencils};
use whirl::physics::model::Model;
use whirl::physics::scene::Scene;

/// Every scheme in both precisions.
fn schemes_and_precisions() -> impl Iterator<Item = ((bool, bool), Precision)> {
    support::SCHEMES
        .into_iter()
        .flat_map(|scheme| [(scheme, Precision::Double), (scheme, Precision::Single)])
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn model_runs_are_bitwise_independent_of_the_thread_count() {
    for ((inertia, advection), precision) in schemes_and_precisions() {
        let scene = Scene {
            transform_precision: precision,
            ..support::tiny_scene(inertia, advection)
        };
        let run = |threads: usize| {
            let mut model = Model::with_threads(&scene, threads).unwrap();
            let mut state = model.initial_state();
            for _ in 0..8 {
                model.step(&mut state).unwrap();
            }
            state
        };
        let (one, two) = (run(1), run(2));
        let flat = |p: &[[f64; 3]]| bits(&p.iter().flatten().copied().collect::<Vec<_>>());
        assert_eq!(
            flat(&one.positions),
            flat(&two.positions),
            "{inertia} {advection} {precision:?}"
        );
        assert_eq!(
            flat(one.markers.as_ref().unwrap()),
            flat(two.markers.as_ref().unwrap())
        );
        if inertia {
            for (a, b) in one.velocity.unwrap().iter().zip(&two.velocity.unwrap()) {
                assert_eq!(bits(a), bits(b));
            }
        }
        // The points moved: the comparison is not of two untouched states.
        let start = Model::with_threads(&scene, 1).unwrap().initial_state();
        assert_ne!(flat(&one.positions), flat(&start.positions));
    }
}

/// The full solve on 1 and 2 threads, and the footprint solve (after a solve of another force
/// by the same solver) against the full solve on the footprint's lines: bitwise equal.
#[test]
fn solves_are_bitwise_independent_of_threads_and_footprint() {
    let h = 460e-7 / 64.0;
    let grid = Grid::new(16, 16.0 * h).unwrap();
    let positions: Vec<[f64; 3]> = (0..40)
        .map(|n| {
            let t = n as f64;
            [
                (7.0 + 0.7 * t.sin()) * h,
                (8.0 + 0.5 * t.cos()) * h,
                (0.4 * t) * h,
            ]
        })
        .collect();
    let forces: Vec<[f64; 3]> = (0..40)
        .map(|n| [1e-10 * (n as f64).cos(), -2e-10, 3e-10 * (n % 3) as f64])
        .collect();
    let mut stencils = Stencils::new(grid);
    stencils.update(&positions);
    let mut f: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
    stencils.spread(&forces, &mut f);
    let mut footprint = Footprint::empty(&grid);
    stencils.add_to_footprint(&mut footprint);
    footprint.finish();
    assert!(!footprint.is_full() && !footprint.is_empty());
    for ((inertia, advection), precision) in schemes_and_precisions() {
        let params = FluidParams {
            precision,
            ..support::paper_fluid(inertia, advection)
        };
        let solve = |threads: usize| {
            let mut solver = FluidSolver::with_threads(grid, params, threads).unwrap();
            let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
            solver.solve(&f, &mut u);
            solver.solve(&f, &mut u);
            u
        };
        let (one, two) = (solve(1), solve(2));
        for (a, b) in one.iter().zip(&two) {
            assert_eq!(
                bits(a),
                bits(b),
                "inertia {inertia}, advection {advection}, {precision:?}"
            );
        }
        if inertia {
            // From u^n into a separate buffer, reading the force on its support only.
            let mut solver = FluidSolver::with_threads(grid, params, 2).unwrap();
            let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
            solver.solve(&f, &mut u);
            let mut out: [Vec<f64>; 3] = std::array::from_fn(|_| vec![f64::NAN; grid.len()]);
            solver.solve_into(&f, Some(&footprint), Some(&u), &mut out);
            for (a, b) in one.iter().zip(&out) {
                assert_eq!(bits(a), bits(b), "solve_into, advection {advection}");
            }
        }
        if !inertia {
            let mut solver = FluidSolver::with_threads(grid, params, 2).unwrap();
            // First a solve of a force everywhere, so that the solver's buffers hold values
            // on every line: none of them may leak into the footprint solve that follows.
            let dense: [Vec<f64>; 3] = std::array::from_fn(|c| {
                (0..grid.len())
                    .map(|i| 1e-3 * ((i * (c + 2)) as f64).sin())
                    .collect()
            });
            let mut scratch: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
            solver.solve(&dense, &mut scratch);
            assert!(scratch.iter().flatten().any(|&v| v != 0.0));
            let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![f64::NAN; grid.len()]);
            solver.solve_on(&f, &footprint, &mut u);
            let m = grid.m;
            for (a, b) in one.iter().zip(&u) {
                for x in 0..m {
                    for y in 0..m {
                        let p = (x * m + y) * m;
                        if footprint.contains(x, y) {
                            assert_eq!(bits(&a[p..p + m]), bits(&b[p..p + m]));
                        } else {
                            assert!(b[p..p + m].iter().all(|v| v.is_nan()));
                        }
                    }
                }
            }
        }
    }
}
