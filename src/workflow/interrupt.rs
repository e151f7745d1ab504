//! Requests to stop cleanly: a run checks [`requested`] before every step and, when it is set,
//! saves a checkpoint at the current step and stops with [`crate::Error::Interrupted`] (exit
//! code 3), so rerunning the same command continues from there with nothing lost.
//!
//! The library never installs signal handlers: the command line does (`whirl run` and `whirl
//! simulate`, for SIGTERM, SIGUSR1 and SIGINT; see `cli::signals`), and its handler only calls
//! [`request`], which is async-signal-safe (one lock-free atomic operation). Tests and embedding
//! programs may call [`request`] themselves.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal number of the first request; 0 while none is pending.
static REQUESTED: AtomicI32 = AtomicI32::new(0);

/// Asks every run in this process to stop at its next step boundary, on behalf of signal
/// `signal` (a signal number such as `libc::SIGTERM`; any non-zero number for a request that is
/// not a signal). Returns `true` for the first request, `false` if one was already pending (the
/// command line then exits at once). Async-signal-safe.
pub fn request(signal: i32) -> bool {
    let signal = if signal == 0 { -1 } else { signal };
    REQUESTED
        .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok()
}

/// The signal number of the pending request, if any.
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Withdraws a pending request (for embedding programs that continue after an interruption).
pub fn clear() {
    REQUESTED.store(0, Ordering::SeqCst);
}

/// The name of signal `signal` for messages: `SIGTERM`, `SIGUSR1`, `SIGINT`, else `signal N`.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGUSR1 => "SIGUSR1".into(),
        libc::SIGINT => "SIGINT".into(),
        -1 => "a stop request".into(),
        s => format!("signal {s}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_request_wins_and_a_second_one_is_reported_as_such() {
        clear();
        assert_eq!(requested(), None);
        assert!(request(libc::SIGUSR1), "the first request");
        assert!(!request(libc::SIGTERM), "a second request: exit at once");
        assert_eq!(requested(), Some(libc::SIGUSR1), "the first signal is kept");
        assert_eq!(signal_name(libc::SIGUSR1), "SIGUSR1");
        clear();
        assert_eq!(requested(), None);
        assert!(request(0), "a request that is not a signal");
        assert_eq!(
            requested().map(signal_name).as_deref(),
            Some("a stop request")
        );
        clear();
    }
}
