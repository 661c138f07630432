//! Open-loop voltages (PRBS, sine, chirp, step …) for identification.

use super::{ControlLaw, DEFAULT_U_MAX_V, LawDiagnostics, saturate};
use crate::io::{AXES, Axes, Command, Sample};
use crate::signal::{Signal, SignalError, SignalSource};

/// Plays one voltage signal per axis, ignoring the measurements; saturated at ±u_max.
#[derive(Clone, Debug)]
pub struct OpenLoop {
    specs: [Signal; AXES],
    sources: Vec<SignalSource>,
    dt_s: f64,
    u_max_v: f64,
    diag: LawDiagnostics,
}

impl OpenLoop {
    /// Plays `signals` [V] at period `dt_s`.
    pub fn new(signals: [Signal; AXES], dt_s: f64) -> Result<Self, SignalError> {
        let sources = signals
            .iter()
            .map(|s| s.source(dt_s))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(OpenLoop {
            specs: signals,
            sources,
            dt_s,
            u_max_v: DEFAULT_U_MAX_V,
            diag: LawDiagnostics::default(),
        })
    }

    /// Sets the rail [V].
    #[must_use]
    pub fn with_u_max_v(mut self, u_max_v: f64) -> Self {
        self.u_max_v = u_max_v;
        self
    }

    /// Changes the rail [V] of a running law (non-positive or non-finite values are ignored).
    pub fn set_u_max_v(&mut self, u_max_v: f64) {
        if u_max_v > 0.0 && u_max_v.is_finite() {
            self.u_max_v = u_max_v;
        }
    }

    /// The voltage signals [V].
    pub fn signals(&self) -> &[Signal; AXES] {
        &self.specs
    }
}

impl ControlLaw for OpenLoop {
    fn name(&self) -> &'static str {
        "open_loop"
    }

    fn step(&mut self, _sample: &Sample, _reference_m: &Axes) -> Command {
        let mut raw = [0.0; AXES];
        for (i, s) in self.sources.iter_mut().enumerate() {
            raw[i] = s.next_value();
        }
        let (u, sat) = saturate(&raw, self.u_max_v);
        self.diag.unsaturated_v = raw;
        self.diag.saturated = sat;
        Command { volts: u }
    }

    fn diagnostics(&self) -> &LawDiagnostics {
        &self.diag
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    fn reset(&mut self) {
        // Sources were validated at construction; rebuilding them cannot fail.
        for (src, spec) in self.sources.iter_mut().zip(self.specs.iter()) {
            if let Ok(s) = spec.source(self.dt_s) {
                *src = s;
            }
        }
    }
}
