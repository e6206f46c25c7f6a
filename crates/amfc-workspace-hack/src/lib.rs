//! Nothing to use: this crate only asks for features of amfc's dependencies, so that every
//! build of the workspace resolves the same set (see its `Cargo.toml`).
#![no_std]
