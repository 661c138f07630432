//! The live traces: per mass output vs reference, control voltages with the rails, θ estimates,
//! tr P, prediction errors, dead-zone activity, loop timing and the disturbance forces, each a
//! plot the user can show or hide, all on one linked time axis through the min/max decimation.

use crate::live::ViewerStores;
use crate::plots::{PlotSpec, PlotsPanel};
use eframe::egui::{self, Color32, Ui};
use serde::{Deserialize, Serialize};

/// M1's colour everywhere (rig, traces).
pub const M1: Color32 = Color32::from_rgb(0x4c, 0x9b, 0xe8);
/// M2's colour everywhere.
pub const M2: Color32 = Color32::from_rgb(0x3c, 0xc0, 0x86);
/// References.
pub const REF: Color32 = Color32::from_gray(170);
/// Colour of M1's shadow twin.
pub const TWIN: Color32 = Color32::from_rgb(0xf5, 0xa6, 0x23);
/// Colour of M2's shadow twin.
pub const TWIN2: Color32 = Color32::from_rgb(0xe5, 0x48, 0x4d);

/// The plots on offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PlotGroup {
    /// M1: y1 and r1 [mm].
    M1,
    /// M2: y2 and r2 [mm].
    M2,
    /// u1, u2 [V] with the rails.
    Voltages,
    /// The A coefficients of θ.
    ThetaA,
    /// The B coefficients of θ.
    ThetaB,
    /// tr P of both estimators.
    TraceP,
    /// Prediction errors e1, e2 [mm].
    PredictionErrors,
    /// Dead-zone activity [%].
    DeadZone,
    /// Law and tick time [µs].
    Timing,
    /// Disturbance forces [N].
    Disturbance,
    /// log10 of the Diophantine condition number, and the held flag.
    Design,
    /// Measured y1, y2 beside the shadow twin's (a physical rig) [mm].
    Twin,
    /// Measured minus twin [mm].
    TwinResidual,
}

impl PlotGroup {
    /// All, in display order.
    pub const ALL: [PlotGroup; 13] = [
        PlotGroup::M1,
        PlotGroup::M2,
        PlotGroup::Voltages,
        PlotGroup::ThetaA,
        PlotGroup::ThetaB,
        PlotGroup::TraceP,
        PlotGroup::PredictionErrors,
        PlotGroup::DeadZone,
        PlotGroup::Timing,
        PlotGroup::Disturbance,
        PlotGroup::Design,
        PlotGroup::Twin,
        PlotGroup::TwinResidual,
    ];

    /// The plot's title.
    pub fn title(self) -> &'static str {
        match self {
            PlotGroup::M1 => "M1: output vs reference",
            PlotGroup::M2 => "M2: output vs reference",
            PlotGroup::Voltages => "Control voltages",
            PlotGroup::ThetaA => "θ estimates: A",
            PlotGroup::ThetaB => "θ estimates: B",
            PlotGroup::TraceP => "tr P",
            PlotGroup::PredictionErrors => "Prediction errors",
            PlotGroup::DeadZone => "Dead-zone activity",
            PlotGroup::Timing => "Loop timing",
            PlotGroup::Disturbance => "Disturbance forces",
            PlotGroup::Design => "Design: condition, held",
            PlotGroup::Twin => "Shadow twin: measured vs simulated",
            PlotGroup::TwinResidual => "Shadow twin: residual",
        }
    }
}

/// What the running law (or the replayed trace) has to plot: a plot of something it does not
/// have would stay empty, so such plots are left out while it runs (the user's choice of plots
/// is kept for the next law that has them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotCaps {
    /// A model θ (self-tuning laws, fixed RST).
    pub theta: bool,
    /// Estimators: tr P, prediction errors, dead zone (self-tuning laws).
    pub estimator: bool,
    /// A pole-placement design: condition number, held flag.
    pub design: bool,
}

impl Default for PlotCaps {
    /// Everything (nothing left out).
    fn default() -> Self {
        Self {
            theta: true,
            estimator: true,
            design: true,
        }
    }
}

impl PlotCaps {
    /// What a law of `kind` has.
    pub fn of_law(kind: sim::scenario::LawKind) -> Self {
        use sim::scenario::LawKind as K;
        let self_tuning = matches!(kind, K::SelfTuningLs | K::SelfTuningModified);
        Self {
            theta: self_tuning || kind == K::FixedRst,
            estimator: self_tuning,
            design: self_tuning || kind == K::FixedRst,
        }
    }

    /// Whether plot `g` has data under these capabilities; `None` when it has, else why not.
    pub fn lacks(self, g: PlotGroup) -> Option<&'static str> {
        match g {
            PlotGroup::ThetaA | PlotGroup::ThetaB if !self.theta => Some("no model θ"),
            PlotGroup::TraceP | PlotGroup::PredictionErrors | PlotGroup::DeadZone
                if !self.estimator =>
            {
                Some("no estimator")
            }
            PlotGroup::Design if !self.design => Some("no pole-placement design"),
            _ => None,
        }
    }
}

/// The plots shown by default.
pub fn default_groups() -> Vec<PlotGroup> {
    vec![
        PlotGroup::M1,
        PlotGroup::M2,
        PlotGroup::Voltages,
        PlotGroup::ThetaA,
        PlotGroup::PredictionErrors,
    ]
}

/// The panel: a "Plots" menu plus [`PlotsPanel`] over the two stores.
#[derive(Debug)]
pub struct TracesPanel {
    /// The plots shown, in order (persisted).
    pub shown: Vec<PlotGroup>,
    /// The plots.
    pub plots: PlotsPanel,
    /// What the law or trace has to plot (set by the shell each frame); plots it lacks are left
    /// out. Default: everything.
    pub caps: PlotCaps,
    stores: ViewerStores,
    built: Vec<PlotGroup>,
    rail_v: f64,
}

impl TracesPanel {
    /// Plots over the viewer's stores.
    pub fn new(stores: ViewerStores, shown: Vec<PlotGroup>) -> Self {
        let plots = PlotsPanel::with_stores(
            vec![stores.signals.clone(), stores.diag.clone()],
            Vec::new(),
        );
        Self {
            shown,
            plots,
            caps: PlotCaps::default(),
            stores,
            built: Vec::new(),
            rail_v: 9.0,
        }
    }

    /// Sets the rail drawn on the voltage plot [V].
    pub fn set_rail_v(&mut self, rail_v: f64) {
        if rail_v != self.rail_v {
            self.rail_v = rail_v;
            self.built.clear();
        }
    }

    fn spec(&self, g: PlotGroup) -> PlotSpec {
        let (s, d) = (&self.stores.sig, &self.stores.dia);
        let p = PlotSpec::new(g.title(), "");
        let two = |p: PlotSpec, store: usize, ids: [crate::store::ChannelId; 2]| {
            p.trace_in(store, ids[0], Some(M1))
                .trace_in(store, ids[1], Some(M2))
        };
        match g {
            PlotGroup::M1 => PlotSpec {
                y_label: "M1 [mm]".into(),
                ..p.trace_in(0, s.y[0], Some(M1))
                    .trace_in(0, s.r[0], Some(REF))
            },
            PlotGroup::M2 => PlotSpec {
                y_label: "M2 [mm]".into(),
                ..p.trace_in(0, s.y[1], Some(M2))
                    .trace_in(0, s.r[1], Some(REF))
            },
            PlotGroup::Voltages => PlotSpec {
                y_label: "u [V]".into(),
                ..two(p, 0, s.u).rails(self.rail_v)
            },
            PlotGroup::PredictionErrors => PlotSpec {
                y_label: "e [mm]".into(),
                ..two(p, 0, s.e)
            },
            PlotGroup::ThetaA | PlotGroup::ThetaB => {
                let (m, na, nb) = self.stores.arx_shape;
                let per_row = m * (na + nb);
                let want_a = g == PlotGroup::ThetaA;
                let mut p = PlotSpec {
                    y_label: "θ".into(),
                    ..p
                };
                for (j, id) in d.theta.iter().enumerate() {
                    let is_a = j % per_row.max(1) < m * na;
                    if is_a == want_a {
                        p = p.trace_in(1, *id, None);
                    }
                }
                p
            }
            PlotGroup::TraceP => PlotSpec {
                y_label: "tr P".into(),
                ..two(p, 1, d.trace_p)
            },
            PlotGroup::DeadZone => PlotSpec {
                y_label: "in dead zone [%]".into(),
                ..two(p, 1, d.dead_zone)
            },
            PlotGroup::Timing => PlotSpec {
                y_label: "time [µs]".into(),
                ..p.trace_in(1, d.tick_us, Some(Color32::from_rgb(0xff, 0x9f, 0x43)))
                    .trace_in(1, d.law_us, Some(Color32::from_rgb(0xb7, 0x8c, 0xf0)))
            },
            PlotGroup::Disturbance => PlotSpec {
                y_label: "fd [N]".into(),
                ..two(p, 1, d.force)
            },
            PlotGroup::Design => PlotSpec {
                y_label: "log10 cond / held".into(),
                ..p.trace_in(1, d.log_cond, Some(Color32::from_rgb(0xf2, 0xf2, 0xf2)))
                    .trace_in(1, d.held, Some(Color32::from_rgb(0xe5, 0x48, 0x4d)))
            },
            PlotGroup::Twin => PlotSpec {
                y_label: "y [mm]".into(),
                ..two(p, 0, s.y).trace_in(1, d.twin[0], Some(TWIN)).trace_in(
                    1,
                    d.twin[1],
                    Some(TWIN2),
                )
            },
            PlotGroup::TwinResidual => PlotSpec {
                y_label: "y − twin [mm]".into(),
                ..two(p, 1, d.residual)
            },
        }
    }

    /// The plots drawn: the shown ones that the law or trace has data for.
    pub fn drawn(&self) -> Vec<PlotGroup> {
        self.shown
            .iter()
            .copied()
            .filter(|g| self.caps.lacks(*g).is_none())
            .collect()
    }

    fn rebuild(&mut self) {
        let drawn = self.drawn();
        if self.built != drawn {
            self.plots.plots = drawn.iter().map(|g| self.spec(*g)).collect();
            self.built = drawn;
        }
    }

    /// The "Plots" menu: which plots are shown.
    pub fn menu_ui(&mut self, ui: &mut Ui) {
        ui.menu_button("Plots", |ui| {
            for g in PlotGroup::ALL {
                let mut on = self.shown.contains(&g);
                let lacks = self.caps.lacks(g);
                let r = ui.add_enabled(lacks.is_none(), egui::Checkbox::new(&mut on, g.title()));
                let r = match lacks {
                    Some(why) => r.on_disabled_hover_text(format!(
                        "Not drawn now: the law has {why}; it comes back with a law that has it"
                    )),
                    None => r,
                };
                if r.changed() {
                    if on {
                        // Keep the display order.
                        let mut v: Vec<PlotGroup> = PlotGroup::ALL
                            .into_iter()
                            .filter(|x| *x == g || self.shown.contains(x))
                            .collect();
                        std::mem::swap(&mut self.shown, &mut v);
                    } else {
                        self.shown.retain(|x| *x != g);
                    }
                }
            }
            ui.separator();
            if ui.button("Defaults").clicked() {
                self.shown = default_groups();
            }
        });
    }

    /// The plots, with their controls row.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.rebuild();
        if self.plots.plots.is_empty() {
            ui.horizontal(|ui| self.menu_ui(ui));
            ui.weak(if self.shown.is_empty() {
                "No plot selected: pick some in the Plots menu."
            } else {
                "The law has none of the selected plots: pick others in the Plots menu."
            });
            return;
        }
        // Wrapped: in a narrow window the controls take two lines rather than widening the
        // column (which would then paint over the panel beside it).
        ui.horizontal_wrapped(|ui| {
            self.menu_ui(ui);
            ui.separator();
            self.plots.controls_ui(ui);
        });
        let n = self.plots.plots.len();
        let spacing = ui.spacing().item_spacing.y;
        let h = ((ui.available_height() - spacing * (n as f32 - 1.0)) / n as f32).max(70.0);
        egui::ScrollArea::vertical()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                self.plots.plots_ui(ui, h);
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim::scenario::LawKind;

    #[test]
    fn a_pid_draws_no_theta_and_no_estimator_plots_but_keeps_the_choice() {
        let stores = ViewerStores::new((2, 2, 2), 10.0, 10.0);
        let mut p = TracesPanel::new(stores, default_groups());
        p.caps = PlotCaps::of_law(LawKind::Pid);
        assert_eq!(
            p.drawn(),
            vec![PlotGroup::M1, PlotGroup::M2, PlotGroup::Voltages]
        );
        p.rebuild();
        assert_eq!(p.plots.plots.len(), 3);
        assert!(p.plots.plots.iter().all(|s| !s.title.contains('θ')));
        // The selection itself is kept: a self-tuning law draws them again.
        assert_eq!(p.shown, default_groups());
        p.caps = PlotCaps::of_law(LawKind::SelfTuningModified);
        p.rebuild();
        assert_eq!(p.drawn(), default_groups());
        assert_eq!(p.plots.plots.len(), default_groups().len());
        // A fixed RST has θ (its model) but no estimator.
        let c = PlotCaps::of_law(LawKind::FixedRst);
        assert!(c.lacks(PlotGroup::ThetaA).is_none());
        assert!(c.lacks(PlotGroup::PredictionErrors).is_some());
    }
}
