//! A corpus of broken input: each case must exit 2 with one `error:` line that names the file,
//! the dotted key, the bound and the value, and leave no file in the output directory. A run that
//! fails while running exits 1 and leaves no file either.

use std::path::Path;

use crate::{amfc, arg, files_in, repo, run_cmd};

/// The paper's fig4a scenario text, the base of the broken ones.
fn fig4a() -> String {
    std::fs::read_to_string(repo().join("scenarios/fig4a.toml")).unwrap()
}

/// How a case breaks its scenario.
enum Break {
    /// Replace the first occurrence of the first text (which must be present) by the second.
    Replace(&'static str, &'static str),
    /// Append text to the scenario.
    Append(&'static str),
    /// Keep the file as it is and pass these `--set` arguments.
    Set(&'static [&'static str]),
    /// Give a scenario path that does not exist.
    Missing,
    /// Give a directory as the scenario.
    Directory,
    /// A good scenario, with `--out-dir` under a regular file.
    OutDirUnderFile,
    /// A good scenario, with `--out-dir` an existing regular file.
    OutDirIsFile,
}

struct Case {
    name: &'static str,
    how: Break,
    /// Every one of these must appear in the error message.
    expect: &'static [&'static str],
}

const fn case(name: &'static str, how: Break, expect: &'static [&'static str]) -> Case {
    Case { name, how, expect }
}

use Break::{Append, Directory, Missing, OutDirIsFile, OutDirUnderFile, Replace, Set};

/// `case.toml` is the broken file's name; messages must name it.
const CASES: &[Case] = &[
    case("syntax error", Replace("mass_kg = 53.4", "mass_kg = = 53.4"),
        &["case.toml:13:11: extra `=`, expected nothing"]),
    case("unclosed table header", Replace("[load]", "[load"),
        &["case.toml:18:6: unclosed table, expected `]`"]),
    case("unknown key", Replace("mass_kg = 53.4", "mass_kg = 53.4\nmas_kg = 1"),
        &["case.toml: plant", "unknown field `mas_kg`"]),
    case("unknown table", Append("\n[plantt]\nx = 1\n"),
        &["case.toml:", "unknown field `plantt`"]),
    case("missing key", Replace("mass_kg = 53.4", ""),
        &["case.toml: plant: missing field `mass_kg`"]),
    case("wrong type", Replace("mass_kg = 53.4", "mass_kg = \"heavy\""),
        &["case.toml: plant.mass_kg: invalid type: string \"heavy\", expected f64"]),
    case("NaN mass", Replace("mass_kg = 53.4", "mass_kg = nan"),
        &["case.toml: plant.mass_kg must be finite and > 0 (got NaN)"]),
    case("infinite bulk modulus", Replace("bulk_modulus_pa = 3.43e8", "bulk_modulus_pa = inf"),
        &["case.toml: plant.bulk_modulus_pa must be finite and > 0 (got inf)"]),
    case("zero mass", Replace("mass_kg = 53.4", "mass_kg = 0.0"),
        &["case.toml: plant.mass_kg must be finite and > 0 (got 0)"]),
    case("negative mass", Replace("mass_kg = 53.4", "mass_kg = -53.4"),
        &["case.toml: plant.mass_kg must be finite and > 0 (got -53.4)"]),
    case("negative supply pressure", Set(&["plant.supply_pressure_pa=-6.86e6"]),
        &["case.toml: plant.supply_pressure_pa must be finite and > 0 (got -6860000)"]),
    case("negative leakage", Set(&["plant.leakage_m5_per_n_s=-1e-13"]),
        &["case.toml: plant.leakage_m5_per_n_s must be finite and >= 0 (got -1e-13)"]),
    case("zero dt", Replace("dt_s = 5e-5", "dt_s = 0.0"),
        &["case.toml: simulation.dt_s must be finite and > 0 (got 0)"]),
    case("negative dt", Set(&["simulation.dt_s=-5e-5"]),
        &["case.toml: simulation.dt_s must be finite and > 0 (got -5e-5)"]),
    case("NaN dt", Set(&["simulation.dt_s=nan"]),
        &["case.toml: simulation.dt_s must be finite and > 0 (got NaN)"]),
    case("dt longer than the run", Set(&["simulation.dt_s=0.5"]),
        &["case.toml: simulation.dt_s must be <= simulation.duration_s = 0.2 (got 0.5)"]),
    case("duration not a whole number of steps", Set(&["simulation.dt_s=3e-5"]),
        &["case.toml: simulation.dt_s: duration_s / dt_s = 0.2 / 0.00003", "is not a whole number of steps"]),
    case("controller period not a multiple of dt", Set(&["simulation.controller_period_s=7e-5"]),
        &["case.toml: simulation.controller_period_s: must be a whole multiple of dt_s"]),
    case("record_every 0", Set(&["simulation.record_every=0"]),
        &["case.toml: simulation.record_every must be >= 1 (got 0)"]),
    case("negative record_every", Set(&["simulation.record_every=-3"]),
        &["case.toml: simulation.record_every must be >= 1 (got -3)"]),
    case("unknown sampling", Set(&["simulation.sampling=\"sometimes\""]),
        &["case.toml: simulation.sampling: unknown value \"sometimes\""]),
    case("non-Hurwitz model", Replace("damping_ratio = 0.72", "damping_ratio = -0.72"),
        &["case.toml: model.damping_ratio must be finite and > 0 (got -0.72)"]),
    case("zero model frequency", Set(&["model.natural_frequency_rad_per_s=0"]),
        &["case.toml: model.natural_frequency_rad_per_s must be finite and > 0 (got 0)"]),
    case("zero theta", Replace("theta = 100.0", "theta = 0.0"),
        &["case.toml: amfc.theta must be > 0 (inf for the relay) (got 0)"]),
    case("negative theta", Set(&["amfc.theta=-100"]),
        &["case.toml: amfc.theta must be > 0 (inf for the relay) (got -100)"]),
    case("zero exponent", Replace("exponent = 2.0", "exponent = 0.0"),
        &["case.toml: load.exponent must be finite and > 0 (got 0)"]),
    case("negative load amplitude", Set(&["load.amplitude=-1"]),
        &["case.toml: load.amplitude must be finite and >= 0 (got -1)"]),
    case("pressure ratio bound 1", Set(&["amfc.pressure_ratio_bound=1"]),
        &["case.toml: amfc.pressure_ratio_bound must be in (0, 1) (got 1)"]),
    case("negative q22", Set(&["amfc.q22=-0.001"]),
        &["case.toml: amfc.q22 = -0.001 makes Q = [[q11, q12], [q12, q22]] = [[274, 0], [0, -0.001]] not positive definite (smallest eigenvalue -0.001)"]),
    case("q12 too large for Q", Set(&["amfc.q12=20"]),
        &["case.toml: amfc.q12 = 20 makes Q = [[q11, q12], [q12, q22]] = [[274, 20], [20, 0.00142439585654]] not positive definite"]),
    case("P of the wrong shape", Replace("q11 = 274.0\n", "p = [[1, 0, 0], [0, 1]]\n"),
        &["case.toml: amfc.p: must be a 2 x 2 matrix [[p11, p12], [p12, p22]] (2 rows of 2 numbers); row 1 has 3 numbers"]),
    case("duplicate key", Replace("mass_kg = 53.4", "mass_kg = 53.4\nmass_kg = 60"),
        &["case.toml:14:1: duplicate key `plant.mass_kg`: it is already set on line 13"]),
    case("number beyond f64 in the file", Replace("mass_kg = 53.4", "mass_kg = 1e400"),
        &["case.toml:13:11: plant.mass_kg = 1e400 is beyond the largest finite number (1.8e308)"]),
    case("number beyond f64 in --set", Set(&["plant.mass_kg=1e400"]),
        &["--set: plant.mass_kg = 1e400 is beyond the largest finite number (1.8e308)"]),
    case("both P and Q", Set(&["amfc.p=[[76.62, 0.005], [0.005, 0.0024]]"]),
        &["case.toml: amfc.p: give either P (amfc.p) or Q (amfc.q11, q12, q22), not both"]),
    case("Z2max below Z2min", Set(&["amfc.z2_max=0.001"]),
        &["case.toml: amfc.z2_max = 0.001 must be >= Z2min = z_p,min / z_m = 0.0069533 (eqns 42-43)", "plant.viscous_damping_n_s_per_m = 88.2", "raise amfc.z2_max"]),
    case("bulk modulus typo", Set(&["plant.bulk_modulus_pa=343"]),
        &["case.toml: plant.bulk_modulus_pa = 343 is 2.92e4 times below the typical range, 1e7 to 1e10 Pa (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = 6.2986 exceeds amfc.z2_max = 5"]),
    case("total volume typo", Set(&["plant.total_volume_m3=1790"]),
        &["case.toml: plant.total_volume_m3 = 1790 is 1790 times above the typical range", "makes the AMFC design impossible"]),
    case("mass of 1e300", Set(&["plant.mass_kg=1e300"]),
        &["case.toml: plant.mass_kg = 1e300 is 1e294 times above the typical range", "Z2min = z_p,min / z_m = inf exceeds amfc.z2_max = 5"]),
    case("mass of 1e-300", Set(&["plant.mass_kg=1e-300"]),
        &["case.toml: plant.mass_kg = 1e-300 is 1e297 times below the typical range", "makes the AMFC design impossible"]),
    case("leakage of 1e10", Set(&["plant.leakage_m5_per_n_s=1e10"]),
        &["case.toml: plant.leakage_m5_per_n_s = 10000000000 is 1e19 times the largest typical value", "the leakage term (C_t/A) sqrt(beta M / V_t)"]),
    case("step after the end of the run", Set(&["reference.start_s=10"]),
        &["case.toml: reference.start_s must be < simulation.duration_s = 0.2", "(got 10)"]),
    case("negative xi_b", Set(&["amfc.xi_b=-1"]),
        &["case.toml: amfc.xi_b must be finite and >= 0 (got -1)"]),
    case("zero reference", Replace("velocity_m_per_s = 0.015", "velocity_m_per_s = 0.0"),
        &["case.toml: reference.velocity_m_per_s must be at least 1e-9 m/s in magnitude", "(got 0)"]),
    case("unknown reference kind", Set(&["reference.kind=\"square\""]),
        &["case.toml: reference.kind: unknown value \"square\""]),
    case("ramp without a rate", Set(&["reference.kind=\"ramp\""]),
        &["case.toml: reference.rate_m_per_s2: missing, and a ramp reference needs it"]),
    case("unknown controller", Replace("\"model\", \"amfc\", \"pid\"", "\"model\", \"lqr\""),
        &["case.toml: controllers: unknown controller \"lqr\"; expected one of model, amfc, hgmfc, pid, open_loop"]),
    case("controller listed twice", Set(&["controllers=[\"pid\", \"pid\"]"]),
        &["case.toml: controllers: \"pid\" is listed twice"]),
    case("no controllers", Set(&["controllers=[]"]),
        &["case.toml: controllers: must name at least one controller"]),
    case("negative PID gain", Set(&["pid.kp=-1"]),
        &["case.toml: pid.kp", "(got -1)"]),
    case("name with a slash", Set(&["name=\"../fig4a\""]),
        &["case.toml: name: \"../fig4a\" contains '/' (character 3); a name must be 1 to 128 of the characters"]),
    case("blank name", Set(&["name=\"  \""]),
        &["case.toml: name: \"  \" is empty or blank"]),
    case("name of 300 characters", Set(&["name=\"aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\""]),
        &["case.toml: name: \"aaaaaaaaaaaaaaaaaaaaaaaa...\" is 300 characters long; a name must be 1 to 128"]),
    case("unknown valve model", Set(&["valve.model=\"third_order\""]),
        &["case.toml: valve.model: unknown value \"third_order\""]),
    case("first-order valve without its time constant", Set(&["valve.model=\"first_order\""]),
        &["case.toml: valve.time_constant_s: missing, and a first_order valve needs it"]),
    case("a key of another valve model", Set(&["valve.model=\"first_order\"", "valve.time_constant_s=1e-3", "valve.damping_ratio=0.7"]),
        &["case.toml: valve.damping_ratio: not used by a first_order valve"]),
    case("valve too fast for RK4", Set(&["valve.model=\"second_order\"", "valve.natural_frequency_rad_per_s=1e5", "valve.damping_ratio=0.7"]),
        &["case.toml: valve.natural_frequency_rad_per_s must be <= 2.5 / simulation.dt_s = 50000", "a smaller simulation.dt_s (<= 2.5e-5)", "(got 100000)"]),
    case("sensor delay not a whole number of periods", Set(&["sensor.delay_s=1e-4", "simulation.controller_period_s=1.5e-4"]),
        &["case.toml: sensor.delay_s: must be a whole number of controller periods"]),
    case("negative sensor noise", Set(&["sensor.velocity_noise_std_m_per_s=-1e-5"]),
        &["case.toml: sensor.velocity_noise_std_m_per_s must be finite and >= 0 (got -1e-5)"]),
    case("negative sensor seed", Set(&["sensor.seed=-1"]),
        &["case.toml: sensor.seed: must be an integer in 0 ..= 9223372036854775807 (TOML integers are 64-bit signed) (got -1)"]),
    case("per-stage sampling of a real loop", Set(&["sensor.delay_s=5e-5", "simulation.sampling=per_stage"]),
        &["case.toml: simulation.sampling: per_stage has no sampled sensor reading"]),
    case("bad --set syntax", Set(&["plant.mass_kg"]),
        &["--set: override \"plant.mass_kg\" must be key.path=value"]),
    case("--set with an empty key", Set(&["=3"]),
        &["--set: override \"=3\": the key must be a dotted path like plant.mass_kg"]),
    case("--set of a wrong type", Set(&["plant.mass_kg=abc"]),
        &["case.toml: plant.mass_kg: invalid type: string \"abc\", expected f64"]),
    case("--set of an unknown key", Set(&["plant.mas_kg=3"]),
        &["case.toml: plant", "unknown field `mas_kg`"]),
    case("--set below a value", Set(&["plant.mass_kg.x=1"]),
        &["case.toml: override plant.mass_kg.x: plant.mass_kg is a value, not a table"]),
    case("missing file", Missing,
        &["nope.toml: cannot read scenario: No such file or directory"]),
    case("scenario is a directory", Directory,
        &["case.toml: cannot read scenario:"]),
    case("out-dir under a regular file", OutDirUnderFile,
        &["cannot create output directory", "blocker/out"]),
    case("out-dir is a regular file", OutDirIsFile,
        &["cannot create output directory", "blocker"]),
];

/// Runs one case in a fresh temporary directory; returns its output, the output directory and
/// the temporary directory (to keep it alive).
fn run_case(c: &Case) -> (crate::Output, std::path::PathBuf, tempfile::TempDir) {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = tmp.path().join("case.toml");
    let mut out_dir = tmp.path().join("out");
    let mut sets: Vec<&str> = Vec::new();
    let mut text = fig4a();
    match &c.how {
        Replace(from, to) => {
            assert!(text.contains(from), "{}: {from:?} is in fig4a.toml", c.name);
            text = text.replacen(from, to, 1);
        }
        Append(more) => text.push_str(more),
        Set(s) => sets.extend(s.iter()),
        Missing | Directory => {}
        OutDirUnderFile => {
            std::fs::write(tmp.path().join("blocker"), "a file").unwrap();
            out_dir = tmp.path().join("blocker/out");
        }
        OutDirIsFile => {
            std::fs::write(tmp.path().join("blocker"), "a file").unwrap();
            out_dir = tmp.path().join("blocker");
        }
    }
    let scenario_arg = match c.how {
        Missing => tmp.path().join("nope.toml"),
        Directory => {
            std::fs::create_dir(&scenario).unwrap();
            scenario
        }
        _ => {
            std::fs::write(&scenario, &text).unwrap();
            scenario
        }
    };
    let mut cmd = amfc();
    cmd.args([
        "run",
        arg(&scenario_arg),
        "--out-dir",
        arg(&out_dir),
        "--plot",
    ]);
    for s in &sets {
        cmd.args(["--set", s]);
    }
    (run_cmd(&mut cmd), out_dir, tmp)
}

/// No output file: the directory is absent, empty, or (when it is the blocking file) untouched.
fn assert_no_output(name: &str, out_dir: &Path) {
    if out_dir.is_file() {
        assert_eq!(std::fs::read_to_string(out_dir).unwrap(), "a file");
        return;
    }
    assert!(
        files_in(out_dir).is_empty(),
        "{name}: {:?}",
        files_in(out_dir)
    );
}

#[test]
fn broken_input_exits_2_with_a_precise_message_and_writes_nothing() {
    assert!(CASES.len() >= 25);
    let mut failures = Vec::new();
    for c in CASES {
        let (out, out_dir, _tmp) = run_case(c);
        let errors: Vec<&str> = out
            .stderr
            .lines()
            .filter(|l| l.starts_with("error:"))
            .collect();
        let ok = out.code == 2
            && errors.len() == 1
            && c.expect.iter().all(|e| errors[0].contains(e))
            && out.stdout.is_empty();
        if !ok {
            failures.push(format!(
                "{}: exit {} (want 2), stderr:\n{}\nwant: {:?}",
                c.name, out.code, out.stderr, c.expect
            ));
        }
        assert_no_output(c.name, &out_dir);
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n\n"));
}

#[test]
fn messages_name_the_file_as_given() {
    // A relative path stays relative in the message.
    let out = run_cmd(amfc().args(["check", "scenarios/fig4a.toml", "--set", "plant.mass_kg=-1"]));
    assert_eq!(out.code, 2);
    assert_eq!(
        out.stderr,
        "error: scenarios/fig4a.toml: plant.mass_kg must be finite and > 0 (got -1)\n"
    );
}

#[test]
fn a_run_that_fails_while_running_exits_1_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("out");
    let out = run_cmd(amfc().args([
        "run",
        "scenarios/fig4a.toml",
        "--set",
        "plant.total_volume_m3=1e-9",
        "--set",
        "simulation.dt_s=1e-3",
        "--out-dir",
        arg(&out_dir),
        "--plot",
    ]));
    assert_eq!(out.code, 1, "{}", out.stderr);
    let errors: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{}", out.stderr);
    assert!(
        errors[0].starts_with(
            "error: amfc run failed: scenarios/fig4a.toml: simulation diverged at t = "
        ),
        "{}",
        errors[0]
    );
    assert!(
        errors[0].contains("try simulation.dt_s <= "),
        "{}",
        errors[0]
    );
    assert!(
        out_dir.is_dir(),
        "the directory was prepared before the run"
    );
    assert_eq!(files_in(&out_dir), Vec::<String>::new(), "no partial file");
    assert!(out.stdout.is_empty());
}

#[test]
fn usage_errors_exit_2() {
    for args in [
        &["run"][..],
        &["run", "scenarios/fig4a.toml", "--format", "csv"],
        &["run", "scenarios/fig4a.toml", "--plot"],
        &[
            "run",
            "scenarios/fig4a.toml",
            "--out-dir",
            "x",
            "--format",
            "png",
        ],
        &["frobnicate"],
    ] {
        let out = run_cmd(amfc().args(args));
        assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
        assert!(out.stderr.starts_with("error:"), "{args:?}: {}", out.stderr);
    }
}

#[test]
fn check_validates_without_running() {
    let out = run_cmd(amfc().args(["check", "scenarios/my_servo.toml"]));
    assert_eq!(out.code, 0, "{}", out.stderr);
    assert_eq!(out.stdout, "ok: my_servo (model, amfc, hgmfc, pid)\n");
    // A scenario that validates but diverges when run passes check.
    let out = run_cmd(amfc().args([
        "check",
        "scenarios/fig4a.toml",
        "--set",
        "plant.total_volume_m3=1e-9",
        "--set",
        "simulation.dt_s=1e-3",
    ]));
    assert_eq!(out.code, 0, "{}", out.stderr);
}

/// Issue 27, item 2, the run-time part: a reference model whose state overflows (here its RK4
/// step is unstable: w_m dt = 5) ends the run with exit 1 naming the model, and writes nothing
/// (before, it exited 0 with an all-NaN model).
#[test]
fn a_run_whose_model_overflows_exits_1_naming_the_model() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("out");
    let out = run_cmd(amfc().args([
        "run",
        "scenarios/fig4a.toml",
        "--set",
        "model.natural_frequency_rad_per_s=1e5",
        "--set",
        "simulation.duration_s=0.02",
        "--out-dir",
        arg(&out_dir),
    ]));
    assert_eq!(out.code, 1, "{}", out.stderr);
    let errors: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("error:"))
        .collect();
    assert_eq!(errors.len(), 1, "{}", out.stderr);
    assert!(errors[0].contains("model"), "{}", errors[0]);
    assert_eq!(files_in(&out_dir), Vec::<String>::new(), "no partial file");
}
