//! Trace export for other tools (issue 12 §6, docs/trace-columns.md): MCAP for Foxglove and
//! PlotJuggler ([`to_mcap`]), MATLAB's MAT v5 ([`mat5`]), and the units dictionary of every
//! column that both carry ([`columns`]).
//!
//! Both exports read a trace as [`TraceReader`] reads it (older column names already renamed
//! and converted) and take each column's unit, meaning and timing from the `NAME.units.json`
//! written beside the trace ([`crate::trace::units_beside`]); a trace without one gets them from
//! [`columns::full_layout`]'s dictionary, or, for a column that is in neither, the unit its name's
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
    /// Reading the units dictionary, or creating or writing the output, failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        message: String,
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

pub(crate) fn io_err(path: &std::path::Path) -> impl Fn(std::io::Error) -> ExportError + '_ {
    move |e| ExportError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}
