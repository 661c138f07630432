//! `rig transmissibility` against independent truth: on the linear plant (eq. 1 discretised
//! exactly, ideal sensors, below saturation) the measured suppression ratios must be those of the
//! loop's exact frequency response, computed here from the plant's own discrete matrices and the
//! law's documented equations, not from `controller::freq` or the model the law was designed on.

mod common;
use common::{assets, rig, tmp};
use controller::design::design;
use nalgebra::{Complex, DMatrix};
use sim::config::{PlantConfig, PlantKind, SensorConfig};
use sim::scenario::{LawSection, LoadedScenario, default_pid};
use sim::transmissibility::{TransmitLaw, TransmitSpec, run};
use sim::{LinearPlant, TICK_S};
use std::f64::consts::PI;

type C = Complex<f64>;

/// The paper's 05 scenario with ideal sensors (no encoder or DAC quantisation).
fn base() -> LoadedScenario {
    let mut l =
        LoadedScenario::load(&assets().join("scenarios/paper/05-vibration-suppression.toml"))
            .expect("paper 05");
    l.scenario.plant.sensors = SensorConfig::IDEAL;
    l
}

/// The linear plant's responses at f: (from the voltages [m/V], from the forces [m/N]), 2×2 each,
/// y = C z with C picking x₁, x₂ (states 0 and 2).
fn plant_response(l: &LoadedScenario, f_hz: f64) -> (DMatrix<C>, DMatrix<C>) {
    let lp = LinearPlant::new(
        &l.params,
        &PlantConfig::new(PlantKind::Linear).with_sensors(SensorConfig::IDEAL),
    )
    .expect("linear plant");
    let (ad, bd) = lp.discrete_matrices();
    let n = ad.nrows();
    let z = C::from_polar(1.0, 2.0 * PI * f_hz * TICK_S);
    // zI − A_d.
    let mut m = DMatrix::<C>::from_fn(n, n, |i, j| C::new(-ad[(i, j)], 0.0));
    for i in 0..n {
        m[(i, i)] += z;
    }
    let inv = m.try_inverse().expect("no plant pole on the unit circle");
    let mut g = DMatrix::<C>::zeros(2, 4);
    for (row, state) in [(0, 0), (1, 2)] {
        for col in 0..4 {
            g[(row, col)] = (0..n).map(|k| inv[(state, k)] * bd[(k, col)]).sum();
        }
    }
    (g.columns(0, 2).into_owned(), g.columns(2, 2).into_owned())
}

/// The controller K(z) from y to u [V/m] of `law` at f, from its own equations.
fn controller_response(l: &LoadedScenario, law: TransmitLaw, f_hz: f64) -> DMatrix<C> {
    let zi = C::from_polar(1.0, -2.0 * PI * f_hz * TICK_S);
    let one = C::new(1.0, 0.0);
    match law {
        TransmitLaw::Pid => {
            // PidAxis (docs/design.md §7): Kp + Ki·T·z⁻¹/(1 − z⁻¹) + Kd/(Tf+T)·(1 − z⁻¹)/(1 − α z⁻¹).
            let mut k = DMatrix::<C>::zeros(2, 2);
            for i in 0..2 {
                let g = default_pid(i);
                let tf = g.derivative_filter_s;
                let alpha = tf / (tf + TICK_S);
                k[(i, i)] = C::new(g.kp_v_per_m, 0.0)
                    + zi * (g.ki_v_per_m_s * TICK_S) / (one - zi)
                    + (one - zi) * (g.kd_v_s_per_m / (tf + TICK_S)) / (one - zi * alpha);
            }
            k
        }
        TransmitLaw::FixedRst => {
            let model = l.model.as_ref().expect("θ(0)");
            let spec = l.scenario.law.design_spec(TICK_S).expect("a design spec");
            let rst = design(model, &spec).expect("design at θ(0)").rst;
            let z = zi.inv();
            let r = rst.r_poly().eval_z(z);
            let s = rst.s_poly().eval_z(z);
            // u = S̃ R⁻¹ e with e in mm: ×1000 for metres.
            s * r.try_inverse().expect("R invertible") * C::new(1000.0, 0.0)
        }
        _ => unreachable!("only fixed laws have a closed form"),
    }
}

/// The exact ratio per mass: the open-loop phasor Y_ol = G_d F (both wheels in phase, amplitude
/// m·e·ω²), the closed loop S·Y_ol with S = (I + G_V z⁻¹ K)⁻¹ (one tick of computation delay).
fn truth(l: &LoadedScenario, law: TransmitLaw, f_hz: f64) -> ([f64; 2], [f64; 2]) {
    let (gv, gd) = plant_response(l, f_hz);
    let w = 2.0 * PI * f_hz;
    let force = DMatrix::from_fn(2, 1, |i, _| {
        let wh = l.params.wheel(i);
        C::new(wh.eccentric_mass_kg * wh.eccentric_radius_m * w * w, 0.0)
    });
    let y_ol = &gd * &force;
    let zi = C::from_polar(1.0, -w * TICK_S);
    let k = controller_response(l, law, f_hz);
    let s = (DMatrix::<C>::identity(2, 2) + &gv * k * zi)
        .try_inverse()
        .expect("closed loop");
    let y_cl = s * &y_ol;
    let amp = [y_ol[(0, 0)].norm(), y_ol[(1, 0)].norm()];
    (
        amp,
        [amp[0] / y_cl[(0, 0)].norm(), amp[1] / y_cl[(1, 0)].norm()],
    )
}

#[test]
fn on_the_linear_plant_measured_ratios_are_the_exact_loops() {
    let l = base();
    assert!(matches!(l.scenario.law, LawSection::SelfTuning { .. }));
    let f_hz = vec![2.5, 4.0, 6.0];
    let spec = TransmitSpec {
        f_hz: f_hz.clone(),
        laws: vec![TransmitLaw::Pid, TransmitLaw::FixedRst],
        plant: Some(PlantKind::Linear),
        settle_min_s: 1.5,
        measure_min_s: 2.0,
        ..TransmitSpec::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let res = run(&l, &spec, &pool, &|| {}).expect("sweep");
    assert_eq!(res.points.len(), 3 * 3 * 2);
    for &f in &f_hz {
        // The open loop: the wheels' force m·e·ω² through the plant.
        let (amp, _) = truth(&l, TransmitLaw::Pid, f);
        for (mass, amp) in amp.iter().enumerate() {
            let p = res.point(f, TransmitLaw::OpenLoop, mass).unwrap();
            let rel = p.amplitude_m / amp - 1.0;
            assert!(
                rel.abs() < 0.01,
                "open loop at {f} Hz, M{}: {} m vs {} m",
                mass + 1,
                p.amplitude_m,
                amp
            );
            assert_eq!(p.ratio, Some(1.0));
        }
        for law in [TransmitLaw::Pid, TransmitLaw::FixedRst] {
            let (_, want) = truth(&l, law, f);
            for (mass, want) in want.iter().enumerate() {
                let p = res.point(f, law, mass).unwrap();
                assert!(p.saturation_fraction == 0.0, "{law:?} saturates at {f} Hz");
                let got = p.ratio.expect("a ratio");
                assert!(
                    (got / want - 1.0).abs() < 0.03,
                    "{law:?} at {f} Hz, M{}: measured {got:.4} vs exact {want:.4}",
                    mass + 1
                );
                // The prediction on the law's own model (θ(0), identified on the rapier rig) is
                // the CLI's; it is an approximation of the exact loop, and only checked for
                // being there and finite.
                assert!(p.predicted_ratio.is_some_and(f64::is_finite));
            }
        }
    }
}

#[test]
fn the_cli_writes_csv_and_png() {
    let out = tmp("transmissibility", "cli");
    let o = rig()
        .args([
            "transmissibility",
            "--plant",
            "linear",
            "--f-min",
            "4",
            "--f-max",
            "8",
            "--points",
            "2",
            "--laws",
            "pid",
            "--settle-s",
            "1",
            "--measure-s",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("transmissibility.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("f_hz,law,mass,amplitude_m,ratio,")
    );
    // 2 frequencies × (open loop, PID) × 2 masses.
    assert_eq!(lines.clone().count(), 8);
    assert!(lines.any(|r| r.contains(",pid,M2,")));
    let png = image::open(out.join("transmissibility.png")).unwrap();
    assert_eq!((png.width(), png.height()), (1400, 1000));
    let bad = rig()
        .args(["transmissibility", "--laws", "lqr", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown law `lqr`"));
}

/// Issue 21's yardstick for laws without a rejection: `m{i}.attenuation_db` (a sine fitted at the
/// wheel's angle on the true positions, against the same scenario with the law off,
/// `metrics.suppression`) on the linear plant with ideal sensors, for a fixed RST (the pole
/// placement on θ(0)) and the PID, must be 20·log10 of the exact loop's ratio
/// |Y_ol,i| / |(S Y_ol)_i| at the wheels' speed ([`truth`]: the plant's own discrete matrices and
/// the laws' equations), within 0.02 dB (measured: equal to the printed 0.001 dB at 4, 6 and 9 Hz;
/// the window starts after max(2 s, 10 periods), when the loop's transient has decayed).
#[test]
fn the_attenuation_metric_of_a_fixed_law_is_the_exact_loops() {
    use controller::metrics::Window;
    use sim::experiment::{RunOptions, run as run_scenario};
    let l = base();
    for law in [TransmitLaw::FixedRst, TransmitLaw::Pid] {
        for f in [4.0, 6.0, 9.0] {
            let spec = TransmitSpec {
                f_hz: vec![f],
                laws: vec![law],
                plant: Some(PlantKind::Linear),
                settle_min_s: 2.0,
                measure_min_s: 3.0,
                ..TransmitSpec::default()
            };
            let mut p = sim::transmissibility::point_scenario(&l, &spec, law, f).expect("scenario");
            p.scenario.metrics.suppression = true;
            p.scenario.metrics.window = Window {
                start_s: spec.settle_s(f),
                end_s: None,
            };
            let out = run_scenario(&p, RunOptions::default()).expect("run");
            let (_, want) = truth(&l, law, f);
            for (i, want) in want.iter().enumerate() {
                let m = |n: &str| out.metrics.get(&format!("m{}.{n}", i + 1)).copied();
                assert_eq!(
                    m("saturation_fraction"),
                    Some(0.0),
                    "{law:?} saturates at {f} Hz"
                );
                let got = m("attenuation_db").expect("an attenuation");
                let want_db = 20.0 * want.log10();
                eprintln!(
                    "{law:?} {f} Hz M{}: {got:.3} dB, exact {want_db:.3} dB",
                    i + 1
                );
                assert!(
                    (got - want_db).abs() < 0.02,
                    "{law:?} at {f} Hz, M{}: measured {got:.2} dB vs exact {want_db:.2} dB",
                    i + 1
                );
            }
        }
    }
}
