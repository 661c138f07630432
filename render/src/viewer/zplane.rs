//! The z-plane panel: the unit circle, the desired closed-loop poles, the achieved closed-loop
//! poles, the estimated model's open-loop poles and zeros (live as the estimator moves), the
//! controller's own poles, the Diophantine condition number and a flag when the last good
//! controller is held.

use crate::live::ZPlaneData;
use controller::law::FallbackReason;
use eframe::egui::{self, Color32, RichText, Ui};
use egui_plot::{Line, MarkerShape, Plot, PlotPoint, Points};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Marker colours: each series its own, so that a pole (×) and a zero (○) differ in colour as
/// well as in shape.
const DESIRED: Color32 = Color32::from_rgb(0xf2, 0xf2, 0xf2);
const CLOSED: Color32 = Color32::from_rgb(0x4c, 0x9b, 0xe8);
const MODEL_POLE: Color32 = Color32::from_rgb(0xff, 0x9f, 0x43);
const MODEL_ZERO: Color32 = Color32::from_rgb(0x2e, 0xd8, 0xc3);
const CONTROLLER: Color32 = Color32::from_rgb(0xb7, 0x8c, 0xf0);
const HELD: Color32 = Color32::from_rgb(0xe5, 0x48, 0x4d);
/// Outside the unit circle: an unstable pole, a non-minimum-phase zero.
const OUTSIDE: Color32 = Color32::from_rgb(0xff, 0x5c, 0x5c);

/// Marker radius [points].
const MARKER_R: f32 = 6.0;

/// One series of markers: its legend name (the marker's glyph first, so that the legend, whose
/// icons are plain dots, says which shape is which), shape, fill, size and colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend name, e.g. `× model poles`.
    pub name: &'static str,
    /// Marker shape.
    pub shape: MarkerShape,
    /// Filled marker.
    pub filled: bool,
    /// Marker radius [points].
    pub radius: f32,
    /// Colour.
    pub color: Color32,
    /// The points [Re, Im].
    pub points: Vec<[f64; 2]>,
}

/// The marker series of a design, in drawing order: zeros (○) and poles (×) of the estimate in
/// different colours, the desired poles (◇), the achieved closed-loop poles (●, red while a
/// controller is held), and with `controller` the roots of det R (+).
pub fn series(d: &ZPlaneData, controller: bool) -> Vec<Series> {
    let mut v = vec![
        Series {
            name: "○ model zeros",
            shape: MarkerShape::Circle,
            filled: false,
            radius: MARKER_R,
            color: MODEL_ZERO,
            points: points(&d.model_zeros),
        },
        Series {
            name: "× model poles",
            shape: MarkerShape::Cross,
            filled: true,
            radius: MARKER_R,
            color: MODEL_POLE,
            points: points(&d.model_poles),
        },
        Series {
            name: "◇ desired poles",
            shape: MarkerShape::Diamond,
            filled: false,
            radius: MARKER_R + 2.0,
            color: DESIRED,
            points: points(&d.desired),
        },
        Series {
            name: "● closed-loop poles",
            shape: MarkerShape::Circle,
            filled: true,
            radius: MARKER_R - 2.0,
            color: if d.held { HELD } else { CLOSED },
            points: points(&d.closed_loop),
        },
    ];
    if controller {
        v.push(Series {
            name: "+ det R roots",
            shape: MarkerShape::Plus,
            filled: true,
            radius: MARKER_R,
            color: CONTROLLER,
            points: points(&d.controller),
        });
    }
    v
}

/// How many of `v` lie outside the unit circle (|z| > 1 + 1e-9).
fn outside(v: &[Complex<f64>]) -> usize {
    v.iter().filter(|z| z.norm() > 1.0 + 1e-9).count()
}

/// What the z-plane panel shows (persisted).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ZPlaneOptions {
    /// Fit the view to the poles and z = 1 (at 400 Hz the rig's poles crowd near z = 1) instead
    /// of the whole unit disc; the fitted view follows the poles. Default on.
    pub zoom_near_one: bool,
    /// Draw the controller's own poles (roots of det R; often outside the circle). Default off.
    pub show_controller: bool,
}

impl Default for ZPlaneOptions {
    fn default() -> Self {
        Self {
            zoom_near_one: true,
            show_controller: false,
        }
    }
}

/// The panel.
#[derive(Debug, Default)]
pub struct ZPlanePanel {
    /// Persisted options.
    pub options: ZPlaneOptions,
    /// The analysis to draw (set by the shell each frame).
    pub data: Option<Arc<ZPlaneData>>,
    /// The tick period [s], for pole frequencies in the hover readout. Default 2.5 ms.
    pub dt_s: Option<f64>,
    /// Why there is nothing to draw (the law has no design), set by the shell.
    pub no_design_reason: Option<String>,
}

fn points(v: &[Complex<f64>]) -> Vec<[f64; 2]> {
    v.iter()
        .filter(|z| z.re.is_finite() && z.im.is_finite())
        .map(|z| [z.re, z.im])
        .collect()
}

fn max_abs(v: &[Complex<f64>]) -> f64 {
    v.iter().map(|z| z.norm()).fold(0.0, f64::max)
}

impl ZPlanePanel {
    /// Header (options and figures), then the plot in the rest of `ui`.
    pub fn ui(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            ui.strong("z-plane");
            ui.checkbox(&mut self.options.zoom_near_one, "Fit poles")
                .on_hover_text(
                    "Follow the poles and z = 1 (zeros may fall outside); off: the whole unit \
                     disc, free to pan and zoom",
                );
            ui.checkbox(&mut self.options.show_controller, "det R roots")
                .on_hover_text("The controller's own poles (R⁻¹ is unstable if any |z| > 1)");
        });
        match self.data.clone() {
            Some(d) => {
                self.figures_ui(ui, &d);
                self.key_ui(ui, &d);
                self.plot_ui(ui, Some(&d));
            }
            None => {
                ui.weak(
                    self.no_design_reason
                        .as_deref()
                        .unwrap_or("no design to show"),
                );
                self.plot_ui(ui, None);
            }
        }
    }

    fn figures_ui(&self, ui: &mut Ui, d: &ZPlaneData) {
        ui.horizontal_wrapped(|ui| {
            match d.condition {
                Some(c) => unbroken(ui, RichText::new(format!("cond {c:.2e}")).monospace())
                    .on_hover_text("1-norm condition number of the last good Diophantine solve"),
                None => unbroken(ui, RichText::new("cond –").monospace()),
            };
            ui.separator();
            if let Some(reason) = d.supervisor {
                let fig = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.3}"));
                let (label, hover) = match reason {
                    FallbackReason::PredictionError => (
                        "SUPERVISOR: prediction error, on the fallback controller",
                        "the prediction error's windowed RMS exceeded its bound: the law applies \
                         its fallback (θ(0)'s controller or the last good one) until a whole \
                         window predicts within the bound again"
                            .to_string(),
                    ),
                    FallbackReason::InternalModel => (
                        "SUPERVISOR: internal model faded out",
                        format!(
                            "with the tones' internal model the loop's modulus margin would be                              {}, below its minimum: the Q sections fade out and the central                              controller acts alone until a judgement passes",
                            fig(d.modulus_margin)
                        ),
                    ),
                    _ => (
                        "SUPERVISOR: last good controller",
                        format!(
                            "the supervisor refused the last redesign: {}; its modulus margin \
                             {}, largest |root| of det R {}",
                            reason.describe(),
                            fig(d.modulus_margin),
                            fig(d.max_r_root)
                        ),
                    ),
                };
                ui.label(
                    RichText::new(label)
                        .color(Color32::WHITE)
                        .background_color(HELD)
                        .strong(),
                )
                .on_hover_text(hover);
            } else if d.held {
                ui.label(
                    RichText::new("HELD: last good controller")
                        .color(Color32::WHITE)
                        .background_color(HELD)
                        .strong(),
                )
                .on_hover_text(d.error.as_deref().unwrap_or("the last redesign failed"));
            } else {
                unbroken(
                    ui,
                    RichText::new("design ok").color(Color32::from_rgb(0x3c, 0xc0, 0x86)),
                );
            }
            if d.held_ticks > 0 {
                unbroken(
                    ui,
                    RichText::new(format!("{} held ticks", d.held_ticks)).weak(),
                );
            }
            // Unstable model poles and non-minimum-phase zeros, counted apart.
            let (up, nmp) = (outside(&d.model_poles), outside(&d.model_zeros));
            if up > 0 || nmp > 0 {
                ui.separator();
            }
            // Each figure is one unbroken label: in a narrow panel the figures move to the next
            // line whole, never split between two.
            if up > 0 {
                // Monospace: the marker glyphs are in its font (Hack), not in the proportional one.
                unbroken(
                    ui,
                    RichText::new(format!("{up} {} ×", plural(up, "unstable pole")))
                        .monospace()
                        .color(OUTSIDE),
                )
                .on_hover_text(
                    "Unstable open-loop poles: poles of the estimate outside the unit circle",
                );
            }
            if nmp > 0 {
                unbroken(
                    ui,
                    RichText::new(format!("{nmp} {} ○", plural(nmp, "NMP zero")))
                        .monospace()
                        .color(MODEL_ZERO),
                )
                .on_hover_text(
                    "Non-minimum-phase zeros: zeros of the estimate outside the unit \
                     circle; the design must not cancel them",
                );
            }
            if !d.controller.is_empty() {
                ui.separator();
                let r = max_abs(&d.controller);
                let text = format!("max |det R root| {r:.2}");
                if r > 1.0 {
                    unbroken(ui, RichText::new(text).color(MODEL_POLE)).on_hover_text(
                        "R⁻¹ is unstable: the loop relies on feedback to stay bounded",
                    );
                } else {
                    unbroken(ui, RichText::new(text).weak());
                }
            }
        });
    }

    /// The key of the markers, above the plot (a legend inside it covered the poles at the
    /// origin): each series' glyph and name in its colour.
    fn key_ui(&self, ui: &mut Ui, d: &ZPlaneData) {
        ui.horizontal_wrapped(|ui| {
            ui.spacing_mut().item_spacing.x = 10.0;
            for m in series(d, self.options.show_controller) {
                // Monospace: its font (Hack) has the marker glyphs × ○ ◇ ●. Short words, so
                // that the key takes one line in the column's default width.
                unbroken(
                    ui,
                    RichText::new(key_word(m.name)).monospace().color(m.color),
                )
                .on_hover_text(m.name);
            }
        });
    }

    /// The box around the poles drawn and z = 1, padded [Re, Im].
    fn fitted_bounds(&self, d: &ZPlaneData) -> ([f64; 2], [f64; 2]) {
        let mut lo = [1.0f64, 0.0f64];
        let mut hi = [1.0f64, 0.0f64];
        let mut all: Vec<&Complex<f64>> = d
            .desired
            .iter()
            .chain(&d.closed_loop)
            .chain(&d.model_poles)
            .collect();
        if self.options.show_controller {
            all.extend(&d.controller);
        }
        for z in all.into_iter().filter(|z| z.norm() < 3.0) {
            lo = [lo[0].min(z.re), lo[1].min(z.im)];
            hi = [hi[0].max(z.re), hi[1].max(z.im)];
        }
        let pad = 0.12 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.05);
        ([lo[0] - pad, lo[1] - pad], [hi[0] + pad, hi[1] + pad])
    }

    fn plot_ui(&self, ui: &mut Ui, d: Option<&ZPlaneData>) {
        let dt = self.dt_s.unwrap_or(controller::io::TICK_S);
        // A different id per zoom, so each keeps its own bounds.
        let name = if self.options.zoom_near_one {
            "z-plane near 1"
        } else {
            "z-plane"
        };
        // No legend inside the plot: the key is above it ([`ZPlanePanel::key_ui`]).
        let mut plot = Plot::new(name)
            .data_aspect(1.0)
            .x_axis_label("Re z")
            .y_axis_label("Im z")
            .allow_scroll(false)
            .label_formatter(move |hover| {
                let p: PlotPoint = match hover {
                    egui_plot::HoverPosition::NearDataPoint { position, .. }
                    | egui_plot::HoverPosition::Elsewhere { position } => *position,
                };
                let z = Complex::new(p.x, p.y);
                let f = z.arg().abs() / (std::f64::consts::TAU * dt);
                Some(format!(
                    "z = {:.4} {:+.4}i\n|z| = {:.4}, {f:.1} Hz",
                    p.x,
                    p.y,
                    z.norm()
                ))
            });
        let fit = if self.options.zoom_near_one {
            d.map(|d| self.fitted_bounds(d))
        } else {
            None
        };
        if fit.is_some() {
            plot = plot
                .allow_drag(false)
                .allow_zoom(false)
                .allow_double_click_reset(false);
        } else {
            plot = plot
                .default_x_bounds(-1.25, 1.25)
                .default_y_bounds(-1.25, 1.25);
        }
        plot.show(ui, |p| {
            if let Some((min, max)) = fit {
                p.set_plot_bounds(egui_plot::PlotBounds::from_min_max(min, max));
            }
            let circle: Vec<[f64; 2]> = (0..=256)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / 256.0;
                    [a.cos(), a.sin()]
                })
                .collect();
            p.line(
                Line::new("unit circle", circle)
                    .color(Color32::from_gray(120))
                    .width(1.0),
            );
            let Some(d) = d else {
                return;
            };
            for m in series(d, self.options.show_controller) {
                p.points(
                    Points::new(m.name, m.points)
                        .shape(m.shape)
                        .filled(m.filled)
                        .radius(m.radius)
                        .color(m.color),
                );
            }
        });
    }
}

/// The key's short word for a series: its glyph and the name's last word(s) (`○ zeros`).
fn key_word(name: &str) -> &str {
    match name {
        "○ model zeros" => "○ zeros",
        "× model poles" => "× poles",
        "◇ desired poles" => "◇ desired",
        "● closed-loop poles" => "● closed loop",
        "+ det R roots" => "+ det R",
        other => other,
    }
}

/// A label that never breaks inside (in a wrapped row it moves to the next line whole).
fn unbroken(ui: &mut Ui, text: RichText) -> egui::Response {
    ui.add(egui::Label::new(text).wrap_mode(egui::TextWrapMode::Extend))
}

/// `noun` in the singular for 1, else with an "s".
fn plural(n: usize, noun: &str) -> String {
    if n == 1 {
        noun.to_string()
    } else {
        format!("{noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::arx::ArxModel;
    use controller::design::{DesignSpec, design};
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    fn table1_data(held: bool) -> ZPlaneData {
        let m = ArxModel::from_toml_str(sim::scenario::TABLE1_TOML, "t").expect("table 1");
        let r = design(&m, &DesignSpec::default()).expect("design");
        let mut d = ZPlaneData::from_report(1.0, &r, None);
        d.held = held;
        d.error = held.then(|| "ill-conditioned".to_string());
        d
    }

    #[test]
    fn shows_condition_and_the_held_flag() {
        let panel = ZPlanePanel {
            data: Some(Arc::new(table1_data(true))),
            ..Default::default()
        };
        let mut h = Harness::builder()
            .with_size([420.0, 420.0])
            .wgpu()
            .build_ui_state(|ui, p: &mut ZPlanePanel| p.ui(ui), panel);
        h.run_steps(2);
        assert!(h.query_by_label_contains("HELD").is_some());
        assert!(h.query_by_label_contains("cond").is_some());
        h.snapshot("zplane_held");
        h.state_mut().data = Some(Arc::new(table1_data(false)));
        h.run_steps(2);
        assert!(h.query_by_label_contains("HELD").is_none());
        assert!(h.query_by_label("design ok").is_some());
    }

    #[test]
    fn a_supervisor_fallback_says_which_criterion_tripped() {
        let status = |reason| controller::law::DesignStatus {
            supervisor_fallback: true,
            supervisor_reason: Some(reason),
            modulus_margin: Some(0.12),
            max_r_root: Some(0.7),
            ..Default::default()
        };
        let m = ArxModel::from_toml_str(sim::scenario::TABLE1_TOML, "t").expect("table 1");
        let r = design(&m, &DesignSpec::default()).expect("design");
        let margin = ZPlaneData::from_report(1.0, &r, Some(&status(FallbackReason::ModulusMargin)));
        assert!(margin.held, "a fallback also colours the poles as held");
        assert_eq!(margin.supervisor, Some(FallbackReason::ModulusMargin));
        let mut h = Harness::builder()
            .with_size([520.0, 420.0])
            .wgpu()
            .build_ui_state(
                |ui, p: &mut ZPlanePanel| p.ui(ui),
                ZPlanePanel {
                    data: Some(Arc::new(margin)),
                    ..Default::default()
                },
            );
        h.run_steps(2);
        assert!(h.query_by_label_contains("SUPERVISOR: last good").is_some());
        assert!(h.query_by_label_contains("HELD").is_none());
        let pe = ZPlaneData::from_report(1.0, &r, Some(&status(FallbackReason::PredictionError)));
        h.state_mut().data = Some(Arc::new(pe));
        h.run_steps(2);
        assert!(
            h.query_by_label_contains("SUPERVISOR: prediction error")
                .is_some()
        );
        h.snapshot("zplane_supervisor");
        // The flag cleared: the reason no longer shows, whatever the status still holds.
        let mut cleared = status(FallbackReason::PredictionError);
        cleared.supervisor_fallback = false;
        let ok = ZPlaneData::from_report(1.0, &r, Some(&cleared));
        assert_eq!(ok.supervisor, None);
        h.state_mut().data = Some(Arc::new(ok));
        h.run_steps(2);
        assert!(h.query_by_label_contains("SUPERVISOR").is_none());
        assert!(h.query_by_label("design ok").is_some());
    }

    #[test]
    fn zeros_and_poles_differ_in_shape_and_colour_and_the_legend_says_which() {
        let d = table1_data(false);
        let s = series(&d, true);
        let zeros = s.iter().find(|x| x.name.contains("zeros")).expect("zeros");
        let poles = s
            .iter()
            .find(|x| x.name.contains("model poles"))
            .expect("poles");
        assert_eq!((zeros.shape, zeros.filled), (MarkerShape::Circle, false));
        assert_eq!(poles.shape, MarkerShape::Cross);
        assert_ne!(zeros.color, poles.color);
        assert!(zeros.name.starts_with('○') && poles.name.starts_with('×'));
        // Every series has its own colour.
        for (i, a) in s.iter().enumerate() {
            for b in &s[i + 1..] {
                assert_ne!(a.color, b.color, "{} and {}", a.name, b.name);
            }
        }
        // An unstable pole and a non-minimum-phase zero are counted apart.
        let mut d = d;
        d.model_poles.push(Complex::new(1.2, 0.0));
        d.model_zeros.push(Complex::new(-1.5, 0.0));
        let panel = ZPlanePanel {
            data: Some(Arc::new(d)),
            ..Default::default()
        };
        let mut h = Harness::builder()
            .with_size([520.0, 460.0])
            .wgpu()
            .build_ui_state(|ui, p: &mut ZPlanePanel| p.ui(ui), panel);
        h.run_steps(2);
        assert!(h.query_by_label("○ zeros").is_some());
        assert!(h.query_by_label("× poles").is_some());
        // Counted in words, each figure one unbroken label.
        assert!(h.query_by_label("1 unstable pole ×").is_some());
        let nmp = outside(&h.state().data.as_ref().expect("data").model_zeros);
        assert!(nmp >= 1);
        let want = format!("{nmp} NMP zero{} ○", if nmp == 1 { "" } else { "s" });
        assert!(h.query_by_label(&want).is_some(), "{want}");
        // The legend's font has the glyphs (no boxes).
        let font = egui::FontId::monospace(12.0);
        for m in series(&table1_data(false), true) {
            assert!(
                h.ctx.fonts_mut(|f| f.has_glyphs(&font, m.name)),
                "{}: a glyph is missing from the legend's font",
                m.name
            );
        }
        h.snapshot("zplane_legend");
    }

    #[test]
    fn the_desired_poles_are_on_the_design() {
        let d = table1_data(false);
        // ζ = 0.7, ωn = 200 rad/s at 400 Hz: |z| = e^(−ζωnT) = e^(−0.35), twice per axis.
        assert_eq!(d.desired.len(), 4);
        for z in &d.desired {
            assert!((z.norm() - (-0.35f64).exp()).abs() < 1e-9, "{z}");
        }
        assert!(!d.model_poles.is_empty() && !d.closed_loop.is_empty());
    }
}
