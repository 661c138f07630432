//! Why the loop thread refused a command. Each is turned into the message of one
//! [`LoopEvent::Rejected`](crate::live::LoopEvent::Rejected), where it is handled.

use crate::live::source::SourceError;
use controller::arx::ModelError;
use controller::law::TuneError;
use controller::signal::SignalError;
use sim::config::ConfigError;
use sim::scenario::{LawError, ScenarioError};
use sim::trace::TraceError;

/// Why the loop thread refused a command; its settings are unchanged.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The parameter does not belong to the law, or breaks its rule.
    #[error(transparent)]
    Param(#[from] TuneError),
    /// The new law's model could not be read.
    #[error("model: {0}")]
    Model(#[from] ModelError),
    /// The new law's model has another θ shape than the viewer's plots were set up for.
    #[error(
        "the model is {}×ARX({}, {}); the viewer's θ plots were set up for {}×ARX({}, {})",
        got.0, got.1, got.2, want.0, want.1, want.2
    )]
    Shape {
        /// Outputs, na and nb of the model.
        got: (usize, usize, usize),
        /// Outputs, na and nb of the plots.
        want: (usize, usize, usize),
    },
    /// The law cannot be built from its section.
    #[error(transparent)]
    Law(#[from] LawError),
    /// A reference signal is invalid.
    #[error("reference: {0}")]
    Reference(#[from] SignalError),
    /// A disturbance is invalid, or the plant cannot take it.
    #[error(transparent)]
    Disturbance(#[from] ConfigError),
    /// The rig source refused.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The law has no estimator to restart (its label).
    #[error("the {0} law has no estimator")]
    NoEstimator(&'static str),
    /// A file or folder could not be read or written: its path, what was being done and the
    /// OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// The trace file could not be created.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The settings could not be written as TOML.
    #[error("{path}: {source}")]
    Toml {
        /// The scenario file.
        path: String,
        /// Why.
        source: toml::ser::Error,
    },
    /// The scenario written does not read back.
    #[error("the saved scenario does not load: {0}")]
    SavedScenario(ScenarioError),
}

impl LiveError {
    /// An I/O error of `op` on `path`.
    pub(super) fn io(
        path: &std::path::Path,
        op: controller::FileOp,
    ) -> impl FnOnce(std::io::Error) -> LiveError + '_ {
        move |source| controller::FileError::new(path, op, source).into()
    }
}
