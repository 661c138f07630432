//! `rig view SCENARIO --headless --frames N --out DIR`: runs the scenario on the loop thread and
//! renders the whole viewer offscreen (wgpu, [`crate::offscreen::UiOffscreen`]) to N PNG frames
//! spread evenly over the run; the last frame shows the end of the run. No window, no display.

use super::{ViewerApp, ViewerError, ViewerSettings};
use crate::live::{LoopConfig, LoopHandle, Speed};
use crate::offscreen::UiOffscreen;
use crate::rig::RenderError;
use sim::scenario::LoadedScenario;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Options of [`render_frames`].
#[derive(Debug, Clone, PartialEq)]
pub struct HeadlessOptions {
    /// Frames to write (≥ 1).
    pub frames: usize,
    /// Output folder (created).
    pub out_dir: PathBuf,
    /// Frame size [points]. Default 1280 × 800.
    pub size_pt: [f32; 2],
    /// Pixels per point. Default 1.
    pub pixels_per_point: f32,
    /// θ(0) offered when switching laws (see [`ViewerApp::live`]).
    pub fallback_model: String,
}

impl HeadlessOptions {
    /// `frames` frames into `out_dir` at 1280 × 800.
    pub fn new(frames: usize, out_dir: impl Into<PathBuf>) -> Self {
        Self {
            frames,
            out_dir: out_dir.into(),
            size_pt: [1280.0, 800.0],
            pixels_per_point: 1.0,
            fallback_model: sim::scenario::BUILTIN_PAPER_RIG.into(),
        }
    }
}

/// Writes `viewer_NNNN.png` frames of the viewer running `loaded`: frame k shows the run at
/// t = (k + 1)/N of its duration. Returns the files.
pub fn render_frames(
    loaded: LoadedScenario,
    settings: ViewerSettings,
    opts: &HeadlessOptions,
) -> Result<Vec<PathBuf>, ViewerError> {
    let frames = opts.frames.max(1);
    controller::file_error::create_dir_all(&opts.out_dir)?;
    let mut off = UiOffscreen::new()?;
    let total_ticks = (loaded.scenario.duration_s / sim::TICK_S).round() as u64 + 1;
    let mut cfg = LoopConfig::new(loaded.clone());
    cfg.start_paused = true;
    cfg.speed = Speed::Max;
    cfg.fallback_model = opts.fallback_model.clone();
    let handle = LoopHandle::spawn(cfg)?;
    let mut app = ViewerApp::live(handle, &loaded, settings, opts.fallback_model.clone());
    app.set_deterministic(true);
    let mut done = 0u64;
    let mut paths = Vec::with_capacity(frames);
    for f in 0..frames {
        let target = ((f as u64 + 1) * total_ticks).div_ceil(frames as u64);
        if target > done {
            let h = app
                .handle()
                .ok_or(ViewerError::Loop(crate::live::StepError::Gone))?;
            let (tick, _) = h.step_blocking(target - done, Duration::from_secs(600))?;
            done = tick;
        }
        let img = off.render(opts.size_pt, opts.pixels_per_point, 3, |ui| app.ui(ui))?;
        let path = opts.out_dir.join(format!("viewer_{f:04}.png"));
        save_png(&img, &path)?;
        paths.push(path);
    }
    Ok(paths)
}

/// Saves an RGBA image as PNG.
pub fn save_png(img: &image::RgbaImage, path: &Path) -> Result<(), ViewerError> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|source| {
            ViewerError::Render(RenderError::Png {
                path: path.display().to_string(),
                source,
            })
        })
}
