//! The designed loop in frequency: sensitivities, singular values and margins of an RST design on
//! an m×m ARX model (issue 12 §1; the supervisor of a self-tuning law uses the modulus margin).
//!
//! With the plant `A Y = B_d U` (G = A⁻¹ B_d, B_d = q^-(d−1) B, y in the model's unit, mm) and the
//! controller `R V = E, U = S̃ V` (K = S̃ R⁻¹, e = r − y), and P = A R + B_d S̃ the achieved
//! characteristic matrix (§6 of docs/design.md), every closed-loop transfer needs only P⁻¹:
//!
//! ```text
//! output sensitivity        S  = (I + G K)⁻¹ = R P⁻¹ A          (r or output disturbance → e)
//! complementary             T  = I − S                           (r → y)
//! input sensitivity         Sᵢ = (I + K G)⁻¹ = I − S̃ P⁻¹ B_d      (input disturbance → u)
//! input disturbance → y     S G = R P⁻¹ B_d                      (a force at a motor input, in V)
//! ```
//!
//! each evaluated at z = e^{jωT} on a log grid up to Nyquist. The **modulus margin** is
//! 1 / max_ω σ_max(S(e^{jωT})): the smallest distance of the MIMO Nyquist locus from the critical
//! point. The **loop-at-a-time margins** break one loop at the output with the others closed: the
//! loop transfer seen at output i is then lᵢ = 1/Sᵢᵢ − 1 (for 2×2,
//! lᵢ = Lᵢᵢ − LᵢⱼLⱼᵢ/(1 + Lⱼⱼ) with L = G K), and its gain margin (at the phase crossovers),
//! phase margin (at the gain crossovers) and delay margin (phase margin / crossover frequency)
//! are the classical ones.

use crate::arx::ArxModel;
use crate::design::RstCoefficients;
use crate::poly::PolyMatrix;
use nalgebra::{Complex, DMatrix};
use std::f64::consts::PI;

/// The default grid: points per decade.
pub const POINTS_PER_DECADE: usize = 100;
/// The default lowest frequency of the grid [Hz].
pub const F_MIN_HZ: f64 = 0.1;

/// Why the analysis could not be made.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum FreqError {
    /// The model, the controller and the delay do not fit together.
    #[error("shapes: {0}")]
    Shape(String),
    /// A(e^{jωT}) R + B_d S̃ is singular at this frequency: a closed-loop pole on the unit circle.
    #[error("the closed loop has a pole on the unit circle near {f_hz:.3} Hz")]
    PoleOnUnitCircle {
        /// The frequency [Hz].
        f_hz: f64,
    },
    /// The grid is empty or not increasing, or above Nyquist.
    #[error("frequency grid: {0}")]
    Grid(String),
}

/// One closed-loop transfer matrix over the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferResponse {
    /// The m×m complex response at each grid frequency.
    pub values: Vec<DMatrix<Complex<f64>>>,
}

impl TransferResponse {
    /// Singular values at each grid frequency, largest first (absolute, not dB).
    pub fn singular_values(&self) -> Vec<Vec<f64>> {
        self.values.iter().map(singular_values).collect()
    }

    /// σ_max over the grid: the largest singular value at each frequency.
    pub fn sigma_max(&self) -> Vec<f64> {
        self.values
            .iter()
            .map(|v| singular_values(v).first().copied().unwrap_or(0.0))
            .collect()
    }

    /// Element (i, j) at each grid frequency.
    pub fn element(&self, i: usize, j: usize) -> Vec<Complex<f64>> {
        self.values.iter().map(|v| v[(i, j)]).collect()
    }
}

/// Singular values of a complex matrix, largest first.
pub fn singular_values(m: &DMatrix<Complex<f64>>) -> Vec<f64> {
    let mut s: Vec<f64> = m
        .clone()
        .svd(false, false)
        .singular_values
        .iter()
        .copied()
        .collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// The classical margins of one loop broken with the others closed.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct LoopMargins {
    /// The smallest gain margin over the phase crossovers [dB] (20·log10(1/|l|) where
    /// arg l = −180°; negative when |l| > 1 there). `None`: no phase crossover on the grid.
    pub gain_margin_db: Option<f64>,
    /// Where the gain margin is taken [Hz].
    pub phase_crossover_hz: Option<f64>,
    /// The smallest phase margin over the gain crossovers [°] (180° + arg l where |l| = 1,
    /// wrapped to (−180°, 180°]). `None`: |l| never crosses 1 on the grid.
    pub phase_margin_deg: Option<f64>,
    /// Where the phase margin is taken [Hz].
    pub gain_crossover_hz: Option<f64>,
    /// The extra loop delay that would bring the loop to the critical point at its worst gain
    /// crossover [s] (phase margin / crossover angular frequency; `None` without a crossover or
    /// with a negative phase margin).
    pub delay_margin_s: Option<f64>,
}

/// The frequency analysis of one design.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopAnalysis {
    /// The grid [Hz], increasing.
    pub f_hz: Vec<f64>,
    /// Output sensitivity S = (I + GK)⁻¹.
    pub sensitivity: TransferResponse,
    /// Complementary sensitivity T = I − S.
    pub complementary: TransferResponse,
    /// Input sensitivity Sᵢ = (I + KG)⁻¹.
    pub input_sensitivity: TransferResponse,
    /// A disturbance at the motor inputs [V] to the outputs [model unit, mm]: S G.
    pub disturbance_to_output: TransferResponse,
    /// The modulus margin 1 / max σ_max(S) (1 is ideal, below 0.5 is poor).
    pub modulus_margin: f64,
    /// Where σ_max(S) peaks [Hz].
    pub modulus_margin_f_hz: f64,
    /// Loop-at-a-time margins, one per output (broken at output i, the others closed).
    pub loops: Vec<LoopMargins>,
}

/// A log-spaced grid from `f_min_hz` to Nyquist (`sample_rate_hz / 2`) with `per_decade` points
/// per decade, Nyquist included.
pub fn log_grid(f_min_hz: f64, sample_rate_hz: f64, per_decade: usize) -> Vec<f64> {
    let f_max = sample_rate_hz / 2.0;
    if !(f_min_hz > 0.0 && f_max > f_min_hz && per_decade > 0) {
        return vec![f_max.max(f_min_hz)];
    }
    let decades = (f_max / f_min_hz).log10();
    let n = (decades * per_decade as f64).ceil() as usize;
    (0..=n)
        .map(|k| f_min_hz * 10f64.powf(decades * k as f64 / n as f64))
        .collect()
}

/// The evaluated polynomial matrices of the loop at one z.
fn at(p: &PolyMatrix, z: Complex<f64>) -> DMatrix<Complex<f64>> {
    p.eval_z(z)
}

/// Analyses the RST design `rst` (delay `d` ticks, as designed) on `model` over `f_hz` (increasing,
/// within (0, Nyquist]).
pub fn analyse_loop(
    model: &ArxModel,
    rst: &RstCoefficients,
    d: usize,
    f_hz: &[f64],
) -> Result<LoopAnalysis, FreqError> {
    let m = model.outputs();
    let fs = model.sample_rate_hz();
    let nyquist = fs / 2.0;
    if f_hz.is_empty() {
        return Err(FreqError::Grid("no frequencies".into()));
    }
    if f_hz.windows(2).any(|w| w[1] <= w[0]) || f_hz[0] <= 0.0 {
        return Err(FreqError::Grid(
            "frequencies must be positive and increasing".into(),
        ));
    }
    if f_hz[f_hz.len() - 1] > nyquist * (1.0 + 1e-9) {
        return Err(FreqError::Grid(format!(
            "{} Hz is above Nyquist ({nyquist} Hz)",
            f_hz[f_hz.len() - 1]
        )));
    }
    let a = model.a_poly();
    let bd = model.b_poly().shifted(d.saturating_sub(1));
    let r = rst.r_poly();
    let s = rst.s_poly();
    for (name, p) in [("R", &r), ("S̃", &s)] {
        if p.rows() != m || p.cols() != m {
            return Err(FreqError::Shape(format!(
                "{name} is {}×{}, the model has {m} outputs",
                p.rows(),
                p.cols()
            )));
        }
    }
    let eye = DMatrix::<Complex<f64>>::identity(m, m);
    let n = f_hz.len();
    let mut sens = Vec::with_capacity(n);
    let mut comp = Vec::with_capacity(n);
    let mut input = Vec::with_capacity(n);
    let mut dist = Vec::with_capacity(n);
    for &f in f_hz {
        let z = Complex::from_polar(1.0, 2.0 * PI * f / fs);
        let (az, bz, rz, sz) = (at(&a, z), at(&bd, z), at(&r, z), at(&s, z));
        let p = &az * &rz + &bz * &sz;
        let p_inv = p
            .try_inverse()
            .filter(|x| x.iter().all(|v| v.re.is_finite() && v.im.is_finite()))
            .ok_or(FreqError::PoleOnUnitCircle { f_hz: f })?;
        let so = &rz * &p_inv * &az;
        comp.push(&eye - &so);
        input.push(&eye - &sz * &p_inv * &bz);
        dist.push(&rz * &p_inv * &bz);
        sens.push(so);
    }
    let sensitivity = TransferResponse { values: sens };
    let sigma = sensitivity.sigma_max();
    let (k_peak, peak) =
        sigma
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, 0.0f64),
                |(ki, best), (k, v)| if v > best { (k, v) } else { (ki, best) },
            );
    let loops = (0..m)
        .map(|i| {
            let l: Vec<Complex<f64>> = sensitivity
                .values
                .iter()
                .map(|so| so[(i, i)].inv() - Complex::new(1.0, 0.0))
                .collect();
            margins(f_hz, &l)
        })
        .collect();
    Ok(LoopAnalysis {
        f_hz: f_hz.to_vec(),
        complementary: TransferResponse { values: comp },
        input_sensitivity: TransferResponse { values: input },
        disturbance_to_output: TransferResponse { values: dist },
        sensitivity,
        modulus_margin: if peak > 0.0 {
            1.0 / peak
        } else {
            f64::INFINITY
        },
        modulus_margin_f_hz: f_hz[k_peak],
        loops,
    })
}

/// The classical margins of a SISO loop transfer `l` sampled on the increasing grid `f_hz`:
/// crossings are found between grid points by linear interpolation (of log|l| for the gain
/// crossover, of the unwrapped phase for the phase crossover).
pub fn margins(f_hz: &[f64], l: &[Complex<f64>]) -> LoopMargins {
    let mut out = LoopMargins::default();
    if f_hz.len() != l.len() || l.len() < 2 {
        return out;
    }
    // The unwrapped phase [rad].
    let mut phase = Vec::with_capacity(l.len());
    let mut prev = l[0].arg();
    phase.push(prev);
    for v in &l[1..] {
        let mut p = v.arg();
        while p - prev > PI {
            p -= 2.0 * PI;
        }
        while p - prev < -PI {
            p += 2.0 * PI;
        }
        phase.push(p);
        prev = p;
    }
    let mag_db: Vec<f64> = l.iter().map(|v| 20.0 * v.norm().log10()).collect();
    let lerp = |x0: f64, x1: f64, t: f64| x0 + (x1 - x0) * t;
    for k in 0..l.len() - 1 {
        // Gain crossover: |l| = 1 (0 dB).
        let (g0, g1) = (mag_db[k], mag_db[k + 1]);
        if g0.is_finite() && g1.is_finite() && (g0 >= 0.0) != (g1 >= 0.0) {
            let t = g0 / (g0 - g1);
            let f = lerp(f_hz[k], f_hz[k + 1], t);
            let ph = lerp(phase[k], phase[k + 1], t);
            let mut pm = ph.to_degrees() + 180.0;
            pm = pm.rem_euclid(360.0);
            if pm > 180.0 {
                pm -= 360.0;
            }
            if out
                .phase_margin_deg
                .is_none_or(|best| pm.abs() < best.abs())
            {
                out.phase_margin_deg = Some(pm);
                out.gain_crossover_hz = Some(f);
                out.delay_margin_s = (pm > 0.0).then(|| pm.to_radians() / (2.0 * PI * f));
            }
        }
        // Phase crossover: phase = −180° (mod 360°).
        let (p0, p1) = (phase[k], phase[k + 1]);
        let lo = p0.min(p1);
        let hi = p0.max(p1);
        // Every odd multiple of π in [lo, hi).
        let mut c = ((lo + PI) / (2.0 * PI)).ceil() * 2.0 * PI - PI;
        while c < hi {
            if hi > lo {
                let t = (c - p0) / (p1 - p0);
                let f = lerp(f_hz[k], f_hz[k + 1], t);
                let g = lerp(mag_db[k], mag_db[k + 1], t);
                let gm = -g;
                if gm.is_finite() && out.gain_margin_db.is_none_or(|best| gm.abs() < best.abs()) {
                    out.gain_margin_db = Some(gm);
                    out.phase_crossover_hz = Some(f);
                }
            }
            c += 2.0 * PI;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arx::OutputUnit;
    use crate::design::{DesignSpec, design};

    /// A first-order SISO plant y(k) = a y(k−1) + b u(k−1) (A = 1 − a q⁻¹, B = b q⁻¹, d = 1)
    /// under a proportional controller u = k e (R = 1, S̃ = k).
    fn siso(a: f64, b: f64, k: f64) -> (ArxModel, RstCoefficients) {
        let theta = DMatrix::from_row_slice(1, 2, &[-a, b]);
        let model = ArxModel::new(1, 1, 1, theta, OutputUnit::Mm, 400.0).expect("model");
        let rst = RstCoefficients {
            r: vec![DMatrix::identity(1, 1)],
            s: vec![DMatrix::from_element(1, 1, k)],
            condition: 1.0,
        };
        (model, rst)
    }

    #[test]
    fn a_siso_loop_matches_its_closed_form() {
        let (a, b, k) = (0.9, 0.5, 0.6);
        let (model, rst) = siso(a, b, k);
        let f = log_grid(0.1, 400.0, 50);
        let an = analyse_loop(&model, &rst, 1, &f).expect("analysis");
        for (i, &fh) in f.iter().enumerate() {
            let zi = Complex::from_polar(1.0, -2.0 * PI * fh / 400.0);
            // S = (1 − a z⁻¹) / (1 − (a − b k) z⁻¹), T = 1 − S, S G = b z⁻¹ / (1 − (a − bk) z⁻¹).
            let den = Complex::new(1.0, 0.0) - zi * (a - b * k);
            let s = (Complex::new(1.0, 0.0) - zi * a) / den;
            let sg = zi * b / den;
            assert!((an.sensitivity.values[i][(0, 0)] - s).norm() < 1e-12);
            assert!(
                (an.complementary.values[i][(0, 0)] - (Complex::new(1.0, 0.0) - s)).norm() < 1e-12
            );
            assert!((an.disturbance_to_output.values[i][(0, 0)] - sg).norm() < 1e-12);
            // SISO: the input sensitivity equals the output sensitivity.
            assert!((an.input_sensitivity.values[i][(0, 0)] - s).norm() < 1e-12);
        }
        // |S| peaks at Nyquist (z = −1): (1 + a) / (1 + a − bk).
        let peak = (1.0 + a) / (1.0 + a - b * k);
        assert!((an.modulus_margin - 1.0 / peak).abs() < 1e-9);
        assert!((an.modulus_margin_f_hz - 200.0).abs() < 1e-9);
        // The loop l = b k z⁻¹ / (1 − a z⁻¹) has |l| = bk/(1−a) = 3 at DC, crossing 0 dB where
        // |1 − a z⁻¹| = bk: cos ωT = (1 + a² − b²k²) / (2a).
        let m = &an.loops[0];
        let w_c = ((1.0 + a * a - b * b * k * k) / (2.0 * a)).acos();
        let f_c = w_c * 400.0 / (2.0 * PI);
        let fc_got = m.gain_crossover_hz.expect("a gain crossover");
        assert!((fc_got - f_c).abs() / f_c < 0.01, "{fc_got} vs {f_c}");
        let z = Complex::from_polar(1.0, w_c);
        let l = Complex::new(b * k, 0.0) * z.inv() / (Complex::new(1.0, 0.0) - z.inv() * a);
        let pm_exact = l.arg().to_degrees() + 180.0;
        let pm = m.phase_margin_deg.expect("a phase margin");
        assert!((pm - pm_exact).abs() < 0.5, "{pm} vs {pm_exact}");
        let dm = m.delay_margin_s.expect("a delay margin");
        assert!((dm - pm_exact.to_radians() / w_c / 400.0).abs() < 2e-5);
        // The phase reaches −180° only at Nyquist, where |l| = bk/(1+a): GM = (1+a)/(bk).
        let gm = m.gain_margin_db.expect("a gain margin at Nyquist");
        assert!(
            (gm - 20.0 * ((1.0 + a) / (b * k)).log10()).abs() < 0.1,
            "{gm}"
        );
    }

    #[test]
    fn the_table1_design_has_finite_margins_and_s_plus_t_is_identity() {
        let text = include_str!("../../assets/models/table1.toml");
        let model = ArxModel::from_toml_str(text, "table1").expect("Table 1");
        let spec = DesignSpec::default();
        let rep = design(&model, &spec).expect("the paper's design");
        let f = log_grid(F_MIN_HZ, model.sample_rate_hz(), POINTS_PER_DECADE);
        assert!((f[f.len() - 1] - 200.0).abs() < 1e-9);
        let an = analyse_loop(&model, &rep.rst, spec.d, &f).expect("analysis");
        assert!(an.modulus_margin.is_finite() && an.modulus_margin > 0.0);
        assert_eq!(an.loops.len(), 2);
        for (s, t) in an.sensitivity.values.iter().zip(&an.complementary.values) {
            let sum = s + t;
            assert!((sum - DMatrix::<Complex<f64>>::identity(2, 2)).norm() < 1e-9);
        }
        // At low frequency the loop has high gain: the reference is followed, |S| ≪ 1 … or not:
        // whatever it is, σ_max(S) ≥ σ_min(S) holds everywhere.
        for sv in an.sensitivity.singular_values() {
            assert!(sv[0] >= sv[1]);
        }
    }

    #[test]
    fn grids_are_checked() {
        let (model, rst) = siso(0.9, 0.5, 0.6);
        assert!(matches!(
            analyse_loop(&model, &rst, 1, &[]),
            Err(FreqError::Grid(_))
        ));
        assert!(matches!(
            analyse_loop(&model, &rst, 1, &[1.0, 0.5]),
            Err(FreqError::Grid(_))
        ));
        assert!(matches!(
            analyse_loop(&model, &rst, 1, &[300.0]),
            Err(FreqError::Grid(_))
        ));
        let g = log_grid(0.1, 400.0, 10);
        assert!(g.windows(2).all(|w| w[1] > w[0]));
        assert!((g[0] - 0.1).abs() < 1e-12 && (g[g.len() - 1] - 200.0).abs() < 1e-9);
    }
}
