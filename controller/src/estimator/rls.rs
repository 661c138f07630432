//! Recursive least squares with a forgetting factor (the paper's λ = 0.995 baseline).

use super::recursive::{RecursiveState, recursive_accessors};
use super::{Estimator, EstimatorConfig, EstimatorDiagnostics, EstimatorError, check};
use crate::blas;
use nalgebra::{DMatrix, DVector};

/// Recursive least squares with exponential forgetting:
///
/// ```text
/// e(k) = y(k) − θ(k−1)ᵀΨ(k)
/// K(k) = P(k−1)Ψ(k) / (λ + Ψ(k)ᵀP(k−1)Ψ(k))
/// θ(k) = θ(k−1) + K(k) e(k)
/// P(k) = (P(k−1) − K(k)Ψ(k)ᵀP(k−1)) / λ
/// ```
///
/// Without excitation (Ψ → 0) P grows as λ⁻ᵏ: the estimator winds up, which is the bursting
/// mechanism of the paper's Figs. 5–6.
#[derive(Clone, Debug)]
pub struct RlsForgetting {
    lambda: f64,
    s: RecursiveState,
}

impl RlsForgetting {
    /// A new estimator from θ(0) and P(0) = p0·I with forgetting factor λ ∈ (0, 1].
    pub fn new(theta0: DVector<f64>, p0: f64, lambda: f64) -> Result<Self, EstimatorError> {
        check(
            "lambda",
            lambda,
            lambda > 0.0 && lambda <= 1.0,
            "must be in (0, 1]",
        )?;
        check("p0", p0, p0 > 0.0, "must be positive")?;
        Ok(RlsForgetting {
            lambda,
            s: RecursiveState::new(theta0, p0),
        })
    }

    /// The forgetting factor.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
}

impl Estimator for RlsForgetting {
    fn update(&mut self, psi: &DVector<f64>, y: f64) -> EstimatorDiagnostics {
        let st = &mut self.s;
        // nalgebra's arithmetic on the storage (crate::blas): the same bits, fewer
        // instructions. Ψ has θ's length (the regressor's layout).
        let psi = psi.as_slice();
        let e = y - blas::dot(st.theta.as_slice(), psi);
        blas::gemv(st.p.as_slice(), psi, st.ppsi.as_mut_slice());
        let ppsi = st.ppsi.as_slice();
        let denom = self.lambda + blas::dot(psi, ppsi);
        // In the scratch, so that the update allocates nothing.
        let (new_theta, new_p) = (st.theta_new.as_mut_slice(), st.p_new.as_mut_slice());
        new_theta.copy_from_slice(st.theta.as_slice());
        blas::axpy(e / denom, ppsi, new_theta);
        new_p.copy_from_slice(st.p.as_slice());
        blas::ger(-1.0 / denom, ppsi, ppsi, new_p);
        for v in new_p.iter_mut() {
            *v /= self.lambda;
        }
        let ok = e.is_finite()
            && denom.is_finite()
            && new_theta.iter().all(|v| v.is_finite())
            && new_p.iter().all(|v| v.is_finite());
        st.commit(ok, e, false)
    }
    recursive_accessors!();
    fn retune(&mut self, cfg: &EstimatorConfig) -> Result<bool, EstimatorError> {
        match *cfg {
            EstimatorConfig::RlsForgetting { lambda, p0 } => {
                // Validates both.
                RlsForgetting::new(DVector::zeros(1), p0, lambda)?;
                self.lambda = lambda;
                Ok(true)
            }
            EstimatorConfig::ConstantTraceDeadZone { .. } => Ok(false),
        }
    }
}
