//! Running a sweep: its cases in blocks of [`super::BLOCK_CASES`] on a thread pool, each block's
//! runs grouped by shape and run in lane batches ([`crate::lanes`]; the runs the lanes do not
//! cover on the scalar engine), the rows given back in case order.
//!
//! Cases are generated as they are needed ([`Sweep::case`]) and run in windows of a few blocks
//! per thread: a window's rows go to the caller while the next window runs, so memory stays
//! flat in the number of cases ([`Sweep::stream`]). The rows do not depend on the number of
//! jobs, the window or the engine: every run's metrics are bitwise its scalar run's.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, RecvTimeoutError};
use std::time::Duration;

use rayon::prelude::*;

use super::{Case, Row, Sweep, BLOCK_CASES};
use crate::error::{Error, Result};
use crate::lanes::{run_all_on, LaneEngine, LaneRun};
use crate::metrics::Metrics;
use crate::observe::NoObserver;
use crate::scenario::ControllerKind;

/// Blocks per worker thread in one window of a streamed run: enough that the wait for a
/// window's last block (at most one block per thread) is a small part of the window (about 2 %
/// for fig4a runs), few enough that a window's rows take a few MB.
const BLOCKS_PER_THREAD: usize = 64;

/// How a sweep's runs are computed; the rows are the same either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Engine {
    /// The lane engine for every run whose shape it covers, the scalar engine for the rest, on
    /// the instruction set `AMFC_SIMD` names, else the best the CPU has
    /// ([`LaneEngine::from_env`]).
    #[default]
    Lanes,
    /// [`Engine::Lanes`] on the given lane engine, whatever `AMFC_SIMD` says (for tests and
    /// benchmarks of each instruction set).
    LanesOn(LaneEngine),
    /// Every run on its own on the scalar engine ([`crate::scenario::Scenario::simulate`]).
    Scalar,
}

impl Engine {
    /// Its name: `"lanes"` or `"scalar"`.
    pub fn name(&self) -> &'static str {
        match self {
            Engine::Lanes | Engine::LanesOn(_) => "lanes",
            Engine::Scalar => "scalar",
        }
    }

    /// The lane engine it runs on (None: every run on the scalar engine), or why `AMFC_SIMD`
    /// cannot be used.
    pub fn lanes(&self) -> Result<Option<LaneEngine>> {
        match self {
            Engine::Lanes => LaneEngine::from_env().map(Some),
            Engine::LanesOn(engine) => Ok(Some(*engine)),
            Engine::Scalar => Ok(None),
        }
    }
}

impl std::str::FromStr for Engine {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "lanes" => Ok(Engine::Lanes),
            "scalar" => Ok(Engine::Scalar),
            other => Err(Error::parse(format!(
                "unknown engine {}; expected \"lanes\" or \"scalar\"",
                crate::echo::quoted(other)
            ))),
        }
    }
}

/// The finished cases of a window, each with its rows, in case order.
type Window = Vec<(Case, Vec<Row>)>;

impl Sweep {
    /// Runs one case with every controller.
    pub fn run_case(&self, case: &Case) -> Vec<Row> {
        self.run_block(std::slice::from_ref(case))
    }

    /// Runs `cases` with every controller, on this thread: each case's scenario, then the runs
    /// the lanes cover in lane batches and the others one by one. Rows come in case order,
    /// then controller order; a case that fails is a row with its error (every row, when
    /// `AMFC_SIMD` cannot be used: [`Engine::lanes`]).
    pub fn run_block(&self, cases: &[Case]) -> Vec<Row> {
        match self.engine.lanes() {
            Ok(lanes) => self.run_block_on(cases, lanes),
            Err(e) => self.rows_of(cases, |_| Some(Err(e.to_string()))),
        }
    }

    /// [`Sweep::run_block`] on `lanes` (None: the scalar engine).
    fn run_block_on(&self, cases: &[Case], lanes: Option<LaneEngine>) -> Vec<Row> {
        let k = self.controllers.len();
        let mut outcomes: Vec<Option<std::result::Result<Metrics, String>>> =
            (0..cases.len() * k).map(|_| None).collect();
        let mut runs = Vec::new();
        let mut slots = Vec::new();
        for (c, case) in cases.iter().enumerate() {
            let scenario = self.base.with_overrides(&case.overrides);
            for (j, &kind) in self.controllers.iter().enumerate() {
                let slot = c * k + j;
                let s = match &scenario {
                    Err(e) => {
                        outcomes[slot] = Some(Err(e.to_string()));
                        continue;
                    }
                    Ok(s) => s,
                };
                let lane = match lanes {
                    Some(_) => LaneRun::of(s, kind),
                    None => None,
                };
                outcomes[slot] = match lane {
                    Some(Ok(run)) => {
                        runs.push(run);
                        slots.push(slot);
                        None
                    }
                    Some(Err(e)) => Some(Err(e.to_string())),
                    None => Some(
                        s.simulate(kind, &mut NoObserver)
                            .map(|r| r.metrics)
                            .map_err(|e| e.to_string()),
                    ),
                };
            }
        }
        if let Some(engine) = lanes {
            for (slot, result) in slots.into_iter().zip(run_all_on(engine, &runs)) {
                outcomes[slot] = Some(result.map_err(|e| e.to_string()));
            }
        }
        let mut outcomes = outcomes.into_iter();
        self.rows_of(cases, |_| outcomes.next().flatten())
    }

    /// The rows of `cases` (case order, then controller order) with the outcome
    /// `outcome(slot)` each.
    fn rows_of(
        &self,
        cases: &[Case],
        mut outcome: impl FnMut(usize) -> Option<std::result::Result<Metrics, String>>,
    ) -> Vec<Row> {
        let k = self.controllers.len();
        (0..cases.len() * k)
            .map(|slot| Row {
                case: cases[slot / k.max(1)].index,
                controller: self
                    .controllers
                    .get(slot % k.max(1))
                    .copied()
                    .unwrap_or(ControllerKind::Model),
                outcome: outcome(slot).unwrap_or_else(|| Err("the case was not run".into())),
            })
            .collect()
    }

    /// Runs `cases` on `jobs` threads (0: one per core). `progress(done, total)` is called from
    /// the worker threads as blocks of cases finish; once `cancel` is set, no further block
    /// starts (the running ones finish). Rows come back in case order, whatever the number of
    /// jobs.
    pub fn run(
        &self,
        cases: &[Case],
        jobs: usize,
        cancel: &AtomicBool,
        progress: &(dyn Fn(usize, usize) + Sync),
    ) -> Result<Vec<Row>> {
        let mut rows = Vec::new();
        self.run_windows(
            cases.len(),
            &|i| cases[i].clone(),
            jobs,
            cancel,
            progress,
            &mut |window| {
                rows.extend(window.into_iter().flat_map(|(_, r)| r));
                ControlFlow::Continue(())
            },
        )?;
        Ok(rows)
    }

    /// [`Sweep::run`] on a worker thread while the calling thread watches: `watch(done)` is
    /// called every `every` (and as rows arrive) with the number of cases finished, and when it
    /// returns true no further block starts (the running ones finish, and their rows come back).
    /// The command line draws its progress bar and polls Ctrl-C this way; Python checks its
    /// signals.
    pub fn run_watched(
        &self,
        cases: &[Case],
        jobs: usize,
        every: Duration,
        watch: impl FnMut(usize) -> bool,
    ) -> Result<Vec<Row>> {
        let mut rows = Vec::new();
        self.watched(
            cases.len(),
            &|i| cases[i].clone(),
            jobs,
            every,
            watch,
            |_, r| {
                rows.extend_from_slice(r);
                ControlFlow::Continue(())
            },
        )?;
        Ok(rows)
    }

    /// Runs every case of the sweep, generated as needed, streaming: `sink(case, rows)` is
    /// called on the calling thread with each finished case and its rows, in case order, while
    /// the next cases run on `jobs` threads; memory stays flat in the number of cases.
    /// `watch(done)` is called as for [`Sweep::run_watched`]. A sink that breaks stops the run
    /// (no further case is given to it). Returns how many cases the sink was given (all of them
    /// unless stopped).
    pub fn stream(
        &self,
        jobs: usize,
        every: Duration,
        watch: impl FnMut(usize) -> bool,
        sink: impl FnMut(&Case, &[Row]) -> ControlFlow<()>,
    ) -> Result<usize> {
        self.watched(
            self.case_count(),
            &|i| self.case(i),
            jobs,
            every,
            watch,
            sink,
        )
    }

    /// The cases `0..n` of `case_at` run on a worker thread in windows, each window's rows
    /// handed to `sink` here, with `watch` between.
    fn watched(
        &self,
        n: usize,
        case_at: &(dyn Fn(usize) -> Case + Sync),
        jobs: usize,
        every: Duration,
        mut watch: impl FnMut(usize) -> bool,
        mut sink: impl FnMut(&Case, &[Row]) -> ControlFlow<()>,
    ) -> Result<usize> {
        let cancel = AtomicBool::new(false);
        let done = AtomicUsize::new(0);
        // One window waiting besides the one the caller is given and the one running: memory
        // stays at a few windows.
        let (tx, rx) = sync_channel::<Window>(1);
        std::thread::scope(|s| {
            let (cancel, done) = (&cancel, &done);
            let worker = s.spawn(move || {
                self.run_windows(
                    n,
                    case_at,
                    jobs,
                    cancel,
                    &|d, _| {
                        done.fetch_max(d, Ordering::Relaxed);
                    },
                    &mut |window| match tx.send(window) {
                        Ok(()) => ControlFlow::Continue(()),
                        Err(_) => ControlFlow::Break(()),
                    },
                )
            });
            let mut given = 0;
            let mut stopped = false;
            loop {
                match rx.recv_timeout(every) {
                    Ok(window) => {
                        for (case, rows) in &window {
                            if stopped {
                                break;
                            }
                            if sink(case, rows).is_break() {
                                stopped = true;
                                cancel.store(true, Ordering::Relaxed);
                            } else {
                                given += 1;
                            }
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
                if !cancel.load(Ordering::Relaxed) && watch(done.load(Ordering::Relaxed)) {
                    cancel.store(true, Ordering::Relaxed);
                }
            }
            worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
                .map(|()| given)
        })
    }

    /// The cases `0..n` of `case_at` in windows of a few blocks per thread, each window run on
    /// a pool of `jobs` threads and handed to `on_window` before the next starts.
    fn run_windows(
        &self,
        n: usize,
        case_at: &(dyn Fn(usize) -> Case + Sync),
        jobs: usize,
        cancel: &AtomicBool,
        progress: &(dyn Fn(usize, usize) + Sync),
        on_window: &mut dyn FnMut(Window) -> ControlFlow<()>,
    ) -> Result<()> {
        // `AMFC_SIMD` checked once, before any case runs: a bad value is the sweep's error.
        let lanes = self.engine.lanes()?;
        let threads = super::worker_threads(jobs, n);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Observer(format!("cannot start {threads} worker threads: {e}")))?;
        let window = pool.current_num_threads().max(1) * BLOCKS_PER_THREAD * BLOCK_CASES;
        let done = AtomicUsize::new(0);
        let k = self.controllers.len();
        let mut start = 0;
        while start < n && !cancel.load(Ordering::Relaxed) {
            let end = start.saturating_add(window).min(n);
            let blocks: Vec<usize> = (start..end).step_by(BLOCK_CASES).collect();
            let parts: Vec<Window> = pool.install(|| {
                blocks
                    .par_iter()
                    .map(|&first| {
                        if cancel.load(Ordering::Relaxed) {
                            return Vec::new();
                        }
                        let cases: Vec<Case> = (first..(first + BLOCK_CASES).min(end))
                            .map(case_at)
                            .collect();
                        let mut rows = self.run_block_on(&cases, lanes).into_iter();
                        let finished = cases.len();
                        progress(done.fetch_add(finished, Ordering::Relaxed) + finished, n);
                        cases
                            .into_iter()
                            .map(|case| (case, rows.by_ref().take(k).collect()))
                            .collect()
                    })
                    .collect()
            });
            if on_window(parts.into_iter().flatten().collect()).is_break() {
                break;
            }
            start = end;
        }
        Ok(())
    }
}
