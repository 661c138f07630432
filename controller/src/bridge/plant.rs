//! Deterministic plants for the rig side to drive: what the emulator and the bridge tests put
//! behind [`super::rig_side::RigSide`]. Pure (no I/O, no clock): stepped by ticks.

use crate::arx::{ArxModel, Regressor};

/// A plant the rig side can drive: encoder counts out, voltages in, one tick at a time.
/// The emulator of the `rig` binary implements it on the rapier scene.
pub trait EmulatedPlant: Send {
    /// The encoder counts now (zero where the plant started, positive up).
    fn counts(&self) -> [i32; 2];
    /// Advances one tick of `dt_s` [s] with `volts` [V] applied over it (zero-order hold).
    fn step(&mut self, volts: [f64; 2], dt_s: f64);
}

/// An ARX model as a plant: y(k) = θ Ψ(k), outputs quantised to encoder counts.
#[derive(Clone, Debug)]
pub struct ArxPlant {
    model: ArxModel,
    regressor: Regressor,
    y_model: Vec<f64>,
    m_per_count: f64,
}

impl ArxPlant {
    /// The model at rest; `m_per_count` [m] is the encoder resolution (see
    /// [`super::rig_side::RigConfig::m_per_count`]). The model's output unit is respected.
    pub fn new(model: ArxModel, m_per_count: f64) -> Self {
        let m = model.outputs();
        ArxPlant {
            regressor: Regressor::new(m, model.na(), model.nb()),
            y_model: vec![0.0; m],
            m_per_count,
            model,
        }
    }

    /// The true outputs [m] (before the encoder's quantisation).
    pub fn y_m(&self) -> [f64; 2] {
        let per_metre = self.model.output_unit().per_metre();
        [0, 1].map(|i| self.y_model.get(i).copied().unwrap_or(0.0) / per_metre)
    }
}

impl EmulatedPlant for ArxPlant {
    fn counts(&self) -> [i32; 2] {
        self.y_m().map(|y| to_counts(y, self.m_per_count))
    }

    fn step(&mut self, volts: [f64; 2], _dt_s: f64) {
        self.regressor.push_u(&volts);
        let y = self.model.predict(self.regressor.psi());
        self.y_model = y.iter().copied().collect();
        self.regressor.push_y(&self.y_model);
    }
}

/// Two integrators: velocity = `gain_m_per_s_per_v` · volts. The simplest plant a loop can
/// hold still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntegratorPlant {
    /// Velocity per volt [m/s/V].
    pub gain_m_per_s_per_v: f64,
    /// Encoder resolution [m].
    pub m_per_count: f64,
    /// Positions [m].
    pub x_m: [f64; 2],
}

impl EmulatedPlant for IntegratorPlant {
    fn counts(&self) -> [i32; 2] {
        self.x_m.map(|x| to_counts(x, self.m_per_count))
    }

    fn step(&mut self, volts: [f64; 2], dt_s: f64) {
        for (x, v) in self.x_m.iter_mut().zip(volts) {
            *x += self.gain_m_per_s_per_v * v * dt_s;
        }
    }
}

fn to_counts(y_m: f64, m_per_count: f64) -> i32 {
    if m_per_count.is_nan() || m_per_count <= 0.0 || !y_m.is_finite() {
        return 0;
    }
    (y_m / m_per_count)
        .round()
        .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}
