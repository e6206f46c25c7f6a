//! `amfc fmu SCENARIO --part loop|plant|controller --out FILE.fmu [--controller amfc|hgmfc|pid]
//! [--library PATH] [--set KEY=VALUE]...`
//!
//! Writes an FMI 2.0 co-simulation FMU of one part of the scenario: a zip of
//! `modelDescription.xml`, `binaries/<platform>/<modelIdentifier>.<so|dylib|dll>` (a copy of the
//! amfc-fmi library) and `resources/` (the scenario with every default written out, and the
//! part). The model description and the resources come from amfc-fmi's [`Export`]; this command
//! only finds the library and writes the archive, into a temporary file beside the target that
//! is renamed on success (nothing is left behind on failure). docs/fmi.md has the semantics.

use std::io::Write;
use std::path::{Path, PathBuf};

use amfc_core::echo::clip;
use amfc_core::scenario::{ControllerKind, Edit, Override, Value};
use amfc_fmi::{part_controllers, Export, Part, PLATFORM};
use anyhow::{anyhow, Context};
use zip::write::SimpleFileOptions;
use zip::CompressionMethod;

use super::{load_with, Failure};
use crate::write::OutDir;

/// A part of `--part`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PartArg {
    /// The closed loop: the scenario's sampled run (through its valve and sensors), outputs with
    /// the CSV's column names.
    Loop,
    /// The servo alone, with its valve and sensors: input i_ma, outputs v, a, P_l, F_l, the
    /// measured v and a (and, in a real loop, the spool i_spool_ma).
    Plant,
    /// The discrete controller alone: inputs r, v, a; output i_ma and its model's v and a.
    Controller,
}

/// A controller of `--controller`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ControllerArg {
    /// The AMFC of eqn 28.
    Amfc,
    /// The HGMFC relay of eqn 27.
    Hgmfc,
    /// The PID of eqn 46.
    Pid,
}

/// Arguments of `amfc fmu`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "The library is libamfc_fmi.so beside the amfc binary (`cargo build --release -p amfc-fmi -p amfc-cli` \
puts both in target/release), or the one given with --library. Semantics, parameters and the \
master algorithm that reproduces `amfc run`: docs/fmi.md."
)]
pub struct FmuArgs {
    /// Scenario file (TOML; every key is described in docs/scenario.md).
    pub scenario: PathBuf,
    /// Which part of the scenario the FMU is.
    #[arg(long, value_enum)]
    pub part: PartArg,
    /// The FMU to write (its directory is created if needed).
    #[arg(long, value_name = "FILE.fmu")]
    pub out: PathBuf,
    /// The controller of the loop or controller part [default: amfc].
    #[arg(long, value_enum)]
    pub controller: Option<ControllerArg>,
    /// The amfc-fmi shared library to put in the FMU [default: beside the amfc binary].
    #[arg(long, value_name = "PATH")]
    pub library: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set plant.mass_kg=60` (repeatable; validated like the
    /// file); the FMU's parameters start from the values so set.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Remove a key from the scenario, so that it takes its default or another can take its
    /// place, e.g. `--unset amfc.q22` (repeatable; applied before every --set).
    #[arg(long = "unset", value_name = "KEY")]
    pub unsets: Vec<String>,
}

/// Runs `amfc fmu`.
pub fn fmu(args: &FmuArgs, out: &mut dyn Write) -> Result<(), Failure> {
    let part = match args.part {
        PartArg::Loop => Part::Loop,
        PartArg::Plant => Part::Plant,
        PartArg::Controller => Part::Controller,
    };
    let controller = match (part.holds_controller(), args.controller) {
        (true, c) => Some(match c.unwrap_or(ControllerArg::Amfc) {
            ControllerArg::Amfc => ControllerKind::Amfc,
            ControllerArg::Hgmfc => ControllerKind::Hgmfc,
            ControllerArg::Pid => ControllerKind::Pid,
        }),
        (false, None) => None,
        (false, Some(_)) => {
            return Err(Failure::Input(anyhow!(
                "--controller: the plant part holds no controller"
            )))
        }
    };
    // The scenario compares what the part holds, so it is validated for that only: the plant
    // and a PID need no valid AMFC design (the FMU's resources list these controllers).
    let names = part_controllers(part, controller)
        .iter()
        .map(|k| Value::String(k.name().into()))
        .collect();
    let only = Edit::Set(Override {
        path: "controllers".into(),
        value: Value::Array(names),
    });
    let loaded = load_with(&args.scenario, &args.sets, &args.unsets, &[only])?;
    let origin = loaded.origin;
    let export = Export::new(loaded.scenario, part, controller).map_err(|e| match e {
        amfc_fmi::Error::Core(core) => Failure::core(&origin, &core),
        other => Failure::Input(anyhow!("{origin}: {other}")),
    })?;
    let Some(file_name) = args.out.file_name().and_then(|n| n.to_str()) else {
        return Err(Failure::Input(anyhow!(
            "--out {}: must name a file",
            args.out.display()
        )));
    };
    let parent = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let dir = OutDir::prepare(parent).map_err(Failure::Input)?;
    dir.check_target(file_name).map_err(Failure::Input)?;
    // The library after the output path: a path that cannot become the file is named first,
    // whatever the library is.
    let library = find_library(args.library.as_deref())?;
    let binary = std::fs::read(&library)
        .with_context(|| format!("cannot read the FMU library {}", library.display()))
        .map_err(Failure::Input)?;
    let (file, staged) = dir.temp_file(file_name).map_err(Failure::Input)?;
    write_archive(file, &export, &binary)
        .with_context(|| format!("writing {}", staged.target().display()))
        .map_err(Failure::Run)?;
    let path = staged.persist().map_err(Failure::Run)?;

    let controller = controller.map_or(String::new(), |k| format!(", controller {k}"));
    writeln!(
        out,
        "wrote {} (FMI 2.0 co-simulation: scenario {}, part {part}{controller}; modelIdentifier {}, {} variables, GUID {})",
        path.display(),
        export.scenario().name(),
        export.model_identifier(),
        export.variables().len(),
        export.guid()
    )
    .map_err(Failure::stdout)
}

/// The library to ship: `--library`, or `libamfc_fmi.so` (the platform's name for it) beside
/// the running `amfc` binary. Missing: bad input (exit 2), with how to build it.
fn find_library(given: Option<&Path>) -> Result<PathBuf, Failure> {
    if let Some(path) = given {
        return match std::fs::metadata(path) {
            Ok(_) => check_library(path, "--library ").map(|()| path.to_path_buf()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(Failure::Input(anyhow!(
                "--library {}: no such file",
                clip(&path.display().to_string())
            ))),
            Err(e) => Err(Failure::Input(anyhow!(
                "--library {}: {e}",
                clip(&path.display().to_string())
            ))),
        };
    }
    let name = format!(
        "{}amfc_fmi{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(&name)));
    match beside {
        Some(path) if path.exists() => check_library(&path, "").map(|()| path),
        Some(path) => Err(Failure::Input(anyhow!(
            "no FMU library at {}: build it with `cargo build --release -p amfc-fmi` (it goes beside the amfc binary in target/release), or give one with --library PATH",
            path.display()
        ))),
        None => Err(Failure::Input(anyhow!(
            "cannot find the amfc binary's directory to look for {name}: give the library with --library PATH (build it with `cargo build --release -p amfc-fmi`)"
        ))),
    }
}

/// The first bytes of a shared library of [`PLATFORM`]: ELF on Linux, Mach-O on macOS (either
/// byte order, 32 or 64 bits, or universal), PE ("MZ") on Windows.
fn library_magics() -> (&'static str, &'static [&'static [u8]]) {
    if cfg!(target_os = "windows") {
        ("PE", &[b"MZ"])
    } else if cfg!(target_os = "macos") {
        (
            "Mach-O",
            &[
                b"\xfe\xed\xfa\xce",
                b"\xfe\xed\xfa\xcf",
                b"\xce\xfa\xed\xfe",
                b"\xcf\xfa\xed\xfe",
                b"\xca\xfe\xba\xbe",
            ],
        )
    } else {
        ("ELF", &[b"\x7fELF"])
    }
}

/// Refuses what cannot be the FMU's library before a byte of it is copied: a directory, a
/// device, a fifo or a socket (said as such), or a file that does not start as a shared library
/// of the platform does (the ELF header's magic on Linux). `flag` starts the message
/// (`--library `, or nothing for the library beside the binary).
fn check_library(path: &Path, flag: &str) -> Result<(), Failure> {
    let shown = clip(&path.display().to_string()).into_owned();
    let refuse = |what: String| {
        Failure::Input(anyhow!(
            "{flag}{shown}: {what}, not a shared library (give the amfc-fmi library, built with `cargo build --release -p amfc-fmi`)"
        ))
    };
    let meta = std::fs::metadata(path).map_err(|e| refuse(format!("cannot be read ({e})")))?;
    let kind = meta.file_type();
    if kind.is_dir() {
        return Err(refuse("a directory".into()));
    }
    if !kind.is_file() {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            let what = if kind.is_char_device() {
                "a character device"
            } else if kind.is_block_device() {
                "a block device"
            } else if kind.is_fifo() {
                "a fifo"
            } else if kind.is_socket() {
                "a socket"
            } else {
                "not a regular file"
            };
            return Err(refuse(what.into()));
        }
        #[cfg(not(unix))]
        return Err(refuse("not a regular file".into()));
    }
    let mut head = [0u8; 4];
    let n = std::fs::File::open(path)
        .and_then(|mut f| {
            use std::io::Read;
            f.read(&mut head)
        })
        .map_err(|e| refuse(format!("cannot be read ({e})")))?;
    let head = &head[..n];
    let (format, magics) = library_magics();
    if magics.iter().any(|m| head.starts_with(m)) {
        return Ok(());
    }
    let bytes: Vec<String> = head.iter().map(|b| format!("{b:02x}")).collect();
    let expected: Vec<String> = magics[0].iter().map(|b| format!("{b:02x}")).collect();
    Err(refuse(format!(
        "a file that does not start with the {format} header ({}; got {})",
        expected.join(" "),
        if bytes.is_empty() {
            "an empty file".to_string()
        } else {
            bytes.join(" ")
        }
    )))
}

/// Writes the FMU archive into `file`: the model description, the library under
/// `binaries/<platform>/`, and the resources. Entries are deflated, dated 1980-01-01 (the zip
/// format's epoch, so the same inputs give the same bytes), and the library is executable.
fn write_archive(file: std::fs::File, export: &Export, binary: &[u8]) -> anyhow::Result<()> {
    let (platform, extension) = PLATFORM;
    let text = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let dirs = SimpleFileOptions::default().unix_permissions(0o755);
    let mut zip = zip::ZipWriter::new(file);
    zip.start_file("modelDescription.xml", text)?;
    zip.write_all(export.model_description().as_bytes())?;
    zip.add_directory("binaries/", dirs)?;
    zip.add_directory(format!("binaries/{platform}/"), dirs)?;
    zip.start_file(
        format!(
            "binaries/{platform}/{}.{extension}",
            export.model_identifier()
        ),
        text.unix_permissions(0o755),
    )?;
    zip.write_all(binary)?;
    zip.add_directory("resources/", dirs)?;
    for (name, contents) in export.resources() {
        zip.start_file(format!("resources/{name}"), text)?;
        zip.write_all(contents.as_bytes())?;
    }
    let file = zip.finish()?;
    file.sync_all()?;
    Ok(())
}
