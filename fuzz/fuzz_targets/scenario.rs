//! Fuzz target: any bytes as a scenario file (and its first line as a `--set` override), then a
//! short simulation of every controller it names. Nothing may panic; every failure must be an
//! `amfc_core::Error`.
#![no_main]

use amfc_core::fuzzing::check_scenario_bytes;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    check_scenario_bytes(data);
});
