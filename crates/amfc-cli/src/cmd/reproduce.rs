//! `amfc reproduce [--out-dir DIR]`: regenerates the reproduction of Yun & Cho (1988) in
//! `DIR` (default `docs/reproduction`): `REPRODUCTION.md`, `numbers.json` and the SVG figures.
//!
//! The numbers, the report and its figures all come from [`amfc_paper::report_files`] (the
//! paper's four scenarios are built into it, so the command works from any directory); this
//! driver only writes the files. Every file goes to a temporary file first and all are renamed
//! into place together only when all of them are ready ([`crate::write::persist_all`]): a
//! failure while computing or writing leaves the old report as it was, and a failed rename
//! leaves no partial set of files.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use amfc_paper::{report_files, ReportError, ReproduceSettings};
use anyhow::anyhow;
use clap::Args;

use super::Failure;
use crate::write::{persist_all, OutDir};

/// Arguments of `amfc reproduce`.
#[derive(Debug, Args)]
#[command(
    after_help = "Writes REPRODUCTION.md, numbers.json and the SVG figures into the output directory, \
replacing older copies. The paper's scenarios are built into the binary (scenarios/fig4a.toml, fig4b, \
fig4c, fig5 at build time)."
)]
pub struct ReproduceArgs {
    /// Directory for the report, its numbers and its figures (created if needed).
    #[arg(long, value_name = "DIR", default_value = "docs/reproduction")]
    pub out_dir: PathBuf,
}

/// Runs `amfc reproduce`.
pub fn reproduce(
    args: &ReproduceArgs,
    out: &mut impl Write,
    err: &mut impl Write,
) -> Result<(), Failure> {
    let start = Instant::now();
    let dir = OutDir::prepare(&args.out_dir).map_err(Failure::Input)?;
    writeln!(
        err,
        "computing the reproduction (figures, design, tuning, theta, printed P, RK4 accuracy, PID family, choices)"
    )
    .ok();
    let (r, files) = report_files(&ReproduceSettings::paper()).map_err(|e| match e {
        ReportError::Core(e) => Failure::core("amfc reproduce", &e),
        other => Failure::Run(other.into()),
    })?;
    let names: Vec<&str> = files.iter().map(|(name, _)| name.as_str()).collect();
    dir.check_targets(&names).map_err(Failure::Input)?;
    let mut staged = Vec::with_capacity(files.len());
    for (name, text) in &files {
        let (mut file, s) = dir.temp_file(name).map_err(Failure::Run)?;
        let target = s.target().to_path_buf();
        file.write_all(text.as_bytes())
            .and_then(|()| crate::write::sync(&file, &target))
            .map_err(|e| Failure::Run(anyhow!("writing {}: {e}", target.display())))?;
        staged.push((s, ()));
    }
    let written = persist_all(staged).map_err(Failure::Run)?;
    let n = &r.summary;
    writeln!(
        out,
        "claims: {} reproduced, {} partly, {} not reproduced (of {})",
        n.reproduced, n.partly, n.not_reproduced, n.claims
    )
    .map_err(Failure::stdout)?;
    writeln!(out, "wrote:").map_err(Failure::stdout)?;
    for (path, ()) in &written {
        writeln!(out, "  {}", path.display()).map_err(Failure::stdout)?;
    }
    writeln!(out, "in {:.1} s", start.elapsed().as_secs_f64()).map_err(Failure::stdout)?;
    Ok(())
}
