//! The loop thread: it owns the rig source, the law, the references and the recorder, paces
//! virtual time against the wall clock, applies [`LoopCommand`]s between ticks, fills the stores
//! and publishes a [`LiveSnapshot`].
//!
//! One iteration: drain the commands; if running, wait for the tick's due time (waking for any
//! command that arrives meanwhile); tick ([`ControlLoop::step`] with a recorder that fills the
//! store rows and, when recording, the trace file); publish the pose and status about 60 times a
//! second and the z-plane analysis about 20 times a second (never every tick).

use super::channels::{DEAD_ZONE_WINDOW_TICKS, RunningShare, ViewerStores};
use super::command::{Commands, LawParam, LoopCommand, LoopEvent, Speed};
use super::snapshot::{LiveSnapshot, LoopTiming, ZPlaneData};
use super::source::Source;
use super::tuning::{LawKind, Tuning, rail_v};
use crate::rig::RigPose;
use crate::store::StoreWriter;
use controller::arx::ArxModel;
use controller::control_loop::{Clock, ControlLoop, LoopError, Recorder, References, TickRecord};
use controller::design::{AxisPoles, DEFAULT_CONDITION_LIMIT, DesignSpec};
use controller::io::{AXES, Command, RigIo, Sample};
use controller::law::{ControlLaw, FixedRst, OpenLoop, Pid, SelfTuning};
use sim::scenario::{LawSection, LoadedScenario, PerAxis, Scenario};
use sim::trace::{TraceLayout, TraceWriter};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the pose and status are published [s] (about 60 Hz).
const PUBLISH_EVERY_S: f64 = 1.0 / 60.0;
/// How often the z-plane analysis runs [s] (20 Hz).
const DESIGN_EVERY_S: f64 = 0.05;
/// Timing statistics window [s].
const TIMING_WINDOW_S: f64 = 0.5;
/// When the loop falls this far behind its schedule it stops catching up and re-anchors [s].
const GIVE_UP_CATCHING_UP_S: f64 = 0.2;

/// Errors starting the loop.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The plant could not be built.
    #[error("plant: {0}")]
    Plant(String),
    /// The law or the references could not be built.
    #[error("{0}")]
    Scenario(String),
    /// The scenario drives a serial rig, which the viewer cannot reach yet.
    #[error(
        "this scenario drives a serial rig ([serial] port = {0}); the viewer's serial source is \
         not connected yet: remove [serial] to view the simulated twin"
    )]
    Serial(String),
    /// The thread could not be spawned.
    #[error("could not start the loop thread: {0}")]
    Thread(String),
}

/// What the loop thread starts from.
#[derive(Debug)]
pub struct LoopConfig {
    /// The scenario (its path should be absolute so that saved scenarios have absolute paths).
    pub loaded: LoadedScenario,
    /// θ(0) used when switching to a law that needs a model while the scenario has none
    /// (e.g. the paper rig's identified model). Default `builtin:table1`.
    pub fallback_model: String,
    /// Start paused. Default false.
    pub start_paused: bool,
    /// Pacing. Default 1×.
    pub speed: Speed,
    /// Depth of the signals store [s]. Default one hour.
    pub signals_history_s: f64,
    /// Depth of the diagnostics store [s]. Default ten minutes.
    pub diag_history_s: f64,
    /// Drive a physical rig (or the emulator) instead of the simulated plant; the scenario's
    /// `[plant]` then runs as its shadow twin. Default none.
    pub serial: Option<super::source::SerialConnection>,
}

impl LoopConfig {
    /// The defaults for a scenario.
    pub fn new(loaded: LoadedScenario) -> Self {
        Self {
            loaded,
            fallback_model: "builtin:table1".into(),
            start_paused: false,
            speed: Speed::RealTime,
            signals_history_s: super::channels::SIGNALS_HISTORY_S,
            diag_history_s: super::channels::DIAGNOSTICS_HISTORY_S,
            serial: None,
        }
    }
}

/// The UI's handle on the loop thread: commands in, events and a snapshot out, the stores to read.
/// Dropping it stops the thread (and closes a recording).
pub struct LoopHandle {
    commands: Commands,
    events: Receiver<LoopEvent>,
    shared: Arc<Mutex<LiveSnapshot>>,
    stores: ViewerStores,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for LoopHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopHandle").finish_non_exhaustive()
    }
}

impl LoopHandle {
    /// Builds the plant, the law and the references (errors are reported here, before any
    /// thread starts) and starts the loop thread.
    pub fn spawn(cfg: LoopConfig) -> Result<Self, StartError> {
        let loaded = cfg.loaded;
        let plant = loaded
            .scenario
            .plant
            .build_with_model(&loaded.params, loaded.plant_model.clone())
            .map_err(|e| StartError::Plant(e.to_string()))?;
        let source = match cfg.serial {
            Some(conn) => Source::serial(conn, plant),
            None => {
                if let Some(s) = &loaded.scenario.serial {
                    return Err(StartError::Serial(s.port.clone()));
                }
                Source::Sim(plant)
            }
        };
        let dt_s = source.dt_s();
        let law = loaded
            .build_law(dt_s)
            .map_err(|e| StartError::Scenario(e.to_string()))?;
        let tuning = Tuning::from_scenario(&loaded.scenario);
        let refs = References::new(&tuning.reference, dt_s)
            .map_err(|e| StartError::Scenario(format!("reference: {e}")))?;
        let shape = loaded
            .model
            .as_ref()
            .or(load_model(&loaded, &cfg.fallback_model).ok().as_ref())
            .map_or((2, 2, 2), |m| (m.outputs(), m.na(), m.nb()));
        let stores = ViewerStores::new(shape, cfg.signals_history_s, cfg.diag_history_s);
        let (commands, rx) = Commands::channel();
        let (events_tx, events) = mpsc::channel();
        let shared = Arc::new(Mutex::new(LiveSnapshot::default()));
        let rows = stores.empty_rows();
        let now = Instant::now();
        let mut runner = Runner {
            sig_w: stores.signals.writer(),
            diag_w: stores.diag.writer(),
            stores: stores.clone(),
            rows,
            dz: [
                RunningShare::new(DEAD_ZONE_WINDOW_TICKS),
                RunningShare::new(DEAD_ZONE_WINDOW_TICKS),
            ],
            fallback_model: cfg.fallback_model,
            pose: source.pose([false; AXES]),
            source,
            law,
            refs,
            lp: ControlLoop::new(),
            tuning: Arc::new(tuning),
            loaded,
            dt_s,
            tick: 0,
            paused: cfg.start_paused,
            speed: cfg.speed,
            estop: false,
            steps_left: 0,
            recording: None,
            clock: WallClock(now),
            anchor: None,
            window: TimingWindow::new(now),
            timing: LoopTiming::default(),
            last_publish: now,
            last_design: None,
            design_dirty: true,
            zplane: None,
            stopped: None,
            shared: shared.clone(),
            events: events_tx,
        };
        runner.update_zplane();
        runner.publish();
        let thread = std::thread::Builder::new()
            .name("rig loop".into())
            .spawn(move || runner.run(rx))
            .map_err(|e| StartError::Thread(e.to_string()))?;
        Ok(LoopHandle {
            commands,
            events,
            shared,
            stores,
            thread: Some(thread),
        })
    }

    /// A sender of commands (clone it into the panels).
    pub fn commands(&self) -> Commands {
        self.commands.clone()
    }

    /// The stores the loop fills.
    pub fn stores(&self) -> &ViewerStores {
        &self.stores
    }

    /// A copy of the latest snapshot.
    pub fn snapshot(&self) -> LiveSnapshot {
        self.shared.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// The next event, if one is waiting.
    pub fn try_event(&self) -> Option<LoopEvent> {
        self.events.try_recv().ok()
    }

    /// Waits up to `timeout` for the next event.
    pub fn wait_event(&self, timeout: Duration) -> Option<LoopEvent> {
        self.events.recv_timeout(timeout).ok()
    }

    /// Runs `n` ticks (pausing the loop first) and waits for them, up to `timeout`. Returns the
    /// tick count after them; the other events that arrive meanwhile are returned too.
    pub fn step_blocking(
        &self,
        n: u64,
        timeout: Duration,
    ) -> Result<(u64, Vec<LoopEvent>), String> {
        self.commands.send(LoopCommand::Pause(true));
        if !self.commands.send(LoopCommand::Step(n)) {
            return Err("the loop thread has stopped".into());
        }
        let until = Instant::now() + timeout;
        let mut others = Vec::new();
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.events.recv_timeout(left) {
                Ok(LoopEvent::Stepped { tick }) => return Ok((tick, others)),
                Ok(LoopEvent::Stopped(e)) => return Err(e),
                Ok(e) => others.push(e),
                Err(_) => return Err(format!("{n} ticks did not finish within {timeout:?}")),
            }
        }
    }
}

impl Drop for LoopHandle {
    fn drop(&mut self) {
        self.commands.send(LoopCommand::Shutdown);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Reads a model named in a scenario: `builtin:table1` or a path relative to the scenario.
pub fn load_model(loaded: &LoadedScenario, name: &str) -> Result<ArxModel, String> {
    if name == "builtin:table1" {
        return ArxModel::from_toml_str(sim::scenario::TABLE1_TOML, "builtin:table1")
            .map_err(|e| e.to_string());
    }
    ArxModel::from_toml_file(&loaded.resolve(name)).map_err(|e| e.to_string())
}

/// The design specification of a pole-placement law section at period `dt_s`.
pub fn design_spec(law: &LawSection, dt_s: f64) -> Option<DesignSpec> {
    let (zeta, wn, d, limit) = match law {
        LawSection::FixedRst {
            zeta,
            wn_rad_per_s,
            d,
            ..
        } => (zeta, wn_rad_per_s, *d, DEFAULT_CONDITION_LIMIT),
        LawSection::SelfTuning {
            zeta,
            wn_rad_per_s,
            d,
            condition_limit,
            ..
        } => (zeta, wn_rad_per_s, *d, *condition_limit),
        _ => return None,
    };
    let pole = |z: &PerAxis, w: &PerAxis, i: usize| AxisPoles {
        zeta: z.get(i),
        wn_rad_per_s: w.get(i),
    };
    Some(DesignSpec {
        poles: (0..AXES).map(|i| pole(zeta, wn, i)).collect(),
        d,
        dt_s,
        condition_limit: limit,
    })
}

/// Measures the law's compute time on the wall clock (live runs only; `rig run` uses `NoClock`).
struct WallClock(Instant);

impl Clock for WallClock {
    fn now_s(&mut self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// Accumulates tick timing over [`TIMING_WINDOW_S`].
struct TimingWindow {
    start: Instant,
    ticks: u64,
    tick_s: f64,
    tick_max_s: f64,
    law_s: f64,
}

impl TimingWindow {
    fn new(now: Instant) -> Self {
        Self {
            start: now,
            ticks: 0,
            tick_s: 0.0,
            tick_max_s: 0.0,
            law_s: 0.0,
        }
    }
}

/// The recorder handed to [`ControlLoop::step`]: store rows, the trace file, the pose flags.
struct LiveRecorder<'a> {
    stores: &'a ViewerStores,
    rows: &'a mut (Vec<f64>, Vec<f64>),
    dz: &'a mut [RunningShare; AXES],
    trace: Option<&'a mut TraceWriter>,
    tick: u64,
    dt_s: f64,
    estop: bool,
    saturated: [bool; AXES],
}

impl Recorder for LiveRecorder<'_> {
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), String> {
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
}

struct Runner {
    loaded: LoadedScenario,
    fallback_model: String,
    source: Source,
    law: Box<dyn ControlLaw>,
    refs: References,
    lp: ControlLoop,
    tuning: Arc<Tuning>,
    dt_s: f64,
    /// Ticks since the last reset (session time = tick × dt).
    tick: u64,
    paused: bool,
    speed: Speed,
    estop: bool,
    steps_left: u64,
    recording: Option<TraceWriter>,
    stores: ViewerStores,
    sig_w: StoreWriter,
    diag_w: StoreWriter,
    rows: (Vec<f64>, Vec<f64>),
    dz: [RunningShare; AXES],
    pose: RigPose,
    clock: WallClock,
    /// Pacing origin: (wall instant, tick) of the last (re)start.
    anchor: Option<(Instant, u64)>,
    window: TimingWindow,
    timing: LoopTiming,
    last_publish: Instant,
    last_design: Option<Instant>,
    design_dirty: bool,
    zplane: Option<Arc<ZPlaneData>>,
    stopped: Option<String>,
    shared: Arc<Mutex<LiveSnapshot>>,
    events: Sender<LoopEvent>,
}

impl Runner {
    fn run(mut self, rx: Receiver<LoopCommand>) {
        loop {
            loop {
                match rx.try_recv() {
                    Ok(c) => {
                        if !self.handle(c) {
                            return self.shutdown();
                        }
                    }
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => return self.shutdown(),
                }
            }
            // A physical rig keeps being answered while paused (with 0 V): silence would trip its
            // watchdog and latch a fault.
            let physical = self.source.is_physical();
            let ticking =
                self.stopped.is_none() && (!self.paused || self.steps_left > 0 || physical);
            if !ticking {
                self.anchor = None;
                self.idle_publish();
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(c) => {
                        if !self.handle(c) {
                            return self.shutdown();
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return self.shutdown(),
                }
                continue;
            }
            if self.steps_left == 0
                && !physical
                && let Some(factor) = self.speed.factor()
            {
                let now = Instant::now();
                let (t0, k0) = *self.anchor.get_or_insert((now, self.tick));
                let period_s = self.dt_s / factor;
                let due = t0 + Duration::from_secs_f64((self.tick - k0) as f64 * period_s);
                if due > now {
                    self.maybe_publish();
                    match rx.recv_timeout(due - now) {
                        Ok(c) => {
                            if !self.handle(c) {
                                return self.shutdown();
                            }
                        }
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => return self.shutdown(),
                    }
                    continue;
                }
                let late_s = (now - due).as_secs_f64();
                if late_s > period_s {
                    self.timing.missed_deadlines += 1;
                }
                if late_s > GIVE_UP_CATCHING_UP_S {
                    self.anchor = Some((now, self.tick));
                }
            }
            self.tick_once();
            if self.steps_left > 0 {
                self.steps_left -= 1;
                if self.steps_left == 0 {
                    self.design_dirty = true;
                    self.update_zplane();
                    self.publish();
                    self.send(LoopEvent::Stepped { tick: self.tick });
                }
            }
            self.maybe_publish();
        }
    }

    fn send(&self, e: LoopEvent) {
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
                let _ = self.sig_w.push(t_s, &self.rows.0);
                let _ = self.diag_w.push(t_s, &self.rows.1);
                self.tick += 1;
                let w = &mut self.window;
                w.ticks += 1;
                w.tick_s += tick_s;
                w.tick_max_s = w.tick_max_s.max(tick_s);
                w.law_s += self.rows.1[self.stores.dia.law_us.0] * 1e-6;
                self.design_dirty = true;
            }
            Err(e) => {
                let msg = match &e {
                    LoopError::Rig { source, .. } => format!("the rig stopped the loop: {source}"),
                    LoopError::Record { message, .. } => {
                        self.recording = None;
                        format!("recording failed, stopped: {message}")
                    }
                };
                self.stopped = Some(msg.clone());
                self.paused = true;
                self.steps_left = 0;
                self.publish();
                self.send(LoopEvent::Stopped(msg));
            }
        }
    }

    fn update_timing(&mut self, now: Instant) {
        let elapsed = (now - self.window.start).as_secs_f64();
        if elapsed < TIMING_WINDOW_S {
            return;
        }
        let w = &self.window;
        let n = w.ticks.max(1) as f64;
        self.timing.real_time_factor = w.ticks as f64 * self.dt_s / elapsed;
        if w.ticks > 0 {
            self.timing.tick_us = w.tick_s / n * 1e6;
            self.timing.tick_max_us = w.tick_max_s * 1e6;
            self.timing.law_us = w.law_s / n * 1e6;
        }
        self.window = TimingWindow::new(now);
    }

    fn maybe_publish(&mut self) {
        let now = Instant::now();
        if (now - self.last_publish).as_secs_f64() < PUBLISH_EVERY_S {
            return;
        }
        self.update_timing(now);
        if self
            .last_design
            .is_none_or(|t| (now - t).as_secs_f64() >= DESIGN_EVERY_S)
        {
            self.update_zplane();
        }
        self.publish();
    }

    fn idle_publish(&mut self) {
        let now = Instant::now();
        self.update_timing(now);
        if self.design_dirty {
            self.update_zplane();
        }
        self.publish();
    }

    /// The z-plane analysis of the law as it is now (a few tens of µs: never per tick).
    fn update_zplane(&mut self) {
        self.last_design = Some(Instant::now());
        if !self.design_dirty {
            return;
        }
        self.design_dirty = false;
        let t_s = self.tick as f64 * self.dt_s;
        self.zplane = self.law.design_report().map(|r| {
            Arc::new(ZPlaneData::from_report(
                t_s,
                &r,
                self.law.diagnostics().design.as_ref(),
            ))
        });
    }

    fn publish(&mut self) {
        self.last_publish = Instant::now();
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
            rail_v: rail_v(&self.tuning.law),
        };
        if let Ok(mut s) = self.shared.lock() {
            *s = snap;
        }
    }

    /// Applies one command; false ends the thread.
    fn handle(&mut self, c: LoopCommand) -> bool {
        self.design_dirty = true;
        match c {
            LoopCommand::Shutdown => return false,
            LoopCommand::SetParam(p) => match self.set_param(&p) {
                Ok(()) => self.send(LoopEvent::Applied(format!("{} set", p.name()))),
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
            LoopCommand::SetLaw(section) => match self.set_law(section) {
                Ok(()) => self.send(LoopEvent::Applied(format!(
                    "law: {}",
                    LawKind::of(&self.tuning.law).label()
                ))),
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
            LoopCommand::SetReference { axis, signal } => {
                let r = signal
                    .validate(self.dt_s)
                    .map_err(|e| e.to_string())
                    .and_then(|()| {
                        self.refs
                            .set(axis.min(AXES - 1), &signal, self.dt_s)
                            .map_err(|e| e.to_string())
                    });
                match r {
                    Ok(()) => {
                        Arc::make_mut(&mut self.tuning).reference[axis.min(AXES - 1)] = signal;
                        self.send(LoopEvent::Applied(format!("M{} reference set", axis + 1)));
                    }
                    Err(e) => self.send(LoopEvent::Rejected(format!("reference: {e}"))),
                }
            }
            LoopCommand::SetDisturbance { axis, disturbance } => {
                let axis = axis.min(AXES - 1);
                let r = disturbance
                    .validate(&format!("disturbance.m{}", axis + 1))
                    .and_then(|()| self.source.set_disturbance(axis, disturbance));
                match r {
                    Ok(()) => {
                        Arc::make_mut(&mut self.tuning).disturbance[axis] = disturbance;
                        self.send(LoopEvent::Applied(format!("M{} disturbance set", axis + 1)));
                    }
                    Err(e) => self.send(LoopEvent::Rejected(e.to_string())),
                }
            }
            LoopCommand::Pause(p) => {
                self.paused = p;
                self.anchor = None;
            }
            LoopCommand::Step(n) => {
                self.paused = true;
                self.anchor = None;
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
                self.anchor = None;
            }
            LoopCommand::Reset => match self.reset() {
                Ok(()) => self.send(LoopEvent::Applied("reset: t = 0".into())),
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
            LoopCommand::ResetRig => match self.source.reset_rig() {
                Ok(()) => self.send(LoopEvent::Applied("rig back at rest".into())),
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
            LoopCommand::ResetEstimator => {
                match self
                    .law
                    .as_any_mut()
                    .and_then(|a| a.downcast_mut::<SelfTuning>())
                {
                    Some(st) => {
                        st.reset_estimator();
                        self.send(LoopEvent::Applied("estimator restarted from θ(0)".into()));
                    }
                    None => self.send(LoopEvent::Rejected(format!(
                        "the {} law has no estimator",
                        LawKind::of(&self.tuning.law).label()
                    ))),
                }
            }
            LoopCommand::EStop(on) => {
                self.estop = on;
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
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
            LoopCommand::StopRecording => self.stop_recording(),
            LoopCommand::SaveScenario(path) => match self.save_scenario(&path) {
                Ok(()) => self.send(LoopEvent::Saved(path)),
                Err(e) => self.send(LoopEvent::Rejected(e)),
            },
        }
        self.publish();
        true
    }

    fn set_param(&mut self, p: &LawParam) -> Result<(), String> {
        let mut next = (*self.tuning).clone();
        next.apply(p)?;
        let rebuild = apply_to_law(&mut *self.law, p, &next.law, self.dt_s)?;
        if rebuild {
            self.law = self.build_law(&next.law)?;
        }
        self.tuning = Arc::new(next);
        Ok(())
    }

    /// The scenario with `law` in place of its own and the law's model loaded.
    fn with_law(&self, law: &LawSection) -> Result<LoadedScenario, String> {
        let mut l = self.loaded.clone();
        l.scenario.law = law.clone();
        l.model = match law.model() {
            None => None,
            Some(name) if Some(name) == self.loaded.scenario.law.model() => {
                self.loaded.model.clone()
            }
            Some(name) => Some(load_model(&self.loaded, name).map_err(|e| format!("model: {e}"))?),
        };
        if let Some(m) = &l.model {
            let (mo, na, nb) = self.stores.arx_shape;
            if (m.outputs(), m.na(), m.nb()) != (mo, na, nb) {
                return Err(format!(
                    "the model is {}×ARX({}, {}); the viewer's θ plots were set up for {mo}×ARX({na}, {nb})",
                    m.outputs(),
                    m.na(),
                    m.nb()
                ));
            }
        }
        Ok(l)
    }

    fn build_law(&self, law: &LawSection) -> Result<Box<dyn ControlLaw>, String> {
        self.with_law(law)?
            .build_law(self.dt_s)
            .map_err(|e| e.message)
    }

    fn set_law(&mut self, mut section: LawSection) -> Result<(), String> {
        // A law that needs a model but names none gets the fallback θ(0).
        if let LawSection::FixedRst { model, .. } | LawSection::SelfTuning { model, .. } =
            &mut section
            && model.is_empty()
        {
            *model = self.fallback_model.clone();
        }
        let loaded = self.with_law(&section)?;
        let law = loaded.build_law(self.dt_s).map_err(|e| e.message)?;
        self.law = law;
        self.loaded = loaded;
        Arc::make_mut(&mut self.tuning).law = section;
        Ok(())
    }

    fn reset(&mut self) -> Result<(), String> {
        let law = self.build_law(&self.tuning.law)?;
        let refs = References::new(&self.tuning.reference, self.dt_s).map_err(|e| e.to_string())?;
        self.source.restart(&self.loaded, self.tuning.disturbance)?;
        self.law = law;
        self.refs = refs;
        self.lp = ControlLoop::new();
        if self.estop {
            self.lp.set_pending_command(Command::ZERO);
        }
        self.stop_recording();
        self.tick = 0;
        self.sig_w.clear();
        self.diag_w.clear();
        self.stores.clear();
        self.dz.iter_mut().for_each(RunningShare::clear);
        self.timing = LoopTiming::default();
        self.window = TimingWindow::new(Instant::now());
        self.anchor = None;
        self.stopped = None;
        self.pose = self.source.pose([false; AXES]);
        Ok(())
    }

    fn start_recording(&mut self, path: &Path) -> Result<(), String> {
        self.stop_recording();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let (m, na, nb) = self.stores.arx_shape;
        let mut layout = TraceLayout::for_arx(m, na, nb, self.dt_s);
        if self.source.is_physical() {
            layout = layout.with_rig_columns();
        }
        let pole_analysis = self.loaded.scenario.outputs.pole_analysis;
        let w = TraceWriter::create(path, layout)
            .map_err(|e| e.to_string())?
            .with_pole_analysis(pole_analysis);
        self.save_scenario(&scenario_beside(path))?;
        self.recording = Some(w);
        Ok(())
    }

    fn stop_recording(&mut self) {
        if let Some(mut w) = self.recording.take() {
            let r = w.flush();
            let path = w.path().to_path_buf();
            let rows = w.rows();
            drop(w);
            match r {
                Ok(()) => self.send(LoopEvent::RecordingStopped { path, rows }),
                Err(e) => self.send(LoopEvent::Rejected(format!("recording: {e}"))),
            }
        }
    }

    /// The current settings as a scenario that `rig run` runs from t = 0: paths absolute, the
    /// shipped θ(0) never overwritten.
    fn scenario_now(&self, name: &str) -> Scenario {
        let mut s = self.loaded.resolved();
        self.tuning.write_into(&mut s);
        if let LawSection::FixedRst { model, .. } | LawSection::SelfTuning { model, .. } =
            &mut s.law
            && model != "builtin:table1"
        {
            let p = self.loaded.resolve(model);
            *model = std::fs::canonicalize(&p).unwrap_or(p).display().to_string();
        }
        if let Some(id) = s.identify.as_mut() {
            id.write = None;
        }
        s.name = name.to_string();
        s
    }

    fn save_scenario(&self, path: &Path) -> Result<(), String> {
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .map(|s| s.trim_end_matches(".scenario"))
            .filter(|s| !s.is_empty())
            .unwrap_or("viewer");
        let name: String = stem
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '-'
                }
            })
            .collect();
        let sc = self.scenario_now(&name);
        let text = toml::to_string(&sc).map_err(|e| format!("{}: {e}", path.display()))?;
        let header = format!(
            "# Written by `rig view` from {} at t = {:.3} s: the viewer's settings then.\n\
             # `rig run {}` runs them from t = 0.\n",
            self.loaded.path.display(),
            self.tick as f64 * self.dt_s,
            path.display()
        );
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        std::fs::write(path, header + &text).map_err(|e| format!("{}: {e}", path.display()))?;
        // It must read back as a valid scenario.
        LoadedScenario::load(path).map_err(|e| format!("the saved scenario does not load: {e}"))?;
        Ok(())
    }
}

/// The scenario file written beside a recorded trace: `run.csv` → `run.scenario.toml`.
pub fn scenario_beside(trace: &Path) -> PathBuf {
    trace.with_extension("scenario.toml")
}

/// Applies a parameter to the running law with its setters, so that it keeps its state. Returns
/// true when the law has to be rebuilt instead (the open-loop law's signals, or a law that offers no
/// setter). `section` is the law section with the parameter already applied.
fn apply_to_law(
    law: &mut dyn ControlLaw,
    p: &LawParam,
    section: &LawSection,
    dt_s: f64,
) -> Result<bool, String> {
    let Some(any) = law.as_any_mut() else {
        return Ok(true);
    };
    match p {
        LawParam::Zeta { .. } | LawParam::Wn { .. } | LawParam::Delay(_) => {
            let spec = design_spec(section, dt_s).ok_or("the law has no design")?;
            if let Some(st) = any.downcast_mut::<SelfTuning>() {
                st.set_design(spec).map_err(|e| e.to_string())?;
            } else if let Some(f) = any.downcast_mut::<FixedRst>() {
                f.set_design(spec).map_err(|e| e.to_string())?;
            } else {
                return Ok(true);
            }
        }
        LawParam::Lambda(_)
        | LawParam::C1(_)
        | LawParam::C2(_)
        | LawParam::ABar(_)
        | LawParam::Delta(_)
        | LawParam::P0(_) => {
            let LawSection::SelfTuning { estimator, .. } = section else {
                return Err("the law has no estimator".into());
            };
            let Some(st) = any.downcast_mut::<SelfTuning>() else {
                return Ok(true);
            };
            st.retune_estimator(estimator.clone())
                .map_err(|e| e.to_string())?;
        }
        LawParam::PidGains { axis, gains } => {
            let Some(pid) = any.downcast_mut::<Pid>() else {
                return Ok(true);
            };
            pid.set_gains(*axis, *gains)?;
        }
        LawParam::UMax(v) => {
            if !(*v > 0.0 && v.is_finite()) {
                return Err(format!("saturation {v} V: must be a positive voltage"));
            }
            if let Some(l) = any.downcast_mut::<SelfTuning>() {
                l.set_u_max_v(*v);
            } else if let Some(l) = any.downcast_mut::<FixedRst>() {
                l.set_u_max_v(*v);
            } else if let Some(l) = any.downcast_mut::<Pid>() {
                l.set_u_max_v(*v);
            } else if let Some(l) = any.downcast_mut::<OpenLoop>() {
                l.set_u_max_v(*v);
            } else {
                return Ok(true);
            }
        }
        LawParam::Conditioning(on) => {
            if let Some(l) = any.downcast_mut::<SelfTuning>() {
                l.set_conditioning(*on);
            } else if let Some(l) = any.downcast_mut::<FixedRst>() {
                l.set_conditioning(*on);
            } else {
                return Ok(true);
            }
        }
        // The open-loop law's only state is its signals: a new signal restarts it.
        LawParam::OpenLoopSignal { .. } => return Ok(true),
    }
    Ok(false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::tuning::default_pid;
    use controller::signal::Signal;
    use sim::config::Disturbance;
    use sim::experiment::{self, RunOptions};
    use sim::trace::TraceReader;

    const WAIT: Duration = Duration::from_secs(120);

    fn paper() -> LoadedScenario {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenarios/paper/05-vibration-suppression.toml"
        );
        LoadedScenario::load(&std::fs::canonicalize(p).expect("exists")).expect("loads")
    }

    fn paused(loaded: LoadedScenario) -> LoopHandle {
        let mut cfg = LoopConfig::new(loaded);
        cfg.start_paused = true;
        cfg.speed = Speed::Max;
        LoopHandle::spawn(cfg).expect("starts")
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rig-live-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("tmp dir");
        d
    }

    /// Events until one matches (or the wait runs out).
    fn wait_for(h: &LoopHandle, f: impl Fn(&LoopEvent) -> bool) -> Vec<LoopEvent> {
        let mut seen = Vec::new();
        while let Some(e) = h.wait_event(WAIT) {
            let done = f(&e);
            seen.push(e);
            if done {
                break;
            }
        }
        seen
    }

    #[test]
    fn a_saved_scenario_runs_in_rig_run_exactly_as_the_viewer_ran_it() {
        let dir = tmp("save");
        let h = paused(paper());
        let c = h.commands();
        // New settings: a PID, a reference on M1, the wheel on M2 slower.
        c.send(LoopCommand::SetLaw(LawSection::Pid {
            m1: default_pid(0),
            m2: default_pid(1),
            u_max_v: 9.0,
        }));
        c.send(LoopCommand::SetReference {
            axis: 0,
            signal: Signal::Sine {
                amplitude: 0.002,
                frequency_hz: 1.0,
                phase_rad: 0.0,
                offset: 0.0,
            },
        });
        c.send(LoopCommand::SetDisturbance {
            axis: 1,
            disturbance: Disturbance::Wheel { speed_hz: 4.0 },
        });
        h.step_blocking(100, WAIT).expect("ticks");
        // From t = 0 with these settings, recorded.
        c.send(LoopCommand::Reset);
        let live = dir.join("live.csv");
        c.send(LoopCommand::StartRecording(live.clone()));
        h.step_blocking(400, WAIT).expect("ticks");
        c.send(LoopCommand::StopRecording);
        let saved = dir.join("tuned.toml");
        c.send(LoopCommand::SaveScenario(saved.clone()));
        let ev = wait_for(&h, |e| {
            matches!(e, LoopEvent::Saved(_) | LoopEvent::Rejected(_))
        });
        assert!(ev.contains(&LoopEvent::Saved(saved.clone())), "{ev:?}");
        drop(h);

        let loaded = LoadedScenario::load(&saved).expect("the saved scenario loads");
        assert_eq!(loaded.scenario.law.kind(), "pid");
        assert_eq!(
            loaded.scenario.plant.disturbance.m2,
            Disturbance::Wheel { speed_hz: 4.0 }
        );
        let out = dir.join("run");
        experiment::run(
            &loaded,
            RunOptions {
                out_dir: Some(out.clone()),
                progress: None,
            },
        )
        .expect("rig run runs it");
        let a = TraceReader::open(&live).expect("live trace");
        let b = TraceReader::open(&out.join("trace.csv")).expect("rig run trace");
        assert_eq!(a.len(), 400);
        for col in [
            "t_s",
            "y1_m",
            "y2_m",
            "r1_m",
            "u1_applied_v",
            "u2_applied_v",
            "fd2_n",
        ] {
            let (x, y) = (a.require(col).expect(col), b.require(col).expect(col));
            assert_eq!(
                x,
                &y[..400],
                "{col}: the viewer and rig run agree sample for sample"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn parameters_apply_in_place_and_bad_ones_are_rejected() {
        let h = paused(paper());
        let c = h.commands();
        h.step_blocking(200, WAIT).expect("ticks");
        let theta_before = h.snapshot().zplane.expect("a design").model_poles.clone();
        c.send(LoopCommand::SetParam(LawParam::Wn {
            axis: 1,
            value_rad_per_s: 150.0,
        }));
        c.send(LoopCommand::SetParam(LawParam::Lambda(0.99)));
        c.send(LoopCommand::SetParam(LawParam::Zeta {
            axis: 0,
            value: -1.0,
        }));
        let (_, ev) = h.step_blocking(1, WAIT).expect("a tick");
        let rejected: Vec<&String> = ev
            .iter()
            .filter_map(|e| match e {
                LoopEvent::Rejected(s) => Some(s),
                _ => None,
            })
            .collect();
        assert_eq!(rejected.len(), 2, "{ev:?}");
        assert!(rejected[0].contains("λ"), "{}", rejected[0]);
        assert!(rejected[1].contains("zeta"), "{}", rejected[1]);
        let snap = h.snapshot();
        let t = snap.tuning.expect("tuning");
        match &t.law {
            LawSection::SelfTuning {
                wn_rad_per_s, zeta, ..
            } => {
                assert_eq!(*wn_rad_per_s, PerAxis::Two([200.0, 150.0]));
                assert_eq!(*zeta, PerAxis::One(0.7), "the bad ζ was not kept");
            }
            other => panic!("{other:?}"),
        }
        let z = snap.zplane.expect("a design");
        let want = (-0.7f64 * 150.0 * 0.0025).exp();
        assert!(z.desired.iter().any(|p| (p.norm() - want).abs() < 1e-9));
        // The estimate kept moving from where it was (the law was not rebuilt): not θ(0).
        let theta0 = paper().model.expect("θ(0)").poles();
        assert_ne!(z.model_poles, theta0);
        assert_eq!(z.model_poles.len(), theta_before.len());
        // Reset estimator brings θ(0) back.
        c.send(LoopCommand::ResetEstimator);
        h.step_blocking(1, WAIT).expect("a tick");
        let mut after: Vec<_> = h.snapshot().zplane.expect("design").model_poles.clone();
        let mut want0 = theta0.clone();
        let key = |z: &nalgebra::Complex<f64>| (z.re, z.im);
        after.sort_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        want0.sort_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        for (a, b) in after.iter().zip(&want0) {
            assert!((a - b).norm() < 1e-3, "{a} vs {b}");
        }
    }

    #[test]
    fn reset_starts_over_and_reset_rig_keeps_the_clock() {
        let h = paused(paper());
        let c = h.commands();
        let (t, _) = h.step_blocking(300, WAIT).expect("ticks");
        assert_eq!(t, 300);
        c.send(LoopCommand::ResetRig);
        let (t, _) = h.step_blocking(10, WAIT).expect("ticks");
        assert_eq!(t, 310, "time runs on across a rig reset");
        assert_eq!(h.stores().signals.read().len(), 310);
        c.send(LoopCommand::Reset);
        let (t, _) = h.step_blocking(5, WAIT).expect("ticks");
        assert_eq!(t, 5);
        assert_eq!(h.stores().signals.read().len(), 5, "the plots start over");
    }

    #[test]
    fn paces_virtual_time_against_the_wall_clock() {
        let mut cfg = LoopConfig::new(paper());
        cfg.speed = Speed::Tenth;
        let h = LoopHandle::spawn(cfg).expect("starts");
        std::thread::sleep(Duration::from_millis(1000));
        let slow = h.snapshot().tick;
        h.commands().send(LoopCommand::SetSpeed(Speed::RealTime));
        let t0 = h.snapshot().tick;
        std::thread::sleep(Duration::from_millis(1000));
        let real = h.snapshot().tick - t0;
        h.commands().send(LoopCommand::Pause(true));
        // 40 and 400 ticks per second; generous bounds for a loaded test machine.
        assert!((15..=60).contains(&slow), "0.1×: {slow} ticks in 1 s");
        assert!((200..=460).contains(&real), "1×: {real} ticks in 1 s");
        let snap = h.snapshot();
        assert!(snap.timing.tick_us > 0.0);
    }
}
