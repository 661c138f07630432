//! What the loop thread publishes for the UI besides the sample stores: the pose to draw, the run
//! state, timing, the z-plane analysis and the settings it runs. The UI copies it once per frame.

use super::command::Speed;
use super::tuning::Tuning;
use crate::rig::RigPose;
use controller::design::{DesignReport, RstCoefficients};
use controller::law::DesignStatus;
use controller::law::FallbackReason;
use nalgebra::Complex;
use std::sync::Arc;

/// The state of the link to the rig.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum LinkStatus {
    /// A simulated plant: no link.
    #[default]
    Simulated,
    /// A serial rig (filled in by the serial source): the port, and whether samples arrive.
    Serial {
        /// The port, e.g. `/dev/ttyUSB0`.
        port: String,
        /// Samples arrive on time.
        ok: bool,
        /// `rig_missed_cmds`: commands the rig did not receive in time, as the rig counts them
        /// (cumulative since it booted, from the last sample).
        rig_missed_cmds: u32,
        /// The link's figures for the tooltip (state, round trip, the rig's watchdog and the
        /// host's stale time, the rig's and the host's counters), if known.
        detail: Option<String>,
    },
    /// A recorded trace (replay).
    Replay,
}

impl LinkStatus {
    /// A short text for the status line.
    pub fn label(&self) -> String {
        match self {
            LinkStatus::Simulated => "link: simulated".into(),
            LinkStatus::Replay => "link: replay".into(),
            LinkStatus::Serial {
                port,
                ok,
                rig_missed_cmds,
                ..
            } => {
                let state = if *ok { "ok" } else { "LOST" };
                format!("link {port}: {state} · rig_missed_cmds {rig_missed_cmds}")
            }
        }
    }

    /// The full text (for a tooltip): the label, then the link's figures (the serial source
    /// writes them in docs/design.md §11's names: watchdog and stale time, `rig_missed_cmds`,
    /// `rig_late_ticks`, `host_late_ticks`, `link_lost_samples`, …).
    pub fn detail(&self) -> String {
        match self {
            LinkStatus::Serial {
                detail: Some(d), ..
            } => format!("{}\n{d}", self.label()),
            _ => self.label(),
        }
    }
}

/// A z-plane picture of the law's design: plain points, no polynomial types.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ZPlaneData {
    /// Session time it was computed at [s].
    pub t_s: f64,
    /// The desired closed-loop poles (2 per axis).
    pub desired: Vec<Complex<f64>>,
    /// The achieved closed-loop poles of the controller in use on the current estimate.
    pub closed_loop: Vec<Complex<f64>>,
    /// The controller's own poles (roots of det R).
    pub controller: Vec<Complex<f64>>,
    /// The (estimated) model's open-loop poles.
    pub model_poles: Vec<Complex<f64>>,
    /// The (estimated) model's transmission zeros.
    pub model_zeros: Vec<Complex<f64>>,
    /// The 1-norm condition number of the last good Diophantine solve.
    pub condition: Option<f64>,
    /// The last redesign failed, or the supervisor rejected it, and the last good controller is
    /// held.
    pub held: bool,
    /// Ticks on which the redesign failed since the law started.
    pub held_ticks: u64,
    /// Why the last redesign failed.
    pub error: Option<String>,
    /// The supervisor's fallback in force, and which criterion tripped (`None`: no supervisor,
    /// or it accepts the design).
    pub supervisor: Option<FallbackReason>,
    /// The modulus margin ΔM of the last design the supervisor judged (its coarse grid).
    pub modulus_margin: Option<f64>,
    /// The largest |root| of det R of the last design the supervisor judged.
    pub max_r_root: Option<f64>,
    /// The controller in use (R, S̃): what the frequency panel analyses. `None` without a design.
    pub rst: Option<RstCoefficients>,
    /// The model θ the controller was designed on, row after row (the layout of
    /// `controller::law::LawDiagnostics::theta`: m rows of m·(na + nb)); empty when unknown.
    pub theta: Vec<f64>,
}

impl ZPlaneData {
    /// From a design report and the law's design status.
    pub fn from_report(t_s: f64, r: &DesignReport, status: Option<&DesignStatus>) -> Self {
        ZPlaneData {
            t_s,
            desired: r.desired_poles.clone(),
            closed_loop: r.closed_loop_poles.clone(),
            controller: r.controller_poles.clone(),
            model_poles: r.model_poles.clone(),
            model_zeros: r.model_zeros.clone(),
            condition: status.and_then(|s| s.condition).or(Some(r.rst.condition)),
            held: status.is_some_and(|s| s.held || s.supervisor_fallback),
            held_ticks: status.map_or(0, |s| s.held_ticks),
            error: status.and_then(|s| s.error.as_ref().map(|e| e.to_string())),
            supervisor: status
                .filter(|s| s.supervisor_fallback)
                .and_then(|s| s.supervisor_reason),
            modulus_margin: status.and_then(|s| s.modulus_margin),
            max_r_root: status.and_then(|s| s.max_r_root),
            rst: Some(r.rst.clone()),
            theta: Vec::new(),
        }
    }

    /// With the model θ the design was made on, row after row ([`ZPlaneData::theta`]).
    #[must_use]
    pub fn with_theta(mut self, theta: Vec<f64>) -> Self {
        self.theta = theta;
        self
    }
}

/// Timing of the loop, as the status line shows it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopTiming {
    /// Virtual seconds per wall second over the last half second (0 while paused).
    pub real_time_factor: f64,
    /// Mean time of a whole tick (plant, law, recording, store) over the last half second [µs].
    pub tick_us: f64,
    /// Longest tick in the last half second [µs].
    pub tick_max_us: f64,
    /// Mean law compute time per tick over the last half second [µs].
    pub law_us: f64,
    /// `host_late_ticks`. A simulated plant at a paced speed: ticks that started more than one
    /// tick period after their due time, since the last reset (virtual time: they cost nothing
    /// physical). A physical rig: the samples the host answered after the rig's deadline, as the
    /// serial bridge counts them over the session (whether the rig then missed the command is
    /// `rig_missed_cmds`).
    pub host_late_ticks: u64,
    /// The rig's deadline slack, the smallest in the last half second [µs]: the tick period
    /// (2500 µs) minus the longest round trip the rig measured from sending a SAMPLE to receiving
    /// its CMD. Below 0 the rig missed that command. `None` for a simulated plant, or when no
    /// round trip was measured in the window.
    pub slack_min_us: Option<f64>,
    /// The longest round trip the rig measured in the last half second [µs] (physical rigs).
    pub rtt_window_max_us: Option<f64>,
    /// Round trips in the last half second that left less than 40 % of the period (1.0 ms) of
    /// slack, and round trips measured in it (physical rigs).
    pub short_slack_ticks: u64,
    /// Round trips the rig measured in the last half second.
    pub window_rtts: u64,
    /// Round trip the rig measured since the last reset (physical rigs): median, 99th percentile
    /// and maximum [µs].
    pub rtt_session_us: Option<RttQuantiles>,
    /// Timing windows completed since the loop started (one every 0.5 s): lets the viewer act
    /// once per window.
    pub windows: u64,
    /// Publishes the loop skipped because the UI held the snapshot's lock (the loop never waits
    /// for the UI), since the loop started.
    pub publish_skips: u64,
    /// The longest time one tick spent pushing its rows into the viewer's stores, since the last
    /// reset [µs] (the writers never wait for a reader).
    pub store_max_us: f64,
}

/// Round-trip quantiles [µs].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RttQuantiles {
    /// Median [µs].
    pub p50_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
    /// Maximum [µs].
    pub max_us: f64,
    /// Round trips measured.
    pub count: u64,
}

/// Why the loop stopped, counted since the loop started (a physical rig: each stop paused the
/// loop until a reset or re-arm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct StopCounts {
    /// The link went stale (no sample within the host's stale time).
    pub link_stale: u64,
    /// The rig's watchdog latched (fault 1: the host missed consecutive commands).
    pub rig_watchdog: u64,
    /// Any other latched rig fault (soft limit, e-stop, ...).
    pub rig_other_fault: u64,
    /// The rig was disconnected.
    pub disconnected: u64,
    /// Any other stop (a recording error, an invalid plant state, ...).
    pub other: u64,
}

impl StopCounts {
    /// All stops.
    pub fn total(&self) -> u64 {
        self.link_stale + self.rig_watchdog + self.rig_other_fault + self.disconnected + self.other
    }
}

/// Where a loop held before its first exchange stands ([`crate::live::LoopConfig::arm_after_window`]):
/// the viewer's loop on a serial rig waits for the window's first frames before it arms the rig.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ArmWait {
    /// Not held: the loop made its first exchange as soon as it started.
    #[default]
    NotHeld,
    /// Waiting for the window (or the timeout) before the first exchange; the rig is disarmed.
    Waiting {
        /// Waited so far [s].
        waited_s: f64,
        /// The wait's limit [s].
        timeout_s: f64,
    },
    /// The wait is over and the loop made (or is making) its first exchange.
    Released {
        /// How long the loop waited [s].
        waited_s: f64,
        /// The window said it had started (false: the timeout passed first).
        by_window: bool,
    },
}

/// Everything the UI reads from the loop thread besides the stores.
#[derive(Debug, Clone, Default)]
pub struct LiveSnapshot {
    /// Ticks since the last reset.
    pub tick: u64,
    /// Session time [s] (ticks × 2.5 ms).
    pub t_s: f64,
    /// The pose to draw.
    pub pose: RigPose,
    /// The loop is paused.
    pub paused: bool,
    /// The pacing.
    pub speed: Speed,
    /// The e-stop is engaged.
    pub estop: bool,
    /// The running law's name (`self_tuning`, `pid`, …).
    pub law_name: &'static str,
    /// The settings the loop runs.
    pub tuning: Option<Arc<Tuning>>,
    /// The latest z-plane analysis (about 20 per second), `None` for laws without a design.
    pub zplane: Option<Arc<ZPlaneData>>,
    /// Timing.
    pub timing: LoopTiming,
    /// The link.
    pub link: LinkStatus,
    /// The trace being recorded and its rows so far.
    pub recording: Option<(std::path::PathBuf, u64)>,
    /// The loop stopped on this error (it is paused until reset).
    pub stopped: Option<String>,
    /// Rail of the running law [V].
    pub rail_v: f64,
    /// Why the loop stopped, counted since it started.
    pub stops: StopCounts,
    /// Whether the loop waits for the window before its first exchange (arming a serial rig).
    pub arm_wait: ArmWait,
    /// The rejection's live figures (laws with `[law.rejection]` only).
    pub rejection: Option<super::rejection::RejectionView>,
    /// The design in force analysed with the tones' model (laws with `[law.rejection]` only).
    pub rejection_curve: Option<Arc<super::rejection::RejectionCurve>>,
    /// The Timing panel's histograms (the law's compute; with a rig, the host's answer and the
    /// round trip), rebuilt once per timing window (2 Hz); `None` before the first window.
    pub timing_view: Option<Arc<super::timing::TimingView>>,
}
