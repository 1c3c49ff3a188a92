//! Ctrl-C (SIGINT) and SIGTERM as a request to stop: long commands check [`requested`] at
//! their seams (a run's cycles, a sweep's cells, the paper's runs), end with what is finished
//! written whole, and exit with 130. A second Ctrl-C ends the program at once.
//! Commands that never call [`catch`] keep the default: the signal ends them at once, and
//! [`crate::output::write_file`]'s write-then-rename leaves no half-written file behind.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(signal: libc::c_int) {
    REQUESTED.store(true, Ordering::SeqCst);
    // The next one of the same signal takes its default course (the program ends).
    // SAFETY: signal(2) is async-signal-safe (POSIX.1-2008, signal-safety(7)).
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
    }
}

/// From now on, the first SIGINT or SIGTERM sets [`flag`] instead of ending the program.
pub fn catch() {
    // SAFETY: the handler only stores into an atomic and restores a disposition, both
    // async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// The stop request, for loops that take a flag (the core's `simulate_until`, `run_until`).
pub fn flag() -> &'static AtomicBool {
    &REQUESTED
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// The process's exit status after a stop on request (128 + SIGINT, as shells report it).
pub const EXIT_STATUS: u8 = 130;
