//! The 3D rig panel: the rig in the pose the loop (or the replay) reports, with the exaggeration,
//! labels and camera controls, and the saturation / end-stop lamps.

use crate::rig::{OrbitCamera, RigGeometry, RigPose, RigView, RigViewOptions};
use eframe::egui::{Color32, Ui};
use serde::{Deserialize, Serialize};

/// What of the rig view persists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RigPanelSettings {
    /// The camera.
    pub camera: OrbitCamera,
    /// Exaggeration.
    pub options: RigViewOptions,
    /// Labels on. Default on.
    pub show_labels: bool,
}

impl Default for RigPanelSettings {
    fn default() -> Self {
        Self {
            camera: OrbitCamera::default(),
            options: RigViewOptions::default(),
            show_labels: true,
        }
    }
}

/// The panel.
#[derive(Debug)]
pub struct RigPanel {
    /// The widget (camera and options live here while running).
    pub view: RigView,
    /// The pose to draw (set by the shell each frame).
    pub pose: RigPose,
    /// The 3D view is paused and shows this note instead (the viewer is throttled so that the
    /// loop keeps its deadlines); `None` draws it.
    pub paused_note: Option<String>,
}

impl RigPanel {
    /// A panel with these settings, drawing a rig of `geometry`.
    pub fn new(settings: RigPanelSettings, geometry: RigGeometry) -> Self {
        let mut view = RigView::new("rig view");
        view.camera = settings.camera;
        view.options = settings.options;
        view.show_labels = settings.show_labels;
        view.geometry = geometry;
        Self {
            view,
            pose: RigPose::default(),
            paused_note: None,
        }
    }

    /// The settings to persist.
    pub fn settings(&self) -> RigPanelSettings {
        RigPanelSettings {
            camera: self.view.camera,
            options: self.view.options,
            show_labels: self.view.show_labels,
        }
    }

    /// Controls row, lamps, then the rig in the rest of `ui`.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.view.controls_ui(ui);
        ui.horizontal_wrapped(|ui| {
            let lamp = |ui: &mut Ui, on: bool, text: String, c: Color32| {
                ui.colored_label(if on { c } else { Color32::from_gray(90) }, text);
            };
            for i in 0..2 {
                lamp(
                    ui,
                    self.pose.saturated[i],
                    format!("u{} saturated", i + 1),
                    Color32::from_rgb(0xe5, 0x48, 0x4d),
                );
                lamp(
                    ui,
                    self.pose.end_stop[i],
                    format!("M{} end stop", i + 1),
                    Color32::from_rgb(0xff, 0x8a, 0x1f),
                );
            }
        });
        ui.monospace(format!(
            "x1 {:+7.3} mm   x2 {:+7.3} mm",
            self.pose.x_m[0] * 1e3,
            self.pose.x_m[1] * 1e3
        ));
        if let Some(note) = &self.paused_note {
            ui.add_space(12.0);
            ui.vertical_centered(|ui| {
                ui.weak(format!("3D view paused: {note}"));
            });
            return;
        }
        let pose = self.pose;
        self.view.ui(ui, &pose);
    }
}

/// The drawn rig's dimensions from the rig parameters: pinion radius and end-stop travel (the
/// nearer stop of each mass, since the drawing's stops are symmetric about rest).
pub fn geometry_from_params(p: &sim::RigParams) -> RigGeometry {
    let mut g = RigGeometry::default();
    let eq = p.equilibrium_m();
    for (i, eq_m) in eq.iter().enumerate() {
        let m = p.mass(i);
        let travel = (eq_m - m.end_stop_lower_m).min(m.end_stop_upper_m - eq_m);
        if travel.is_finite() && travel > 0.0 {
            g.end_stop_travel_m[i] = travel;
        }
    }
    let r = p.motor(0).pinion_radius_m;
    if r.is_finite() && r > 0.0 {
        g.pinion_radius_m = r;
    }
    g
}
