//! A step allocates nothing once its buffers exist: the stencil update, spreading (4.9), the
//! fluid step (4.11)-(4.12) and interpolation (4.13) alone, on two threads, and a whole model
//! step with markers and the guard, on two threads, in every scheme and in both transform
//! precisions. Every window of calls must allocate nothing. This file holds a single test
//! (running both checks in turn) so that the counting allocator sees no other test's work.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

mod support;

use whirl::physics::fluid::{FluidSolver, Precision};
use whirl::physics::ib::{Grid, Stencils};
use whirl::physics::integrator::Integrator;
use whirl::physics::model::Model;
use whirl::physics::scene::Scene;

struct Counting;

/// Allocations by the counted threads.
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
/// 0 until the test starts, 1 after: a thread whose first allocation comes after that (the
/// solver's pool threads, created by the test) is counted.
static GENERATION: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// [`GENERATION`] at this thread's first allocation; `u64::MAX` before it.
    static BORN: Cell<u64> = const { Cell::new(u64::MAX) };
    /// Set on the test's own thread.
    static TEST_THREAD: Cell<bool> = const { Cell::new(false) };
}

/// Whether the allocating thread is the test's, or one it started (the pool's workers): the
/// test harness's own threads, which allocated before the test began (its main thread prints a
/// warning when a test runs long), are not counted, so that every window can be checked.
fn counted() -> bool {
    let test = TEST_THREAD.try_with(Cell::get).unwrap_or(false);
    let born = BORN
        .try_with(|b| {
            if b.get() == u64::MAX {
                b.set(GENERATION.load(Ordering::Relaxed));
            }
            b.get()
        })
        .unwrap_or(0);
    test || born >= 1
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counted() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The threads every check runs on: two, whatever the machine (a one-core runner's default
/// would be one), so that the pool's fork-joins are checked too.
const THREADS: usize = 2;

/// The allocations counted in each of five windows of three calls of `step`.
fn allocations_per_window(mut step: impl FnMut()) -> [usize; 5] {
    std::array::from_fn(|_| {
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..3 {
            step();
        }
        ALLOCATIONS.load(Ordering::Relaxed) - before
    })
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
        for precision in [Precision::Double, Precision::Single] {
            let params = whirl::physics::fluid::FluidParams {
                precision,
                ..support::paper_fluid(inertia, advection)
            };
            let setup = ALLOCATIONS.load(Ordering::Relaxed);
            let mut solver = FluidSolver::with_threads(grid, params, THREADS).unwrap();
            assert_eq!(solver.threads(), THREADS);
            assert!(
                ALLOCATIONS.load(Ordering::Relaxed) > setup,
                "the counter sees the solver's buffers"
            );
            let windows = allocations_per_window(|| {
                stencils.update(&positions);
                f.iter_mut().for_each(|c| c.fill(0.0));
                stencils.spread_add_on(solver.pool(), &forces, &mut f);
                solver.solve(&f, &mut u);
                stencils.interpolate_on(solver.pool(), &u, &mut velocities);
            });
            assert_eq!(
                windows, [0; 5],
                "inertia {inertia}, advection {advection}, {precision:?}"
            );
            assert!(velocities.iter().flatten().any(|&v| v != 0.0));
        }
    }
}

/// A whole model step (forces, spreading, fluid solve, interpolation, markers, guard), with
/// every integrator a scheme allows; the first step (which measures the implicit tethers'
/// mobility) is set-up.
fn model_step_allocates_nothing() {
    for (inertia, advection) in support::SCHEMES {
        for precision in [Precision::Double, Precision::Single] {
            for integrator in Integrator::ALL {
                let scene = Scene {
                    transform_precision: precision,
                    integrator,
                    ..support::tiny_scene(inertia, advection)
                };
                if integrator == Integrator::Ros2 && inertia {
                    continue; // refused by Scene::validate (tests/integrator.rs)
                }
                let mut model = Model::with_threads(&scene, THREADS).unwrap();
                let mut state = model.initial_state();
                model.step(&mut state).unwrap();
                let windows = allocations_per_window(|| model.step(&mut state).unwrap());
                assert_eq!(
                    windows,
                    [0; 5],
                    "inertia {inertia}, advection {advection}, {precision:?}, {}",
                    integrator.name()
                );
                assert_eq!(state.step, 16);
            }
        }
    }
}

#[test]
fn a_step_allocates_nothing() {
    TEST_THREAD.with(|t| t.set(true));
    GENERATION.store(1, Ordering::Relaxed);
    // The counter counts: an allocation on this thread shows.
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    drop(std::hint::black_box(vec![0u8; 64]));
    assert_eq!(ALLOCATIONS.load(Ordering::Relaxed), before + 1);
    // So does one on a thread started now, as the pool's are.
    let seen = std::thread::spawn(|| {
        drop(std::hint::black_box(vec![0u8; 8]));
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        drop(std::hint::black_box(vec![0u8; 64]));
        ALLOCATIONS.load(Ordering::Relaxed) - before
    })
    .join()
    .unwrap();
    assert_eq!(seen, 1, "an allocation on a thread the test started");
    transfer_and_solve_allocate_nothing();
    model_step_allocates_nothing();
}
