//! `rig frf`: the non-parametric 2×2 frequency response of a recorded experiment, streamed.

use anyhow::{Context, Result, bail};
use clap::Args;
use controller::io::TICK_S;
use render::frf_plot::{ModelCurve, frf_plot};
use sim::frf::{Frf, Method, estimate_file, linear_plant_frf};
use sim::params::RigParams;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `rig frf`.
#[derive(Args, Debug)]
pub struct FrfArgs {
    /// The trace (streamed: any length).
    pub trace: PathBuf,
    /// The scenario that recorded it: a multisine in its [law] gives the period and the lines
    /// (H1 over periods); otherwise Welch.
    #[arg(long, value_name = "SCENARIO.toml")]
    pub scenario: Option<PathBuf>,
    /// Welch block resolution [Hz] (without a multisine).
    #[arg(long, default_value_t = 0.25)]
    pub resolution_hz: f64,
    /// Welch: highest frequency [Hz].
    #[arg(long, default_value_t = 40.0)]
    pub f_max_hz: f64,
    /// Draw this rig file's linear model (exact FRF) beside the estimate: a path or `paper`
    /// (default: the paper preset; `none` for no model).
    #[arg(long, value_name = "RIG.toml")]
    pub rig: Option<String>,
    /// Output prefix: PREFIX.csv and PREFIX.png (default: beside the trace, `frf`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `rig frf`.
pub fn run(args: &FrfArgs) -> Result<()> {
    let method = match &args.scenario {
        Some(s) => {
            let loaded = sim::scenario::LoadedScenario::load(s)?;
            let ms = match &loaded.scenario.law {
                sim::scenario::LawSection::OpenLoop { m1, m2, .. } => {
                    [m1, m2].into_iter().find_map(|s| s.multisine(TICK_S).ok())
                }
                _ => None,
            };
            match ms {
                Some(m) => Method::Periodic {
                    period_samples: m.period_samples(),
                    lines: m.lines().to_vec(),
                },
                None => Method::welch(args.resolution_hz, args.f_max_hz, TICK_S, 60),
            }
        }
        None => {
            if !(args.resolution_hz > 0.0 && args.resolution_hz.is_finite()) {
                bail!("--resolution-hz = {}: must be positive", args.resolution_hz);
            }
            Method::welch(args.resolution_hz, args.f_max_hz, TICK_S, 60)
        }
    };
    let periodic = matches!(method, Method::Periodic { .. });
    let frf = estimate_file(&args.trace, method, TICK_S)
        .with_context(|| format!("estimating the FRF of {}", args.trace.display()))?;
    if frf.blocks < 3 {
        bail!(
            "{}: only {} usable blocks ({} dropped as transients): at least 3 are needed for a \
             coherence and a noise band; record more periods",
            args.trace.display(),
            frf.blocks,
            frf.dropped
        );
    }
    let rig = match args.rig.as_deref() {
        Some("none") => None,
        Some(p) => Some(sim::scenario::files::load_rig_arg(p)?.0),
        None => Some(RigParams::paper()?),
    };
    let prefix = args.out.clone().unwrap_or_else(|| {
        args.trace
            .parent()
            .map(|p| p.join("frf"))
            .unwrap_or_else(|| PathBuf::from("frf"))
    });
    if let Some(dir) = prefix.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the folder {}", dir.display()))?;
    }
    let model: Option<Vec<_>> = rig.as_ref().map(|r| {
        frf.points
            .iter()
            .map(|p| linear_plant_frf(r, p.f_hz).unwrap_or_default())
            .collect()
    });
    let csv = prefix.with_extension("csv");
    write_csv(&frf, model.as_deref(), &csv)?;
    let png = prefix.with_extension("png");
    let label = rig
        .as_ref()
        .map(|r| format!("linear model of `{}`", r.name))
        .unwrap_or_default();
    let curves: Vec<ModelCurve<'_>> = model
        .map(|g| {
            vec![ModelCurve {
                label: &label,
                g: g.into_iter()
                    .map(|m| [[m[0][0], m[0][1]], [m[1][0], m[1][1]]])
                    .collect(),
            }]
        })
        .unwrap_or_default();
    frf_plot(
        &frf,
        &curves,
        &format!(
            "{}: {} FRF, {} blocks",
            args.trace.display(),
            if periodic {
                "H1 over multisine periods"
            } else {
                "Welch H1"
            },
            frf.blocks
        ),
        &png,
    )
    .with_context(|| format!("writing {}", png.display()))?;
    let coherent = frf
        .points
        .iter()
        .filter(|p| p.coherence.iter().all(|c| *c >= 0.9))
        .count();
    println!(
        "FRF of {} ({} rows): {} points, {} blocks averaged{}, {} points with γ² ≥ 0.9 on both \
         outputs",
        args.trace.display(),
        frf.rows,
        frf.points.len(),
        frf.blocks,
        if periodic {
            format!(", {} transient periods dropped", frf.dropped)
        } else {
            String::new()
        },
        coherent
    );
    println!("CSV written to {}", csv.display());
    println!("Plot written to {}", png.display());
    Ok(())
}

/// One row per frequency: f_hz, then per path g{i}{j}_re/_im [m/V], mag_db (re 1 m/V), phase_deg,
/// sigma [m/V], then coherence per output, then the model's mag_db and phase_deg per path.
fn write_csv(
    frf: &Frf,
    model: Option<&[[[nalgebra::Complex<f64>; 2]; 2]]>,
    path: &std::path::Path,
) -> Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let mut head = vec!["f_hz".to_string()];
    for i in 1..=2 {
        for j in 1..=2 {
            for c in [
                "re_m_per_v",
                "im_m_per_v",
                "mag_db",
                "phase_deg",
                "sigma_m_per_v",
            ] {
                head.push(format!("g{i}{j}_{c}"));
            }
        }
    }
    head.push("coherence1".into());
    head.push("coherence2".into());
    if model.is_some() {
        for i in 1..=2 {
            for j in 1..=2 {
                head.push(format!("model_g{i}{j}_mag_db"));
                head.push(format!("model_g{i}{j}_phase_deg"));
            }
        }
    }
    writeln!(w, "{}", head.join(","))?;
    let num = |v: Option<f64>| v.map(|v| format!("{v:.9e}")).unwrap_or_default();
    for (k, p) in frf.points.iter().enumerate() {
        let mut row = vec![format!("{:.6}", p.f_hz)];
        for i in 0..2 {
            for j in 0..2 {
                let g = p.g[i][j];
                row.push(num(g.map(|g| g.re)));
                row.push(num(g.map(|g| g.im)));
                row.push(num(g.map(|g| 20.0 * g.norm().max(1e-300).log10())));
                row.push(num(g.map(|g| g.arg().to_degrees())));
                row.push(num(p.sigma[i][j]));
            }
        }
        row.push(format!("{:.6}", p.coherence[0]));
        row.push(format!("{:.6}", p.coherence[1]));
        if let Some(m) = model {
            for g in m[k].iter().flatten() {
                row.push(num(Some(20.0 * g.norm().max(1e-300).log10())));
                row.push(num(Some(g.arg().to_degrees())));
            }
        }
        writeln!(w, "{}", row.join(","))?;
    }
    w.flush()?;
    Ok(())
}
