//! The command line: the only terminal-aware code. Each subcommand parses its arguments, calls
//! the library, and prints; errors carry their exit code ([`crate::Error::exit_code`]).

pub mod bench;
mod completions;
mod export;
mod moduli;
mod movie;
mod progress;
mod signals;
mod simulate;
mod study;
mod submit;

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use crate::workflow::study::Study;
use crate::Error;

/// Where the store is: `--store DIR`, else `WHIRL_STORE`, else `./whirl-store`.
#[derive(Debug, Args)]
pub struct StoreArgs {
    /// The store folder.
    #[arg(
        long,
        env = "WHIRL_STORE",
        default_value = "whirl-store",
        global = true
    )]
    pub store: PathBuf,
}

/// Reads and validates a study file (an input error, exit code 2, if it is not valid).
pub(crate) fn load(path: &Path) -> Result<Study, Error> {
    crate::workflow::study::load(path).map_err(|e| Error::Input(e.to_string()))
}

/// `--threads N` (or `WHIRL_THREADS`): the fluid solve's threads, shared by the commands that
/// step a scene.
#[derive(Debug, Args)]
pub struct ThreadsArg {
    /// Threads of the fluid solve (1 or 2: 0 is taken as 1, more as 2; default the available
    /// parallelism, at most 2). The results do not depend on it, bit for bit.
    #[arg(long, env = "WHIRL_THREADS")]
    threads: Option<usize>,
}

impl ThreadsArg {
    /// The thread count to use.
    pub fn get(&self) -> usize {
        self.threads
            .unwrap_or_else(crate::physics::pool::default_threads)
            .clamp(1, 2)
    }
}

/// The examples `whirl --help` ends with.
const EXAMPLES: &str = "\
Examples:
  whirl moduli                                     the moduli of section 5 beside the paper's
  whirl simulate --steps 2000 --csv run.csv        one twirling run from the paper's scene
  whirl run studies/demo.toml                      compute a study (resumes, reuses)
  whirl plan studies/demo.toml                     what is done, partial, missing, and why
  whirl show studies/demo.toml outcome --json      a stage's results
  whirl export studies/demo.toml after --vtk vtk   checkpoints as ParaView files
  whirl report studies/demo.toml --out report      Markdown and figures from the store
  whirl movie studies/demo.toml warmup             a run as an animated GIF
  whirl completions bash > ~/.local/share/bash-completion/completions/whirl

`whirl COMMAND --help` describes each command, with its own examples.";

/// whirl: Lim & Peskin's whirling-filament simulations by the immersed boundary method.
#[derive(Debug, Parser)]
#[command(name = "whirl", version, about, long_about = None, after_help = EXAMPLES)]
pub struct Cli {
    /// The store.
    #[command(flatten)]
    pub store: StoreArgs,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Measure the bending and twist moduli of the lattice (paper section 5) and print them
    /// beside the paper's (5.12)-(5.13), with the critical frequencies of (6.1)-(6.2).
    ///
    /// Examples: `whirl moduli`, `whirl moduli --json`, `whirl moduli --csv out --png out`.
    Moduli(moduli::ModuliArgs),
    /// Run one scene for a number of steps or simulated seconds, from a straight or bent
    /// filament, printing progress and a summary, and writing the diagnostics as CSV.
    ///
    /// Examples: `whirl simulate --steps 2000 --initial-bend-per-nm 8.6e-4 --csv run.csv`,
    /// `whirl simulate --stokes --duration-s 0.05 --motor-force-dyne 2.3e-12`.
    Simulate(simulate::SimulateArgs),
    /// Run a study: compute what is missing, resume what is partial, reuse what is done.
    ///
    /// Examples: `whirl run studies/demo.toml`, `whirl run studies/demo.toml --stage warmup`;
    /// two processes sharing a sweep's runs: `whirl run --share --threads 1 studies/table2.toml &
    /// whirl run --share --threads 1 studies/table2.toml; wait; whirl run studies/table2.toml`.
    Run(study::RunArgs),
    /// Show each stage of a study with its key and state (done, partial at step N of M,
    /// missing, waiting) and why it would run; and the states of its Slurm jobs, if submitted.
    ///
    /// Examples: `whirl plan studies/demo.toml`, `whirl plan studies/demo.toml --json`.
    Plan(study::PlanArgs),
    /// Submit the stages of a study that are not done as Slurm batch jobs following its DAG
    /// (a job array per swept stage); jobs warned of their time limit save a checkpoint and
    /// requeue themselves.
    ///
    /// Example: `whirl submit studies/demo.toml --time 12:00:00 --sbatch-arg=--partition=long`,
    /// `whirl submit studies/demo.toml --dry-run`.
    Submit(submit::SubmitArgs),
    /// Show a stage's results, with the content digest of each branch's output (for a run, of
    /// its last checkpoint): equal digests mean bitwise equal results.
    ///
    /// Examples: `whirl show studies/demo.toml outcome`, `whirl show studies/demo.toml warmup --json`.
    Show(study::ShowArgs),
    /// Recheck every digest in the store.
    ///
    /// Example: `whirl --store whirl-store verify`.
    Verify,
    /// Remove from the store what none of the given studies needs.
    ///
    /// Examples: `whirl gc studies/demo.toml --dry-run`, `whirl gc studies/*.toml`.
    Gc(study::GcArgs),
    /// Print (or write) the JSON Schema of study files.
    ///
    /// Examples: `whirl schema`, `whirl schema --out schemas`.
    Schema(study::SchemaArgs),
    /// Measure what a step of the paper's scene costs on this machine, in both schemes.
    ///
    /// Examples: `whirl bench`, `whirl bench --grid 32 --repetitions 10`.
    Bench(bench::BenchArgs),
    /// Write a report (Markdown, PNG figures with SVG twins, GIF movies of runs) of what the
    /// store holds for the given studies, with the paper's values beside ours. Computes nothing.
    ///
    /// Example: `whirl report studies/table2.toml studies/bistability.toml --out out/report`.
    Report(study::ReportArgs),
    /// Write a run stage's checkpoints as VTK XML files for ParaView (only reads the store).
    ///
    /// Per checkpoint a `.vtp` of the filament (points in nm, links as lines, layer, motor flag,
    /// elastic and total force in dyne, link strain) and one of the fluid markers; `.pvd`
    /// collections with the simulated time (s); one subfolder per branch of a swept stage.
    ///
    /// Example: `whirl export studies/demo.toml after --vtk out/vtk`, then open
    /// `out/vtk/bend_per_nm-0.00086/filament.pvd` in ParaView.
    Export(export::ExportArgs),
    /// Write runs as an animated GIF: side (x-z) and top (x-y) views of the filament's outer
    /// layer at their checkpoints, shaded by depth, side by side in time, with the time and the
    /// motor angle on each frame (only reads the store).
    ///
    /// Examples: `whirl movie studies/table2-quick.toml twirl --branch 0 --branch 1 --out
    /// twirl-vs-overwhirl.gif`, `whirl movie studies/demo.toml warmup --frames 40`.
    Movie(movie::MovieArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    ///
    /// Examples: `whirl completions bash > ~/.local/share/bash-completion/completions/whirl`,
    /// `whirl completions zsh > ~/.zfunc/_whirl`,
    /// `whirl completions fish > ~/.config/fish/completions/whirl.fish`.
    Completions(completions::CompletionsArgs),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), crate::Error> {
    match cli.command {
        Command::Moduli(args) => moduli::run(args),
        Command::Simulate(args) => {
            signals::install()?;
            simulate::run(args)
        }
        Command::Run(args) => {
            signals::install()?;
            study::run(args, &cli.store)
        }
        Command::Plan(args) => study::plan(args, &cli.store),
        Command::Submit(args) => submit::run(args, &cli.store),
        Command::Show(args) => study::show(args, &cli.store),
        Command::Verify => study::verify(&cli.store),
        Command::Gc(args) => study::gc(args, &cli.store),
        Command::Schema(args) => study::schema(args),
        Command::Bench(args) => bench::run(args),
        Command::Report(args) => study::report(args, &cli.store),
        Command::Export(args) => export::export(args, &cli.store),
        Command::Movie(args) => movie::run(args, &cli.store),
        Command::Completions(args) => completions::run(args),
    }
}
