//! The plant's end of the loop split at UDP ([`serve`]): amfc-core's [`PlantEnd`] (the plant on
//! its valve and the sensing end of the sensors) whose command of each period comes from the
//! wire, and the [`Watchdog`] that holds the valve at 0 mA when no command comes.
//!
//! Period k (k = 0..=K, K the run's periods): measurement k (what the sensors read at t_k) goes
//! to the peer; the command for period k is chosen; the plant steps the period with it (its
//! samples to the observer, each with the watchdog's state), and at k = K the last sample is
//! recorded with it instead, as the offline run records its last. How the command is chosen:
//!
//! - [`Mode::Lockstep`]: the command whose sequence number is k, waited for up to the timeout
//!   (one controller period of wall time while the watchdog is tripped, so that a quiet peer
//!   costs the run's duration, not K timeouts). A duplicate of command k - 1 (the controller's
//!   retransmission when measurement k was lost) or a hello makes it send measurement k again;
//!   an older command is late, a newer one out of order; both are ignored, except that while
//!   the watchdog is tripped a late command newer than the last applied is the controller back
//!   and applies to period k. No command in time: missing, and the period runs with the last
//!   command (0 mA once the watchdog is tripped). So with a controller that answers, the run is
//!   deterministic: the offline run, bit for bit.
//! - [`Mode::Clock`]: the periods run on the wall clock at the controller period
//!   ([`PacedClock`], absolute deadlines); at deadline k the newest valid command received
//!   since the last one applies (it is late if it answers an older measurement than k); none
//!   is missing, and the last command holds.
//!
//! With [`super::wire::Framing::Raw`] a command has no sequence number: each one answers the
//! newest measurement, and duplicates cannot be told apart.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use amfc_core::observe::RunMeta;
use amfc_core::plant::Plant;
use amfc_core::sampled::PlantEnd;

use super::link::{Endpoint, Traffic};
use super::watchdog::{Watchdog, WatchdogReport};
use super::wire::{Datagram, Kind, Reading};
use super::PlantRecord;
use crate::realtime::clock::PacedClock;
use crate::realtime::stats::Histogram;

/// How the plant's periods are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// One period per command: measurement k pairs with command k (deterministic).
    Lockstep,
    /// One period per controller period of wall time, holding the last command.
    Clock,
}

/// The kinds the plant's end takes.
const TAKES: [Kind; 2] = [Kind::Command, Kind::Hello];

/// How the server runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServerPlan {
    /// The pacing.
    pub mode: Mode,
    /// Periods K to run (then the last sample at t = K T).
    pub periods: u64,
    /// The controller period T (s).
    pub period_s: f64,
    /// The watchdog's N.
    pub watchdog_periods: u64,
    /// How long lockstep waits for a command before the period counts as missing.
    pub timeout: Duration,
    /// The clock's spin margin (ns; [`crate::realtime::clock::spin_margin_ns`]).
    pub spin_margin_ns: u64,
    /// What the observer is told before the first sample.
    pub meta: RunMeta,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// Every period ran and the last sample was recorded.
    Finished,
    /// A signal stopped it before a period.
    Interrupted,
}

/// The histograms of a server's run.
#[derive(Debug, Clone)]
pub struct ServerTimings {
    /// Clock mode: the wake-up lateness (ns).
    pub lateness: Histogram,
    /// Lockstep: measurement k sent to command k received (ns).
    pub response: Histogram,
    /// The plant's period: its RK4 steps and their recording (ns).
    pub step: Histogram,
    /// The period's work: from the wake-up (clock) or the command (lockstep) to the next
    /// measurement sent (ns).
    pub work: Histogram,
}

impl ServerTimings {
    /// Four empty histograms.
    pub fn new() -> anyhow::Result<Self> {
        Ok(ServerTimings {
            lateness: Histogram::new()?,
            response: Histogram::new()?,
            step: Histogram::new()?,
            work: Histogram::new()?,
        })
    }
}

/// What a server's run did.
#[derive(Debug, Clone)]
pub struct ServerOutcome {
    /// How it ended.
    pub ended: Ended,
    /// Periods run.
    pub periods: u64,
    /// Clock mode: periods whose work ended after the next deadline.
    pub missed_deadlines: u64,
    /// What crossed.
    pub traffic: Traffic,
    /// What the watchdog did.
    pub watchdog: WatchdogReport,
    /// The histograms.
    pub timings: ServerTimings,
}

/// Waits at most `wait` for the first valid datagram (a hello or a command) and takes its sender
/// as the peer; false when none came (or `stop` was set).
pub fn wait_for_peer(
    link: &mut Endpoint,
    wait: Duration,
    stop: &AtomicBool,
) -> std::io::Result<bool> {
    let give_up = Instant::now() + wait;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= give_up {
            return Ok(false);
        }
        // In slices, so that a signal is seen within 0.1 s.
        let slice = (now + Duration::from_millis(100)).min(give_up);
        if let Some((datagram, from)) = link.receive_until(&TAKES, slice)? {
            if datagram == Datagram::Hello {
                link.traffic.hellos += 1;
            }
            link.adopt(from);
            return Ok(true);
        }
    }
    Ok(false)
}

/// The measurement the plant's end sends now.
fn reading<P: Plant>(end: &PlantEnd<P>, watchdog: bool) -> (f64, Reading) {
    let m = end.sensed();
    (
        m.t_s,
        Reading {
            r_m_per_s: m.r_m_per_s,
            v_meas_m_per_s: m.v_m_per_s,
            a_meas_m_per_s2: m.a_m_per_s2,
            p_l_pa: end.stepper().outputs().p_l_pa,
            watchdog,
        },
    )
}

/// The loop's state between periods.
struct Server<'a, P: Plant, O> {
    end: &'a mut PlantEnd<P>,
    link: &'a mut Endpoint,
    observer: &'a mut O,
    watchdog: Watchdog,
    /// The sequence number of the last command applied.
    applied: Option<u64>,
    /// The last command applied (mA).
    last_ma: f64,
    timings: ServerTimings,
}

impl<P: Plant, O: PlantRecord> Server<'_, P, O> {
    /// Sends measurement k.
    fn send(&mut self, k: u64) {
        let (t_s, r) = reading(self.end, self.watchdog.tripped());
        self.link.send_measurement(k, t_s, &r);
    }

    /// Period k with the command `got` (None: missing): the watchdog, then the plant's period
    /// (or, at k = K, the last sample).
    fn run_period(&mut self, k: u64, last: bool, got: Option<f64>) -> amfc_core::Result<()> {
        let tripped = self.watchdog.period(k, got.is_some());
        let u = match got {
            Some(u) => {
                self.link.traffic.applied += 1;
                self.last_ma = u;
                u
            }
            None => {
                self.link.traffic.missing += 1;
                if tripped {
                    0.0
                } else {
                    self.last_ma
                }
            }
        };
        self.observer.watchdog(tripped);
        let start = Instant::now();
        if last {
            let n = usize::try_from(self.end.stepper().steps()).unwrap_or(usize::MAX);
            let sample = self.end.sample(u)?;
            self.observer.on_sample(n, &sample)?;
        } else {
            self.end.period(u, self.observer)?;
        }
        self.timings.step.record_ns(elapsed_ns(start));
        Ok(())
    }

    /// Lockstep: waits for command k until `deadline` (or `stop`), answering duplicates and
    /// hellos.
    fn wait_command(
        &mut self,
        k: u64,
        deadline: Instant,
        stop: &AtomicBool,
    ) -> std::io::Result<Option<f64>> {
        loop {
            // In slices, so that a signal is seen within 0.1 s.
            let now = Instant::now();
            let slice = (now + Duration::from_millis(100)).min(deadline);
            let Some((datagram, _)) = self.link.receive_until(&TAKES, slice)? else {
                if now >= deadline || stop.load(Ordering::Relaxed) {
                    return Ok(None);
                }
                continue;
            };
            match datagram {
                Datagram::Hello => {
                    self.link.traffic.hellos += 1;
                    self.link.resend();
                }
                Datagram::Command { seq, i_ma } => {
                    let j = seq.unwrap_or(k);
                    if j == k {
                        self.applied = Some(k);
                        return Ok(Some(i_ma));
                    } else if Some(j) == self.applied {
                        self.link.traffic.duplicate += 1;
                        self.link.resend();
                    } else if j < k {
                        self.link.traffic.late += 1;
                        // While the watchdog holds the valve, any newer command is the
                        // controller back: it applies to this period (resynchronised).
                        if self.watchdog.tripped() && self.applied.is_none_or(|a| j > a) {
                            self.applied = Some(k);
                            return Ok(Some(i_ma));
                        }
                    } else {
                        self.link.traffic.out_of_order += 1;
                    }
                }
                Datagram::Measurement { .. } => self.link.traffic.out_of_order += 1,
            }
        }
    }

    /// Clock mode: the newest valid command waiting at period k.
    fn newest_command(&mut self, k: u64) -> std::io::Result<Option<f64>> {
        let mut newest: Option<(u64, f64)> = None;
        while let Some((datagram, _)) = self.link.receive_now(&TAKES)? {
            match datagram {
                Datagram::Hello => {
                    self.link.traffic.hellos += 1;
                    self.link.resend();
                }
                Datagram::Command { seq, i_ma } => {
                    let j = seq.unwrap_or(k);
                    let seen = newest.map(|(n, _)| n).or(self.applied);
                    if j > k {
                        self.link.traffic.out_of_order += 1;
                    } else if seen == Some(j) {
                        self.link.traffic.duplicate += 1;
                    } else if seen.is_some_and(|s| j < s) {
                        self.link.traffic.out_of_order += 1;
                    } else {
                        if j < k {
                            self.link.traffic.late += 1;
                        }
                        newest = Some((j, i_ma));
                    }
                }
                Datagram::Measurement { .. } => self.link.traffic.out_of_order += 1,
            }
        }
        if let Some((j, _)) = newest {
            self.applied = Some(j);
        }
        Ok(newest.map(|(_, u)| u))
    }
}

fn elapsed_ns(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

fn io_error(e: std::io::Error) -> amfc_core::Error {
    amfc_core::Error::Observer(format!("the plant's UDP socket: {e}"))
}

/// Serves `plan` to the peer of `link` (known: [`wait_for_peer`] or `--peer`): every sample to
/// `observer` (k = 0..=K substeps, as offline, with the watchdog's state), until the last
/// period or `stop`.
pub fn serve<P: Plant, O: PlantRecord>(
    end: &mut PlantEnd<P>,
    plan: ServerPlan,
    link: &mut Endpoint,
    observer: &mut O,
    stop: &AtomicBool,
) -> amfc_core::Result<ServerOutcome> {
    observer.on_start(&plan.meta)?;
    let timings = ServerTimings::new().map_err(|e| amfc_core::Error::Observer(e.to_string()))?;
    let mut s = Server {
        end,
        link,
        observer,
        watchdog: Watchdog::new(plan.watchdog_periods),
        applied: None,
        last_ma: 0.0,
        timings,
    };
    let period = Duration::from_secs_f64(plan.period_s);
    let clock = match plan.mode {
        Mode::Clock => Some(
            PacedClock::start(plan.period_s, plan.spin_margin_ns)
                .map_err(|e| amfc_core::Error::Observer(format!("reading CLOCK_MONOTONIC: {e}")))?,
        ),
        Mode::Lockstep => None,
    };
    let mut ended = Ended::Finished;
    let mut periods = 0u64;
    let mut missed = 0u64;
    s.send(0);
    let mut sent_at = Instant::now();
    for k in 0..=plan.periods {
        if stop.load(Ordering::Relaxed) {
            ended = Ended::Interrupted;
            break;
        }
        let last = k == plan.periods;
        let (got, from) = match &clock {
            None => {
                let wait = if s.watchdog.tripped() {
                    period
                } else {
                    plan.timeout
                };
                let got = s
                    .wait_command(k, Instant::now() + wait, stop)
                    .map_err(io_error)?;
                if got.is_none() && stop.load(Ordering::Relaxed) {
                    ended = Ended::Interrupted;
                    break;
                }
                if got.is_some() {
                    s.timings.response.record_ns(elapsed_ns(sent_at));
                }
                (got, Instant::now())
            }
            Some(clock) => {
                let deadline = clock.deadline_ns(k);
                let woke = clock.wait_until(deadline);
                let from = Instant::now();
                s.timings.lateness.record_ns(woke - deadline);
                (s.newest_command(k).map_err(io_error)?, from)
            }
        };
        s.run_period(k, last, got)?;
        if !last {
            s.send(k + 1);
            sent_at = Instant::now();
            periods += 1;
        }
        s.timings.work.record_ns(elapsed_ns(from));
        if let Some(clock) = &clock {
            if !last && clock.now_ns() > clock.deadline_ns(k + 1) {
                missed += 1;
            }
        }
    }
    if ended == Ended::Finished {
        s.observer.on_finish()?;
    }
    Ok(ServerOutcome {
        ended,
        periods,
        missed_deadlines: missed,
        traffic: s.link.traffic,
        watchdog: s.watchdog.report(),
        timings: s.timings,
    })
}
