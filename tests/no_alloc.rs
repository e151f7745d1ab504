//! A step allocates nothing once its buffers exist: the stencil update, spreading (4.9), the
//! fluid step (4.11)-(4.12) and interpolation (4.13) alone, and a whole model step with markers
//! and the guard, in every scheme. This file holds a single test (running both checks in turn)
//! so that the counting allocator sees no other test's work.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

mod support;

use whirl::fluid::FluidSolver;
use whirl::ib::{Grid, Stencils};
use whirl::model::Model;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The fewest allocations counted in any of five windows of three calls of `step`. The counter
/// sees every thread of the process, and on a loaded machine the test harness's own threads
/// were seen to allocate at random moments (4 allocations in one window in one run of three);
/// an allocation in `step` itself shows in every window.
fn fewest_allocations_per_window(mut step: impl FnMut()) -> usize {
    (0..5)
        .map(|_| {
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            for _ in 0..3 {
                step();
            }
            ALLOCATIONS.load(Ordering::Relaxed) - before
        })
        .min()
        .unwrap()
}

/// The transfer and the fluid solve alone.
fn transfer_and_solve_allocate_nothing() {
    let h = 460e-7 / 64.0;
    let grid = Grid::new(16, 16.0 * h).unwrap();
    let positions: Vec<[f64; 3]> = (0..50)
        .map(|n| {
            let t = n as f64;
            [
                (3.0 + 0.1 * t) * h,
                (5.0 + 0.2 * t) * h,
                (-2.0 + 0.3 * t) * h,
            ]
        })
        .collect();
    let forces: Vec<[f64; 3]> = (0..50).map(|n| [1e-10 * n as f64, -2e-10, 3e-10]).collect();
    let mut velocities = vec![[0.0; 3]; positions.len()];
    let mut f: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
    let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.len()]);
    let mut stencils = Stencils::new(grid);
    stencils.update(&positions);
    for (inertia, advection) in support::SCHEMES {
        let params = support::paper_fluid(inertia, advection);
        let setup = ALLOCATIONS.load(Ordering::Relaxed);
        let mut solver = FluidSolver::new(grid, params).unwrap();
        assert!(
            ALLOCATIONS.load(Ordering::Relaxed) > setup,
            "the counter sees the solver's buffers"
        );
        let allocations = fewest_allocations_per_window(|| {
            stencils.update(&positions);
            stencils.spread(&forces, &mut f);
            solver.solve(&f, &mut u);
            stencils.interpolate(&u, &mut velocities);
        });
        assert_eq!(allocations, 0, "inertia {inertia}, advection {advection}");
        assert!(velocities.iter().flatten().any(|&v| v != 0.0));
    }
}

/// A whole model step (forces, spreading, fluid solve, interpolation, markers, guard).
fn model_step_allocates_nothing() {
    for (inertia, advection) in support::SCHEMES {
        let scene = support::tiny_scene(inertia, advection);
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        model.step(&mut state).unwrap();
        let allocations = fewest_allocations_per_window(|| model.step(&mut state).unwrap());
        assert_eq!(allocations, 0, "inertia {inertia}, advection {advection}");
        assert_eq!(state.step, 16);
    }
}

#[test]
fn a_step_allocates_nothing() {
    transfer_and_solve_allocate_nothing();
    model_step_allocates_nothing();
}
