//! End-to-end tests of the `amfc` binary: the paper's metrics through `run --json`, CSV and MCAP
//! read back and compared with an in-process run, a corpus of broken input, and snapshots of the
//! output a user sees (help, table, design report, error messages).

mod bad_input;
mod budget;
mod docs;
mod faults;
mod files;
mod fmu;
mod hil;
mod loop_check;
mod messages;
mod observers;
mod paper;
mod realtime;
mod signals;
mod snap;
mod snapshots;
mod sweep;
mod symlinks;
mod tables;
mod tune;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root; commands run there, so scenario paths read `scenarios/fig4a.toml`.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repository root")
}

/// The `amfc` binary, run from the repository root.
pub fn amfc() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_amfc"));
    c.current_dir(repo());
    c
}

/// What a finished command gave.
#[derive(Debug)]
pub struct Output {
    /// Exit code.
    pub code: i32,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs `amfc ARGS...` and collects its output.
pub fn run(args: &[&str]) -> Output {
    run_cmd(amfc().args(args))
}

/// Runs a prepared command and collects its output.
pub fn run_cmd(cmd: &mut Command) -> Output {
    let out = cmd.output().expect("running amfc");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8(out.stdout).expect("stdout is UTF-8"),
        stderr: String::from_utf8(out.stderr).expect("stderr is UTF-8"),
    }
}

/// Names of the entries of `dir` (hidden ones too), sorted; empty if `dir` does not exist.
pub fn files_in(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut names: Vec<String> = entries
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A path as a `&str` argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

/// True when every `"key":` of `keys` appears in `json_text`, in that order.
pub fn keys_in_order(json_text: &str, keys: &[&str]) -> bool {
    let mut from = 0;
    for k in keys {
        match json_text[from..].find(&format!("\"{k}\":")) {
            Some(i) => from += i + 1,
            None => return false,
        }
    }
    true
}
