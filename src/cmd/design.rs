//! `rig design`: pole placement for an ARX model, printed for people or as JSON for tools.
//!
//! The JSON shape is documented in `docs/design-json.md` and versioned by its `schema` field.

use anyhow::{Context, Result, bail};
use clap::Args;
use controller::arx::{ArxModel, pole_decay_per_s, pole_frequency_hz};
use controller::design::{AxisPoles, DEFAULT_CONDITION_LIMIT, DesignSpec, Designer, analyse};
use controller::freq::{F_MIN_HZ, LoopAnalysis, POINTS_PER_DECADE, analyse_loop, log_grid};
use controller::rejection::{
    QSection, RejectionAnalysis, RejectionConfig, analyse_rejection, design_sections,
};
use nalgebra::{Complex, DMatrix};
use serde::Serialize;
use std::path::PathBuf;

/// Arguments of `rig design`.
#[derive(Args, Debug)]
pub struct DesignArgs {
    /// ARX model file (TOML), or `builtin:table1` (the paper's Table 1) or `builtin:paper-rig`.
    /// Default: the paper rig's identified model, `models/paper-rig.toml` of the assets (the
    /// θ(0) of the paper scenarios and the viewer; its built-in copy without an assets folder).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Damping ratio ζ of the desired poles; one value for both axes or one per axis ("0.7,0.8").
    #[arg(
        long,
        default_value = "0.7",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub zeta: Vec<f64>,
    /// Natural frequency ωn [rad/s] of the desired poles; one value or one per axis.
    #[arg(
        long = "wn",
        default_value = "200",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    pub wn_rad_per_s: Vec<f64>,
    /// Total delay d in samples (the paper's d = 2: one tick of computation delay on top of the
    /// model's own).
    #[arg(long, default_value_t = 2)]
    pub d: usize,
    /// Print JSON (schema `rig-design/1`, see docs/design-json.md) instead of text.
    #[arg(long)]
    pub json: bool,
    /// The designed loop in frequency: write a Bode-style PNG of the singular values of S, T and
    /// S·G with the margins (to `--out`, default `design-freq.png`), print the margins, and add
    /// the curves and margins to `--json` (`frequency`). `--freq PNG` (the older form) names
    /// the file too.
    #[arg(long, value_name = "PNG", num_args = 0..=1, default_missing_value = DEFAULT_FREQ_PNG)]
    pub freq: Option<PathBuf>,
    /// The fixed factor (1 + q⁻¹) in S̃: a controller zero at Nyquist (the improved set's
    /// roll-off; `roll_off = true` in a scenario).
    #[arg(long)]
    pub roll_off: bool,
    /// Two auxiliary closed-loop poles per axis at z = P (0 ≤ P < 1; default none).
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    pub aux_pole: f64,
    /// Reject these tones [Hz] (comma-separated, up to four) with an internal model around the
    /// design (docs/rejection.md): prints the attenuation at each tone, the largest
    /// amplification and where, ΔM, the delay margin and the input-sensitivity peak; `--json`
    /// carries them (`rejection`).
    #[arg(long, value_name = "HZ", value_delimiter = ',')]
    pub reject_hz: Vec<f64>,
    /// −3 dB width of each notch [Hz] (with --reject-hz).
    #[arg(long, value_name = "HZ", default_value_t = controller::rejection::DEFAULT_NOTCH_BANDWIDTH_HZ)]
    pub notch_bandwidth_hz: f64,
    /// Depth of each notch [dB] (with --reject-hz; default: an exact internal model).
    #[arg(long, value_name = "DB")]
    pub depth_db: Option<f64>,
    /// The frequency plot's file (implies `--freq`).
    #[arg(long, value_name = "PNG")]
    pub out: Option<PathBuf>,
    /// The assets directory the default model is read from (see `rig paper --help`).
    #[command(flatten)]
    pub assets: super::assets::AssetsArg,
}

/// The frequency plot's default file.
pub const DEFAULT_FREQ_PNG: &str = "design-freq.png";

impl DesignArgs {
    /// The frequency plot to write, if any: `--out`, else `--freq`'s file; both given and
    /// different is an error.
    pub fn freq_png(&self) -> Result<Option<PathBuf>> {
        match (&self.freq, &self.out) {
            (None, None) => Ok(None),
            (Some(f), None) => Ok(Some(f.clone())),
            (Some(f), Some(o)) if f != o && f.as_os_str() != DEFAULT_FREQ_PNG => bail!(
                "--freq {} and --out {}: two files for one plot; give the file once (--freq \
                 --out PNG)",
                f.display(),
                o.display()
            ),
            (_, Some(o)) => Ok(Some(o.clone())),
        }
    }
}

/// The rejection part of the JSON (`--reject-hz`).
#[derive(Serialize, Debug)]
pub struct RejectionJson {
    /// Per tone: the frequency [Hz], the attenuation with the internal model and without it
    /// (the central design alone) [dB], capped at 300 dB.
    pub tones: Vec<ToneJson>,
    /// −3 dB width of each notch [Hz].
    pub notch_bandwidth_hz: f64,
    /// Depth asked for [dB] (null: exact internal model).
    pub depth_db: Option<f64>,
    /// The largest σ_max(S) over the grid [dB] (the water bed's peak).
    pub max_amplification_db: f64,
    /// Where [Hz].
    pub max_amplification_f_hz: f64,
    /// The same for the central design alone [dB].
    pub central_max_amplification_db: f64,
    /// Modulus margin ΔM = 1 / max σ_max(S).
    pub modulus_margin: f64,
    /// The smallest loop-at-a-time delay margin [samples] (null: no gain crossover).
    pub delay_margin_samples: Option<f64>,
    /// The input sensitivity's peak [dB].
    pub input_sensitivity_peak_db: f64,
    /// Where [Hz].
    pub input_sensitivity_peak_f_hz: f64,
}

/// One tone of the rejection part.
#[derive(Serialize, Debug)]
pub struct ToneJson {
    /// The tone [Hz].
    pub f_hz: f64,
    /// −20·log10 σ_max(S) at the tone with the internal model [dB].
    pub attenuation_db: f64,
    /// The same for the central design alone [dB].
    pub central_attenuation_db: f64,
}

/// The central design's options besides the spec.
#[derive(Clone, Copy, Debug, Default)]
pub struct CentralOptions {
    /// The (1 + q⁻¹) factor in S̃.
    pub roll_off: bool,
    /// Auxiliary poles at z = p (0: none).
    pub aux_pole: f64,
}

/// The central design (pole placement with the options) and its report.
pub fn central_design(
    model: &ArxModel,
    spec: &DesignSpec,
    opts: CentralOptions,
) -> Result<controller::design::DesignReport> {
    if !(0.0..1.0).contains(&opts.aux_pole) {
        bail!("--aux-pole {}: must be in [0, 1)", opts.aux_pole);
    }
    let rst = Designer::for_model(model, spec.clone())
        .context("pole placement failed")?
        .with_roll_off(opts.roll_off)
        .with_aux_pole(opts.aux_pole)
        .solve(model)
        .context("pole placement failed")?;
    Ok(analyse(model, spec, rst))
}

/// The rejection figures of `tones_hz` around the central design (`rig design --reject-hz`).
pub fn rejection_json(
    model: &ArxModel,
    spec: &DesignSpec,
    opts: CentralOptions,
    tones_hz: &[f64],
    notch_bandwidth_hz: f64,
    depth_db: Option<f64>,
) -> Result<(RejectionJson, RejectionAnalysis)> {
    let rep = central_design(model, spec, opts)?;
    let mut cfg = RejectionConfig::fixed(tones_hz.to_vec());
    cfg.notch_bandwidth_hz = notch_bandwidth_hz;
    cfg.depth_db = depth_db;
    cfg.validate(spec.dt_s)
        .map_err(|e| anyhow::anyhow!("--reject-hz: {e}"))?;
    let mut secs: Vec<QSection> = tones_hz
        .iter()
        .map(|&f| {
            let mut q = QSection::new(model.outputs(), f, cfg.rho(spec.dt_s));
            q.gain = cfg.depth_gain();
            q
        })
        .collect();
    design_sections(&mut secs, model, spec.d, spec.dt_s).map_err(|e| anyhow::anyhow!("{e}"))?;
    let grid = log_grid(F_MIN_HZ, model.sample_rate_hz(), POINTS_PER_DECADE);
    let an = analyse_rejection(model, &rep.rst, spec.d, &secs, &grid)
        .map_err(|e| anyhow::anyhow!("the frequency analysis failed: {e}"))?;
    let central = analyse_rejection(model, &rep.rst, spec.d, &[], &grid)
        .map_err(|e| anyhow::anyhow!("the frequency analysis failed: {e}"))?;
    let cap = |x: f64| x.min(300.0);
    let doc = RejectionJson {
        tones: an
            .tones
            .iter()
            .map(|t| ToneJson {
                f_hz: t.f_hz,
                attenuation_db: cap(t.attenuation_db),
                central_attenuation_db: cap(t.central_attenuation_db),
            })
            .collect(),
        notch_bandwidth_hz,
        depth_db,
        max_amplification_db: an.max_amplification_db,
        max_amplification_f_hz: an.max_amplification_f_hz,
        central_max_amplification_db: central.max_amplification_db,
        modulus_margin: an.modulus_margin,
        delay_margin_samples: an.delay_margin_samples,
        input_sensitivity_peak_db: an.input_sensitivity_peak_db,
        input_sensitivity_peak_f_hz: an.input_sensitivity_peak_f_hz,
    };
    Ok((doc, an))
}

/// A complex number with its z-plane readings.
#[derive(Serialize, Debug)]
pub struct PoleJson {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
    /// Modulus |z|.
    pub abs: f64,
    /// Natural frequency [Hz] of s = ln(z)/T (null at the origin).
    pub freq_hz: Option<f64>,
    /// Decay rate −ln|z|/T [1/s] (null at the origin).
    pub decay_per_s: Option<f64>,
}

fn pole(z: &Complex<f64>, dt_s: f64) -> PoleJson {
    let at_origin = z.norm() < 1e-12;
    PoleJson {
        re: z.re,
        im: z.im,
        abs: z.norm(),
        freq_hz: (!at_origin).then(|| pole_frequency_hz(*z, dt_s)),
        decay_per_s: (!at_origin).then(|| pole_decay_per_s(*z, dt_s)),
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// The model part of the JSON.
#[derive(Serialize, Debug)]
pub struct ModelJson {
    /// The model's name.
    pub name: String,
    /// Where it came from (a path, or `builtin:table1`).
    pub source: String,
    /// Outputs m.
    pub outputs: usize,
    /// Order of A.
    pub na: usize,
    /// Order of B.
    pub nb: usize,
    /// Output unit (`mm` or `m`).
    pub output_unit: String,
    /// Sample rate [Hz].
    pub sample_rate_hz: f64,
}

/// The spec part of the JSON.
#[derive(Serialize, Debug)]
pub struct SpecJson {
    /// ζ per axis.
    pub zeta: Vec<f64>,
    /// ωn [rad/s] per axis.
    pub wn_rad_per_s: Vec<f64>,
    /// Delay d [samples].
    pub d: usize,
    /// Sample period [s].
    pub dt_s: f64,
}

/// The whole `rig design --json` document (schema `rig-design/1`).
#[derive(Serialize, Debug)]
pub struct DesignJson {
    /// Always `rig-design/1` for this shape.
    pub schema: &'static str,
    /// The model designed for.
    pub model: ModelJson,
    /// The design specification.
    pub spec: SpecJson,
    /// R₀ … R_nr, each an m×m matrix as a list of rows.
    pub r: Vec<Vec<Vec<f64>>>,
    /// S̃₀ … S̃_ns, each an m×m matrix as a list of rows.
    pub s_tilde: Vec<Vec<Vec<f64>>>,
    /// 1-norm condition number of the Diophantine system.
    pub condition_number: f64,
    /// Desired poles (2 per axis).
    pub desired_poles: Vec<PoleJson>,
    /// Achieved closed-loop poles (all of them, including those at the origin).
    pub closed_loop_poles: Vec<PoleJson>,
    /// Largest distance from a desired pole to the nearest achieved one.
    pub pole_error: f64,
    /// Roots of det R: the controller's own poles.
    pub controller_poles: Vec<PoleJson>,
    /// True when every root of det R is inside the unit circle (R⁻¹ stable).
    pub controller_stable: bool,
    /// Open-loop poles of the model (roots of det A).
    pub model_poles: Vec<PoleJson>,
    /// Transmission zeros of the model (roots of det B without its delay).
    pub model_zeros: Vec<PoleJson>,
    /// The designed loop in frequency (with `--freq` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency: Option<FrequencyJson>,
    /// The tones' rejection (with `--reject-hz` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejection: Option<RejectionJson>,
}

/// One transfer matrix over the grid.
#[derive(Serialize, Debug)]
pub struct TransferJson {
    /// σ_max at each grid frequency [dB].
    pub sigma_max_db: Vec<f64>,
    /// σ_min at each grid frequency [dB].
    pub sigma_min_db: Vec<f64>,
    /// Element (i, j) magnitude [dB], `mag_db[i][j][k]` at grid point k.
    pub mag_db: Vec<Vec<Vec<f64>>>,
    /// Element (i, j) phase [°], wrapped to (−180°, 180°].
    pub phase_deg: Vec<Vec<Vec<f64>>>,
}

/// One loop's margins, broken at output i with the others closed.
#[derive(Serialize, Debug)]
pub struct LoopMarginsJson {
    /// The output (1-based: 1 = M1).
    pub output: usize,
    /// Gain margin [dB] at the worst phase crossover (null: none on the grid).
    pub gain_margin_db: Option<f64>,
    /// Its frequency [Hz].
    pub phase_crossover_hz: Option<f64>,
    /// Phase margin [°] at the worst gain crossover (null: none on the grid).
    pub phase_margin_deg: Option<f64>,
    /// Its frequency [Hz].
    pub gain_crossover_hz: Option<f64>,
    /// Delay margin [s] (null without a positive phase margin).
    pub delay_margin_s: Option<f64>,
    /// Delay margin in ticks of T.
    pub delay_margin_ticks: Option<f64>,
}

/// The `frequency` part of the JSON (docs/design-json.md).
#[derive(Serialize, Debug)]
pub struct FrequencyJson {
    /// The grid [Hz] (log-spaced, 100 points per decade, 0.1 Hz to Nyquist).
    pub f_hz: Vec<f64>,
    /// Output sensitivity S = (I + GK)⁻¹.
    pub sensitivity: TransferJson,
    /// Complementary sensitivity T = I − S.
    pub complementary: TransferJson,
    /// Input sensitivity (I + KG)⁻¹.
    pub input_sensitivity: TransferJson,
    /// Motor-input disturbance [V] to outputs [model unit]: S·G.
    pub disturbance_to_output: TransferJson,
    /// 1 / max σ_max(S).
    pub modulus_margin: f64,
    /// Where σ_max(S) peaks [Hz].
    pub modulus_margin_f_hz: f64,
    /// Loop-at-a-time margins.
    pub loops: Vec<LoopMarginsJson>,
}

fn transfer_json(r: &controller::freq::TransferResponse, m: usize) -> TransferJson {
    let db = |v: f64| 20.0 * v.max(1e-300).log10();
    let sv = r.singular_values();
    let el = |f: &dyn Fn(Complex<f64>) -> f64| -> Vec<Vec<Vec<f64>>> {
        (0..m)
            .map(|i| {
                (0..m)
                    .map(|j| r.element(i, j).into_iter().map(f).collect())
                    .collect()
            })
            .collect()
    };
    TransferJson {
        sigma_max_db: sv
            .iter()
            .map(|s| db(s.first().copied().unwrap_or(0.0)))
            .collect(),
        sigma_min_db: sv
            .iter()
            .map(|s| db(s.last().copied().unwrap_or(0.0)))
            .collect(),
        mag_db: el(&|c| db(c.norm())),
        phase_deg: el(&|c| c.arg().to_degrees()),
    }
}

/// The frequency part of the document.
pub fn frequency_json(an: &LoopAnalysis, m: usize, dt_s: f64) -> FrequencyJson {
    FrequencyJson {
        f_hz: an.f_hz.clone(),
        sensitivity: transfer_json(&an.sensitivity, m),
        complementary: transfer_json(&an.complementary, m),
        input_sensitivity: transfer_json(&an.input_sensitivity, m),
        disturbance_to_output: transfer_json(&an.disturbance_to_output, m),
        modulus_margin: an.modulus_margin,
        modulus_margin_f_hz: an.modulus_margin_f_hz,
        loops: an
            .loops
            .iter()
            .enumerate()
            .map(|(i, l)| LoopMarginsJson {
                output: i + 1,
                gain_margin_db: l.gain_margin_db,
                phase_crossover_hz: l.phase_crossover_hz,
                phase_margin_deg: l.phase_margin_deg,
                gain_crossover_hz: l.gain_crossover_hz,
                delay_margin_s: l.delay_margin_s,
                delay_margin_ticks: l.delay_margin_s.map(|d| d / dt_s),
            })
            .collect(),
    }
}

/// The frequency analysis of the design of `model` under `spec`.
pub fn loop_analysis(
    model: &ArxModel,
    spec: &DesignSpec,
    opts: CentralOptions,
) -> Result<LoopAnalysis> {
    let rep = central_design(model, spec, opts)?;
    let grid = log_grid(F_MIN_HZ, model.sample_rate_hz(), POINTS_PER_DECADE);
    analyse_loop(model, &rep.rst, spec.d, &grid).context("the frequency analysis failed")
}

/// Builds the design document.
pub fn design_json(
    model: &ArxModel,
    source: &str,
    spec: &DesignSpec,
    opts: CentralOptions,
) -> Result<DesignJson> {
    let rep = central_design(model, spec, opts)?;
    let dt = spec.dt_s;
    let m = model.outputs();
    let list = |v: &[Complex<f64>]| v.iter().map(|z| pole(z, dt)).collect::<Vec<_>>();
    Ok(DesignJson {
        schema: "rig-design/1",
        model: ModelJson {
            name: model.name().to_string(),
            source: source.to_string(),
            outputs: m,
            na: model.na(),
            nb: model.nb(),
            output_unit: model.output_unit().symbol().to_string(),
            sample_rate_hz: model.sample_rate_hz(),
        },
        spec: SpecJson {
            zeta: (0..m).map(|i| spec.axis(i).zeta).collect(),
            wn_rad_per_s: (0..m).map(|i| spec.axis(i).wn_rad_per_s).collect(),
            d: spec.d,
            dt_s: dt,
        },
        r: rep.rst.r.iter().map(rows).collect(),
        s_tilde: rep.rst.s.iter().map(rows).collect(),
        condition_number: rep.rst.condition,
        pole_error: rep.pole_error(),
        desired_poles: list(&rep.desired_poles),
        closed_loop_poles: list(&rep.closed_loop_poles),
        controller_stable: rep.controller_poles.iter().all(|z| z.norm() < 1.0),
        controller_poles: list(&rep.controller_poles),
        model_poles: list(&rep.model_poles),
        model_zeros: list(&rep.model_zeros),
        frequency: None,
        rejection: None,
    })
}

/// Loads the model named by `--model` (a file, or `builtin:table1` / `builtin:paper-rig`), or
/// the default model ([`sim::scenario::DEFAULT_MODEL`] in the assets directory `assets`, else its
/// built-in copy). Returns the model and where it came from.
pub fn load_model(
    path: Option<&PathBuf>,
    assets: Option<&std::path::Path>,
) -> Result<(ArxModel, String)> {
    use sim::scenario::files;
    use sim::scenario::{BUILTIN_PAPER_RIG, DEFAULT_MODEL};
    let (model, named) = match path {
        Some(p) => files::load_model_arg(&p.to_string_lossy())?,
        None => match assets
            .map(|d| d.join(DEFAULT_MODEL))
            .filter(|p| p.is_file())
        {
            Some(p) => files::load_model_arg(&p.to_string_lossy())?,
            None => files::load_model_arg(BUILTIN_PAPER_RIG)?,
        },
    };
    Ok((model, named.label()))
}

fn spec_from(args: &DesignArgs, dt_s: f64) -> Result<DesignSpec> {
    if args.zeta.is_empty() || args.wn_rad_per_s.is_empty() {
        bail!("--zeta and --wn need at least one value");
    }
    let n = args.zeta.len().max(args.wn_rad_per_s.len());
    if args.zeta.len() > 2 || args.wn_rad_per_s.len() > 2 {
        bail!("--zeta and --wn take one value, or one per axis (two)");
    }
    let poles = (0..n)
        .map(|i| AxisPoles {
            zeta: args.zeta[i.min(args.zeta.len() - 1)],
            wn_rad_per_s: args.wn_rad_per_s[i.min(args.wn_rad_per_s.len() - 1)],
        })
        .collect();
    Ok(DesignSpec {
        poles,
        d: args.d,
        dt_s,
        condition_limit: DEFAULT_CONDITION_LIMIT,
    })
}

fn fmt_z(p: &PoleJson) -> String {
    let z = if p.im.abs() < 1e-15 {
        format!("{:+.6}", p.re)
    } else {
        format!(
            "{:+.6} {} {:.6}j",
            p.re,
            if p.im < 0.0 { '-' } else { '+' },
            p.im.abs()
        )
    };
    match (p.freq_hz, p.decay_per_s) {
        (Some(f), Some(d)) => format!("{z:<28} |z| {:.6}  {f:8.3} Hz  decay {d:9.3} 1/s", p.abs),
        _ => format!("{z:<28} |z| {:.6}  (origin)", p.abs),
    }
}

fn print_matrices(name: &str, ms: &[Vec<Vec<f64>>]) {
    for (k, m) in ms.iter().enumerate() {
        println!("  {name}{k} =");
        for row in m {
            let cells: Vec<String> = row.iter().map(|v| format!("{v:>14.6e}")).collect();
            println!("    [{}]", cells.join(" "));
        }
    }
}

fn print_rejection(r: &RejectionJson) {
    let depth = r.depth_db.map_or("exact internal model".to_string(), |d| {
        format!("{d} dB deep")
    });
    println!(
        "\nTone rejection (internal model through Q, notches {} Hz wide, {depth}; docs/rejection.md):",
        r.notch_bandwidth_hz
    );
    for t in &r.tones {
        let show = |a: f64| {
            if a >= 300.0 {
                ">300 dB (S = 0)".to_string()
            } else {
                format!("{a:.1} dB")
            }
        };
        println!(
            "  {:7.3} Hz: attenuation {} (central design alone {})",
            t.f_hz,
            show(t.attenuation_db),
            show(t.central_attenuation_db)
        );
    }
    println!(
        "  max amplification |S| {:+.2} dB at {:.2} Hz (central design alone {:+.2} dB); target <= 6 dB",
        r.max_amplification_db, r.max_amplification_f_hz, r.central_max_amplification_db
    );
    println!(
        "  modulus margin dM {:.3} (target >= 0.5); delay margin {}; input sensitivity peak {:+.2} dB at {:.2} Hz",
        r.modulus_margin,
        r.delay_margin_samples
            .map_or("none (no gain crossover)".to_string(), |d| format!(
                "{d:.2} samples"
            )),
        r.input_sensitivity_peak_db,
        r.input_sensitivity_peak_f_hz
    );
}

/// Runs `rig design`.
pub fn run(args: &DesignArgs) -> Result<()> {
    let assets = if args.model.is_none() {
        // Only the default model needs the assets; an explicit --assets that is not there is
        // an error all the same.
        match args.assets.resolve() {
            Ok(d) => Some(d),
            Err(e) if args.assets.assets.is_some() => return Err(e),
            Err(_) => None,
        }
    } else {
        None
    };
    let (model, source) = load_model(args.model.as_ref(), assets.as_deref())?;
    let spec = spec_from(args, 1.0 / model.sample_rate_hz())?;
    let opts = CentralOptions {
        roll_off: args.roll_off,
        aux_pole: args.aux_pole,
    };
    let mut doc = design_json(&model, &source, &spec, opts)?;
    if !args.reject_hz.is_empty() {
        let (rj, _) = rejection_json(
            &model,
            &spec,
            opts,
            &args.reject_hz,
            args.notch_bandwidth_hz,
            args.depth_db,
        )?;
        doc.rejection = Some(rj);
    }
    let freq = match &args.freq_png()? {
        Some(png) => {
            let an = loop_analysis(&model, &spec, opts)?;
            let title = format!(
                "{}: ζ {:?}, ωn {:?} rad/s, d = {}",
                if doc.model.name.is_empty() {
                    &doc.model.source
                } else {
                    &doc.model.name
                },
                doc.spec.zeta,
                doc.spec.wn_rad_per_s,
                spec.d
            );
            if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
            }
            render::freq_plot::frequency_plot(&an, &title, png)?;
            doc.frequency = Some(frequency_json(&an, model.outputs(), spec.dt_s));
            Some((an, png.clone()))
        }
        None => None,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!(
        "Pole placement for {} ({}{}), {}x{} ARX({}, {}), y in {}, {} Hz",
        if doc.model.name.is_empty() {
            "model"
        } else {
            &doc.model.name
        },
        doc.model.source,
        if args.model.is_none() {
            ", the default model: the paper rig's identified θ(0), as in the viewer and the \
             paper scenarios; --model FILE or builtin:table1 for another"
        } else {
            ""
        },
        doc.model.outputs,
        doc.model.outputs,
        doc.model.na,
        doc.model.nb,
        doc.model.output_unit,
        doc.model.sample_rate_hz
    );
    let zw: Vec<String> = doc
        .spec
        .zeta
        .iter()
        .zip(&doc.spec.wn_rad_per_s)
        .map(|(z, w)| format!("zeta {z}, wn {w} rad/s"))
        .collect();
    println!(
        "Desired: {} per axis; d = {} (B_design = q^-{} B); T = {} s",
        zw.join(" | "),
        doc.spec.d,
        doc.spec.d - 1,
        doc.spec.dt_s
    );
    println!("\nR (monic, degree {}):", doc.r.len() - 1);
    print_matrices("R", &doc.r);
    println!("S~ (degree {}):", doc.s_tilde.len() - 1);
    print_matrices("S", &doc.s_tilde);
    println!(
        "\nCondition number of the Diophantine system (1-norm): {:.4e}",
        doc.condition_number
    );
    println!("\nDesired closed-loop poles:");
    for p in &doc.desired_poles {
        println!("  {}", fmt_z(p));
    }
    println!("Achieved closed-loop poles (eigenvalues of the block companion of A R + B_d S~):");
    for p in &doc.closed_loop_poles {
        println!("  {}", fmt_z(p));
    }
    println!(
        "  largest distance desired -> achieved: {:.3e}",
        doc.pole_error
    );
    println!(
        "\nController poles, roots of det R ({}):",
        if doc.controller_stable {
            "all inside the unit circle: R^-1 is stable"
        } else {
            "R^-1 is UNSTABLE: the controller state winds up while u saturates"
        }
    );
    for p in &doc.controller_poles {
        println!("  {}", fmt_z(p));
    }
    println!("\nModel poles (det A):");
    for p in &doc.model_poles {
        println!("  {}", fmt_z(p));
    }
    println!("Model zeros (det B, delay removed):");
    for p in &doc.model_zeros {
        println!("  {}", fmt_z(p));
    }
    if let Some(r) = &doc.rejection {
        print_rejection(r);
    }
    if let Some((an, png)) = &freq {
        println!("\nThe loop in frequency (0.1 Hz to Nyquist):");
        for l in render::freq_plot::margins_text(an) {
            println!("  {l}");
        }
        println!("  plot: {}", png.display());
    }
    Ok(())
}
