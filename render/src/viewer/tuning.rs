//! The tuning panel: the law (PID, self-tuning with LS-λ or the modified LS, fixed RST, open loop,
//! none) and all its parameters, the references and the disturbances. Each change is sent to the
//! loop thread as a command and applies at the next tick; parameters keep the law's state, a new
//! law kind rebuilds it.

use crate::live::tuning::{LawKind, default_pid, rail_v};
use crate::live::{Commands, LawParam, LoopCommand, Tuning};
use controller::estimator::EstimatorConfig;
use controller::io::AXES;
use controller::law::PidGains;
use controller::signal::Signal;
use eframe::egui::{self, Response, Ui};
use sim::config::Disturbance;
use sim::scenario::{LawSection, PerAxis};
use std::ops::RangeInclusive;

/// The panel. It edits its own copy of the settings and sends every change; when the loop
/// refuses one, the shell puts the loop's settings back with [`TuningPanel::resync`].
#[derive(Debug)]
pub struct TuningPanel {
    /// The settings as shown.
    pub tuning: Tuning,
    commands: Option<Commands>,
    fallback_model: String,
    /// Wheel speed to restore when a wheel is switched back on [Hz], per mass.
    last_wheel_hz: [f64; AXES],
    /// The loop drives a physical rig (or the emulator), whose wheels the bridge does not
    /// command: the disturbance section says so instead of offering editors.
    pub physical: bool,
}

/// A row label and its widget, the widget labelled by the row (for accessibility and tests).
fn row(ui: &mut Ui, label: &str, hover: &str, add: impl FnOnce(&mut Ui) -> Response) -> bool {
    let l = ui.label(label);
    if !hover.is_empty() {
        l.clone().on_hover_text(hover);
    }
    let r = add(ui).labelled_by(l.id);
    ui.end_row();
    r.changed()
}

fn slider<'a>(v: &'a mut f64, range: RangeInclusive<f64>) -> egui::Slider<'a> {
    egui::Slider::new(v, range).clamping(egui::SliderClamping::Edits)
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
            tuning,
            commands,
            fallback_model,
            physical: false,
        }
    }

    /// Shows the loop's settings again (after it refused a change).
    pub fn resync(&mut self, tuning: &Tuning) {
        self.tuning = tuning.clone();
    }

    fn send(&self, c: LoopCommand) {
        if let Some(tx) = &self.commands {
            tx.send(c);
        }
    }

    fn param(&self, p: LawParam) {
        self.send(LoopCommand::SetParam(p));
    }

    /// The whole panel (scrolls when taller than `ui`).
    pub fn ui(&mut self, ui: &mut Ui) {
        let editable = self.commands.is_some();
        egui::ScrollArea::vertical()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                ui.add_enabled_ui(editable, |ui| {
                    egui::CollapsingHeader::new("Control law")
                        .default_open(true)
                        .show(ui, |ui| self.law_ui(ui));
                    egui::CollapsingHeader::new("Reference")
                        .default_open(true)
                        .show(ui, |ui| self.reference_ui(ui));
                    egui::CollapsingHeader::new("Disturbance")
                        .default_open(true)
                        .show(ui, |ui| self.disturbance_ui(ui));
                });
            });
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
            self.send(LoopCommand::SetLaw(section));
        }
        let mut params: Vec<LawParam> = Vec::new();
        let law = &mut self.tuning.law;
        egui::Grid::new("law params")
            .num_columns(2)
            .spacing([8.0, 4.0])
            .show(ui, |ui| match law {
                LawSection::SelfTuning {
                    estimator,
                    zeta,
                    wn_rad_per_s,
                    d,
                    ..
                } => {
                    design_rows(ui, zeta, wn_rad_per_s, d, &mut params);
                    estimator_rows(ui, estimator, &mut params);
                }
                LawSection::FixedRst {
                    zeta,
                    wn_rad_per_s,
                    d,
                    ..
                } => design_rows(ui, zeta, wn_rad_per_s, d, &mut params),
                LawSection::Pid { m1, m2, .. } => {
                    pid_rows(ui, 0, m1, &mut params);
                    pid_rows(ui, 1, m2, &mut params);
                }
                LawSection::OpenLoop { m1, m2, .. } => {
                    for (axis, sig) in [m1, m2].into_iter().enumerate() {
                        let l = ui.label(format!("u{} [V]", axis + 1));
                        let changed = signal_editor(ui, ("ol", axis), l.id, sig, 1.0, "V");
                        ui.end_row();
                        if changed {
                            params.push(LawParam::OpenLoopSignal {
                                axis,
                                signal: sig.clone(),
                            });
                        }
                    }
                }
                LawSection::None => {
                    ui.weak("0 V on both motors");
                    ui.end_row();
                }
            });
        // The rail and conditioning, common to the laws that have them.
        if !matches!(self.tuning.law, LawSection::None) {
            egui::Grid::new("law common")
                .num_columns(2)
                .spacing([8.0, 4.0])
                .show(ui, |ui| {
                    let mut u = rail_v(&self.tuning.law);
                    if row(
                        ui,
                        "Saturation [V]",
                        "The law's own output rail (the rig's stage saturates at ±9 V anyway)",
                        |ui| ui.add(slider(&mut u, 0.5..=9.0).fixed_decimals(1)),
                    ) {
                        params.push(LawParam::UMax(u));
                    }
                    if let LawSection::FixedRst { conditioning, .. }
                    | LawSection::SelfTuning { conditioning, .. } = &mut self.tuning.law
                        && row(
                            ui,
                            "Anti-windup",
                            "Back-calculate the RST state when u saturates (off: the paper's plain law)",
                            |ui| ui.checkbox(conditioning, "conditioning"),
                        ) {
                            params.push(LawParam::Conditioning(*conditioning));
                        }
                });
        }
        for p in params {
            // Keep the panel's copy consistent with what is sent (the rail is stored here).
            let _ = self.tuning.apply(&p);
            self.param(p);
        }
        ui.horizontal(|ui| {
            let st = matches!(self.tuning.law, LawSection::SelfTuning { .. });
            if ui
                .add_enabled(st, egui::Button::new("Reset estimator"))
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
        egui::Grid::new("references")
            .num_columns(2)
            .spacing([8.0, 4.0])
            .show(ui, |ui| {
                for axis in 0..AXES {
                    let l = ui.label(format!("M{} [mm]", axis + 1));
                    let sig = &mut self.tuning.reference[axis];
                    let changed = signal_editor(ui, ("ref", axis), l.id, sig, 1e3, "mm");
                    ui.end_row();
                    if changed {
                        let signal = sig.clone();
                        self.send(LoopCommand::SetReference { axis, signal });
                    }
                }
            });
    }

    fn disturbance_ui(&mut self, ui: &mut Ui) {
        if self.physical {
            ui.label(
                "The rig's own wheels disturb it; the bridge (protocol v1) does not command \
                 them. The shadow twin runs without disturbances, so its residual shows them.",
            );
            return;
        }
        egui::Grid::new("disturbances")
            .num_columns(2)
            .spacing([8.0, 4.0])
            .show(ui, |ui| {
                for axis in 0..AXES {
                    let l = ui.label(format!("Wheel {}", axis + 1));
                    let d = &mut self.tuning.disturbance[axis];
                    let changed =
                        disturbance_editor(ui, axis, l.id, d, &mut self.last_wheel_hz[axis]);
                    ui.end_row();
                    if changed {
                        let disturbance = *d;
                        self.send(LoopCommand::SetDisturbance { axis, disturbance });
                    }
                }
            });
    }
}

fn design_rows(
    ui: &mut Ui,
    zeta: &mut PerAxis,
    wn: &mut PerAxis,
    d: &mut usize,
    params: &mut Vec<LawParam>,
) {
    for axis in 0..AXES {
        let mut z = zeta.get(axis);
        if row(
            ui,
            &format!("ζ M{}", axis + 1),
            "Damping ratio of the desired closed-loop poles",
            |ui| ui.add(slider(&mut z, 0.1..=2.0).fixed_decimals(2)),
        ) {
            crate::live::tuning::set_axis(zeta, axis, z);
            params.push(LawParam::Zeta { axis, value: z });
        }
    }
    for axis in 0..AXES {
        let mut w = wn.get(axis);
        if row(
            ui,
            &format!("ωn M{} [rad/s]", axis + 1),
            "Natural frequency of the desired closed-loop poles",
            |ui| {
                ui.add(
                    slider(&mut w, 10.0..=1200.0)
                        .logarithmic(true)
                        .fixed_decimals(0),
                )
            },
        ) {
            crate::live::tuning::set_axis(wn, axis, w);
            params.push(LawParam::Wn {
                axis,
                value_rad_per_s: w,
            });
        }
    }
    let mut dv = *d as f64;
    if row(
        ui,
        "d [samples]",
        "Delay from command to output, counting the model's own sample (paper: 2)",
        |ui| ui.add(slider(&mut dv, 1.0..=6.0).step_by(1.0).fixed_decimals(0)),
    ) {
        *d = dv.round().max(1.0) as usize;
        params.push(LawParam::Delay(*d));
    }
}

fn estimator_rows(ui: &mut Ui, e: &mut EstimatorConfig, params: &mut Vec<LawParam>) {
    match e {
        EstimatorConfig::RlsForgetting { lambda, p0 } => {
            if row(ui, "λ", "Forgetting factor (paper: 0.995)", |ui| {
                ui.add(slider(lambda, 0.9..=1.0).fixed_decimals(4))
            }) {
                params.push(LawParam::Lambda(*lambda));
            }
            if row(
                ui,
                "P(0)",
                "P(0) = p0·I, used from the next estimator reset",
                |ui| ui.add(slider(p0, 1e-4..=10.0).logarithmic(true)),
            ) {
                params.push(LawParam::P0(*p0));
            }
        }
        EstimatorConfig::ConstantTraceDeadZone {
            c1,
            c2,
            a_bar,
            delta,
            p0,
            ..
        } => {
            if row(ui, "C1", "Constant trace of P (paper: 0.001)", |ui| {
                ui.add(slider(c1, 1e-6..=1.0).logarithmic(true))
            }) {
                params.push(LawParam::C1(*c1));
            }
            if row(ui, "C2", "Floor added to P's diagonal (paper: 0)", |ui| {
                ui.add(
                    slider(c2, 0.0..=0.01)
                        .logarithmic(true)
                        .smallest_positive(1e-8),
                )
            }) {
                params.push(LawParam::C2(*c2));
            }
            if row(ui, "ā", "Gain outside the dead zone (paper: 1)", |ui| {
                ui.add(slider(a_bar, 0.01..=1.0).fixed_decimals(2))
            }) {
                params.push(LawParam::ABar(*a_bar));
            }
            if row(
                ui,
                "δ [mm]",
                "Dead zone: no update while |e| ≤ 2δ (paper: 0.0001 mm)",
                |ui| {
                    ui.add(
                        slider(delta, 0.0..=0.1)
                            .logarithmic(true)
                            .smallest_positive(1e-6),
                    )
                },
            ) {
                params.push(LawParam::Delta(*delta));
            }
            if row(
                ui,
                "P(0)",
                "P(0) = p0·I, used from the next estimator reset",
                |ui| ui.add(slider(p0, 1e-4..=10.0).logarithmic(true)),
            ) {
                params.push(LawParam::P0(*p0));
            }
        }
    }
}

fn pid_rows(ui: &mut Ui, axis: usize, g: &mut PidGains, params: &mut Vec<LawParam>) {
    let m = axis + 1;
    let mut changed = false;
    changed |= row(ui, &format!("Kp M{m} [V/m]"), "Proportional gain", |ui| {
        ui.add(
            egui::DragValue::new(&mut g.kp_v_per_m)
                .speed(5.0)
                .range(0.0..=1e5),
        )
    });
    changed |= row(ui, &format!("Ki M{m} [V/(m·s)]"), "Integral gain", |ui| {
        ui.add(
            egui::DragValue::new(&mut g.ki_v_per_m_s)
                .speed(10.0)
                .range(0.0..=1e6),
        )
    });
    changed |= row(ui, &format!("Kd M{m} [V·s/m]"), "Derivative gain", |ui| {
        ui.add(
            egui::DragValue::new(&mut g.kd_v_s_per_m)
                .speed(0.1)
                .range(0.0..=1e3),
        )
    });
    changed |= row(
        ui,
        &format!("Tf M{m} [ms]"),
        "Derivative filter time constant",
        |ui| {
            let mut ms = g.derivative_filter_s * 1e3;
            let r = ui.add(
                egui::DragValue::new(&mut ms)
                    .speed(0.05)
                    .range(0.1..=1000.0),
            );
            g.derivative_filter_s = ms * 1e-3;
            r
        },
    );
    if changed {
        params.push(LawParam::PidGains { axis, gains: *g });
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
        | Signal::Prbs { amplitude, .. } => amplitude,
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
/// `scale` (1e3: millimetres shown, metres stored). Returns true when anything changed.
fn signal_editor(
    ui: &mut Ui,
    id: impl std::hash::Hash + std::fmt::Debug,
    label: egui::Id,
    sig: &mut Signal,
    scale: f64,
    unit: &str,
) -> bool {
    let mut changed = false;
    ui.vertical(|ui| {
        let mut kind = sig.kind();
        egui::ComboBox::from_id_salt(id)
            .selected_text(kind)
            .width(90.0)
            .show_ui(ui, |ui| {
                for k in SIGNAL_KINDS {
                    ui.selectable_value(&mut kind, k, k);
                }
            })
            .response
            .labelled_by(label);
        if kind != sig.kind() {
            *sig = signal_of_kind(kind, sig, 5.0 / scale);
            changed = true;
        }
        let amp_range = if scale > 1.0 { 0.0..=30.0 } else { 0.0..=9.0 };
        let scaled = |ui: &mut Ui, label: &str, v: &mut f64, range: RangeInclusive<f64>| {
            let mut shown = *v * scale;
            let r = ui.horizontal(|ui| {
                let l = ui.label(label);
                ui.add(slider(&mut shown, range).max_decimals(3))
                    .labelled_by(l.id)
            });
            if r.inner.changed() {
                *v = shown / scale;
            }
            r.inner.changed()
        };
        let plain = |ui: &mut Ui, label: &str, v: &mut f64, range: RangeInclusive<f64>| {
            ui.horizontal(|ui| {
                let l = ui.label(label);
                ui.add(slider(v, range).logarithmic(true).max_decimals(3))
                    .labelled_by(l.id)
            })
            .inner
            .changed()
        };
        let amp = format!("amplitude [{unit}]");
        changed |= match sig {
            Signal::Zero => false,
            Signal::Constant { value } => scaled(ui, &format!("value [{unit}]"), value, amp_range),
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
                scaled(ui, &amp, amplitude, amp_range)
                    | plain(ui, "frequency [Hz]", frequency_hz, 0.01..=50.0)
            }
            Signal::Step {
                amplitude, at_s, ..
            } => scaled(ui, &amp, amplitude, amp_range) | plain(ui, "at [s]", at_s, 0.0..=600.0),
            Signal::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
                duration_s,
            } => {
                scaled(ui, &amp, amplitude, amp_range)
                    | plain(ui, "from [Hz]", f0_hz, 0.01..=50.0)
                    | plain(ui, "to [Hz]", f1_hz, 0.01..=50.0)
                    | plain(ui, "over [s]", duration_s, 0.1..=600.0)
            }
            Signal::Prbs { amplitude, .. } => scaled(ui, &amp, amplitude, amp_range),
            Signal::Noise {
                std_dev, cutoff_hz, ..
            } => {
                scaled(ui, &format!("std dev [{unit}]"), std_dev, amp_range)
                    | plain(ui, "cut-off [Hz]", cutoff_hz, 0.1..=100.0)
            }
        };
    });
    changed
}

const DISTURBANCE_KINDS: [&str; 4] = ["off", "wheel", "random wheel", "random force"];

fn disturbance_kind(d: &Disturbance) -> &'static str {
    match d {
        Disturbance::Off => "off",
        Disturbance::Wheel { .. } => "wheel",
        Disturbance::RandomWheel { .. } => "random wheel",
        Disturbance::RandomForce { .. } => "random force",
    }
}

fn disturbance_editor(
    ui: &mut Ui,
    axis: usize,
    label: egui::Id,
    d: &mut Disturbance,
    last_hz: &mut f64,
) -> bool {
    let mut changed = false;
    ui.vertical(|ui| {
        ui.horizontal(|ui| {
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
                changed = true;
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
                changed = true;
            }
        });
        let field = |ui: &mut Ui, label: &str, v: &mut f64, range: RangeInclusive<f64>| {
            ui.horizontal(|ui| {
                let l = ui.label(label);
                ui.add(slider(v, range).max_decimals(2)).labelled_by(l.id)
            })
            .inner
            .changed()
        };
        match d {
            Disturbance::Off => {}
            Disturbance::Wheel { speed_hz } => {
                changed |= field(
                    ui,
                    &format!("speed {} [Hz]", axis + 1),
                    speed_hz,
                    0.0..=30.0,
                );
                if *speed_hz > 0.0 {
                    *last_hz = *speed_hz;
                }
            }
            Disturbance::RandomWheel {
                mean_hz,
                spread_hz,
                hold_s,
            } => {
                changed |= field(ui, "mean [Hz]", mean_hz, 0.0..=30.0);
                let max_spread = mean_hz.max(0.0);
                changed |= field(ui, "± [Hz]", spread_hz, 0.0..=max_spread);
                changed |= field(ui, "hold [s]", hold_s, 0.0025..=10.0);
            }
            Disturbance::RandomForce {
                std_dev_n,
                cutoff_hz,
            } => {
                changed |= field(ui, "std dev [N]", std_dev_n, 0.0..=10.0);
                changed |= field(ui, "cut-off [Hz]", cutoff_hz, 0.1..=100.0);
            }
        }
    });
    changed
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
    use sim::scenario::LoadedScenario;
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
                LoopCommand::SetParam(LawParam::Zeta { axis: 0, value }) if (*value - 0.85).abs() < 1e-9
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
                LoopCommand::SetParam(LawParam::Delta(v)) if (*v - 0.001).abs() < 1e-12
            )),
            "{sent:?}"
        );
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
