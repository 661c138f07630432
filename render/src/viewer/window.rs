//! The viewer window (eframe + wgpu). Without a display it says so and points to `--headless`
//! instead of letting winit fail. `--screenshot PATH --exit-after-s S` saves what the window shows
//! (eframe's viewport screenshot, read back from the window's own surface) after S seconds and
//! closes it, for the window test under Xvfb.

use super::{SETTINGS_KEY, ViewerApp, ViewerError, ViewerSettings};
use crate::live::{LoopCommand, LoopHandle, Replay};
use crate::rig::RigViewGpu;
use eframe::egui;
use sim::scenario::LoadedScenario;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Seconds the window stays open after a screenshot was written (so that an outside screenshot
/// of the X display can be taken meanwhile).
pub const LINGER_AFTER_SCREENSHOT_S: f64 = 2.0;

/// What the window shows.
pub enum WindowContent {
    /// A live run.
    Live {
        /// The running loop.
        handle: Box<LoopHandle>,
        /// Its scenario.
        loaded: Box<LoadedScenario>,
        /// θ(0) offered when switching laws.
        fallback_model: String,
        /// The speed was given on the command line (else the persisted one is used).
        speed_from_cli: bool,
    },
    /// A recorded trace.
    Replay(Box<Replay>),
}

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct WindowOptions {
    /// Window size [points]. When given it wins over the size eframe saved from the last run
    /// (eframe restores that one first; the window is resized to this on its first frames).
    /// Default `None`: the saved size, else 1280 × 800.
    pub size_pt: Option<[f32; 2]>,
    /// Save a screenshot of the window here after `exit_after_s` (then close).
    pub screenshot: Option<PathBuf>,
    /// Close the window after this many seconds (after the screenshot, if one is asked for).
    pub exit_after_s: Option<f64>,
    /// Ignore the persisted settings (they are still saved on exit).
    pub reset_settings: bool,
    /// Where eframe keeps its state (default: the platform's data folder, app id `rig-view`).
    pub persistence_path: Option<PathBuf>,
    /// Write the session's figures (frames, throttle, loop and link timing) here as JSON when
    /// the window closes ([`super::run_metrics::ViewerRunMetrics`]).
    pub metrics: Option<PathBuf>,
    /// A recorded trace drawn faint on the plots as a reference (`rig view --ghost`).
    pub ghost: Option<PathBuf>,
    /// Open the Timing panel (View ▸ Timing) at the start (`rig view --timing`).
    pub timing: bool,
}

pub use crate::display::display_available;

type Shot = Arc<Mutex<Option<Result<PathBuf, String>>>>;

struct ExitPlan {
    at_s: f64,
    screenshot: Option<PathBuf>,
    requested: bool,
    result: Shot,
    done_at: Option<Instant>,
}

type MetricsSlot = Arc<Mutex<Option<super::run_metrics::ViewerRunMetrics>>>;

/// Frames during which an asked-for size is sent again until the window has it.
const RESIZE_TRIES: u32 = 30;

struct WindowApp {
    app: ViewerApp,
    started: Instant,
    plan: Option<ExitPlan>,
    /// The size asked for on the command line [points], and tries left to get it.
    resize: Option<(egui::Vec2, u32)>,
    /// The session's figures, refreshed every frame when `--metrics` asks for them.
    metrics: Option<MetricsSlot>,
}

fn to_rgba(img: &egui::ColorImage) -> Option<image::RgbaImage> {
    let [w, h] = img.size;
    let mut raw = Vec::with_capacity(w * h * 4);
    for p in &img.pixels {
        let [r, g, b, _] = p.to_srgba_unmultiplied();
        raw.extend_from_slice(&[r, g, b, 255]);
    }
    image::RgbaImage::from_raw(w as u32, h as u32, raw)
}

impl eframe::App for WindowApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if let Some((want, tries)) = self.resize.as_mut() {
            let has = ui
                .ctx()
                .input(|i| i.viewport().inner_rect.map(|r| r.size()));
            if has.is_some_and(|h| (h - *want).length() < 1.5) || *tries == 0 {
                self.resize = None;
            } else {
                *tries -= 1;
                ui.ctx()
                    .send_viewport_cmd(egui::ViewportCommand::InnerSize(*want));
                ui.ctx().request_repaint();
            }
        }
        eframe::App::ui(&mut self.app, ui, frame);
        if let Some(slot) = &self.metrics
            && let Ok(mut m) = slot.lock()
        {
            *m = Some(self.app.run_metrics());
        }
        let Some(plan) = self.plan.as_mut() else {
            return;
        };
        let ctx = ui.ctx().clone();
        // Wake up for the plan (not every frame: the viewer's own frame cap and throttle decide
        // the rate, and a fixed 20 Hz here would override them).
        let left_s = plan.at_s - self.started.elapsed().as_secs_f64();
        if left_s > 0.0 {
            ctx.request_repaint_after(Duration::from_secs_f64(left_s.min(1.0)));
            return;
        }
        ctx.request_repaint_after(Duration::from_millis(50));
        match (&plan.screenshot, plan.requested) {
            (Some(path), false) => {
                plan.requested = true;
                let path = path.clone();
                let slot = plan.result.clone();
                ctx.request_screenshot(move |img| {
                    let r = to_rgba(&img)
                        .ok_or_else(|| "the screenshot has no pixels".to_string())
                        .and_then(|i| {
                            super::headless::save_png(&i, &path).map_err(|e| e.to_string())
                        })
                        .map(|()| path.clone());
                    if let Ok(mut s) = slot.lock() {
                        *s = Some(r);
                    }
                });
            }
            (Some(_), true) => {
                let finished = plan.result.lock().map(|s| s.is_some()).unwrap_or(true);
                if finished && plan.done_at.is_none() {
                    plan.done_at = Some(Instant::now());
                    if let Ok(s) = plan.result.lock() {
                        match s.as_ref() {
                            Some(Ok(p)) => println!("screenshot: {}", p.display()),
                            Some(Err(e)) => eprintln!("screenshot failed: {e}"),
                            None => {}
                        }
                    }
                }
                if plan
                    .done_at
                    .is_some_and(|t| t.elapsed().as_secs_f64() >= LINGER_AFTER_SCREENSHOT_S)
                {
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            }
            (None, _) => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
        }
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::App::save(&mut self.app, storage);
    }
}

/// Opens the viewer window and returns when it is closed.
pub fn run(content: WindowContent, opts: WindowOptions) -> Result<(), ViewerError> {
    if !display_available() {
        return Err(ViewerError::NoDisplay);
    }
    let title = match &content {
        WindowContent::Live { loaded, .. } => format!("rig view · {}", loaded.scenario.name),
        WindowContent::Replay(r) => format!("rig view · replay {}", r.path.display()),
    };
    // With a rig, the UI thread and everything it starts (winit, the rasteriser's threads) stay
    // off the core the loop thread is pinned to (controller::realtime): on a PREEMPT_NONE kernel
    // their time in the kernel would otherwise delay the loop's wake-ups by milliseconds.
    if let WindowContent::Live { handle, .. } = &content
        && matches!(
            handle.snapshot().link,
            crate::live::LinkStatus::Serial { .. }
        )
    {
        controller::realtime::avoid_rt_core();
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(opts.size_pt.unwrap_or([1280.0, 800.0]))
            .with_min_inner_size([640.0, 400.0])
            .with_title(&title)
            .with_app_id("rig-view"),
        renderer: eframe::Renderer::Wgpu,
        persistence_path: opts.persistence_path.clone(),
        ..Default::default()
    };
    let shot: Shot = Arc::new(Mutex::new(None));
    let plan = opts.exit_after_s.map(|s| ExitPlan {
        at_s: s.max(0.0),
        screenshot: opts.screenshot.clone(),
        requested: false,
        result: shot.clone(),
        done_at: None,
    });
    let mut content = Some(content);
    let reset = opts.reset_settings;
    let resize = opts.size_pt.map(|[w, h]| (egui::vec2(w, h), RESIZE_TRIES));
    let metrics: Option<MetricsSlot> = opts.metrics.as_ref().map(|_| Arc::default());
    let metrics_slot = metrics.clone();
    let ghost = opts.ghost.clone();
    let timing = opts.timing;
    eframe::run_native(
        "rig-view",
        options,
        Box::new(move |cc| {
            match cc.wgpu_render_state.as_ref() {
                Some(rs) => RigViewGpu::install(rs),
                None => return Err("the wgpu renderer is not available".into()),
            }
            let settings: ViewerSettings = if reset {
                ViewerSettings::default()
            } else {
                cc.storage
                    .and_then(|s| eframe::get_value(s, SETTINGS_KEY))
                    .unwrap_or_default()
            };
            let app = match content.take() {
                Some(WindowContent::Live {
                    handle,
                    loaded,
                    fallback_model,
                    speed_from_cli,
                }) => {
                    if !speed_from_cli {
                        handle
                            .commands()
                            .send(LoopCommand::SetSpeed(settings.speed));
                    }
                    ViewerApp::live(*handle, &loaded, settings, fallback_model)
                }
                Some(WindowContent::Replay(r)) => ViewerApp::replay(*r, settings),
                None => return Err("the viewer was already created".into()),
            };
            let mut app = app;
            if timing {
                app.set_show_timing_panel(true);
            }
            if let Some(g) = &ghost {
                app.load_ghost(g);
            }
            Ok(Box::new(WindowApp {
                app,
                started: Instant::now(),
                plan,
                resize,
                metrics: metrics_slot,
            }))
        }),
    )
    .map_err(|e| ViewerError::Window(e.to_string()))?;
    if let (Some(path), Some(slot)) = (&opts.metrics, &metrics) {
        write_metrics(path, slot)?;
    }
    match shot.lock().map(|s| s.clone()) {
        Ok(Some(Err(e))) => Err(ViewerError::Window(format!("screenshot: {e}"))),
        Ok(None) if opts.screenshot.is_some() => Err(ViewerError::Window(
            "the window closed before the screenshot was taken".into(),
        )),
        _ => Ok(()),
    }
}

/// Writes the last figures of the session to `path` (JSON).
fn write_metrics(path: &std::path::Path, slot: &MetricsSlot) -> Result<(), ViewerError> {
    let none = |why| ViewerError::NoMetrics {
        path: path.display().to_string(),
        why,
    };
    let m = slot
        .lock()
        .map_err(|_| none("the metrics slot was poisoned"))?
        .clone()
        .ok_or_else(|| none("the window closed before its first frame"))?;
    // Plain numbers and strings: serialising them cannot fail, but say so if it ever does.
    let text = serde_json::to_string_pretty(&m).map_err(|_| none("they are not JSON"))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        controller::file_error::create_dir_all(dir)?;
    }
    Ok(controller::file_error::write(path, text + "\n")?)
}
