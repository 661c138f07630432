//! Virtual time against the wall clock: when the next tick is due at a chosen speed, and the
//! timing statistics the status line shows.

use crate::live::snapshot::LoopTiming;
use controller::control_loop::Clock;
use std::time::{Duration, Instant};

/// Timing statistics window [s].
const TIMING_WINDOW_S: f64 = 0.5;
/// When the loop falls this far behind its schedule it stops catching up and re-anchors [s].
const GIVE_UP_CATCHING_UP_S: f64 = 0.2;

/// Measures the law's compute time on the wall clock (live runs only; `rig run` uses `NoClock`).
pub(super) struct WallClock(pub(super) Instant);

impl Clock for WallClock {
    fn now_s(&mut self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// What to do about the next tick at a paced speed.
pub(super) enum Pace {
    /// It is due after this long (the loop waits, and takes commands meanwhile).
    Wait(Duration),
    /// It is due: tick now. `late`: it started more than a tick period after its due time.
    Go {
        /// A missed deadline.
        late: bool,
    },
}

/// The pacing origin: the wall instant and the tick of the last (re)start.
#[derive(Default)]
pub(super) struct Pacer {
    anchor: Option<(Instant, u64)>,
}

impl Pacer {
    /// Forget the origin: the next paced tick starts a new schedule (after a pause, a step, a
    /// change of speed).
    pub(super) fn reanchor(&mut self) {
        self.anchor = None;
    }

    /// When tick `tick` is due at `period_s` wall seconds per tick. A loop that is more than
    /// [`GIVE_UP_CATCHING_UP_S`] behind starts a new schedule instead of catching up.
    pub(super) fn pace(&mut self, tick: u64, period_s: f64, now: Instant) -> Pace {
        let (t0, k0) = *self.anchor.get_or_insert((now, tick));
        let due = t0 + Duration::from_secs_f64((tick - k0) as f64 * period_s);
        if due > now {
            return Pace::Wait(due - now);
        }
        let late_s = (now - due).as_secs_f64();
        if late_s > GIVE_UP_CATCHING_UP_S {
            self.anchor = Some((now, tick));
        }
        Pace::Go {
            late: late_s > period_s,
        }
    }
}

/// Tick timing accumulated over [`TIMING_WINDOW_S`].
pub(super) struct TimingWindow {
    start: Instant,
    ticks: u64,
    tick_s: f64,
    tick_max_s: f64,
    law_s: f64,
    /// The longest round trip the rig measured in this window [µs] (physical rigs).
    rtt_max_us: Option<u32>,
    /// Round trips in this window that left less than [`SHORT_SLACK_FRACTION`] of the period.
    short_slack: u64,
    /// Round trips measured in this window.
    rtts: u64,
}

/// A tick whose slack is below this share of the period counts as short of slack (1.0 ms of
/// 2.5 ms): the viewer's throttle counts them.
pub const SHORT_SLACK_FRACTION: f64 = 0.4;

impl TimingWindow {
    /// An empty window from `now`.
    pub(super) fn new(now: Instant) -> Self {
        Self {
            start: now,
            ticks: 0,
            tick_s: 0.0,
            tick_max_s: 0.0,
            law_s: 0.0,
            rtt_max_us: None,
            short_slack: 0,
            rtts: 0,
        }
    }

    /// One round trip the rig measured (SAMPLE sent to CMD received, on the rig's clock) [µs],
    /// of a tick of `dt_s`.
    pub(super) fn add_rtt(&mut self, rtt_us: u32, dt_s: f64) {
        self.rtt_max_us = Some(self.rtt_max_us.map_or(rtt_us, |m| m.max(rtt_us)));
        self.rtts += 1;
        if dt_s * 1e6 - f64::from(rtt_us) < SHORT_SLACK_FRACTION * dt_s * 1e6 {
            self.short_slack += 1;
        }
    }

    /// One tick that took `tick_s` in all and `law_s` in the law [s].
    pub(super) fn add(&mut self, tick_s: f64, law_s: f64) {
        self.ticks += 1;
        self.tick_s += tick_s;
        self.tick_max_s = self.tick_max_s.max(tick_s);
        self.law_s += law_s;
    }

    /// When the window is full at `now`, its figures go into `timing` (ticks of `dt_s` virtual
    /// seconds) and a new window starts.
    pub(super) fn update(&mut self, timing: &mut LoopTiming, dt_s: f64, now: Instant) {
        let elapsed = (now - self.start).as_secs_f64();
        if elapsed < TIMING_WINDOW_S {
            return;
        }
        let n = self.ticks.max(1) as f64;
        timing.real_time_factor = self.ticks as f64 * dt_s / elapsed;
        if self.ticks > 0 {
            timing.tick_us = self.tick_s / n * 1e6;
            timing.tick_max_us = self.tick_max_s * 1e6;
            timing.law_us = self.law_s / n * 1e6;
        }
        timing.rtt_window_max_us = self.rtt_max_us.map(f64::from);
        timing.slack_min_us = self.rtt_max_us.map(|r| dt_s * 1e6 - f64::from(r));
        timing.short_slack_ticks = self.short_slack;
        timing.window_rtts = self.rtts;
        timing.windows += 1;
        *self = TimingWindow::new(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_reports_the_smallest_slack_of_the_rigs_deadline() {
        let t0 = Instant::now();
        let mut w = TimingWindow::new(t0);
        let mut timing = LoopTiming::default();
        for r in [250, 1900, 400] {
            w.add(1e-4, 1e-5);
            w.add_rtt(r, 0.0025);
        }
        // Not full yet: nothing published.
        w.update(&mut timing, 0.0025, t0 + Duration::from_millis(100));
        assert_eq!(timing.windows, 0);
        assert_eq!(timing.slack_min_us, None);
        w.update(&mut timing, 0.0025, t0 + Duration::from_millis(500));
        assert_eq!(timing.windows, 1);
        assert_eq!(timing.rtt_window_max_us, Some(1900.0));
        assert!((timing.slack_min_us.unwrap_or(f64::NAN) - 600.0).abs() < 1e-9);
        // 1900 µs leaves 600 µs, under 40 % of 2.5 ms: one short tick of three.
        assert_eq!((timing.short_slack_ticks, timing.window_rtts), (1, 3));
        // A window without round trips (a simulated plant) has no slack figure.
        w.add(1e-4, 1e-5);
        w.update(&mut timing, 0.0025, t0 + Duration::from_millis(1000));
        assert_eq!(timing.windows, 2);
        assert_eq!(timing.slack_min_us, None);
    }
}
