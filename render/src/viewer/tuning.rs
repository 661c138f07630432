//! The tuning panel: the law (one of [`LawKind::ALL`]) and all its parameters, the references
//! and the disturbances. Each change is sent to the loop thread as a command and applies at the
//! next tick; parameters keep the law's state, a new law kind rebuilds it.
//!
//! The law's rows are the law's own [`Tunable`] parameters, drawn from their descriptions (label,
//! unit, range, scale): a new law needs no change here.
//!
//! - **Apply on release.** While a slider (or a drag field) is dragged the panel shows the value
//!   but sends nothing; the value is sent once, when the drag ends. A typed value, a click on a
//!   value, the arrow keys and the kind menus apply at once (a typed value when Enter is pressed
//!   or the field is left).
//! - **Refused, not clamped.** A typed value outside the parameter's range is not sent: the
//!   panel shows why (with the range) and keeps the running value, and the shell puts the message
//!   on the status line ([`TuningPanel::take_messages`]). A drag stays inside the range.
//! - **Undo.** Every change sent is kept on a stack of [`UNDO_DEPTH`]; "Undo" (or Ctrl+Z while no
//!   text field has the keyboard) sends the previous value back through the same command.

use crate::live::rejection::{LOCK_IN_TAU_S, RejectionView};
use crate::live::{Commands, LoopCommand, Tuning};
use controller::io::{AXES, TICK_S};
use controller::law::{Edit, Param, ParamGroup, ParamKey, ParamValue, PidGains, Tunable};
use controller::signal::Signal;
use eframe::egui::{self, Response, Ui};
use sim::config::Disturbance;
use sim::scenario::{LawKind, LawSection, default_pid};
use std::ops::RangeInclusive;
use std::time::Instant;

/// Changes kept for undo.
pub const UNDO_DEPTH: usize = 50;

/// How long a refusal stays shown in the panel [s].
const REFUSAL_S: f64 = 8.0;

/// One change that was sent, as what undoing it sends back.
#[derive(Debug, Clone, PartialEq)]
pub enum Undo {
    /// A parameter of the law, with its label and previous value.
    Param {
        /// Which parameter.
        key: ParamKey,
        /// Its label (`ζ M1`).
        label: String,
        /// The value before the change.
        value: ParamValue,
    },
    /// The law before a switch.
    Law(LawSection),
    /// A reference before its change [m].
    Reference {
        /// 0 = M1, 1 = M2.
        axis: usize,
        /// The previous signal.
        signal: Signal,
    },
    /// A disturbance before its change.
    Disturbance {
        /// 0 = M1, 1 = M2.
        axis: usize,
        /// The previous disturbance.
        disturbance: Disturbance,
    },
}

impl Undo {
    /// What undoing does, for the button's hover text.
    pub fn describe(&self) -> String {
        match self {
            Undo::Param { label, value, .. } => format!("{label} back to {}", show_value(value)),
            Undo::Law(l) => format!("the law back to {}", LawKind::of(l).label()),
            Undo::Reference { axis, signal } => {
                format!("the M{} reference back to {}", axis + 1, signal.kind())
            }
            Undo::Disturbance { axis, disturbance } => {
                format!("wheel {} back to {:?}", axis + 1, disturbance)
            }
        }
    }
}

fn show_value(v: &ParamValue) -> String {
    match v {
        ParamValue::Real(x) => format!("{x}"),
        ParamValue::Count(n) => n.to_string(),
        ParamValue::Flag(b) => if *b { "on" } else { "off" }.to_string(),
        ParamValue::Signal(s) => s.kind().to_string(),
    }
}

/// What the editors of one row did this frame.
#[derive(Debug, Default)]
struct Edits {
    /// The panel's copy changed (a drag in progress): show it, send nothing.
    moved: bool,
    /// Send it: a drag ended, a value was typed or clicked, a kind was chosen.
    commit: bool,
    /// Typed values that were refused, each with why.
    refused: Vec<String>,
}

/// The panel. It edits its own copy of the settings and sends every change; when the loop
/// refuses one, the shell puts the loop's settings back with [`TuningPanel::resync`].
#[derive(Debug)]
pub struct TuningPanel {
    /// The settings as shown.
    pub tuning: Tuning,
    /// The settings as last sent (what the loop runs, unless it refused).
    sent: Tuning,
    undo: Vec<Undo>,
    /// Refusals for the status line, taken by the shell.
    messages: Vec<String>,
    /// The last refusal, shown in the panel for a few seconds.
    refusal: Option<(String, Instant)>,
    commands: Option<Commands>,
    fallback_model: String,
    /// Wheel speed to restore when a wheel is switched back on [Hz], per mass.
    last_wheel_hz: [f64; AXES],
    /// The loop drives a physical rig (or the emulator), whose wheels the bridge does not
    /// command: the disturbance section says so instead of offering editors.
    pub physical: bool,
    /// The rejection's live figures (laws with `[law.rejection]`), set by the shell each frame.
    pub rejection: Option<RejectionView>,
}

/// A row label and its widget, the widget labelled by the row (for accessibility and tests).
fn row(ui: &mut Ui, label: &str, hover: &str, add: impl FnOnce(&mut Ui) -> Response) -> Response {
    let l = ui.label(label);
    if !hover.is_empty() {
        l.clone().on_hover_text(hover);
    }
    let r = add(ui).labelled_by(l.id);
    ui.end_row();
    r
}

/// A slider that lets a typed value through unclamped (the panel refuses it with a message), and
/// takes a typed value when Enter is pressed or the field is left.
fn slider<'a>(v: &'a mut f64, range: RangeInclusive<f64>) -> egui::Slider<'a> {
    egui::Slider::new(v, range)
        .clamping(egui::SliderClamping::Never)
        .update_while_editing(false)
}

/// Whether `v` lies in `range` (to rounding).
fn in_range(v: f64, range: &RangeInclusive<f64>) -> bool {
    let (lo, hi) = (*range.start(), *range.end());
    let eps = 1e-9 * lo.abs().max(hi.abs()).max(1.0);
    v.is_finite() && v >= lo - eps && v <= hi + eps
}

/// Takes what a number editor did: `edited` is what the widget holds now, `v` the panel's copy.
/// A drag (from the press on) moves `v` (kept inside `range`) and commits once, when it ends; a
/// typed value inside `range` commits, one outside is refused (and `v` kept).
fn take(
    r: &Response,
    v: &mut f64,
    edited: f64,
    range: RangeInclusive<f64>,
    label: &str,
    out: &mut Edits,
) {
    let (lo, hi) = (*range.start(), *range.end());
    // A pointer held on the editor is a gesture in progress, dragged or not yet: the value moves
    // and nothing is sent until the gesture ends (one command per drag, not one on the press
    // and another on the release).
    if r.dragged() || r.is_pointer_button_down_on() {
        if r.changed() {
            *v = edited.clamp(lo, hi);
            out.moved = true;
        }
    } else if r.drag_stopped() {
        *v = edited.clamp(lo, hi);
        out.commit = true;
    } else if r.changed() {
        if in_range(edited, &range) {
            *v = edited;
            out.commit = true;
        } else {
            out.refused.push(format!(
                "{label} = {edited} refused: outside its range {lo} … {hi}; the running value \
                 {} stays",
                *v
            ));
        }
    }
}

impl TuningPanel {
    /// A panel showing `tuning`; `commands` is `None` for a read-only panel (replay).
    /// `fallback_model` is the θ(0) offered when switching to a law that needs a model.
    pub fn new(tuning: Tuning, commands: Option<Commands>, fallback_model: String) -> Self {
        let wheel = |d: &Disturbance| match *d {
            Disturbance::Wheel { speed_hz } if speed_hz > 0.0 => speed_hz,
            Disturbance::RandomWheel { mean_hz, .. } if mean_hz > 0.0 => mean_hz,
            _ => 6.0,
        };
        Self {
            last_wheel_hz: [wheel(&tuning.disturbance[0]), wheel(&tuning.disturbance[1])],
            sent: tuning.clone(),
            tuning,
            undo: Vec::new(),
            messages: Vec::new(),
            refusal: None,
            commands,
            fallback_model,
            physical: false,
            rejection: None,
        }
    }

    /// Shows the loop's settings again (after it refused a change).
    pub fn resync(&mut self, tuning: &Tuning) {
        self.tuning = tuning.clone();
        self.sent = tuning.clone();
    }

    /// The refusals since the last call, oldest first (for the status line).
    pub fn take_messages(&mut self) -> Vec<String> {
        std::mem::take(&mut self.messages)
    }

    /// The changes that can be undone, oldest first.
    pub fn undo_stack(&self) -> &[Undo] {
        &self.undo
    }

    fn send(&self, c: LoopCommand) {
        if let Some(tx) = &self.commands {
            tx.send(c);
        }
    }

    fn refuse(&mut self, why: Vec<String>) {
        for m in why {
            self.refusal = Some((m.clone(), Instant::now()));
            self.messages.push(m);
        }
    }

    fn push_undo(&mut self, u: Undo) {
        self.undo.push(u);
        if self.undo.len() > UNDO_DEPTH {
            self.undo.remove(0);
        }
    }

    /// Sends a parameter (and keeps its previous value for undo).
    fn commit_param(&mut self, key: ParamKey, value: ParamValue) {
        let old = self.sent.law.params().into_iter().find(|p| p.key == key);
        if let Some(p) = old {
            if p.value == value {
                return;
            }
            self.push_undo(Undo::Param {
                key,
                label: p.label,
                value: p.value,
            });
        }
        let _ = self.sent.apply(key, &value);
        self.send(LoopCommand::SetParam { key, value });
    }

    fn commit_law(&mut self, section: LawSection) {
        let old = std::mem::replace(&mut self.sent.law, section.clone());
        self.push_undo(Undo::Law(old));
        self.send(LoopCommand::SetLaw(section));
    }

    fn commit_reference(&mut self, axis: usize, signal: Signal) {
        let old = std::mem::replace(&mut self.sent.reference[axis], signal.clone());
        if old != signal {
            self.push_undo(Undo::Reference { axis, signal: old });
            self.send(LoopCommand::SetReference { axis, signal });
        }
    }

    fn commit_disturbance(&mut self, axis: usize, disturbance: Disturbance) {
        let old = std::mem::replace(&mut self.sent.disturbance[axis], disturbance);
        if old != disturbance {
            self.push_undo(Undo::Disturbance {
                axis,
                disturbance: old,
            });
            self.send(LoopCommand::SetDisturbance { axis, disturbance });
        }
    }

    /// Undoes the last change sent: its previous value goes back to the panel and, through the
    /// same command, to the loop. Returns what was undone.
    pub fn undo(&mut self) -> Option<Undo> {
        let u = self.undo.pop()?;
        match u.clone() {
            Undo::Param { key, value, .. } => {
                let _ = self.tuning.apply(key, &value);
                let _ = self.sent.apply(key, &value);
                self.send(LoopCommand::SetParam { key, value });
            }
            Undo::Law(l) => {
                self.tuning.law = l.clone();
                self.sent.law = l.clone();
                self.send(LoopCommand::SetLaw(l));
            }
            Undo::Reference { axis, signal } => {
                self.tuning.reference[axis] = signal.clone();
                self.sent.reference[axis] = signal.clone();
                self.send(LoopCommand::SetReference { axis, signal });
            }
            Undo::Disturbance { axis, disturbance } => {
                self.tuning.disturbance[axis] = disturbance;
                self.sent.disturbance[axis] = disturbance;
                self.send(LoopCommand::SetDisturbance { axis, disturbance });
            }
        }
        Some(u)
    }

    /// The whole panel (scrolls when taller or wider than `ui`).
    pub fn ui(&mut self, ui: &mut Ui) {
        let editable = self.commands.is_some();
        if editable
            && !ui.ctx().egui_wants_keyboard_input()
            && ui.input_mut(|i| {
                i.consume_shortcut(&egui::KeyboardShortcut::new(
                    egui::Modifiers::COMMAND,
                    egui::Key::Z,
                ))
            })
        {
            self.undo();
        }
        egui::ScrollArea::both()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                ui.add_enabled_ui(editable, |ui| {
                    self.undo_ui(ui);
                    egui::CollapsingHeader::new("Control law")
                        .default_open(true)
                        .show(ui, |ui| self.law_ui(ui));
                    if let Some(r) = self.rejection {
                        egui::CollapsingHeader::new("Rejection (live)")
                            .default_open(true)
                            .show(ui, |ui| rejection_ui(ui, &r));
                    }
                    egui::CollapsingHeader::new("Reference")
                        .default_open(true)
                        .show(ui, |ui| self.reference_ui(ui));
                    egui::CollapsingHeader::new("Disturbance")
                        .default_open(true)
                        .show(ui, |ui| self.disturbance_ui(ui));
                });
            });
    }

    /// The undo button and the last refusal.
    fn undo_ui(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            let hover = self.undo.last().map_or_else(
                || "Nothing to undo".to_string(),
                |u| format!("Undo: {} (Ctrl+Z)", u.describe()),
            );
            if ui
                .add_enabled(!self.undo.is_empty(), egui::Button::new("Undo"))
                .on_hover_text(&hover)
                .on_disabled_hover_text(&hover)
                .clicked()
            {
                self.undo();
            }
            ui.weak("values apply when a slider is released");
        });
        if self
            .refusal
            .as_ref()
            .is_some_and(|(_, at)| at.elapsed().as_secs_f64() >= REFUSAL_S)
        {
            self.refusal = None;
        }
        if let Some((m, _)) = &self.refusal {
            ui.colored_label(crate::viewer::run_controls::ESTOP_RED, m);
        }
    }

    fn law_ui(&mut self, ui: &mut Ui) {
        let kind = LawKind::of(&self.tuning.law);
        let mut chosen = kind;
        ui.horizontal(|ui| {
            let l = ui.label("Law");
            egui::ComboBox::from_id_salt("law kind")
                .selected_text(kind.label())
                .width(190.0)
                .show_ui(ui, |ui| {
                    for k in LawKind::ALL {
                        ui.selectable_value(&mut chosen, k, k.label());
                    }
                })
                .response
                .labelled_by(l.id);
        });
        if chosen != kind {
            let section = chosen.section(&self.tuning.law, &self.fallback_model);
            self.tuning.law = section.clone();
            self.commit_law(section);
        }
        let params = self.tuning.law.params();
        let (output, own): (Vec<&Param>, Vec<&Param>) =
            params.iter().partition(|p| p.group == ParamGroup::Output);
        // Signals (an open loop's voltages) are editors of several rows: below the grid.
        let (signals, own): (Vec<&Param>, Vec<&Param>) = own
            .into_iter()
            .partition(|p| matches!(p.value, ParamValue::Signal(_)));
        let mut changes: Vec<RowChange> = Vec::new();
        egui::Grid::new("law params")
            .num_columns(2)
            .spacing([8.0, 4.0])
            .show(ui, |ui| {
                if params.is_empty() {
                    ui.weak("no parameters");
                    ui.end_row();
                }
                changes.extend(own.iter().filter_map(|p| param_row(ui, p)));
            });
        changes.extend(signals.iter().filter_map(|p| param_row(ui, p)));
        // The rail and conditioning, common to the laws that have them.
        if !output.is_empty() {
            egui::Grid::new("law common")
                .num_columns(2)
                .spacing([8.0, 4.0])
                .show(ui, |ui| {
                    changes.extend(output.iter().filter_map(|p| param_row(ui, p)));
                });
        }
        for c in changes {
            self.refuse(c.refused);
            if let Some((key, value)) = c.value {
                // Keep the panel's copy consistent with what is shown (and sent).
                let _ = self.tuning.apply(key, &value);
                if c.commit {
                    self.commit_param(key, value);
                }
            }
        }
        let has_estimator = params.iter().any(|p| p.group == ParamGroup::Estimator);
        ui.horizontal(|ui| {
            if ui
                .add_enabled(has_estimator, egui::Button::new("Reset estimator"))
                .on_hover_text("Restart the estimators from θ(0) and P(0)")
                .clicked()
            {
                self.send(LoopCommand::ResetEstimator);
            }
            if ui
                .button("Reset rig")
                .on_hover_text("Put both masses back at rest; the law keeps its state")
                .clicked()
            {
                self.send(LoopCommand::ResetRig);
            }
        });
    }

    fn reference_ui(&mut self, ui: &mut Ui) {
        let mut commits = Vec::new();
        let mut refused = Vec::new();
        for axis in 0..AXES {
            let sig = &mut self.tuning.reference[axis];
            let mut out = Edits::default();
            signal_editor(
                ui,
                ("ref", axis),
                &format!("M{} [mm]", axis + 1),
                sig,
                1e3,
                "mm",
                &mut out,
            );
            if out.commit {
                commits.push((axis, sig.clone()));
            }
            refused.append(&mut out.refused);
        }
        self.refuse(refused);
        for (axis, signal) in commits {
            self.commit_reference(axis, signal);
        }
    }

    fn disturbance_ui(&mut self, ui: &mut Ui) {
        if self.physical {
            ui.label(
                "The rig's own wheels disturb it; the bridge (protocol v1) does not command \
                 them. The shadow twin runs without disturbances, so its residual shows them.",
            );
            return;
        }
        let mut commits = Vec::new();
        let mut refused = Vec::new();
        for axis in 0..AXES {
            let d = &mut self.tuning.disturbance[axis];
            let mut out = Edits::default();
            disturbance_editor(ui, axis, d, &mut self.last_wheel_hz[axis], &mut out);
            // The rejection following the wheel: the law's tone beside the speed set.
            if let Some(r) = &self.rejection {
                ui.indent(("wheel tone", axis), |ui| {
                    ui.weak(tone_line(r, axis)).on_hover_text(
                        "The law's estimate of M's tone (it is not told the speed) and the \
                         attenuation on M's true position against the law-off twin",
                    );
                });
            }
            if out.commit {
                commits.push((axis, *d));
            }
            refused.append(&mut out.refused);
        }
        self.refuse(refused);
        for (axis, d) in commits {
            self.commit_disturbance(axis, d);
        }
    }
}

/// One line per wheel under its speed: "M1: law's tone 6.01 Hz · 41.2 dB".
fn tone_line(r: &RejectionView, axis: usize) -> String {
    let tone = if r.present[axis] && r.tone_hz[axis] > 0.0 {
        format!("{:.2} Hz", r.tone_hz[axis])
    } else {
        "none".into()
    };
    let att = match (r.attenuation_db[axis], r.settled[axis]) {
        (Some(a), true) => format!(" · {a:.1} dB"),
        (Some(a), false) => format!(" · {a:.1} dB, settling"),
        (None, _) => String::new(),
    };
    format!("M{}: law's tone {tone}{att}", axis + 1)
}

/// The rejection's live figures: per mass, the wheel's true speed, the law's tone, the internal
/// model's gain and the tracker's strength, and the attenuation against the law-off twin.
fn rejection_ui(ui: &mut Ui, r: &RejectionView) {
    let cell = |v: Option<String>| v.unwrap_or_else(|| "–".into());
    egui::Grid::new("rejection live")
        .num_columns(3)
        .spacing([12.0, 2.0])
        .show(ui, |ui| {
            ui.label("");
            for i in 0..AXES {
                ui.strong(format!("M{}", i + 1));
            }
            ui.end_row();
            let rows: [(&str, &str, [String; AXES]); 7] = [
                (
                    "wheel [Hz]",
                    "The true speed of the wheel whose tone the mass sees (its own; with it off, \
                     the other), from the simulated wheel's angle. The law is not told it.",
                    std::array::from_fn(|i| cell(r.wheel_hz[i].map(|h| format!("{h:.2}")))),
                ),
                (
                    "tone [Hz]",
                    "The law's estimated tone on this output (tone{i}_hz): its adaptive notch \
                     tracker in the band; – when it finds none",
                    std::array::from_fn(|i| {
                        cell(
                            (r.present[i] && r.tone_hz[i] > 0.0)
                                .then(|| format!("{:.2}", r.tone_hz[i])),
                        )
                    }),
                ),
                (
                    "IM gain",
                    "The internal model's gain, 0 … 1 (im{i}_gain): 1 rejects the tone fully, \
                     0 has faded out (no tone)",
                    std::array::from_fn(|i| format!("{:.2}", r.im_gain[i])),
                ),
                (
                    "strength",
                    "The tone's share of the observed in-band power, 0 … 1 (tone{i}_strength)",
                    std::array::from_fn(|i| format!("{:.2}", r.strength[i])),
                ),
                (
                    "attenuation",
                    "20·log10 of the wheel tone's amplitude on the mass's true position with \
                     the law off over that with the law on. Law off: a twin of the plant run \
                     alongside with 0 V (the same wheels and seeds, every disturbance change \
                     applied to both). Each amplitude: a lock-in at the wheel's own angle, \
                     time constant 1 s. The live counterpart of m{i}.attenuation_db.",
                    std::array::from_fn(|i| {
                        cell(r.attenuation_db[i].map(|a| format!("{a:.1} dB")))
                    }),
                ),
                (
                    "settled",
                    "Whether 3 time constants (3 s) have passed since the wheel last changed \
                     speed: before, the attenuation is still settling",
                    std::array::from_fn(|i| {
                        if r.wheel_hz[i].is_none() {
                            "–".to_string()
                        } else if r.settled[i] {
                            "yes".to_string()
                        } else {
                            "settling".to_string()
                        }
                    }),
                ),
                (
                    "tone on/off [mm]",
                    "The wheel tone's amplitude on the true position, law on / law-off twin [mm]",
                    std::array::from_fn(|i| {
                        cell(r.tone_mm[i].map(|on| match r.uncontrolled_mm[i] {
                            Some(off) => format!("{on:.3}/{off:.2}"),
                            None => format!("{on:.3}"),
                        }))
                    }),
                ),
            ];
            for (label, hover, cells) in rows {
                ui.label(label).on_hover_text(hover);
                for c in cells {
                    ui.label(c);
                }
                ui.end_row();
            }
        });
    ui.add(
        egui::Label::new(
            egui::RichText::new(format!(
                "attenuation: against a law-off twin run alongside, on the true positions \
                 (lock-in τ {LOCK_IN_TAU_S:.0} s)"
            ))
            .weak(),
        )
        .wrap(),
    );
}

/// What one parameter row did: its value when it moved or is to be sent, and refusals.
struct RowChange {
    value: Option<(ParamKey, ParamValue)>,
    commit: bool,
    refused: Vec<String>,
}

/// One parameter's row: its label (with its unit) and its editor. Returns what the user did.
fn param_row(ui: &mut Ui, p: &Param) -> Option<RowChange> {
    let e = &p.edit;
    let (unit, factor) = e.shown_as.unwrap_or((p.unit, 1.0));
    let label = if unit.is_empty() {
        p.label.clone()
    } else {
        format!("{} [{unit}]", p.label)
    };
    let mut out = Edits::default();
    let value = match &p.value {
        ParamValue::Real(v) => {
            let mut shown = v * factor;
            let mut edited = shown;
            let r = row(ui, &label, p.help, |ui| number(ui, &mut edited, e));
            take(&r, &mut shown, edited, e.min..=e.max, &label, &mut out);
            ParamValue::Real(shown / factor)
        }
        ParamValue::Count(n) => {
            let mut shown = *n as f64;
            let mut edited = shown;
            let r = row(ui, &label, p.help, |ui| number(ui, &mut edited, e));
            take(
                &r,
                &mut shown,
                edited.round(),
                e.min..=e.max,
                &label,
                &mut out,
            );
            ParamValue::Count(shown.round().max(0.0) as usize)
        }
        ParamValue::Flag(on) => {
            let mut on = *on;
            out.commit = row(ui, &label, p.help, |ui| ui.checkbox(&mut on, p.key.name)).changed();
            ParamValue::Flag(on)
        }
        ParamValue::Signal(sig) => {
            let mut sig = sig.clone();
            let id = ("ol", p.key.axis.unwrap_or(0));
            // Drawn below the law's grid (`law_ui`): its fields take the panel's whole width.
            signal_editor(ui, id, &label, &mut sig, factor, unit, &mut out);
            ParamValue::Signal(sig)
        }
    };
    (out.moved || out.commit || !out.refused.is_empty()).then(|| RowChange {
        value: (out.moved || out.commit).then_some((p.key, value)),
        commit: out.commit,
        refused: out.refused,
    })
}

/// The editor of a number as its parameter describes it: a drag field for wide ranges, else a
/// slider, with its scale and precision. Neither clamps a typed value ([`take`] refuses it).
fn number(ui: &mut Ui, v: &mut f64, e: &Edit) -> Response {
    if let Some(speed) = e.drag_speed {
        let mut d = egui::DragValue::new(v)
            .speed(speed)
            .update_while_editing(false);
        if let Some(n) = e.decimals {
            d = d.fixed_decimals(n);
        }
        return ui.add(d);
    }
    let mut s = slider(v, e.min..=e.max);
    if e.log {
        s = s.logarithmic(true);
    }
    if let Some(sp) = e.smallest_positive {
        s = s.smallest_positive(sp);
    }
    if let Some(n) = e.decimals {
        s = s.fixed_decimals(n);
    }
    if let Some(step) = e.step {
        s = s.step_by(step);
    }
    ui.add(s)
}

/// The width of a signal or disturbance field's label ("amplitude [mm]") [points].
const FIELD_LABEL_PT: f32 = 104.0;

/// The room a field's value box takes right of its rail, with the spacing ("600.000") [points].
const FIELD_VALUE_PT: f32 = 72.0;

/// The narrowest rail of a field; below it the panel scrolls sideways [points].
const MIN_SLIDER_PT: f32 = 50.0;

/// The widest rail of a field [points].
const MAX_SLIDER_PT: f32 = 160.0;

/// How a signal or disturbance field is shown.
#[derive(Debug, Clone, Copy)]
struct Field {
    /// Shown per stored unit (1e3: metres stored, millimetres shown).
    scale: f64,
    /// A logarithmic slider.
    log: bool,
    /// Most decimals shown.
    decimals: usize,
}

/// One labelled slider row of a signal or disturbance editor: `v` is stored, `field.scale`
/// times it shown, over the shown `range`.
fn number_row(
    ui: &mut Ui,
    label: &str,
    v: &mut f64,
    range: RangeInclusive<f64>,
    field: Field,
    out: &mut Edits,
) {
    let Field {
        scale,
        log,
        decimals,
    } = field;
    let mut shown = *v * scale;
    let mut edited = shown;
    let r = ui.horizontal(|ui| {
        let l = ui.add_sized(
            [FIELD_LABEL_PT, ui.spacing().interact_size.y],
            egui::Label::new(label).truncate(),
        );
        // The rail takes the room its value field leaves, so that the value is never cut.
        ui.spacing_mut().slider_width =
            (ui.available_width() - FIELD_VALUE_PT).clamp(MIN_SLIDER_PT, MAX_SLIDER_PT);
        ui.add(
            slider(&mut edited, range.clone())
                .logarithmic(log)
                .max_decimals(decimals),
        )
        .labelled_by(l.id)
    });
    take(&r.inner, &mut shown, edited, range, label, out);
    if out.moved || out.commit {
        *v = shown / scale;
    }
}
/// The signal kinds the editors offer.
const SIGNAL_KINDS: [&str; 8] = [
    "zero", "constant", "sine", "square", "step", "chirp", "prbs", "noise",
];

/// A signal of `kind` that keeps `from`'s amplitude (in signal units) where it has one.
fn signal_of_kind(kind: &str, from: &Signal, default_amp: f64) -> Signal {
    let amp = match *from {
        Signal::Constant { value } => value,
        Signal::Sine { amplitude, .. }
        | Signal::Square { amplitude, .. }
        | Signal::Step { amplitude, .. }
        | Signal::Chirp { amplitude, .. }
        | Signal::Prbs { amplitude, .. }
        | Signal::Multisine { amplitude, .. } => amplitude,
        Signal::Noise { std_dev, .. } => std_dev,
        Signal::Zero => default_amp,
    };
    let freq = match *from {
        Signal::Sine { frequency_hz, .. } | Signal::Square { frequency_hz, .. } => frequency_hz,
        _ => 0.5,
    };
    match kind {
        "constant" => Signal::Constant { value: amp },
        "sine" => Signal::Sine {
            amplitude: amp,
            frequency_hz: freq,
            phase_rad: 0.0,
            offset: 0.0,
        },
        "square" => Signal::Square {
            amplitude: amp,
            frequency_hz: freq.max(0.01),
            offset: 0.0,
        },
        "step" => Signal::Step {
            amplitude: amp,
            at_s: 0.0,
            offset: 0.0,
        },
        "chirp" => Signal::Chirp {
            amplitude: amp,
            f0_hz: 0.1,
            f1_hz: 10.0,
            duration_s: 20.0,
        },
        "prbs" => Signal::Prbs {
            amplitude: amp,
            clock_ticks: 10,
            register_bits: 15,
            seed: 0,
        },
        "noise" => Signal::Noise {
            std_dev: amp,
            cutoff_hz: 10.0,
            seed: 0,
        },
        _ => Signal::Zero,
    }
}

/// Edits a signal in place: kind, then its fields. Values are shown in `unit`, stored divided by
/// `scale` (1e3: millimetres shown, metres stored). What it did goes to `out`.
fn signal_editor(
    ui: &mut Ui,
    id: impl std::hash::Hash + std::fmt::Debug,
    label: &str,
    sig: &mut Signal,
    scale: f64,
    unit: &str,
    out: &mut Edits,
) {
    ui.vertical(|ui| {
        let mut kind = sig.kind();
        ui.horizontal(|ui| {
            let l = ui.label(label);
            egui::ComboBox::from_id_salt(id)
                .selected_text(kind)
                .width(90.0)
                .show_ui(ui, |ui| {
                    for k in SIGNAL_KINDS {
                        ui.selectable_value(&mut kind, k, k);
                    }
                })
                .response
                .labelled_by(l.id);
        });
        if kind != sig.kind() {
            *sig = signal_of_kind(kind, sig, 5.0 / scale);
            out.commit = true;
        }
        let amp_range = if scale > 1.0 { 0.0..=30.0 } else { 0.0..=9.0 };
        let amp = format!("amplitude [{unit}]");
        // Each field reports into its own record, merged: a drag of one and a commit of another
        // cannot both happen in a frame, and the signal is sent whole.
        let mut f = |ui: &mut Ui,
                     label: &str,
                     v: &mut f64,
                     range: RangeInclusive<f64>,
                     scale: f64,
                     log: bool| {
            let mut e = Edits::default();
            let field = Field {
                scale,
                log,
                decimals: 3,
            };
            number_row(ui, label, v, range, field, &mut e);
            out.moved |= e.moved;
            out.commit |= e.commit;
            out.refused.append(&mut e.refused);
        };
        match sig {
            Signal::Zero => {}
            Signal::Constant { value } => {
                f(
                    ui,
                    &format!("value [{unit}]"),
                    value,
                    amp_range,
                    scale,
                    false,
                );
            }
            Signal::Sine {
                amplitude,
                frequency_hz,
                ..
            }
            | Signal::Square {
                amplitude,
                frequency_hz,
                ..
            } => {
                f(ui, &amp, amplitude, amp_range, scale, false);
                f(ui, "frequency [Hz]", frequency_hz, 0.01..=50.0, 1.0, true);
            }
            Signal::Step {
                amplitude, at_s, ..
            } => {
                f(ui, &amp, amplitude, amp_range, scale, false);
                f(ui, "at [s]", at_s, 0.0..=600.0, 1.0, true);
            }
            Signal::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
                duration_s,
            } => {
                f(ui, &amp, amplitude, amp_range, scale, false);
                f(ui, "from [Hz]", f0_hz, 0.01..=50.0, 1.0, true);
                f(ui, "to [Hz]", f1_hz, 0.01..=50.0, 1.0, true);
                f(ui, "over [s]", duration_s, 0.1..=600.0, 1.0, true);
            }
            Signal::Prbs { amplitude, .. } | Signal::Multisine { amplitude, .. } => {
                f(ui, &amp, amplitude, amp_range, scale, false)
            }
            Signal::Noise {
                std_dev, cutoff_hz, ..
            } => {
                f(
                    ui,
                    &format!("std dev [{unit}]"),
                    std_dev,
                    amp_range,
                    scale,
                    false,
                );
                f(ui, "cut-off [Hz]", cutoff_hz, 0.1..=100.0, 1.0, true);
            }
        }
    });
}

const DISTURBANCE_KINDS: [&str; 4] = ["off", "wheel", "random wheel", "random force"];

fn disturbance_kind(d: &Disturbance) -> &'static str {
    match d {
        Disturbance::Off => "off",
        Disturbance::Wheel { .. } => "wheel",
        // A scenario's speed step or sweep is shown as a wheel; editing it makes a plain wheel.
        Disturbance::WheelStep { .. }
        | Disturbance::WheelChirp { .. }
        | Disturbance::WheelAndForce { .. } => "wheel",
        Disturbance::RandomWheel { .. } => "random wheel",
        Disturbance::RandomForce { .. } => "random force",
    }
}

fn disturbance_editor(
    ui: &mut Ui,
    axis: usize,
    d: &mut Disturbance,
    last_hz: &mut f64,
    out: &mut Edits,
) {
    ui.vertical(|ui| {
        ui.horizontal(|ui| {
            let label = ui.label(format!("Wheel {}", axis + 1)).id;
            let mut on = !matches!(d, Disturbance::Off);
            if ui
                .checkbox(&mut on, "on")
                .on_hover_text("Wheel on (at the last speed) or braked")
                .changed()
            {
                *d = if on {
                    Disturbance::Wheel { speed_hz: *last_hz }
                } else {
                    Disturbance::Off
                };
                out.commit = true;
            }
            let mut kind = disturbance_kind(d);
            egui::ComboBox::from_id_salt(("disturbance", axis))
                .selected_text(kind)
                .width(110.0)
                .show_ui(ui, |ui| {
                    for k in DISTURBANCE_KINDS {
                        ui.selectable_value(&mut kind, k, k);
                    }
                })
                .response
                .labelled_by(label);
            if kind != disturbance_kind(d) {
                *d = match kind {
                    "wheel" => Disturbance::Wheel { speed_hz: *last_hz },
                    "random wheel" => Disturbance::RandomWheel {
                        mean_hz: *last_hz,
                        spread_hz: (*last_hz * 0.5).min(*last_hz),
                        hold_s: 1.0,
                    },
                    "random force" => Disturbance::RandomForce {
                        std_dev_n: 1.0,
                        cutoff_hz: 10.0,
                    },
                    _ => Disturbance::Off,
                };
                out.commit = true;
            }
        });
        let mut f = |ui: &mut Ui, label: &str, v: &mut f64, range: RangeInclusive<f64>| {
            let mut e = Edits::default();
            let field = Field {
                scale: 1.0,
                log: false,
                decimals: 2,
            };
            number_row(ui, label, v, range, field, &mut e);
            out.moved |= e.moved;
            out.commit |= e.commit;
            out.refused.append(&mut e.refused);
        };
        match d {
            Disturbance::Off => {}
            Disturbance::Wheel { speed_hz } => {
                f(
                    ui,
                    &format!("speed {} [Hz]", axis + 1),
                    speed_hz,
                    0.0..=30.0,
                );
                if *speed_hz > 0.0 {
                    *last_hz = *speed_hz;
                }
            }
            Disturbance::WheelStep {
                speed_hz,
                to_hz,
                at_s,
            } => {
                f(ui, "speed [Hz]", speed_hz, 0.0..=30.0);
                f(ui, "to [Hz]", to_hz, 0.0..=30.0);
                f(ui, "at [s]", at_s, 0.0..=3600.0);
            }
            Disturbance::WheelAndForce {
                speed_hz,
                std_dev_n,
                cutoff_hz,
            } => {
                f(
                    ui,
                    &format!("speed {} [Hz]", axis + 1),
                    speed_hz,
                    0.0..=30.0,
                );
                f(ui, "std dev [N]", std_dev_n, 0.0..=10.0);
                f(ui, "cut-off [Hz]", cutoff_hz, 0.1..=100.0);
            }
            Disturbance::WheelChirp {
                from_hz,
                to_hz,
                over_s,
            } => {
                f(ui, "from [Hz]", from_hz, 0.0..=30.0);
                f(ui, "to [Hz]", to_hz, 0.0..=30.0);
                f(ui, "over [s]", over_s, 0.1..=3600.0);
            }
            Disturbance::RandomWheel {
                mean_hz,
                spread_hz,
                hold_s,
            } => {
                f(ui, "mean [Hz]", mean_hz, 0.0..=30.0);
                let max_spread = mean_hz.max(0.0);
                f(ui, "± [Hz]", spread_hz, 0.0..=max_spread);
                f(ui, "hold [s]", hold_s, TICK_S..=10.0);
            }
            Disturbance::RandomForce {
                std_dev_n,
                cutoff_hz,
            } => {
                f(ui, "std dev [N]", std_dev_n, 0.0..=10.0);
                f(ui, "cut-off [Hz]", cutoff_hz, 0.1..=100.0);
            }
        }
    });
}

/// The PID gains offered when switching to PID (those of the paper's PID scenario).
pub fn pid_defaults() -> [PidGains; AXES] {
    [default_pid(0), default_pid(1)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use eframe::egui::accesskit::Role;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use sim::scenario::{LawSection, LoadedScenario, PerAxis};
    use std::sync::mpsc::Receiver;

    fn paper_tuning() -> Tuning {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenarios/paper/05-vibration-suppression.toml"
        );
        let l = LoadedScenario::load(std::path::Path::new(p)).expect("the paper scenario");
        Tuning::from_scenario(&l.scenario)
    }

    fn harness<'a>() -> (Harness<'a, TuningPanel>, Receiver<LoopCommand>) {
        let (tx, rx) = Commands::channel();
        let panel = TuningPanel::new(paper_tuning(), Some(tx), "builtin:table1".into());
        let h = Harness::builder()
            .with_size([340.0, 900.0])
            .wgpu()
            .build_ui_state(|ui, p: &mut TuningPanel| p.ui(ui), panel);
        (h, rx)
    }

    #[test]
    fn choosing_a_law_sends_the_new_law() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        h.get_by_label("Law").click();
        h.run_steps(2);
        h.get_by_label("PID").click();
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        let law = sent.iter().find_map(|c| match c {
            LoopCommand::SetLaw(l) => Some(l.clone()),
            _ => None,
        });
        match law {
            Some(LawSection::Pid { m1, m2, u_max_v }) => {
                assert_eq!([m1, m2], pid_defaults());
                assert_eq!(u_max_v, 9.0);
            }
            other => panic!("expected SetLaw(Pid), got {other:?} in {sent:?}"),
        }
        assert_eq!(LawKind::of(&h.state().tuning.law), LawKind::Pid);
        // The PID's gains are now in the panel.
        assert!(h.query_by_label("Kp M1 [V/m]").is_some());
        h.snapshot("tuning_panel_pid");
    }

    #[test]
    fn a_slider_change_arrives_as_a_parameter_command() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        h.get_by_role_and_label(Role::Slider, "ζ M1")
            .set_value_accesskit(0.85);
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        assert!(
            sent.iter().any(|c| matches!(
                c,
                LoopCommand::SetParam { key, value: ParamValue::Real(v) }
                    if *key == ParamKey::axis("zeta", 0) && (*v - 0.85).abs() < 1e-9
            )),
            "{sent:?}"
        );
        match &h.state().tuning.law {
            LawSection::SelfTuning { zeta, .. } => assert_eq!(*zeta, PerAxis::Two([0.85, 0.7])),
            other => panic!("{other:?}"),
        }
        h.get_by_role_and_label(Role::Slider, "δ [mm]")
            .set_value_accesskit(0.001);
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        assert!(
            sent.iter().any(|c| matches!(
                c,
                LoopCommand::SetParam { key, value: ParamValue::Real(v) }
                    if *key == ParamKey::law("estimator.delta") && (*v - 0.001).abs() < 1e-12
            )),
            "{sent:?}"
        );
    }

    fn params_sent(rx: &Receiver<LoopCommand>) -> Vec<(ParamKey, ParamValue)> {
        rx.try_iter()
            .filter_map(|c| match c {
                LoopCommand::SetParam { key, value } => Some((key, value)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_typed_value_outside_its_range_is_refused_with_a_message() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        let before = h.state().tuning.clone();
        // ā = −3 (its range is 0.01 … 1) and d = 0 (1 … 6) were clamped to 0.01 and 1 before.
        h.get_by_role_and_label(Role::Slider, "ā")
            .set_value_accesskit(-3.0);
        h.run_steps(2);
        h.get_by_role_and_label(Role::Slider, "d [samples]")
            .set_value_accesskit(0.0);
        h.run_steps(2);
        assert!(params_sent(&rx).is_empty(), "nothing is sent");
        assert_eq!(h.state().tuning, before, "the running values stay");
        let msgs = h.state_mut().take_messages();
        assert_eq!(msgs.len(), 2, "{msgs:?}");
        assert!(
            msgs[0].contains("ā = -3 refused") && msgs[0].contains("0.01 … 1"),
            "{msgs:?}"
        );
        assert!(
            msgs[1].contains("d [samples] = 0 refused") && msgs[1].contains("1 … 6"),
            "{msgs:?}"
        );
        // The panel shows the last one too.
        assert!(
            h.query_by_label_contains("d [samples] = 0 refused")
                .is_some()
        );
        // A value inside the range goes through.
        h.get_by_role_and_label(Role::Slider, "d [samples]")
            .set_value_accesskit(3.0);
        h.run_steps(2);
        assert_eq!(
            params_sent(&rx),
            vec![(ParamKey::law("d"), ParamValue::Count(3))]
        );
        h.snapshot("tuning_panel_refused");
    }

    #[test]
    fn a_slider_applies_when_released_not_while_dragged() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        let rail = h.get_by_role_and_label(Role::Slider, "ζ M1").rect();
        let y = rail.center().y;
        let at = |f: f32| egui::pos2(rail.left() + f * rail.width(), y);
        h.hover_at(at(0.2));
        h.run_steps(1);
        h.drag_at(at(0.2));
        h.run_steps(1);
        for f in [0.3, 0.4, 0.5, 0.6] {
            h.hover_at(at(f));
            h.run_steps(1);
        }
        assert!(params_sent(&rx).is_empty(), "nothing sent while dragging");
        let shown = match &h.state().tuning.law {
            LawSection::SelfTuning { zeta, .. } => zeta.get(0),
            other => panic!("{other:?}"),
        };
        assert!(shown > 0.9, "the panel shows the dragged value: {shown}");
        h.drop_at(at(0.6));
        h.run_steps(2);
        let sent = params_sent(&rx);
        assert_eq!(sent.len(), 1, "one command on release: {sent:?}");
        assert_eq!(sent[0].0, ParamKey::axis("zeta", 0));
        assert_eq!(sent[0].1, ParamValue::Real(shown));
    }

    #[test]
    fn changes_are_undone_through_the_same_commands() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        h.get_by_role_and_label(Role::Slider, "ζ M1")
            .set_value_accesskit(0.85);
        h.run_steps(2);
        h.get_by_label("Law").click();
        h.run_steps(2);
        h.get_by_label("PID").click();
        h.run_steps(2);
        let _ = rx.try_iter().count();
        assert_eq!(h.state().undo_stack().len(), 2);
        // Ctrl+Z: the law back (the whole section, ζ = 0.85 in it).
        h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        match sent.as_slice() {
            [LoopCommand::SetLaw(LawSection::SelfTuning { zeta, .. })] => {
                assert_eq!(*zeta, PerAxis::Two([0.85, 0.7]));
            }
            other => panic!("expected the self-tuning law back, got {other:?}"),
        }
        assert_eq!(
            LawKind::of(&h.state().tuning.law),
            LawKind::SelfTuningModified
        );
        // The button: ζ M1 back to 0.7.
        h.get_by_label("Undo").click();
        h.run_steps(2);
        assert_eq!(
            params_sent(&rx),
            vec![(ParamKey::axis("zeta", 0), ParamValue::Real(0.7))]
        );
        match &h.state().tuning.law {
            LawSection::SelfTuning { zeta, .. } => assert_eq!([zeta.get(0), zeta.get(1)], [0.7; 2]),
            other => panic!("{other:?}"),
        }
        assert!(h.state().undo_stack().is_empty());
    }

    fn disturbances_sent(rx: &Receiver<LoopCommand>) -> Vec<(usize, Disturbance)> {
        rx.try_iter()
            .filter_map(|c| match c {
                LoopCommand::SetDisturbance { axis, disturbance } => Some((axis, disturbance)),
                _ => None,
            })
            .collect()
    }

    /// Issue 26 item 8: one wheel-speed drag logged two "M1 disturbance set". The press lands
    /// away from the knob, so the value jumps on the press frame already: still one command,
    /// sent on release, with the value released at.
    #[test]
    fn one_wheel_speed_drag_sends_one_disturbance_on_release() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        let rail = h.get_by_role_and_label(Role::Slider, "speed 1 [Hz]").rect();
        let y = rail.center().y;
        let at = |f: f32| egui::pos2(rail.left() + f * rail.width(), y);
        h.hover_at(at(0.5));
        h.run_steps(1);
        h.drag_at(at(0.5));
        h.run_steps(1);
        let pressed = match h.state().tuning.disturbance[0] {
            Disturbance::Wheel { speed_hz } => speed_hz,
            other => panic!("{other:?}"),
        };
        assert!(
            pressed > 8.0,
            "the press moved the value from 6 Hz: {pressed}"
        );
        assert!(
            disturbances_sent(&rx).is_empty(),
            "nothing sent on the press"
        );
        for f in [0.55, 0.6, 0.65, 0.7] {
            h.hover_at(at(f));
            h.run_steps(1);
        }
        assert!(
            disturbances_sent(&rx).is_empty(),
            "nothing sent while dragged"
        );
        h.drop_at(at(0.7));
        h.run_steps(3);
        let sent = disturbances_sent(&rx);
        let released = match h.state().tuning.disturbance[0] {
            Disturbance::Wheel { speed_hz } => speed_hz,
            other => panic!("{other:?}"),
        };
        assert!(released > pressed, "{released} after {pressed}");
        assert_eq!(
            sent,
            vec![(0, Disturbance::Wheel { speed_hz: released })],
            "one command, on release"
        );
        assert_eq!(h.state().undo_stack().len(), 1, "one undo step");
        // A click on the rail (press and release, no move) sends once too.
        h.hover_at(at(0.3));
        h.run_steps(1);
        h.drag_at(at(0.3));
        h.run_steps(1);
        h.drop_at(at(0.3));
        h.run_steps(3);
        assert_eq!(disturbances_sent(&rx).len(), 1, "one command per click");
    }

    #[test]
    fn wheel_toggle_and_reference_send_commands() {
        let (mut h, rx) = harness();
        h.run_steps(2);
        h.get_by_role_and_label(Role::Slider, "speed 1 [Hz]")
            .set_value_accesskit(8.0);
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        assert!(sent.contains(&LoopCommand::SetDisturbance {
            axis: 0,
            disturbance: Disturbance::Wheel { speed_hz: 8.0 }
        }));
        h.get_all_by_label("on").next().expect("wheel 1 on").click();
        h.run_steps(2);
        let sent: Vec<LoopCommand> = rx.try_iter().collect();
        assert!(
            sent.contains(&LoopCommand::SetDisturbance {
                axis: 0,
                disturbance: Disturbance::Off
            }),
            "{sent:?}"
        );
    }
}
