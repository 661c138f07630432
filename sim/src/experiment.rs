//! The headless runner: a scenario in, a trace, metrics and (optionally) an identified model out.
//!
//! Deterministic: virtual time, seeded plants, no wall clock in a simulated trace (it has no
//! compute-time column). The wall time of the run is reported beside the metrics, never inside
//! them. A run against a physical rig ([`run_with_rig`]) is not deterministic anyway: its trace
//! gains the law's measured compute time (`law_compute_s`) beside the link columns.

use crate::config::ConfigError;
use crate::identify::{Identified, identify};
use crate::mirror::MirroredRig;
use crate::scenario::{LawSection, LoadedScenario};
use crate::trace::{TraceLayout, TraceWriter};
use controller::control_loop::{
    Clock, ControlLoop, LoopError, NoClock, RecordError, Recorder, References, RunEnd, TickRecord,
};
use controller::io::{AXES, LinkSummary, RigIo, TICK_S};
use controller::metrics::{
    Window, amplitude_m, crossing_region_rms_error_m, peak_error_m, peak_region_rms_error_m,
    rail_flips_per_s, rms_error_m, saturation_fraction, suppression_ratio,
};
use controller::step_metrics::{StepResponse, step_responses, summarise};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Ticks between progress reports (one simulated second).
pub const PROGRESS_EVERY_TICKS: u64 = controller::io::TICKS_PER_S;

/// A run's named metrics, defined in `controller::metrics` (the analyses below this module ask
/// it there, so no file depends back on this one).
pub use controller::metrics::Metrics;

/// Where and how to run.
#[derive(Default)]
pub struct RunOptions<'a> {
    /// Output directory (created). `None`: nothing is written (sweeps, regressions).
    pub out_dir: Option<PathBuf>,
    /// Called every [`PROGRESS_EVERY_TICKS`] with (ticks done, ticks total).
    pub progress: Option<&'a mut (dyn FnMut(u64, u64) + Send)>,
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// The scenario's name.
    pub name: String,
    /// The metrics.
    pub metrics: Metrics,
    /// Ticks run (rows of the trace: a rig's lost samples are not counted).
    pub ticks: u64,
    /// The time of the last sample [s]: the rig's time, lost samples included (0 without samples).
    pub last_t_s: f64,
    /// Why the run stopped early, if it did: [`RunStop::message`].
    pub stopped: Option<String>,
    /// How the run stopped early, if it did: tick, end code and its word, what to try next
    /// (`metrics.json`'s `end`).
    pub stop: Option<RunStop>,
    /// The trace file, when written.
    pub trace: Option<PathBuf>,
    /// The uncontrolled baseline's trace, when `metrics.suppression` and written.
    pub baseline_trace: Option<PathBuf>,
    /// The identified model, when the scenario has `[identify]`.
    pub identified: Option<Identified>,
    /// Wall time of the run [s] (not deterministic; never part of the metrics).
    pub wall_s: f64,
    /// The link statistics of a run against a rig behind a serial link, taken when the loop
    /// ended (`metrics.json`'s `link`); `None` for simulated runs.
    pub link: Option<LinkSummary>,
    /// Each mass's steps of the reference in the metrics window and the responses to them
    /// ([`axis_steps`]; `metrics.json`'s `steps`); empty without steps.
    pub steps: [Vec<StepResponse>; AXES],
}

/// How a run that ended early ended: what `rig run` prints on stderr (also with `--quiet`) and
/// `metrics.json` keeps as `end`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunStop {
    /// The loop's tick that did not complete (the ticks completed so far).
    pub tick: u64,
    /// The end code: the rig's fault code (1–255) or a host-side code (≥ 256,
    /// [`controller::io::end_code`]; docs/protocol.md §10). A recorder that failed (a full
    /// disk) ends with [`controller::io::end_code::OTHER`].
    pub end_code: u16,
    /// The end code's word (`watchdog`, `link_stale`, …; [`controller::io::RigIoError::end_name`]),
    /// `recorder` for a recorder that failed.
    pub end_name: String,
    /// The error as text, with its tick: `tick 412: rig fault 1: watchdog: …`.
    pub message: String,
    /// What to try next ([`controller::io::RigIoError::advice`]).
    pub advice: String,
}

impl RunStop {
    /// The same stop with its advice told from what the host saw over the session: a watchdog
    /// end (fault 1) says whether the host answered late or the commands were lost on the way
    /// ([`controller::io::watchdog_advice`]). Other ends keep their advice.
    pub fn with_link(mut self, link: &controller::io::LinkSummary) -> RunStop {
        if self.end_code == 1 {
            self.advice = controller::io::watchdog_advice(link);
        }
        self
    }

    /// The stop of a loop error.
    pub fn of(e: &LoopError) -> RunStop {
        match e {
            LoopError::Rig { tick, source } => RunStop {
                tick: *tick,
                end_code: source.end_code(),
                end_name: source.end_name(),
                message: e.to_string(),
                advice: source.advice().to_string(),
            },
            LoopError::Record { tick, .. } => RunStop {
                tick: *tick,
                end_code: controller::io::end_code::OTHER,
                end_name: "recorder".into(),
                message: e.to_string(),
                advice: "the trace could not be written: check the output directory's disk \
                         space and permissions"
                    .into(),
            },
        }
    }
}

/// Errors of a run (the scenario was already checked when loaded).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    /// The plant could not be built.
    #[error("plant: {0}")]
    Plant(ConfigError),
    /// The shadow twin beside a physical rig could not be built.
    #[error("plant: shadow twin: {0}")]
    Twin(ConfigError),
    /// The scenario drives a serial rig: it runs with [`run_with_rig`], not [`run`].
    #[error(
        "plant: this scenario drives a serial rig ([serial]): connect it and use run_with_rig \
         (`rig run` does)"
    )]
    NeedsRig,
    /// The baseline run's thread panicked.
    #[error("plant: the baseline run panicked")]
    BaselinePanicked,
    /// Writing an output (a folder, `metrics.json`, the resolved scenario) failed: the path,
    /// what was being done and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// The trace could not be created or written.
    #[error(transparent)]
    Trace(#[from] crate::trace::TraceError),
    /// The identified model could not be written (the error names the file).
    #[error(transparent)]
    ModelWrite(controller::arx::ModelError),
    /// An output document could not be encoded (JSON or TOML).
    #[error("{path}: cannot encode: {message}")]
    Encode {
        /// The file it was meant for.
        path: String,
        /// What the encoder said.
        message: String,
    },
    /// The identification failed.
    #[error(transparent)]
    Identify(#[from] crate::identify::IdentifyError),
}

/// The plant's error is said once: it is the run error's text, not also its source.
impl From<ConfigError> for RunError {
    fn from(e: ConfigError) -> Self {
        RunError::Plant(e)
    }
}

/// The per-tick columns the metrics need, kept in memory.
#[derive(Clone, Debug, Default)]
pub struct Columns {
    /// The rig's tick of each sample (consecutive unless a physical rig's samples were skipped).
    pub tick: Vec<u64>,
    /// Sample times [s].
    pub t_s: Vec<f64>,
    /// Measured positions [m].
    pub y_m: [Vec<f64>; AXES],
    /// References [m].
    pub r_m: [Vec<f64>; AXES],
    /// Applied voltages (over the interval ending at each sample) [V].
    pub u_applied_v: [Vec<f64>; AXES],
    /// θ drift and supervisor figures ([`crate::adaptation_metrics`]).
    pub adaptation: crate::adaptation_metrics::AdaptationStats,
    /// True positions [m] (NaN where the plant does not say: a physical rig).
    pub x_true_m: [Vec<f64>; AXES],
    /// The eccentric wheels' angles [rad] (NaN where the plant does not say).
    pub wheel_rad: [Vec<f64>; AXES],
    /// The rejection's state per tick, when the law has one ([`crate::rejection_metrics`]).
    pub rejection: crate::rejection_metrics::RejectionColumns,
}

impl Columns {
    /// The times, true positions and wheel angles the attenuation metrics read.
    pub fn tone_positions(&self) -> crate::rejection_metrics::TonePositions<'_> {
        crate::rejection_metrics::TonePositions {
            t_s: &self.t_s,
            x_true_m: [&self.x_true_m[0], &self.x_true_m[1]],
            wheel_rad: [&self.wheel_rad[0], &self.wheel_rad[1]],
        }
    }
}

impl Recorder for Columns {
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        self.tick.push(rec.sample.tick);
        self.t_s.push(rec.sample.t_s);
        for i in 0..AXES {
            self.y_m[i].push(rec.sample.y_m[i]);
            self.r_m[i].push(rec.reference_m[i]);
            self.u_applied_v[i].push(rec.sample.applied_v[i]);
            self.x_true_m[i].push(rec.truth.map_or(f64::NAN, |t| t.x_m[i]));
            self.wheel_rad[i].push(rec.truth.map_or(f64::NAN, |t| t.wheel_angle_rad[i]));
        }
        self.adaptation.record(rec.diagnostics);
        self.rejection.record(rec.diagnostics);
        self.rejection.analyse(rec);
        Ok(())
    }
}

/// The wall clock, measuring the law's compute time in runs against a physical rig (never in
/// simulated ones, whose traces stay bit-identical).
struct WallClock(Instant);

impl Clock for WallClock {
    fn now_s(&mut self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// The trace layout of `loaded`'s law (or of no law, for the uncontrolled baseline): the θ,
/// estimator, design and z-plane columns only where the law has them.
pub fn trace_layout(loaded: &LoadedScenario, uncontrolled: bool, dt_s: f64) -> TraceLayout {
    let sc = &loaded.scenario;
    match (&loaded.model, &sc.law) {
        (Some(m), law) if !uncontrolled => {
            let l = TraceLayout::for_arx(m.outputs(), m.na(), m.nb(), dt_s)
                .with_output_unit(m.output_unit())
                .with_pole_analysis(sc.outputs.pole_analysis)
                .with_rejection(law.rejection().is_some());
            if matches!(law, LawSection::SelfTuning { .. }) {
                l
            } else {
                l.without_estimator()
            }
        }
        _ => TraceLayout::without_model(dt_s),
    }
}

struct Tee<'a> {
    columns: &'a mut Columns,
    trace: Option<&'a mut TraceWriter>,
}

impl Recorder for Tee<'_> {
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        self.columns.record(rec)?;
        if let Some(t) = self.trace.as_deref_mut() {
            t.record(rec)?;
        }
        Ok(())
    }

    fn end(&mut self, end: &RunEnd<'_>) -> Result<(), RecordError> {
        match self.trace.as_deref_mut() {
            Some(t) => t.end(end),
            None => Ok(()),
        }
    }
}

/// Each mass's reference steps inside `window` and the responses to them
/// (`controller::step_metrics`). The level before the run's first tick is 0: the rig starts at
/// rest at its zero, so a reference that starts elsewhere steps there at t = 0. A window that
/// starts later takes the reference of the tick before it as the level before.
pub fn axis_steps(cols: &Columns, window: Window) -> [Vec<StepResponse>; AXES] {
    let r = window.range(&cols.t_s);
    std::array::from_fn(|i| {
        let before = match r.start {
            0 => 0.0,
            s => cols.r_m[i][s - 1],
        };
        step_responses(
            &cols.t_s[r.clone()],
            &cols.r_m[i][r.clone()],
            &cols.y_m[i][r.clone()],
            Some(before),
        )
    })
}

/// The per-mass metrics of docs/design.md §10 over a window, with the step-response aggregates
/// (`m{i}.overshoot_percent`, `m{i}.itae_m_s2`, …, [`StepSummary::named`]) when the reference has
/// steps there.
///
/// [`StepSummary::named`]: controller::step_metrics::StepSummary::named
pub fn axis_metrics(cols: &Columns, window: Window, rail_v: f64, dt_s: f64) -> Metrics {
    let mut m = Metrics::new();
    for (i, steps) in axis_steps(cols, window).iter().enumerate() {
        if let Some(s) = summarise(steps) {
            for (name, v) in s.named() {
                m.insert(format!("m{}.{name}", i + 1), v);
            }
        }
    }
    let r = window.range(&cols.t_s);
    for i in 0..AXES {
        let y = &cols.y_m[i][r.clone()];
        let rr = &cols.r_m[i][r.clone()];
        let u = &cols.u_applied_v[i][r.clone()];
        let k = |name: &str| format!("m{}.{name}", i + 1);
        let mut put = |name: &str, v: Option<f64>| {
            if let Some(v) = v {
                m.insert(k(name), v);
            }
        };
        put("rms_error_m", rms_error_m(y, rr));
        put("peak_error_m", peak_error_m(y, rr));
        put("saturation_fraction", saturation_fraction(u, rail_v));
        put("rail_flips_per_s", rail_flips_per_s(u, rail_v, dt_s));
        put("amplitude_m", amplitude_m(y));
        put("peak_region_rms_error_m", peak_region_rms_error_m(y, rr));
        put(
            "crossing_region_rms_error_m",
            crossing_region_rms_error_m(y, rr),
        );
        // How far the output falls short of the reference's peaks (positive: short).
        if let (Some(ar), Some(ay)) = (amplitude_m(rr), amplitude_m(y))
            && ar > 0.0
        {
            put("amplitude_deficit_m", Some(ar - ay));
        }
    }
    m
}

/// Runs one simulated loop of `loaded` (or its uncontrolled baseline), recording the metric
/// columns and optionally a trace file.
fn simulate(
    loaded: &LoadedScenario,
    uncontrolled: bool,
    trace_path: Option<&Path>,
    progress: Option<&mut (dyn FnMut(u64, u64) + Send)>,
) -> Result<(Columns, u64, Option<RunStop>), RunError> {
    let mut plant = loaded
        .scenario
        .plant
        .build_with_model(&loaded.params, loaded.plant_model.clone())?;
    drive(
        loaded,
        &mut *plant,
        uncontrolled,
        trace_path,
        false,
        progress,
    )
}

/// Runs the scenario's loop against any rig for its duration.
fn drive(
    loaded: &LoadedScenario,
    io: &mut dyn RigIo,
    uncontrolled: bool,
    trace_path: Option<&Path>,
    rig_columns: bool,
    mut progress: Option<&mut (dyn FnMut(u64, u64) + Send)>,
) -> Result<(Columns, u64, Option<RunStop>), RunError> {
    let sc = &loaded.scenario;
    let dt = io.dt_s();
    let mut law = if uncontrolled {
        let mut l = loaded.clone();
        l.scenario.law = LawSection::None;
        l.build_law(dt)?
    } else {
        loaded.build_law(dt)?
    };
    let mut refs = References::new(&[sc.reference.m1.clone(), sc.reference.m2.clone()], dt)
        .map_err(|e| loaded.error_at(&["reference"], e.to_string()))?;
    let total = (sc.duration_s / dt).round() as u64 + 1;
    let mut cols = Columns::default();
    if !uncontrolled
        && !rig_columns
        && sc.law.rejection().is_none()
        && let (Some(model), Some(spec)) = (&loaded.model, sc.law.design_spec(dt))
    {
        // The central design's figures (|S| peak, ΔM, delay margin) of a pole placement without
        // a rejection, for comparison with one ([`crate::rejection_metrics`]); simulated runs
        // only (not on a rig's loop thread).
        cols.rejection =
            crate::rejection_metrics::RejectionColumns::with_central(model.clone(), spec.d);
    }
    let mut writer = match trace_path {
        Some(p) => {
            let mut layout = trace_layout(loaded, uncontrolled, dt);
            if rig_columns {
                layout = layout.with_rig_columns().with_compute_time();
            }
            Some(TraceWriter::create(p, layout)?)
        }
        None => None,
    };
    let mut lp = ControlLoop::new();
    let mut stopped = None;
    // Compute time is measured against a physical rig only (simulated traces stay
    // deterministic).
    let mut wall = WallClock(Instant::now());
    let clock: &mut dyn Clock = if rig_columns { &mut wall } else { &mut NoClock };
    {
        let mut tee = Tee {
            columns: &mut cols,
            trace: writer.as_mut(),
        };
        // The run lasts `duration_s` of rig time: it ends with the sample of tick N = total − 1
        // (a rig's tick, which skips the samples lost on the link; k itself in simulation).
        for k in 0..total {
            let tick = match lp.step(io, &mut *law, &mut refs, &mut tee, clock) {
                Ok((sample, _)) => sample.tick,
                Err(e) => {
                    stopped = Some(RunStop::of(&e));
                    break;
                }
            };
            let done = tick.saturating_add(1).max(k + 1).min(total);
            if let Some(p) = progress.as_deref_mut()
                && (done % PROGRESS_EVERY_TICKS == 0 || done == total)
            {
                p(done, total);
            }
            if done == total {
                break;
            }
        }
    }
    if let Some(w) = writer.as_mut() {
        w.flush()?;
    }
    Ok((cols, lp.ticks(), stopped))
}

/// Runs a scenario against a physical rig (or the emulator) already connected as `rig`, with the
/// scenario's `[plant]` as its shadow twin in lockstep. The trace gains the link and twin
/// columns. There is no uncontrolled baseline (the rig cannot run twice at once); a rig error
/// (stale link, fault, disconnect) stops the law, and the trace written so far is kept.
pub fn run_with_rig(
    loaded: &LoadedScenario,
    rig: &mut dyn RigIo,
    opts: RunOptions<'_>,
) -> Result<RunOutput, RunError> {
    let start = Instant::now();
    let sc = &loaded.scenario;
    let out = opts.out_dir.clone();
    if let Some(d) = &out {
        controller::file_error::create_dir_all(d)?;
    }
    // The twin cannot know the rig's disturbances (a wheel's phase, a shaker's noise): it runs
    // without them, so the residual shows what the model does not explain.
    let mut twin_cfg = sc.plant.clone();
    twin_cfg.disturbance = Default::default();
    let twin = twin_cfg
        .build_with_model(&loaded.params, loaded.plant_model.clone())
        .map_err(RunError::Twin)?;
    let mut mirrored = MirroredRig::new(rig, twin);
    let trace_path = out
        .as_ref()
        .filter(|_| sc.outputs.trace)
        .map(|d| d.join("trace.csv"));
    let (cols, ticks, stopped) = drive(
        loaded,
        &mut mirrored,
        false,
        trace_path.as_deref(),
        true,
        opts.progress,
    )?;
    // Taken before anything else talks to the rig: its counters are those of the last sample
    // the loop saw (the trace's last row).
    let link = mirrored.link_summary();
    let stopped = match (&link, stopped) {
        (Some(l), Some(s)) => Some(s.with_link(l)),
        (_, s) => s,
    };
    let dt = mirrored.dt_s();
    let metrics = axis_metrics(&cols, sc.metrics.window, sc.law.u_max_v(), dt);
    let steps = axis_steps(&cols, sc.metrics.window);
    let output = RunOutput {
        name: sc.name.clone(),
        metrics,
        ticks,
        last_t_s: cols.t_s.last().copied().unwrap_or(0.0),
        stopped: stopped.as_ref().map(|s| s.message.clone()),
        stop: stopped,
        trace: trace_path,
        baseline_trace: None,
        identified: None,
        wall_s: start.elapsed().as_secs_f64(),
        link,
        steps,
    };
    if let Some(d) = &out {
        write_outputs(loaded, &output, d)?;
    }
    Ok(output)
}

/// Runs a loaded scenario.
pub fn run(loaded: &LoadedScenario, opts: RunOptions<'_>) -> Result<RunOutput, RunError> {
    let start = Instant::now();
    let sc = &loaded.scenario;
    if sc.serial.is_some() {
        return Err(RunError::NeedsRig);
    }
    let out = opts.out_dir.clone();
    if let Some(d) = &out {
        controller::file_error::create_dir_all(d)?;
    }
    let want_trace = sc.outputs.trace && out.is_some();
    let trace_path = out
        .as_ref()
        .filter(|_| want_trace)
        .map(|d| d.join("trace.csv"));
    let base_path = out
        .as_ref()
        .filter(|_| want_trace && sc.metrics.suppression)
        .map(|d| d.join("uncontrolled.csv"));
    // The baseline runs beside the controlled run, on the other core.
    let (main, baseline) = std::thread::scope(|s| {
        let base = sc.metrics.suppression.then(|| {
            let bp = base_path.clone();
            s.spawn(move || simulate(loaded, true, bp.as_deref(), None))
        });
        let main = simulate(loaded, false, trace_path.as_deref(), opts.progress);
        let baseline = base.map(|h| h.join().unwrap_or(Err(RunError::BaselinePanicked)));
        (main, baseline)
    });
    let (cols, ticks, stopped) = main?;
    let dt = TICK_S;
    let rail = sc.law.u_max_v();
    let mut metrics = axis_metrics(&cols, sc.metrics.window, rail, dt);
    metrics.extend(crate::adaptation_metrics::for_run(
        loaded,
        &cols.adaptation,
        dt,
    ));
    metrics.extend(crate::rejection_metrics::design_metrics(&cols.rejection));
    if let Some(b) = baseline {
        let (bcols, _, _) = b?;
        // The tone's attenuation on the true positions, for every law (the yardstick of issue
        // 21's table: the paper's design, the improved set, a PID, a fixed RST, a rejection);
        // nothing without a wheel.
        metrics.extend(crate::rejection_metrics::attenuation_metrics(
            &cols.tone_positions(),
            &bcols.tone_positions(),
            sc.metrics.window,
            &[sc.plant.disturbance.m1, sc.plant.disturbance.m2],
            [
                loaded.params.metres_per_count(0),
                loaded.params.metres_per_count(1),
            ],
        ));
        let bm = axis_metrics(&bcols, sc.metrics.window, rail, dt);
        for i in 1..=AXES {
            let a = bm.get(&format!("m{i}.amplitude_m")).copied();
            let c = metrics.get(&format!("m{i}.amplitude_m")).copied();
            if let (Some(a), Some(c)) = (a, c) {
                metrics.insert(format!("m{i}.uncontrolled_amplitude_m"), a);
                if let Some(r) = suppression_ratio(a, c) {
                    metrics.insert(format!("m{i}.suppression_ratio"), r);
                }
            }
        }
    }
    let mut identified = None;
    if let Some(id) = &sc.identify {
        let skip = cols.t_s.partition_point(|t| *t < id.skip_s);
        let res = identify(
            [&cols.y_m[0], &cols.y_m[1]],
            [&cols.u_applied_v[0], &cols.u_applied_v[1]],
            Some(&cols.tick),
            id.na,
            id.nb,
            dt,
            skip,
        )?;
        for i in 0..AXES {
            if let Some(f) = res.fit_percent[i] {
                metrics.insert(format!("y{}.fit_percent", i + 1), f);
            }
            metrics.insert(
                format!("y{}.pole_freq_hz", i + 1),
                res.diagonal_poles[i].freq_hz,
            );
            metrics.insert(format!("y{}.pole_abs", i + 1), res.diagonal_poles[i].abs);
        }
        let model = res
            .model
            .clone()
            .with_name(format!("{}-identified", sc.name))
            .with_description(format!(
                "Identified by `rig run` from scenario {} ({} samples, offline LS, ARX({}, {}))",
                sc.name, res.samples, id.na, id.nb
            ));
        if let Some(d) = &out {
            let p = d.join("identified.toml");
            model.write_toml_file(&p).map_err(RunError::ModelWrite)?;
        }
        if let Some(w) = &id.write {
            let p = loaded.resolve(w);
            model.write_toml_file(&p).map_err(RunError::ModelWrite)?;
        }
        identified = Some(Identified { model, ..res });
    }
    let steps = axis_steps(&cols, sc.metrics.window);
    let wall_s = start.elapsed().as_secs_f64();
    let output = RunOutput {
        name: sc.name.clone(),
        metrics,
        ticks,
        last_t_s: cols.t_s.last().copied().unwrap_or(0.0),
        stopped: stopped.as_ref().map(|s| s.message.clone()),
        stop: stopped,
        trace: trace_path,
        baseline_trace: base_path,
        identified,
        wall_s,
        link: None,
        steps,
    };
    if let Some(d) = &out {
        write_outputs(loaded, &output, d)?;
    }
    Ok(output)
}

/// `metrics.json`: the document written beside each trace (schema `rig-metrics/1`). A run
/// against a serial rig adds `link`: its link statistics as numbers ([`LinkSummary`], names of
/// docs/design.md §11's timing vocabulary). A run whose reference has steps adds `steps`: per
/// mass (`m1`, `m2`), each step's response ([`StepResponse`], docs/design.md §10).
#[derive(Serialize)]
struct MetricsDoc<'a> {
    schema: &'static str,
    scenario: &'a str,
    description: &'a str,
    duration_s: f64,
    ticks: u64,
    stopped: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    end: Option<&'a RunStop>,
    metrics: &'a Metrics,
    wall_time_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    link: Option<&'a LinkSummary>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    steps: BTreeMap<String, &'a [StepResponse]>,
}

fn write_outputs(loaded: &LoadedScenario, o: &RunOutput, dir: &Path) -> Result<(), RunError> {
    let sc = &loaded.scenario;
    let doc = MetricsDoc {
        schema: "rig-metrics/1",
        scenario: &sc.name,
        description: &sc.description,
        duration_s: sc.duration_s,
        ticks: o.ticks,
        stopped: o.stopped.as_deref(),
        end: o.stop.as_ref(),
        metrics: &o.metrics,
        wall_time_s: o.wall_s,
        link: o.link.as_ref(),
        steps: o
            .steps
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.is_empty())
            .map(|(i, s)| (format!("m{}", i + 1), s.as_slice()))
            .collect(),
    };
    let p = dir.join("metrics.json");
    let text = serde_json::to_string_pretty(&doc).map_err(|e| RunError::Encode {
        path: p.display().to_string(),
        message: e.to_string(),
    })?;
    controller::file_error::write(&p, text + "\n")?;
    // The scenario as resolved: defaults written out, absolute paths, the rig in full.
    let rig_path = dir.join("rig.resolved.toml");
    controller::file_error::write(&rig_path, loaded.params.to_toml_string())?;
    let mut resolved = loaded.resolved();
    resolved.rig.preset = std::fs::canonicalize(&rig_path)
        .unwrap_or(rig_path.clone())
        .display()
        .to_string();
    resolved.rig.overrides = toml::Table::new();
    if resolved
        .identify
        .as_ref()
        .is_some_and(|i| i.write.is_some())
    {
        // Repeating the run must not overwrite the shipped θ(0).
        if let Some(i) = resolved.identify.as_mut() {
            i.write = None;
        }
    }
    let p = dir.join("scenario.resolved.toml");
    let text = toml::to_string(&resolved).map_err(|e| RunError::Encode {
        path: p.display().to_string(),
        message: e.to_string(),
    })?;
    let header = format!(
        "# Resolved from {} by `rig run`: every default written out, paths absolute.\n\
         # `rig run {}` repeats this run exactly.\n",
        loaded.path.display(),
        p.display()
    );
    controller::file_error::write(&p, header + &text)?;
    Ok(())
}
