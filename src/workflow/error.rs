//! Typed errors of the library. Every error that comes from the user's input (a parameter, a
//! study file, a stored checkpoint) says what was wrong and what would be valid; the binary maps
//! such errors to exit code 2 ([`Error::exit_code`]).
//!
//! Exit codes: 0 success; 1 a failed computation (a run the guard stopped, an I/O failure, a lock
//! held by another process); 2 bad input (arguments, a study file, a damaged store entry);
//! 3 interrupted by a signal after saving a checkpoint ([`Error::Interrupted`]): rerun the same
//! command to continue.

use thiserror::Error;

use crate::physics::param::ParamError;

/// The library's error type.
#[derive(Debug, Error)]
pub enum Error {
    /// A parameter outside its allowed range (bad input, exit code 2).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A spring law evaluated outside its domain, e.g. the tan law (6.5) at |L - L0| >= lambda/2.
    #[error(transparent)]
    Spring(#[from] crate::physics::elastic::SpringError),
    /// An input file that does not parse or validate (bad input, exit code 2).
    #[error("{0}")]
    Input(String),
    /// A run stopped by the guard.
    #[error(transparent)]
    Step(#[from] crate::physics::model::StepError),
    /// Writing an output (a plot, a table).
    #[error("{0}")]
    Output(String),
    /// The checkpoint store (bad input or a corrupt entry: exit code 2; a failure: 1).
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    /// Stopped by a signal (SIGTERM, SIGUSR1, SIGINT; see [`crate::workflow::interrupt`]) at a step boundary
    /// after saving what was computed (exit code 3).
    #[error("{}", interrupted_message(*.signal, .stage.as_deref(), *.step))]
    Interrupted {
        /// The signal number.
        signal: i32,
        /// The run stage (node id) that saved a checkpoint at `step`; `None` for `whirl
        /// simulate`, which keeps no checkpoint.
        stage: Option<String>,
        /// The step reached (and, for a run stage, saved).
        step: u64,
    },
    /// Stopped by a signal while `whirl run --share` waited for stages another process
    /// computes (exit code 3): this process had nothing of its own unsaved.
    #[error(
        "interrupted by {} while waiting for {waits_for}, which another whirl is computing; this process had nothing unsaved: run the same command again to continue",
        crate::workflow::interrupt::signal_name(*.signal)
    )]
    InterruptedWaiting {
        /// The signal number.
        signal: i32,
        /// The stages waited for.
        waits_for: String,
    },
    /// Reading or writing a file.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, with the path.
        context: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// The message of [`Error::Interrupted`].
fn interrupted_message(signal: i32, stage: Option<&str>, step: u64) -> String {
    let by = crate::workflow::interrupt::signal_name(signal);
    match stage {
        Some(stage) => format!(
            "interrupted by {by}: run stage `{stage}` saved a checkpoint at step {step}; run the same command again to continue from it"
        ),
        None => format!(
            "interrupted by {by} at step {step}; the CSV (if asked for) holds the samples up to it (`whirl simulate` keeps no checkpoint: use a study and `whirl run` to resume long runs)"
        ),
    }
}

/// The exit code of [`Error::Interrupted`]: interrupted, a checkpoint saved, rerun to continue.
pub const EXIT_INTERRUPTED: i32 = 3;

impl Error {
    /// The process exit code for this error: 2 for bad input, 1 for a failed computation, 3
    /// ([`EXIT_INTERRUPTED`]) for a run interrupted by a signal after saving a checkpoint.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Interrupted { .. } | Error::InterruptedWaiting { .. } => EXIT_INTERRUPTED,
            Error::Param(_) | Error::Input(_) => 2,
            Error::Store(e) => e.exit_code(),
            Error::Spring(_) | Error::Step(_) | Error::Output(_) | Error::Io { .. } => 1,
        }
    }
}
