//! Integration tests of amfc-core on the paper's scenarios (RECONSTRUCTION §6, §9).

mod paper;
mod properties;
mod tune;
