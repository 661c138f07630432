//! PNG plots of runs, the paper's kind: reference vs output per mass, control voltage with the
//! rails, estimates and tr P, and uncontrolled-vs-controlled comparisons (Fig. 9).
//!
//! Drawn with plotters on its bitmap backend (into a `PngBuffer`), with the Ubuntu Light font embedded (no system
//! fonts needed). Long runs are decimated by min/max per pixel column, so every extreme shows.
//!
//! - `figure`: the figure model (a title over panels of series) and its drawing;
//! - `ticks`: axis ranges and "nice" tick labels;
//! - `runs`: the plots of one run, of an identification and of a comparison;
//! - `sweep`: the line plots and heatmaps of a parameter sweep;
//! - `legend`: the legend box they all draw;
//! - `png`: the pixel buffer every plot draws into, written as a PNG.

mod bode;
mod figure;
mod legend;
mod png;
mod runs;
mod sweep;
mod ticks;

pub(crate) use bode::{BODE_LEGEND_BORDER, BodeAxes, bode_chart, db};
pub use figure::*;
pub(crate) use legend::{LEGEND_BORDER, draw_legend};
pub use png::PngBuffer;
pub use runs::*;
pub use sweep::*;
pub use ticks::*;

/// Width and height [px] of the figures.
pub const FIGURE_SIZE: (u32, u32) = (1400, 900);

/// Errors drawing a figure; they name the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Drawing or writing the PNG failed.
    #[error("{path}: {message}")]
    Draw {
        /// The PNG file.
        path: String,
        /// What failed.
        message: String,
    },
    /// A trace lacks a column the plot needs.
    #[error("{0}")]
    Trace(#[from] sim::trace::TraceError),
}

#[cfg(test)]
mod tests;
