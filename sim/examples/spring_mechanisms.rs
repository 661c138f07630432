//! Measures the two ways to put the rig's springs into rapier3d 0.36, undamped, against the
//! exact modes of eq. (1):
//!
//! * **explicit user forces** (what `RapierPlant` does): `reset_forces` + `add_force` before every
//!   step, symplectic Euler, staggered start;
//! * **implicit joint springs**: M1 on a prismatic joint to the ground and M2 on a prismatic joint
//!   to M1, each with a `ForceBased` position motor of stiffness K (rapier solves the spring
//!   implicitly, inside the constraint solver).
//!
//! For each, at one physics step per 2.5 ms tick and at 5 per tick, it reports the energy left
//! after 10 s of free response and the modes fitted to the response (Prony): frequency error and
//! the damping ratio that the integrator adds (the physical one is 0).
//!
//! Run: `cargo run --release -p sim --example spring_mechanisms`.

#![allow(clippy::needless_range_loop)] // per-axis loops index several arrays

use controller::{Command, RigIo};
use rapier3d::prelude::*;
use sim::analysis::{modes_of, prony_modes};
use sim::{InitialState, PlantConfig, PlantKind, RapierPlant, RigParams, SensorConfig, SimPlant};

const TICKS: usize = 4000;
const X0: [f64; 2] = [0.010, -0.005];

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

fn undamped() -> Result<RigParams> {
    let t: toml::Table = toml::from_str(
        "b1_n_s_per_m = 0\nb2_n_s_per_m = 0\n[motor1]\nresistance_ohm = 1e12\n\
         [motor2]\nresistance_ohm = 1e12\n",
    )?;
    Ok(RigParams::paper()?.with_overrides(&t)?)
}

fn energy(p: &RigParams, x: [f64; 2], v: [f64; 2]) -> f64 {
    0.5 * p.m1.mass_kg * v[0] * v[0]
        + 0.5 * p.m2.mass_kg * v[1] * v[1]
        + 0.5 * p.k1.stiffness_n_per_m * x[0] * x[0]
        + 0.5 * p.k2.stiffness_n_per_m * (x[1] - x[0]).powi(2)
}

/// The product's mechanism: the sampled positions and the final energy ratio.
fn explicit(p: &RigParams, substeps: u32) -> Result<(Vec<[f64; 2]>, f64)> {
    let cfg = PlantConfig::new(PlantKind::Rapier)
        .with_substeps(substeps)
        .with_sensors(SensorConfig::IDEAL);
    let mut r = RapierPlant::new(p, &cfg)?;
    r.reset(&InitialState::displaced(X0));
    let mut xs = Vec::new();
    let mut e_end = 0.0;
    for _ in 0..TICKS {
        r.exchange(&Command::ZERO)?;
        let t = r.true_state().ok_or("no truth")?;
        xs.push(t.x_m);
        e_end = energy(p, t.x_m, t.v_m_per_s);
    }
    Ok((xs, e_end / energy(p, X0, [0.0; 2])))
}

/// Implicit joint springs in a bare rapier world (no gravity: deviation coordinates).
fn implicit(p: &RigParams, substeps: u32) -> (Vec<[f64; 2]>, f64) {
    let mut w = PhysicsWorld::new();
    w.gravity = Vector::ZERO;
    w.integration_parameters.dt = (0.0025 / f64::from(substeps)) as f32;
    w.integration_parameters.num_solver_iterations = 1;
    let ground = w.insert_body(RigidBodyBuilder::fixed());
    let body = |w: &mut PhysicsWorld, m: f64, y: f64| {
        w.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, y as f32, 0.0))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    m as f32,
                    Vector::splat(0.01),
                ))
                .can_sleep(false),
        )
    };
    let b1 = body(&mut w, p.m1.mass_kg, X0[0]);
    let b2 = body(&mut w, p.m2.mass_kg, X0[1]);
    let spring = |k: f64, base: f64| {
        PrismaticJointBuilder::new(Vector::Y)
            .motor_model(MotorModel::ForceBased)
            .motor_position(base as f32, k as f32, 0.0)
    };
    // The motor's coordinate is body2 − body1 along Y: K1 pulls M1 to 0, K2 pulls x2 − x1 to 0.
    w.insert_impulse_joint(ground, b1, spring(p.k1.stiffness_n_per_m, 0.0));
    w.insert_impulse_joint(b1, b2, spring(p.k2.stiffness_n_per_m, 0.0));
    let mut xs = Vec::new();
    let mut e_end = 0.0;
    for _ in 0..TICKS {
        for _ in 0..substeps {
            w.step();
        }
        let (a, b) = (&w.bodies[b1], &w.bodies[b2]);
        let x = [f64::from(a.translation().y), f64::from(b.translation().y)];
        let v = [f64::from(a.linvel().y), f64::from(b.linvel().y)];
        xs.push(x);
        e_end = energy(p, x, v);
    }
    (xs, e_end / energy(p, X0, [0.0; 2]))
}

fn report(name: &str, p: &RigParams, xs: &[[f64; 2]], e_ratio: f64) {
    let truth = modes_of(&p.linear_model().a);
    let a: Vec<f64> = xs[..1600].iter().map(|x| x[0]).collect();
    let b: Vec<f64> = xs[..1600].iter().map(|x| x[1]).collect();
    let fit = prony_modes(&[&a, &b], 0.0025, 4).unwrap_or_default();
    let modes: Vec<String> = fit
        .iter()
        .zip(&truth)
        .map(|(m, t)| {
            format!(
                "{:.3} Hz ({:+.3} %, zeta {:.4})",
                m.natural_hz,
                100.0 * (m.natural_hz / t.natural_hz - 1.0),
                m.damping_ratio
            )
        })
        .collect();
    println!(
        "{name:<40} energy after 10 s {:7.2} %   modes {}",
        100.0 * e_ratio,
        modes.join(", ")
    );
}

fn main() -> Result<()> {
    let p = undamped()?;
    let truth = modes_of(&p.linear_model().a);
    println!(
        "undamped eq. (1): modes {:.3} Hz and {:.3} Hz, zeta 0",
        truth[0].natural_hz, truth[1].natural_hz
    );
    for substeps in [1u32, 5] {
        let (xs, e) = explicit(&p, substeps)?;
        report(
            &format!("explicit user forces, {substeps} step(s)/tick"),
            &p,
            &xs,
            e,
        );
        let (xs, e) = implicit(&p, substeps);
        report(
            &format!("implicit joint springs, {substeps} step(s)/tick"),
            &p,
            &xs,
            e,
        );
    }
    Ok(())
}
