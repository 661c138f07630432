//! The block-Sylvester system of eq. (25), laid out once per designer shape.
//!
//! For each column of R and S̃ the matching of the coefficients of q⁻¹ … q⁻ⁿᶜ (nc = na + nr) of
//! `A R + B′ S̃ = A_m` is linear in the unknowns (B′ = B_d, or B_d (1 + q⁻¹) with the roll-off):
//!
//! ```text
//! block row k = 1..nc (q⁻ᵏ):   Σ_j A_{k−j} R_j  +  Σ_j B′_{k−j} S̃_j  =  A_m,k − A_k R₀,   R₀ = I
//! A_0 = I,  A_l(i, c) = θ(i, c·na + l − 1)  (l = 1..na)
//! B_d,l = B_{l−(d−1)},  B_l(i, c) = θ(i, m·na + c·nb + l − 1)  (l = 1..nb)
//! B′_l = B_d,l (+ B_d,l−1 with the roll-off)
//! ```
//!
//! Which entry of the system holds which element of θ does not depend on θ, so the layout
//! lists them once; a solve then copies θ's elements to their places instead of assembling the
//! matrix again. The constant entries (A₀ = I, the zeros, A_m,k for k > na) are written once.
//! Each entry is computed by the same floating-point expression as a full assembly (a copy of
//! θ, `B_d,l + B_d,l−1`, `A_m,k − A_k`), so the system holds the same bits.

use crate::poly::PolyMatrix;

/// One operand of an entry: a constant or an element of θ (its index in θ's column-major
/// storage, m rows).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Term {
    Const(f64),
    Theta(usize),
}

impl Term {
    #[inline(always)]
    fn eval(self, theta: &[f64]) -> f64 {
        match self {
            Term::Const(c) => c,
            Term::Theta(i) => theta[i],
        }
    }
}

/// Where θ goes in the system `mat · X = rhs` (mat n×n, rhs n×m, both column-major, n = nc·m).
#[derive(Clone, Debug)]
pub(super) struct SylvesterLayout {
    /// The system with its constant entries, the θ-dependent ones zero.
    pub(super) mat0: Vec<f64>,
    /// The right-hand side with its constant entries.
    pub(super) rhs0: Vec<f64>,
    /// mat[dst] = θ[src].
    copies: Vec<(usize, usize)>,
    /// mat[dst] = a + b (B_d,l + B_d,l−1 of the roll-off factor).
    sums: Vec<(usize, Term, Term)>,
    /// rhs[dst] = A_m,k(i, c) − θ[src].
    rhs_terms: Vec<(usize, f64, usize)>,
}

impl SylvesterLayout {
    /// The layout for m outputs, ARX(na, nb), total delay d ≥ 1, with or without the roll-off
    /// factor (1 + q⁻¹), and the desired polynomial matrix `am` (A_m, with any auxiliary poles).
    pub(super) fn new(
        m: usize,
        na: usize,
        nb: usize,
        d: usize,
        roll: bool,
        am: &PolyMatrix,
    ) -> Self {
        let nr = nb + d - 1 + usize::from(roll);
        let nc = na + nr;
        let n = nc * m;
        let theta = |i: usize, col: usize| Term::Theta(col * m + i);
        let a = |l: usize, i: usize, j: usize| -> Term {
            if l == 0 {
                Term::Const(if i == j { 1.0 } else { 0.0 })
            } else if l <= na {
                theta(i, j * na + l - 1)
            } else {
                Term::Const(0.0)
            }
        };
        let bd0 = |l: usize, i: usize, j: usize| -> Term {
            if l < d {
                Term::Const(0.0)
            } else {
                let lb = l - (d - 1);
                if lb <= nb {
                    theta(i, m * na + j * nb + lb - 1)
                } else {
                    Term::Const(0.0)
                }
            }
        };
        let mut out = SylvesterLayout {
            mat0: vec![0.0; n * n],
            rhs0: vec![0.0; n * m],
            copies: Vec::new(),
            sums: Vec::new(),
            rhs_terms: Vec::new(),
        };
        let set = |out: &mut SylvesterLayout, row: usize, col: usize, t: Term| {
            let dst = col * n + row;
            match t {
                Term::Const(c) => out.mat0[dst] = c,
                Term::Theta(src) => out.copies.push((dst, src)),
            }
        };
        for k in 1..=nc {
            let row0 = (k - 1) * m;
            // R_j, j = 1..nr, times A_{k−j}.
            for j in 1..=nr.min(k) {
                let l = k - j;
                if l > na {
                    continue;
                }
                for i in 0..m {
                    for c in 0..m {
                        set(&mut out, row0 + i, (j - 1) * m + c, a(l, i, c));
                    }
                }
            }
            // S̃_j, j = 0..na − 1, times B′_{k−j}.
            for j in 0..na.min(k + 1) {
                let l = k - j;
                for i in 0..m {
                    for c in 0..m {
                        let (row, col) = (row0 + i, (nr + j) * m + c);
                        if roll && l > 0 {
                            match (bd0(l, i, c), bd0(l - 1, i, c)) {
                                (Term::Const(x), Term::Const(y)) => {
                                    set(&mut out, row, col, Term::Const(x + y));
                                }
                                (x, y) => out.sums.push((col * n + row, x, y)),
                            }
                        } else {
                            set(&mut out, row, col, bd0(l, i, c));
                        }
                    }
                }
            }
            // Right-hand side: A_m,k − A_k R₀.
            for c in 0..m {
                for i in 0..m {
                    let am = am.coeff(k).map_or(0.0, |x| x[(i, c)]);
                    let dst = c * n + row0 + i;
                    match a(k, i, c) {
                        Term::Const(x) => out.rhs0[dst] = am - x,
                        Term::Theta(src) => out.rhs_terms.push((dst, am, src)),
                    }
                }
            }
        }
        out
    }

    /// Writes θ's entries (m × m(na + nb), column-major) into `mat` and `rhs`, which hold the
    /// constant entries already (from [`SylvesterLayout::mat0`] and
    /// [`SylvesterLayout::rhs0`]).
    #[inline]
    pub(super) fn fill(&self, theta: &[f64], mat: &mut [f64], rhs: &mut [f64]) {
        for &(dst, src) in &self.copies {
            mat[dst] = theta[src];
        }
        for &(dst, x, y) in &self.sums {
            mat[dst] = x.eval(theta) + y.eval(theta);
        }
        for &(dst, am, src) in &self.rhs_terms {
            rhs[dst] = am - theta[src];
        }
    }
}
