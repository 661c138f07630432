//! The recursive estimators' vector arithmetic on plain slices: nalgebra's `dot`, `gemv`,
//! `axpy`, `ger` and `trace`, operation for operation and in the same order (no fused
//! multiply-add, no reassociation), so the results are the same bits as nalgebra's, without its
//! shape checks and stride arithmetic per element. Matrices are n×n, column-major (nalgebra's
//! storage).
//!
//! `the_slice_kernels_give_nalgebras_bits` checks each against nalgebra bit for bit.

/// xᵀy with nalgebra's unrolled accumulation: eight partial sums over blocks of eight
/// (accᵣ = 0 + Σ x₈ₖ₊ᵣ y₈ₖ₊ᵣ), combined as ((((0 + (acc₀ + acc₄)) + (acc₁ + acc₅)) + (acc₂ + acc₆))
/// + (acc₃ + acc₇)), then the remaining elements added one by one.
#[inline]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    let mut acc = [0.0; 8];
    let blocks = n / 8;
    for (xb, yb) in x.chunks_exact(8).zip(y.chunks_exact(8)) {
        for r in 0..8 {
            acc[r] += xb[r] * yb[r];
        }
    }
    let mut res = 0.0;
    res += acc[0] + acc[4];
    res += acc[1] + acc[5];
    res += acc[2] + acc[6];
    res += acc[3] + acc[7];
    for k in blocks * 8..n {
        res += x[k] * y[k];
    }
    res
}

/// y = A x (A n×n column-major, x and y of length n), nalgebra's `gemv` with α = 1, β = 0:
/// y = A₍:,0₎ x₀, then y ← A₍:,j₎ xⱼ + y for j = 1 … n − 1.
#[inline]
pub(crate) fn gemv(a: &[f64], x: &[f64], y: &mut [f64]) {
    let n = y.len();
    if n == 0 {
        return;
    }
    let x0 = x[0];
    for (yi, aij) in y.iter_mut().zip(&a[..n]) {
        *yi = *aij * x0;
    }
    for (col, xj) in a.chunks_exact(n).zip(x).skip(1) {
        for (yi, aij) in y.iter_mut().zip(col) {
            *yi += *aij * *xj;
        }
    }
}

/// y ← α x + y, nalgebra's `y.axpy(α, x, 1)` (its `α·x·1 + 1·y`: both unit factors are exact,
/// and IEEE addition is commutative).
#[inline]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * *xi;
    }
}

/// A ← α x yᵀ + A (A n×n column-major), nalgebra's `A.ger(α, x, y, 1)`: column j gets
/// (α yⱼ) x + A₍:,j₎.
#[inline]
pub(crate) fn ger(alpha: f64, x: &[f64], y: &[f64], a: &mut [f64]) {
    let n = x.len();
    if n == 0 {
        return;
    }
    for (col, yj) in a.chunks_exact_mut(n).zip(y) {
        axpy(alpha * *yj, x, col);
    }
}

/// tr A = 0 + a₀₀ + a₁₁ + … (nalgebra's order), A n×n column-major.
#[inline]
pub(crate) fn trace(a: &[f64], n: usize) -> f64 {
    let mut res = 0.0;
    for i in 0..n {
        res += a[i * n + i];
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_slice_kernels_give_nalgebras_bits() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        // Lengths around the dot product's blocks of 8, values over many magnitudes and signs
        // (with exact zeros and negative zeros, whose sums are sign-sensitive).
        for n in [1, 2, 3, 5, 7, 8, 9, 12, 16, 17] {
            for _ in 0..200 {
                let mut draw = || match rng.random_range(0..10) {
                    0 => 0.0,
                    1 => -0.0,
                    _ => rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-8..8)),
                };
                let x = DVector::from_fn(n, |_, _| draw());
                let y = DVector::from_fn(n, |_, _| draw());
                let a = DMatrix::from_fn(n, n, |_, _| draw());
                let alpha = draw();
                assert_eq!(
                    dot(x.as_slice(), y.as_slice()).to_bits(),
                    x.dot(&y).to_bits()
                );
                let mut want = DVector::zeros(n);
                a.mul_to(&x, &mut want);
                let mut got = vec![7.0; n];
                gemv(a.as_slice(), x.as_slice(), &mut got);
                assert_eq!(bits(&got), bits(want.as_slice()));
                let mut want = y.clone();
                want.axpy(alpha, &x, 1.0);
                let mut got = y.as_slice().to_vec();
                axpy(alpha, x.as_slice(), &mut got);
                assert_eq!(bits(&got), bits(want.as_slice()));
                let mut want = a.clone();
                want.ger(alpha, &x, &y, 1.0);
                let mut got = a.as_slice().to_vec();
                ger(alpha, x.as_slice(), y.as_slice(), &mut got);
                assert_eq!(bits(&got), bits(want.as_slice()));
                assert_eq!(trace(a.as_slice(), n).to_bits(), a.trace().to_bits());
            }
        }
    }
}
