//! [`McapWriter`]: one MCAP file per scenario run, streamed while simulating.
//!
//! - one channel per controller, topic `/<controller>` (`/model`, `/amfc`, `/pid`, ...);
//! - message encoding `json`, one message per recorded sample with the CSV's fields
//!   ([`Sample::COLUMNS`], and in a real loop [`Sample::SENSOR_COLUMNS`] too), described by a
//!   JSON Schema (schema encoding `jsonschema`, name [`SCHEMA_NAME`]) so Foxglove can plot them;
//! - `log_time = publish_time = round(t_s * 1e9)` ns;
//! - zstd-compressed chunks;
//! - a metadata record named [`METADATA_NAME`] with the scenario's name, its TOML text (overrides
//!   applied) and the tool's name and version.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;

use amfc_core::observe::{Column, Observer, RunMeta, Sample};
use amfc_core::scenario::{ControllerKind, Scenario};
use anyhow::Context;
use serde::ser::{SerializeMap, Serializer};

use super::{observer_error, sync, OutDir, Staged};

/// Name of the JSON Schema of the messages.
pub const SCHEMA_NAME: &str = "amfc.Sample";
/// Name of the metadata record that holds the scenario.
pub const METADATA_NAME: &str = "amfc";

/// The JSON Schema of one message: an object with every column of [`Column::of_loop`] a
/// number (`real_loop`: with the sensor columns).
pub fn sample_schema(real_loop: bool) -> serde_json::Value {
    let columns = Column::of_loop(real_loop);
    let properties: serde_json::Map<String, serde_json::Value> = columns
        .iter()
        .map(|c| {
            (
                c.name().to_string(),
                serde_json::json!({"type": "number", "description": c.description()}),
            )
        })
        .collect();
    let columns: Vec<&str> = columns.iter().map(|c| c.name()).collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": SCHEMA_NAME,
        "description": "One sample of an amfc run; the fields are the CSV columns",
        "type": "object",
        "properties": properties,
        "required": columns,
    })
}

/// The MCAP file of one scenario run, with a channel for each of its controllers.
pub struct McapWriter {
    writer: mcap::Writer<BufWriter<File>>,
    staged: Staged,
    channels: HashMap<ControllerKind, u16>,
    messages: u64,
    buf: Vec<u8>,
    /// The columns of every message.
    columns: &'static [Column],
}

impl std::fmt::Debug for McapWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapWriter")
            .field("target", &self.staged.target())
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

impl McapWriter {
    /// Opens a temporary file in `dir` for `file_name`, and writes the schema, a channel per
    /// controller of `scenario` and the metadata record.
    pub fn create(dir: &OutDir, file_name: &str, scenario: &Scenario) -> anyhow::Result<Self> {
        let (file, staged) = dir.temp_file(file_name)?;
        let target = staged.target().to_path_buf();
        let ctx = || format!("writing {}", target.display());
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 1: JSON samples compress about as well as at zstd's default 3, at a third of
            // the time, which was most of `amfc run`'s (docs/performance.md).
            .compression_level(1)
            .compression_threads(0)
            .library(format!("amfc {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 16, file))
            .with_context(ctx)?;
        let real_loop = !scenario.is_ideal_loop();
        let schema = serde_json::to_vec(&sample_schema(real_loop))?;
        let schema_id = writer
            .add_schema(SCHEMA_NAME, "jsonschema", &schema)
            .with_context(ctx)?;
        let mut channels = HashMap::new();
        for &kind in scenario.controllers() {
            let metadata = BTreeMap::from([("controller".to_string(), kind.name().to_string())]);
            let id = writer
                .add_channel(schema_id, &format!("/{}", kind.name()), "json", &metadata)
                .with_context(ctx)?;
            channels.insert(kind, id);
        }
        let mut metadata = BTreeMap::from([
            ("scenario".to_string(), scenario.name().to_string()),
            ("scenario_toml".to_string(), scenario.to_toml()),
            ("tool".to_string(), "amfc".to_string()),
            (
                "tool_version".to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
        ]);
        if let Some(d) = scenario.description() {
            metadata.insert("description".into(), d.to_string());
        }
        writer
            .write_metadata(&mcap::records::Metadata {
                name: METADATA_NAME.into(),
                metadata,
            })
            .with_context(ctx)?;
        Ok(McapWriter {
            writer,
            staged,
            channels,
            messages: 0,
            buf: Vec::with_capacity(512),
            columns: Column::of_loop(real_loop),
        })
    }

    /// The observer that writes `kind`'s run to its channel.
    pub fn channel(&mut self, kind: ControllerKind) -> McapChannel<'_> {
        McapChannel {
            id: self.channels.get(&kind).copied(),
            sequence: 0,
            mcap: self,
        }
    }

    /// Writes the summary and footer, flushes and syncs; returns the file staged for renaming,
    /// with its message count.
    pub fn finish(mut self) -> amfc_core::Result<(Staged, u64)> {
        let target = self.staged.target().to_path_buf();
        self.writer
            .finish()
            .map_err(|e| observer_error(&target, e))?;
        let McapWriter {
            writer,
            staged,
            messages,
            ..
        } = self;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| observer_error(&target, e.error()))?;
        sync(&file, &target).map_err(|e| observer_error(&target, e))?;
        Ok((staged, messages))
    }
}

/// Writes one controller's samples to its MCAP channel.
#[derive(Debug)]
pub struct McapChannel<'a> {
    mcap: &'a mut McapWriter,
    id: Option<u16>,
    sequence: u32,
}

impl Observer for McapChannel<'_> {
    fn on_start(&mut self, _meta: &RunMeta) -> amfc_core::Result<()> {
        self.sequence = 0;
        if self.id.is_none() {
            return Err(amfc_core::Error::Observer(
                "MCAP: the controller has no channel".into(),
            ));
        }
        Ok(())
    }

    fn on_sample(&mut self, _k: usize, sample: &Sample) -> amfc_core::Result<()> {
        let m = &mut *self.mcap;
        m.buf.clear();
        write_sample_json(&mut m.buf, sample, m.columns)
            .map_err(|e| observer_error(m.staged.target(), e))?;
        let time_ns = (sample.t_s * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: self.id.unwrap_or_default(),
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        m.writer
            .write_to_known_channel(&header, &m.buf)
            .map_err(|e| observer_error(m.staged.target(), e))?;
        self.sequence = self.sequence.wrapping_add(1);
        m.messages += 1;
        Ok(())
    }
}

/// Writes `{"t_s": ..., ...}` with `columns`, in order; floats in shortest round-trip form.
fn write_sample_json(
    buf: &mut Vec<u8>,
    sample: &Sample,
    columns: &[Column],
) -> serde_json::Result<()> {
    let mut ser = serde_json::Serializer::new(buf);
    let mut map = ser.serialize_map(Some(columns.len()))?;
    for c in columns {
        map.serialize_entry(c.name(), &c.of(sample))?;
    }
    map.end()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_is_the_sample_as_json() {
        let s = Sample {
            t_s: 5e-5,
            r_m_per_s: 0.015,
            v_m_per_s: 2.24e-13,
            ..Sample::default()
        };
        let mut buf = Vec::new();
        write_sample_json(&mut buf, &s, &Column::IDEAL).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(
            text.starts_with(
                r#"{"t_s":0.00005,"r_m_per_s":0.015,"v_model_m_per_s":0.0,"v_m_per_s":2.24e-13,"#
            ),
            "{text}"
        );
        let back: serde_json::Map<String, serde_json::Value> = serde_json::from_str(&text).unwrap();
        assert_eq!(back.len(), Sample::COLUMNS.len());
        let mut buf = Vec::new();
        let real = Sample {
            i_spool_ma: 2.5,
            ..s
        };
        write_sample_json(&mut buf, &real, &Column::ALL).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert!(text.ends_with(r#""i_spool_ma":2.5}"#), "{text}");
    }

    #[test]
    fn the_schema_lists_every_column() {
        for real_loop in [false, true] {
            let schema = sample_schema(real_loop);
            for c in Sample::columns(real_loop) {
                assert_eq!(schema["properties"][c]["type"], "number");
                assert!(!schema["properties"][c]["description"]
                    .as_str()
                    .unwrap()
                    .is_empty());
            }
            let n = schema["properties"].as_object().unwrap().len();
            assert_eq!(n, if real_loop { 12 } else { 9 });
        }
    }
}
