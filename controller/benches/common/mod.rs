//! Test data of the tick bench and the `tick_profile` example: Table 1 (or a plant near it)
//! under a ±2 V PRBS, as the self-tuning law sees it.

use controller::arx::ArxModel;
use controller::io::Sample;
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use controller::rejection::{Rejecting, RejectionConfig};
use controller::signal::Prbs;

/// Table 1, the paper's ARX model.
pub const TABLE1: &str = include_str!("../../../assets/models/table1.toml");

/// The ARX model the paper scenarios' laws start from (`assets/models/paper-rig.toml`, the rapier
/// rig identified): a stable plant whose pole placement is stable.
#[allow(dead_code)]
pub const PAPER_RIG: &str = include_str!("../../../assets/models/paper-rig.toml");

/// `n` samples from `model` under PRBS. With `perturb`, the plant differs from the model (two
/// a-coefficients scaled by 0.99) so the estimators keep leaving their dead zone and the law
/// redesigns on most ticks; without it the model predicts the data exactly (no redesign).
pub fn samples(model: &ArxModel, perturb: bool, n: usize) -> Vec<Sample> {
    let mut plant = model.clone();
    if perturb {
        let mut theta = model.theta().clone();
        theta[(0, 1)] *= 0.99;
        theta[(1, 3)] *= 0.99;
        plant.set_theta(theta).expect("finite");
    }
    let mut p1 = Prbs::new(2.0, 10, 1);
    let mut p2 = Prbs::new(2.0, 10, 2);
    let u: Vec<Vec<f64>> = (0..n)
        .map(|_| vec![p1.next_value(), p2.next_value()])
        .collect();
    let y = plant.simulate(&u);
    (0..n)
        .map(|k| Sample {
            tick: k as u64,
            t_s: k as f64 * 0.0025,
            y_m: [y[k][0] * 1e-3, y[k][1] * 1e-3],
            applied_v: if k > 0 {
                [u[k - 1][0], u[k - 1][1]]
            } else {
                [0.0; 2]
            },
            status: Default::default(),
        })
        .collect()
}

/// `n` samples of `law` in closed loop with `model` as the plant (each output's own input gain 10 %
/// larger than the model's), a ±0.5 V PRBS added to the command (so the estimators keep
/// learning) and a tone on each output equation: `amp_mm[i]`·sin(2π `f_hz[i]` t) [mm]. The timing
/// contract of `controller::io`: the command computed from sample k is applied over
/// [t(k+1), t(k+2)]. Replayed through a fresh (or reset) copy of the same law, these samples give
/// that law the same closed loop again, command for command.
#[allow(dead_code)]
pub fn closed_loop_samples(
    model: &ArxModel,
    law: &mut dyn ControlLaw,
    amp_mm: [f64; 2],
    f_hz: [f64; 2],
    n: usize,
) -> Vec<Sample> {
    let mut plant = model.clone();
    let mut th = model.theta().clone();
    // Each output's own b-coefficients 10 % larger than the model's: the plant stays stable
    // (scaling an a-coefficient of a lightly damped mode can split its pair of poles across
    // the unit circle).
    let (m, na, nb) = (model.outputs(), model.na(), model.nb());
    for i in 0..m {
        for l in 0..nb {
            th[(i, m * na + i * nb + l)] *= 1.1;
        }
    }
    plant.set_theta(th).expect("finite");
    let mut reg = controller::arx::Regressor::new(m, na, nb);
    let mut cmds = [[0.0f64; 2]; 2];
    let mut p1 = Prbs::new(0.5, 10, 1);
    let mut p2 = Prbs::new(0.5, 10, 2);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * 0.0025;
        let applied = [
            (cmds[1][0] + p1.next_value()).clamp(-9.0, 9.0),
            (cmds[1][1] + p2.next_value()).clamp(-9.0, 9.0),
        ];
        if k > 0 {
            reg.push_u(&applied);
        }
        let mut y = [0.0; 2];
        let pred = plant.predict(reg.psi());
        for i in 0..2 {
            y[i] = pred[i] + amp_mm[i] * (2.0 * std::f64::consts::PI * f_hz[i] * t).sin();
        }
        reg.push_y(&y);
        let sample = Sample {
            tick: k as u64,
            t_s: t,
            y_m: [y[0] * 1e-3, y[1] * 1e-3],
            applied_v: if k > 0 { applied } else { [0.0; 2] },
            status: Default::default(),
        };
        cmds[1] = cmds[0];
        cmds[0] = law.step(&sample, &[0.0; 2]).volts;
        out.push(sample);
    }
    out
}

/// The tones of [`tone_samples`] on the two output equations [mm] and [Hz].
pub const TONE_MM: [f64; 2] = [0.5, 0.3];
/// See [`TONE_MM`].
pub const TONE_HZ: [f64; 2] = [7.0, 5.0];

/// Scenario rejection/02's central law, on whatever model it is given: the paper's estimator
/// bounded for a rig with wheels (projection, leakage, the sensor dead zone: the paper's plain
/// estimator drifts away on a tone it cannot model), ωn 100 rad/s, the roll-off; the redesign
/// rule's κ as given.
#[allow(dead_code)]
pub fn tone_config(redesign_threshold: f64) -> SelfTuningConfig {
    let mut cfg = SelfTuningConfig {
        redesign_threshold,
        roll_off: true,
        ..Default::default()
    };
    cfg.estimator = toml::from_str(
        r#"
kind = "constant_trace_dead_zone"
c1 = 0.001
c2 = 0.0
a_bar = 1.0
delta = 0.0001
p0 = 0.1
dead_zone = { quantisation_mm = 0.0393, noise_std_mm = 0.0, k = 4.0 }
projection = { a_rel = 0.3, b_min = -0.02, b_max = 0.04, own_b_min = 0.0005 }
leakage = 1e-5
"#,
    )
    .expect("estimator");
    for p in &mut cfg.design.poles {
        p.wn_rad_per_s = 100.0;
    }
    cfg
}

/// The self-tuning law `cfg` on `model` with the narrow-band rejection around it (tones
/// estimated, every default), as scenario rejection/02 builds it.
#[allow(dead_code)]
pub fn rejecting(model: &ArxModel, cfg: SelfTuningConfig) -> Rejecting {
    let st = SelfTuning::new(model.clone(), cfg).expect("law");
    Rejecting::new(
        Box::new(st),
        RejectionConfig::adaptive(),
        (model.outputs(), model.na(), model.nb()),
        2,
        controller::io::TICK_S,
        1000.0,
        9.0,
    )
    .expect("rejection")
}

/// `n` samples of `law`'s closed loop on `model` with [`TONE_MM`] at [`TONE_HZ`]
/// ([`closed_loop_samples`]).
#[allow(dead_code)]
pub fn tone_samples(model: &ArxModel, law: &mut dyn ControlLaw, n: usize) -> Vec<Sample> {
    closed_loop_samples(model, law, TONE_MM, TONE_HZ, n)
}
