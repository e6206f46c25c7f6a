//! Every bundled sweep file (a `scenarios/*.toml` with a top-level `base` key) parses, expands and
//! runs: its first cases give finite metrics with every controller.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use amfc_core::sweep::Sweep;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn every_bundled_sweep_parses_and_its_first_cases_run() {
    let dir = repo().join("scenarios");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let table: toml::Table = text.parse().unwrap();
        if !table.contains_key("base") {
            continue; // a scenario, tested in paper.rs
        }
        let sweep = Sweep::parse(
            &text,
            |base| {
                let p = dir.join(base);
                let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
                Ok((std::fs::read_to_string(&p).unwrap(), stem))
            },
            &[],
        )
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let cases = sweep.cases();
        assert_eq!(cases.len(), sweep.case_count(), "{}", path.display());
        assert!(
            cases.len() >= 100,
            "{}: {} cases",
            path.display(),
            cases.len()
        );
        let first = &cases[..3];
        let rows = sweep
            .run(first, 2, &AtomicBool::new(false), &|_, _| {})
            .unwrap();
        assert_eq!(rows.len(), 3 * sweep.controllers.len());
        for row in &rows {
            let m = row
                .outcome
                .as_ref()
                .unwrap_or_else(|e| panic!("{} case {}: {e}", path.display(), row.case));
            assert!(m.final_velocity_m_per_s.is_finite());
        }
        count += 1;
    }
    assert!(count >= 2, "found {count} sweep files");
}

/// Every sweep in `scenarios/` and `benches/`, whole, on the lanes (on every instruction set
/// the CPU has) and on the scalar engine: the rows are the same, bit for bit (their Debug text
/// gives every float in shortest round-trip form, so -0 and 0 differ). Minutes in a debug
/// build, seconds in release: `cargo test --profile ci -p amfc-core --test integration whole`
/// (CI runs it; a debug build skips it).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "the whole sweeps take minutes unoptimised; run with cargo test --release"
)]
fn the_whole_bundled_sweeps_give_the_scalar_engines_rows_on_the_lanes() {
    use amfc_core::lanes::{Isa, LaneEngine};
    use amfc_core::sweep::Engine;
    // The default (AMFC_SIMD's choice, else the best the CPU has), then each other
    // instruction set the CPU has.
    let default = Engine::Lanes.lanes().unwrap().unwrap();
    let others: Vec<LaneEngine> = [Isa::Baseline, Isa::Avx2]
        .map(LaneEngine::new)
        .into_iter()
        .filter(|e| *e != default)
        .collect();
    let mut count = 0;
    for dir in [repo().join("scenarios"), repo().join("benches")] {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            if !text.parse::<toml::Table>().unwrap().contains_key("base") {
                continue;
            }
            let lanes = Sweep::parse_in(&text, |base| amfc_core::sweep::read_base(&dir, base), &[])
                .unwrap();
            let mut scalar = lanes.clone();
            scalar.engine = Engine::Scalar;
            let cases = lanes.cases();
            let never = AtomicBool::new(false);
            let a = lanes.run(&cases, 0, &never, &|_, _| {}).unwrap();
            let b = scalar.run(&cases, 0, &never, &|_, _| {}).unwrap();
            assert_eq!(a.len(), cases.len() * lanes.controllers.len());
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(
                    format!("{x:?}"),
                    format!("{y:?}"),
                    "{} case {}",
                    path.display(),
                    x.case
                );
            }
            for &engine in &others {
                let mut on = lanes.clone();
                on.engine = Engine::LanesOn(engine);
                let c = on.run(&cases, 0, &never, &|_, _| {}).unwrap();
                assert_eq!(c.len(), b.len());
                for (x, y) in c.iter().zip(&b) {
                    assert_eq!(
                        format!("{x:?}"),
                        format!("{y:?}"),
                        "{} case {} on {engine:?}",
                        path.display(),
                        x.case
                    );
                }
            }
            count += 1;
        }
    }
    assert!(count >= 4, "found {count} sweep files");
}

/// Issue 27, item 6: `--jobs 1024` on a sweep of one case starts one worker thread, not 1024
/// (counted in the process while the case runs).
#[cfg(target_os = "linux")]
#[test]
fn a_sweep_never_starts_more_threads_than_its_cases_need() {
    let base = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let sweep = Sweep::parse(
        "base = \"fig4a.toml\"\ncontrollers = [\"pid\"]\n[grid]\n\"simulation.duration_s\" = { values = [0.01] }\n",
        |_| Ok((base.clone(), "fig4a".into())),
        &[],
    )
    .unwrap();
    let most = std::sync::atomic::AtomicUsize::new(0);
    let threads = || std::fs::read_dir("/proc/self/task").map_or(0, |d| d.count());
    let rows = sweep
        .run(&sweep.cases(), 1024, &AtomicBool::new(false), &|_, _| {
            most.fetch_max(threads(), std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
    assert_eq!(rows.len(), 1);
    let most = most.into_inner();
    assert!(most > 0 && most < 200, "{most} threads while one case ran");
}

/// Issue 27, item 2, the run-time part, on the lane engine: a case whose reference model
/// overflows is a failed row naming the model, as on the scalar engine (before, its metrics
/// were NaN and no row failed).
#[test]
fn a_case_whose_model_overflows_fails_on_the_lanes_too() {
    let base = std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap();
    let sweep = Sweep::parse(
        "base = \"fig4a.toml\"\ncontrollers = [\"amfc\", \"pid\"]\n[grid]\n\"model.natural_frequency_rad_per_s\" = { values = [165.44, 1e5] }\n\"simulation.duration_s\" = { values = [0.02] }\n",
        |_| Ok((base.clone(), "fig4a".into())),
        &[],
    )
    .unwrap();
    let rows = sweep
        .run(&sweep.cases(), 1, &AtomicBool::new(false), &|_, _| {})
        .unwrap();
    assert_eq!(rows.len(), 4);
    for row in &rows[..2] {
        assert!(row.outcome.is_ok(), "{row:?}");
    }
    for row in &rows[2..] {
        let e = row.outcome.as_ref().unwrap_err();
        assert!(e.contains("model"), "{e}");
    }
}
