//! Writers at the edge: [`csv::CsvWriter`], [`mcap::McapWriter`] and the plot of [`amfc_plot::run_figure`], all
//! [`Observer`]s that stream a run while it is simulated; the output-size bound of [`budget`].
//!
//! Every output goes to a temporary file in the output directory ([`OutDir::temp_file`]) and is
//! renamed into place ([`Staged::persist`]) only after the whole scenario succeeded, so a failed
//! run leaves no partial file: dropping a [`Staged`] (or a writer) removes its temporary file.

pub mod budget;
pub mod csv;
pub mod lateness;
pub mod mcap;

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

use amfc_core::observe::{Observer, RunMeta, Sample};
use anyhow::{anyhow, Context};
use tempfile::TempPath;

/// An output directory that was created (if needed) and proved writable.
#[derive(Debug)]
pub struct OutDir {
    path: PathBuf,
}

impl OutDir {
    /// Creates `path` (and its parents) and checks that a file can be created in it, by creating
    /// and removing a probe file. Run this before the simulation starts, so an unusable directory
    /// is bad input (exit 2), not a failed run.
    pub fn prepare(path: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(path)
            .with_context(|| format!("cannot create output directory {}", path.display()))?;
        if !path.is_dir() {
            return Err(anyhow!(
                "output directory {} is not a directory",
                path.display()
            ));
        }
        let probe = temp_builder()
            .tempfile_in(path)
            .with_context(|| format!("output directory {} is not writable", path.display()))?;
        probe
            .close()
            .with_context(|| format!("output directory {} is not writable", path.display()))?;
        Ok(OutDir { path: path.into() })
    }

    /// `<dir>/<file_name>`.
    pub fn join(&self, file_name: &str) -> PathBuf {
        self.path.join(file_name)
    }

    /// Checks, before anything runs, that `<dir>/<file_name>` can become a file: it must not be
    /// an existing directory (or anything else that is not a regular file).
    pub fn check_target(&self, file_name: &str) -> anyhow::Result<()> {
        let target = self.join(file_name);
        match std::fs::symlink_metadata(&target) {
            Ok(m) if m.is_dir() => Err(anyhow!(
                "output path {} is a directory; remove it or choose another --out-dir",
                target.display()
            )),
            Ok(m) if !m.is_file() && !m.file_type().is_symlink() => Err(anyhow!(
                "output path {} exists and is not a regular file",
                target.display()
            )),
            _ => Ok(()),
        }
    }

    /// A new temporary file in this directory, to become `<dir>/<file_name>` on success.
    pub fn temp_file(&self, file_name: &str) -> anyhow::Result<(File, Staged)> {
        let target = self.join(file_name);
        let (file, temp) = temp_builder()
            .tempfile_in(&self.path)
            .with_context(|| format!("cannot create a temporary file for {}", target.display()))?
            .into_parts();
        Ok((file, Staged { temp, target }))
    }
}

/// Temporary files are hidden (`.amfc-XXXXXX.tmp`) and, on Unix, created like any other output
/// (mode 0o666 less the umask), not with tempfile's private 0o600, since they become the outputs.
fn temp_builder() -> tempfile::Builder<'static, 'static> {
    let mut b = tempfile::Builder::new();
    b.prefix(".amfc-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b
}

/// A finished output in its temporary file, waiting to be renamed to its target.
#[derive(Debug)]
pub struct Staged {
    temp: TempPath,
    target: PathBuf,
}

impl Staged {
    /// Where the file will go.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Renames the temporary file to its target (replacing an older output) and returns the
    /// target.
    pub fn persist(self) -> anyhow::Result<PathBuf> {
        let Staged { temp, target } = self;
        temp.persist(&target)
            .map_err(|e| anyhow::Error::new(e.error))
            .with_context(|| format!("cannot rename the output into {}", target.display()))?;
        Ok(target)
    }
}

/// Renames every staged output into place, all or nothing: if one rename fails, the outputs
/// already renamed by this call are removed again (and the rest are dropped, which removes their
/// temporary files), so a failure leaves no partial set of outputs.
pub fn persist_all<T>(staged: Vec<(Staged, T)>) -> anyhow::Result<Vec<(PathBuf, T)>> {
    let mut done: Vec<(PathBuf, T)> = Vec::with_capacity(staged.len());
    for (file, what) in staged {
        match file.persist() {
            Ok(path) => done.push((path, what)),
            Err(e) => {
                for (path, _) in &done {
                    // Best effort: the error being reported is the rename that failed.
                    std::fs::remove_file(path).ok();
                }
                return Err(e);
            }
        }
    }
    Ok(done)
}

/// An observer that may be absent: `Opt(None)` ignores everything.
#[derive(Debug)]
pub struct Opt<O>(pub Option<O>);

impl<O: Observer> Observer for Opt<O> {
    fn on_start(&mut self, meta: &RunMeta) -> amfc_core::Result<()> {
        self.0.as_mut().map_or(Ok(()), |o| o.on_start(meta))
    }
    #[inline]
    fn on_sample(&mut self, k: usize, sample: &Sample) -> amfc_core::Result<()> {
        self.0.as_mut().map_or(Ok(()), |o| o.on_sample(k, sample))
    }
    fn on_finish(&mut self) -> amfc_core::Result<()> {
        self.0.as_mut().map_or(Ok(()), |o| o.on_finish())
    }
}

/// An io error while writing `path`, as the core's observer error (the run stops, exit 1).
pub fn observer_error(path: &Path, e: impl std::fmt::Display) -> amfc_core::Error {
    amfc_core::Error::Observer(format!("writing {}: {e}", path.display()))
}

/// Flushes and syncs a finished file, so the rename publishes complete contents.
pub fn sync(file: &File, path: &Path) -> io::Result<()> {
    file.sync_all()
        .map_err(|e| io::Error::new(e.kind(), format!("syncing {}: {e}", path.display())))
}
