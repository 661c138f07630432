//! The paper's modified least squares, eqs. (5)–(10): constant trace with a dead zone.

use super::recursive::{RecursiveState, recursive_accessors};
use super::robust::ExcitationGate;
use super::{
    Estimator, EstimatorConfig, EstimatorDiagnostics, EstimatorError, InformationMatrix, check,
};
use crate::blas;
use nalgebra::{DMatrix, DVector};

/// Parameters of [`ConstantTraceDeadZone`]; see its docs for the equations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstantTraceParams {
    /// C1 > 0 (paper: 0.001).
    pub c1: f64,
    /// C2 ≥ 0 (paper: 0).
    pub c2: f64,
    /// ā ∈ (0, 1] (paper: 1).
    pub a_bar: f64,
    /// δ ≥ 0, model output unit (paper: 0.0001).
    pub delta: f64,
    /// c̄ ≥ 0 (not given in the paper; 0 by default).
    pub c_bar: f64,
}

/// The paper's modified recursive least squares, eqs. (5)–(10): a constant-trace algorithm with a
/// relative dead zone (Goodwin & Sin).
///
/// ```text
/// e(k)  = y(k) − θ(k−1)ᵀΨ(k)                                               (6)
/// a(k)  = ā if |e(k)| > 2δ, else 0                                          (10)
/// d(k)  = 1 + Ψᵀ P(k−1) Ψ + c̄ ΨᵀΨ
/// K(k)  = P(k−1) Ψ / d(k)                                                   (7)
/// θ(k)  = θ(k−1) + a(k) K(k) e(k)                                           (5)
/// P̄(k)  = P(k−1) − a(k) P(k−1) Ψ Ψᵀ P(k−1) / d(k)                           (8, corrected)
/// P(k)  = C1 P̄(k) / tr P̄(k) + C2 I                                         (9)
/// ```
///
/// **Correction to the paper.** The paper prints eq. (8) with P̄(k−1) on the right-hand side. The
/// algorithm it cites (Goodwin & Sin's constant-trace least squares) updates from the normalised
/// P(k−1), as written above; with the printed form P̄ would never see the normalisation of eq. (9)
/// and its trace would be unbounded below. The paper's "(I + ΨᵀPΨ + c̄ΨΨᵀ)⁻¹" is a scalar for a
/// single output; we read its c̄ΨΨᵀ as c̄ΨᵀΨ.
///
/// The dead zone gates both updates (5) and (8); eq. (9) is applied every tick, so
/// tr P(k) = C1 + n·C2 after every update, whatever P(0) was.
///
/// **Our robustness options** (each off by default, so the paper's algorithm is unchanged):
///
/// ```text
/// δ_eff   = max(δ, k·√(q²/12 + σ²))                 sensor-sized dead zone ([`SensorDeadZone`])
/// a(k)    = 0 also while λ_min(F(k)) < λ_th          excitation gate ([`ExcitationGate`])
/// θ(k)   ← θ(k) − σ (θ(k−1) − θ(0))                 leakage, every tick, also when frozen
/// θ(k)   ← clip(θ(k), lo, hi)                        projection ([`Projection`])
/// ```
///
/// Leakage's bias: with excitation R = E[ΨΨᵀ] and gain P/d the mean update vanishes at
/// θ* − θ_true = (PR/d + σI)⁻¹ σ (θ(0) − θ_true): along well excited directions (PR/d ≫ σ) the
/// bias is a fraction σ/(PR/d) of θ(0)'s error; along unexcited ones θ returns to θ(0) with time
/// constant 1/σ ticks (Ioannou & Sun §8.5.2, σ-modification; Ioannou & Kokotovic 1983).
#[derive(Clone, Debug)]
pub struct ConstantTraceDeadZone {
    params: ConstantTraceParams,
    s: RecursiveState,
    robust: Robustness,
    theta0: DVector<f64>,
    /// The excitation gate's windowed information matrix F(k).
    info: InformationMatrix,
}

/// The checked robustness options of one row.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct Robustness {
    /// k·σ_y [mm], 0 without a sensor dead zone.
    pub(super) delta_floor_mm: f64,
    /// The projection box [lo, hi].
    pub(super) bounds: Option<(DVector<f64>, DVector<f64>)>,
    pub(super) excitation: Option<ExcitationGate>,
    pub(super) leakage: f64,
    pub(super) needs_layout: bool,
}

impl Robustness {
    /// The options without the box (which needs θ(0) and the layout), for comparisons.
    pub(super) fn without_bounds(&self) -> Robustness {
        Robustness {
            bounds: None,
            ..self.clone()
        }
    }
}

impl ConstantTraceDeadZone {
    /// A new estimator from θ(0) and P(0) = P̄(0) = p0·I.
    pub fn new(
        theta0: DVector<f64>,
        p0: f64,
        params: ConstantTraceParams,
    ) -> Result<Self, EstimatorError> {
        check("c1", params.c1, params.c1 > 0.0, "must be positive")?;
        check(
            "c2",
            params.c2,
            params.c2 >= 0.0,
            "must be zero or positive",
        )?;
        check(
            "a_bar",
            params.a_bar,
            params.a_bar > 0.0 && params.a_bar <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "delta",
            params.delta,
            params.delta >= 0.0,
            "must be zero or positive",
        )?;
        check(
            "c_bar",
            params.c_bar,
            params.c_bar >= 0.0,
            "must be zero or positive",
        )?;
        check("p0", p0, p0 > 0.0, "must be positive")?;
        let n = theta0.len();
        Ok(ConstantTraceDeadZone {
            params,
            s: RecursiveState::new(theta0.clone(), p0),
            robust: Robustness::default(),
            theta0,
            info: InformationMatrix::new(n, 1),
        })
    }

    /// Takes the robustness options; θ(0) is the leakage's target.
    pub(super) fn set_robustness(&mut self, robust: Robustness, theta0: &DVector<f64>) {
        self.robust = robust;
        self.theta0 = theta0.clone();
    }

    /// The dead zone's half-width δ_eff = max(δ, k·σ_y) [mm]; the zone is |e| ≤ 2δ_eff.
    pub fn delta_eff_mm(&self) -> f64 {
        self.params.delta.max(self.robust.delta_floor_mm)
    }

    /// The parameters.
    pub fn params(&self) -> ConstantTraceParams {
        self.params
    }
}

impl Estimator for ConstantTraceDeadZone {
    fn update(&mut self, psi: &DVector<f64>, y: f64) -> EstimatorDiagnostics {
        let ConstantTraceParams {
            c1,
            c2,
            a_bar,
            delta,
            c_bar,
        } = self.params;
        let delta = delta.max(self.robust.delta_floor_mm);
        let (gated, min_eig) = match self.robust.excitation {
            Some(g) if psi.len() == self.info.dim() => {
                self.info.set_window_ticks(g.window_ticks);
                self.info.push(psi);
                let lmin = self.info.min_eigenvalue();
                // A NaN eigenvalue (non-finite Ψ) gates too.
                (
                    lmin.is_nan() || lmin < g.lambda_min,
                    if lmin.is_finite() { lmin } else { 0.0 },
                )
            }
            _ => (false, 0.0),
        };
        let st = &mut self.s;
        // nalgebra's arithmetic on the storage (crate::blas): the same bits, fewer
        // instructions. Ψ has θ's length (the regressor's layout).
        let psi = psi.as_slice();
        let e = y - blas::dot(st.theta.as_slice(), psi);
        let frozen = e.abs() <= 2.0 * delta;
        let a = if frozen || gated { 0.0 } else { a_bar };
        blas::gemv(st.p.as_slice(), psi, st.ppsi.as_mut_slice());
        let ppsi = st.ppsi.as_slice();
        let denom = 1.0 + blas::dot(psi, ppsi) + c_bar * blas::dot(psi, psi);
        // The candidate θ(k), P(k) in the scratch, so that the update allocates nothing.
        let (new_theta, new_p) = (st.theta_new.as_mut_slice(), st.p_new.as_mut_slice());
        new_theta.copy_from_slice(st.theta.as_slice());
        new_p.copy_from_slice(st.p.as_slice());
        if a > 0.0 {
            blas::axpy(a * e / denom, ppsi, new_theta);
            blas::ger(-a / denom, ppsi, ppsi, new_p);
        }
        let sigma = self.robust.leakage;
        if sigma > 0.0 {
            // θ(k) −= σ (θ(k−1) − θ(0))
            blas::axpy(-sigma, st.theta.as_slice(), new_theta);
            blas::axpy(sigma, self.theta0.as_slice(), new_theta);
        }
        let mut projected = false;
        if let Some((lo, hi)) = &self.robust.bounds {
            for ((t, l), h) in new_theta.iter_mut().zip(lo.iter()).zip(hi.iter()) {
                if *t < *l {
                    *t = *l;
                    projected = true;
                } else if *t > *h {
                    *t = *h;
                    projected = true;
                }
            }
        }
        let n = new_theta.len();
        let tr = blas::trace(new_p, n);
        let ok = e.is_finite()
            && denom.is_finite()
            && tr.is_finite()
            && tr > 0.0
            && new_theta.iter().all(|v| v.is_finite());
        if ok {
            let scale = c1 / tr;
            for v in new_p.iter_mut() {
                *v *= scale;
            }
            for i in 0..n {
                new_p[i * n + i] += c2;
            }
        }
        st.commit(ok, e, frozen);
        st.diag.excitation_gated = gated;
        st.diag.information_min_eig = min_eig;
        st.diag.projected = projected && ok;
        st.diag
    }
    recursive_accessors!();
    fn retune(&mut self, cfg: &EstimatorConfig) -> Result<bool, EstimatorError> {
        match *cfg {
            EstimatorConfig::ConstantTraceDeadZone {
                c1,
                c2,
                a_bar,
                delta,
                c_bar,
                p0,
                ..
            } => {
                // The robustness options are not retuned in place (the box depends on θ(0)):
                // a change of them rebuilds the estimator.
                if cfg.robustness(None, &self.theta0)?.without_bounds()
                    != self.robust.without_bounds()
                {
                    return Ok(false);
                }
                let params = ConstantTraceParams {
                    c1,
                    c2,
                    a_bar,
                    delta,
                    c_bar,
                };
                // Validates every parameter.
                ConstantTraceDeadZone::new(DVector::zeros(1), p0, params)?;
                self.params = params;
                Ok(true)
            }
            EstimatorConfig::RlsForgetting { .. } => Ok(false),
        }
    }
}
