//! The dense solve of the Diophantine system (eq. 25): LU factorisation with partial pivoting,
//! the inverse from the factors, the exact 1-norm condition number κ₁ = ‖A‖₁·‖A⁻¹‖₁ and
//! X = A⁻¹·B, all in kept scratch (a solve allocates nothing).
//!
//! The arithmetic is [`nalgebra::LU`]'s and nalgebra's `gemv`, operation for operation and in the
//! same order (no fused multiply-add, no reassociation), skipping only terms that are exactly
//! zero: the results are the bits of `A.lu().try_inverse()` and `A⁻¹ * B`. The same kernels run
//! on every shape; for the shapes of the paper's design (n = 10 unknowns per column: 2 outputs,
//! ARX(2, 2), d = 2; n = 12 with the roll-off factor) they are instantiated with n a compile-time
//! constant, which lets the compiler unroll the short loops and drop their bounds checks. The
//! floating-point operations are the same either way (`the_fixed_path_gives_the_general_paths_bits`
//! checks it bit for bit).

/// How the kernels are instantiated for one system size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Path {
    /// n is a runtime value.
    General,
    /// n = 10 (the paper's design), a compile-time constant.
    Fixed10,
    /// n = 12 (the paper's design with the roll-off factor), a compile-time constant.
    Fixed12,
}

/// The solve of an n×n system with m right-hand sides, with its scratch (column-major storage
/// throughout, as nalgebra's).
#[derive(Clone, Debug)]
pub(super) struct DenseSolve {
    n: usize,
    m: usize,
    pub(super) path: Path,
    /// The LU factors of the last factored matrix (L unit lower, U upper, in place).
    lu: Vec<f64>,
    /// Row swaps of the factorisation: row i was swapped with row `swaps[i]` at step i.
    swaps: Vec<usize>,
    /// A⁻¹ of the last factored matrix.
    inv: Vec<f64>,
    /// X = A⁻¹·B of the last solve (n×m).
    x: Vec<f64>,
}

impl DenseSolve {
    /// Scratch for an n×n system with m right-hand sides.
    pub(super) fn new(n: usize, m: usize) -> Self {
        let path = match n {
            10 => Path::Fixed10,
            12 => Path::Fixed12,
            _ => Path::General,
        };
        DenseSolve {
            n,
            m,
            path,
            lu: vec![0.0; n * n],
            swaps: vec![0; n],
            inv: vec![0.0; n * n],
            x: vec![0.0; n * m],
        }
    }

    /// The same solve with n a runtime value whatever n is (for the bit-for-bit test of the
    /// fixed-size instantiations).
    #[cfg(test)]
    pub(super) fn general(mut self) -> Self {
        self.path = Path::General;
        self
    }

    /// X of the last [`DenseSolve::solve`].
    #[cfg(test)]
    pub(super) fn x(&self) -> &[f64] {
        &self.x
    }

    /// Factors and inverts `a` (n×n, column-major) and returns its 1-norm condition number
    /// κ₁ = ‖A‖₁·‖A⁻¹‖₁ (‖·‖₁ the largest column sum of |aᵢⱼ|), or `None` when a pivot is zero or
    /// a factor is not finite (singular). κ₁ may be infinite or NaN when A⁻¹ overflows.
    pub(super) fn factor(&mut self, a: &[f64]) -> Option<f64> {
        let (lu, swaps, inv) = (&mut self.lu, &mut self.swaps, &mut self.inv);
        match self.path {
            Path::Fixed10 => factor_fixed::<10>(a, lu, swaps, inv),
            Path::Fixed12 => factor_fixed::<12>(a, lu, swaps, inv),
            Path::General => factor_invert::<0>(self.n, a, lu, swaps, inv),
        }
    }

    /// X = A⁻¹·B for the last factored A and `rhs` = B (n×m, column-major); X is n×m,
    /// column-major.
    pub(super) fn solve(&mut self, rhs: &[f64]) -> &[f64] {
        let (inv, x) = (&self.inv, &mut self.x);
        match self.path {
            Path::Fixed10 => mul_fixed::<10>(self.m, inv, rhs, x),
            Path::Fixed12 => mul_fixed::<12>(self.m, inv, rhs, x),
            Path::General => mul_to::<0>(self.n, self.m, inv, rhs, x),
        }
        &self.x
    }
}

/// [`factor_invert`] with n = N known to the compiler and its steps unrolled.
fn factor_fixed<const N: usize>(
    a: &[f64],
    lu: &mut [f64],
    swaps: &mut [usize],
    inv: &mut [f64],
) -> Option<f64> {
    factor_invert::<N>(
        N,
        &a[..N * N],
        &mut lu[..N * N],
        &mut swaps[..N],
        &mut inv[..N * N],
    )
}

/// [`mul_to`] with n = N known to the compiler and its steps unrolled.
fn mul_fixed<const N: usize>(m: usize, inv: &[f64], rhs: &[f64], x: &mut [f64]) {
    mul_to::<N>(N, m, &inv[..N * N], &rhs[..N * m], &mut x[..N * m]);
}

/// `for i in 0..n { body }` (`rev`: `for i in (0..n).rev()`), with the body written out once
/// per i when the kernel's const `N` is 10 or 12 (n ≤ N), so that every step sees its i as a
/// constant: its inner loops get constant lengths (unrolled, no bounds checks). The body and
/// the order of the steps are the same either way, hence the arithmetic.
macro_rules! steps {
    ($N:ident, $i:ident in 0..$n:ident $body:block) => {
        match $N {
            10 => steps!(@list $n, $i, $body; 0 1 2 3 4 5 6 7 8 9),
            12 => steps!(@list $n, $i, $body; 0 1 2 3 4 5 6 7 8 9 10 11),
            _ => {
                for $i in 0..$n $body
            }
        }
    };
    ($N:ident, $i:ident in rev 0..$n:ident $body:block) => {
        match $N {
            10 => steps!(@list $n, $i, $body; 9 8 7 6 5 4 3 2 1 0),
            12 => steps!(@list $n, $i, $body; 11 10 9 8 7 6 5 4 3 2 1 0),
            _ => {
                for $i in (0..$n).rev() $body
            }
        }
    };
    (@list $n:ident, $i:ident, $body:block; $($k:literal)*) => {{
        $(
            if $k < $n {
                let $i: usize = $k;
                $body
            }
        )*
    }};
}

/// ‖A‖₁, then A = P⁻¹LU into `lu` and `swaps`, then A⁻¹ into `inv`; returns ‖A‖₁·‖A⁻¹‖₁, or
/// `None` when the factors have a zero pivot or a non-finite entry. `N`: n as a compile-time
/// constant (0: n is only known at run time).
#[inline(always)]
fn factor_invert<const N: usize>(
    n: usize,
    a: &[f64],
    lu: &mut [f64],
    swaps: &mut [usize],
    inv: &mut [f64],
) -> Option<f64> {
    let norm_a = one_norm(n, a);
    lu.copy_from_slice(a);
    lu_in_place::<N>(n, lu, swaps);
    if !lu_inverse_to::<N>(n, lu, swaps, inv) {
        return None;
    }
    Some(norm_a * one_norm(n, inv))
}

/// y ← y + (−c)·x element by element: nalgebra's `axpy(-c, x, 1)`, the same bits.
#[inline(always)]
fn axpy_neg(y: &mut [f64], c: f64, x: &[f64]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += -c * *x;
    }
}

/// LU factorisation with partial pivoting in place, [`nalgebra::LU::new`]'s algorithm step for
/// step (pivot: the first largest |a| of the column; a zero column is skipped; multipliers
/// a·(1/pivot); updates y + (−a_ik)·l), so the factors are the same bits. `swaps[i]` is the row
/// swapped with row i. `a` is n×n, column-major.
#[inline(always)]
fn lu_in_place<const N: usize>(n: usize, a: &mut [f64], swaps: &mut [usize]) {
    steps!(N, i in 0..n {
        let col = &a[i * n..(i + 1) * n];
        let mut piv = i;
        let mut max = col[i].abs();
        for (r, v) in col.iter().enumerate().skip(i + 1) {
            if v.abs() > max {
                max = v.abs();
                piv = r;
            }
        }
        let diag = col[piv];
        if diag == 0.0 {
            swaps[i] = i;
        } else {
            swaps[i] = piv;
            if piv != i {
                for c in a.chunks_exact_mut(n) {
                    c.swap(i, piv);
                }
            }
            let inv_diag = 1.0 / diag;
            for v in &mut a[i * n + i + 1..(i + 1) * n] {
                *v *= inv_diag;
            }
            let (left, right) = a.split_at_mut((i + 1) * n);
            let l = &left[i * n + i + 1..];
            for colk in right.chunks_exact_mut(n) {
                let pk = colk[i];
                // The Sylvester matrix is banded: most of its row's entries are zero, and
                // y + (−0)·l = y exactly for the finite factors (the caller checks).
                if pk != 0.0 {
                    axpy_neg(&mut colk[i + 1..], pk, l);
                }
            }
        }
    });
}

/// The inverse from [`lu_in_place`]'s factors, [`nalgebra::LU::try_inverse_to`]'s arithmetic:
/// permuted identity, forward substitution with a unit diagonal, back substitution, column by
/// column. False (out is garbage) when a pivot is zero or a factor is not finite.
#[inline(always)]
fn lu_inverse_to<const N: usize>(n: usize, lu: &[f64], swaps: &[usize], out: &mut [f64]) -> bool {
    // A non-finite factor is refused here (the skipped zero terms below assume finite factors).
    if (0..n).any(|i| lu[i * n + i] == 0.0) || lu.iter().any(|v| !v.is_finite()) {
        return false;
    }
    out.fill(0.0);
    for i in 0..n {
        out[i * n + i] = 1.0;
    }
    for (i, &p) in swaps.iter().enumerate() {
        if p != i {
            for c in out.chunks_exact_mut(n) {
                c.swap(i, p);
            }
        }
    }
    for col in out.chunks_exact_mut(n) {
        if N > 0 {
            // The column in a local array, which the compiler keeps in registers.
            let mut buf = [0.0; N];
            buf.copy_from_slice(col);
            substitute::<N>(n, lu, &mut buf);
            col.copy_from_slice(&buf);
        } else {
            substitute::<N>(n, lu, col);
        }
    }
    true
}

/// One column of the inverse: col ← U⁻¹ L⁻¹ col (forward substitution with L's unit diagonal,
/// then back substitution), [`nalgebra::LU::try_inverse_to`]'s arithmetic.
#[inline(always)]
fn substitute<const N: usize>(n: usize, lu: &[f64], col: &mut [f64]) {
    let n1 = n.saturating_sub(1);
    steps!(N, i in 0..n1 {
        let c = col[i];
        // A column of the permuted identity is zero above its 1: skip the exact no-ops.
        if c != 0.0 {
            axpy_neg(&mut col[i + 1..], c, &lu[i * n + i + 1..(i + 1) * n]);
        }
    });
    steps!(N, i in rev 0..n {
        let coeff = col[i] / lu[i * n + i];
        col[i] = coeff;
        axpy_neg(&mut col[..i], coeff, &lu[i * n..i * n + i]);
    });
}

/// ‖A‖₁ of an n×n column-major matrix: the largest column sum of |aᵢⱼ|.
#[inline(always)]
fn one_norm(n: usize, a: &[f64]) -> f64 {
    a.chunks_exact(n.max(1))
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// X = A⁻¹·B (A⁻¹ n×n, B and X n×m, column-major) with nalgebra's `gemv` arithmetic per column:
/// x_j = A⁻¹₍:,0₎ b₀ⱼ, then x_j ← A⁻¹₍:,k₎ bₖⱼ + x_j for k = 1 … n−1 (its `a·x·c + β·y` with
/// a = β = 1, both exact; `y += p` is its `p + y`, IEEE addition being commutative).
#[inline(always)]
fn mul_to<const N: usize>(n: usize, m: usize, inv: &[f64], rhs: &[f64], x: &mut [f64]) {
    for (xj, bj) in x.chunks_exact_mut(n).zip(rhs.chunks_exact(n)).take(m) {
        if N > 0 {
            // The column in a local array, which the compiler keeps in registers.
            let mut buf = [0.0; N];
            gemv::<N>(n, inv, bj, &mut buf);
            xj.copy_from_slice(&buf);
        } else {
            gemv::<N>(n, inv, bj, xj);
        }
    }
}

/// y = A⁻¹ b: y = A⁻¹₍:,0₎ b₀, then y ← A⁻¹₍:,k₎ bₖ + y, k = 1 … n − 1.
#[inline(always)]
fn gemv<const N: usize>(n: usize, inv: &[f64], b: &[f64], y: &mut [f64]) {
    let b0 = b[0];
    for (y, a) in y.iter_mut().zip(&inv[..n]) {
        *y = *a * b0;
    }
    steps!(N, k in 0..n {
        if k > 0 {
            let bk = b[k];
            for (y, a) in y.iter_mut().zip(&inv[k * n..(k + 1) * n]) {
                *y += *a * bk;
            }
        }
    });
}
