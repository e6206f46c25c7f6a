//! The body of the fuzz target (`fuzz/`), here so the normal test suite runs the same code over
//! the kept regression inputs (`fuzz/regressions/`).

use std::path::Path;

use crate::observe::NoObserver;
use crate::scenario::{describe_error, Override, Scenario};
use crate::table::{TableKeys, TimeTable};

/// Where a fuzzed scenario's relative table files would be: nowhere, so a `file` key is a clean
/// error (an absolute path still reads a real file, through the capped reader).
const FUZZ_BASE_DIR: &str = "/nonexistent-amfc-fuzz-dir";

/// Most RK4 steps a fuzz input may ask for (longer runs are valid but only slow).
const MAX_FUZZ_STEPS: f64 = 20_000.0;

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
            for &kind in s.controllers() {
                if let Err(e) = s.simulate(kind, &mut NoObserver) {
                    assert!(!describe_error("fuzz.toml", &e).is_empty());
                }
            }
        }
    }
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
