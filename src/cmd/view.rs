//! `rig view`: the live viewer window, a replay of a recorded trace, or the viewer rendered
//! headless to PNG frames.

use super::assets::AssetsArg;
use anyhow::{Context, Result, bail};
use clap::Args;
use render::live::{LoopConfig, LoopHandle, Replay, Speed};
use render::viewer::headless::{HeadlessOptions, render_frames};
use render::viewer::window::{self, WindowContent, WindowOptions};
use render::viewer::{ViewerError, ViewerSettings};
use sim::scenario::LoadedScenario;
use std::path::{Path, PathBuf};

/// The scenario `rig view` opens without one: the paper's vibration-suppression experiment.
pub const DEFAULT_SCENARIO: &str = "scenarios/paper/05-vibration-suppression.toml";

/// The θ(0) offered when switching to a law that needs a model in a scenario without one: the
/// paper rig's identified model.
pub const FALLBACK_MODEL: &str = sim::scenario::DEFAULT_MODEL;

/// Arguments of `rig view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Scenario file (default: the paper's vibration-suppression experiment).
    pub scenario: Option<PathBuf>,
    /// Open a recorded trace (a `rig run` or `rig view` CSV) instead, with a time scrubber.
    #[arg(long, value_name = "TRACE.csv", conflicts_with = "scenario")]
    pub replay: Option<PathBuf>,
    /// No window: run the scenario and render the viewer to PNG frames.
    #[arg(long)]
    pub headless: bool,
    /// Frames to render with --headless, spread evenly over the run.
    #[arg(long, default_value_t = 10, requires = "headless")]
    pub frames: usize,
    /// Output folder of --headless.
    #[arg(long, default_value = "frames", requires = "headless")]
    pub out: PathBuf,
    /// Window or frame size in points, WIDTHxHEIGHT. The window: default the size it had when
    /// last closed, else 1280x800; given, it wins over the saved one. Frames: default 1280x800.
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[f32; 2]>,
    /// Pacing of the loop: 0.1, 1 or max (default: the last one used, else 1).
    #[arg(long, value_parser = parse_speed)]
    pub speed: Option<Speed>,
    /// Start paused.
    #[arg(long)]
    pub paused: bool,
    /// Save a screenshot of the window to this PNG after --exit-after-s, then close.
    #[arg(long, requires = "exit_after_s")]
    pub screenshot: Option<PathBuf>,
    /// Close the window after this many seconds.
    #[arg(long)]
    pub exit_after_s: Option<f64>,
    /// Write the session's figures to this JSON file when the window closes: frames drawn
    /// (rate, frame-to-frame p50/p99/max), the throttle's levels, the loop's late ticks and
    /// stops by cause, and the rig's round trip and missed commands (scripts/bench-view-link).
    #[arg(long, value_name = "FILE.json", conflicts_with = "headless")]
    pub metrics: Option<PathBuf>,
    /// The assets directory (the default scenario, the fallback model, models a scenario names).
    #[command(flatten)]
    pub assets: AssetsArg,
    /// Draw this recorded trace (a `rig run` or `rig view` CSV) faint on the plots as a reference:
    /// its y1, y2, voltages and prediction errors at their own t_s.
    #[arg(long, value_name = "TRACE.csv", conflicts_with = "headless")]
    pub ghost: Option<PathBuf>,
    /// Open the Timing panel (View ▸ Timing) at the start: histograms of the law's compute and,
    /// with a rig, the host's answer and the round trip.
    #[arg(long, conflicts_with = "headless")]
    pub timing: bool,
    /// Ignore the saved layout and settings for this run.
    #[arg(long)]
    pub reset_settings: bool,
    /// History kept for the main plots [s] (8 channels; an hour is about 170 MB).
    #[arg(long, default_value_t = 3600.0)]
    pub history_s: f64,
    /// Drive the physical rig (or `rig emulate`) on this serial port, with the scenario's plant
    /// as its shadow twin. Default: the scenario's `[serial] port`, if it has one.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["replay", "headless"])]
    pub port: Option<String>,
    /// With a serial rig: clear a latched rig fault (watchdog, soft limit, e-stop) before arming.
    /// (In the window, Reset does the same.)
    #[arg(long)]
    pub clear_fault: bool,
}

fn parse_size(s: &str) -> Result<[f32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1280x800"))?;
    let p = |v: &str| {
        v.trim()
            .parse::<f32>()
            .ok()
            .filter(|x| (100.0..=8192.0).contains(x))
            .ok_or_else(|| format!("`{v}`: expected a size between 100 and 8192"))
    };
    Ok([p(w)?, p(h)?])
}

fn parse_speed(s: &str) -> Result<Speed, String> {
    match s.trim().trim_end_matches(['x', '×']) {
        "0.1" => Ok(Speed::Tenth),
        "1" => Ok(Speed::RealTime),
        "max" => Ok(Speed::Max),
        other => Err(format!("`{other}`: expected 0.1, 1 or max")),
    }
}

fn load(path: &Path) -> Result<LoadedScenario> {
    // Absolute, so that saved scenarios and recordings name absolute paths.
    let abs = std::fs::canonicalize(path)
        .with_context(|| format!("cannot open the scenario {}", path.display()))?;
    Ok(LoadedScenario::load(&abs)?)
}

/// Runs `rig view`.
pub fn run(a: &ViewArgs) -> Result<()> {
    if !(a.history_s > 0.0 && a.history_s.is_finite()) {
        bail!(
            "--history-s {}: must be a positive number of seconds",
            a.history_s
        );
    }
    if let Some(s) = a.exit_after_s
        && !(s >= 0.0 && s.is_finite())
    {
        bail!("--exit-after-s {s}: must be zero or positive seconds");
    }
    // Needed for the default scenario and the fallback model; a scenario or replay of one's own
    // runs without (and its models are then looked for beside it only).
    let assets = a.assets.resolve();
    if a.assets.assets.is_some() {
        // An explicit --assets that does not exist is an error, whatever else is asked.
        assets.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    let fallback = match &assets {
        Ok(d) => d.join(FALLBACK_MODEL).display().to_string(),
        Err(_) => sim::scenario::BUILTIN_PAPER_RIG.to_string(),
    };
    let opts = WindowOptions {
        size_pt: a.size,
        screenshot: a.screenshot.clone(),
        exit_after_s: a.exit_after_s,
        reset_settings: a.reset_settings,
        persistence_path: None,
        metrics: a.metrics.clone(),
        ghost: a.ghost.clone(),
        timing: a.timing,
    };
    if let Some(trace) = &a.replay {
        if a.headless {
            bail!(
                "--headless renders a scenario run; open a trace in the window (without --headless)"
            );
        }
        let replay = Replay::open(trace)?;
        if replay.truncated {
            eprintln!(
                "note: {}: the last line was incomplete (a killed run) and was dropped",
                trace.display()
            );
        }
        return window::run(WindowContent::Replay(Box::new(replay)), opts).map_err(explain);
    }
    let path = match &a.scenario {
        Some(p) => p.clone(),
        None => assets?.join(DEFAULT_SCENARIO),
    };
    let loaded = load(&path)?;
    if a.headless {
        if a.frames == 0 {
            bail!("--frames 0: ask for at least one frame");
        }
        let mut o = HeadlessOptions::new(a.frames, a.out.clone());
        o.size_pt = a.size.unwrap_or([1280.0, 800.0]);
        o.fallback_model = fallback;
        let paths = render_frames(loaded, ViewerSettings::default(), &o)?;
        println!(
            "wrote {} viewer frames to {} ({} … {})",
            paths.len(),
            a.out.display(),
            paths
                .first()
                .map_or(String::new(), |p| p.display().to_string()),
            paths
                .last()
                .map_or(String::new(), |p| p.display().to_string()),
        );
        return Ok(());
    }
    // Say so before starting anything when no window can open.
    if !window::display_available() {
        return Err(explain(ViewerError::NoDisplay));
    }
    let mut cfg = LoopConfig::new(loaded.clone());
    // `--port` wins over the scenario's port; the scenario's other [serial] settings still apply.
    let serial = match (&a.port, &loaded.scenario.serial) {
        (Some(p), Some(s)) => Some(sim::scenario::SerialSection {
            port: p.clone(),
            ..s.clone()
        }),
        (Some(p), None) => Some(sim::scenario::SerialSection::new(p.clone())),
        (None, s) => s.clone(),
    };
    if let Some(serial) = serial {
        let port = serial.port.clone();
        let rig = super::connect_rig(&serial, a.clear_fault)?;
        cfg.serial = Some(render::live::SerialConnection {
            port,
            rig: Box::new(rig),
        });
        // Armed at the loop's first exchange, after the window's first frames (or 5 s): its
        // start loads both cores of a small machine, and an armed rig's watchdog is 10 ms.
        cfg.arm_after_window = Some(render::live::WINDOW_START_TIMEOUT);
    }
    cfg.fallback_model = fallback.clone();
    cfg.start_paused = a.paused;
    cfg.speed = a.speed.unwrap_or(Speed::RealTime);
    cfg.signals_history_s = a.history_s;
    let handle = LoopHandle::spawn(cfg)?;
    window::run(
        WindowContent::Live {
            handle: Box::new(handle),
            loaded: Box::new(loaded),
            fallback_model: fallback,
            speed_from_cli: a.speed.is_some(),
        },
        opts,
    )
    .map_err(explain)
}

fn explain(e: ViewerError) -> anyhow::Error {
    anyhow::Error::new(e)
}
