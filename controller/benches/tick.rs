//! One full SelfTuning tick in the paper's configuration (2 outputs, na = nb = 2, d = 2): both
//! estimator updates, the redesign (Diophantine solve) and the law. Plus the solve alone, for its
//! share, and the off-hot-path pole analysis.
//!
//! Run: `cargo bench -p controller --bench tick`.

use controller::arx::ArxModel;
use controller::design::{DesignSpec, Designer};
use controller::io::Sample;
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use controller::signal::Prbs;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const TABLE1: &str = include_str!("../../assets/models/table1.toml");

/// Samples from a plant that differs from θ(0) (Table 1 with its a's scaled), under PRBS, so the
/// estimators never sit in their dead zone and every tick redesigns.
fn samples(n: usize) -> Vec<Sample> {
    let model = ArxModel::from_toml_str(TABLE1, "table1").expect("table 1");
    let mut theta = model.theta().clone();
    theta[(0, 1)] *= 0.99;
    theta[(1, 3)] *= 0.99;
    let mut plant = model.clone();
    plant.set_theta(theta).expect("finite");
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

/// Samples of Table 1 itself under PRBS (the estimator's prediction is exact).
fn exact_samples(model: &ArxModel, n: usize) -> Vec<Sample> {
    let mut p1 = Prbs::new(2.0, 10, 1);
    let mut p2 = Prbs::new(2.0, 10, 2);
    let u: Vec<Vec<f64>> = (0..n)
        .map(|_| vec![p1.next_value(), p2.next_value()])
        .collect();
    let y = model.simulate(&u);
    to_samples(&u, &y)
}

fn to_samples(u: &[Vec<f64>], y: &[Vec<f64>]) -> Vec<Sample> {
    (0..y.len())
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

fn bench(c: &mut Criterion) {
    let model = ArxModel::from_toml_str(TABLE1, "table1").expect("table 1");
    let data = samples(4000);
    let mut law = SelfTuning::new(model.clone(), SelfTuningConfig::default()).expect("law");
    // Check the premise: the estimators leave their dead zone (so the law redesigns) on most ticks.
    let mut updates = 0;
    for s in &data {
        law.step(s, &[0.0, 0.0]);
        let e = law.diagnostics().estimator.unwrap_or_default();
        if !e[0].dead_zone_active || !e[1].dead_zone_active {
            updates += 1;
        }
    }
    println!("premise: redesign on {updates} of {} ticks", data.len());
    law.reset();
    let mut k = 0usize;
    c.bench_function("self_tuning_tick_paper_config", |b| {
        b.iter(|| {
            let s = &data[k % data.len()];
            k += 1;
            if k % data.len() == 0 {
                law.reset();
            }
            black_box(law.step(black_box(s), &[0.0, 0.0]))
        })
    });
    // The same tick on data the model predicts exactly: the dead zone holds θ, so there is no
    // redesign. The difference to the tick above is the redesign's share.
    let exact = exact_samples(&model, 4000);
    let mut frozen = SelfTuning::new(model.clone(), SelfTuningConfig::default()).expect("law");
    let mut j = 0usize;
    c.bench_function("self_tuning_tick_no_redesign", |b| {
        b.iter(|| {
            let s = &exact[j % exact.len()];
            j += 1;
            if j % exact.len() == 0 {
                frozen.reset();
            }
            black_box(frozen.step(black_box(s), &[0.0, 0.0]))
        })
    });
    let mut designer = Designer::for_model(&model, DesignSpec::default()).expect("designer");
    let theta = model.theta().clone();
    c.bench_function("diophantine_solve_2x2_arx22_d2", |b| {
        b.iter(|| black_box(designer.solve_theta(black_box(&theta))))
    });
    c.bench_function("design_report_poles_off_hot_path", |b| {
        b.iter(|| black_box(law.design_report()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
