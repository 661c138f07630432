//! The whole `rig view` window's UI frame with full stores: `cargo bench -p render --bench viewer`.
//!
//! The live viewer of the paper scenario (loop thread paused), its signals store filled with
//! 8 channels × 1 hour at 400 Hz (1.44 M rows each) and its diagnostics store with its full ten
//! minutes (θ, tr P, dead zone, timing, … : 26 channels × 240 k rows). One frame is `ui()` of the
//! whole viewer (rig panel, z-plane, tuning, run controls, five plots, status line) plus egui's
//! tessellation, on one thread, no GPU; the rig's mesh (built in the paint callback on the GPU
//! side) is measured apart. Times are the thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), not
//! wall time, so a loaded machine or lavapipe cannot inflate them.
//!
//! Prints the median, 90th percentile and maximum frame CPU time for a 1 h and a 10 s window, the
//! points the plots handed to egui_plot, the stores' memory and the process's RSS.

use eframe::egui;
use render::live::{LoopConfig, LoopHandle, Speed};
use render::rig::{RigGeometry, RigPose, RigViewOptions, scene};
use render::viewer::{ViewerApp, ViewerSettings};
use sim::scenario::LoadedScenario;
use std::hint::black_box;
use std::time::Instant;

const RATE_HZ: f64 = 400.0;

/// This thread's CPU time [ns] (`CLOCK_THREAD_CPUTIME_ID`: exact, unlike /proc's tick-updated
/// counters).
fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec behind the valid, exclusive pointer.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if r != 0 {
        return 0;
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map_or(f64::NAN, |pages| pages * 4096.0 / 1e6)
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.9), q(1.0))
}

fn main() {
    let rss0 = rss_mb();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenarios/paper/05-vibration-suppression.toml"
    );
    let loaded = match std::fs::canonicalize(path)
        .map_err(|e| e.to_string())
        .and_then(|p| LoadedScenario::load(&p).map_err(|e| e.to_string()))
    {
        Ok(l) => l,
        Err(e) => {
            eprintln!("the paper scenario: {e}");
            std::process::exit(1);
        }
    };
    let mut cfg = LoopConfig::new(loaded.clone());
    cfg.start_paused = true;
    cfg.speed = Speed::Max;
    let handle = match LoopHandle::spawn(cfg) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("the loop: {e}");
            std::process::exit(1);
        }
    };
    let stores = handle.stores().clone();
    let t_fill = Instant::now();
    {
        // One hour of the 8 signals.
        let mut s = stores.signals.write();
        s.clear();
        let mut row = vec![0.0; s.channels().len()];
        let rows = 3600 * 400;
        for k in 0..rows {
            let t = k as f64 / RATE_HZ;
            let tau = std::f64::consts::TAU;
            let noise = ((k * 7919) % 1000) as f64 * 1e-4;
            row[stores.sig.y[0].0] = 0.1 * (tau * 6.0 * t).sin() + noise;
            row[stores.sig.y[1].0] = 0.12 * (tau * 6.0 * t + 1.0).sin() - noise;
            row[stores.sig.r[0].0] = 0.0;
            row[stores.sig.r[1].0] = 0.0;
            row[stores.sig.u[0].0] = (12.0 * (tau * 6.0 * t).cos()).clamp(-9.0, 9.0);
            row[stores.sig.u[1].0] = (6.0 * (tau * 6.0 * t).sin()).clamp(-9.0, 9.0);
            row[stores.sig.e[0].0] = 0.05 * (tau * 37.0 * t).sin() + noise;
            row[stores.sig.e[1].0] = 0.04 * (tau * 41.0 * t).sin() - noise;
            if s.push(t, &row).is_err() {
                unreachable!("rows are in time order");
            }
        }
        // The diagnostics store's full depth (ten minutes), ending at the same hour.
        let mut d = stores.diag.write();
        d.clear();
        let n = d.channels().len();
        let mut row = vec![0.0; n];
        let rows = 600 * 400;
        let t0 = 3000.0;
        for k in 0..rows {
            let t = t0 + k as f64 / RATE_HZ;
            for (c, v) in row.iter_mut().enumerate() {
                *v = (t * (0.3 + c as f64 * 0.11)).sin() + ((k * 31 + c * 17) % 100) as f64 * 1e-3;
            }
            if d.push(t, &row).is_err() {
                unreachable!("rows are in time order");
            }
        }
    }
    let fill_s = t_fill.elapsed().as_secs_f64();
    let rss1 = rss_mb();
    let (sig_mb, diag_mb, sig_ch, diag_ch, sig_rows, diag_rows) = {
        let (s, d) = (stores.signals.read(), stores.diag.read());
        (
            s.memory_bytes() as f64 / 1e6,
            d.memory_bytes() as f64 / 1e6,
            s.channels().len(),
            d.channels().len(),
            s.len(),
            d.len(),
        )
    };

    let mut app = ViewerApp::live(
        handle,
        &loaded,
        ViewerSettings::default(),
        "builtin:table1".into(),
    );
    app.set_deterministic(true);
    let ctx = egui::Context::default();
    ctx.set_theme(egui::Theme::Dark);
    let input = || egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1280.0, 800.0),
        )),
        ..Default::default()
    };
    let frame = |app: &mut ViewerApp| {
        let out = ctx.run_ui(input(), |ui| app.ui(ui));
        ctx.tessellate(out.shapes, out.pixels_per_point).len()
    };
    println!(
        "stores: signals {sig_ch} ch x {sig_rows} rows = {sig_mb:.1} MB, diagnostics {diag_ch} ch x \
         {diag_rows} rows = {diag_mb:.1} MB (filled in {fill_s:.1} s)"
    );
    for (label, window_s) in [("1 h window", 3600.0), ("10 s window", 10.0)] {
        app.traces.plots.view.window_s = window_s;
        for _ in 0..10 {
            black_box(frame(&mut app));
        }
        let mut cpu = Vec::new();
        let mut wall = Vec::new();
        for _ in 0..200 {
            let (c0, w0) = (thread_cpu_ns(), Instant::now());
            black_box(frame(&mut app));
            cpu.push((thread_cpu_ns() - c0) as f64 / 1e6);
            wall.push(w0.elapsed().as_secs_f64() * 1e3);
        }
        let (m, p90, max) = stats(cpu);
        let (wm, _, _) = stats(wall);
        let pts: Vec<usize> = app
            .traces
            .plots
            .frame_stats()
            .iter()
            .map(|s| s.max_trace_points)
            .collect();
        let cols: Vec<usize> = app
            .traces
            .plots
            .frame_stats()
            .iter()
            .map(|s| s.columns)
            .collect();
        println!(
            "viewer frame, {label}: CPU median {m:.2} ms, p90 {p90:.2} ms, max {max:.2} ms \
             (wall median {wm:.2} ms); plot columns {cols:?}, most points per trace {pts:?}"
        );
    }
    let geo = RigGeometry::default();
    let opts = RigViewOptions::default();
    let pose = RigPose {
        x_m: [0.003, -0.002],
        ..RigPose::default()
    };
    let mut mesh = Vec::new();
    for _ in 0..200 {
        let c0 = thread_cpu_ns();
        black_box(scene::build(&pose, &geo, &opts).vertices.len());
        mesh.push((thread_cpu_ns() - c0) as f64 / 1e6);
    }
    let (m, _, _) = stats(mesh);
    println!("rig mesh build (paint callback, per frame): CPU median {m:.2} ms");
    let rss2 = rss_mb();
    println!(
        "memory: process RSS {rss0:.0} MB at start, {rss1:.0} MB with the stores full \
         (+{:.0} MB), {rss2:.0} MB after the frames",
        rss1 - rss0
    );
}
