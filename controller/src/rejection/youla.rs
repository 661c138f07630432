//! The Q filter's design by interpolation, and the frequency analysis of the loop with it.
//!
//! Q = Σ_t g_t-scaled sections `Q_t(q⁻¹)/P_t(q⁻¹)`, with `P_t = 1 − 2ρ cos(ω_t T) q⁻¹ + ρ² q⁻²`
//! and `Q_t = Q_t,0 + Q_t,1 q⁻¹` (m×m). The internal-model condition (module docs of
//! [`crate::rejection`]) at every tone s is
//!
//! ```text
//! B_d(z_s) Σ_t Q_t(z_s)/P_t(z_s) = g_s I,       z_s = e^{jω_s T},  B_d = q^-(d−1) B
//! ```
//!
//! (g_s = 1: S(z_s) = 0; g_s < 1: a notch of depth −20·log10(1 − g_s), the band-limited internal
//! model). Each section's value at its own tone is solved for with the others held, which
//! converges in a few sweeps because a section is small away from its tone (|Q_t/P_t| ≈ (1−ρ)
//! there): `Q_t(z_t) = P_t(z_t) [g_t B_d(z_t)⁻¹ − Σ_{s≠t} Q_s(z_t)/P_s(z_t)]`, and a first-order
//! FIR takes any complex value C at z_t: `Q_t,1 = −Im C / sin ω_tT`, `Q_t,0 = Re C − Q_t,1 cos ω_tT`.
//!
//! The analysis closes the loop at each frequency with the effective controller of
//! `u = K₀ e − Q (A y − B_d u)`, K₀ = S̃₀ R₀⁻¹: `K = (I − Q B_d)⁻¹ (K₀ + Q A)`, then
//! S = (I + GK)⁻¹, Sᵢ = (I + KG)⁻¹ and the loop-at-a-time margins of `crate::freq`.

use super::RejectionError;
use crate::arx::ArxModel;
use crate::design::RstCoefficients;
use crate::freq::{LoopMargins, margins};
use crate::poly::PolyMatrix;
use nalgebra::{Complex, DMatrix};
use std::f64::consts::PI;

/// One tone's second-order section of Q.
#[derive(Clone, Debug, PartialEq)]
pub struct QSection {
    /// The tone [Hz].
    pub f_hz: f64,
    /// The auxiliary poles' radius ρ.
    pub rho: f64,
    /// The interpolation gain g (1: exact internal model; 0: the section does nothing).
    pub gain: f64,
    /// Q_t,0 (m×m) [V/mm].
    pub q0: DMatrix<f64>,
    /// Q_t,1 (m×m) [V/mm].
    pub q1: DMatrix<f64>,
}

impl QSection {
    /// A section at rest (Q_t = 0) at `f_hz` with radius `rho`, for m outputs.
    pub fn new(m: usize, f_hz: f64, rho: f64) -> Self {
        QSection {
            f_hz,
            rho,
            gain: 0.0,
            q0: DMatrix::zeros(m, m),
            q1: DMatrix::zeros(m, m),
        }
    }

    /// P_t's coefficients [p₁, p₂] (P_t = 1 + p₁ q⁻¹ + p₂ q⁻²) at tick `dt_s`.
    pub fn p(&self, dt_s: f64) -> [f64; 2] {
        p_of(self.rho, (2.0 * PI * self.f_hz * dt_s).cos())
    }

    /// Q_t(z)/P_t(z) at z.
    pub fn at(&self, z: Complex<f64>, dt_s: f64) -> DMatrix<Complex<f64>> {
        let (zi, den) = self.at_parts(z, dt_s);
        let m = self.q0.nrows();
        DMatrix::from_fn(m, m, |i, j| self.at_entry(zi, den, i, j))
    }

    /// `at` into a stack matrix for m ≤ 2 (the design sweep's every-tick path): the same
    /// arithmetic entry by entry, no allocation; entries past m are left 0.
    fn at_small(&self, z: Complex<f64>, dt_s: f64) -> Small {
        let (zi, den) = self.at_parts(z, dt_s);
        let m = self.q0.nrows();
        let mut out = [[Complex::new(0.0, 0.0); 2]; 2];
        for (i, row) in out.iter_mut().enumerate().take(m) {
            for (j, v) in row.iter_mut().enumerate().take(m) {
                *v = self.at_entry(zi, den, i, j);
            }
        }
        out
    }

    /// z⁻¹ and P_t(z).
    fn at_parts(&self, z: Complex<f64>, dt_s: f64) -> (Complex<f64>, Complex<f64>) {
        let zi = z.inv();
        let [p1, p2] = self.p(dt_s);
        (zi, Complex::new(1.0, 0.0) + zi * p1 + zi * zi * p2)
    }

    /// (Q_t,0 + Q_t,1 z⁻¹)/P_t(z), entry (i, j).
    fn at_entry(&self, zi: Complex<f64>, den: Complex<f64>, i: usize, j: usize) -> Complex<f64> {
        (Complex::new(self.q0[(i, j)], 0.0) + zi * self.q1[(i, j)]) / den
    }
}

/// P's coefficients [−2ρ cos ω T, ρ²] from ρ and cos ω T.
fn p_of(rho: f64, cos: f64) -> [f64; 2] {
    [-2.0 * rho * cos, rho * rho]
}

/// A complex matrix of at most 2×2 on the stack (the rig's m ≤ 2 outputs), row-major.
type Small = [[Complex<f64>; 2]; 2];

/// The inverse of the leading m×m block of `a` (m ≤ 2), with nalgebra's `try_inverse`
/// arithmetic for these sizes (so the bits are those of the `DMatrix` path it replaces):
/// 1×1: 1/a; 2×2: the adjugate over det = a₁₁a₂₂ − a₂₁a₁₂. None when det is exactly zero.
fn inverse_small(a: &Small, m: usize) -> Option<Small> {
    let zero = Complex::new(0.0, 0.0);
    let mut out = [[zero; 2]; 2];
    match m {
        1 => {
            if a[0][0] == zero {
                return None;
            }
            out[0][0] = Complex::new(1.0, 0.0) / a[0][0];
        }
        2 => {
            let (m11, m12, m21, m22) = (a[0][0], a[0][1], a[1][0], a[1][1]);
            let det = m11 * m22 - m21 * m12;
            if det == zero {
                return None;
            }
            out[0][0] = m22 / det;
            out[0][1] = -m12 / det;
            out[1][0] = -m21 / det;
            out[1][1] = m11 / det;
        }
        _ => return None,
    }
    Some(out)
}

/// z = e^{j2πfT}.
pub fn z_of(f_hz: f64, dt_s: f64) -> Complex<f64> {
    Complex::from_polar(1.0, 2.0 * PI * f_hz * dt_s)
}

/// B_d(z) = z^-(d−1) B(z) of a model θ (m × m(na+nb), paper layout).
pub fn bd_at(
    theta: &DMatrix<f64>,
    m: usize,
    na: usize,
    nb: usize,
    d: usize,
    z: Complex<f64>,
) -> DMatrix<Complex<f64>> {
    let zi = z.inv();
    let shift = zi.powu(d.saturating_sub(1) as u32);
    DMatrix::from_fn(m, m, |i, j| bd_entry(theta, (m, na, nb), zi, shift, i, j))
}

/// B_d(z)'s entry (i, j): z^-(d−1) Σ_l b(i,j)_l z^-l, with `shift` = z^-(d−1).
fn bd_entry(
    theta: &DMatrix<f64>,
    (m, na, nb): (usize, usize, usize),
    zi: Complex<f64>,
    shift: Complex<f64>,
    i: usize,
    j: usize,
) -> Complex<f64> {
    let mut acc = Complex::new(0.0, 0.0);
    let mut zp = Complex::new(1.0, 0.0);
    for l in 1..=nb {
        zp *= zi;
        acc += zp * theta[(i, m * na + j * nb + l - 1)];
    }
    acc * shift
}

/// One sweep of the interpolation (module docs) over the sections whose index `design[t]` is
/// true (the others are held as they are, and counted in the cross terms). Returns the largest
/// change of any coefficient. It runs every tick while a tone is in the model, so it works on
/// stack matrices (m ≤ 2, the rig's outputs; more is a `Shape` error) and allocates nothing.
pub fn design_sweep(
    sections: &mut [QSection],
    design: &[bool],
    theta: &DMatrix<f64>,
    (m, na, nb, d): (usize, usize, usize, usize),
    dt_s: f64,
) -> Result<f64, RejectionError> {
    if m > 2 {
        return Err(RejectionError::Shape(format!(
            "{m} outputs: the design sweep handles at most 2"
        )));
    }
    let mut change = 0.0f64;
    for t in 0..sections.len() {
        if !design.get(t).copied().unwrap_or(false) {
            continue;
        }
        let f = sections[t].f_hz;
        // One sin and one cos of ω_tT serve z_t, P_t and the FIR's two coefficients (the same
        // values `z_of` and `QSection::p` compute from the same expression).
        let (sin, cos) = (2.0 * PI * f * dt_s).sin_cos();
        if sin.abs() < 1e-9 {
            return Err(RejectionError::SingularAtTone { f_hz: f });
        }
        let z = Complex::new(cos, sin);
        let zi = z.inv();
        let shift = zi.powu(d.saturating_sub(1) as u32);
        let mut bd = [[Complex::new(0.0, 0.0); 2]; 2];
        for (i, row) in bd.iter_mut().enumerate().take(m) {
            for (j, v) in row.iter_mut().enumerate().take(m) {
                *v = bd_entry(theta, (m, na, nb), zi, shift, i, j);
            }
        }
        let inv = inverse_small(&bd, m)
            .filter(|x| {
                x.iter()
                    .flatten()
                    .all(|v| v.re.is_finite() && v.im.is_finite())
            })
            .ok_or(RejectionError::SingularAtTone { f_hz: f })?;
        let gain = Complex::new(sections[t].gain, 0.0);
        let mut target = inv;
        for v in target.iter_mut().flatten() {
            *v *= gain;
        }
        for (s, sec) in sections.iter().enumerate() {
            if s != t {
                let at = sec.at_small(z, dt_s);
                for (tv, av) in target.iter_mut().flatten().zip(at.iter().flatten()) {
                    *tv -= *av;
                }
            }
        }
        let [p1, p2] = p_of(sections[t].rho, cos);
        let pz = Complex::new(1.0, 0.0) + zi * p1 + zi * zi * p2;
        let sec = &mut sections[t];
        for (i, row) in target.iter().enumerate().take(m) {
            for (j, t_ij) in row.iter().enumerate().take(m) {
                let c = *t_ij * pz;
                let q1 = -c.im / sin;
                let q0 = c.re - q1 * cos;
                change = change
                    .max((q1 - sec.q1[(i, j)]).abs())
                    .max((q0 - sec.q0[(i, j)]).abs());
                sec.q1[(i, j)] = q1;
                sec.q0[(i, j)] = q0;
            }
        }
    }
    Ok(change)
}

/// Designs every section for its own tone and gain, sweeping until the coefficients settle
/// (at most 50 sweeps; one section needs one).
pub fn design_sections(
    sections: &mut [QSection],
    model: &ArxModel,
    d: usize,
    dt_s: f64,
) -> Result<(), RejectionError> {
    let shape = (model.outputs(), model.na(), model.nb(), d);
    let all = vec![true; sections.len()];
    let scale = 1e-12 * (1.0 + model.theta().iter().fold(0.0f64, |a, v| a.max(v.abs())));
    for _ in 0..50 {
        let ch = design_sweep(sections, &all, model.theta(), shape, dt_s)?;
        if ch < scale.max(1e-14) {
            break;
        }
    }
    Ok(())
}

/// One tone's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct ToneFigure {
    /// The tone [Hz].
    pub f_hz: f64,
    /// Attenuation of the design with Q at the tone: −20·log10 σ_max(S) [dB].
    pub attenuation_db: f64,
    /// Attenuation of the central design alone at the tone [dB].
    pub central_attenuation_db: f64,
}

/// The loop with Q in frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct RejectionAnalysis {
    /// The grid [Hz] (the caller's, with the tones inserted).
    pub f_hz: Vec<f64>,
    /// σ_max(S) with Q, per grid point (absolute).
    pub sigma_s: Vec<f64>,
    /// σ_max(S₀) of the central design alone.
    pub sigma_s0: Vec<f64>,
    /// σ_max(Sᵢ), the input sensitivity with Q.
    pub sigma_si: Vec<f64>,
    /// |S_ii| with Q per output i, per grid point (absolute): output i's own sensitivity, the
    /// water bed of one mass.
    pub s_diag: Vec<Vec<f64>>,
    /// |S₀_ii| of the central design alone, per output and grid point (absolute).
    pub s0_diag: Vec<Vec<f64>>,
    /// Per tone.
    pub tones: Vec<ToneFigure>,
    /// The largest |S| [dB] (the water bed's peak; ≤ 6 dB is the benchmark's target).
    pub max_amplification_db: f64,
    /// Where [Hz].
    pub max_amplification_f_hz: f64,
    /// The modulus margin ΔM = 1 / max σ_max(S).
    pub modulus_margin: f64,
    /// The input sensitivity's peak [dB].
    pub input_sensitivity_peak_db: f64,
    /// Where [Hz].
    pub input_sensitivity_peak_f_hz: f64,
    /// Loop-at-a-time margins with Q, per output.
    pub loops: Vec<LoopMargins>,
    /// The smallest delay margin of the loops [samples] (`None`: no gain crossover).
    pub delay_margin_samples: Option<f64>,
}

/// The loop's transfer matrices at one z.
struct AtZ {
    s: DMatrix<Complex<f64>>,
    s0: DMatrix<Complex<f64>>,
    si: DMatrix<Complex<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn loop_at(
    a: &PolyMatrix,
    bd: &PolyMatrix,
    r: &PolyMatrix,
    s: &PolyMatrix,
    sections: &[QSection],
    z: Complex<f64>,
    dt_s: f64,
    f_hz: f64,
) -> Result<AtZ, RejectionError> {
    let m = a.rows();
    let eye = DMatrix::<Complex<f64>>::identity(m, m);
    let (az, bz, rz, sz) = (a.eval_z(z), bd.eval_z(z), r.eval_z(z), s.eval_z(z));
    let mut qz = DMatrix::<Complex<f64>>::zeros(m, m);
    for sec in sections {
        qz += sec.at(z, dt_s);
    }
    let pole = || RejectionError::Shape(format!("the loop is singular at {f_hz:.3} Hz"));
    let r_inv = rz.try_inverse().ok_or_else(pole)?;
    let a_inv = az.clone().try_inverse().ok_or_else(pole)?;
    let k0 = &sz * &r_inv;
    let g = &a_inv * &bz;
    let k = (&eye - &qz * &bz).try_inverse().ok_or_else(pole)? * (&k0 + &qz * &az);
    let so = (&eye + &g * &k).try_inverse().ok_or_else(pole)?;
    let s0 = (&eye + &g * &k0).try_inverse().ok_or_else(pole)?;
    let si = (&eye + &k * &g).try_inverse().ok_or_else(pole)?;
    Ok(AtZ { s: so, s0, si })
}

fn sigma_max(m: &DMatrix<Complex<f64>>) -> f64 {
    crate::freq::singular_values(m)
        .first()
        .copied()
        .unwrap_or(0.0)
}

fn db(x: f64) -> f64 {
    20.0 * x.max(1e-300).log10()
}

/// Analyses the central design `rst` (delay d, as designed on `model`) with the Q sections over
/// `f_hz` (increasing, within (0, Nyquist]); the sections' tones are added to the grid.
pub fn analyse_rejection(
    model: &ArxModel,
    rst: &RstCoefficients,
    d: usize,
    sections: &[QSection],
    f_hz: &[f64],
) -> Result<RejectionAnalysis, RejectionError> {
    let dt_s = 1.0 / model.sample_rate_hz();
    let a = model.a_poly();
    let bd = model.b_poly().shifted(d.saturating_sub(1));
    let r = rst.r_poly();
    let s = rst.s_poly();
    let mut grid: Vec<f64> = f_hz.to_vec();
    grid.extend(sections.iter().map(|t| t.f_hz));
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|x, y| (*x - *y).abs() < 1e-12);
    let n = grid.len();
    let mut sigma_s = Vec::with_capacity(n);
    let mut sigma_s0 = Vec::with_capacity(n);
    let mut sigma_si = Vec::with_capacity(n);
    let m = model.outputs();
    let mut loops_l: Vec<Vec<Complex<f64>>> = vec![Vec::with_capacity(n); m];
    let mut s_diag: Vec<Vec<f64>> = vec![Vec::with_capacity(n); m];
    let mut s0_diag: Vec<Vec<f64>> = vec![Vec::with_capacity(n); m];
    for &f in &grid {
        let at = loop_at(&a, &bd, &r, &s, sections, z_of(f, dt_s), dt_s, f)?;
        sigma_s.push(sigma_max(&at.s));
        sigma_s0.push(sigma_max(&at.s0));
        sigma_si.push(sigma_max(&at.si));
        for (i, (d, d0)) in s_diag.iter_mut().zip(s0_diag.iter_mut()).enumerate() {
            d.push(at.s[(i, i)].norm());
            d0.push(at.s0[(i, i)].norm());
        }
        for (i, l) in loops_l.iter_mut().enumerate() {
            l.push(at.s[(i, i)].inv() - Complex::new(1.0, 0.0));
        }
    }
    let argmax = |v: &[f64]| {
        v.iter().copied().enumerate().fold(
            (0, f64::MIN),
            |(bi, b), (i, x)| if x > b { (i, x) } else { (bi, b) },
        )
    };
    let (ks, peak) = argmax(&sigma_s);
    let (ki, peak_i) = argmax(&sigma_si);
    let tones = sections
        .iter()
        .map(|t| {
            let at = loop_at(&a, &bd, &r, &s, sections, z_of(t.f_hz, dt_s), dt_s, t.f_hz)?;
            Ok(ToneFigure {
                f_hz: t.f_hz,
                attenuation_db: -db(sigma_max(&at.s)),
                central_attenuation_db: -db(sigma_max(&at.s0)),
            })
        })
        .collect::<Result<Vec<_>, RejectionError>>()?;
    let loops: Vec<LoopMargins> = loops_l.iter().map(|l| margins(&grid, l)).collect();
    let delay_margin_samples = loops
        .iter()
        .filter_map(|l| l.delay_margin_s)
        .map(|s| s / dt_s)
        .fold(None, |acc: Option<f64>, x| {
            Some(acc.map_or(x, |a| a.min(x)))
        });
    Ok(RejectionAnalysis {
        max_amplification_db: db(peak),
        max_amplification_f_hz: grid[ks],
        modulus_margin: if peak > 0.0 {
            1.0 / peak
        } else {
            f64::INFINITY
        },
        input_sensitivity_peak_db: db(peak_i),
        input_sensitivity_peak_f_hz: grid[ki],
        f_hz: grid,
        sigma_s,
        sigma_s0,
        sigma_si,
        s_diag,
        s0_diag,
        tones,
        loops,
        delay_margin_samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{DesignSpec, Designer};
    use crate::freq::{analyse_loop, log_grid};

    fn rig() -> ArxModel {
        ArxModel::from_toml_str(include_str!("../../../assets/models/paper-rig.toml"), "rig")
            .unwrap()
    }

    fn central(model: &ArxModel) -> RstCoefficients {
        Designer::for_model(model, DesignSpec::default())
            .unwrap()
            .with_roll_off(true)
            .solve(model)
            .unwrap()
    }

    fn sections(tones: &[f64], model: &ArxModel) -> Vec<QSection> {
        let mut s: Vec<QSection> = tones
            .iter()
            .map(|&f| {
                let mut q = QSection::new(2, f, (-PI * 1.0 * 0.0025f64).exp());
                q.gain = 1.0;
                q
            })
            .collect();
        design_sections(&mut s, model, 2, 0.0025).unwrap();
        s
    }

    #[test]
    fn the_sensitivity_vanishes_at_every_tone_and_matches_the_closed_form() {
        let model = rig();
        let rst = central(&model);
        for tones in [vec![6.0], vec![6.0, 7.5], vec![3.0, 10.5]] {
            let secs = sections(&tones, &model);
            let an = analyse_rejection(&model, &rst, 2, &secs, &log_grid(0.5, 400.0, 50)).unwrap();
            for t in &an.tones {
                assert!(
                    t.attenuation_db > 120.0,
                    "{tones:?}: {} dB at {} Hz",
                    t.attenuation_db,
                    t.f_hz
                );
                assert!(t.central_attenuation_db < 60.0);
            }
            // Independent form: S = R₀ P₀⁻¹ (I − B_d Q) A with P₀ = A R₀ + B_d S̃₀.
            let (a, bd) = (model.a_poly(), model.b_poly().shifted(1));
            let (r, s) = (rst.r_poly(), rst.s_poly());
            for (k, &f) in an.f_hz.iter().enumerate().step_by(7) {
                let z = z_of(f, 0.0025);
                let (az, bz, rz, sz) = (a.eval_z(z), bd.eval_z(z), r.eval_z(z), s.eval_z(z));
                let p0 = &az * &rz + &bz * &sz;
                let mut q = DMatrix::<Complex<f64>>::zeros(2, 2);
                for sec in &secs {
                    q += sec.at(z, 0.0025);
                }
                let eye = DMatrix::<Complex<f64>>::identity(2, 2);
                let so = &rz * p0.try_inverse().unwrap() * (&eye - &bz * &q) * &az;
                assert!(
                    (sigma_max(&so) - an.sigma_s[k]).abs() < 1e-9 * (1.0 + an.sigma_s[k]),
                    "{f} Hz"
                );
            }
            // Without Q the analysis is crate::freq's.
            let plain = analyse_rejection(&model, &rst, 2, &[], &log_grid(0.5, 400.0, 50)).unwrap();
            let f = analyse_loop(&model, &rst, 2, &plain.f_hz).unwrap();
            assert!((plain.modulus_margin - f.modulus_margin).abs() < 1e-9);
        }
    }

    #[test]
    fn a_finite_depth_is_the_depth_asked_for() {
        let model = rig();
        let rst = central(&model);
        let mut s = vec![QSection::new(2, 6.0, (-PI * 0.0025f64).exp())];
        s[0].gain = 1.0 - 10f64.powf(-20.0 / 20.0);
        design_sections(&mut s, &model, 2, 0.0025).unwrap();
        let an = analyse_rejection(&model, &rst, 2, &s, &[1.0, 100.0]).unwrap();
        let extra = an.tones[0].attenuation_db - an.tones[0].central_attenuation_db;
        // (I − g I) S₀: exactly 20 dB more than the central design on every direction.
        assert!((extra - 20.0).abs() < 1e-6, "{extra}");
    }
}
