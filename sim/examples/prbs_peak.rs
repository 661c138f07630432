use controller::signal::Prbs;
use controller::{Command, RigIo};
use sim::*;
fn main() {
    let p = RigParams::paper().unwrap();
    for clock in [1u32, 2, 3, 5, 8, 10, 20] {
        for seeds in [(1u64, 2u64), (3, 4), (5, 6)] {
            let mut lin = LinearPlant::new(&p, &PlantConfig::new(PlantKind::Linear)).unwrap();
            let mut p1 = Prbs::new(5.0, clock, seeds.0);
            let mut p2 = Prbs::new(5.0, clock, seeds.1);
            let mut mx = [0.0f64; 2];
            let mut rms = [0.0f64; 2];
            let n = 16000;
            for _ in 0..n {
                lin.exchange(&Command {
                    volts: [p1.next_value(), p2.next_value()],
                })
                .unwrap();
                let x = lin.true_state().unwrap().x_m;
                for i in 0..2 {
                    mx[i] = mx[i].max(x[i].abs());
                    rms[i] += x[i] * x[i];
                }
            }
            println!(
                "clock {clock:2} seeds {seeds:?}: peak {:.1} {:.1} mm  rms {:.1} {:.1} mm",
                mx[0] * 1e3,
                mx[1] * 1e3,
                (rms[0] / n as f64).sqrt() * 1e3,
                (rms[1] / n as f64).sqrt() * 1e3
            );
        }
    }
}
