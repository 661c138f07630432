//! The viewer yields to the loop. With a physical rig (or `rig emulate`) the rig's watchdog counts
//! single late commands, and on a small machine without a GPU the viewer's frames (a software
//! rasteriser, tens of ms each) compete with the loop thread for the cores. So the viewer watches
//! the rig's deadline slack and the link's counters once per timing window (0.5 s) and steps its
//! own load down before the watchdog would trip:
//!
//! | level | frames (and so plot redraws) | 3D view |
//! |---|---|---|
//! | 0 | ≤ 30 fps ([`super::PHYSICAL_FRAME_CAP_HZ`]) | drawn |
//! | 1 | ≤ 15 fps | drawn |
//! | 2 | ≤ 8 fps | paused |
//! | 3 | ≤ 4 fps (the floor) | paused |
//!
//! The slack of one tick is the tick period minus the round trip the rig measured for it (SAMPLE
//! sent to CMD received, on the rig's clock); at 0 the rig misses the command. A tick is *short*
//! of slack below 40 % of the period (1.0 ms at 400 Hz, `LoopTiming::short_slack_ticks`). A
//! window is *in danger* when more than [`DANGER_SHORT_SHARE`] of its ticks (1 %, at least
//! [`DANGER_SHORT_MIN`]) were short, or the rig counted a missed command (`rig_missed_cmds`
//! grew), or the link is not up: the level goes up one step (two when commands were missed). A
//! single short tick is the noise floor of a busy machine (the kernel's own latency) and drawing
//! less would not remove it. A window is *calm* when at most one tick was short and nothing was
//! missed; after [`CALM_WINDOWS_TO_STEP_DOWN`] calm windows in a row (3 s) the level goes down one
//! step. In between, the level holds. A simulated plant never throttles: its loop paces itself
//! and has no watchdog. The status line names the window's smallest slack.

use crate::live::{LinkStatus, LiveSnapshot};

/// A window in which more than this share of the ticks were short of slack is in danger.
pub const DANGER_SHORT_SHARE: f64 = 0.01;
/// … and at least this many.
pub const DANGER_SHORT_MIN: u64 = 2;
/// A window with at most this many short ticks (and no missed command) is calm.
pub const CALM_SHORT_MAX: u64 = 1;
/// Calm windows in a row (0.5 s each) before the level steps down.
pub const CALM_WINDOWS_TO_STEP_DOWN: u32 = 6;

/// What the viewer draws at one throttle level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    /// Most frames per second [Hz].
    pub cap_hz: f64,
    /// The 3D view is drawn (else it shows a paused note).
    pub rig_3d: bool,
}

/// The levels, from no throttling to the floor.
pub const LEVELS: [Level; 4] = [
    Level {
        cap_hz: super::PHYSICAL_FRAME_CAP_HZ,
        rig_3d: true,
    },
    Level {
        cap_hz: 15.0,
        rig_3d: true,
    },
    Level {
        cap_hz: 8.0,
        rig_3d: false,
    },
    Level {
        cap_hz: 4.0,
        rig_3d: false,
    },
];

/// The throttle's state.
#[derive(Debug, Clone, Default)]
pub struct Throttle {
    level: usize,
    last_window: Option<u64>,
    last_rig_missed: Option<u32>,
    calm_windows: u32,
    /// Why the level is above 0 (the last danger seen), for the status line.
    reason: Option<String>,
    /// Windows seen at each level (for the run's metrics).
    windows_at_level: [u64; LEVELS.len()],
    /// Level changes so far.
    changes: u64,
}

impl Throttle {
    /// The current level (0 = not throttled).
    pub fn level(&self) -> usize {
        self.level
    }

    /// What the viewer draws now.
    pub fn current(&self) -> Level {
        LEVELS[self.level]
    }

    /// Windows (0.5 s) spent at each level so far.
    pub fn windows_at_level(&self) -> [u64; LEVELS.len()] {
        self.windows_at_level
    }

    /// Level changes so far.
    pub fn changes(&self) -> u64 {
        self.changes
    }

    /// The status-line text while throttled ("viewer throttled: loop slack 0.4 ms"), `None` at
    /// level 0.
    pub fn status_text(&self) -> Option<String> {
        (self.level > 0).then(|| {
            format!(
                "viewer throttled ({}/{}): {}",
                self.level,
                LEVELS.len() - 1,
                self.reason.as_deref().unwrap_or("the loop needs the CPU")
            )
        })
    }

    /// Looks at the loop's snapshot; acts once per new timing window (the loop thread has
    /// already classified each tick's slack against its own period).
    pub fn update(&mut self, snap: &LiveSnapshot) {
        let (ok, rig_missed) = match &snap.link {
            LinkStatus::Serial {
                ok,
                rig_missed_cmds,
                ..
            } => (*ok, *rig_missed_cmds),
            // A simulated plant (or a replay) never throttles.
            _ => {
                self.level = 0;
                self.reason = None;
                return;
            }
        };
        let w = snap.timing.windows;
        if self.last_window == Some(w) {
            return;
        }
        self.last_window = Some(w);
        self.windows_at_level[self.level] += 1;
        // The rig's counter restarts when the rig does: only growth counts.
        let missed_now = self
            .last_rig_missed
            .map_or(0, |m| rig_missed.saturating_sub(m));
        self.last_rig_missed = Some(rig_missed);
        let t = &snap.timing;
        let short = t.short_slack_ticks;
        let danger_short = short >= DANGER_SHORT_MIN
            && short as f64 > DANGER_SHORT_SHARE * t.window_rtts.max(1) as f64;
        let slack_text = t
            .slack_min_us
            .map_or(String::new(), |s| format!(", loop slack {:.1} ms", s / 1e3));
        let step = if missed_now > 0 {
            self.reason = Some(format!("the rig missed {missed_now} commands{slack_text}"));
            2
        } else if !ok && !snap.paused {
            self.reason = Some("the link is not up".into());
            1
        } else if danger_short {
            self.reason = Some(format!(
                "{short} of {} ticks short of slack{slack_text}",
                t.window_rtts
            ));
            1
        } else {
            0
        };
        let before = self.level;
        if step > 0 {
            self.calm_windows = 0;
            self.level = (self.level + step).min(LEVELS.len() - 1);
        } else if t.window_rtts > 0 && short <= CALM_SHORT_MAX {
            self.calm_windows += 1;
            if self.calm_windows >= CALM_WINDOWS_TO_STEP_DOWN && self.level > 0 {
                self.level -= 1;
                self.calm_windows = 0;
            }
        } else {
            self.calm_windows = 0;
        }
        if self.level == 0 {
            self.reason = None;
        }
        if self.level != before {
            self.changes += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::LoopTiming;

    /// A window of 200 round trips; `slack_us` below 1 ms counts `short` short ticks (10 when
    /// not given), above it none.
    fn snap(window: u64, slack_us: Option<f64>, missed: u32, ok: bool) -> LiveSnapshot {
        let short = match slack_us {
            Some(s) if s < 1000.0 => 10,
            _ => 0,
        };
        LiveSnapshot {
            timing: LoopTiming {
                windows: window,
                slack_min_us: slack_us,
                short_slack_ticks: short,
                window_rtts: if slack_us.is_some() { 200 } else { 0 },
                ..Default::default()
            },
            link: LinkStatus::Serial {
                port: "/dev/pts/9".into(),
                ok,
                rig_missed_cmds: missed,
                detail: None,
            },
            ..Default::default()
        }
    }

    #[test]
    fn shrinking_slack_steps_the_viewer_down_and_calm_steps_it_back_up() {
        let mut t = Throttle::default();
        t.update(&snap(1, Some(2200.0), 0, true));
        assert_eq!(t.level(), 0);
        assert_eq!(t.status_text(), None);
        // 0.9 ms of slack is below 40 % of 2.5 ms.
        t.update(&snap(2, Some(900.0), 0, true));
        assert_eq!(t.level(), 1);
        assert_eq!(
            t.status_text().as_deref(),
            Some("viewer throttled (1/3): 10 of 200 ticks short of slack, loop slack 0.9 ms")
        );
        assert_eq!(t.current().cap_hz, 15.0);
        // The same window seen again changes nothing.
        t.update(&snap(2, Some(900.0), 0, true));
        assert_eq!(t.level(), 1);
        // In between (one short tick is calm, two of 200 are not danger but not calm): hold.
        let mut between = snap(3, Some(600.0), 0, true);
        between.timing.short_slack_ticks = 2;
        t.update(&between);
        assert_eq!(t.level(), 1);
        // A single short tick is the noise floor: not a danger.
        let mut one = snap(3, Some(600.0), 0, true);
        one.timing.windows = 4;
        one.timing.short_slack_ticks = 1;
        let mut t2 = Throttle::default();
        t2.update(&one);
        assert_eq!(t2.level(), 0);
        // Six calm windows step down once.
        for w in 4..9 {
            t.update(&snap(w, Some(2000.0), 0, true));
            assert_eq!(t.level(), 1, "window {w}");
        }
        t.update(&snap(9, Some(2000.0), 0, true));
        assert_eq!(t.level(), 0);
        assert_eq!(t.status_text(), None);
        assert_eq!(t.changes(), 2);
    }

    #[test]
    fn a_missed_command_jumps_two_levels_and_the_floor_holds() {
        let mut t = Throttle::default();
        t.update(&snap(1, Some(2000.0), 7, true));
        assert_eq!(
            t.level(),
            0,
            "the first window only learns the rig's counter"
        );
        t.update(&snap(2, Some(2000.0), 9, true));
        assert_eq!(t.level(), 2);
        assert!(!t.current().rig_3d, "the 3D view pauses at level 2");
        assert!(
            t.status_text()
                .is_some_and(|s| s.contains("missed 2 commands"))
        );
        t.update(&snap(3, Some(-100.0), 12, true));
        t.update(&snap(4, Some(100.0), 12, true));
        assert_eq!(t.level(), 3);
        assert_eq!(t.current().cap_hz, 4.0, "the floor");
        // A rig that restarted (counter back to 0) is not a miss.
        t.update(&snap(5, Some(2000.0), 0, true));
        assert_eq!(t.level(), 3);
        assert_eq!(t.windows_at_level().iter().sum::<u64>(), 5);
    }

    #[test]
    fn a_simulated_plant_is_never_throttled() {
        let mut t = Throttle::default();
        let mut s = snap(1, Some(100.0), 0, true);
        s.link = LinkStatus::Simulated;
        for w in 1..10 {
            s.timing.windows = w;
            t.update(&s);
        }
        assert_eq!(t.level(), 0);
    }

    #[test]
    fn a_link_that_is_down_while_running_is_a_danger() {
        let mut t = Throttle::default();
        t.update(&snap(1, None, 0, false));
        assert_eq!(t.level(), 1);
        assert!(
            t.status_text()
                .is_some_and(|s| s.contains("link is not up"))
        );
    }
}
