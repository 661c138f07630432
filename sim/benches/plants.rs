//! Simulated seconds per wall second of the three plants, on one core.
//!
//! Each iteration simulates one second (400 ticks) under a ±5 V PRBS on both motors, with the
//! encoders and the DAC quantising, so criterion's throughput line (`elem/s`) reads directly as
//! simulated seconds per wall second. Before timing, the rapier runs print the accuracy each
//! substep setting buys: NRMSE of both positions against `LinearPlant` over 10 s, for the free
//! response from (10 mm, −5 mm) and for the PRBS response.
//!
//! Run: `cargo bench -p sim --bench plants`.

#![allow(clippy::needless_range_loop)] // per-axis loops index several arrays

use controller::Command;
use controller::arx::ArxModel;
use controller::signal::Prbs;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sim::{
    ArxPlant, InitialState, LinearPlant, PlantConfig, PlantKind, RapierPlant, RigParams,
    SensorConfig, SimPlant,
};
use std::hint::black_box;

const TICKS_PER_S: usize = 400;

fn second(plant: &mut dyn SimPlant, p1: &mut Prbs, p2: &mut Prbs) -> f64 {
    let mut acc = 0.0;
    for _ in 0..TICKS_PER_S {
        let c = Command {
            volts: [p1.next_value(), p2.next_value()],
        };
        if let Ok(s) = plant.exchange(&c) {
            acc += s.y_m[0];
        }
    }
    acc
}

fn trace(plant: &mut dyn SimPlant, init: InitialState, prbs: bool) -> Vec<[f64; 2]> {
    plant.reset(&init);
    let mut p1 = Prbs::new(5.0, 10, 1);
    let mut p2 = Prbs::new(5.0, 10, 2);
    (0..10 * TICKS_PER_S)
        .map(|_| {
            let c = if prbs {
                Command {
                    volts: [p1.next_value(), p2.next_value()],
                }
            } else {
                Command::ZERO
            };
            let _ = plant.exchange(&c);
            plant.true_state().map_or([0.0; 2], |t| t.x_m)
        })
        .collect()
}

fn nrmse(a: &[[f64; 2]], b: &[[f64; 2]], i: usize) -> f64 {
    let e: f64 = a.iter().zip(b).map(|(x, y)| (x[i] - y[i]).powi(2)).sum();
    let r: f64 = b.iter().map(|y| y[i] * y[i]).sum();
    (e / r).sqrt()
}

fn benches(c: &mut Criterion) {
    let Ok(params) = RigParams::paper() else {
        return;
    };
    let sensors = SensorConfig::default();
    let init = InitialState::displaced([0.01, -0.005]);
    let lin_cfg = PlantConfig::new(PlantKind::Linear).with_sensors(sensors);
    let Ok(mut lin) = LinearPlant::new(&params, &lin_cfg) else {
        return;
    };
    let lf = trace(&mut lin, init, false);
    let lp = trace(&mut lin, InitialState::REST, true);

    let mut g = c.benchmark_group("simulated_seconds");
    g.throughput(Throughput::Elements(1));
    g.sample_size(20);
    for substeps in [1u32, 2, 4, 5, 10] {
        let cfg = PlantConfig::new(PlantKind::Rapier)
            .with_sensors(sensors)
            .with_substeps(substeps);
        let Ok(mut r) = RapierPlant::new(&params, &cfg) else {
            return;
        };
        let rf = trace(&mut r, init, false);
        let rp = trace(&mut r, InitialState::REST, true);
        println!(
            "rapier, {substeps:2} substeps (h = {:.0} µs): NRMSE vs LinearPlant over 10 s: free \
             {:.2e} / {:.2e}, PRBS {:.2e} / {:.2e} (x1 / x2)",
            r.physics_step_s() * 1e6,
            nrmse(&rf, &lf, 0),
            nrmse(&rf, &lf, 1),
            nrmse(&rp, &lp, 0),
            nrmse(&rp, &lp, 1)
        );
        r.reset_to_rest();
        let (mut p1, mut p2) = (Prbs::new(5.0, 10, 1), Prbs::new(5.0, 10, 2));
        g.bench_function(format!("rapier_{substeps}_substeps"), |b| {
            b.iter(|| black_box(second(&mut r, &mut p1, &mut p2)))
        });
    }
    lin.reset_to_rest();
    let (mut p1, mut p2) = (Prbs::new(5.0, 10, 1), Prbs::new(5.0, 10, 2));
    g.bench_function("linear", |b| {
        b.iter(|| black_box(second(&mut lin, &mut p1, &mut p2)))
    });
    let table1 = include_str!("../../assets/models/table1.toml");
    if let Ok(model) = ArxModel::from_toml_str(table1, "table1.toml") {
        let arx_cfg = PlantConfig::new(PlantKind::Arx).with_sensors(sensors);
        if let Ok(mut arx) = ArxPlant::new(model, &params, &arx_cfg) {
            let (mut p1, mut p2) = (Prbs::new(5.0, 10, 1), Prbs::new(5.0, 10, 2));
            g.bench_function("arx_table1", |b| {
                b.iter(|| black_box(second(&mut arx, &mut p1, &mut p2)))
            });
        }
    }
    g.finish();
}

criterion_group!(plants, benches);
criterion_main!(plants);
