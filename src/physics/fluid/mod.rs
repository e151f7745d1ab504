//! The fluid solve (4.11)-(4.12) by FFT on the periodic grid.
//!
//! - [`FluidSolver`]: one step of (4.11)-(4.12), with or without inertia and upwind advection.
//! - [`Fft3`]: a plain 3-D real-to-complex FFT (the reference the solver's fused, pruned and
//!   threaded transforms are benchmarked against).
//! - the solver's one or two threads: [`crate::physics::pool`], beneath both this module and [`crate::physics::ib`].
//! - [`divergence`], [`upwind_advection`]: the real-space difference operators.

pub mod difference;
pub mod fft;
pub mod solver;

pub use difference::{divergence, upwind_advection};
pub use fft::Fft3;
pub use solver::{FluidParams, FluidSolver, Precision};
