//! Narrow-band rejection metrics (issue 21, docs/rejection.md): the attenuation of each wheel's tone
//! on the true positions against the same scenario with the law off, its windows, the transient
//! after a speed step, the encoder floor, and the state of the internal model.
//!
//! **The tone's amplitude.** Over a window, each mass's true position `x{i}_true_m` is fitted by
//! least squares with the wheel's own angle θ(t) (the simulated wheel's, so a sweep or a speed
//! step is followed exactly):
//!
//! ```text
//! x(t) ≈ a cos θ(t) + b sin θ(t) + c,        amplitude A = √(a² + b²)
//! ```
//!
//! which rejects the offset, noise and the other wheel's tone (orthogonal over many periods).
//! Mass i's tone is its own wheel's; with its wheel off, the other wheel's.
//!
//! **Metrics** (every law, with a wheel on and `metrics.suppression = true`, which runs the
//! uncontrolled baseline; a mass whose true position the plant does not give, a physical rig,
//! has none):
//! * `m{i}.attenuation_db` = 20·log10(A_uncontrolled / A_controlled) over the metrics window;
//! * `m{i}.tone_amplitude_m`, `m{i}.uncontrolled_tone_amplitude_m`;
//! * `m{i}.encoder_floor_db` = 20·log10(A_uncontrolled / (q/2)), q the encoder count: a residual
//!   below half a count is invisible to the loop, so this is about the most a loop can reach;
//! * `m{i}.attenuation_min_2s_db`: the smallest attenuation over the window's consecutive 2 s
//!   windows (runs with a window of at least 4 s);
//! * `m{i}.rejection_transient_s` (wheel i on a speed step): the time from the step until every
//!   0.5 s window (sliding by 0.125 s, measured at its end) is within 3 dB of the settled
//!   attenuation, where the settled attenuation is the one over the tail (the last 40 % of the
//!   time after the step) **but at most the one-count level 20·log10(A/q)** of the new speed (A
//!   the uncontrolled tone over the tail, q the encoder count). Below one count the loop has no
//!   information: the residual there wanders by ±10 dB from one 0.5 s window to the next with the
//!   quantisation (scenario 02 at 9 Hz: M2 between 3 and 50 µm for the whole tail, with the law
//!   and with a fixed RST alike), so "within 3 dB" of a figure beyond it measures quantisation,
//!   not the transient. The cap is the issue's own convention where the encoder binds (targets
//!   within 6 dB of the half-count floor 20·log10(A/(q/2)), that is at the one-count level);
//!   `m{i}.rejection_transient_strict_s` is the same time against the uncapped tail figure.
//!
//! And from the law's own report (`[law.rejection]`): `m{i}.tone_hz` and `m{i}.im_gain` at the
//! run's end, `rejection.max_amplification_db`, `rejection.min_modulus_margin` and
//! `rejection.min_delay_margin_samples` over every analysis of the design in force (once a
//! second), and `rejection.max_input_sensitivity_db`. A pole-placement law without a rejection
//! (the paper's design, the improved set, a fixed RST) reports the same four figures of its
//! central design in force, S₀ = R₀ P₀⁻¹ A on its current θ (the estimate at that tick for a
//! self-tuning law, θ(0) for a fixed RST), so the claims table (`rig rejection`) compares like
//! with like; a PID reports none.

use crate::config::Disturbance;
use controller::arx::ArxModel;
use controller::control_loop::TickRecord;
use controller::io::AXES;
use controller::law::LawDiagnostics;
use controller::metrics::{Metrics, Window};
use controller::rejection::{RejectionAnalysis, analyse_rejection};
use nalgebra::{DMatrix, Matrix3, Vector3};

/// One analysis of the design in force: (t [s], max amplification [dB], ΔM, delay margin
/// [samples], input-sensitivity peak [dB]).
pub type DesignSample = (f64, f64, f64, Option<f64>, f64);

/// The rejection's state per tick and the periodic analyses of the design in force.
#[derive(Clone, Debug, Default)]
pub struct RejectionColumns {
    /// Section i's frequency [Hz] per tick.
    pub tone_hz: [Vec<f64>; AXES],
    /// Section i's gain per tick.
    pub gain: [Vec<f64>; AXES],
    /// (t [s], max amplification [dB], ΔM, delay margin [samples], input-sensitivity peak [dB]).
    pub analyses: Vec<DesignSample>,
    /// For a law without a rejection: its model's shape (θ(0)) and delay d, to analyse its
    /// central design in force ([`RejectionColumns::with_central`]); `None`: no such analysis.
    pub central: Option<(ArxModel, usize)>,
}

/// Ticks between analyses of the design in force (one second).
pub const ANALYSIS_EVERY_TICKS: u64 = 400;

impl RejectionColumns {
    /// Records one tick's diagnostics (nothing without a rejection).
    pub fn record(&mut self, d: &LawDiagnostics) {
        if let Some(r) = &d.rejection {
            for i in 0..AXES {
                self.tone_hz[i].push(r.tone_hz[i]);
                self.gain[i].push(r.gain[i]);
            }
        }
    }

    /// Columns that also analyse the central design of a law without a rejection: `model` is
    /// the law's model (its shape, and θ when the law reports none), `d` its delay.
    pub fn with_central(model: ArxModel, d: usize) -> Self {
        RejectionColumns {
            central: Some((model, d)),
            ..Self::default()
        }
    }

    /// Analyses the law's design once a second: with its tones' model for a law with a
    /// rejection, the central design's S₀ for the others given [`RejectionColumns::with_central`].
    pub fn analyse(&mut self, rec: &TickRecord<'_>) {
        if !rec.sample.tick.is_multiple_of(ANALYSIS_EVERY_TICKS)
            || (rec.diagnostics.rejection.is_none() && self.central.is_none())
        {
            return;
        }
        let grid = controller::freq::log_grid(0.5, controller::io::RATE_HZ, 40);
        let analysis = match rec.law.rejection_analysis(&grid) {
            Some(r) => r.ok(),
            None => self.central_analysis(rec, &grid),
        };
        if let Some(a) = analysis {
            self.analyses.push((
                rec.sample.t_s,
                a.max_amplification_db,
                a.modulus_margin,
                a.delay_margin_samples,
                a.input_sensitivity_peak_db,
            ));
        }
    }

    /// The central design in force of a law without a rejection: its RST on its current θ.
    fn central_analysis(&self, rec: &TickRecord<'_>, grid: &[f64]) -> Option<RejectionAnalysis> {
        let (model, d) = self.central.as_ref()?;
        let rst = rec.law.design_report()?.rst;
        let theta = &rec.diagnostics.theta;
        let t0 = model.theta();
        let current;
        let model = if theta.len() == t0.len() && !theta.is_empty() {
            current = ArxModel::new(
                model.outputs(),
                model.na(),
                model.nb(),
                DMatrix::from_row_slice(t0.nrows(), t0.ncols(), theta),
                model.output_unit(),
                model.sample_rate_hz(),
            )
            .ok()?;
            &current
        } else {
            model
        };
        analyse_rejection(model, &rst, *d, &[], grid).ok()
    }
}

/// What the attenuation metrics read of a run: the sample times, true positions and wheel angles
/// (borrowed from the experiment's columns, which depend on this module, not the other way).
#[derive(Clone, Copy, Debug)]
pub struct TonePositions<'a> {
    /// Sample times [s].
    pub t_s: &'a [f64],
    /// True positions [m] per mass.
    pub x_true_m: [&'a [f64]; AXES],
    /// The wheels' angles [rad].
    pub wheel_rad: [&'a [f64]; AXES],
}

/// The amplitude of the component of `x` at the angle `theta` (module docs); `None` with fewer
/// than 3 finite samples or a singular fit (a wheel standing still).
pub fn tone_amplitude(x: &[f64], theta: &[f64]) -> Option<f64> {
    let mut ata = Matrix3::<f64>::zeros();
    let mut aty = Vector3::<f64>::zeros();
    let mut n = 0;
    for (xv, th) in x.iter().zip(theta) {
        if !(xv.is_finite() && th.is_finite()) {
            continue;
        }
        let row = Vector3::new(th.cos(), th.sin(), 1.0);
        ata += row * row.transpose();
        aty += row * *xv;
        n += 1;
    }
    if n < 3 {
        return None;
    }
    // A wheel that hardly turns gives a near-singular fit.
    if ata.determinant().abs() < 1e-9 * (n as f64).powi(3) {
        return None;
    }
    let s = ata.lu().solve(&aty)?;
    let a = s[0].hypot(s[1]);
    a.is_finite().then_some(a)
}

fn is_wheel(d: &Disturbance) -> bool {
    matches!(
        d,
        Disturbance::Wheel { .. }
            | Disturbance::WheelAndForce { .. }
            | Disturbance::WheelStep { .. }
            | Disturbance::WheelChirp { .. }
            | Disturbance::RandomWheel { .. }
    )
}

/// Which wheel's angle mass i's tone follows: its own, or the other one when its own is off.
pub fn tone_wheel(i: usize, disturbances: &[Disturbance; AXES]) -> Option<usize> {
    if is_wheel(&disturbances[i]) {
        Some(i)
    } else {
        (0..AXES).find(|&j| is_wheel(&disturbances[j]))
    }
}

fn attenuation(
    ctl: &TonePositions<'_>,
    base: &TonePositions<'_>,
    i: usize,
    w: usize,
    lo_s: f64,
    hi_s: f64,
) -> Option<(f64, f64, f64)> {
    let win = Window {
        start_s: lo_s,
        end_s: Some(hi_s),
    };
    let rc = win.range(ctl.t_s);
    let rb = win.range(base.t_s);
    let ac = tone_amplitude(&ctl.x_true_m[i][rc.clone()], &ctl.wheel_rad[w][rc])?;
    let ab = tone_amplitude(&base.x_true_m[i][rb.clone()], &base.wheel_rad[w][rb])?;
    (ac > 0.0).then(|| (20.0 * (ab / ac).log10(), ac, ab))
}

/// The attenuation metrics of a run `ctl` against its uncontrolled baseline `base` (module docs),
/// with the encoder counts `q_m` [m] per axis.
pub fn attenuation_metrics(
    ctl: &TonePositions<'_>,
    base: &TonePositions<'_>,
    window: Window,
    disturbances: &[Disturbance; AXES],
    q_m: [f64; AXES],
) -> Metrics {
    let mut m = Metrics::new();
    let end = ctl.t_s.last().copied().unwrap_or(0.0) + 1e-9;
    let hi = window.end_s.unwrap_or(end).min(end);
    let lo = window.start_s;
    for i in 0..AXES {
        let Some(w) = tone_wheel(i, disturbances) else {
            continue;
        };
        let k = |n: &str| format!("m{}.{n}", i + 1);
        if let Some((db, ac, ab)) = attenuation(ctl, base, i, w, lo, hi) {
            m.insert(k("attenuation_db"), db);
            m.insert(k("tone_amplitude_m"), ac);
            m.insert(k("uncontrolled_tone_amplitude_m"), ab);
            if q_m[i] > 0.0 {
                m.insert(k("encoder_floor_db"), 20.0 * (ab / (0.5 * q_m[i])).log10());
            }
        }
        if hi - lo >= 4.0 - 1e-9 {
            let mut worst = f64::INFINITY;
            let mut t = lo;
            while t + 2.0 <= hi + 1e-9 {
                if let Some((db, _, _)) = attenuation(ctl, base, i, w, t, t + 2.0) {
                    worst = worst.min(db);
                }
                t += 2.0;
            }
            if worst.is_finite() {
                m.insert(k("attenuation_min_2s_db"), worst);
            }
        }
        if let Disturbance::WheelStep { at_s, .. } = disturbances[w] {
            if let Some(tr) = transient_s(ctl, base, i, w, at_s, end, q_m[i]) {
                m.insert(k("rejection_transient_s"), tr);
            }
            if let Some(tr) = transient_s(ctl, base, i, w, at_s, end, 0.0) {
                m.insert(k("rejection_transient_strict_s"), tr);
            }
        }
    }
    m
}

/// The transient after a speed step at `at_s` (module docs), with the settled figure capped at
/// the one-count level of the encoder count `q_m` [m] (0: uncapped, the strict figure); `None`
/// when the run ends too soon after the step (under 4 s) or never settles.
#[allow(clippy::too_many_arguments)]
fn transient_s(
    ctl: &TonePositions<'_>,
    base: &TonePositions<'_>,
    i: usize,
    w: usize,
    at_s: f64,
    end_s: f64,
    q_m: f64,
) -> Option<f64> {
    const LEN_S: f64 = 0.5;
    const STEP_S: f64 = 0.125;
    if end_s - at_s < 4.0 {
        return None;
    }
    let tail = end_s - 0.4 * (end_s - at_s);
    let (tail_db, _, ab) = attenuation(ctl, base, i, w, tail, end_s)?;
    let fin = if q_m > 0.0 {
        tail_db.min(20.0 * (ab / q_m).log10())
    } else {
        tail_db
    };
    let mut windows = Vec::new();
    let mut t = at_s;
    while t + LEN_S <= end_s {
        windows.push((
            t + LEN_S,
            attenuation(ctl, base, i, w, t, t + LEN_S).map(|a| a.0),
        ));
        t += STEP_S;
    }
    // The first window end after which every window is within 3 dB of the final figure.
    let mut back = None;
    for (end, a) in windows.iter().rev() {
        match a {
            Some(db) if *db >= fin - 3.0 => back = Some(*end),
            _ => break,
        }
    }
    back.map(|b| (b - at_s).max(0.0))
}

/// The rejection's own figures at the run's end and over its analyses (module docs).
pub fn design_metrics(r: &RejectionColumns) -> Metrics {
    let mut m = Metrics::new();
    for i in 0..AXES {
        if let Some(f) = r.tone_hz[i].last() {
            m.insert(format!("m{}.tone_hz", i + 1), *f);
        }
        if let Some(g) = r.gain[i].last() {
            m.insert(format!("m{}.im_gain", i + 1), *g);
        }
    }
    if !r.analyses.is_empty() {
        let fold = |f: fn(&DesignSample) -> f64, max: bool| {
            r.analyses.iter().map(f).fold(
                if max {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                },
                |a, x| if max { a.max(x) } else { a.min(x) },
            )
        };
        m.insert("rejection.max_amplification_db".into(), fold(|a| a.1, true));
        m.insert("rejection.min_modulus_margin".into(), fold(|a| a.2, false));
        m.insert(
            "rejection.max_input_sensitivity_db".into(),
            fold(|a| a.4, true),
        );
        let dm = r
            .analyses
            .iter()
            .filter_map(|a| a.3)
            .fold(f64::INFINITY, f64::min);
        if dm.is_finite() {
            m.insert("rejection.min_delay_margin_samples".into(), dm);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_fit_on_the_wheel_angle_finds_a_sweeping_tone_beside_another() {
        // A chirp 3 → 12 Hz of 1.5 mm on its own angle, plus 2 mm at a constant 20 Hz (outside the
        // sweep) and an offset.
        let n = 8000;
        let dt = 0.0025;
        let mut th = 0.0;
        let (mut x, mut a) = (Vec::new(), Vec::new());
        for k in 0..n {
            let t = k as f64 * dt;
            th += 2.0 * PI * (3.0 + 9.0 * t / 20.0) * dt;
            a.push(th);
            x.push(1.5e-3 * (th + 0.4).sin() + 2e-3 * (2.0 * PI * 20.0 * t).cos() + 0.01);
        }
        let amp = tone_amplitude(&x, &a).unwrap();
        assert!((amp - 1.5e-3).abs() < 2e-5, "{amp}");
        assert!(tone_amplitude(&x, &vec![0.3; n]).is_none());
    }

    /// A 6 → 9 Hz step at 10 s; the controlled residual decays as 0.3·A·e^{−(t−10)/τ} on top of
    /// a floor of 10⁻⁴·A, with τ = 0.25 s, and the encoder count q = A/100 (one count at 40 dB).
    /// Analytically: the capped settled figure is 40 dB, so the residual must reach
    /// A·10^(−37/20) = 0.0141·A; a 0.5 s window's mean of the decay, 0.1297·A·e^{−t₀/τ}, gets there
    /// for t₀ ≥ 0.558 s, that is the window [0.625, 1.125] s on the 0.125 s grid: 1.125 s. The
    /// strict figure (80 dB, the 10⁻⁴ floor) needs e^{−t₀/τ} ≤ 3.2·10⁻⁴: t₀ ≈ 2.0 s, 2.5 s.
    #[test]
    fn the_transient_is_the_analytic_decay_time_to_the_one_count_level() {
        let (n, dt, at, tau, a) = (8000, 0.0025, 10.0, 0.25, 1e-3);
        let (mut t_s, mut th, mut xb, mut xc) = (vec![], vec![], vec![], vec![]);
        let mut angle = 0.0;
        for k in 0..n {
            let t = k as f64 * dt;
            angle += 2.0 * PI * if t < at { 6.0 } else { 9.0 } * dt;
            let r = if t < at {
                1e-4
            } else {
                0.3 * (-(t - at) / tau).exp() + 1e-4
            };
            t_s.push(t);
            th.push(angle);
            xb.push(a * angle.cos());
            xc.push(r * a * (angle + 0.7).cos());
        }
        let ctl = TonePositions {
            t_s: &t_s,
            x_true_m: [&xc, &xc],
            wheel_rad: [&th, &th],
        };
        let base = TonePositions {
            t_s: &t_s,
            x_true_m: [&xb, &xb],
            wheel_rad: [&th, &th],
        };
        let step = Disturbance::WheelStep {
            speed_hz: 6.0,
            to_hz: 9.0,
            at_s: at,
        };
        let m = attenuation_metrics(
            &ctl,
            &base,
            Window {
                start_s: 5.0,
                end_s: None,
            },
            &[step, step],
            [a / 100.0; AXES],
        );
        let tr = m["m1.rejection_transient_s"];
        assert!(
            (tr - 1.125).abs() <= 0.125 + 1e-9,
            "capped transient {tr} s"
        );
        let strict = m["m1.rejection_transient_strict_s"];
        assert!(
            (strict - 2.5).abs() <= 0.25 + 1e-9,
            "strict transient {strict} s"
        );
        // The attenuation over the tail is the 80 dB of the floor.
        let (db, _, _) = attenuation(&ctl, &base, 0, 0, 16.0, 20.0).unwrap();
        assert!((db - 80.0).abs() < 0.1, "{db}");
    }
}
