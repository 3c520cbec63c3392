//! Interrupts (SIGINT, SIGTERM, SIGHUP) as a flag that long commands poll:
//! `bsmc run` between control steps, `bsmc reproduce` between runs.
//!
//! The `bsmc` binary installs the handler ([`install`]). A command that
//! polls calls [`defer`] first: the first signal then only sets the flag
//! and the command finishes its outputs (an MCAP log with its summary marked
//! `interrupted`, a `reproduce` directory marked incomplete) and exits with
//! status 130; a second signal ends the process at once (status 130). A
//! command that does not poll is ended by the first signal (status 130).
//! Either way the process says `bsmc: interrupted` on stderr and leaves no
//! temporary of an unfinished output behind.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static DEFERRED: AtomicBool = AtomicBool::new(false);

/// Exit status of an interrupted command (128 + SIGINT, as a shell reports it).
pub const EXIT_STATUS: u8 = 130;

/// An interrupt was received (and is being handled by a polling command).
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// What the handler does on a signal (public for tests of polling code).
/// Ending the process, it says so on stderr and removes the temporaries of
/// the files being written (`bsmc_log::remove_open_temporaries`; a live
/// run's log is kept), so that the same command can be run again at once.
pub fn request() {
    if !DEFERRED.load(Ordering::SeqCst) || REQUESTED.swap(true, Ordering::SeqCst) {
        let removed = bsmc_log::remove_open_temporaries();
        let what = match removed {
            0 => String::new(),
            1 => ": removed the one unfinished output".into(),
            n => format!(": removed {n} unfinished outputs"),
        };
        eprintln!("bsmc: interrupted{what}");
        std::process::exit(i32::from(EXIT_STATUS));
    }
}

/// From now on the first signal sets the flag instead of ending the process.
pub fn defer() {
    DEFERRED.store(true, Ordering::SeqCst);
}

/// Installs the handler of SIGINT, SIGTERM and SIGHUP (once per process).
pub fn install() -> Result<(), String> {
    ctrlc::set_handler(request).map_err(|e| format!("installing the signal handler: {e}"))
}

/// The error of a command stopped by an interrupt: one line saying what
/// was finished; the binary exits with [`EXIT_STATUS`].
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}
