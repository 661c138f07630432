//! MIMO pole placement through the Diophantine equation (paper eqs. 11–27).
//!
//! Given the ARX model `A(q⁻¹) Y = B(q⁻¹) U` and the computation delay, find
//!
//! ```text
//! R(q⁻¹) = I + R₁ q⁻¹ + … + R_nr q⁻ⁿʳ,     nr = nb + d − 1     (monic, eq. 15)
//! S̃(q⁻¹) = S̃₀ + S̃₁ q⁻¹ + … + S̃_ns q⁻ⁿˢ,   ns = na − 1
//! A R + B_d S̃ = A_m                                              (eq. 25)
//! ```
//!
//! with `B_d = q^-(d−1) B` and `A_m = diag(1 + a_m1 q⁻¹ + a_m2 q⁻², …)` (eq. 12). The paper's d = 2
//! is the one sample of computation delay (a command computed from sample k is applied at tick
//! k + 1) on top of the ARX model's own delay (B₀ = 0); see `io` for the timing contract. The law is
//! then `U = S̃ R⁻¹ (Y_r − Y)` (eq. 27), and the closed loop's characteristic polynomial matrix is
//! `A R + B_d S̃ = A_m`: the desired poles plus poles at the origin.
//!
//! The equation is solved as one linear system: for each column of R and S̃ the matching of the
//! coefficients of q⁻¹ … q⁻ⁿᶜ (nc = na + nr) is linear in the unknown coefficients, with the same
//! block-Sylvester matrix for every column, so one LU factorisation solves all m columns.

use crate::arx::ArxModel;
use crate::poly::{Poly, PolyMatrix};
use nalgebra::{Complex, DMatrix};
use serde::{Deserialize, Serialize};

mod lu;
mod sylvester;

/// Default tick period [s]: the paper's rig's tick, [`crate::io::TICK_S`] (400 Hz).
pub const DEFAULT_DT_S: f64 = crate::io::TICK_S;

/// Default limit on the 1-norm condition number of the Diophantine system, above which a design
/// is refused as ill-conditioned (common factors in A and B_d).
pub const DEFAULT_CONDITION_LIMIT: f64 = 1e10;

/// The desired closed-loop dynamics of one axis: a continuous second-order pair mapped by z = e^{sT}.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisPoles {
    /// Damping ratio ζ > 0. Paper: 0.7 (ITAE).
    pub zeta: f64,
    /// Natural frequency ωn [rad/s] > 0. Paper: 200 rad/s.
    pub wn_rad_per_s: f64,
}

impl Default for AxisPoles {
    fn default() -> Self {
        AxisPoles {
            zeta: 0.7,
            wn_rad_per_s: 200.0,
        }
    }
}

impl AxisPoles {
    /// The z-plane polynomial `1 + a_m1 q⁻¹ + a_m2 q⁻²` whose roots are `e^{sT}` for
    /// `s² + 2ζωn s + ωn² = 0` (ζ < 1: a complex pair; ζ ≥ 1: two real poles).
    ///
    /// For ζ = 0.7, ωn = 200 rad/s, T = 2.5 ms this is `1 − 1.3205 q⁻¹ + 0.4966 q⁻²`.
    pub fn polynomial(&self, dt_s: f64) -> [f64; 3] {
        let (z, w, t) = (self.zeta, self.wn_rad_per_s, dt_s);
        if z < 1.0 {
            let r = (-z * w * t).exp();
            let wd = w * (1.0 - z * z).sqrt() * t;
            [1.0, -2.0 * r * wd.cos(), r * r]
        } else {
            let disc = w * (z * z - 1.0).sqrt();
            let z1 = ((-z * w + disc) * t).exp();
            let z2 = ((-z * w - disc) * t).exp();
            [1.0, -(z1 + z2), z1 * z2]
        }
    }

    /// The two desired z-plane poles.
    pub fn z_poles(&self, dt_s: f64) -> [Complex<f64>; 2] {
        let (z, w) = (self.zeta, self.wn_rad_per_s);
        let s1 = if z < 1.0 {
            Complex::new(-z * w, w * (1.0 - z * z).sqrt())
        } else {
            Complex::new(-z * w + w * (z * z - 1.0).sqrt(), 0.0)
        };
        let s2 = if z < 1.0 {
            s1.conj()
        } else {
            Complex::new(-z * w - w * (z * z - 1.0).sqrt(), 0.0)
        };
        [(s1 * dt_s).exp(), (s2 * dt_s).exp()]
    }
}

/// What the designer needs besides the model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignSpec {
    /// Desired poles per axis (one entry per output). One entry is used for every axis.
    pub poles: Vec<AxisPoles>,
    /// Total delay d ≥ 1 in samples from computed command to first effect on y, counting the ARX
    /// model's own sample (paper: 2).
    pub d: usize,
    /// Sample period [s] (paper: 0.0025, [`crate::io::TICK_S`]).
    pub dt_s: f64,
    /// Refuse designs whose Diophantine system has a 1-norm condition number above this.
    pub condition_limit: f64,
}

impl Default for DesignSpec {
    /// The paper's design: ζ = 0.7, ωn = 200 rad/s on both axes, d = 2, T = 2.5 ms.
    fn default() -> Self {
        DesignSpec {
            poles: vec![AxisPoles::default()],
            d: 2,
            dt_s: DEFAULT_DT_S,
            condition_limit: DEFAULT_CONDITION_LIMIT,
        }
    }
}

impl DesignSpec {
    /// The desired poles of axis i (the last entry repeats for axes beyond the list).
    pub fn axis(&self, i: usize) -> AxisPoles {
        self.poles
            .get(i)
            .or(self.poles.last())
            .copied()
            .unwrap_or_default()
    }

    /// Checks the rules: ζ > 0, ωn > 0, d ≥ 1, T > 0, condition limit > 1.
    pub fn validate(&self) -> Result<(), DesignError> {
        let bad = |name: &'static str, value: f64, rule: &'static str| {
            Err(DesignError::Parameter { name, value, rule })
        };
        if self.poles.is_empty() {
            return bad("poles", 0.0, "give at least one (zeta, wn) pair");
        }
        for p in &self.poles {
            if !(p.zeta > 0.0 && p.zeta.is_finite()) {
                return bad("zeta", p.zeta, "must be positive");
            }
            if !(p.wn_rad_per_s > 0.0 && p.wn_rad_per_s.is_finite()) {
                return bad("wn_rad_per_s", p.wn_rad_per_s, "must be positive");
            }
        }
        if self.d == 0 {
            return bad("d", 0.0, "must be at least 1 (the ARX model's own delay)");
        }
        if self.d > 16 {
            return bad("d", self.d as f64, "must be at most 16");
        }
        if !(self.dt_s > 0.0 && self.dt_s.is_finite()) {
            return bad("dt_s", self.dt_s, "must be positive");
        }
        if self.condition_limit.is_nan() || self.condition_limit <= 1.0 {
            return bad("condition_limit", self.condition_limit, "must exceed 1");
        }
        Ok(())
    }

    /// A_m(q⁻¹) for m outputs (eq. 12), degree 2.
    pub fn am(&self, m: usize) -> PolyMatrix {
        let mut am = PolyMatrix::zeros(m, m, 2);
        for i in 0..m {
            let p = self.axis(i).polynomial(self.dt_s);
            for (l, c) in p.iter().enumerate() {
                if let Some(coeff) = am.coeff_mut(l) {
                    coeff[(i, i)] = *c;
                }
            }
        }
        am
    }

    /// The desired poles of all m axes.
    pub fn desired_poles(&self, m: usize) -> Vec<Complex<f64>> {
        let mut v: Vec<Complex<f64>> = (0..m)
            .flat_map(|i| self.axis(i).z_poles(self.dt_s))
            .collect();
        crate::poly::sort_roots(&mut v);
        v
    }
}

/// Why a design failed. The self-tuning law keeps its last good controller on any of these.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum DesignError {
    /// A specification parameter breaks its rule.
    #[error("design parameter `{name}` = {value}: {rule}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
    /// The Diophantine system is singular: A and B_d have a common factor.
    #[error("the Diophantine system is singular: A and q^-(d-1)B share a factor")]
    Singular,
    /// The Diophantine system is too ill-conditioned to trust.
    #[error(
        "the Diophantine system is ill-conditioned: condition number {condition:.3e} exceeds {limit:.1e}"
    )]
    IllConditioned {
        /// Its 1-norm condition number.
        condition: f64,
        /// The limit.
        limit: f64,
    },
    /// The model does not fit the designer (outputs or orders differ).
    #[error("model shape: {0}")]
    Shape(String),
    /// The solution has non-finite values.
    #[error("the solution is not finite")]
    NonFinite,
}

/// The controller polynomials R and S̃ from one solve, with the solve's condition number.
#[derive(Clone, Debug, PartialEq)]
pub struct RstCoefficients {
    /// R₀ = I, R₁, …, R_nr (m×m each).
    pub r: Vec<DMatrix<f64>>,
    /// S̃₀, …, S̃_ns (m×m each).
    pub s: Vec<DMatrix<f64>>,
    /// 1-norm condition number of the Diophantine system.
    pub condition: f64,
}

impl RstCoefficients {
    /// R as a polynomial matrix.
    pub fn r_poly(&self) -> PolyMatrix {
        PolyMatrix::from_coeffs(self.r.clone()).unwrap_or_else(|_| PolyMatrix::identity(1))
    }
    /// S̃ as a polynomial matrix.
    pub fn s_poly(&self) -> PolyMatrix {
        PolyMatrix::from_coeffs(self.s.clone()).unwrap_or_else(|_| PolyMatrix::identity(1))
    }
}

/// A reusable Diophantine solver for models of one shape (m, na, nb) and one spec.
///
/// It keeps its matrices between solves, so the self-tuning law can redesign every tick.
#[derive(Clone, Debug)]
pub struct Designer {
    m: usize,
    na: usize,
    nb: usize,
    spec: DesignSpec,
    am: PolyMatrix,
    /// Where θ goes in the Diophantine system (built with the designer's shape, A_m and
    /// roll-off).
    layout: sylvester::SylvesterLayout,
    /// The system's matrix and right-hand side: the constant entries from the layout, θ's
    /// written by each solve.
    sylvester: DMatrix<f64>,
    rhs: DMatrix<f64>,
    roll_off: bool,
    /// The dense solve with its scratch, kept so that a redesign allocates nothing: the LU
    /// factors, the row swaps, the inverse and the solution.
    work: lu::DenseSolve,
}

impl Designer {
    /// A designer for m-output ARX(na, nb) models.
    pub fn new(m: usize, na: usize, nb: usize, spec: DesignSpec) -> Result<Self, DesignError> {
        spec.validate()?;
        if m == 0 || na == 0 || nb == 0 {
            return Err(DesignError::Shape(format!("m = {m}, na = {na}, nb = {nb}")));
        }
        let nr = nb + spec.d - 1;
        let nc = na + nr;
        let am = spec.am(m);
        let layout = sylvester::SylvesterLayout::new(m, na, nb, spec.d, false, &am);
        let mut designer = Designer {
            m,
            na,
            nb,
            am,
            spec,
            layout,
            sylvester: DMatrix::zeros(nc * m, nc * m),
            rhs: DMatrix::zeros(nc * m, m),
            roll_off: false,
            work: lu::DenseSolve::new(nc * m, m),
        };
        designer.relayout();
        Ok(designer)
    }

    /// Lays the Diophantine system out again for the current roll-off and A_m, and sizes the
    /// solve's scratch.
    fn relayout(&mut self) {
        let (m, n) = (self.m, (self.na + self.nr()) * self.m);
        self.layout = sylvester::SylvesterLayout::new(
            m,
            self.na,
            self.nb,
            self.spec.d,
            self.roll_off,
            &self.am,
        );
        self.sylvester = DMatrix::from_column_slice(n, n, &self.layout.mat0);
        self.rhs = DMatrix::from_column_slice(n, m, &self.layout.rhs0);
        self.work = lu::DenseSolve::new(n, m);
    }

    /// With `on`, the controller's numerator gets the fixed factor F = (1 + q⁻¹)·I (our option,
    /// off in the paper): S̃ = F S̃′, a controller zero at the Nyquist frequency, so encoder
    /// flicker (a ±1-count toggle is a Nyquist-rate signal) does not reach the output. The
    /// Diophantine equation becomes
    ///
    /// ```text
    /// A R + B_d F S̃′ = A_m,   deg R = nb + d,  deg S̃′ = na − 1,  deg S̃ = na
    /// ```
    ///
    /// (F is scalar, so it commutes with B_d: it is a design for B′ = B_d F.) R has one more
    /// coefficient; the closed loop's characteristic polynomial is still A_m, so the desired poles
    /// are kept and the extra pole is at the origin. This is the fixed part H_R = 1 + q⁻¹ of
    /// Landau & Zito, *Digital Control Systems* (2006), §3.6 ("opening the loop" at 0.5 f_s),
    /// whose R is our S̃ (Landau writes S u = −R y).
    #[must_use]
    pub fn with_roll_off(mut self, on: bool) -> Self {
        self.roll_off = on;
        self.relayout();
        self
    }

    /// True when the controller's numerator carries the fixed factor (1 + q⁻¹).
    pub fn roll_off(&self) -> bool {
        self.roll_off
    }

    /// Auxiliary poles (our option; Landau & Zito §3.3 "auxiliary poles" P_F): the desired
    /// characteristic polynomial becomes A_m(q⁻¹)·(1 − p q⁻¹)² per axis, two poles at z = p in
    /// place of two at the origin, which lowers the controller's high-frequency gain (0 ≤ p < 1;
    /// p = 0 is the paper's A_m). Needs deg A_m + 2 ≤ na + nr (true for ARX(2,2), d ≥ 1).
    #[must_use]
    pub fn with_aux_pole(mut self, p: f64) -> Self {
        if p.is_finite() && p > 0.0 && p < 1.0 {
            let m = self.m;
            let f = [1.0, -2.0 * p, p * p];
            let old = self.am.clone();
            let mut am = PolyMatrix::zeros(m, m, 4);
            for k in 0..=4 {
                if let Some(c) = am.coeff_mut(k) {
                    for (l, fl) in f.iter().enumerate() {
                        if k >= l
                            && let Some(o) = old.coeff(k - l)
                        {
                            *c += o * *fl;
                        }
                    }
                }
            }
            self.am = am;
            self.relayout();
        }
        self
    }

    /// A designer shaped for `model`.
    pub fn for_model(model: &ArxModel, spec: DesignSpec) -> Result<Self, DesignError> {
        Self::new(model.outputs(), model.na(), model.nb(), spec)
    }

    /// The spec.
    pub fn spec(&self) -> &DesignSpec {
        &self.spec
    }

    /// Degree of R, nr = nb + d − 1 (nb + d with the roll-off factor).
    pub fn nr(&self) -> usize {
        self.nb + self.spec.d - 1 + usize::from(self.roll_off)
    }

    /// Degree of S̃, ns = na − 1.
    pub fn ns(&self) -> usize {
        self.na - 1
    }

    /// A_m.
    pub fn am(&self) -> &PolyMatrix {
        &self.am
    }

    /// Solves eq. (25) for the model θ (m × m(na+nb), paper layout).
    pub fn solve_theta(&mut self, theta: &DMatrix<f64>) -> Result<RstCoefficients, DesignError> {
        let mut out = RstCoefficients {
            r: Vec::new(),
            s: Vec::new(),
            condition: f64::NAN,
        };
        self.solve_theta_into(theta, &mut out)?;
        Ok(out)
    }

    /// [`Designer::solve_theta`] into `out`, the self-tuning law's hot path: when `out` already
    /// has this designer's shape (it had a solve's result before), nothing is allocated. On an
    /// error `out` is left as it was.
    ///
    /// The arithmetic is exactly [`nalgebra::LU`]'s (partial pivoting on the largest |a|, the
    /// inverse from the factors, X = A⁻¹·rhs), done in the designer's scratch: the same bits as
    /// `A.lu().try_inverse()`, without its allocations.
    pub fn solve_theta_into(
        &mut self,
        theta: &DMatrix<f64>,
        out: &mut RstCoefficients,
    ) -> Result<(), DesignError> {
        let (m, na, nb) = (self.m, self.na, self.nb);
        if theta.nrows() != m || theta.ncols() != m * (na + nb) {
            return Err(DesignError::Shape(format!(
                "theta is {}x{}, the designer expects {}x{}",
                theta.nrows(),
                theta.ncols(),
                m,
                m * (na + nb)
            )));
        }
        let nr = self.nr();
        let n = (na + nr) * m;
        let roll = self.roll_off;
        self.layout.fill(
            theta.as_slice(),
            self.sylvester.as_mut_slice(),
            self.rhs.as_mut_slice(),
        );
        let Some(condition) = self.work.factor(self.sylvester.as_slice()) else {
            return Err(DesignError::Singular);
        };
        if !condition.is_finite() {
            return Err(DesignError::Singular);
        }
        if condition > self.spec.condition_limit {
            return Err(DesignError::IllConditioned {
                condition,
                limit: self.spec.condition_limit,
            });
        }
        let x = self.work.solve(self.rhs.as_slice());
        if x.iter().any(|v| !v.is_finite()) {
            return Err(DesignError::NonFinite);
        }
        // X's block row j (rows j·m … j·m + m − 1) of column c: x[c·n + j·m + i].
        let xb = |j: usize, i: usize, c: usize| x[c * n + j * m + i];
        let ns_len = if roll { na + 1 } else { na };
        resize_coeffs(&mut out.r, nr + 1, m);
        resize_coeffs(&mut out.s, ns_len, m);
        out.r[0].fill_with_identity();
        // Column c of R_j is x[c·n + (j − 1)·m …][..m], of S̃′_j x[c·n + (nr + j)·m …][..m].
        for (j, r) in out.r.iter_mut().enumerate().skip(1) {
            for (c, col) in r.as_mut_slice().chunks_exact_mut(m).enumerate() {
                col.copy_from_slice(&x[c * n + (j - 1) * m..][..m]);
            }
        }
        if !roll {
            for (j, s) in out.s.iter_mut().enumerate() {
                for (c, col) in s.as_mut_slice().chunks_exact_mut(m).enumerate() {
                    col.copy_from_slice(&x[c * n + (nr + j) * m..][..m]);
                }
            }
        }
        for (j, s) in out.s.iter_mut().enumerate().filter(|_| roll) {
            for c in 0..m {
                for i in 0..m {
                    s[(i, c)] = {
                        // S̃ = (1 + q⁻¹) S̃′: S̃_j = 0 + S̃′_j + S̃′_{j−1}, in that order.
                        let mut v = 0.0;
                        if j < na {
                            v += xb(nr + j, i, c);
                        }
                        if j > 0 {
                            v += xb(nr + j - 1, i, c);
                        }
                        v
                    };
                }
            }
        }
        out.condition = condition;
        Ok(())
    }

    /// Solves eq. (25) for a model.
    pub fn solve(&mut self, model: &ArxModel) -> Result<RstCoefficients, DesignError> {
        self.solve_theta(model.theta())
    }
}

/// `v` holds `len` m×m matrices afterwards (allocating only when its shape changes).
fn resize_coeffs(v: &mut Vec<DMatrix<f64>>, len: usize, m: usize) {
    v.truncate(len);
    for c in v.iter_mut() {
        if c.shape() != (m, m) {
            *c = DMatrix::zeros(m, m);
        }
    }
    while v.len() < len {
        v.push(DMatrix::zeros(m, m));
    }
}

/// A full analysis of one design, for reports, the `rig design` command and the viewer.
#[derive(Clone, Debug)]
pub struct DesignReport {
    /// The controller.
    pub rst: RstCoefficients,
    /// A_m (desired characteristic polynomial matrix).
    pub am: PolyMatrix,
    /// The achieved A R + B_d S̃.
    pub achieved: PolyMatrix,
    /// The desired poles (2 per axis), z-plane.
    pub desired_poles: Vec<Complex<f64>>,
    /// The achieved closed-loop poles: eigenvalues of the block companion of A R + B_d S̃, with
    /// the exact origin poles of its zero trailing coefficients deflated.
    pub closed_loop_poles: Vec<Complex<f64>>,
    /// Roots of det R: the controller's own poles (R⁻¹ is unstable when any |z| > 1).
    pub controller_poles: Vec<Complex<f64>>,
    /// Open-loop poles of the model (roots of det A).
    pub model_poles: Vec<Complex<f64>>,
    /// Transmission zeros of the model (roots of det B, delay removed).
    pub model_zeros: Vec<Complex<f64>>,
}

impl DesignReport {
    /// The largest distance from a desired pole to its nearest achieved pole.
    pub fn pole_error(&self) -> f64 {
        self.desired_poles
            .iter()
            .map(|p| {
                self.closed_loop_poles
                    .iter()
                    .map(|q| (p - q).norm())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
    }
}

/// Designs for a model and analyses the result.
pub fn design(model: &ArxModel, spec: &DesignSpec) -> Result<DesignReport, DesignError> {
    let mut designer = Designer::for_model(model, spec.clone())?;
    let rst = designer.solve(model)?;
    Ok(analyse(model, spec, rst))
}

/// Analyses a given controller against a model.
pub fn analyse(model: &ArxModel, spec: &DesignSpec, rst: RstCoefficients) -> DesignReport {
    let m = model.outputs();
    let a = model.a_poly();
    let bd = model.b_poly().shifted(spec.d - 1);
    let r = rst.r_poly();
    let s = rst.s_poly();
    let achieved = match (a.mul(&r), bd.mul(&s)) {
        (Ok(ar), Ok(bs)) => ar.add(&bs).unwrap_or_else(|_| PolyMatrix::identity(m)),
        _ => PolyMatrix::identity(m),
    };
    let closed_loop_poles = achieved.roots().unwrap_or_default();
    let controller_poles = r.roots().unwrap_or_default();
    DesignReport {
        am: spec.am(m),
        desired_poles: spec.desired_poles(m),
        closed_loop_poles,
        controller_poles,
        model_poles: model.poles(),
        model_zeros: model.zeros(),
        achieved,
        rst,
    }
}

/// The scalar characteristic polynomial det(A R + B_d S̃), for checks against det A_m.
pub fn characteristic_polynomial(report: &DesignReport) -> Poly {
    report.achieved.det().unwrap_or_else(|_| Poly::zero())
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE1: &str = include_str!("../../assets/models/table1.toml");

    fn table1() -> ArxModel {
        ArxModel::from_toml_str(TABLE1, "table1").unwrap()
    }

    /// nalgebra's own LU (`A.lu().try_inverse()`, `A⁻¹ * B`) on the designer's last Sylvester
    /// system: (X, κ₁ = ‖A‖₁‖A⁻¹‖₁), the independent reference of the solve's arithmetic.
    fn nalgebra_solve(d: &Designer) -> Option<(DMatrix<f64>, f64)> {
        let norm = |m: &DMatrix<f64>| {
            m.column_iter()
                .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
                .fold(0.0, f64::max)
        };
        let inv = d.sylvester.clone().lu().try_inverse()?;
        Some((&inv * &d.rhs, norm(&d.sylvester) * norm(&inv)))
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn coeff_bits(c: &RstCoefficients) -> (Vec<Vec<u64>>, Vec<Vec<u64>>, u64) {
        let f = |v: &[DMatrix<f64>]| v.iter().map(|m| bits(m.as_slice())).collect();
        (f(&c.r), f(&c.s), c.condition.to_bits())
    }

    /// θ to test the solve on: Table 1, the paper rig's identified model, and 400 seeded random
    /// ones (Table 1 perturbed by 10⁻⁶ … 1 relative, and uniform in [−2, 2]).
    fn test_thetas() -> Vec<DMatrix<f64>> {
        use rand::{Rng, SeedableRng};
        let rig =
            ArxModel::from_toml_str(include_str!("../../assets/models/paper-rig.toml"), "rig")
                .unwrap();
        let t1 = table1().theta().clone();
        let mut out = vec![t1.clone(), rig.theta().clone()];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        for k in 0..400 {
            let scale = [1e-6, 1e-3, 0.1, 1.0][k % 4];
            let base = if k % 2 == 0 { &t1 } else { rig.theta() };
            let t = if k % 5 == 4 {
                DMatrix::from_fn(2, 8, |_, _| rng.random_range(-2.0..2.0))
            } else {
                base.map(|v| v * (1.0 + scale * rng.random_range(-1.0..1.0)))
            };
            out.push(t);
        }
        out
    }

    /// The Diophantine system assembled entry by entry, as the designer did before its
    /// layout (the reference the layout must reproduce bit for bit).
    fn assembled(d: &Designer, theta: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let (m, na, nb) = (d.m, d.na, d.nb);
        let mut sylvester = DMatrix::zeros(d.sylvester.nrows(), d.sylvester.ncols());
        let mut rhs = DMatrix::zeros(d.rhs.nrows(), d.rhs.ncols());
        let (d, roll, nr, am_poly) = (d.spec.d, d.roll_off, d.nr(), &d.am);
        let nc = na + nr;
        // A_l(i, j) = theta[(i, j*na + l - 1)] for l = 1..na; A_0 = I.
        let a = |l: usize, i: usize, j: usize| -> f64 {
            if l == 0 {
                if i == j { 1.0 } else { 0.0 }
            } else if l <= na {
                theta[(i, j * na + l - 1)]
            } else {
                0.0
            }
        };
        // B_d,l = B_{l-(d-1)}; B_l(i, j) = theta[(i, m*na + j*nb + l - 1)] for l = 1..nb.
        let bd0 = |l: usize, i: usize, j: usize| -> f64 {
            if l < d {
                0.0
            } else {
                let lb = l - (d - 1);
                if lb <= nb {
                    theta[(i, m * na + j * nb + lb - 1)]
                } else {
                    0.0
                }
            }
        };
        // With the roll-off, B′ = B_d (1 + q⁻¹): B′_l = B_d,l + B_d,l−1.
        let bd = |l: usize, i: usize, j: usize| -> f64 {
            if roll && l > 0 {
                bd0(l, i, j) + bd0(l - 1, i, j)
            } else {
                bd0(l, i, j)
            }
        };
        let mat = &mut sylvester;
        mat.fill(0.0);
        for k in 1..=nc {
            let row0 = (k - 1) * m;
            // Unknown R_j, j = 1..nr, multiplied by A_{k-j}.
            for j in 1..=nr.min(k) {
                let l = k - j;
                if l > na {
                    continue;
                }
                let col0 = (j - 1) * m;
                for i in 0..m {
                    for c in 0..m {
                        mat[(row0 + i, col0 + c)] = a(l, i, c);
                    }
                }
            }
            // Unknown S_j, j = 0..ns, multiplied by B_d,{k-j}.
            for j in 0..na {
                if j > k {
                    break;
                }
                let l = k - j;
                let col0 = (nr + j) * m;
                for i in 0..m {
                    for c in 0..m {
                        mat[(row0 + i, col0 + c)] = bd(l, i, c);
                    }
                }
            }
        }
        // Right-hand side: A_m,k − A_k R_0 with R_0 = I.
        let rhs_m = &mut rhs;
        for k in 1..=nc {
            for i in 0..m {
                for c in 0..m {
                    let am = am_poly.coeff(k).map_or(0.0, |x| x[(i, c)]);
                    rhs_m[((k - 1) * m + i, c)] = am - a(k, i, c);
                }
            }
        }
        (sylvester, rhs)
    }

    #[test]
    fn the_fixed_path_gives_the_general_paths_bits() {
        // Every shape with a fixed-size instantiation (n = 10: d = 2; n = 12: d = 3, or d = 2
        // with the roll-off), against the same solve with n a runtime value and against
        // nalgebra's LU: the same bits, or the same error.
        let mut compared = 0;
        for (d, roll) in [(2, false), (2, true), (3, false), (1, false)] {
            let spec = DesignSpec {
                d,
                ..DesignSpec::default()
            };
            let mut fixed = Designer::new(2, 2, 2, spec).unwrap().with_roll_off(roll);
            let mut general = fixed.clone();
            general.work = general.work.general();
            let n = fixed.sylvester.nrows();
            assert_eq!(
                fixed.work.path != lu::Path::General,
                n == 10 || n == 12,
                "n = {n}"
            );
            for theta in test_thetas() {
                let a = fixed.solve_theta(&theta);
                let b = general.solve_theta(&theta);
                let (mat, rhs) = assembled(&fixed, &theta);
                assert_eq!(bits(fixed.sylvester.as_slice()), bits(mat.as_slice()));
                assert_eq!(bits(fixed.rhs.as_slice()), bits(rhs.as_slice()));
                match (&a, &b) {
                    (Ok(a), Ok(b)) => {
                        assert_eq!(coeff_bits(a), coeff_bits(b), "d = {d}, roll {roll}");
                        let (x, cond) = nalgebra_solve(&fixed).expect("nalgebra inverts it");
                        assert_eq!(bits(fixed.work.x()), bits(x.as_slice()), "{theta}");
                        assert_eq!(a.condition.to_bits(), cond.to_bits());
                        compared += 1;
                    }
                    _ => assert_eq!(a, b, "d = {d}, roll {roll}: {theta}"),
                }
            }
        }
        assert!(compared > 1500, "only {compared} solves compared");
    }

    #[test]
    fn paper_desired_polynomial() {
        // docs/design.md §6: zeta 0.7, wn 200 rad/s, T 2.5 ms gives z^2 - 1.3205 z + 0.4966.
        let p = AxisPoles::default().polynomial(0.0025);
        assert!((p[1] + 1.3205).abs() < 5e-5, "{}", p[1]);
        assert!((p[2] - 0.4966).abs() < 5e-5, "{}", p[2]);
        // z_poles are the roots of that polynomial.
        for z in AxisPoles::default().z_poles(0.0025) {
            let v = z * z + z * p[1] + p[2];
            assert!(v.norm() < 1e-14);
        }
        let over = AxisPoles {
            zeta: 1.5,
            wn_rad_per_s: 100.0,
        };
        let q = over.polynomial(0.0025);
        for z in over.z_poles(0.0025) {
            assert!(z.im == 0.0);
            assert!((z * z + z * q[1] + q[2]).norm() < 1e-14);
        }
    }

    #[test]
    fn table1_achieves_desired_poles_for_d_1_2_3() {
        for d in 1..=3 {
            let spec = DesignSpec {
                d,
                ..DesignSpec::default()
            };
            let rep = design(&table1(), &spec).unwrap();
            // A R + B_d S̃ equals A_m coefficient by coefficient.
            let diff = rep
                .achieved
                .add(
                    &PolyMatrix::from_coeffs(rep.am.coeffs().iter().map(|c| -c).collect()).unwrap(),
                )
                .unwrap();
            assert!(
                diff.max_abs() < 1e-9,
                "d = {d}: residual {}",
                diff.max_abs()
            );
            // Degree nc = na + nb + d - 1 = 3 + d; poles: 4 desired + 2(nc - 2) at the origin.
            let nc = 3 + d;
            assert_eq!(rep.closed_loop_poles.len(), 2 * nc);
            assert!(
                rep.pole_error() < 1e-9,
                "d = {d}: pole error {}",
                rep.pole_error()
            );
            let origin = rep
                .closed_loop_poles
                .iter()
                .filter(|p| p.norm() < 1e-9)
                .count();
            assert_eq!(origin, 2 * nc - 4, "d = {d}");
            assert_eq!(rep.rst.r.len(), 2 + d);
            assert_eq!(rep.rst.s.len(), 2);
        }
    }

    #[test]
    fn determinant_of_closed_loop_is_det_am() {
        let rep = design(&table1(), &DesignSpec::default()).unwrap();
        let got = characteristic_polynomial(&rep);
        let want = rep.am.det().unwrap();
        for i in 0..got.0.len().max(want.0.len()) {
            assert!(
                (got.coeff(i) - want.coeff(i)).abs() < 1e-9,
                "coefficient {i}"
            );
        }
    }

    #[test]
    fn common_factor_is_refused() {
        // Scalar-like diagonal model with B containing A's factor: A = (1 - 0.5q^-1)^2,
        // B = q^-1 (1 - 0.5 q^-1) on both axes -> A and B share (1 - 0.5 q^-1).
        let theta = DMatrix::from_row_slice(
            2,
            8,
            &[
                -1.0, 0.25, 0.0, 0.0, 1.0, -0.5, 0.0, 0.0, //
                0.0, 0.0, -1.0, 0.25, 0.0, 0.0, 1.0, -0.5,
            ],
        );
        let model = ArxModel::new(2, 2, 2, theta, crate::arx::OutputUnit::Mm, 400.0).unwrap();
        let e = design(&model, &DesignSpec::default()).unwrap_err();
        assert!(
            matches!(
                e,
                DesignError::Singular | DesignError::IllConditioned { .. }
            ),
            "{e}"
        );
    }

    #[test]
    fn spec_errors_are_named() {
        let spec = DesignSpec {
            d: 0,
            ..DesignSpec::default()
        };
        let e = design(&table1(), &spec).unwrap_err().to_string();
        assert!(e.contains("`d`"), "{e}");
        let spec = DesignSpec {
            poles: vec![AxisPoles {
                zeta: -0.1,
                wn_rad_per_s: 200.0,
            }],
            ..DesignSpec::default()
        };
        assert!(
            design(&table1(), &spec)
                .unwrap_err()
                .to_string()
                .contains("zeta")
        );
    }

    #[test]
    fn roll_off_puts_a_controller_zero_at_nyquist_and_keeps_the_poles() {
        for model in [
            table1(),
            ArxModel::from_toml_str(include_str!("../../assets/models/paper-rig.toml"), "rig")
                .unwrap(),
        ] {
            let spec = DesignSpec::default();
            let mut designer = Designer::for_model(&model, spec.clone())
                .unwrap()
                .with_roll_off(true);
            let rst = designer.solve(&model).unwrap();
            // deg R = nb + d = 4, deg S̃ = na = 2.
            assert_eq!(rst.r.len(), 5);
            assert_eq!(rst.s.len(), 3);
            // S̃(z = −1) = Σ (−1)ʲ S̃ⱼ = 0: the controller's gain at Nyquist is zero.
            let mut at_nyquist = DMatrix::zeros(2, 2);
            for (j, c) in rst.s.iter().enumerate() {
                at_nyquist += c * if j % 2 == 0 { 1.0 } else { -1.0 };
            }
            let scale = rst.s.iter().map(|c| c.amax()).fold(0.0, f64::max);
            assert!(at_nyquist.amax() < 1e-12 * scale, "{at_nyquist}");
            // Without it S̃(−1) is not small: the paper's controller passes Nyquist.
            let plain = design(&model, &spec).unwrap().rst;
            let mut plain_ny = DMatrix::zeros(2, 2);
            for (j, c) in plain.s.iter().enumerate() {
                plain_ny += c * if j % 2 == 0 { 1.0 } else { -1.0 };
            }
            assert!(plain_ny.amax() > 0.1 * plain.s[0].amax());
            // A R + B_d S̃ = A_m: the desired poles, the rest at the origin.
            let rep = analyse(&model, &spec, rst);
            let diff = rep
                .achieved
                .add(
                    &PolyMatrix::from_coeffs(rep.am.coeffs().iter().map(|c| -c).collect()).unwrap(),
                )
                .unwrap();
            assert!(diff.max_abs() < 1e-9, "residual {}", diff.max_abs());
            assert!(rep.pole_error() < 1e-6, "pole error {}", rep.pole_error());
            let origin = rep
                .closed_loop_poles
                .iter()
                .filter(|p| p.norm() < 1e-3)
                .count();
            assert_eq!(origin + 4, rep.closed_loop_poles.len());
        }
    }

    #[test]
    fn aux_poles_are_placed_with_the_desired_ones() {
        let model = table1();
        let spec = DesignSpec::default();
        for roll in [false, true] {
            let mut designer = Designer::for_model(&model, spec.clone())
                .unwrap()
                .with_roll_off(roll)
                .with_aux_pole(0.6);
            let rst = designer.solve(&model).unwrap();
            let rep = analyse(&model, &spec, rst);
            assert!(rep.pole_error() < 1e-6, "pole error {}", rep.pole_error());
            // Four poles at z = 0.6 (two per axis), found as roots of A R + B_d S̃.
            let near = rep
                .closed_loop_poles
                .iter()
                .filter(|p| (**p - Complex::new(0.6, 0.0)).norm() < 1e-3)
                .count();
            assert_eq!(near, 4, "{:?}", rep.closed_loop_poles);
        }
    }
}
