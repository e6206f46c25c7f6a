//! `amfc fmu`: the archive's layout and contents (with a stand-in library file, so these tests need
//! no build of the real one; tests/test_fmi.py runs the real FMUs under FMPy), the atomic write,
//! and the errors a user meets.

use std::io::Read;

use amfc_core::scenario::Scenario;

use crate::{arg, files_in, run};

/// The entries of the zip at `path`, with their contents.
fn entries(path: &std::path::Path) -> Vec<(String, Vec<u8>, Option<u32>)> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut f = zip.by_index(i).unwrap();
            let mut data = Vec::new();
            f.read_to_end(&mut data).unwrap();
            (f.name().to_string(), data, f.unix_mode())
        })
        .collect()
}

#[test]
fn an_fmu_holds_the_description_the_library_and_the_resources() {
    let dir = tempfile::tempdir().unwrap();
    let library = dir.path().join("libfake.so");
    std::fs::write(&library, b"\x7fELF stand-in").unwrap();
    let out = dir.path().join("new/sub/fig4a.fmu");
    let o = run(&[
        "fmu",
        "scenarios/fig4a.toml",
        "--part",
        "loop",
        "--controller",
        "pid",
        "--set",
        "plant.mass_kg=60",
        "--library",
        arg(&library),
        "--out",
        arg(&out),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert!(
        o.stdout.contains("modelIdentifier amfc_fig4a_loop_pid"),
        "{}",
        o.stdout
    );
    assert_eq!(
        files_in(out.parent().unwrap()),
        ["fig4a.fmu"],
        "no temporary file left"
    );
    let e = entries(&out);
    let names: Vec<&str> = e.iter().map(|(n, _, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "modelDescription.xml",
            "binaries/",
            "binaries/linux64/",
            "binaries/linux64/amfc_fig4a_loop_pid.so",
            "resources/",
            "resources/scenario.toml",
            "resources/part.toml"
        ]
    );
    assert_eq!(e[3].1, b"\x7fELF stand-in");
    assert_eq!(e[3].2.map(|m| m & 0o777), Some(0o755));
    let xml = String::from_utf8(e[0].1.clone()).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("fmiVersion"), Some("2.0"));
    let cs = root
        .children()
        .find(|n| n.has_tag_name("CoSimulation"))
        .unwrap();
    assert_eq!(cs.attribute("modelIdentifier"), Some("amfc_fig4a_loop_pid"));
    let mass = root
        .descendants()
        .find(|n| n.attribute("name") == Some("plant.mass_kg"))
        .unwrap();
    let real = mass.children().find(|n| n.has_tag_name("Real")).unwrap();
    assert_eq!(
        real.attribute("start"),
        Some("60"),
        "--set gives the start value"
    );
    assert!(root
        .descendants()
        .all(|n| n.attribute("name") != Some("amfc.theta")));
    let scenario = Scenario::from_toml_str(std::str::from_utf8(&e[5].1).unwrap()).unwrap();
    assert_eq!(scenario.servo().params.mass_kg, 60.0);
    assert_eq!(
        std::str::from_utf8(&e[6].1).unwrap().lines().last(),
        Some("controller = \"pid\"")
    );
    // The same inputs give the same bytes.
    let again = dir.path().join("again.fmu");
    let o = run(&[
        "fmu",
        "scenarios/fig4a.toml",
        "--part",
        "loop",
        "--controller",
        "pid",
        "--set",
        "plant.mass_kg=60",
        "--library",
        arg(&library),
        "--out",
        arg(&again),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(std::fs::read(&again).unwrap(), std::fs::read(&out).unwrap());
}

#[test]
fn bad_requests_are_bad_input_and_leave_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let library = dir.path().join("libfake.so");
    std::fs::write(&library, b"stand-in").unwrap();
    let out = dir.path().join("x.fmu");
    for (args, message) in [
        (
            vec![
                "--part",
                "plant",
                "--controller",
                "amfc",
                "--library",
                arg(&library),
            ],
            "error: --controller: the plant part holds no controller",
        ),
        (
            vec!["--part", "loop", "--library", "/nonexistent/libamfc_fmi.so"],
            "error: --library /nonexistent/libamfc_fmi.so: no such file",
        ),
        (
            vec![
                "--part",
                "loop",
                "--set",
                "plant.mass_kg=-1",
                "--library",
                arg(&library),
            ],
            "error: scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)",
        ),
    ] {
        let mut all = vec!["fmu", "scenarios/fig4a.toml", "--out", arg(&out)];
        all.extend(args);
        let o = run(&all);
        assert_eq!(o.code, 2, "{all:?}: {}", o.stderr);
        assert_eq!(o.stderr.trim(), message);
    }
    assert_eq!(files_in(dir.path()), ["libfake.so"]);
    // Without --library, the library beside the binary; when it is missing, how to build it.
    let o = run(&[
        "fmu",
        "scenarios/fig4a.toml",
        "--part",
        "loop",
        "--out",
        arg(&out),
    ]);
    if o.code != 0 {
        assert_eq!(o.code, 2);
        assert!(
            o.stderr
                .contains("build it with `cargo build --release -p amfc-fmi`"),
            "{}",
            o.stderr
        );
    }
}

/// Issue 27, item 3: the loop FMU of a per_stage scenario is refused (it would hold u over the
/// period, so it could not be the scenario's `amfc run`), as `amfc realtime` refuses it; the
/// plant and a PID controller need no valid AMFC design (validated for what the part holds),
/// while the AMFC's loop is still refused for its design.
#[test]
fn fmus_equal_the_cli_or_refuse_and_parts_validate_what_they_hold() {
    let dir = tempfile::tempdir().unwrap();
    let library = dir.path().join("libfake.so");
    std::fs::write(&library, b"\x7fELF stand-in").unwrap();
    let out = dir.path().join("x.fmu");
    let fmu = |args: &[&str]| {
        let mut all = vec![
            "fmu",
            "scenarios/fig4a.toml",
            "--library",
            arg(&library),
            "--out",
            arg(&out),
        ];
        all.extend_from_slice(args);
        run(&all)
    };
    let o = fmu(&["--part", "loop", "--set", "simulation.sampling=per_stage"]);
    assert_eq!(o.code, 2, "{}", o.stderr);
    assert_eq!(
        o.stderr.trim(),
        "error: scenarios/fig4a.toml: simulation.sampling = \"per_stage\" needs a controller in continuous form; the loop FMU runs the discrete controller, held over its period, as amfc realtime does (use \"held\")"
    );
    assert_eq!(files_in(dir.path()), ["libfake.so"]);
    let broken = "amfc.z2_max=0.001"; // below Z2min: no AMFC design
    for (args, controllers) in [
        (vec!["--part", "plant"], "controllers = [\"model\"]"),
        (
            vec!["--part", "controller", "--controller", "pid"],
            "controllers = [\"pid\"]",
        ),
        (
            vec!["--part", "loop", "--controller", "pid"],
            "controllers = [\"pid\"]",
        ),
    ] {
        let mut all = args.clone();
        all.extend(["--set", broken]);
        let o = fmu(&all);
        assert_eq!(o.code, 0, "{args:?}: {}", o.stderr);
        let e = entries(&out);
        let scenario = std::str::from_utf8(&e[5].1).unwrap();
        assert!(scenario.contains(controllers), "{args:?}: {scenario}");
        Scenario::from_toml_str(scenario).unwrap();
        std::fs::remove_file(&out).unwrap();
    }
    for args in [
        vec!["--part", "loop"],
        vec!["--part", "controller", "--controller", "hgmfc"],
    ] {
        let mut all = args.clone();
        all.extend(["--set", broken]);
        let o = fmu(&all);
        assert_eq!(o.code, 2, "{args:?}: {}", o.stderr);
        assert!(
            o.stderr
                .starts_with("error: scenarios/fig4a.toml: amfc.z2_max = 0.001"),
            "{}",
            o.stderr
        );
    }
    assert_eq!(files_in(dir.path()), ["libfake.so"]);
}

/// Issue 27, item 4: `--library` that is a directory, a device or a file without the ELF
/// header is refused with what it is, before a byte is copied (a device would be read forever).
#[test]
fn a_library_that_is_not_a_shared_library_is_refused_with_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "hello").unwrap();
    let empty = dir.path().join("empty.so");
    std::fs::write(&empty, "").unwrap();
    let out = dir.path().join("x.fmu");
    let tail = "not a shared library (give the amfc-fmi library, built with `cargo build --release -p amfc-fmi`)";
    let cases = [
        (arg(dir.path()).to_string(), format!("a directory, {tail}")),
        ("/dev/null".to_string(), format!("a character device, {tail}")),
        (
            arg(&text).to_string(),
            format!("a file that does not start with the ELF header (7f 45 4c 46; got 68 65 6c 6c), {tail}"),
        ),
        (
            arg(&empty).to_string(),
            format!("a file that does not start with the ELF header (7f 45 4c 46; got an empty file), {tail}"),
        ),
    ];
    for (library, expect) in cases {
        if cfg!(not(target_os = "linux")) {
            break;
        }
        let o = run(&[
            "fmu",
            "scenarios/fig4a.toml",
            "--part",
            "plant",
            "--library",
            &library,
            "--out",
            arg(&out),
        ]);
        assert_eq!(o.code, 2, "{library}: {}", o.stderr);
        assert_eq!(
            o.stderr.trim(),
            format!("error: --library {library}: {expect}")
        );
    }
    assert_eq!(files_in(dir.path()), ["empty.so", "notes.txt"]);
}
