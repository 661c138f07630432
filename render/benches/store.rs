//! Store and viewer benchmarks with 8 channels × 1 hour of 400 Hz data (1.44 M rows/channel).
//!
//! `cargo bench -p render --bench store` prints, besides criterion's timings, the store's memory
//! (allocated bytes and the process RSS growth while filling it).
//!
//! - `query/8ch_1h_window_1200px`: one frame's queries, 8 channels over the whole hour at 1200
//!   pixel columns; `query/8ch_10s_window_1200px` the same over the last 10 s.
//! - `ui_frame/plots_8ch_1h` (and `_10s`): a UI frame of the plot panel (4 plots, 8 traces, 1 h
//!   or 10 s window) with
//!   egui's tessellation, no GPU: the CPU cost the 8 ms target is about.
//! - `ui_frame/demo_app_1h`: the demo's whole layout (rig widget, 3 plots, status line) over the
//!   hour, 1 h window (the rig's mesh build runs in the paint callback: see the next one).
//! - `rig/scene_build`: building the rig mesh of one pose (done in the paint callback).

use criterion::{Criterion, criterion_group, criterion_main};
use render::plots::{PlotSpec, PlotsPanel};
use render::rig::{RigGeometry, RigPose, RigViewOptions, scene};
use render::store::{ChannelId, ChannelSpec, SampleStore, SharedStore, StoreConfig, TimeWindow};
use std::hint::black_box;

const RATE_HZ: f64 = 400.0;
const ROWS: usize = 3600 * 400;

fn rss_bytes() -> Option<usize> {
    let s = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: usize = s.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4096)
}

fn fill(store: &mut SampleStore) {
    let mut row = [0.0; 8];
    for k in 0..ROWS {
        let t = k as f64 / RATE_HZ;
        for (c, v) in row.iter_mut().enumerate() {
            let f = 0.1 + c as f64 * 0.37;
            *v = (std::f64::consts::TAU * f * t).sin() * (1.0 + c as f64)
                + ((k * 7919 + c * 104_729) % 1000) as f64 * 1e-4;
        }
        if store.push(t, &row).is_err() {
            unreachable!("rows are in time order");
        }
    }
}

fn channels() -> Vec<ChannelSpec> {
    (0..8)
        .map(|c| ChannelSpec::new(format!("ch{c}"), "V"))
        .collect()
}

fn benches(c: &mut Criterion) {
    let rss0 = rss_bytes();
    let shared = SharedStore::new(StoreConfig::new(channels()));
    fill(&mut shared.write());
    let rss1 = rss_bytes();
    {
        let s = shared.read();
        println!(
            "store: 8 ch x {} rows: allocated {:.1} MB, RSS growth {}",
            s.len(),
            s.memory_bytes() as f64 / 1e6,
            match (rss0, rss1) {
                (Some(a), Some(b)) => format!("{:.1} MB", (b.saturating_sub(a)) as f64 / 1e6),
                _ => "n/a".into(),
            }
        );
    }

    let chans: Vec<ChannelId> = (0..8).map(ChannelId).collect();
    let end = (ROWS - 1) as f64 / RATE_HZ;
    let mut g = c.benchmark_group("query");
    g.bench_function("8ch_1h_window_1200px", |b| {
        let s = shared.read();
        b.iter(|| black_box(s.query_many(&chans, TimeWindow::new(0.0, end), 1200)));
    });
    g.bench_function("8ch_10s_window_1200px", |b| {
        let s = shared.read();
        b.iter(|| black_box(s.query_many(&chans, TimeWindow::ending_at(end, 10.0), 1200)));
    });
    g.bench_function("1ch_1h_window_1200px", |b| {
        let s = shared.read();
        b.iter(|| black_box(s.query_many(&chans[..1], TimeWindow::new(0.0, end), 1200)));
    });
    g.finish();

    let mut panel = PlotsPanel::new(
        shared.clone(),
        vec![
            PlotSpec::new("a", "x [mm]")
                .trace(ChannelId(0))
                .trace(ChannelId(1)),
            PlotSpec::new("b", "x [mm]")
                .trace(ChannelId(2))
                .trace(ChannelId(3)),
            PlotSpec::new("c", "u [V]")
                .trace(ChannelId(4))
                .trace(ChannelId(5))
                .rails(9.0),
            PlotSpec::new("d", "e [mm]")
                .trace(ChannelId(6))
                .trace(ChannelId(7)),
        ],
    );
    panel.view.window_s = 3600.0;
    let ctx = eframe::egui::Context::default();
    let input = || eframe::egui::RawInput {
        screen_rect: Some(eframe::egui::Rect::from_min_size(
            Default::default(),
            eframe::egui::vec2(1280.0, 800.0),
        )),
        ..Default::default()
    };
    let frame = |panel: &mut PlotsPanel| {
        let out = ctx.run_ui(input(), |ui| {
            eframe::egui::CentralPanel::default().show(ui, |ui| panel.ui(ui));
        });
        ctx.tessellate(out.shapes, out.pixels_per_point)
    };
    for _ in 0..3 {
        frame(&mut panel);
    }
    c.bench_function("ui_frame/plots_8ch_1h", |b| {
        b.iter(|| black_box(frame(&mut panel).len()))
    });
    panel.view.window_s = 10.0;
    for _ in 0..3 {
        frame(&mut panel);
    }
    c.bench_function("ui_frame/plots_8ch_10s", |b| {
        b.iter(|| black_box(frame(&mut panel).len()))
    });
    println!(
        "plot columns: {:?}",
        panel
            .frame_stats()
            .iter()
            .map(|s| s.columns)
            .collect::<Vec<_>>()
    );

    // The whole demo layout (rig view widget + 3 plots + status line) over the same hour; the
    // demo's 8 channels are 8 of the store's, so only the plots' channel mapping differs.
    let mut app = render::demo::DemoApp::new(
        shared.clone(),
        std::sync::Arc::new(std::sync::Mutex::new(RigPose::default())),
    );
    app.show_ui_time = false;
    app.plots.view.window_s = 3600.0;
    let app_frame = |app: &mut render::demo::DemoApp| {
        let out = ctx.run_ui(input(), |ui| app.ui(ui));
        ctx.tessellate(out.shapes, out.pixels_per_point)
    };
    for _ in 0..3 {
        app_frame(&mut app);
    }
    c.bench_function("ui_frame/demo_app_1h", |b| {
        b.iter(|| black_box(app_frame(&mut app).len()))
    });
    println!("demo plots: {:?}", app.plots.frame_stats());

    let geo = RigGeometry::default();
    let opts = RigViewOptions::default();
    let pose = RigPose {
        x_m: [0.003, -0.002],
        ..RigPose::default()
    };
    c.bench_function("rig/scene_build", |b| {
        b.iter(|| black_box(scene::build(&pose, &geo, &opts).vertices.len()))
    });

    // The Timing panel's cost on the loop thread (issue 24): one tick's record into the six
    // histograms, and the view it builds once per timing window (2 Hz), over a run's worth of
    // values spread over the histograms' bins.
    let mut hist = render::live::timing::TimingHistograms::new();
    for k in 0..100_000u32 {
        hist.record(
            f64::from(5 + k % 40),
            Some(10 + k % 3000),
            Some(100 + (k * 7) % 9000),
        );
    }
    c.bench_function("timing/record_tick", |b| {
        b.iter(|| hist.record(black_box(12.0), black_box(Some(40)), black_box(Some(250))))
    });
    let counters = render::live::timing::DeadlineCounters::default();
    c.bench_function("timing/view_per_window", |b| {
        b.iter(|| {
            black_box(hist.view(true, counters, Some(10_000)))
                .law
                .run
                .count
        })
    });
}

criterion_group! {
    name = store;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(store);
