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
//!
//! **The prediction-error criterion** (optional: [`SupervisorConfig::prediction_error_ratio_max`];
//! absent, the supervisor is the two checks above, bit for bit). The margin checks judge the
//! loop *as designed on θ̂*, and pole placement always achieves the desired poles for θ̂, so they
//! cannot see θ̂ drift away from the plant. The a-priori prediction error
//! eᵢ(k) = yᵢ(k) − θ̂ᵢ(k−1)ᵀΨ(k) (eq. 6, which every estimator computes) can: it is the model's own
//! error on the plant. [`PredictionErrorMonitor`] keeps, per output i, its mean square over
//! consecutive windows of N = `prediction_error_window_ticks` ticks,
//!
//! ```text
//! Jᵢ(w)  = √( (1/N) Σ_{k in window w} eᵢ(k)² )                                  [mm]
//! Jᵢ,ref = max(J_floor, Jᵢ(last complete window when the applied controller was accepted))
//! degraded  ⇔  Σ_{k in the current window so far} eᵢ(k)² > N (ρ Jᵢ,ref)²  for some i
//! ```
//!
//! with ρ = `prediction_error_ratio_max` and J_floor = `prediction_error_floor_mm`. The test on
//! the partial sum is the window's RMS test made early: once the partial sum exceeds N (ρ J_ref)²,
//! the window's Jᵢ exceeds ρ Jᵢ,ref whatever its remaining ticks bring, so a burst is caught on the
//! tick it crosses the bound, not at the window's end; a window that ends below it is healthy. The
//! floor keeps a reference taken at rest (e ≈ 0 on an exact model) from tripping on a few counts of
//! encoder flicker: one count q = 39 µm that flickers for one tick adds about (1 + a₁² + a₂²) q² ≈
//! 6 q² to the sum, an RMS of 0.005 mm over 400 ticks, far below ρ J_floor (0.1 mm with ρ = 2).
//! This is the residual monitoring of supervisory adaptive control: a controller is kept only
//! while the model it was designed on keeps predicting the plant (Landau, Lozano, M'Saad &
//! Karimi, *Adaptive Control*, 2nd ed., §12 on supervisory multi-model control, where the
//! supervisor switches on a filtered norm of each model's prediction error; Åström & Wittenmark,
//! §5.9 and §13, on monitoring the estimator's residuals as a safety net).
//!
//! On the trip the law falls back ([`PredictionErrorFallback`]) and stays there until a whole
//! window ends healthy again (against the reference in force at the trip); it then judges a fresh
//! redesign as usual. The fallback takes [`PredictionErrorFallback::Initial`] by default: the
//! model is what is suspect, so the law returns to the fixed RST designed on θ(0) and restarts its
//! estimators from θ(0), P(0).
//!
//! What it cannot see: a prediction error that grows by less than ρ per window while redesigns
//! keep being accepted (each acceptance re-takes the reference), and a wrong estimate that
//! predicts well (an estimator minimises e, so θ̂ can be far off in directions the data do not
//! excite: the estimator options' job). Measured figures (paper-03's bursting caught, paper-04 and
//! paper-05 quiet) are in docs/adaptation-over-hours.md.

use crate::arx::ArxModel;
use crate::design::RstCoefficients;
use crate::freq::{F_MIN_HZ, analyse_loop};
use crate::io::AXES;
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
    /// The prediction-error criterion's ratio ρ (1; default none: the criterion is off): the loop
    /// is degraded when an output's windowed RMS prediction error exceeds ρ times its reference.
    /// See the module documentation. Measured on the rapier rig: ρ = 2 trips on paper-03's burst
    /// at its onset and stays quiet in paper-04 and paper-05 (window RMS at most 0.035 mm against
    /// a bound of at least 0.1 mm); ρ = 4 trips on the same burst 1.7 s later.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_error_ratio_max: Option<f64>,
    /// The floor J_floor of the prediction error's reference RMS [mm] (default 0.05, about 1.3
    /// encoder counts; the paper scenarios' window RMS is 0.02–0.035 mm, the counts'
    /// quantisation, and 0.047–0.066 mm at rest with 20 µm of sensor noise).
    pub prediction_error_floor_mm: f64,
    /// The window N of the prediction error's RMS [ticks] (default 400 = 1 s at 400 Hz, two
    /// half-periods of the paper's 0.5 Hz sine).
    pub prediction_error_window_ticks: u64,
    /// What the law applies when the prediction error trips (default `initial`).
    pub prediction_error_fallback: PredictionErrorFallback,
}

/// The controller the law falls back to when the prediction-error criterion trips.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictionErrorFallback {
    /// The fixed RST designed on θ(0) (the law's first controller, with the design it was built
    /// with: a live design change does not move it), with the estimators restarted from θ(0),
    /// P(0): the model itself is suspect, so the law returns to the state it was commissioned in.
    #[default]
    Initial,
    /// The controller that was applied at the end of the last healthy window; the estimators keep
    /// their estimate.
    LastGood,
}

/// Why the supervisor keeps a controller other than the newest design (trace code in brackets).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FallbackReason {
    /// The last candidate's modulus margin was below `modulus_margin_min` (1).
    ModulusMargin,
    /// The last candidate's det R had a root beyond `max_r_root` (2).
    RRoot,
    /// The prediction error's windowed RMS exceeded its bound (3).
    PredictionError,
    /// The central controller passed, but with the tones' internal model (the Q filter of
    /// [`crate::rejection`]) at the gains it is heading to, the loop's modulus margin was below
    /// `modulus_margin_min`: the internal model fades out and the central controller acts alone
    /// (4).
    InternalModel,
}

impl FallbackReason {
    /// The trace's numeric code: 1 modulus margin, 2 det R root, 3 prediction error, 4 the
    /// internal model's modulus margin (0 is no fallback).
    pub fn code(self) -> u8 {
        match self {
            FallbackReason::ModulusMargin => 1,
            FallbackReason::RRoot => 2,
            FallbackReason::PredictionError => 3,
            FallbackReason::InternalModel => 4,
        }
    }

    /// The reason of a trace code ([`FallbackReason::code`]); `None` for 0 (no fallback) and for
    /// codes it does not know.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(FallbackReason::ModulusMargin),
            2 => Some(FallbackReason::RRoot),
            3 => Some(FallbackReason::PredictionError),
            4 => Some(FallbackReason::InternalModel),
            _ => None,
        }
    }

    /// What tripped, in words, for the viewer and messages.
    pub fn describe(self) -> &'static str {
        match self {
            FallbackReason::ModulusMargin => "modulus margin below its minimum",
            FallbackReason::RRoot => "a root of det R beyond its bound",
            FallbackReason::PredictionError => "prediction error above its bound",
            FallbackReason::InternalModel => {
                "modulus margin with the tones' internal model below its minimum"
            }
        }
    }
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            modulus_margin_min: 0.2,
            max_r_root: 1.0,
            every_ticks: 40,
            grid_points: 31,
            prediction_error_ratio_max: None,
            prediction_error_floor_mm: 0.05,
            prediction_error_window_ticks: 400,
            prediction_error_fallback: PredictionErrorFallback::Initial,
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
        if let Some(r) = self.prediction_error_ratio_max
            && !(r > 1.0 && r.is_finite())
        {
            return Err((
                "supervisor.prediction_error_ratio_max",
                r,
                "must be a finite ratio above 1",
            ));
        }
        if !(self.prediction_error_floor_mm > 0.0 && self.prediction_error_floor_mm.is_finite()) {
            return Err((
                "supervisor.prediction_error_floor_mm",
                self.prediction_error_floor_mm,
                "must be positive",
            ));
        }
        if self.prediction_error_window_ticks == 0 {
            return Err((
                "supervisor.prediction_error_window_ticks",
                0.0,
                "must be at least 1",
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

/// What one tick told the [`PredictionErrorMonitor`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MonitorEvent {
    /// The window goes on, still within its bound.
    Running,
    /// A whole window ended with every output's RMS within its bound (the next window starts).
    Healthy,
    /// An output's sum of squares passed N (ρ J_ref)² (the window restarts from this tick on).
    Tripped,
}

/// The windowed RMS of the a-priori prediction errors, per output, and its bound (see the module
/// documentation for the equations). O(outputs) per tick, no allocation; errors in the model's
/// output unit (mm for the rig's models).
#[derive(Clone, Debug, PartialEq)]
pub struct PredictionErrorMonitor {
    ratio_max: f64,
    floor: f64,
    window: u64,
    outputs: usize,
    sum_sq: [f64; AXES],
    count: u64,
    /// Jᵢ of the last complete window (model unit); `None` before the first.
    last_rms: Option<[f64; AXES]>,
    /// Jᵢ,ref (model unit), at least the floor.
    reference: [f64; AXES],
}

impl PredictionErrorMonitor {
    /// A monitor for `outputs` outputs (at most [`AXES`]) with ratio ρ = `ratio_max`, floor and
    /// window from `config`, the floor converted to the model's unit by `per_metre` (model units
    /// per metre: 1000 for mm). The reference starts at the floor.
    pub fn new(config: &SupervisorConfig, ratio_max: f64, outputs: usize, per_metre: f64) -> Self {
        let floor = config.prediction_error_floor_mm * 1e-3 * per_metre;
        PredictionErrorMonitor {
            ratio_max,
            floor,
            window: config.prediction_error_window_ticks.max(1),
            outputs: outputs.min(AXES),
            sum_sq: [0.0; AXES],
            count: 0,
            last_rms: None,
            reference: [floor; AXES],
        }
    }

    /// Takes one tick's prediction errors (the first `outputs` of `e`); a non-finite error counts
    /// as infinite (it trips).
    pub fn push(&mut self, e: &[f64]) -> MonitorEvent {
        let n = self.window as f64;
        let mut tripped = false;
        for (i, ei) in e.iter().enumerate().take(self.outputs) {
            let sq = if ei.is_finite() {
                ei * ei
            } else {
                f64::INFINITY
            };
            self.sum_sq[i] += sq;
            let bound = self.ratio_max * self.reference[i];
            tripped |= self.sum_sq[i] > n * bound * bound;
        }
        self.count += 1;
        if tripped {
            self.restart_window();
            return MonitorEvent::Tripped;
        }
        if self.count >= self.window {
            let mut rms = [0.0; AXES];
            for (r, s) in rms.iter_mut().zip(&self.sum_sq).take(self.outputs) {
                *r = (s / n).sqrt();
            }
            self.last_rms = Some(rms);
            self.restart_window();
            return MonitorEvent::Healthy;
        }
        MonitorEvent::Running
    }

    /// The applied controller was accepted: Jᵢ,ref = max(J_floor, Jᵢ of the last complete window).
    pub fn accept(&mut self) {
        for i in 0..self.outputs {
            self.reference[i] = self.last_rms.map_or(self.floor, |r| r[i].max(self.floor));
        }
    }

    /// Forgets the windows and the reference (the law's reset).
    pub fn reset(&mut self) {
        self.restart_window();
        self.last_rms = None;
        self.reference = [self.floor; AXES];
    }

    /// Jᵢ of the last complete window (model unit), `None` before the first.
    pub fn last_rms(&self) -> Option<[f64; AXES]> {
        self.last_rms
    }

    /// Jᵢ,ref (model unit).
    pub fn reference(&self) -> [f64; AXES] {
        self.reference
    }

    fn restart_window(&mut self) {
        self.sum_sq = [0.0; AXES];
        self.count = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fallback_codes_round_trip_and_zero_is_none() {
        for r in [
            FallbackReason::ModulusMargin,
            FallbackReason::RRoot,
            FallbackReason::PredictionError,
            FallbackReason::InternalModel,
        ] {
            assert_eq!(FallbackReason::from_code(r.code()), Some(r));
        }
        assert_eq!(FallbackReason::from_code(0), None);
        assert_eq!(FallbackReason::from_code(5), None);
    }

    /// A monitor on mm with ρ = 2, floor 0.05 mm and a 4-tick window.
    fn monitor() -> PredictionErrorMonitor {
        let cfg = SupervisorConfig {
            prediction_error_floor_mm: 0.05,
            prediction_error_window_ticks: 4,
            ..SupervisorConfig::default()
        };
        PredictionErrorMonitor::new(&cfg, 2.0, 2, 1000.0)
    }

    #[test]
    fn the_window_rms_and_the_early_trip_match_the_hand_computed_sums() {
        let mut m = monitor();
        // Window 1 on y1: 0.01², 0.02², 0.03², 0.04² sum to 0.003 mm², RMS √(0.003/4) = 0.027386;
        // the bound is N (ρ J_floor)² = 4 · 0.1² = 0.04 mm². y2 stays 0.
        for (k, e) in [0.01, 0.02, 0.03].iter().enumerate() {
            assert_eq!(m.push(&[*e, 0.0]), MonitorEvent::Running, "tick {k}");
        }
        assert_eq!(m.push(&[0.04, 0.0]), MonitorEvent::Healthy);
        let rms = m.last_rms().unwrap();
        assert!((rms[0] - (0.003f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(rms[1], 0.0);
        // Accepted: the reference is the floor, since 0.027 < 0.05.
        m.accept();
        assert_eq!(m.reference(), [0.05, 0.05]);
        // Window 2 on y2: 0.1² + 0.15² = 0.0325 < 0.04, then + 0.1² = 0.0425 > 0.04: the trip comes
        // on the third tick, before the window ends.
        assert_eq!(m.push(&[0.0, 0.1]), MonitorEvent::Running);
        assert_eq!(m.push(&[0.0, 0.15]), MonitorEvent::Running);
        assert_eq!(m.push(&[0.0, 0.1]), MonitorEvent::Tripped);
        // The window restarted at the trip: four quiet ticks make a healthy window.
        for _ in 0..3 {
            assert_eq!(m.push(&[0.0, 0.0]), MonitorEvent::Running);
        }
        assert_eq!(m.push(&[0.0, 0.0]), MonitorEvent::Healthy);
    }

    #[test]
    fn a_reference_above_the_floor_scales_the_bound() {
        let mut m = monitor();
        // 0.09 mm every tick: 4 · 0.0081 = 0.0324 < 0.04, healthy; accepted, J_ref = 0.09 mm.
        for _ in 0..4 {
            m.push(&[0.09, 0.0]);
        }
        m.accept();
        assert!((m.reference()[0] - 0.09).abs() < 1e-15);
        assert_eq!(m.reference()[1], 0.05);
        // Bound on y1: 4 · (2 · 0.09)² = 0.1296 mm². 0.17 mm every tick sums to 0.1156: healthy
        // (it would trip against the floor's 0.04).
        for _ in 0..3 {
            assert_eq!(m.push(&[0.17, 0.0]), MonitorEvent::Running);
        }
        assert_eq!(m.push(&[0.17, 0.0]), MonitorEvent::Healthy);
        // Not accepted, so the reference stays 0.09: 0.19 mm sums to 0.1083 after three ticks and
        // 0.1444 > 0.1296 on the fourth.
        for _ in 0..3 {
            assert_eq!(m.push(&[0.19, 0.0]), MonitorEvent::Running);
        }
        assert_eq!(m.push(&[0.19, 0.0]), MonitorEvent::Tripped);
    }

    #[test]
    fn encoder_flicker_at_rest_cannot_trip_the_defaults_and_a_nan_does() {
        // One count q = 39.0625 µm (the rig's ×4 encoder): at rest, with u quiet, each e is at
        // most q (1 + |a1| + |a2|) ≈ 3.92 q = 0.153 mm on the paper-rig model's a's, below
        // ρ J_floor = 4 · 0.05 = 0.2 mm, so no window of such errors can reach the bound.
        let cfg = SupervisorConfig::default();
        let mut m = PredictionErrorMonitor::new(&cfg, 4.0, 2, 1000.0);
        let q = 0.0390625;
        let worst = q * (1.0 + 1.959 + 0.962);
        for k in 0..4000 {
            assert_ne!(m.push(&[worst, -worst]), MonitorEvent::Tripped, "tick {k}");
        }
        assert_eq!(m.push(&[f64::NAN, 0.0]), MonitorEvent::Tripped);
    }

    #[test]
    fn the_criterion_keys_are_checked() {
        let bad = |c: SupervisorConfig| c.validate().unwrap_err().0;
        let base = SupervisorConfig::default();
        assert_eq!(
            bad(SupervisorConfig {
                prediction_error_ratio_max: Some(1.0),
                ..base.clone()
            }),
            "supervisor.prediction_error_ratio_max"
        );
        assert_eq!(
            bad(SupervisorConfig {
                prediction_error_floor_mm: 0.0,
                ..base.clone()
            }),
            "supervisor.prediction_error_floor_mm"
        );
        assert_eq!(
            bad(SupervisorConfig {
                prediction_error_window_ticks: 0,
                ..base.clone()
            }),
            "supervisor.prediction_error_window_ticks"
        );
        let on: SupervisorConfig = toml::from_str(
            "prediction_error_ratio_max = 4.0\nprediction_error_fallback = \"last_good\"",
        )
        .unwrap();
        assert_eq!(on.prediction_error_ratio_max, Some(4.0));
        assert_eq!(
            on.prediction_error_fallback,
            PredictionErrorFallback::LastGood
        );
        assert_eq!(on.prediction_error_window_ticks, 400);
        assert!(on.validate().is_ok());
    }
}
