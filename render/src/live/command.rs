//! What the UI tells the loop thread, and what the loop thread tells the UI.
//!
//! The UI never touches the plant or the law: every change is a [`LoopCommand`] sent over a
//! channel ([`Commands`]), applied by the loop thread before its next tick. Replies and failures come
//! back as [`LoopEvent`]s.

use controller::law::{ParamKey, ParamValue};
use controller::signal::Signal;
use serde::{Deserialize, Serialize};
use sim::config::Disturbance;
use sim::scenario::LawSection;
use std::path::PathBuf;
use std::sync::mpsc;

/// How fast virtual time runs against the wall clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Speed {
    /// A tenth of real time (0.1×): 40 ticks per wall second.
    Tenth,
    /// Real time (1×): 400 ticks per wall second, as on the rig.
    #[default]
    RealTime,
    /// As fast as the loop thread can tick.
    Max,
}

impl Speed {
    /// All speeds, slowest first.
    pub const ALL: [Speed; 3] = [Speed::Tenth, Speed::RealTime, Speed::Max];

    /// Virtual seconds per wall second; `None` for [`Speed::Max`].
    pub fn factor(self) -> Option<f64> {
        match self {
            Speed::Tenth => Some(0.1),
            Speed::RealTime => Some(1.0),
            Speed::Max => None,
        }
    }

    /// A short label: `0.1×`, `1×`, `max`.
    pub fn label(self) -> &'static str {
        match self {
            Speed::Tenth => "0.1×",
            Speed::RealTime => "1×",
            Speed::Max => "max",
        }
    }
}

/// A command for the loop thread. Each is applied before the next tick.
// A law section is large (280 bytes, with the estimator's robustness options) and the other
// commands small; commands are sent a few times a second from the UI, so the copy costs nothing
// and boxing would only add noise at every call site.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum LoopCommand {
    /// Change one parameter of the running law, keeping its state (the law's
    /// [`controller::law::Tunable`] parameters).
    SetParam {
        /// Which parameter.
        key: ParamKey,
        /// Its new value.
        value: ParamValue,
    },
    /// Switch to another law (or the same kind from scratch): the law is rebuilt from the section.
    SetLaw(LawSection),
    /// Start the Timing panel's window over (its histograms and counters since now); the run's
    /// go on.
    ResetTimingWindow,
    /// Replace the reference of one mass [m]; it continues at the current tick.
    SetReference {
        /// 0 = M1, 1 = M2.
        axis: usize,
        /// The reference signal [m].
        signal: Signal,
    },
    /// Replace the disturbance on one mass (wheel speed, on/off, random).
    SetDisturbance {
        /// 0 = M1, 1 = M2.
        axis: usize,
        /// The disturbance.
        disturbance: Disturbance,
    },
    /// Run (`false`) or pause (`true`) the loop.
    Pause(bool),
    /// While paused: run this many ticks, then report [`LoopEvent::Stepped`].
    Step(u64),
    /// Pace virtual time at this speed.
    SetSpeed(Speed),
    /// Start over: the rig at rest, the law rebuilt from the current settings, the references at
    /// t = 0, the plots cleared, a recording stopped. The e-stop stays as it is.
    Reset,
    /// Put the masses back at rest in the static equilibrium; the law keeps its state and time
    /// runs on.
    ResetRig,
    /// Restart the self-tuning law's estimators from θ(0) and P(0).
    ResetEstimator,
    /// Engage (`true`) or release (`false`) the emergency stop: while engaged, the rig is handed
    /// 0 V at every tick from the next one on, whatever the law computes.
    EStop(bool),
    /// Start recording a trace CSV (the `rig run` format) to this file, with the current settings
    /// beside it as `<file>.scenario.toml`.
    StartRecording(PathBuf),
    /// Stop the recording and close the file.
    StopRecording,
    /// Write the current settings (law, references, disturbances) as a scenario file that
    /// `rig run` runs from t = 0.
    SaveScenario(PathBuf),
    /// The window has started (it presented its first frames): a loop held before its first
    /// exchange ([`crate::live::LoopConfig::arm_after_window`]) makes it now, which arms a
    /// serial rig. Ignored once the loop has started.
    WindowStarted,
    /// End the loop thread.
    Shutdown,
}

/// What the loop thread reports back.
#[derive(Debug, Clone, PartialEq)]
pub enum LoopEvent {
    /// A [`LoopCommand::Step`] finished; the session tick count after it.
    Stepped {
        /// Ticks since the last reset.
        tick: u64,
    },
    /// A command was applied (a short description for the message line).
    Applied(String),
    /// A command could not be applied; the loop's settings are unchanged (the UI should show them
    /// again).
    Rejected(String),
    /// Recording started to this file.
    RecordingStarted(PathBuf),
    /// Recording stopped: the file and the rows written.
    RecordingStopped {
        /// The trace file.
        path: PathBuf,
        /// Rows written.
        rows: u64,
    },
    /// The scenario was written (and reads back).
    Saved(PathBuf),
    /// The loop stopped on an error (a plant error or a recorder failure); it is paused.
    Stopped(String),
}

/// The sending side of the command channel, cloned into every panel that changes something.
#[derive(Debug, Clone)]
pub struct Commands {
    tx: mpsc::Sender<LoopCommand>,
}

impl Commands {
    /// A new channel: the sender and the loop thread's receiver.
    pub fn channel() -> (Commands, mpsc::Receiver<LoopCommand>) {
        let (tx, rx) = mpsc::channel();
        (Commands { tx }, rx)
    }

    /// Sends a command. Returns false when the loop thread is gone (the viewer then shows the
    /// loop as stopped; there is nothing else to do with the command).
    pub fn send(&self, c: LoopCommand) -> bool {
        self.tx.send(c).is_ok()
    }
}
