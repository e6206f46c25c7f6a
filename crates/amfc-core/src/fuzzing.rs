//! The body of the fuzz target (`fuzz/`), here so the normal test suite runs the same code over
//! the kept regression inputs (`fuzz/regressions/`). Every input is tried as a table CSV, as a
//! scenario and as a sweep file.

use std::path::Path;

use crate::observe::{Observer, Sample};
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
                // Halfway along a segment is halfway between its values (the line through its
                // points, even where the differences of times or values overflow).
                let (times, values) = (t.times_s(), t.values());
                for i in 1..times.len().min(64) {
                    let (t0, t1, x0, x1) = (times[i - 1], times[i], values[i - 1], values[i]);
                    let mid = 0.5 * t0 + 0.5 * t1;
                    // A jump, or a segment too short against its times for its middle to be
                    // one (the rounding of `mid` would move the fraction off 1/2).
                    let span = t1 - t0;
                    if !(t0 < mid && mid < t1) || span < 1e-6 * t0.abs().max(t1.abs()).max(1e-290) {
                        continue;
                    }
                    let want = 0.5 * x0 + 0.5 * x1;
                    let scale = x0.abs().max(x1.abs());
                    assert!(
                        (t.at(mid) - want).abs() <= 1e-9 * scale + 1e-300,
                        "segment {i}: x({mid}) = {} on the line from ({t0}, {x0}) to ({t1}, {x1})",
                        t.at(mid)
                    );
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
                if let Err(e) = s.simulate(kind, &mut FiniteModel) {
                    assert!(!describe_error("fuzz.toml", &e).is_empty());
                }
            }
        }
    }
}

/// An observer that holds every recorded command and model state finite: a model that
/// overflows ends the run as a divergence does, it is never recorded (issue 27, item 2).
struct FiniteModel;

impl Observer for FiniteModel {
    fn on_sample(&mut self, k: usize, s: &Sample) -> crate::Result<()> {
        assert!(
            s.r_m_per_s.is_finite()
                && s.v_model_m_per_s.is_finite()
                && s.a_model_m_per_s2.is_finite(),
            "sample {k} at t = {} s: r = {}, v_m = {}, dv_m/dt = {}",
            s.t_s,
            s.r_m_per_s,
            s.v_model_m_per_s,
            s.a_model_m_per_s2
        );
        Ok(())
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
