use controller::{Command, RigIo};
use sim::*;
fn main() {
    let p = RigParams::paper().unwrap();
    let mut r = RapierPlant::new(&p, &PlantConfig::new(PlantKind::Rapier).with_sensors(SensorConfig::IDEAL)).unwrap();
    r.reset(&InitialState { x_m: [0.0; 2], v_m_per_s: [3.0, 4.0] });
    for k in 0..60 {
        r.exchange(&Command::ZERO).unwrap();
        let ps = r.pose(); let t = r.true_state().unwrap();
        println!("{k:3} x {:+.5} {:+.5} v {:+.4} {:+.4} stop {:?}", ps.x_m[0], ps.x_m[1], t.v_m_per_s[0], t.v_m_per_s[1], ps.end_stop);
    }
}
