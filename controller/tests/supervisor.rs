//! The self-tuning law's supervisor (issue 15): a redesign whose modulus margin or det R's roots
//! break the thresholds is not applied, the last good controller stays exactly, and the trace flag
//! says so; the verdicts are checked against `controller::freq::analyse_loop` on the fine default
//! grid and the roots of det R computed here, not against the supervisor's own numbers.

mod common;
use common::{ArxTestPlant, table1};
use controller::arx::ArxModel;
use controller::control_loop::{MemoryRecorder, References, run_loop};
use controller::design::{DesignSpec, Designer, RstCoefficients};
use controller::freq::{F_MIN_HZ, POINTS_PER_DECADE, analyse_loop, log_grid};
use controller::io::{AXES, Sample};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig, SupervisorConfig};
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
            supervisor: Some(sup),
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
            supervisor,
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
