//! Faults at the edge (issue 8): an output path that is a directory, a write that fails midway
//! (a file-size limit, as a full disk would), Ctrl-C during a run, and two runs writing the same
//! files at once. Each ends with a clear message and no partial file.

use std::process::Stdio;

use crate::{amfc, arg, files_in, run, run_cmd, signals};

#[test]
fn an_output_path_that_is_a_directory_is_bad_input_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("fig4a-pid.csv")).unwrap();
    let o = run(&["run", "scenarios/fig4a.toml", "--out-dir", arg(&out)]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("fig4a-pid.csv is a directory"),
        "{}",
        o.stderr
    );
    // Not even the model's CSV, which would come first.
    assert_eq!(files_in(&out), ["fig4a-pid.csv"]);
}

#[test]
fn a_write_that_fails_midway_fails_the_run_and_leaves_no_file() {
    // A 100 KiB file-size limit (SIGXFSZ ignored, so write returns EFBIG), as a full disk would.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let script = format!(
        "trap '' XFSZ; ulimit -f 200; exec \"{}\" run scenarios/fig4a.toml --out-dir \"{}\"",
        env!("CARGO_BIN_EXE_amfc"),
        arg(&out)
    );
    let mut cmd = std::process::Command::new("sh");
    cmd.args(["-c", &script]).current_dir(crate::repo());
    let o = run_cmd(&mut cmd);
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(o.stderr.contains("File too large"), "{}", o.stderr);
    assert!(o.stderr.contains("writing "), "{}", o.stderr);
    assert_eq!(files_in(&out), Vec::<String>::new(), "partial files left");
}

#[test]
fn ctrl_c_stops_a_long_run_exits_130_and_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let child = signals::long_run(&out);
    // Wait until the run has started writing (its temporary files exist), then interrupt.
    signals::wait_for_temporary_files(&out);
    signals::kill(&child, "INT");
    let (code, stderr) = signals::finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(stderr.contains("interrupted at t = "), "{stderr}");
    assert_eq!(files_in(&out), Vec::<String>::new(), "partial files left");
}

#[test]
fn two_runs_into_the_same_files_both_leave_complete_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let spawn = || {
        amfc()
            .args([
                "run",
                "scenarios/fig4a.toml",
                "--out-dir",
                arg(&out),
                "--json",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    for child in [a, b] {
        let o = child.wait_with_output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let mut names = files_in(&out);
    names.sort();
    assert_eq!(
        names,
        [
            "fig4a-amfc.csv",
            "fig4a-model.csv",
            "fig4a-pid.csv",
            "fig4a.mcap"
        ]
    );
    // Whichever rename came last, each file is one whole run's output.
    let single = tempfile::tempdir().unwrap();
    let reference = single.path().join("out");
    assert_eq!(
        run(&["run", "scenarios/fig4a.toml", "--out-dir", arg(&reference)]).code,
        0
    );
    for name in ["fig4a-amfc.csv", "fig4a-model.csv", "fig4a-pid.csv"] {
        let got = std::fs::read(out.join(name)).unwrap();
        let want = std::fs::read(reference.join(name)).unwrap();
        assert!(got == want, "{name} differs from a single run's");
    }
}
