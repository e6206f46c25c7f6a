//! The controller's end of the loop split at UDP ([`drive`]): amfc-core's [`SampledLoop`] (the
//! controller's end of the sensors, the discrete controller, the valve's limit) run on the
//! measurements that come from the wire ([`SampledLoop::period_on_reading`]), its command sent
//! back with the measurement's sequence number.
//!
//! A measurement with sequence number k is the sensing end's reading at t_k = k T; the
//! controller reads it with t_k and its own scenario's command r(t_k), as the offline run does.
//! The run ends after the measurement of the last period (K, answered like the others; on the
//! wall clock, at the K-th deadline after measurement 0 even if measurement K was lost), when
//! the watchdog trips, or at a signal.
//!
//! - **Lockstep** (`--lockstep`): it sends a hello, then waits for measurement k, sending its
//!   last datagram (the hello, or command k - 1) again every retry interval; a measurement
//!   older than k is a duplicate or out of order and is ignored, a newer one is taken (the
//!   numbers skipped are lost). Nothing within the timeout trips the watchdog.
//! - **Clock** (otherwise): after measurement 0, its periods run on the wall clock, half a
//!   period after the plant's (which sends measurement k at its deadline), and each takes the
//!   newest measurement that came; a period without one is missing, and N in a row trip the
//!   watchdog.
//!
//! When the watchdog trips, the end sends 0 mA and stops (the command fails with exit 1). With
//! [`super::wire::Framing::Raw`] measurements carry no sequence number: each is the next one,
//! and lockstep does not retransmit (the plant could not tell a retransmission from the next
//! command).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use amfc_core::control::Measurement;
use amfc_core::observe::{RunMeta, Sample};
use amfc_core::reference::Reference;
use amfc_core::sampled::SampledLoop;
use amfc_core::sim::SampledController;

use super::link::{Endpoint, Traffic};
use super::watchdog::{Watchdog, WatchdogReport};
use super::wire::{Datagram, Framing, Kind, Reading};
use super::PlantRecord;
use crate::realtime::clock::PacedClock;
use crate::realtime::stats::{Histogram, Timings};

/// The kinds the controller's end takes.
const TAKES: [Kind; 1] = [Kind::Measurement];

/// How the controller's end runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClientPlan {
    /// One period per measurement (true), or on the wall clock.
    pub lockstep: bool,
    /// Periods K (the run ends with measurement K).
    pub periods: u64,
    /// RK4 steps per period: sample k of the plant's grid is period k / substeps.
    pub substeps: usize,
    /// The RK4 step dt (s): t_k = (k substeps) dt, the plant's time.
    pub dt_s: f64,
    /// The controller period T (s).
    pub period_s: f64,
    /// The watchdog's N (clock mode).
    pub watchdog_periods: u64,
    /// Lockstep: how long to wait for a measurement before the watchdog trips.
    pub timeout: Duration,
    /// Lockstep: how long to wait before sending the last datagram again.
    pub retry: Duration,
    /// The clock's spin margin (ns).
    pub spin_margin_ns: u64,
    /// What the observer is told before the first row.
    pub meta: RunMeta,
}

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// The measurement of the last period was answered.
    Finished,
    /// A signal stopped it.
    Interrupted,
    /// No measurement came (N periods, or the timeout in lockstep): 0 mA sent, stopped.
    Watchdog,
}

/// What the run did.
#[derive(Debug, Clone)]
pub struct ClientOutcome {
    /// How it ended.
    pub ended: Ended,
    /// Periods run (measurements answered).
    pub periods: u64,
    /// Clock mode: periods whose work ended after the next deadline.
    pub missed_deadlines: u64,
    /// What crossed.
    pub traffic: Traffic,
    /// What the watchdog did.
    pub watchdog: WatchdogReport,
    /// Lateness (clock mode), compute and work, as `amfc realtime` measures them.
    pub timings: Timings,
    /// Lockstep: command sent (or hello) to the next measurement received (ns).
    pub round_trip: Histogram,
}

/// The row of the controller's end: what it knows (t, r, what the controller read, the
/// pressure received and its command); the plant's own columns are NaN.
fn row(read: &Measurement, reading: &Reading, u_ma: f64) -> Sample {
    Sample {
        t_s: read.t_s,
        r_m_per_s: read.r_m_per_s,
        v_model_m_per_s: f64::NAN,
        v_m_per_s: f64::NAN,
        a_m_per_s2: f64::NAN,
        p_l_pa: reading.p_l_pa,
        i_ma: u_ma,
        f_load_n: f64::NAN,
        a_model_m_per_s2: f64::NAN,
        v_meas_m_per_s: read.v_m_per_s,
        a_meas_m_per_s2: read.a_m_per_s2,
        i_spool_ma: f64::NAN,
    }
}

fn elapsed_ns(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

fn io_error(e: std::io::Error) -> amfc_core::Error {
    amfc_core::Error::Observer(format!("the controller's UDP socket: {e}"))
}

/// The loop's state between periods.
struct Client<'a, C, O> {
    control: &'a mut SampledLoop<C>,
    reference: &'a Reference,
    plan: ClientPlan,
    link: &'a mut Endpoint,
    observer: &'a mut O,
    /// The sequence number of the last measurement answered.
    answered: Option<u64>,
    timings: Timings,
    round_trip: Histogram,
}

impl<C: SampledController, O: PlantRecord> Client<'_, C, O> {
    /// Measurement `j` from the wire, answered: the controller's period on it, the command
    /// sent, the row recorded. True when it was the last period's.
    fn answer(&mut self, j: u64, reading: &Reading) -> amfc_core::Result<bool> {
        let step = j.saturating_mul(self.plan.substeps as u64);
        let t_s = step as f64 * self.plan.dt_s;
        let sensed = Measurement::new(
            t_s,
            self.reference.at(t_s),
            reading.v_meas_m_per_s,
            reading.a_meas_m_per_s2,
        );
        let start = Instant::now();
        let u = self.control.period_on_reading(&sensed)?;
        self.timings.compute.record_ns(elapsed_ns(start));
        self.link.send_command(j, t_s, u);
        self.link.traffic.applied += 1;
        self.answered = Some(j);
        self.observer.watchdog(reading.watchdog);
        let k = usize::try_from(step).unwrap_or(usize::MAX);
        self.observer
            .on_sample(k, &row(self.control.reading(), reading, u))?;
        Ok(j >= self.plan.periods)
    }

    /// The sequence number of a measurement (raw: the next one), or None for one that is not
    /// newer than the last answered (counted).
    fn newer(&mut self, seq: Option<u64>) -> Option<u64> {
        let expect = self.answered.map_or(0, |a| a + 1);
        let j = seq.unwrap_or(expect);
        if j < expect {
            if Some(j) == self.answered {
                self.link.traffic.duplicate += 1;
            } else {
                self.link.traffic.out_of_order += 1;
            }
            return None;
        }
        self.link.traffic.lost += j - expect;
        Some(j)
    }

    /// Waits for a newer measurement, sending the last datagram again every retry interval
    /// (not with raw framing), up to the timeout (or `stop`).
    fn wait_measurement(&mut self, stop: &AtomicBool) -> std::io::Result<Option<(u64, Reading)>> {
        let start = Instant::now();
        let give_up = start + self.plan.timeout;
        let retransmit = self.link.framing() == Framing::Header;
        let mut retry_at = start + self.plan.retry;
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            // In slices of at most 0.1 s, so that a signal is seen.
            let slice = (Instant::now() + Duration::from_millis(100)).min(give_up);
            let until = if retransmit {
                retry_at.min(slice)
            } else {
                slice
            };
            match self.link.receive_until(&TAKES, until)? {
                Some((Datagram::Measurement { seq, reading, .. }, _)) => {
                    if let Some(j) = self.newer(seq) {
                        return Ok(Some((j, reading)));
                    }
                }
                Some(_) => self.link.traffic.out_of_order += 1,
                None => {
                    let now = Instant::now();
                    if now >= give_up {
                        return Ok(None);
                    }
                    if now >= retry_at {
                        self.link.resend();
                        retry_at = now + self.plan.retry;
                    }
                }
            }
        }
    }

    /// Clock mode: the newest of the measurements waiting that is newer than the last
    /// answered (the others replaced are late).
    fn newest_measurement(&mut self) -> std::io::Result<Option<(u64, Reading)>> {
        let mut newest: Option<(u64, Reading)> = None;
        while let Some((datagram, _)) = self.link.receive_now(&TAKES)? {
            let Datagram::Measurement { seq, reading, .. } = datagram else {
                self.link.traffic.out_of_order += 1;
                continue;
            };
            let j = seq.unwrap_or_else(|| newest.map_or(0, |(n, _)| n + 1));
            match newest {
                Some((n, _)) if j <= n => self.link.traffic.out_of_order += 1,
                _ => {
                    if newest.is_some() {
                        self.link.traffic.late += 1;
                    }
                    newest = Some((j, reading));
                }
            }
        }
        Ok(match newest {
            Some((j, reading)) => {
                let j = if self.link.framing() == Framing::Raw {
                    None
                } else {
                    Some(j)
                };
                self.newer(j).map(|j| (j, reading))
            }
            None => None,
        })
    }

    /// Measurements waited for, with retransmissions: every one in lockstep, the first one in
    /// clock mode (None: the clock runs the rest).
    fn lockstep(
        &mut self,
        watchdog: &mut Watchdog,
        periods: &mut u64,
        stop: &AtomicBool,
    ) -> amfc_core::Result<Option<Ended>> {
        loop {
            if stop.load(Ordering::Relaxed) {
                return Ok(Some(Ended::Interrupted));
            }
            let sent = Instant::now();
            let Some((j, reading)) = self.wait_measurement(stop).map_err(io_error)? else {
                if stop.load(Ordering::Relaxed) {
                    return Ok(Some(Ended::Interrupted));
                }
                // The timeout trips it, whatever N.
                watchdog.trip(*periods);
                self.stop_with_zero();
                return Ok(Some(Ended::Watchdog));
            };
            self.round_trip.record_ns(elapsed_ns(sent));
            let received = Instant::now();
            watchdog.period(*periods, true);
            let finished = self.answer(j, &reading)?;
            self.timings.work.record_ns(elapsed_ns(received));
            *periods += 1;
            if finished {
                return Ok(Some(Ended::Finished));
            }
            if !self.plan.lockstep {
                return Ok(None);
            }
        }
    }

    /// Clock mode after the first measurement: one period per deadline, half a period after
    /// the plant's (whose deadlines send the measurements), each on the newest measurement;
    /// the run ends at the last deadline (K), or earlier with measurement K answered.
    fn clock(
        &mut self,
        watchdog: &mut Watchdog,
        periods: &mut u64,
        missed: &mut u64,
        stop: &AtomicBool,
    ) -> amfc_core::Result<Ended> {
        let t = self.plan.period_s;
        let clock = PacedClock::start_in(t, self.plan.spin_margin_ns, 1.5 * t)
            .map_err(|e| amfc_core::Error::Observer(format!("reading CLOCK_MONOTONIC: {e}")))?;
        // Deadline k is measurement k + 1's (measurement 0 was answered before the clock
        // started): K deadlines, as the plant has, whether or not the last measurement came.
        for k in 0..self.plan.periods {
            if stop.load(Ordering::Relaxed) {
                return Ok(Ended::Interrupted);
            }
            let deadline = clock.deadline_ns(k);
            let woke = clock.wait_until(deadline);
            self.timings.lateness.record_ns(woke - deadline);
            let got = self.newest_measurement().map_err(io_error)?;
            let tripped = watchdog.period(*periods, got.is_some());
            let Some((j, reading)) = got else {
                self.link.traffic.missing += 1;
                if tripped {
                    self.stop_with_zero();
                    return Ok(Ended::Watchdog);
                }
                continue;
            };
            let finished = self.answer(j, &reading)?;
            let end = clock.now_ns();
            self.timings.work.record_ns(end.saturating_sub(woke));
            if end > clock.deadline_ns(k + 1) {
                *missed += 1;
            }
            *periods += 1;
            if finished {
                return Ok(Ended::Finished);
            }
        }
        Ok(Ended::Finished)
    }

    /// The watchdog's end: 0 mA for the next measurement, sent.
    fn stop_with_zero(&mut self) {
        let j = self.answered.map_or(0, |a| a + 1);
        let t_s = j.saturating_mul(self.plan.substeps as u64) as f64 * self.plan.dt_s;
        self.link.send_command(j, t_s, 0.0);
    }
}

/// Runs the controller's end of `plan` against the plant at the peer of `link`: every row to
/// `observer` (one per period answered, at its step index), until the last period, the
/// watchdog or `stop`.
pub fn drive<C: SampledController, O: PlantRecord>(
    control: &mut SampledLoop<C>,
    reference: &Reference,
    plan: ClientPlan,
    link: &mut Endpoint,
    observer: &mut O,
    stop: &AtomicBool,
) -> amfc_core::Result<ClientOutcome> {
    observer.on_start(&plan.meta)?;
    let timings = Timings::new().map_err(|e| amfc_core::Error::Observer(e.to_string()))?;
    let round_trip = Histogram::new().map_err(|e| amfc_core::Error::Observer(e.to_string()))?;
    let mut c = Client {
        control,
        reference,
        plan,
        link,
        observer,
        answered: None,
        timings,
        round_trip,
    };
    let mut watchdog = Watchdog::new(plan.watchdog_periods);
    let mut periods = 0u64;
    let mut missed = 0u64;
    c.link.send_hello();
    let ended = match c.lockstep(&mut watchdog, &mut periods, stop)? {
        Some(ended) => ended,
        None => c.clock(&mut watchdog, &mut periods, &mut missed, stop)?,
    };
    if ended == Ended::Finished {
        c.observer.on_finish()?;
    }
    Ok(ClientOutcome {
        ended,
        periods,
        missed_deadlines: missed,
        traffic: c.link.traffic,
        watchdog: watchdog.report(),
        timings: c.timings,
        round_trip: c.round_trip,
    })
}
