//! Transmissibility: the suppression ratio against the eccentric wheels' frequency (issue 12 §2,
//! docs/design.md §10).
//!
//! For each wheel speed f and law the scenario runs with the chosen wheels at f (the rest as the
//! scenario says). The first `settle_s(f)` = max(2 s, 10 periods) are discarded: the wheels spin up
//! (0.25 s to 20 Hz under their drives' torque limit), the loop's transient decays (its slowest
//! pole, the plant's own 2.6 Hz mode in open loop, has a time constant of 0.16 s) and the
//! self-tuning estimate moves off θ(0). Over the next whole number of periods, at least
//! `measure_s(f)` = max(4 s, 20 periods), each output is fitted by least squares with
//!
//! ```text
//! y(t) ≈ a cos(2πft) + b sin(2πft) + c        Y = a − jb  (the phasor),  amplitude |Y| = √(a²+b²)
//! ```
//!
//! which rejects the offset, noise and harmonics (orthogonal over whole periods) better than half
//! the peak-to-peak. The suppression ratio of mass i is the open-loop (0 V, `law = "none"`)
//! amplitude over the controlled one, also in dB (20·log10).
//!
//! **The prediction** of a fixed design (the PID, or the pole placement on the scenario's θ(0),
//! which is the self-tuning law's design before it adapts): the wheels' force enters the plant
//! wherever it enters, and whatever its growth with f² and the two wheels' phases, the open loop's
//! output is some phasor vector Y_ol(f). Closing the loop u = −K y with the computation delay
//! (d = 2, docs/design.md §3) gives y = G u + Y_ol, hence
//!
//! ```text
//! Y_cl = (I + G K)⁻¹ Y_ol = S(e^{j2πfT}) Y_ol,      predicted ratio_i = |Y_ol,i| / |(S Y_ol)_i|
//! ```
//!
//! exactly, for a linear plant and a loop below saturation; S is the output sensitivity of
//! `controller::freq::analyse_loop` on the scenario's model. Y_ol is the *measured* open-loop
//! phasor pair (both wheels, with the phases the simulation gives them); with one wheel only, or
//! a diagonal S, it reduces to 1/|S_ii|. The PID enters the analysis as an RST pair
//! ([`pid_rst`]). Where the model is not the plant (the rapier rig with its end stops, friction
//! and spring hardening) and where u saturates (the wheels' force m·e·(2πf)² outgrows ±9 V·4 N/V
//! above about 15 Hz), measured and predicted curves part; `saturation` (the fraction of the
//! window's ticks at the rails) says where.

use crate::config::{Disturbance, Nonlinearities, PlantKind};
use crate::experiment::Columns;
use crate::scenario::{LawKind, LawSection, LoadedScenario, ScenarioError};
use controller::arx::{ArxModel, ModelError};
use controller::control_loop::{ControlLoop, NoClock, References};
use controller::design::{DesignSpec, RstCoefficients, design};
use controller::freq::{FreqError, analyse_loop};
use controller::io::{AXES, RigIo};
use controller::law::PidGains;
use controller::metrics::saturation_fraction;
use nalgebra::{Complex, DMatrix, Matrix3, Vector3};
use std::f64::consts::PI;

/// The least settling time discarded at each frequency [s] (and at least [`SETTLE_PERIODS`]).
pub const SETTLE_MIN_S: f64 = 2.0;
/// The least number of wheel periods discarded.
pub const SETTLE_PERIODS: f64 = 10.0;
/// The least measuring time [s] (and at least [`MEASURE_PERIODS`], rounded up to whole periods).
pub const MEASURE_MIN_S: f64 = 4.0;
/// The least number of wheel periods measured.
pub const MEASURE_PERIODS: f64 = 20.0;

/// A law of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum TransmitLaw {
    /// No control (0 V): the reference of every ratio (ratio 1 by definition).
    OpenLoop,
    /// One PID per axis: the scenario's gains when its law is a PID, else
    /// [`crate::scenario::default_pid`] (the gains of `paper/02-pid-tracking.toml`).
    Pid,
    /// The scenario's self-tuning law (or the paper's modified-LS one on the scenario's model).
    SelfTuning,
    /// Pole placement on the scenario's θ(0), never adapting: the self-tuning law's design at
    /// θ(0).
    FixedRst,
}

impl TransmitLaw {
    /// Every law, in the order of the CSV.
    pub const ALL: [TransmitLaw; 4] = [
        TransmitLaw::OpenLoop,
        TransmitLaw::Pid,
        TransmitLaw::SelfTuning,
        TransmitLaw::FixedRst,
    ];

    /// The name on the command line and in the CSV.
    pub fn name(self) -> &'static str {
        match self {
            TransmitLaw::OpenLoop => "open_loop",
            TransmitLaw::Pid => "pid",
            TransmitLaw::SelfTuning => "self_tuning",
            TransmitLaw::FixedRst => "fixed_rst",
        }
    }

    /// The law of a name ([`TransmitLaw::name`]; `none` is `open_loop`).
    pub fn parse(s: &str) -> Option<Self> {
        match s.trim() {
            "open_loop" | "none" => Some(TransmitLaw::OpenLoop),
            "pid" => Some(TransmitLaw::Pid),
            "self_tuning" => Some(TransmitLaw::SelfTuning),
            "fixed_rst" => Some(TransmitLaw::FixedRst),
            _ => None,
        }
    }
}

/// What to sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct TransmitSpec {
    /// The wheel speeds [Hz], each in (0, 100].
    pub f_hz: Vec<f64>,
    /// The laws; the open loop is always run (it is every ratio's numerator).
    pub laws: Vec<TransmitLaw>,
    /// The plant, instead of the scenario's (`Linear` drops the nonlinearities).
    pub plant: Option<PlantKind>,
    /// Which wheels run (M1, M2); the others are off. Default both.
    pub wheels: [bool; AXES],
    /// The least settling time [s], default [`SETTLE_MIN_S`].
    pub settle_min_s: f64,
    /// The least measuring time [s], default [`MEASURE_MIN_S`].
    pub measure_min_s: f64,
}

impl Default for TransmitSpec {
    fn default() -> Self {
        TransmitSpec {
            f_hz: log_points(1.0, 20.0, 20),
            laws: vec![
                TransmitLaw::OpenLoop,
                TransmitLaw::Pid,
                TransmitLaw::SelfTuning,
            ],
            plant: None,
            wheels: [true; AXES],
            settle_min_s: SETTLE_MIN_S,
            measure_min_s: MEASURE_MIN_S,
        }
    }
}

impl TransmitSpec {
    /// The settling time discarded at `f_hz` [s]: max(settle_min_s, 10 periods).
    pub fn settle_s(&self, f_hz: f64) -> f64 {
        self.settle_min_s.max(SETTLE_PERIODS / f_hz)
    }

    /// The measuring window at `f_hz` [s]: a whole number of periods, at least
    /// max(measure_min_s, 20 periods).
    pub fn measure_s(&self, f_hz: f64) -> f64 {
        let periods = (self.measure_min_s * f_hz).max(MEASURE_PERIODS).ceil();
        periods / f_hz
    }
}

/// `n` log-spaced points from `lo` to `hi` inclusive (`[lo]` when n = 1).
pub fn log_points(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n <= 1 || hi <= lo {
        return vec![lo];
    }
    let r = (hi / lo).ln();
    (0..n)
        .map(|k| lo * (r * k as f64 / (n - 1) as f64).exp())
        .collect()
}

/// Why a sweep could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TransmitError {
    /// The spec is inconsistent.
    #[error("transmissibility: {0}")]
    Spec(String),
    /// A law's section could not be made from the scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A law's model could not be loaded.
    #[error("transmissibility: model: {0}")]
    Model(#[from] ModelError),
    /// One run failed.
    #[error("transmissibility: {law} at {f_hz:.3} Hz: {message}")]
    Run {
        /// The law.
        law: &'static str,
        /// The wheel speed [Hz].
        f_hz: f64,
        /// What failed.
        message: String,
    },
    /// The fixed design for the prediction failed.
    #[error("transmissibility: prediction for {law}: {message}")]
    Predict {
        /// The law.
        law: &'static str,
        /// What failed.
        message: String,
    },
}

/// The least-squares fit of `a cos(ωt) + b sin(ωt) + c` to `y` at times `t_s`: the phasor
/// Y = a − jb (so y ≈ Re{Y e^{jωt}} + c) and the offset c. `None` with fewer than 3 samples or a
/// singular fit (all samples at one phase).
pub fn fit_sine(t_s: &[f64], y: &[f64], f_hz: f64) -> Option<(Complex<f64>, f64)> {
    let n = t_s.len().min(y.len());
    if n < 3 {
        return None;
    }
    let w = 2.0 * PI * f_hz;
    let mut ata = Matrix3::<f64>::zeros();
    let mut aty = Vector3::<f64>::zeros();
    for k in 0..n {
        let row = Vector3::new((w * t_s[k]).cos(), (w * t_s[k]).sin(), 1.0);
        ata += row * row.transpose();
        aty += row * y[k];
    }
    let x = ata.lu().solve(&aty)?;
    x.iter()
        .all(|v| v.is_finite())
        .then(|| (Complex::new(x[0], -x[1]), x[2]))
}

/// The PID of one axis in RST form (e in mm, u in V), without saturation: with α = Tf/(Tf+T),
/// β = Kd/(Tf+T) the law of [`controller::law::PidAxis`] is
///
/// ```text
/// C(q⁻¹) = Kp + Ki T q⁻¹/(1 − q⁻¹) + β (1 − q⁻¹)/(1 − α q⁻¹)           [V/m]
/// R = (1 − q⁻¹)(1 − α q⁻¹) = 1 − (1+α) q⁻¹ + α q⁻²
/// S̃ = [Kp (1 − q⁻¹)(1 − α q⁻¹) + Ki T q⁻¹ (1 − α q⁻¹) + β (1 − q⁻¹)²] / 1000   [V/mm]
/// ```
///
/// (the integral I(k) holds the errors up to k−1, hence its q⁻¹).
pub fn pid_axis_rst(g: &PidGains, dt_s: f64) -> ([f64; 3], [f64; 3]) {
    let tf = g.derivative_filter_s;
    let alpha = tf / (tf + dt_s);
    let beta = g.kd_v_s_per_m / (tf + dt_s);
    let (kp, kit) = (g.kp_v_per_m, g.ki_v_per_m_s * dt_s);
    let r = [1.0, -(1.0 + alpha), alpha];
    let s = [
        (kp + beta) / 1000.0,
        (-kp * (1.0 + alpha) + kit - 2.0 * beta) / 1000.0,
        (kp * alpha - kit * alpha + beta) / 1000.0,
    ];
    (r, s)
}

/// Both axes' PIDs as one diagonal RST pair (R₀ = I), for `controller::freq`.
pub fn pid_rst(gains: &[PidGains; AXES], dt_s: f64) -> RstCoefficients {
    let mut r = vec![DMatrix::zeros(AXES, AXES); 3];
    let mut s = vec![DMatrix::zeros(AXES, AXES); 3];
    for (i, g) in gains.iter().enumerate() {
        let (ri, si) = pid_axis_rst(g, dt_s);
        for k in 0..3 {
            r[k][(i, i)] = ri[k];
            s[k][(i, i)] = si[k];
        }
    }
    RstCoefficients {
        r,
        s,
        condition: 1.0,
    }
}

/// The predicted ratio of each output: |Y_ol,i| / |(S Y_ol)_i| (module docs). `None` where the
/// open-loop or the predicted controlled amplitude is 0 (on the rapier rig a mass that Coulomb
/// friction holds still in open loop has no ratio).
pub fn predicted_ratio(
    s: &DMatrix<Complex<f64>>,
    y_ol: &[Complex<f64>; AXES],
) -> [Option<f64>; AXES] {
    let mut out = [None; AXES];
    for i in 0..AXES {
        let cl: Complex<f64> = (0..AXES).map(|j| s[(i, j)] * y_ol[j]).sum();
        let (num, den) = (y_ol[i].norm(), cl.norm());
        if num > 0.0 && den > 0.0 && num.is_finite() && den.is_finite() {
            out[i] = Some(num / den);
        }
    }
    out
}

/// One measured point: a law, a frequency, a mass.
#[derive(Clone, Debug, PartialEq)]
pub struct TransmitPoint {
    /// The wheel speed [Hz].
    pub f_hz: f64,
    /// The law.
    pub law: TransmitLaw,
    /// The mass (0 = M1, 1 = M2).
    pub mass: usize,
    /// The fitted amplitude at f [m].
    pub amplitude_m: f64,
    /// The fitted phasor [m] (y ≈ Re{Y e^{j2πft}}, t from the start of the run).
    pub phasor_m: Complex<f64>,
    /// Open-loop over controlled amplitude (1 for the open loop); `None` when either is 0 (a mass
    /// held by friction, or below one encoder count).
    pub ratio: Option<f64>,
    /// The prediction of a fixed design (module docs); 1 for the open loop, `None` for a law
    /// without a fixed design.
    pub predicted_ratio: Option<f64>,
    /// The fraction of the window's ticks with this mass's applied voltage at a rail.
    pub saturation_fraction: f64,
}

/// The sweep's result: points sorted by frequency, law and mass.
#[derive(Clone, Debug, PartialEq)]
pub struct TransmitResult {
    /// The points.
    pub points: Vec<TransmitPoint>,
    /// The laws swept, open loop first.
    pub laws: Vec<TransmitLaw>,
    /// The plant the runs used.
    pub plant: PlantKind,
    /// The wheels that ran.
    pub wheels: [bool; AXES],
}

impl TransmitResult {
    /// The point of (f index order) law, mass at frequency `f_hz`.
    pub fn point(&self, f_hz: f64, law: TransmitLaw, mass: usize) -> Option<&TransmitPoint> {
        self.points
            .iter()
            .find(|p| p.f_hz == f_hz && p.law == law && p.mass == mass)
    }

    /// `transmissibility.csv`: one row per (f, law, mass).
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "f_hz,law,mass,amplitude_m,ratio,ratio_db,predicted_ratio,predicted_ratio_db,\
             saturation_fraction\n",
        );
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
        let db = |v: Option<f64>| {
            v.filter(|v| *v > 0.0)
                .map_or(String::new(), |v| format!("{:.3}", 20.0 * v.log10()))
        };
        for p in &self.points {
            s.push_str(&format!(
                "{:.6},{},M{},{:.6e},{},{},{},{},{:.4}\n",
                p.f_hz,
                p.law.name(),
                p.mass + 1,
                p.amplitude_m,
                opt(p.ratio),
                db(p.ratio),
                opt(p.predicted_ratio),
                db(p.predicted_ratio),
                p.saturation_fraction
            ));
        }
        s
    }
}

/// The law section of `law` made from the scenario's own law.
fn law_section(base: &LoadedScenario, law: TransmitLaw) -> LawSection {
    let from = &base.scenario.law;
    let model = from.model().unwrap_or("models/paper-rig.toml");
    match law {
        TransmitLaw::OpenLoop => LawSection::None,
        TransmitLaw::Pid => LawKind::Pid.section(from, model),
        TransmitLaw::FixedRst => LawKind::FixedRst.section(from, model),
        TransmitLaw::SelfTuning => match from {
            LawSection::SelfTuning { .. } => from.clone(),
            _ => LawKind::SelfTuningModified.section(from, model),
        },
    }
}

/// The scenario of one run: `law`, the chosen wheels at `f_hz`, the plant kind, and a duration
/// of settling plus measuring time.
pub fn point_scenario(
    base: &LoadedScenario,
    spec: &TransmitSpec,
    law: TransmitLaw,
    f_hz: f64,
) -> Result<LoadedScenario, TransmitError> {
    let mut l = base.with_law(law_section(base, law))?;
    let sc = &mut l.scenario;
    if let Some(kind) = spec.plant {
        sc.plant.kind = kind;
        if kind != PlantKind::Rapier {
            sc.plant.nonlinearities = Nonlinearities::default();
        }
    }
    let wheel = |on: bool| {
        if on {
            Disturbance::Wheel { speed_hz: f_hz }
        } else {
            Disturbance::Off
        }
    };
    sc.plant.disturbance.m1 = wheel(spec.wheels[0]);
    sc.plant.disturbance.m2 = wheel(spec.wheels[1]);
    sc.duration_s = spec.settle_s(f_hz) + spec.measure_s(f_hz);
    sc.metrics.suppression = false;
    Ok(l)
}

/// One finished run: the law, the frequency's index, the fitted phasors [m], the saturation
/// fractions.
type Run = (TransmitLaw, usize, [Complex<f64>; AXES], [f64; AXES]);

/// One run: the fitted phasors and the saturation fractions over the window.
fn run_point(
    loaded: &LoadedScenario,
    spec: &TransmitSpec,
    f_hz: f64,
) -> Result<([Complex<f64>; AXES], [f64; AXES]), String> {
    let sc = &loaded.scenario;
    let mut plant = sc
        .plant
        .build_with_model(&loaded.params, loaded.plant_model.clone())
        .map_err(|e| e.to_string())?;
    let dt = plant.dt_s();
    let mut law = loaded.build_law(dt).map_err(|e| e.to_string())?;
    let mut refs = References::new(&[sc.reference.m1.clone(), sc.reference.m2.clone()], dt)
        .map_err(|e| e.to_string())?;
    let total = (sc.duration_s / dt).round() as u64 + 1;
    let mut cols = Columns::default();
    let mut lp = ControlLoop::new();
    for _ in 0..total {
        lp.step(&mut *plant, &mut *law, &mut refs, &mut cols, &mut NoClock)
            .map_err(|e| e.to_string())?;
    }
    let t0 = spec.settle_s(f_hz);
    let t1 = t0 + spec.measure_s(f_hz);
    let start = cols.t_s.partition_point(|t| *t < t0 - 1e-9);
    let end = cols.t_s.partition_point(|t| *t < t1 - 1e-9);
    let t = &cols.t_s[start..end];
    let rail = sc.law.u_max_v();
    let mut ph = [Complex::new(0.0, 0.0); AXES];
    let mut sat = [0.0; AXES];
    for i in 0..AXES {
        ph[i] = fit_sine(t, &cols.y_m[i][start..end], f_hz)
            .ok_or("the window is too short for a sine fit")?
            .0;
        sat[i] = saturation_fraction(&cols.u_applied_v[i][start..end], rail).unwrap_or(0.0);
    }
    Ok((ph, sat))
}

/// The fixed design that predicts `law` (module docs): the model, the RST pair and d.
fn fixed_design(
    base: &LoadedScenario,
    law: TransmitLaw,
) -> Result<Option<(ArxModel, RstCoefficients, usize)>, TransmitError> {
    if law == TransmitLaw::OpenLoop {
        return Ok(None);
    }
    let predict_err = |message: String| TransmitError::Predict {
        law: law.name(),
        message,
    };
    let rst_section = law_section(base, TransmitLaw::FixedRst);
    let model = match rst_section.model() {
        Some(name) if Some(name) == base.scenario.law.model() && base.model.is_some() => {
            base.model.clone()
        }
        Some(name) => Some(base.load_model(name)?),
        None => None,
    }
    .ok_or_else(|| predict_err("no model to predict from".into()))?;
    let dt = 1.0 / model.sample_rate_hz();
    let spec: DesignSpec = rst_section
        .design_spec(dt)
        .ok_or_else(|| predict_err("no design".into()))?;
    match law {
        TransmitLaw::OpenLoop => Ok(None),
        TransmitLaw::Pid => {
            let gains = match law_section(base, TransmitLaw::Pid) {
                LawSection::Pid { m1, m2, .. } => [m1, m2],
                _ => return Err(predict_err("not a PID".into())),
            };
            let d = spec.d;
            Ok(Some((model, pid_rst(&gains, dt), d)))
        }
        TransmitLaw::SelfTuning | TransmitLaw::FixedRst => {
            let rep = design(&model, &spec).map_err(|e| predict_err(e.to_string()))?;
            Ok(Some((model, rep.rst, spec.d)))
        }
    }
}

/// The output sensitivity S of `law`'s fixed design at each of `f_hz` (`None` for the open loop).
pub fn predicted_sensitivity(
    base: &LoadedScenario,
    law: TransmitLaw,
    f_hz: &[f64],
) -> Result<Option<Vec<DMatrix<Complex<f64>>>>, TransmitError> {
    let Some((model, rst, d)) = fixed_design(base, law)? else {
        return Ok(None);
    };
    let an =
        analyse_loop(&model, &rst, d, f_hz).map_err(|e: FreqError| TransmitError::Predict {
            law: law.name(),
            message: e.to_string(),
        })?;
    Ok(Some(an.sensitivity.values))
}

/// Runs the sweep on `pool`'s threads (every (law, f) run in parallel; deterministic: each run is
/// seeded by the scenario and the results are sorted), calling `done` after each run.
pub fn run(
    base: &LoadedScenario,
    spec: &TransmitSpec,
    pool: &rayon::ThreadPool,
    done: &(dyn Fn() + Sync),
) -> Result<TransmitResult, TransmitError> {
    use rayon::prelude::*;
    if spec.f_hz.is_empty() {
        return Err(TransmitError::Spec("no frequencies".into()));
    }
    if let Some(f) = spec
        .f_hz
        .iter()
        .find(|f| !(**f > 0.0 && **f <= crate::params::MAX_WHEEL_SPEED_HZ))
    {
        return Err(TransmitError::Spec(format!(
            "wheel speed {f} Hz: must be in (0, {}] Hz",
            crate::params::MAX_WHEEL_SPEED_HZ
        )));
    }
    if !spec.wheels.iter().any(|w| *w) {
        return Err(TransmitError::Spec("no wheel runs".into()));
    }
    let mut f_sorted = spec.f_hz.clone();
    f_sorted.sort_by(f64::total_cmp);
    f_sorted.dedup();
    let mut laws: Vec<TransmitLaw> = spec.laws.clone();
    laws.push(TransmitLaw::OpenLoop);
    laws.sort();
    laws.dedup();
    // Predictions first: a design that fails says so before any run.
    let mut predictions = Vec::new();
    for &law in &laws {
        predictions.push(predicted_sensitivity(base, law, &f_sorted)?);
    }
    let jobs: Vec<(TransmitLaw, usize, LoadedScenario)> = laws
        .iter()
        .flat_map(|&law| (0..f_sorted.len()).map(move |k| (law, k)))
        .map(|(law, k)| point_scenario(base, spec, law, f_sorted[k]).map(|s| (law, k, s)))
        .collect::<Result<_, _>>()?;
    let runs: Vec<Run> = pool.install(|| {
        jobs.par_iter()
            .map(|(law, k, s)| {
                let f = f_sorted[*k];
                let (ph, sat) = run_point(s, spec, f).map_err(|message| TransmitError::Run {
                    law: law.name(),
                    f_hz: f,
                    message,
                })?;
                done();
                Ok((*law, *k, ph, sat))
            })
            .collect::<Result<Vec<_>, TransmitError>>()
    })?;
    let open: Vec<[Complex<f64>; AXES]> = (0..f_sorted.len())
        .map(|k| {
            runs.iter()
                .find(|r| r.0 == TransmitLaw::OpenLoop && r.1 == k)
                .map_or([Complex::new(0.0, 0.0); AXES], |r| r.2)
        })
        .collect();
    let mut points = Vec::new();
    for (law, k, ph, sat) in &runs {
        let pred = match (
            law,
            &predictions[laws.iter().position(|l| l == law).unwrap_or(0)],
        ) {
            (TransmitLaw::OpenLoop, _) => [Some(1.0); AXES],
            (_, Some(s)) => predicted_ratio(&s[*k], &open[*k]),
            (_, None) => [None; AXES],
        };
        for i in 0..AXES {
            let a = ph[i].norm();
            let a_ol = open[*k][i].norm();
            points.push(TransmitPoint {
                f_hz: f_sorted[*k],
                law: *law,
                mass: i,
                amplitude_m: a,
                phasor_m: ph[i],
                ratio: (a > 0.0 && a_ol > 0.0).then(|| a_ol / a),
                predicted_ratio: pred[i],
                saturation_fraction: sat[i],
            });
        }
    }
    points.sort_by(|a, b| {
        a.f_hz
            .total_cmp(&b.f_hz)
            .then(a.law.cmp(&b.law))
            .then(a.mass.cmp(&b.mass))
    });
    Ok(TransmitResult {
        points,
        laws,
        plant: spec.plant.unwrap_or(base.scenario.plant.kind),
        wheels: spec.wheels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::law::{PidAxis, RstController};
    use nalgebra::DVector;

    #[test]
    fn a_sine_fit_recovers_amplitude_phase_and_offset() {
        let (f, a, phi, c) = (6.0, 1.5e-3, 0.7, 2e-4);
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 0.0025).collect();
        // With a harmonic that the fit over whole periods must reject.
        let y: Vec<f64> = t
            .iter()
            .map(|t| a * (2.0 * PI * f * t + phi).cos() + c + 3e-4 * (2.0 * PI * 3.0 * f * t).sin())
            .collect();
        let (ph, off) = fit_sine(&t, &y, f).expect("a fit");
        assert!((ph.norm() - a).abs() < 1e-12, "{}", ph.norm());
        assert!((ph.arg() - phi).abs() < 1e-9);
        assert!((off - c).abs() < 1e-12);
        assert!(fit_sine(&t[..2], &y[..2], f).is_none());
    }

    #[test]
    fn the_pid_in_rst_form_is_the_pid() {
        let g = crate::scenario::default_pid(0);
        let dt = 0.0025;
        let rst = pid_rst(&[g, crate::scenario::default_pid(1)], dt);
        let mut pid = [
            PidAxis::new(g, dt),
            PidAxis::new(crate::scenario::default_pid(1), dt),
        ];
        let mut ctl = RstController::new(&rst, 1e9, false);
        // A deterministic error sequence that excites every term (a few mm, no saturation). It
        // starts at e(0) = 0: the PID's first derivative step takes e(−1) = e(0), the RST's
        // state e(−1) = 0, so only then do the two agree from the first tick.
        for k in 0..2000 {
            let e_m = [
                1e-3 * (0.05 * k as f64).sin() + 2e-4 * (0.7 * k as f64).sin(),
                5e-4 * (0.11 * k as f64).sin(),
            ];
            let e_mm = DVector::from_vec(vec![e_m[0] * 1000.0, e_m[1] * 1000.0]);
            let out = ctl.step(&e_mm, 1e6);
            for i in 0..AXES {
                let (v, _) = pid[i].step(e_m[i], 1e6);
                assert!(
                    (v - out.unsaturated[i]).abs() < 1e-9 * (1.0 + v.abs()),
                    "tick {k} axis {i}: PID {v} vs RST {}",
                    out.unsaturated[i]
                );
            }
        }
    }

    #[test]
    fn a_diagonal_sensitivity_predicts_its_own_inverse() {
        let mut s = DMatrix::zeros(2, 2);
        s[(0, 0)] = Complex::new(0.1, 0.2);
        s[(1, 1)] = Complex::new(0.5, 0.0);
        let r = predicted_ratio(&s, &[Complex::new(1.0, 0.0), Complex::new(0.0, 2.0)]);
        assert!((r[0].unwrap() - 1.0 / s[(0, 0)].norm()).abs() < 1e-12);
        assert!((r[1].unwrap() - 2.0).abs() < 1e-12);
        // Coupling: output 1 also sees output 2's open-loop motion through S₁₂.
        s[(0, 1)] = Complex::new(0.1, 0.0);
        let r = predicted_ratio(&s, &[Complex::new(1.0, 0.0), Complex::new(1.0, 0.0)]);
        assert!((r[0].unwrap() - 1.0 / Complex::new(0.2, 0.2).norm()).abs() < 1e-12);
    }

    #[test]
    fn windows_are_whole_periods_after_the_settling_time() {
        let s = TransmitSpec::default();
        assert_eq!(s.f_hz.len(), 20);
        assert!((s.f_hz[0] - 1.0).abs() < 1e-12 && (s.f_hz[19] - 20.0).abs() < 1e-9);
        assert_eq!(s.settle_s(1.0), 10.0);
        assert_eq!(s.settle_s(10.0), 2.0);
        let m = s.measure_s(6.3);
        assert!((m * 6.3 - (m * 6.3).round()).abs() < 1e-9 && m >= 4.0);
        assert!((s.measure_s(0.5) - 40.0).abs() < 1e-9);
    }
}
