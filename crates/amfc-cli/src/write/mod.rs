//! Writers at the edge: [`csv::CsvWriter`], [`mcap::McapWriter`] and the plot of [`amfc_plot::run_figure`], all
//! [`Observer`]s that stream a run while it is simulated; the output-size bound of [`budget`].
//!
//! Every output goes to a temporary file beside its target ([`OutDir::temp_file`]) and is
//! renamed into place ([`persist_all`]) only after the whole command succeeded, so a failed
//! run leaves no partial file: dropping a [`Staged`] (or a writer) removes its temporary file.
//!
//! - **Symlinks are written through.** An output path that is a symlink (or a chain of them)
//!   names its final target ([`resolve`]): the temporary file goes in the target's directory and
//!   is renamed over the target, and the link stays. A target that exists and is not a regular
//!   file (a directory, a fifo, a device, a socket), or a dangling link whose directory does not
//!   exist, is refused before anything runs ([`OutDir::check_targets`]), as are two outputs that
//!   are the same file.
//! - **Signals.** Every temporary file this process has is in one registry, so that a signal
//!   that ends the process at once ([`crate::cmd::interrupt`]) removes them all first
//!   ([`remove_temporary_files`]); renaming a set of outputs holds the registry, so that such a
//!   signal waits for the renames to finish.
//! - **All or nothing.** [`persist_all`] renames several outputs; before one replaces an older
//!   file (of an earlier run), the older file is kept under a temporary name (a hard link, or a
//!   copy), so that if a later rename fails, the earlier ones are undone and the older files are
//!   back, byte for byte. The kept copies are removed once every rename succeeded.

pub mod budget;
pub mod csv;
pub mod lateness;
pub mod mcap;

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use amfc_core::observe::{Observer, RunMeta, Sample};
use anyhow::{anyhow, Context};
use tempfile::TempPath;

use crate::cmd::Failure;

/// The temporary files of this process that exist now: created, and neither renamed into place
/// nor removed yet.
static TEMPORARY_FILES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// The registry of temporary files, locked (a panic elsewhere does not make it unusable).
fn registry() -> MutexGuard<'static, Vec<PathBuf>> {
    TEMPORARY_FILES
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
}

fn unregister(registry: &mut Vec<PathBuf>, path: &Path) {
    if let Some(i) = registry.iter().position(|p| p == path) {
        registry.swap_remove(i);
    }
}

/// Removes every temporary file that exists (best effort) and returns the registry still
/// locked, so that none is created before the caller (a signal ending the process) has exited.
pub fn remove_temporary_files() -> MutexGuard<'static, Vec<PathBuf>> {
    let mut files = registry();
    for path in files.drain(..) {
        std::fs::remove_file(&path).ok();
    }
    files
}

/// A new temporary file in `dir`, registered as it is created.
fn create_temp(dir: &Path) -> io::Result<(File, TempPath)> {
    let mut files = registry();
    let (file, temp) = temp_builder().tempfile_in(dir)?.into_parts();
    files.push(temp.to_path_buf());
    Ok((file, temp))
}

/// Removes a temporary file and forgets it.
fn remove_temp(registry: &mut Vec<PathBuf>, temp: TempPath) -> io::Result<()> {
    unregister(registry, &temp);
    temp.close()
}

/// Most symlinks followed to find an output's final target (Linux's own limit).
const MAX_SYMLINKS: usize = 40;

/// `p`'s directory: its parent, or `.` for a bare file name.
fn dir_of(p: &Path) -> &Path {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// What a file that is not a regular file is, for messages.
fn kind_of(m: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if t.is_fifo() {
            return "a fifo";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if m.is_dir() {
        "a directory"
    } else {
        "something else"
    }
}

/// The file that writing `path` replaces or creates: `path` itself or, when it is a symlink (a
/// chain of them), its final target, in its canonical directory. Refused: a final target that
/// exists and is not a regular file, a target whose directory does not exist (a dangling link
/// into nowhere), a loop of links. Each message names `path`, and the target it led to.
pub fn resolve(path: &Path) -> anyhow::Result<PathBuf> {
    let mut current = path.to_path_buf();
    let via = |current: &Path| {
        if current == path {
            format!("output path {}", path.display())
        } else {
            format!(
                "output path {} (a symlink to {})",
                path.display(),
                current.display()
            )
        }
    };
    for _ in 0..=MAX_SYMLINKS {
        let meta = match std::fs::symlink_metadata(&current) {
            Ok(m) => Some(m),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(e) => return Err(anyhow!("{}: {e}", via(&current))),
        };
        match meta {
            Some(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&current)
                    .with_context(|| format!("{}: cannot read the symlink", via(&current)))?;
                // An absolute link replaces the path; a relative one is from the link's directory.
                current = dir_of(&current).join(link);
            }
            Some(m) if m.is_file() => return in_canonical_dir(&current, &via),
            Some(m) if m.is_dir() && current == path => {
                return Err(anyhow!(
                    "output path {} is a directory; remove it or choose another --out-dir",
                    path.display()
                ))
            }
            Some(m) => {
                return Err(anyhow!(
                    "{} is {}, not a regular file; remove it or choose another output path",
                    via(&current),
                    kind_of(&m)
                ))
            }
            None => return in_canonical_dir(&current, &via),
        }
    }
    Err(anyhow!(
        "output path {}: more than {MAX_SYMLINKS} levels of symlinks (a loop?)",
        path.display()
    ))
}

/// `target` as its canonical directory and its file name; the directory must exist.
fn in_canonical_dir(target: &Path, via: &dyn Fn(&Path) -> String) -> anyhow::Result<PathBuf> {
    let name = target
        .file_name()
        .ok_or_else(|| anyhow!("{}: does not name a file", via(target)))?;
    match dir_of(target).canonicalize() {
        Ok(dir) if dir.is_dir() => Ok(dir.join(name)),
        _ => Err(anyhow!(
            "{}: the directory {} does not exist",
            via(target),
            dir_of(target).display()
        )),
    }
}

/// An output directory that was created (if needed) and proved writable.
#[derive(Debug)]
pub struct OutDir {
    path: PathBuf,
    /// `path`, canonical.
    canonical: PathBuf,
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
        probe(path)
            .with_context(|| format!("output directory {} is not writable", path.display()))?;
        let canonical = path
            .canonicalize()
            .with_context(|| format!("cannot resolve output directory {}", path.display()))?;
        Ok(OutDir {
            path: path.into(),
            canonical,
        })
    }

    /// `<dir>/<file_name>`.
    pub fn join(&self, file_name: &str) -> PathBuf {
        self.path.join(file_name)
    }

    /// The file that writing `<dir>/<file_name>` replaces or creates ([`resolve`]).
    pub fn resolve(&self, file_name: &str) -> anyhow::Result<PathBuf> {
        resolve(&self.join(file_name))
    }

    /// Checks, before anything runs, that `<dir>/<file_name>` can become a file ([`Self::check_targets`]).
    pub fn check_target(&self, file_name: &str) -> anyhow::Result<()> {
        self.check_targets(&[file_name])
    }

    /// Checks, before anything runs, that each `<dir>/<file_name>` can become a file: its final
    /// target ([`resolve`]) is a regular file or does not exist yet, in a directory where a file
    /// can be created, and no two of them are the same file.
    pub fn check_targets<S: AsRef<str>>(&self, file_names: &[S]) -> anyhow::Result<()> {
        let mut seen: Vec<(PathBuf, PathBuf)> = Vec::with_capacity(file_names.len());
        for name in file_names {
            let path = self.join(name.as_ref());
            let target = resolve(&path)?;
            let dir = dir_of(&target);
            if dir != self.canonical {
                probe(dir).with_context(|| {
                    format!(
                        "output path {}: its target's directory {} is not writable",
                        path.display(),
                        dir.display()
                    )
                })?;
            }
            if let Some((other, _)) = seen.iter().find(|(_, t)| *t == target) {
                return Err(anyhow!(
                    "output paths {} and {} are the same file {}",
                    other.display(),
                    path.display(),
                    target.display()
                ));
            }
            seen.push((path, target));
        }
        Ok(())
    }

    /// A new temporary file beside the final target of `<dir>/<file_name>`, to replace it on
    /// success.
    pub fn temp_file(&self, file_name: &str) -> anyhow::Result<(File, Staged)> {
        let path = self.join(file_name);
        let target = resolve(&path)?;
        let (file, temp) = create_temp(dir_of(&target))
            .with_context(|| format!("cannot create a temporary file for {}", path.display()))?;
        Ok((
            file,
            Staged {
                temp: Some(temp),
                resolved: target,
                path,
            },
        ))
    }
}

/// Creates and removes a temporary file in `dir`.
fn probe(dir: &Path) -> io::Result<()> {
    let (file, temp) = create_temp(dir)?;
    drop(file);
    remove_temp(&mut registry(), temp)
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
    /// The temporary file (None once renamed or removed).
    temp: Option<TempPath>,
    /// The file it replaces or creates: the path's final target ([`resolve`]).
    resolved: PathBuf,
    /// The output's path as named.
    path: PathBuf,
}

impl Staged {
    /// The output's path as named (for messages); the file it replaces is the path's final
    /// target when the path is a symlink.
    pub fn target(&self) -> &Path {
        &self.path
    }

    /// Renames the temporary file to its target (replacing an older output) and returns the
    /// output's path.
    pub fn persist(self) -> anyhow::Result<PathBuf> {
        let mut done = persist_all(vec![(self, ())])?;
        Ok(done.pop().map(|(path, ())| path).unwrap_or_default())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if let Some(temp) = self.temp.take() {
            // Best effort: nothing is left to report the error to.
            remove_temp(&mut registry(), temp).ok();
        }
    }
}

/// An output renamed into place by [`persist_all`], and the older file it replaced.
struct Renamed {
    target: PathBuf,
    /// The older file under a temporary name, or None if there was none (or none could be kept).
    older: Option<TempPath>,
}

/// Keeps the file `target` (if any) under a temporary name in its directory: a hard link, else a
/// copy. None when there is no such file, or it can be neither linked nor copied.
fn keep_older(target: &Path) -> Option<TempPath> {
    let dir = dir_of(target);
    match temp_builder().make_in(dir, |p| std::fs::hard_link(target, p)) {
        Ok(link) => Some(link.into_temp_path()),
        Err(e) if e.kind() == io::ErrorKind::NotFound => None,
        Err(_) => {
            let (mut copy, temp) = temp_builder().tempfile_in(dir).ok()?.into_parts();
            let mut older = File::open(target).ok()?;
            io::copy(&mut older, &mut copy).ok()?;
            Some(temp)
        }
    }
}

/// Undoes `renamed`, last first: an older file is renamed back over its target, a new output
/// is removed. Best effort: the error being reported is the rename that failed.
fn roll_back(renamed: Vec<Renamed>) {
    for r in renamed.into_iter().rev() {
        match r.older {
            Some(older) => {
                if let Err(e) = older.persist(&r.target) {
                    // Keep the older file under its temporary name rather than lose it.
                    e.path.keep().ok();
                }
            }
            None => {
                std::fs::remove_file(&r.target).ok();
            }
        }
    }
}

/// Renames every staged output into place, all or nothing: if one rename fails, the outputs
/// already renamed by this call are undone (an older file they replaced is restored, a new one
/// removed) and the rest are dropped (their temporary files removed), so a failure leaves the
/// files as they were. Holds the registry of temporary files throughout, so that a signal that
/// ends the process waits for the renames to finish. Returns each output's path as named.
pub fn persist_all<T>(staged: Vec<(Staged, T)>) -> anyhow::Result<Vec<(PathBuf, T)>> {
    // Out of the Staged first (their files stay registered), so that none is dropped, which
    // locks the registry, while it is held here.
    let items: Vec<(Option<TempPath>, PathBuf, PathBuf, T)> = staged
        .into_iter()
        .map(|(mut s, what)| {
            let temp = s.temp.take();
            (
                temp,
                std::mem::take(&mut s.resolved),
                std::mem::take(&mut s.path),
                what,
            )
        })
        .collect();
    let n = items.len();
    let mut files = registry();
    let mut renamed: Vec<Renamed> = Vec::with_capacity(n);
    let mut done: Vec<(PathBuf, T)> = Vec::with_capacity(n);
    let mut pending = items.into_iter().enumerate();
    while let Some((i, (temp, target, path, what))) = pending.next() {
        let Some(temp) = temp else { continue };
        // The last rename needs no copy: if it fails, its target is as it was.
        let older = if i + 1 < n { keep_older(&target) } else { None };
        let temp_path = temp.to_path_buf();
        match temp.persist(&target) {
            Ok(()) => {
                unregister(&mut files, &temp_path);
                renamed.push(Renamed { target, older });
                done.push((path, what));
            }
            Err(e) => {
                remove_temp(&mut files, e.path).ok();
                drop(older);
                roll_back(renamed);
                for (_, (rest, ..)) in pending.by_ref() {
                    if let Some(t) = rest {
                        remove_temp(&mut files, t).ok();
                    }
                }
                let into = if path == target {
                    target.display().to_string()
                } else {
                    format!("{} (the target of {})", target.display(), path.display())
                };
                return Err(anyhow::Error::new(e.error)
                    .context(format!("cannot rename the output into {into}")));
            }
        }
    }
    // Every rename succeeded: the older files go (dropping their temporary names).
    drop(renamed);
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

/// An output file: its directory, made and proved writable before the run.
pub struct Target {
    /// The path as given.
    pub path: PathBuf,
    /// Its directory.
    pub dir: OutDir,
    /// Its file name.
    pub file_name: String,
    /// The file written: the path's final target ([`resolve`]).
    pub target: PathBuf,
}

impl Target {
    /// Prepares `path`, the value of `option` (`--out`): its directory created and writable, the
    /// path not a directory, its final target one that can become a regular file; bad input
    /// (exit 2) otherwise.
    pub fn prepare(path: &Path, option: &str) -> Result<Self, Failure> {
        if path.is_dir() {
            return Err(Failure::Input(anyhow!(
                "{option} {} is a directory; give a file name",
                path.display()
            )));
        }
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .ok_or_else(|| {
                Failure::Input(anyhow!("{option} {}: not a file name", path.display()))
            })?;
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let (dir, target) = OutDir::prepare(parent)
            .and_then(|d| {
                d.check_target(&file_name)?;
                let target = d.resolve(&file_name)?;
                Ok((d, target))
            })
            .with_context(|| format!("{option} {}", path.display()))
            .map_err(Failure::Input)?;
        Ok(Target {
            path: path.to_path_buf(),
            dir,
            file_name,
            target,
        })
    }

    /// `bytes` written to a temporary file beside the target, synced, to be renamed into place.
    pub fn stage(&self, bytes: &[u8]) -> anyhow::Result<Staged> {
        use std::io::Write;
        let (mut file, staged) = self.dir.temp_file(&self.file_name)?;
        let target = staged.target().to_path_buf();
        file.write_all(bytes)
            .and_then(|()| sync(&file, &target))
            .map_err(|e| anyhow!("writing {}: {e}", target.display()))?;
        Ok(staged)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write as _;
    use std::os::unix::fs::symlink;

    /// Stages `text` as `<dir>/<name>`.
    fn stage(dir: &OutDir, name: &str, text: &str) -> Staged {
        let (mut file, staged) = dir.temp_file(name).unwrap();
        file.write_all(text.as_bytes()).unwrap();
        staged
    }

    fn read(p: &Path) -> String {
        std::fs::read_to_string(p).unwrap()
    }

    /// The hidden temporary files (`.amfc-*`) in `dir`.
    fn temporaries(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(".amfc-"))
            .collect()
    }

    #[test]
    fn a_failed_rename_restores_the_files_an_earlier_run_wrote() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutDir::prepare(tmp.path()).unwrap();
        std::fs::write(dir.join("a.csv"), "a of the earlier run").unwrap();
        std::fs::write(dir.join("b.csv"), "b of the earlier run").unwrap();
        let staged = vec![
            (stage(&dir, "a.csv", "new a"), "a"),
            (stage(&dir, "new.csv", "new file"), "new"),
            (stage(&dir, "b.csv", "new b"), "b"),
            (stage(&dir, "c.csv", "new c"), "c"),
        ];
        let temps: Vec<PathBuf> = staged
            .iter()
            .map(|(s, _)| s.temp.as_deref().unwrap().to_path_buf())
            .collect();
        assert!(temps.iter().all(|t| registry().contains(t)));
        // The last rename fails: its target became a directory after the checks.
        std::fs::create_dir(dir.join("c.csv")).unwrap();
        std::fs::write(dir.join("c.csv/inside"), "x").unwrap();
        let err = persist_all(staged).unwrap_err();
        assert!(
            format!("{err:#}").starts_with("cannot rename the output into "),
            "{err:#}"
        );
        assert_eq!(read(&dir.join("a.csv")), "a of the earlier run");
        assert_eq!(read(&dir.join("b.csv")), "b of the earlier run");
        assert!(!dir.join("new.csv").exists(), "a new output is removed");
        assert!(dir.join("c.csv").is_dir());
        assert_eq!(temporaries(tmp.path()), Vec::<String>::new());
        assert!(temps.iter().all(|t| !registry().contains(t)));
    }

    #[test]
    fn a_commit_replaces_the_older_files_and_keeps_no_copy() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = OutDir::prepare(tmp.path()).unwrap();
        std::fs::write(dir.join("a.csv"), "old a").unwrap();
        let staged = vec![
            (stage(&dir, "a.csv", "new a"), ()),
            (stage(&dir, "b.csv", "new b"), ()),
        ];
        let done = persist_all(staged).unwrap();
        let paths: Vec<&Path> = done.iter().map(|(p, ())| p.as_path()).collect();
        assert_eq!(paths, [dir.join("a.csv"), dir.join("b.csv")]);
        assert_eq!(read(&dir.join("a.csv")), "new a");
        assert_eq!(read(&dir.join("b.csv")), "new b");
        assert_eq!(temporaries(tmp.path()), Vec::<String>::new());
        // A dropped output leaves nothing, and is no longer registered.
        let dropped = stage(&dir, "c.csv", "c");
        let temp = dropped.temp.as_deref().unwrap().to_path_buf();
        drop(dropped);
        assert!(!temp.exists() && !registry().contains(&temp));
    }

    #[test]
    fn a_symlink_is_written_through_and_stays_a_link() {
        let tmp = tempfile::tempdir().unwrap();
        let real = tmp.path().join("real");
        std::fs::create_dir(&real).unwrap();
        std::fs::write(real.join("target.csv"), "old").unwrap();
        let out = tmp.path().join("out");
        std::fs::create_dir(&out).unwrap();
        // A chain: out/a.csv -> b.csv (relative) -> ../real/target.csv.
        symlink("b.csv", out.join("a.csv")).unwrap();
        symlink("../real/target.csv", out.join("b.csv")).unwrap();
        let dir = OutDir::prepare(&out).unwrap();
        let canonical = real.canonicalize().unwrap().join("target.csv");
        assert_eq!(dir.resolve("a.csv").unwrap(), canonical);
        dir.check_target("a.csv").unwrap();
        let staged = stage(&dir, "a.csv", "new");
        // The temporary file is beside the target, not the link.
        assert_eq!(
            staged.temp.as_deref().unwrap().parent().unwrap(),
            real.canonicalize().unwrap()
        );
        assert_eq!(staged.persist().unwrap(), out.join("a.csv"));
        assert!(out.join("a.csv").symlink_metadata().unwrap().is_symlink());
        assert!(out.join("b.csv").symlink_metadata().unwrap().is_symlink());
        assert_eq!(read(&real.join("target.csv")), "new");
        // Two names of one file are refused.
        let msg = dir
            .check_targets(&["a.csv", "b.csv"])
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with(&format!(
                "output paths {} and {} are the same file ",
                out.join("a.csv").display(),
                out.join("b.csv").display()
            )),
            "{msg}"
        );
        // A dangling link whose directory exists: the target is created.
        symlink("../real/new.csv", out.join("new.csv")).unwrap();
        stage(&dir, "new.csv", "created").persist().unwrap();
        assert_eq!(read(&real.join("new.csv")), "created");
        assert!(out.join("new.csv").symlink_metadata().unwrap().is_symlink());
        assert_eq!(temporaries(&real), Vec::<String>::new());
        assert_eq!(temporaries(&out), Vec::<String>::new());
    }

    #[test]
    fn a_target_that_cannot_become_a_file_is_refused_naming_the_path() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let dir = OutDir::prepare(&out).unwrap();
        let msg = |name: &str| dir.check_target(name).unwrap_err().to_string();
        let path = |name: &str| out.join(name).display().to_string();

        std::fs::create_dir(out.join("d.csv")).unwrap();
        assert_eq!(
            msg("d.csv"),
            format!(
                "output path {} is a directory; remove it or choose another --out-dir",
                path("d.csv")
            )
        );
        symlink("d.csv", out.join("to_dir.csv")).unwrap();
        assert_eq!(
            msg("to_dir.csv"),
            format!(
                "output path {} (a symlink to {}) is a directory, not a regular file; remove it \
or choose another output path",
                path("to_dir.csv"),
                path("d.csv")
            )
        );
        symlink("/dev/null", out.join("null.csv")).unwrap();
        assert!(
            msg("null.csv").contains("(a symlink to /dev/null) is a device, not a regular file"),
            "{}",
            msg("null.csv")
        );
        let made = std::process::Command::new("mkfifo")
            .arg(out.join("fifo"))
            .status()
            .unwrap();
        assert!(made.success());
        symlink("fifo", out.join("to_fifo.csv")).unwrap();
        assert!(msg("to_fifo.csv").contains("is a fifo, not a regular file"));
        assert!(msg("fifo").starts_with(&format!("output path {} is a fifo", path("fifo"))));
        symlink("no/such/dir/x.csv", out.join("nowhere.csv")).unwrap();
        assert_eq!(
            msg("nowhere.csv"),
            format!(
                "output path {} (a symlink to {}): the directory {} does not exist",
                path("nowhere.csv"),
                out.join("no/such/dir/x.csv").display(),
                out.join("no/such/dir").display()
            )
        );
        symlink("loop2.csv", out.join("loop1.csv")).unwrap();
        symlink("loop1.csv", out.join("loop2.csv")).unwrap();
        assert!(msg("loop1.csv").contains("more than 40 levels of symlinks"));
        // Nothing was written while checking.
        assert_eq!(temporaries(&out), Vec::<String>::new());
        assert!(dir.temp_file("to_dir.csv").is_err());
    }
}
