//! `rig excite`: design an identification experiment and write the scenario that plays it.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use controller::multisine::PhaseRule;
use sim::PlantKind;
use sim::excite::{Design, ExcitationKind, ExciteRequest, Limit, ScenarioOptions, plan};
use sim::params::RigParams;
use sim::scenario::Named;
use std::path::{Path, PathBuf};

/// The signal family on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SignalArg {
    /// Periodic multisine (Schroeder phases unless --random-phases).
    Multisine,
    /// Maximal-length PRBS.
    Prbs,
}

/// The design on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DesignArg {
    /// Both inputs, Hadamard signs over two blocks: the four paths separate (for rig frf).
    Hadamard,
    /// Both inputs at once, independent random-phase multisines (for rig calibrate).
    Both,
    /// Only M1's motor.
    M1,
    /// Only M2's motor.
    M2,
}

/// The plant on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlantArg {
    /// The rapier scene.
    Rapier,
    /// Eq. (1), exact.
    Linear,
}

/// Arguments of `rig excite`.
#[derive(Args, Debug)]
pub struct ExciteArgs {
    /// The rig file the stroke is predicted on: a path, or `paper` / `builtin:paper` (default:
    /// the paper preset).
    #[arg(long, value_name = "RIG.toml")]
    pub rig: Option<PathBuf>,
    /// Signal family.
    #[arg(long, value_enum, default_value = "multisine")]
    pub signal: SignalArg,
    /// Which inputs and how.
    #[arg(long, value_enum, default_value = "hadamard")]
    pub design: DesignArg,
    /// Multisine band, lowest line [Hz].
    #[arg(long, default_value_t = 0.5)]
    pub f_min_hz: f64,
    /// Multisine band, highest line [Hz].
    #[arg(long, default_value_t = 20.0)]
    pub f_max_hz: f64,
    /// Frequency resolution [Hz]: the multisine's line spacing (period 1/resolution), the PRBS's
    /// Welch segment.
    #[arg(long, default_value_t = 0.1)]
    pub resolution_hz: f64,
    /// Steady periods per block (multisine; one transient period is added per block), or the
    /// PRBS's duration in Welch segments.
    #[arg(long, default_value_t = 4)]
    pub periods: u32,
    /// Random instead of Schroeder phases.
    #[arg(long)]
    pub random_phases: bool,
    /// PRBS: ticks per bit.
    #[arg(long, default_value_t = 10)]
    pub clock_ticks: u32,
    /// PRBS: register length in bits (period 2^n − 1 bits).
    #[arg(long, default_value_t = 15)]
    pub register_bits: u32,
    /// Largest peak voltage [V] (at most the DAC range).
    #[arg(long, default_value_t = 5.0)]
    pub volts: f64,
    /// The predicted peak stroke may use this fraction of the room to the end stops.
    #[arg(long, default_value_t = 0.6)]
    pub stroke_fraction: f64,
    /// Seed of random phases, PRBS registers and the plant's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The simulated plant of the scenario (with [serial], the twin).
    #[arg(long, value_enum, default_value = "rapier")]
    pub plant: PlantArg,
    /// The rapier plant without Coulomb friction.
    #[arg(long)]
    pub no_friction: bool,
    /// Measurement noise of the simulated plant [m].
    #[arg(long, default_value_t = 0.0)]
    pub noise_std_m: f64,
    /// Drive the rig on this serial port (the scenario gets a [serial] section).
    #[arg(long, value_name = "PORT")]
    pub serial: Option<String>,
    /// Where to write the scenario.
    #[arg(long, value_name = "SCENARIO.toml", default_value = "excite.toml")]
    pub out: PathBuf,
}

/// Runs `rig excite`.
pub fn run(args: &ExciteArgs) -> Result<()> {
    // The scenario names the rig as the user did: a built-in by its name, a file relative to
    // the scenario written.
    let (params, rig_ref) = match &args.rig {
        Some(p) => match sim::scenario::files::load_rig_arg(&p.to_string_lossy())? {
            (params, Named::Builtin { name, .. }) => (params, name.to_string()),
            (params, Named::File(_)) => (params, relative_to(p, &args.out)),
        },
        None => (RigParams::paper()?, "paper".to_string()),
    };
    let kind = match args.signal {
        SignalArg::Multisine => ExcitationKind::Multisine {
            f_min_hz: args.f_min_hz,
            f_max_hz: args.f_max_hz,
            phases: if args.random_phases {
                PhaseRule::Random
            } else {
                PhaseRule::Schroeder
            },
        },
        SignalArg::Prbs => ExcitationKind::Prbs {
            clock_ticks: args.clock_ticks,
            register_bits: args.register_bits,
        },
    };
    let design = match args.design {
        DesignArg::Hadamard => Design::Hadamard,
        DesignArg::Both => Design::Both,
        DesignArg::M1 => Design::M1,
        DesignArg::M2 => Design::M2,
    };
    let req = ExciteRequest {
        kind,
        design,
        volts: args.volts,
        resolution_hz: args.resolution_hz,
        periods: args.periods,
        stroke_fraction: args.stroke_fraction,
        seed: args.seed,
    };
    let plan = plan(&params, &req)?;
    let name = args
        .out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "excite".into());
    let text = sim::excite::scenario_toml(
        &plan,
        &ScenarioOptions {
            rig: rig_ref,
            plant: match args.plant {
                PlantArg::Rapier => PlantKind::Rapier,
                PlantArg::Linear => PlantKind::Linear,
            },
            friction: !args.no_friction,
            noise_std_m: args.noise_std_m,
            serial_port: args.serial.clone(),
            name,
            seed: args.seed,
        },
    );
    // The file must load as a scenario before it is written.
    sim::scenario::LoadedScenario::from_str(&text, &args.out)
        .with_context(|| "the designed scenario does not load (a bug: please report it)")?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder {}", dir.display()))?;
    }
    std::fs::write(&args.out, &text).with_context(|| format!("writing {}", args.out.display()))?;
    println!("Excitation on {} ({})", params.name, design.name());
    match plan.period_s {
        Some(p) => println!(
            "  multisine: {} lines {:.3}–{:.3} Hz every {:.4} Hz (period {} s), crest factor {:.2}",
            plan.lines,
            plan.band_hz.0,
            plan.band_hz.1,
            1.0 / p,
            p,
            plan.crest_factor
        ),
        None => println!(
            "  PRBS: {} bits per period, {} ticks per bit, useful band to {:.1} Hz",
            plan.lines, args.clock_ticks, plan.band_hz.1
        ),
    }
    println!(
        "  peak {:.3} V, rms {:.3} V ({})",
        plan.amplitude_v,
        plan.rms_v,
        match plan.limited_by {
            Limit::Volts => format!(
                "set by --volts {} / the DAC's ±{} V",
                args.volts, params.dac.range_v
            ),
            Limit::Stroke(i) => format!(
                "lowered from {} V so that M{}'s predicted stroke is {:.0} % of its room",
                args.volts.min(params.dac.range_v),
                i + 1,
                args.stroke_fraction * 100.0
            ),
        }
    );
    println!(
        "  predicted peak stroke (linear model of the rig file): M1 {:.1} mm of {:.1} mm to the \
         nearer end stop, M2 {:.1} mm of {:.1} mm",
        plan.predicted_peak_m[0] * 1e3,
        plan.room_m[0] * 1e3,
        plan.predicted_peak_m[1] * 1e3,
        plan.room_m[1] * 1e3
    );
    println!("  duration {:.1} s", plan.duration_s);
    println!("Scenario written to {}", args.out.display());
    println!(
        "Run it with: rig run {} --out DIR   (then rig frf DIR/{}/trace.csv, rig calibrate --data …)",
        args.out.display(),
        args.out
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default()
    );
    Ok(())
}

/// `target` as the scenario at `scenario` should name it: relative to the scenario's folder when
/// both are relative paths, else absolute.
fn relative_to(target: &Path, scenario: &Path) -> String {
    let abs = |p: &Path| {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            std::env::current_dir()
                .map(|d| d.join(p))
                .unwrap_or_else(|_| p.to_path_buf())
        }
    };
    let t = abs(target);
    let dir = abs(scenario)
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    match t.strip_prefix(&dir) {
        Ok(rel) => rel.display().to_string(),
        Err(_) => t.display().to_string(),
    }
}
