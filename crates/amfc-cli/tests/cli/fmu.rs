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
