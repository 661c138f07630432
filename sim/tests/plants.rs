//! The three plants behind one interface: built from a scenario's `[plant]` table, driven by the
//! controller's own loop and laws, all keeping the same timing contract and sensor stages.

#![allow(clippy::needless_range_loop)] // per-axis loops index several arrays

mod common;

use common::*;
use controller::control_loop::MemoryRecorder;
use controller::law::{OpenLoop, Pid, PidGains};
use controller::signal::Signal;
use controller::{Command, References, RigIo, run_loop};
use sim::{PlantConfig, PlantKind, SensorConfig, SimPlant};

fn table1_path() -> String {
    format!(
        "{}/../assets/models/table1.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn from_scenario(kind: &str) -> Box<dyn SimPlant> {
    let extra = if kind == "arx" {
        format!("arx_model = {:?}\n", table1_path())
    } else {
        String::new()
    };
    let text = format!(
        "kind = \"{kind}\"\nseed = 3\n{extra}[sensors]\nnoise_std_m = 0.0\n\
         [disturbance]\nm1 = {{ kind = \"wheel\", speed_hz = 3.0 }}\n"
    );
    let cfg: PlantConfig = toml::from_str(&text).expect("scenario table parses");
    cfg.build(&paper()).expect("plant builds")
}

#[test]
fn every_plant_builds_from_a_scenario_table_and_runs_any_law() {
    for kind in ["rapier", "linear", "arx"] {
        let mut plant = from_scenario(kind);
        assert_eq!(plant.kind().name(), kind);
        let dt = plant.dt_s();
        assert_eq!(dt, 0.0025);
        // The identification law of the paper: an open-loop PRBS.
        let mut law = OpenLoop::new(
            [
                Signal::Prbs {
                    amplitude: 5.0,
                    clock_ticks: 10,
                    register_bits: 15,
                    seed: 1,
                },
                Signal::Prbs {
                    amplitude: 5.0,
                    clock_ticks: 10,
                    register_bits: 15,
                    seed: 2,
                },
            ],
            dt,
        )
        .unwrap();
        let mut rec = MemoryRecorder::default();
        run_loop(
            &mut plant,
            &mut law,
            &mut References::zero(dt),
            800,
            &mut rec,
        )
        .unwrap();
        assert_eq!(rec.ticks.len(), 800);
        for t in &rec.ticks {
            assert!(t.sample.y_m.iter().all(|v| v.is_finite()));
            assert!(t.truth.is_some());
        }
        let moved = rec
            .ticks
            .iter()
            .map(|t| t.sample.y_m[1].abs())
            .fold(0.0, f64::max);
        assert!(moved > 1e-4, "{kind}: {moved}");
    }
    // A PID holds a 10 mm step on the physical plants, unchanged between them.
    for kind in ["rapier", "linear"] {
        let mut plant = from_scenario(kind);
        let gains = PidGains {
            kp_v_per_m: 600.0,
            ki_v_per_m_s: 3000.0,
            kd_v_s_per_m: 15.0,
            derivative_filter_s: 0.005,
            tracking_time_s: 0.0,
        };
        let mut law = Pid::new([gains, gains], 0.0025).unwrap();
        let step = Signal::Step {
            amplitude: 0.01,
            at_s: 0.0,
            offset: 0.0,
        };
        let mut refs = References::new(&[step.clone(), step], 0.0025).unwrap();
        let mut rec = MemoryRecorder::default();
        plant.set_wheel_on(0, false).unwrap();
        run_loop(&mut plant, &mut law, &mut refs, 2400, &mut rec).unwrap();
        let last = rec.ticks.last().unwrap().sample.y_m;
        assert!(
            (last[0] - 0.01).abs() < 5e-4 && (last[1] - 0.01).abs() < 5e-4,
            "{kind}: {last:?}"
        );
    }
}

#[test]
fn every_plant_keeps_the_timing_contract_and_the_output_stage() {
    let p = paper();
    for kind in [PlantKind::Rapier, PlantKind::Linear, PlantKind::Arx] {
        let mut plant = if kind == PlantKind::Arx {
            from_scenario("arx")
        } else {
            PlantConfig::new(kind).build(&p).unwrap()
        };
        plant.set_wheel_on(0, false).unwrap();
        plant.reset_to_rest();
        let lsb = p.dac_lsb_v();
        let s0 = plant
            .exchange(&Command {
                volts: [5.0, -20.0],
            })
            .unwrap();
        assert_eq!((s0.tick, s0.t_s), (0, 0.0));
        assert_eq!(
            s0.applied_v,
            [0.0, 0.0],
            "{kind:?}: nothing applied before t = 0"
        );
        assert_eq!(s0.y_m, [0.0, 0.0]);
        assert_eq!(plant.tick(), 0);
        let s1 = plant
            .exchange(&Command {
                volts: [f64::NAN, 1.0],
            })
            .unwrap();
        // Call 1 applies call 0's command, through the DAC: 5 V -> code 71, -20 V -> -9 V.
        assert_eq!(s1.applied_v, [71.0 * lsb, -9.0], "{kind:?}");
        assert_eq!((s1.tick, plant.tick()), (1, 1));
        let s2 = plant.exchange(&Command::ZERO).unwrap();
        // A NaN command outputs 0 V.
        assert_eq!(s2.applied_v[0], 0.0);
        assert_eq!(s2.applied_v[1], (1.0f64 / lsb).round() * lsb);
        assert!((s2.t_s - 0.005).abs() < 1e-15);
        // Encoder quantisation: every reading is a whole count.
        for _ in 0..200 {
            let s = plant.exchange(&Command { volts: [3.0, 3.0] }).unwrap();
            for i in 0..2 {
                let q = p.metres_per_count(i);
                let c = s.y_m[i] / q;
                assert!((c - c.round()).abs() < 1e-9, "{kind:?}: {c}");
            }
        }
    }
}

#[test]
fn measurement_noise_has_its_deviation_and_the_truth_stays_clean() {
    let p = paper();
    let cfg = PlantConfig::new(PlantKind::Linear).with_sensors(SensorConfig {
        encoder: false,
        dac: true,
        noise_std_m: 1e-4,
    });
    let mut plant = cfg.build(&p).unwrap();
    let t = run(
        plant.as_mut(),
        sim::InitialState::REST,
        20_000,
        prbs_commands(2.0, 10),
    );
    let e: Vec<f64> = t.iter().map(|t| t.sample.y_m[0] - t.truth.x_m[0]).collect();
    let sd = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    assert!((sd - 1e-4).abs() < 5e-6, "{sd}");
}

#[test]
fn the_pose_is_a_drawable_rig() {
    let p = paper();
    for kind in ["rapier", "linear", "arx"] {
        let mut plant = from_scenario(kind);
        let t = run(
            plant.as_mut(),
            sim::InitialState::REST,
            400,
            prbs_commands(5.0, 10),
        );
        let pose = plant.pose();
        let truth = t[t.len() - 1].truth;
        let eq = p.equilibrium_m();
        for i in 0..2 {
            assert_eq!(pose.x_m[i], truth.x_m[i], "{kind}");
            assert!((pose.y_m[i] - eq[i] - pose.x_m[i]).abs() < 1e-12);
            assert!(pose.spring_length_m[i] > 0.0);
            let r = p.motor(i).pinion_radius_m;
            assert!((pose.pinion_angle_rad[i] * r - pose.x_m[i]).abs() < 1e-12);
        }
        // 400 exchanges return samples 0..=399.
        assert!((pose.t_s - 399.0 * 0.0025).abs() < 1e-12, "{}", pose.t_s);
        // Wheel 1 runs at 3 Hz: after a second it has turned about 3 times (less its spin-up).
        let turns = pose.wheel_angle_rad[0] / (2.0 * std::f64::consts::PI);
        assert!(turns > 2.5 && turns < 3.1, "{kind}: {turns}");
        assert_eq!(pose.wheel_angle_rad[0], truth.wheel_angle_rad[0]);
        // A pose is a pure read.
        assert_eq!(plant.pose(), pose);
    }
}
