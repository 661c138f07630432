//! The UI's side of the loop thread: [`LoopHandle::spawn`] builds everything (so that errors are
//! reported before a thread starts) and starts the thread; the handle then sends commands, reads
//! events and the latest snapshot, and stops the thread when dropped.

use super::gate::ArmGate;
use super::pacing::{Pacer, TimingWindow, WallClock};
use super::thread::Runner;
use crate::live::channels::{
    DEAD_ZONE_WINDOW_TICKS, DIAGNOSTICS_HISTORY_S, RunningShare, SIGNALS_HISTORY_S, ViewerStores,
};
use crate::live::command::{Commands, LoopCommand, LoopEvent, Speed};
use crate::live::snapshot::{LiveSnapshot, LoopTiming, StopCounts};
use crate::live::source::{SerialConnection, Source};
use crate::live::tuning::Tuning;
use controller::control_loop::{ControlLoop, References};
use controller::io::{AXES, RigIo};
use controller::signal::SignalError;
use sim::config::ConfigError;
use sim::scenario::{BUILTIN_PAPER_RIG, LoadedScenario, ScenarioError};
use std::sync::mpsc::{self, Receiver};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Errors starting the loop.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The plant could not be built.
    #[error("plant: {0}")]
    Plant(#[from] ConfigError),
    /// The law could not be built.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The references could not be built.
    #[error("reference: {0}")]
    Reference(#[from] SignalError),
    /// The scenario drives a serial rig, which the viewer cannot reach yet.
    #[error(
        "this scenario drives a serial rig ([serial] port = {0}); the viewer's serial source is \
         not connected yet: remove [serial] to view the simulated twin"
    )]
    Serial(String),
    /// The thread could not be spawned.
    #[error("could not start the loop thread: {0}")]
    Thread(std::io::Error),
}

/// Why [`LoopHandle::step_blocking`] did not get its ticks.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum StepError {
    /// The loop thread is gone.
    #[error("the loop thread has stopped")]
    Gone,
    /// The loop stopped on an error (its message).
    #[error("{0}")]
    Stopped(String),
    /// The ticks did not finish in time.
    #[error("{ticks} ticks did not finish within {timeout:?}")]
    Timeout {
        /// Ticks asked for.
        ticks: u64,
        /// How long it waited.
        timeout: Duration,
    },
}

/// What the loop thread starts from.
#[derive(Debug)]
pub struct LoopConfig {
    /// The scenario (its path should be absolute so that saved scenarios have absolute paths).
    pub loaded: LoadedScenario,
    /// θ(0) used when switching to a law that needs a model while the scenario has none
    /// (e.g. the paper rig's identified model). Default `builtin:paper-rig`.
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
    pub serial: Option<SerialConnection>,
    /// With [`LoopConfig::serial`]: hold the loop's first exchange, which arms the rig, until the
    /// UI sends [`LoopCommand::WindowStarted`] or this long has passed since the loop started
    /// (a window that never draws cannot hold it for ever). Meanwhile the rig stays disarmed and
    /// what it sends is read and dropped ([`RigIo::idle`]). `rig view --port` holds up to
    /// 5 s ([`WINDOW_START_TIMEOUT`]). Default none: the first exchange comes at once. Ignored for
    /// a simulated plant.
    pub arm_after_window: Option<Duration>,
}

/// The longest `rig view --port` holds its first exchange for the window's start [s]: the
/// window's first frames take about a second on lavapipe with both cores loaded.
pub const WINDOW_START_TIMEOUT: Duration = Duration::from_secs(5);

impl LoopConfig {
    /// The defaults for a scenario.
    pub fn new(loaded: LoadedScenario) -> Self {
        Self {
            loaded,
            fallback_model: BUILTIN_PAPER_RIG.into(),
            start_paused: false,
            speed: Speed::RealTime,
            signals_history_s: SIGNALS_HISTORY_S,
            diag_history_s: DIAGNOSTICS_HISTORY_S,
            serial: None,
            arm_after_window: None,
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
            .build_with_model(&loaded.params, loaded.plant_model.clone())?;
        let held = cfg.serial.is_some();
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
        let law = loaded.build_law(dt_s)?;
        let tuning = Tuning::from_scenario(&loaded.scenario);
        let refs = References::new(&tuning.reference, dt_s)?;
        // The θ plots are set up for the scenario's model, or else the fallback's.
        let fallback = loaded.load_model(&cfg.fallback_model).ok();
        let shape = loaded
            .model
            .as_ref()
            .or(fallback.as_ref())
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
            pacer: Pacer::default(),
            window: TimingWindow::new(now),
            timing: LoopTiming::default(),
            hist: crate::live::timing::TimingHistograms::new(),
            stops: StopCounts::default(),
            publish_skipped: false,
            publish_contended: 0,
            rtt_quantiles_window: None,
            timing_view: None,
            last_publish: now,
            last_design: None,
            design_dirty: true,
            zplane: None,
            rejection: None,
            rejection_curve: None,
            stopped: None,
            arm_gate: cfg
                .arm_after_window
                .filter(|_| held)
                .map(|timeout| ArmGate::new(now, timeout)),
            arm_announced: false,
            shared: shared.clone(),
            events: events_tx,
        };
        runner.update_zplane();
        runner.publish();
        let thread = std::thread::Builder::new()
            .name("rig loop".into())
            .spawn(move || runner.run(rx))
            .map_err(StartError::Thread)?;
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
    ) -> Result<(u64, Vec<LoopEvent>), StepError> {
        self.commands.send(LoopCommand::Pause(true));
        if !self.commands.send(LoopCommand::Step(n)) {
            return Err(StepError::Gone);
        }
        let until = Instant::now() + timeout;
        let mut others = Vec::new();
        loop {
            let left = until.saturating_duration_since(Instant::now());
            match self.events.recv_timeout(left) {
                Ok(LoopEvent::Stepped { tick }) => return Ok((tick, others)),
                Ok(LoopEvent::Stopped(e)) => return Err(StepError::Stopped(e)),
                Ok(e) => others.push(e),
                Err(_) => return Err(StepError::Timeout { ticks: n, timeout }),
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
