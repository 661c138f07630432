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
//!   These data hold no tone, so every Q section sits at gain 0 (the design sweep is skipped);
//! * `rejection_tone`, `redesign_tone`: the rejection's own closed loop on the perturbed
//!   `paper-rig.toml` plant (the paper scenarios' model; the law starts from it) with a ±0.5 V PRBS on the command and a tone on each output equation (0.5 mm at 7 Hz,
//!   0.3 mm at 5 Hz), replayed through the law with and without the rejection: the trackers find
//!   the tones within the first second of each pass, so both Q sections are on and the design
//!   sweep runs on most ticks (the example counts them); the ratio of the two is the rejection's
//!   cost with tones in the model.
//!
//! The data are always the same 4000 samples, cycled (the law is reset at each wrap, as the
//! criterion bench does), so the set-up costs the same whatever TICKS is: the difference of two
//! runs' instruction counts divided by the difference of their TICKS is the cost of one tick
//! (scripts/perf-report does this). Instruction counts are repeatable where wall time on this
//! shared machine is not.

#[path = "../benches/common/mod.rs"]
mod common;

use common::{PAPER_RIG, TABLE1, rejecting, samples, tone_config, tone_samples};
use controller::arx::ArxModel;
use controller::design::{DesignSpec, Designer};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use std::hint::black_box;

/// Samples per pass of the data.
const PASS: usize = 4000;

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "redesign".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(PASS);
    let mut cfg = SelfTuningConfig {
        redesign_threshold: args
            .next()
            .and_then(|s| s.parse().ok())
            .unwrap_or(controller::law::DEFAULT_REDESIGN_THRESHOLD),
        ..Default::default()
    };
    if mode.ends_with("_tone") {
        cfg = tone_config(cfg.redesign_threshold);
    }
    let model = if mode.ends_with("_tone") {
        ArxModel::from_toml_str(PAPER_RIG, "paper-rig").expect("paper-rig")
    } else {
        ArxModel::from_toml_str(TABLE1, "table1").expect("table 1")
    };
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
        "redesign" | "frozen" | "timed" | "rejection" | "rejection_frozen" | "rejection_tone"
        | "redesign_tone" => {
            let rejecting = |model: &ArxModel| rejecting(model, cfg.clone());
            let data = if mode.ends_with("_tone") {
                // The rejection's own closed loop, so its sections are on as in a run.
                tone_samples(&model, &mut rejecting(&model), PASS)
            } else {
                samples(&model, mode != "frozen" && mode != "rejection_frozen", PASS)
            };
            let st = SelfTuning::new(model.clone(), cfg.clone()).expect("law");
            let (mut plain, mut rejecting) = if mode.starts_with("rejection") {
                (None, Some(rejecting(&model)))
            } else {
                (Some(st), None)
            };
            let law: &mut dyn ControlLaw = match (&mut plain, &mut rejecting) {
                (Some(p), _) => p,
                (None, Some(r)) => r,
                (None, None) => unreachable!("one law is built"),
            };
            let mut redesigns = 0usize;
            // Ticks with both Q sections on (gain > 0.5): the tones are in the model.
            let mut toned = 0usize;
            let t0 = std::time::Instant::now();
            for k in 0..n {
                if k > 0 && k % PASS == 0 {
                    law.reset();
                }
                black_box(law.step(black_box(&data[k % PASS]), &[0.0, 0.0]));
                let e = law.diagnostics().estimator.unwrap_or_default();
                redesigns += usize::from(!e[0].dead_zone_active || !e[1].dead_zone_active);
                let rej = law.diagnostics().rejection;
                toned += usize::from(rej.is_some_and(|r| r.gain.iter().all(|g| *g > 0.5)));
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
                    None => eprintln!(
                        "{mode}: {n} ticks, {redesigns} redesigns due, {toned} with both Q \
                         sections on"
                    ),
                }
            }
        }
        other => {
            eprintln!(
                "tick_profile: unknown mode `{other}` (redesign, frozen, solve, timed, rejection, \
                 rejection_frozen, rejection_tone or redesign_tone)"
            );
            std::process::exit(2);
        }
    }
}
