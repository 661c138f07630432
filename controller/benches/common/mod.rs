//! Test data of the tick bench and the `tick_profile` example: Table 1 (or a plant near it)
//! under a ±2 V PRBS, as the self-tuning law sees it.

use controller::arx::ArxModel;
use controller::io::Sample;
use controller::signal::Prbs;

/// Table 1, the paper's ARX model.
pub const TABLE1: &str = include_str!("../../../assets/models/table1.toml");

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
