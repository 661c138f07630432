//! The rapier scene's physics against independent truths: statics, the wheel's force, end stops,
//! the nonlinearities, determinism, and the runtime controls.

#![allow(clippy::needless_range_loop)] // per-axis loops index several arrays

mod common;

use common::*;
use controller::{Command, RigIo};
use sim::{
    Disturbance, EndStopContact, InitialState, Nonlinearities, PlantConfig, PlantKind, RapierPlant,
    SensorConfig, SimPlant,
};
use std::f64::consts::PI;

fn rapier_with(params: &sim::RigParams, nl: Nonlinearities, sensors: SensorConfig) -> RapierPlant {
    let cfg = PlantConfig::new(PlantKind::Rapier)
        .with_nonlinearities(nl)
        .with_sensors(sensors);
    RapierPlant::new(params, &cfg).expect("plant builds")
}

#[test]
fn static_deflection_under_gravity_is_analytic() {
    let p = paper();
    let g = p.gravity_m_per_s2;
    // Gravity acts on the true masses: the carriages and wheels, not the rotors' reflected
    // inertia J·N²/r² (computed here from the raw motor constants).
    let reflected = |m: &sim::params::MotorParams| {
        m.rotor_inertia_kg_m2 * (m.gear_ratio / m.pinion_radius_m).powi(2)
    };
    let m1 = p.m1.mass_kg - reflected(&p.motor1);
    let m2 = p.m2.mass_kg - reflected(&p.motor2);
    let want = [
        (m1 + m2) * g / p.k1.stiffness_n_per_m,
        m2 * g / p.k2.stiffness_n_per_m,
    ];
    let wrong = [
        (p.m1.mass_kg + p.m2.mass_kg) * g / p.k1.stiffness_n_per_m,
        p.m2.mass_kg * g / p.k2.stiffness_n_per_m,
    ];
    for (name, nl) in [
        ("linear configuration", Nonlinearities::default()),
        (
            "with backlash (rotor inertia on its own pinion state)",
            Nonlinearities {
                backlash: true,
                ..Default::default()
            },
        ),
    ] {
        let mut r = rapier_with(&p, nl, SensorConfig::IDEAL);
        // Start away from the equilibrium and let the dampers settle it.
        r.reset(&InitialState::displaced([-0.02, 0.01]));
        for _ in 0..8000 {
            r.exchange(&Command::ZERO).unwrap();
        }
        let pose = r.pose();
        let got = [
            p.k1.rest_length_m - pose.spring_length_m[0],
            p.k2.rest_length_m - pose.spring_length_m[1],
        ];
        println!(
            "static deflection ({name}): K1 {:.4} mm (analytic {:.4} mm; with the reflected \
             inertia weighed it would be {:.4} mm), K2 {:.4} mm (analytic {:.4} mm)",
            got[0] * 1e3,
            want[0] * 1e3,
            wrong[0] * 1e3,
            got[1] * 1e3,
            want[1] * 1e3
        );
        for i in 0..2 {
            assert!(
                (got[i] - want[i]).abs() < 1e-6,
                "stage {i}: {got:?} vs {want:?}"
            );
        }
        assert!((wrong[0] - want[0]).abs() > 1e-3);
    }
}

#[test]
fn eccentric_wheel_transmits_m_e_omega_squared() {
    let p = paper();
    for (axis, speed_hz, substeps, tol) in [
        (0, 4.0, 5, 0.01),
        (1, 4.0, 5, 0.01),
        (0, 8.0, 5, 0.01),
        (1, 8.0, 5, 0.01),
        (0, 12.0, 5, 0.01),
        (1, 20.0, 5, 0.025),
        (1, 20.0, 10, 0.01),
    ] {
        let omega = 2.0 * PI * speed_hz;
        let w = p.wheel(axis);
        let want_n = w.eccentric_mass_kg * w.eccentric_radius_m * omega * omega;
        let cfg = |kind| {
            PlantConfig::new(kind)
                .with_substeps(substeps)
                .with_sensors(SensorConfig::IDEAL)
                .with_disturbance(axis, Disturbance::Wheel { speed_hz })
        };
        let mut rapier = cfg(PlantKind::Rapier).build(&p).unwrap();
        let mut linear = cfg(PlantKind::Linear).build(&p).unwrap();
        // The linear plant shakes its mass with exactly m·e·ω²; the rapier plant's force goes
        // through the wheel's joint. Compare steady-state response amplitudes (from 5 s on, when
        // the transients are gone), each projected on its own plant's wheel angle.
        let r = run(rapier.as_mut(), InitialState::REST, 6000, |_, _| {
            Command::ZERO
        });
        let l = run(linear.as_mut(), InitialState::REST, 6000, |_, _| {
            Command::ZERO
        });
        let window = 2000..6000;
        let angle = |tr: &[Tick]| -> Vec<f64> {
            tr[window.clone()]
                .iter()
                .map(|t| t.truth.wheel_angle_rad[axis])
                .collect()
        };
        let (ang_r, ang_l) = (angle(&r), angle(&l));
        let force: Vec<f64> = r[window.clone()]
            .iter()
            .map(|t| t.truth.disturbance_n[axis])
            .collect();
        let f_amp = lock_in_phase(&force, &ang_r);
        for i in 0..2 {
            let ar = lock_in_phase(&x(&r, i)[window.clone()], &ang_r);
            let al = lock_in_phase(&x(&l, i)[window.clone()], &ang_l);
            let transmitted = want_n * ar / al;
            println!(
                "wheel {} at {speed_hz} Hz, {substeps} substeps: x{} amplitude rapier {:.4} mm vs linear {:.4} mm -> \
                 transmitted {:.4} N vs m·e·ω² = {:.4} N ({:+.3} %); tick-mean reaction from the \
                 wheel's state {:.4} N",
                axis + 1,
                i + 1,
                ar * 1e3,
                al * 1e3,
                transmitted,
                want_n,
                100.0 * (transmitted / want_n - 1.0),
                f_amp
            );
            assert!((transmitted / want_n - 1.0).abs() < tol);
        }
        assert!((f_amp / want_n - 1.0).abs() < 0.01, "{f_amp} vs {want_n}");
    }
}

#[test]
fn runaway_command_ends_on_the_end_stop_without_nan() {
    let p = paper();
    let mut r = rapier_with(&p, Nonlinearities::default(), SensorConfig::default());
    // A runaway law: positive velocity feedback, bang-bang at the rails (and beyond: the output
    // stage clamps 1000 V to 9 V).
    let mut prev = [0.0; 2];
    let mut hit = [false; 2];
    let mut flagged = [false; 2];
    let trace = run(
        &mut r,
        InitialState::displaced([0.0, 0.001]),
        8000,
        |_, s| {
            let mut u = [0.0; 2];
            for i in 0..2 {
                let dv = s.y_m[i] - prev[i];
                u[i] = if dv >= 0.0 { 1000.0 } else { -1000.0 };
                prev[i] = s.y_m[i];
                flagged[i] |= s.status.end_stop[i];
            }
            Command { volts: u }
        },
    );
    let eq = p.equilibrium_m();
    for t in &trace {
        for i in 0..2 {
            let m = p.mass(i);
            let y = eq[i] + t.truth.x_m[i];
            assert!(t.truth.x_m[i].is_finite() && t.truth.v_m_per_s[i].is_finite());
            assert!(
                y > m.end_stop_lower_m - 5e-4 && y < m.end_stop_upper_m + 5e-4,
                "{y}"
            );
            hit[i] |= y <= m.end_stop_lower_m + 1e-4 || y >= m.end_stop_upper_m - 1e-4;
            assert!(t.sample.applied_v[i].abs() <= 9.0);
        }
    }
    println!("runaway: M1 reached a stop: {}, M2: {}", hit[0], hit[1]);
    assert!(hit[1], "the runaway must drive M2 into a stop");
    assert!(flagged[1], "and the samples must say so");
}

#[test]
fn every_end_stop_holds() {
    let p = paper();
    let eq = p.equilibrium_m();
    for (v, want) in [
        ([3.0, 4.0], [EndStopContact::Upper, EndStopContact::Upper]),
        ([-3.0, -4.0], [EndStopContact::Lower, EndStopContact::Lower]),
    ] {
        let mut r = rapier_with(&p, Nonlinearities::default(), SensorConfig::IDEAL);
        r.reset(&InitialState {
            x_m: [0.0; 2],
            v_m_per_s: v,
        });
        let mut seen = [false; 2];
        for _ in 0..200 {
            r.exchange(&Command::ZERO).unwrap();
            let pose = r.pose();
            for i in 0..2 {
                let m = p.mass(i);
                assert!(pose.y_m[i] > m.end_stop_lower_m - 5e-4);
                assert!(pose.y_m[i] < m.end_stop_upper_m + 5e-4);
                assert!((pose.y_m[i] - eq[i] - pose.x_m[i]).abs() < 1e-9);
                seen[i] |= pose.end_stop[i] == want[i];
            }
        }
        assert!(seen[0] && seen[1], "{v:?}: {seen:?}");
    }
}

fn busy_config(seed: u64) -> PlantConfig {
    PlantConfig::new(PlantKind::Rapier)
        .with_seed(seed)
        .with_sensors(SensorConfig {
            noise_std_m: 2e-5,
            ..SensorConfig::default()
        })
        .with_disturbance(
            0,
            Disturbance::RandomWheel {
                mean_hz: 3.0,
                spread_hz: 1.5,
                hold_s: 0.25,
            },
        )
        .with_disturbance(
            1,
            Disturbance::RandomForce {
                std_dev_n: 1.0,
                cutoff_hz: 10.0,
            },
        )
}

fn bits(trace: &[Tick]) -> Vec<u64> {
    trace
        .iter()
        .flat_map(|t| {
            let s = &t.sample;
            let tr = &t.truth;
            [
                s.y_m[0],
                s.y_m[1],
                s.applied_v[0],
                s.applied_v[1],
                tr.x_m[0],
                tr.x_m[1],
                tr.v_m_per_s[0],
                tr.v_m_per_s[1],
                tr.wheel_angle_rad[0],
                tr.disturbance_n[1],
            ]
        })
        .map(f64::to_bits)
        .collect()
}

#[test]
fn same_seed_gives_bit_identical_traces() {
    let p = paper();
    let go = |seed| {
        let mut r = busy_config(seed).build(&p).unwrap();
        bits(&run(
            r.as_mut(),
            InitialState::REST,
            2000,
            prbs_commands(5.0, 10),
        ))
    };
    let a = go(42);
    let b = go(42);
    assert!(a == b, "two runs with seed 42 differ");
    assert!(a != go(43), "another seed must give another trace");
    // A reset run repeats a fresh one.
    let mut r = busy_config(42).build(&p).unwrap();
    let _ = run(
        r.as_mut(),
        InitialState::displaced([0.01, 0.0]),
        500,
        prbs_commands(3.0, 7),
    );
    let again = bits(&run(
        r.as_mut(),
        InitialState::REST,
        2000,
        prbs_commands(5.0, 10),
    ));
    assert!(a == again, "reset did not restore the start");
    // The linear and ARX plants are deterministic too.
    let table1 = include_str!("../../assets/models/table1.toml");
    for kind in [PlantKind::Linear, PlantKind::Arx] {
        let mut cfg = busy_config(42);
        cfg.kind = kind;
        let model = controller::arx::ArxModel::from_toml_str(table1, "table1.toml").unwrap();
        let mut x = cfg.build_with_model(&p, Some(model)).unwrap();
        let t1 = bits(&run(
            x.as_mut(),
            InitialState::REST,
            1000,
            prbs_commands(5.0, 10),
        ));
        let t2 = bits(&run(
            x.as_mut(),
            InitialState::REST,
            1000,
            prbs_commands(5.0, 10),
        ));
        assert!(t1 == t2);
    }
}

#[test]
fn coulomb_friction_sticks_below_breakaway_and_slides_above() {
    let p = paper();
    let nl = Nonlinearities {
        friction: true,
        ..Default::default()
    };
    let g = p.force_constant_n_per_v(0);
    let below = 0.8 * p.m1.coulomb_friction_n / g;
    let above = 3.0 * p.m1.coulomb_friction_n / g;
    let mut r = rapier_with(&p, nl, SensorConfig::IDEAL);
    let t = run(&mut r, InitialState::REST, 800, |_, _| Command {
        volts: [below, 0.0],
    });
    let moved = x(&t, 0).iter().fold(0.0f64, |m, v| m.max(v.abs()));
    println!(
        "friction: {:.2} V ({:.2} N < {:.1} N) moves M1 by {:.2e} m",
        below,
        below * g,
        p.m1.coulomb_friction_n,
        moved
    );
    assert!(moved < 2e-6, "stuck mass crept by {moved}");
    let t = run(&mut r, InitialState::REST, 800, |_, _| Command {
        volts: [above, 0.0],
    });
    let end = t[t.len() - 1].truth.x_m[0];
    assert!(end > 1e-3, "{end}");
    // It settles short of the frictionless deflection F/K1 (stiction holds it in the band).
    let frictionless = above * g / p.k1.stiffness_n_per_m;
    assert!(end < frictionless, "{end} vs {frictionless}");
}

#[test]
fn backlash_lets_pinion_and_rack_part_by_the_dead_band() {
    let p = paper();
    let b = p.motor1.backlash_m;
    let sine = |k: usize, _: &controller::Sample| Command {
        volts: [3.0 * (2.0 * PI * 2.0 * k as f64 * sim::TICK_S).sin(), 0.0],
    };
    let mut with = rapier_with(
        &p,
        Nonlinearities {
            backlash: true,
            ..Default::default()
        },
        SensorConfig::IDEAL,
    );
    let t = run(&mut with, InitialState::REST, 1600, sine);
    let gap = t
        .iter()
        .map(|t| (t.sample.y_m[0] - t.truth.x_m[0]).abs())
        .fold(0.0f64, f64::max);
    println!(
        "backlash {:.0} µm: the encoder (pinion) and the rack part by up to {:.1} µm",
        b * 1e6,
        gap * 1e6
    );
    assert!(gap > 0.4 * b && gap < 3.0 * b, "{gap}");
    let mut without = rapier_with(&p, Nonlinearities::default(), SensorConfig::IDEAL);
    let t = run(&mut without, InitialState::REST, 400, sine);
    assert!(t.iter().all(|t| t.sample.y_m[0] == t.truth.x_m[0]));
}

#[test]
fn spring_nonlinearity_keeps_rest_and_hardens() {
    let p = paper();
    let hold = |k: usize, _: &controller::Sample| Command {
        volts: [if k < 400 { 0.0 } else { 5.0 }, 0.0],
    };
    let mut nl = rapier_with(
        &p,
        Nonlinearities {
            spring: true,
            ..Default::default()
        },
        SensorConfig::IDEAL,
    );
    let t = run(&mut nl, InitialState::REST, 4000, hold);
    let drift = x(&t, 0)[..400].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        drift < 1e-7,
        "the nonlinear equilibrium is not at rest: {drift}"
    );
    let mut lin = rapier_with(&p, Nonlinearities::default(), SensorConfig::IDEAL);
    let l = run(&mut lin, InitialState::REST, 4000, hold);
    let (a, b) = (t[3999].truth.x_m[0], l[3999].truth.x_m[0]);
    println!(
        "5 V on M1: hardened springs {:.3} mm, linear {:.3} mm",
        a * 1e3,
        b * 1e3
    );
    assert!(a < 0.97 * b && a > 0.5 * b);
}

#[test]
fn wheels_switch_on_and_off_at_runtime() {
    let p = paper();
    let mut r = rapier_with(&p, Nonlinearities::default(), SensorConfig::IDEAL);
    r.reset_to_rest();
    for _ in 0..400 {
        r.exchange(&Command::ZERO).unwrap();
    }
    assert!(r.true_state().unwrap().disturbance_n[0].abs() < 1e-6);
    r.set_wheel_on(0, true).unwrap();
    assert_eq!(r.disturbance(0), Disturbance::Wheel { speed_hz: 3.0 });
    let mut peak: f64 = 0.0;
    for k in 0..1200 {
        r.exchange(&Command::ZERO).unwrap();
        if k > 400 {
            peak = peak.max(r.true_state().unwrap().disturbance_n[0].abs());
        }
    }
    let omega = 2.0 * PI * 3.0;
    let want = p.wheel1.eccentric_mass_kg * p.wheel1.eccentric_radius_m * omega * omega;
    assert!((peak / want - 1.0).abs() < 0.02, "{peak} vs {want}");
    assert!((r.pose().wheel_speed_rad_per_s[0] - omega).abs() < 0.01 * omega);
    r.set_wheel_speed_hz(0, 5.0).unwrap();
    for _ in 0..400 {
        r.exchange(&Command::ZERO).unwrap();
    }
    assert!((r.pose().wheel_speed_rad_per_s[0] - 2.0 * PI * 5.0).abs() < 0.05);
    r.set_wheel_on(0, false).unwrap();
    for _ in 0..1200 {
        r.exchange(&Command::ZERO).unwrap();
    }
    let pose = r.pose();
    assert!(pose.wheel_speed_rad_per_s[0].abs() < 0.05, "{pose:?}");
    assert!(r.set_wheel_speed_hz(0, -1.0).is_err());
    assert!(r.set_wheel_on(2, true).is_err());
}

#[test]
fn random_excitations_are_what_they_say() {
    let p = paper();
    // Random force: the set standard deviation, seeded, on the linear plant (it has the same
    // streams as every plant).
    let cfg = PlantConfig::new(PlantKind::Linear).with_disturbance(
        1,
        Disturbance::RandomForce {
            std_dev_n: 2.0,
            cutoff_hz: 10.0,
        },
    );
    let mut l = cfg.build(&p).unwrap();
    let t = run(l.as_mut(), InitialState::REST, 40_000, |_, _| Command::ZERO);
    let f: Vec<f64> = t.iter().map(|t| t.truth.disturbance_n[1]).collect();
    let sd = (f.iter().map(|v| v * v).sum::<f64>() / f.len() as f64).sqrt();
    assert!((sd - 2.0).abs() < 0.15, "{sd}");
    // Random wheel speed on the rapier plant: the wheel follows a piecewise-constant random target.
    let cfg = PlantConfig::new(PlantKind::Rapier).with_disturbance(
        0,
        Disturbance::RandomWheel {
            mean_hz: 4.0,
            spread_hz: 2.0,
            hold_s: 1.0,
        },
    );
    let mut r = cfg.build(&p).unwrap();
    let mut speeds = Vec::new();
    for k in 0..4000 {
        r.exchange(&Command::ZERO).unwrap();
        if k % 400 == 399 {
            speeds.push(r.pose().wheel_speed_rad_per_s[0] / (2.0 * PI));
        }
    }
    println!("random wheel speeds at the end of each hold [Hz]: {speeds:.2?}");
    assert!(speeds.iter().all(|s| (2.0..=6.0).contains(s)));
    let spread = speeds
        .iter()
        .fold(0.0f64, |m, s| m.max((s - speeds[0]).abs()));
    assert!(spread > 0.2);
}
