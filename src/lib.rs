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
//! The source tree's folders are the floors of the architecture (docs/architecture.md), ground
//! first: [`physics`], [`store`] (a ground floor of its own), [`workflow`], [`output`], [`cli`].
//! Each names only the floors below it (the store: only itself); `tests/layering.rs` reads the
//! folders and checks it.
//!
//! | where is ...                                   | module          |
//! |------------------------------------------------|-----------------|
//! | units and conversions                          | [`physics::units`] |
//! | parameter errors and checks (the ground floor) | [`physics::param`] |
//! | the library's error type and exit codes        | [`workflow::error`] |
//! | the filament lattice, link table, motor, axis  | [`physics::lattice`] |
//! | spring laws (4.6), (6.5), (6.6); elastic force | [`physics::elastic`] |
//! | the moduli measurement of section 5            | [`physics::elastic::moduli`] |
//! | the thread pool of the fluid solve and the transfers | [`physics::pool`] |
//! | the periodic grid, 4-point kernel, spread, interpolate | [`physics::ib`] |
//! | the FFT fluid solve (4.11)-(4.12)              | [`physics::fluid`] |
//! | a scene: box, grid, fluid, motor, initial bend  | [`physics::scene`] |
//! | the state and the one step function            | [`physics::model`] |
//! | time integrators; the implicit axis springs    | [`physics::integrator`] |
//! | the stability estimate (largest stable dt)     | [`physics::stability`] |
//! | time-series diagnostics                        | [`physics::diagnostics`] |
//! | a run's outcome, motor frequency, growth rate (section 6) | [`physics::analysis`] |
//! | the mean flow around the filament (pumping)    | [`physics::flow`] |
//! | the one time loop, with callbacks around each step | [`physics::simulation`] |
//! | study files, validation, the DAG and sweeps   | [`workflow::study`] |
//! | what each stage kind stores; typed results     | [`workflow::stages`] |
//! | running a study's DAG against the store; keys  | [`workflow::runner`] |
//! | stopping a run cleanly on a signal (exit code 3) | [`workflow::interrupt`] |
//! | Slurm jobs of a study: scripts, submission, their states | [`workflow::slurm`] |
//! | PNG plots                                      | [`output::plot`] |
//! | `whirl report`: Markdown and figures from the store; the paper's values | [`output::report`] |
//! | `whirl export`: run checkpoints as VTK files for ParaView (nm, dyne) | [`output::export`] |
//! | `whirl completions`: shell completion scripts  | [`cli`] (clap_complete) |
//! | error against run time; the stability estimate against runs (report sections) | [`output::report::precision`], [`output::report::stability`] |
//! | the command line                               | [`cli`]         |
//! | cache keys (canonical JSON + blake3)           | [`store::key`]  |
//! | checkpoint group format, digests, verification | [`store::checkpoint`] |
//! | store layout, atomic commit, verify, gc        | [`store`]       |
//! | trajectories: checkpoints by step, resume      | [`store::trajectory`] |
//! | time series (append-only segments)             | [`store::series`] |
//! | entry locks                                    | [`store::lock`] |

pub mod cli;
pub mod output;
pub mod physics;
pub mod store;
pub mod workflow;

pub use physics::param::ParamError;
pub use workflow::error::Error;
