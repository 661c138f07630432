//! The replay's time scrubber: a slider over the whole trace, play / pause at 0.1×, 1× or 10×,
//! and jumps to the start and the end.

use eframe::egui::{self, Ui};

/// Replay speeds [virtual s per wall s].
pub const REPLAY_SPEEDS: [f64; 3] = [0.1, 1.0, 10.0];

/// The scrubber.
#[derive(Debug, Clone, PartialEq)]
pub struct Scrubber {
    /// The time shown [s].
    pub cursor_s: f64,
    /// The trace's first and last time [s].
    pub span_s: (f64, f64),
    /// Playing.
    pub playing: bool,
    /// Playback speed [×]. Default 1.
    pub speed: f64,
}

impl Scrubber {
    /// A scrubber over `span_s`, at the end of the trace (showing the whole run), paused.
    pub fn new(span_s: (f64, f64)) -> Self {
        Self {
            cursor_s: span_s.1,
            span_s,
            playing: false,
            speed: 1.0,
        }
    }

    /// Advances the cursor by `wall_dt_s` of wall time while playing; stops at the end.
    pub fn advance(&mut self, wall_dt_s: f64) {
        if !self.playing {
            return;
        }
        self.cursor_s += wall_dt_s.clamp(0.0, 0.25) * self.speed;
        if self.cursor_s >= self.span_s.1 {
            self.cursor_s = self.span_s.1;
            self.playing = false;
        }
    }

    /// Transport buttons and the slider across the width of `ui`.
    pub fn ui(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            if ui
                .button("|< Start")
                .on_hover_text("To the start")
                .clicked()
            {
                self.cursor_s = self.span_s.0;
            }
            let label = if self.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                if !self.playing && self.cursor_s >= self.span_s.1 {
                    self.cursor_s = self.span_s.0;
                }
                self.playing = !self.playing;
            }
            if ui.button("End >|").on_hover_text("To the end").clicked() {
                self.cursor_s = self.span_s.1;
                self.playing = false;
            }
            for s in REPLAY_SPEEDS {
                ui.selectable_value(&mut self.speed, s, format!("{s}×"));
            }
            ui.separator();
            let l = ui.label("Replay time [s]");
            let w = (ui.available_width() - 90.0).max(120.0);
            ui.spacing_mut().slider_width = w;
            let (a, b) = self.span_s;
            let r = ui
                .add(
                    egui::Slider::new(&mut self.cursor_s, a..=b.max(a + 1e-6))
                        .fixed_decimals(3)
                        .clamping(egui::SliderClamping::Always),
                )
                .labelled_by(l.id);
            if r.dragged() {
                self.playing = false;
            }
        });
        if self.playing {
            ui.ctx().request_repaint();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plays_to_the_end_and_stops() {
        let mut s = Scrubber::new((0.0, 2.0));
        assert_eq!(s.cursor_s, 2.0);
        s.cursor_s = 1.9;
        s.playing = true;
        s.speed = 10.0;
        s.advance(0.1);
        assert_eq!(s.cursor_s, 2.0);
        assert!(!s.playing);
    }
}
