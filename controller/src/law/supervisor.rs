//! The supervisor of the self-tuning law (ours; issue 15, docs/adaptation-over-hours.md): it
//! checks each redesigned controller before the law applies it, and keeps the last good one when
//! the new one's robustness has collapsed.
//!
//! A candidate (R, S̃) designed for the current estimate θ̂ is **good** when
//!
//! ```text
//! ΔM = 1 / max_ω σ_max(S(e^{jωT})) ≥ modulus_margin_min     (S = R P⁻¹ A on θ̂, controller::freq)
//! max |roots of det R(z)|          ≤ max_r_root
//! ```
//!
//! ΔM is evaluated on a coarse grid ([`SupervisorConfig::grid_points`] log-spaced points from
//! [`F_MIN_HZ`] to Nyquist, Nyquist included), only when the design changed and at most once every
//! [`SupervisorConfig::every_ticks`] ticks; a design that arrives sooner waits (the applied
//! controller stays the last good one meanwhile). A low ΔM means a large peak of the output
//! sensitivity: the loop designed for θ̂ is close to instability, or amplifies noise near that
//! frequency (Landau & Zito, *Digital Control Systems*, §2.6: ΔM ≥ 0.5 is the usual target). An
//! unstable or nearly unstable R makes the controller itself an unstable filter (Åström &
//! Wittenmark, *Adaptive Control*, §5.9 on safety nets).

use crate::arx::ArxModel;
use crate::design::RstCoefficients;
use crate::freq::{F_MIN_HZ, analyse_loop};
use serde::{Deserialize, Serialize};

/// The supervisor's thresholds (`[law] supervisor = { … }`; absent: no supervisor, the paper's law).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Smallest acceptable modulus margin ΔM of the output sensitivity on the estimate (1;
    /// default 0.2; 0 turns the check off).
    pub modulus_margin_min: f64,
    /// Largest acceptable |z| of the roots of det R (1; default 1.0: R⁻¹ stable; ∞ turns the check
    /// off).
    pub max_r_root: f64,
    /// Fewest ticks between two evaluations (default 40 = 0.1 s at 400 Hz).
    pub every_ticks: u64,
    /// Points of the coarse frequency grid, Nyquist included (default 31).
    pub grid_points: usize,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            modulus_margin_min: 0.2,
            max_r_root: 1.0,
            every_ticks: 40,
            grid_points: 31,
        }
    }
}

/// What the supervisor concluded about one candidate design.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// ΔM on the coarse grid (0 when the loop has a pole on the unit circle or the analysis failed;
    /// ∞ when the check is off).
    pub modulus_margin: f64,
    /// Largest |z| of the roots of det R (∞ when they cannot be computed).
    pub max_r_root: f64,
    /// Both within their thresholds.
    pub good: bool,
}

impl SupervisorConfig {
    /// Checks the thresholds and the grid; the rule broken and the offending value otherwise.
    pub fn validate(&self) -> Result<(), (&'static str, f64, &'static str)> {
        if !(0.0..=1.0).contains(&self.modulus_margin_min) {
            return Err((
                "supervisor.modulus_margin_min",
                self.modulus_margin_min,
                "must be in [0, 1]",
            ));
        }
        if self.max_r_root.is_nan() || self.max_r_root <= 0.0 {
            return Err(("supervisor.max_r_root", self.max_r_root, "must be positive"));
        }
        if self.every_ticks == 0 {
            return Err(("supervisor.every_ticks", 0.0, "must be at least 1"));
        }
        if self.grid_points < 2 {
            return Err((
                "supervisor.grid_points",
                self.grid_points as f64,
                "must be at least 2",
            ));
        }
        Ok(())
    }

    /// The coarse grid: `grid_points` log-spaced frequencies from [`F_MIN_HZ`] to Nyquist [Hz].
    pub fn grid(&self, sample_rate_hz: f64) -> Vec<f64> {
        let n = self.grid_points.max(2);
        let f_max = sample_rate_hz / 2.0;
        let ratio = (f_max / F_MIN_HZ).ln();
        (0..n)
            .map(|k| {
                if k + 1 == n {
                    f_max
                } else {
                    F_MIN_HZ * (ratio * k as f64 / (n - 1) as f64).exp()
                }
            })
            .collect()
    }

    /// Judges `rst`, designed with delay `d` for `model` (the current estimate), on `grid`.
    pub fn judge(
        &self,
        model: &ArxModel,
        rst: &RstCoefficients,
        d: usize,
        grid: &[f64],
    ) -> Verdict {
        let modulus_margin = if self.modulus_margin_min > 0.0 {
            analyse_loop(model, rst, d, grid).map_or(0.0, |a| a.modulus_margin)
        } else {
            f64::INFINITY
        };
        let max_r_root = if self.max_r_root.is_finite() {
            rst.r_poly().roots().map_or(f64::INFINITY, |r| {
                r.iter().map(|z| z.norm()).fold(0.0, f64::max)
            })
        } else {
            0.0
        };
        Verdict {
            modulus_margin,
            max_r_root,
            good: modulus_margin >= self.modulus_margin_min && max_r_root <= self.max_r_root,
        }
    }
}
