//! Residual analysis of an identified model, MATLAB's `resid`: the one-step-ahead prediction
//! errors ε_i(k) = y_i(k) − θ_iᵀΨ(k), their normalised auto-correlation and their
//! cross-correlation with each input, against the 99 % band of a white residual independent of
//! the inputs.
//!
//! ```text
//! r_εε(τ)  = Σ_k ε(k) ε(k−τ) / Σ_k ε(k)²                         τ = 1 … 25
//! r_εu(τ)  = Σ_k ε(k) u(k−τ) / √(Σ_k ε(k)² · Σ_k u(k)²)          τ = −25 … 25
//! band     = ±2.576 / √N                                          (N residuals; 99 %, two-sided)
//! ```
//!
//! u(k) is the input in ARX terms: the voltage applied over [k, k+1], the trace's
//! `u_applied_v` of row k + 1. Means are removed first; sums skip pairs that span a gap in the
//! rig's tick sequence. For a white ε independent of u, each r is N(0, 1/N) whatever the colour
//! of u, so one band serves both.
//!
//! **The rule** (per output): the auto-correlation passes when at most ⌈1 % · 25⌉ = 1 of its 25
//! lags lies outside the band (the 1 % a 99 % band lets through, rounded up); the
//! cross-correlation passes when, for each input, at most 1 of the 26 lags τ = 0 … 25 does. The
//! output passes when both do. The negative lags (the residual now against *future* inputs) are
//! not a test of the model: they are the feedback test ([`ResidualTest::feedback_outside`]),
//! significant on closed-loop data, where the input answers the output's noise.

use super::rows::Rows;
use controller::arx::ArxModel;
use controller::io::AXES;
use serde::Serialize;

/// Lags of the correlations: 1 … `MAX_LAG` (auto), −`MAX_LAG` … `MAX_LAG` (cross).
pub const MAX_LAG: usize = 25;

/// The two-sided 99 % point of the standard normal distribution.
pub const Z99: f64 = 2.576;

/// The one-step-ahead residuals of a model on rows, per row (NaN where the row has no complete
/// gap-free history), and the inputs in ARX terms (u(k) = `u_applied_v` of row k + 1, NaN where
/// that row is not the next tick) [mm, V].
#[derive(Clone, Debug)]
pub struct Residuals {
    /// ε_i(k) [model unit, mm], indexed by row − `from`.
    pub eps: [Vec<f64>; AXES],
    /// ŷ_i(k) = θ_iᵀΨ(k) [mm], NaN with ε.
    pub y_hat: [Vec<f64>; AXES],
    /// u_j(k) [V].
    pub u: [Vec<f64>; AXES],
}

/// The one-step-ahead residuals of `model` on `rows` (outputs in mm: the model's unit must be mm).
pub fn residuals(model: &ArxModel, rows: &Rows) -> Residuals {
    let (na, nb) = (model.na(), model.nb());
    let h = na.max(nb) as isize;
    let theta = model.theta();
    let per_m = model.output_unit().per_metre();
    let len = rows.len();
    let mut eps = [vec![f64::NAN; len], vec![f64::NAN; len]];
    let mut y_hat = [vec![f64::NAN; len], vec![f64::NAN; len]];
    let mut u = [vec![f64::NAN; len], vec![f64::NAN; len]];
    let mut psi = vec![0.0; AXES * (na + nb)];
    for k in rows.from..rows.to {
        let r = k - rows.from;
        if rows.window(k, 0, 1) {
            for j in 0..AXES {
                u[j][r] = rows.u_applied_v[j][k + 1];
            }
        }
        if !rows.window(k, -h, 0) {
            continue;
        }
        for j in 0..AXES {
            for l in 1..=na {
                psi[j * na + l - 1] = -rows.y_m[j][k - l] * per_m;
            }
            for l in 1..=nb {
                psi[AXES * na + j * nb + l - 1] = rows.u_applied_v[j][k + 1 - l];
            }
        }
        for i in 0..AXES {
            let p: f64 = (0..psi.len()).map(|c| theta[(i, c)] * psi[c]).sum();
            y_hat[i][r] = p;
            eps[i][r] = rows.y_m[i][k] * per_m - p;
        }
    }
    Residuals { eps, y_hat, u }
}

/// The residual test of one model on one data set.
#[derive(Clone, Debug, Serialize)]
pub struct ResidualTest {
    /// Residuals per output (the smaller count of the two outputs) [-].
    pub samples: usize,
    /// The 99 % band, 2.576/√N.
    pub band: f64,
    /// r_εε(τ) of each output, τ = 1 … 25 (index τ − 1).
    pub auto: [Vec<f64>; AXES],
    /// r_{ε_i u_j}(τ) as `cross[i][j][τ + 25]`, τ = −25 … 25.
    pub cross: [[Vec<f64>; AXES]; AXES],
    /// Auto-correlation lags outside the band, per output.
    pub auto_outside: [usize; AXES],
    /// Cross-correlation lags τ = 0 … 25 outside the band, per output and input.
    pub cross_outside: [[usize; AXES]; AXES],
    /// Cross-correlation lags τ = −25 … −1 outside the band (feedback), per output and input.
    pub feedback_outside: [[usize; AXES]; AXES],
}

/// Lags outside the band allowed for `lags` tested lags: the 1 % a 99 % band lets through,
/// rounded up.
pub fn allowed_outside(lags: usize) -> usize {
    lags.div_ceil(100)
}

impl ResidualTest {
    /// The whiteness test of output i passes.
    pub fn auto_passes(&self, i: usize) -> bool {
        self.auto_outside[i] <= allowed_outside(MAX_LAG)
    }

    /// The independence test of output i from every input (τ = 0 … 25) passes.
    pub fn cross_passes(&self, i: usize) -> bool {
        self.cross_outside[i]
            .iter()
            .all(|&c| c <= allowed_outside(MAX_LAG + 1))
    }

    /// Output i passes both tests.
    pub fn passes(&self, i: usize) -> bool {
        self.auto_passes(i) && self.cross_passes(i)
    }

    /// Feedback is seen: for some output and input, more negative lags than the 1 % lie outside
    /// the band.
    pub fn feedback_seen(&self) -> bool {
        self.feedback_outside
            .iter()
            .flatten()
            .any(|&c| c > allowed_outside(MAX_LAG))
    }

    /// The largest |r_εu(τ)| over the negative lags: (output, input, τ, r).
    pub fn strongest_feedback(&self) -> (usize, usize, isize, f64) {
        let mut best = (0, 0, -1, 0.0);
        for i in 0..AXES {
            for j in 0..AXES {
                for t in 0..MAX_LAG {
                    let r = self.cross[i][j][t];
                    if r.abs() > f64::abs(best.3) {
                        best = (i, j, t as isize - MAX_LAG as isize, r);
                    }
                }
            }
        }
        best
    }

    /// One line per output: `y1: pass (whiteness 0/25 outside ±0.0288, input 0, 1 of 26)`.
    pub fn summary(&self, i: usize) -> String {
        format!(
            "y{}: {} (auto-correlation {} of {} lags outside ±{:.4}: {}; cross-correlation with \
             u1, u2 at τ = 0…{}: {}, {} outside: {})",
            i + 1,
            if self.passes(i) { "pass" } else { "FAIL" },
            self.auto_outside[i],
            MAX_LAG,
            self.band,
            if self.auto_passes(i) {
                "white"
            } else {
                "not white"
            },
            MAX_LAG,
            self.cross_outside[i][0],
            self.cross_outside[i][1],
            if self.cross_passes(i) {
                "independent"
            } else {
                "correlated"
            }
        )
    }
}

/// The values with their (finite-value) mean removed; NaN stays NaN.
fn centred(x: &[f64]) -> Vec<f64> {
    let (s, c) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, c), v| (s + v, c + 1));
    let mean = if c > 0 { s / c as f64 } else { 0.0 };
    x.iter().map(|v| v - mean).collect()
}

/// Σ_k x(k) y(k−τ) / √(Σ x² Σ y²) over the pairs that are both finite and in one gap-free run.
fn correlation(rows: &Rows, x: &[f64], y: &[f64], tau: isize) -> f64 {
    let sx: f64 = x.iter().filter(|v| v.is_finite()).map(|v| v * v).sum();
    let sy: f64 = y.iter().filter(|v| v.is_finite()).map(|v| v * v).sum();
    let mut s = 0.0;
    for (a, xa) in x.iter().enumerate() {
        let Some(b) = a.checked_add_signed(-tau).filter(|b| *b < y.len()) else {
            continue;
        };
        let yb = y[b];
        if xa.is_finite() && yb.is_finite() && rows.same_run(rows.from + a, rows.from + b) {
            s += xa * yb;
        }
    }
    let d = (sx * sy).sqrt();
    if d > 0.0 { s / d } else { 0.0 }
}

/// The residual test of `res` (from [`residuals`] on the same `rows`).
pub fn residual_test(rows: &Rows, res: &Residuals) -> ResidualTest {
    let samples = res
        .eps
        .iter()
        .map(|e| e.iter().filter(|v| v.is_finite()).count())
        .min()
        .unwrap_or(0);
    let band = Z99 / (samples.max(1) as f64).sqrt();
    let eps: Vec<Vec<f64>> = res.eps.iter().map(|e| centred(e)).collect();
    let u: Vec<Vec<f64>> = res.u.iter().map(|e| centred(e)).collect();
    let outside = |v: &[f64]| v.iter().filter(|r| r.abs() > band).count();
    let mut auto = [Vec::new(), Vec::new()];
    let mut cross = [[Vec::new(), Vec::new()], [Vec::new(), Vec::new()]];
    let mut auto_outside = [0; AXES];
    let mut cross_outside = [[0; AXES]; AXES];
    let mut feedback_outside = [[0; AXES]; AXES];
    for i in 0..AXES {
        auto[i] = (1..=MAX_LAG as isize)
            .map(|t| correlation(rows, &eps[i], &eps[i], t))
            .collect();
        auto_outside[i] = outside(&auto[i]);
        for j in 0..AXES {
            let m = MAX_LAG as isize;
            cross[i][j] = (-m..=m)
                .map(|t| correlation(rows, &eps[i], &u[j], t))
                .collect();
            feedback_outside[i][j] = outside(&cross[i][j][..MAX_LAG]);
            cross_outside[i][j] = outside(&cross[i][j][MAX_LAG..]);
        }
    }
    ResidualTest {
        samples,
        band,
        auto,
        cross,
        auto_outside,
        cross_outside,
        feedback_outside,
    }
}
