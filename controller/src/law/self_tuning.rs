//! The paper's pole-placement self-tuning controller (Section 3, Fig. 3).

use super::rst::DEFAULT_STATE_LIMIT_MM;
use super::supervisor::{
    FallbackReason, MonitorEvent, PredictionErrorFallback, PredictionErrorMonitor, SupervisorConfig,
};
use super::tunable::{Param, ParamKey, ParamValue, PolePlacementParams, Tunable, TuneError};
use super::{ControlLaw, DEFAULT_U_MAX_V, DesignStatus, LawDiagnostics, RstController, saturate};
use crate::arx::{ArxModel, Regressor};
use crate::design::{self, DesignError, DesignReport, DesignSpec, Designer, RstCoefficients};
use crate::estimator::{
    Estimator, EstimatorConfig, EstimatorDiagnostics, EstimatorError, RowLayout,
};
use crate::io::{AXES, Axes, Command, Sample};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Parameters of the self-tuning law. Defaults are the paper's (Figs. 7–8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelfTuningConfig {
    /// The estimator, one per output.
    pub estimator: EstimatorConfig,
    /// Desired poles, delay d and sample period.
    pub design: DesignSpec,
    /// Output rail [V], default 9.
    pub u_max_v: f64,
    /// Back-calculate the controller state when u saturates (our option; the paper's law is plain).
    pub conditioning: bool,
    /// Bound on each element of the RST state [mm] (the model's output unit); `state_limit` in
    /// files.
    #[serde(rename = "state_limit")]
    pub state_limit_mm: f64,
    /// The fixed factor (1 + q⁻¹) in S̃: a controller zero at Nyquist (ours; default off, the
    /// paper's design). See [`Designer::with_roll_off`].
    #[serde(default)]
    pub roll_off: bool,
    /// Two auxiliary closed-loop poles at z = p per axis in place of two at the origin
    /// (ours; default 0, the paper's design). See [`Designer::with_aux_pole`].
    #[serde(default)]
    pub aux_pole: f64,
    /// The supervisor (ours; default none, the paper's law): a redesign is applied only when its
    /// modulus margin and det R's roots pass [`SupervisorConfig`]'s thresholds, else the last
    /// good controller stays; with `prediction_error_ratio_max`, a growing prediction error makes
    /// the law fall back to θ(0)'s controller or the last good one. Boxed, because the
    /// configuration is held in enums beside much smaller laws' ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supervisor: Option<Box<SupervisorConfig>>,
    /// The redesign rule κ ≥ 0 (ours; 0: redesign whenever θ changes, the paper's law): the
    /// Diophantine equation is solved again only when some parameter moved, since the θ of the
    /// last solve, by more than κ times its own per-tick noise,
    ///
    /// ```text
    /// redesign at tick k  ⇔  ∃ j: |θⱼ(k) − θⱼ(design)| > κ·sⱼ(k),
    /// sⱼ²(k) = μ sⱼ²(k−1) + (1 − μ) Δθⱼ(k)²,  μ = 1 − 1/400     (1 s at 400 Hz)
    /// ```
    ///
    /// sⱼ is the RMS of θⱼ's tick-to-tick step (Δθⱼ(k) = θⱼ(k) − θⱼ(k−1), 0 on frozen ticks),
    /// so the applied controller's θ never trails the estimate by more than κ typical steps; a
    /// first move after a quiet spell (sⱼ ≈ 0) redesigns at once. Default 0, the paper's law:
    /// with κ = 1 the paper's chattering scenarios (03–06, the law on its rails) move their
    /// golden metrics by 8–58 %, beyond tolerance (docs/performance.md), though a loop off its
    /// rails keeps its response within 2 % (tests/closed_loop.rs).
    #[serde(default = "default_redesign_threshold")]
    pub redesign_threshold: f64,
}

/// Default κ of [`SelfTuningConfig::redesign_threshold`].
pub const DEFAULT_REDESIGN_THRESHOLD: f64 = 0.0;

fn default_redesign_threshold() -> f64 {
    DEFAULT_REDESIGN_THRESHOLD
}

/// μ of the redesign rule's step RMS (a 400-tick window).
const STEP_RMS_MU: f64 = 1.0 - 1.0 / 400.0;

impl SelfTuningConfig {
    fn tunable(&mut self) -> PolePlacementParams<'_> {
        PolePlacementParams {
            law: "self_tuning",
            design: &mut self.design,
            estimator: Some(&mut self.estimator),
            u_max_v: &mut self.u_max_v,
            conditioning: &mut self.conditioning,
        }
    }
}

impl Tunable for SelfTuningConfig {
    /// ζ, ωn and d, the estimator's parameters, then the rail and anti-windup.
    fn params(&self) -> Vec<Param> {
        self.clone().tunable().params()
    }

    fn set_param(&mut self, key: ParamKey, value: &ParamValue) -> Result<(), TuneError> {
        self.tunable().set_param(key, value)
    }
}

impl Default for SelfTuningConfig {
    fn default() -> Self {
        SelfTuningConfig {
            estimator: EstimatorConfig::paper_modified(),
            design: DesignSpec::default(),
            u_max_v: DEFAULT_U_MAX_V,
            conditioning: false,
            state_limit_mm: DEFAULT_STATE_LIMIT_MM,
            roll_off: false,
            aux_pole: 0.0,
            supervisor: None,
            redesign_threshold: DEFAULT_REDESIGN_THRESHOLD,
        }
    }
}

/// Why a self-tuning law could not be built.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SelfTuningError {
    /// The estimator parameters are invalid.
    #[error(transparent)]
    Estimator(#[from] EstimatorError),
    /// The initial model gives no controller (θ(0) must yield a design).
    #[error("initial design from theta(0): {0}")]
    Design(DesignError),
    /// A law parameter breaks its rule.
    #[error("self-tuning parameter `{name}` = {value}: {rule}")]
    Parameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
}

/// The design's error is said once: it is this error's text, not also its source.
impl From<DesignError> for SelfTuningError {
    fn from(e: DesignError) -> Self {
        SelfTuningError::Design(e)
    }
}

/// Pole-placement self-tuning control, every tick:
///
/// 1. estimate θᵢ(k) for each output with its own estimator (eqs. 5–10, or LS with forgetting);
/// 2. solve A R + q^-(d−1) B S̃ = A_m (eq. 25) for the new model;
/// 3. apply u = S̃ R⁻¹ (y_r − y) (eq. 27), saturated at ±u_max.
///
/// The regressor holds the voltages the rig reports as applied (after its clamp and DAC), so the
/// estimator sees what the plant saw. When a redesign fails (near-common factors, a singular or
/// ill-conditioned system) the law keeps its last good controller and flags it; it never emits NaN.
/// Outputs are converted to the model's unit (mm) at the boundary, once.
pub struct SelfTuning {
    config: SelfTuningConfig,
    model0: ArxModel,
    estimators: Vec<Box<dyn Estimator>>,
    designer: Designer,
    rst: RstCoefficients,
    controller: RstController,
    regressor: Regressor,
    theta: DMatrix<f64>,
    redesign: bool,
    ticks: u64,
    per_metre: f64,
    diag: LawDiagnostics,
    /// The supervisor's coarse grid [Hz] (empty without a supervisor).
    grid: Vec<f64>,
    /// The newest design, waiting for the supervisor's verdict.
    pending: Option<RstCoefficients>,
    /// The supervisor judges again from this tick on.
    next_check_tick: u64,
    /// Why the margin checks rejected the last candidate they judged (`None`: it passed).
    margin_reason: Option<FallbackReason>,
    /// The prediction-error criterion (with `prediction_error_ratio_max` only).
    monitor: Option<PredictionErrorMonitor>,
    /// The prediction-error criterion tripped and the law applies its fallback.
    pe_fallback: bool,
    /// The law's first controller (θ(0) with the design it was built with; a later
    /// [`Self::set_design`] does not change it), the `initial` fallback.
    rst0: RstCoefficients,
    /// The controller applied at the end of the last healthy window, the `last_good` fallback.
    last_good: RstCoefficients,
    /// The redesign's output, swapped with `rst` when applied: a redesign allocates nothing.
    candidate: RstCoefficients,
    /// The tick's error y_r − y [model unit], kept so that a tick allocates nothing.
    error: DVector<f64>,
    /// θ of the last solve (the redesign rule's reference).
    theta_design: DMatrix<f64>,
    /// sⱼ², the mean square of each parameter's tick-to-tick step (the redesign rule).
    step_ms: DMatrix<f64>,
    /// Solves done and skipped by the redesign rule since the start.
    solves: u64,
    skipped: u64,
}

impl SelfTuning {
    /// Builds the law from θ(0) (an identified model) and the configuration.
    pub fn new(model0: ArxModel, config: SelfTuningConfig) -> Result<Self, SelfTuningError> {
        if !(config.u_max_v > 0.0 && config.u_max_v.is_finite()) {
            return Err(SelfTuningError::Parameter {
                name: "u_max_v",
                value: config.u_max_v,
                rule: "must be a positive voltage",
            });
        }
        if !(config.state_limit_mm > 0.0 && config.state_limit_mm.is_finite()) {
            return Err(SelfTuningError::Parameter {
                name: "state_limit",
                value: config.state_limit_mm,
                rule: "must be positive",
            });
        }
        if !(config.redesign_threshold >= 0.0 && config.redesign_threshold.is_finite()) {
            return Err(SelfTuningError::Parameter {
                name: "redesign_threshold",
                value: config.redesign_threshold,
                rule: "must be zero or positive",
            });
        }
        if !(0.0..1.0).contains(&config.aux_pole) {
            return Err(SelfTuningError::Parameter {
                name: "aux_pole",
                value: config.aux_pole,
                rule: "must be in [0, 1)",
            });
        }
        if let Some(sup) = &config.supervisor {
            sup.validate()
                .map_err(|(name, value, rule)| SelfTuningError::Parameter { name, value, rule })?;
        }
        let m = model0.outputs();
        let estimators = (0..m)
            .map(|i| {
                config
                    .estimator
                    .build_row(&model0.theta_row(i), Some(row_layout(&model0, i)))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut designer = Designer::for_model(&model0, config.design.clone())?
            .with_roll_off(config.roll_off)
            .with_aux_pole(config.aux_pole);
        let rst = designer.solve(&model0)?;
        let controller = RstController::new(&rst, config.state_limit_mm, config.conditioning);
        let diag = initial_diagnostics(&model0, &config, &rst);
        let grid = config
            .supervisor
            .as_ref()
            .map_or_else(Vec::new, |s| s.grid(model0.sample_rate_hz()));
        let monitor = config.supervisor.as_ref().and_then(|s| {
            s.prediction_error_ratio_max.map(|ratio| {
                PredictionErrorMonitor::new(s, ratio, m, model0.output_unit().per_metre())
            })
        });
        Ok(SelfTuning {
            per_metre: model0.output_unit().per_metre(),
            regressor: Regressor::new(m, model0.na(), model0.nb()),
            theta: model0.theta().clone(),
            theta_design: model0.theta().clone(),
            step_ms: DMatrix::zeros(m, model0.theta().ncols()),
            redesign: false,
            model0,
            estimators,
            designer,
            rst0: rst.clone(),
            last_good: rst.clone(),
            candidate: rst.clone(),
            error: DVector::zeros(m),
            solves: 0,
            skipped: 0,
            rst,
            controller,
            ticks: 0,
            diag,
            grid,
            pending: None,
            next_check_tick: 0,
            margin_reason: None,
            monitor,
            pe_fallback: false,
            config,
        })
    }

    /// Diophantine solves done, and redesigns the redesign rule skipped, since the law was built.
    pub fn redesign_counts(&self) -> (u64, u64) {
        (self.solves, self.skipped)
    }

    /// The configuration.
    pub fn config(&self) -> &SelfTuningConfig {
        &self.config
    }

    /// The current model estimate.
    pub fn model(&self) -> ArxModel {
        let mut m = self.model0.clone();
        // θ stays finite: estimators reject non-finite updates.
        let _ = m.set_theta(self.theta.clone());
        m
    }

    /// The initial model θ(0).
    pub fn initial_model(&self) -> &ArxModel {
        &self.model0
    }

    /// The controller in use (the last good design).
    pub fn coefficients(&self) -> &RstCoefficients {
        &self.rst
    }

    /// The estimators, one per output.
    pub fn estimators(&self) -> &[Box<dyn Estimator>] {
        &self.estimators
    }

    /// Restarts the estimators from θ(0) and P(0); keeps the controller state.
    pub fn reset_estimator(&mut self) {
        let p0 = self.config.estimator.p0();
        for (i, e) in self.estimators.iter_mut().enumerate() {
            e.reset(&self.model0.theta_row(i), p0);
        }
        self.theta.copy_from(self.model0.theta());
    }

    /// Switches the estimator (type or parameters), restarting it from θ(0).
    pub fn set_estimator(&mut self, cfg: EstimatorConfig) -> Result<(), SelfTuningError> {
        let estimators = (0..self.model0.outputs())
            .map(|i| cfg.build_row(&self.model0.theta_row(i), Some(row_layout(&self.model0, i))))
            .collect::<Result<Vec<_>, _>>()?;
        self.estimators = estimators;
        self.config.estimator = cfg;
        self.theta.copy_from(self.model0.theta());
        Ok(())
    }

    /// Changes the estimator's parameters. When the kind stays the same (λ, or C1, C2, ā, δ, c̄)
    /// every estimator is retuned in place and keeps its θ and P (a new P(0) applies at the next
    /// [`Self::reset_estimator`]); a change of kind falls back to [`Self::set_estimator`], which
    /// restarts the estimators from θ(0) and P(0). Invalid parameters change nothing.
    pub fn retune_estimator(&mut self, cfg: EstimatorConfig) -> Result<(), SelfTuningError> {
        // Check every parameter before touching any estimator.
        cfg.build_row(&self.model0.theta_row(0), Some(row_layout(&self.model0, 0)))?;
        let mut in_place = true;
        for e in &mut self.estimators {
            in_place &= e.retune(&cfg)?;
        }
        if in_place {
            self.config.estimator = cfg;
            Ok(())
        } else {
            self.set_estimator(cfg)
        }
    }

    /// Replaces the estimate with `model` (same shape), keeping each estimator's P; the controller
    /// is redesigned at the next tick. A model that gives no design leaves the last good
    /// controller in place, flagged as held.
    pub fn set_estimate(&mut self, model: &ArxModel) -> Result<(), SelfTuningError> {
        if model.outputs() != self.model0.outputs()
            || model.na() != self.model0.na()
            || model.nb() != self.model0.nb()
        {
            return Err(SelfTuningError::Design(DesignError::Shape(format!(
                "estimate is {}x ARX({}, {}), the law runs {}x ARX({}, {})",
                model.outputs(),
                model.na(),
                model.nb(),
                self.model0.outputs(),
                self.model0.na(),
                self.model0.nb()
            ))));
        }
        for (i, e) in self.estimators.iter_mut().enumerate() {
            e.set_theta(&model.theta_row(i));
        }
        self.theta.copy_from(model.theta());
        self.redesign = true;
        Ok(())
    }

    /// The RST controller state v(k−1), v(k−2), … (model unit), newest first.
    pub fn controller_state(&self) -> &[DVector<f64>] {
        self.controller.state()
    }

    /// Changes the desired poles or delay. Without a supervisor the new design applies from the
    /// next tick; with one it becomes the pending candidate and is judged like any redesign, at
    /// the next tick the supervisor's rate allows (and, while the prediction-error criterion holds
    /// its fallback, after it recovers): a refused design leaves the applied controller and sets
    /// `supervisor_fallback`. Later redesigns use the new poles either way.
    pub fn set_design(&mut self, spec: DesignSpec) -> Result<(), SelfTuningError> {
        let mut designer = Designer::for_model(&self.model0, spec.clone())?
            .with_roll_off(self.config.roll_off)
            .with_aux_pole(self.config.aux_pole);
        // If the current estimate cannot be designed for, keep the old controller; the next
        // successful solve takes over.
        if let Ok(rst) = designer.solve_theta(&self.theta) {
            if self.config.supervisor.is_some() {
                self.pending = Some(rst);
            } else {
                // The history depth follows R's degree.
                self.controller.set_coefficients(&rst);
                self.rst = rst;
            }
        }
        self.designer = designer;
        self.config.design = spec;
        Ok(())
    }

    /// Sets the rail [V].
    pub fn set_u_max_v(&mut self, u_max_v: f64) {
        if u_max_v > 0.0 && u_max_v.is_finite() {
            self.config.u_max_v = u_max_v;
        }
    }

    /// Turns anti-windup conditioning on or off.
    pub fn set_conditioning(&mut self, on: bool) {
        self.config.conditioning = on;
        self.controller.set_conditioning(on);
    }
}

impl From<SelfTuningError> for TuneError {
    fn from(e: SelfTuningError) -> Self {
        match e {
            SelfTuningError::Estimator(e) => TuneError::Estimator(e),
            SelfTuningError::Design(e) => TuneError::Design(e),
            SelfTuningError::Parameter { name, value, rule } => TuneError::Invalid {
                key: ParamKey::law(name),
                value,
                rule,
            },
        }
    }
}

impl Tunable for SelfTuning {
    fn params(&self) -> Vec<Param> {
        self.config.params()
    }

    /// A new design applies from the next tick; new estimator parameters retune the estimators
    /// in place (see [`SelfTuning::retune_estimator`]).
    fn set_param(&mut self, key: ParamKey, value: &ParamValue) -> Result<(), TuneError> {
        let mut c = self.config.clone();
        c.set_param(key, value)?;
        if c.design != self.config.design {
            self.set_design(c.design)?;
        }
        if c.estimator != self.config.estimator {
            self.retune_estimator(c.estimator)?;
        }
        self.set_u_max_v(c.u_max_v);
        self.set_conditioning(c.conditioning);
        Ok(())
    }
}

impl SelfTuning {
    /// The supervisor's step: judges the pending design when one waits and the rate allows, and
    /// applies it when good; a bad one leaves the last good controller in place, flagged. While
    /// the prediction-error fallback holds, nothing is judged.
    fn supervise(&mut self) {
        let Some(sup) = &self.config.supervisor else {
            return;
        };
        if self.pe_fallback || self.ticks < self.next_check_tick {
            self.publish_supervisor_status();
            return;
        }
        let Some(rst) = self.pending.take() else {
            self.publish_supervisor_status();
            return;
        };
        self.next_check_tick = self.ticks + sup.every_ticks;
        let verdict = sup.judge(&self.model(), &rst, self.config.design.d, &self.grid);
        self.margin_reason = if verdict.good {
            None
        } else if verdict.modulus_margin < sup.modulus_margin_min {
            Some(FallbackReason::ModulusMargin)
        } else {
            Some(FallbackReason::RRoot)
        };
        let status = self.diag.design.get_or_insert_with(DesignStatus::default);
        status.modulus_margin = Some(verdict.modulus_margin);
        status.max_r_root = Some(verdict.max_r_root);
        if verdict.good {
            self.controller.set_coefficients(&rst);
            status.condition = Some(rst.condition);
            self.rst = rst;
            if let Some(mon) = &mut self.monitor {
                mon.accept();
            }
        }
        self.publish_supervisor_status();
    }

    /// Writes the fallback flag and its reason (the prediction error's first) to the diagnostics.
    fn publish_supervisor_status(&mut self) {
        let status = self.diag.design.get_or_insert_with(DesignStatus::default);
        status.supervisor_reason = if self.pe_fallback {
            Some(FallbackReason::PredictionError)
        } else {
            self.margin_reason
        };
        status.supervisor_fallback = status.supervisor_reason.is_some();
    }

    /// The prediction-error criterion's step on this tick's a-priori errors `e` (model unit):
    /// enters the fallback on a trip, leaves it after a whole healthy window, and keeps the
    /// `last_good` controller up to date. Returns true when it restarted the estimators (θ changed).
    fn monitor_prediction_error(&mut self, e: &[f64]) -> bool {
        let Some(mon) = &mut self.monitor else {
            return false;
        };
        let mode = self
            .config
            .supervisor
            .as_ref()
            .map_or(PredictionErrorFallback::Initial, |s| {
                s.prediction_error_fallback
            });
        match mon.push(e) {
            MonitorEvent::Running => false,
            MonitorEvent::Healthy => {
                if self.pe_fallback {
                    // Recovered: the next redesign is judged as usual.
                    self.pe_fallback = false;
                    self.redesign = true;
                } else if mode == PredictionErrorFallback::LastGood && self.last_good != self.rst {
                    self.last_good.clone_from(&self.rst);
                }
                false
            }
            MonitorEvent::Tripped if self.pe_fallback => false,
            MonitorEvent::Tripped => {
                self.pe_fallback = true;
                self.pending = None;
                // The margin checks' verdict was on a candidate that is now void.
                self.margin_reason = None;
                let status = self.diag.design.get_or_insert_with(DesignStatus::default);
                status.prediction_error_trips += 1;
                let fallback = match mode {
                    PredictionErrorFallback::Initial => self.rst0.clone(),
                    PredictionErrorFallback::LastGood => self.last_good.clone(),
                };
                self.controller.set_coefficients(&fallback);
                status.condition = Some(fallback.condition);
                self.rst = fallback;
                if mode == PredictionErrorFallback::Initial {
                    self.reset_estimator();
                    true
                } else {
                    false
                }
            }
        }
    }
}

/// Row i's place in the model, for the estimator's projection box.
fn row_layout(model: &ArxModel, row: usize) -> RowLayout {
    RowLayout {
        outputs: model.outputs(),
        na: model.na(),
        nb: model.nb(),
        row,
    }
}

/// The diagnostics before the first tick: θ(0), P(0), the initial design.
fn initial_diagnostics(
    model0: &ArxModel,
    config: &SelfTuningConfig,
    rst: &RstCoefficients,
) -> LawDiagnostics {
    LawDiagnostics {
        theta: model0.theta().transpose().iter().copied().collect(),
        design: Some(DesignStatus {
            condition: Some(rst.condition),
            ..Default::default()
        }),
        estimator: Some(
            [EstimatorDiagnostics {
                trace_p: config.estimator.p0() * model0.n_params() as f64,
                ..Default::default()
            }; AXES],
        ),
        ..Default::default()
    }
}

impl ControlLaw for SelfTuning {
    fn name(&self) -> &'static str {
        "self_tuning"
    }

    fn step(&mut self, sample: &Sample, reference_m: &Axes) -> Command {
        let m = self.model0.outputs().min(AXES);
        let mut y = [0.0; AXES];
        for (yi, ym) in y.iter_mut().zip(sample.y_m.iter()).take(m) {
            *yi = ym * self.per_metre;
        }
        // Ψ(k) needs u(k−1), the voltage applied over the interval that just ended.
        self.regressor.push_u(&sample.applied_v[..m]);
        let warm = self.ticks >= self.model0.na().max(self.model0.nb()) as u64;
        let mut changed = false;
        let mut est_diag = self.diag.estimator.unwrap_or_default();
        if warm {
            let psi = self.regressor.psi();
            // θ and the step RMS are rows × parameters, column-major: element (i, j) at
            // j·rows + i.
            let rows = self.theta.nrows();
            for (i, est) in self.estimators.iter_mut().enumerate().take(m) {
                let d = est.update(psi, y[i]);
                est_diag[i] = d;
                // An update outside the dead zone, or leakage moving a frozen θ.
                let th = est.theta().as_slice();
                let theta = self.theta.as_mut_slice();
                let moved = th
                    .iter()
                    .enumerate()
                    .any(|(j, t)| theta[j * rows + i] != *t);
                let took = (!d.dead_zone_active && !d.excitation_gated || moved) && !d.guarded;
                let step_ms = self.step_ms.as_mut_slice();
                for (j, t) in th.iter().enumerate() {
                    let step = if took { t - theta[j * rows + i] } else { 0.0 };
                    let ms = &mut step_ms[j * rows + i];
                    *ms = STEP_RMS_MU * *ms + (1.0 - STEP_RMS_MU) * step * step;
                }
                if took {
                    changed = true;
                    for (j, t) in th.iter().enumerate() {
                        theta[j * rows + i] = *t;
                    }
                }
            }
            if self.monitor.is_some() {
                let mut e = [0.0; AXES];
                for (ei, d) in e.iter_mut().zip(est_diag.iter()).take(m) {
                    *ei = d.prediction_error;
                }
                // A restart of the estimators (θ back to θ(0)) always redesigns.
                if self.monitor_prediction_error(&e[..m]) {
                    changed = true;
                    self.redesign = true;
                }
            }
        }
        let status = self.diag.design.get_or_insert_with(DesignStatus::default);
        let kappa = self.config.redesign_threshold;
        let due = self.redesign
            || changed
                && (kappa == 0.0
                    || self
                        .theta
                        .iter()
                        .zip(self.theta_design.iter())
                        .zip(self.step_ms.iter())
                        .any(|((t, t_d), ms)| (t - t_d) * (t - t_d) > kappa * kappa * ms));
        if changed && !due {
            self.skipped += 1;
        }
        if due {
            self.redesign = false;
            self.solves += 1;
            self.theta_design.copy_from(&self.theta);
            match self
                .designer
                .solve_theta_into(&self.theta, &mut self.candidate)
            {
                Ok(()) if self.config.supervisor.is_some() => {
                    status.held = false;
                    status.error = None;
                    self.pending = Some(self.candidate.clone());
                }
                Ok(()) => {
                    self.controller.set_coefficients(&self.candidate);
                    status.condition = Some(self.candidate.condition);
                    status.held = false;
                    status.error = None;
                    std::mem::swap(&mut self.rst, &mut self.candidate);
                }
                Err(e) => {
                    status.held = true;
                    status.error = Some(e);
                    status.held_ticks += 1;
                }
            }
        } else if status.held {
            status.held_ticks += 1;
        }
        self.supervise();
        let e = &mut self.error;
        e.fill(0.0);
        for i in 0..m {
            e[i] = reference_m[i] * self.per_metre - y[i];
        }
        let out = self.controller.step(e, self.config.u_max_v);
        self.regressor.push_y(&y[..m]);
        self.ticks += 1;

        let mut raw = [0.0; AXES];
        for (r, u) in raw.iter_mut().zip(out.unsaturated.iter()).take(m) {
            *r = *u;
        }
        let (u, sat) = saturate(&raw, self.config.u_max_v);
        self.diag.unsaturated_v = raw;
        self.diag.saturated = sat;
        self.diag.state_limited = out.state_limited;
        self.diag.conditioned = out.conditioned;
        self.diag.estimator = Some(est_diag);
        if changed {
            // Row by row (θ's storage is column-major).
            let (rows, theta) = (self.theta.nrows(), self.theta.as_slice());
            self.diag.theta.clear();
            for i in 0..rows {
                self.diag
                    .theta
                    .extend(theta.iter().skip(i).step_by(rows.max(1)));
            }
        }
        Command { volts: u }
    }

    fn diagnostics(&self) -> &LawDiagnostics {
        &self.diag
    }

    fn reset(&mut self) {
        self.reset_estimator();
        self.theta_design.copy_from(self.model0.theta());
        self.step_ms.fill(0.0);
        self.controller.reset();
        self.regressor.clear();
        self.ticks = 0;
        self.pending = None;
        self.next_check_tick = 0;
        self.margin_reason = None;
        self.pe_fallback = false;
        if let Some(mon) = &mut self.monitor {
            mon.reset();
        }
        if let Ok(rst) = self.designer.solve(&self.model0) {
            self.controller.set_coefficients(&rst);
            self.rst = rst;
        }
        self.last_good.clone_from(&self.rst);
        self.diag = initial_diagnostics(&self.model0, &self.config, &self.rst);
    }

    fn restart_estimator(&mut self) -> bool {
        self.reset_estimator();
        true
    }

    fn supervisor_config(&self) -> Option<&SupervisorConfig> {
        self.config.supervisor.as_deref()
    }

    fn design_report(&self) -> Option<DesignReport> {
        Some(design::analyse(
            &self.model(),
            &self.config.design,
            self.rst.clone(),
        ))
    }
}
