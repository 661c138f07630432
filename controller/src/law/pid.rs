//! One PID controller per axis, the paper's baseline (Fig. 4).

use super::{ControlLaw, DEFAULT_U_MAX_V, LawDiagnostics};
use crate::io::{AXES, Axes, Command, Sample};
use serde::{Deserialize, Serialize};

/// PID gains of one axis, in SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain Kp [V/m].
    pub kp_v_per_m: f64,
    /// Integral gain Ki [V/(m·s)].
    #[serde(default)]
    pub ki_v_per_m_s: f64,
    /// Derivative gain Kd [V·s/m].
    #[serde(default)]
    pub kd_v_s_per_m: f64,
    /// Time constant of the first-order derivative filter Tf [s] (default 2.5 ms, one tick).
    #[serde(default = "default_tf")]
    pub derivative_filter_s: f64,
    /// Anti-windup tracking time Tt [s] of the back-calculation. 0 (the default) picks
    /// Tt = √(Ti·Td), or Ti when there is no derivative action (Åström & Hägglund).
    #[serde(default)]
    pub tracking_time_s: f64,
}

fn default_tf() -> f64 {
    0.0025
}

impl PidGains {
    /// Checks the rules: gains finite and ≥ 0, Kp > 0 or Ki > 0, Tf > 0, Tt ≥ 0.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("kp_v_per_m", self.kp_v_per_m),
            ("ki_v_per_m_s", self.ki_v_per_m_s),
            ("kd_v_s_per_m", self.kd_v_s_per_m),
            ("tracking_time_s", self.tracking_time_s),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("`{name}` = {v}: must be zero or positive"));
            }
        }
        if !(self.derivative_filter_s > 0.0 && self.derivative_filter_s.is_finite()) {
            return Err(format!(
                "`derivative_filter_s` = {}: must be positive",
                self.derivative_filter_s
            ));
        }
        Ok(())
    }

    /// The tracking time actually used [s].
    pub fn effective_tracking_time_s(&self) -> f64 {
        if self.tracking_time_s > 0.0 {
            return self.tracking_time_s;
        }
        if self.ki_v_per_m_s <= 0.0 || self.kp_v_per_m <= 0.0 {
            return 0.1;
        }
        let ti = self.kp_v_per_m / self.ki_v_per_m_s;
        let td = self.kd_v_s_per_m / self.kp_v_per_m;
        if td > 0.0 { (ti * td).sqrt() } else { ti }
    }
}

/// A discrete PID on one axis at period dt:
///
/// ```text
/// e(k) = r(k) − y(k)                                                  [m]
/// D(k) = Tf/(Tf+dt) · D(k−1) + Kd/(Tf+dt) · (e(k) − e(k−1))           (filtered derivative, backward Euler)
/// v(k) = Kp e(k) + I(k) + D(k),   u(k) = sat(v(k))                    [V]
/// I(k+1) = I(k) + Ki dt e(k) + dt/Tt · (u(k) − v(k))                  (back-calculation anti-windup)
/// ```
#[derive(Clone, Debug)]
pub struct PidAxis {
    gains: PidGains,
    dt_s: f64,
    integral_v: f64,
    derivative_v: f64,
    last_error_m: Option<f64>,
}

impl PidAxis {
    /// A PID at rest.
    pub fn new(gains: PidGains, dt_s: f64) -> Self {
        PidAxis {
            gains,
            dt_s,
            integral_v: 0.0,
            derivative_v: 0.0,
            last_error_m: None,
        }
    }

    /// The gains.
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// Changes the gains, keeping the state.
    pub fn set_gains(&mut self, gains: PidGains) {
        self.gains = gains;
    }

    /// The integral term [V].
    pub fn integral_v(&self) -> f64 {
        self.integral_v
    }

    /// One step: error [m] in, (unsaturated, saturated) voltage out.
    pub fn step(&mut self, error_m: f64, u_max_v: f64) -> (f64, f64) {
        let g = self.gains;
        let dt = self.dt_s;
        let de = self.last_error_m.map_or(0.0, |l| error_m - l);
        self.last_error_m = Some(error_m);
        let tf = g.derivative_filter_s;
        self.derivative_v = tf / (tf + dt) * self.derivative_v + g.kd_v_s_per_m / (tf + dt) * de;
        let v = g.kp_v_per_m * error_m + self.integral_v + self.derivative_v;
        let v = if v.is_finite() { v } else { 0.0 };
        let u = v.clamp(-u_max_v, u_max_v);
        let tt = g.effective_tracking_time_s();
        self.integral_v += g.ki_v_per_m_s * dt * error_m + dt / tt * (u - v);
        if !self.integral_v.is_finite() {
            self.integral_v = 0.0;
        }
        (v, u)
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.integral_v = 0.0;
        self.derivative_v = 0.0;
        self.last_error_m = None;
    }
}

/// Independent PIDs on both axes.
#[derive(Clone, Debug)]
pub struct Pid {
    axes: Vec<PidAxis>,
    u_max_v: f64,
    diag: LawDiagnostics,
}

impl Pid {
    /// PIDs with the given gains per axis at period `dt_s`, rails ±9 V.
    pub fn new(gains: [PidGains; AXES], dt_s: f64) -> Result<Self, String> {
        for (i, g) in gains.iter().enumerate() {
            g.validate()
                .map_err(|e| format!("pid axis {}: {e}", i + 1))?;
        }
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(format!("pid: `dt_s` = {dt_s}: must be positive"));
        }
        Ok(Pid {
            axes: gains.iter().map(|g| PidAxis::new(*g, dt_s)).collect(),
            u_max_v: DEFAULT_U_MAX_V,
            diag: LawDiagnostics::default(),
        })
    }

    /// Sets the rail [V].
    #[must_use]
    pub fn with_u_max_v(mut self, u_max_v: f64) -> Self {
        self.u_max_v = u_max_v;
        self
    }

    /// Changes the rail [V] of a running law, keeping the state (non-positive or non-finite
    /// values are ignored).
    pub fn set_u_max_v(&mut self, u_max_v: f64) {
        if u_max_v > 0.0 && u_max_v.is_finite() {
            self.u_max_v = u_max_v;
        }
    }

    /// The rail [V].
    pub fn u_max_v(&self) -> f64 {
        self.u_max_v
    }

    /// The per-axis controllers.
    pub fn axes(&self) -> &[PidAxis] {
        &self.axes
    }

    /// Changes one axis's gains (the viewer's live tuning).
    pub fn set_gains(&mut self, axis: usize, gains: PidGains) -> Result<(), String> {
        gains.validate()?;
        if let Some(a) = self.axes.get_mut(axis) {
            a.set_gains(gains);
        }
        Ok(())
    }
}

impl ControlLaw for Pid {
    fn name(&self) -> &'static str {
        "pid"
    }

    fn step(&mut self, sample: &Sample, reference_m: &Axes) -> Command {
        let mut u = [0.0; AXES];
        for (i, ax) in self.axes.iter_mut().enumerate() {
            let (raw, sat) = ax.step(reference_m[i] - sample.y_m[i], self.u_max_v);
            self.diag.unsaturated_v[i] = raw;
            self.diag.saturated[i] = raw.abs() >= self.u_max_v;
            u[i] = sat;
        }
        Command { volts: u }
    }

    fn diagnostics(&self) -> &LawDiagnostics {
        &self.diag
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    fn reset(&mut self) {
        for a in &mut self.axes {
            a.reset();
        }
    }
}
