//! `rig sweep`: a scenario over a grid of parameters, in parallel, with a CSV of metrics per grid
//! point and a heatmap of one metric. `--shard I/N` runs one slice; `--merge` joins shard CSVs.
//!
//! Without `--shard`, the shard comes from the environment of a batch engine (docs/cluster.md):
//! `RIG_SHARD=I/N`, then a Slurm job array (`SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_MIN`,
//! `SLURM_ARRAY_TASK_STEP`, `SLURM_ARRAY_TASK_MAX`, `SLURM_ARRAY_TASK_COUNT`), then a Kubernetes
//! Indexed Job (`JOB_COMPLETION_INDEX`, with the count from `--shards N` or `RIG_SHARD_COUNT`,
//! since Kubernetes does not give the pod its Job's `completions`).

use super::run::progress_bar;
use anyhow::{Context, Result, bail};
use clap::Args;
use sim::scenario::LoadedScenario;
use sim::sweep::{Grid, merge_csv, parse_shard_csv_name, run_points, shard_csv_name, to_csv};
use std::io::Write;
use std::path::{Path, PathBuf};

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
    /// The metric(s) to plot (default m1.rms_error_m), comma-separated or repeated: over one
    /// parameter, one line each on one plot; over two, one heatmap each.
    #[arg(long, default_value = "m1.rms_error_m", value_delimiter = ',', num_args = 1..)]
    pub metric: Vec<String>,
    /// A logarithmic x axis on a line plot (the default when the grid's values are evenly spaced
    /// in log, e.g. 'lambda=0.9|0.99|0.999' is not but 'delta=1e-5|1e-4|1e-3' is).
    #[arg(long)]
    pub log_x: bool,
    /// Output directory (sweep.csv, or sweep-shard-I-of-N.csv, and the heatmap).
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Run only shard I of N (1-based, e.g. 2/4): a contiguous block of the grid's points.
    /// Without it the shard comes from RIG_SHARD=I/N, a Slurm job array (SLURM_ARRAY_TASK_ID) or
    /// a Kubernetes Indexed Job (JOB_COMPLETION_INDEX); see docs/cluster.md.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// The shard count N when the index comes from JOB_COMPLETION_INDEX (set it to the Job's
    /// completions; or set RIG_SHARD_COUNT). Checked against the count of any other source.
    #[arg(long, value_name = "N", conflicts_with = "shard")]
    pub shards: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Merge these shard CSVs into OUT/sweep.csv instead of running. A directory stands for
    /// the sweep-shard-I-of-N.csv files in it.
    #[arg(long, num_args = 1..)]
    pub merge: Vec<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The shard a run does: `index` of `count` (0-based index), and what chose it.
#[derive(Debug, PartialEq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
    pub(crate) source: String,
}

/// `I/N` (1-based I) into (I-1, N); `label` names where the text came from in errors.
fn parse_shard(s: &str, label: &str) -> Result<(usize, usize)> {
    let (i, n) = s
        .split_once('/')
        .with_context(|| format!("{label}: expected I/N, e.g. 2/4"))?;
    let i: usize = i
        .trim()
        .parse()
        .with_context(|| format!("{label}: I is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("{label}: N is not a number"))?;
    if n == 0 || i == 0 || i > n {
        bail!("{label}: need 1 <= I <= N");
    }
    Ok((i - 1, n))
}

/// A whole number from the variable `name`, whose value is `v`.
fn env_number(name: &str, v: &str) -> Result<usize> {
    v.trim()
        .parse()
        .map_err(|_| anyhow::anyhow!("{name}={v:?} is not a whole number"))
}

/// The variable `name` through `env`, as a whole number.
fn env_opt(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>> {
    env(name).map(|v| env_number(name, &v)).transpose()
}

/// The shard of this run: `--shard` first, then `RIG_SHARD`, a Slurm job array, a Kubernetes
/// Indexed Job; `None` runs the whole grid. `shards` is `--shards`; `env` reads a variable.
pub(crate) fn resolve_shard(
    shard: Option<&str>,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<Shard>> {
    if let Some(s) = shard {
        let (index, count) = parse_shard(s, &format!("--shard {s}"))?;
        return Ok(Some(Shard {
            index,
            count,
            source: "--shard".into(),
        }));
    }
    // A count given on its own: --shards wins over RIG_SHARD_COUNT.
    let given: Option<(usize, String)> = match shards {
        Some(0) => bail!("--shards 0: need at least one shard"),
        Some(n) => Some((n, format!("--shards {n}"))),
        None => match env("RIG_SHARD_COUNT") {
            None => None,
            Some(v) => match env_number("RIG_SHARD_COUNT", &v)? {
                0 => bail!("RIG_SHARD_COUNT={v:?}: need at least one shard"),
                n => Some((n, format!("RIG_SHARD_COUNT={n}"))),
            },
        },
    };
    let agree = |n: usize, what: &str| -> Result<()> {
        match &given {
            Some((c, from)) if *c != n => bail!("{from} disagrees with {what} ({n} shards)"),
            _ => Ok(()),
        }
    };

    if let Some(v) = env("RIG_SHARD") {
        let label = format!("RIG_SHARD={v:?}");
        let (index, count) = parse_shard(&v, &label)?;
        agree(count, &label)?;
        return Ok(Some(Shard {
            index,
            count,
            source: format!("RIG_SHARD={v}"),
        }));
    }

    if let Some(raw) = env("SLURM_ARRAY_TASK_ID") {
        const ID: &str = "SLURM_ARRAY_TASK_ID";
        let id = env_number(ID, &raw)?;
        let min = env_opt(env, "SLURM_ARRAY_TASK_MIN")?;
        let step = env_opt(env, "SLURM_ARRAY_TASK_STEP")?.unwrap_or(1);
        let max = env_opt(env, "SLURM_ARRAY_TASK_MAX")?;
        if step == 0 {
            bail!("SLURM_ARRAY_TASK_STEP=\"0\": the step of a job array is at least 1");
        }
        let (count, count_from) = match env_opt(env, "SLURM_ARRAY_TASK_COUNT")? {
            Some(0) => bail!("SLURM_ARRAY_TASK_COUNT=\"0\": need at least one array task"),
            Some(n) => {
                agree(n, &format!("SLURM_ARRAY_TASK_COUNT={n}"))?;
                (n, format!("SLURM_ARRAY_TASK_COUNT={n}"))
            }
            None => match &given {
                Some((n, from)) => (*n, from.clone()),
                None => bail!(
                    "{ID}={raw:?} is set but SLURM_ARRAY_TASK_COUNT is not: \
                     give the shard count with --shards N or RIG_SHARD_COUNT=N"
                ),
            },
        };
        let min_v = min.unwrap_or(0);
        let min_text = match min {
            Some(m) => format!("SLURM_ARRAY_TASK_MIN={m}"),
            None => "SLURM_ARRAY_TASK_MIN unset, taken as 0".into(),
        };
        let step_text = if step == 1 {
            String::new()
        } else {
            format!(", SLURM_ARRAY_TASK_STEP={step}")
        };
        let context = format!("{min_text}{step_text}, {count_from}");
        // u128: the values are the environment's, and may be anything.
        let last = min_v as u128 + (count as u128 - 1) * step as u128;
        if let Some(m) = max
            && m as u128 != last
        {
            bail!(
                "SLURM_ARRAY_TASK_MAX={m} does not fit {context} (the last task would be \
                     {last}): rig sweep needs an evenly spaced array, --array=A-B or A-B:S, not \
                     a list such as 1,3,7"
            );
        }
        if id < min_v || (id - min_v) % step != 0 || id as u128 > last {
            bail!(
                "{ID}={raw:?} is out of range: with {context} the array's tasks are {}",
                if step == 1 {
                    format!("{min_v}..={last}")
                } else {
                    format!("{min_v}, {}, ..., {last}", min_v as u128 + step as u128)
                }
            );
        }
        return Ok(Some(Shard {
            index: (id - min_v) / step,
            count,
            source: format!("{ID}={id} ({context})"),
        }));
    }

    if let Some(raw) = env("JOB_COMPLETION_INDEX") {
        const IX: &str = "JOB_COMPLETION_INDEX";
        let index = env_number(IX, &raw)?;
        let Some((count, from)) = given else {
            bail!(
                "{IX}={raw:?} is set (a Kubernetes Indexed Job) but the shard count is not: \
                 Kubernetes does not pass the Job's completions to the pod, so give it with \
                 --shards N or the env RIG_SHARD_COUNT=N (N = spec.completions)"
            );
        };
        if index >= count {
            bail!(
                "{IX}={raw:?} is out of range for {count} shards ({from}): \
                 spec.completions and the shard count must be equal"
            );
        }
        return Ok(Some(Shard {
            index,
            count,
            source: format!("{IX}={index} ({from})"),
        }));
    }

    if let Some((_, from)) = given {
        bail!(
            "{from} gives a shard count but nothing gives the shard: use --shard I/N, RIG_SHARD, \
             a Slurm job array (SLURM_ARRAY_TASK_ID) or a Kubernetes Indexed Job \
             (JOB_COMPLETION_INDEX)"
        );
    }
    Ok(None)
}

/// A variable of this process's environment (a value that is not UTF-8 fails to parse later).
pub(crate) fn process_env(name: &str) -> Option<String> {
    std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
}

/// Writes `text` to `path` through a temporary file beside it and a rename, so a reader (the
/// merge) never sees half a file and a retried task's write replaces the first one whole.
pub(crate) fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy());
    let host: String = std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::fs::read_to_string("/proc/sys/kernel/hostname").ok())
        .unwrap_or_default()
        .trim()
        .chars()
        .filter(|c| c.is_ascii_alphanumeric() || *c == '-')
        .collect();
    let tmp = dir.join(format!(".{name}.{host}-{}.tmp", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// The files `--merge` names: each file as given, each directory as its shard CSVs in shard
/// order.
fn merge_inputs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let mut found: Vec<((usize, usize), PathBuf)> = std::fs::read_dir(p)
            .with_context(|| format!("reading {}", p.display()))?
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let shard = parse_shard_csv_name(e.file_name().to_str()?)?;
                Some(((shard.1, shard.0), e.path()))
            })
            .collect();
        if found.is_empty() {
            bail!(
                "{}: no shard CSVs (sweep-shard-I-of-N.csv) in this directory",
                p.display()
            );
        }
        found.sort();
        out.extend(found.into_iter().map(|(_, f)| f));
    }
    Ok(out)
}

/// Warnings about the set of shard files merged: a missing shard, or shards of different
/// splits. Only when every file has a shard file name; the merge itself goes on.
fn merge_warnings(files: &[PathBuf]) -> Vec<String> {
    let shards: Option<Vec<(usize, usize)>> = files
        .iter()
        .map(|f| parse_shard_csv_name(f.file_name()?.to_str()?))
        .collect();
    let Some(shards) = shards else {
        return Vec::new();
    };
    let counts: std::collections::BTreeSet<usize> = shards.iter().map(|s| s.1).collect();
    if counts.len() > 1 {
        let c: Vec<String> = counts.iter().map(|n| format!("of-{n}")).collect();
        return vec![format!(
            "the shard files come from different splits ({}): a stale run in the same directory?",
            c.join(", ")
        )];
    }
    let Some(&n) = counts.first() else {
        return Vec::new();
    };
    let missing: Vec<String> = (0..n)
        .filter(|i| !shards.iter().any(|s| s.0 == *i))
        .map(|i| (i + 1).to_string())
        .collect();
    if missing.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "shard(s) {} of {n} missing: their grid points are not in the merged CSV",
            missing.join(", ")
        )]
    }
}

/// Runs `rig sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    if !args.merge.is_empty() {
        let files = merge_inputs(&args.merge)?;
        for w in merge_warnings(&files) {
            eprintln!("warning: {w}");
        }
        let texts = files
            .iter()
            .map(|p| {
                std::fs::read_to_string(p)
                    .map(|t| (p.display().to_string(), t))
                    .with_context(|| format!("reading {}", p.display()))
            })
            .collect::<Result<Vec<_>>>()?;
        let merged = merge_csv(&texts)?;
        let p = args.out.join("sweep.csv");
        write_atomic(&p, &merged)?;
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
    for w in &LoadedScenario::load(scenario)?.warnings {
        eprintln!("warning: {w}");
    }
    let text = std::fs::read_to_string(scenario)
        .with_context(|| format!("reading {}", scenario.display()))?;
    let shard = resolve_shard(args.shard.as_deref(), args.shards, &process_env)?;
    let (range, csv_name) = match &shard {
        Some(sh) => {
            let range = grid.shard(sh.index, sh.count);
            let points = match range.len() {
                0 => format!(
                    "no grid point (the grid has {}, fewer than {} shards)",
                    grid.len(),
                    sh.count
                ),
                1 => format!("grid point {} of 0..{}", range.start, grid.len()),
                _ => format!(
                    "grid points {}..{} of 0..{}",
                    range.start,
                    range.end,
                    grid.len()
                ),
            };
            println!(
                "shard {}/{} from {}: {points}",
                sh.index + 1,
                sh.count,
                sh.source
            );
            (range, shard_csv_name(sh.index, sh.count))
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
    write_atomic(&p, &csv)?;
    println!(
        "{} of {} grid points in {:.2} s on {jobs} thread(s) -> {}",
        results.len(),
        grid.len(),
        wall,
        p.display()
    );
    // The plot needs the whole grid.
    if shard.is_none() {
        for (kind, p) in plot(&grid, &results, &args.metric, args.log_x, &args.out)? {
            println!("{kind} -> {}", p.display());
        }
    }
    Ok(())
}

/// The best value of `metric` over `results`, in the metric's sense ([`sim::golden::better`]):
/// `(its point, its value, "lowest (best)" / "highest (best)" / "lowest")`.
fn best<'a>(
    results: &'a [sim::sweep::PointResult],
    metric: &str,
) -> Option<(&'a sim::sweep::PointResult, f64, &'static str)> {
    let finite = results
        .iter()
        .filter_map(|r| r.metrics.get(metric).map(|v| (r, *v)))
        .filter(|(_, v)| v.is_finite());
    match sim::golden::better(metric) {
        sim::golden::Better::Higher => finite
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, v)| (r, v, "highest (best)")),
        sim::golden::Better::Lower => finite
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, v)| (r, v, "lowest (best)")),
        sim::golden::Better::Neither => finite
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(r, v)| (r, v, "lowest")),
    }
}

/// Draws the sweep's plots into `out` and prints each metric's best point: over one parameter
/// (axes with a single value do not count) one line plot of all `metrics`,
/// `sweep-{metric}.png` (metrics joined by `+`); over two, one heatmap per metric with the values
/// in its cells; over none or more than two, no plot. Returns the files written, each with its
/// kind (`line plot`, `heatmap`).
fn plot(
    grid: &Grid,
    results: &[sim::sweep::PointResult],
    metrics: &[String],
    log_x: bool,
    out: &Path,
) -> Result<Vec<(&'static str, PathBuf)>> {
    let label = |a: &sim::sweep::Axis| {
        if a.name == a.path {
            a.name.clone()
        } else {
            format!("{} ({})", a.name, a.path)
        }
    };
    // Results are in row-major order over all axes; leaving out the single-valued ones keeps
    // that order over the rest.
    let varied: Vec<&sim::sweep::Axis> = grid.axes.iter().filter(|a| a.values.len() > 1).collect();
    let column = |m: &str| -> Vec<f64> {
        results
            .iter()
            .map(|r| r.metrics.get(m).copied().unwrap_or(f64::NAN))
            .collect()
    };
    let mut present = Vec::new();
    for m in metrics {
        match best(results, m) {
            None => eprintln!("warning: no grid point produced `{m}`; not plotted"),
            Some((r, v, word)) => {
                let at: Vec<String> = grid
                    .axes
                    .iter()
                    .zip(&r.values)
                    .map(|(a, x)| format!("{}={x}", a.name))
                    .collect();
                println!("{word} {m} = {v:.4e} at {}", at.join(", "));
                present.push(m.as_str());
            }
        }
    }
    if present.is_empty() {
        return Ok(Vec::new());
    }
    let mut files = Vec::new();
    match varied.as_slice() {
        [x] => {
            let lines: Vec<render::report::SweepLine> = present
                .iter()
                .map(|m| render::report::SweepLine {
                    metric: m.to_string(),
                    values: column(m),
                    lower_is_better: match sim::golden::better(m) {
                        sim::golden::Better::Lower => Some(true),
                        sim::golden::Better::Higher => Some(false),
                        sim::golden::Better::Neither => None,
                    },
                })
                .collect();
            let p = out.join(format!("sweep-{}.png", present.join("+")));
            let log = log_x || render::report::is_log_spaced(&x.values);
            render::report::sweep_lines(&label(x), &x.values, &lines, log, &p)?;
            files.push(("line plot", p));
        }
        [x, y] => {
            for m in &present {
                let p = out.join(format!("sweep-{m}.png"));
                let y_label = label(y);
                render::report::sweep_plot(
                    &label(x),
                    &x.values,
                    Some((y_label.as_str(), y.values.as_slice())),
                    &column(m),
                    m,
                    &p,
                )?;
                files.push(("heatmap", p));
            }
        }
        [] => eprintln!("note: a sweep of one point; no plot"),
        _ => eprintln!(
            "note: {} parameters vary; plots are drawn over one (a line) or two (a heatmap)",
            varied.len()
        ),
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// `resolve_shard` with the variables `vars` and the flags `shard`, `shards`.
    fn resolve(
        shard: Option<&str>,
        shards: Option<usize>,
        vars: &[(&str, &str)],
    ) -> Result<Option<Shard>> {
        let map: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        resolve_shard(shard, shards, &|k| map.get(k).cloned())
    }

    fn ok(shard: Option<&str>, shards: Option<usize>, vars: &[(&str, &str)]) -> (usize, usize) {
        let s = resolve(shard, shards, vars).unwrap().expect("a shard");
        (s.index, s.count)
    }

    fn err(shard: Option<&str>, shards: Option<usize>, vars: &[(&str, &str)]) -> String {
        format!("{:#}", resolve(shard, shards, vars).unwrap_err())
    }

    const SLURM_1_OF_4: [(&str, &str); 4] = [
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_MIN", "0"),
        ("SLURM_ARRAY_TASK_MAX", "3"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ];

    #[test]
    fn no_flag_and_no_variable_is_the_whole_grid() {
        assert_eq!(resolve(None, None, &[]).unwrap(), None);
        // Unrelated Slurm variables (a plain, non-array job) do not shard.
        assert_eq!(
            resolve(None, None, &[("SLURM_JOB_ID", "77"), ("SLURM_NTASKS", "1")]).unwrap(),
            None
        );
    }

    #[test]
    fn the_command_line_wins_over_the_environment() {
        let s = resolve(Some("3/4"), None, &SLURM_1_OF_4).unwrap().unwrap();
        assert_eq!((s.index, s.count, s.source.as_str()), (2, 4, "--shard"));
        assert_eq!(ok(Some("1/2"), None, &[("RIG_SHARD", "2/2")]), (0, 2));
        assert!(err(Some("0/4"), None, &[]).contains("--shard 0/4"));
    }

    #[test]
    fn rig_shard_overrides_the_batch_engines() {
        let mut vars = SLURM_1_OF_4.to_vec();
        vars.push(("RIG_SHARD", "4/4"));
        vars.push(("JOB_COMPLETION_INDEX", "0"));
        let s = resolve(None, None, &vars).unwrap().unwrap();
        assert_eq!((s.index, s.count), (3, 4));
        assert_eq!(s.source, "RIG_SHARD=4/4");
        for (bad, says) in [
            ("4", "expected I/N"),
            ("0/4", "1 <= I <= N"),
            ("5/4", "1 <= I <= N"),
            ("x/4", "I is not a number"),
            ("", "expected I/N"),
        ] {
            let e = err(None, None, &[("RIG_SHARD", bad)]);
            assert!(
                e.contains(&format!("RIG_SHARD={bad:?}")) && e.contains(says),
                "{bad}: {e}"
            );
        }
        let e = err(None, Some(8), &[("RIG_SHARD", "1/4")]);
        assert!(e.contains("--shards 8") && e.contains("RIG_SHARD"), "{e}");
    }

    #[test]
    fn slurm_arrays_from_zero_from_one_and_with_a_step() {
        assert_eq!(ok(None, None, &SLURM_1_OF_4), (1, 4));
        let s = resolve(None, None, &SLURM_1_OF_4).unwrap().unwrap();
        assert_eq!(
            s.source,
            "SLURM_ARRAY_TASK_ID=1 (SLURM_ARRAY_TASK_MIN=0, SLURM_ARRAY_TASK_COUNT=4)"
        );
        // --array=1-4: task 1 is the first shard, task 4 the last.
        let one_based = |id: &'static str| {
            [
                ("SLURM_ARRAY_TASK_ID", id),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_MAX", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]
        };
        assert_eq!(ok(None, None, &one_based("1")), (0, 4));
        assert_eq!(ok(None, None, &one_based("4")), (3, 4));
        let e = err(None, None, &one_based("0"));
        assert!(e.contains("SLURM_ARRAY_TASK_ID=\"0\" is out of range") && e.contains("1..=4"));
        let e = err(None, None, &one_based("5"));
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID=\"5\" is out of range"),
            "{e}"
        );
        // --array=10-16:2 is four tasks: 10, 12, 14, 16.
        let stepped = |id: &'static str| {
            [
                ("SLURM_ARRAY_TASK_ID", id),
                ("SLURM_ARRAY_TASK_MIN", "10"),
                ("SLURM_ARRAY_TASK_MAX", "16"),
                ("SLURM_ARRAY_TASK_STEP", "2"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]
        };
        assert_eq!(ok(None, None, &stepped("14")), (2, 4));
        assert!(err(None, None, &stepped("13")).contains("10, 12, ..., 16"));
        // Without MIN and MAX (older or hand-made environments): MIN is 0.
        let bare = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(ok(None, None, &bare), (3, 4));
        // Slurm's count wins nothing: it must agree with --shards / RIG_SHARD_COUNT.
        assert_eq!(ok(None, Some(4), &SLURM_1_OF_4), (1, 4));
        let e = err(None, Some(5), &SLURM_1_OF_4);
        assert!(
            e.contains("--shards 5") && e.contains("SLURM_ARRAY_TASK_COUNT=4"),
            "{e}"
        );
        // No SLURM_ARRAY_TASK_COUNT: the count from RIG_SHARD_COUNT, or an error.
        let no_count = [("SLURM_ARRAY_TASK_ID", "2"), ("RIG_SHARD_COUNT", "3")];
        assert_eq!(ok(None, None, &no_count), (2, 3));
        let e = err(None, None, &[("SLURM_ARRAY_TASK_ID", "2")]);
        assert!(e.contains("SLURM_ARRAY_TASK_COUNT is not"), "{e}");
    }

    #[test]
    fn malformed_slurm_variables_are_named_with_their_values() {
        let with = |name: &'static str, value: &'static str| {
            let mut v: Vec<(&str, &str)> = SLURM_1_OF_4
                .iter()
                .copied()
                .filter(|(k, _)| *k != name)
                .collect();
            v.push((name, value));
            v
        };
        for (name, value, says) in [
            ("SLURM_ARRAY_TASK_ID", "one", "is not a whole number"),
            ("SLURM_ARRAY_TASK_ID", "-1", "is not a whole number"),
            ("SLURM_ARRAY_TASK_ID", "", "is not a whole number"),
            ("SLURM_ARRAY_TASK_ID", "4", "is out of range"),
            ("SLURM_ARRAY_TASK_COUNT", "4x", "is not a whole number"),
            ("SLURM_ARRAY_TASK_COUNT", "0", "at least one"),
            ("SLURM_ARRAY_TASK_MIN", "zero", "is not a whole number"),
            ("SLURM_ARRAY_TASK_STEP", "0", "at least 1"),
        ] {
            let e = err(None, None, &with(name, value));
            assert!(
                e.contains(&format!("{name}={value:?}")) && e.contains(says),
                "{name}={value}: {e}"
            );
        }
        // --array=1,3,7: COUNT 3 but MAX 7 is not an evenly spaced array.
        let list = [
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ];
        let e = err(None, None, &list);
        assert!(
            e.contains("SLURM_ARRAY_TASK_MAX=7") && e.contains("evenly spaced"),
            "{e}"
        );
        // Huge values do not overflow.
        let huge = [
            ("SLURM_ARRAY_TASK_ID", "18446744073709551615"),
            ("SLURM_ARRAY_TASK_MIN", "18446744073709551615"),
            ("SLURM_ARRAY_TASK_STEP", "18446744073709551615"),
            ("SLURM_ARRAY_TASK_COUNT", "18446744073709551615"),
        ];
        assert_eq!(ok(None, None, &huge), (0, usize::MAX));
    }

    #[test]
    fn kubernetes_indexed_jobs_need_the_count() {
        let s = resolve(
            None,
            None,
            &[("JOB_COMPLETION_INDEX", "2"), ("RIG_SHARD_COUNT", "4")],
        )
        .unwrap()
        .unwrap();
        assert_eq!((s.index, s.count), (2, 4));
        assert_eq!(s.source, "JOB_COMPLETION_INDEX=2 (RIG_SHARD_COUNT=4)");
        assert_eq!(ok(None, Some(4), &[("JOB_COMPLETION_INDEX", "3")]), (3, 4));
        // --shards wins over RIG_SHARD_COUNT.
        assert_eq!(
            ok(
                None,
                Some(8),
                &[("JOB_COMPLETION_INDEX", "5"), ("RIG_SHARD_COUNT", "4")]
            ),
            (5, 8)
        );
        let e = err(None, None, &[("JOB_COMPLETION_INDEX", "2")]);
        assert!(
            e.contains("JOB_COMPLETION_INDEX=\"2\"") && e.contains("RIG_SHARD_COUNT"),
            "{e}"
        );
        let e = err(
            None,
            None,
            &[("JOB_COMPLETION_INDEX", "4"), ("RIG_SHARD_COUNT", "4")],
        );
        assert!(e.contains("out of range for 4 shards"), "{e}");
        let e = err(
            None,
            None,
            &[("JOB_COMPLETION_INDEX", "a"), ("RIG_SHARD_COUNT", "4")],
        );
        assert!(
            e.contains("JOB_COMPLETION_INDEX=\"a\" is not a whole number"),
            "{e}"
        );
        let e = err(
            None,
            None,
            &[("JOB_COMPLETION_INDEX", "1"), ("RIG_SHARD_COUNT", "four")],
        );
        assert!(e.contains("RIG_SHARD_COUNT=\"four\""), "{e}");
        assert!(err(None, None, &[("RIG_SHARD_COUNT", "0")]).contains("at least one"));
        assert!(err(None, Some(0), &[]).contains("--shards 0"));
        // A count alone is a mistake, not a whole-grid run.
        let e = err(None, None, &[("RIG_SHARD_COUNT", "4")]);
        assert!(e.contains("nothing gives the shard"), "{e}");
    }

    #[test]
    fn merge_warns_of_missing_and_mixed_shards() {
        let p = |n: &str| PathBuf::from(format!("d/{n}"));
        let all: Vec<PathBuf> = (1..=3)
            .map(|i| p(&format!("sweep-shard-{i}-of-3.csv")))
            .collect();
        assert!(merge_warnings(&all).is_empty());
        let w = merge_warnings(&all[..2]);
        assert!(w[0].contains("shard(s) 3 of 3 missing"), "{w:?}");
        let mixed = vec![p("sweep-shard-1-of-3.csv"), p("sweep-shard-1-of-2.csv")];
        assert!(merge_warnings(&mixed)[0].contains("of-2, of-3"));
        // Hand-named files: no opinion.
        assert!(merge_warnings(&[p("a.csv")]).is_empty());
    }
}
