//! [`ArxPlant`]: an ARX model (the paper's Table 1, or any model file) run as a plant.
//!
//! At call k the plant shifts in u(k − 1), the voltage applied over the tick that just ended, and
//! returns `y(k) = θ Ψ(k)` (eq. 3–4) converted from the model's unit (millimetres for Table 1) to
//! metres. The model has no force input, so a disturbance force d on mass i enters as the
//! equivalent voltage d / g_i on input i, with g_i the rig's motor force constant: exact for a
//! plant whose input is a force source, an approximation otherwise. The same encoders, noise and
//! DAC apply when the configuration asks for them. The "true" state is the model's output; its
//! velocity is the backward difference (y(k) − y(k − 1))/T.

use crate::config::{ConfigError, Disturbance, PlantConfig, PlantKind};
use crate::params::{MAX_WHEEL_SPEED_HZ, RigParams};
use crate::plant::{Begin, Core, Disturbers, InitialState, KinematicWheel, Pose, SimPlant};
use controller::arx::{ArxModel, Regressor};
use controller::io::TrueState;
use controller::{AXES, Axes, Command, RigIo, RigIoError, Sample};
use nalgebra::DVector;

/// An ARX model as a plant (module docs). Implements [`RigIo`] and [`SimPlant`].
#[derive(Clone, Debug)]
pub struct ArxPlant {
    params: RigParams,
    model: ArxModel,
    per_metre: f64,
    core: Core,
    dist: Disturbers,
    wheels: [KinematicWheel; AXES],
    reg: Regressor,
    y_model: DVector<f64>,
    y_prev_model: DVector<f64>,
    u_buf: [f64; AXES],
    last_force_n: Axes,
    force_constant_n_per_v: Axes,
    equilibrium_m: Axes,
}

impl ArxPlant {
    /// The plant at rest. The model must have two outputs and a sample rate of 400 Hz (the rig's
    /// tick). `params` supply the sensors, the DAC, the wheels and the force constants for the
    /// disturbance.
    pub fn new(
        model: ArxModel,
        params: &RigParams,
        cfg: &PlantConfig,
    ) -> Result<Self, ConfigError> {
        params.validate()?;
        let mut cfg = cfg.clone();
        cfg.kind = PlantKind::Arx;
        cfg.arx_model = None;
        cfg.validate()?;
        if model.outputs() != AXES {
            return Err(ConfigError::Inconsistent(format!(
                "the ARX plant needs a model with {AXES} outputs, this one has {}",
                model.outputs()
            )));
        }
        let rate = 1.0 / crate::plant::TICK_S;
        if (model.sample_rate_hz() - rate).abs() > 1e-9 * rate {
            return Err(ConfigError::Inconsistent(format!(
                "the ARX model is sampled at {} Hz; the rig ticks at {rate} Hz",
                model.sample_rate_hz()
            )));
        }
        let reg = Regressor::new(AXES, model.na(), model.nb());
        Ok(ArxPlant {
            per_metre: model.output_unit().per_metre(),
            core: Core::new(params, &cfg),
            dist: Disturbers::new(&cfg, MAX_WHEEL_SPEED_HZ, "the parameter limit")?,
            wheels: [
                KinematicWheel::new(params, 0),
                KinematicWheel::new(params, 1),
            ],
            reg,
            y_model: DVector::zeros(AXES),
            y_prev_model: DVector::zeros(AXES),
            u_buf: [0.0; AXES],
            last_force_n: [0.0; AXES],
            force_constant_n_per_v: [
                params.force_constant_n_per_v(0),
                params.force_constant_n_per_v(1),
            ],
            equilibrium_m: params.equilibrium_m(),
            params: params.clone(),
            model,
        })
    }

    /// The model the plant runs.
    pub fn model(&self) -> &ArxModel {
        &self.model
    }

    fn x_m(&self) -> Axes {
        [
            self.y_model[0] / self.per_metre,
            self.y_model[1] / self.per_metre,
        ]
    }

    fn step(&mut self, applied_v: Axes) {
        for axis in 0..AXES {
            let (target, f_rand) = self.dist.axes[axis].next_tick(self.core.dt_s);
            let f_wheel = self.wheels[axis].advance(target, self.core.dt_s);
            self.last_force_n[axis] = f_wheel + f_rand;
            self.u_buf[axis] =
                applied_v[axis] + self.last_force_n[axis] / self.force_constant_n_per_v[axis];
        }
        self.reg.push_u(&self.u_buf);
        self.y_prev_model.copy_from(&self.y_model);
        self.model.theta().mul_to(self.reg.psi(), &mut self.y_model);
        let y = [self.y_model[0], self.y_model[1]];
        self.reg.push_y(&y);
    }
}

impl RigIo for ArxPlant {
    fn dt_s(&self) -> f64 {
        self.core.dt_s
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        let applied = match self.core.begin(command) {
            Begin::First => [0.0; AXES],
            Begin::Step(v) => {
                self.step(v);
                self.core.tick += 1;
                v
            }
        };
        let x = self.x_m();
        self.core.sample(x, applied, [false; AXES])
    }

    fn true_state(&self) -> Option<TrueState> {
        let dt = self.core.dt_s;
        Some(TrueState {
            x_m: self.x_m(),
            v_m_per_s: [
                (self.y_model[0] - self.y_prev_model[0]) / self.per_metre / dt,
                (self.y_model[1] - self.y_prev_model[1]) / self.per_metre / dt,
            ],
            wheel_angle_rad: [self.wheels[0].angle_rad, self.wheels[1].angle_rad],
            disturbance_n: self.last_force_n,
        })
    }
}

impl SimPlant for ArxPlant {
    fn set_external_hold(&mut self, on: bool) {
        self.core.external_hold = on;
    }

    fn kind(&self) -> PlantKind {
        PlantKind::Arx
    }

    fn params(&self) -> &RigParams {
        &self.params
    }

    fn tick(&self) -> u64 {
        self.core.tick
    }

    /// Starts from `initial`: the past outputs are set to y(0) = x₀ and y(−1) = x₀ − v₀·T, the
    /// past inputs to 0.
    fn reset(&mut self, initial: &InitialState) {
        self.core.reset();
        self.dist.restart();
        for w in &mut self.wheels {
            w.reset();
        }
        self.reg.clear();
        let dt = self.core.dt_s;
        let y0: Vec<f64> = (0..AXES).map(|i| initial.x_m[i] * self.per_metre).collect();
        let ym1: Vec<f64> = (0..AXES)
            .map(|i| (initial.x_m[i] - initial.v_m_per_s[i] * dt) * self.per_metre)
            .collect();
        for _ in 0..self.model.na() {
            self.reg.push_y(&ym1);
        }
        self.reg.push_y(&y0);
        self.y_model = DVector::from_vec(y0);
        self.y_prev_model = DVector::from_vec(ym1);
        self.last_force_n = [0.0; AXES];
    }

    fn set_disturbance(&mut self, axis: usize, d: Disturbance) -> Result<(), ConfigError> {
        self.dist.set(axis, d)
    }

    fn disturbance(&self, axis: usize) -> Disturbance {
        self.dist.get(axis)
    }

    fn pose(&self) -> Pose {
        let t_s = self.core.tick as f64 * self.core.dt_s;
        crate::plant::reference_pose(
            &self.params,
            self.equilibrium_m,
            t_s,
            self.x_m(),
            &self.wheels,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SensorConfig;

    const TABLE1: &str = include_str!("../../assets/models/table1.toml");

    #[test]
    fn reproduces_the_model_recursion_in_metres() {
        let model = ArxModel::from_toml_str(TABLE1, "table1.toml").unwrap();
        let p = RigParams::paper().unwrap();
        let cfg = PlantConfig::new(PlantKind::Arx).with_sensors(SensorConfig::IDEAL);
        let mut plant = ArxPlant::new(model.clone(), &p, &cfg).unwrap();
        let u: Vec<Vec<f64>> = (0..300)
            .map(|k| {
                vec![
                    if (k / 20) % 2 == 0 { 5.0 } else { -5.0 },
                    (k as f64 * 0.05).sin(),
                ]
            })
            .collect();
        // ArxModel::simulate: y(k) from u(0..k-1). The plant applies call k-1's command over tick k.
        let want = model.simulate(&u);
        let mut got = Vec::new();
        for k in 0..u.len() {
            let s = plant
                .exchange(&Command {
                    volts: [u[k][0], u[k][1]],
                })
                .unwrap();
            got.push(s.y_m);
        }
        for k in 0..u.len() {
            for i in 0..2 {
                assert!((got[k][i] * 1000.0 - want[k][i]).abs() < 1e-12, "k {k}");
            }
        }
    }

    #[test]
    fn rejects_models_that_do_not_fit_the_rig() {
        let p = RigParams::paper().unwrap();
        let cfg = PlantConfig::new(PlantKind::Arx);
        let text = TABLE1.replace("sample_rate_hz = 400.0", "sample_rate_hz = 100.0");
        let model = ArxModel::from_toml_str(&text, "m").unwrap();
        let e = ArxPlant::new(model, &p, &cfg).unwrap_err().to_string();
        assert!(e.contains("100"), "{e}");
    }
}
