//! `rig identify`: offline least squares on a recorded trace, simulated or from the real rig.

use anyhow::{Context, Result};
use clap::Args;
use sim::identify::{TABLE1_DIAGONAL_POLES, identify_trace};
use sim::trace::TraceReader;
use std::path::PathBuf;

/// Arguments of `rig identify`.
#[derive(Args, Debug)]
pub struct IdentifyArgs {
    /// The trace (CSV with t_s, y1_m, y2_m, u1_applied_v, u2_applied_v).
    #[arg(long)]
    pub data: PathBuf,
    /// Order of A.
    #[arg(long, default_value_t = 2)]
    pub na: usize,
    /// Order of B.
    #[arg(long, default_value_t = 2)]
    pub nb: usize,
    /// Ignore data before this time [s].
    #[arg(long, default_value_t = 0.0)]
    pub skip_s: f64,
    /// Where to write the model TOML (default: next to the trace, `identified.toml`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip the plot of the data against the model's simulation (written beside the model, with
    /// the extension `.png`).
    #[arg(long)]
    pub no_plot: bool,
}

/// Runs `rig identify`.
pub fn run(args: &IdentifyArgs) -> Result<()> {
    if !(1..=8).contains(&args.na) || !(1..=8).contains(&args.nb) {
        anyhow::bail!(
            "--na and --nb must be in 1..=8 (got {} and {})",
            args.na,
            args.nb
        );
    }
    let trace = TraceReader::open(&args.data)?;
    if trace.truncated() {
        eprintln!(
            "warning: {}: the last line was incomplete (a killed run?) and was ignored",
            args.data.display()
        );
    }
    let id = identify_trace(&trace, args.na, args.nb, args.skip_s)
        .with_context(|| format!("identifying from {}", args.data.display()))?;
    for w in &id.warnings {
        eprintln!("warning: {}: {w}", args.data.display());
    }
    let out = args.out.clone().unwrap_or_else(|| {
        args.data
            .parent()
            .map(|p| p.join("identified.toml"))
            .unwrap_or_else(|| PathBuf::from("identified.toml"))
    });
    let model = id
        .model
        .clone()
        .with_name("identified")
        .with_description(format!(
            "Identified by `rig identify` from {} ({} samples, offline LS, ARX({}, {}))",
            args.data.display(),
            id.samples,
            args.na,
            args.nb
        ));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder {}", dir.display()))?;
    }
    model.write_toml_file(&out)?;
    println!(
        "Identified a 2x2 ARX({}, {}) from {} samples of {}",
        args.na,
        args.nb,
        id.samples,
        args.data.display()
    );
    if id.gaps > 0 {
        println!(
            "{} gaps in the rig's tick sequence (samples the host skipped): no equation spans one",
            id.gaps
        );
    }
    println!("Model written to {}", out.display());
    if !args.no_plot {
        let png = out.with_extension("png");
        let y_hat = sim::identify::simulate_on_trace(&model, &trace)
            .with_context(|| format!("simulating the model on {}", args.data.display()))?;
        render::report::identification_plot(
            &trace,
            &y_hat,
            id.fit_percent,
            &png,
            &format!(
                "{}: data (solid) and the identified model's simulation (dashed)",
                args.data.display()
            ),
        )
        .with_context(|| format!("writing {}", png.display()))?;
        println!("Plot written to {}", png.display());
    }
    println!("\n{}", fit_report(&id));
    println!("\nDiagonal poles vs the paper's Table 1:");
    println!(
        "  {:<6} {:>12} {:>12} {:>12} {:>12}",
        "output", "f [Hz]", "Table 1", "|z|", "Table 1"
    );
    for (i, ((tf, tz), p)) in TABLE1_DIAGONAL_POLES
        .iter()
        .copied()
        .zip(id.diagonal_poles)
        .enumerate()
    {
        println!(
            "  y{:<5} {:>12.3} {:>12.3} {:>12.5} {:>12.5}",
            i + 1,
            p.freq_hz,
            tf,
            p.abs,
            tz
        );
    }
    println!("\nAll poles of det A:");
    for p in &id.poles {
        println!(
            "  {:8.3} Hz  |z| {:.5}  decay {:8.3} 1/s",
            p.freq_hz, p.abs, p.decay_per_s
        );
    }
    Ok(())
}

/// The fit lines: the simulated fit (MATLAB `compare`), the one-step-ahead fit, and, for an
/// unstable model, why the simulated fit means nothing and what to do.
fn fit_report(id: &sim::identify::Identified) -> String {
    // A fit below -1000 % is a simulation that ran away without overflowing: say so too.
    let sim_fit = |i: usize| match id.fit_percent[i] {
        Some(f) if f <= -1000.0 => "n/a: the simulation diverges".to_string(),
        _ => id.fit_text(i),
    };
    let mut s = format!(
        "Simulated fit (MATLAB compare): y1 {}, y2 {}\n\
         One-step-ahead fit:             y1 {}, y2 {}",
        sim_fit(0),
        sim_fit(1),
        id.prediction_fit_text(0),
        id.prediction_fit_text(1)
    );
    if id.max_pole_abs >= 1.0 {
        s.push_str(&format!(
            "\nwarning: the model is unstable (largest pole |z| = {:.5}), so its simulation \
             diverges. Closed-loop data, or data dominated by a disturbance the model does not \
             see (the eccentric wheels), identify poorly; record an open-loop PRBS run instead \
             (assets/scenarios/paper/01-identification.toml, with [serial] for the real rig).",
            id.max_pole_abs
        ));
    }
    s
}
