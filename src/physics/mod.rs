//! The physics, the ground floor: the filament lattice, its springs and motor, the immersed
//! boundary transfers, the fluid solve, the time step and what is measured on a run. It never
//! touches the disk, the terminal, a process or the environment, and names nothing of the floors
//! above it (the store, the workflow, the output, the command line): callers hand it parameters
//! and states and get numbers back.
//!
//! Its modules, ground first, each naming only those before it (`tests/layering.rs` checks it):
//! [`units`], [`param`], [`pool`], [`ib`], [`fluid`], [`lattice`], [`elastic`], [`integrator`],
//! [`scene`], [`model`], [`stability`], [`diagnostics`], [`flow`], [`analysis`], [`simulation`].

pub mod analysis;
pub mod diagnostics;
pub mod elastic;
pub mod flow;
pub mod fluid;
pub mod ib;
pub mod integrator;
pub mod lattice;
pub mod model;
pub mod param;
pub mod pool;
pub mod scene;
pub mod simulation;
pub mod stability;
pub mod units;
