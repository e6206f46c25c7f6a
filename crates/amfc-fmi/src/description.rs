//! `modelDescription.xml` (FMI 2.0, co-simulation) from an [`Export`] and its
//! [`VariableTable`]: capabilities, `UnitDefinitions`, log categories, the default experiment
//! from `[simulation]`, the variables, and the model structure.
//!
//! Outputs declare their direct dependencies on inputs: the plant's and the loop's outputs
//! depend on none (they are functions of the state), the controller's current on its three
//! inputs (direct feedthrough), its model outputs on none; the one exception is a real loop's
//! plant `i_spool_ma` with the ideal valve, which is the input `i_ma` (limited). So a master that orders its calls by
//! these dependencies (OMSimulator, Simulink) finds no algebraic loop between plant and
//! controller.

use std::fmt::Write;

use crate::export::{Export, Part};
use crate::log::CATEGORIES;
use crate::variables::{Causality, Role, Signal, VariableTable};
use amfc_core::observe::Column;

/// The text of `modelDescription.xml` for `export`, whose variables are `table`.
pub fn model_description(export: &Export, table: &VariableTable) -> String {
    let s = export.scenario();
    let timing = s.timing();
    let controller = export
        .controller()
        .map_or(String::new(), |k| format!(" with the {k} controller"));
    let what = match export.part() {
        Part::Plant => "the servo (plant) alone".to_string(),
        Part::Controller => format!("the discrete controller alone{controller}"),
        Part::Loop => format!("the closed loop{controller}"),
    };
    let mut description = format!("amfc scenario {}: {what}", s.name());
    if let Some(d) = s.description() {
        description.push_str(&format!(". {d}"));
    }
    let id = export.model_identifier();
    let mut x = String::new();
    // Writing to a String cannot fail: `.ok()` drops the Ok.
    writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#).ok();
    writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" generationTool="amfc {}" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        esc(&id),
        export.guid(),
        esc(&description),
        env!("CARGO_PKG_VERSION")
    ).ok();
    writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>"#,
        esc(&id)
    ).ok();
    let units = table.units();
    if !units.is_empty() {
        writeln!(x, "  <UnitDefinitions>").ok();
        for u in units {
            let mut base = String::new();
            for (name, e) in [
                ("kg", u.kg),
                ("m", u.m),
                ("s", u.s),
                ("A", u.a),
                ("rad", u.rad),
            ] {
                if e != 0 {
                    write!(base, r#" {name}="{e}""#).ok();
                }
            }
            if (u.factor - 1.0).abs() > 0.0 {
                write!(base, r#" factor="{}""#, real(u.factor)).ok();
            }
            writeln!(
                x,
                r#"    <Unit name="{}"><BaseUnit{base}/></Unit>"#,
                esc(u.name)
            )
            .ok();
        }
        writeln!(x, "  </UnitDefinitions>").ok();
    }
    writeln!(x, "  <LogCategories>").ok();
    for c in CATEGORIES {
        writeln!(
            x,
            r#"    <Category name="{}" description="{}"/>"#,
            esc(c.name),
            esc(c.description)
        )
        .ok();
    }
    writeln!(x, "  </LogCategories>").ok();
    writeln!(
        x,
        r#"  <DefaultExperiment startTime="0" stopTime="{}" stepSize="{}"/>"#,
        real(timing.duration_s),
        real(timing.dt_s)
    )
    .ok();
    x.push_str(&model_variables(table));
    // ModelStructure indices are 1-based positions in ModelVariables.
    let index = |vr: u32| vr + 1;
    // The index of each input signal.
    let input_index = |signal: Signal| {
        table
            .iter()
            .find(|v| v.causality == Causality::Input && v.role == Role::Signal(signal))
            .map(|v| index(v.value_reference).to_string())
    };
    let all_inputs: Vec<String> = table
        .iter()
        .filter(|v| v.causality == Causality::Input)
        .map(|v| index(v.value_reference).to_string())
        .collect();
    writeln!(x, "  <ModelStructure>").ok();
    writeln!(x, "    <Outputs>").ok();
    for v in table.iter().filter(|v| v.causality == Causality::Output) {
        let deps = match (export.part(), &v.role) {
            (Part::Controller, Role::Signal(Signal::Column(Column::IMa))) => all_inputs.join(" "),
            // The ideal valve's spool is the current applied: i_ma itself, limited (not the
            // external force f_ext_n).
            (Part::Plant, Role::Signal(Signal::Column(Column::ISpoolMa)))
                if export.scenario().valve().is_ideal() =>
            {
                input_index(Signal::Column(Column::IMa)).unwrap_or_default()
            }
            _ => String::new(),
        };
        writeln!(
            x,
            r#"      <Unknown index="{}" dependencies="{deps}"/>"#,
            index(v.value_reference)
        )
        .ok();
    }
    writeln!(x, "    </Outputs>").ok();
    writeln!(x, "    <InitialUnknowns>").ok();
    for v in table.iter().filter(|v| v.causality == Causality::Output) {
        writeln!(
            x,
            r#"      <Unknown index="{}"/>"#,
            index(v.value_reference)
        )
        .ok();
    }
    writeln!(x, "    </InitialUnknowns>").ok();
    writeln!(x, "  </ModelStructure>").ok();
    writeln!(x, "</fmiModelDescription>").ok();
    x
}

/// The `<ModelVariables>` element of `table`: also hashed into the GUID ([`Export::guid`]), so a
/// library whose table differs from the model description's refuses to instantiate.
pub fn model_variables(table: &VariableTable) -> String {
    let mut x = String::new();
    writeln!(x, "  <ModelVariables>").ok();
    for v in table.iter() {
        write!(
            x,
            r#"    <ScalarVariable name="{}" valueReference="{}" description="{}" causality="{}""#,
            esc(&v.name),
            v.value_reference,
            esc(&v.description),
            v.causality.name()
        )
        .ok();
        x.push_str(match v.causality {
            Causality::Parameter => r#" variability="fixed" initial="exact">"#,
            Causality::Input => r#" variability="continuous">"#,
            Causality::Output => r#" variability="continuous" initial="calculated">"#,
        });
        write!(x, "<Real").ok();
        if let Some(u) = v.unit {
            write!(x, r#" unit="{}""#, esc(u)).ok();
        }
        if let Some(start) = v.start {
            write!(x, r#" start="{}""#, real(start)).ok();
        }
        writeln!(x, "/></ScalarVariable>").ok();
    }
    writeln!(x, "  </ModelVariables>").ok();
    x
}

/// A real as `xs:double` text that reads back to the same f64: the shortest round-trip form,
/// `INF`, `-INF` or `NaN` (the exponent form below 1e-4 and from 1e15 on, as `amfc` prints
/// numbers).
pub fn real(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        if v > 0.0 { "INF" } else { "-INF" }.into()
    } else if v == 0.0 || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `s` escaped for an XML attribute value.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\t' => out.push_str("&#9;"),
            '\r' => out.push_str("&#13;"),
            c if (c as u32) < 0x20 => {}
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // a round trip is exact
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip() {
        for v in [0.0, 53.4, 1.62e-9, 6.86e6, 5e-5, 0.2, 1.0, -2.5e-300, 1e300] {
            let text = real(v);
            assert_eq!(text.parse::<f64>().unwrap(), v, "{text}");
        }
        assert_eq!(real(1.0), "1");
        assert_eq!(real(53.4), "53.4");
        assert_eq!(real(1.62e-9), "1.62e-9");
        assert_eq!(real(f64::INFINITY), "INF");
    }

    #[test]
    fn the_structure_indexes_the_variables_and_every_unit_is_defined() {
        use crate::export::{Export, Part};
        use amfc_core::scenario::{ControllerKind, Scenario};
        let scenario =
            Scenario::from_toml_str(include_str!("../../../scenarios/fig4a.toml")).unwrap();
        let export = Export::new(scenario, Part::Controller, Some(ControllerKind::Pid)).unwrap();
        let xml = export.model_description();
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let vars: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("ScalarVariable"))
            .collect();
        assert_eq!(vars.len(), export.variables().len());
        for (i, v) in vars.iter().enumerate() {
            assert_eq!(v.attribute("valueReference"), Some(i.to_string().as_str()));
        }
        let units: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("Unit"))
            .filter_map(|n| n.attribute("name"))
            .collect();
        for unit in doc.descendants().filter_map(|n| n.attribute("unit")) {
            assert!(units.contains(&unit), "{unit} is not defined");
        }
        let outputs: Vec<(&str, &str)> = doc
            .descendants()
            .find(|n| n.has_tag_name("Outputs"))
            .unwrap()
            .children()
            .filter(|n| n.is_element())
            .map(|n| {
                (
                    n.attribute("index").unwrap(),
                    n.attribute("dependencies").unwrap(),
                )
            })
            .collect();
        // i_ma (index 4) depends on r, v and a (1, 2, 3); the model outputs on no input.
        assert_eq!(outputs, [("4", "1 2 3"), ("5", ""), ("6", "")]);
        let experiment = doc
            .descendants()
            .find(|n| n.has_tag_name("DefaultExperiment"))
            .unwrap();
        assert_eq!(experiment.attribute("stopTime"), Some("0.2"));
        assert_eq!(experiment.attribute("stepSize"), Some("5e-5"));
        assert!(xml.contains(r#"name="pid.kd" valueReference="#));
        assert!(xml.contains(r#"<Real unit="mA.s2/m" start="0.66736"/>"#));
    }

    #[test]
    fn a_real_loops_plant_spool_depends_on_its_current_only_for_the_ideal_valve() {
        use crate::export::{Export, Part};
        use amfc_core::scenario::{Override, Scenario};
        let real = include_str!("../../../scenarios/fig4a_real.toml");
        let fig4a = include_str!("../../../scenarios/fig4a.toml");
        let sensors_only = [
            Override::parse("sensor.delay_s=5e-5").unwrap(),
            Override::parse("sensor.velocity_noise_std_m_per_s=1e-5").unwrap(),
        ];
        // (scenario, the dependencies of the plant's outputs v, a, P_l, F_l, v_meas, a_meas,
        // i_spool: the input i_ma is index 1).
        for (text, overrides, spool) in [(real, &[][..], ""), (fig4a, &sensors_only[..], "1")] {
            let scenario = Scenario::parse(text, "s", overrides).unwrap();
            assert!(!scenario.is_ideal_loop());
            let xml = Export::new(scenario, Part::Plant, None)
                .unwrap()
                .model_description();
            let doc = roxmltree::Document::parse(&xml).unwrap();
            let deps: Vec<&str> = doc
                .descendants()
                .find(|n| n.has_tag_name("Outputs"))
                .unwrap()
                .children()
                .filter(|n| n.is_element())
                .map(|n| n.attribute("dependencies").unwrap())
                .collect();
            assert_eq!(deps, ["", "", "", "", "", "", spool]);
        }
    }

    #[test]
    fn attributes_are_escaped() {
        assert_eq!(
            esc(r#"a<b & "c" 'd'"#),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;"
        );
        assert_eq!(esc("x\u{1}y\nz"), "xy&#10;z");
    }
}
