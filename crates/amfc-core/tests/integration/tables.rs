//! Commands and loads from tables (docs/model.md §1) and the metrics of any command (§9):
//!
//! - a table equal to a step (at 0, or later, as a jump) gives the step's run bit for bit, inline
//!   and from a CSV file, in the ideal loop and in a sampled real loop; a constant coefficient
//!   table is the power law's run, a zero external force none at all;
//! - an external force enters eqn 3: a constant F_ext lowers the AMFC's final velocity as the
//!   linearised plant says, and the operating point carries it;
//! - the sine metrics of the reference model's own run are |H(j w)| and arg H(j w) of eqn 12;
//! - rms and max |r - v| over t >= T/2 agree with the recorded samples;
//! - every bad table is refused with its key (or file, line and column), bound and value.

use std::path::Path;

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::plant::PlantState;
use amfc_core::scenario::{describe_error, ControllerKind, Override, Scenario};

use crate::paper::load_text;

fn overrides(list: &[&str]) -> Vec<Override> {
    list.iter().map(|s| Override::parse(s).unwrap()).collect()
}

fn scenario(name: &str, list: &[&str]) -> Scenario {
    Scenario::parse(&load_text(name), name, &overrides(list)).unwrap()
}

fn record(s: &Scenario, kind: ControllerKind) -> (Vec<Sample>, amfc_core::metrics::Metrics) {
    let mut rec = MemoryRecorder::new();
    let r = s.simulate(kind, &mut rec).unwrap();
    (rec.samples, r.metrics)
}

fn bits(samples: &[Sample]) -> Vec<[u64; 12]> {
    samples
        .iter()
        .map(|s| s.all_values().map(f64::to_bits))
        .collect()
}

/// A fresh directory under the target directory's temp space.
fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("amfc-tables-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn assert_same_runs(a: &Scenario, b: &Scenario, what: &str) {
    for &kind in a.controllers() {
        let (sa, ma) = record(a, kind);
        let (sb, mb) = record(b, kind);
        assert_eq!(bits(&sa), bits(&sb), "{what}: {kind}");
        // The metrics that apply to both are the same numbers.
        assert_eq!(ma.ise.to_bits(), mb.ise.to_bits(), "{what}: {kind}");
        assert_eq!(
            ma.rms_error_m_per_s.to_bits(),
            mb.rms_error_m_per_s.to_bits()
        );
    }
}

#[test]
fn a_table_equal_to_a_step_gives_the_steps_run_bit_for_bit() {
    let step = scenario("fig4a", &[]);
    let inline = scenario(
        "fig4a",
        &["reference={kind=\"table\", times_s=[0.0, 0.2], values_m_per_s=[0.015, 0.015]}"],
    );
    assert_same_runs(&step, &inline, "step at 0");

    // A later step is a jump: a repeated time.
    let late = scenario("fig4a", &["reference.start_s=0.05"]);
    let jump = scenario(
        "fig4a",
        &["reference={kind=\"table\", times_s=[0.0, 0.05, 0.05, 0.2], values_m_per_s=[0.0, 0.0, 0.015, 0.015]}"],
    );
    assert_same_runs(&late, &jump, "step at 0.05 s");

    // The same table from a CSV file, relative to the scenario's directory.
    let dir = temp_dir("step");
    std::fs::write(
        dir.join("step.csv"),
        "t_s,r_m_per_s\n0,0\n0.05,0\n0.05,0.015\n0.2,0.015\n",
    )
    .unwrap();
    let text = load_text("fig4a").replace(
        "kind = \"step\"\nvelocity_m_per_s = 0.015",
        "kind = \"table\"\nfile = \"step.csv\"",
    );
    let from_file = Scenario::parse_in(&text, "fig4a", &[], Some(&dir)).unwrap();
    assert_same_runs(&late, &from_file, "step from a file");
    // Its TOML holds the points, so it stands alone.
    let written = from_file.to_toml();
    assert!(
        written.contains("times_s = [0.0, 0.05, 0.05, 0.2]"),
        "{written}"
    );
    assert!(!written.contains("step.csv"), "{written}");
    let again = Scenario::from_toml_str(&written).unwrap();
    assert_eq!(again.reference(), from_file.reference());
    assert_eq!(again.to_toml(), written);
    std::fs::remove_dir_all(&dir).ok();

    // In a sampled real loop as well.
    let real = [
        "sensor.delay_s=5e-5",
        "valve.model=\"first_order\"",
        "valve.time_constant_s=2e-3",
    ];
    let mut with_table = real.to_vec();
    with_table
        .push("reference={kind=\"table\", times_s=[0.0, 0.2], values_m_per_s=[0.015, 0.015]}");
    assert_same_runs(
        &scenario("fig4a", &real),
        &scenario("fig4a", &with_table),
        "real loop",
    );

    // Step metrics exist for the step, not for the table; the others are equal.
    let (_, m_step) = record(&step, ControllerKind::Amfc);
    let (_, m_table) = record(&inline, ControllerKind::Amfc);
    assert!(m_step.rise_time_ms.is_some() && m_step.ss_error_pct.is_some());
    assert_eq!(m_table.rise_time_ms, None);
    assert_eq!(m_table.ss_error_pct, None);
    assert_eq!(m_table.overshoot_pct, None);
    assert_eq!(m_table.settling_time_ms, None);
    assert_eq!(m_table.gain_db, None);
    assert_eq!(m_step.ripple_pct, m_table.ripple_pct);
}

#[test]
fn a_constant_coefficient_table_is_the_power_law_and_a_zero_force_is_none() {
    let paper = scenario("fig4a", &[]);
    let table = scenario(
        "fig4a",
        &["load={kind=\"table\", times_s=[0.0, 1.0], coefficients=[4.9e6, 4.9e6]}"],
    );
    assert_same_runs(&paper, &table, "coefficient table");
    let zero = scenario(
        "fig4a",
        &["load.external_force={times_s=[0.0, 1.0], values_n=[0.0, 0.0]}"],
    );
    assert_same_runs(&paper, &zero, "zero external force");
    // The unchanged scenario's TOML has neither key.
    let text = paper.to_toml();
    assert!(!text.contains("external_force") && !text.contains("kind = \"power_law\""));
    assert!(zero.to_toml().contains("[load.external_force]"));
    // A coefficient table that varies like Fig. 5's sinusoid runs it closely.
    let fig5 = scenario("fig5", &[]);
    let times: Vec<String> = (0..=4000).map(|k| format!("{}", k as f64 * 5e-5)).collect();
    let values: Vec<String> = (0..=4000)
        .map(|k| {
            let t = k as f64 * 5e-5;
            format!(
                "{}",
                4.9e6 + 0.98e6 * (2.0 * std::f64::consts::PI * 20.0 * t).sin()
            )
        })
        .collect();
    let sampled = scenario(
        "fig5",
        &[&format!(
            "load={{kind=\"table\", times_s=[{}], coefficients=[{}]}}",
            times.join(","),
            values.join(",")
        )],
    );
    let (a, _) = record(&fig5, ControllerKind::Amfc);
    let (b, _) = record(&sampled, ControllerKind::Amfc);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x.v_m_per_s - y.v_m_per_s).abs())
        .fold(0.0, f64::max);
    // The table is linear between 50 us points: C differs by at most C1 (w dt)^2 / 8 = 0.05 %.
    assert!(worst < 1e-6, "{worst}");
}

#[test]
fn an_external_force_enters_eqn_3_and_the_operating_point() {
    let paper = scenario("fig4a", &[]);
    let pushed = scenario(
        "fig4a",
        &["load.external_force={times_s=[0.0, 0.1, 0.1, 0.2], values_n=[0.0, 0.0, 500.0, 500.0]}"],
    );
    let (a, _) = record(&paper, ControllerKind::Pid);
    let (b, _) = record(&pushed, ControllerKind::Pid);
    // Before 0.1 s nothing differs (the step that ends there sees the force in its last stage);
    // the load step then slows the piston before the PID recovers.
    let k = 2000;
    assert_eq!(bits(&a[..k]), bits(&b[..k]));
    let dip = (k..a.len())
        .map(|j| a[j].v_m_per_s - b[j].v_m_per_s)
        .fold(0.0, f64::max);
    assert!(dip > 1e-4, "{dip}");
    // From 0.1 s on, eqn 3 holds F_ext: at the same state the acceleration is lower by F_ext / M.
    let m = paper.servo().params.mass_kg;
    let x = PlantState {
        v_m_per_s: b[k].v_m_per_s,
        p_l_pa: b[k].p_l_pa,
    };
    let t = b[k].t_s;
    let without = paper.servo().acceleration_m_per_s2(t, x);
    let with = pushed.servo().acceleration_m_per_s2(t, x);
    assert_eq!(with.to_bits(), b[k].a_m_per_s2.to_bits());
    assert!(
        (without - with - 500.0 / m).abs() < 1e-9 * (500.0 / m),
        "{without} {with}"
    );
    // The recorded F_l is the load's, without F_ext.
    let f_l = paper.servo().load.force_n(t, x.v_m_per_s);
    assert_eq!(f_l.to_bits(), b[k].f_load_n.to_bits());
    // The operating point holds the extra force: P_l* rises by F_ext / A.
    let p0 = paper.linearize(0.015).unwrap().point.p_l_pa;
    let p1 = pushed.linearize(0.015).unwrap().point.p_l_pa;
    let area = paper.servo().params.piston_area_m2;
    assert!(
        (p1 - p0 - 500.0 / area).abs() < 1e-6 * p1.abs(),
        "{p0} {p1}"
    );
}

#[test]
fn the_sine_metrics_of_the_model_are_eqn_12_in_closed_form() {
    let (w_m, z_m) = (165.44f64, 0.72);
    for f in [2.0, 7.3, 26.3, 50.0, 120.0] {
        let s = scenario(
            "fig4a",
            &[
                "controllers=[\"model\"]",
                "simulation.duration_s=1.0",
                &format!(
                    "reference={{kind=\"sine\", offset_m_per_s=0.015, amplitude_m_per_s=0.005, frequency_hz={f}}}"
                ),
            ],
        );
        let (_, m) = record(&s, ControllerKind::Model);
        let w = 2.0 * std::f64::consts::PI * f;
        let (re, im) = (w_m * w_m - w * w, 2.0 * z_m * w_m * w);
        let gain_db = 20.0 * (w_m * w_m / re.hypot(im)).log10();
        let phase_deg = -im.atan2(re).to_degrees();
        let g = m.gain_db.unwrap();
        let p = m.phase_deg.unwrap();
        assert!(
            (g - gain_db).abs() < 1e-4,
            "{f} Hz: gain {g} dB, eqn 12 {gain_db}"
        );
        assert!(
            (p - phase_deg).abs() < 1e-3,
            "{f} Hz: phase {p}, eqn 12 {phase_deg}"
        );
        // No step-response metric for a sine.
        assert_eq!(m.rise_time_ms, None);
        assert_eq!(m.ss_error_pct, None);
        assert_eq!(m.overshoot_pct, None);
        assert_eq!(m.settling_time_ms, None);
    }
    // Not one whole period in the last half: no gain or phase.
    let short = scenario(
        "fig4a",
        &["reference={kind=\"sine\", offset_m_per_s=0.015, amplitude_m_per_s=0.005, frequency_hz=9.0}"],
    );
    let (_, m) = record(&short, ControllerKind::Model);
    assert_eq!((m.gain_db, m.phase_deg), (None, None));
    // A step has none either, and keeps its step metrics.
    let (_, m) = record(&scenario("fig4a", &[]), ControllerKind::Amfc);
    assert_eq!(m.gain_db, None);
    assert!(m.overshoot_pct.is_some());
}

#[test]
fn rms_and_max_error_are_over_the_last_half_of_the_samples() {
    let s = scenario("fig5", &[]);
    for &kind in s.controllers() {
        let (samples, m) = record(&s, kind);
        let n = samples.len() - 1;
        let tail: Vec<f64> = samples
            .iter()
            .filter(|x| x.t_s >= 0.1 - 1e-12)
            .map(|x| x.r_m_per_s - x.v_m_per_s)
            .collect();
        assert_eq!(tail.len(), n / 2 + 1);
        let rms = (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt();
        let max = tail.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        assert!(
            (m.rms_error_m_per_s - rms).abs() <= 1e-12 * rms.max(1e-12),
            "{kind}"
        );
        assert_eq!(m.max_abs_error_m_per_s, max, "{kind}");
    }
}

/// The message of a scenario that does not validate, as the CLI prints it.
fn error(list: &[&str], base_dir: Option<&Path>) -> String {
    let e =
        Scenario::parse_in(&load_text("fig4a"), "fig4a", &overrides(list), base_dir).unwrap_err();
    describe_error("s.toml", &e)
}

#[test]
fn bad_tables_are_refused_with_key_file_line_column_bound_and_value() {
    let t = |body: &str| format!("reference={{kind=\"table\", {body}}}");
    for (list, expect) in [
        (
            vec![t("times_s=[0.0, 0.1, 0.2], values_m_per_s=[1.0, 2.0]")],
            "s.toml: reference.values_m_per_s: has 2 values but reference.times_s has 3; a table needs one value per time",
        ),
        (
            vec![t("times_s=[0.0], values_m_per_s=[0.015]")],
            "s.toml: reference.times_s: a table needs at least two points (got 1)",
        ),
        (
            vec![t("times_s=[0.0, nan], values_m_per_s=[0.015, 0.015]")],
            "s.toml: reference.times_s[1] must be finite (got NaN)",
        ),
        (
            vec![t("times_s=[0.0, 0.2, 0.1], values_m_per_s=[0.0, 0.015, 0.015]")],
            "s.toml: reference.times_s[2] must be >= reference.times_s[1] = 0.2 (times must not decrease; a repeated time is a jump) (got 0.1)",
        ),
        (
            vec![t("times_s=[0.0, 0.2], values_m_per_s=[0.015, 0.0]")],
            "s.toml: reference.values_m_per_s[1] must be at least 1e-9 m/s in magnitude: a table's last value is the nominal r (the metrics are of y = v / r) (got 0)",
        ),
        (
            vec![t("times_s=[0.0, 0.2]")],
            "s.toml: reference.values_m_per_s: missing, and a table reference needs it with reference.times_s",
        ),
        (
            vec![t("")],
            "s.toml: reference.times_s: missing, and a table reference needs it and reference.values_m_per_s (or reference.file, a CSV file)",
        ),
        (
            vec![t("file=\"p.csv\", times_s=[0.0, 0.2], values_m_per_s=[1.0, 1.0]")],
            "s.toml: reference.file: give either reference.file or reference.times_s and reference.values_m_per_s, not both",
        ),
        (
            vec!["reference.times_s=[0.0, 1.0]".to_string()],
            "s.toml: reference.times_s: not used by a step reference",
        ),
        (
            vec!["reference.kind=\"chirp\"".to_string()],
            "s.toml: reference.kind: unknown value \"chirp\"; expected \"step\", \"ramp\", \"sine\" or \"table\"",
        ),
        (
            vec!["load.kind=\"table\"".to_string()],
            "s.toml: load.coefficient: not used by a table load",
        ),
        (
            vec!["load={kind=\"table\", times_s=[0.0, 1.0], coefficients=[1.0, -1.0]}".to_string()],
            "s.toml: load.coefficients[1] must be >= 0 (the load opposes the motion) (got -1)",
        ),
        (
            vec!["load={kind=\"cubic\"}".to_string()],
            "s.toml: load.kind: unknown value \"cubic\"; expected \"power_law\" or \"table\"",
        ),
        (
            vec!["load={exponent=2.0}".to_string()],
            "s.toml: load.coefficient: missing, and a power_law load needs it",
        ),
        (
            vec!["load.external_force={times_s=[0.0, 1.0], values_n=[0.0]}".to_string()],
            "s.toml: load.external_force.values_n: has 1 values but load.external_force.times_s has 2; a table needs one value per time",
        ),
        (
            vec!["load.external_force={values=[0.0]}".to_string()],
            "s.toml: load.external_force.values: unknown field `values`, expected one of `times_s`, `values_n`, `file`",
        ),
    ] {
        let list: Vec<&str> = list.iter().map(String::as_str).collect();
        assert_eq!(error(&list, None), expect, "{list:?}");
    }
}

#[test]
fn bad_table_files_name_the_file_the_line_and_the_column() {
    let dir = temp_dir("bad");
    let file = |name: &str, text: &str| std::fs::write(dir.join(name), text).unwrap();
    file("ok.csv", "t_s,r_m_per_s\n0,0.015\n1,0.015\n");
    file("extra.csv", "t_s,r_m_per_s\n0,0.015\n1,0.015,3\n");
    file("short.csv", "t_s,r_m_per_s\n0,0.015\n1\n");
    file("word.csv", "t_s,r_m_per_s\n0,0.015\n\n1,fast\n");
    file("header.csv", "t,r\n0,0.015\n1,0.015\n");
    file("back.csv", "t_s,r_m_per_s\n0,0.015\n1,0.015\n0.5,0.015\n");
    file("force.csv", "t_s,f_n\n0,0\n1,inf\n");
    let shown = |name: &str| dir.join(name).display().to_string();
    let r = |name: &str| format!("reference={{kind=\"table\", file=\"{name}\"}}");
    for (list, expect) in [
        (
            vec![r("extra.csv")],
            format!("s.toml: reference.file: {}, line 3, column 3: an extra column; each row has the 2 columns t_s,r_m_per_s", shown("extra.csv")),
        ),
        (
            vec![r("short.csv")],
            format!("s.toml: reference.file: {}, line 3, column 2 (r_m_per_s): missing; each row has the 2 columns t_s,r_m_per_s", shown("short.csv")),
        ),
        (
            vec![r("word.csv")],
            format!("s.toml: reference.file: {}, line 4, column 2 (r_m_per_s): \"fast\" is not a number", shown("word.csv")),
        ),
        (
            vec![r("header.csv")],
            format!("s.toml: reference.file: {}, line 1, column 1: the header's column 1 must be t_s (got \"t\"); the header must be t_s,r_m_per_s", shown("header.csv")),
        ),
        (
            vec![r("back.csv")],
            format!("s.toml: reference.file: {}, line 4, column 1 (t_s) must be >= 1, the time on line 3 (times must not decrease; a repeated time is a jump) (got 0.5)", shown("back.csv")),
        ),
        (
            vec!["load.external_force={file=\"force.csv\"}".to_string()],
            format!("s.toml: load.external_force.file: {}, line 3, column 2 (f_n) must be finite (got inf)", shown("force.csv")),
        ),
        (
            vec!["load={kind=\"table\", file=\"ok.csv\"}".to_string()],
            format!("s.toml: load.file: {}, line 1, column 2: the header's column 2 must be coefficient (got \"r_m_per_s\"); the header must be t_s,coefficient", shown("ok.csv")),
        ),
    ] {
        let list: Vec<&str> = list.iter().map(String::as_str).collect();
        assert_eq!(error(&list, Some(&dir)), expect, "{list:?}");
    }
    // A missing file, and one over the 10 MiB cap.
    let msg = error(&[&r("nope.csv")], Some(&dir));
    assert!(
        msg.starts_with(&format!(
            "s.toml: reference.file: cannot read {}: ",
            shown("nope.csv")
        )),
        "{msg}"
    );
    let big = std::fs::File::create(dir.join("big.csv")).unwrap();
    big.set_len(amfc_core::files::MAX_INPUT_BYTES + 1).unwrap();
    let msg = error(&[&r("big.csv")], Some(&dir));
    assert_eq!(
        msg,
        format!(
            "s.toml: reference.file: cannot read {}: the table file is larger than 10485760 bytes (10 MiB)",
            shown("big.csv")
        )
    );
    // The file read once is kept: an override of another key does not read it again.
    let ok = Scenario::parse_in(
        &load_text("fig4a"),
        "fig4a",
        &overrides(&[&r("ok.csv")]),
        Some(&dir),
    )
    .unwrap();
    std::fs::remove_file(dir.join("ok.csv")).unwrap();
    let heavier = ok
        .with_overrides(&overrides(&["plant.mass_kg=60"]))
        .unwrap();
    assert_eq!(heavier.reference(), ok.reference());
    assert_eq!(heavier.base_dir(), Some(dir.as_path()));
    std::fs::remove_dir_all(&dir).ok();
}
