//! One column of the trace table: what [`super::TraceLayout::dictionary`] lists for each column
//! (name, unit, meaning, timing, export group, older names) and how the writer fills it from a
//! tick's record (its getter) or in a stopped run's end row.

use controller::arx::pole_frequency_hz;
use controller::control_loop::{RunEnd, TickRecord};
use controller::io::RigStatus;
use controller::law::ControlLaw;
use serde::Serialize;

/// One column of a trace: its name, unit, meaning and timing (what `NAME.units.json` holds, in
/// this order), and, not serialised, its export group, its older names, and the getters the
/// writer fills its cells with. [`super::TraceLayout::dictionary`] lists every column of a
/// trace, in order.
#[derive(Clone, Debug, Serialize)]
pub struct ColumnInfo {
    /// The header name.
    pub name: String,
    /// The unit, one of [`super::UNIT_SUFFIXES`] (`"1"`: a pure number, flags 0/1 included).
    pub unit: &'static str,
    /// What it is.
    pub meaning: String,
    /// When in the tick it holds ([`super::timing`]).
    pub timing: &'static str,
    /// The signal group `rig export` puts it in (an MCAP channel).
    #[serde(skip)]
    pub group: Group,
    /// The per-axis name and meaning with `{i}` for the axis (`y{i}_m`), for columns that come
    /// one per axis; docs/trace-columns.md lists such a pair once.
    #[serde(skip)]
    pub generic: Option<(String, String)>,
    /// Older names of this column and how many old units make one new one (the value is
    /// divided by it): [`super::TraceReader`] reads them under this name ([`legacy_rename`]).
    ///
    /// [`legacy_rename`]: super::legacy_rename
    #[serde(skip)]
    pub formerly: Vec<(String, f64)>,
    /// What `get` and `get_end` are told: the axis (0-based), the θ entry or the pole pair.
    #[serde(skip)]
    pub index: usize,
    /// The cell of a sample's row.
    #[serde(skip)]
    pub get: Get,
    /// The cell of a stopped run's end row (module docs of [`super`], "How a stopped run ends");
    /// empty for a column the end row does not fill.
    #[serde(skip)]
    pub get_end: GetEnd,
}

/// A column's getter: its cell in the row of `row`'s tick, given the column's `index`.
pub type Get = fn(row: &Row<'_>, index: usize) -> Cell;

/// A column's cell in a stopped run's end row.
pub type GetEnd = fn(end: &EndRow<'_>) -> Cell;

/// The end-row getter of a column the end row leaves empty.
pub fn empty_at_end(_: &EndRow<'_>) -> Cell {
    Cell::Empty
}

/// One cell, before it is written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// No value at this tick (an empty cell).
    Empty,
    /// A number, written in Rust's shortest round-trip form (`{}`); empty when not finite.
    Num(f64),
    /// A count or code.
    Int(u64),
    /// A flag: `1` or `0`.
    Flag(bool),
    /// The row's `event` text (what was noted since the last row; `TraceWriter::note_event`).
    Event,
}

impl Cell {
    /// A number, empty for `None`.
    pub fn num_or_empty(v: Option<f64>) -> Cell {
        v.map_or(Cell::Empty, Cell::Num)
    }
}

/// The signal group of a column: the MCAP channel `rig export` puts it on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Group {
    /// `tick` and `t_s`, which every message carries.
    Time,
    /// Measured, reference, true and twin positions.
    Positions,
    /// Commands and applied voltages, saturation.
    Voltages,
    /// The plant: true velocity, wheel, disturbance force, end stops.
    Plant,
    /// θ and the estimators' own columns.
    Estimator,
    /// The design's state, the z-plane analysis, the tones' internal model.
    Design,
    /// Compute time, the rig's counters and the link.
    Link,
    /// The `event` text.
    Events,
    /// A column the dictionary does not know.
    #[default]
    Other,
}

impl Group {
    /// The groups that are channels, in the order `rig export` creates them.
    pub const CHANNELS: [Group; 8] = [
        Group::Positions,
        Group::Voltages,
        Group::Plant,
        Group::Estimator,
        Group::Design,
        Group::Link,
        Group::Events,
        Group::Other,
    ];

    /// The MCAP topic (`/rig/positions`, …); `None` for [`Group::Time`].
    pub fn topic(self) -> Option<&'static str> {
        Some(match self {
            Group::Time => return None,
            Group::Positions => "/rig/positions",
            Group::Voltages => "/rig/voltages",
            Group::Plant => "/rig/plant",
            Group::Estimator => "/rig/estimator",
            Group::Design => "/rig/design",
            Group::Link => "/rig/link",
            Group::Events => "/rig/events",
            Group::Other => "/rig/other",
        })
    }
}

/// What a column's getter reads: the tick's record, and what the writer derived from it once
/// for the whole row.
pub struct Row<'a> {
    /// The loop's record of the tick.
    pub rec: &'a TickRecord<'a>,
    /// Model units per metre (the estimator's prediction errors and the disturbance observer
    /// are in model units; their columns are in metres).
    pub per_m: f64,
    /// The tick's z-plane analysis (layouts with it; else empty).
    pub poles: &'a PoleRow,
}

/// What a stopped run's end row is filled from.
pub struct EndRow<'a> {
    /// One tick after the last sample (0 without one).
    pub tick: u64,
    /// Rig time of that tick [s].
    pub t_s: f64,
    /// The rig's counters of the last sample, if any.
    pub last: Option<&'a RigStatus>,
    /// How the run ended.
    pub end: &'a RunEnd<'a>,
}

/// The z-plane analysis of one tick: the largest |z| of the closed-loop and controller poles,
/// and the model's upper-half-plane (and real) pole pairs by frequency. Kept by the writer and
/// refilled each row, so its buffer is allocated once.
#[derive(Clone, Debug, Default)]
pub struct PoleRow {
    /// The law gave a design report this tick (else every z-plane cell is empty).
    pub report: bool,
    /// Largest |z| of the achieved closed-loop poles.
    pub cl_max_abs: f64,
    /// Largest |z| of the roots of det R.
    pub ctrl_max_abs: f64,
    /// (frequency [Hz], |z|) of the model's poles with Im z ≥ 0, by frequency.
    pub pairs: Vec<(f64, f64)>,
}

impl PoleRow {
    /// Refills from the law's design report, with tick period `dt_s` [s].
    pub fn update(&mut self, law: &dyn ControlLaw, dt_s: f64) {
        self.pairs.clear();
        let Some(rep) = law.design_report() else {
            self.report = false;
            return;
        };
        let max_abs = |v: &[nalgebra::Complex<f64>]| v.iter().map(|z| z.norm()).fold(0.0, f64::max);
        self.report = true;
        self.cl_max_abs = max_abs(&rep.closed_loop_poles);
        self.ctrl_max_abs = max_abs(&rep.controller_poles);
        self.pairs.extend(
            rep.model_poles
                .iter()
                .filter(|z| z.im >= 0.0)
                .map(|z| (pole_frequency_hz(*z, dt_s), z.norm())),
        );
        self.pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
}
