//! Runs many self-tuning ticks (paper configuration) for instruction counting with callgrind:
//! `valgrind --tool=callgrind target/release/examples/tick_profile redesign|frozen|solve N`.
//! `redesign`: data the estimators keep learning from (every tick redesigns); `frozen`: data the
//! model predicts exactly (the dead zone holds θ, no redesign); `solve`: the Diophantine solve
//! alone; `timed N`: the mean wall time per tick over N passes of the redesign data. Instruction
//! counts are repeatable where wall time on this shared machine is not.

#[path = "../benches/common/mod.rs"]
mod common;

use common::{TABLE1, samples};
use controller::arx::ArxModel;
use controller::design::{DesignSpec, Designer};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use std::hint::black_box;

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "redesign".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(4000);
    let model = ArxModel::from_toml_str(TABLE1, "table1").expect("table 1");
    match mode.as_str() {
        "solve" => {
            let mut d = Designer::for_model(&model, DesignSpec::default()).expect("designer");
            for _ in 0..n {
                black_box(d.solve_theta(black_box(model.theta())).ok());
            }
        }
        "timed" => {
            // Wall time per tick over `n` passes of the 4000-tick redesign data (reset between
            // passes, as the criterion bench does), for comparison with the criterion median.
            let data = samples(&model, true, 4000);
            let mut law = SelfTuning::new(model.clone(), SelfTuningConfig::default()).expect("law");
            let t0 = std::time::Instant::now();
            for _ in 0..n.max(1) {
                for s in &data {
                    black_box(law.step(black_box(s), &[0.0, 0.0]));
                }
                law.reset();
            }
            let per = t0.elapsed().as_secs_f64() / (n.max(1) * data.len()) as f64;
            eprintln!(
                "timed: {:.3} µs per tick (mean of {} ticks)",
                per * 1e6,
                n.max(1) * 4000
            );
        }
        m => {
            let data = samples(&model, m == "redesign", n);
            let mut law = SelfTuning::new(model.clone(), SelfTuningConfig::default()).expect("law");
            let mut redesigns = 0;
            for s in &data {
                black_box(law.step(black_box(s), &[0.0, 0.0]));
                let e = law.diagnostics().estimator.unwrap_or_default();
                if !e[0].dead_zone_active || !e[1].dead_zone_active {
                    redesigns += 1;
                }
            }
            let held = law
                .diagnostics()
                .design
                .as_ref()
                .map_or(0, |d| d.held_ticks);
            eprintln!(
                "{m}: {n} ticks, {redesigns} redesigns, {held} ticks holding the last good design"
            );
        }
    }
}
