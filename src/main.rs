//! The `whirl` binary: parse the command line, run it, map errors to exit codes
//! (0 success, 1 a failed computation, 2 bad input, 3 interrupted by a signal after saving a
//! checkpoint: rerun to continue; see [`whirl::workflow::error`]).

use clap::Parser;

fn main() {
    // A closed pipe (`whirl show STUDY STAGE | head`) ends whirl as it ends other command-line
    // tools, by SIGPIPE, instead of a panic in `println!` (Rust ignores SIGPIPE by default). The
    // store stays consistent: every write is atomic, and a stale lock is detected.
    // SAFETY: before any thread exists, and SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = whirl::cli::Cli::parse();
    if let Err(e) = whirl::cli::run(cli) {
        eprintln!("whirl: error: {e}");
        std::process::exit(e.exit_code());
    }
}
