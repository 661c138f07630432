//! The self-tuning law's supervisor (issue 15): a redesign whose modulus margin or det R's roots
//! break the thresholds is not applied, the last good controller stays exactly, and the trace flag
//! says so; the verdicts are checked against `controller::freq::analyse_loop` on the fine default
//! grid and the roots of det R computed here, not against the supervisor's own numbers.

mod common;
use common::{ArxTestPlant, table1};
use controller::arx::ArxModel;
use controller::control_loop::{MemoryRecorder, References, run_loop};
use controller::design::{DesignSpec, Designer, RstCoefficients};
use controller::estimator::EstimatorConfig;
use controller::freq::{F_MIN_HZ, POINTS_PER_DECADE, analyse_loop, log_grid};
use controller::io::{AXES, Sample};
use controller::law::{
    ControlLaw, PredictionErrorFallback, SelfTuning, SelfTuningConfig, SupervisorConfig,
};
use controller::signal::Signal;

const PAPER_RIG: &str = include_str!("../../assets/models/paper-rig.toml");

fn rig_model() -> ArxModel {
    ArxModel::from_toml_str(PAPER_RIG, "paper-rig.toml").expect("paper-rig parses")
}

/// θ(0) with b(1,1)₁ (row 0, column 4) times `factor`.
fn with_b11(model: &ArxModel, factor: f64) -> ArxModel {
    let mut t = model.theta().clone();
    t[(0, 4)] *= factor;
    let mut m = model.clone();
    m.set_theta(t).expect("finite θ");
    m
}

fn design(model: &ArxModel) -> RstCoefficients {
    Designer::for_model(model, DesignSpec::default())
        .and_then(|mut d| d.solve(model))
        .expect("a design")
}

/// ΔM on the fine default grid (100 points per decade).
fn fine_margin(model: &ArxModel, rst: &RstCoefficients) -> f64 {
    let grid = log_grid(F_MIN_HZ, model.sample_rate_hz(), POINTS_PER_DECADE);
    analyse_loop(model, rst, 2, &grid)
        .expect("analysis")
        .modulus_margin
}

fn max_r_root(rst: &RstCoefficients) -> f64 {
    rst.r_poly()
        .roots()
        .expect("roots")
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// A sample at rest: y = 0, u = 0, so the estimators see no error and keep θ.
fn rest(tick: u64) -> Sample {
    Sample {
        tick,
        t_s: tick as f64 / 400.0,
        ..Default::default()
    }
}

fn law(sup: SupervisorConfig) -> SelfTuning {
    SelfTuning::new(
        rig_model(),
        SelfTuningConfig {
            supervisor: Some(Box::new(sup)),
            ..SelfTuningConfig::default()
        },
    )
    .expect("law")
}

fn fallback(l: &SelfTuning) -> bool {
    l.diagnostics()
        .design
        .as_ref()
        .is_some_and(|s| s.supervisor_fallback)
}

#[test]
fn a_design_with_a_small_modulus_margin_is_rejected_and_the_last_good_controller_stays() {
    let good = rig_model();
    let bad = with_b11(&good, -0.5);
    // Independent truth: the fine-grid margins of the two designs straddle the threshold 0.35.
    let (dm_good, dm_bad) = (
        fine_margin(&good, &design(&good)),
        fine_margin(&bad, &design(&bad)),
    );
    assert!(
        dm_good > 0.4 && dm_bad < 0.3,
        "ΔM good {dm_good}, bad {dm_bad}"
    );
    let mut l = law(SupervisorConfig {
        modulus_margin_min: 0.35,
        max_r_root: 1e9,
        every_ticks: 40,
        grid_points: 31,
        ..SupervisorConfig::default()
    });
    let before = l.coefficients().clone();
    l.set_estimate(&bad).unwrap();
    l.step(&rest(0), &[0.0; AXES]);
    assert!(fallback(&l), "the supervisor must engage");
    assert_eq!(
        l.coefficients(),
        &before,
        "R, S̃ must stay exactly the last good ones"
    );
    let dm = l
        .diagnostics()
        .design
        .as_ref()
        .and_then(|s| s.modulus_margin);
    assert!(
        dm.is_some_and(|v| (v - dm_bad).abs() < 0.02 * dm_bad),
        "{dm:?} vs {dm_bad}"
    );
    // A good estimate is judged only `every_ticks` = 40 law ticks after the last verdict (tick 0),
    // then applied and released.
    let slightly = with_b11(&good, 0.9);
    l.set_estimate(&slightly).unwrap();
    for k in 1..40 {
        l.step(&rest(k), &[0.0; AXES]);
        assert!(fallback(&l), "tick {k}: judged again before every_ticks");
    }
    l.step(&rest(40), &[0.0; AXES]);
    assert!(!fallback(&l));
    assert_eq!(l.coefficients(), &design(&slightly));
}

#[test]
fn a_design_with_an_unstable_r_is_rejected() {
    let good = rig_model();
    let bad = with_b11(&good, -0.5);
    assert!(max_r_root(&design(&good)) < 0.9);
    assert!(max_r_root(&design(&bad)) > 1.1);
    let mut l = law(SupervisorConfig {
        modulus_margin_min: 0.0,
        max_r_root: 1.0,
        ..SupervisorConfig::default()
    });
    let before = l.coefficients().clone();
    l.set_estimate(&bad).unwrap();
    l.step(&rest(0), &[0.0; AXES]);
    assert!(fallback(&l));
    assert_eq!(l.coefficients(), &before);
    // The controller applied is still the good one: its output on a unit error matches a fresh
    // law on θ(0) without a supervisor.
    let mut plain = SelfTuning::new(good.clone(), SelfTuningConfig::default()).unwrap();
    let mut s = rest(1);
    s.y_m = [-1e-4, 0.0];
    let u_sup = l.step(&s, &[0.0; AXES]).volts;
    let _ = plain.step(&rest(0), &[0.0; AXES]);
    let u_plain = plain.step(&s, &[0.0; AXES]).volts;
    assert_eq!(u_sup, u_plain);
}

#[test]
fn the_coarse_grid_finds_the_fine_grids_margin() {
    // Table 1 with b(1,1)₂ halved: a design whose sensitivity peaks at Nyquist.
    let mut t = table1().theta().clone();
    t[(0, 5)] *= 0.5;
    let mut m = table1();
    m.set_theta(t).unwrap();
    let rst = design(&m);
    let sup = SupervisorConfig::default();
    let grid = sup.grid(400.0);
    assert_eq!(grid.len(), 31);
    assert_eq!(grid[30], 200.0);
    let v = sup.judge(&m, &rst, 2, &grid);
    let fine = fine_margin(&m, &rst);
    assert!(fine < 0.2, "{fine}");
    assert!(
        (v.modulus_margin - fine).abs() <= 0.05 * fine,
        "{v:?} vs {fine}"
    );
    assert!(!v.good);
}

#[test]
fn a_supervisor_that_passes_everything_every_tick_changes_nothing() {
    // Adaptation from a wrong θ(0) on the true plant: the designs change every tick.
    let truth = rig_model();
    let wrong = with_b11(&truth, 1.5);
    let run = |supervisor: Option<SupervisorConfig>| {
        let cfg = SelfTuningConfig {
            supervisor: supervisor.map(Box::new),
            ..SelfTuningConfig::default()
        };
        let mut st = SelfTuning::new(wrong.clone(), cfg).unwrap();
        let mut plant = ArxTestPlant::new(truth.clone());
        let sq = Signal::Square {
            amplitude: 0.002,
            frequency_hz: 1.3,
            offset: 0.0,
        };
        let mut refs = References::new(&[sq.clone(), sq], 1.0 / 400.0).unwrap();
        let mut rec = MemoryRecorder::default();
        run_loop(&mut plant, &mut st, &mut refs, 2000, &mut rec).unwrap();
        let u: Vec<[f64; AXES]> = rec.ticks.iter().map(|t| t.command.volts).collect();
        (u, st.coefficients().clone())
    };
    let (plain, c_plain) = run(None);
    let (sup, c_sup) = run(Some(SupervisorConfig {
        modulus_margin_min: 0.0,
        max_r_root: f64::INFINITY,
        every_ticks: 1,
        grid_points: 31,
        ..SupervisorConfig::default()
    }));
    assert_eq!(c_plain, c_sup);
    assert!(
        c_plain != design(&wrong),
        "the run must adapt for the test to mean something"
    );
    assert_eq!(plain, sup);
}

/// The cost of one verdict (release: `cargo test --release -p controller --test supervisor
/// cost -- --ignored --nocapture`).
#[test]
#[ignore]
fn cost_of_one_verdict() {
    let m = rig_model();
    let rst = design(&m);
    let sup = SupervisorConfig::default();
    let grid = sup.grid(400.0);
    let n = 2000;
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..n {
        acc += sup.judge(&m, &rst, 2, &grid).modulus_margin;
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    println!(
        "one verdict: {:.1} µs (ΔM {:.4})",
        per * 1e6,
        acc / n as f64
    );
}

/// θ with every b (columns 4..8 of both rows) times `factor`.
fn with_bs(model: &ArxModel, factor: f64) -> ArxModel {
    let mut t = model.theta().clone();
    for r in 0..2 {
        for c in 4..8 {
            t[(r, c)] *= factor;
        }
    }
    let mut m = model.clone();
    m.set_theta(t).expect("finite θ");
    m
}

/// One tick of the record.
#[derive(Clone, Debug)]
struct Tick {
    /// The sample the law saw.
    sample: Sample,
    fallback: bool,
    /// The reason's trace code (0 none, 3 prediction error).
    reason: u8,
    trips: u64,
    /// The controller applied equals the design on θ(0).
    on_rst0: bool,
    /// The estimate equals θ(0).
    theta_is_initial: bool,
    u_v: [f64; AXES],
    /// The controller applied.
    rst: RstCoefficients,
}

/// Runs `law` on `plant` for `n` ticks with a ±2 mm square reference at 1.3 Hz on both axes,
/// calling `event(tick, law, plant)` before each tick.
fn run_with(
    law: &mut SelfTuning,
    plant: &mut ArxTestPlant,
    n: u64,
    mut event: impl FnMut(u64, &mut SelfTuning, &mut ArxTestPlant),
) -> Vec<Tick> {
    use controller::io::RigIo;
    let sq = Signal::Square {
        amplitude: 0.002,
        frequency_hz: 1.3,
        offset: 0.0,
    };
    let mut refs = References::new(&[sq.clone(), sq], 1.0 / 400.0).unwrap();
    let rst0 = design(law.initial_model());
    let mut cmd = controller::io::Command::ZERO;
    let mut out = Vec::new();
    for k in 0..n {
        event(k, law, plant);
        let s = plant.exchange(&cmd).expect("sample");
        let r = refs.next_values();
        cmd = law.step(&s, &r);
        let d = law.diagnostics().design.clone().unwrap_or_default();
        out.push(Tick {
            sample: s,
            fallback: d.supervisor_fallback,
            reason: d.supervisor_reason.map_or(0, |r| r.code()),
            trips: d.prediction_error_trips,
            on_rst0: law.coefficients() == &rst0,
            theta_is_initial: law.model().theta() == law.initial_model().theta(),
            u_v: cmd.volts,
            rst: law.coefficients().clone(),
        });
    }
    out
}

fn pe_supervisor(fallback: PredictionErrorFallback) -> SupervisorConfig {
    SupervisorConfig {
        modulus_margin_min: 0.3,
        max_r_root: 0.98,
        prediction_error_ratio_max: Some(4.0),
        prediction_error_fallback: fallback,
        ..SupervisorConfig::default()
    }
}

/// The margin checks alone, with the same thresholds.
fn margin_supervisor() -> SupervisorConfig {
    SupervisorConfig {
        modulus_margin_min: 0.3,
        max_r_root: 0.98,
        ..SupervisorConfig::default()
    }
}

fn max_abs_y_mm(ticks: &[Tick]) -> f64 {
    ticks
        .iter()
        .flat_map(|t| t.sample.y_m)
        .map(|y| y.abs() * 1e3)
        .fold(0.0, f64::max)
}

/// The paper's modified LS with C1 = 10⁻⁹: an estimator that barely moves, so a wrong model
/// stays wrong.
fn frozen_estimator() -> EstimatorConfig {
    let mut e = EstimatorConfig::paper_modified();
    if let EstimatorConfig::ConstantTraceDeadZone { c1, .. } = &mut e {
        *c1 = 1e-9;
    }
    e
}

fn law_with(sup: Option<SupervisorConfig>, estimator: EstimatorConfig) -> SelfTuning {
    SelfTuning::new(
        rig_model(),
        SelfTuningConfig {
            supervisor: sup.map(Box::new),
            estimator,
            ..SelfTuningConfig::default()
        },
    )
    .expect("law")
}

/// The plant's b's go ×8 at this tick (an amplifier's gain, say).
const CHANGE_TICK: u64 = 800;

#[test]
fn a_plant_change_the_margin_checks_cannot_see_trips_on_the_prediction_error_it_causes() {
    let truth = rig_model();
    let changed = with_bs(&truth, 8.0);
    // Independent truth 1: θ(0)'s controller makes the changed plant's loop unstable.
    let rep = controller::design::analyse(&changed, &DesignSpec::default(), design(&truth));
    let worst = rep
        .closed_loop_poles
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    assert!(worst > 1.0, "max |pole| {worst}");
    let change = |k: u64, _: &mut SelfTuning, p: &mut ArxTestPlant| {
        if k == CHANGE_TICK {
            p.model = changed.clone();
        }
    };
    // The margin checks alone never engage: the estimate, and so the design, barely moves.
    let mut l = law_with(Some(margin_supervisor()), frozen_estimator());
    let ticks = run_with(&mut l, &mut ArxTestPlant::new(truth.clone()), 2000, change);
    assert!(ticks.iter().all(|t| !t.fallback));
    // With the criterion: quiet before the change, tripped after it, on θ(0)'s controller.
    let mut l = law_with(
        Some(pe_supervisor(PredictionErrorFallback::Initial)),
        frozen_estimator(),
    );
    let ticks = run_with(&mut l, &mut ArxTestPlant::new(truth.clone()), 2000, change);
    let trip = ticks.iter().position(|t| t.fallback).expect("a trip") as u64;
    assert!(trip >= CHANGE_TICK, "tripped at {trip}, before the change");
    // Independent truth 2: the trip tick. θ̂ = θ(0) exactly before the change (the plant is the
    // model, e = 0, the dead zone holds), so afterwards e(k) = (θ_new − θ(0))ᵀΨ(k), computed here
    // from the samples. The windows run from the first estimator update (tick max(na, nb) = 2)
    // in blocks of 400; the trip is the first tick whose window sum passes 400 (4 · 0.05 mm)².
    let dtheta = changed.theta() - truth.theta();
    let mut reg = controller::arx::Regressor::new(2, 2, 2);
    let mut sums = [0.0f64; 2];
    let mut expected = None;
    for (k, t) in ticks.iter().enumerate() {
        reg.push_u(&t.sample.applied_v);
        let y_mm = [t.sample.y_m[0] * 1e3, t.sample.y_m[1] * 1e3];
        if k >= 2 {
            if (k - 2) % 400 == 0 {
                sums = [0.0; 2];
            }
            let psi = reg.psi();
            for (i, s) in sums.iter_mut().enumerate() {
                let e: f64 = if k as u64 >= CHANGE_TICK {
                    (0..8).map(|j| dtheta[(i, j)] * psi[j]).sum()
                } else {
                    0.0
                };
                *s += e * e;
            }
            if sums.iter().any(|s| *s > 400.0 * 0.2 * 0.2) {
                expected = Some(k as u64);
                break;
            }
        }
        reg.push_y(&y_mm);
    }
    assert_eq!(Some(trip), expected);
    let t = &ticks[trip as usize];
    assert_eq!(t.reason, 3);
    assert_eq!(t.trips, 1);
    assert!(t.on_rst0 && t.theta_is_initial);
    // The estimator cannot learn the new plant, so the model stays suspect and the fallback
    // holds to the end.
    assert!(ticks[trip as usize..].iter().all(|t| t.fallback));
}

#[test]
fn after_a_trip_the_law_recovers_once_the_estimator_predicts_again() {
    let truth = rig_model();
    let changed = with_bs(&truth, 8.0);
    for mode in [
        PredictionErrorFallback::Initial,
        PredictionErrorFallback::LastGood,
    ] {
        let mut l = law_with(Some(pe_supervisor(mode)), EstimatorConfig::paper_modified());
        let ticks = run_with(
            &mut l,
            &mut ArxTestPlant::new(truth.clone()),
            4000,
            |k, _, p| {
                if k == CHANGE_TICK {
                    p.model = changed.clone();
                }
            },
        );
        let trip = ticks.iter().position(|t| t.fallback).expect("a trip");
        assert!(trip as u64 > CHANGE_TICK, "{mode:?}: tripped at {trip}");
        // `initial` applies θ(0)'s controller; `last_good` the one applied at the end of the last
        // healthy window (windows of 400 from tick 2 end at ticks 401, 801, …).
        match mode {
            PredictionErrorFallback::Initial => assert!(ticks[trip].on_rst0),
            PredictionErrorFallback::LastGood => {
                let last_end = 401 + 400 * ((trip - 402) / 400);
                assert_eq!(ticks[trip].rst, ticks[last_end].rst);
            }
        }
        // `initial` restarts the estimate, `last_good` keeps the one that moved after the change.
        assert_eq!(
            ticks[trip].theta_is_initial,
            mode == PredictionErrorFallback::Initial,
            "{mode:?}"
        );
        let released = trip
            + ticks[trip..]
                .iter()
                .position(|t| !t.fallback)
                .expect("a recovery");
        // A whole healthy window after the trip, at least.
        assert!(released >= trip + 400, "{mode:?}: {trip} → {released}");
        assert!(ticks[released..].iter().all(|t| !t.fallback), "{mode:?}");
        assert_eq!(ticks.last().map(|t| t.trips), Some(1));
        // Adaptive again: the controller moves off θ(0)'s, and the last second tracks the
        // ±2 mm square within 2.5 mm.
        assert!(!ticks.last().unwrap().on_rst0, "{mode:?}");
        let end = max_abs_y_mm(&ticks[3600..]);
        assert!(end < 2.5, "{mode:?}: max |y| {end} mm");
    }
}

#[test]
fn a_criterion_that_never_trips_changes_nothing() {
    // Adaptation from a wrong θ(0) on the true plant, as in the test above without the criterion.
    let truth = rig_model();
    let wrong = with_b11(&truth, 1.5);
    let run = |supervisor: SupervisorConfig| {
        let cfg = SelfTuningConfig {
            supervisor: Some(Box::new(supervisor)),
            ..SelfTuningConfig::default()
        };
        let mut st = SelfTuning::new(wrong.clone(), cfg).unwrap();
        let mut plant = ArxTestPlant::new(truth.clone());
        run_with(&mut st, &mut plant, 2000, |_, _, _| {})
    };
    let off = run(margin_supervisor());
    let on = run(pe_supervisor(PredictionErrorFallback::Initial));
    assert!(on.iter().all(|t| t.trips == 0 && !t.fallback));
    assert!(!off.last().unwrap().on_rst0, "the run must adapt");
    let u = |t: &[Tick]| t.iter().map(|t| t.u_v).collect::<Vec<_>>();
    assert_eq!(u(&off), u(&on));
}

#[test]
fn a_design_set_live_is_judged_by_the_supervisor_like_any_redesign() {
    use controller::law::{ParamKey, ParamValue, Tunable};
    let model = rig_model();
    let spec_with = |zeta: f64| {
        let mut s = DesignSpec::default();
        for a in 0..AXES {
            controller::law::tunable::set_design_param(
                &mut s,
                ParamKey::axis("zeta", a),
                &ParamValue::Real(zeta),
            )
            .unwrap();
        }
        s
    };
    let design_for = |spec: &DesignSpec| {
        Designer::for_model(&model, spec.clone())
            .and_then(|mut d| d.solve(&model))
            .unwrap()
    };
    // Independent truth: ζ = 0.1 gives a fine-grid ΔM below 0.35, ζ = 0.9 above it.
    let (fragile, sound) = (design_for(&spec_with(0.1)), design_for(&spec_with(0.9)));
    let (dm_fragile, dm_sound) = (fine_margin(&model, &fragile), fine_margin(&model, &sound));
    assert!(
        dm_fragile < 0.3 && dm_sound > 0.4,
        "ΔM {dm_fragile} / {dm_sound}"
    );
    // Without a supervisor a live ζ applies at once (today's behaviour).
    let mut plain = SelfTuning::new(model.clone(), SelfTuningConfig::default()).unwrap();
    for a in 0..AXES {
        plain
            .set_param(ParamKey::axis("zeta", a), &ParamValue::Real(0.1))
            .unwrap();
    }
    assert_eq!(plain.coefficients(), &fragile);
    // With one, it waits for the verdict and is refused.
    let mut l = law(SupervisorConfig {
        modulus_margin_min: 0.35,
        max_r_root: 1e9,
        ..SupervisorConfig::default()
    });
    let before = l.coefficients().clone();
    for a in 0..AXES {
        l.set_param(ParamKey::axis("zeta", a), &ParamValue::Real(0.1))
            .unwrap();
    }
    assert_eq!(l.coefficients(), &before, "applied before the verdict");
    l.step(&rest(0), &[0.0; AXES]);
    assert!(fallback(&l), "a refused live design must show");
    assert_eq!(l.coefficients(), &before);
    let status = l.diagnostics().design.clone().unwrap();
    assert_eq!(status.supervisor_reason.map(|r| r.code()), Some(1));
    // The coarse grid can only miss a peak: its ΔM is at least the fine grid's.
    assert!(
        status
            .modulus_margin
            .is_some_and(|v| v < 0.35 && v >= dm_fragile - 1e-12),
        "{:?} vs fine {dm_fragile}",
        status.modulus_margin
    );
    // A sound one is judged at the next allowed tick (40 after the last verdict) and applied.
    for a in 0..AXES {
        l.set_param(ParamKey::axis("zeta", a), &ParamValue::Real(0.9))
            .unwrap();
    }
    for k in 1..40 {
        l.step(&rest(k), &[0.0; AXES]);
        assert_eq!(l.coefficients(), &before, "tick {k}");
    }
    l.step(&rest(40), &[0.0; AXES]);
    assert!(!fallback(&l));
    assert_eq!(l.coefficients(), &sound);
}

/// The cost of the prediction-error criterion per tick, the monitor's push for two outputs
/// (release: `cargo test --release -p controller --test supervisor cost_of_the_prediction -- --ignored
/// --nocapture`).
#[test]
#[ignore]
fn cost_of_the_prediction_error_criterion_per_tick() {
    use controller::law::{MonitorEvent, PredictionErrorMonitor};
    let cfg = SupervisorConfig::default();
    let mut m = PredictionErrorMonitor::new(&cfg, 4.0, 2, 1000.0);
    let n = 10_000_000u64;
    let t0 = std::time::Instant::now();
    let mut trips = 0u64;
    for k in 0..n {
        let e = 0.03 * ((k % 7) as f64 - 3.0);
        if m.push(std::hint::black_box(&[e, -e])) == MonitorEvent::Tripped {
            trips += 1;
        }
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    println!(
        "one tick of the monitor: {:.2} ns ({trips} trips)",
        per * 1e9
    );
}
