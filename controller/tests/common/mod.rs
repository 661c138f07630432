//! A real ARX system simulated inside the tests, speaking the `RigIo` timing contract.
#![allow(dead_code, clippy::needless_range_loop)]

use controller::arx::{ArxModel, Regressor};
use controller::io::{AXES, Command, RigIo, RigIoError, Sample};

pub const TABLE1: &str = include_str!("../../../assets/models/table1.toml");

pub fn table1() -> ArxModel {
    ArxModel::from_toml_str(TABLE1, "table1.toml").expect("table 1 parses")
}

/// An ARX plant: y(k) = θ Ψ(k) in the model's unit, reported in metres. The voltage is clamped at
/// ±`rail_v` like an output stage. Follows the contract of `controller::io`: the first exchange
/// returns sample 0 without stepping; call k hands over the command computed from sample k − 1,
/// which the plant applies from tick k on.
pub struct ArxTestPlant {
    pub model: ArxModel,
    reg: Regressor,
    pending: [f64; AXES],
    tick: u64,
    pub rail_v: f64,
    pub dt_s: f64,
    /// Output disturbance added to y [model unit], per tick.
    pub disturbance: Box<dyn FnMut(u64) -> [f64; AXES] + Send>,
}

impl ArxTestPlant {
    pub fn new(model: ArxModel) -> Self {
        let dt_s = 1.0 / model.sample_rate_hz();
        let (m, na, nb) = (model.outputs(), model.na(), model.nb());
        ArxTestPlant {
            model,
            reg: Regressor::new(m, na, nb),
            pending: [0.0; AXES],
            tick: 0,
            rail_v: 9.0,
            dt_s,
            disturbance: Box::new(|_| [0.0; AXES]),
        }
    }
}

impl RigIo for ArxTestPlant {
    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        let applied = if self.tick == 0 {
            [0.0; AXES]
        } else {
            // The command handed over at the previous call acts over [t(k-1), t(k)].
            self.pending
        };
        let mut next = [0.0; AXES];
        for i in 0..AXES {
            next[i] = command.volts[i].clamp(-self.rail_v, self.rail_v);
        }
        if self.tick > 0 {
            self.reg.push_u(&applied);
        }
        let y = self.model.predict(self.reg.psi());
        let d = (self.disturbance)(self.tick);
        let yv = [y[0] + d[0], y[1] + d[1]];
        self.reg.push_y(&[y[0], y[1]]);
        self.pending = next;
        let per_m = self.model.output_unit().per_metre();
        let s = Sample {
            tick: self.tick,
            t_s: self.tick as f64 * self.dt_s,
            y_m: [yv[0] / per_m, yv[1] / per_m],
            applied_v: applied,
            status: Default::default(),
        };
        self.tick += 1;
        Ok(s)
    }
}
