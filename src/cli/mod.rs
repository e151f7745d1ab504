//! The command line: the only terminal-aware code. Each subcommand parses its arguments, calls
//! the library, and prints; errors carry their exit code ([`crate::Error::exit_code`]).

mod moduli;

use clap::{Parser, Subcommand};

/// whirl: Lim & Peskin's whirling-filament simulations by the immersed boundary method.
#[derive(Debug, Parser)]
#[command(name = "whirl", version, about, long_about = None)]
pub struct Cli {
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
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), crate::Error> {
    match cli.command {
        Command::Moduli(args) => moduli::run(args),
    }
}
