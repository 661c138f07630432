//! Control laws behind one trait, so the loop, the scenarios and the viewer treat them alike.
//!
//! * [`SelfTuning`]: the paper's pole-placement self-tuning controller (estimate, redesign, eq. 27).
//! * [`FixedRst`]: the same pole placement from a fixed model, without adaptation.
//! * [`Pid`]: one PID per axis with a derivative filter and back-calculation anti-windup.
//! * [`OpenLoop`]: a voltage signal per axis, for identification.
//!
//! Every law and every law's configuration is [`Tunable`]: it lists its parameters, typed and
//! with units, and sets one in place (the viewer's live tuning), so that no holder of a
//! `Box<dyn ControlLaw>` needs to know the concrete law.

mod open_loop;
mod pid;
mod rst;
mod self_tuning;
mod supervisor;
pub mod tunable;

pub use open_loop::{OpenLoop, OpenLoopConfig, OpenLoopError};
pub use pid::{GainError, Pid, PidAxis, PidConfig, PidError, PidGains};
pub use rst::{DEFAULT_STATE_LIMIT_MM, FixedRst, FixedRstConfig, RstController, RstStep};
pub use self_tuning::{DEFAULT_REDESIGN_THRESHOLD, SelfTuning, SelfTuningConfig, SelfTuningError};
pub use supervisor::{
    FallbackReason, MonitorEvent, PredictionErrorFallback, PredictionErrorMonitor,
    SupervisorConfig, Verdict,
};
pub use tunable::{Edit, Param, ParamGroup, ParamKey, ParamValue, Tunable, TuneError};

use crate::design::DesignError;
use crate::estimator::EstimatorDiagnostics;
use crate::io::{AXES, Axes, Command, Sample};

/// Default output rail [V]: the paper's ±9 V output stage.
pub const DEFAULT_U_MAX_V: f64 = 9.0;

/// The state of the pole-placement design inside a law, for traces.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DesignStatus {
    /// 1-norm condition number of the last successful Diophantine solve.
    pub condition: Option<f64>,
    /// The last redesign failed and the law holds its last good controller.
    pub held: bool,
    /// Why the last redesign failed (when `held`).
    pub error: Option<DesignError>,
    /// Number of ticks on which the redesign failed since the start.
    pub held_ticks: u64,
    /// The supervisor rejected the last redesign it judged and the law applies the last good
    /// controller, or its prediction-error criterion tripped and the law applies its fallback
    /// (self-tuning law with `supervisor`; see [`SupervisorConfig`]).
    pub supervisor_fallback: bool,
    /// Why, while `supervisor_fallback` (the prediction error wins when both hold).
    pub supervisor_reason: Option<FallbackReason>,
    /// Times the prediction-error criterion tripped since the start.
    pub prediction_error_trips: u64,
    /// The modulus margin ΔM of the last design the supervisor judged (on its coarse grid).
    pub modulus_margin: Option<f64>,
    /// The largest |z| of det R's roots of the last design the supervisor judged.
    pub max_r_root: Option<f64>,
}

/// What a law reports each tick. Fields a law does not use stay at their defaults.
#[derive(Debug, Default, PartialEq)]
pub struct LawDiagnostics {
    /// The command before the law's own saturation [V].
    pub unsaturated_v: Axes,
    /// Per axis: the law saturated its output at the rail this tick.
    pub saturated: [bool; AXES],
    /// Per output: the estimator's report (self-tuning only).
    pub estimator: Option<[EstimatorDiagnostics; AXES]>,
    /// The current θ, row after row (m · m(na+nb) values; empty when the law has no model).
    pub theta: Vec<f64>,
    /// The design state (pole-placement laws only).
    pub design: Option<DesignStatus>,
    /// The controller state hit its bound this tick and was clipped (RST laws).
    pub state_limited: bool,
    /// The controller state was back-calculated from the saturated output this tick.
    pub conditioned: bool,
    /// The tones' internal model (laws with `[law.rejection]` only, [`crate::rejection`]).
    pub rejection: Option<crate::rejection::RejectionDiagnostics>,
}

/// Field by field, so that `clone_from` (a wrapping law copies its base's report every tick)
/// reuses θ's buffer instead of allocating a new one (the derived `clone_from` is
/// `*self = source.clone()`).
impl Clone for LawDiagnostics {
    fn clone(&self) -> Self {
        LawDiagnostics {
            unsaturated_v: self.unsaturated_v,
            saturated: self.saturated,
            estimator: self.estimator,
            theta: self.theta.clone(),
            design: self.design.clone(),
            state_limited: self.state_limited,
            conditioned: self.conditioned,
            rejection: self.rejection,
        }
    }

    fn clone_from(&mut self, source: &Self) {
        // An exhaustive pattern: a field added to the struct is a compile error here, not a
        // field silently left uncopied.
        let LawDiagnostics {
            unsaturated_v,
            saturated,
            estimator,
            theta,
            design,
            state_limited,
            conditioned,
            rejection,
        } = source;
        self.unsaturated_v = *unsaturated_v;
        self.saturated = *saturated;
        self.estimator = *estimator;
        self.theta.clone_from(theta);
        self.design.clone_from(design);
        self.state_limited = *state_limited;
        self.conditioned = *conditioned;
        self.rejection = *rejection;
    }
}

/// A control law: one call per tick, sample in, command out. Its parameters are reached through
/// [`Tunable`].
pub trait ControlLaw: Tunable + Send {
    /// A short name for traces and the UI (`self_tuning`, `pid`, `fixed_rst`, `open_loop`).
    fn name(&self) -> &'static str;

    /// Computes the command for the next tick from sample k and the reference [m].
    fn step(&mut self, sample: &Sample, reference_m: &Axes) -> Command;

    /// The diagnostics of the last step.
    fn diagnostics(&self) -> &LawDiagnostics;

    /// Returns the law to its initial state (controller state, estimates, integrators).
    fn reset(&mut self);

    /// The law's current model and controller, for z-plane analysis; `None` for laws without one.
    /// Not called on the hot path.
    fn design_report(&self) -> Option<crate::design::DesignReport> {
        None
    }

    /// The frequency analysis of the design in force with its tones' internal model, over
    /// `f_hz`; `None` for laws without a rejection ([`crate::rejection`]). Not called on the hot
    /// path.
    fn rejection_analysis(
        &self,
        _f_hz: &[f64],
    ) -> Option<Result<crate::rejection::RejectionAnalysis, crate::rejection::RejectionError>> {
        None
    }

    /// Restarts the law's estimators from θ(0) and P(0), keeping the controller state. Returns
    /// false (doing nothing) for a law without an estimator.
    fn restart_estimator(&mut self) -> bool {
        false
    }

    /// The supervisor's thresholds, for a law that judges its designs (the self-tuning law with
    /// `supervisor`); a law wrapped around it (the narrow-band rejection) judges its own
    /// additions by the same thresholds. `None`: no supervisor.
    fn supervisor_config(&self) -> Option<&SupervisorConfig> {
        None
    }
}

/// No control: zero volts on every axis, always. The uncontrolled baseline of the paper's Fig. 9.
#[derive(Clone, Debug, Default)]
pub struct ZeroLaw {
    diag: LawDiagnostics,
}

impl ControlLaw for ZeroLaw {
    fn name(&self) -> &'static str {
        "none"
    }
    fn step(&mut self, _sample: &Sample, _reference_m: &Axes) -> Command {
        Command::ZERO
    }
    fn diagnostics(&self) -> &LawDiagnostics {
        &self.diag
    }
    fn reset(&mut self) {}
}

impl Tunable for ZeroLaw {
    fn params(&self) -> Vec<Param> {
        Vec::new()
    }
    fn set_param(&mut self, key: ParamKey, _value: &ParamValue) -> Result<(), TuneError> {
        Err(TuneError::Unknown { law: "none", key })
    }
}

/// Clamps each axis to ±`u_max_v`, reporting which saturated.
pub fn saturate(u: &Axes, u_max_v: f64) -> (Axes, [bool; AXES]) {
    let mut out = [0.0; AXES];
    let mut sat = [false; AXES];
    for i in 0..AXES {
        let v = if u[i].is_finite() { u[i] } else { 0.0 };
        out[i] = v.clamp(-u_max_v, u_max_v);
        sat[i] = v.abs() >= u_max_v;
    }
    (out, sat)
}
