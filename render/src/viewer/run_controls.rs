//! Run controls: play / pause, single-tick step, speed, reset, the emergency stop, recording a
//! trace and saving the settings as a scenario.
//!
//! Keys: Esc engages the e-stop at any time, also while a menu is open or a text field has the
//! keyboard (the menu closes too; only the button releases the e-stop, and the status line says
//! so); when no text field has the keyboard, Space plays / pauses and `.` steps one tick while
//! paused.

use crate::live::{Commands, LinkStatus, LiveSnapshot, LoopCommand, Speed};
use eframe::egui::{self, Color32, Key, RichText, Ui};
use std::path::PathBuf;

/// The e-stop button's red.
pub const ESTOP_RED: Color32 = Color32::from_rgb(0xd6, 0x2f, 0x2f);

/// The width of the Save scenario menu [points]: its lines wrap inside it.
pub const SAVE_MENU_PT: f32 = 380.0;

/// Paths used by the record and save buttons (persisted with the settings).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct RunPaths {
    /// Folder for recorded traces. Default `recordings`.
    pub record_dir: String,
    /// Where "Save scenario" writes. Empty: `<record_dir>/<scenario>-<UTC date-time>.toml`
    /// (`paper-05-vibration-suppression-20261215-123456.toml`), a new name at every save.
    pub save_path: String,
}

impl Default for RunPaths {
    fn default() -> Self {
        Self {
            record_dir: "recordings".into(),
            save_path: String::new(),
        }
    }
}

/// The controls.
#[derive(Debug)]
pub struct RunControls {
    commands: Commands,
    /// The scenario's name (file names).
    pub scenario_name: String,
    /// Paths (persisted).
    pub paths: RunPaths,
    /// Ticks per press of "Step". Default 1.
    pub step_ticks: u64,
    /// The state shown (set by the shell each frame).
    pub snapshot: LiveSnapshot,
}

impl RunControls {
    /// Controls sending to `commands`.
    pub fn new(commands: Commands, scenario_name: String, paths: RunPaths) -> Self {
        Self {
            commands,
            scenario_name,
            paths,
            step_ticks: 1,
            snapshot: LiveSnapshot::default(),
        }
    }

    fn send(&self, c: LoopCommand) {
        self.commands.send(c);
    }

    /// The next recording's file: `<record_dir>/<scenario>-<UTC date-time>.csv`.
    pub fn next_recording_path(&self) -> PathBuf {
        let stamp = crate::live::runner::utc_file_stamp(crate::live::runner::unix_now_s());
        PathBuf::from(&self.paths.record_dir).join(format!("{}-{stamp}.csv", self.scenario_name))
    }

    /// Where "Save scenario" writes: the path typed, else
    /// `<record_dir>/<scenario>-<UTC date-time>.toml`.
    pub fn save_path(&self) -> PathBuf {
        if self.paths.save_path.trim().is_empty() {
            let stamp = crate::live::runner::utc_file_stamp(crate::live::runner::unix_now_s());
            PathBuf::from(&self.paths.record_dir)
                .join(format!("{}-{stamp}.toml", self.scenario_name))
        } else {
            PathBuf::from(self.paths.save_path.trim())
        }
    }

    /// Handles the keyboard shortcuts. Esc always engages the e-stop, even while typing or with
    /// a menu open: it is read, not consumed, so that the menu (or the text field) still closes
    /// on it as well.
    pub fn keys(&self, ctx: &egui::Context) {
        if ctx.input(|i| i.key_pressed(Key::Escape)) {
            self.send(LoopCommand::EStop(true));
        }
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::Space)) {
            self.send(LoopCommand::Pause(!self.snapshot.paused));
        }
        if self.snapshot.paused
            && !self.physical()
            && ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, Key::Period))
        {
            self.send(LoopCommand::Step(self.step_ticks));
        }
    }

    /// The loop drives a physical rig (or the emulator): its timer is the clock, so there is no
    /// single-tick step and no speed to choose.
    fn physical(&self) -> bool {
        matches!(self.snapshot.link, LinkStatus::Serial { .. })
    }

    /// The controls, in a horizontal row.
    pub fn ui(&mut self, ui: &mut Ui) {
        let s = self.snapshot.clone();
        let physical = self.physical();
        const CLOCK: &str = "The rig is the clock master: it ticks at its own 400 Hz";
        ui.horizontal(|ui| {
            let (label, hover) = if s.paused {
                ("Run", "Run the loop (Space)")
            } else {
                ("Pause", "Pause the loop (Space)")
            };
            if ui.button(label).on_hover_text(hover).clicked() {
                self.send(LoopCommand::Pause(!s.paused));
            }
            if ui
                .add_enabled(s.paused && !physical, egui::Button::new("Step"))
                .on_hover_text("Run one tick (2.5 ms) while paused ('.')")
                .on_disabled_hover_text(if physical {
                    CLOCK
                } else {
                    "Pause first ('.' steps while paused)"
                })
                .clicked()
            {
                self.send(LoopCommand::Step(self.step_ticks));
            }
            ui.separator();
            ui.label("Speed");
            for sp in Speed::ALL {
                if ui
                    .add_enabled(
                        !physical,
                        egui::Button::selectable(s.speed == sp, sp.label()),
                    )
                    .on_disabled_hover_text(CLOCK)
                    .on_hover_text(match sp {
                        Speed::Tenth => "0.1× real time",
                        Speed::RealTime => "Real time (400 ticks/s)",
                        Speed::Max => "As fast as possible",
                    })
                    .clicked()
                {
                    self.send(LoopCommand::SetSpeed(sp));
                }
            }
            ui.separator();
            if ui
                .button("Reset")
                .on_hover_text(
                    "Start over at t = 0: rig at rest, law rebuilt with the current settings, \
                     plots cleared",
                )
                .clicked()
            {
                self.send(LoopCommand::Reset);
            }
            ui.separator();
            if s.estop {
                let b = egui::Button::new(
                    RichText::new("E-STOPPED · Release")
                        .color(Color32::WHITE)
                        .strong(),
                )
                .fill(ESTOP_RED);
                if ui
                    .add(b)
                    .on_hover_text(
                        "Engaged (the button or Esc): the rig gets 0 V. Click to release; Esc \
                         does not release it.",
                    )
                    .clicked()
                {
                    self.send(LoopCommand::EStop(false));
                }
            } else {
                let b =
                    egui::Button::new(RichText::new("E-STOP (Esc)").color(Color32::WHITE).strong())
                        .fill(Color32::from_rgb(0x8a, 0x1c, 0x1c));
                if ui
                    .add(b)
                    .on_hover_text("Emergency stop: 0 V from the next tick until released (Esc)")
                    .clicked()
                {
                    self.send(LoopCommand::EStop(true));
                }
            }
            ui.separator();
            match &s.recording {
                Some((path, rows)) => {
                    let b = egui::Button::new(RichText::new("Stop recording").color(ESTOP_RED));
                    if ui
                        .add(b)
                        .on_hover_text(format!("Recording {} ({rows} rows)", path.display()))
                        .clicked()
                    {
                        self.send(LoopCommand::StopRecording);
                    }
                }
                None => {
                    ui.menu_button("Record", |ui| {
                        ui.set_width(SAVE_MENU_PT);
                        ui.style_mut().wrap_mode = Some(egui::TextWrapMode::Wrap);
                        ui.horizontal(|ui| {
                            let l = ui.label("Folder");
                            ui.text_edit_singleline(&mut self.paths.record_dir)
                                .labelled_by(l.id);
                        });
                        let path = self.next_recording_path();
                        ui.weak(path.display().to_string());
                        if ui.button("Start recording").clicked() {
                            self.send(LoopCommand::StartRecording(path));
                            ui.close();
                        }
                    })
                    .response
                    .on_hover_text("Record a trace CSV (the `rig run` format)");
                }
            }
            ui.menu_button("Save scenario", |ui| {
                // A menu lays its text out on one line: this one is held to a width at which
                // its lines wrap, and the default file is written out in full below the field
                // (a hint in the field would be cut).
                ui.set_width(SAVE_MENU_PT);
                ui.style_mut().wrap_mode = Some(egui::TextWrapMode::Wrap);
                ui.horizontal(|ui| {
                    let l = ui.label("File");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.paths.save_path)
                            .hint_text("the default below")
                            .desired_width(ui.available_width()),
                    )
                    .labelled_by(l.id);
                });
                if self.paths.save_path.trim().is_empty() {
                    ui.weak(format!("default: {}", self.save_path().display()));
                }
                ui.weak(
                    "The current law, references and disturbances; `rig run FILE` runs them \
                     from t = 0.",
                );
                if ui.button("Save").clicked() {
                    self.send(LoopCommand::SaveScenario(self.save_path()));
                    ui.close();
                }
            });
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    fn controls(link: LinkStatus) -> (RunControls, std::sync::mpsc::Receiver<LoopCommand>) {
        let (tx, rx) = Commands::channel();
        let mut c = RunControls::new(tx, "t".into(), RunPaths::default());
        c.snapshot.paused = true;
        c.snapshot.link = link;
        (c, rx)
    }

    fn clicks_step_and_max(link: LinkStatus) -> Vec<LoopCommand> {
        let (c, rx) = controls(link);
        let mut h = Harness::new_ui_state(|ui, c: &mut RunControls| c.ui(ui), c);
        h.run();
        h.get_by_label("Step").click();
        h.get_by_label("max").click();
        h.run();
        rx.try_iter().collect()
    }

    #[test]
    fn default_names_carry_the_utc_date_and_time() {
        let (c, _rx) = controls(LinkStatus::Simulated);
        let name = c.save_path().display().to_string();
        // recordings/t-20261215-123456.toml
        let stamp = name
            .strip_prefix("recordings/t-")
            .and_then(|s| s.strip_suffix(".toml"))
            .unwrap_or_else(|| panic!("{name}"));
        assert_eq!(stamp.len(), 15, "{name}");
        assert!(
            stamp.chars().enumerate().all(|(i, ch)| if i == 8 {
                ch == '-'
            } else {
                ch.is_ascii_digit()
            }),
            "{name}"
        );
        let rec = c.next_recording_path().display().to_string();
        assert!(
            rec.starts_with("recordings/t-") && rec.ends_with(".csv"),
            "{rec}"
        );
    }

    /// Issue 26 item 8: the Save scenario pop-up was cut (its default file and its sentence ran
    /// off its frame).
    #[test]
    fn the_save_and_record_menus_show_every_line_whole() {
        let (c, _rx) = controls(LinkStatus::Simulated);
        let mut h = Harness::builder()
            .with_size([1280.0, 400.0])
            .build_ui_state(|ui, c: &mut RunControls| c.ui(ui), c);
        h.run();
        for (button, inside) in [
            ("Save scenario", "runs them"),
            ("Record", "Start recording"),
        ] {
            h.get_by_label(button).click();
            h.run_steps(3);
            let texts = crate::viewer::painted::painted(h.output());
            assert!(
                texts.iter().any(|t| t.text.contains(inside) && t.whole()),
                "{button}: {texts:?}"
            );
            let screen = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(1280.0, 400.0));
            let cut = crate::viewer::painted::cut_texts_in(h.output(), screen);
            assert!(cut.is_empty(), "{button}: cut texts {cut:?}");
            if button == "Save scenario" {
                let default = h.state().save_path().display().to_string();
                // The default file is written out (wrapped, so whole as the lines together).
                let shown: String = texts
                    .iter()
                    .filter(|t| t.whole())
                    .map(|t| t.text.replace('\n', ""))
                    .collect();
                let stem = default.trim_end_matches(".toml");
                assert!(
                    shown.contains(&stem[..stem.len() - 6]),
                    "the default file {default} is shown: {shown}"
                );
            }
            h.key_press(egui::Key::Escape);
            h.run_steps(2);
        }
    }

    #[test]
    fn a_physical_rig_has_no_step_and_no_speed() {
        let sim = clicks_step_and_max(LinkStatus::Simulated);
        assert!(
            sim.iter().any(|c| matches!(c, LoopCommand::Step(1)))
                && sim
                    .iter()
                    .any(|c| matches!(c, LoopCommand::SetSpeed(Speed::Max))),
            "{sim:?}"
        );
        let rig = clicks_step_and_max(LinkStatus::Serial {
            port: "/dev/ttyUSB0".into(),
            ok: true,
            rig_missed_cmds: 0,
            detail: None,
        });
        assert!(
            !rig.iter()
                .any(|c| matches!(c, LoopCommand::Step(_) | LoopCommand::SetSpeed(_))),
            "{rig:?}"
        );
    }
}
