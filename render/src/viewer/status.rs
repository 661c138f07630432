//! The status line: real-time factor, loop tick time, missed deadlines, link status, time, the
//! recording, the store and the last message.

use crate::live::{ArmWait, LinkStatus, LiveSnapshot};
use crate::viewer::run_controls::ESTOP_RED;
use eframe::egui::{Color32, RichText, Ui};
use std::collections::VecDeque;
use std::time::Instant;

/// The status line's e-stop badge.
pub const ESTOP_BADGE: &str = " E-STOP (Esc) ";

/// How the e-stop is released, beside the badge.
pub const ESTOP_RELEASE: &str = "0 V · release with the E-STOPPED · Release button";

/// How long a message stays on the status line [s].
const MESSAGE_S: f64 = 8.0;

/// A message from the loop or the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// The text.
    pub text: String,
    /// An error (shown in red).
    pub error: bool,
    /// The same text pushed this many times in a row, each within [`MESSAGE_S`] of the last
    /// (shown as "text (×n)"). 1 for a new message.
    pub count: u32,
    at: Instant,
}

/// The status line.
#[derive(Debug, Default)]
pub struct StatusLine {
    /// The state shown (set by the shell each frame).
    pub snapshot: LiveSnapshot,
    /// Store sizes: rows and bytes (set by the shell).
    pub store: (usize, usize),
    /// Smoothed CPU time of the viewer's `ui()` [ms]; `None` hides it (snapshot tests).
    pub ui_ms: Option<f64>,
    /// Show wall-clock figures (real-time factor, tick times); off in snapshot tests. Default
    /// on.
    pub show_timing: bool,
    /// Replay mode: time and span instead of the loop's figures.
    pub replay: Option<(f64, f64)>,
    /// Frames actually drawn per second over the last second [Hz] and the longest frame-to-frame
    /// time in it [ms]; `None` hides them (snapshot tests).
    pub frames: Option<(Option<f64>, Option<f64>)>,
    /// The throttle's text while the viewer yields to the loop ("viewer throttled: loop slack
    /// 0.4 ms").
    pub throttle: Option<String>,
    messages: VecDeque<Message>,
    /// A physical rig's `host_late_ticks` as last seen, and when it last grew.
    host_late: (u64, Option<Instant>),
}

/// How long the "host late" badge stays lit after the count last grew [s].
pub const HOST_LATE_LIT_S: f64 = 5.0;

/// The status line's badge while the host answers a physical rig late.
pub fn host_late_badge(count: u64) -> String {
    format!(" host late ×{count} ")
}

impl StatusLine {
    /// A status line with timing shown.
    pub fn new() -> Self {
        Self {
            show_timing: true,
            ..Default::default()
        }
    }

    /// Adds a message (kept for the history, shown for a few seconds). The same text again
    /// within [`MESSAGE_S`] of the last is counted on it ("M1 disturbance set (×3)") rather than
    /// added, so a row of drags does not flood the history.
    pub fn push(&mut self, text: impl Into<String>, error: bool) {
        let text = text.into();
        let now = Instant::now();
        if let Some(last) = self.messages.back_mut()
            && last.text == text
            && last.error == error
            && now.duration_since(last.at).as_secs_f64() < MESSAGE_S
        {
            last.count += 1;
            last.at = now;
            return;
        }
        self.messages.push_back(Message {
            text,
            error,
            count: 1,
            at: now,
        });
        while self.messages.len() > 50 {
            self.messages.pop_front();
        }
    }

    /// The messages so far, oldest first.
    pub fn messages(&self) -> impl Iterator<Item = &Message> {
        self.messages.iter()
    }

    /// The line: two rows. The first wraps (never runs off the edge) and puts what must stay
    /// in sight first: the e-stop, time and run state, the link's health, the frame rate and
    /// frame time; then the loop's timing, the recording and the store. The second row is the
    /// last message, cut to the width with "…" (the whole text on hover); it stays (dimmed,
    /// with its age) after it is [`MESSAGE_S`] old, so the plots do not jump as messages come
    /// and go.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.follow_host_late();
        ui.horizontal_wrapped(|ui| self.items_ui(ui));
        self.message_ui(ui);
    }

    fn items_ui(&mut self, ui: &mut Ui) {
        let s = &self.snapshot;
        let amber = Color32::from_rgb(0xff, 0x9f, 0x43);
        if s.estop {
            ui.label(
                RichText::new(ESTOP_BADGE)
                    .color(Color32::WHITE)
                    .background_color(ESTOP_RED)
                    .strong(),
            )
            .on_hover_text(
                "The emergency stop is engaged (the E-STOP button or Esc, which engages it at any \
                 time): the rig gets 0 V whatever the law computes.",
            );
            ui.colored_label(ESTOP_RED, ESTOP_RELEASE);
            ui.separator();
        }
        if let Some((t, t1)) = self.replay {
            ui.monospace(format!("replay t {t:8.3} / {t1:.3} s"));
        } else {
            ui.monospace(format!("t {:9.3} s", s.t_s));
            ui.separator();
            let state = match (&s.stopped, s.paused) {
                (Some(why), _) => {
                    RichText::new(format!("stopped: {}", short(why, 48))).color(ESTOP_RED)
                }
                (None, _) if matches!(s.arm_wait, ArmWait::Waiting { .. }) => {
                    RichText::new("waiting for the window before arming the rig").color(amber)
                }
                (None, true) => RichText::new("paused").color(amber),
                (None, false) => RichText::new(format!("running {}", s.speed.label()))
                    .color(Color32::from_rgb(0x3c, 0xc0, 0x86)),
            };
            let r = ui.label(state);
            if let Some(e) = &s.stopped {
                r.on_hover_text(e);
            } else if let ArmWait::Waiting {
                waited_s,
                timeout_s,
            } = s.arm_wait
            {
                r.on_hover_text(format!(
                    "The rig stays disarmed (0 V, its watchdog not running) until the window has \
                     drawn its first frames, so that the window's start does not trip the \
                     watchdog; {waited_s:.1} s so far, at most {timeout_s:.0} s"
                ));
            }
        }
        // The link's health and the frame rate come before the rest: they never wrap away.
        ui.separator();
        let link = s.link.label();
        match &s.link {
            LinkStatus::Serial { ok: false, .. } => ui.colored_label(ESTOP_RED, link),
            _ => ui.monospace(link),
        }
        .on_hover_text(s.link.detail());
        self.host_late_ui(ui);
        if let Some((fps, max_ms)) = self.frames {
            ui.separator();
            let text = match (fps, max_ms) {
                (Some(f), Some(m)) => format!("{f:.1} fps · frame max {m:.0} ms"),
                _ => "- fps".to_string(),
            };
            ui.monospace(text).on_hover_text(
                "Frames actually drawn in the last second, and the longest time between two of \
                 them (wall clock)",
            );
        }
        if let Some(t) = &self.throttle {
            ui.separator();
            ui.colored_label(amber, t).on_hover_text(
                "The viewer draws fewer frames (and pauses the 3D view) so that the loop answers \
                 the rig in time; it steps back up after 3 s of calm",
            );
        }
        if self.replay.is_none() && self.show_timing {
            self.timing_ui(ui);
        }
        if let Some((path, rows)) = &s.recording {
            ui.separator();
            // The dot is painted: "●" is not in egui's proportional fonts (it drew as a box).
            let size = ui.text_style_height(&eframe::egui::TextStyle::Body);
            let (dot, _) = ui.allocate_exact_size(
                eframe::egui::vec2(size * 0.8, size),
                eframe::egui::Sense::hover(),
            );
            ui.painter()
                .circle_filled(dot.center(), size * 0.3, ESTOP_RED);
            ui.colored_label(ESTOP_RED, format!("REC {rows}"))
                .on_hover_text(path.display().to_string());
        }
        ui.separator();
        // The memory counts reusable buffers whose existence depends on thread timing (a reset
        // before or after the first rows), so deterministic frames hide it.
        if self.show_timing {
            ui.weak(format!(
                "{} rows · {:.0} MB",
                self.store.0,
                self.store.1 as f64 / 1e6
            ));
        } else {
            ui.weak(format!("{} rows", self.store.0));
        }
        if let Some(ms) = self.ui_ms {
            ui.separator();
            ui.weak(format!("ui {ms:.1} ms"))
                .on_hover_text("CPU time of the viewer's last frames (smoothed)");
        }
    }

    /// Notes when a physical rig's `host_late_ticks` last grew (the badge is lit after it).
    fn follow_host_late(&mut self) {
        let s = &self.snapshot;
        if !matches!(s.link, LinkStatus::Serial { .. }) {
            self.host_late = (0, None);
            return;
        }
        let n = s.timing.host_late_ticks;
        if n > self.host_late.0 {
            self.host_late = (n, Some(Instant::now()));
        } else if n < self.host_late.0 {
            self.host_late = (n, None);
        }
    }

    /// Over the serial path, beside the link: "host late ×N" the moment the host answers a sample
    /// after the rig's deadline, lit for [`HOST_LATE_LIT_S`] after the count last grew, then
    /// dimmed (the count since the session began stays). Not in simulated runs, where a late
    /// tick costs nothing physical (see the grey "late ticks (sim: no effect)").
    fn host_late_ui(&self, ui: &mut Ui) {
        let s = &self.snapshot;
        let n = s.timing.host_late_ticks;
        if !matches!(s.link, LinkStatus::Serial { .. }) || n == 0 {
            return;
        }
        let lit = self
            .host_late
            .1
            .is_some_and(|t| t.elapsed().as_secs_f64() < HOST_LATE_LIT_S);
        ui.separator();
        let text = RichText::new(host_late_badge(n)).strong();
        let text = if lit {
            text.color(Color32::BLACK)
                .background_color(Color32::from_rgb(0xff, 0x9f, 0x43))
        } else {
            text.color(Color32::from_rgb(0xff, 0x9f, 0x43))
        };
        ui.label(text).on_hover_text(format!(
            "The host answered {n} sample(s) after the rig's deadline this session \
             (host_late_ticks){}. A late answer may arrive after the rig's next tick: the rig \
             then holds (or decays) the last command and counts rig_missed_cmds; the watchdog \
             stops it after consecutive misses. Causes: load on this machine, no real-time \
             priority (rig doctor), the viewer drawing (it throttles itself).",
            if lit { ", the last one just now" } else { "" }
        ));
    }

    /// The loop's wall-clock figures: real-time factor, tick and law time, late ticks (with
    /// what they cost: nothing physical on a simulated plant), the rig's deadline slack.
    fn timing_ui(&self, ui: &mut Ui) {
        let s = &self.snapshot;
        let t = s.timing;
        let amber = Color32::from_rgb(0xff, 0x9f, 0x43);
        let simulated = !matches!(s.link, LinkStatus::Serial { .. });
        ui.separator();
        // On a simulated plant what a slow host costs is pace: the real-time factor falling
        // short of the speed asked for (the run takes longer; its physics is unchanged).
        let behind = !s.paused
            && s.stopped.is_none()
            && s.speed
                .factor()
                .is_some_and(|f| t.real_time_factor > 0.0 && t.real_time_factor < 0.9 * f);
        let rt = format!("rt ×{:.2}", t.real_time_factor);
        if behind {
            ui.colored_label(amber, rt)
        } else {
            ui.monospace(rt)
        }
        .on_hover_text(format!(
            "Real-time factor: virtual seconds per wall second{}",
            if behind {
                "; below the speed asked for: the host cannot keep up (on a simulated plant the \
                 run only takes longer)"
            } else {
                ""
            }
        ));
        ui.separator();
        ui.monospace(format!(
            "tick {:.0} µs (max {:.0})",
            t.tick_us, t.tick_max_us
        ))
        .on_hover_text(format!(
            "Whole tick: plant (or the wait for the rig's sample), law, recording and store, and \
             the longest in the last 0.5 s; the longest time one tick spent in the stores since \
             the reset: {:.0} µs",
            t.store_max_us
        ));
        ui.monospace(format!("law {:.1} µs", t.law_us))
            .on_hover_text("The law's compute time per tick");
        ui.separator();
        let share = 100.0 * t.host_late_ticks as f64 / s.tick.max(1) as f64;
        if simulated {
            // Virtual time: a late tick changes nothing the plant or the law sees.
            ui.weak(format!("{SIM_LATE_LABEL} {}", t.host_late_ticks))
                .on_hover_text(format!(
                    "host_late_ticks: ticks that started more than one period late on the wall \
                     clock ({share:.2} % of the {} since the reset). In a simulated run time is \
                     virtual: the plant and the law see every tick exactly 2.5 ms apart \
                     whatever the wall clock did, so a late tick costs nothing physical (the \
                     run is the same as at max speed); the pacing catches up, and rt shows \
                     whether it keeps real time on average. With a physical rig the count that \
                     matters is rig_missed_cmds (on the link).",
                    s.tick
                ));
        } else {
            let late = format!("host_late_ticks {}", t.host_late_ticks);
            if t.host_late_ticks > 0 {
                ui.colored_label(amber, late)
            } else {
                ui.monospace(late)
            }
            .on_hover_text(format!(
                "host_late_ticks: ticks the host started more than one period late: {share:.2} % \
                 of the {} ticks since the reset. A late host answers the rig late; whether the \
                 rig then missed the command is rig_missed_cmds (on the link) and the slack",
                s.tick
            ));
        }
        if let Some(slack) = t.slack_min_us {
            ui.separator();
            let text = format!("slack {:.1} ms", slack / 1e3);
            let r = if slack < 0.4 * controller::io::TICK_S * 1e6 {
                ui.colored_label(amber, text)
            } else {
                ui.monospace(text)
            };
            let rtt = t.rtt_session_us.map_or(String::new(), |q| {
                format!(
                    "\nround trip since the reset: median {:.0} µs, p99 {:.0} µs, max {:.0} µs \
                     ({} measured)",
                    q.p50_us, q.p99_us, q.max_us, q.count
                )
            });
            r.on_hover_text(format!(
                "The rig's deadline slack, the smallest in the last 0.5 s: the tick period (2.5 \
                 ms) minus the longest round trip the rig measured (SAMPLE sent to CMD \
                 received). At 0 the rig misses the command.{rtt}"
            ));
        }
    }

    /// The message row: the last message, cut to the width with "…" (the whole text on hover);
    /// dimmed with its age once older than [`MESSAGE_S`].
    fn message_ui(&self, ui: &mut Ui) {
        let Some(m) = self.messages.back() else {
            ui.weak("messages from the loop and the viewer show here");
            return;
        };
        let age = m.at.elapsed().as_secs_f64();
        let shown = if m.count > 1 {
            format!("{} (×{})", m.text, m.count)
        } else {
            m.text.clone()
        };
        // Deterministic frames (snapshot tests) do not age their messages.
        let text = if age < MESSAGE_S || !self.show_timing {
            if m.error {
                RichText::new(&shown).color(ESTOP_RED)
            } else {
                RichText::new(&shown)
            }
        } else {
            RichText::new(format!("{shown} ({age:.0} s ago)")).weak()
        };
        ui.add(eframe::egui::Label::new(text).truncate())
            .on_hover_text(&shown);
    }
}

/// The status line's word for a simulated run's late ticks (weak: they cost nothing physical).
pub const SIM_LATE_LABEL: &str = "late ticks (sim: no effect)";

/// `text` cut to at most `max` characters, with an ellipsis when cut.
fn short(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        text.to_string()
    } else {
        let mut s: String = text.chars().take(max.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use eframe::egui;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    fn line(snapshot: LiveSnapshot) -> StatusLine {
        let mut s = StatusLine::new();
        s.show_timing = false;
        s.snapshot = snapshot;
        s
    }

    #[test]
    fn the_estop_says_esc_and_how_to_release_it_and_rec_draws_a_dot() {
        let s = line(LiveSnapshot {
            estop: true,
            recording: Some(("run.csv".into(), 12)),
            ..Default::default()
        });
        let mut h = Harness::builder()
            .with_size([1100.0, 40.0])
            .wgpu()
            .build_ui_state(|ui, s: &mut StatusLine| s.ui(ui), s);
        h.run_steps(2);
        assert!(h.query_by_label(ESTOP_BADGE).is_some());
        assert!(h.query_by_label(ESTOP_RELEASE).is_some());
        assert!(h.query_by_label("REC 12").is_some());
        // Every text of the line renders with the default fonts (no boxes).
        let font = egui::FontId::proportional(14.0);
        for t in [ESTOP_BADGE, ESTOP_RELEASE, "REC 12"] {
            assert!(h.ctx.fonts_mut(|f| f.has_glyphs(&font, t)), "{t}");
        }
        assert!(
            !h.ctx.fonts_mut(|f| f.has_glyphs(&font, "●")),
            "the default proportional fonts lack ● (so the REC dot is painted)"
        );
        h.snapshot("status_estop_rec");
    }

    #[test]
    fn a_loop_held_for_the_window_says_so_and_then_says_running() {
        let s = line(LiveSnapshot {
            arm_wait: ArmWait::Waiting {
                waited_s: 0.4,
                timeout_s: 5.0,
            },
            ..Default::default()
        });
        let mut h = Harness::builder()
            .with_size([1100.0, 40.0])
            .build_ui_state(|ui, s: &mut StatusLine| s.ui(ui), s);
        h.run_steps(2);
        assert!(
            h.query_by_label("waiting for the window before arming the rig")
                .is_some()
        );
        h.state_mut().snapshot.arm_wait = ArmWait::Released {
            waited_s: 1.4,
            by_window: true,
        };
        h.run_steps(2);
        assert!(
            h.query_by_label("waiting for the window before arming the rig")
                .is_none()
        );
        assert!(h.query_by_label_contains("running").is_some());
    }

    /// Issue 24: the host late over the serial path says so at once, in the row that never wraps
    /// away, lit while it grows; a simulated run never shows it.
    #[test]
    fn a_late_host_on_a_rig_says_so_at_once_and_a_simulated_run_does_not() {
        let serial = LinkStatus::Serial {
            port: "/dev/pts/9".into(),
            ok: true,
            rig_missed_cmds: 0,
            detail: None,
        };
        let mut s = line(LiveSnapshot {
            link: serial.clone(),
            ..Default::default()
        });
        s.frames = Some((Some(30.0), Some(40.0)));
        let mut h = Harness::builder()
            .with_size([1280.0, 60.0])
            .build_ui_state(|ui, s: &mut StatusLine| s.ui(ui), s);
        h.run_steps(2);
        assert!(h.query_by_label_contains("host late").is_none(), "none yet");
        h.state_mut().snapshot.timing.host_late_ticks = 3;
        h.run_steps(1);
        let text = host_late_badge(3);
        let badge = h.get_by_label(&text);
        let fps = h.get_by_label_contains(" fps");
        assert!(
            (badge.rect().center().y - fps.rect().center().y).abs() < 2.0
                && badge.rect().right() <= 1280.0,
            "on the first row, beside the link: {:?} {:?}",
            badge.rect(),
            fps.rect()
        );
        assert!(h.state().host_late.1.is_some(), "lit: the count just grew");
        // A simulated run: never, whatever the count.
        h.state_mut().snapshot.link = LinkStatus::Simulated;
        h.state_mut().snapshot.timing.host_late_ticks = 50;
        h.run_steps(1);
        assert!(h.query_by_label_contains("host late").is_none());
        // Issue 26, item 3: with the loop's timing shown (View > Timing), the simulated count
        // is there, greyed, and says what it costs.
        h.state_mut().show_timing = true;
        h.run_steps(1);
        assert!(
            h.query_by_label_contains(&format!("{SIM_LATE_LABEL} 50"))
                .is_some(),
            "the simulated late ticks say they have no effect"
        );
    }

    #[test]
    fn the_same_message_again_is_counted_not_repeated() {
        let mut s = line(LiveSnapshot::default());
        s.push("M1 disturbance set", false);
        s.push("M1 disturbance set", false);
        s.push("M1 disturbance set", true);
        s.push("M2 disturbance set", false);
        s.push("M2 disturbance set", false);
        let m: Vec<(String, bool, u32)> = s
            .messages()
            .map(|m| (m.text.clone(), m.error, m.count))
            .collect();
        assert_eq!(
            m,
            vec![
                ("M1 disturbance set".to_string(), false, 2),
                ("M1 disturbance set".to_string(), true, 1),
                ("M2 disturbance set".to_string(), false, 2),
            ]
        );
        let mut h = Harness::builder()
            .with_size([700.0, 40.0])
            .build_ui_state(|ui, s: &mut StatusLine| s.ui(ui), s);
        h.run_steps(2);
        assert!(h.query_by_label("M2 disturbance set (×2)").is_some());
    }

    #[test]
    fn a_long_message_is_cut_to_the_line_with_the_whole_text_on_hover() {
        let mut s = line(LiveSnapshot::default());
        let long = format!("the saved scenario does not load: {}", "x".repeat(400));
        s.push(long.clone(), true);
        let width = 700.0;
        let mut h = Harness::builder()
            .with_size([width, 40.0])
            .build_ui_state(|ui, s: &mut StatusLine| s.ui(ui), s);
        h.run_steps(2);
        let msg = h.get_by_label_contains("the saved scenario does not load");
        let r = msg.rect();
        assert!(
            r.right() <= width + 0.5,
            "the message stays inside the line: {r:?}"
        );
        msg.hover();
        h.run_steps(3);
        assert!(
            h.query_all_by_label_contains(&"x".repeat(300)).count() >= 1,
            "the whole text on hover"
        );
    }
}
