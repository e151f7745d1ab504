//! Signal handlers of `whirl run` and `whirl simulate`: SIGTERM (what a scheduler sends at a
//! time limit or on cancel), SIGUSR1 (Slurm's warning before a time limit, `sbatch
//! --signal=B:USR1@120`) and SIGINT (Ctrl-C).
//!
//! The first signal asks the run to stop at its next step boundary ([`crate::workflow::interrupt`]): a run
//! stage saves a checkpoint there and `whirl` exits with code 3. A second signal before that
//! exits at once with code 128 + the signal number, like an unhandled signal; the store is
//! still consistent (every write is atomic), a run then resumes from its last checkpoint.

use crate::Error;

/// The handler: one atomic operation, or `_exit` on a second signal; both async-signal-safe.
extern "C" fn on_signal(signal: libc::c_int) {
    if !crate::workflow::interrupt::request(signal) {
        // SAFETY: `_exit` is async-signal-safe and ends the process without running anything.
        unsafe { libc::_exit(128 + signal) }
    }
}

/// Installs [`on_signal`] for SIGTERM, SIGUSR1 and SIGINT, restarting interrupted system calls
/// (so a write in progress completes).
pub fn install() -> Result<(), Error> {
    for signal in [libc::SIGTERM, libc::SIGUSR1, libc::SIGINT] {
        // SAFETY: a zeroed sigaction is a valid "no flags, empty mask" value; the handler only
        // performs async-signal-safe operations.
        let ok = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(signal, &action, std::ptr::null_mut()) == 0
        };
        if !ok {
            return Err(Error::Io {
                context: format!(
                    "installing the handler of {}",
                    crate::workflow::interrupt::signal_name(signal)
                ),
                source: std::io::Error::last_os_error(),
            });
        }
    }
    Ok(())
}
