//! # whirl
//!
//! Reproduces Lim & Peskin, "Simulations of the whirling instability by the immersed boundary
//! method" (SIAM J. Sci. Comput., 2004): a two-layer spring lattice modelled on the bacterial
//! flagellar filament, driven at its base by a motor, immersed in a viscous fluid and integrated
//! by the immersed boundary (IB) method of the paper's section 4.
//!
//! Two flows, one direction each:
//! - physics, one time step: lattice -> forces (springs + motor) -> spread -> fluid solve ->
//!   interpolate -> move;
//! - workflow: study file -> validated study -> DAG with keys -> runner -> stage -> store.
//!
//! The physics never touches the disk or the terminal.
//!
//! | where is ...                                   | module          |
//! |------------------------------------------------|-----------------|
//! | units and conversions                          | [`units`]       |
//! | parameter errors and checks (the ground floor) | [`param`]       |
//! | the library's error type and exit codes        | [`error`]       |
//! | the filament lattice, link table, motor, axis  | [`lattice`]     |
//! | spring laws (4.6), (6.5), (6.6); elastic force | [`elastic`]     |
//! | the moduli measurement of section 5            | [`elastic::moduli`] |
//! | the thread pool of the fluid solve and the transfers | [`pool`] |
//! | the periodic grid, 4-point kernel, spread, interpolate | [`ib`]  |
//! | the FFT fluid solve (4.11)-(4.12)              | [`fluid`]       |
//! | a scene: box, grid, fluid, motor, initial bend  | [`scene`]       |
//! | the state and the one step function            | [`model`]       |
//! | time integrators; the implicit axis springs    | [`integrator`]  |
//! | the stability estimate (largest stable dt)     | [`stability`]   |
//! | time-series diagnostics                        | [`diagnostics`] |
//! | a run's outcome, motor frequency, growth rate (section 6) | [`analysis`] |
//! | the mean flow around the filament (pumping)    | [`flow`]        |
//! | the one time loop, with callbacks around each step | [`simulation`] |
//! | study files, validation, the DAG and sweeps   | [`study`]       |
//! | what each stage kind stores; typed results     | [`stages`]      |
//! | running a study's DAG against the store; keys  | [`runner`]      |
//! | stopping a run cleanly on a signal (exit code 3) | [`interrupt`] |
//! | Slurm jobs of a study: scripts, submission, their states | [`slurm`] |
//! | PNG plots                                      | [`plot`]        |
//! | `whirl report`: Markdown and figures from the store; the paper's values | [`report`] |
//! | `whirl export`: run checkpoints as VTK files for ParaView (nm, dyne) | [`export`] |
//! | `whirl completions`: shell completion scripts  | [`cli`] (clap_complete) |
//! | error against run time; the stability estimate against runs (report sections) | [`report::precision`], [`report::stability`] |
//! | the command line                               | [`cli`]         |
//! | cache keys (canonical JSON + blake3)           | [`store::key`]  |
//! | checkpoint group format, digests, verification | [`store::checkpoint`] |
//! | store layout, atomic commit, verify, gc        | [`store`]       |
//! | trajectories: checkpoints by step, resume      | [`store::trajectory`] |
//! | time series (append-only segments)             | [`store::series`] |
//! | entry locks                                    | [`store::lock`] |

pub mod analysis;
pub mod cli;
pub mod diagnostics;
pub mod elastic;
pub mod error;
pub mod export;
pub mod flow;
pub mod fluid;
pub mod ib;
pub mod integrator;
pub mod interrupt;
pub mod lattice;
pub mod model;
pub mod param;
pub mod plot;
pub mod pool;
pub mod report;
pub mod runner;
pub mod scene;
pub mod simulation;
pub mod slurm;
pub mod stability;
pub mod stages;
pub mod store;
pub mod study;
pub mod units;

pub use error::Error;
pub use param::ParamError;
