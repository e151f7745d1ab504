//! `whirl completions SHELL`: a shell completion script, generated from the command line's own
//! definition by clap_complete.

use clap::{Args, CommandFactory};

use crate::Error;

/// `whirl completions SHELL`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// Prints the completion script of `args.shell` to standard output.
pub fn run(args: CompletionsArgs) -> Result<(), Error> {
    let mut cmd = crate::cli::Cli::command();
    clap_complete::generate(args.shell, &mut cmd, "whirl", &mut std::io::stdout());
    Ok(())
}
