//! `rig`: the command line of the two-mass adaptive vibration rig.
//!
//! Argument parsing and dispatch only; the work lives in the `controller`, `sim` and `render`
//! crates.

mod cmd;
mod error_text;
#[cfg(test)]
mod flag_docs;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// The version `rig --version` prints: the package version and the git revision it was built from
/// (`unknown` outside a git checkout; build.rs).
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (",
    env!("RIG_GIT_REVISION"),
    ")"
);

/// Adaptive vibration control of a two-mass rig (Huang & Shu): simulator, controller, viewer.
#[derive(Parser, Debug)]
#[command(name = "rig", version = VERSION, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Design an identification experiment (multisine or PRBS, Hadamard design, amplitude from
    /// volts and the predicted stroke) and write the scenario that plays it.
    Excite(cmd::excite::ExciteArgs),
    /// The 2x2 frequency response of a recorded experiment (H1 over multisine periods or Welch),
    /// coherence and noise band per point, against the linear model: CSV and PNG. Streams.
    Frf(cmd::frf::FrfArgs),
    /// Fit the rig file's physical parameters (masses, springs, dampers, motor gains, friction)
    /// to a recorded experiment, with σ's and an identifiability check; write the rig file.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Pole-placement design for an ARX model: R, S̃, desired and achieved poles, condition.
    Design(cmd::design::DesignArgs),
    /// Run scenarios headless: trace, metrics.json, plots and a summary table.
    Run(cmd::run::RunArgs),
    /// Validate scenario files without running them.
    Check(cmd::run::CheckArgs),
    /// Identify a 2x2 ARX model from a recorded trace (offline least squares).
    Identify(cmd::identify::IdentifyArgs),
    /// Run the paper's six experiments and print each claim beside our figure.
    Paper(cmd::paper::PaperArgs),
    /// Rerun the scenarios with golden metrics and fail on any metric out of tolerance.
    Regress(cmd::regress::RegressArgs),
    /// Issue 21's claims table: each narrow-band rejection target beside its measured figure and
    /// verdict, for our design, the paper's and the improved set; --sweep: the attenuation against
    /// the wheels' speeds (CSV, PNG with the encoder floor).
    Rejection(cmd::rejection::RejectionArgs),
    /// Run a scenario over a grid of parameters in parallel: CSV of metrics and a heatmap.
    Sweep(cmd::sweep::SweepArgs),
    /// Suppression ratio against the wheels' frequency per law, measured and predicted: CSV, PNG.
    Transmissibility(cmd::transmissibility::TransmissibilityArgs),
    /// Compare runs (folders or traces): a metrics table with changes and better/worse, and
    /// overlaid plots of positions, errors and voltages.
    Compare(cmd::compare::CompareArgs),
    /// Export a trace to MCAP (Foxglove, PlotJuggler) and/or MATLAB MAT v5, with units.
    Export(cmd::export::ExportArgs),
    /// Offline analysis of a self-tuning run's adaptation: θ drift, tr P, dead zone, information.
    Adaptation(cmd::adaptation::AdaptationArgs),
    /// Print the performance figures (end-to-end scenario time, sweep speed-up).
    Bench(cmd::bench::BenchArgs),
    /// Bring up a physical rig: check its constants, jog each motor, measure dead band and static
    /// gain, and write a rig file (TOML).
    Commission(cmd::commission::CommissionArgs),
    /// Check whether this machine can hold 400 Hz with a rig: the port, the scheduler, a
    /// wake-up latency histogram and (with --port) the round trip to the rig; ok/warn/fail with
    /// the fix for each; exit 1 on any fail.
    Doctor(cmd::doctor::DoctorArgs),
    /// Emulate the rig on a pseudo-terminal: the rapier rig behind the bridge protocol at 400 Hz.
    Emulate(cmd::emulate::EmulateArgs),
    /// The viewer: the rig moving, live traces and live tuning in a window (default: the paper's
    /// vibration-suppression scenario); --replay a trace; --headless renders PNG frames.
    View(cmd::view::ViewArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(cmd::completions::CompletionsArgs),
    /// Print the manual page (roff), or write one page per command with --out DIR.
    Man(cmd::man::ManArgs),
}

fn main() -> ExitCode {
    // SAFETY: the first statement of main, before any thread exists.
    unsafe { render::display::quiet_wayland_probe() };
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Excite(a) => cmd::excite::run(&a),
        Command::Calibrate(a) => cmd::calibrate::run(&a),
        Command::Frf(a) => cmd::frf::run(&a),
        Command::Design(a) => cmd::design::run(&a),
        Command::Run(a) => cmd::run::run(&a),
        Command::Check(a) => cmd::run::check(&a),
        Command::Identify(a) => cmd::identify::run(&a),
        Command::Paper(a) => cmd::paper::run(&a),
        Command::Regress(a) => cmd::regress::run(&a),
        Command::Rejection(a) => cmd::rejection::run(&a),
        Command::Sweep(a) => cmd::sweep::run(&a),
        Command::Transmissibility(a) => cmd::transmissibility::run(&a),
        Command::Compare(a) => cmd::compare::run(&a),
        Command::Export(a) => cmd::export::run(&a),
        Command::Adaptation(a) => cmd::adaptation::run(&a),
        Command::Bench(a) => cmd::bench::run(&a),
        Command::Commission(a) => cmd::commission::run(&a),
        Command::Doctor(a) => cmd::doctor::run(&a),
        Command::Emulate(a) => cmd::emulate::run(&a),
        Command::View(a) => cmd::view::run(&a),
        Command::Completions(a) => cmd::completions::run(&a),
        Command::Man(a) => cmd::man::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_text::error_text(&e));
            ExitCode::FAILURE
        }
    }
}
