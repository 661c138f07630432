use controller::arx::{Regressor, pole_decay_per_s, pole_frequency_hz};
use controller::estimator::BatchLeastSquares;
use controller::poly::Poly;
use controller::signal::Prbs;
use controller::{Command, RigIo};
use nalgebra::DVector;
use sim::*;

fn identify(plant: &mut dyn SimPlant, clock: u32, n: usize, skip: usize) -> [(f64, f64); 2] {
    plant.reset_to_rest();
    let mut p1 = Prbs::new(5.0, clock, 11);
    let mut p2 = Prbs::new(5.0, clock, 12);
    let mut reg = Regressor::new(2, 2, 2);
    let mut ls = [BatchLeastSquares::new(8), BatchLeastSquares::new(8)];
    let mut cmd = Command::ZERO;
    for k in 0..n {
        let s = plant.exchange(&cmd).unwrap();
        cmd = Command {
            volts: [p1.next_value(), p2.next_value()],
        };
        let y = [s.y_m[0] * 1000.0, s.y_m[1] * 1000.0];
        if k > 0 {
            reg.push_u(&s.applied_v);
        }
        if k >= skip {
            for i in 0..2 {
                ls[i].push(reg.psi(), y[i]);
            }
        }
        reg.push_y(&y);
    }
    let mut out = [(0.0, 0.0); 2];
    for i in 0..2 {
        let th: DVector<f64> = ls[i].solve().unwrap().clone();
        let (a1, a2) = if i == 0 {
            (th[0], th[1])
        } else {
            (th[2], th[3])
        };
        let r = Poly(vec![1.0, a1, a2]).roots();
        out[i] = (pole_frequency_hz(r[0], 0.0025), r[0].norm());
    }
    out
}

fn main() {
    let p = RigParams::paper().unwrap();
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("linear");
    let cpp: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut p = p;
    p.encoder.counts_per_pulse = cpp;
    println!(
        "table1: y1 4.35 Hz |z| 0.9842 decay {:.2}; y2 7.27 Hz |z| 0.9906 decay {:.2}",
        -(0.9842f64).ln() / 0.0025,
        -(0.9906f64).ln() / 0.0025
    );
    for clock in [1u32, 2, 3, 5, 10, 20] {
        for sensors in [SensorConfig::IDEAL, SensorConfig::default()] {
            let cfg = PlantConfig::new(if which == "rapier" {
                PlantKind::Rapier
            } else {
                PlantKind::Linear
            })
            .with_sensors(sensors)
            .with_substeps(4);
            let mut plant = cfg.build(&p).unwrap();
            let r = identify(plant.as_mut(), clock, 8000, 2);
            println!(
                "clock {clock:2} enc {:5}: y1 {:.3} Hz |z| {:.4} decay {:.2} | y2 {:.3} Hz |z| {:.4} decay {:.2}",
                sensors.encoder,
                r[0].0,
                r[0].1,
                -r[0].1.ln() / 0.0025,
                r[1].0,
                r[1].1,
                -r[1].1.ln() / 0.0025
            );
        }
    }
}
