//! The trace writer: one CSV row per tick, flushed by the rule of the module docs.

use super::{
    Cell, ColumnInfo, EndRow, FLUSH_EVERY_TICKS, FLUSH_INTERVAL_S, PoleRow, Row, TraceError,
    TraceLayout,
};
use controller::control_loop::{RecordError, Recorder, RunEnd, TickRecord};
use controller::io::RigStatus;
use controller::{FileError, FileOp};
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Streams a trace to a CSV file. It is a [`Recorder`], so the loop feeds it directly.
pub struct TraceWriter {
    path: PathBuf,
    out: csv::Writer<BufWriter<File>>,
    layout: TraceLayout,
    /// The layout's dictionary: the columns in order, each with its getters.
    cols: Vec<ColumnInfo>,
    rows: u64,
    /// The cell being formatted (its capacity kept from row to row).
    cell: String,
    /// The tick's z-plane analysis (layouts with it), refilled each row.
    poles: PoleRow,
    /// Model units per metre (prediction errors are written in metres).
    per_m: f64,
    /// The `event` text of the next row.
    pub(super) event: String,
    /// The last row's sample: tick, rig time [s] and the rig's counters (for the end row).
    last: Option<(u64, f64, RigStatus)>,
    /// Rows since the last flush, and when it was.
    unflushed: u64,
    flushed_at: Instant,
}

/// A CSV write error on `path` as a [`TraceError`].
fn write_err(path: &Path) -> impl Fn(csv::Error) -> TraceError + '_ {
    move |e| FileError::new(path, FileOp::Write, e.into()).into()
}

/// The units dictionary written beside a trace: `trace.csv` → `trace.units.json`.
pub fn units_beside(trace: &Path) -> PathBuf {
    trace.with_extension("units.json")
}

impl TraceWriter {
    /// Creates (truncates) `path` and writes the header, and the units dictionary beside it
    /// ([`units_beside`]).
    pub fn create(path: &Path, layout: TraceLayout) -> Result<Self, TraceError> {
        let file = File::create(path).map_err(FileError::at(path, FileOp::Create))?;
        let mut out =
            csv::WriterBuilder::new().from_writer(BufWriter::with_capacity(1 << 16, file));
        let cols = layout.dictionary();
        out.write_record(cols.iter().map(|c| c.name.as_str()))
            .map_err(|e| FileError::new(path, FileOp::Write, e.into()))?;
        out.flush().map_err(FileError::at(path, FileOp::Flush))?;
        controller::file_error::write(&units_beside(path), layout.dictionary_json())?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            cols,
            out,
            per_m: layout.arx.map_or(1e3, |a| a.unit.per_metre()),
            layout,
            rows: 0,
            // Longer than any f64 in `{}` form (at most 327 bytes), so numbers never grow it.
            cell: String::with_capacity(512),
            poles: PoleRow::default(),
            event: String::new(),
            last: None,
            unflushed: 0,
            flushed_at: Instant::now(),
        })
    }

    /// Notes `text` in the next row's `event` column (appended with `;` when something is noted
    /// already). Characters a CSV cell would need quotes for (`,`, `"`, line breaks) become
    /// `_`. Ignored without the column ([`TraceLayout::with_events`]).
    pub fn note_event(&mut self, text: &str) {
        if !self.layout.events || text.is_empty() {
            return;
        }
        if !self.event.is_empty() {
            self.event.push(';');
        }
        self.event.extend(text.chars().map(|c| {
            if matches!(c, ',' | '"' | '\n' | '\r') {
                '_'
            } else {
                c
            }
        }));
    }

    /// The layout.
    pub fn layout(&self) -> &TraceLayout {
        &self.layout
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes everything written so far to the file.
    pub fn flush(&mut self) -> Result<(), TraceError> {
        self.unflushed = 0;
        self.flushed_at = Instant::now();
        Ok(self
            .out
            .flush()
            .map_err(FileError::at(&self.path, FileOp::Flush))?)
    }

    /// Flushes when [`FLUSH_INTERVAL_S`] of wall clock or [`FLUSH_EVERY_TICKS`] rows have passed
    /// since the last flush (called after every row).
    fn flush_if_due(&mut self) -> Result<(), TraceError> {
        if self.unflushed >= FLUSH_EVERY_TICKS
            || self.flushed_at.elapsed().as_secs_f64() >= FLUSH_INTERVAL_S
        {
            self.flush()
        } else {
            Ok(())
        }
    }

    /// Writes one row: each column's cell, in the dictionary's order, then the record's end.
    /// The cells are formatted into one buffer kept by the writer, so a row allocates nothing
    /// once the buffer has its size.
    fn write_cells(&mut self, cell: impl Fn(&ColumnInfo) -> Cell) -> Result<(), TraceError> {
        for c in &self.cols {
            let bytes: &[u8] = match cell(c) {
                Cell::Num(v) if v.is_finite() => {
                    self.cell.clear();
                    // Writing into a String cannot fail.
                    let _ = write!(self.cell, "{v}");
                    self.cell.as_bytes()
                }
                Cell::Int(n) => {
                    self.cell.clear();
                    let _ = write!(self.cell, "{n}");
                    self.cell.as_bytes()
                }
                Cell::Flag(true) => b"1",
                Cell::Flag(false) => b"0",
                Cell::Event => self.event.as_bytes(),
                Cell::Num(_) | Cell::Empty => b"",
            };
            self.out.write_field(bytes).map_err(write_err(&self.path))?;
        }
        self.out
            .write_record(None::<&[u8]>)
            .map_err(write_err(&self.path))?;
        self.event.clear();
        self.rows += 1;
        self.unflushed += 1;
        Ok(())
    }
}

impl Recorder for TraceWriter {
    /// Fails with a [`TraceError`] when the row cannot be written.
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        if self.layout.pole_analysis && self.layout.design {
            self.poles.update(rec.law, self.layout.dt_s);
        }
        let poles = std::mem::take(&mut self.poles);
        let row = Row {
            rec,
            per_m: self.per_m,
            poles: &poles,
        };
        let written = self.write_cells(|c| (c.get)(&row, c.index));
        self.poles = poles;
        written.map_err(RecordError::new)?;
        let st = rec.sample;
        self.last = Some((st.tick, st.t_s, st.status));
        self.flush_if_due().map_err(RecordError::new)
    }

    /// Writes the end row (module docs, "How a stopped run ends") to traces with link or event
    /// columns, and flushes.
    fn end(&mut self, end: &RunEnd<'_>) -> Result<(), RecordError> {
        if self.layout.link || self.layout.events {
            self.note_event(&end.event());
            let (tick, t_s) = match self.last {
                Some((k, t, _)) => (k + 1, t + self.layout.dt_s),
                None => (0, 0.0),
            };
            let last = self.last.map(|(_, _, st)| st);
            let row = EndRow {
                tick,
                t_s,
                last: last.as_ref(),
                end,
            };
            self.write_cells(|c| (c.get_end)(&row))
                .map_err(RecordError::new)?;
        }
        self.flush().map_err(RecordError::new)
    }
}

impl Drop for TraceWriter {
    fn drop(&mut self) {
        // Best effort: an error here has nowhere to go, and every earlier flush already landed.
        let _ = self.out.flush();
    }
}
