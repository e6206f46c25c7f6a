//! What one FMU is: a scenario, a [`Part`] of it and, for the parts that hold one, a controller
//! kind ([`Export`]); the two resource files that carry it inside the FMU
//! (`resources/scenario.toml`, written by `Scenario::to_toml` so every default is explicit, and
//! `resources/part.toml`); its GUID and model identifier; and the resource location URI that
//! `fmi2Instantiate` is given ([`resource_dir`]).
//!
//! The library reads the resources at `fmi2Instantiate` and checks the GUID the master passes
//! against the one the resources give, so an FMU whose model description and resources disagree
//! (or a master that mixes two FMUs) is refused.

use std::path::{Path, PathBuf};

use amfc_core::scenario::{ControllerKind, Scenario};
use amfc_core::sim::Sampling;
use serde::{Deserialize, Serialize};

use crate::description::{model_description, model_variables};
use crate::error::{Error, Result};
use crate::parts::PartModel;
use crate::variables::VariableTable;

/// The scenario file inside the FMU's `resources/`.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// The part file inside the FMU's `resources/`.
pub const PART_FILE: &str = "part.toml";

/// Which model of a scenario an FMU is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Part {
    /// The servo alone: input `i_ma`, outputs the plant's signals.
    Plant,
    /// A discrete controller alone: inputs `r_m_per_s`, `v_m_per_s`, `a_m_per_s2`, output `i_ma`.
    Controller,
    /// The closed loop of the sampled run: no inputs, the CSV's columns as outputs.
    Loop,
}

impl Part {
    /// Every part, in the order of messages.
    pub const ALL: [Part; 3] = [Part::Plant, Part::Controller, Part::Loop];

    /// `plant`, `controller` or `loop`.
    pub fn name(self) -> &'static str {
        match self {
            Part::Plant => "plant",
            Part::Controller => "controller",
            Part::Loop => "loop",
        }
    }

    /// True for the parts that hold a controller.
    pub fn holds_controller(self) -> bool {
        !matches!(self, Part::Plant)
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Part {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Part::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                Error::Part(format!(
                    "unknown part {s:?}; expected plant, controller or loop"
                ))
            })
    }
}

/// The controllers an FMU can hold.
pub const CONTROLLERS: [ControllerKind; 3] = [
    ControllerKind::Amfc,
    ControllerKind::Hgmfc,
    ControllerKind::Pid,
];

/// The `controllers` an FMU's scenario compares: what the part holds, its controller (the
/// model alone for the plant). `amfc fmu` loads the scenario with them, so a part is validated
/// for what it contains only, as a sweep's cases are: the plant and a PID need no valid AMFC
/// design. The FMU's `resources/scenario.toml` lists them.
pub fn part_controllers(part: Part, controller: Option<ControllerKind>) -> Vec<ControllerKind> {
    match (part, controller) {
        (Part::Plant, _) | (_, None) => vec![ControllerKind::Model],
        (_, Some(kind)) => vec![kind],
    }
}

/// `resources/part.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    /// `plant`, `controller` or `loop`.
    part: String,
    /// `amfc`, `hgmfc` or `pid`; absent for the plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    controller: Option<String>,
}

/// One FMU's content: the scenario (validated), the part and its controller, and the two
/// resource texts they are carried in.
#[derive(Debug, Clone)]
pub struct Export {
    scenario: Scenario,
    part: Part,
    controller: Option<ControllerKind>,
    scenario_toml: String,
    part_toml: String,
}

impl Export {
    /// The FMU of `part` of `scenario` with `controller` (required for the controller and the
    /// loop, one of [`CONTROLLERS`]; none for the plant). The part is built once, so a scenario
    /// whose part cannot be built (say, an AMFC design that fails) is refused here, at export.
    pub fn new(scenario: Scenario, part: Part, controller: Option<ControllerKind>) -> Result<Self> {
        let scenario_toml = scenario.to_toml();
        Self::from_parts(scenario, scenario_toml, part, controller)
    }

    fn from_parts(
        scenario: Scenario,
        scenario_toml: String,
        part: Part,
        controller: Option<ControllerKind>,
    ) -> Result<Self> {
        match (part.holds_controller(), controller) {
            (true, None) => {
                return Err(Error::Part(format!(
                    "the {part} part holds a controller: name one of amfc, hgmfc, pid"
                )))
            }
            (false, Some(kind)) => {
                return Err(Error::Part(format!(
                    "the plant part holds no controller (got {kind})"
                )))
            }
            (true, Some(kind)) if !CONTROLLERS.contains(&kind) => {
                return Err(Error::Part(format!(
                    "an FMU holds the amfc, hgmfc or pid controller (got {kind})"
                )))
            }
            _ => {}
        }
        if part == Part::Loop && scenario.timing().sampling == Sampling::PerStage {
            // The loop FMU samples the discrete controller, held over its period: it cannot be
            // the run that recomputes u in every RK4 stage (`amfc run` of this scenario).
            return Err(Error::Part(
                "simulation.sampling = \"per_stage\" needs a controller in continuous form; the loop FMU runs the discrete controller, held over its period, as amfc realtime does (use \"held\")".into(),
            ));
        }
        PartModel::build(&scenario, part, controller, !scenario.is_ideal_loop())?;
        let file = PartFile {
            part: part.name().into(),
            controller: controller.map(|k| k.name().into()),
        };
        let part_toml = format!(
            "# The part of the scenario this FMU is (written by `amfc fmu`).\n{}",
            toml::to_string(&file).unwrap_or_default()
        );
        Ok(Export {
            scenario,
            part,
            controller,
            scenario_toml,
            part_toml,
        })
    }

    /// The FMU whose resources are in the directory `dir` (`<fmu>/resources`).
    pub fn from_resources(dir: &Path) -> Result<Self> {
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read_to_string(&path).map_err(|e| Error::Resource {
                path: path.display().to_string(),
                message: e.to_string(),
            })
        };
        let scenario_toml = read(SCENARIO_FILE)?;
        let part_text = read(PART_FILE)?;
        let origin = dir.join(SCENARIO_FILE).display().to_string();
        let scenario = Scenario::parse(&scenario_toml, "scenario", &[])
            .map_err(|e| Error::Scenario(amfc_core::scenario::describe_error(&origin, &e)))?;
        let file: PartFile = toml::from_str(&part_text).map_err(|e| Error::Resource {
            path: dir.join(PART_FILE).display().to_string(),
            message: e.message().to_string(),
        })?;
        let part: Part = file.part.parse()?;
        let controller = file
            .controller
            .map(|c| c.parse::<ControllerKind>())
            .transpose()?;
        let mut export = Self::from_parts(scenario, scenario_toml, part, controller)?;
        // The GUID hashes the texts as shipped, not as written again.
        export.part_toml = part_text;
        Ok(export)
    }

    /// The scenario as exported (`--set` applied at export).
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The part.
    pub fn part(&self) -> Part {
        self.part
    }

    /// The controller (none for the plant).
    pub fn controller(&self) -> Option<ControllerKind> {
        self.controller
    }

    /// True when the exported scenario is a real loop (a `[valve]` with spool dynamics or
    /// `[sensor]`s other than the ideal: `!Scenario::is_ideal_loop`). It fixes the FMU's
    /// structure: the plant's and the loop's extra outputs, and the plant's sensors sampled at
    /// the controller instants; parameters set later do not change it.
    pub fn real_loop(&self) -> bool {
        !self.scenario.is_ideal_loop()
    }

    /// The resource files: (`resources/` file name, contents).
    pub fn resources(&self) -> [(&'static str, &str); 2] {
        [
            (SCENARIO_FILE, &self.scenario_toml),
            (PART_FILE, &self.part_toml),
        ]
    }

    /// The GUID: a 128-bit FNV-1a hash of this crate's version, the scenario text, the part
    /// text and the variables as the model description lists them, as
    /// `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`. It changes when the scenario, the part or the
    /// controller does; and a library that would map value references differently from the
    /// model description (another build of amfc) computes another GUID and refuses to
    /// instantiate.
    pub fn guid(&self) -> String {
        let variables = model_variables(&self.variables());
        let mut h = Fnv1a128::new();
        for text in [
            env!("CARGO_PKG_VERSION"),
            "\0",
            &self.scenario_toml,
            "\0",
            &self.part_toml,
            "\0",
            &variables,
        ] {
            h.write(text.as_bytes());
        }
        let x = h.finish();
        let hex = format!("{x:032x}");
        format!(
            "{{{}-{}-{}-{}-{}}}",
            &hex[0..8],
            &hex[8..12],
            &hex[12..16],
            &hex[16..20],
            &hex[20..32]
        )
    }

    /// `amfc_<scenario>_<part>[_<controller>]`, made a C identifier (every character that is not
    /// an ASCII letter, digit or `_` becomes `_`): the FMU's model identifier and the name of its
    /// library, `binaries/linux64/<modelIdentifier>.so`.
    pub fn model_identifier(&self) -> String {
        let mut id = format!("amfc_{}_{}", self.scenario.name(), self.part.name());
        if let Some(kind) = self.controller {
            id.push('_');
            id.push_str(kind.name());
        }
        id.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// The variable table of this FMU.
    pub fn variables(&self) -> VariableTable {
        VariableTable::new(self)
    }

    /// `modelDescription.xml`.
    pub fn model_description(&self) -> String {
        model_description(self, &self.variables())
    }
}

/// FNV-1a, 128 bits: a hash whose output is fixed by its definition (std's hashers are not).
struct Fnv1a128(u128);

impl Fnv1a128 {
    const OFFSET: u128 = 0x6c62_272e_07bb_0142_62b8_2175_6295_c58d;
    const PRIME: u128 = 0x0000_0000_0100_0000_0000_0000_0000_013b;

    fn new() -> Self {
        Fnv1a128(Self::OFFSET)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u128::from(b);
            self.0 = self.0.wrapping_mul(Self::PRIME);
        }
    }

    fn finish(&self) -> u128 {
        self.0
    }
}

/// The directory of a resource location URI as `fmi2Instantiate` gets it: `file:///abs/path`,
/// `file://localhost/abs/path` or `file:/abs/path`, percent-encoded (`%20` is a space).
pub fn resource_dir(uri: &str) -> Result<PathBuf> {
    let bad = |why: &str| Error::ResourceLocation {
        uri: uri.to_string(),
        message: why.to_string(),
    };
    let rest = match uri.get(..5) {
        Some(scheme) if scheme.eq_ignore_ascii_case("file:") => &uri[5..],
        _ => return Err(bad("only file: URIs are supported")),
    };
    let path = if let Some(p) = rest.strip_prefix("//localhost/") {
        format!("/{p}")
    } else if let Some(p) = rest.strip_prefix("///") {
        format!("/{p}")
    } else if rest.starts_with("//") {
        return Err(bad("a file: URI on another host is not supported"));
    } else if rest.starts_with('/') {
        rest.to_string()
    } else {
        return Err(bad("the path must be absolute"));
    };
    let bytes =
        percent_decode(&path).ok_or_else(|| bad("a '%' is not followed by two hex digits"))?;
    path_from_bytes(bytes).ok_or_else(|| bad("the path is not valid UTF-8"))
}

fn percent_decode(s: &str) -> Option<Vec<u8>> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    Some(out)
}

#[cfg(unix)]
fn path_from_bytes(bytes: Vec<u8>) -> Option<PathBuf> {
    use std::os::unix::ffi::OsStringExt;
    Some(PathBuf::from(std::ffi::OsString::from_vec(bytes)))
}

#[cfg(not(unix))]
fn path_from_bytes(bytes: Vec<u8>) -> Option<PathBuf> {
    // Windows: file:///C:/dir gives /C:/dir; drop the slash before the drive.
    let s = String::from_utf8(bytes).ok()?;
    let s = match s.as_bytes() {
        [b'/', _, b':', ..] => s[1..].to_string(),
        _ => s,
    };
    Some(PathBuf::from(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use amfc_core::scenario::Override;

    const FIG4A: &str = include_str!("../../../scenarios/fig4a.toml");

    fn fig4a(sets: &[&str]) -> Scenario {
        let o: Vec<Override> = sets.iter().map(|s| Override::parse(s).unwrap()).collect();
        Scenario::parse(FIG4A, "fig4a", &o).unwrap()
    }

    #[test]
    fn the_guid_follows_the_scenario_the_part_and_the_controller() {
        let guid = |sets: &[&str], part, kind| Export::new(fig4a(sets), part, kind).unwrap().guid();
        let base = guid(&[], Part::Loop, Some(ControllerKind::Amfc));
        assert_eq!(base, guid(&[], Part::Loop, Some(ControllerKind::Amfc)));
        assert_eq!(base.len(), 38);
        assert!(base.starts_with('{') && base.ends_with('}'));
        for other in [
            guid(
                &["plant.mass_kg=60"],
                Part::Loop,
                Some(ControllerKind::Amfc),
            ),
            guid(&[], Part::Loop, Some(ControllerKind::Pid)),
            guid(&[], Part::Controller, Some(ControllerKind::Amfc)),
            guid(&[], Part::Plant, None),
        ] {
            assert_ne!(base, other);
        }
    }

    #[test]
    fn resources_round_trip_and_parts_are_checked() {
        let export = Export::new(
            fig4a(&["name=\"my.servo-2\""]),
            Part::Controller,
            Some(ControllerKind::Hgmfc),
        )
        .unwrap();
        assert_eq!(
            export.model_identifier(),
            "amfc_my_servo_2_controller_hgmfc"
        );
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in export.resources() {
            std::fs::write(dir.path().join(name), text).unwrap();
        }
        let back = Export::from_resources(dir.path()).unwrap();
        assert_eq!(back.guid(), export.guid());
        assert_eq!(back.part(), Part::Controller);
        assert_eq!(back.controller(), Some(ControllerKind::Hgmfc));
        assert_eq!(back.model_description(), export.model_description());
        std::fs::write(dir.path().join(PART_FILE), "part = \"loop\"\n").unwrap();
        let err = Export::from_resources(dir.path()).unwrap_err().to_string();
        assert_eq!(
            err,
            "the loop part holds a controller: name one of amfc, hgmfc, pid"
        );
        std::fs::write(dir.path().join(SCENARIO_FILE), "[plant]\nmass_kg = -1\n").unwrap();
        let err = Export::from_resources(dir.path()).unwrap_err().to_string();
        assert!(err.contains("scenario.toml: plant: missing field"), "{err}");
        let err = Export::from_resources(&dir.path().join("missing"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing/scenario.toml: "), "{err}");
        for (part, kind, message) in [
            (
                Part::Plant,
                Some(ControllerKind::Pid),
                "the plant part holds no controller (got pid)",
            ),
            (
                Part::Loop,
                Some(ControllerKind::OpenLoop),
                "an FMU holds the amfc, hgmfc or pid controller (got open_loop)",
            ),
        ] {
            assert_eq!(
                Export::new(fig4a(&[]), part, kind).unwrap_err().to_string(),
                message
            );
        }
        // A scenario that compares no AMFC validates without its design; the AMFC part's export
        // builds it, and refuses it.
        let err = Export::new(
            fig4a(&["controllers=[\"pid\"]", "amfc.z2_max=0.001"]),
            Part::Loop,
            Some(ControllerKind::Amfc),
        )
        .unwrap_err();
        assert!(matches!(err, Error::Core(_)), "{err}");
        assert!(
            err.to_string()
                .starts_with("amfc.z2_max = 0.001 must be >= Z2min"),
            "{err}"
        );
    }

    /// Issue 27, item 3: the loop FMU of a per_stage scenario would not be its `amfc run` (the
    /// FMU holds u over the period), so it is refused; the plant and the controller parts
    /// compare only what they hold.
    #[test]
    fn a_per_stage_loop_is_refused_and_parts_compare_what_they_hold() {
        let per_stage = fig4a(&["simulation.sampling=per_stage"]);
        for kind in CONTROLLERS {
            assert_eq!(
                Export::new(per_stage.clone(), Part::Loop, Some(kind))
                    .unwrap_err()
                    .to_string(),
                "simulation.sampling = \"per_stage\" needs a controller in continuous form; the loop FMU runs the discrete controller, held over its period, as amfc realtime does (use \"held\")"
            );
        }
        Export::new(per_stage.clone(), Part::Plant, None).unwrap();
        Export::new(per_stage, Part::Controller, Some(ControllerKind::Pid)).unwrap();
        assert_eq!(part_controllers(Part::Plant, None), [ControllerKind::Model]);
        assert_eq!(
            part_controllers(Part::Controller, Some(ControllerKind::Pid)),
            [ControllerKind::Pid]
        );
        assert_eq!(
            part_controllers(Part::Loop, Some(ControllerKind::Hgmfc)),
            [ControllerKind::Hgmfc]
        );
    }

    #[test]
    fn a_real_loop_exports_every_part() {
        let text = include_str!("../../../scenarios/fig4a_real.toml");
        let real = Scenario::parse(text, "fig4a_real", &[]).unwrap();
        let mut guids = Vec::new();
        for (part, kind) in [
            (Part::Plant, None),
            (Part::Controller, Some(ControllerKind::Amfc)),
            (Part::Loop, Some(ControllerKind::Amfc)),
            (Part::Loop, Some(ControllerKind::Pid)),
        ] {
            let export = Export::new(real.clone(), part, kind).unwrap();
            assert!(export.real_loop());
            guids.push(export.guid());
        }
        guids.push(Export::new(fig4a(&[]), Part::Plant, None).unwrap().guid());
        guids.sort();
        guids.dedup();
        assert_eq!(guids.len(), 5);
        assert!(!Export::new(fig4a(&[]), Part::Plant, None)
            .unwrap()
            .real_loop());
    }

    #[test]
    fn resource_uris_give_their_directory() {
        for (uri, dir) in [
            ("file:///tmp/fmu/resources", "/tmp/fmu/resources"),
            ("file:///tmp/a%20b/resources/", "/tmp/a b/resources/"),
            ("file:/tmp/fmu/resources", "/tmp/fmu/resources"),
            ("FILE://localhost/tmp/x", "/tmp/x"),
        ] {
            assert_eq!(resource_dir(uri).unwrap(), PathBuf::from(dir), "{uri}");
        }
        for uri in [
            "http://x/y",
            "file://server/share",
            "file:relative",
            "file:///a%2",
            "file:///a%zz",
            "",
        ] {
            assert!(resource_dir(uri).is_err(), "{uri}");
        }
    }

    #[test]
    fn fnv1a_128_matches_its_published_vectors() {
        let hash = |s: &str| {
            let mut h = Fnv1a128::new();
            h.write(s.as_bytes());
            h.finish()
        };
        assert_eq!(hash(""), Fnv1a128::OFFSET);
        assert_eq!(hash("a"), 0xd228_cb69_6f1a_8caf_7891_2b70_4e4a_8964);
    }
}
