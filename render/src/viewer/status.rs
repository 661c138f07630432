//! The status line: real-time factor, loop tick time, missed deadlines, link status, time, the
//! recording, the store and the last message.

use crate::live::{LinkStatus, LiveSnapshot};
use crate::viewer::run_controls::ESTOP_RED;
use eframe::egui::{Color32, RichText, Ui};
use std::collections::VecDeque;
use std::time::Instant;

/// How long a message stays on the status line [s].
const MESSAGE_S: f64 = 8.0;

/// A message from the loop or the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// The text.
    pub text: String,
    /// An error (shown in red).
    pub error: bool,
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
    messages: VecDeque<Message>,
}

impl StatusLine {
    /// A status line with timing shown.
    pub fn new() -> Self {
        Self {
            show_timing: true,
            ..Default::default()
        }
    }

    /// Adds a message (kept for the history, shown for a few seconds).
    pub fn push(&mut self, text: impl Into<String>, error: bool) {
        self.messages.push_back(Message {
            text: text.into(),
            error,
            at: Instant::now(),
        });
        while self.messages.len() > 50 {
            self.messages.pop_front();
        }
    }

    /// The messages so far, oldest first.
    pub fn messages(&self) -> impl Iterator<Item = &Message> {
        self.messages.iter()
    }

    /// The line.
    pub fn ui(&mut self, ui: &mut Ui) {
        let s = &self.snapshot;
        ui.horizontal(|ui| {
            if s.estop {
                ui.label(
                    RichText::new(" E-STOP ")
                        .color(Color32::WHITE)
                        .background_color(ESTOP_RED)
                        .strong(),
                );
                ui.separator();
            }
            if let Some((t, t1)) = self.replay {
                ui.monospace(format!("replay t {t:8.3} / {t1:.3} s"));
            } else {
                ui.monospace(format!("t {:9.3} s", s.t_s));
                ui.separator();
                let state = match (&s.stopped, s.paused) {
                    (Some(why), _) => RichText::new(format!("stopped: {}", short(why, 48)))
                        .color(ESTOP_RED),
                    (None, true) => RichText::new("paused").color(Color32::from_rgb(0xff, 0x9f, 0x43)),
                    (None, false) => RichText::new(format!("running {}", s.speed.label()))
                        .color(Color32::from_rgb(0x3c, 0xc0, 0x86)),
                };
                let r = ui.label(state);
                if let Some(e) = &s.stopped {
                    r.on_hover_text(e);
                }
                if self.show_timing {
                    let t = s.timing;
                    ui.separator();
                    ui.monospace(format!("rt ×{:.2}", t.real_time_factor))
                        .on_hover_text("Real-time factor: virtual seconds per wall second");
                    ui.separator();
                    ui.monospace(format!("tick {:.0} µs (max {:.0})", t.tick_us, t.tick_max_us))
                        .on_hover_text("Whole tick: plant, law, recording and store, and the longest in the last 0.5 s");
                    ui.monospace(format!("law {:.1} µs", t.law_us))
                        .on_hover_text("The law's compute time per tick");
                    ui.separator();
                    let missed = format!("missed {}", t.missed_deadlines);
                    if t.missed_deadlines > 0 {
                        ui.colored_label(Color32::from_rgb(0xff, 0x9f, 0x43), missed)
                    } else {
                        ui.monospace(missed)
                    }
                    .on_hover_text(format!(
                        "Ticks that started more than one period late (paced speeds): {:.2} % of \
                         the {} ticks since the reset",
                        100.0 * t.missed_deadlines as f64 / s.tick.max(1) as f64,
                        s.tick
                    ));
                }
            }
            ui.separator();
            let link = s.link.label();
            match &s.link {
                LinkStatus::Serial { ok: false, .. } => ui.colored_label(ESTOP_RED, link),
                _ => ui.monospace(link),
            }
            .on_hover_text(s.link.detail());
            if let Some((path, rows)) = &s.recording {
                ui.separator();
                ui.colored_label(ESTOP_RED, format!("● REC {rows}"))
                    .on_hover_text(path.display().to_string());
            }
            ui.separator();
            // The memory counts reusable buffers whose existence depends on thread timing
            // (a reset before or after the first rows), so deterministic frames hide it.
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
                ui.weak(format!("ui {ms:.1} ms"));
            }
            if let Some(m) = self.messages.back()
                && m.at.elapsed().as_secs_f64() < MESSAGE_S {
                    ui.separator();
                    if m.error {
                        ui.colored_label(ESTOP_RED, &m.text);
                    } else {
                        ui.label(&m.text);
                    }
                }
        });
    }
}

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
