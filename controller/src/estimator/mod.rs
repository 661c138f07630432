//! Parameter estimators for the ARX rows θᵢ, one estimator per output as in the paper.
//!
//! * [`RlsForgetting`]: recursive least squares with a forgetting factor λ (the paper's λ = 0.995
//!   baseline, Figs. 5–6).
//! * [`ConstantTraceDeadZone`]: the paper's modified least squares, eqs. (5)–(10).
//! * [`BatchLeastSquares`]: offline least squares on recorded data, for θ(0).
//!
//! Units: ψ and y are in the model's units (millimetres and volts for this project), so the
//! prediction error and the dead-zone threshold δ are in millimetres.

//! One concept per module: the trait and its report here; [`recursive`] the state the recursive
//! estimators share; [`rls`], [`constant_trace`] and [`batch`] the estimators; [`robust`] the
//! robustness options of the constant-trace estimator; [`config`] the serializable choice.

mod batch;
mod config;
mod constant_trace;
mod information;
mod recursive;
mod rls;
mod robust;
#[cfg(test)]
mod tests;

pub use batch::BatchLeastSquares;
pub use config::EstimatorConfig;
pub use constant_trace::{ConstantTraceDeadZone, ConstantTraceParams};
pub use information::InformationMatrix;
pub use rls::RlsForgetting;
pub use robust::{ExcitationGate, Projection, RowLayout, SensorDeadZone};

use nalgebra::{DMatrix, DVector};

/// What one update did, for traces.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EstimatorDiagnostics {
    /// tr P(k) after the update.
    pub trace_p: f64,
    /// A-priori prediction error e(k) = y(k) − θ(k−1)ᵀΨ(k), in the model's output unit.
    pub prediction_error: f64,
    /// The dead zone held θ and P̄ (|e| ≤ 2δ, eq. 10). Always false for estimators without one.
    pub dead_zone_active: bool,
    /// The update was rejected because it would have produced a non-finite value; θ and P were
    /// kept. This never happens on sane data; it guards the loop against NaN.
    pub guarded: bool,
    /// The excitation gate held θ and P̄: the smallest eigenvalue of the windowed information
    /// matrix was below its threshold ([`ExcitationGate`]). Always false without a gate.
    pub excitation_gated: bool,
    /// The smallest eigenvalue of the windowed information matrix F(k) ([`ExcitationGate`]), in
    /// the regressor's units squared (mm², V², mm·V); 0 without a gate.
    pub information_min_eig: f64,
    /// Projection clipped at least one parameter onto its bound this update ([`Projection`]).
    pub projected: bool,
}

/// Errors of estimator construction and batch solving.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum EstimatorError {
    /// A parameter breaks its rule.
    #[error("estimator parameter `{name}` = {value}: {rule}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        rule: &'static str,
    },
    /// θ(0) does not have the estimator's length.
    #[error("initial theta has {got} values, the estimator needs {want}")]
    Length {
        /// Values given.
        got: usize,
        /// Values needed.
        want: usize,
    },
    /// The batch data do not determine θ (too few rows, or no excitation).
    #[error("batch least squares: {0}")]
    Batch(String),
}

/// A recursive estimator of one ARX row θᵢ.
pub trait Estimator: Send {
    /// One update with regressor Ψ(k) and the measured output yᵢ(k).
    fn update(&mut self, psi: &DVector<f64>, y: f64) -> EstimatorDiagnostics;
    /// The current estimate θᵢ(k) (a column vector in the paper's row layout).
    fn theta(&self) -> &DVector<f64>;
    /// The current projection (covariance) matrix P(k).
    fn p(&self) -> &DMatrix<f64>;
    /// Restarts from θ(0) and P(0) = p0·I.
    fn reset(&mut self, theta0: &DVector<f64>, p0: f64);
    /// Replaces θ, keeping P (values must be finite and of the estimator's length; others are
    /// ignored).
    fn set_theta(&mut self, theta: &DVector<f64>);
    /// The diagnostics of the last update.
    fn diagnostics(&self) -> EstimatorDiagnostics;
    /// Takes new parameters of the same kind in place, keeping θ and P; returns false (changing
    /// nothing) when `cfg` is another kind. P(0) is only used by [`Estimator::reset`].
    fn retune(&mut self, cfg: &EstimatorConfig) -> Result<bool, EstimatorError> {
        let _ = cfg;
        Ok(false)
    }
}

pub(crate) fn check(
    name: &'static str,
    value: f64,
    ok: bool,
    rule: &'static str,
) -> Result<(), EstimatorError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(EstimatorError::Parameter { name, value, rule })
    }
}
