//! Polynomials and polynomial matrices in the backward shift operator q⁻¹.
//!
//! A scalar [`Poly`] holds `p(q⁻¹) = p₀ + p₁ q⁻¹ + … + pₙ q⁻ⁿ` as `[p₀, p₁, …, pₙ]`.
//! A [`PolyMatrix`] holds `P(q⁻¹) = P₀ + P₁ q⁻¹ + … + Pₙ q⁻ⁿ` with r×c real coefficient matrices.
//!
//! Roots are reported in the z-plane: the roots of `zⁿ p(z⁻¹) = p₀ zⁿ + p₁ zⁿ⁻¹ + … + pₙ`, so a
//! stable discrete system has all its roots inside the unit circle.

use nalgebra::{Complex, DMatrix};
use std::fmt;

/// Relative size under which trailing coefficients count as exactly zero when roots are deflated
/// at the origin (see [`Poly::roots`] and [`PolyMatrix::roots`]).
pub const DEFLATION_TOLERANCE: f64 = 1e-12;

/// A scalar polynomial in q⁻¹, coefficients in ascending powers of q⁻¹.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Poly(pub Vec<f64>);

impl Poly {
    /// The zero polynomial (no coefficients).
    pub fn zero() -> Self {
        Poly(Vec::new())
    }

    /// The constant polynomial `c`.
    pub fn constant(c: f64) -> Self {
        Poly(vec![c])
    }

    /// Degree in q⁻¹ (the index of the last stored coefficient; 0 for a constant or empty poly).
    pub fn degree(&self) -> usize {
        self.0.len().saturating_sub(1)
    }

    /// Coefficient of q⁻ⁱ (0 beyond the stored degree).
    pub fn coeff(&self, i: usize) -> f64 {
        self.0.get(i).copied().unwrap_or(0.0)
    }

    /// Product of two polynomials (convolution of the coefficients).
    #[must_use]
    pub fn mul(&self, other: &Poly) -> Poly {
        if self.0.is_empty() || other.0.is_empty() {
            return Poly::zero();
        }
        let mut out = vec![0.0; self.0.len() + other.0.len() - 1];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in other.0.iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        Poly(out)
    }

    /// Sum of two polynomials.
    #[must_use]
    pub fn add(&self, other: &Poly) -> Poly {
        let n = self.0.len().max(other.0.len());
        Poly((0..n).map(|i| self.coeff(i) + other.coeff(i)).collect())
    }

    /// Difference `self − other`.
    #[must_use]
    pub fn sub(&self, other: &Poly) -> Poly {
        let n = self.0.len().max(other.0.len());
        Poly((0..n).map(|i| self.coeff(i) - other.coeff(i)).collect())
    }

    /// The polynomial scaled by `k`.
    #[must_use]
    pub fn scale(&self, k: f64) -> Poly {
        Poly(self.0.iter().map(|c| c * k).collect())
    }

    /// Largest absolute coefficient.
    pub fn max_abs(&self) -> f64 {
        self.0.iter().fold(0.0_f64, |m, c| m.max(c.abs()))
    }

    /// Drops trailing coefficients whose magnitude is at most `tol` times the largest one.
    #[must_use]
    pub fn trimmed(&self, tol: f64) -> Poly {
        let scale = self.max_abs();
        let mut v = self.0.clone();
        while v.last().is_some_and(|c| c.abs() <= tol * scale) {
            v.pop();
        }
        Poly(v)
    }

    /// Evaluates `p(q⁻¹)` at `q = z`, i.e. `Σ pᵢ z⁻ⁱ`.
    pub fn eval_z(&self, z: Complex<f64>) -> Complex<f64> {
        let zi = z.inv();
        // Horner in z⁻¹.
        self.0
            .iter()
            .rev()
            .fold(Complex::new(0.0, 0.0), |acc, c| acc * zi + *c)
    }

    /// Roots in the z-plane, of `p₀ zⁿ + … + pₙ`.
    ///
    /// Trailing coefficients below [`DEFLATION_TOLERANCE`] relative to the largest are exact roots
    /// at the origin and are returned as `0`; the rest are the eigenvalues of the companion matrix.
    /// Leading zero coefficients lower the degree. Sorted by [`sort_roots`].
    pub fn roots(&self) -> Vec<Complex<f64>> {
        let scale = self.max_abs();
        if scale == 0.0 {
            return Vec::new();
        }
        let c = &self.0;
        let first = c
            .iter()
            .position(|x| x.abs() > DEFLATION_TOLERANCE * scale)
            .unwrap_or(0);
        let mut last = c.len() - 1;
        let mut zeros = 0;
        while last > first && c[last].abs() <= DEFLATION_TOLERANCE * scale {
            last -= 1;
            zeros += 1;
        }
        let core = &c[first..=last];
        let n = core.len() - 1;
        let mut out = vec![Complex::new(0.0, 0.0); zeros];
        if n > 0 {
            let mut comp = DMatrix::<f64>::zeros(n, n);
            for j in 0..n {
                comp[(0, j)] = -core[j + 1] / core[0];
            }
            for i in 1..n {
                comp[(i, i - 1)] = 1.0;
            }
            out.extend(comp.complex_eigenvalues().iter().copied());
        }
        sort_roots(&mut out);
        out
    }
}

impl fmt::Display for Poly {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for (i, c) in self.0.iter().enumerate() {
            if *c == 0.0 && self.0.len() > 1 {
                continue;
            }
            if !first {
                write!(f, " {} ", if *c < 0.0 { '-' } else { '+' })?;
                write!(f, "{}", c.abs())?;
            } else {
                write!(f, "{c}")?;
            }
            if i > 0 {
                write!(f, " q^-{i}")?;
            }
            first = false;
        }
        if first {
            write!(f, "0")?;
        }
        Ok(())
    }
}

/// Sorts roots deterministically: by modulus descending, then by angle, so conjugate pairs sit
/// next to each other with the positive imaginary part first.
pub fn sort_roots(roots: &mut [Complex<f64>]) {
    roots.sort_by(|a, b| {
        b.norm()
            .total_cmp(&a.norm())
            .then(b.im.total_cmp(&a.im))
            .then(a.re.total_cmp(&b.re))
    });
}

/// A polynomial matrix in q⁻¹ with `rows × cols` real coefficient matrices.
#[derive(Clone, Debug, PartialEq)]
pub struct PolyMatrix {
    rows: usize,
    cols: usize,
    coeffs: Vec<DMatrix<f64>>,
}

/// Errors of polynomial-matrix operations.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PolyError {
    /// The operands' shapes do not fit the operation.
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// The leading coefficient P₀ is singular, so there is no block companion matrix.
    #[error("leading coefficient is singular")]
    SingularLeading,
}

impl PolyMatrix {
    /// A zero polynomial matrix of the given shape and degree.
    pub fn zeros(rows: usize, cols: usize, degree: usize) -> Self {
        PolyMatrix {
            rows,
            cols,
            coeffs: vec![DMatrix::zeros(rows, cols); degree + 1],
        }
    }

    /// The m×m identity (degree 0).
    pub fn identity(m: usize) -> Self {
        PolyMatrix {
            rows: m,
            cols: m,
            coeffs: vec![DMatrix::identity(m, m)],
        }
    }

    /// Builds from coefficient matrices `[P₀, P₁, …]`, which must share one shape and be non-empty.
    pub fn from_coeffs(coeffs: Vec<DMatrix<f64>>) -> Result<Self, PolyError> {
        let first = coeffs
            .first()
            .ok_or_else(|| PolyError::Shape("no coefficients".into()))?;
        let (rows, cols) = first.shape();
        if coeffs.iter().any(|c| c.shape() != (rows, cols)) {
            return Err(PolyError::Shape("coefficients differ in shape".into()));
        }
        Ok(PolyMatrix { rows, cols, coeffs })
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Degree in q⁻¹ (number of stored coefficients − 1).
    pub fn degree(&self) -> usize {
        self.coeffs.len() - 1
    }

    /// Coefficient matrix of q⁻ⁱ (`None` beyond the degree).
    pub fn coeff(&self, i: usize) -> Option<&DMatrix<f64>> {
        self.coeffs.get(i)
    }

    /// Mutable coefficient matrix of q⁻ⁱ (`None` beyond the degree).
    pub fn coeff_mut(&mut self, i: usize) -> Option<&mut DMatrix<f64>> {
        self.coeffs.get_mut(i)
    }

    /// All coefficient matrices, `[P₀, P₁, …]`.
    pub fn coeffs(&self) -> &[DMatrix<f64>] {
        &self.coeffs
    }

    /// The scalar polynomial in entry (i, j).
    pub fn entry(&self, i: usize, j: usize) -> Poly {
        Poly(self.coeffs.iter().map(|c| c[(i, j)]).collect())
    }

    /// Product `self · other`.
    pub fn mul(&self, other: &PolyMatrix) -> Result<PolyMatrix, PolyError> {
        if self.cols != other.rows {
            return Err(PolyError::Shape(format!(
                "{}x{} times {}x{}",
                self.rows, self.cols, other.rows, other.cols
            )));
        }
        let mut out = PolyMatrix::zeros(self.rows, other.cols, self.degree() + other.degree());
        for (i, a) in self.coeffs.iter().enumerate() {
            for (j, b) in other.coeffs.iter().enumerate() {
                out.coeffs[i + j].gemm(1.0, a, b, 1.0);
            }
        }
        Ok(out)
    }

    /// Sum `self + other`.
    pub fn add(&self, other: &PolyMatrix) -> Result<PolyMatrix, PolyError> {
        if self.rows != other.rows || self.cols != other.cols {
            return Err(PolyError::Shape(format!(
                "{}x{} plus {}x{}",
                self.rows, self.cols, other.rows, other.cols
            )));
        }
        let n = self.coeffs.len().max(other.coeffs.len());
        let zero = DMatrix::zeros(self.rows, self.cols);
        let coeffs = (0..n)
            .map(|i| self.coeffs.get(i).unwrap_or(&zero) + other.coeffs.get(i).unwrap_or(&zero))
            .collect();
        Ok(PolyMatrix {
            rows: self.rows,
            cols: self.cols,
            coeffs,
        })
    }

    /// Multiplies by q⁻ᵏ (prepends k zero coefficients).
    #[must_use]
    pub fn shifted(&self, k: usize) -> PolyMatrix {
        let mut coeffs = vec![DMatrix::zeros(self.rows, self.cols); k];
        coeffs.extend(self.coeffs.iter().cloned());
        PolyMatrix {
            rows: self.rows,
            cols: self.cols,
            coeffs,
        }
    }

    /// Largest absolute coefficient over all entries.
    pub fn max_abs(&self) -> f64 {
        self.coeffs.iter().fold(0.0_f64, |m, c| m.max(c.amax()))
    }

    /// Drops trailing coefficient matrices whose entries are all at most `tol` times the largest
    /// coefficient. Keeps at least P₀.
    #[must_use]
    pub fn trimmed(&self, tol: f64) -> PolyMatrix {
        let scale = self.max_abs();
        let mut coeffs = self.coeffs.clone();
        while coeffs.len() > 1 && coeffs.last().is_some_and(|c| c.amax() <= tol * scale) {
            coeffs.pop();
        }
        PolyMatrix {
            rows: self.rows,
            cols: self.cols,
            coeffs,
        }
    }

    /// Evaluates `P(q⁻¹)` at `q = z`: `Σ Pᵢ z⁻ⁱ` (complex matrix).
    pub fn eval_z(&self, z: Complex<f64>) -> DMatrix<Complex<f64>> {
        let zi = z.inv();
        let mut acc = DMatrix::<Complex<f64>>::zeros(self.rows, self.cols);
        for c in self.coeffs.iter().rev() {
            acc = acc * zi + c.map(|x| Complex::new(x, 0.0));
        }
        acc
    }

    /// The determinant polynomial `det P(q⁻¹)` of a square polynomial matrix, by cofactor
    /// expansion with exact polynomial arithmetic (fine for the small m of a rig: m!·m terms).
    pub fn det(&self) -> Result<Poly, PolyError> {
        if self.rows != self.cols {
            return Err(PolyError::Shape(format!(
                "determinant of a {}x{} matrix",
                self.rows, self.cols
            )));
        }
        let m = self.rows;
        let entries: Vec<Vec<Poly>> = (0..m)
            .map(|i| (0..m).map(|j| self.entry(i, j)).collect())
            .collect();
        let cols: Vec<usize> = (0..m).collect();
        Ok(det_rec(&entries, 0, &cols))
    }

    /// Block companion matrix of `P₀⁻¹ P(q⁻¹)`, of size (n·m)×(n·m) for degree n.
    ///
    /// Its eigenvalues are the roots of `det(zⁿ P₀ + zⁿ⁻¹ P₁ + … + Pₙ)`.
    pub fn block_companion(&self) -> Result<DMatrix<f64>, PolyError> {
        if self.rows != self.cols {
            return Err(PolyError::Shape(
                "block companion of a non-square matrix".into(),
            ));
        }
        let m = self.rows;
        let n = self.degree();
        let p0_inv = self.coeffs[0]
            .clone()
            .try_inverse()
            .ok_or(PolyError::SingularLeading)?;
        let mut c = DMatrix::<f64>::zeros(n * m, n * m);
        for j in 0..n {
            let blk = -(&p0_inv * &self.coeffs[j + 1]);
            c.view_mut((0, j * m), (m, m)).copy_from(&blk);
        }
        for i in 1..n {
            c.view_mut((i * m, (i - 1) * m), (m, m))
                .copy_from(&DMatrix::identity(m, m));
        }
        Ok(c)
    }

    /// Roots of `det P` in the z-plane: the eigenvalues of the block companion matrix.
    ///
    /// Trailing coefficient matrices below [`DEFLATION_TOLERANCE`] (relative) are exact roots at
    /// the origin, `m` per dropped degree, and are deflated before the eigenvalue solve: an
    /// eigenvalue solver would scatter a repeated root at the origin by about ε^(1/k).
    pub fn roots(&self) -> Result<Vec<Complex<f64>>, PolyError> {
        let trimmed = self.trimmed(DEFLATION_TOLERANCE);
        let origin = (self.degree() - trimmed.degree()) * self.rows;
        let mut out = vec![Complex::new(0.0, 0.0); origin];
        if trimmed.degree() > 0 {
            let c = trimmed.block_companion()?;
            out.extend(c.complex_eigenvalues().iter().copied());
        }
        sort_roots(&mut out);
        Ok(out)
    }
}

fn det_rec(e: &[Vec<Poly>], row: usize, cols: &[usize]) -> Poly {
    if cols.len() == 1 {
        return e[row][cols[0]].clone();
    }
    let mut acc = Poly::zero();
    for (k, &c) in cols.iter().enumerate() {
        let rest: Vec<usize> = cols.iter().copied().filter(|&x| x != c).collect();
        let minor = det_rec(e, row + 1, &rest);
        let term = e[row][c].mul(&minor);
        acc = if k % 2 == 0 {
            acc.add(&term)
        } else {
            acc.sub(&term)
        };
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn m2(a: f64, b: f64, c: f64, d: f64) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[a, b, c, d])
    }

    #[test]
    fn scalar_roots_of_known_quadratic() {
        // (1 - 0.5 q^-1)(1 + 0.25 q^-1) = 1 - 0.25 q^-1 - 0.125 q^-2: roots 0.5 and -0.25.
        let p = Poly(vec![1.0, -0.25, -0.125]);
        let r = p.roots();
        assert_eq!(r.len(), 2);
        assert_relative_eq!(r[0].re, 0.5, epsilon = 1e-14);
        assert_relative_eq!(r[1].re, -0.25, epsilon = 1e-14);
    }

    #[test]
    fn trailing_zeros_are_exact_origin_roots() {
        let p = Poly(vec![1.0, -0.5, 0.0, 0.0]);
        let r = p.roots();
        assert_eq!(r.len(), 3);
        assert_relative_eq!(r[0].re, 0.5, epsilon = 1e-15);
        assert_eq!(r[1], Complex::new(0.0, 0.0));
        assert_eq!(r[2], Complex::new(0.0, 0.0));
    }

    #[test]
    fn determinant_matches_pointwise_evaluation() {
        let p = PolyMatrix::from_coeffs(vec![
            m2(1.0, 0.0, 0.0, 1.0),
            m2(-1.2, 0.3, 0.1, -0.7),
            m2(0.5, -0.2, 0.05, 0.1),
        ])
        .unwrap();
        let d = p.det().unwrap();
        assert_eq!(d.degree(), 4);
        for z in [
            Complex::new(0.7, 0.2),
            Complex::new(-1.3, 0.5),
            Complex::new(2.0, 0.0),
        ] {
            let pz = p.eval_z(z);
            let direct = pz[(0, 0)] * pz[(1, 1)] - pz[(0, 1)] * pz[(1, 0)];
            let via = d.eval_z(z);
            assert!((direct - via).norm() < 1e-12, "{direct} vs {via}");
        }
    }

    #[test]
    fn block_companion_eigenvalues_are_det_roots() {
        let p = PolyMatrix::from_coeffs(vec![
            m2(1.0, 0.0, 0.0, 1.0),
            m2(-1.2, 0.3, 0.1, -0.7),
            m2(0.5, -0.2, 0.05, 0.1),
        ])
        .unwrap();
        let via_comp = p.roots().unwrap();
        let via_det = p.det().unwrap().roots();
        assert_eq!(via_comp.len(), 4);
        for r in &via_comp {
            let best = via_det
                .iter()
                .map(|s| (s - r).norm())
                .fold(f64::MAX, f64::min);
            assert!(best < 1e-10, "root {r} not among det roots");
            // And det P(z) really vanishes there.
            let pz = p.eval_z(*r);
            let det = pz[(0, 0)] * pz[(1, 1)] - pz[(0, 1)] * pz[(1, 0)];
            assert!(det.norm() < 1e-10);
        }
    }

    #[test]
    fn product_and_sum_agree_with_evaluation() {
        let a =
            PolyMatrix::from_coeffs(vec![m2(1.0, 2.0, 0.0, 1.0), m2(0.3, -0.1, 0.2, 0.4)]).unwrap();
        let b = PolyMatrix::from_coeffs(vec![
            m2(0.5, 0.0, 1.0, 1.0),
            m2(0.0, 1.0, -1.0, 0.0),
            m2(0.2, 0.2, 0.2, 0.2),
        ])
        .unwrap();
        let z = Complex::new(0.4, -0.9);
        let prod = a.mul(&b).unwrap().eval_z(z);
        let direct = a.eval_z(z) * b.eval_z(z);
        assert!((prod - direct).norm() < 1e-12);
        let sum = a.add(&b).unwrap().eval_z(z);
        let direct = a.eval_z(z) + b.eval_z(z);
        assert!((sum - direct).norm() < 1e-12);
        assert!(a.mul(&PolyMatrix::identity(3)).is_err());
    }

    #[test]
    fn shift_adds_delay() {
        let a = PolyMatrix::from_coeffs(vec![m2(1.0, 2.0, 3.0, 4.0)]).unwrap();
        let s = a.shifted(2);
        assert_eq!(s.degree(), 2);
        assert_eq!(s.coeff(0).unwrap().amax(), 0.0);
        assert_eq!(s.coeff(2).unwrap()[(1, 0)], 3.0);
    }
}
