//! What a viewer session measured, for `rig view --metrics FILE` (the benchmark script and the
//! window test read it): frames drawn, the throttle, and the loop's and the link's timing. Times
//! carry their unit in the name.

use super::frames::FrameSummary;
use super::throttle::LEVELS;
use crate::live::{ArmWait, LinkStatus, LiveSnapshot, RttQuantiles, StopCounts};
use serde::Serialize;

/// The viewer session's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewerRunMetrics {
    /// `simulated`, `replay`, or the serial port.
    pub source: String,
    /// Frames drawn.
    pub frames: FrameSummary,
    /// Timing windows (0.5 s) the viewer spent at each throttle level (0 = not throttled).
    pub throttle_windows_at_level: [u64; LEVELS.len()],
    /// Throttle level changes.
    pub throttle_changes: u64,
    /// Loop ticks since the last reset.
    pub ticks: u64,
    /// Session time [s].
    pub t_s: f64,
    /// Host ticks that started late (paced simulated runs).
    pub host_late_ticks: u64,
    /// Publishes the loop skipped rather than wait for the UI's lock.
    pub publish_skips: u64,
    /// The longest time one tick spent in the viewer's stores [µs].
    pub store_max_us: f64,
    /// The rig's cumulative count of commands it missed (physical rigs).
    pub rig_missed_cmds: Option<u32>,
    /// The link is up at the end (physical rigs).
    pub link_ok: Option<bool>,
    /// Round trips the rig measured since the last reset [µs].
    pub rtt_us: Option<RttQuantiles>,
    /// Stops of the loop by cause since it started.
    pub stops: StopCounts,
    /// The loop is stopped at the end, on this error.
    pub stopped: Option<String>,
    /// The link's own statistics line (physical rigs).
    pub link_detail: Option<String>,
    /// How long the loop held its first exchange (arming the rig) for the window's start [s]
    /// (`None`: not held, or still holding at the end).
    pub arm_held_s: Option<f64>,
    /// The window released the hold (false: its timeout did). `None` when not released.
    pub armed_by_window: Option<bool>,
}

impl ViewerRunMetrics {
    /// From the last snapshot, the frame figures and the throttle.
    pub fn new(
        snap: &LiveSnapshot,
        frames: FrameSummary,
        throttle: &super::throttle::Throttle,
    ) -> Self {
        let (source, rig_missed_cmds, link_ok, link_detail) = match &snap.link {
            LinkStatus::Simulated => ("simulated".to_string(), None, None, None),
            LinkStatus::Replay => ("replay".to_string(), None, None, None),
            LinkStatus::Serial {
                port,
                ok,
                rig_missed_cmds,
                detail,
            } => (
                port.clone(),
                Some(*rig_missed_cmds),
                Some(*ok),
                detail.clone(),
            ),
        };
        Self {
            source,
            frames,
            throttle_windows_at_level: throttle.windows_at_level(),
            throttle_changes: throttle.changes(),
            ticks: snap.tick,
            t_s: snap.t_s,
            host_late_ticks: snap.timing.host_late_ticks,
            publish_skips: snap.timing.publish_skips,
            store_max_us: snap.timing.store_max_us,
            rig_missed_cmds,
            link_ok,
            rtt_us: snap.timing.rtt_session_us,
            stops: snap.stops,
            stopped: snap.stopped.clone(),
            link_detail,
            arm_held_s: match snap.arm_wait {
                ArmWait::Released { waited_s, .. } => Some(waited_s),
                _ => None,
            },
            armed_by_window: match snap.arm_wait {
                ArmWait::Released { by_window, .. } => Some(by_window),
                _ => None,
            },
        }
    }
}
