//! `rig view` for real: the window under a private Xvfb display (wgpu on Mesa's lavapipe), the
//! no-display message, and the headless frames.
//!
//! The window test needs Xvfb and ImageMagick (`scripts/setup` installs them). When they are
//! missing it fails under `scripts/test` (which sets `RIG_REQUIRE_WINDOW_TEST=1`) and otherwise
//! skips with a loud message; it never skips when they are present.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const RIG: &str = env!("CARGO_BIN_EXE_rig");

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("test output folder");
    d
}

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A private X server on a free display, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut d = 100 + std::process::id() % 400 + 7 * k;
        loop {
            let taken = Path::new(&format!("/tmp/.X11-unix/X{d}")).exists()
                || Path::new(&format!("/tmp/.X{d}-lock")).exists();
            if !taken {
                break;
            }
            d += 1;
        }
        let child = Command::new("Xvfb")
            .args([
                &format!(":{d}"),
                "-screen",
                "0",
                "1280x800x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts");
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{d}"));
        let until = Instant::now() + Duration::from_secs(20);
        while !socket.exists() {
            assert!(Instant::now() < until, "Xvfb :{d} did not come up");
            std::thread::sleep(Duration::from_millis(50));
        }
        Xvfb {
            child,
            display: format!(":{d}"),
        }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn count(
    img: &image::RgbImage,
    x: std::ops::Range<u32>,
    y: std::ops::Range<u32>,
    f: impl Fn([u8; 3]) -> bool,
) -> usize {
    let mut n = 0;
    for yy in y {
        for xx in x.clone() {
            if xx < img.width() && yy < img.height() && f(img.get_pixel(xx, yy).0) {
                n += 1;
            }
        }
    }
    n
}

fn rgb(p: [u8; 3]) -> (i32, i32, i32) {
    (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]))
}

/// The rig's blue M1 (0x3d8fe0, lit) and green M2 (0x36b37e, lit).
fn rig_blue(p: [u8; 3]) -> bool {
    let (r, g, b) = rgb(p);
    b > 150 && r < 110 && (90..190).contains(&g) && b > g + 30
}
fn rig_green(p: [u8; 3]) -> bool {
    let (r, g, b) = rgb(p);
    g > 120 && r < 110 && g > b + 20 && g > r + 50
}
/// The traces' M1 blue (0x4c9be8) and M2 green (0x3cc086).
fn trace_blue(p: [u8; 3]) -> bool {
    let (r, g, b) = rgb(p);
    b > 170 && r < 130 && g > 110 && b > r + 60
}
fn trace_green(p: [u8; 3]) -> bool {
    let (r, g, b) = rgb(p);
    g > 150 && r < 120 && g > b + 30
}

/// Asserts that a 1280 × 800 picture of the viewer is not blank and shows the rig (left) and
/// the plots (middle).
fn assert_viewer(img: &image::RgbImage, what: &str, estop: bool) {
    assert!(
        img.width() >= 1200 && img.height() >= 760,
        "{what}: {}×{}",
        img.width(),
        img.height()
    );
    let mut colours = std::collections::HashSet::new();
    for p in img.pixels() {
        colours.insert(p.0);
    }
    assert!(
        colours.len() > 500,
        "{what}: blank ({} colours)",
        colours.len()
    );
    // The rig in the left panel, above the z-plane.
    let blue = count(img, 0..400, 100..480, rig_blue);
    let green = count(img, 0..400, 100..480, rig_green);
    assert!(blue > 400, "{what}: M1 (blue) in the rig view: {blue} px");
    assert!(
        green > 400,
        "{what}: M2 (green) in the rig view: {green} px"
    );
    // The traces in the central panel.
    let tb = count(img, 420..940, 60..760, trace_blue);
    let tg = count(img, 420..940, 60..760, trace_green);
    assert!(tb > 1500, "{what}: M1 traces: {tb} px");
    assert!(tg > 1500, "{what}: M2 traces: {tg} px");
    // The e-stop button's red in the top bar (live runs only).
    if estop {
        let red = count(img, 300..1000, 0..60, |p| {
            p[0] > 110 && p[1] < 60 && p[2] < 60
        });
        assert!(red > 100, "{what}: the E-STOP button: {red} px");
    }
}

/// The window test's tools, or `None` after saying why it skips (it fails instead under
/// `scripts/test`).
fn window_tools() -> Option<()> {
    let missing: Vec<&str> = ["Xvfb", "import"]
        .into_iter()
        .filter(|t| !have(t))
        .collect();
    if missing.is_empty() {
        return Some(());
    }
    let msg = format!(
        "the window test needs {} (scripts/setup installs xvfb and imagemagick)",
        missing.join(" and ")
    );
    if std::env::var_os("RIG_REQUIRE_WINDOW_TEST").is_some() {
        panic!("{msg}");
    }
    eprintln!("\n*** SKIPPED: {msg} ***\n");
    None
}

/// `rig view` on the private display `x`, with eframe's state in `state` (and a private runtime
/// folder beside it), so no test sees another's saved settings.
fn viewer(x: &Xvfb, state: &Path) -> Command {
    let runtime = state.with_file_name("runtime");
    std::fs::create_dir_all(&runtime).expect("runtime dir");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700));
    }
    let mut c = Command::new(RIG);
    c.arg("view")
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("XDG_DATA_HOME", state)
        .env("XDG_CONFIG_HOME", state)
        .env("XDG_RUNTIME_DIR", &runtime);
    c
}

/// The window tests take turns: each draws on lavapipe (software Vulkan, both cores), and the
/// emulator test below measures whether the loop keeps the rig's deadlines next to one viewer,
/// not next to three.
static ONE_WINDOW_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_window() -> std::sync::MutexGuard<'static, ()> {
    ONE_WINDOW_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Runs `rig view ARGS --screenshot … --exit-after-s S` on a private display; returns the
/// window's own screenshot, the X display's (`import -window root`, taken while the window
/// lingers after its screenshot) and the folder holding eframe's saved state.
fn run_window(name: &str, args: &[&str], exit_after_s: u32) -> (PathBuf, PathBuf, PathBuf) {
    let _one = one_window();
    let dir = out_dir(name);
    let state = dir.join("state");
    let shot = dir.join("window.png");
    let root = dir.join("x_root.png");
    let x = Xvfb::start();
    let mut app = viewer(&x, &state)
        .args(args)
        .args(["--reset-settings", "--size", "1280x800", "--exit-after-s"])
        .arg(exit_after_s.to_string())
        .arg("--screenshot")
        .arg(&shot)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rig view starts");
    let until = Instant::now() + Duration::from_secs(120);
    while !shot.exists() {
        if let Ok(Some(status)) = app.try_wait() {
            let out = app.wait_with_output().expect("output");
            panic!(
                "rig view exited ({status}) before its screenshot:\n{}\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        if Instant::now() > until {
            let _ = app.kill();
            panic!("no screenshot after 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_millis(300));
    let imported = Command::new("import")
        .args(["-display", &x.display, "-window", "root"])
        .arg(&root)
        .status()
        .expect("import runs");
    let until = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(s) = app.try_wait().expect("wait") {
            break s;
        }
        if Instant::now() > until {
            let _ = app.kill();
            panic!("rig view did not close after its screenshot");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = app.wait_with_output().expect("output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        status.success(),
        "rig view failed ({status}):\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("screenshot:"), "{stdout}");
    assert!(imported.success(), "import -window root failed");
    println!("screenshots: {} {}", shot.display(), root.display());
    (shot, root, state)
}

#[test]
fn the_window_opens_and_shows_the_rig_and_the_plots() {
    if window_tools().is_none() {
        return;
    }
    let (shot, root, state) = run_window("view_window", &[], 8);
    let img = image::open(&shot).expect("the screenshot reads").to_rgb8();
    assert_viewer(&img, "the window's own screenshot", true);
    let img = image::open(&root)
        .expect("the X screenshot reads")
        .to_rgb8();
    assert_viewer(&img, "the X display (import -window root)", true);
    // The settings were saved on exit (eframe storage).
    let saved = walk(&state)
        .into_iter()
        .any(|p| p.to_string_lossy().contains("rig-view"));
    assert!(saved, "eframe saved the settings under {}", state.display());
}

#[test]
fn a_replay_opens_in_the_window() {
    if window_tools().is_none() {
        return;
    }
    // A three-second run of the default scenario, recorded by `rig run`.
    let dir = out_dir("view_replay_run");
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets");
    let text =
        std::fs::read_to_string(assets.join("scenarios/paper/05-vibration-suppression.toml"))
            .expect("the scenario")
            .replace("duration_s = 10.0", "duration_s = 3.0")
            .replace("suppression = true", "suppression = false")
            .replace(
                "\"../../models/paper-rig.toml\"",
                &format!("\"{}\"", assets.join("models/paper-rig.toml").display()),
            );
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, text).expect("write");
    let out = Command::new(RIG)
        .args(["run", "--no-plots", "--quiet", "--out"])
        .arg(&dir)
        .arg(&scenario)
        .output()
        .expect("rig run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trace = dir.join("paper-05-vibration-suppression/trace.csv");
    let trace = trace.to_string_lossy().to_string();
    let (shot, _, _) = run_window("view_replay", &["--replay", &trace], 5);
    let img = image::open(&shot).expect("the screenshot reads").to_rgb8();
    assert_viewer(&img, "the replay window", false);
    // The replay's time cursor: a yellow line across the plots (0xffd04a).
    let cursor = count(&img, 420..1280, 60..740, |p| {
        let (r, g, b) = rgb(p);
        r > 220 && (170..235).contains(&g) && b < 120
    });
    assert!(cursor > 150, "the time cursor in the plots: {cursor} px");
}

/// The emulated rig (`rig emulate`, its own process with its own 400 Hz clock and a 10 ms
/// watchdog) driven by the viewer's loop for 15 s of wall time while the window draws on
/// lavapipe: no watchdog trip and no stale link may stop the loop. (The 60 s figures, with and
/// without real-time scheduling, come from `scripts/bench-view-link`.)
#[test]
fn the_viewer_keeps_the_emulated_rigs_deadlines_for_15_s() {
    if window_tools().is_none() {
        return;
    }
    let _one = one_window();
    let dir = out_dir("view_emulator");
    let pty = dir.join("rig.pty");
    let emu_log = std::fs::File::create(dir.join("emulator.log")).expect("emulator log");
    let mut emu = Command::new(RIG)
        .args(["emulate", "--duration-s", "90", "--link"])
        .arg(&pty)
        .stdout(Stdio::null())
        .stderr(emu_log)
        .spawn()
        .expect("rig emulate starts");
    let until = Instant::now() + Duration::from_secs(30);
    while !pty.exists() {
        assert!(Instant::now() < until, "the emulator's pty did not appear");
        std::thread::sleep(Duration::from_millis(50));
    }
    let state = dir.join("state");
    let metrics = dir.join("metrics.json");
    let x = Xvfb::start();
    let out = viewer(&x, &state)
        .args(["--reset-settings", "--size", "1280x800", "--port"])
        .arg(&pty)
        .args(["--exit-after-s", "15", "--metrics"])
        .arg(&metrics)
        .output()
        .expect("rig view runs");
    let _ = emu.kill();
    let _ = emu.wait();
    let log = std::fs::read_to_string(dir.join("emulator.log")).unwrap_or_default();
    assert!(
        out.status.success(),
        "rig view --port failed ({}):\n{}\n{}\nemulator:\n{log}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&metrics).expect("rig view wrote --metrics");
    let m: serde_json::Value = serde_json::from_str(&text).expect("the metrics are JSON");
    println!("{text}");
    let n = |v: &serde_json::Value| v.as_u64().unwrap_or(u64::MAX);
    let stops = &m["stops"];
    assert_eq!(
        n(&stops["rig_watchdog"]),
        0,
        "a watchdog trip:\n{text}\n{log}"
    );
    assert_eq!(n(&stops["link_stale"]), 0, "a stale stop:\n{text}\n{log}");
    assert!(m["stopped"].is_null(), "the loop stopped:\n{text}\n{log}");
    // The loop really ran the rig for most of the 15 s (it arms after the handshake), and the
    // window really drew.
    assert!(n(&m["ticks"]) >= 400 * 10, "ticks:\n{text}");
    assert!(
        m["rtt_us"]["count"].as_u64().unwrap_or(0) >= 400 * 10,
        "round trips:\n{text}"
    );
    assert!(n(&m["frames"]["frames"]) >= 15, "frames drawn:\n{text}");
}

fn walk(d: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(d) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            }
            out.push(p);
        }
    }
    out
}

#[test]
fn without_a_display_it_says_so_and_points_to_headless() {
    let out = Command::new(RIG)
        .arg("view")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no display") && err.contains("--headless"),
        "{err}"
    );
    assert!(!err.contains("winit"), "no winit message: {err}");
}

#[test]
fn headless_renders_viewer_frames() {
    let dir = out_dir("view_headless");
    let out = Command::new(RIG)
        .args(["view", "--headless", "--frames", "2", "--out"])
        .arg(&dir)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["viewer_0000.png", "viewer_0001.png"] {
        let img = image::open(dir.join(f)).expect(f).to_rgb8();
        assert_viewer(&img, f, true);
    }
}

/// `--size` wins over the window size eframe saved when the window last closed (eframe restores
/// the saved one first; the viewer resizes to the asked-for size on its first frames).
#[test]
fn an_explicit_size_wins_over_the_saved_window_size() {
    if window_tools().is_none() {
        return;
    }
    let _one = one_window();
    let dir = out_dir("view_size");
    let state = dir.join("state");
    let x = Xvfb::start();
    let shot = |name: &str, size: &str| -> (u32, u32) {
        let png = dir.join(name);
        let out = viewer(&x, &state)
            .args(["--paused", "--size", size, "--exit-after-s", "4"])
            .arg("--screenshot")
            .arg(&png)
            .output()
            .expect("rig view runs");
        assert!(
            out.status.success(),
            "rig view --size {size} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let img = image::open(&png).expect("the screenshot reads");
        println!("--size {size}: {}", png.display());
        (img.width(), img.height())
    };
    assert_eq!(shot("first.png", "1000x700"), (1000, 700));
    // The first run saved 1000 × 700 on exit; the second asks for 800 × 500 and gets it.
    assert_eq!(shot("second.png", "800x500"), (800, 500));
}
