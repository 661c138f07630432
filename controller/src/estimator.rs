//! Parameter estimators for the ARX rows θᵢ, one estimator per output as in the paper.
//!
//! * [`RlsForgetting`]: recursive least squares with a forgetting factor λ (the paper's λ = 0.995
//!   baseline, Figs. 5–6).
//! * [`ConstantTraceDeadZone`]: the paper's modified least squares, eqs. (5)–(10).
//! * [`BatchLeastSquares`]: offline least squares on recorded data, for θ(0).
//!
//! Units: ψ and y are in the model's units (millimetres and volts for this project), so the
//! prediction error and the dead-zone threshold δ are in millimetres.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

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

fn check(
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

/// The state both recursive estimators carry: θ, P, a scratch vector P·Ψ and the last report.
#[derive(Clone, Debug)]
struct RecursiveState {
    theta: DVector<f64>,
    p: DMatrix<f64>,
    ppsi: DVector<f64>,
    diag: EstimatorDiagnostics,
}

impl RecursiveState {
    /// θ(0) and P(0) = p0·I.
    fn new(theta0: DVector<f64>, p0: f64) -> Self {
        let n = theta0.len();
        RecursiveState {
            p: DMatrix::identity(n, n) * p0,
            ppsi: DVector::zeros(n),
            diag: EstimatorDiagnostics {
                trace_p: p0 * n as f64,
                ..Default::default()
            },
            theta: theta0,
        }
    }

    fn set_theta(&mut self, theta: &DVector<f64>) {
        if theta.len() == self.theta.len() && theta.iter().all(|v| v.is_finite()) {
            self.theta.copy_from(theta);
        }
    }

    /// Ends an update with prediction error `e`: takes the new θ and P when the update is
    /// finite (`Some`), else keeps them and flags the update as guarded; returns the report.
    fn commit(
        &mut self,
        update: Option<(DVector<f64>, DMatrix<f64>)>,
        e: f64,
        dead_zone_active: bool,
    ) -> EstimatorDiagnostics {
        let guarded = update.is_none();
        if let Some((theta, p)) = update {
            self.theta = theta;
            self.p = p;
        }
        self.diag = EstimatorDiagnostics {
            trace_p: self.p.trace(),
            prediction_error: if e.is_finite() { e } else { 0.0 },
            dead_zone_active,
            guarded,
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
            self.s = RecursiveState::new(theta0.clone(), p0);
        }
        fn set_theta(&mut self, theta: &DVector<f64>) {
            self.s.set_theta(theta);
        }
        fn diagnostics(&self) -> EstimatorDiagnostics {
            self.s.diag
        }
    };
}

/// Serializable choice of estimator and its parameters (scenario files, the viewer).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EstimatorConfig {
    /// Least squares with forgetting factor λ.
    RlsForgetting {
        /// Forgetting factor λ, 0 < λ ≤ 1. The paper's baseline uses 0.995.
        lambda: f64,
        /// P(0) = p0·I. Default 0.1 as in the paper.
        #[serde(default = "default_p0")]
        p0: f64,
    },
    /// The paper's modified least squares, eqs. (5)–(10).
    ConstantTraceDeadZone {
        /// C1 > 0: the constant trace of P̄'s normalised part. Paper: 0.001.
        c1: f64,
        /// C2 ≥ 0: the floor added to P's diagonal. Paper: 0.
        #[serde(default)]
        c2: f64,
        /// ā in (0, 1]: the gain when outside the dead zone. Paper: 1.
        #[serde(default = "one")]
        a_bar: f64,
        /// δ ≥ 0 in the model's output unit (mm): the dead zone is |e| ≤ 2δ. Paper: 0.0001.
        delta: f64,
        /// c̄ ≥ 0 in eq. (7)–(8). The paper does not give its value; default 0.
        #[serde(default)]
        c_bar: f64,
        /// P(0) = p0·I. Paper: 0.1.
        #[serde(default = "default_p0")]
        p0: f64,
        /// Our option: a dead zone sized from the sensor, δ_eff = max(δ, k·√(q²/12 + σ²)).
        /// Absent (the paper): δ alone.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        dead_zone: Option<SensorDeadZone>,
        /// Our option: projection of θ onto a box after every update. Absent (the paper): none.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        projection: Option<Projection>,
        /// Our option: freeze θ and P while the windowed information is low. Absent: no gate.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        excitation: Option<ExcitationGate>,
        /// Our option: leakage (σ-modification) toward θ(0), σ per tick, 0 ≤ σ < 1. Paper: 0.
        #[serde(default, skip_serializing_if = "is_zero")]
        leakage: f64,
    },
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// A dead zone sized from the sensor (our option; Ioannou & Sun, *Robust Adaptive Control*, §8.5.4
/// "dead zone": the zone must exceed the bound on the equation error that is not explained by
/// θ, here the measurement's quantisation and noise).
///
/// ```text
/// σ_y   = √(q²/12 + σ_n²)           the output's measurement error [mm] (uniform quantisation
///                                    of step q plus Gaussian noise σ_n, independent)
/// δ_eff = max(δ, k·σ_y)              the dead zone is |e| ≤ 2·δ_eff (eq. 10 with δ_eff)
/// ```
///
/// The prediction error e = y − θᵀΨ carries the noise of y(k) and, through a₁ ≈ −2, a₂ ≈ 1, of
/// y(k−1), y(k−2): its standard deviation is about √(1 + a₁² + a₂²)·σ_y ≈ 2.4 σ_y for this rig, so
/// 2δ_eff = 2k·σ_y passes noise-only updates on about P(|N(0,1)| > 0.83 k) of the ticks (k = 3:
/// 1.3 %; k = 4: 0.1 %).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorDeadZone {
    /// The output's quantisation step q [mm] (the encoder's count: 0.039 mm on this rig).
    pub quantisation_mm: f64,
    /// The output's noise standard deviation σ_n [mm]. Default 0.
    #[serde(default)]
    pub noise_std_mm: f64,
    /// The multiple k of σ_y. Default 4.
    #[serde(default = "default_dead_zone_k")]
    pub k: f64,
}

fn default_dead_zone_k() -> f64 {
    4.0
}

impl SensorDeadZone {
    /// k·√(q²/12 + σ²) [mm].
    pub fn delta_mm(&self) -> f64 {
        self.k * (self.quantisation_mm.powi(2) / 12.0 + self.noise_std_mm.powi(2)).sqrt()
    }

    fn validate(&self) -> Result<(), EstimatorError> {
        let q = self.quantisation_mm;
        check(
            "dead_zone.quantisation_mm",
            q,
            q >= 0.0,
            "must be zero or positive",
        )?;
        let n = self.noise_std_mm;
        check(
            "dead_zone.noise_std_mm",
            n,
            n >= 0.0,
            "must be zero or positive",
        )?;
        check(
            "dead_zone.k",
            self.k,
            self.k >= 0.0,
            "must be zero or positive",
        )
    }
}

/// Projection of θ onto a box (our option; Ioannou & Sun §4.4 and §8.5.4 "projection", Goodwin &
/// Sin §3.6): after every update each parameter is clipped to its interval
///
/// ```text
/// a-parameters:          |θⱼ − θⱼ(0)| ≤ a_rel·|θⱼ(0)| + a_abs
/// b-parameters:          b_min ≤ θⱼ ≤ b_max                 [mm/V]
/// leading own-input b:   b(i,i)₁ ≥ own_b_min (a sign constraint)  [mm/V]
/// ```
///
/// Clipping is the Euclidean projection onto the box; it keeps θ in the set whatever the data
/// (the least-squares metric P⁻¹ would need a quadratic programme per tick). The defaults are the
/// ranges the paper reports for its runs: a's within about 30 % of θ(0), b's in −0.02 … 0.04.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Projection {
    /// The a-parameters' half-width relative to |θ(0)|. Default 0.3.
    #[serde(default = "default_a_rel")]
    pub a_rel: f64,
    /// An absolute addition to the a-parameters' half-width. Default 0.
    #[serde(default)]
    pub a_abs: f64,
    /// The lower bound of every b [mm/V]. Default −0.02.
    #[serde(default = "default_b_min")]
    pub b_min: f64,
    /// The upper bound of every b [mm/V]. Default 0.04.
    #[serde(default = "default_b_max")]
    pub b_max: f64,
    /// A lower bound on the leading b of an output's own input, b(i,i)₁ (the first Markov
    /// parameter: a push on Mi moves yi forward one tick later, so it is positive) [mm/V]. The
    /// later b(i,i)ⱼ may have either sign (Table 1: b(1,1)₂ = −0.0150). Absent: no constraint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub own_b_min: Option<f64>,
}

fn default_a_rel() -> f64 {
    0.3
}
fn default_b_min() -> f64 {
    -0.02
}
fn default_b_max() -> f64 {
    0.04
}

impl Default for Projection {
    fn default() -> Self {
        Projection {
            a_rel: default_a_rel(),
            a_abs: 0.0,
            b_min: default_b_min(),
            b_max: default_b_max(),
            own_b_min: None,
        }
    }
}

impl Projection {
    fn validate(&self) -> Result<(), EstimatorError> {
        check(
            "projection.a_rel",
            self.a_rel,
            self.a_rel >= 0.0,
            "must be zero or positive",
        )?;
        check(
            "projection.a_abs",
            self.a_abs,
            self.a_abs >= 0.0,
            "must be zero or positive",
        )?;
        check("projection.b_min", self.b_min, true, "must be finite")?;
        check(
            "projection.b_max",
            self.b_max,
            self.b_max >= self.b_min,
            "must be at least b_min",
        )?;
        if let Some(v) = self.own_b_min {
            check(
                "projection.own_b_min",
                v,
                v <= self.b_max,
                "must be at most b_max",
            )?;
        }
        Ok(())
    }

    /// The box [lo, hi] for row `layout.row` of a model whose θ(0) row is `theta0`.
    pub fn bounds(
        &self,
        theta0: &DVector<f64>,
        layout: RowLayout,
    ) -> Result<(DVector<f64>, DVector<f64>), EstimatorError> {
        let RowLayout {
            outputs: m,
            na,
            nb,
            row,
        } = layout;
        let n = m * (na + nb);
        if theta0.len() != n {
            return Err(EstimatorError::Length {
                got: theta0.len(),
                want: n,
            });
        }
        let mut lo = DVector::zeros(n);
        let mut hi = DVector::zeros(n);
        for j in 0..n {
            let t0 = theta0[j];
            if j < m * na {
                let w = self.a_rel * t0.abs() + self.a_abs;
                lo[j] = t0 - w;
                hi[j] = t0 + w;
            } else {
                lo[j] = self.b_min;
                hi[j] = self.b_max;
                let (input, lag) = ((j - m * na) / nb, (j - m * na) % nb);
                if let (Some(v), true) = (self.own_b_min, input == row && lag == 0) {
                    lo[j] = lo[j].max(v);
                }
            }
            if !(lo[j] <= t0 && t0 <= hi[j]) {
                return Err(EstimatorError::Parameter {
                    name: "projection",
                    value: t0,
                    rule: "theta(0) must lie inside the projection box",
                });
            }
        }
        Ok((lo, hi))
    }
}

/// Adaptation gated by excitation (our option; Åström & Wittenmark, *Adaptive Control*, §11.3
/// "conditional updating"): θ and P̄ are frozen while the information in a sliding window is low.
///
/// ```text
/// F(k) = μ F(k−1) + Ψ(k)Ψ(k)ᵀ,  μ = 1 − 1/N      (exponential window of N ticks)
/// update only if λ_min(F(k)) ≥ λ_th
/// ```
///
/// F is in the regressor's units (mm for the y's, V for the u's); its smallest eigenvalue is the
/// energy along the least excited direction over about N ticks. At rest with encoder flicker it
/// is of order N·(q²/12)·(1 − a-correlation), far below what a reference or a PRBS gives.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExcitationGate {
    /// The window N [ticks], ≥ 1. Default 400 (1 s at 400 Hz).
    #[serde(default = "default_window")]
    pub window_ticks: u32,
    /// The threshold λ_th on λ_min(F) (model units squared). 0 monitors without gating.
    pub lambda_min: f64,
}

fn default_window() -> u32 {
    400
}

impl ExcitationGate {
    fn validate(&self) -> Result<(), EstimatorError> {
        let w = f64::from(self.window_ticks);
        check(
            "excitation.window_ticks",
            w,
            self.window_ticks >= 1,
            "must be at least 1",
        )?;
        check(
            "excitation.lambda_min",
            self.lambda_min,
            self.lambda_min >= 0.0,
            "must be zero or positive",
        )
    }
}

/// Where a row sits in the model: m outputs, ARX(na, nb), row i (for projection's a/b split).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RowLayout {
    /// Number of outputs m.
    pub outputs: usize,
    /// A's order.
    pub na: usize,
    /// B's order.
    pub nb: usize,
    /// The output this row predicts.
    pub row: usize,
}

fn default_p0() -> f64 {
    0.1
}
fn one() -> f64 {
    1.0
}

impl EstimatorConfig {
    /// The paper's λ = 0.995 baseline with P(0) = 0.1 I.
    pub fn paper_ls() -> Self {
        EstimatorConfig::RlsForgetting {
            lambda: 0.995,
            p0: 0.1,
        }
    }

    /// The paper's modified LS: C1 = 0.001, C2 = 0, ā = 1, δ = 0.0001 mm, P(0) = 0.1 I, c̄ = 0.
    pub fn paper_modified() -> Self {
        EstimatorConfig::ConstantTraceDeadZone {
            c1: 0.001,
            c2: 0.0,
            a_bar: 1.0,
            delta: 0.0001,
            c_bar: 0.0,
            p0: 0.1,
            dead_zone: None,
            projection: None,
            excitation: None,
            leakage: 0.0,
        }
    }

    /// P(0) scale.
    pub fn p0(&self) -> f64 {
        match self {
            EstimatorConfig::RlsForgetting { p0, .. }
            | EstimatorConfig::ConstantTraceDeadZone { p0, .. } => *p0,
        }
    }

    /// The same estimator with P(0) = `p0`·I.
    #[must_use]
    pub fn with_p0(mut self, p0_new: f64) -> Self {
        match &mut self {
            EstimatorConfig::RlsForgetting { p0, .. }
            | EstimatorConfig::ConstantTraceDeadZone { p0, .. } => *p0 = p0_new,
        }
        self
    }

    /// Checks every parameter against its rule, as [`EstimatorConfig::build`] does (except
    /// that θ(0) lies inside a projection box, which needs θ(0)).
    pub fn validate(&self) -> Result<(), EstimatorError> {
        match self {
            EstimatorConfig::RlsForgetting { .. } => self.build(&DVector::zeros(1)).map(|_| ()),
            EstimatorConfig::ConstantTraceDeadZone { p0, .. } => {
                ConstantTraceDeadZone::new(DVector::zeros(1), *p0, self.constant_trace_params())
                    .map(|_| ())?;
                self.robustness(None, &DVector::zeros(1)).map(|_| ())
            }
        }
    }

    /// The eqs. (5)–(10) parameters of a constant-trace configuration (zeros for the other kind).
    fn constant_trace_params(&self) -> ConstantTraceParams {
        match *self {
            EstimatorConfig::ConstantTraceDeadZone {
                c1,
                c2,
                a_bar,
                delta,
                c_bar,
                ..
            } => ConstantTraceParams {
                c1,
                c2,
                a_bar,
                delta,
                c_bar,
            },
            EstimatorConfig::RlsForgetting { .. } => ConstantTraceParams {
                c1: 0.0,
                c2: 0.0,
                a_bar: 0.0,
                delta: 0.0,
                c_bar: 0.0,
            },
        }
    }

    /// The robustness options (our additions) of a constant-trace configuration, checked; the
    /// projection box needs the row's layout and θ(0) (without a layout it is only validated).
    fn robustness(
        &self,
        layout: Option<RowLayout>,
        theta0: &DVector<f64>,
    ) -> Result<Robustness, EstimatorError> {
        let EstimatorConfig::ConstantTraceDeadZone {
            dead_zone,
            projection,
            excitation,
            leakage,
            ..
        } = *self
        else {
            return Ok(Robustness::default());
        };
        if let Some(d) = dead_zone {
            d.validate()?;
        }
        if let Some(g) = excitation {
            g.validate()?;
        }
        check(
            "leakage",
            leakage,
            (0.0..1.0).contains(&leakage),
            "must be in [0, 1) (per tick)",
        )?;
        let bounds = match (projection, layout) {
            (Some(p), Some(l)) => {
                p.validate()?;
                Some(p.bounds(theta0, l)?)
            }
            (Some(p), None) => {
                p.validate()?;
                None
            }
            (None, _) => None,
        };
        Ok(Robustness {
            delta_floor_mm: dead_zone.map_or(0.0, |d| d.delta_mm()),
            bounds,
            excitation,
            leakage,
            needs_layout: projection.is_some(),
        })
    }

    /// Builds the estimator for a row of `theta0`. A configuration with a projection box needs
    /// the row's place in the model: use [`EstimatorConfig::build_row`].
    pub fn build(&self, theta0: &DVector<f64>) -> Result<Box<dyn Estimator>, EstimatorError> {
        self.build_row(theta0, None)
    }

    /// Builds the estimator for row `layout.row` of a model with θ(0) row `theta0`.
    pub fn build_row(
        &self,
        theta0: &DVector<f64>,
        layout: Option<RowLayout>,
    ) -> Result<Box<dyn Estimator>, EstimatorError> {
        Ok(match *self {
            EstimatorConfig::RlsForgetting { lambda, p0 } => {
                Box::new(RlsForgetting::new(theta0.clone(), p0, lambda)?)
            }
            EstimatorConfig::ConstantTraceDeadZone { p0, .. } => {
                let robust = self.robustness(layout, theta0)?;
                if robust.needs_layout && robust.bounds.is_none() {
                    return Err(EstimatorError::Parameter {
                        name: "projection",
                        value: theta0.len() as f64,
                        rule: "needs the model's layout (outputs, na, nb): build it per row",
                    });
                }
                let mut est =
                    ConstantTraceDeadZone::new(theta0.clone(), p0, self.constant_trace_params())?;
                est.set_robustness(robust, theta0);
                Box::new(est)
            }
        })
    }
}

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
        let e = y - st.theta.dot(psi);
        st.p.mul_to(psi, &mut st.ppsi);
        let denom = self.lambda + psi.dot(&st.ppsi);
        let new_theta = &st.theta + &st.ppsi * (e / denom);
        let mut new_p = st.p.clone();
        new_p.ger(-1.0 / denom, &st.ppsi, &st.ppsi, 1.0);
        new_p /= self.lambda;
        let ok = e.is_finite()
            && denom.is_finite()
            && new_theta.iter().all(|v| v.is_finite())
            && new_p.iter().all(|v| v.is_finite());
        st.commit(ok.then_some((new_theta, new_p)), e, false)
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
    info: DMatrix<f64>,
}

/// The checked robustness options of one row.
#[derive(Clone, Debug, Default, PartialEq)]
struct Robustness {
    /// k·σ_y [mm], 0 without a sensor dead zone.
    delta_floor_mm: f64,
    /// The projection box [lo, hi].
    bounds: Option<(DVector<f64>, DVector<f64>)>,
    excitation: Option<ExcitationGate>,
    leakage: f64,
    needs_layout: bool,
}

impl Robustness {
    /// The options without the box (which needs θ(0) and the layout), for comparisons.
    fn without_bounds(&self) -> Robustness {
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
            info: DMatrix::zeros(n, n),
        })
    }

    /// Takes the robustness options; θ(0) is the leakage's target.
    fn set_robustness(&mut self, robust: Robustness, theta0: &DVector<f64>) {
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
            Some(g) if psi.len() == self.info.nrows() => {
                let mu = 1.0 - 1.0 / f64::from(g.window_ticks);
                self.info.ger(1.0, psi, psi, mu);
                let lmin = self
                    .info
                    .clone()
                    .symmetric_eigenvalues()
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                // A NaN eigenvalue (non-finite Ψ) gates too.
                (
                    lmin.is_nan() || lmin < g.lambda_min,
                    if lmin.is_finite() { lmin } else { 0.0 },
                )
            }
            _ => (false, 0.0),
        };
        let st = &mut self.s;
        let e = y - st.theta.dot(psi);
        let frozen = e.abs() <= 2.0 * delta;
        let a = if frozen || gated { 0.0 } else { a_bar };
        st.p.mul_to(psi, &mut st.ppsi);
        let denom = 1.0 + psi.dot(&st.ppsi) + c_bar * psi.dot(psi);
        let mut new_theta = st.theta.clone();
        let mut new_p = st.p.clone();
        if a > 0.0 {
            new_theta.axpy(a * e / denom, &st.ppsi, 1.0);
            new_p.ger(-a / denom, &st.ppsi, &st.ppsi, 1.0);
        }
        let sigma = self.robust.leakage;
        if sigma > 0.0 {
            // θ(k) −= σ (θ(k−1) − θ(0))
            new_theta.axpy(-sigma, &st.theta, 1.0);
            new_theta.axpy(sigma, &self.theta0, 1.0);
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
        let tr = new_p.trace();
        let ok = e.is_finite()
            && denom.is_finite()
            && tr.is_finite()
            && tr > 0.0
            && new_theta.iter().all(|v| v.is_finite());
        if ok {
            new_p *= c1 / tr;
            for i in 0..new_p.nrows() {
                new_p[(i, i)] += c2;
            }
        }
        st.commit(ok.then_some((new_theta, new_p)), e, frozen);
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

/// Offline least squares on recorded data: θᵢ = argmin Σₖ (yᵢ(k) − θᵢᵀΨ(k))², one output row at
/// a time, solved by SVD on the stacked regressors (not the normal equations, so it keeps its
/// accuracy on poorly excited data).
///
/// This gives θ(0) for the self-tuning law, as the paper's offline identification did. Feed it
/// every sample with [`BatchLeastSquares::push`] and call [`BatchLeastSquares::solve`].
#[derive(Clone, Debug, Default)]
pub struct BatchLeastSquares {
    rows: Vec<f64>,
    ys: Vec<f64>,
    n: usize,
    theta: DVector<f64>,
    p: DMatrix<f64>,
}

impl BatchLeastSquares {
    /// An empty problem for regressors of length n.
    pub fn new(n: usize) -> Self {
        BatchLeastSquares {
            rows: Vec::new(),
            ys: Vec::new(),
            n,
            theta: DVector::zeros(n),
            p: DMatrix::zeros(n, n),
        }
    }

    /// Number of rows pushed.
    pub fn len(&self) -> usize {
        self.ys.len()
    }

    /// True when no row has been pushed.
    pub fn is_empty(&self) -> bool {
        self.ys.is_empty()
    }

    /// Adds one equation θᵀΨ = y.
    pub fn push(&mut self, psi: &DVector<f64>, y: f64) {
        self.rows.extend(psi.iter());
        self.ys.push(y);
    }

    /// Solves for θ. P is set to (ΨᵀΨ)⁻¹, the unscaled parameter covariance.
    pub fn solve(&mut self) -> Result<&DVector<f64>, EstimatorError> {
        let rows = self.ys.len();
        if rows < self.n {
            return Err(EstimatorError::Batch(format!(
                "{rows} samples cannot determine {} parameters",
                self.n
            )));
        }
        let phi = DMatrix::from_row_slice(rows, self.n, &self.rows);
        let y = DVector::from_column_slice(&self.ys);
        let svd = phi.clone().svd(true, true);
        let smax = svd.singular_values.max();
        let smin = svd.singular_values.min();
        if smin.is_nan() || smin <= 1e-10 * smax {
            return Err(EstimatorError::Batch(format!(
                "the data do not excite every parameter (singular values {smin:.3e} .. {smax:.3e})"
            )));
        }
        let theta = svd
            .solve(&y, 1e-12 * smax)
            .map_err(|e| EstimatorError::Batch(e.to_string()))?;
        let info = phi.transpose() * &phi;
        self.p = info
            .try_inverse()
            .unwrap_or_else(|| DMatrix::zeros(self.n, self.n));
        self.theta = theta;
        Ok(&self.theta)
    }

    /// The last solution (zeros before [`BatchLeastSquares::solve`]).
    pub fn theta(&self) -> &DVector<f64> {
        &self.theta
    }
}

impl Estimator for BatchLeastSquares {
    /// Adds the row; θ changes only on [`BatchLeastSquares::solve`]. The diagnostics report the
    /// prediction error against the last solution.
    fn update(&mut self, psi: &DVector<f64>, y: f64) -> EstimatorDiagnostics {
        let e = y - self.theta.dot(psi);
        self.push(psi, y);
        EstimatorDiagnostics {
            trace_p: self.p.trace(),
            prediction_error: e,
            ..Default::default()
        }
    }
    fn theta(&self) -> &DVector<f64> {
        &self.theta
    }
    fn p(&self) -> &DMatrix<f64> {
        &self.p
    }
    fn reset(&mut self, theta0: &DVector<f64>, _p0: f64) {
        let n = theta0.len();
        *self = BatchLeastSquares::new(n);
        self.theta = theta0.clone();
    }
    fn set_theta(&mut self, theta: &DVector<f64>) {
        if theta.len() == self.theta.len() && theta.iter().all(|v| v.is_finite()) {
            self.theta.copy_from(theta);
        }
    }
    fn diagnostics(&self) -> EstimatorDiagnostics {
        EstimatorDiagnostics {
            trace_p: self.p.trace(),
            ..Default::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arx::{ArxModel, Regressor};
    use crate::signal::Prbs;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    const TABLE1: &str = include_str!("../../assets/models/table1.toml");

    /// PRBS-excited data from Table 1 with optional white output noise [mm].
    type Data = Vec<(DVector<f64>, [f64; 2])>;

    fn arx_data(noise_mm: f64, n: usize, seed: u64) -> (ArxModel, Data) {
        let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let mut p1 = Prbs::new(5.0, 3, 1);
        let mut p2 = Prbs::new(5.0, 3, 2);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut reg = Regressor::new(2, 2, 2);
        let mut data = Vec::new();
        let mut u = [0.0, 0.0];
        for _ in 0..n {
            reg.push_u(&u);
            let y = model.predict(reg.psi());
            let ym = [
                y[0] + noise_mm * normal.sample(&mut rng),
                y[1] + noise_mm * normal.sample(&mut rng),
            ];
            data.push((reg.psi().clone(), ym));
            // Equation-error noise: the regressor holds the noisy output too.
            reg.push_y(&ym);
            u = [p1.next_value(), p2.next_value()];
        }
        (model, data)
    }

    fn max_err(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
        (a - b).amax()
    }

    #[test]
    fn rls_converges_to_known_theta() {
        let (model, data) = arx_data(1e-4, 8000, 7);
        for i in 0..2 {
            let mut est = RlsForgetting::new(DVector::zeros(8), 100.0, 0.9995).unwrap();
            for (psi, y) in &data {
                est.update(psi, y[i]);
            }
            let err = max_err(est.theta(), &model.theta_row(i));
            assert!(err < 2e-3, "row {i}: max error {err}");
        }
    }

    #[test]
    fn constant_trace_converges_to_known_theta() {
        let (model, data) = arx_data(1e-4, 20000, 11);
        for i in 0..2 {
            let params = ConstantTraceParams {
                c1: 0.1,
                c2: 0.0,
                a_bar: 1.0,
                delta: 0.0,
                c_bar: 0.0,
            };
            // Start 30 % off, as the paper says its a's drift.
            let theta0 = model.theta_row(i) * 0.7;
            let mut est = ConstantTraceDeadZone::new(theta0, 0.1, params).unwrap();
            for (psi, y) in &data {
                est.update(psi, y[i]);
            }
            let err = max_err(est.theta(), &model.theta_row(i));
            assert!(err < 5e-3, "row {i}: max error {err}");
        }
    }

    #[test]
    fn constant_trace_holds_its_trace_every_step() {
        let (_model, data) = arx_data(1e-3, 2000, 3);
        let params = ConstantTraceParams {
            c1: 0.001,
            c2: 0.0005,
            a_bar: 1.0,
            delta: 0.0001,
            c_bar: 0.01,
        };
        let mut est = ConstantTraceDeadZone::new(DVector::zeros(8), 0.1, params).unwrap();
        let want = 0.001 + 8.0 * 0.0005;
        for (psi, y) in &data {
            let d = est.update(psi, y[0]);
            assert!((d.trace_p - want).abs() < 1e-15, "{}", d.trace_p);
            assert!((est.p().trace() - want).abs() < 1e-15);
        }
    }

    #[test]
    fn dead_zone_freezes_theta() {
        let params = ConstantTraceParams {
            c1: 0.001,
            c2: 0.0,
            a_bar: 1.0,
            delta: 0.01,
            c_bar: 0.0,
        };
        let theta0 = DVector::from_vec(vec![1.0, 2.0]);
        let mut est = ConstantTraceDeadZone::new(theta0.clone(), 0.1, params).unwrap();
        let psi = DVector::from_vec(vec![0.5, 0.25]);
        let yhat = theta0.dot(&psi);
        // |e| = 0.019 <= 2δ = 0.02: frozen.
        let d = est.update(&psi, yhat + 0.019);
        assert!(d.dead_zone_active);
        assert_eq!(est.theta(), &theta0);
        // |e| = 0.021 > 2δ: it moves.
        let d = est.update(&psi, yhat - 0.021);
        assert!(!d.dead_zone_active);
        assert!(max_err(est.theta(), &theta0) > 1e-6);
        assert!((d.prediction_error + 0.021).abs() < 1e-12);
    }

    #[test]
    fn without_excitation_forgetting_winds_up_and_constant_trace_does_not() {
        // The paper's point (Section 2): regulation gives no new information; λ < 1 lets P grow.
        let psi = DVector::zeros(8);
        let mut rls = RlsForgetting::new(DVector::zeros(8), 0.1, 0.995).unwrap();
        let mut ct = EstimatorConfig::paper_modified()
            .build(&DVector::zeros(8))
            .unwrap();
        let mut last = rls.p().trace();
        for k in 0..4000 {
            let d = rls.update(&psi, 0.0);
            assert!(d.trace_p > last, "tr P must grow at step {k}");
            last = d.trace_p;
            let c = ct.update(&psi, 0.0);
            assert!(c.trace_p <= 0.001 + 1e-15);
        }
        // 4000 ticks (10 s at 400 Hz): tr P = 0.8 · 0.995⁻⁴⁰⁰⁰ ≈ 0.8 · 5.2e8.
        let expect = 0.8 * 0.995f64.powi(-4000);
        assert!((last / expect - 1.0).abs() < 1e-9, "{last} vs {expect}");
        assert!(last > 1e8);
    }

    #[test]
    fn forgetting_never_goes_non_finite() {
        let psi = DVector::zeros(8);
        let mut rls = RlsForgetting::new(DVector::zeros(8), 0.1, 0.5).unwrap();
        let mut guarded = false;
        for _ in 0..2000 {
            let d = rls.update(&psi, 0.0);
            guarded |= d.guarded;
            assert!(rls.p().iter().all(|v| v.is_finite()));
        }
        assert!(guarded, "0.5^-2000 overflows; the guard must have kept P");
    }

    #[test]
    fn batch_recovers_theta_exactly_from_noise_free_data() {
        let (model, data) = arx_data(0.0, 600, 1);
        for i in 0..2 {
            let mut b = BatchLeastSquares::new(8);
            for (psi, y) in &data {
                b.push(psi, y[i]);
            }
            let theta = b.solve().unwrap().clone();
            let err = max_err(&theta, &model.theta_row(i));
            assert!(err < 1e-10, "row {i}: {err}");
        }
    }

    #[test]
    fn batch_reports_missing_excitation() {
        let mut b = BatchLeastSquares::new(3);
        for _ in 0..10 {
            b.push(&DVector::from_vec(vec![1.0, 1.0, 0.0]), 2.0);
        }
        let e = b.solve().unwrap_err().to_string();
        assert!(e.contains("excite"), "{e}");
        assert!(BatchLeastSquares::new(8).solve().is_err());
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = RlsForgetting::new(DVector::zeros(2), 0.1, 1.5)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lambda") && e.contains("(0, 1]"), "{e}");
        let e = EstimatorConfig::ConstantTraceDeadZone {
            c1: -1.0,
            c2: 0.0,
            a_bar: 1.0,
            delta: 0.0,
            c_bar: 0.0,
            p0: 0.1,
            dead_zone: None,
            projection: None,
            excitation: None,
            leakage: 0.0,
        }
        .build(&DVector::zeros(2))
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("c1"), "{e}");
    }

    /// The paper's modified LS with our options set through the configuration.
    fn robust_cfg(
        dead_zone: Option<SensorDeadZone>,
        projection: Option<Projection>,
        excitation: Option<ExcitationGate>,
        leakage: f64,
    ) -> EstimatorConfig {
        EstimatorConfig::ConstantTraceDeadZone {
            c1: 0.001,
            c2: 0.0,
            a_bar: 1.0,
            delta: 0.0001,
            c_bar: 0.0,
            p0: 0.1,
            dead_zone,
            projection,
            excitation,
            leakage,
        }
    }

    #[test]
    fn sensor_dead_zone_is_k_times_the_measurement_sigma() {
        // q = 0.039 mm, σ = 0.02 mm, k = 3: σ_y = √(0.039²/12 + 0.02²) = 0.022951 mm.
        let dz = SensorDeadZone {
            quantisation_mm: 0.039,
            noise_std_mm: 0.02,
            k: 3.0,
        };
        let want = 3.0 * (0.039f64 * 0.039 / 12.0 + 0.0004).sqrt();
        assert!((dz.delta_mm() - want).abs() < 1e-15);
        assert!((want - 0.068853).abs() < 1e-6, "{want}");
        let theta0 = DVector::from_vec(vec![1.0, 2.0]);
        let cfg = robust_cfg(Some(dz), None, None, 0.0);
        let mut est = cfg.build(&theta0).unwrap();
        let psi = DVector::from_vec(vec![0.5, 0.25]);
        let yhat = theta0.dot(&psi);
        // |e| just below 2δ_eff: frozen, although far beyond the paper's 2δ = 0.0002 mm.
        let d = est.update(&psi, yhat + 2.0 * want * 0.999);
        assert!(d.dead_zone_active);
        assert_eq!(est.theta(), &theta0);
        // Just above: it moves.
        let d = est.update(&psi, yhat - 2.0 * want * 1.001);
        assert!(!d.dead_zone_active);
        assert!(max_err(est.theta(), &theta0) > 1e-9);
        // A δ larger than k·σ_y wins.
        let big = EstimatorConfig::ConstantTraceDeadZone {
            c1: 0.001,
            c2: 0.0,
            a_bar: 1.0,
            delta: 1.0,
            c_bar: 0.0,
            p0: 0.1,
            dead_zone: Some(dz),
            projection: None,
            excitation: None,
            leakage: 0.0,
        };
        let mut est = big.build(&theta0).unwrap();
        assert!(est.update(&psi, yhat + 1.9).dead_zone_active);
    }

    #[test]
    fn projection_keeps_theta_in_its_box_whatever_the_data() {
        let model = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let proj = Projection {
            own_b_min: Some(0.0005),
            ..Projection::default()
        };
        let cfg = robust_cfg(None, Some(proj), None, 0.0).with_p0(100.0);
        // Data of a very different plant (θ × 3, b's negated) drive θ far outside the box.
        let (_, data) = arx_data(1e-3, 4000, 5);
        let mut other = model.theta().clone() * 3.0;
        for i in 0..2 {
            for j in 4..8 {
                other[(i, j)] = -other[(i, j)];
            }
        }
        for i in 0..2 {
            let layout = RowLayout {
                outputs: 2,
                na: 2,
                nb: 2,
                row: i,
            };
            let theta0 = model.theta_row(i);
            let mut est = cfg.build_row(&theta0, Some(layout)).unwrap();
            let (lo, hi) = proj.bounds(&theta0, layout).unwrap();
            let mut clipped = false;
            for (psi, _) in &data {
                let y = other.row(i).transpose().dot(psi);
                let d = est.update(psi, y);
                clipped |= d.projected;
                for j in 0..8 {
                    let t = est.theta()[j];
                    assert!(
                        lo[j] <= t && t <= hi[j],
                        "row {i} θ{j} = {t} outside [{}, {}]",
                        lo[j],
                        hi[j]
                    );
                }
            }
            assert!(clipped, "the data must have pushed θ onto the box");
            // The box by hand: a's within 30 % of θ(0); the own b's at least 0.0005 mm/V.
            assert!((hi[0] - theta0[0] - 0.3 * theta0[0].abs()).abs() < 1e-15);
            assert_eq!(lo[4 + 2 * i], 0.0005);
            assert_eq!(lo[5 + 2 * i], -0.02);
            assert_eq!(lo[4 + 2 * (1 - i)], -0.02);
            assert_eq!(hi[5], 0.04);
        }
        // Without a layout the box cannot be built.
        assert!(cfg.build(&model.theta_row(0)).is_err());
        // θ(0) outside its own box is refused.
        let tight = Projection {
            b_max: 0.0001,
            ..Projection::default()
        };
        let layout = RowLayout {
            outputs: 2,
            na: 2,
            nb: 2,
            row: 0,
        };
        let e = robust_cfg(None, Some(tight), None, 0.0)
            .build_row(&model.theta_row(0), Some(layout))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("inside the projection box"), "{e}");
    }

    #[test]
    fn leakage_returns_to_theta0_without_excitation() {
        // Ψ = 0, y = 0: e = 0 and the dead zone holds, so only leakage acts:
        // θ(k) − θ0 = (1 − σ)ᵏ (θ(0') − θ0).
        let theta0 = DVector::from_vec(vec![1.0, -2.0, 0.5]);
        let sigma = 1e-3;
        let mut est = robust_cfg(None, None, None, sigma).build(&theta0).unwrap();
        let start = DVector::from_vec(vec![3.0, 0.0, -1.0]);
        est.set_theta(&start);
        let psi = DVector::zeros(3);
        for _ in 0..2000 {
            est.update(&psi, 0.0);
        }
        let want = &theta0 + (&start - &theta0) * (1.0 - sigma).powi(2000);
        assert!(max_err(est.theta(), &want) < 1e-12);
        for _ in 0..40000 {
            est.update(&psi, 0.0);
        }
        assert!(max_err(est.theta(), &theta0) < 1e-12);
    }

    #[test]
    fn leakage_bias_matches_its_formula_on_a_scalar_model() {
        // One parameter, Ψ = 1, y = θ_true: the constant trace keeps P = C1, d = 1 + C1, so the
        // fixed point is θ* − θ_true = σ/(C1/d + σ) (θ0 − θ_true).
        let (c1, sigma) = (0.001, 1e-4);
        let theta0 = DVector::from_vec(vec![0.0]);
        let mut cfg = robust_cfg(None, None, None, sigma);
        if let EstimatorConfig::ConstantTraceDeadZone { c1: c, delta, .. } = &mut cfg {
            *c = c1;
            *delta = 0.0;
        }
        let mut est = cfg.build(&theta0).unwrap();
        let psi = DVector::from_vec(vec![1.0]);
        for _ in 0..200_000 {
            est.update(&psi, 1.0);
        }
        let g = c1 / (1.0 + c1);
        let want = 1.0 + sigma / (g + sigma) * (0.0 - 1.0);
        assert!(
            (est.theta()[0] - want).abs() < 1e-9,
            "{} vs {want}",
            est.theta()[0]
        );
    }

    #[test]
    fn excitation_gate_freezes_under_a_constant_regressor() {
        // A constant Ψ excites one direction only: F = Σ μʲ ΨΨᵀ has rank 1, λ_min = 0, and the
        // gate holds θ although every error is outside the dead zone.
        let theta0 = DVector::from_vec(vec![1.0, 2.0]);
        let gate = ExcitationGate {
            window_ticks: 100,
            lambda_min: 1e-3,
        };
        let mut est = robust_cfg(None, None, Some(gate), 0.0)
            .build(&theta0)
            .unwrap();
        let psi = DVector::from_vec(vec![0.5, 0.25]);
        for _ in 0..500 {
            let d = est.update(&psi, 10.0);
            assert!(d.excitation_gated && !d.dead_zone_active);
            assert!(d.information_min_eig.abs() < 1e-9);
        }
        assert_eq!(est.theta(), &theta0);
        // Two alternating independent regressors: F → N/2 (ψ₁ψ₁ᵀ + ψ₂ψ₂ᵀ) = 50 I, gate opens.
        let (e1, e2) = (
            DVector::from_vec(vec![1.0, 0.0]),
            DVector::from_vec(vec![0.0, 1.0]),
        );
        let mut last = EstimatorDiagnostics::default();
        for k in 0..2000 {
            last = est.update(if k % 2 == 0 { &e1 } else { &e2 }, 3.0);
        }
        assert!(!last.excitation_gated);
        // Window sums: λ_min(F) = Σ over one parity of μ^(2j) ≈ 1/(1 − μ²) = 50.25 for μ = 0.99.
        let mu: f64 = 0.99;
        let want = 1.0 / (1.0 - mu * mu);
        assert!(
            (last.information_min_eig - want).abs() / want < 0.02,
            "{}",
            last.information_min_eig
        );
        assert!(max_err(est.theta(), &theta0) > 0.1);
    }

    #[test]
    fn robust_options_parse_from_toml_and_default_to_the_paper() {
        let cfg: EstimatorConfig = toml::from_str(
            r#"kind = "constant_trace_dead_zone"
c1 = 0.001
delta = 0.0001
dead_zone = { quantisation_mm = 0.039, noise_std_mm = 0.02 }
projection = { own_b_min = 0.0 }
excitation = { lambda_min = 1e-4 }
leakage = 1e-5"#,
        )
        .unwrap();
        let EstimatorConfig::ConstantTraceDeadZone {
            dead_zone,
            projection,
            excitation,
            leakage,
            ..
        } = cfg
        else {
            panic!("kind");
        };
        assert_eq!(dead_zone.unwrap().k, 4.0);
        assert_eq!(projection.unwrap().a_rel, 0.3);
        assert_eq!(projection.unwrap().b_min, -0.02);
        assert_eq!(excitation.unwrap().window_ticks, 400);
        assert_eq!(leakage, 1e-5);
        let paper: EstimatorConfig =
            toml::from_str("kind = \"constant_trace_dead_zone\"\nc1 = 0.001\ndelta = 0.0001")
                .unwrap();
        assert_eq!(paper, EstimatorConfig::paper_modified());
        let e = robust_cfg(None, None, None, 1.5)
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.contains("leakage"), "{e}");
    }
}
