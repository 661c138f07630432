use controller::{Command, RigIo};
use sim::*;
fn main() {
    let p = RigParams::paper().unwrap();
    let init = InitialState::displaced([0.01, -0.005]);
    let mut lin = LinearPlant::new(&p, &PlantConfig::new(PlantKind::Linear)).unwrap();
    let mut r = RapierPlant::new(&p, &PlantConfig::new(PlantKind::Rapier)).unwrap();
    lin.reset(&init);
    r.reset(&init);
    for k in 0..400 {
        lin.exchange(&Command::ZERO).unwrap();
        r.exchange(&Command::ZERO).unwrap();
        if k % 20 == 0 || k < 3 {
            let a = lin.true_state().unwrap();
            let b = r.true_state().unwrap();
            println!(
                "{k:4} lin x {:+.6} {:+.6} v {:+.5} {:+.5} | rap x {:+.6} {:+.6} v {:+.5} {:+.5}",
                a.x_m[0] * 1e3,
                a.x_m[1] * 1e3,
                a.v_m_per_s[0],
                a.v_m_per_s[1],
                b.x_m[0] * 1e3,
                b.x_m[1] * 1e3,
                b.v_m_per_s[0],
                b.v_m_per_s[1]
            );
        }
    }
}
