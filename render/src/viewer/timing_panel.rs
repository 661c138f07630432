//! The Timing panel (View ▸ Timing): the loop's times as live histograms, the way QUARC's and
//! Simulink Real-Time's task execution time and cyclictest's latency histogram show them.
//!
//! One histogram per time (the law's compute; with a rig, the host's answer and the round
//! trip), on a log time axis from 1 µs to 100 ms with log counts, the 2.5 ms period (the
//! deadline) and the rig's watchdog as vertical lines; above each, its median, p99, max and the
//! deadline misses: values over the period, and the rig's and the host's counters where they
//! belong. The figures are over the whole run (since the loop's reset) or over the window since
//! "Reset window" (chosen at the top). The panel draws the loop thread's
//! [`TimingView`](crate::live::timing::TimingView), rebuilt twice a second; a replay draws the
//! one built from the trace's columns.

use crate::live::LoopCommand;
use crate::live::timing::{
    BINS_PER_DECADE, DISPLAY_BINS, DeadlineCounters, TimeKind, TimeStats, TimingView,
};
use crate::viewer::freq_panel::log_decades;
use eframe::egui::{self, Color32, RichText, Ui};
use egui_plot::{Bar, BarChart, GridMark, LineStyle, Plot, VLine};

/// The figures' span.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Span {
    /// Since the loop's reset (a replay: the whole trace).
    #[default]
    Run,
    /// Since the panel's "Reset window".
    Window,
}

/// What a simulated run's panel says in place of the link's histograms.
pub const NEEDS_A_RIG: &str = "the host's answer and the round trip need a rig: rig view --port PATH (a physical rig, rig emulate or the QEMU firmware)";

/// The bars' colour.
const BAR_COLOR: Color32 = Color32::from_rgb(0x5a, 0x9b, 0xd5);
/// The deadline line's colour (amber).
const PERIOD_COLOR: Color32 = Color32::from_rgb(0xff, 0x9f, 0x43);
/// The watchdog line's colour (red).
const WATCHDOG_COLOR: Color32 = Color32::from_rgb(0xe0, 0x40, 0x40);
/// Each histogram's height [pt].
const PLOT_PT: f32 = 110.0;

/// The panel's state.
#[derive(Debug, Default)]
pub struct TimingPanel {
    /// The span shown.
    pub span: Span,
}

impl TimingPanel {
    /// Draws `view` (`None`: before the loop's first timing window). `simulated`: no link (the
    /// answer and round trip are not there). Returns a command for the loop (the window's
    /// reset), if the user asked for one; a replay never does.
    pub fn ui(
        &mut self,
        ui: &mut Ui,
        view: Option<&TimingView>,
        simulated: bool,
    ) -> Option<LoopCommand> {
        let Some(v) = view else {
            ui.weak("timing: waiting for the loop's first half second");
            return None;
        };
        let mut cmd = None;
        ui.horizontal_wrapped(|ui| {
            if v.replay {
                ui.label(format!("whole trace · {} ticks", v.ticks));
                self.span = Span::Run;
            } else {
                ui.selectable_value(&mut self.span, Span::Run, "run")
                    .on_hover_text("Since the loop's last reset");
                ui.selectable_value(
                    &mut self.span,
                    Span::Window,
                    format!("since t = {:.1} s", v.window_from_s),
                )
                .on_hover_text("Since the last Reset window");
                if ui
                    .button("Reset window")
                    .on_hover_text(
                        "Start the window's histograms and counters over from now (the run's go \
                         on): watch one change, such as closing a program",
                    )
                    .clicked()
                {
                    cmd = Some(LoopCommand::ResetTimingWindow);
                    self.span = Span::Window;
                }
            }
            ui.separator();
            ui.colored_label(PERIOD_COLOR, "| period 2.5 ms");
            if let Some(w) = v.watchdog_us {
                ui.colored_label(WATCHDOG_COLOR, format!("| watchdog {}", ms_text(w)));
            }
        });
        for kind in TimeKind::ALL {
            match v.row(kind) {
                Some(row) => {
                    ui.separator();
                    let stats = match self.span {
                        Span::Window => row.window.as_ref().unwrap_or(&row.run),
                        Span::Run => &row.run,
                    };
                    let counters = v.counters.and_then(|(run, window)| match self.span {
                        Span::Run => Some(run),
                        Span::Window => window.or(Some(run)),
                    });
                    figures_ui(ui, kind, stats, v.period_us, counters);
                    histogram_ui(ui, kind, stats, v.period_us, v.watchdog_us);
                }
                None if simulated => {
                    // One line for both link rows.
                    if kind == TimeKind::Answer {
                        ui.separator();
                        ui.strong("host answer · round trip");
                        ui.weak(NEEDS_A_RIG);
                    }
                }
                None => {
                    ui.separator();
                    ui.strong(kind.title());
                    ui.weak("not in this trace");
                }
            }
        }
        cmd
    }
}

/// A time in µs or ms: `850 µs`, `2.5 ms`, `10 ms`.
fn ms_text(us: u64) -> String {
    if us < 1000 {
        format!("{us} µs")
    } else if us.is_multiple_of(1000) {
        format!("{} ms", us / 1000)
    } else {
        format!("{:.1} ms", us as f64 * 1e-3)
    }
}

/// The heading and the figures of one time: each figure its own label (`median 12 µs`, `p99 30
/// µs`, `max 85 µs`, `over 2.5 ms 0`), then the counters that belong to it.
fn figures_ui(
    ui: &mut Ui,
    kind: TimeKind,
    s: &TimeStats,
    period_us: u64,
    counters: Option<DeadlineCounters>,
) {
    let amber = PERIOD_COLOR;
    ui.horizontal_wrapped(|ui| {
        ui.strong(kind.title()).on_hover_text(kind.help());
        ui.weak(format!("n {}", s.count));
        if s.count == 0 {
            ui.weak("no values yet");
            return;
        }
        ui.monospace(format!("median {} µs", s.median_us));
        ui.monospace(format!("p99 {} µs", s.p99_us));
        let max = format!("max {} µs", s.max_us);
        if s.max_us > period_us {
            ui.colored_label(amber, RichText::new(max).monospace());
        } else {
            ui.monospace(max);
        }
        let over = format!("over {} {}", ms_text(period_us), s.over_period);
        if s.over_period > 0 {
            ui.colored_label(amber, RichText::new(over).monospace())
        } else {
            ui.monospace(over)
        }
        .on_hover_text("Values over the tick period: deadline misses of this time");
    });
    let Some(c) = counters.filter(|_| kind != TimeKind::Law) else {
        return;
    };
    ui.horizontal_wrapped(|ui| {
        let counter = |ui: &mut Ui, name: &str, n: u64, help: &str| {
            let text = RichText::new(format!("{name} {n}")).monospace();
            let text = if n > 0 { text.color(amber) } else { text };
            ui.label(text).on_hover_text(help);
        };
        match kind {
            TimeKind::Answer => counter(
                ui,
                "host_late_ticks",
                c.host_late_ticks,
                "Samples the host answered after its 2 ms budget, or skipped for a newer one",
            ),
            TimeKind::RoundTrip => {
                counter(
                    ui,
                    "rig_missed_cmds",
                    c.rig_missed_cmds,
                    "Commands the rig did not receive by its next tick (its own count)",
                );
                counter(
                    ui,
                    "rig_late_ticks",
                    c.rig_late_ticks,
                    "The rig's ticks that started over half a period late (its own count)",
                );
            }
            TimeKind::Law => {}
        }
    });
}

/// The x of display bin `k`'s left edge on the plot's log10 µs axis (bin 0, below 1 µs, drawn
/// one bin left of 1 µs; the last, at and above 100 ms, one bin right of it).
fn bin_left_x(k: usize) -> f64 {
    (k as f64 - 1.0) / BINS_PER_DECADE as f64
}

/// One histogram: log counts over log µs, with the period and the watchdog as lines.
fn histogram_ui(
    ui: &mut Ui,
    kind: TimeKind,
    s: &TimeStats,
    period_us: u64,
    watchdog_us: Option<u64>,
) {
    let w = 1.0 / BINS_PER_DECADE as f64;
    // Heights are log10(count) on a base a third of a decade below 1, so one value shows.
    const BASE: f64 = -0.3;
    let bars: Vec<Bar> = s
        .bins
        .iter()
        .enumerate()
        .filter(|(_, c)| **c > 0)
        .map(|(k, c)| {
            Bar::new(bin_left_x(k) + 0.5 * w, (*c as f64).log10() - BASE)
                .base_offset(BASE)
                .width(0.9 * w)
                .fill(BAR_COLOR)
                .name(bin_name(k, *c))
        })
        .collect();
    let top = s
        .bins
        .iter()
        .map(|c| (*c.max(&1) as f64).log10())
        .fold(1.0, f64::max);
    Plot::new(("timing histogram", kind as u8))
        .height(PLOT_PT)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_double_click_reset(false)
        .include_x(bin_left_x(0))
        .include_x(bin_left_x(DISPLAY_BINS))
        .include_y(BASE)
        .include_y(top + 0.2)
        .x_grid_spacer(log_decades)
        .y_grid_spacer(log_decades)
        .x_axis_formatter(|m: GridMark, _| decade_label(m.value, us_label))
        .y_axis_formatter(|m: GridMark, _| decade_label(m.value, count_label))
        .show_x(false)
        .show_y(false)
        .show(ui, |p| {
            p.bar_chart(BarChart::new(kind.title(), bars).color(BAR_COLOR));
            p.vline(
                VLine::new("period 2.5 ms", (period_us as f64).log10())
                    .color(PERIOD_COLOR)
                    .style(LineStyle::Dashed { length: 6.0 })
                    .width(1.5),
            );
            if let Some(wd) = watchdog_us {
                p.vline(
                    VLine::new(format!("watchdog {}", ms_text(wd)), (wd as f64).log10())
                        .color(WATCHDOG_COLOR)
                        .width(1.5),
                );
            }
        });
}

/// A bar's hover name: its bin's span and count.
fn bin_name(k: usize, c: u64) -> String {
    let e = crate::live::timing::bin_edges_us();
    if k == 0 {
        format!("< 1 µs: {c}")
    } else if k == DISPLAY_BINS - 1 {
        format!("≥ 100 ms: {c}")
    } else {
        format!("{:.0}–{:.0} µs: {c}", e[k], e[k + 1])
    }
}

/// The label of a decade mark (an integer log10), empty between decades.
fn decade_label(v: f64, f: fn(f64) -> String) -> String {
    if (v - v.round()).abs() < 1e-9 {
        f(10f64.powf(v.round()))
    } else {
        String::new()
    }
}

/// 1 µs, 10 µs, 100 µs, 1 ms, 10 ms, 100 ms.
fn us_label(us: f64) -> String {
    if us >= 1000.0 {
        format!("{:.0} ms", us / 1000.0)
    } else if us >= 1.0 {
        format!("{us:.0} µs")
    } else {
        String::new()
    }
}

/// 1, 10, 100, 1k, 10k, …
fn count_label(c: f64) -> String {
    if c >= 1e6 {
        format!("{:.0}M", c / 1e6)
    } else if c >= 1e3 {
        format!("{:.0}k", c / 1e3)
    } else if c >= 1.0 {
        format!("{c:.0}")
    } else {
        String::new()
    }
}

/// The panel as a floating window (View ▸ Timing), `open` its toggle.
pub fn window_ui(
    ctx: &egui::Context,
    open: &mut bool,
    panel: &mut TimingPanel,
    view: Option<&TimingView>,
    simulated: bool,
) -> Option<LoopCommand> {
    let mut cmd = None;
    egui::Window::new("Timing")
        .open(open)
        .default_width(500.0)
        .default_height(600.0)
        .resizable(true)
        .vscroll(true)
        .show(ctx, |ui| {
            cmd = panel.ui(ui, view, simulated);
        });
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::timing::TimingHistograms;
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    #[test]
    fn a_simulated_view_shows_the_law_and_says_the_link_needs_a_rig() {
        let mut h = TimingHistograms::new();
        for k in 0..400 {
            h.record(10.0 + (k % 7) as f64, None, None);
        }
        let view = h.view(false, DeadlineCounters::default(), None);
        let mut panel = TimingPanel::default();
        let mut harness = Harness::builder().with_size([520.0, 600.0]).build_ui(|ui| {
            panel.ui(ui, Some(&view), true);
        });
        harness.run_steps(2);
        let s = view.law.run;
        // Uniform on 10..=16 µs: the median 13 µs, p99 and max 16 µs.
        assert_eq!((s.median_us, s.p99_us, s.max_us), (13, 16, 16));
        for label in ["median 13 µs", "p99 16 µs", "max 16 µs", "over 2.5 ms 0"] {
            assert!(harness.query_by_label(label).is_some(), "{label}");
        }
        assert!(harness.query_by_label_contains(NEEDS_A_RIG).is_some());
        assert_eq!(harness.query_all_by_label_contains("median ").count(), 1);
    }
}
