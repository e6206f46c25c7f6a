//! Integration tests of amfc-core on the paper's scenarios (RECONSTRUCTION §6, §9).

mod bound;
mod discrete;
mod fuzz_regressions;
mod paper;
mod properties;
mod sweeps;
mod tune;
