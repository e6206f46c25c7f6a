//! Signals (issue 18): SIGTERM and SIGHUP stop a run as Ctrl-C does, its temporary files
//! removed and the exit code 128 + the signal's number (a sweep's: `sweep.rs`); a second signal,
//! and SIGQUIT, end it at once, and its temporary files are removed even then.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::{amfc, arg, files_in};

/// `amfc run` of fig4a over 1000 s (20 million steps: minutes), recording every 1000th sample
/// into `out`.
pub fn long_run(out: &Path) -> Child {
    amfc()
        .args([
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "simulation.duration_s=1000",
            "--set",
            "simulation.record_every=1000",
            "--out-dir",
            arg(out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the run has started writing: its temporary files exist.
pub fn wait_for_temporary_files(out: &Path) {
    let start = Instant::now();
    while files_in(out).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the run never started writing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(files_in(out).iter().all(|f| f.starts_with(".amfc-")));
}

/// Sends `signal` (a name for kill(1): TERM, HUP, ...) to `child`.
pub fn kill(child: &Child, signal: &str) {
    let sent = Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill -{signal}");
}

/// The exit code and stderr of a finished child.
pub fn finish(child: Child) -> (Option<i32>, String) {
    let o = child.wait_with_output().unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn sigterm_and_sighup_stop_a_run_like_ctrl_c_and_leave_no_file() {
    for (signal, code) in [("TERM", 143), ("HUP", 129)] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let child = long_run(&out);
        wait_for_temporary_files(&out);
        kill(&child, signal);
        let (got, stderr) = finish(child);
        assert_eq!(got, Some(code), "SIG{signal}: {stderr}");
        assert!(stderr.contains("interrupted at t = "), "{stderr}");
        assert_eq!(
            files_in(&out),
            Vec::<String>::new(),
            "SIG{signal}: files left"
        );
    }
}

#[test]
fn sigquit_ends_a_run_at_once_and_removes_its_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let child = long_run(&out);
    wait_for_temporary_files(&out);
    kill(&child, "QUIT");
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(131), "{stderr}");
    // At once: the run did not stop at a sample and report it.
    assert!(!stderr.contains("interrupted at t = "), "{stderr}");
    assert_eq!(files_in(&out), Vec::<String>::new(), "files left");
}

#[test]
fn a_second_signal_ends_a_run_at_once_and_removes_its_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let child = long_run(&out);
    wait_for_temporary_files(&out);
    // Both signals arrive together: stopped, signalled twice, continued. SIGHUP (the lower
    // number) is taken first and asks the run to stop; SIGTERM then ends it at once, unless the
    // run has stopped first (exit 129).
    kill(&child, "STOP");
    kill(&child, "HUP");
    kill(&child, "TERM");
    kill(&child, "CONT");
    let (code, stderr) = finish(child);
    assert!(matches!(code, Some(143 | 129)), "{code:?}: {stderr}");
    assert_eq!(files_in(&out), Vec::<String>::new(), "files left");
}
