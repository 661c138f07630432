//! The narrow-band rejection as the viewer shows it live (issue 21): the law's estimated tones and
//! the internal model's state, beside what the wheels really do and what the rejection achieves.
//!
//! **Attenuation, live, against what.** On a simulated plant the loop thread runs a second copy
//! of the plant alongside, the *law-off twin*: the same scenario's plant, the same wheels and
//! random streams (the same seeds), every disturbance change applied to both, but 0 V on its
//! motors. Per mass i, the amplitude of its wheel's tone on the true position is measured on both
//! with a lock-in at the wheel's own angle φ(t) (the simulated wheel's, so a speed change is
//! followed exactly), exponentially weighted with time constant [`LOCK_IN_TAU_S`]:
//!
//! ```text
//! m ← m + α (x − m),  c ← c + α ((x − m) cos φ − c),  s ← s + α ((x − m) sin φ − s),
//! A = 2 √(c² + s²),   α = T / τ
//! attenuation_i = 20 · log10(A_twin / A_controlled)   [dB]
//! ```
//!
//! the live counterpart of `m{i}.attenuation_db` (a fit at the wheel's angle on `x{i}_true_m`
//! against the same scenario with the law off, `sim::rejection_metrics`). Mass i's tone is its own
//! wheel's; with its wheel off, the other wheel's. A figure is *settling* until 3 τ have passed
//! since the wheel last changed speed by more than [`SPEED_CHANGE_HZ`]. A physical rig has no
//! truth and no twin: only the law's own figures are shown.

use controller::io::{AXES, Axes, Command, RigIo, TrueState};
use controller::rejection::RejectionDiagnostics;
use sim::SimPlant;
use std::f64::consts::TAU;

/// The lock-in's time constant [s] (3 periods of the slowest tone of the 3–12 Hz range).
pub const LOCK_IN_TAU_S: f64 = 1.0;

/// A wheel speed change larger than this restarts the settling time [Hz].
pub const SPEED_CHANGE_HZ: f64 = 0.2;

/// Below this a wheel counts as stopped [Hz].
const WHEEL_STOPPED_HZ: f64 = 0.5;

/// What the viewer shows of the rejection, per mass (copied into the snapshot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RejectionView {
    /// The law's estimated tone per output [Hz] (`tone{i}_hz`; 0: no section).
    pub tone_hz: Axes,
    /// The internal model's gain per section, 0 … 1 (`im{i}_gain`).
    pub im_gain: Axes,
    /// The tracker's tone share of the in-band power per output, 0 … 1 (`tone{i}_strength`).
    pub strength: Axes,
    /// The tracker found a tone in the band.
    pub present: [bool; AXES],
    /// The true speed of the wheel whose tone mass i sees [Hz] (from the simulated wheel's
    /// angle); `None` on a physical rig or with both wheels stopped.
    pub wheel_hz: [Option<f64>; AXES],
    /// That tone's amplitude on mass i's true position with the law on [mm].
    pub tone_mm: [Option<f64>; AXES],
    /// The same on the law-off twin [mm].
    pub uncontrolled_mm: [Option<f64>; AXES],
    /// 20·log10(uncontrolled / controlled) [dB].
    pub attenuation_db: [Option<f64>; AXES],
    /// 3 τ have passed since the wheel last changed speed (the figures have settled).
    pub settled: [bool; AXES],
}

/// An exponentially weighted lock-in at a given phase (module docs).
#[derive(Debug, Clone, Copy, Default)]
struct LockIn {
    mean: f64,
    c: f64,
    s: f64,
}

impl LockIn {
    fn update(&mut self, x: f64, phase_rad: f64, alpha: f64) {
        self.mean += alpha * (x - self.mean);
        let d = x - self.mean;
        self.c += alpha * (d * phase_rad.cos() - self.c);
        self.s += alpha * (d * phase_rad.sin() - self.s);
    }

    fn amplitude(&self) -> f64 {
        2.0 * self.c.hypot(self.s)
    }
}

/// One plant's side: a lock-in per mass, and the wheels' measured speeds.
#[derive(Debug, Clone, Copy, Default)]
struct Side {
    lock: [LockIn; AXES],
    last_angle: Option<Axes>,
    wheel_hz: Axes,
}

impl Side {
    /// Takes one tick's truth; returns which wheel each mass follows (`None`: both stopped).
    fn update(&mut self, t: &TrueState, dt_s: f64, alpha: f64) -> [Option<usize>; AXES] {
        if let Some(prev) = self.last_angle {
            for (w, hz) in self.wheel_hz.iter_mut().enumerate() {
                let now = (t.wheel_angle_rad[w] - prev[w]) / dt_s / TAU;
                *hz += alpha * (now - *hz);
            }
        }
        self.last_angle = Some(t.wheel_angle_rad);
        let mut follows = [None; AXES];
        for (i, f) in follows.iter_mut().enumerate() {
            let own = self.wheel_hz[i].abs() >= WHEEL_STOPPED_HZ;
            let other = self.wheel_hz[1 - i].abs() >= WHEEL_STOPPED_HZ;
            *f = if own {
                Some(i)
            } else if other {
                Some(1 - i)
            } else {
                None
            };
            if let Some(w) = *f {
                self.lock[i].update(t.x_m[i], t.wheel_angle_rad[w], alpha);
            }
        }
        follows
    }
}

/// The live rejection figures, fed once per tick by the loop thread.
pub struct RejectionMonitor {
    /// The law-off twin (simulated plants only).
    twin: Option<Box<dyn SimPlant>>,
    on: Side,
    off: Side,
    /// The speed the settling time counts from, and the time since [Hz, s].
    anchor: [(f64, f64); AXES],
    view: RejectionView,
}

impl std::fmt::Debug for RejectionMonitor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RejectionMonitor")
            .field("twin", &self.twin.is_some())
            .field("view", &self.view)
            .finish_non_exhaustive()
    }
}

impl RejectionMonitor {
    /// A monitor; `twin` is the law-off copy of the plant (its disturbances as the plant's), or
    /// `None` on a physical rig.
    pub fn new(twin: Option<Box<dyn SimPlant>>) -> Self {
        Self {
            twin,
            on: Side::default(),
            off: Side::default(),
            anchor: [(0.0, 0.0); AXES],
            view: RejectionView::default(),
        }
    }

    /// The twin's wheels follow a disturbance change of the plant's.
    pub fn set_disturbance(&mut self, axis: usize, d: sim::config::Disturbance) {
        if let Some(t) = &mut self.twin {
            let _ = t.set_disturbance(axis, d);
        }
    }

    /// One tick: the law's report, the controlled plant's truth (`None` on a rig); steps the twin
    /// with 0 V.
    pub fn tick(&mut self, dt_s: f64, law: &RejectionDiagnostics, truth: Option<&TrueState>) {
        let alpha = (dt_s / LOCK_IN_TAU_S).min(1.0);
        let v = &mut self.view;
        v.tone_hz = law.tone_hz;
        v.im_gain = law.gain;
        v.strength = law.strength;
        v.present = law.present;
        let Some(truth) = truth else {
            v.wheel_hz = [None; AXES];
            return;
        };
        let follows = self.on.update(truth, dt_s, alpha);
        let twin_truth = self.twin.as_mut().and_then(|p| {
            p.exchange(&Command::ZERO).ok()?;
            p.true_state()
        });
        if let Some(t) = &twin_truth {
            self.off.update(t, dt_s, alpha);
        }
        for (i, follow) in follows.into_iter().enumerate() {
            let Some(w) = follow else {
                v.wheel_hz[i] = None;
                v.tone_mm[i] = None;
                v.uncontrolled_mm[i] = None;
                v.attenuation_db[i] = None;
                v.settled[i] = false;
                continue;
            };
            let hz = self.on.wheel_hz[w];
            let (anchor_hz, since_s) = &mut self.anchor[i];
            if (hz - *anchor_hz).abs() > SPEED_CHANGE_HZ {
                *anchor_hz = hz;
                *since_s = 0.0;
            } else {
                *since_s += dt_s;
            }
            v.settled[i] = *since_s >= 3.0 * LOCK_IN_TAU_S;
            v.wheel_hz[i] = Some(hz);
            let on_mm = self.on.lock[i].amplitude() * 1e3;
            v.tone_mm[i] = Some(on_mm);
            v.uncontrolled_mm[i] = twin_truth.map(|_| self.off.lock[i].amplitude() * 1e3);
            v.attenuation_db[i] = v.uncontrolled_mm[i]
                .filter(|off| *off > 0.0 && on_mm > 0.0)
                .map(|off| 20.0 * (off / on_mm).log10());
        }
    }

    /// The figures now.
    pub fn view(&self) -> RejectionView {
        self.view
    }
}

/// The frequency analysis of the design in force with the tones' internal model (the law's
/// `rejection_analysis`), for the frequency panel: made in the loop thread at most once a
/// second, never per tick.
#[derive(Debug, Clone, PartialEq)]
pub struct RejectionCurve {
    /// Session time of the analysis [s].
    pub t_s: f64,
    /// The grid [Hz].
    pub f_hz: Vec<f64>,
    /// σ_max(S) with the tones' model [dB].
    pub sigma_s_db: Vec<f64>,
    /// The tones in the model [Hz] and the attenuation of S there [dB].
    pub tones: Vec<(f64, f64)>,
    /// The largest |S| [dB] and where [Hz] (the water bed's peak; ≤ 6 dB is Landau's target).
    pub max_amplification: (f64, f64),
    /// The modulus margin ΔM with the tones' model.
    pub modulus_margin: f64,
}

impl RejectionCurve {
    /// From the law's analysis at session time `t_s`.
    pub fn new(t_s: f64, a: &controller::rejection::RejectionAnalysis) -> Self {
        Self {
            t_s,
            f_hz: a.f_hz.clone(),
            sigma_s_db: a
                .sigma_s
                .iter()
                .map(|s| 20.0 * s.max(1e-12).log10())
                .collect(),
            tones: a.tones.iter().map(|t| (t.f_hz, t.attenuation_db)).collect(),
            max_amplification: (a.max_amplification_db, a.max_amplification_f_hz),
            modulus_margin: a.modulus_margin,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lock-in reads a sine's amplitude at its own phase beside an offset and another tone.
    #[test]
    fn the_lock_in_reads_the_tone_at_its_phase_and_ignores_an_offset_and_another_tone() {
        let dt = 0.0025;
        let mut l = LockIn::default();
        let alpha = dt / LOCK_IN_TAU_S;
        for k in 0..(12.0 / dt) as usize {
            let t = k as f64 * dt;
            let phi = TAU * 6.0 * t;
            let x = 0.3 + 1.5 * (phi + 0.4).cos() + 0.8 * (TAU * 9.5 * t).sin();
            l.update(x, phi, alpha);
        }
        assert!((l.amplitude() - 1.5).abs() < 0.03, "{}", l.amplitude());
    }
}
