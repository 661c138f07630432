//! The order and delay table: least squares for every ARX(na, nb) with delay d, na, nb ∈ 1…4,
//! d ∈ 1…3 (4·4·3 = 48 fits), on one common set of equations, with the loss, FPE and AIC.
//!
//! The delay d is the paper's (docs/design.md §3, §8): samples from the law's computed command
//! to its first effect on y, counting the model's own sample. In terms of the trace's applied
//! voltage u_a (row k: the voltage over [k−1, k]):
//!
//! ```text
//! y(k) = −Σ_{l=1..na} A_l y(k−l) + Σ_{l=0..nb−1} B_{l+1} u_a(k + 2 − d − l)
//! ```
//!
//! so d = 2 is the model file's ARX (B₀ = 0 on the applied voltage, what `rig identify` writes),
//! d = 3 one more sample of dead time, and d = 1 a first effect one sample sooner than physics
//! allows (a trace whose columns are shifted). Multivariable criteria (Ljung, *System
//! Identification*, §16.4), with ε(k) the m residuals at row k, N the common equations and p the
//! parameters of all m outputs, p = m·m·(na + nb):
//!
//! ```text
//! V   = det( (1/N) Σ_k ε(k) ε(k)ᵀ )            [mm^(2m)]
//! FPE = V (1 + p/N) / (1 − p/N)
//! AIC = N ln V + 2p
//! ```

use super::rows::Rows;
use controller::io::AXES;
use nalgebra::{DMatrix, Matrix2};
use serde::Serialize;

/// The orders and delays the table tries.
pub const NA_RANGE: std::ops::RangeInclusive<usize> = 1..=4;
/// The orders of B the table tries.
pub const NB_RANGE: std::ops::RangeInclusive<usize> = 1..=4;
/// The delays the table tries.
pub const D_RANGE: std::ops::RangeInclusive<usize> = 1..=3;

/// One row of the table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OrderRow {
    /// Order of A.
    pub na: usize,
    /// Order of B.
    pub nb: usize,
    /// Delay (paper's d).
    pub d: usize,
    /// Parameters of all outputs, m·m·(na + nb).
    pub params: usize,
    /// Mean squared residual per output [mm²].
    pub mse_mm2: [f64; AXES],
    /// det of the residual covariance [mm⁴].
    pub loss: f64,
    /// Akaike's final prediction error [mm⁴].
    pub fpe: f64,
    /// Akaike's information criterion.
    pub aic: f64,
}

/// The table.
#[derive(Clone, Debug, Serialize)]
pub struct OrderTable {
    /// The 48 rows, na slowest, then nb, then d.
    pub rows: Vec<OrderRow>,
    /// Equations every fit used.
    pub samples: usize,
    /// The index of the lowest AIC.
    pub best_aic: usize,
}

impl OrderTable {
    /// The row of (na, nb, d), if in the table.
    pub fn find(&self, na: usize, nb: usize, d: usize) -> Option<usize> {
        self.rows
            .iter()
            .position(|r| r.na == na && r.nb == nb && r.d == d)
    }
}

/// The regressor matrix Φ (one row per equation) of ARX(na, nb) with delay d on the equation rows
/// `eqs`, and the outputs Y (N × m) [mm, V].
pub fn regressors(
    rows: &Rows,
    eqs: &[usize],
    na: usize,
    nb: usize,
    d: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let p = AXES * (na + nb);
    let mut phi = DMatrix::zeros(eqs.len(), p);
    let mut y = DMatrix::zeros(eqs.len(), AXES);
    for (r, &k) in eqs.iter().enumerate() {
        for j in 0..AXES {
            for l in 1..=na {
                phi[(r, j * na + l - 1)] = -rows.y_mm(j, k - l);
            }
            for l in 0..nb {
                phi[(r, AXES * na + j * nb + l)] = rows.u_applied_v[j][k + 2 - d - l];
            }
            y[(r, j)] = rows.y_mm(j, k);
        }
    }
    (phi, y)
}

/// The rows usable as equations by every (na, nb, d) of the table: a gap-free window from
/// k − 4 (y(k−4), u_a(k−4)) to k + 1 (u_a(k+1) for d = 1).
pub fn common_equations(rows: &Rows) -> Vec<usize> {
    let lo = -((*NA_RANGE.end()).max(NB_RANGE.end() + D_RANGE.end() - 3) as isize);
    let hi = 2 - *D_RANGE.start() as isize;
    (rows.from..rows.to)
        .filter(|&k| rows.window(k, lo, hi))
        .collect()
}

/// Column-normalised Φ: each column divided by its norm (zero columns stay zero), and the norms.
fn normalised(phi: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let mut out = phi.clone();
    let mut norms = Vec::with_capacity(phi.ncols());
    for c in 0..phi.ncols() {
        let n = phi.column(c).norm();
        norms.push(n);
        if n > 0.0 {
            out.column_mut(c).scale_mut(1.0 / n);
        }
    }
    (out, norms)
}

/// The condition number σ_max/σ_min of the column-normalised Φ (∞ when singular or empty).
pub fn condition_number(phi: &DMatrix<f64>) -> f64 {
    if phi.nrows() < phi.ncols() || phi.ncols() == 0 {
        return f64::INFINITY;
    }
    let (n, _) = normalised(phi);
    let s = n.singular_values();
    let (lo, hi) = (s.min(), s.max());
    if lo > 0.0 { hi / lo } else { f64::INFINITY }
}

/// Least-squares residuals Y − Φθ̂ (SVD of the column-normalised Φ), or `None` when Φ is
/// rank-deficient.
pub fn ls_residuals(phi: &DMatrix<f64>, y: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if phi.nrows() <= phi.ncols() {
        return None;
    }
    let (n, _) = normalised(phi);
    let svd = n.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if smin.is_nan() || smin <= 1e-10 * smax {
        return None;
    }
    let theta = svd.solve(y, 1e-12 * smax).ok()?;
    Some(y - &n * theta)
}

/// The order and delay table on `rows`.
pub fn order_table(rows: &Rows) -> Option<OrderTable> {
    let eqs = common_equations(rows);
    let n = eqs.len();
    let mut out = Vec::new();
    for na in NA_RANGE {
        for nb in NB_RANGE {
            for d in D_RANGE {
                let (phi, y) = regressors(rows, &eqs, na, nb, d);
                let params = AXES * AXES * (na + nb);
                let (mse, loss) = match ls_residuals(&phi, &y) {
                    Some(e) => {
                        let cov = Matrix2::from_fn(|a, b| e.column(a).dot(&e.column(b)) / n as f64);
                        ([cov[(0, 0)], cov[(1, 1)]], cov.determinant())
                    }
                    None => ([f64::NAN; AXES], f64::NAN),
                };
                let ratio = params as f64 / n as f64;
                out.push(OrderRow {
                    na,
                    nb,
                    d,
                    params,
                    mse_mm2: mse,
                    loss,
                    fpe: loss * (1.0 + ratio) / (1.0 - ratio),
                    aic: n as f64 * loss.ln() + 2.0 * params as f64,
                });
            }
        }
    }
    let best_aic = out
        .iter()
        .enumerate()
        .filter(|(_, r)| r.aic.is_finite())
        .min_by(|a, b| a.1.aic.total_cmp(&b.1.aic))?
        .0;
    Some(OrderTable {
        rows: out,
        samples: n,
        best_aic,
    })
}
