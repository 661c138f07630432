//! Helpers shared by the integration tests.
#![allow(dead_code)]

use controller::io::TrueState;
use controller::signal::Prbs;
use controller::{Command, Sample};
use sim::{InitialState, PlantConfig, PlantKind, RigParams, SensorConfig, SimPlant};

/// Ticks in 10 s at 400 Hz.
pub const TEN_S: usize = 4000;

pub fn paper() -> RigParams {
    RigParams::paper().expect("the paper preset is valid")
}

/// The paper preset with overrides from TOML text.
pub fn paper_with(overrides: &str) -> RigParams {
    let t: toml::Table = toml::from_str(overrides).expect("test overrides parse");
    paper()
        .with_overrides(&t)
        .expect("test overrides are valid")
}

pub fn plant(kind: PlantKind, params: &RigParams, sensors: SensorConfig) -> Box<dyn SimPlant> {
    PlantConfig::new(kind)
        .with_sensors(sensors)
        .build(params)
        .expect("plant builds")
}

/// One tick's record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tick {
    pub sample: Sample,
    pub truth: TrueState,
}

/// Runs `n` ticks from `init`, handing over `command(k)` at call k.
pub fn run(
    plant: &mut dyn SimPlant,
    init: InitialState,
    n: usize,
    mut command: impl FnMut(usize, &Sample) -> Command,
) -> Vec<Tick> {
    plant.reset(&init);
    let mut out = Vec::with_capacity(n);
    let mut cmd = Command::ZERO;
    for k in 0..n {
        let sample = plant.exchange(&cmd).expect("exchange");
        let truth = plant.true_state().expect("simulated plants have a truth");
        cmd = command(k, &sample);
        out.push(Tick { sample, truth });
    }
    out
}

/// A ±amplitude PRBS on both motors (seeds 1 and 2), clocked every `clock` ticks.
pub fn prbs_commands(amplitude: f64, clock: u32) -> impl FnMut(usize, &Sample) -> Command {
    let mut p1 = Prbs::new(amplitude, clock, 1);
    let mut p2 = Prbs::new(amplitude, clock, 2);
    move |_, _| Command {
        volts: [p1.next_value(), p2.next_value()],
    }
}

/// True position of axis `i` over a run [m].
pub fn x(trace: &[Tick], i: usize) -> Vec<f64> {
    trace.iter().map(|t| t.truth.x_m[i]).collect()
}

/// Amplitude and phase of the component at `omega` [rad/s] of a signal sampled every `dt` from
/// `t0` (lock-in over whole samples; use whole periods).
pub fn lock_in(y: &[f64], dt: f64, omega: f64) -> f64 {
    let (mut c, mut s) = (0.0, 0.0);
    for (k, v) in y.iter().enumerate() {
        let t = k as f64 * dt;
        c += v * (omega * t).cos();
        s += v * (omega * t).sin();
    }
    2.0 * (c * c + s * s).sqrt() / y.len() as f64
}

/// Amplitude of the component of `y` that follows the phase `theta` (one angle per sample):
/// `2·|Σ y e^{−jθ}| / N`. With the wheel's own angle as `theta`, this is exact in frequency even
/// when the wheel runs a little off its set speed.
pub fn lock_in_phase(y: &[f64], theta: &[f64]) -> f64 {
    let (mut c, mut s) = (0.0, 0.0);
    for (v, th) in y.iter().zip(theta) {
        c += v * th.cos();
        s += v * th.sin();
    }
    2.0 * (c * c + s * s).sqrt() / y.len() as f64
}
