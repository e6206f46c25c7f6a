//! Integration tests of amfc-core on the paper's scenarios (docs/model.md §6, §9).

mod bound;
mod discrete;
mod fuzz_regressions;
mod late_step;
mod loop_check;
mod observers;
mod paper;
mod properties;
mod real_loop;
mod split;
mod sweeps;
mod tables;
mod tune;
