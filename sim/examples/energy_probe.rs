use controller::{Command, RigIo};
use sim::*;
fn main() {
    let base = RigParams::paper().unwrap();
    let p = base.with_overrides(&toml::from_str("b1_n_s_per_m = 0\nb2_n_s_per_m = 0\n[motor1]\nresistance_ohm = 1e12\n[motor2]\nresistance_ohm = 1e12\n").unwrap()).unwrap();
    let nowheel = std::env::args().nth(1).is_some();
    let p = if nowheel { p.with_overrides(&toml::from_str("[wheel1]\neccentric_mass_kg = 0.0\n[wheel2]\neccentric_mass_kg = 0.0\n").unwrap()).unwrap() } else { p };
    let energy = |s: &controller::io::TrueState| {
        let (x, v) = (s.x_m, s.v_m_per_s);
        0.5 * p.m1.mass_kg * v[0] * v[0] + 0.5 * p.m2.mass_kg * v[1] * v[1]
            + 0.5 * p.k1.stiffness_n_per_m * x[0] * x[0] + 0.5 * p.k2.stiffness_n_per_m * (x[1] - x[0]).powi(2)
    };
    for sub in [1u32, 2, 4, 5, 10] {
        let mut r = RapierPlant::new(&p, &PlantConfig::new(PlantKind::Rapier).with_substeps(sub)).unwrap();
        r.reset(&InitialState::displaced([0.01, -0.005]));
        r.exchange(&Command::ZERO).unwrap();
        let e0 = energy(&r.true_state().unwrap());
        let (mut lo, mut hi) = (e0, e0);
        let mut last = e0;
        for k in 0..24000 {
            r.exchange(&Command::ZERO).unwrap();
            let e = energy(&r.true_state().unwrap());
            if sub == 4 && k % 2000 == 0 { println!("  t {:5.1} s: {:+.4}%", k as f64 * 0.0025, (e/e0-1.0)*100.0); }
            lo = lo.min(e); hi = hi.max(e); last = e;
        }
        println!("substeps {sub}: E0 {e0:.6} J, min {:+.4}% max {:+.4}% end {:+.4}%", (lo/e0-1.0)*100.0, (hi/e0-1.0)*100.0, (last/e0-1.0)*100.0);
    }
}
