//! The trace writer: one CSV row per tick, flushed by the rule of the module docs.

use super::{FLUSH_EVERY_TICKS, FLUSH_INTERVAL_S, LINK_COLUMNS, TraceError, TraceLayout};
use controller::arx::pole_frequency_hz;
use controller::control_loop::{RecordError, Recorder, RunEnd, TickRecord};
use controller::io::{AXES, RigStatus};
use controller::{FileError, FileOp};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Streams a trace to a CSV file. It is a [`Recorder`], so the loop feeds it directly.
pub struct TraceWriter {
    path: PathBuf,
    out: csv::Writer<BufWriter<File>>,
    layout: TraceLayout,
    ncols: usize,
    rows: u64,
    row: Vec<String>,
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

fn fmt(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

fn flag(b: bool) -> String {
    if b { "1".into() } else { "0".into() }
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
        let cols = layout.columns();
        out.write_record(&cols)
            .map_err(|e| FileError::new(path, FileOp::Write, e.into()))?;
        out.flush().map_err(FileError::at(path, FileOp::Flush))?;
        controller::file_error::write(&units_beside(path), layout.dictionary_json())?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            ncols: cols.len(),
            out,
            per_m: layout.arx.map_or(1e3, |a| a.unit.per_metre()),
            layout,
            rows: 0,
            row: Vec::with_capacity(cols.len()),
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

    fn write_row(&mut self) -> Result<(), TraceError> {
        self.out
            .write_record(&self.row)
            .map_err(|e| FileError::new(&self.path, FileOp::Write, e.into()))?;
        self.rows += 1;
        self.unflushed += 1;
        Ok(())
    }

    /// Fills the end row of a stopped run (module docs, "How a stopped run ends").
    fn fill_end_row(&mut self, end: &RunEnd<'_>) {
        let names = self.layout.columns();
        let mut r = vec![String::new(); names.len()];
        let mut put = |name: &str, v: String| {
            if let Some(i) = names.iter().position(|n| n == name) {
                r[i] = v;
            }
        };
        let (tick, t_s) = match self.last {
            Some((k, t, _)) => (k + 1, t + self.layout.dt_s),
            None => (0, 0.0),
        };
        put("tick", tick.to_string());
        put("t_s", fmt(t_s));
        if let Some((_, _, st)) = &self.last {
            put("rig_missed_cmds", st.missed_cmds.to_string());
            put("rig_late_ticks", st.late_ticks.to_string());
        }
        put("rig_fault_code", end.code.to_string());
        if let Some(k) = &end.link {
            put("link_state", k.health.code().to_string());
            put("frame_errors", k.frame_errors.to_string());
            put("link_lost_samples", k.link_lost_samples.to_string());
            put("reconnects", k.reconnects.to_string());
            put("host_late_ticks", k.host_late_ticks.to_string());
        }
        if self.layout.events {
            self.note_event(&end.event());
            put("event", std::mem::take(&mut self.event));
        }
        self.row = r;
    }

    fn fill_row(&mut self, rec: &TickRecord<'_>) {
        let r = &mut self.row;
        let l = &self.layout;
        r.clear();
        let s = rec.sample;
        let d = rec.diagnostics;
        r.push(s.tick.to_string());
        r.push(fmt(s.t_s));
        r.extend(s.y_m.iter().map(|v| fmt(*v)));
        r.extend(rec.reference_m.iter().map(|v| fmt(*v)));
        r.extend(rec.command.volts.iter().map(|v| fmt(*v)));
        r.extend(s.applied_v.iter().map(|v| fmt(*v)));
        r.extend(d.unsaturated_v.iter().map(|v| fmt(*v)));
        r.extend(d.saturated.iter().map(|b| flag(*b)));
        if l.truth {
            match &rec.truth {
                Some(t) => {
                    r.extend(t.x_m.iter().map(|v| fmt(*v)));
                    r.extend(t.v_m_per_s.iter().map(|v| fmt(*v)));
                    r.extend(t.wheel_angle_rad.iter().map(|v| fmt(*v)));
                    r.extend(t.disturbance_n.iter().map(|v| fmt(*v)));
                }
                None => r.extend(std::iter::repeat_n(String::new(), 4 * AXES)),
            }
        }
        r.extend(s.status.end_stop.iter().map(|b| flag(*b)));
        if let Some(a) = l.arx {
            let nth = a.m * a.m * (a.na + a.nb);
            for k in 0..nth {
                r.push(d.theta.get(k).map_or(String::new(), |v| fmt(*v)));
            }
        }
        if l.estimator {
            match &d.estimator {
                Some(e) => {
                    r.extend(e.iter().map(|x| fmt(x.trace_p)));
                    // Model units (mm) to metres.
                    r.extend(e.iter().map(|x| fmt(x.prediction_error / self.per_m)));
                    r.extend(e.iter().map(|x| flag(x.dead_zone_active)));
                }
                None => r.extend(std::iter::repeat_n(String::new(), 3 * AXES)),
            }
        }
        if l.design {
            match &d.design {
                Some(ds) => {
                    r.push(ds.condition.map_or(String::new(), fmt));
                    r.push(flag(ds.held));
                    r.push(flag(ds.supervisor_fallback));
                    r.push(ds.supervisor_reason.map_or(0, |c| c.code()).to_string());
                }
                None => r.extend(std::iter::repeat_n(String::new(), 4)),
            }
            r.push(flag(d.state_limited));
            r.push(flag(d.conditioned));
        }
        if l.rejection {
            match &d.rejection {
                Some(j) => {
                    r.extend(j.tone_hz.iter().map(|v| fmt(*v)));
                    r.extend(j.gain.iter().map(|v| fmt(*v)));
                    r.extend(j.strength.iter().map(|v| fmt(*v)));
                    r.extend(j.w_mm.iter().map(|v| fmt(*v / self.per_m)));
                    r.extend(j.u_q_v.iter().map(|v| fmt(*v)));
                }
                None => r.extend(std::iter::repeat_n(String::new(), 5 * AXES)),
            }
        }
        if l.pole_analysis && l.design {
            let pairs_n = l.model_pole_pairs();
            match rec.law.design_report() {
                Some(rep) => {
                    let max_abs = |v: &[nalgebra::Complex<f64>]| {
                        v.iter().map(|z| z.norm()).fold(0.0, f64::max)
                    };
                    r.push(fmt(max_abs(&rep.closed_loop_poles)));
                    r.push(fmt(max_abs(&rep.controller_poles)));
                    // Upper-half-plane (and real) poles, by frequency.
                    let dt = l.dt_s;
                    let mut pairs: Vec<(f64, f64)> = rep
                        .model_poles
                        .iter()
                        .filter(|z| z.im >= 0.0)
                        .map(|z| (pole_frequency_hz(*z, dt), z.norm()))
                        .collect();
                    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
                    for j in 0..pairs_n {
                        match pairs.get(j) {
                            Some((f, a)) => {
                                r.push(fmt(*f));
                                r.push(fmt(*a));
                            }
                            None => r.extend([String::new(), String::new()]),
                        }
                    }
                }
                None => r.extend(std::iter::repeat_n(String::new(), 2 + 2 * pairs_n)),
            }
        }
        if l.compute_time {
            r.push(fmt(rec.compute_s));
        }
        if l.link {
            r.push(s.status.missed_cmds.to_string());
            r.push(s.status.late_ticks.to_string());
            r.push(s.status.fault_code.to_string());
            match &rec.link {
                Some(k) => {
                    r.push(k.health.code().to_string());
                    r.push(k.rtt_us.map_or(String::new(), |v| fmt(f64::from(v) / 1e6)));
                    r.push(fmt(f64::from(k.jitter_us) / 1e6));
                    r.push(
                        k.answer_us
                            .map_or(String::new(), |v| fmt(f64::from(v) / 1e6)),
                    );
                    r.push(k.frame_errors.to_string());
                    r.push(k.link_lost_samples.to_string());
                    r.push(k.reconnects.to_string());
                    r.push(k.host_late_ticks.to_string());
                }
                None => r.extend(std::iter::repeat_n(String::new(), LINK_COLUMNS.len())),
            }
        }
        if l.twin {
            match &rec.shadow_m {
                Some(t) => {
                    r.extend(t.iter().map(|v| fmt(*v)));
                    r.extend((0..AXES).map(|i| fmt(s.y_m[i] - t[i])));
                }
                None => r.extend(std::iter::repeat_n(String::new(), 2 * AXES)),
            }
        }
        if l.events {
            r.push(std::mem::take(&mut self.event));
        }
        debug_assert_eq!(r.len(), self.ncols);
    }
}

impl Recorder for TraceWriter {
    /// Fails with a [`TraceError`] when the row cannot be written.
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        self.fill_row(rec);
        self.write_row().map_err(RecordError::new)?;
        let st = rec.sample;
        self.last = Some((st.tick, st.t_s, st.status));
        self.flush_if_due().map_err(RecordError::new)
    }

    /// Writes the end row (module docs, "How a stopped run ends") to traces with link or event
    /// columns, and flushes.
    fn end(&mut self, end: &RunEnd<'_>) -> Result<(), RecordError> {
        if self.layout.link || self.layout.events {
            self.fill_end_row(end);
            self.write_row().map_err(RecordError::new)?;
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
