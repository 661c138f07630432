//! `rig paper`: the paper's six experiments, run with the paper's parameters, and a side-by-side
//! table of each claim, our figure, and whether the claim reproduced.
//!
//! How each claim is judged (our operationalisation, stated in the table's last column):
//! 1. *The identified model is close to Table 1*: each diagonal pole's natural frequency within
//!    5 % and its decay rate −ln|z|/T within 25 % of Table 1's (the calibration criterion).
//! 2. *PID deviates at the peaks*: on some mass the output's amplitude falls short of the
//!    reference's by at least 5 % (the undershoot at the peaks that Fig. 4 shows). The table also
//!    gives the RMS error near the peaks against near the crossings; our first criterion was that
//!    ratio ≥ 1.5, which phase lag at the crossings defeats (see the issue note).
//! 3. *LS with λ = 0.995 bursts, the control chattering between ±9 V*: on some mass more than 10
//!    rail-to-rail flips per second, more than 25 % of ticks at a rail, and an RMS tracking error
//!    at least 5 times the modified LS's.
//! 4. *The modified LS removes the bursting and tracks better than PID*: RMS error below PID's on
//!    both masses and at most a fifth of LS-λ's rail flips.
//! 5. *The vibration amplitude falls to about one sixth*: suppression ratio ≥ 4 on both masses.
//! 6. *Random excitation is also well suppressed*: suppression ratio ≥ 2 on both masses.
//!
//! `--set improved` runs the same six experiments from `assets/scenarios/improved/` (our robust
//! options of issue 15, docs/adaptation-over-hours.md) beside the paper's six, judges both with
//! the same criteria, and writes one table with the two sets' figures side by side.

use super::assets::AssetsArg;
use super::run::{fmt_metric, plots};
use anyhow::{Context, Result, bail};
use clap::Args;
use rayon::prelude::*;
use sim::experiment::{self, Metrics, RunOptions, RunOutput};
use sim::identify::TABLE1_DIAGONAL_POLES;
use sim::scenario::LoadedScenario;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The six scenarios, in the paper's order.
pub const PAPER_SCENARIOS: [&str; 6] = [
    "01-identification.toml",
    "02-pid-tracking.toml",
    "03-self-tuning-ls.toml",
    "04-self-tuning-modified-ls.toml",
    "05-vibration-suppression.toml",
    "06-random-excitation.toml",
];

/// Which six scenarios `rig paper` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScenarioSet {
    /// `scenarios/paper/`: the paper's parameters.
    Paper,
    /// `scenarios/improved/`: the same experiments with our robust options, run beside the
    /// paper's set; the claims table puts the two side by side.
    Improved,
}

impl ScenarioSet {
    /// The set's folder under `assets/scenarios/` (also the default output folder under `out/`).
    pub fn dir_name(self) -> &'static str {
        match self {
            ScenarioSet::Paper => "paper",
            ScenarioSet::Improved => "improved",
        }
    }
}

/// Arguments of `rig paper`.
#[derive(Args, Debug)]
pub struct PaperArgs {
    /// Output directory for the runs (DIR/<scenario>/) and `results.md` [default: out/SET].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The scenario set: `paper` (the paper's parameters) or `improved` (our robust options,
    /// judged beside the paper's set).
    #[arg(long, value_enum, default_value_t = ScenarioSet::Paper)]
    pub set: ScenarioSet,
    /// The assets directory holding scenarios/paper/, scenarios/improved/ and models/.
    #[command(flatten)]
    pub assets: AssetsArg,
    /// Skip the PNG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Write the freshly identified model over models/paper-rig.toml (θ(0) of runs 3–6).
    #[arg(long)]
    pub update_model: bool,
}

/// One row of the claims table.
#[derive(Clone, Debug)]
pub struct Claim {
    /// The paper's claim.
    pub claim: &'static str,
    /// Our figure.
    pub ours: String,
    /// Whether it reproduced.
    pub reproduced: bool,
    /// How it was judged.
    pub criterion: &'static str,
}

fn get(m: &Metrics, k: &str) -> f64 {
    m.get(k).copied().unwrap_or(f64::NAN)
}

fn mm(v: f64) -> String {
    format!("{:.3} mm", v * 1e3)
}

/// Judges the six claims from the six runs' metrics (in [`PAPER_SCENARIOS`] order).
pub fn judge(runs: &[Metrics]) -> Vec<Claim> {
    let [id, pid, ls, md, vib, rnd] = match runs {
        [a, b, c, d, e, f] => [a, b, c, d, e, f],
        _ => return Vec::new(),
    };
    let mut out = Vec::new();
    // 1. identification
    let mut ok = true;
    let mut ours = String::new();
    for (i, (tf, tz)) in TABLE1_DIAGONAL_POLES.iter().copied().enumerate() {
        let f = get(id, &format!("y{}.pole_freq_hz", i + 1));
        let z = get(id, &format!("y{}.pole_abs", i + 1));
        let decay = -z.ln() * controller::io::RATE_HZ;
        let tdecay = -tz.ln() * controller::io::RATE_HZ;
        ok &= (f / tf - 1.0).abs() <= 0.05 && (decay / tdecay - 1.0).abs() <= 0.25;
        let _ = write!(
            ours,
            "y{}: {:.2} Hz, |z| {:.4} (Table 1: {:.2} Hz, {:.4}); ",
            i + 1,
            f,
            z,
            tf,
            tz
        );
    }
    let fit = |k: &str| {
        id.get(k).map_or("n/a (no simulated fit)".to_string(), |f| {
            format!("{f:.1} %")
        })
    };
    let _ = write!(
        ours,
        "fit {} / {}",
        fit("y1.fit_percent"),
        fit("y2.fit_percent")
    );
    out.push(Claim {
        claim: "the identified model is close to Table 1",
        ours,
        reproduced: ok,
        criterion: "diagonal poles: frequency within 5 %, decay within 25 %",
    });
    // 2. PID at the peaks
    let ratio = |i: usize| {
        get(pid, &format!("m{i}.peak_region_rms_error_m"))
            / get(pid, &format!("m{i}.crossing_region_rms_error_m"))
    };
    let short = |m: &Metrics, i: usize| {
        get(m, &format!("m{i}.amplitude_deficit_m"))
            / (get(m, &format!("m{i}.amplitude_m")) + get(m, &format!("m{i}.amplitude_deficit_m")))
    };
    let (d1, d2) = (short(pid, 1), short(pid, 2));
    out.push(Claim {
        claim: "PID deviates from the reference at the peaks",
        ours: format!(
            "peaks short of the reference by M1 {} ({:.1} %), M2 {} ({:.1} %) (modified LS: {:.1} %, {:.1} %); \
             RMS error at the peaks / at the crossings: M1 {:.2}x, M2 {:.2}x",
            mm(get(pid, "m1.amplitude_deficit_m")),
            100.0 * d1,
            mm(get(pid, "m2.amplitude_deficit_m")),
            100.0 * d2,
            100.0 * short(md, 1),
            100.0 * short(md, 2),
            ratio(1),
            ratio(2),
        ),
        reproduced: d1 >= 0.05 || d2 >= 0.05,
        criterion: "output amplitude >= 5 % short of the reference's on some mass",
    });
    // 3. LS bursting
    let burst = (1..=2).any(|i| {
        get(ls, &format!("m{i}.rail_flips_per_s")) > 10.0
            && get(ls, &format!("m{i}.saturation_fraction")) > 0.25
            && get(ls, &format!("m{i}.rms_error_m")) >= 5.0 * get(md, &format!("m{i}.rms_error_m"))
    });
    out.push(Claim {
        claim: "LS with lambda = 0.995 bursts; u chatters between the +-9 V rails",
        ours: format!(
            "M1: {:.1} rail flips/s, {:.0} % of ticks at a rail, RMS error {}; M2: {:.1} flips/s, {:.0} %, {}",
            get(ls, "m1.rail_flips_per_s"),
            100.0 * get(ls, "m1.saturation_fraction"),
            mm(get(ls, "m1.rms_error_m")),
            get(ls, "m2.rail_flips_per_s"),
            100.0 * get(ls, "m2.saturation_fraction"),
            mm(get(ls, "m2.rms_error_m")),
        ),
        reproduced: burst,
        criterion: "> 10 flips/s, > 25 % at a rail, RMS >= 5x modified LS's, on some mass",
    });
    // 4. modified LS
    let better = (1..=2)
        .all(|i| get(md, &format!("m{i}.rms_error_m")) < get(pid, &format!("m{i}.rms_error_m")));
    let flips = |m: &Metrics| get(m, "m1.rail_flips_per_s") + get(m, "m2.rail_flips_per_s");
    let calmer = flips(md) <= 0.2 * flips(ls);
    out.push(Claim {
        claim: "the modified LS removes the bursting and tracks better than PID",
        ours: format!(
            "RMS error M1 {} (PID {}), M2 {} (PID {}); rail flips {:.1}/s (LS-lambda {:.1}/s)",
            mm(get(md, "m1.rms_error_m")),
            mm(get(pid, "m1.rms_error_m")),
            mm(get(md, "m2.rms_error_m")),
            mm(get(pid, "m2.rms_error_m")),
            flips(md),
            flips(ls)
        ),
        reproduced: better && calmer,
        criterion: "RMS below PID's on both masses; flips <= 1/5 of LS-lambda's",
    });
    // 5. and 6. suppression
    for (m, claim, min, criterion) in [
        (
            vib,
            "the vibration amplitude falls to about one sixth (Fig. 9)",
            4.0,
            "suppression ratio >= 4 on both masses",
        ),
        (
            rnd,
            "random excitation is also well suppressed (Fig. 10)",
            2.0,
            "suppression ratio >= 2 on both masses",
        ),
    ] {
        let (a, b) = (
            get(m, "m1.suppression_ratio"),
            get(m, "m2.suppression_ratio"),
        );
        out.push(Claim {
            claim,
            ours: format!(
                "amplitude ratio uncontrolled/controlled: M1 {a:.1} ({} -> {}), M2 {b:.1} ({} -> {})",
                mm(get(m, "m1.uncontrolled_amplitude_m")),
                mm(get(m, "m1.amplitude_m")),
                mm(get(m, "m2.uncontrolled_amplitude_m")),
                mm(get(m, "m2.amplitude_m")),
            ),
            reproduced: a >= min && b >= min,
            criterion,
        });
    }
    out
}

/// The claims of two sets side by side as Markdown: the paper's parameters and our robust options,
/// row by row (both from [`judge`], so the criteria are the same).
pub fn claims_side_by_side_markdown(paper: &[Claim], improved: &[Claim]) -> String {
    let mut s = String::from(
        "| # | the paper's claim | the paper's parameters | reproduced | our robust options | reproduced | judged by |\n\
         |---|---|---|---|---|---|---|\n",
    );
    let esc = |t: &str| t.replace('|', "\\|");
    let yes = |c: &Claim| if c.reproduced { "yes" } else { "**no**" };
    for (i, (p, r)) in paper.iter().zip(improved).enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            i + 1,
            esc(p.claim),
            esc(&p.ours),
            yes(p),
            esc(&r.ours),
            yes(r),
            p.criterion
        );
    }
    s
}

/// The claims table as Markdown.
pub fn claims_markdown(claims: &[Claim]) -> String {
    let mut s = String::from(
        "| # | the paper's claim | our figure | reproduced | judged by |\n|---|---|---|---|---|\n",
    );
    let esc = |t: &str| t.replace('|', "\\|");
    for (i, c) in claims.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            i + 1,
            esc(c.claim),
            esc(&c.ours),
            if c.reproduced { "yes" } else { "**no**" },
            c.criterion
        );
    }
    s
}

/// Loads the six scenarios of `set` from `assets`.
pub fn load_all(assets: &Path, set: ScenarioSet) -> Result<Vec<LoadedScenario>> {
    PAPER_SCENARIOS
        .iter()
        .map(|f| {
            let p = assets.join("scenarios").join(set.dir_name()).join(f);
            LoadedScenario::load(&p).map_err(anyhow::Error::from)
        })
        .collect()
}

/// Runs the six scenarios (two at a time) into `out`.
pub fn run_all(scenarios: &[LoadedScenario], out: &Path) -> Result<Vec<RunOutput>> {
    scenarios
        .par_iter()
        .map(|l| {
            experiment::run(
                l,
                RunOptions {
                    out_dir: Some(out.join(&l.scenario.name)),
                    progress: None,
                },
            )
            .with_context(|| format!("running {}", l.path.display()))
        })
        .collect()
}

/// Runs `rig paper`.
pub fn run(args: &PaperArgs) -> Result<()> {
    let assets = args.assets.resolve()?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("out").join(args.set.dir_name()));
    if args.update_model && args.set != ScenarioSet::Paper {
        bail!(
            "--update-model takes θ(0) from the paper set's identification: use it with --set paper"
        );
    }
    // The improved set is judged beside the paper's: both sets run, into the same folder (their
    // scenario names differ).
    let mut scenarios = load_all(&assets, ScenarioSet::Paper)?;
    if args.set == ScenarioSet::Improved {
        scenarios.extend(load_all(&assets, ScenarioSet::Improved)?);
    }
    eprintln!(
        "running {} experiments ({} set) into {} ...",
        scenarios.len(),
        args.set.dir_name(),
        out.display()
    );
    let runs = run_all(&scenarios, &out)?;
    for (l, r) in scenarios.iter().zip(&runs) {
        if let Some(s) = &r.stopped {
            bail!("{} stopped early: {s}", l.scenario.name);
        }
        if !args.no_plots {
            plots(l, r, &out.join(&l.scenario.name))?;
        }
    }
    if args.update_model {
        let id = runs[0]
            .identified
            .as_ref()
            .context("the identification run produced no model")?;
        let p = assets.join("models/paper-rig.toml");
        let old = controller::arx::ArxModel::from_toml_file(&p).ok();
        let model = id.model.clone().with_name("paper-rig").with_description(
            old.map(|m| m.description().to_string())
                .unwrap_or_else(|| "theta(0) of the paper scenarios".into()),
        );
        model.write_toml_file(&p)?;
        eprintln!("wrote {}", p.display());
    }
    let metrics: Vec<Metrics> = runs.iter().map(|r| r.metrics.clone()).collect();
    let (paper_metrics, improved_metrics) =
        metrics.split_at(PAPER_SCENARIOS.len().min(metrics.len()));
    let paper_claims = judge(paper_metrics);
    let (claims, table, mut doc, shown) = match args.set {
        ScenarioSet::Paper => {
            let table = claims_markdown(&paper_claims);
            let doc = String::from(
                "# The paper's experiments, reproduced\n\nWritten by `rig paper`. Each experiment runs with the paper's parameters on our rig \
                 (assets/rigs/paper.toml, spring and friction nonlinearities on); θ(0) is our own identification.\n\n",
            );
            (paper_claims, table, doc, 0..PAPER_SCENARIOS.len())
        }
        ScenarioSet::Improved => {
            let improved_claims = judge(improved_metrics);
            let table = claims_side_by_side_markdown(&paper_claims, &improved_claims);
            let doc = String::from(
                "# The paper's experiments with our robust options\n\nWritten by `rig paper --set improved`. The six experiments of \
                 `assets/scenarios/paper/` (the paper's parameters) and of `assets/scenarios/improved/` (the same experiments with \
                 our robust options of issue 15: for every self-tuning law the (1 + q⁻¹) roll-off in S̃; for the modified least \
                 squares also the dead zone sized from the encoder, the projection onto the paper's parameter ranges and leakage \
                 toward θ(0); see docs/adaptation-over-hours.md) run on the same rig and are judged by the same criteria. Runs 1 \
                 and 2 (identification, PID) do not adapt and are the same in both sets; run 3 keeps the paper's least squares \
                 with forgetting, whose bursting is claim 3.\n\n",
            );
            (
                improved_claims,
                table,
                doc,
                PAPER_SCENARIOS.len()..scenarios.len(),
            )
        }
    };
    println!("\n{table}");
    doc.push_str(&table);
    doc.push_str("\n## Metrics per run\n\n");
    for (l, r) in scenarios[shown.clone()].iter().zip(&runs[shown]) {
        let _ = writeln!(
            doc,
            "### {}\n\n{}\n\n| metric | value |\n|---|---|",
            l.scenario.name, l.scenario.description
        );
        for (k, v) in &r.metrics {
            let _ = writeln!(doc, "| `{k}` | {} |", fmt_metric(*v));
        }
        doc.push('\n');
    }
    let p = out.join("results.md");
    std::fs::write(&p, doc).with_context(|| format!("writing {}", p.display()))?;
    eprintln!("wrote {}", p.display());
    let failed = claims.iter().filter(|c| !c.reproduced).count();
    if failed > 0 {
        eprintln!(
            "{failed} of {} claims did not reproduce (see the table)",
            claims.len()
        );
    }
    Ok(())
}
