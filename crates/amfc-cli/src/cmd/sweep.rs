//! `amfc sweep`: not written yet (issue 7).

use std::io::Write;

use anyhow::anyhow;
use clap::Args;

use super::Failure;

/// Arguments of `amfc sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {}

/// Runs `amfc sweep`.
pub fn sweep(_args: &SweepArgs, _out: &mut impl Write, _err: &mut impl Write) -> Result<(), Failure> {
    Err(Failure::Input(anyhow!("amfc sweep is not available yet")))
}
