//! The operating system's help with determinism, asked for best effort: lock the process's
//! memory (`mlockall`), pin the loop's thread to one CPU, and run it under `SCHED_FIFO`
//! ([`request`]). A step the OS refuses is reported once on stderr (`warning: realtime: ...`) and
//! the loop goes on without it. What the loop ended up running with is read back from the OS
//! ([`Settings`]), so a policy or an affinity given from outside (`chrt`, `taskset`) shows too.
//!
//! The thread's timer slack is set to 1 ns in every case (`--no-rt` too): it asks nothing of the
//! OS but that an absolute sleep end on time instead of up to 50 us later, the default slack of
//! a normal thread. All through safe wrappers: `nix`, `core_affinity`, `thread-priority`.

use std::io::Write;

use nix::sys::mman::{mlockall, munlockall, MlockAllFlags};
use serde::Serialize;
use thread_priority::unix::{
    set_thread_priority_and_policy, thread_native_id, thread_schedule_policy_param,
    RealtimeThreadSchedulePolicy, ThreadSchedulePolicy,
};
use thread_priority::{ThreadPriority, ThreadPriorityValue};

/// The `SCHED_FIFO` priority asked for: 80, above the kernel's interrupt threads (50 on
/// PREEMPT_RT) and below its own watchdogs and migration threads (99), as cyclictest does.
pub const FIFO_PRIORITY: u8 = 80;

/// What the loop's thread ran with (`settings` of the report): null (None) for what was not
/// granted or not asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Settings {
    /// The process's memory was locked (`mlockall(MCL_CURRENT | MCL_FUTURE)`) for the loop.
    pub memory_locked: bool,
    /// The one CPU the thread was confined to, if it was confined to one.
    pub cpu: Option<usize>,
    /// The thread's real-time policy (`"SCHED_FIFO"` or `"SCHED_RR"`), if it had one.
    pub policy: Option<&'static str>,
    /// Its real-time priority (1-99), if it had a real-time policy.
    pub priority: Option<i32>,
}

/// The settings in force on the calling thread while it lives; dropping it unlocks the memory
/// again (the policy and the affinity end with the thread, which is the loop's own).
#[derive(Debug)]
pub struct Granted {
    settings: Settings,
}

impl Granted {
    /// What was granted.
    pub fn settings(&self) -> Settings {
        self.settings
    }
}

impl Drop for Granted {
    fn drop(&mut self) {
        if self.settings.memory_locked {
            // Best effort: the process ends soon after, which unlocks everything anyway.
            munlockall().ok();
        }
    }
}

/// Applies the settings to the calling thread (with `rt`; without, only the timer slack) and
/// reads back what it runs with. Each refused step writes one `warning: realtime: ...` line to
/// `warn`.
pub fn request(rt: bool, warn: &mut dyn Write) -> Granted {
    // The default slack (50 us for a normal thread) would delay every sleep's end; a real-time
    // thread has none. Refusal is harmless: the spin covers it.
    nix::sys::prctl::set_timerslack(1).ok();
    let mut memory_locked = false;
    if rt {
        pin(warn);
        match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => memory_locked = true,
            Err(e) => {
                writeln!(
                    warn,
                    "warning: realtime: cannot lock memory (mlockall: {e}); page faults may \
delay the loop (a larger `ulimit -l`, or CAP_IPC_LOCK, allows it)"
                )
                .ok();
            }
        }
        let fifo = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        let refused = ThreadPriorityValue::try_from(FIFO_PRIORITY)
            .map_err(|e| e.to_string())
            .and_then(|p| {
                set_thread_priority_and_policy(
                    thread_native_id(),
                    ThreadPriority::Crossplatform(p),
                    fifo,
                )
                .map_err(|e| match e {
                    // errno, by name: "EPERM: Operation not permitted".
                    thread_priority::Error::OS(code) => {
                        nix::errno::Errno::from_raw(code).to_string()
                    }
                    other => other.to_string(),
                })
            });
        if let Err(e) = refused {
            writeln!(
                warn,
                "warning: realtime: cannot run under SCHED_FIFO priority {FIFO_PRIORITY} ({e}); \
the loop runs at normal priority (root, CAP_SYS_NICE or an rtprio limit allows it)"
            )
            .ok();
        }
    }
    Granted {
        settings: Settings {
            memory_locked,
            cpu: confined_cpu(),
            policy: None,
            priority: None,
        }
        .with_policy(),
    }
}

/// Runs `body` on a thread of its own named `name` (so that its policy and its CPU end with it;
/// `what` names the loop in messages) that first asks for the settings ([`request`], with `rt`); the request's warnings are
/// written to `err` as soon as they are known, unless `quiet`. `body` is given the spin margin
/// of the policy granted ([`super::clock::spin_margin_ns`]). Returns what `body` returned and
/// the settings it ran with.
pub fn on_loop_thread<R: Send>(
    name: &str,
    what: &str,
    rt: bool,
    quiet: bool,
    err: &mut dyn Write,
    body: impl FnOnce(u64) -> R + Send,
) -> anyhow::Result<(R, Settings)> {
    std::thread::scope(|scope| {
        let (warned, warnings) = std::sync::mpsc::channel::<Vec<u8>>();
        let handle = std::thread::Builder::new()
            .name(name.into())
            .spawn_scoped(scope, move || {
                let mut warn = Vec::new();
                // The thread's own: its policy and CPU end with it; memory is unlocked on drop.
                let granted = request(rt, &mut warn);
                warned.send(warn).ok();
                let margin_ns = super::clock::spin_margin_ns(granted.settings().policy.is_some());
                (body(margin_ns), granted.settings())
            })
            .map_err(|e| anyhow::anyhow!("cannot start {what}'s thread: {e}"))?;
        if let (Ok(w), false) = (warnings.recv(), quiet) {
            err.write_all(&w).ok();
        }
        handle
            .join()
            .map_err(|_| anyhow::anyhow!("{what} panicked"))
    })
}

/// Pins the calling thread to the last CPU it may run on (the one an `isolcpus` setup usually
/// leaves free), or says why not.
fn pin(warn: &mut dyn Write) {
    let cores = core_affinity::get_core_ids().unwrap_or_default();
    match cores.as_slice() {
        [] => {
            writeln!(
                warn,
                "warning: realtime: cannot read the CPUs this process may use; the loop is not pinned"
            )
            .ok();
        }
        [only] => {
            writeln!(
                warn,
                "warning: realtime: only CPU {} is available to this process; the loop shares \
it with everything else",
                only.id
            )
            .ok();
        }
        [.., last] => {
            if !core_affinity::set_for_current(*last) {
                writeln!(
                    warn,
                    "warning: realtime: cannot pin the loop to CPU {}; it may migrate between CPUs",
                    last.id
                )
                .ok();
            }
        }
    }
}

/// The one CPU the calling thread may run on, if it is confined to exactly one.
fn confined_cpu() -> Option<usize> {
    match core_affinity::get_core_ids()?.as_slice() {
        [only] => Some(only.id),
        _ => None,
    }
}

impl Settings {
    /// With the calling thread's real-time policy and priority, read back from the OS.
    fn with_policy(mut self) -> Self {
        if let Ok((ThreadSchedulePolicy::Realtime(policy), params)) =
            thread_schedule_policy_param(thread_native_id())
        {
            self.policy = match policy {
                RealtimeThreadSchedulePolicy::Fifo => Some("SCHED_FIFO"),
                RealtimeThreadSchedulePolicy::RoundRobin => Some("SCHED_RR"),
                RealtimeThreadSchedulePolicy::Deadline => Some("SCHED_DEADLINE"),
            };
            self.priority = Some(params.sched_priority);
        }
        self
    }

    /// One line for the table: `memory locked, CPU 1, SCHED_FIFO priority 80`.
    pub fn describe(&self) -> String {
        let mut parts = vec![if self.memory_locked {
            "memory locked".to_string()
        } else {
            "memory not locked".to_string()
        }];
        parts.push(match self.cpu {
            Some(c) => format!("pinned to CPU {c}"),
            None => "not pinned".to_string(),
        });
        parts.push(match (self.policy, self.priority) {
            (Some(p), Some(n)) => format!("{p} priority {n}"),
            (Some(p), None) => p.to_string(),
            _ => "normal priority".to_string(),
        });
        parts.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_rt_nothing_is_asked_and_nothing_is_said() {
        let mut warn = Vec::new();
        let granted = std::thread::spawn(move || {
            let g = request(false, &mut warn);
            (g.settings(), warn)
        })
        .join()
        .unwrap();
        let (s, warn) = granted;
        assert!(!s.memory_locked);
        assert!(warn.is_empty(), "{}", String::from_utf8_lossy(&warn));
    }

    #[test]
    fn the_description_names_each_setting() {
        let s = Settings {
            memory_locked: true,
            cpu: Some(1),
            policy: Some("SCHED_FIFO"),
            priority: Some(80),
        };
        assert_eq!(
            s.describe(),
            "memory locked, pinned to CPU 1, SCHED_FIFO priority 80"
        );
        let none = Settings {
            memory_locked: false,
            cpu: None,
            policy: None,
            priority: None,
        };
        assert_eq!(
            none.describe(),
            "memory not locked, not pinned, normal priority"
        );
    }
}
