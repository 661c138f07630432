use controller::signal::Prbs;
use controller::{Command, RigIo};
use sim::*;
use std::time::Instant;
fn main() {
    let p = RigParams::paper().unwrap();
    let sub: u32 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(4);
    let mut r = RapierPlant::new(&p, &PlantConfig::new(PlantKind::Rapier).with_substeps(sub)).unwrap();
    let (mut p1, mut p2) = (Prbs::new(5.0, 10, 1), Prbs::new(5.0, 10, 2));
    let t0 = Instant::now();
    let n = 400 * 20;
    for _ in 0..n { r.exchange(&Command { volts: [p1.next_value(), p2.next_value()] }).unwrap(); }
    let w = t0.elapsed().as_secs_f64();
    println!("substeps {sub}: {:.1}x real time, {:.2} us per physics step", 20.0 / w, w / (n as f64 * sub as f64) * 1e6);
}
