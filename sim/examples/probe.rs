use controller::signal::Prbs;
use controller::{Command, RigIo};
use sim::*;
use std::time::Instant;

fn run(plant: &mut dyn SimPlant, init: InitialState, n: usize, prbs: bool) -> Vec<[f64; 2]> {
    plant.reset(&init);
    let mut p1 = Prbs::new(5.0, 10, 1);
    let mut p2 = Prbs::new(5.0, 10, 2);
    let mut out = Vec::new();
    for _ in 0..n {
        let c = if prbs {
            Command {
                volts: [p1.next_value(), p2.next_value()],
            }
        } else {
            Command::ZERO
        };
        plant.exchange(&c).unwrap();
        out.push(plant.true_state().unwrap().x_m);
    }
    out
}

fn nrmse(a: &[[f64; 2]], b: &[[f64; 2]], i: usize) -> f64 {
    let e: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x[i] - y[i]).powi(2))
        .sum::<f64>();
    let r: f64 = b.iter().map(|y| y[i] * y[i]).sum::<f64>();
    (e / r).sqrt()
}

fn main() {
    let p = RigParams::paper().unwrap();
    let n = 4000;
    let init = InitialState::displaced([0.01, -0.005]);
    let mut lin = LinearPlant::new(&p, &PlantConfig::new(PlantKind::Linear)).unwrap();
    let lf = run(&mut lin, init, n, false);
    let lp = run(&mut lin, InitialState::REST, n, true);
    for sub in [1u32, 2, 4, 5, 8, 10, 20] {
        let mut r =
            RapierPlant::new(&p, &PlantConfig::new(PlantKind::Rapier).with_substeps(sub)).unwrap();
        let t0 = Instant::now();
        let rf = run(&mut r, init, n, false);
        let rp = run(&mut r, InitialState::REST, n, true);
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "substeps {sub:3}: free nrmse {:.5} {:.5}  prbs nrmse {:.5} {:.5}   {:.1}x real time",
            nrmse(&rf, &lf, 0),
            nrmse(&rf, &lf, 1),
            nrmse(&rp, &lp, 0),
            nrmse(&rp, &lp, 1),
            20.0 / wall
        );
    }
    let mx = lp.iter().fold([0.0f64; 2], |m, x| {
        [m[0].max(x[0].abs()), m[1].max(x[1].abs())]
    });
    println!("max {mx:?}");
    let last = lp.last().unwrap();
    println!("linear prbs end {:?}", last);
}
#[allow(dead_code)]
fn extra() {}
