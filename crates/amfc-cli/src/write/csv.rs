//! [`CsvWriter`]: one CSV file per controller run, header [`Sample::COLUMNS`] (a real loop's
//! adds [`Sample::SENSOR_COLUMNS`]: [`Sample::columns`]), one row per recorded sample, floats in
//! shortest round-trip form (`0.015`, `2.24e-13`), streamed.

use std::fs::File;
use std::io::BufWriter;

use amfc_core::observe::{Observer, RunMeta, Sample};

use super::{observer_error, sync, OutDir, Staged};

/// Streams the samples of one run to `<out-dir>/<scenario>-<controller>.csv`.
#[derive(Debug)]
pub struct CsvWriter {
    writer: csv::Writer<BufWriter<File>>,
    staged: Staged,
    rows: usize,
    /// A real loop's file, with the sensor columns.
    real_loop: bool,
}

impl CsvWriter {
    /// Opens a temporary file in `dir` for `file_name`; `real_loop` adds the sensor columns
    /// (a scenario that is not the ideal loop, [`amfc_core::scenario::Scenario::is_ideal_loop`]).
    pub fn create(dir: &OutDir, file_name: &str, real_loop: bool) -> anyhow::Result<Self> {
        let (file, staged) = dir.temp_file(file_name)?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(BufWriter::with_capacity(1 << 16, file));
        Ok(CsvWriter {
            writer,
            staged,
            rows: 0,
            real_loop,
        })
    }

    /// Flushes and syncs the file; returns it staged for renaming, with its row count.
    pub fn finish(self) -> amfc_core::Result<(Staged, usize)> {
        let CsvWriter {
            writer,
            staged,
            rows,
            ..
        } = self;
        let target = staged.target().to_path_buf();
        let buf = writer
            .into_inner()
            .map_err(|e| observer_error(&target, e.error()))?;
        let file = buf
            .into_inner()
            .map_err(|e| observer_error(&target, e.error()))?;
        sync(&file, &target).map_err(|e| observer_error(&target, e))?;
        Ok((staged, rows))
    }
}

impl Observer for CsvWriter {
    fn on_start(&mut self, _meta: &RunMeta) -> amfc_core::Result<()> {
        self.writer
            .write_record(Sample::columns(self.real_loop))
            .map_err(|e| observer_error(self.staged.target(), e))
    }

    #[inline]
    fn on_sample(&mut self, _k: usize, sample: &Sample) -> amfc_core::Result<()> {
        self.rows += 1;
        // The csv crate writes f64 with ryu: the shortest text that parses back to the same value.
        let written = if self.real_loop {
            self.writer.serialize(sample.all_values())
        } else {
            self.writer.serialize(sample.values())
        };
        written.map_err(|e| observer_error(self.staged.target(), e))
    }

    fn on_finish(&mut self) -> amfc_core::Result<()> {
        self.writer
            .flush()
            .map_err(|e| observer_error(self.staged.target(), e))
    }
}
