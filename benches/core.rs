//! Criterion benchmarks of amfc-core on the paper's 50 us step (fig4a parameters).
//!
//! `cargo bench -p amfc-core` (or `cargo bench`); the targets are in docs/performance.md.

use std::hint::black_box;
use std::path::PathBuf;

use amfc_core::control::{AmfcLaw, ContinuousController};
use amfc_core::design::AmfcDesign;
use amfc_core::lyap::lyap;
use amfc_core::observe::NoObserver;
use amfc_core::plant::Plant;
use amfc_core::plant::PlantState;
use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::{LoopState, Simulation};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nalgebra::DMatrix;

fn fig4a() -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/fig4a.toml");
    let text = std::fs::read_to_string(path).expect("scenarios/fig4a.toml");
    Scenario::parse(&text, "fig4a", &[]).expect("fig4a is valid")
}

fn plant(c: &mut Criterion) {
    let s = fig4a();
    let x = PlantState {
        v_m_per_s: 0.012,
        p_l_pa: 1.2e6,
    };
    c.bench_function("plant_rhs_servo2", |b| {
        b.iter(|| {
            s.servo()
                .derivatives(black_box(0.01), black_box(x), black_box(6.0))
        })
    });
}

fn step(c: &mut Criterion) {
    let s = fig4a();
    let plant = s.plant();
    // A state in the middle of fig4a's transient, so the square roots and the load are
    // non-trivial: v, P_l, and the model's x_m (AMFC) or ∫e (PID).
    let p_mid = [0.012, 1.2e6];
    bench_step(
        c,
        "amfc",
        &s,
        &plant,
        s.amfc(AmfcLaw::Linear).unwrap(),
        (p_mid, [0.0148, 0.35]),
    );
    bench_step(c, "pid", &s, &plant, s.pid().unwrap(), (p_mid, [1.1e-3]));
}

/// One closed-loop step as the run does it: measure, control, RK4 over dt. (The name keeps the
/// first round's, `state5`, so criterion compares it with the runs before the seam.)
fn bench_step<P: Plant, C: ContinuousController + Copy>(
    c: &mut Criterion,
    kind: &str,
    s: &Scenario,
    plant: &P,
    controller: C,
    mid: LoopState<P, C>,
) {
    let sim = Simulation::new(plant, *s.model(), s.reference(), controller, s.timing());
    c.bench_function(&format!("closed_loop_rk4_step_{kind}_state5"), |b| {
        b.iter_batched(
            || mid,
            |x| {
                let (m, _) = sim.measure(black_box(0.01), &x);
                let u = sim.controller.output(&x.1, &m);
                sim.step(0.01, &x, u)
            },
            BatchSize::SmallInput,
        )
    });
}

fn full_run(c: &mut Criterion) {
    let s = fig4a();
    for kind in [
        ControllerKind::Amfc,
        ControllerKind::Pid,
        ControllerKind::Model,
    ] {
        c.bench_function(&format!("fig4a_run_4000_steps_{kind}"), |b| {
            b.iter(|| s.simulate(black_box(kind), &mut NoObserver).unwrap())
        });
    }
}

fn design(c: &mut Criterion) {
    let s = fig4a();
    // AmfcDesign::compute itself (Scenario::design returns the copy cached at validation).
    c.bench_function("amfc_design_report_fig4a", |b| {
        b.iter(|| {
            AmfcDesign::compute(
                black_box(s.servo()),
                s.model(),
                s.amfc_settings(),
                s.reference(),
                s.timing().dt_s,
                s.timing().duration_s,
                s.timing().controller_period_s(),
            )
            .unwrap()
        })
    });
}

fn lyapunov(c: &mut Criterion) {
    for n in [2usize, 6] {
        // A stable, non-normal test matrix: -2 I plus a strictly upper part, and Q = I.
        let a = DMatrix::from_fn(n, n, |i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => -2.0 - i as f64,
            std::cmp::Ordering::Less => 0.5,
            std::cmp::Ordering::Greater => 0.0,
        });
        let q = DMatrix::identity(n, n);
        c.bench_function(&format!("lyap_{n}x{n}"), |b| {
            b.iter_batched(
                || (a.clone(), q.clone()),
                |(a, q)| lyap(&a, &q).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, plant, step, full_run, design, lyapunov);
criterion_main!(benches);
