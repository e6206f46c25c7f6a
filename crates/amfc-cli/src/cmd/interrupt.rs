//! Ctrl-C for the long commands: the first SIGINT sets a flag that a run polls (it then stops
//! with [`amfc_core::Error::Interrupted`], its temporary files are removed, and the command exits
//! 130); a second SIGINT exits at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

use amfc_core::observe::{Observer, Sample};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static INSTALLED: OnceLock<bool> = OnceLock::new();

/// Installs the SIGINT handler (once per process) and returns the flag it sets. Without a
/// handler (it could not be installed), the flag is never set and Ctrl-C ends the process.
pub fn flag() -> &'static AtomicBool {
    INSTALLED.get_or_init(|| {
        ctrlc::set_handler(|| {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        })
        .is_ok()
    });
    &INTERRUPTED
}

/// An observer that stops the run at the first sample after Ctrl-C.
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
