//! The state both recursive estimators carry, and their shared trait accessors.

use super::EstimatorDiagnostics;
use nalgebra::{DMatrix, DVector};

/// The state both recursive estimators carry: θ, P, the last report, and the scratch the update
/// works in (P·Ψ and the candidate θ(k), P(k)), so that an update allocates nothing.
#[derive(Clone, Debug)]
pub(super) struct RecursiveState {
    pub(super) theta: DVector<f64>,
    pub(super) p: DMatrix<f64>,
    pub(super) diag: EstimatorDiagnostics,
    /// Scratch: P(k−1)·Ψ(k).
    pub(super) ppsi: DVector<f64>,
    /// Scratch: the candidate θ(k), taken by [`RecursiveState::commit`] when finite.
    pub(super) theta_new: DVector<f64>,
    /// Scratch: the candidate P(k).
    pub(super) p_new: DMatrix<f64>,
}

impl RecursiveState {
    /// θ(0) and P(0) = p0·I.
    pub(super) fn new(theta0: DVector<f64>, p0: f64) -> Self {
        let n = theta0.len();
        RecursiveState {
            p: DMatrix::identity(n, n) * p0,
            ppsi: DVector::zeros(n),
            theta_new: DVector::zeros(n),
            p_new: DMatrix::zeros(n, n),
            diag: EstimatorDiagnostics {
                trace_p: p0 * n as f64,
                ..Default::default()
            },
            theta: theta0,
        }
    }

    /// Back to θ(0) and P(0) = p0·I in place (no allocation when the length is unchanged).
    pub(super) fn reset(&mut self, theta0: &DVector<f64>, p0: f64) {
        if theta0.len() == self.theta.len() {
            self.theta.copy_from(theta0);
            self.p.fill_with_identity();
            self.p *= p0;
            self.diag = EstimatorDiagnostics {
                trace_p: p0 * theta0.len() as f64,
                ..Default::default()
            };
        } else {
            *self = RecursiveState::new(theta0.clone(), p0);
        }
    }

    pub(super) fn set_theta(&mut self, theta: &DVector<f64>) {
        if theta.len() == self.theta.len() && theta.iter().all(|v| v.is_finite()) {
            self.theta.copy_from(theta);
        }
    }

    /// Ends an update with prediction error `e`: when `ok` (the update is finite) the candidate
    /// θ(k), P(k) in the scratch become the estimate, else θ and P are kept and the update is
    /// flagged as guarded; returns the report.
    pub(super) fn commit(
        &mut self,
        ok: bool,
        e: f64,
        dead_zone_active: bool,
    ) -> EstimatorDiagnostics {
        if ok {
            std::mem::swap(&mut self.theta, &mut self.theta_new);
            std::mem::swap(&mut self.p, &mut self.p_new);
        }
        self.diag = EstimatorDiagnostics {
            trace_p: crate::blas::trace(self.p.as_slice(), self.p.nrows()),
            prediction_error: if e.is_finite() { e } else { 0.0 },
            dead_zone_active,
            guarded: !ok,
            ..Default::default()
        };
        self.diag
    }
}

/// The trait's accessors, the same for both recursive estimators.
macro_rules! recursive_accessors {
    () => {
        fn theta(&self) -> &DVector<f64> {
            &self.s.theta
        }
        fn p(&self) -> &DMatrix<f64> {
            &self.s.p
        }
        fn reset(&mut self, theta0: &DVector<f64>, p0: f64) {
            self.s.reset(theta0, p0);
        }
        fn set_theta(&mut self, theta: &DVector<f64>) {
            self.s.set_theta(theta);
        }
        fn diagnostics(&self) -> EstimatorDiagnostics {
            self.s.diag
        }
    };
}

pub(super) use recursive_accessors;
