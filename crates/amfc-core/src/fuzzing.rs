//! The body of the fuzz target (`fuzz/`), here so the normal test suite runs the same code over
//! the kept regression inputs (`fuzz/regressions/`). Every input is tried as a table CSV, as a
//! scenario and as a sweep file.

use std::path::Path;

use crate::observe::NoObserver;
use crate::scenario::{describe_error, Override, Scenario};
use crate::sweep::Sweep;
use crate::table::{TableKeys, TimeTable};

/// Where a fuzzed scenario's relative table files would be: nowhere, so a `file` key is a clean
/// error (an absolute path still reads a real file, through the capped reader).
const FUZZ_BASE_DIR: &str = "/nonexistent-amfc-fuzz-dir";

/// Most RK4 steps a fuzz input may ask for (longer runs are valid but only slow).
const MAX_FUZZ_STEPS: f64 = 20_000.0;

/// Most cases of a fuzzed sweep that are expanded into scenarios, and of those, most that run.
const MAX_FUZZ_CASES: usize = 64;
const MAX_FUZZ_RUN_CASES: usize = 2;

/// The base scenario of every fuzzed sweep, whatever its `base` says (the fuzzer cannot make
/// files): the paper's fig4a, shortened so that a case runs in a few milliseconds.
const FUZZ_SWEEP_BASE: &str = include_str!("../../../scenarios/fig4a.toml");

/// Parses `data` as a table CSV (each of the three headers), then as a scenario (its first line
/// also as an override) with its inline tables, and runs every named controller when the run is
/// short. Panics only if amfc does (the fuzzer's finding).
pub fn check_scenario_bytes(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for values in ["r_m_per_s", "coefficient", "f_n"] {
        let keys = TableKeys {
            times: "t_s",
            values,
        };
        match TimeTable::from_csv(text, "fuzz.csv", keys) {
            Ok(t) => {
                // Every lookup is finite, at the points and between them.
                for &x in t.times_s().iter().take(64) {
                    assert!(t.at(x).is_finite() && t.at(x + 1e-3).is_finite());
                }
            }
            Err(e) => assert!(e.to_string().starts_with("fuzz.csv"), "{e}"),
        }
    }
    let overrides: Vec<Override> = text
        .lines()
        .next()
        .and_then(|l| l.strip_prefix("#set "))
        .and_then(|l| Override::parse(l).ok())
        // The time grid is checked for length on the raw text below; keep overrides off it.
        .filter(|o| !o.path.trim_start().starts_with("simulation"))
        .into_iter()
        .collect();
    let _rows = check_sweep_text(text);
    if too_long(text) {
        return;
    }
    match Scenario::parse_in(text, "fuzz", &overrides, Some(Path::new(FUZZ_BASE_DIR))) {
        Err(e) => {
            // The message must format (no panic in Display) and name something.
            let msg = describe_error("fuzz.toml", &e);
            assert!(msg.len() > "fuzz.toml: ".len(), "empty message for {e:?}");
        }
        Ok(s) => {
            let _ = s.to_toml();
            let _ = s.warnings();
            let _ = s.design().map(|d| d.warnings());
            let _ = s.design_report().map(|d| d.report_text("fuzz"));
            let _ = s.state_observer();
            for &kind in s.controllers() {
                if let Err(e) = s.simulate(kind, &mut NoObserver) {
                    assert!(!describe_error("fuzz.toml", &e).is_empty());
                }
            }
        }
    }
}

/// Parses `text` as a sweep file over [`FUZZ_SWEEP_BASE`], expands up to [`MAX_FUZZ_CASES`]
/// cases into scenarios and runs the first short ones. Every failure must be an error with a
/// message; a sweep that parses has a case count that fits its cases. Returns the rows run.
fn check_sweep_text(text: &str) -> usize {
    let read_base = |base: &str| {
        if base.contains("missing") {
            // A base that cannot be read is an error the parser must pass on, not a panic.
            return Err(crate::Error::parse(format!(
                "base: cannot read scenario {base}: no such file"
            )));
        }
        let short = FUZZ_SWEEP_BASE.replace("duration_s = 0.2", "duration_s = 0.01");
        Ok((short, "fuzz".to_string(), None))
    };
    let sweep = match Sweep::parse_in(text, read_base, &[]) {
        Ok(sweep) => sweep,
        Err(e) => {
            let msg = describe_error("fuzz.sweep.toml", &e);
            assert!(
                msg.len() > "fuzz.sweep.toml: ".len(),
                "empty message for {e:?}"
            );
            return 0;
        }
    };
    let count = sweep.case_count();
    if count == 0 || count > MAX_FUZZ_CASES {
        return 0;
    }
    let cases = sweep.cases();
    assert_eq!(cases.len(), count, "case_count disagrees with the cases");
    let (mut ran, mut rows) = (0, 0);
    for case in &cases {
        match sweep.base.with_overrides(&case.overrides) {
            Err(e) => assert!(!describe_error("fuzz.sweep.toml", &e).is_empty()),
            Ok(s) if ran < MAX_FUZZ_RUN_CASES && steps(&s) <= MAX_FUZZ_STEPS => {
                ran += 1;
                for row in sweep.run_case(case) {
                    rows += 1;
                    if let Err(message) = &row.outcome {
                        assert!(!message.is_empty(), "a failed row without a message");
                    }
                }
            }
            Ok(_) => {}
        }
    }
    rows
}

/// RK4 steps of a scenario's run.
fn steps(s: &Scenario) -> f64 {
    let t = s.timing();
    t.duration_s / t.dt_s
}

/// True when the text asks for more than [`MAX_FUZZ_STEPS`] steps (checked on the raw TOML).
fn too_long(text: &str) -> bool {
    let Ok(table) = text.parse::<toml::Table>() else {
        return false;
    };
    let sim = table.get("simulation").and_then(|s| s.as_table());
    let get = |k: &str, default: f64| {
        sim.and_then(|s| s.get(k))
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            .unwrap_or(default)
    };
    let (dt, duration) = (get("dt_s", 5e-5), get("duration_s", 0.2));
    !(duration / dt <= MAX_FUZZ_STEPS) && dt > 0.0 && duration > 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_sweep_is_expanded_and_its_first_cases_run() {
        let seed = include_str!("../../../fuzz/seeds/sweep_small.toml");
        // Two cases run, each with the sweep's two controllers.
        assert_eq!(check_sweep_text(seed), 4);
        assert_eq!(check_sweep_text("base = \"missing.toml\"\n"), 0);
        assert_eq!(check_sweep_text("not toml ["), 0);
    }
}
