//! The files `amfc run --out-dir` writes, read back: CSV with the csv crate, MCAP with the mcap
//! crate, compared value for value with an in-process run of amfc-core.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::scenario::{ControllerKind, Override, Scenario};

use crate::{arg, files_in, repo, run};

/// The scenario as the CLI sees it, run in process with a MemoryRecorder.
fn core_samples(name: &str, overrides: &[&str], kind: ControllerKind) -> Vec<Sample> {
    let text = std::fs::read_to_string(repo().join("scenarios").join(format!("{name}.toml")))
        .expect("scenario");
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    let s = Scenario::parse(&text, name, &o).unwrap();
    let mut rec = MemoryRecorder::new();
    s.simulate(kind, &mut rec).unwrap();
    rec.samples
}

/// Header and rows of a CSV file.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .map(|x| {
                    x.parse::<f64>()
                        .unwrap_or_else(|e| panic!("{x:?} in {}: {e}", path.display()))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

/// Exact equality, bit for bit: the CSV and the JSON hold shortest round-trip floats.
fn assert_same(a: f64, b: f64, what: &str) {
    assert_eq!(a.to_bits(), b.to_bits(), "{what}: {a} vs {b}");
}

/// One MCAP message: log time, publish time, sequence and its fields.
type Received = (u64, u64, u32, Vec<(String, f64)>);

/// The fields of a flat JSON object of numbers, in order, each parsed exactly by `str::parse`
/// (serde_json's default float parser may be off by one ulp; Python's json is exact).
fn flat_json_numbers(text: &str) -> Vec<(String, f64)> {
    let inner = text
        .trim()
        .strip_prefix('{')
        .and_then(|t| t.strip_suffix('}'))
        .expect("an object");
    inner
        .split(',')
        .map(|field| {
            let (k, v) = field.split_once(':').expect("key: value");
            let k = k.trim().trim_matches('"').to_string();
            let v = v.trim().parse::<f64>().expect("a number");
            (k, v)
        })
        .collect()
}

#[test]
fn csv_has_the_contract_header_and_equals_the_core_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        arg(&out),
        "--format",
        "csv",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        files_in(&out),
        ["fig4a-amfc.csv", "fig4a-model.csv", "fig4a-pid.csv"]
    );
    for kind in [
        ControllerKind::Model,
        ControllerKind::Amfc,
        ControllerKind::Pid,
    ] {
        let path = out.join(format!("fig4a-{kind}.csv"));
        let (header, rows) = read_csv(&path);
        assert_eq!(header, Sample::COLUMNS, "CSV header");
        assert_eq!(
            &header[..8],
            [
                "t_s",
                "r_m_per_s",
                "v_model_m_per_s",
                "v_m_per_s",
                "a_m_per_s2",
                "p_l_pa",
                "i_ma",
                "f_load_n"
            ],
            "the issue's header comes first, in its order"
        );
        assert_eq!(rows.len(), 4001, "{kind}: one row per sample");
        let samples = core_samples("fig4a", &[], kind);
        assert_eq!(samples.len(), rows.len());
        for (k, (row, s)) in rows.iter().zip(&samples).enumerate() {
            for ((c, a), b) in Sample::COLUMNS.iter().zip(row).zip(s.values()) {
                assert_same(*a, b, &format!("{kind} row {k} {c}"));
            }
        }
    }
    assert!(o.stdout.contains("fig4a-amfc.csv"), "{}", o.stdout);
}

#[test]
fn a_real_loops_csv_and_mcap_add_the_sensor_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let o = run(&[
        "run",
        "scenarios/fig4a_real.toml",
        "--out-dir",
        arg(out),
        "--plot",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        files_in(out),
        [
            "fig4a_real-amfc.csv",
            "fig4a_real-model.csv",
            "fig4a_real-pid.csv",
            "fig4a_real.mcap",
            "fig4a_real.svg"
        ]
    );
    for kind in [
        ControllerKind::Model,
        ControllerKind::Amfc,
        ControllerKind::Pid,
    ] {
        let (header, rows) = read_csv(&out.join(format!("fig4a_real-{kind}.csv")));
        assert_eq!(header, Sample::ALL_COLUMNS, "{kind}");
        assert_eq!(
            &header[..9],
            Sample::COLUMNS,
            "the ideal loop's columns first"
        );
        let samples = core_samples("fig4a_real", &[], kind);
        assert_eq!(rows.len(), samples.len());
        for (k, (row, s)) in rows.iter().zip(&samples).enumerate() {
            for ((c, a), b) in Sample::ALL_COLUMNS.iter().zip(row).zip(s.all_values()) {
                assert_same(*a, b, &format!("{kind} row {k} {c}"));
            }
        }
    }
    let bytes = std::fs::read(out.join("fig4a_real.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    for c in summary.channels.values() {
        let s: serde_json::Value =
            serde_json::from_slice(&c.schema.as_ref().unwrap().data).unwrap();
        let props: BTreeSet<&str> = s["properties"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        assert_eq!(props, Sample::ALL_COLUMNS.into_iter().collect());
    }
    let first = mcap::MessageStream::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let fields = flat_json_numbers(std::str::from_utf8(&first.data).unwrap());
    let names: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, Sample::ALL_COLUMNS);
}

#[test]
fn record_every_decimates_the_files_and_keeps_the_last_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--set",
        "simulation.record_every=7",
        "--set",
        "controllers=[\"amfc\"]",
        "--out-dir",
        arg(tmp.path()),
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    let (_, rows) = read_csv(&tmp.path().join("fig4a-amfc.csv"));
    // k = 0, 7, ..., 3997 (572 samples), then k = 4000.
    assert_eq!(rows.len(), 573);
    assert!((rows[1][0] - 7.0 * 5e-5).abs() < 1e-15);
    assert!((rows.last().unwrap()[0] - 0.2).abs() < 1e-12);
    let bytes = std::fs::read(tmp.path().join("fig4a.mcap")).unwrap();
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 573);
}

#[test]
fn mcap_has_a_topic_per_controller_json_schema_zstd_chunks_and_the_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let o = run(&["run", "scenarios/fig5.toml", "--out-dir", arg(out)]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(
        files_in(out),
        [
            "fig5-amfc.csv",
            "fig5-model.csv",
            "fig5-pid.csv",
            "fig5.mcap"
        ],
        "without --format, --out-dir writes csv and mcap"
    );
    let bytes = std::fs::read(out.join("fig5.mcap")).unwrap();

    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let topics: BTreeSet<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    assert_eq!(topics, ["/amfc", "/model", "/pid"].map(String::from).into());
    for c in summary.channels.values() {
        assert_eq!(c.message_encoding, "json");
        let schema = c.schema.as_ref().expect("a schema");
        assert_eq!(schema.name, "amfc.Sample");
        assert_eq!(schema.encoding, "jsonschema");
        let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(s["type"], "object");
        let props: Vec<&String> = s["properties"].as_object().unwrap().keys().collect();
        let mut want: Vec<&str> = Sample::COLUMNS.to_vec();
        want.sort_unstable();
        assert_eq!(props, want);
    }
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 3 * 4001);
    assert_eq!(stats.metadata_count, 1);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
    assert_eq!(stats.message_start_time, 0);
    assert_eq!(stats.message_end_time, 200_000_000);

    // The metadata record: the scenario text parses back to the same scenario.
    let metadata: Vec<mcap::records::Metadata> = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .filter_map(|r| match r.unwrap() {
            mcap::records::Record::Metadata(m) => Some(m),
            _ => None,
        })
        .collect();
    assert_eq!(metadata.len(), 1);
    let m = &metadata[0];
    assert_eq!(m.name, "amfc");
    assert_eq!(m.metadata["scenario"], "fig5");
    assert_eq!(m.metadata["tool"], "amfc");
    assert_eq!(m.metadata["tool_version"], env!("CARGO_PKG_VERSION"));
    let again = Scenario::from_toml_str(&m.metadata["scenario_toml"]).unwrap();
    assert_eq!(again.name(), "fig5");
    assert!((again.servo().load.amplitude - 0.98e6).abs() < 1e-6);

    // Every message equals its CSV row, field by field, in order; times in ns.
    let mut by_topic: BTreeMap<String, Vec<Received>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let text = std::str::from_utf8(&msg.data).unwrap();
        serde_json::from_str::<serde_json::Value>(text).expect("a message is JSON");
        let value = flat_json_numbers(text);
        by_topic
            .entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, msg.publish_time, msg.sequence, value));
    }
    for kind in ["model", "amfc", "pid"] {
        let messages = &by_topic[&format!("/{kind}")];
        let (header, rows) = read_csv(&out.join(format!("fig5-{kind}.csv")));
        assert_eq!(messages.len(), rows.len());
        for (k, ((log, publish, seq, value), row)) in messages.iter().zip(&rows).enumerate() {
            let names: Vec<&String> = value.iter().map(|(n, _)| n).collect();
            assert_eq!(
                names,
                header.iter().collect::<Vec<_>>(),
                "fields in CSV order"
            );
            for ((c, got), want) in value.iter().zip(row) {
                assert_same(*got, *want, &format!("/{kind} {k} {c}"));
            }
            assert_eq!(*log, (row[0] * 1e9).round() as u64);
            assert_eq!(log, publish);
            assert_eq!(*seq as usize, k);
        }
    }
}

#[test]
fn plot_writes_an_svg_with_both_panels() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4c.toml",
        "--out-dir",
        arg(tmp.path()),
        "--format",
        "svg",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    assert_eq!(files_in(tmp.path()), ["fig4c.svg"]);
    let svg = std::fs::read_to_string(tmp.path().join("fig4c.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..100]);
    assert!(svg.trim_end().ends_with("</svg>"));
    for text in [
        "fig4c: piston velocity",
        "valve current and its limits",
        "t (ms)",
        "v (m/s)",
        "i (mA)",
        "+-15 mA limit",
        "amfc",
        "pid",
        "model",
    ] {
        assert!(
            svg.lines().any(|l| l.trim() == text),
            "the plot has the text {text:?}"
        );
    }
    assert!(svg.contains("<polyline"), "the traces are drawn");
    assert!(
        svg.len() < 400_000,
        "decimated for plotting: {} bytes",
        svg.len()
    );
}

#[test]
fn outputs_replace_older_ones_and_leave_no_temporary_file() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("fig4a.svg"), "old").unwrap();
    for _ in 0..2 {
        let o = run(&[
            "run",
            "scenarios/fig4a.toml",
            "--set",
            "controllers=[\"model\"]",
            "--out-dir",
            arg(tmp.path()),
            "--plot",
        ]);
        assert_eq!(o.code, 0, "{}", o.stderr);
    }
    assert_eq!(
        files_in(tmp.path()),
        ["fig4a-model.csv", "fig4a.mcap", "fig4a.svg"]
    );
    let svg = std::fs::read_to_string(tmp.path().join("fig4a.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
}

#[test]
fn json_mode_lists_the_files_on_stderr_only() {
    let tmp = tempfile::tempdir().unwrap();
    let o = run(&[
        "run",
        "scenarios/fig4a.toml",
        "--out-dir",
        arg(tmp.path()),
        "--format",
        "mcap",
        "--json",
    ]);
    assert_eq!(o.code, 0, "{}", o.stderr);
    serde_json::from_str::<serde_json::Value>(&o.stdout).expect("stdout is only JSON");
    assert!(o.stderr.contains("fig4a.mcap"), "{}", o.stderr);
}
