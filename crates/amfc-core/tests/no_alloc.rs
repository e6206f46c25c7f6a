//! The step loop allocates nothing: a counting global allocator around a whole fig4a run.
//! (Its own test binary, because a global allocator applies to the whole binary.)
// A counting allocator must implement the unsafe GlobalAlloc trait; it only forwards to System.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use amfc_core::metrics::MetricsObserver;
use amfc_core::observe::{Every, MemoryRecorder};
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::Simulation;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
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
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let controller = scenario.controller(kind).unwrap().unwrap();
        let sim = Simulation {
            servo: &scenario.servo,
            model: &scenario.model,
            reference: &scenario.reference,
            controller,
            timing: scenario.timing,
        };
        // Metrics alone: nothing at all.
        let mut metrics = MetricsObserver::new();
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        sim.run(&mut metrics).unwrap();
        let during = ALLOCATIONS.load(Ordering::SeqCst) - before;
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
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        sim.run(&mut recorder).unwrap();
        let during = ALLOCATIONS.load(Ordering::SeqCst) - before;
        assert_eq!(during, 1, "{kind}: {during} allocations with a recorder");
        assert_eq!(recorder.1.inner().samples.len(), 401);
    }
}
