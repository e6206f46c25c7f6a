//! [`CsvWriter`]: one CSV file per controller run, header [`Sample::COLUMNS`] (a real loop's
//! adds [`Sample::SENSOR_COLUMNS`]: [`Sample::columns`]), one row per recorded sample, floats in
//! shortest round-trip form (`0.015`, `2.24e-13`), streamed. The ends of a loop split at UDP
//! write chosen columns and a 0/1 flag ([`CsvWriter::with_columns`]: the `watchdog`).

use std::fs::File;
use std::io::BufWriter;

use amfc_core::observe::{Column, Observer, RunMeta, Sample};

use super::{observer_error, sync, OutDir, Staged};

/// Streams the samples of one run to `<out-dir>/<scenario>-<controller>.csv`.
#[derive(Debug)]
pub struct CsvWriter {
    writer: csv::Writer<BufWriter<File>>,
    staged: Staged,
    rows: usize,
    /// The file's columns.
    layout: Layout,
}

/// Which columns a file has.
#[derive(Debug, Clone, Copy)]
enum Layout {
    /// `amfc run`'s: [`Sample::columns`] of a real loop or not.
    Run {
        /// A real loop's file, with the sensor columns.
        real_loop: bool,
    },
    /// `columns`, then the flag `flag` as 0 or 1 (its value now: `on`).
    Chosen {
        columns: &'static [Column],
        flag: &'static str,
        on: bool,
    },
}

impl CsvWriter {
    /// Opens a temporary file in `dir` for `file_name`; `real_loop` adds the sensor columns
    /// (a scenario that is not the ideal loop, [`amfc_core::scenario::Scenario::is_ideal_loop`]).
    pub fn create(dir: &OutDir, file_name: &str, real_loop: bool) -> anyhow::Result<Self> {
        Self::open(dir, file_name, Layout::Run { real_loop })
    }

    /// Opens a temporary file in `dir` for `file_name`, with `columns` (at most
    /// [`Column::ALL`]'s 12) and then the flag column `flag`, 0 or 1 as [`CsvWriter::set_flag`]
    /// last set it (0 at first).
    pub fn with_columns(
        dir: &OutDir,
        file_name: &str,
        columns: &'static [Column],
        flag: &'static str,
    ) -> anyhow::Result<Self> {
        assert!(columns.len() <= Column::ALL.len(), "at most 12 columns");
        Self::open(
            dir,
            file_name,
            Layout::Chosen {
                columns,
                flag,
                on: false,
            },
        )
    }

    fn open(dir: &OutDir, file_name: &str, layout: Layout) -> anyhow::Result<Self> {
        let (file, staged) = dir.temp_file(file_name)?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(BufWriter::with_capacity(1 << 16, file));
        Ok(CsvWriter {
            writer,
            staged,
            rows: 0,
            layout,
        })
    }

    /// The flag's value in the rows from now on (a file of [`CsvWriter::with_columns`]).
    pub fn set_flag(&mut self, flag_on: bool) {
        if let Layout::Chosen { on, .. } = &mut self.layout {
            *on = flag_on;
        }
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
        let written = match self.layout {
            Layout::Run { real_loop } => self.writer.write_record(Sample::columns(real_loop)),
            Layout::Chosen { columns, flag, .. } => self
                .writer
                .write_record(columns.iter().map(|c| c.name()).chain([flag])),
        };
        written.map_err(|e| observer_error(self.staged.target(), e))
    }

    #[inline]
    fn on_sample(&mut self, _k: usize, sample: &Sample) -> amfc_core::Result<()> {
        self.rows += 1;
        // The csv crate writes f64 with ryu: the shortest text that parses back to the same value.
        let written = match self.layout {
            Layout::Run { real_loop: true } => self.writer.serialize(sample.all_values()),
            Layout::Run { real_loop: false } => self.writer.serialize(sample.values()),
            Layout::Chosen { columns, on, .. } => {
                let mut values = [0.0; Column::ALL.len()];
                for (v, c) in values.iter_mut().zip(columns) {
                    *v = c.of(sample);
                }
                // A sequence inside the record's tuple is flattened into its fields.
                self.writer
                    .serialize((&values[..columns.len()], u8::from(on)))
            }
        };
        written.map_err(|e| observer_error(self.staged.target(), e))
    }

    fn on_finish(&mut self) -> amfc_core::Result<()> {
        self.writer
            .flush()
            .map_err(|e| observer_error(self.staged.target(), e))
    }
}
