//! `rig`: the command line of the two-mass adaptive vibration rig.
//!
//! Argument parsing and dispatch only; the work lives in the `controller`, `sim` and `render`
//! crates.

mod cmd;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Adaptive vibration control of a two-mass rig (Huang & Shu): simulator, controller, viewer.
#[derive(Parser, Debug)]
#[command(name = "rig", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Pole-placement design for an ARX model: R, S̃, desired and achieved poles, condition.
    Design(cmd::design::DesignArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Design(a) => cmd::design::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
