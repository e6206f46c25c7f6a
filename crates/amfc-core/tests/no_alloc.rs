//! The step loop allocates nothing: a counting global allocator around a whole fig4a run.
//! (Its own test binary, because a global allocator applies to the whole binary.)
// A counting allocator must implement the unsafe GlobalAlloc trait; it only forwards to System.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use amfc_core::control::{AmfcLaw, ContinuousController};
use amfc_core::metrics::MetricsObserver;
use amfc_core::observe::{Every, MemoryRecorder};
use amfc_core::plant::ServoPlant;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::Simulation;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Counting is on only on the thread that runs the simulation: the test harness's own
    /// threads allocate at times of their choosing.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

/// Allocations made by `f` on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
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
    // The discrete controllers, sampled: no allocation either.
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let mut controller = scenario.controller(kind).unwrap().unwrap();
        let mut sim = Simulation::new(
            &plant,
            scenario.model(),
            scenario.reference(),
            &mut controller,
            scenario.timing(),
        );
        let mut metrics = MetricsObserver::new();
        let during = allocations_in(|| {
            sim.run_sampled(&mut metrics).unwrap();
        });
        assert_eq!(during, 0, "sampled {kind}: {during} allocations");
    }
}

fn assert_no_allocation<C: ContinuousController + Copy>(
    kind: &str,
    scenario: &Scenario,
    plant: &ServoPlant,
    controller: C,
) {
    let sim = Simulation::new(
        plant,
        scenario.model(),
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
