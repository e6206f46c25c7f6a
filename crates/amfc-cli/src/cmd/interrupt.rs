//! Signals: every catchable signal whose default action ends the process ([`SIGNALS`]: SIGINT
//! from Ctrl-C, SIGTERM, SIGHUP, SIGQUIT, ...) is blocked in every thread from the start of
//! `main` ([`install`]) and taken by one thread of its own with `sigwait`, so that no signal ends
//! the process behind the back of its temporary files.
//!
//! - A long command (`run`, `sweep`, `realtime`) asks for the [`flag`], which the first signal
//!   sets. The command polls it and stops (a run at its next sample with
//!   [`amfc_core::Error::Interrupted`], a sweep starts no new case, `realtime` before its next
//!   period), removes its temporary files (a sweep first writes the rows that finished) and exits
//!   with the shell's code for the signal, 128 + its number ([`exit_code`]: 130 for SIGINT, 143
//!   for SIGTERM, 129 for SIGHUP).
//! - A second signal, any signal while a command that does not poll runs (`check`, `design`,
//!   `tune`, `fmu`, `reproduce`), and SIGQUIT (Ctrl-\\) end the process at once: the signal thread
//!   removes every temporary file that exists ([`crate::write::remove_temporary_files`]), never
//!   in the middle of renaming outputs into place, and exits 128 + that signal's number.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::time::Duration;

use amfc_core::observe::{Observer, Sample};
use nix::sys::signal::{SigSet, Signal};

/// The signals taken: the standard ones whose default action ends the process and that are sent
/// from outside (a terminal, `kill`, a service manager, a CPU or file-size limit). SIGXFSZ
/// blocked also makes a write past the file-size limit fail with EFBIG (a failed run, exit 1)
/// instead of ending the process.
pub const SIGNALS: [Signal; 11] = [
    Signal::SIGHUP,
    Signal::SIGINT,
    Signal::SIGQUIT,
    Signal::SIGTERM,
    Signal::SIGUSR1,
    Signal::SIGUSR2,
    Signal::SIGALRM,
    Signal::SIGVTALRM,
    Signal::SIGPROF,
    Signal::SIGXCPU,
    Signal::SIGXFSZ,
];

/// Set by the first signal.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// The first signal's number (0 before any).
static FIRST_SIGNAL: AtomicI32 = AtomicI32::new(0);
/// True once a command that polls [`INTERRUPTED`] has asked for it ([`flag`]).
static POLLED: AtomicBool = AtomicBool::new(false);

/// Blocks [`SIGNALS`] in this thread (and so in every thread it starts later) and starts the
/// thread that takes them. Call it first thing in `main`, before any other thread exists. If the
/// thread cannot be started, the signals are unblocked again and keep their default actions.
pub fn install() {
    let mut set = SigSet::empty();
    for s in SIGNALS {
        set.add(s);
    }
    if set.thread_block().is_err() {
        return;
    }
    let started = std::thread::Builder::new()
        .name("amfc-signals".into())
        .spawn(move || loop {
            match set.wait() {
                Ok(signal) => on_signal(signal),
                // sigwait fails only for an invalid set, which this is not; never spin.
                Err(_) => std::thread::sleep(Duration::from_millis(10)),
            }
        });
    if started.is_err() {
        set.thread_unblock().ok();
    }
}

/// What a signal does: the first one to a command that polls sets the flag; any other ends the
/// process at once, after removing the temporary files.
fn on_signal(signal: Signal) {
    let first = !INTERRUPTED.swap(true, Ordering::SeqCst);
    if first {
        FIRST_SIGNAL.store(signal as i32, Ordering::SeqCst);
        if POLLED.load(Ordering::SeqCst) && signal != Signal::SIGQUIT {
            return;
        }
    }
    // Held until the process has exited, so that no new temporary file appears meanwhile.
    let _registry = crate::write::remove_temporary_files();
    std::process::exit(128 + signal as i32);
}

/// The flag the first signal sets, for a command that polls it (and so stops gracefully); a
/// command that never asks for it is ended at once by a signal.
pub fn flag() -> &'static AtomicBool {
    POLLED.store(true, Ordering::SeqCst);
    &INTERRUPTED
}

/// The exit code of a command stopped by a signal: 128 + the first signal's number, as a shell
/// reports a process that a signal ended (130 when none was seen).
pub fn exit_code() -> u8 {
    u8::try_from(128 + FIRST_SIGNAL.load(Ordering::SeqCst))
        .ok()
        .filter(|&c| c > 128)
        .unwrap_or(130)
}

/// An observer that stops the run at the first sample after a signal.
#[derive(Debug, Clone, Copy)]
pub struct StopOnInterrupt(pub &'static AtomicBool);

impl Observer for StopOnInterrupt {
    #[inline]
    fn on_sample(&mut self, _k: usize, sample: &Sample) -> amfc_core::Result<()> {
        if self.0.load(Ordering::Relaxed) {
            Err(amfc_core::Error::Interrupted { t_s: sample.t_s })
        } else {
            Ok(())
        }
    }
}
