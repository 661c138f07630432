//! A demo app shell: the rig view and live plots fed by a synthetic signal thread (sines into the
//! store at 400 Hz), laid out as the real viewer will be. `cargo run -p render --example demo`.
//!
//! The shell is thin (egui demo style): panels own their state and draw in `ui()`; the signal
//! thread owns the "plant" and writes the store and the latest pose; the UI only reads.

use crate::plots::{PlotSpec, PlotsPanel};
use crate::rig::{HeadlessRig, RenderError, RigGeometry, RigPose, RigScene, RigView, RigViewGpu};
use crate::store::{ChannelId, ChannelSpec, SharedStore, StoreConfig, StoreWriter};
use eframe::egui::{self, Color32};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Errors of [`run`].
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Neither `DISPLAY` nor `WAYLAND_DISPLAY` is set.
    #[error(
        "no display: neither DISPLAY nor WAYLAND_DISPLAY is set, so no window can open.\n\
         Use --headless to render frames to PNG without a window, or run under Xvfb \
         (xvfb-run -a ...)."
    )]
    NoDisplay,
    /// The window or its GPU surface could not be created.
    #[error(
        "could not open the viewer window: {0}\n\
         Use --headless to render frames to PNG without a window."
    )]
    Window(String),
    /// Headless rendering failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// Creating the output folder failed: its path and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
}

/// The demo's channels, in row order.
pub const DEMO_CHANNELS: [(&str, &str); 8] = [
    ("x1", "mm"),
    ("r1", "mm"),
    ("x2", "mm"),
    ("r2", "mm"),
    ("u1", "V"),
    ("u2", "V"),
    ("e1", "mm"),
    ("tick", "µs"),
];

/// Loop rate of the synthetic signal [Hz].
pub const DEMO_RATE_HZ: f64 = controller::io::RATE_HZ;

/// The synthetic rig at time `t_s`: a row of [`DEMO_CHANNELS`] and the pose.
pub fn synthetic_sample(t_s: f64, geo: &RigGeometry) -> ([f64; 8], RigPose) {
    let wheel_hz = [3.1, 4.3];
    let wheel = [TAU * wheel_hz[0] * t_s, TAU * wheel_hz[1] * t_s];
    let r1 = 3.0 * (TAU * 0.25 * t_s).sin().signum();
    let r2 = 6.0 * (TAU * 0.1 * t_s).sin();
    let x1 = r1 * (1.0 - (-((t_s % 2.0) * 4.0)).exp()) + 0.5 * wheel[0].sin();
    // M2 swings into its end stop (15 mm) now and then.
    let x2_free = r2 + 9.5 * (TAU * 0.07 * t_s).sin() + 0.6 * wheel[1].sin();
    let stop_mm = geo.end_stop_travel_m[1] * 1e3;
    let x2 = x2_free.clamp(-stop_mm, stop_mm);
    let u1 = (4.0 * (r1 - x1) + 2.5 * (TAU * 0.9 * t_s).sin()).clamp(-9.0, 9.0);
    let u2 = (1.4 * (r2 - x2_free) + 6.0 * (TAU * 0.13 * t_s).sin()).clamp(-9.0, 9.0);
    let e1 =
        0.05 * (TAU * 11.0 * t_s).sin() * (-(t_s % 8.0)).exp() + 0.01 * (TAU * 37.0 * t_s).sin();
    let tick = 38.0
        + 6.0 * (TAU * 0.5 * t_s).sin().abs()
        + if ((t_s * DEMO_RATE_HZ) as u64).is_multiple_of(997) {
            60.0
        } else {
            0.0
        };
    let x_m = [x1 * 1e-3, x2 * 1e-3];
    let r = geo.pinion_radius_m;
    let pose = RigPose {
        x_m,
        pinion_angle_rad: [x_m[0] / r, x_m[1] / r],
        wheel_angle_rad: wheel,
        saturated: [u1.abs() >= 9.0, u2.abs() >= 9.0],
        end_stop: [
            x1.abs() >= geo.end_stop_travel_m[0] * 1e3,
            x2.abs() >= stop_mm,
        ],
        twin_x_m: None,
    };
    ([x1, r1, x2, r2, u1, u2, e1, tick], pose)
}

/// The synthetic loop thread: writes a row every 2.5 ms and the latest pose.
#[derive(Debug)]
pub struct SignalThread {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl SignalThread {
    /// Starts at t = `start_s` (rounded to a tick), paced against the wall clock.
    pub fn start(
        mut writer: StoreWriter,
        pose: Arc<Mutex<RigPose>>,
        geo: RigGeometry,
        start_s: f64,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let handle = std::thread::Builder::new()
            .name("demo signal".into())
            .spawn(move || {
                let start = Instant::now();
                let dt = 1.0 / DEMO_RATE_HZ;
                let k0 = (start_s.max(0.0) * DEMO_RATE_HZ).round() as u64;
                let mut k = k0;
                while !stop2.load(Ordering::Relaxed) {
                    let t = k as f64 * dt;
                    let (row, p) = synthetic_sample(t, &geo);
                    if writer.push(t, &row).is_err() {
                        break;
                    }
                    if let Ok(mut slot) = pose.try_lock() {
                        *slot = p;
                    }
                    k += 1;
                    let due = start + Duration::from_secs_f64((k - k0) as f64 * dt);
                    if let Some(wait) = due.checked_duration_since(Instant::now()) {
                        std::thread::sleep(wait);
                    }
                }
            })
            .ok();
        Self { stop, handle }
    }
}

impl Drop for SignalThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The plots of the demo, over [`DEMO_CHANNELS`].
pub fn demo_plots() -> Vec<PlotSpec> {
    let blue = Color32::from_rgb(0x4c, 0x9b, 0xe8);
    let green = Color32::from_rgb(0x3c, 0xc0, 0x86);
    let grey = Color32::from_gray(150);
    vec![
        PlotSpec::new("M1: output vs reference", "x1 [mm]")
            .trace_colored(ChannelId(0), blue)
            .trace_colored(ChannelId(1), grey),
        PlotSpec::new("M2: output vs reference", "x2 [mm]")
            .trace_colored(ChannelId(2), green)
            .trace_colored(ChannelId(3), grey),
        PlotSpec::new("Control voltages", "u [V]")
            .trace_colored(ChannelId(4), blue)
            .trace_colored(ChannelId(5), green)
            .rails(9.0),
    ]
}

/// The demo app: rig view on the left, plots on the right, a status line.
pub struct DemoApp {
    store: SharedStore,
    pose: Arc<Mutex<RigPose>>,
    /// The rig view panel.
    pub rig: RigView,
    /// The plots panel.
    pub plots: PlotsPanel,
    _signal: Option<SignalThread>,
    frame_cpu_ms: f64,
    /// Show the CPU time of `ui()` in the status line (off in snapshot tests). Default on.
    pub show_ui_time: bool,
}

impl DemoApp {
    /// The app over a store and a pose slot that something else fills (no signal thread).
    pub fn new(store: SharedStore, pose: Arc<Mutex<RigPose>>) -> Self {
        Self {
            plots: PlotsPanel::new(store.clone(), demo_plots()),
            store,
            pose,
            rig: RigView::new("demo rig"),
            _signal: None,
            frame_cpu_ms: 0.0,
            show_ui_time: true,
        }
    }

    /// The app with its synthetic signal thread running, after `prefill_s` seconds of signal
    /// written at once (e.g. 3600 to see an hour of data at once).
    pub fn with_signal(prefill_s: f64) -> Self {
        let store = demo_store();
        let pose = Arc::new(Mutex::new(RigPose::default()));
        let mut app = Self::new(store.clone(), pose.clone());
        let geo = app.rig.geometry;
        let n = (prefill_s.max(0.0) * DEMO_RATE_HZ).round() as u64;
        {
            let mut s = store.write();
            for k in 0..n {
                let t = k as f64 / DEMO_RATE_HZ;
                // Rows are generated in time order, so the push cannot fail.
                let _ = s.push(t, &synthetic_sample(t, &geo).0);
            }
        }
        app._signal = Some(SignalThread::start(
            store.writer(),
            pose,
            geo,
            n as f64 / DEMO_RATE_HZ,
        ));
        app
    }

    /// The whole UI (also what kittest drives).
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let started = Instant::now();
        let pose = self.pose.lock().map(|p| *p).unwrap_or_default();
        egui::Panel::top("demo top").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.strong("Two-mass rig");
                ui.weak("viewer demo · synthetic signals");
                ui.separator();
                self.rig.controls_ui(ui);
            });
        });
        egui::Panel::bottom("demo status").show(ui, |ui| {
            ui.horizontal(|ui| {
                let s = self.store.read();
                let t = s.time_range_s().map_or(0.0, |r| r.1);
                ui.monospace(format!("t {t:8.2} s"));
                ui.separator();
                ui.monospace(format!("{} ch × {} samples", s.channels().len(), s.len()));
                ui.separator();
                ui.monospace(format!("store {:.1} MB", s.memory_bytes() as f64 / 1e6));
                ui.separator();
                if self.show_ui_time {
                    ui.monospace(format!("ui {:.2} ms", self.frame_cpu_ms));
                    ui.separator();
                }
                let flag = |ui: &mut egui::Ui, on: bool, text: &str, c: Color32| {
                    let color = if on { c } else { Color32::from_gray(90) };
                    ui.colored_label(color, text);
                };
                for i in 0..2 {
                    flag(
                        ui,
                        pose.saturated[i],
                        &format!("u{} sat", i + 1),
                        Color32::from_rgb(0xe5, 0x48, 0x4d),
                    );
                    flag(
                        ui,
                        pose.end_stop[i],
                        &format!("M{} stop", i + 1),
                        Color32::from_rgb(0xff, 0x8a, 0x1f),
                    );
                }
            });
        });
        egui::Panel::left("demo rig")
            .resizable(true)
            .default_size(460.0)
            .show(ui, |ui| {
                self.rig.ui(ui, &pose);
            });
        egui::CentralPanel::default().show(ui, |ui| {
            self.plots.ui(ui);
        });
        ui.ctx().request_repaint();
        // Smoothed CPU time of ui() (without tessellation and GPU work).
        let ms = started.elapsed().as_secs_f64() * 1e3;
        self.frame_cpu_ms = if self.frame_cpu_ms == 0.0 {
            ms
        } else {
            0.9 * self.frame_cpu_ms + 0.1 * ms
        };
    }
}

impl eframe::App for DemoApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        DemoApp::ui(self, ui);
    }
}

/// A store for [`DEMO_CHANNELS`], one hour deep.
pub fn demo_store() -> SharedStore {
    SharedStore::new(StoreConfig::new(
        DEMO_CHANNELS
            .iter()
            .map(|(n, u)| ChannelSpec::new(*n, *u))
            .collect(),
    ))
}

/// Options of [`run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoOptions {
    /// Seconds of synthetic signal written before the window opens. Default 0.
    pub prefill_s: f64,
    /// Initial plot window [s]. Default 10.
    pub window_s: f64,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            prefill_s: 0.0,
            window_s: 10.0,
        }
    }
}

/// Opens the demo window. Without a display it returns [`DemoError::NoDisplay`] (whose message
/// points to `--headless`) instead of letting winit fail.
pub fn run(opts: DemoOptions) -> Result<(), DemoError> {
    if !crate::display::display_available() {
        return Err(DemoError::NoDisplay);
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_title("rig viewer demo"),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "rig viewer demo",
        options,
        Box::new(|cc| {
            match cc.wgpu_render_state.as_ref() {
                Some(rs) => RigViewGpu::install(rs),
                None => return Err("the wgpu renderer is not available".into()),
            }
            let mut app = DemoApp::with_signal(opts.prefill_s);
            app.plots.view.window_s = opts.window_s;
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| DemoError::Window(e.to_string()))
}

/// Renders `frames` frames (25 per second of signal time) without a window to
/// `out_dir/viewer_NNNN.png`: the whole viewer (rig view, plots, status line) at `width` ×
/// `height` px, or with `rig_only` just the 3D rig to `out_dir/rig_NNNN.png`.
pub fn run_headless(
    frames: usize,
    out_dir: &Path,
    width: u32,
    height: u32,
    rig_only: bool,
) -> Result<Vec<PathBuf>, DemoError> {
    controller::file_error::create_dir_all(out_dir)?;
    let save = |img: &image::RgbaImage, path: &Path| {
        img.save_with_format(path, image::ImageFormat::Png)
            .map_err(|source| RenderError::Png {
                path: path.display().to_string(),
                source,
            })
    };
    let mut paths = Vec::with_capacity(frames);
    if rig_only {
        let mut rig = HeadlessRig::new()?;
        let mut scene = RigScene::default();
        for f in 0..frames {
            let t = f as f64 / 25.0;
            scene.pose = synthetic_sample(t, &scene.geometry).1;
            let path = out_dir.join(format!("rig_{f:04}.png"));
            save(&rig.render(&scene, width, height)?, &path)?;
            paths.push(path);
        }
        return Ok(paths);
    }
    let store = demo_store();
    let pose = Arc::new(Mutex::new(RigPose::default()));
    let mut app = DemoApp::new(store.clone(), pose.clone());
    app.show_ui_time = false;
    let geo = app.rig.geometry;
    let mut off = crate::offscreen::UiOffscreen::new()?;
    let mut writer = store.writer();
    let mut k: u64 = 0;
    for f in 0..frames {
        let t_frame = f as f64 / 25.0;
        while (k as f64) / DEMO_RATE_HZ <= t_frame {
            let t = k as f64 / DEMO_RATE_HZ;
            let (row, p) = synthetic_sample(t, &geo);
            // Rows are generated in time order, so the push cannot fail.
            let _ = writer.push(t, &row);
            if let Ok(mut slot) = pose.lock() {
                *slot = p;
            }
            k += 1;
        }
        writer.flush();
        let img = off.render([width as f32, height as f32], 1.0, 2, |ui| app.ui(ui))?;
        let path = out_dir.join(format!("viewer_{f:04}.png"));
        save(&img, &path)?;
        paths.push(path);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;

    /// An output folder that cannot be made is a [`controller::FileError`]: the message names the
    /// folder and holds the OS's reason, and the source is the `io::Error` (before any GPU work).
    #[test]
    fn an_output_folder_under_a_file_names_it_and_keeps_the_os_error() {
        use std::error::Error as _;
        let d = std::env::temp_dir().join(format!("render-demo-io-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("plain"), "x").unwrap();
        let out = d.join("plain/frames");
        let e = run_headless(1, &out, 64, 64, true).unwrap_err();
        let text = e.to_string();
        assert!(
            matches!(&e, DemoError::Io(f) if f.path() == out.as_path()),
            "{e:?}"
        );
        let os = e
            .source()
            .and_then(|s| s.downcast_ref::<std::io::Error>())
            .expect("the source is the io::Error");
        assert_eq!(os.kind(), std::io::ErrorKind::NotADirectory);
        assert!(
            text.contains(&out.display().to_string()) && text.contains(&os.to_string()),
            "{text}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
    use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};

    /// The demo layout with 12 s of deterministic synthetic data (no thread, no clock).
    #[test]
    fn demo_app_layout_snapshot() {
        let store = demo_store();
        let geo = RigGeometry::default();
        let mut pose = RigPose::default();
        {
            let mut w = store.writer();
            for k in 0..(12 * 400) {
                let t = k as f64 / DEMO_RATE_HZ;
                let (row, p) = synthetic_sample(t, &geo);
                w.push(t, &row).expect("row");
                pose = p;
            }
        }
        let mut app = DemoApp::new(store, Arc::new(Mutex::new(pose)));
        app.show_ui_time = false;
        let rs = create_render_state(
            default_wgpu_setup(),
            eframe::egui_wgpu::RendererOptions::PREDICTABLE,
        );
        RigViewGpu::install(&rs);
        let mut h = Harness::builder()
            .with_size([1280.0, 800.0])
            .renderer(WgpuTestRenderer::from_render_state(rs))
            .build_ui_state(|ui, app: &mut DemoApp| app.ui(ui), app);
        h.run_steps(3);
        h.snapshot("demo_app");
    }

    #[test]
    fn no_display_message_points_to_headless() {
        let msg = DemoError::NoDisplay.to_string();
        assert!(
            msg.contains("--headless") && msg.contains("DISPLAY"),
            "{msg}"
        );
    }
}
