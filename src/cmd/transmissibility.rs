//! `rig transmissibility`: the suppression ratio (open-loop over controlled amplitude) against the
//! eccentric wheels' frequency, per law and mass, measured in parallel runs and set beside the
//! fixed designs' prediction (`sim::transmissibility`, docs/design.md §10). Writes
//! `transmissibility.csv` and `transmissibility.png` and prints a table.

use super::assets::AssetsArg;
use super::run::progress_bar;
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use sim::PlantKind;
use sim::scenario::LoadedScenario;
use sim::transmissibility::{TransmitLaw, TransmitSpec, log_points, run as sweep};
use std::path::PathBuf;

/// The plant of the runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PlantArg {
    /// The rapier scene, with the scenario's nonlinearities.
    Rapier,
    /// Eq. (1) discretised exactly, no nonlinearities.
    Linear,
    /// The scenario's own plant.
    Scenario,
}

/// Which wheels run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WheelsArg {
    /// Both wheels at the same speed (with the phases the simulation gives them).
    Both,
    /// The wheel on M1 only.
    M1,
    /// The wheel on M2 only.
    M2,
}

#[derive(Args, Debug)]
pub struct TransmissibilityArgs {
    /// The scenario (default: the paper's vibration-suppression scenario, 05). Its law gives the
    /// self-tuning law and θ(0); its plant, rig and seed are kept.
    pub scenario: Option<PathBuf>,
    /// Lowest wheel frequency [Hz].
    #[arg(long, default_value_t = 1.0)]
    pub f_min: f64,
    /// Highest wheel frequency [Hz] (at most 100).
    #[arg(long, default_value_t = 20.0)]
    pub f_max: f64,
    /// Number of frequencies, log-spaced from --f-min to --f-max.
    #[arg(long, default_value_t = 20)]
    pub points: usize,
    /// Laws, comma-separated: open_loop, pid, self_tuning, fixed_rst (the open loop always runs:
    /// it is every ratio's numerator).
    #[arg(
        long,
        default_value = "open_loop,pid,self_tuning",
        value_delimiter = ','
    )]
    pub laws: Vec<String>,
    /// The plant.
    #[arg(long, value_enum, default_value_t = PlantArg::Rapier)]
    pub plant: PlantArg,
    /// Which wheels run.
    #[arg(long, value_enum, default_value_t = WheelsArg::Both)]
    pub wheels: WheelsArg,
    /// Least settling time discarded at each frequency [s] (and at least 10 periods).
    #[arg(long, default_value_t = sim::transmissibility::SETTLE_MIN_S)]
    pub settle_s: f64,
    /// Least measuring time [s] (and at least 20 periods, whole periods).
    #[arg(long, default_value_t = sim::transmissibility::MEASURE_MIN_S)]
    pub measure_s: f64,
    /// Output directory.
    #[arg(long, default_value = "out/transmissibility")]
    pub out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub assets: AssetsArg,
}

/// Runs `rig transmissibility`.
pub fn run(args: &TransmissibilityArgs) -> Result<()> {
    let assets = args.assets.resolve();
    let path = match (&args.scenario, assets) {
        (Some(p), Ok(_)) => p.clone(),
        (Some(p), Err(_)) if args.assets.assets.is_none() => p.clone(),
        (_, Err(e)) => return Err(e),
        (None, Ok(d)) => d.join("scenarios/paper/05-vibration-suppression.toml"),
    };
    if !(args.f_min > 0.0 && args.f_max >= args.f_min && args.points >= 1) {
        bail!(
            "--f-min {} --f-max {} --points {}: need 0 < f-min <= f-max and at least one point",
            args.f_min,
            args.f_max,
            args.points
        );
    }
    if !(args.settle_s >= 0.0 && args.measure_s > 0.0) {
        bail!("--settle-s must be >= 0 and --measure-s > 0");
    }
    let laws = args
        .laws
        .iter()
        .map(|s| {
            TransmitLaw::parse(s).with_context(|| {
                format!("--laws: unknown law `{s}` (open_loop, pid, self_tuning, fixed_rst)")
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let loaded = LoadedScenario::load(&path)?;
    for w in &loaded.warnings {
        eprintln!("warning: {w}");
    }
    let spec = TransmitSpec {
        f_hz: log_points(args.f_min, args.f_max, args.points),
        laws,
        plant: match args.plant {
            PlantArg::Rapier => Some(PlantKind::Rapier),
            PlantArg::Linear => Some(PlantKind::Linear),
            PlantArg::Scenario => None,
        },
        wheels: match args.wheels {
            WheelsArg::Both => [true, true],
            WheelsArg::M1 => [true, false],
            WheelsArg::M2 => [false, true],
        },
        settle_min_s: args.settle_s,
        measure_min_s: args.measure_s,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .context("starting the worker threads")?;
    let mut n_laws = spec.laws.clone();
    n_laws.push(TransmitLaw::OpenLoop);
    n_laws.sort();
    n_laws.dedup();
    let total = (n_laws.len() * spec.f_hz.len()) as u64;
    let pb = progress_bar(total, "transmissibility runs", args.quiet);
    let start = std::time::Instant::now();
    let res = sweep(&loaded, &spec, &pool, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let csv = args.out.join("transmissibility.csv");
    std::fs::write(&csv, res.to_csv()).with_context(|| format!("writing {}", csv.display()))?;
    let png = args.out.join("transmissibility.png");
    let wheels = match args.wheels {
        WheelsArg::Both => "both wheels",
        WheelsArg::M1 => "wheel on M1",
        WheelsArg::M2 => "wheel on M2",
    };
    let title = format!(
        "{}: transmissibility, {wheels}, {:?} plant",
        loaded.scenario.name, res.plant
    )
    .to_lowercase();
    render::transmit_plot::transmissibility_plot(&res, &title, &png)?;
    println!(
        "{:>8} {:>12} {:>4} {:>12} {:>9} {:>9} {:>7}",
        "f_hz", "law", "mass", "amplitude_m", "ratio", "predicted", "sat"
    );
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    for p in &res.points {
        println!(
            "{:>8.3} {:>12} {:>4} {:>12.4e} {:>9} {:>9} {:>7.3}",
            p.f_hz,
            p.law.name(),
            format!("M{}", p.mass + 1),
            p.amplitude_m,
            opt(p.ratio),
            opt(p.predicted_ratio),
            p.saturation_fraction
        );
    }
    println!(
        "{total} runs in {wall:.2} s on {jobs} thread(s) -> {}, {}",
        csv.display(),
        png.display()
    );
    Ok(())
}
