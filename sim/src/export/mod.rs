//! Trace export for other tools (issue 12 §6, docs/trace-columns.md): MCAP for Foxglove and
//! PlotJuggler ([`to_mcap`]), MATLAB's MAT v5 ([`mat5`]), and the units dictionary of every
//! column that both carry ([`columns`]).
//!
//! Both exports read a trace as [`TraceReader`] reads it (older column names already renamed
//! and converted) and take each column's unit, meaning and timing from the `NAME.units.json`
//! written beside the trace ([`crate::trace::units_beside`]); a trace without one gets them from
//! the trace dictionary ([`crate::trace::full_dictionary`]), or, for a column that is in neither, the unit its name's
//! suffix says ([`crate::trace::UNIT_SUFFIXES`]) and the meaning "unknown".

pub mod columns;
pub mod mat5;
pub mod to_mcap;

pub use columns::{Column, trace_columns};

/// Errors exporting a trace; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Reading the trace failed.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
    /// Reading the units dictionary, or creating or writing the output, failed: the path, what
    /// was being done and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// The units dictionary beside the trace is not one (`rig-trace-units/1`).
    #[error("{path}: not a units dictionary (rig-trace-units/1): {message}")]
    Dictionary {
        /// The dictionary file.
        path: String,
        /// What the JSON parser said.
        message: String,
    },
    /// The MCAP writer failed (its own error, or the file's I/O under it).
    #[error("{path}: writing MCAP: {source}")]
    Mcap {
        /// The output file.
        path: String,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// The trace cannot be written in this format (a bad time, a name the format cannot hold).
    #[error("{path}: {message}")]
    Content {
        /// The trace.
        path: String,
        /// What is wrong, naming the row or column.
        message: String,
    },
}

pub(crate) fn io_err(
    path: &std::path::Path,
    op: controller::FileOp,
) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |e| controller::FileError::new(path, op, e).into()
}
