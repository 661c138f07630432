//! `rig adaptation`: the offline analysis of a self-tuning run's adaptation (issue 15,
//! `sim::adaptation_analysis`). Streams the trace, rebuilds the law's regressor Ψ(k) (checked
//! against the trace's prediction errors), accumulates the excitation gate's windowed information
//! matrix F(k) = (1 − 1/N)F(k−1) + ΨΨᵀ and writes `adaptation.png` (θ, tr P, the dead zone's
//! activity, λ_min(F)) and `adaptation.csv` (the decimated series), and prints a summary: θ's drift
//! and its rate, λ_min's quantiles, the least excited direction and the drift against the
//! information.

use anyhow::{Context, Result, bail};
use clap::Args;
use sim::adaptation_analysis::{
    AdaptationReport, DEFAULT_EVERY_S, DEFAULT_WINDOW_S, analyse_trace, series_csv, sorted_eigen,
};
use std::path::PathBuf;

/// Arguments of `rig adaptation`.
#[derive(Args, Debug)]
pub struct AdaptationArgs {
    /// The trace of a self-tuning run (`trace.csv` of `rig run`; streamed, any length).
    pub trace: PathBuf,
    /// Output directory (default: the trace's own).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Window N of the information matrix [s] (the excitation gate's default is 400 ticks, 1 s).
    #[arg(long, default_value_t = DEFAULT_WINDOW_S)]
    pub window_s: f64,
    /// Interval between the decimated points of the plot and the CSV [s].
    #[arg(long, default_value_t = DEFAULT_EVERY_S)]
    pub every_s: f64,
}

/// Runs `rig adaptation`.
pub fn run(args: &AdaptationArgs) -> Result<()> {
    if !(args.window_s > 0.0 && args.window_s.is_finite()) {
        bail!(
            "--window-s {}: must be a positive number of seconds",
            args.window_s
        );
    }
    if !(args.every_s > 0.0 && args.every_s.is_finite()) {
        bail!(
            "--every-s {}: must be a positive number of seconds",
            args.every_s
        );
    }
    let out = match &args.out {
        Some(d) => d.clone(),
        None => args
            .trace
            .parent()
            .map_or_else(|| PathBuf::from("."), |p| p.to_path_buf()),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let start = std::time::Instant::now();
    let r = analyse_trace(&args.trace, args.window_s, args.every_s)?;
    let wall = start.elapsed().as_secs_f64();
    if r.points.is_empty() {
        bail!(
            "{}: {} rows, shorter than one --every-s interval ({} s): nothing to plot",
            args.trace.display(),
            r.rows,
            args.every_s
        );
    }
    let csv = out.join("adaptation.csv");
    std::fs::write(&csv, series_csv(&r)).with_context(|| format!("writing {}", csv.display()))?;
    let png = out.join("adaptation.png");
    let name = args
        .trace
        .canonicalize()
        .ok()
        .and_then(|p| {
            p.parent()
                .and_then(|d| d.file_name())
                .map(|s| s.to_string_lossy().to_string())
        })
        .unwrap_or_else(|| args.trace.display().to_string());
    render::adaptation_plot::adaptation_plot(&r, &format!("{name}: adaptation"), &png)?;
    print_summary(&r);
    println!(
        "{} rows read in {wall:.1} s -> {}, {}",
        r.rows,
        csv.display(),
        png.display()
    );
    Ok(())
}

/// Main components of a unit vector: the largest |vⱼ| until their squares reach 90 %.
fn main_components(r: &AdaptationReport, v: &[f64]) -> String {
    let n = r.n_params();
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|a, b| v[*b].abs().total_cmp(&v[*a].abs()));
    let mut acc = 0.0;
    let mut parts = Vec::new();
    for c in idx {
        if acc >= 0.9 {
            break;
        }
        acc += v[c] * v[c];
        let params: Vec<&str> = (0..r.shape.m)
            .filter_map(|row| r.theta_names.get(row * n + c).map(String::as_str))
            .collect();
        parts.push(format!(
            "{:+.3} {} [{}]",
            v[c],
            r.regressor_name(c),
            params.join(", ")
        ));
    }
    parts.join(", ")
}

fn print_summary(r: &AdaptationReport) {
    let last = r.points.last().map_or(r.t0_s, |p| p.t_s);
    println!(
        "{}: {}x ARX({}, {}), outputs in {}; {} rows, the last point {:.1} s after the first row, tick {:.4} s; F's window N = {} \
         ticks; {} points",
        r.path,
        r.shape.m,
        r.shape.na,
        r.shape.nb,
        r.shape.unit.symbol(),
        r.rows,
        last - r.t0_s,
        r.dt_s,
        r.window_ticks,
        r.points.len()
    );
    if r.truncated {
        println!("  (the trace's last line was cut and dropped)");
    }
    println!(
        "regressor check: {} estimator updates, max |e_rebuilt − e_trace| = {:.2e} {u} (trace's \
         e RMS {:.4} {u})",
        r.check.compared,
        r.check.max_abs_diff,
        r.check.e_rms,
        u = r.shape.unit.symbol()
    );
    println!();
    println!(
        "{:>14} {:>12} {:>12} {:>12} {:>12} {:>9} {:>12} {:>12}",
        "theta", "theta(0)", "end", "min", "max", "rel", "rate/h", "rate/h late"
    );
    for d in r.drift() {
        println!(
            "{:>14} {:>12.5e} {:>12.5e} {:>12.5e} {:>12.5e} {:>+9.4} {:>+12.3e} {:>+12.3e}",
            d.name, d.theta0, d.end, d.min, d.max, d.rel, d.rate_per_h, d.rate_late_per_h
        );
    }
    println!(
        "  rel: (end − θ(0)) / the row's largest |θ(0)| of the part (a or b); rate: over the run; \
         late: over its second half"
    );
    println!();
    for i in 0..r.shape.m {
        let (lo, hi) = r
            .points
            .iter()
            .map(|p| p.trace_p[i])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let sat: f64 =
            r.points.iter().map(|p| p.sat_fraction[i]).sum::<f64>() / r.points.len() as f64;
        println!(
            "estimator {}: tr P {lo:.6e} … {hi:.6e}; dead zone held {:.2} % of the updates; law \
             saturated command {} on {:.2} % of the ticks",
            i + 1,
            100.0 * r.dz_fraction[i],
            i + 1,
            100.0 * sat
        );
    }
    let q = r.lambda_min_quantiles(&[0.0, 0.1, 0.5, 0.9, 1.0]);
    let mut lmax: Vec<f64> = r.points.iter().map(|p| p.info.lambda_max).collect();
    lmax.sort_by(f64::total_cmp);
    println!(
        "lambda_min(F) over the points: min {:.3e}, 10 % {:.3e}, median {:.3e}, 90 % {:.3e}, max \
         {:.3e} (lambda_max median {:.3e})",
        q[0],
        q[1],
        q[2],
        q[3],
        q[4],
        lmax[lmax.len() / 2]
    );
    let eig = sorted_eigen(&r.mean_info);
    println!(
        "mean information per window F̄ = N·mean(ΨΨᵀ), eigenvalues: {}",
        eig.iter()
            .map(|(l, _)| format!("{l:.3e}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some((l, v)) = eig.first() {
        println!(
            "least excited direction of F̄ (λ {l:.3e}): {}",
            main_components(r, v.as_slice())
        );
        let mut cos: Vec<f64> = r
            .points
            .iter()
            .filter(|p| p.info.v_min.len() == v.len())
            .map(|p| p.info.v_min.dot(v).abs())
            .collect();
        cos.sort_by(f64::total_cmp);
        if let Some(c) = cos.get(cos.len() / 2) {
            println!("  median |cos| between each point's v_min(F(k)) and it: {c:.3}");
        }
    }
    for (j, (l, v)) in eig.iter().enumerate().skip(1) {
        println!(
            "  direction {} (λ {l:.3e}): {}",
            j + 1,
            main_components(r, v.as_slice())
        );
    }
    for i in 0..r.shape.m {
        let Some(d) = r.drift_against_information(i) else {
            continue;
        };
        let low2: f64 = d.shares.iter().take(2).map(|(_, s)| s).sum();
        println!(
            "estimator {} drift Δθ = θ(end) − θ(0): information along it ΔθᵀF̄Δθ/|Δθ|² = {:.3e} \
             (F̄'s λ {:.3e} … {:.3e}); {:.1} % of |Δθ|² on the two least excited directions; it \
             changes the one-step prediction by {:.2e} {} RMS",
            i + 1,
            d.rayleigh,
            eig.first().map_or(f64::NAN, |e| e.0),
            eig.last().map_or(f64::NAN, |e| e.0),
            100.0 * low2,
            d.prediction_rms,
            r.shape.unit.symbol()
        );
        if let (Some(fit), Some(last)) = (r.ls_fit.get(i).and_then(|f| f.as_ref()), r.points.last())
        {
            let n = r.n_params();
            let th0 = &r.theta0[i * n..(i + 1) * n];
            let d: Vec<f64> = (0..n).map(|j| last.theta[i * n + j] - th0[j]).collect();
            let g: Vec<f64> = (0..n).map(|j| fit[j] - th0[j]).collect();
            let dot: f64 = d.iter().zip(&g).map(|(a, b)| a * b).sum();
            let (nd, ng) = (
                d.iter().map(|v| v * v).sum::<f64>().sqrt(),
                g.iter().map(|v| v * v).sum::<f64>().sqrt(),
            );
            println!(
                "  the run's batch LS fit θ_LS = (ΣΨΨᵀ)⁻¹ΣΨy: {}",
                (0..n)
                    .map(|j| format!("{} {:.4e}", r.theta_names[i * n + j], fit[j]))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            println!(
                "  cos(θ(end) − θ(0), θ_LS − θ(0)) = {:.3}; θ(end) − θ(0) projects onto {:.2} of θ_LS − θ(0)",
                dot / (nd * ng),
                dot / (ng * ng)
            );
        }
    }
}
