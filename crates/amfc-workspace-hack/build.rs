//! The host dependencies' features are unified through this crate's build-dependencies
//! (see `Cargo.toml`); the build script itself has nothing to do.
fn main() {}
