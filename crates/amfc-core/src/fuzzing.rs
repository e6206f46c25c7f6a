//! The body of the fuzz target (`fuzz/`), here so the normal test suite runs the same code over
//! the kept regression inputs (`fuzz/regressions/`).

use crate::observe::NoObserver;
use crate::scenario::{describe_error, Override, Scenario};

/// Most RK4 steps a fuzz input may ask for (longer runs are valid but only slow).
const MAX_FUZZ_STEPS: f64 = 20_000.0;

/// Parses `data` as a scenario (its first line also as an override), and runs every named
/// controller when the run is short. Panics only if amfc does (the fuzzer's finding).
pub fn check_scenario_bytes(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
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
    match Scenario::parse(text, "fuzz", &overrides) {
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
