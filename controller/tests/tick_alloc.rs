//! The self-tuning tick allocates nothing after the first tick: a counting global allocator
//! counts this thread's allocations while the law runs 4000 ticks of data that make it redesign
//! on most of them (the premise is checked too), in the paper's configuration and with the
//! options a user turns on most (LS with forgetting, conditioning under saturation, the roll-off
//! factor, auxiliary poles, projection, leakage and the sensor dead zone), and with the
//! narrow-band rejection around the law while both its Q sections are on.
//!
//! Not covered (they allocate by design, and are off in the paper's law): the excitation gate
//! (an eigenvalue decomposition per tick) and the supervisor (a margin check every
//! `every_ticks`).

#[path = "../benches/common/mod.rs"]
mod common;
#[path = "common/counting_alloc.rs"]
mod counting_alloc;

use common::{PAPER_RIG, TABLE1, rejecting, samples, tone_config, tone_samples};
use controller::arx::ArxModel;
use controller::estimator::{EstimatorConfig, Projection, SensorDeadZone};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use counting_alloc::allocations;

/// Runs `law` over `data` with reference `r_m`; returns (allocations after the first tick,
/// ticks that redesigned, ticks that saturated).
fn run(
    law: &mut dyn ControlLaw,
    data: &[controller::io::Sample],
    r_m: [f64; 2],
) -> (u64, usize, usize) {
    law.step(&data[0], &r_m);
    let before = allocations();
    let mut redesigns = 0;
    let mut saturated = 0;
    for s in &data[1..] {
        law.step(s, &r_m);
        let d = law.diagnostics();
        let e = d.estimator.unwrap_or_default();
        redesigns += usize::from(!e[0].dead_zone_active || !e[1].dead_zone_active);
        saturated += usize::from(d.saturated.iter().any(|s| *s));
    }
    (allocations() - before, redesigns, saturated)
}

fn model() -> ArxModel {
    ArxModel::from_toml_str(TABLE1, "table1").expect("table 1")
}

#[test]
fn the_paper_self_tuning_tick_allocates_nothing_after_the_first() {
    let model = model();
    let data = samples(&model, true, 4000);
    let mut law = SelfTuning::new(model, SelfTuningConfig::default()).expect("law");
    let (allocs, redesigns, _) = run(&mut law, &data, [0.0, 0.0]);
    assert!(
        redesigns > 3000,
        "premise: only {redesigns} of 3999 ticks redesigned"
    );
    assert_eq!(
        allocs, 0,
        "{allocs} allocations in 3999 ticks after the first"
    );
}

#[test]
fn forgetting_rls_and_the_robust_options_allocate_nothing_either() {
    let model = model();
    let data = samples(&model, true, 4000);
    let rls = SelfTuningConfig {
        estimator: EstimatorConfig::paper_ls(),
        ..Default::default()
    };
    let robust = SelfTuningConfig {
        estimator: EstimatorConfig::ConstantTraceDeadZone {
            c1: 0.001,
            c2: 1e-6,
            a_bar: 1.0,
            delta: 0.0001,
            c_bar: 0.0,
            p0: 0.1,
            dead_zone: Some(SensorDeadZone {
                quantisation_mm: 0.0005,
                noise_std_mm: 0.0,
                k: 1.0,
            }),
            projection: Some(Projection {
                a_rel: 0.5,
                ..Default::default()
            }),
            excitation: None,
            leakage: 1e-5,
        },
        roll_off: true,
        aux_pole: 0.3,
        ..Default::default()
    };
    for (name, cfg) in [("rls_forgetting", rls), ("robust options", robust)] {
        let mut law = SelfTuning::new(model.clone(), cfg).expect("law");
        let (allocs, redesigns, _) = run(&mut law, &data, [0.0, 0.0]);
        assert!(
            redesigns > 1000,
            "{name}: premise: only {redesigns} redesigns"
        );
        assert_eq!(
            allocs, 0,
            "{name}: {allocs} allocations after the first tick"
        );
    }
}

#[test]
fn conditioning_under_saturation_allocates_nothing() {
    let model = model();
    let data = samples(&model, true, 4000);
    let cfg = SelfTuningConfig {
        conditioning: true,
        u_max_v: 0.5,
        ..Default::default()
    };
    let mut law = SelfTuning::new(model, cfg).expect("law");
    // A 5 mm reference step against a 0.5 V rail: the law saturates and back-calculates.
    let (allocs, _, saturated) = run(&mut law, &data, [0.005, -0.005]);
    assert!(saturated > 100, "premise: only {saturated} saturated ticks");
    assert_eq!(allocs, 0, "{allocs} allocations after the first tick");
}

#[test]
fn the_rejection_with_tones_in_the_model_allocates_nothing() {
    let model = ArxModel::from_toml_str(PAPER_RIG, "paper-rig").expect("paper-rig");
    // The rejection's own closed loop with a tone on each output, replayed through a fresh law.
    let data = tone_samples(&model, &mut rejecting(&model, tone_config(0.0)), 4000);
    let mut law = rejecting(&model, tone_config(0.0));
    law.step(&data[0], &[0.0; 2]);
    let before = allocations();
    let mut toned = 0;
    for s in &data[1..] {
        law.step(s, &[0.0; 2]);
        let r = law.diagnostics().rejection.unwrap_or_default();
        toned += usize::from(r.gain.iter().all(|g| *g > 0.5));
    }
    let allocs = allocations() - before;
    assert!(
        toned > 2000,
        "premise: both Q sections on at only {toned} of 3999 ticks"
    );
    assert_eq!(allocs, 0, "{allocs} allocations after the first tick");
}
