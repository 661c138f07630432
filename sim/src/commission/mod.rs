//! Commissioning a physical rig (or its emulator, or the QEMU firmware): the measurement
//! procedure behind `rig commission --port PATH`, on any [`controller::io::RigIo`], with no terminal and no
//! serial port of its own (the command keeps the connection, the prompts and the Ctrl-C
//! handler).
//!
//! On the rig's own 400 Hz (the rig is the clock master: each [`controller::io::RigIo::exchange`] returns the
//! next sample), axis by axis and open loop, [`run_procedure`]:
//!
//! 1. **jogs** the motor with ±`jog_v` for `jog_s` (+ first, a 0 V settle after each), stopping
//!    early when an axis moves more than `max_travel_mm`, and checks the direction: +V must give
//!    + counts (up) on the driven axis ([`measure`]'s `jog`);
//! 2. finds the **dead band**: DAC steps from 0 V, each held 50 ms, up until the axis moves 2
//!    counts beyond its rest band, then (at rest again) down; the mean of the two cancels the
//!    spring preload that friction leaves at rest;
//! 3. measures the **static gain** against the springs: approaches 0 V from −jog_v, then ramps
//!    to 0.5× and 1× the jog voltage (every point approached from below, so that friction leaves
//!    the same offset on each), holds each for `settle_s` and on until still, averages the last
//!    0.25 s, and fits a line through (V, mm) including the 0 V point.
//!
//! Around it: [`checks`] judges the constants of the rig's HELLO_ACK, [`plan`] turns a
//! [`CommissionRequest`] into the [`Plan`] the procedure applies (bounded by the rig's clamp),
//! [`precheck`] reads 0.1 s disarmed (a latched fault, axes outside their soft limits, motion
//! with the motors off), [`rigfile`] writes the rig file and the summary. Every failure is a
//! [`CommissionError`] that names the axis and the step.
//!
//! Tested against a synthetic spring plant (each module's unit tests, on the fake plant of
//! `tests.rs`), and end to end against the emulator through the command (`tests/commission.rs`).

pub mod checks;
mod driver;
pub mod finding;
pub mod measure;
pub mod plan;
pub mod precheck;
pub mod rest;
pub mod rigfile;
#[cfg(test)]
mod tests;

pub use checks::{check_constants, constants_text};
pub use finding::{Finding, Severity, axis_name};
pub use measure::{AxisReport, MOVE_COUNTS, run_procedure};
pub use plan::{CommissionRequest, Plan};
pub use precheck::{Precheck, precheck};
pub use rest::RestBand;
pub use rigfile::{Measured, rig_file_text, summary_text, utc_rfc3339};

use controller::io::RigIoError;

/// Why commissioning stopped. Its `Display` is the whole chain, outermost step first
/// (`axis 2 (M2): jog at +1.50 V: rig fault 7: …`), as a user reads it.
#[derive(Debug, thiserror::Error)]
pub enum CommissionError {
    /// The cancel callback asked to stop (Ctrl-C or SIGTERM in `rig commission`).
    #[error("interrupted (Ctrl-C or SIGTERM)")]
    Interrupted,
    /// The rig reported a fault in a sample.
    #[error("rig fault {code}: {text}")]
    Fault {
        /// The rig's fault code (docs/protocol.md §10).
        code: u8,
        /// Its meaning ([`controller::bridge::fault::text`]).
        text: &'static str,
    },
    /// The rig's link failed (stale, disconnected, a fault frame).
    #[error(transparent)]
    Rig(#[from] RigIoError),
    /// A request outside its range, or a step that could not be carried out, in words.
    #[error("{0}")]
    Refused(String),
    /// `source` happened during `step`.
    #[error("{step}: {source}")]
    During {
        /// What the procedure was doing (`axis 2 (M2)`, `jog at +1.50 V`, …).
        step: String,
        /// What went wrong there.
        source: Box<CommissionError>,
    },
}

impl CommissionError {
    /// The innermost error: what went wrong, without the steps around it.
    pub fn root(&self) -> &CommissionError {
        match self {
            CommissionError::During { source, .. } => source.root(),
            e => e,
        }
    }
}

/// Results of the procedure.
pub type Result<T, E = CommissionError> = std::result::Result<T, E>;

/// Names the step an error happened in (what `anyhow::Context` did in the command).
pub(crate) trait During<T> {
    /// Wraps an error in `step`.
    fn during(self, step: impl Into<String>) -> Result<T>;
    /// Wraps an error in the step `f` names (built only on error).
    fn during_with<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: Into<CommissionError>> During<T> for std::result::Result<T, E> {
    fn during(self, step: impl Into<String>) -> Result<T> {
        self.map_err(|e| CommissionError::During {
            step: step.into(),
            source: Box::new(e.into()),
        })
    }

    fn during_with<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| CommissionError::During {
            step: f().into(),
            source: Box::new(e.into()),
        })
    }
}

/// A [`CommissionError::Refused`] from text.
pub(crate) fn refused(text: impl Into<String>) -> CommissionError {
    CommissionError::Refused(text.into())
}

#[cfg(test)]
mod error_tests {
    use super::*;

    #[test]
    fn the_chain_reads_outermost_step_first_and_root_finds_the_cause() {
        let e: Result<()> = Err(CommissionError::Fault {
            code: 7,
            text: "e-stop button",
        });
        let e = e
            .during("jog at +1.50 V")
            .during_with(|| axis_name(1))
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "axis 2 (M2): jog at +1.50 V: rig fault 7: e-stop button"
        );
        assert!(matches!(e.root(), CommissionError::Fault { code: 7, .. }));
        // A link error keeps its own words and its source.
        let stale: Result<()> = Err(RigIoError::LinkStale {
            elapsed_ms: 21.0,
            limit_ms: 20.0,
        }
        .into());
        let s = stale.during("dead-band search").unwrap_err().to_string();
        assert!(s.starts_with("dead-band search: link stale"), "{s}");
    }
}
