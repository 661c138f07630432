//! Small measurement tools for simulated traces: normalised RMS error and the modes of a free
//! response (Prony's method). Used by the tests and benches that hold the plants to their
//! references; handy for anyone checking a preset.

use controller::poly::Poly;
use nalgebra::{Complex, DMatrix, DVector};

/// Normalised RMS error of `y` against the reference `reference`:
/// `‖y − r‖₂ / ‖r‖₂` (the reference's RMS about zero, which for a response around the static
/// equilibrium is its RMS deviation). 0 for identical traces; `None` for an all-zero reference or
/// traces of different lengths.
pub fn nrmse(y: &[f64], reference: &[f64]) -> Option<f64> {
    if y.len() != reference.len() || y.is_empty() {
        return None;
    }
    let e: f64 = y.iter().zip(reference).map(|(a, b)| (a - b).powi(2)).sum();
    let r: f64 = reference.iter().map(|b| b * b).sum();
    if r > 0.0 { Some((e / r).sqrt()) } else { None }
}

/// One mode of a linear system: a complex-conjugate pole pair s = −ζωn ± jωn√(1−ζ²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mode {
    /// Natural frequency ωn/2π = |s|/2π [Hz].
    pub natural_hz: f64,
    /// Damped frequency Im(s)/2π [Hz].
    pub damped_hz: f64,
    /// Damping ratio ζ = −Re(s)/|s|.
    pub damping_ratio: f64,
}

impl Mode {
    /// The mode of a continuous-time pole s (upper half plane).
    pub fn from_s(s: Complex<f64>) -> Self {
        let wn = s.norm();
        Mode {
            natural_hz: wn / (2.0 * std::f64::consts::PI),
            damped_hz: s.im.abs() / (2.0 * std::f64::consts::PI),
            damping_ratio: if wn > 0.0 { -s.re / wn } else { 0.0 },
        }
    }
}

/// The oscillatory modes of a continuous matrix A (its eigenvalues with Im > 0), sorted by
/// natural frequency.
pub fn modes_of(a: &DMatrix<f64>) -> Vec<Mode> {
    let mut m: Vec<Mode> = a
        .complex_eigenvalues()
        .iter()
        .filter(|s| s.im > 0.0)
        .map(|s| Mode::from_s(*s))
        .collect();
    m.sort_by(|a, b| a.natural_hz.total_cmp(&b.natural_hz));
    m
}

/// Prony's method: the modes of a free response sampled every `dt_s`.
///
/// Every channel of a linear system's free response obeys one recursion
/// `y(k) + c₁y(k−1) + … + c_n y(k−n) = 0` whose characteristic roots are the discrete poles
/// z = e^{sT}. The coefficients come from least squares over all channels together (`order` = the
/// system order, 4 for the rig), the poles from the roots, and s = ln z / T. Exact for noise-free
/// data of a linear system; `None` when the data do not determine the recursion.
pub fn prony_modes(channels: &[&[f64]], dt_s: f64, order: usize) -> Option<Vec<Mode>> {
    let rows: usize = channels.iter().map(|c| c.len().saturating_sub(order)).sum();
    if order == 0 || rows < 2 * order {
        return None;
    }
    let mut phi = DMatrix::zeros(rows, order);
    let mut rhs = DVector::zeros(rows);
    let mut r = 0;
    for c in channels {
        for k in order..c.len() {
            for j in 0..order {
                phi[(r, j)] = c[k - 1 - j];
            }
            rhs[r] = -c[k];
            r += 1;
        }
    }
    let svd = phi.svd(true, true);
    let coeffs = svd.solve(&rhs, 1e-14).ok()?;
    let mut p = vec![1.0];
    p.extend(coeffs.iter());
    let mut modes: Vec<Mode> = Poly(p)
        .roots()
        .into_iter()
        .filter(|z| z.im > 0.0)
        .map(|z| Mode::from_s(z.ln() / dt_s))
        .collect();
    modes.sort_by(|a, b| a.natural_hz.total_cmp(&b.natural_hz));
    Some(modes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn prony_recovers_two_damped_modes() {
        let dt = 0.0025;
        let (f1, z1, f2, z2) = (2.6, 0.1, 8.1, 0.05);
        let sig = |k: usize, phase: f64| {
            let t = k as f64 * dt;
            let m = |f: f64, z: f64, ph: f64| {
                let wn = 2.0 * PI * f;
                (-z * wn * t).exp() * (wn * (1.0 - z * z).sqrt() * t + ph).cos()
            };
            m(f1, z1, phase) + 0.5 * m(f2, z2, 2.0 * phase)
        };
        let a: Vec<f64> = (0..2000).map(|k| sig(k, 0.3)).collect();
        let b: Vec<f64> = (0..2000).map(|k| sig(k, 1.1)).collect();
        let modes = prony_modes(&[&a, &b], dt, 4).unwrap();
        assert_eq!(modes.len(), 2);
        assert!((modes[0].natural_hz - f1).abs() < 1e-6, "{modes:?}");
        assert!((modes[1].natural_hz - f2).abs() < 1e-6);
        assert!((modes[0].damping_ratio - z1).abs() < 1e-6);
        assert!((modes[1].damping_ratio - z2).abs() < 1e-6);
    }

    #[test]
    fn nrmse_basics() {
        assert_eq!(nrmse(&[1.0, 2.0], &[1.0, 2.0]), Some(0.0));
        assert!((nrmse(&[1.1, 0.0], &[1.0, 0.0]).unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(nrmse(&[0.0], &[0.0]), None);
        assert_eq!(nrmse(&[0.0], &[0.0, 1.0]), None);
    }
}
