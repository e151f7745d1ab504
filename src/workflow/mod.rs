//! The workflow: study files read and validated into a DAG of stages with keys ([`study`]), what
//! each stage kind computes and stores ([`stages`]), running the DAG against the store
//! ([`runner`]), stopping a run cleanly on a signal ([`interrupt`]), the Slurm jobs of a study
//! ([`slurm`]), and the library's error type with its exit codes ([`error`]). It stands on the
//! physics and the store and names nothing of the output or the command line.

pub mod error;
pub mod interrupt;
pub mod runner;
pub mod slurm;
pub mod stages;
pub mod study;
