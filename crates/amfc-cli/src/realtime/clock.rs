//! [`PacedClock`]: the loop's time base, periods on `CLOCK_MONOTONIC` at absolute deadlines.
//!
//! Deadline k is `t0 + round(k T)` in nanoseconds from the clock's start `t0`, computed from k
//! (not by adding T to the previous one), so neither rounding nor a late period makes the
//! schedule drift. [`PacedClock::wait_until`] sleeps with `clock_nanosleep(CLOCK_MONOTONIC,
//! TIMER_ABSTIME)` until a spin margin before the deadline, then spins on the clock for the
//! rest: the sleep gives the core back, the spin absorbs the kernel's wake-up latency. The
//! margin depends on the thread's policy ([`spin_margin_ns`]).

use nix::sys::time::TimeSpec;
use nix::time::{clock_gettime, clock_nanosleep, ClockId, ClockNanosleepFlags};

/// How long before a deadline the sleep of a real-time (`SCHED_FIFO`) thread ends and its spin
/// begins (ns): 40 us.
///
/// Measured on this machine (docs/realtime.md): an absolute sleep of a `SCHED_FIFO` thread
/// wakes 22 to 28 us late at the median, so the margin has to exceed that; and at the paper's
/// 50 us period it still leaves about 10 us of sleep in every period. That sleep matters: a
/// `SCHED_FIFO` thread that never sleeps (a margin of a whole period) is stopped by the
/// kernel's real-time throttling for 50 ms of every second (`sched_rt_runtime_us` = 950000 of
/// 1000000), 2000 missed deadlines in 2 s; one that sleeps 5 us (a 45 us margin) was throttled
/// too. A longer period (a slower controller) sleeps all but the last 40 us of it.
pub const SPIN_MARGIN_NS: u64 = 40_000;

/// The spin margin (ns) of a thread with a real-time policy ([`SPIN_MARGIN_NS`]) or without
/// (the whole period: it never sleeps). A thread at normal priority that sleeps hands its CPU
/// to whatever else is runnable and, on a busy machine, gets it back milliseconds later
/// (measured: p99 lateness 5.5 ms, against 2 us to 0.7 ms when it spins); no throttling stops a
/// normal thread that spins.
pub fn spin_margin_ns(realtime_policy: bool) -> u64 {
    if realtime_policy {
        SPIN_MARGIN_NS
    } else {
        u64::MAX
    }
}

/// Periods of `period_ns` on the monotonic clock, from the instant it was started.
#[derive(Debug, Clone, Copy)]
pub struct PacedClock {
    start_ns: u64,
    period_ns: f64,
    margin_ns: u64,
}

impl PacedClock {
    /// Starts the schedule now with the period `period_s` (s, finite and > 0) and the spin
    /// margin `margin_ns`: deadline 0 is the current instant plus one period, so the first
    /// period has a full period to settle.
    pub fn start(period_s: f64, margin_ns: u64) -> nix::Result<Self> {
        Self::start_in(period_s, margin_ns, period_s)
    }

    /// Starts the schedule now with the period `period_s` and the spin margin `margin_ns`,
    /// deadline 0 `first_in_s` (s, finite and >= 0) from now: the controller's end of a loop
    /// split at UDP sets its deadlines half a period after the plant's (docs/hil.md).
    pub fn start_in(period_s: f64, margin_ns: u64, first_in_s: f64) -> nix::Result<Self> {
        let now = read()?;
        let period_ns = period_s * 1e9;
        Ok(PacedClock {
            start_ns: now.saturating_add((first_in_s * 1e9).round() as u64),
            period_ns,
            margin_ns,
        })
    }

    /// The monotonic clock now (ns since an arbitrary origin, the same as the deadlines').
    #[inline(always)]
    pub fn now_ns(&self) -> u64 {
        // `start` read this clock already, so it is readable: CLOCK_MONOTONIC cannot fail after.
        read().unwrap_or(self.start_ns)
    }

    /// The absolute deadline of period k (ns).
    #[inline(always)]
    pub fn deadline_ns(&self, k: u64) -> u64 {
        self.start_ns + (k as f64 * self.period_ns).round() as u64
    }

    /// Waits until `deadline_ns`: an absolute sleep until the spin margin before it (skipped
    /// when that is already past), then a spin on the clock. Returns the instant it woke (ns),
    /// never before the deadline.
    #[inline(always)]
    pub fn wait_until(&self, deadline_ns: u64) -> u64 {
        let sleep_until_ns = deadline_ns.saturating_sub(self.margin_ns);
        if self.now_ns() < sleep_until_ns {
            // A signal (Ctrl-C) ends the sleep early with EINTR; the spin below still keeps the
            // deadline, and the loop sees the interrupt flag after this period.
            clock_nanosleep(
                ClockId::CLOCK_MONOTONIC,
                ClockNanosleepFlags::TIMER_ABSTIME,
                &timespec(sleep_until_ns),
            )
            .ok();
        }
        loop {
            let now = self.now_ns();
            if now >= deadline_ns {
                return now;
            }
            std::hint::spin_loop();
        }
    }
}

/// CLOCK_MONOTONIC in ns.
#[inline(always)]
fn read() -> nix::Result<u64> {
    let t = clock_gettime(ClockId::CLOCK_MONOTONIC)?;
    // The monotonic clock counts from boot: both parts are >= 0.
    Ok(t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
}

fn timespec(ns: u64) -> TimeSpec {
    TimeSpec::new(
        (ns / 1_000_000_000) as nix::libc::time_t,
        (ns % 1_000_000_000) as nix::libc::c_long,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_do_not_drift() {
        let c = PacedClock {
            start_ns: 1_000,
            period_ns: 1e9 / 3.0,
            margin_ns: SPIN_MARGIN_NS,
        };
        assert_eq!(c.deadline_ns(0), 1_000);
        assert_eq!(c.deadline_ns(1), 1_000 + 333_333_333);
        assert_eq!(c.deadline_ns(3), 1_000 + 1_000_000_000);
        assert_eq!(c.deadline_ns(3_000_000), 1_000 + 1_000_000_000_000_000);
    }

    #[test]
    fn waiting_never_wakes_before_the_deadline() {
        for margin_ns in [spin_margin_ns(true), spin_margin_ns(false), 0] {
            let c = PacedClock::start(1e-4, margin_ns).unwrap();
            let mut before = c.now_ns();
            for k in 0..20 {
                let d = c.deadline_ns(k);
                let woke = c.wait_until(d);
                assert!(woke >= d && woke >= before);
                before = woke;
            }
        }
        let c = PacedClock::start(1e-4, 0).unwrap();
        // A deadline in the past returns at once.
        let now = c.now_ns();
        assert!(c.wait_until(now - 1) >= now);
    }
}
