//! The live recorder handed to [`controller::ControlLoop::step`]: it fills the store rows (in the
//! viewer's units: mm and V), the trace file when recording, and the pose's saturation flags.

use crate::live::channels::{RunningShare, ViewerStores};
use controller::control_loop::{RecordError, Recorder, RunEnd, TickRecord};
use controller::io::{AXES, Command, Sample};
use sim::trace::TraceWriter;

/// One tick's recorder over the loop thread's rows and trace.
pub(super) struct LiveRecorder<'a> {
    pub(super) stores: &'a ViewerStores,
    /// The signals and diagnostics rows being filled.
    pub(super) rows: &'a mut (Vec<f64>, Vec<f64>),
    pub(super) dz: &'a mut [RunningShare; AXES],
    pub(super) trace: Option<&'a mut TraceWriter>,
    /// Session tick (monotonic across rig resets).
    pub(super) tick: u64,
    pub(super) dt_s: f64,
    pub(super) estop: bool,
    /// Out: per axis, the law saturated (false under the e-stop).
    pub(super) saturated: [bool; AXES],
}

impl Recorder for LiveRecorder<'_> {
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        let s = rec.sample;
        let d = rec.diagnostics;
        let (sig, dia) = (&mut self.rows.0, &mut self.rows.1);
        let (c, k) = (&self.stores.sig, &self.stores.dia);
        let est = d.estimator.as_ref();
        for i in 0..AXES {
            sig[c.y[i].0] = s.y_m[i] * 1e3;
            sig[c.r[i].0] = rec.reference_m[i] * 1e3;
            sig[c.u[i].0] = s.applied_v[i];
            sig[c.e[i].0] = est.map_or(f64::NAN, |e| e[i].prediction_error);
            dia[k.trace_p[i].0] = est.map_or(f64::NAN, |e| e[i].trace_p);
            dia[k.dead_zone[i].0] = match est {
                Some(e) => self.dz[i].push(e[i].dead_zone_active),
                None => f64::NAN,
            };
            let truth = rec.truth.as_ref();
            dia[k.force[i].0] = truth.map_or(f64::NAN, |t| t.disturbance_n[i]);
            self.saturated[i] = !self.estop && d.saturated[i];
        }
        for (j, id) in k.theta.iter().enumerate() {
            dia[id.0] = d.theta.get(j).copied().unwrap_or(f64::NAN);
        }
        let design = d.design.as_ref();
        dia[k.log_cond.0] = design
            .and_then(|x| x.condition)
            .map_or(f64::NAN, f64::log10);
        dia[k.held.0] = design.map_or(f64::NAN, |x| f64::from(u8::from(x.held)));
        dia[k.law_us.0] = rec.compute_s * 1e6;
        // The shadow twin beside a physical rig: its positions and the residual.
        for i in 0..AXES {
            let tw = rec.shadow_m.map_or(f64::NAN, |t| t[i]);
            dia[k.twin[i].0] = tw * 1e3;
            dia[k.residual[i].0] = (s.y_m[i] - tw) * 1e3;
        }
        if let Some(t) = self.trace.as_deref_mut() {
            // The trace runs on session time (monotonic across rig resets), and shows the 0 V
            // handed over while the e-stop is engaged.
            let sample = Sample {
                tick: self.tick,
                t_s: self.tick as f64 * self.dt_s,
                ..*s
            };
            let command = if self.estop {
                Command::ZERO
            } else {
                rec.command
            };
            t.record(&TickRecord {
                sample: &sample,
                command,
                ..*rec
            })?;
        }
        Ok(())
    }

    /// The rig stopped the loop: the recording gets its end row (end code, link state and
    /// `end=…` event) at the session tick that did not complete.
    fn end(&mut self, end: &RunEnd<'_>) -> Result<(), RecordError> {
        match self.trace.as_deref_mut() {
            Some(t) => t.end(end),
            None => Ok(()),
        }
    }
}
