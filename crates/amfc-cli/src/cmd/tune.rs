//! `amfc tune`: not written yet (issue 6).

use std::io::Write;

use anyhow::anyhow;
use clap::Args;

use super::Failure;

/// Arguments of `amfc tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {}

/// Runs `amfc tune`.
pub fn tune(_args: &TuneArgs, _out: &mut impl Write) -> Result<(), Failure> {
    Err(Failure::Input(anyhow!("amfc tune is not available yet")))
}
