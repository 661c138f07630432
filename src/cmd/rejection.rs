//! `rig rejection`: issue 21's claims table — each target of the narrow-band rejection beside
//! the figure measured on the rejection scenarios, its verdict, and the same figures of the
//! paper's design and the improved set on the same scenarios (`sim::rejection_study`,
//! docs/rejection.md). `--sweep` measures the attenuation against the wheels' speeds instead:
//! both wheels at one speed, and a grid of different speeds, per design: a CSV, a line plot with
//! the encoder floor, and a heatmap per design and mass.

use super::assets::AssetsArg;
use super::run::progress_bar;
use super::sweep::{process_env, resolve_shard, write_atomic};
use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use sim::rejection_study::{
    Claim, Design, StudyPlant, SweepResult, SweepSpec, case_list, claims, default_sweep_base,
    read_sweep_csv, run_cases, run_sweep, shard_range, steps, sweep_csv, sweep_points, tick_cost,
};
use sim::scenario::LoadedScenario;
use std::path::{Path, PathBuf};

/// The plant of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SweepPlantArg {
    /// The scenario's plant (rapier with spring and friction for scenario 01).
    Scenario,
    /// The linear plant (eq. 1 discretised exactly) with the scenario's encoder and DAC.
    Linear,
}

/// Arguments of `rig rejection`.
#[derive(Args, Debug)]
pub struct RejectionArgs {
    /// The designs, comma-separated: ours (the scenarios' own law, with the rejection), paper
    /// (scenarios/paper/05's law), improved (scenarios/improved/05's law).
    #[arg(long, default_value = "ours,paper,improved", value_delimiter = ',')]
    pub designs: Vec<String>,
    /// The claims' scenarios, comma-separated short names (01 … 05 of
    /// assets/scenarios/rejection/; default all). 01 also runs on the linear plant.
    #[arg(long, value_delimiter = ',', conflicts_with = "sweep")]
    pub scenarios: Vec<String>,
    /// Repeats of the tick-cost measurement (the least is kept; 0: not measured).
    #[arg(long, default_value_t = 3, conflicts_with = "sweep")]
    pub tick_repeats: usize,
    /// Measure the attenuation against the wheels' speeds instead of the claims.
    #[arg(long, conflicts_with = "water_bed")]
    pub sweep: bool,
    /// Draw the water bed instead of the claims: |S| per output of each design at θ(0) (scenario
    /// 01's law), ours without and with the internal model of --reject-hz, with the 6 dB line:
    /// water-bed.png, and the peaks, ΔM and delay margins printed.
    #[arg(long)]
    pub water_bed: bool,
    /// The tones of the water bed's internal model [Hz], comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "6",
        requires = "water_bed"
    )]
    pub reject_hz: Vec<f64>,
    /// The sweep's base scenario (default: assets/scenarios/rejection/01-unknown-speed.toml);
    /// its wheels' speed_hz are set at each point.
    #[arg(long, requires = "sweep")]
    pub scenario: Option<PathBuf>,
    /// Both wheels at each of these speeds [Hz]: LO:HI:STEP or v1|v2|… ("" for none).
    #[arg(long, default_value = "3:12:0.5", requires = "sweep")]
    pub speeds: String,
    /// The grid of different speeds: M1's and M2's wheel each at these [Hz] (the equal-speed
    /// points are --speeds'): LO:HI:STEP or v1|v2|… ("" for none).
    #[arg(long, default_value = "3:12:1.5", requires = "sweep")]
    pub grid_speeds: String,
    /// The sweep's plant.
    #[arg(long, value_enum, default_value_t = SweepPlantArg::Scenario, requires = "sweep")]
    pub plant: SweepPlantArg,
    /// Draw the sweep's plots from this CSV (written by --sweep, or its shards merged by
    /// `rig sweep --merge`) instead of running.
    #[arg(long, value_name = "CSV", requires = "sweep")]
    pub from_csv: Option<PathBuf>,
    /// Run only shard I of N of the sweep (1-based): a contiguous block of its points, as
    /// `rig sweep --shard` (also from RIG_SHARD, Slurm or Kubernetes; docs/cluster.md).
    #[arg(long, value_name = "I/N", requires = "sweep")]
    pub shard: Option<String>,
    /// The shard count N when the index comes from JOB_COMPLETION_INDEX.
    #[arg(long, value_name = "N", conflicts_with = "shard", requires = "sweep")]
    pub shards: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output directory (rejection-claims.md; with --sweep rejection-sweep.csv and the PNGs).
    #[arg(long, default_value = "out/rejection")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The assets directory.
    #[command(flatten)]
    pub assets: AssetsArg,
}

fn designs(args: &RejectionArgs) -> Result<Vec<Design>> {
    let mut v = Vec::new();
    for d in &args.designs {
        let d = Design::parse(d).with_context(|| {
            format!("--designs: unknown design `{d}` (one of ours, paper, improved)")
        })?;
        if !v.contains(&d) {
            v.push(d);
        }
    }
    if v.is_empty() {
        bail!("--designs: give at least one of ours, paper, improved");
    }
    Ok(v)
}

/// `LO:HI:STEP` or `v1|v2|…` [Hz] (`flag` names it in errors); "" is none.
fn speeds(text: &str, flag: &str) -> Result<Vec<f64>> {
    let t = text.trim();
    if t.is_empty() {
        return Ok(Vec::new());
    }
    let num = |s: &str| -> Result<f64> {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .with_context(|| format!("{flag} {text}: `{}` is not a number", s.trim()))
    };
    let v = if t.contains(':') {
        let f: Vec<&str> = t.split(':').collect();
        if f.len() != 3 {
            bail!("{flag} {text}: a range is LO:HI:STEP, e.g. 3:12:0.5");
        }
        let (lo, hi, step) = (num(f[0])?, num(f[1])?, num(f[2])?);
        if step <= 0.0 || hi < lo {
            bail!("{flag} {text}: needs LO <= HI and STEP > 0");
        }
        if (hi - lo) / step > 1000.0 {
            bail!("{flag} {text}: more than 1000 speeds");
        }
        steps(lo, hi, step)
    } else {
        t.split('|').map(num).collect::<Result<Vec<_>>>()?
    };
    let max = sim::params::MAX_WHEEL_SPEED_HZ;
    if let Some(f) = v.iter().find(|f| !(**f > 0.0 && **f <= max)) {
        bail!("{flag} {text}: wheel speed {f} Hz must be in (0, {max}] Hz");
    }
    Ok(v)
}

fn create_out(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

fn pool(jobs: Option<usize>) -> Result<(rayon::ThreadPool, usize)> {
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("starting the worker threads")?;
    Ok((p, jobs))
}

/// The claims table as Markdown.
pub fn claims_table(rows: &[Claim], designs: &[Design]) -> String {
    let mut s = String::from("| claim | target |");
    for d in designs {
        s.push_str(&format!(" {} |", d.name()));
    }
    s.push_str("\n|---|---|");
    for _ in designs {
        s.push_str("---|");
    }
    s.push('\n');
    // A `|` inside a cell (|S|) would end it.
    let cell = |t: &str| t.replace('|', "\\|");
    for r in rows {
        s.push_str(&format!("| {} | {} |", cell(&r.what), cell(&r.target)));
        for (_, f) in &r.figures {
            let verdict = match f.meets {
                Some(true) => ": met",
                Some(false) => ": MISSED",
                None => "",
            };
            s.push_str(&format!(" {}{verdict} |", cell(&f.text)));
        }
        s.push('\n');
    }
    s
}

/// Runs `rig rejection`.
pub fn run(args: &RejectionArgs) -> Result<()> {
    let assets = args.assets.resolve()?;
    let designs = designs(args)?;
    if args.sweep {
        return run_sweep_cmd(args, &assets, &designs);
    }
    if args.water_bed {
        return run_water_bed(args, &assets, &designs);
    }
    for s in &args.scenarios {
        if !sim::rejection_study::SCENARIOS.iter().any(|(n, _)| n == s) {
            bail!(
                "--scenarios: unknown scenario `{s}` (one of {})",
                sim::rejection_study::SCENARIOS.map(|s| s.0).join(", ")
            );
        }
    }
    create_out(&args.out)?;
    let cases = case_list(&args.scenarios, &designs);
    let (pool, jobs) = pool(args.jobs)?;
    let pb = progress_bar(cases.len() as u64, "rejection runs", args.quiet);
    let start = std::time::Instant::now();
    let results = run_cases(&assets, &cases, &pool, &|| pb.inc(1))?;
    pb.finish_and_clear();
    for c in &results {
        if let Some(s) = &c.stopped {
            eprintln!("warning: {} stopped early: {s}", c.label());
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let tick = if args.tick_repeats > 0 && designs.contains(&Design::Ours) {
        let l =
            sim::rejection_study::case_scenario(&assets, "01", StudyPlant::Scenario, Design::Ours)?;
        tick_cost(&l, args.tick_repeats)?
    } else {
        None
    };
    let rows = claims(&results, &designs, tick);
    let table = claims_table(&rows, &designs);
    println!(
        "rig rejection: {} runs in {wall:.1} s on {jobs} thread(s) (20 s runs, 60 s for 03; \
         attenuation against the same scenario with the law off, on the true positions)\n",
        results.len()
    );
    print!("{table}");
    for d in &designs {
        let (met, of) = rows
            .iter()
            .filter_map(|r| r.figures.iter().find(|(x, _)| x == d))
            .fold((0, 0), |(m, n), (_, f)| match f.meets {
                Some(true) => (m + 1, n + 1),
                Some(false) => (m, n + 1),
                None => (m, n),
            });
        println!("{}: {met} of {of} targets met", d.name());
    }
    let p = args.out.join("rejection-claims.md");
    write_atomic(&p, &table)?;
    eprintln!("wrote {}", p.display());
    Ok(())
}

fn run_water_bed(args: &RejectionArgs, assets: &Path, designs: &[Design]) -> Result<()> {
    let rate = controller::io::RATE_HZ;
    let mut grid = controller::freq::log_grid(0.5, rate, 200);
    grid.extend(args.reject_hz.iter().copied());
    grid.sort_by(f64::total_cmp);
    grid.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let beds = sim::rejection_study::water_beds(assets, designs, &args.reject_hz, &grid)?;
    let tones: Vec<String> = args.reject_hz.iter().map(|f| format!("{f} Hz")).collect();
    println!(
        "rig rejection --water-bed: each design at θ(0) (scenario 01's law); ours also with the \
         internal model of {}",
        tones.join(", ")
    );
    let label = |b: &sim::rejection_study::WaterBed| {
        if b.with_tones {
            format!("{} + internal model {}", b.design.name(), tones.join(", "))
        } else if b.design == Design::Ours {
            "ours, central design alone".to_string()
        } else {
            b.design.name().to_string()
        }
    };
    let db = |v: f64| 20.0 * v.max(1e-12).log10();
    for b in &beds {
        let a = &b.analysis;
        let at: Vec<String> = args
            .reject_hz
            .iter()
            .map(|f| {
                let k = grid.iter().position(|g| (g - f).abs() < 1e-12).unwrap_or(0);
                let per: Vec<String> = a
                    .s_diag
                    .iter()
                    .map(|s| match s.get(k).map(|v| db(*v)) {
                        None => "-".into(),
                        Some(v) if v < -200.0 => "< -200".into(),
                        Some(v) => format!("{v:.1}"),
                    })
                    .collect();
                format!("{f} Hz {} dB", per.join(" / "))
            })
            .collect();
        println!(
            "  {:<40} max |S| {:+.2} dB at {:.1} Hz; dM {:.3}; delay margin {}; |S11| / |S22| at {}",
            label(b),
            a.max_amplification_db,
            a.max_amplification_f_hz,
            a.modulus_margin,
            a.delay_margin_samples
                .map_or("none".to_string(), |d| format!("{d:.2} samples")),
            at.join(", ")
        );
    }
    let panels: Vec<(String, Vec<render::freq_plot::SensitivityCurve>)> = (0..2)
        .map(|i| {
            let curves = beds
                .iter()
                .filter(|b| b.analysis.f_hz.len() == grid.len())
                .map(|b| render::freq_plot::SensitivityCurve {
                    label: label(b),
                    db: b.analysis.s_diag[i].iter().map(|v| db(*v)).collect(),
                    color: b.design.index() + if b.with_tones { 3 } else { 0 },
                    dashed: b.design == Design::Ours && !b.with_tones,
                })
                .collect();
            (
                format!("output y{} (M{}): |S{}{}|", i + 1, i + 1, i + 1, i + 1),
                curves,
            )
        })
        .collect();
    create_out(&args.out)?;
    let p = args.out.join("water-bed.png");
    render::freq_plot::water_bed_plot(
        "The water bed: |S| per output, the paper's design, the improved set and ours",
        &grid,
        &panels,
        &args.reject_hz,
        &p,
    )?;
    println!("plot -> {}", p.display());
    Ok(())
}

fn run_sweep_cmd(args: &RejectionArgs, assets: &Path, designs: &[Design]) -> Result<()> {
    let plant = match args.plant {
        SweepPlantArg::Scenario => StudyPlant::Scenario,
        SweepPlantArg::Linear => StudyPlant::Linear,
    };
    if let Some(csv) = &args.from_csv {
        create_out(&args.out)?;
        let text =
            std::fs::read_to_string(csv).with_context(|| format!("reading {}", csv.display()))?;
        let results = read_sweep_csv(&text, &csv.display().to_string())?;
        return report(&results, plant, &args.out);
    }
    let base = args
        .scenario
        .clone()
        .unwrap_or_else(|| default_sweep_base(assets));
    for w in &LoadedScenario::load(&base)?.warnings {
        eprintln!("warning: {w}");
    }
    let text =
        std::fs::read_to_string(&base).with_context(|| format!("reading {}", base.display()))?;
    let grid = speeds(&args.grid_speeds, "--grid-speeds")?;
    let spec = SweepSpec {
        same_hz: speeds(&args.speeds, "--speeds")?,
        grid_m1_hz: grid.clone(),
        grid_m2_hz: grid,
        designs: designs.to_vec(),
        plant,
    };
    let points = sweep_points(&spec);
    if points.is_empty() {
        bail!("--speeds and --grid-speeds give no point to run");
    }
    create_out(&args.out)?;
    let shard = resolve_shard(args.shard.as_deref(), args.shards, &process_env)?;
    let (range, csv_name) = match &shard {
        Some(sh) => {
            let r = shard_range(points.len(), sh.index, sh.count);
            println!(
                "shard {}/{} from {}: points {}..{} of 0..{}",
                sh.index + 1,
                sh.count,
                sh.source,
                r.start,
                r.end,
                points.len()
            );
            (r, sim::sweep::shard_csv_name(sh.index, sh.count))
        }
        None => (0..points.len(), "rejection-sweep.csv".to_string()),
    };
    let (pool, jobs) = pool(args.jobs)?;
    let pb = progress_bar(range.len() as u64, "rejection sweep", args.quiet);
    let start = std::time::Instant::now();
    let results = run_sweep(
        &text,
        &base,
        assets,
        plant,
        &points[range.clone()],
        &pool,
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    let p = args.out.join(&csv_name);
    write_atomic(&p, &sweep_csv(&results))?;
    println!(
        "{} of {} points in {:.1} s on {jobs} thread(s) -> {}",
        results.len(),
        points.len(),
        start.elapsed().as_secs_f64(),
        p.display()
    );
    if shard.is_some() {
        println!(
            "the plots need every shard: `rig sweep --merge DIR --out DIR`, then \
             `rig rejection --sweep --from-csv DIR/sweep.csv`"
        );
        return Ok(());
    }
    report(&results, plant, &args.out)
}

/// Prints each design's summary and draws the plots of a whole sweep.
fn report(results: &[SweepResult], plant: StudyPlant, out: &Path) -> Result<()> {
    let mut designs: Vec<Design> = results.iter().map(|r| r.point.design).collect();
    designs.sort();
    designs.dedup();
    let get = |r: &SweepResult, n: &str| r.metrics.get(n).copied().unwrap_or(f64::NAN);
    let same: Vec<&SweepResult> = results
        .iter()
        .filter(|r| r.point.m1_hz == r.point.m2_hz)
        .collect();
    let mut xs: Vec<f64> = same.iter().map(|r| r.point.m1_hz).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let at = |d: Design, f1: f64, f2: f64| {
        results
            .iter()
            .find(|r| r.point.design == d && r.point.m1_hz == f1 && r.point.m2_hz == f2)
    };
    let target = match plant {
        StudyPlant::Scenario => sim::rejection_study::TARGET_RAPIER_DB,
        StudyPlant::Linear => sim::rejection_study::TARGET_LINEAR_DB,
    };
    for d in &designs {
        let mine: Vec<&SweepResult> = results.iter().filter(|r| r.point.design == *d).collect();
        let meets = |r: &SweepResult| (1..=2).all(|i| get(r, &format!("m{i}.meets_target")) == 1.0);
        let count = |equal: bool| {
            let of: Vec<&&SweepResult> = mine
                .iter()
                .filter(|r| (r.point.m1_hz == r.point.m2_hz) == equal)
                .collect();
            (of.iter().filter(|r| meets(r)).count(), of.len())
        };
        let ((s_ok, s_n), (g_ok, g_n)) = (count(true), count(false));
        let worst = |i: usize| {
            mine.iter()
                .map(|r| (get(r, &format!("m{i}.attenuation_db")), r.point))
                .filter(|(v, _)| v.is_finite())
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map_or("-".to_string(), |(v, p)| {
                    format!("{v:.1} dB at {} / {} Hz", p.m1_hz, p.m2_hz)
                })
        };
        println!(
            "{}: both masses >= {target:.0} dB or floor - 6 dB at {s_ok} of {s_n} equal speeds and \
             {g_ok} of {g_n} different speeds; lowest M1 {}, lowest M2 {}",
            d.name(),
            worst(1),
            worst(2)
        );
    }
    if xs.len() >= 2 {
        let panels: Vec<render::report::LinePanel> = (1..=2)
            .map(|i| {
                let mut lines: Vec<render::report::PanelLine> = designs
                    .iter()
                    .map(|d| render::report::PanelLine {
                        label: d.name().to_string(),
                        values: xs
                            .iter()
                            .map(|f| {
                                at(*d, *f, *f)
                                    .map_or(f64::NAN, |r| get(r, &format!("m{i}.attenuation_db")))
                            })
                            .collect(),
                        dashed: false,
                        color: Some(d.index()),
                    })
                    .collect();
                // The floor is the law-off run's: the same for every design at a speed.
                lines.push(render::report::PanelLine {
                    label: "encoder floor 20 log10(A/(q/2))".into(),
                    values: xs
                        .iter()
                        .map(|f| {
                            designs
                                .iter()
                                .find_map(|d| at(*d, *f, *f))
                                .map_or(f64::NAN, |r| get(r, &format!("m{i}.encoder_floor_db")))
                        })
                        .collect(),
                    dashed: true,
                    color: None,
                });
                render::report::LinePanel {
                    title: format!("M{i}"),
                    lines,
                    hlines: vec![(target, format!("target {target:.0} dB"))],
                }
            })
            .collect();
        let p = out.join("rejection-sweep.png");
        render::report::panel_lines(
            &format!(
                "Attenuation of the wheels' tone, both wheels at one speed ({} plant)",
                plant.name()
            ),
            "wheel speed [Hz]",
            "attenuation [dB]",
            &xs,
            &panels,
            &p,
        )?;
        println!("line plot -> {}", p.display());
    }
    let mut g1: Vec<f64> = results
        .iter()
        .filter(|r| r.point.m1_hz != r.point.m2_hz)
        .map(|r| r.point.m1_hz)
        .collect();
    g1.sort_by(f64::total_cmp);
    g1.dedup();
    let mut g2: Vec<f64> = results
        .iter()
        .filter(|r| r.point.m1_hz != r.point.m2_hz)
        .map(|r| r.point.m2_hz)
        .collect();
    g2.sort_by(f64::total_cmp);
    g2.dedup();
    if g1.len() >= 2 && g2.len() >= 2 {
        for d in &designs {
            for i in 1..=2 {
                let values: Vec<f64> = g1
                    .iter()
                    .flat_map(|a| g2.iter().map(move |b| (*a, *b)))
                    .map(|(a, b)| {
                        at(*d, a, b).map_or(f64::NAN, |r| get(r, &format!("m{i}.attenuation_db")))
                    })
                    .collect();
                let p = out.join(format!("rejection-grid-{}-m{i}.png", d.name()));
                render::report::sweep_plot(
                    "M1 wheel speed [Hz]",
                    &g1,
                    Some(("M2 wheel speed [Hz]", &g2)),
                    &values,
                    &format!("{} m{i}.attenuation_db", d.name()),
                    &p,
                )?;
                println!("heatmap -> {}", p.display());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_ranges_and_lists_and_name_the_flag() {
        assert_eq!(speeds("3:4:0.5", "--speeds").unwrap(), vec![3.0, 3.5, 4.0]);
        assert_eq!(speeds("6|7.5", "--speeds").unwrap(), vec![6.0, 7.5]);
        assert!(speeds("", "--speeds").unwrap().is_empty());
        for (bad, says) in [
            ("3:4", "LO:HI:STEP"),
            ("3:x:1", "`x` is not a number"),
            ("4:3:1", "LO <= HI"),
            ("0|6", "must be in"),
            ("3:4:0", "STEP > 0"),
        ] {
            let e = format!("{:#}", speeds(bad, "--grid-speeds").unwrap_err());
            assert!(
                e.contains("--grid-speeds") && e.contains(says),
                "{bad}: {e}"
            );
        }
    }
}
