//! Traces: every channel at every tick, streamed to CSV as the run goes (docs/design.md §10).
//!
//! Beside `NAME.csv` the writer puts `NAME.units.json`, the units dictionary of that very file
//! ([`TraceLayout::dictionary`]).
//!
//! # What survives a kill
//!
//! The writer hands its rows to the operating system ([`TraceWriter::flush`]) whenever
//! [`FLUSH_INTERVAL_S`] (50 ms) of wall clock have passed since it last did, checked after
//! every row, and at least every [`FLUSH_EVERY_TICKS`] rows; it flushes at once after a run's
//! end row ([`Recorder::end`]) and when it is dropped. A process killed outright (`kill -9`, a
//! crash) therefore loses only rows it recorded during the last 50 ms of wall clock before its
//! newest row (at 400 Hz: at most 20 rows, plus the one being written); the file's page-cache
//! copy survives the process. [`TraceReader`] tolerates the truncated last line such a kill can
//! leave. The check is one `Instant::now()` per row, taken after the loop's `RigIo::submit`
//! (off the rig's deadline); simulated runs, which run much faster than real time, follow the
//! same rule, so their rows change only in when they reach the file.
//!
//! # How a stopped run ends
//!
//! When the rig stops a run (a latched rig fault such as the watchdog or an e-stop, a stale
//! link, a disconnect, an interrupted host), the loop hands the writer a
//! [`controller::control_loop::RunEnd`] and the writer adds one **end row** to traces with link
//! columns or an `event` column (rig traces, viewer recordings; a simulated `rig run` trace
//! stays as it was): `tick` and `t_s` one tick after the last sample (the first tick the loop
//! did not complete), `rig_fault_code` the end code (the rig's fault code, or a host-side code
//! ≥ 256: 256 stale link, 257 disconnected, 258 interrupted, 259 invalid plant state, 260 other;
//! [`controller::io::end_code`], docs/protocol.md §10), `link_state` and the host's counters as
//! they were at the end, the rig's counters of its last sample, `event` `end=NAME`
//! (`end=watchdog`, `end=link_stale`, …) where the layout has events, and every other cell empty
//! (no sample was taken). So a trace agrees with its run's `metrics.json` about why it ended.
//! [`TraceReader::end_row`] finds it and [`TraceReader::without_end_row`] drops it (for
//! consumers that need a sample in every row, such as `rig identify`).
//!
//! # Units and names
//!
//! Every value is in SI units, and every name ends in its unit: `_s`, `_m`, `_m_per_s`, `_v`,
//! `_n`, `_rad`, `_hz`. A name without a unit suffix is a pure number: a flag (0/1), a count, a
//! code, an index, a ratio, a magnitude |z| or a condition number. The one exception to SI is
//! the ARX model's own numbers (docs/design.md §9): the b coefficients carry the model's unit in
//! their name (`b11_mm_per_v`); the a coefficients and tr P are pure numbers of that model (tr P
//! adds 1/mm²- and 1/V²-weighted entries, as the estimator does).
//!
//! | column | unit | meaning |
//! |---|---|---|
//! | `tick` | 1 | the rig's tick index of the sample |
//! | `t_s` | s | rig time of the sample |
//! | `y{i}_m` | m | measured position (what the law sees) |
//! | `r{i}_m` | m | reference |
//! | `u{i}_v` | V | command computed from sample k (handed over at tick k+1, applied over k+1 … k+2) |
//! | `u{i}_applied_v` | V | voltage applied over the interval that ended at sample k (row k−2's command, clamped and DAC-rendered) |
//! | `u{i}_unsat_v` | V | the law's command before its own saturation |
//! | `sat{i}` | 0/1 | the law saturated |
//! | `x{i}_true_m`, `v{i}_true_m_per_s` | m, m/s | true position and velocity (simulated plants only) |
//! | `wheel{i}_rad`, `fd{i}_n` | rad, N | eccentric wheel angle and disturbance force (simulated plants only) |
//! | `end_stop{i}` | 0/1 | the mass touches an end stop |
//! | θ | 1, mm/V | the estimate, named as in the paper for a 2×2 ARX(2,2) (`a11` … `b42_mm_per_v`), else `theta{row}_{k}` (`…_mm_per_v` for the b part) |
//! | `trP{i}` | 1 | tr P of estimator i (self-tuning laws) |
//! | `e{i}_m` | m | a-priori prediction error of estimator i |
//! | `dz{i}` | 0/1 | the dead zone held the update |
//! | `cond` | 1 | condition number of the last good Diophantine solve (pole-placement laws) |
//! | `held` | 0/1 | the last redesign failed and the last good controller is held |
//! | `supervisor_fallback` | 0/1 | the supervisor rejected the last redesign it judged and the last good controller is applied, or its prediction-error criterion tripped and the law applies its fallback (self-tuning law with `supervisor`) |
//! | `supervisor_reason` | 1 | why `supervisor_fallback`: 0 none, 1 modulus margin, 2 det R root, 3 prediction error |
//! | `state_limited`, `conditioned` | 0/1 | RST state clipped / back-calculated |
//! | `cl_pole_max_abs` | 1 | largest \|z\| of the achieved closed-loop poles (design vs current estimate) |
//! | `ctrl_pole_max_abs` | 1 | largest \|z\| of the roots of det R (> 1: R⁻¹ unstable) |
//! | `model_f{j}_hz`, `model_z{j}_abs` | Hz, 1 | the estimate's open-loop pole pairs, by frequency |
//! | `law_compute_s` | s | the law's compute time, wall clock (only where measured: rig runs, viewer recordings) |
//! | `event` | text | what changed before this tick's step, `;`-separated (`law=pid`, `zeta_m1=0.9`, `estop=on`, `reset=rig`); empty on most rows (viewer recordings only) |
//! | `rig_missed_cmds`, `rig_late_ticks`, `rig_fault_code` | 1 | the rig's own counts of the commands it missed and of its late ticks, its fault code; in an end row the end code (rig traces) |
//! | `link_state`, `rtt_s`, `jitter_s`, `host_answer_s`, `frame_errors`, `link_lost_samples`, `reconnects`, `host_late_ticks` | 1, s | the link: state, round trip, jitter, the host's answer, the host's counters (rig traces; docs/design.md §11) |
//! | `y{i}_twin_m`, `y{i}_residual_m` | m | the shadow twin's position and measured minus twin (rig traces) |
//!
//! Columns a run cannot fill are left out rather than written empty: a simulated trace has no
//! compute time (wall-clock time would break its bit-for-bit determinism) and no link columns, a
//! rig trace no true state, a law without an estimator no `trP`/`e`/`dz`. A viewer recording
//! keeps every law column, since the law can be switched while it records (empty cells then).
//!
//! Traces written before these names ([`legacy_columns`]: `e1_mm`, `compute_us`, `b11`,
//! `rig_missed_commands`, `samples_lost`, `missed_deadlines`, …) are read under the new names,
//! converted to the new units. The counters' names are docs/design.md §11's timing vocabulary.
//!
//! The one text column, `event` (unit `text`, [`is_text_column`]), is written only by recordings made in the
//! viewer, where the user changes things while the loop runs; a `rig run` trace has nothing to
//! note (its settings are the scenario's throughout) and leaves the column out. Traces without
//! it read as before.
//!
//! # Where each part lives
//!
//! - this module: the vocabulary every part asks (units, timing, the flush rule) and
//!   [`TraceError`];
//! - `column`: [`ColumnInfo`], one column of the table: name, unit, meaning, timing, export
//!   [`Group`], older names, and the getters that fill its cell from a tick's [`Row`] or a
//!   stopped run's [`EndRow`];
//! - `layout`: [`TraceLayout`] and its [`TraceLayout::dictionary`], the one table of a trace's
//!   columns: the writer fills each row from it, the reader renames older names by it, the
//!   exporters take groups and units from it, and docs/trace-columns.md is generated from it;
//! - `writer`: [`TraceWriter`], the CSV recorder and its flush rule;
//! - `reader`: [`TraceReader`] and the header rule shared with the streaming reader.

mod column;
mod layout;
mod reader;
mod writer;

pub use column::{Cell, ColumnInfo, EndRow, Get, GetEnd, Group, PoleRow, Row};
pub use layout::{
    ArxShape, TraceLayout, column, full_dictionary, group_of, is_text_column, is_theta_column,
    theta_column_names, theta_is_b, theta_names, unit_suffix,
};
pub(crate) use reader::TraceHeader;
pub use reader::{TraceReader, legacy_columns, legacy_rename};
pub use writer::{TraceWriter, units_beside};

/// Rows between flushes at most: 100 ticks = 0.25 s at 400 Hz (an upper bound beside
/// [`FLUSH_INTERVAL_S`], which decides on a rig running in real time).
pub const FLUSH_EVERY_TICKS: u64 = 100;

/// Wall clock between flushes at most [s]: a row is handed to the operating system by the first
/// row recorded 50 ms or more after the last flush (module docs, "What survives a kill").
pub const FLUSH_INTERVAL_S: f64 = 0.050;

/// Unit names of the dictionary and the name suffix each one asks for (`"1"`: a pure number, no
/// suffix).
pub const UNIT_SUFFIXES: [(&str, &str); 11] = [
    ("s", "_s"),
    ("m", "_m"),
    ("m/s", "_m_per_s"),
    ("V", "_v"),
    ("N", "_n"),
    ("rad", "_rad"),
    ("Hz", "_hz"),
    ("mm/V", "_mm_per_v"),
    ("m/V", "_m_per_v"),
    ("1", ""),
    ("text", ""),
];

/// When in the tick a value holds.
pub mod timing {
    /// Taken with the sample of tick k, at `t_s`.
    pub const AT_SAMPLE: &str = "at the sample of tick k (time t_s)";
    /// Over the interval that ended with the sample of tick k.
    pub const OVER_LAST_INTERVAL: &str =
        "over the interval from tick k-1 to tick k, which ended at this sample";
    /// The law's computation at tick k (before its own clamp).
    pub const AT_STEP: &str = "the law's output at tick k, from the sample of tick k";
    /// Computed from sample k: handed over at tick k+1, applied over the interval from k+1 to
    /// k+2 (the computation delay, docs/design.md), so it is row k+2's applied voltage.
    pub const NEXT_INTERVAL: &str = "computed from the sample of tick k; handed to the rig at tick \
                                     k+1 and applied over the interval from tick k+1 to k+2 (row \
                                     k+2's u_applied_v)";
    /// The law's state after its step on sample k.
    pub const AFTER_STEP: &str = "after the law's step on the sample of tick k";
    /// Counted from the start of the run to tick k.
    pub const CUMULATIVE: &str = "cumulative, from the start of the run up to tick k";
    /// Measured while the law stepped on sample k.
    pub const DURING_STEP: &str = "measured while the law stepped on the sample of tick k";
    /// Applied between tick k-1 and tick k: the law's step on sample k ran with it.
    pub const BEFORE_STEP: &str =
        "applied after tick k-1 and before the law's step on the sample of tick k";
}

/// Errors writing or reading traces; each names the file.

#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// Creating, writing or reading the file failed: its path, what was being done and the
    /// OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// A trace file's content is not what a trace holds.
    #[error("{path}:{line}: {message}")]
    Format {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What was wrong.
        message: String,
    },
}

#[cfg(test)]
mod tests;
