//! Criterion benchmarks of the lane engine (issue 15): time per run-step of fig4a-sized AMFC and
//! PID runs (4000 RK4 steps, metrics scored online) on the scalar engine and on the lanes, for
//! each instruction set (4 lanes on SSE2, 8 on AVX2), in one group per controller.
//!
//! `cargo bench -p amfc-core --bench lanes`; the figures are in docs/performance.md ("Lanes").
//! Criterion's "time" per element is the time per run-step.

use std::hint::black_box;
use std::path::PathBuf;

use amfc_core::lanes::{run_all_on, Isa, LaneEngine, LaneRun};
use amfc_core::observe::NoObserver;
use amfc_core::scenario::{ControllerKind, Override, Scenario};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

/// Runs per measured call: a multiple of both widths.
const RUNS: usize = 16;

/// fig4a with the load coefficient spread over 0..1.2e7 (as in benches/sweep_10k.toml), so
/// the lanes hold different runs.
fn scenarios() -> Vec<Scenario> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    let text = std::fs::read_to_string(path).expect("scenarios/fig4a.toml");
    let base = Scenario::parse(&text, "fig4a", &[]).expect("fig4a is valid");
    (0..RUNS)
        .map(|i| {
            let c = 1.2e7 * i as f64 / (RUNS - 1) as f64;
            base.with_overrides(&[Override::parse(&format!("load.coefficient={c:e}")).unwrap()])
                .expect("a valid case")
        })
        .collect()
}

fn lanes(c: &mut Criterion) {
    let scenarios = scenarios();
    for kind in [ControllerKind::Amfc, ControllerKind::Pid] {
        let steps = scenarios[0].timing().n_steps() as u64;
        let runs: Vec<LaneRun> = scenarios
            .iter()
            .map(|s| LaneRun::of(s, kind).expect("covered").expect("a law"))
            .collect();
        let mut g = c.benchmark_group(format!("run_step_fig4a_{kind}"));
        g.throughput(Throughput::Elements(steps * RUNS as u64));
        g.bench_function("scalar", |b| {
            b.iter(|| {
                for s in &scenarios {
                    black_box(s.simulate(kind, &mut NoObserver).unwrap());
                }
            })
        });
        for isa in [Isa::Baseline, Isa::Avx2] {
            let engine = LaneEngine::new(isa);
            if engine.isa() != isa {
                continue; // no AVX2 on this CPU
            }
            let name = format!("lanes_{}_x{}", isa.name(), engine.lanes());
            g.bench_function(name, |b| b.iter(|| run_all_on(engine, black_box(&runs))));
        }
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = lanes
}
criterion_main!(benches);
