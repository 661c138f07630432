//! The hold before the first exchange: the viewer's loop on a serial rig does not make its first
//! exchange (which arms the rig, `SerialRig::arm_at_next_exchange`) until the window says it has
//! started ([`LoopCommand::WindowStarted`](crate::live::LoopCommand::WindowStarted)) or the
//! timeout passes, so a window that never draws (hidden, headless) cannot hold the loop for ever.
//!
//! Why: the window's start (wgpu on lavapipe, shader compilation, the first frames) loads every
//! core of a small machine for a second or so; an armed rig's watchdog (10 ms) then trips early.
//! Held, the rig stays disarmed, and a disarmed rig neither counts missed commands nor runs its
//! watchdog (`protocol::rig_side`: both only while armed).

use crate::live::snapshot::ArmWait;
use std::time::{Duration, Instant};

/// The hold of one loop thread.
#[derive(Debug, Clone, Copy)]
pub(super) struct ArmGate {
    /// When the hold started (the loop's start).
    since: Instant,
    /// The longest hold.
    timeout: Duration,
    /// Released: how long it held [s], and whether the window released it.
    released: Option<(f64, bool)>,
}

impl ArmGate {
    /// A hold from `since`, released at the latest after `timeout`.
    pub(super) fn new(since: Instant, timeout: Duration) -> Self {
        Self {
            since,
            timeout,
            released: None,
        }
    }

    /// Still holding at `now`? Releases it (by the timeout) when the timeout has passed.
    pub(super) fn holds(&mut self, now: Instant) -> bool {
        if self.released.is_some() {
            return false;
        }
        let waited = now.saturating_duration_since(self.since);
        if waited >= self.timeout {
            self.released = Some((waited.as_secs_f64(), false));
            return false;
        }
        true
    }

    /// How long to wait at most at `now` before looking again (the time left, at most `step`).
    pub(super) fn wait(&self, now: Instant, step: Duration) -> Duration {
        let left = (self.since + self.timeout).saturating_duration_since(now);
        left.min(step)
    }

    /// The window has started: release at `now` (no effect once released).
    pub(super) fn window_started(&mut self, now: Instant) {
        if self.released.is_none() {
            let waited = now.saturating_duration_since(self.since).as_secs_f64();
            self.released = Some((waited, true));
        }
    }

    /// The state for the snapshot at `now`.
    pub(super) fn state(&self, now: Instant) -> ArmWait {
        match self.released {
            Some((waited_s, by_window)) => ArmWait::Released {
                waited_s,
                by_window,
            },
            None => ArmWait::Waiting {
                waited_s: now.saturating_duration_since(self.since).as_secs_f64(),
                timeout_s: self.timeout.as_secs_f64(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_or_the_timeout_releases_the_hold_whichever_comes_first() {
        let t0 = Instant::now();
        let s = Duration::from_secs(1);
        let mut g = ArmGate::new(t0, 3 * s);
        assert!(g.holds(t0 + s));
        assert_eq!(
            g.wait(t0 + s, Duration::from_millis(10)),
            Duration::from_millis(10)
        );
        assert_eq!(
            g.wait(
                t0 + 2 * s + Duration::from_millis(995),
                Duration::from_millis(10)
            ),
            Duration::from_millis(5)
        );
        g.window_started(t0 + 2 * s);
        assert!(!g.holds(t0 + 2 * s));
        assert_eq!(
            g.state(t0 + 5 * s),
            ArmWait::Released {
                waited_s: 2.0,
                by_window: true
            }
        );
        // A window that never starts: the timeout releases it.
        let mut g = ArmGate::new(t0, 3 * s);
        assert!(g.holds(t0 + 2 * s));
        assert!(
            matches!(g.state(t0 + 2 * s), ArmWait::Waiting { waited_s, timeout_s }
            if waited_s == 2.0 && timeout_s == 3.0)
        );
        assert!(!g.holds(t0 + 3 * s));
        g.window_started(t0 + 4 * s);
        assert_eq!(
            g.state(t0 + 4 * s),
            ArmWait::Released {
                waited_s: 3.0,
                by_window: false
            }
        );
    }
}
