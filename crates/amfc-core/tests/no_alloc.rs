//! The step loops allocate nothing: a counting global allocator around whole fig4a runs of the
//! continuous loop (the scalar engine and the lanes) and of the sampled loop (ideal and real,
//! with the sensors' noise and delay). (Its own test binary, because a global allocator applies
//! to the whole binary.)
// A counting allocator must implement the unsafe GlobalAlloc trait; it only forwards to System.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;

use amfc_core::control::{AmfcLaw, ContinuousController};
use amfc_core::lanes::{run_all, LaneRun};
use amfc_core::metrics::MetricsObserver;
use amfc_core::observe::{Every, MemoryRecorder};
use amfc_core::plant::ServoPlant;
use amfc_core::sampled::SampledRun;
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use amfc_core::sim::Simulation;

struct Counting;

thread_local! {
    /// Counting is on only on the thread that runs the simulation: the test harness's own
    /// threads allocate at times of their choosing.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    /// This thread's count: the tests run side by side, each counting only its own (one global
    /// counter would count the other test's allocations too).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn note_allocation() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
    }
}

/// Allocations made by `f` on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

// SAFETY: every method forwards to the system allocator with the caller's arguments, so it
// upholds GlobalAlloc's contract exactly as System does; the counting touches no memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: the caller's contract for `alloc`, passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from System, with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: as for `dealloc`; `new_size` is the caller's, checked by its contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_whole_run_allocates_only_the_recorder_buffer() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let scenario = Scenario::parse(&text, "fig4a", &[]).unwrap();
    // The counter itself works: one Vec is one allocation.
    assert_eq!(allocations_in(|| drop(std::hint::black_box(vec![1u8]))), 1);
    let plant = scenario.plant();
    let continuous = (
        scenario.amfc(AmfcLaw::Linear).unwrap(),
        scenario.pid().unwrap(),
    );
    assert_no_allocation("amfc", &scenario, &plant, continuous.0);
    assert_no_allocation("pid", &scenario, &plant, continuous.1);
    // The discrete controllers in the sampled loop, through ideal sensors and through noisy,
    // delayed ones (the delay line is allocated when the run is made): no allocation either.
    let real = with(
        &scenario,
        &[
            "sensor.velocity_noise_std_m_per_s=7.5e-5",
            "sensor.delay_s=1e-4",
        ],
    );
    for s in [&scenario, &real] {
        for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
            let controller = s.controller(kind).unwrap().unwrap();
            let mut run =
                SampledRun::new(s.stepper(s.plant()), s.sampled_loop(controller).unwrap());
            let mut metrics = MetricsObserver::new();
            let during = allocations_in(|| {
                run.run(&s.timing(), &mut metrics).unwrap();
            });
            assert_eq!(during, 0, "sampled {kind}: {during} allocations");
            assert!(metrics.metrics().is_some());
        }
    }
}

/// `scenario` with `sets` applied.
fn with(scenario: &Scenario, sets: &[&str]) -> Scenario {
    let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
    scenario.with_overrides(&o).unwrap()
}

#[test]
fn the_lanes_allocate_per_batch_never_per_step() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let base = Scenario::parse(&text, "fig4a", &[]).unwrap();
    // 16 runs (two batches of 8, four of 4), each of 4000 and of 8000 steps: the lanes
    // allocate their results and groups, the same number whatever the number of steps.
    let count = |duration: &str| {
        let runs: Vec<LaneRun> = (0..16)
            .map(|i| {
                let c = format!("load.coefficient={}", 1e6 * i as f64);
                let s = with(&base, &[&c, duration]);
                LaneRun::of(&s, ControllerKind::Amfc).unwrap().unwrap()
            })
            .collect();
        allocations_in(|| {
            let out = run_all(&runs);
            assert!(out.iter().all(Result::is_ok));
        })
    };
    let (short, long) = (
        count("simulation.duration_s=0.2"),
        count("simulation.duration_s=0.4"),
    );
    assert_eq!(
        short, long,
        "allocations grow with the steps: {short} vs {long}"
    );
    // Per batch, not per run: fewer allocations than runs.
    assert!(short < 16, "{short} allocations for 16 runs");
}

fn assert_no_allocation<C: ContinuousController + Copy>(
    kind: &str,
    scenario: &Scenario,
    plant: &ServoPlant,
    controller: C,
) {
    let sim = Simulation::new(
        plant,
        *scenario.model(),
        scenario.reference(),
        controller,
        scenario.timing(),
    );
    // Metrics alone: nothing at all.
    let mut metrics = MetricsObserver::new();
    let during = allocations_in(|| {
        sim.run(&mut metrics).unwrap();
    });
    assert_eq!(
        during, 0,
        "{kind}: {during} allocations in a run scored online"
    );
    assert!(metrics.metrics().is_some());
    // A decimated recorder: exactly one allocation, its buffer reserved in on_start.
    let mut recorder = (
        MetricsObserver::new(),
        Every::new(10, MemoryRecorder::new()),
    );
    let during = allocations_in(|| {
        sim.run(&mut recorder).unwrap();
    });
    assert_eq!(during, 1, "{kind}: {during} allocations with a recorder");
    assert_eq!(recorder.1.inner().samples.len(), 401);
}
