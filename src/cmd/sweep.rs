//! `rig sweep`: a scenario over a grid of parameters, in parallel, with a CSV of metrics per grid
//! point and a heatmap of one metric. `--shard I/N` runs one slice; `--merge` joins shard CSVs.

use super::run::progress_bar;
use anyhow::{Context, Result, bail};
use clap::Args;
use sim::scenario::LoadedScenario;
use sim::sweep::{Grid, merge_csv, run_points, to_csv};
use std::path::PathBuf;

/// Arguments of `rig sweep`.
#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The scenario to sweep (not needed with --merge).
    pub scenario: Option<PathBuf>,
    /// The grid: `name=start:stop:count` or `name=v1|v2|v3`, comma-separated, e.g.
    /// 'zeta=0.5:0.9:5,wn=100:300:5'. Names are key paths of the scenario
    /// (law.estimator.lambda, plant.disturbance.m1.speed_hz) or aliases: zeta, wn, d, u_max_v,
    /// lambda, c1, c2, a_bar, delta, c_bar, p0, kp1, ki1, kd1, kp2, seed.
    #[arg(long)]
    pub grid: Option<String>,
    /// The metric for the heatmap (default m1.rms_error_m).
    #[arg(long, default_value = "m1.rms_error_m")]
    pub metric: String,
    /// Output directory (sweep.csv, or sweep-shard-I-of-N.csv, and the heatmap).
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run only shard I of N (1-based, e.g. 2/4): a contiguous block of the grid's points.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Merge these shard CSVs into OUT/sweep.csv instead of running.
    #[arg(long, num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let (i, n) = s
        .split_once('/')
        .with_context(|| format!("--shard {s}: expected I/N, e.g. 2/4"))?;
    let i: usize = i
        .trim()
        .parse()
        .with_context(|| format!("--shard {s}: I is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--shard {s}: N is not a number"))?;
    if n == 0 || i == 0 || i > n {
        bail!("--shard {s}: need 1 <= I <= N");
    }
    Ok((i - 1, n))
}

/// Runs `rig sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    if !args.merge.is_empty() {
        let texts = args
            .merge
            .iter()
            .map(|p| {
                std::fs::read_to_string(p)
                    .map(|t| (p.display().to_string(), t))
                    .with_context(|| format!("reading {}", p.display()))
            })
            .collect::<Result<Vec<_>>>()?;
        let merged = merge_csv(&texts)?;
        let p = args.out.join("sweep.csv");
        std::fs::write(&p, merged).with_context(|| format!("writing {}", p.display()))?;
        println!("merged {} shard(s) into {}", texts.len(), p.display());
        return Ok(());
    }
    let scenario = args
        .scenario
        .as_ref()
        .context("give a scenario to sweep (or --merge shard CSVs)")?;
    let grid_text = args.grid.as_ref().context("--grid is required")?;
    let grid = Grid::parse(grid_text)?;
    // The base scenario must be valid on its own: its errors then carry its own lines.
    LoadedScenario::load(scenario)?;
    let text = std::fs::read_to_string(scenario)
        .with_context(|| format!("reading {}", scenario.display()))?;
    let (range, csv_name) = match &args.shard {
        Some(s) => {
            let (i, n) = parse_shard(s)?;
            (
                grid.shard(i, n),
                format!("sweep-shard-{}-of-{n}.csv", i + 1),
            )
        }
        None => (0..grid.len(), "sweep.csv".to_string()),
    };
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .context("starting the worker threads")?;
    let pb = progress_bar(range.len() as u64, "sweep points", args.quiet);
    let start = std::time::Instant::now();
    let results = run_points(&text, scenario, &grid, range.clone(), &pool, &|| pb.inc(1))?;
    pb.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let csv = to_csv(&grid, &results);
    let p = args.out.join(&csv_name);
    std::fs::write(&p, &csv).with_context(|| format!("writing {}", p.display()))?;
    println!(
        "{} of {} grid points in {:.2} s on {jobs} thread(s) -> {}",
        results.len(),
        grid.len(),
        wall,
        p.display()
    );
    // The plot needs the whole grid.
    if args.shard.is_none() && grid.axes.len() <= 2 {
        let values: Vec<f64> = results
            .iter()
            .map(|r| r.metrics.get(&args.metric).copied().unwrap_or(f64::NAN))
            .collect();
        if values.iter().all(|v| v.is_nan()) {
            eprintln!("warning: no grid point produced `{}`; no plot", args.metric);
        } else {
            let plot = args.out.join(format!("sweep-{}.png", args.metric));
            let label = |a: &sim::sweep::Axis| {
                if a.name == a.path {
                    a.name.clone()
                } else {
                    format!("{} ({})", a.name, a.path)
                }
            };
            let ax = &grid.axes[0];
            let y_label = grid.axes.get(1).map(label);
            let y = grid
                .axes
                .get(1)
                .zip(y_label.as_deref())
                .map(|(a, l)| (l, a.values.as_slice()));
            render::report::sweep_plot(&label(ax), &ax.values, y, &values, &args.metric, &plot)?;
            println!("plot -> {}", plot.display());
            let sense = sim::golden::better(&args.metric);
            let finite = results.iter().zip(&values).filter(|(_, v)| v.is_finite());
            let (best, word) = match sense {
                sim::golden::Better::Higher => {
                    (finite.max_by(|a, b| a.1.total_cmp(b.1)), "highest (best)")
                }
                sim::golden::Better::Lower => {
                    (finite.min_by(|a, b| a.1.total_cmp(b.1)), "lowest (best)")
                }
                sim::golden::Better::Neither => {
                    (finite.min_by(|a, b| a.1.total_cmp(b.1)), "lowest")
                }
            };
            if let Some((r, v)) = best {
                let at: Vec<String> = grid
                    .axes
                    .iter()
                    .zip(&r.values)
                    .map(|(a, x)| format!("{}={x}", a.name))
                    .collect();
                println!("{word} {} = {v:.4e} at {}", args.metric, at.join(", "));
            }
        }
    }
    Ok(())
}
