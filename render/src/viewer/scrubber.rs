//! The replay's time scrubber: a slider over the whole trace, play / pause at 0.1×, 1× or 10×,
//! and jumps to the start and the end. A replay opens at the start of the trace; a click
//! anywhere on the track seeks there (also a quick click whose press and release arrive in the
//! same frame, which egui's slider alone ignores).

use eframe::egui::{self, Ui};

/// The colour of the event marks.
const EVENT_COLOUR: egui::Color32 = egui::Color32::from_rgb(0xff, 0x9f, 0x43);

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
    /// The trace's events (time [s], text), marked on the track; the last one at or before the
    /// cursor is shown under it. Default none.
    pub events: Vec<(f64, String)>,
}

impl Scrubber {
    /// A scrubber over `span_s`, at the start of the trace, paused.
    pub fn new(span_s: (f64, f64)) -> Self {
        Self {
            cursor_s: span_s.0,
            span_s,
            playing: false,
            speed: 1.0,
            events: Vec::new(),
        }
    }

    /// The last event at or before the cursor.
    pub fn event_at_cursor(&self) -> Option<&(f64, String)> {
        self.events
            .iter()
            .take_while(|(t, _)| *t <= self.cursor_s + 1e-9)
            .last()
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
            // egui's slider seeks on a press, but a press and release within one frame (a quick
            // click on a slow frame) reach it as neither: seek on such a click ourselves.
            let thickness = ui
                .text_style_height(&egui::TextStyle::Body)
                .max(ui.spacing().interact_size.y);
            let rail = egui::Rect::from_center_size(
                egui::pos2(r.rect.left() + w / 2.0, r.rect.center().y),
                egui::vec2(w, thickness),
            );
            if !r.changed()
                && let Some(x) = quick_click_x(ui, rail)
            {
                self.cursor_s = value_at(rail, x, a, b.max(a + 1e-6));
            }
            // The events as ticks on the track.
            let inset = rail.height() / 2.5;
            let (x0, x1) = (rail.left() + inset, rail.right() - inset);
            let span = (b - a).max(1e-6);
            for (t, _) in &self.events {
                let x = x0 + ((t - a) / span).clamp(0.0, 1.0) as f32 * (x1 - x0);
                ui.painter().vline(
                    x,
                    rail.top()..=rail.top() + rail.height() * 0.3,
                    egui::Stroke::new(2.0, EVENT_COLOUR),
                );
            }
        });
        if !self.events.is_empty() {
            ui.horizontal(|ui| {
                let all: String = self
                    .events
                    .iter()
                    .map(|(t, e)| format!("{t:.3} s  {e}\n"))
                    .collect();
                ui.colored_label(EVENT_COLOUR, format!("{} events", self.events.len()))
                    .on_hover_text(all.trim_end().to_string());
                match self.event_at_cursor() {
                    Some((t, e)) => ui.label(format!("last at {t:.3} s: {e}")),
                    None => ui.weak("none yet at this time"),
                };
            });
        }
        if self.playing {
            ui.ctx().request_repaint();
        }
    }
}

/// The x of a primary click whose press and release both arrived this frame inside `rail`.
fn quick_click_x(ui: &Ui, rail: egui::Rect) -> Option<f32> {
    ui.input(|i| {
        let mut pressed_inside = false;
        let mut released_at = None;
        for e in &i.events {
            if let egui::Event::PointerButton {
                pos,
                button: egui::PointerButton::Primary,
                pressed,
                ..
            } = e
            {
                if *pressed {
                    pressed_inside = rail.contains(*pos);
                } else if pressed_inside && rail.contains(*pos) {
                    released_at = Some(pos.x);
                }
            }
        }
        released_at
    })
}

/// The time at `x` on a slider rail over `[a, b]` s: as egui places the handle, whose centre
/// travels the rail inset by the handle's radius (the rail's height / 2.5).
fn value_at(rail: egui::Rect, x: f32, a: f64, b: f64) -> f64 {
    let inset = rail.height() / 2.5;
    let (x0, x1) = (rail.left() + inset, rail.right() - inset);
    let f = if x1 > x0 {
        f64::from(((x - x0) / (x1 - x0)).clamp(0.0, 1.0))
    } else {
        0.0
    };
    a + f * (b - a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use eframe::egui::accesskit::Role;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    #[test]
    fn opens_at_the_start_and_a_click_on_the_track_seeks() {
        let mut h = Harness::builder()
            .with_size([900.0, 60.0])
            .build_ui_state(|ui, s: &mut Scrubber| s.ui(ui), Scrubber::new((2.0, 12.0)));
        h.run_steps(2);
        assert_eq!(h.state().cursor_s, 2.0, "a replay opens at its start");
        let rail = h
            .get_by_role_and_label(Role::Slider, "Replay time [s]")
            .rect();
        let inset = rail.height() / 2.5;
        let x = rail.left() + inset + 0.25 * (rail.width() - 2.0 * inset);
        let at = egui::pos2(x, rail.center().y);
        // A click whose press and release arrive in the same frame (kittest's click, and a quick
        // click on a slow frame).
        h.event(egui::Event::PointerMoved(at));
        for pressed in [true, false] {
            h.event(egui::Event::PointerButton {
                pos: at,
                button: egui::PointerButton::Primary,
                pressed,
                modifiers: egui::Modifiers::NONE,
            });
        }
        h.run_steps(2);
        let t = h.state().cursor_s;
        assert!(
            (t - 4.5).abs() < 0.1,
            "seeks to a quarter of the track: {t}"
        );
        // A press and a release in different frames (egui's own seek) land at the same place.
        let at = egui::pos2(
            rail.left() + inset + 0.75 * (rail.width() - 2.0 * inset),
            at.y,
        );
        h.event(egui::Event::PointerMoved(at));
        h.drag_at(at);
        h.run_steps(1);
        h.drop_at(at);
        h.run_steps(2);
        let t = h.state().cursor_s;
        assert!((t - 9.5).abs() < 0.1, "seeks to three quarters: {t}");
    }

    #[test]
    fn the_last_event_before_the_cursor_is_shown() {
        let mut s = Scrubber::new((0.0, 2.0));
        s.events = vec![(0.5, "law=pid".into()), (1.5, "zeta_m1=0.9".into())];
        assert!(s.event_at_cursor().is_none());
        s.cursor_s = 1.0;
        assert_eq!(s.event_at_cursor().map(|e| e.1.as_str()), Some("law=pid"));
        let mut h = Harness::builder()
            .with_size([900.0, 80.0])
            .build_ui_state(|ui, s: &mut Scrubber| s.ui(ui), s);
        h.run_steps(2);
        assert!(h.query_by_label("2 events").is_some());
        assert!(h.query_by_label("last at 0.500 s: law=pid").is_some());
    }

    #[test]
    fn plays_to_the_end_and_stops() {
        let mut s = Scrubber::new((0.0, 2.0));
        assert_eq!(s.cursor_s, 0.0);
        s.cursor_s = 1.9;
        s.playing = true;
        s.speed = 10.0;
        s.advance(0.1);
        assert_eq!(s.cursor_s, 2.0);
        assert!(!s.playing);
    }
}
