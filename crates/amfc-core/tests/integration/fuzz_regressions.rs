//! Every input kept in `fuzz/regressions/` (crashes the fuzzer found, and hand-made nasty ones)
//! goes through the fuzz target's body: no panic, every failure a clear error.

use amfc_core::fuzzing::check_scenario_bytes;

#[test]
fn kept_fuzz_inputs_neither_panic_nor_hang() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let data = std::fs::read(&path).unwrap();
        let outcome = std::panic::catch_unwind(|| check_scenario_bytes(&data));
        assert!(outcome.is_ok(), "{} panicked", path.display());
        count += 1;
    }
    assert!(
        count >= 10,
        "only {count} regression inputs in {}",
        dir.display()
    );
}
