//! Changing what the loop runs between two ticks: a parameter of the running law (in place,
//! through [`Tunable`], so that the law keeps its state), another law, a reference, a disturbance,
//! or everything back to t = 0.

use super::error::LiveError;
use super::pacing::TimingWindow;
use super::thread::Runner;
use crate::live::channels::RunningShare;
use crate::live::snapshot::LoopTiming;
use controller::control_loop::{ControlLoop, References};
use controller::io::{AXES, Command};
use controller::law::{ControlLaw, ParamKey, ParamValue};
use controller::signal::Signal;
use sim::config::Disturbance;
use sim::scenario::{LawSection, LoadedScenario};
use std::sync::Arc;
use std::time::Instant;

impl Runner {
    /// Sets one parameter: in the settings (which a saved scenario writes) and in the running
    /// law, both checked; either refusing changes nothing. Returns the parameter's label.
    pub(super) fn set_param(
        &mut self,
        key: ParamKey,
        value: &ParamValue,
    ) -> Result<String, LiveError> {
        let mut next = (*self.tuning).clone();
        next.apply(key, value)?;
        self.law.set_param(key, value)?;
        self.tuning = Arc::new(next);
        self.note(&super::save::param_event(key, value));
        let label = self
            .law
            .params()
            .into_iter()
            .find(|p| p.key == key)
            .map_or_else(|| key.to_string(), |p| p.label);
        Ok(label)
    }

    /// The scenario with `law` in place of its own, its model loaded and of the θ shape the
    /// plots were set up for.
    fn with_law(&self, law: LawSection) -> Result<LoadedScenario, LiveError> {
        let l = self.loaded.with_law(law)?;
        if let Some(m) = &l.model {
            let got = (m.outputs(), m.na(), m.nb());
            let want = self.stores.arx_shape;
            if got != want {
                return Err(LiveError::Shape { got, want });
            }
        }
        Ok(l)
    }

    /// The law of `loaded` at the loop's tick.
    fn build(&self, loaded: &LoadedScenario) -> Result<Box<dyn ControlLaw>, LiveError> {
        Ok(loaded
            .scenario
            .law
            .build(loaded.model.as_ref(), self.dt_s)?)
    }

    /// Switches to the law of `section`, built from scratch. A law that needs a model but names
    /// none gets the fallback θ(0).
    pub(super) fn set_law(&mut self, mut section: LawSection) -> Result<(), LiveError> {
        if let Some(model) = section.model_mut()
            && model.is_empty()
        {
            *model = self.fallback_model.clone();
        }
        let loaded = self.with_law(section.clone())?;
        self.law = self.build(&loaded)?;
        self.loaded = loaded;
        self.rejection = None;
        self.rejection_curve = None;
        self.note(&format!("law={}", super::save::law_event(&section)));
        Arc::make_mut(&mut self.tuning).law = section;
        Ok(())
    }

    /// Replaces the reference of one mass; it continues at the current tick.
    pub(super) fn set_reference(&mut self, axis: usize, signal: Signal) -> Result<(), LiveError> {
        signal.validate(self.dt_s)?;
        let axis = axis.min(AXES - 1);
        self.refs.set(axis, &signal, self.dt_s)?;
        self.note(&format!("ref_m{}={}", axis + 1, signal.kind()));
        Arc::make_mut(&mut self.tuning).reference[axis] = signal;
        Ok(())
    }

    /// Replaces the disturbance on one mass from the next tick on.
    pub(super) fn set_disturbance(&mut self, axis: usize, d: Disturbance) -> Result<(), LiveError> {
        let axis = axis.min(AXES - 1);
        d.validate(&format!("disturbance.m{}", axis + 1))?;
        self.source.set_disturbance(axis, d)?;
        if let Some(m) = &mut self.rejection {
            m.set_disturbance(axis, d);
        }
        self.note(&format!(
            "dist_m{}={}",
            axis + 1,
            super::save::disturbance_event(&d)
        ));
        Arc::make_mut(&mut self.tuning).disturbance[axis] = d;
        Ok(())
    }

    /// Starts over at t = 0 with the current settings: the law rebuilt, the references and the
    /// rig restarted, the plots cleared, a recording stopped. The e-stop stays as it is.
    pub(super) fn reset(&mut self) -> Result<(), LiveError> {
        let loaded = self.with_law(self.tuning.law.clone())?;
        let law = self.build(&loaded)?;
        let refs = References::new(&self.tuning.reference, self.dt_s)?;
        self.source.restart(&self.loaded, self.tuning.disturbance)?;
        self.law = law;
        self.refs = refs;
        self.lp = ControlLoop::new();
        self.rejection = None;
        self.rejection_curve = None;
        if self.estop {
            self.lp.set_pending_command(Command::ZERO);
        }
        self.stop_recording();
        self.tick = 0;
        self.sig_w.clear();
        self.diag_w.clear();
        self.stores.clear();
        self.dz.iter_mut().for_each(RunningShare::clear);
        // The window count goes on (the viewer acts once per window); the figures start over.
        self.timing = LoopTiming {
            windows: self.timing.windows,
            ..LoopTiming::default()
        };
        self.hist.reset();
        self.rtt_quantiles_window = None;
        self.timing_view = None;
        self.window = TimingWindow::new(Instant::now());
        self.pacer.reanchor();
        self.stopped = None;
        self.pose = self.source.pose([false; AXES]);
        Ok(())
    }
}
