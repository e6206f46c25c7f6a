//! Output paths that are symlinks (issue 18): written through (the file replaced is the link's
//! final target, the link stays), and refused before anything runs (exit 2, naming the path)
//! when the final target is not a regular file or its directory does not exist.

use std::os::unix::fs::symlink;
use std::path::Path;

use crate::{arg, files_in, run};

fn is_link(p: &Path) -> bool {
    p.symlink_metadata().is_ok_and(|m| m.is_symlink())
}

/// The hidden temporary files in `dir`.
fn temporaries(dir: &Path) -> Vec<String> {
    files_in(dir)
        .into_iter()
        .filter(|f| f.starts_with(".amfc-"))
        .collect()
}

#[test]
fn run_writes_through_symlinks_and_leaves_the_links() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, real) = (tmp.path().join("out"), tmp.path().join("real"));
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&real).unwrap();
    std::fs::write(real.join("amfc.csv"), "an earlier file").unwrap();
    // A relative link to an existing file; a chain (absolute, then relative) to a file that does
    // not exist yet.
    symlink("../real/amfc.csv", out.join("fig4a-amfc.csv")).unwrap();
    symlink(real.join("pid-link"), out.join("fig4a-pid.csv")).unwrap();
    symlink("pid.csv", real.join("pid-link")).unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        arg(&out),
        "--format",
        "csv",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    // The list names the paths as given.
    assert!(
        o.stdout
            .contains(&format!("{}  ", out.join("fig4a-amfc.csv").display())),
        "{}",
        o.stdout
    );
    for link in ["fig4a-amfc.csv", "fig4a-pid.csv"] {
        assert!(is_link(&out.join(link)), "{link} is still a link");
    }
    assert!(is_link(&real.join("pid-link")));
    let plain = tempfile::tempdir().unwrap();
    assert_eq!(
        run(&[
            "run",
            "scenarios/fig4a.toml",
            "--out-dir",
            arg(plain.path()),
            "--format",
            "csv",
        ])
        .code,
        0
    );
    for (written, name) in [
        (real.join("amfc.csv"), "fig4a-amfc.csv"),
        (real.join("pid.csv"), "fig4a-pid.csv"),
        (out.join("fig4a-model.csv"), "fig4a-model.csv"),
    ] {
        let want = std::fs::read(plain.path().join(name)).unwrap();
        assert!(std::fs::read(&written).unwrap() == want, "{name}");
    }
    assert_eq!(temporaries(&out), Vec::<String>::new());
    assert_eq!(temporaries(&real), Vec::<String>::new());
}

#[test]
fn sweep_writes_its_csv_and_heat_map_through_symlinks() {
    let tmp = tempfile::tempdir().unwrap();
    let real = tmp.path().join("real");
    std::fs::create_dir_all(&real).unwrap();
    std::fs::write(real.join("s.csv"), "old").unwrap();
    symlink(real.join("s.csv"), tmp.path().join("s.csv")).unwrap();
    symlink(real.join("s.svg"), tmp.path().join("s.svg")).unwrap();
    let csv = tmp.path().join("s.csv");
    let svg = tmp.path().join("s.svg");
    let o = run(&[
        "sweep",
        "scenarios/sweep_load_theta.toml",
        "--set",
        "simulation.duration_s=0.02",
        "--out",
        arg(&csv),
        "--plot",
        arg(&svg),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(is_link(&csv) && is_link(&svg));
    let text = std::fs::read_to_string(real.join("s.csv")).unwrap();
    assert!(text.starts_with("case,controller,"), "{text}");
    assert!(std::fs::read_to_string(real.join("s.svg"))
        .unwrap()
        .starts_with("<svg"));
    // Two paths of one file are refused.
    symlink("s.csv", tmp.path().join("other.svg")).unwrap();
    let o = run(&[
        "sweep",
        "scenarios/sweep_load_theta.toml",
        "--out",
        arg(&csv),
        "--plot",
        arg(&tmp.path().join("other.svg")),
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains(&format!(
            "--plot and --out name the same file {}",
            real.canonicalize().unwrap().join("s.csv").display()
        )),
        "{}",
        o.stderr
    );
    assert_eq!(temporaries(tmp.path()), Vec::<String>::new());
    assert_eq!(temporaries(&real), Vec::<String>::new());
}

#[test]
fn a_symlink_to_what_cannot_become_a_file_is_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    std::fs::create_dir_all(out.join("a_directory")).unwrap();
    let made = std::process::Command::new("mkfifo")
        .arg(tmp.path().join("fifo"))
        .status()
        .unwrap();
    assert!(made.success());
    let link = out.join("fig4a-pid.csv");
    let cases = [
        (
            "a_directory",
            "is a directory, not a regular file".to_string(),
        ),
        (
            "/dev/null",
            "(a symlink to /dev/null) is a device, not a regular file".into(),
        ),
        ("../fifo", "is a fifo, not a regular file".into()),
        (
            "no/such/dir/pid.csv",
            format!(
                "the directory {} does not exist",
                out.join("no/such/dir").display()
            ),
        ),
    ];
    for (target, says) in cases {
        std::fs::remove_file(&link).ok();
        symlink(target, &link).unwrap();
        let o = run(&["run", "scenarios/fig4a.toml", "--out-dir", arg(&out)]);
        assert_eq!(o.code, 2, "{target}: {}", o.stderr);
        assert!(
            o.stderr.starts_with(&format!(
                "error: output path {} (a symlink to ",
                link.display()
            )) && o.stderr.contains(&says),
            "{target}: {}",
            o.stderr
        );
        // Before anything ran: not even the model's CSV, which would come first.
        assert_eq!(files_in(&out), ["a_directory", "fig4a-pid.csv"], "{target}");
    }
    // The same for the other commands' output paths.
    let fifo_link = tmp.path().join("to_fifo.csv");
    symlink("fifo", &fifo_link).unwrap();
    let o = run(&[
        "sweep",
        "scenarios/sweep_load_theta.toml",
        "--out",
        arg(&fifo_link),
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains("is a fifo, not a regular file"),
        "{}",
        o.stderr
    );
    let fmu_link = tmp.path().join("loop.fmu");
    symlink("out/a_directory", &fmu_link).unwrap();
    let o = run(&[
        "fmu",
        "scenarios/fig4a.toml",
        "--part",
        "loop",
        // A file with the ELF header (this test's own executable): the library passes its
        // check, so the output path's is the one that refuses.
        "--library",
        arg(&std::env::current_exe().unwrap()),
        "--out",
        arg(&fmu_link),
    ]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert!(
        o.stderr.contains(&format!(
            "output path {} (a symlink to ",
            fmu_link.display()
        )) && o.stderr.contains("is a directory, not a regular file"),
        "{}",
        o.stderr
    );
    assert_eq!(temporaries(tmp.path()), Vec::<String>::new());
}
