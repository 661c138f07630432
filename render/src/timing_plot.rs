//! `timing.png`, written beside `metrics.json` by every run against a serial rig: the loop's
//! timing as histograms, the way QUARC and Simulink Real-Time show task execution time (TET).
//! Left, the law's compute time per tick (`law_compute_s`); middle, the host's whole answer
//! (`host_answer_s`: a sample's arrival to its command handed to the port, the law included);
//! right, the rig-measured round trip (`rtt_s`: the rig's tick → its command's arrival, the
//! link both ways and the host's answer included). All three on
//! a log time axis from 1 µs to 20 ms with log-spaced bins, log counts, and two lines: the
//! 2.5 ms tick (the deadline) and the rig's watchdog (10 ms by default). The title counts the
//! overruns per cause in the timing vocabulary (docs/design.md §11): `host_late_ticks` (host
//! late), `link_lost_samples` (link lost), `rig_late_ticks` (rig late), and the rig's
//! `rig_missed_cmds`.

use crate::report::{PngBuffer, ReportError, draw_err, draw_legend, register_font};
use plotters::prelude::*;
use sim::trace::TraceReader;
use std::path::Path;

/// The PNG's size [px].
pub const TIMING_PLOT_SIZE: (u32, u32) = (1800, 560);
/// Bins per decade of the histograms.
const BINS_PER_DECADE: usize = 10;
/// The time axis [µs]: 1 µs to 20 ms.
const X_RANGE_US: (f64, f64) = (1.0, 20_000.0);

/// What the plot shows, measured from a trace: each histogram's values [µs] and the counters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimingData {
    /// The law's compute time per tick [µs].
    pub compute_us: Vec<f64>,
    /// The host's whole answer per answered sample [µs] (empty for a trace written before the
    /// `host_answer_s` column).
    pub answer_us: Vec<f64>,
    /// The rig-measured round trip per tick that started a command [µs].
    pub rtt_us: Vec<f64>,
    /// The counters of the trace's last sample row: host late, link lost, rig late, rig missed.
    pub host_late_ticks: u64,
    /// See `host_late_ticks`.
    pub link_lost_samples: u64,
    /// See `host_late_ticks`.
    pub rig_late_ticks: u64,
    /// See `host_late_ticks`.
    pub rig_missed_cmds: u64,
    /// Sample rows.
    pub ticks: usize,
}

impl TimingData {
    /// Reads a rig trace's timing columns. A trace without them (a simulated run) is an error
    /// naming the missing column.
    pub fn from_trace(trace: &TraceReader) -> Result<Self, ReportError> {
        let compute = trace.require("law_compute_s")?;
        let rtt = trace.require("rtt_s")?;
        let finite_us = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .filter(|x| x.is_finite())
                .map(|x| x * 1e6)
                .collect()
        };
        // The counters of the last row that has them (an end row has no sample).
        let last = |name: &str| -> u64 {
            trace
                .column(name)
                .and_then(|c| c.iter().rev().find(|v| v.is_finite()).copied())
                .map_or(0, |v| v.max(0.0) as u64)
        };
        Ok(TimingData {
            compute_us: finite_us(compute),
            answer_us: trace
                .column("host_answer_s")
                .map(finite_us)
                .unwrap_or_default(),
            rtt_us: finite_us(rtt),
            host_late_ticks: last("host_late_ticks"),
            link_lost_samples: last("link_lost_samples"),
            rig_late_ticks: last("rig_late_ticks"),
            rig_missed_cmds: last("rig_missed_cmds"),
            ticks: compute.iter().filter(|x| x.is_finite()).count(),
        })
    }
}

/// Log-spaced bin edges over [`X_RANGE_US`] [µs].
fn edges_us() -> Vec<f64> {
    let (lo, hi) = X_RANGE_US;
    let n = ((hi / lo).log10() * BINS_PER_DECADE as f64).ceil() as usize;
    (0..=n)
        .map(|i| lo * 10f64.powf(i as f64 / BINS_PER_DECADE as f64))
        .collect()
}

/// Counts of `values` per bin of `edges` (values outside go to the first or last bin).
pub fn bin_counts(values: &[f64], edges: &[f64]) -> Vec<u64> {
    let bins = edges.len().saturating_sub(1);
    let mut c = vec![0u64; bins];
    if bins == 0 {
        return c;
    }
    for &v in values {
        let i = edges
            .partition_point(|e| *e <= v)
            .saturating_sub(1)
            .min(bins - 1);
        c[i] += 1;
    }
    c
}

/// The q-quantile of `v` (nearest rank), 0 for an empty slice.
fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len());
    s[rank - 1]
}

/// Draws `data` to `path` under `title`, with the deadline (`period_s`) and the rig's watchdog
/// (`watchdog_s`) as vertical lines.
pub fn timing_plot(
    data: &TimingData,
    period_s: f64,
    watchdog_s: f64,
    title: &str,
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new(TIMING_PLOT_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(70);
        top.draw(&Text::new(
            title.to_string(),
            (20, 8),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let pct = |n: u64| 100.0 * n as f64 / data.ticks.max(1) as f64;
        top.draw(&Text::new(
            format!(
                "overruns of {} ticks: host late (host_late_ticks) {} ({:.2} %), link lost \
             (link_lost_samples) {} ({:.2} %), rig late (rig_late_ticks) {}; the rig missed \
             rig_missed_cmds {} ({:.2} %)",
                data.ticks,
                data.host_late_ticks,
                pct(data.host_late_ticks),
                data.link_lost_samples,
                pct(data.link_lost_samples),
                data.rig_late_ticks,
                data.rig_missed_cmds,
                pct(data.rig_missed_cmds)
            ),
            (20, 40),
            ("sans-serif", 17).into_font().color(&RGBColor(60, 60, 60)),
        ))
        .map_err(&err)?;
        let edges = edges_us();
        let panels = body.split_evenly((1, 3));
        let period_us = period_s * 1e6;
        let watchdog_us = watchdog_s * 1e6;
        let groups = [
            (
                "law compute per tick (law_compute_s)",
                &data.compute_us,
                RGBColor(31, 119, 180),
            ),
            (
                "host answer: arrival to command out (host_answer_s)",
                &data.answer_us,
                RGBColor(44, 160, 44),
            ),
            (
                "round trip: rig tick to command in (rtt_s)",
                &data.rtt_us,
                RGBColor(214, 39, 40),
            ),
        ];
        for (area, (name, values, colour)) in panels.iter().zip(groups) {
            let counts = bin_counts(values, &edges);
            let y_max = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 2.0;
            let caption = name.to_string();
            let figures = format!(
                "n {}, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
                values.len(),
                quantile(values, 0.5),
                quantile(values, 0.99),
                values.iter().copied().fold(0.0, f64::max)
            );
            let mut chart = ChartBuilder::on(area)
                .caption(caption, ("sans-serif", 17))
                .margin(16)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(
                    (X_RANGE_US.0..X_RANGE_US.1).log_scale(),
                    (0.8f64..y_max).log_scale(),
                )
                .map_err(&err)?;
            chart
                .configure_mesh()
                .x_desc("time [µs] (log)")
                .y_desc("ticks (log)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style(("sans-serif", 15))
                .draw()
                .map_err(&err)?;
            chart
                .draw_series(
                    counts
                        .iter()
                        .enumerate()
                        .filter(|(_, c)| **c > 0)
                        .map(|(i, &c)| {
                            Rectangle::new(
                                [(edges[i], 0.8), (edges[i + 1], c as f64)],
                                colour.mix(0.7).filled(),
                            )
                        }),
                )
                .map_err(&err)?
                .label(figures)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], colour.mix(0.7).filled())
                });
            for (x, label, style) in [
                (
                    period_us,
                    format!("deadline {:.1} ms (one tick)", period_s * 1e3),
                    RGBColor(255, 127, 14),
                ),
                (
                    watchdog_us,
                    format!("watchdog {:.1} ms", watchdog_s * 1e3),
                    BLACK,
                ),
            ] {
                if !(x > X_RANGE_US.0 && x < X_RANGE_US.1) {
                    continue;
                }
                chart
                    .draw_series(LineSeries::new(
                        [(x, 0.8), (x, y_max)],
                        ShapeStyle::from(&style).stroke_width(2),
                    ))
                    .map_err(&err)?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new(
                            [(x, y), (x + 20, y)],
                            ShapeStyle::from(&style).stroke_width(2),
                        )
                    });
            }
            draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 15, BLACK, path)?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_are_log_spaced_and_every_value_is_counted_once() {
        let e = edges_us();
        assert_eq!(e.len(), 45);
        assert!((e[10] - 10.0).abs() < 1e-9 && (e[30] - 1000.0).abs() < 1e-6);
        let v = [0.5, 1.0, 9.9, 10.0, 2500.0, 1e6];
        let c = bin_counts(&v, &e);
        assert_eq!(c.iter().sum::<u64>(), 6);
        assert_eq!(c[0], 2, "below the axis and at 1 µs: the first bin");
        assert_eq!(c[9], 1, "9.9 µs: [7.9, 10)");
        assert_eq!(c[10], 1, "10 µs: [10, 12.6)");
        assert_eq!(*c.last().unwrap(), 1, "past 20 ms: the last bin");
        // 2500 µs lies in [10^3.3, 10^3.4) = [1995, 2512).
        assert_eq!(c[33], 1);
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.5), 50.0);
        assert_eq!(quantile(&v, 0.99), 99.0);
        assert_eq!(quantile(&[], 0.5), 0.0);
    }

    #[test]
    fn the_plot_is_drawn() {
        let d = std::env::temp_dir().join(format!("rig-timing-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("timing.png");
        let data = TimingData {
            compute_us: vec![20.0, 25.0, 30.0, 900.0],
            answer_us: vec![40.0, 45.0, 60.0, 1000.0],
            rtt_us: vec![200.0, 250.0, 3000.0],
            host_late_ticks: 1,
            ticks: 4,
            ..TimingData::default()
        };
        timing_plot(&data, 0.0025, 0.01, "test", &p).unwrap();
        let img = image::open(&p).unwrap();
        assert_eq!((img.width(), img.height()), TIMING_PLOT_SIZE);
    }
}
