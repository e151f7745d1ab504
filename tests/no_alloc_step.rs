//! A whole model step (forces, spreading, fluid solve, interpolation, markers, guard) allocates
//! nothing once the model exists, in every scheme. One test in this file, so that the counting
//! allocator sees no other test's work.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use whirl::lattice::LatticeParams;
use whirl::model::Model;
use whirl::scene::{MarkerParams, Scene};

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

#[test]
fn a_model_step_allocates_nothing() {
    for (inertia, advection) in [(false, false), (true, false), (true, true)] {
        let scene = Scene {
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
        };
        let mut model = Model::new(&scene).unwrap();
        let mut state = model.initial_state();
        model.step(&mut state).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        for _ in 0..3 {
            model.step(&mut state).unwrap();
        }
        let after = ALLOCATIONS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "inertia {inertia}, advection {advection}"
        );
        assert_eq!(state.step, 4);
    }
}
