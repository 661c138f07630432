//! Runs many self-tuning ticks (paper configuration) for instruction counting with callgrind:
//! `valgrind --tool=callgrind target/release/examples/tick_profile MODE TICKS [KAPPA]`
//! (KAPPA: the redesign rule's threshold, `SelfTuningConfig::redesign_threshold`; default its
//! default).
//!
//! * `redesign`: data the estimators keep learning from (most ticks leave the dead zone and
//!   redesign);
//! * `frozen`: data the model predicts exactly (the dead zone holds θ, no redesign);
//! * `solve`: the Diophantine solve alone, TICKS times;
//! * `timed`: the mean wall time per tick over TICKS ticks of the redesign data;
//! * `rejection`, `rejection_frozen`: the `redesign` and `frozen` ticks with the narrow-band
//!   rejection around the law ([`controller::rejection::Rejecting`], tones estimated, defaults):
//!   observer, two trackers, the Q sections' design and filters on top of the self-tuning tick.
//!
//! The data are always the same 4000 samples, cycled (the law is reset at each wrap, as the
//! criterion bench does), so the set-up costs the same whatever TICKS is: the difference of two
//! runs' instruction counts divided by the difference of their TICKS is the cost of one tick
//! (scripts/perf-report does this). Instruction counts are repeatable where wall time on this
//! shared machine is not.

#[path = "../benches/common/mod.rs"]
mod common;

use common::{TABLE1, samples};
use controller::arx::ArxModel;
use controller::design::{DesignSpec, Designer};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use controller::rejection::{Rejecting, RejectionConfig};
use std::hint::black_box;

/// Samples per pass of the data.
const PASS: usize = 4000;

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "redesign".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(PASS);
    let cfg = SelfTuningConfig {
        redesign_threshold: args
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or(controller::law::DEFAULT_REDESIGN_THRESHOLD),
        ..Default::default()
    };
    let model = ArxModel::from_toml_str(TABLE1, "table1").expect("table 1");
    match mode.as_str() {
        "solve" => {
            let mut d = Designer::for_model(&model, DesignSpec::default()).expect("designer");
            let mut out = d.solve(&model).expect("design");
            for _ in 0..n {
                black_box(
                    d.solve_theta_into(black_box(model.theta()), &mut out)
                        .is_ok(),
                );
            }
        }
        "redesign" | "frozen" | "timed" | "rejection" | "rejection_frozen" => {
            let data = samples(&model, mode != "frozen" && mode != "rejection_frozen", PASS);
            let st = SelfTuning::new(model.clone(), cfg).expect("law");
            let (mut plain, mut rejecting) = if mode.starts_with("rejection") {
                let r = Rejecting::new(
                    Box::new(st),
                    RejectionConfig::adaptive(),
                    (model.outputs(), model.na(), model.nb()),
                    DesignSpec::default().d,
                    controller::io::TICK_S,
                    1000.0,
                    9.0,
                )
                .expect("rejection");
                (None, Some(r))
            } else {
                (Some(st), None)
            };
            let law: &mut dyn ControlLaw = match (&mut plain, &mut rejecting) {
                (Some(p), _) => p,
                (None, Some(r)) => r,
                (None, None) => unreachable!("one law is built"),
            };
            let mut redesigns = 0usize;
            let t0 = std::time::Instant::now();
            for k in 0..n {
                if k > 0 && k % PASS == 0 {
                    law.reset();
                }
                black_box(law.step(black_box(&data[k % PASS]), &[0.0, 0.0]));
                let e = law.diagnostics().estimator.unwrap_or_default();
                redesigns += usize::from(!e[0].dead_zone_active || !e[1].dead_zone_active);
            }
            let per = t0.elapsed().as_secs_f64() / n.max(1) as f64;
            if mode == "timed" {
                eprintln!("timed: {:.3} µs per tick (mean of {n} ticks)", per * 1e6);
            } else {
                match &plain {
                    Some(st) => {
                        let (solves, skipped) = st.redesign_counts();
                        eprintln!(
                            "{mode}: {n} ticks, {redesigns} redesigns due ({solves} solves, \
                             {skipped} skipped by the redesign rule)"
                        );
                    }
                    None => eprintln!("{mode}: {n} ticks, {redesigns} redesigns due"),
                }
            }
        }
        other => {
            eprintln!(
                "tick_profile: unknown mode `{other}` (redesign, frozen, solve, timed, rejection or rejection_frozen)"
            );
            std::process::exit(2);
        }
    }
}
