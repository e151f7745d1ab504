//! The `whirl` binary: parse the command line, run it, map errors to exit codes
//! (0 success, 1 a failed computation, 2 bad input, 3 interrupted by a signal after saving a
//! checkpoint: rerun to continue; see [`whirl::error`]).

use clap::Parser;

fn main() {
    let cli = whirl::cli::Cli::parse();
    if let Err(e) = whirl::cli::run(cli) {
        eprintln!("whirl: error: {e}");
        std::process::exit(e.exit_code());
    }
}
