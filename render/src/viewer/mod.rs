//! `rig view`: the viewer app. A thin shell ([`ViewerApp`]) routes to small panels, one per file:
//!
//! | panel | file | what |
//! |---|---|---|
//! | [`rig_panel::RigPanel`] | `rig_panel.rs` | the rig in 3D, lamps, exaggeration, camera |
//! | [`traces::TracesPanel`] | `traces.rs` | the live plots (through the min/max decimation) |
//! | [`zplane::ZPlanePanel`] | `zplane.rs` | poles, zeros, condition number, held flag |
//! | [`freq_panel::FreqPanel`] | `freq_panel.rs` | σ(S), σ(T) of the design, modulus and loop margins |
//! | [`tuning::TuningPanel`] | `tuning.rs` | law and parameters, references, disturbances |
//! | [`run_controls::RunControls`] | `run_controls.rs` | run / pause / step / speed / reset / e-stop / record / save |
//! | [`status::StatusLine`] | `status.rs` | real-time factor, tick time, late ticks, frame rate, link |
//! | [`scrubber::Scrubber`] | `scrubber.rs` | the replay's time scrubber |
//!
//! With a physical rig the shell throttles itself ([`throttle::Throttle`]) when the rig's deadline
//! slack shrinks, and counts the frames it actually draws ([`frames::FrameStats`]).
//!
//! The shell owns no experiment state: live, the [`crate::live::LoopHandle`] runs the loop on its
//! own thread; in a replay, [`crate::live::Replay`] holds the trace. Persisted settings
//! ([`ViewerSettings`], eframe storage) are kept apart from runtime caches (the snapshot copied
//! each frame, plot statistics, messages).

pub mod frames;
pub mod freq_panel;
pub mod ghost;
pub mod headless;
#[cfg(test)]
pub(crate) mod painted;
pub mod rig_panel;
pub mod run_controls;
pub mod run_metrics;
#[cfg(test)]
mod screen_tests;
pub mod scrubber;
pub mod status;
pub mod throttle;
pub mod timing_panel;
pub mod traces;
pub mod tuning;
pub mod window;
pub mod zplane;

use crate::live::{
    LinkStatus, LiveSnapshot, LoopCommand, LoopEvent, LoopHandle, Replay, Speed, ZPlaneData,
};
use crate::plots::PlotView;
use crate::rig::RenderError;
use controller::arx::ArxModel;
use controller::io::TICK_S;
use eframe::egui::{self, Color32, Ui};
use frames::FrameStats;
use freq_panel::{FreqPanel, LoopDesign};
use rig_panel::{RigPanel, RigPanelSettings, geometry_from_params};
use run_controls::{RunControls, RunPaths};
use scrubber::Scrubber;
use serde::{Deserialize, Serialize};
use sim::scenario::{LawKind, LoadedScenario};
use status::StatusLine;
use std::sync::Arc;
use std::time::Instant;
use throttle::Throttle;
use traces::{PlotGroup, TracesPanel, default_groups};
use tuning::TuningPanel;
use zplane::{ZPlaneOptions, ZPlanePanel};

/// The eframe storage key of [`ViewerSettings`].
pub const SETTINGS_KEY: &str = "rig-view/settings";

/// Most frames per second while the loop runs on a simulated plant [Hz].
pub const FRAME_CAP_HZ: f64 = 60.0;

/// Most frames per second while a physical rig (or the emulator) is connected [Hz].
pub const PHYSICAL_FRAME_CAP_HZ: f64 = 30.0;

/// Frames the window presents before it tells the loop it has started
/// ([`crate::live::LoopCommand::WindowStarted`]): a loop on a serial rig arms the rig then, after
/// the window's start (wgpu's and lavapipe's set-up, shader compilation, the first frames) has
/// loaded the cores, not during it.
pub const WINDOW_START_FRAMES: u64 = 10;

/// Below this height of the left column [points], with the frequency panel on, the left column's
/// panels take turns as tabs instead of stacking (an 800 × 500 window).
pub const COMPACT_LEFT_PT: f32 = 600.0;

/// Errors of the viewer commands.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// Neither `DISPLAY` nor `WAYLAND_DISPLAY` is set.
    #[error(
        "no display: neither DISPLAY nor WAYLAND_DISPLAY is set, so the viewer window cannot open.\n\
         Render the viewer to PNG frames instead: rig view SCENARIO --headless --frames N --out DIR\n\
         (or run the window under a virtual X server: xvfb-run -a rig view)"
    )]
    NoDisplay,
    /// The window or its GPU surface could not be created.
    #[error(
        "could not open the viewer window: {0}\n\
         Render to PNG frames without a window instead: rig view SCENARIO --headless --frames N --out DIR"
    )]
    Window(String),
    /// The loop could not start.
    #[error(transparent)]
    Start(#[from] crate::live::StartError),
    /// The trace could not be replayed.
    #[error(transparent)]
    Replay(#[from] crate::live::replay::ReplayError),
    /// Offscreen rendering failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The loop thread failed.
    #[error("the loop: {0}")]
    Loop(#[from] crate::live::StepError),
    /// A file could not be written: its path, what was being done and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// The session's last figures could not be written: there were none, or their slot was
    /// poisoned.
    #[error("{path}: no figures to write: {why}")]
    NoMetrics {
        /// The metrics file asked for.
        path: String,
        /// Why there are none.
        why: &'static str,
    },
}

/// The settings and layout that persist between runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewerSettings {
    /// Plot window and follow / pause view.
    pub plot_view: PlotView,
    /// The plots shown, in order.
    pub plots: Vec<PlotGroup>,
    /// Camera and exaggeration.
    pub rig: RigPanelSettings,
    /// z-plane options.
    pub zplane: ZPlaneOptions,
    /// Pacing of live runs. Default 1×.
    pub speed: Speed,
    /// Record and save paths.
    pub paths: RunPaths,
    /// Panels shown.
    pub show_rig: bool,
    /// The z-plane panel is shown.
    pub show_zplane: bool,
    /// The frequency panel is shown. Default off.
    pub show_freq: bool,
    /// The tuning panel is shown.
    pub show_tuning: bool,
}

impl Default for ViewerSettings {
    fn default() -> Self {
        Self {
            plot_view: PlotView::default(),
            plots: default_groups(),
            rig: RigPanelSettings::default(),
            zplane: ZPlaneOptions::default(),
            speed: Speed::RealTime,
            paths: RunPaths::default(),
            show_rig: true,
            show_zplane: true,
            show_freq: false,
            show_tuning: true,
        }
    }
}

/// What the frequency panel needs besides the z-plane picture: the law's model structure and
/// θ(0) (the scenario's model, else the fallback), and the desired design on it.
#[derive(Debug, Default)]
struct FreqSource {
    base: Option<ArxModel>,
    /// The delay of a replayed trace's design (live: the running law's, from its settings).
    replay_d: Option<usize>,
}

impl FreqSource {
    /// The base model, the desired design and its label for a scenario.
    fn of(loaded: &LoadedScenario, fallback_model: &str) -> (Self, Option<LoopDesign>, String) {
        let base = loaded
            .model
            .clone()
            .or_else(|| loaded.load_model(fallback_model).ok());
        let spec = loaded.scenario.law.design_spec(TICK_S).unwrap_or_default();
        let desired = base
            .as_ref()
            .and_then(|m| LoopDesign::designed(m, &spec).ok());
        let p = spec.axis(0);
        let label = format!(
            "the design on θ(0) with the scenario's ζ {} ωn {} rad/s d {}",
            p.zeta, p.wn_rad_per_s, spec.d
        );
        (
            FreqSource {
                base,
                replay_d: Some(spec.d),
            },
            desired,
            label,
        )
    }
}

struct LiveMode {
    handle: LoopHandle,
    run: RunControls,
    tuning: TuningPanel,
    /// [`LoopCommand::WindowStarted`] was sent.
    window_started: bool,
}

struct ReplayMode {
    replay: Replay,
    scrub: Scrubber,
    last_frame: Option<Instant>,
    zplane_row: Option<usize>,
}

enum Mode {
    Live(Box<LiveMode>),
    Replay(Box<ReplayMode>),
}

/// The viewer: the shell that lays out the panels and routes the loop's state to them.
pub struct ViewerApp {
    mode: Mode,
    title: String,
    subtitle: String,
    /// The 3D rig.
    pub rig: RigPanel,
    /// The plots.
    pub traces: TracesPanel,
    /// The z-plane.
    pub zplane: ZPlanePanel,
    /// The frequency panel.
    pub freq: FreqPanel,
    freq_source: FreqSource,
    /// The status line.
    pub status: StatusLine,
    show_rig: bool,
    show_zplane: bool,
    show_freq: bool,
    /// In a short left column, the tab shown: 0 rig, 1 z-plane, 2 frequency (the default).
    left_tab: usize,
    show_tuning: bool,
    /// The Timing panel (View ▸ Timing) is open.
    show_timing_panel: bool,
    /// The Timing panel's state.
    timing_panel: timing_panel::TimingPanel,
    ui_ms: f64,
    /// Frames drawn (wall clock between `ui` calls).
    frames: FrameStats,
    /// The viewer's own load, stepped down when the rig's deadlines are at risk.
    throttle: Throttle,
    snapshot: LiveSnapshot,
    /// The settings the app started from: what a replay keeps of the live-only ones (speed,
    /// paths, the tuning panel) when it saves.
    started_from: ViewerSettings,
}

impl std::fmt::Debug for ViewerApp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerApp")
            .field("title", &self.title)
            .finish_non_exhaustive()
    }
}

/// The widths of the side panels in a window `width` points wide [points].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SidePanels {
    /// The left (rig, z-plane) panel's default width: 400 pt, at most 32 % of the window.
    pub left_pt: f32,
    /// Its largest width: 36 % of the window.
    pub left_max_pt: f32,
    /// The tuning panel's default width: 330 pt, at most 26 % of the window.
    pub tuning_pt: f32,
    /// Its largest width: 30 % of the window.
    pub tuning_max_pt: f32,
}

impl SidePanels {
    /// The narrowest a side panel gets [points].
    pub const MIN_PT: f32 = 120.0;

    /// The panels of a window `width` points wide: the plots keep at least 34 % of it.
    pub fn for_width(width: f32) -> Self {
        let w = width.max(Self::MIN_PT / 0.3);
        Self {
            left_pt: (0.32 * w).min(400.0),
            left_max_pt: 0.36 * w,
            tuning_pt: (0.26 * w).min(330.0),
            tuning_max_pt: 0.30 * w,
        }
    }
}

/// The shown plots adjusted to the source: a physical rig shows the shadow twin and its residual
/// (after the M2 plot), a simulated plant has no twin so those plots are left out.
fn plots_for_source(mut shown: Vec<PlotGroup>, physical: bool) -> Vec<PlotGroup> {
    let twin = [PlotGroup::Twin, PlotGroup::TwinResidual];
    if physical {
        let at = shown
            .iter()
            .position(|g| *g == PlotGroup::M2)
            .map_or(0, |i| i + 1);
        for (k, g) in twin.into_iter().enumerate() {
            if !shown.contains(&g) {
                shown.insert((at + k).min(shown.len()), g);
            }
        }
    } else {
        shown.retain(|g| !twin.contains(g));
    }
    shown
}

impl ViewerApp {
    fn with_mode(
        mode: Mode,
        stores: crate::live::ViewerStores,
        geometry: crate::rig::RigGeometry,
        settings: ViewerSettings,
        title: String,
        subtitle: String,
    ) -> Self {
        let mut traces = TracesPanel::new(stores, settings.plots.clone());
        traces.plots.view = settings.plot_view;
        Self {
            mode,
            title,
            subtitle,
            rig: RigPanel::new(settings.rig, geometry),
            traces,
            zplane: ZPlanePanel {
                options: settings.zplane,
                ..Default::default()
            },
            freq: FreqPanel::default(),
            freq_source: FreqSource::default(),
            status: StatusLine::new(),
            show_rig: settings.show_rig,
            show_zplane: settings.show_zplane,
            show_freq: settings.show_freq,
            left_tab: 2,
            show_tuning: settings.show_tuning,
            show_timing_panel: false,
            timing_panel: timing_panel::TimingPanel::default(),
            ui_ms: 0.0,
            frames: FrameStats::default(),
            throttle: Throttle::default(),
            snapshot: LiveSnapshot::default(),
            started_from: settings,
        }
    }

    /// The viewer of a running loop. `fallback_model` is the θ(0) offered when switching to a law
    /// that needs a model (the scenario's own model is kept when it has one).
    pub fn live(
        handle: LoopHandle,
        loaded: &LoadedScenario,
        settings: ViewerSettings,
        fallback_model: String,
    ) -> Self {
        let commands = handle.commands();
        let snap = handle.snapshot();
        let mut settings = settings;
        settings.plots = plots_for_source(
            settings.plots,
            matches!(snap.link, LinkStatus::Serial { .. }),
        );
        let tuning = snap
            .tuning
            .as_deref()
            .cloned()
            .unwrap_or_else(|| crate::live::Tuning::from_scenario(&loaded.scenario));
        let sc = &loaded.scenario;
        let run = RunControls::new(commands.clone(), sc.name.clone(), settings.paths.clone());
        let (freq_source, desired, label) = FreqSource::of(loaded, &fallback_model);
        let mut tuning = TuningPanel::new(tuning, Some(commands), fallback_model);
        tuning.physical = matches!(snap.link, LinkStatus::Serial { .. });
        let stores = handle.stores().clone();
        let mode = Mode::Live(Box::new(LiveMode {
            handle,
            run,
            tuning,
            window_started: false,
        }));
        let mut app = Self::with_mode(
            mode,
            stores,
            geometry_from_params(&loaded.params),
            settings,
            sc.name.clone(),
            sc.description.clone(),
        );
        app.freq.set_desired(desired.as_ref(), label);
        app.freq_source = freq_source;
        app
    }

    /// The viewer of a recorded trace, with a time scrubber.
    pub fn replay(replay: Replay, settings: ViewerSettings) -> Self {
        let stores = replay.stores.clone();
        let name = replay.path.file_name().map_or_else(
            || replay.path.display().to_string(),
            |n| n.to_string_lossy().to_string(),
        );
        let subtitle = match &replay.scenario {
            Some(p) => format!("scenario {}", p.display()),
            None => "no scenario beside the trace: model poles only in the z-plane".into(),
        };
        let loaded = replay
            .scenario
            .as_ref()
            .and_then(|p| LoadedScenario::load(p).ok());
        let geometry = loaded
            .as_ref()
            .map_or_else(crate::rig::RigGeometry::default, |l| {
                geometry_from_params(&l.params)
            });
        // The replay's z-plane redesigns θ(t) with the recorded scenario's specification, on its
        // model (else the default model's, the paper rig's): the frequency panel analyses the
        // same.
        let freq = loaded.as_ref().map(|l| {
            let (mut src, desired, label) = FreqSource::of(l, sim::scenario::BUILTIN_PAPER_RIG);
            if src.base.is_none() || l.model.is_none() {
                src.base = ArxModel::from_toml_str(
                    sim::scenario::PAPER_RIG_MODEL_TOML,
                    sim::scenario::BUILTIN_PAPER_RIG,
                )
                .ok();
            }
            (src, desired, label)
        });
        let mut scrub = Scrubber::new(replay.span_s);
        scrub.events = replay.events.clone();
        let caps = traces::PlotCaps {
            theta: replay.has_theta,
            estimator: replay.has_estimator,
            design: replay.has_design,
        };
        let mut app = Self::with_mode(
            Mode::Replay(Box::new(ReplayMode {
                replay,
                scrub,
                last_frame: None,
                zplane_row: None,
            })),
            stores,
            geometry,
            settings,
            format!("Replay · {name}"),
            subtitle,
        );
        app.show_tuning = false;
        app.traces.caps = caps;
        if let Some((src, desired, label)) = freq {
            app.freq.set_desired(desired.as_ref(), label);
            app.freq_source = src;
        }
        app
    }

    /// The settings to persist.
    pub fn settings(&self) -> ViewerSettings {
        let (speed, paths, show_tuning) = match &self.mode {
            Mode::Live(l) => (l.run.snapshot.speed, l.run.paths.clone(), self.show_tuning),
            Mode::Replay(_) => (
                self.started_from.speed,
                self.started_from.paths.clone(),
                self.started_from.show_tuning,
            ),
        };
        ViewerSettings {
            plot_view: self.traces.plots.view,
            plots: self.traces.shown.clone(),
            rig: self.rig.settings(),
            zplane: self.zplane.options,
            speed,
            paths,
            show_rig: self.show_rig,
            show_zplane: self.show_zplane,
            show_freq: self.show_freq,
            show_tuning,
        }
    }

    /// Hide the wall-clock figures (real-time factor, tick and UI times, store memory) so that frames are
    /// deterministic (snapshot tests, headless frames).
    pub fn set_deterministic(&mut self, on: bool) {
        self.status.show_timing = !on;
        self.freq.analyse_at_once = on;
        self.status.ui_ms = None;
        self.status.frames = None;
        self.ui_ms = if on { -1.0 } else { 0.0 };
    }

    /// The loop handle (live mode).
    pub fn handle(&self) -> Option<&LoopHandle> {
        match &self.mode {
            Mode::Live(l) => Some(&l.handle),
            Mode::Replay(_) => None,
        }
    }

    /// The tuning panel (live mode).
    pub fn tuning_panel(&mut self) -> Option<&mut TuningPanel> {
        match &mut self.mode {
            Mode::Live(l) => Some(&mut l.tuning),
            Mode::Replay(_) => None,
        }
    }

    /// The replay's scrubber (replay mode).
    pub fn scrubber(&mut self) -> Option<&mut Scrubber> {
        match &mut self.mode {
            Mode::Replay(r) => Some(&mut r.scrub),
            Mode::Live(_) => None,
        }
    }

    /// A replay's scrubber is shown above the status line.
    #[cfg(test)]
    fn scrubber_shown(&self) -> bool {
        matches!(self.mode, Mode::Replay(_))
    }

    /// The snapshot the last frame showed.
    pub fn snapshot(&self) -> &LiveSnapshot {
        &self.snapshot
    }

    /// The throttle (its level and why).
    pub fn throttle(&self) -> &Throttle {
        &self.throttle
    }

    /// The session's figures so far: frames, throttle, loop and link timing.
    pub fn run_metrics(&self) -> run_metrics::ViewerRunMetrics {
        run_metrics::ViewerRunMetrics::new(&self.snapshot, self.frames.summary(), &self.throttle)
    }

    /// Reads the loop's events and state (or the replay at its cursor) into the panels.
    fn pump(&mut self) {
        match &mut self.mode {
            Mode::Live(l) => {
                let mut resync = false;
                while let Some(e) = l.handle.try_event() {
                    match e {
                        LoopEvent::Applied(s) => self.status.push(s, false),
                        LoopEvent::Rejected(s) => {
                            self.status.push(s, true);
                            resync = true;
                        }
                        LoopEvent::RecordingStarted(p) => {
                            self.status
                                .push(format!("recording to {}", p.display()), false);
                        }
                        LoopEvent::RecordingStopped { path, rows } => self
                            .status
                            .push(format!("recorded {rows} rows to {}", path.display()), false),
                        LoopEvent::Saved(p) => self.status.push(
                            format!("saved {}: `rig run {}` runs it", p.display(), p.display()),
                            false,
                        ),
                        LoopEvent::Stopped(e) => self.status.push(e, true),
                        LoopEvent::Stepped { .. } => {}
                    }
                }
                let snap = l.handle.snapshot();
                if resync && let Some(t) = &snap.tuning {
                    l.tuning.resync(t);
                }
                l.tuning.rejection = snap.rejection;
                self.freq.rejection = snap.rejection_curve.clone();
                let st = l.handle.stores();
                // The loop's next store chunks are allocated here, never on the loop thread.
                st.signals.prepare_spare();
                st.diag.prepare_spare();
                let rows = st.signals.read().len();
                let bytes = st.signals.read().memory_bytes() + st.diag.read().memory_bytes();
                self.status.store = (rows, bytes);
                l.run.snapshot = snap.clone();
                self.zplane.no_design_reason = Some(format!(
                    "the {} law has no pole-placement design",
                    snap.tuning
                        .as_deref()
                        .map_or("current", |t| LawKind::of(&t.law).label())
                ));
                self.zplane.data = snap.zplane.clone();
                self.freq.no_design_reason = self.zplane.no_design_reason.clone();
                let d = snap
                    .tuning
                    .as_deref()
                    .and_then(|t| t.law.design_spec(TICK_S))
                    .map_or(2, |s| s.d);
                self.freq
                    .follow(snap.zplane.as_ref(), self.freq_source.base.as_ref(), d);
                // The plots follow the law: no empty θ or estimator plots under a PID.
                if let Some(t) = &snap.tuning {
                    self.traces.caps = traces::PlotCaps::of_law(LawKind::of(&t.law));
                }
                self.snapshot = snap;
            }
            Mode::Replay(r) => {
                let now = Instant::now();
                if let Some(t) = r.last_frame {
                    r.scrub.advance((now - t).as_secs_f64());
                }
                r.last_frame = Some(now);
                let t = r.scrub.cursor_s;
                let row = r.replay.row_at(t);
                if r.zplane_row != Some(row) {
                    r.zplane_row = Some(row);
                    self.zplane.data = r.replay.zplane_at(t).map(Arc::new);
                    self.zplane.no_design_reason = Some("the trace has no θ at this time".into());
                }
                self.freq.no_design_reason = Some(if self.freq_source.base.is_some() {
                    "no design: the trace has no θ at this time".into()
                } else {
                    "no design: no scenario beside the trace".into()
                });
                let d = self.freq_source.replay_d.unwrap_or(2);
                self.freq
                    .follow(self.zplane.data.as_ref(), self.freq_source.base.as_ref(), d);
                self.traces.plots.cursor_s = Some(t);
                self.status.replay = Some((t, r.replay.span_s.1));
                let rows = r.replay.stores.signals.read().len();
                let bytes = r.replay.stores.signals.read().memory_bytes()
                    + r.replay.stores.diag.read().memory_bytes();
                self.status.store = (rows, bytes);
                self.snapshot = LiveSnapshot {
                    t_s: t,
                    pose: r.replay.pose_at(t),
                    paused: !r.scrub.playing,
                    link: LinkStatus::Replay,
                    rail_v: r.replay.rail_v(),
                    zplane: self.zplane.data.clone(),
                    ..Default::default()
                };
            }
        }
        // The analysis only while the panel shows, at most every 0.25 s, only for a new design.
        if self.show_freq {
            self.freq.update(Instant::now());
        }
        self.rig.pose = self.snapshot.pose;
        self.traces.set_rail_v(self.snapshot.rail_v);
        self.status.snapshot = self.snapshot.clone();
    }

    fn top_ui(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            ui.strong(&self.title);
            ui.weak(&self.subtitle).on_hover_text(&self.subtitle);
        });
        ui.horizontal(|ui| {
            ui.menu_button("View", |ui| {
                ui.checkbox(&mut self.show_rig, "Rig (3D)");
                ui.checkbox(&mut self.show_zplane, "z-plane");
                ui.checkbox(&mut self.show_freq, "Frequency")
                    .on_hover_text("σ(S), σ(T) of the design beside the z-plane, with its margins");
                if matches!(self.mode, Mode::Live(_)) {
                    ui.checkbox(&mut self.show_tuning, "Tuning");
                }
                ui.checkbox(&mut self.show_timing_panel, "Timing")
                    .on_hover_text(
                        "Histograms of the law's compute, the host's answer and the round trip, \
                     with the period and the watchdog, median, p99, max and deadline misses",
                    );
                ui.separator();
                if ui
                    .button("Default layout")
                    .on_hover_text("Panels, plots, camera and z-plane options as on first start")
                    .clicked()
                {
                    let d = ViewerSettings::default();
                    self.show_rig = d.show_rig;
                    self.show_zplane = d.show_zplane;
                    self.show_freq = d.show_freq;
                    self.show_tuning = matches!(self.mode, Mode::Live(_)) && d.show_tuning;
                    self.traces.shown = d.plots;
                    self.traces.plots.view = d.plot_view;
                    self.rig = RigPanel::new(d.rig, self.rig.view.geometry);
                    self.zplane.options = d.zplane;
                    ui.close();
                }
            });
            ui.separator();
            if let Mode::Live(l) = &mut self.mode {
                l.run.ui(ui);
            }
        });
    }

    /// The whole viewer (also what kittest and the offscreen renderer drive).
    pub fn ui(&mut self, ui: &mut Ui) {
        let started = Instant::now();
        if self.ui_ms >= 0.0 {
            self.frames.frame(started);
            self.status.frames = Some((self.frames.fps(), self.frames.recent_max_ms()));
            // This is frame K + 1: the window has presented K.
            if self.frames.count() > WINDOW_START_FRAMES
                && let Mode::Live(l) = &mut self.mode
                && !l.window_started
            {
                l.window_started = l.handle.commands().send(LoopCommand::WindowStarted);
            }
        }
        self.pump();
        // Deterministic frames (snapshot tests) do not depend on timing: no throttle there.
        if self.ui_ms >= 0.0 {
            self.throttle.update(&self.snapshot);
        }
        let level = self.throttle.current();
        self.status.throttle = self.throttle.status_text();
        self.rig.paused_note = (!level.rig_3d).then(|| {
            "the viewer is throttled so that the loop keeps the rig's deadlines".to_string()
        });
        if let Mode::Live(l) = &self.mode {
            l.run.keys(ui.ctx());
        }
        egui::Panel::top("viewer top").show(ui, |ui| self.top_ui(ui));
        egui::Panel::bottom("viewer status").show(ui, |ui| self.status.ui(ui));
        if let Mode::Replay(r) = &mut self.mode {
            egui::Panel::bottom("viewer scrubber").show(ui, |ui| r.scrub.ui(ui));
        }
        // The side panels take shares of the width, so that the plots keep a third of it in a
        // small window (and a size dragged in a large one does not squeeze them later).
        let sides = SidePanels::for_width(ui.available_width());
        if self.show_tuning
            && let Mode::Live(l) = &mut self.mode
        {
            egui::Panel::right("viewer tuning")
                .resizable(true)
                .default_size(sides.tuning_pt)
                .size_range(SidePanels::MIN_PT..=sides.tuning_max_pt)
                .show(ui, |ui| {
                    ui.strong("Tuning");
                    l.tuning.ui(ui);
                });
            for m in l.tuning.take_messages() {
                self.status.push(m, true);
            }
        }
        if self.show_rig || self.show_zplane || self.show_freq {
            egui::Panel::left("viewer left")
                .resizable(true)
                .default_size(sides.left_pt)
                .size_range(SidePanels::MIN_PT..=sides.left_max_pt)
                .show(ui, |ui| self.left_ui(ui));
        }
        egui::CentralPanel::default().show(ui, |ui| self.traces.ui(ui));
        if self.show_timing_panel {
            self.timing_window_ui(ui.ctx());
        }
        for (m, error) in self.traces.take_messages() {
            self.status.push(m, error);
        }
        let active = match &self.mode {
            Mode::Live(_) => !self.snapshot.paused,
            Mode::Replay(r) => r.scrub.playing,
        };
        if active {
            // A frame cap: the plots gain nothing above the display rate, and a frame drawn
            // early takes CPU from the loop thread (on a software rasteriser a frame costs tens
            // of ms). With a physical rig the law's deadline matters more, so the cap is lower.
            // The throttle lowers it further while the rig's deadline slack is short.
            let physical = matches!(self.snapshot.link, LinkStatus::Serial { .. });
            let cap_hz = if physical {
                level.cap_hz.min(PHYSICAL_FRAME_CAP_HZ)
            } else {
                FRAME_CAP_HZ
            };
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_secs_f64(1.0 / cap_hz));
        } else {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(100));
        }
        if self.ui_ms >= 0.0 {
            let ms = started.elapsed().as_secs_f64() * 1e3;
            self.ui_ms = if self.ui_ms == 0.0 {
                ms
            } else {
                0.9 * self.ui_ms + 0.1 * ms
            };
            self.status.ui_ms = Some(self.ui_ms);
        }
    }

    /// The Timing panel's window: the loop's histograms (live) or the trace's (replay).
    fn timing_window_ui(&mut self, ctx: &egui::Context) {
        let simulated = !matches!(self.snapshot.link, LinkStatus::Serial { .. });
        let (view, simulated) = match &self.mode {
            Mode::Live(_) => (self.snapshot.timing_view.clone(), simulated),
            Mode::Replay(r) => (
                r.replay.timing.clone(),
                r.replay.timing.as_ref().is_none_or(|t| t.rtt.is_none()),
            ),
        };
        let cmd = timing_panel::window_ui(
            ctx,
            &mut self.show_timing_panel,
            &mut self.timing_panel,
            view.as_deref(),
            simulated,
        );
        if let (Some(c), Mode::Live(l)) = (cmd, &self.mode) {
            l.handle.commands().send(c);
        }
    }

    /// Opens or closes the Timing panel (View ▸ Timing).
    pub fn set_show_timing_panel(&mut self, on: bool) {
        self.show_timing_panel = on;
    }

    /// The left column: the rig on top, the z-plane and the frequency panel stacked below it
    /// (each in a resizable bottom panel); without the rig, the last one shown fills the column.
    fn left_ui(&mut self, ui: &mut Ui) {
        let h = ui.available_height();
        if self.show_freq && (self.show_rig || self.show_zplane) && h < COMPACT_LEFT_PT {
            // Too short to stack: the panels shown take the whole column in turn, as tabs.
            self.tabs_ui(ui);
            return;
        }
        let fills_rest = if self.show_rig {
            0
        } else if self.show_zplane {
            1
        } else {
            2
        };
        // With all three stacked, each bottom panel is capped so that the rig keeps its room.
        let three = self.show_rig && self.show_zplane && self.show_freq;
        if self.show_freq && fills_rest != 2 {
            let size = if self.show_rig { 0.34 * h } else { 0.5 * h };
            let mut p = egui::Panel::bottom("viewer freq")
                .resizable(true)
                .default_size(size.max(150.0));
            if three {
                p = p.size_range(150.0..=(0.38 * h).max(150.0));
            }
            p.show(ui, |ui| self.freq.ui(ui));
        }
        if self.show_zplane && fills_rest != 1 {
            // The z-plane's figures and key take up to four lines above its plot.
            let size = if self.show_freq { 0.35 * h } else { 300.0 };
            let mut p = egui::Panel::bottom("viewer zplane")
                .resizable(true)
                .default_size(size.max(150.0));
            if three {
                p = p.size_range(120.0..=(0.37 * h).max(120.0));
            }
            p.show(ui, |ui| self.zplane.ui(ui));
        }
        match fills_rest {
            0 => self.rig.ui(ui),
            1 => self.zplane.ui(ui),
            _ => self.freq.ui(ui),
        }
    }

    /// The left column's panels as tabs (a short column): rig, z-plane, frequency, those shown.
    fn tabs_ui(&mut self, ui: &mut Ui) {
        let shown = [self.show_rig, self.show_zplane, self.show_freq];
        if !shown[self.left_tab.min(2)] {
            self.left_tab = shown.iter().position(|s| *s).unwrap_or(2);
        }
        ui.horizontal(|ui| {
            for (k, name) in ["rig", "z-plane", "frequency"].into_iter().enumerate() {
                if shown[k] {
                    ui.selectable_value(&mut self.left_tab, k, name);
                }
            }
        });
        match self.left_tab {
            0 => self.rig.ui(ui),
            1 => self.zplane.ui(ui),
            _ => self.freq.ui(ui),
        }
    }

    /// Loads a recorded trace as the reference drawn faint on the plots (`rig view --ghost`); a
    /// bad file is reported in the status line. True when it loaded.
    pub fn load_ghost(&mut self, path: &std::path::Path) -> bool {
        let ok = self.traces.load_ghost(path);
        for (m, error) in self.traces.take_messages() {
            self.status.push(m, error);
        }
        ok
    }

    /// The z-plane picture the frequency panel analysed last (tests).
    #[cfg(test)]
    fn freq_source_zplane(&self) -> Option<Arc<ZPlaneData>> {
        self.freq.seen()
    }

    /// Shows or hides the frequency panel.
    pub fn set_show_freq(&mut self, on: bool) {
        self.show_freq = on;
    }

    /// The latest z-plane data shown.
    pub fn zplane_data(&self) -> Option<Arc<ZPlaneData>> {
        self.zplane.data.clone()
    }
}

impl eframe::App for ViewerApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        ViewerApp::ui(self, ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.settings());
    }

    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        Color32::from_gray(18).to_normalized_gamma_f32()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::{LoopCommand, LoopConfig};
    use crate::rig::RigViewGpu;
    use eframe::egui::accesskit::Role;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;
    use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};
    use std::time::Duration;

    const WAIT: Duration = Duration::from_secs(120);

    pub(crate) fn paper_scenario() -> LoadedScenario {
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../assets/scenarios/paper/05-vibration-suppression.toml"
        );
        let p = std::fs::canonicalize(p).expect("the paper scenario");
        LoadedScenario::load(&p).expect("loads")
    }

    /// A paused live viewer over the paper scenario, with the wgpu renderer (the rig view draws).
    fn live_harness<'a>() -> Harness<'a, ViewerApp> {
        let loaded = paper_scenario();
        let mut cfg = LoopConfig::new(loaded.clone());
        cfg.start_paused = true;
        cfg.speed = Speed::Max;
        let handle = LoopHandle::spawn(cfg).expect("the loop starts");
        let mut app = ViewerApp::live(
            handle,
            &loaded,
            ViewerSettings::default(),
            "builtin:table1".into(),
        );
        app.set_deterministic(true);
        let rs = create_render_state(
            default_wgpu_setup(),
            eframe::egui_wgpu::RendererOptions::PREDICTABLE,
        );
        RigViewGpu::install(&rs);
        Harness::builder()
            .with_size([1280.0, 800.0])
            .renderer(WgpuTestRenderer::from_render_state(rs))
            .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app)
    }

    fn step(h: &mut Harness<'_, ViewerApp>, ticks: u64) -> u64 {
        let (tick, _) = h
            .state()
            .handle()
            .expect("live")
            .step_blocking(ticks, WAIT)
            .expect("the ticks run");
        h.run_steps(2);
        tick
    }

    fn last_u(h: &Harness<'_, ViewerApp>, n: usize) -> Vec<[f64; 2]> {
        let st = h.state().handle().expect("live").stores().clone();
        let s = st.signals.read();
        let (t0, t1) = s.time_range_s().expect("samples");
        let w = crate::store::TimeWindow::new((t1 - n as f64 * 0.0025 + 1e-9).max(t0), t1 + 1e-9);
        let lines = s.query_many(&st.sig.u, w, 100_000).expect("query");
        lines[0]
            .iter()
            .zip(&lines[1])
            .map(|(a, b)| [a[1], b[1]])
            .collect()
    }

    /// Waits (stepping the UI) until `f` holds for the loop's snapshot.
    fn until(h: &mut Harness<'_, ViewerApp>, f: impl Fn(&LiveSnapshot) -> bool) -> bool {
        for _ in 0..200 {
            h.run_steps(1);
            if f(&h.state().handle().expect("live").snapshot()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        false
    }

    /// eframe's storage, in memory.
    #[derive(Default)]
    struct MemStorage(std::collections::HashMap<String, String>);

    impl eframe::Storage for MemStorage {
        fn get_string(&self, key: &str) -> Option<String> {
            self.0.get(key).cloned()
        }
        fn set_string(&mut self, key: &str, value: String) {
            self.0.insert(key.to_string(), value);
        }
        fn remove_string(&mut self, key: &str) {
            self.0.remove(key);
        }
        fn flush(&mut self) {}
    }

    #[test]
    fn settings_persist_through_eframe_storage() {
        let loaded = paper_scenario();
        let mut cfg = LoopConfig::new(loaded.clone());
        cfg.start_paused = true;
        let handle = LoopHandle::spawn(cfg).expect("starts");
        let mut app = ViewerApp::live(handle, &loaded, ViewerSettings::default(), "x".into());
        // The user changes the layout and the view.
        app.traces.plots.view.window_s = 60.0;
        app.traces.shown = vec![PlotGroup::Voltages, PlotGroup::Timing];
        app.rig.view.options.motion_exaggeration = 12.0;
        app.rig.view.camera.yaw_rad = -0.3;
        app.zplane.options.show_controller = true;
        app.show_tuning = false;
        let mut storage = MemStorage::default();
        eframe::App::save(&mut app, &mut storage);
        let back: ViewerSettings =
            eframe::get_value(&storage, SETTINGS_KEY).expect("stored and read back");
        assert_eq!(back, app.settings());
        assert_eq!(back.plot_view.window_s, 60.0);
        assert_eq!(back.plots, vec![PlotGroup::Voltages, PlotGroup::Timing]);
        assert_eq!(back.rig.options.motion_exaggeration, 12.0);
        assert!(!back.show_tuning && back.zplane.show_controller);
        // The next run starts from them.
        let mut cfg = LoopConfig::new(loaded.clone());
        cfg.start_paused = true;
        let next = ViewerApp::live(
            LoopHandle::spawn(cfg).expect("starts"),
            &loaded,
            back.clone(),
            "x".into(),
        );
        let again = next.settings();
        assert_eq!(again.plots, back.plots);
        assert_eq!(again.rig, back.rig);
        assert_eq!(again.plot_view, back.plot_view);
        // Settings of an older or newer viewer still load (missing fields take defaults).
        let mut old = MemStorage::default();
        eframe::Storage::set_string(&mut old, SETTINGS_KEY, "(show_rig: false)".into());
        let s: ViewerSettings = eframe::get_value(&old, SETTINGS_KEY).expect("partial settings");
        assert!(!s.show_rig && s.show_zplane);
    }

    #[test]
    fn the_estop_zeroes_the_output_from_the_next_ticks_on() {
        let mut h = live_harness();
        h.run_steps(2);
        step(&mut h, 800);
        let before = last_u(&h, 20);
        assert!(
            before.iter().any(|u| u[0].abs() > 0.1),
            "the law drives the motors before: {before:?}"
        );
        h.get_by_label("E-STOP (Esc)").click();
        h.run_steps(1);
        assert!(until(&mut h, |s| s.estop), "the loop received the e-stop");
        // The loop's reply reaches the status line a frame or two later: wait for it, so that
        // the snapshot does not depend on the thread's timing.
        for _ in 0..200 {
            if h.state()
                .status
                .messages()
                .any(|m| m.text.starts_with("E-STOP"))
            {
                break;
            }
            h.run_steps(1);
            std::thread::sleep(Duration::from_millis(10));
        }
        step(&mut h, 40);
        // The zero command is handed over at the next exchange and shows as the applied voltage
        // one sample later: everything after the first two ticks is 0 V.
        let after = last_u(&h, 38);
        assert!(after.len() >= 30, "{after:?}");
        assert!(
            after.iter().all(|u| u[0] == 0.0 && u[1] == 0.0),
            "0 V under the e-stop: {after:?}"
        );
        assert!(h.query_by_label("E-STOPPED · Release").is_some());
        h.snapshot("viewer_estop");

        // Released: the law drives again.
        h.get_by_label("E-STOPPED · Release").click();
        h.run_steps(1);
        assert!(until(&mut h, |s| !s.estop));
        step(&mut h, 40);
        assert!(last_u(&h, 20).iter().any(|u| u[0] != 0.0));
    }

    #[test]
    fn a_physical_rig_shows_the_twin_plots_and_a_simulated_one_does_not() {
        let d = default_groups();
        let p = plots_for_source(d.clone(), true);
        let m2 = p.iter().position(|g| *g == PlotGroup::M2).unwrap();
        assert_eq!(p[m2 + 1], PlotGroup::Twin);
        assert_eq!(p[m2 + 2], PlotGroup::TwinResidual);
        assert_eq!(p.len(), d.len() + 2);
        // Idempotent, and a simulated plant drops them again.
        assert_eq!(plots_for_source(p.clone(), true), p);
        assert_eq!(plots_for_source(p, false), d);
        // Without an M2 plot they go first.
        let p = plots_for_source(vec![PlotGroup::Voltages], true);
        assert_eq!(p[0], PlotGroup::Twin);
    }

    #[test]
    fn escape_engages_the_estop() {
        let mut h = live_harness();
        h.run_steps(2);
        h.key_press(egui::Key::Escape);
        h.run_steps(1);
        assert!(until(&mut h, |s| s.estop));
        // One more frame: `until` saw the loop's snapshot, the status line draws the copy the
        // frame took at its start.
        h.run_steps(1);
        // The status line says so, and how to release it.
        assert!(h.query_by_label(status::ESTOP_BADGE).is_some());
        assert!(h.query_by_label(status::ESTOP_RELEASE).is_some());
    }

    #[test]
    fn escape_engages_the_estop_with_a_menu_open_and_closes_the_menu() {
        let mut h = live_harness();
        h.run_steps(2);
        h.get_by_label("Record").click();
        h.run_steps(2);
        assert!(
            h.query_by_label("Start recording").is_some(),
            "the menu is open"
        );
        h.key_press(egui::Key::Escape);
        h.run_steps(2);
        assert!(until(&mut h, |s| s.estop), "the menu did not swallow Esc");
        h.run_steps(1);
        assert!(
            h.query_by_label("Start recording").is_none(),
            "the menu closed"
        );
        assert!(h.query_by_label(status::ESTOP_BADGE).is_some());
    }

    #[test]
    fn a_small_window_keeps_a_third_of_its_width_for_the_plots() {
        let s = SidePanels::for_width(800.0);
        assert!(800.0 - s.left_max_pt - s.tuning_max_pt >= 0.34 * 800.0 - 0.5);
        let big = SidePanels::for_width(1280.0);
        assert_eq!(
            (big.left_pt, big.tuning_pt),
            (400.0, 330.0),
            "as before at 1280"
        );
        let mut h = live_harness();
        h.set_size(egui::vec2(800.0, 500.0));
        h.run_steps(3);
        let plots_left = h.get_by_label("Plots").rect().left();
        let tuning_left = h.get_by_label("Tuning").rect().left();
        let w = tuning_left - plots_left;
        assert!(
            w > 0.3 * 800.0,
            "the plot column is {w} pt wide at 800 × 500"
        );
        h.snapshot("viewer_800x500");
    }

    #[test]
    fn the_frequency_panel_analyses_the_running_design_beside_the_zplane() {
        let mut h = live_harness();
        h.state_mut().set_show_freq(true);
        step(&mut h, 40);
        let z = h.state().zplane_data().expect("a design");
        assert!(!z.theta.is_empty(), "the loop publishes the design's θ");
        assert!(h.state().freq.analyses() >= 1, "analysed");
        assert!(
            !h.state().freq.has_pending(),
            "the design it shows is the latest"
        );
        // What the panel shows is the analysis of the z-plane's design (on the law's θ).
        let base = paper_scenario().model.expect("θ(0)");
        let z = h.state().freq_source_zplane().expect("followed");
        let want = LoopDesign::from_zplane(&z, &base, 2)
            .expect("design")
            .analyse()
            .expect("analysis");
        let got = match &h.state().freq.current {
            Some(Ok(c)) => c.clone(),
            other => panic!("no curves: {other:?}"),
        };
        assert_eq!(got.modulus_margin, want.modulus_margin);
        assert!(
            h.state().freq.desired.is_some(),
            "the desired design's curves"
        );
        h.run_steps(2);
        h.snapshot("viewer_freq");
        h.set_size(egui::vec2(800.0, 500.0));
        h.run_steps(3);
        h.snapshot("viewer_freq_800x500");
    }

    #[test]
    fn choosing_a_law_in_the_panel_switches_the_loops_law() {
        let mut h = live_harness();
        h.run_steps(2);
        assert_eq!(
            h.state().handle().expect("live").snapshot().law_name,
            "self_tuning"
        );
        h.get_by_label("Law").click();
        h.run_steps(2);
        h.get_by_label(LawKind::Pid.label()).click();
        h.run_steps(2);
        assert!(
            until(&mut h, |s| s.law_name == "pid"),
            "the loop thread runs the PID"
        );
        // The PID has no design: the z-plane says so; the loop still ticks.
        step(&mut h, 50);
        // No empty θ or estimator plots under a PID (the choice of plots is kept).
        let titles: Vec<String> = h
            .state()
            .traces
            .plots
            .plots
            .iter()
            .map(|p| p.title.clone())
            .collect();
        assert!(
            titles
                .iter()
                .all(|t| !t.contains('θ') && !t.contains("Prediction")),
            "{titles:?}"
        );
        assert!(h.state().settings().plots.contains(&PlotGroup::ThetaA));
        assert!(h.state().zplane_data().is_none());
        assert!(
            h.query_by_label_contains("no pole-placement design")
                .is_some()
        );
        // A slider change arrives and applies: ζ of M1 moves the desired poles.
        h.get_by_label("Law").click();
        h.run_steps(2);
        h.get_by_label(LawKind::FixedRst.label()).click();
        h.run_steps(2);
        assert!(until(&mut h, |s| s.law_name == "fixed_rst"));
        h.get_by_role_and_label(Role::Slider, "ζ M1")
            .set_value_accesskit(0.9);
        h.run_steps(2);
        step(&mut h, 1);
        let z = h.state().zplane_data().expect("a design");
        let want = (-0.9f64 * 200.0 * 0.0025).exp();
        assert!(
            z.desired.iter().any(|p| (p.norm() - want).abs() < 1e-9),
            "{:?}",
            z.desired
        );
    }

    #[test]
    fn a_recording_replays_in_the_same_panels() {
        let dir = std::env::temp_dir().join(format!("rig-view-rec-{}", std::process::id()));
        let trace = dir.join("run.csv");
        let loaded = paper_scenario();
        let mut cfg = LoopConfig::new(loaded.clone());
        cfg.start_paused = true;
        let handle = LoopHandle::spawn(cfg).expect("starts");
        handle
            .commands()
            .send(LoopCommand::StartRecording(trace.clone()));
        let (tick, events) = handle.step_blocking(400, WAIT).expect("steps");
        assert_eq!(tick, 400);
        assert!(
            events.contains(&LoopEvent::RecordingStarted(trace.clone())),
            "{events:?}"
        );
        handle.commands().send(LoopCommand::StopRecording);
        let stopped = (0..100).find_map(|_| match handle.wait_event(WAIT) {
            Some(LoopEvent::RecordingStopped { rows, .. }) => Some(rows),
            _ => None,
        });
        assert_eq!(stopped, Some(400));
        let live_y1: Vec<f64> = {
            let st = handle.stores();
            let s = st.signals.read();
            s.query(
                st.sig.y[0],
                crate::store::TimeWindow::new(0.0, 1.0),
                100_000,
            )
            .expect("query")
            .iter()
            .map(|p| p[1])
            .collect()
        };
        drop(handle);

        let replay = Replay::open(&trace).expect("the recording opens");
        assert_eq!(
            replay.scenario.as_deref(),
            Some(crate::live::runner::scenario_beside(&trace).as_path())
        );
        assert_eq!(replay.stores.signals.read().len(), 400);
        let z = replay
            .zplane_at(0.5)
            .expect("θ and the design from the scenario beside");
        assert_eq!(z.desired.len(), 4);
        let replay_y1: Vec<f64> = {
            let st = &replay.stores;
            let s = st.signals.read();
            s.query(
                st.sig.y[0],
                crate::store::TimeWindow::new(0.0, 1.0),
                100_000,
            )
            .expect("query")
            .iter()
            .map(|p| p[1])
            .collect()
        };
        assert_eq!(
            live_y1, replay_y1,
            "the replay shows what the live run showed"
        );

        let mut app = ViewerApp::replay(replay, ViewerSettings::default());
        app.set_deterministic(true);
        let mut h = Harness::builder()
            .with_size([1280.0, 800.0])
            .build_ui_state(|ui, app: &mut ViewerApp| app.ui(ui), app);
        h.run_steps(2);
        assert!(h.query_by_label_contains("replay t").is_some());
        h.get_by_role_and_label(Role::Slider, "Replay time [s]")
            .set_value_accesskit(0.25);
        h.run_steps(2);
        let snap = h.state().snapshot().clone();
        assert!((snap.t_s - 0.25).abs() < 1e-9, "{}", snap.t_s);
        // A replay hides the tuning panel but does not save that for the next live run.
        assert!(h.query_by_label("Control law").is_none());
        assert!(h.state().settings().show_tuning);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
