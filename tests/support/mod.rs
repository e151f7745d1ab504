//! Shared pieces of the integration tests.

use whirl::lattice::LatticeParams;
use whirl::scene::{MarkerParams, Scene};

/// A tiny scene (16^3 grid, a 28 nm filament, 8 markers) in the given scheme: every part of a
/// step is exercised at a negligible cost.
pub fn tiny_scene(inertia: bool, advection: bool) -> Scene {
    Scene {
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
    }
}
