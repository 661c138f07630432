//! The loop thread's state and its loop: drain the commands, pace, tick, publish.

use super::error::LiveError;
use super::gate::ArmGate;
use super::pacing::{Pace, Pacer, TimingWindow, WallClock};
use super::recorder::LiveRecorder;
use crate::live::channels::{RunningShare, ViewerStores};
use crate::live::command::{LoopCommand, LoopEvent, Speed};
use crate::live::rejection::{RejectionCurve, RejectionMonitor};
use crate::live::snapshot::{
    ArmWait, LiveSnapshot, LoopTiming, RttQuantiles, StopCounts, ZPlaneData,
};
use crate::live::source::Source;
use crate::live::timing::TimingHistograms;
use crate::live::tuning::Tuning;
use crate::rig::RigPose;
use crate::store::StoreWriter;
use controller::control_loop::{ControlLoop, LoopError, References};
use controller::io::{AXES, Command, RigIo, RigIoError};
use controller::law::ControlLaw;
use sim::scenario::{LawKind, LoadedScenario};
use sim::trace::TraceWriter;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often the pose and status are published [s] (about 60 Hz).
const PUBLISH_EVERY_S: f64 = 1.0 / 60.0;
/// How often the z-plane analysis runs [s] (20 Hz).
const DESIGN_EVERY_S: f64 = 0.05;
/// How long an idle (paused) loop waits for a command before publishing again.
const IDLE_WAIT: Duration = Duration::from_millis(50);
/// How long a loop held before its first exchange reads the rig between looks at the commands
/// (the window's go is seen within this).
const HOLD_STEP: Duration = Duration::from_millis(10);

/// Everything the loop thread owns.
pub(super) struct Runner {
    /// The scenario the loop runs, with the current law's section and model.
    pub(super) loaded: LoadedScenario,
    /// θ(0) for a law that needs a model when the scenario has none.
    pub(super) fallback_model: String,
    pub(super) source: Source,
    pub(super) law: Box<dyn ControlLaw>,
    pub(super) refs: References,
    pub(super) lp: ControlLoop,
    /// The settings the loop runs (shared with the snapshot).
    pub(super) tuning: Arc<Tuning>,
    /// The tick period [s].
    pub(super) dt_s: f64,
    /// Ticks since the last reset (session time = tick × dt).
    pub(super) tick: u64,
    pub(super) paused: bool,
    pub(super) speed: Speed,
    pub(super) estop: bool,
    pub(super) steps_left: u64,
    pub(super) recording: Option<TraceWriter>,
    pub(super) stores: ViewerStores,
    pub(super) sig_w: StoreWriter,
    pub(super) diag_w: StoreWriter,
    pub(super) rows: (Vec<f64>, Vec<f64>),
    pub(super) dz: [RunningShare; AXES],
    pub(super) pose: RigPose,
    pub(super) clock: WallClock,
    pub(super) pacer: Pacer,
    pub(super) window: TimingWindow,
    pub(super) timing: LoopTiming,
    /// The law's compute, the host's answer and the round trip since the last reset and since
    /// the Timing panel's window reset [µs] (the last two: physical rigs).
    pub(super) hist: TimingHistograms,
    /// Why the loop stopped, counted since it started.
    pub(super) stops: StopCounts,
    /// The last publish found the snapshot's lock busy (the UI held it): retry at the next tick.
    pub(super) publish_skipped: bool,
    /// Publishes skipped because the UI held the lock, since the loop started.
    pub(super) publish_contended: u64,
    /// The timing window the round-trip quantiles were last computed in.
    pub(super) rtt_quantiles_window: Option<u64>,
    /// The Timing panel's view, rebuilt once per timing window.
    pub(super) timing_view: Option<Arc<crate::live::timing::TimingView>>,
    pub(super) last_publish: Instant,
    pub(super) last_design: Option<Instant>,
    pub(super) design_dirty: bool,
    pub(super) zplane: Option<Arc<ZPlaneData>>,
    /// The loop stopped on this error (paused until reset).
    pub(super) stopped: Option<String>,
    /// The hold of the first exchange until the window has started (serial rigs in the viewer).
    pub(super) arm_gate: Option<ArmGate>,
    /// The end of the hold was reported to the UI.
    pub(super) arm_announced: bool,
    /// The rejection's live figures and the law-off twin (laws with `[law.rejection]`; built
    /// at their first tick, dropped when the law or the plant starts over).
    pub(super) rejection: Option<RejectionMonitor>,
    /// The last analysis of the design with the tones' model.
    pub(super) rejection_curve: Option<Arc<RejectionCurve>>,
    pub(super) shared: Arc<Mutex<LiveSnapshot>>,
    pub(super) events: Sender<LoopEvent>,
}

/// What the loop does after a command: go on, or end the thread.
enum Flow {
    Continue,
    Shutdown,
}

impl Runner {
    /// The loop, until [`LoopCommand::Shutdown`] or the UI's side of the channel is gone.
    pub(super) fn run(mut self, rx: Receiver<LoopCommand>) {
        // A physical (or emulated) rig is the clock master and its watchdog counts single late
        // ticks: the loop that answers it runs at SCHED_FIFO where allowed. A simulated loop
        // paces itself and may run as fast as possible, so it stays at normal priority (at
        // real-time priority it would starve the UI on a small machine).
        let _rt = self.source.is_physical().then(|| {
            controller::realtime::RealtimeScope::enter(
                "the viewer's loop thread",
                controller::realtime::DEFAULT_PRIORITY,
            )
        });
        loop {
            loop {
                match rx.try_recv() {
                    Ok(c) => {
                        if let Flow::Shutdown = self.handle(c) {
                            return self.shutdown();
                        }
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => return self.shutdown(),
                }
            }
            // Held before the first exchange (the rig not armed yet): read and drop what it sends.
            if self.stopped.is_none() && self.hold_first_exchange() {
                continue;
            }
            // A physical rig keeps being answered while paused (with 0 V): silence would trip its
            // watchdog and latch a fault.
            let physical = self.source.is_physical();
            let ticking =
                self.stopped.is_none() && (!self.paused || self.steps_left > 0 || physical);
            if !ticking {
                self.pacer.reanchor();
                self.idle_publish();
                if let Flow::Shutdown = self.wait_for_command(&rx, IDLE_WAIT) {
                    return self.shutdown();
                }
                continue;
            }
            if self.steps_left == 0
                && !physical
                && let Some(factor) = self.speed.factor()
            {
                match self
                    .pacer
                    .pace(self.tick, self.dt_s / factor, Instant::now())
                {
                    Pace::Wait(d) => {
                        self.maybe_publish();
                        if let Flow::Shutdown = self.wait_for_command(&rx, d) {
                            return self.shutdown();
                        }
                        continue;
                    }
                    Pace::Go { late } => {
                        if late {
                            self.timing.host_late_ticks += 1;
                        }
                    }
                }
            }
            self.tick_once();
            if self.steps_left > 0 {
                self.steps_left -= 1;
                if self.steps_left == 0 {
                    self.design_dirty = true;
                    // A finished step shows the present, the tones' curve too: not the last one
                    // the once-a-second limit let through, whose age depended on the wall clock.
                    self.rejection_curve = None;
                    self.update_zplane();
                    self.publish();
                    self.send(LoopEvent::Stepped { tick: self.tick });
                }
            }
            self.maybe_publish();
        }
    }

    /// Waits up to `timeout` for a command and applies it.
    fn wait_for_command(&mut self, rx: &Receiver<LoopCommand>, timeout: Duration) -> Flow {
        match rx.recv_timeout(timeout) {
            Ok(c) => self.handle(c),
            Err(RecvTimeoutError::Timeout) => Flow::Continue,
            Err(RecvTimeoutError::Disconnected) => Flow::Shutdown,
        }
    }

    pub(super) fn send(&self, e: LoopEvent) {
        // The UI may have gone; the loop just carries on until told to stop.
        let _ = self.events.send(e);
    }

    fn shutdown(&mut self) {
        self.stop_recording();
        self.sig_w.flush();
        self.diag_w.flush();
    }

    fn tick_once(&mut self) {
        let started = Instant::now();
        let saturated;
        let result = {
            let mut rec = LiveRecorder {
                stores: &self.stores,
                rows: &mut self.rows,
                dz: &mut self.dz,
                trace: self.recording.as_mut(),
                tick: self.tick,
                dt_s: self.dt_s,
                estop: self.estop,
                saturated: [false; AXES],
            };
            let r = self.lp.step(
                &mut self.source,
                &mut *self.law,
                &mut self.refs,
                &mut rec,
                &mut self.clock,
            );
            saturated = rec.saturated;
            r
        };
        if self.estop || (self.paused && self.source.is_physical()) {
            // Zero volts from the next tick on, whatever the law computed (a paused physical rig
            // is held at 0 V too).
            self.lp.set_pending_command(Command::ZERO);
        }
        match result {
            Ok(_) => {
                self.pose = self.source.pose(saturated);
                let t_s = self.tick as f64 * self.dt_s;
                let tick_s = started.elapsed().as_secs_f64();
                self.rows.1[self.stores.dia.tick_us.0] = tick_s * 1e6;
                // Rows are in session-time order with the store's own lengths: pushes cannot fail.
                // The writers never block (try_write, pending rows otherwise); their time per
                // tick is measured, the worst kept.
                let store_started = Instant::now();
                let _ = self.sig_w.push(t_s, &self.rows.0);
                let _ = self.diag_w.push(t_s, &self.rows.1);
                let store_us = store_started.elapsed().as_secs_f64() * 1e6;
                self.timing.store_max_us = self.timing.store_max_us.max(store_us);
                self.tick += 1;
                let law_us = self.rows.1[self.stores.dia.law_us.0];
                self.window.add(tick_s, law_us * 1e-6);
                let link = RigIo::link(&self.source);
                self.hist.record(
                    law_us,
                    link.and_then(|l| l.answer_us),
                    link.and_then(|l| l.rtt_us),
                );
                if let Some(link) = link {
                    if let Some(rtt_us) = link.rtt_us {
                        self.window.add_rtt(rtt_us, self.dt_s);
                    }
                    // Over the serial path the bridge counts the samples the host answered
                    // late: shown at the next publish (the status line says so at once).
                    self.timing.host_late_ticks = link.host_late_ticks;
                }
                self.design_dirty = true;
                self.watch_rejection();
            }
            Err(e) => self.stop_on(e),
        }
    }

    /// Feeds the rejection's live figures one tick (laws with `[law.rejection]`): on a simulated
    /// plant the law-off twin is built at the first such tick, with the plant's disturbances.
    fn watch_rejection(&mut self) {
        let Some(diag) = self.law.diagnostics().rejection else {
            self.rejection = None;
            self.rejection_curve = None;
            return;
        };
        if self.rejection.is_none() {
            let twin = match &self.source {
                Source::Sim(_) => {
                    let mut cfg = self.loaded.scenario.plant.clone();
                    cfg.disturbance.m1 = self.tuning.disturbance[0];
                    cfg.disturbance.m2 = self.tuning.disturbance[1];
                    cfg.build_with_model(&self.loaded.params, self.loaded.plant_model.clone())
                        .ok()
                }
                Source::Serial(_) => None,
            };
            self.rejection = Some(RejectionMonitor::new(twin));
        }
        let truth = self.source.true_state();
        if let Some(m) = &mut self.rejection {
            m.tick(self.dt_s, &diag, truth.as_ref());
        }
    }

    /// Before the first exchange of a held loop ([`ArmGate`]): reads the rig (and drops what it
    /// sends) for up to [`HOLD_STEP`] and publishes. False once the hold is over (the window's
    /// go, or its timeout), and for a loop that is not held.
    fn hold_first_exchange(&mut self) -> bool {
        let now = Instant::now();
        let Some(gate) = self.arm_gate.as_mut() else {
            return false;
        };
        if !gate.holds(now) {
            if let ArmWait::Released {
                waited_s,
                by_window,
            } = gate.state(now)
                && !std::mem::replace(&mut self.arm_announced, true)
            {
                self.announce_release(waited_s, by_window);
            }
            return false;
        }
        let wait = gate.wait(now, HOLD_STEP);
        self.maybe_publish();
        if let Err(source) = self.source.idle(wait) {
            self.stop_on(LoopError::Rig { tick: 0, source });
        }
        true
    }

    /// Tells the UI the hold is over (once).
    fn announce_release(&mut self, waited_s: f64, by_window: bool) {
        self.arm_announced = true;
        let why = if by_window {
            "the window has started"
        } else {
            "the window did not start in time"
        };
        self.send(LoopEvent::Applied(format!(
            "arming the rig: {why} (held {waited_s:.1} s)"
        )));
    }

    /// Stops the loop on `e`: counted, paused until a reset, reported.
    fn stop_on(&mut self, e: LoopError) {
        self.count_stop(&e);
        let msg = match &e {
            LoopError::Rig { source, .. } => format!("the rig stopped the loop: {source}"),
            LoopError::Record { source, .. } => {
                self.recording = None;
                format!("recording failed, stopped: {source}")
            }
        };
        self.stopped = Some(msg.clone());
        self.paused = true;
        self.steps_left = 0;
        self.publish();
        self.send(LoopEvent::Stopped(msg));
    }

    /// Counts a stop by its cause.
    fn count_stop(&mut self, e: &LoopError) {
        let c = &mut self.stops;
        match e {
            LoopError::Rig { source, .. } => match source {
                RigIoError::LinkStale { .. } => c.link_stale += 1,
                RigIoError::Fault { code, .. } if *code == controller::bridge::fault::WATCHDOG => {
                    c.rig_watchdog += 1;
                }
                RigIoError::Fault { .. } => c.rig_other_fault += 1,
                RigIoError::Disconnected(_) => c.disconnected += 1,
                _ => c.other += 1,
            },
            LoopError::Record { .. } => c.other += 1,
        }
    }

    /// The session's round-trip quantiles (`None` before the first measured round trip).
    fn rtt_quantiles(&self) -> Option<RttQuantiles> {
        let rtt = self.hist.run_rtt();
        (rtt.count() > 0).then(|| RttQuantiles {
            p50_us: rtt.quantile_us(0.5) as f64,
            p99_us: rtt.quantile_us(0.99) as f64,
            max_us: rtt.max_us() as f64,
            count: rtt.count(),
        })
    }

    /// The Timing panel's histograms as they are now.
    fn timing_view_now(&self) -> crate::live::timing::TimingView {
        let physical = self.source.is_physical();
        let watchdog_us = RigIo::link(&self.source).map(|l| l.watchdog_us);
        self.hist
            .view(physical, self.source.deadline_counters(), watchdog_us)
    }

    fn maybe_publish(&mut self) {
        let now = Instant::now();
        if !self.publish_skipped && (now - self.last_publish).as_secs_f64() < PUBLISH_EVERY_S {
            return;
        }
        self.window.update(&mut self.timing, self.dt_s, now);
        if self
            .last_design
            .is_none_or(|t| (now - t).as_secs_f64() >= DESIGN_EVERY_S)
        {
            self.update_zplane();
        }
        self.publish();
    }

    fn idle_publish(&mut self) {
        self.window
            .update(&mut self.timing, self.dt_s, Instant::now());
        if self.design_dirty {
            self.update_zplane();
        }
        self.publish();
    }

    /// The z-plane analysis of the law as it is now (a few tens of µs: never per tick).
    pub(super) fn update_zplane(&mut self) {
        self.last_design = Some(Instant::now());
        if !self.design_dirty {
            return;
        }
        self.design_dirty = false;
        let t_s = self.tick as f64 * self.dt_s;
        self.zplane = self.law.design_report().map(|r| {
            Arc::new(
                ZPlaneData::from_report(t_s, &r, self.law.diagnostics().design.as_ref())
                    .with_theta(self.law.diagnostics().theta.clone()),
            )
        });
        // The design with the tones' model, for the frequency panel: once a second of session
        // time at most (an analysis over the grid takes about a millisecond).
        if self.rejection.is_some()
            && self
                .rejection_curve
                .as_ref()
                .is_none_or(|c| t_s - c.t_s >= 1.0 || t_s < c.t_s)
        {
            let grid = controller::freq::log_grid(0.5, controller::io::RATE_HZ, 40);
            self.rejection_curve = match self.law.rejection_analysis(&grid) {
                Some(Ok(a)) => Some(Arc::new(RejectionCurve::new(t_s, &a))),
                _ => None,
            };
        }
    }

    pub(super) fn publish(&mut self) {
        self.last_publish = Instant::now();
        // The quantiles walk the histograms' 3000 bins: once per timing window (2 Hz), not at
        // every publish (60 Hz) of the loop thread. The Timing panel's view is built then too
        // (six histograms, tens of µs, after the tick's command is on the wire).
        if self.rtt_quantiles_window != Some(self.timing.windows) {
            self.rtt_quantiles_window = Some(self.timing.windows);
            self.timing.rtt_session_us = self.rtt_quantiles();
            self.timing_view = Some(Arc::new(self.timing_view_now()));
        }
        self.timing.publish_skips = self.publish_contended;
        let snap = LiveSnapshot {
            tick: self.tick,
            t_s: self.tick as f64 * self.dt_s,
            pose: self.pose,
            paused: self.paused,
            speed: self.speed,
            estop: self.estop,
            law_name: self.law.name(),
            tuning: Some(self.tuning.clone()),
            zplane: self.zplane.clone(),
            timing: self.timing,
            link: self.source.link(),
            recording: self
                .recording
                .as_ref()
                .map(|r| (r.path().to_path_buf(), r.rows())),
            stopped: self.stopped.clone(),
            rail_v: self.tuning.law.u_max_v(),
            stops: self.stops,
            arm_wait: self
                .arm_gate
                .map_or(ArmWait::NotHeld, |g| g.state(Instant::now())),
            rejection: self.rejection.as_ref().map(RejectionMonitor::view),
            rejection_curve: self.rejection_curve.clone(),
            timing_view: self.timing_view.clone(),
        };
        // Never wait for the UI: it may hold the lock while the OS runs something else (a
        // rasteriser's threads), and a real-time loop blocked on it would miss the rig's deadline
        // (no priority inheritance). A busy lock skips this publish; the next tick tries again.
        match self.shared.try_lock() {
            Ok(mut s) => {
                *s = snap;
                self.publish_skipped = false;
            }
            Err(std::sync::TryLockError::Poisoned(p)) => {
                *p.into_inner() = snap;
                self.publish_skipped = false;
            }
            Err(std::sync::TryLockError::WouldBlock) => {
                self.publish_skipped = true;
                self.publish_contended += 1;
            }
        }
    }

    /// The label of the running law's kind.
    fn law_label(&self) -> &'static str {
        LawKind::of(&self.tuning.law).label()
    }

    /// Applies one command and reports how it went.
    fn handle(&mut self, c: LoopCommand) -> Flow {
        self.design_dirty = true;
        let reply = |r: Result<String, LiveError>| match r {
            Ok(s) => LoopEvent::Applied(s),
            Err(e) => LoopEvent::Rejected(e.to_string()),
        };
        match c {
            LoopCommand::Shutdown => return Flow::Shutdown,
            LoopCommand::WindowStarted => {
                let now = Instant::now();
                if let Some(g) = self.arm_gate.as_mut()
                    && !self.arm_announced
                {
                    g.window_started(now);
                    if let ArmWait::Released {
                        waited_s,
                        by_window,
                    } = g.state(now)
                    {
                        self.announce_release(waited_s, by_window);
                    }
                }
            }
            LoopCommand::SetParam { key, value } => {
                let r = self
                    .set_param(key, &value)
                    .map(|label| format!("{label} set"));
                self.send(reply(r));
            }
            LoopCommand::SetLaw(section) => {
                let r = self
                    .set_law(section)
                    .map(|()| format!("law: {}", self.law_label()));
                self.send(reply(r));
            }
            LoopCommand::ResetTimingWindow => {
                let t_s = self.tick as f64 * self.dt_s;
                self.hist.reset_window(t_s, self.source.deadline_counters());
                // Shown at the next publish, not half a second later.
                self.timing_view = Some(Arc::new(self.timing_view_now()));
                self.send(LoopEvent::Applied(format!(
                    "timing window reset at t = {t_s:.2} s"
                )));
            }
            LoopCommand::SetReference { axis, signal } => {
                let r = self
                    .set_reference(axis, signal)
                    .map(|()| format!("M{} reference set", axis + 1));
                self.send(reply(r));
            }
            LoopCommand::SetDisturbance { axis, disturbance } => {
                let r = self
                    .set_disturbance(axis, disturbance)
                    .map(|()| format!("M{} disturbance set", axis.min(AXES - 1) + 1));
                self.send(reply(r));
            }
            LoopCommand::Pause(p) => {
                self.paused = p;
                self.pacer.reanchor();
            }
            LoopCommand::Step(n) => {
                self.paused = true;
                self.pacer.reanchor();
                if self.stopped.is_some() {
                    self.send(LoopEvent::Stopped(self.stopped.clone().unwrap_or_default()));
                } else if n == 0 {
                    self.send(LoopEvent::Stepped { tick: self.tick });
                } else {
                    self.steps_left += n;
                }
            }
            LoopCommand::SetSpeed(s) => {
                self.speed = s;
                self.pacer.reanchor();
            }
            LoopCommand::Reset if self.arm_gate.is_some_and(|mut g| g.holds(Instant::now())) => {
                // A serial rig's reset re-arms it at once, and nothing would answer it until the
                // hold ends: there is nothing to reset before the first tick anyway.
                self.send(LoopEvent::Rejected(
                    "reset: the rig is not armed yet (waiting for the window)".into(),
                ));
            }
            LoopCommand::Reset => {
                let r = self.reset().map(|()| "reset: t = 0".to_string());
                self.send(reply(r));
            }
            LoopCommand::ResetRig => {
                let r = self
                    .source
                    .reset_rig()
                    .map(|()| "rig back at rest".to_string())
                    .map_err(Into::into);
                if r.is_ok() {
                    self.note("reset=rig");
                    // The twin starts over with the plant.
                    self.rejection = None;
                }
                self.send(reply(r));
            }
            LoopCommand::ResetEstimator => {
                let r = if self.law.restart_estimator() {
                    self.note("reset=estimator");
                    Ok("estimator restarted from θ(0)".to_string())
                } else {
                    Err(LiveError::NoEstimator(self.law_label()))
                };
                self.send(reply(r));
            }
            LoopCommand::EStop(on) => {
                self.estop = on;
                self.note(if on { "estop=on" } else { "estop=off" });
                if on {
                    self.lp.set_pending_command(Command::ZERO);
                }
                self.send(LoopEvent::Applied(
                    if on {
                        "E-STOP engaged: 0 V"
                    } else {
                        "e-stop released"
                    }
                    .into(),
                ));
            }
            LoopCommand::StartRecording(path) => match self.start_recording(&path) {
                Ok(()) => self.send(LoopEvent::RecordingStarted(path)),
                Err(e) => self.send(LoopEvent::Rejected(e.to_string())),
            },
            LoopCommand::StopRecording => self.stop_recording(),
            LoopCommand::SaveScenario(path) => match self.save_scenario(&path) {
                Ok(()) => self.send(LoopEvent::Saved(path)),
                Err(e) => self.send(LoopEvent::Rejected(e.to_string())),
            },
        }
        self.publish();
        Flow::Continue
    }
}
