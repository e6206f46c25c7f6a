//! `amfc reproduce`: not written yet (issue 6).

use std::io::Write;

use anyhow::anyhow;
use clap::Args;

use super::Failure;

/// Arguments of `amfc reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {}

/// Runs `amfc reproduce`.
pub fn reproduce(_args: &ReproduceArgs, _out: &mut impl Write, _err: &mut impl Write) -> Result<(), Failure> {
    Err(Failure::Input(anyhow!("amfc reproduce is not available yet")))
}
