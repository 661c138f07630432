//! Live time plots that draw from a [`SharedStore`] through its min/max decimation: line plots with
//! a legend, axis labels with units, a hover readout, a window-length and a follow/pause-view
//! control, and ±9 V rail lines on voltage plots. No plot hands egui_plot more than two points per
//! pixel column (plus the two edge points) of its own width.

use crate::store::{ChannelId, SharedStore, TimeWindow};
use eframe::egui::{self, Color32, Ui};
use egui_plot::{Corner, HLine, Legend, Line, LineStyle, Plot, PlotPoint};

/// One trace of a plot: a store channel drawn in a colour.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceSpec {
    /// Which of the panel's stores holds the channel (index into [`PlotsPanel::with_stores`]'s
    /// list; 0 for a panel over one store).
    pub store: usize,
    /// The channel.
    pub channel: ChannelId,
    /// Legend name; `None` = the channel's name.
    pub name: Option<String>,
    /// Colour; `None` = egui_plot's automatic palette.
    pub color: Option<Color32>,
    /// When the window runs past the channel's last sample (a reference trace shorter than the
    /// live run), hold its last value as a dotted line to the window's end and mark the end
    /// with a dotted vertical line, both under the trace's legend entry (so a legend entry never
    /// stands for nothing on screen). Default false.
    pub hold_end: bool,
}

/// One plot: a title, a y-axis label with its unit, its traces and optional rail lines.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotSpec {
    /// Title, also the plot's id (unique within a panel).
    pub title: String,
    /// y-axis label including the unit, e.g. `"x [mm]"`.
    pub y_label: String,
    /// Traces.
    pub traces: Vec<TraceSpec>,
    /// Horizontal rail lines at ± this value (e.g. 9 V for control voltages).
    pub rails: Option<f64>,
}

impl PlotSpec {
    /// A plot with a title and a y-axis label (put the unit in it: `"u [V]"`).
    pub fn new(title: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            y_label: y_label.into(),
            traces: Vec::new(),
            rails: None,
        }
    }

    /// Adds a trace of `channel` named like the channel.
    #[must_use]
    pub fn trace(mut self, channel: ChannelId) -> Self {
        self.traces.push(TraceSpec {
            store: 0,
            channel,
            name: None,
            color: None,
            hold_end: false,
        });
        self
    }

    /// Adds a trace with a colour.
    #[must_use]
    pub fn trace_colored(mut self, channel: ChannelId, color: Color32) -> Self {
        self.traces.push(TraceSpec {
            store: 0,
            channel,
            name: None,
            color: Some(color),
            hold_end: false,
        });
        self
    }

    /// Adds a trace of `channel` in the panel's store number `store`, with an optional colour.
    #[must_use]
    pub fn trace_in(mut self, store: usize, channel: ChannelId, color: Option<Color32>) -> Self {
        self.traces.push(TraceSpec {
            store,
            channel,
            name: None,
            color,
            hold_end: false,
        });
        self
    }

    /// Draws rail lines at ± `level` (in the plot's unit), e.g. `9.0` for the ±9 V output stage.
    #[must_use]
    pub fn rails(mut self, level: f64) -> Self {
        self.rails = Some(level);
        self
    }
}

/// Window lengths offered [s].
pub const WINDOW_CHOICES_S: [f64; 10] = [
    1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 300.0, 600.0, 1800.0, 3600.0,
];

/// The view state shared by all plots of a panel (persist it with the app's settings).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PlotView {
    /// Length of the time window shown when following [s]. Default 10.
    pub window_s: f64,
    /// Follow the latest sample (else the view stays where the user pans and zooms). Default on.
    pub follow: bool,
}

impl Default for PlotView {
    fn default() -> Self {
        Self {
            window_s: 10.0,
            follow: true,
        }
    }
}

/// What a plot drew in the last frame (for tests and the status line).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlotFrameStats {
    /// Pixel columns the decimation used (the plot's width in physical pixels).
    pub columns: usize,
    /// Most points handed to egui_plot for one trace.
    pub max_trace_points: usize,
    /// Time window drawn [s].
    pub window: Option<(f64, f64)>,
    /// The data area on screen [points] (the y tick labels sit left of it).
    pub frame: Option<egui::Rect>,
    /// The y range shown (while following: [`nice_y_range`] of the data).
    pub y_range: Option<(f64, f64)>,
}

/// The smallest gap between two y tick labels [points]; egui_plot's default (20) leaves a short
/// plot with one label. A label is about 16 points high (the body font).
pub const Y_LABEL_SPACING_PT: f32 = 17.0;

/// The smallest data area [points] a followed plot needs for its 3 to 5 y labels: 4 label gaps.
pub const MIN_PLOT_AREA_PT: f32 = 4.0 * Y_LABEL_SPACING_PT;

/// The height a plot takes beyond its data area [points]: the x tick labels and margins (the
/// "t [s]" axis label only under the last plot of a stack).
pub const PLOT_CHROME_PT: f32 = 30.0;

/// The shortest plot of a stack [points]: its data area keeps its y labels; more plots than fit
/// scroll.
pub const MIN_PLOT_PT: f32 = MIN_PLOT_AREA_PT + PLOT_CHROME_PT + 20.0;

/// The 1-2-5 step at or above `x` (> 0).
fn step_at_least(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

/// The y range a followed plot shows for data spanning `lo … hi`: widened by 2 % and snapped
/// out to multiples of the 1-2-5 step s at or above a third of it, so that the axis spans 2 to
/// 4 steps and holds 3 to 5 ticks at multiples of s, two of them at its ends (MATLAB's "nice"
/// limits). All are labelled when the data area is at least 4 label gaps
/// ([`Y_LABEL_SPACING_PT`]) high ([`MIN_PLOT_AREA_PT`]). Constant data get ±10 % of their
/// value (±1 at 0).
/// The limits reach half a label height ([`Y_LABEL_SPACING_PT`]) beyond the end ticks on a data
/// area `area_pt` high, so that the end labels are not cut. Returns the limits and the step.
pub fn nice_y_range(lo: f64, hi: f64, area_pt: f32) -> (f64, f64, f64) {
    let (mut lo, mut hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        (lo, hi) = (lo - d, hi + d);
    }
    let pad = 0.02 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    let s = step_at_least((hi - lo) / 3.0);
    // A quotient a rounding error above a whole number is that number.
    let (a, b) = ((lo / s + 1e-9).floor(), (hi / s - 1e-9).ceil());
    // A margin keeps the end ticks' labels inside the frame: half a label on the area, at
    // least a tenth of a step.
    let span = (b - a) * s;
    let half = f64::from(Y_LABEL_SPACING_PT / 2.0);
    let area = f64::from(area_pt).max(4.0 * half);
    let m = (half * span / (area - 2.0 * half)).max(0.1 * s);
    (a * s - m, b * s + m, s)
}

/// A y tick label with the decimals its step needs (egui_plot's default rounds 0.05 to "0.1"),
/// and "0" for zero (not "-0.00").
fn y_tick_label(mark: egui_plot::GridMark) -> String {
    let decimals = (-mark.step_size.log10().floor()).max(0.0) as usize;
    let text = format!("{:.*}", decimals, mark.value);
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        "0".to_string()
    } else {
        text
    }
}

/// A stack of time plots over one or more stores (on one time axis), with shared controls and
/// linked time axes.
#[derive(Debug)]
pub struct PlotsPanel {
    stores: Vec<SharedStore>,
    /// The plots, top to bottom.
    pub plots: Vec<PlotSpec>,
    /// Window length and follow/pause.
    pub view: PlotView,
    /// While following, end the window here instead of at the latest sample [s] (a replay's
    /// time cursor). Default `None`.
    pub cursor_s: Option<f64>,
    stats: Vec<PlotFrameStats>,
    link_id: egui::Id,
    /// Per plot title, the traces the user hid in its key ([`KEY_ABOVE_TRACES`]), by index.
    hidden: std::collections::BTreeMap<String, std::collections::BTreeSet<usize>>,
}

/// Plots with more traces than this (θ: eight) name them in a key above the data area, wrapped
/// to the plot's width, instead of egui_plot's legend in a corner, which covers the traces and,
/// on a short plot, drops its last entries. A click on an entry hides or shows its trace.
pub const KEY_ABOVE_TRACES: usize = 4;

/// The colour of trace `i` without its own: egui_plot's automatic palette (golden-ratio hues),
/// so that a key drawn outside the plot shows the line's colour.
pub fn auto_color(i: usize) -> Color32 {
    let golden_ratio = std::f32::consts::GOLDEN_RATIO - 1.0;
    egui::ecolor::Hsva::new(i as f32 * golden_ratio, 0.85, 0.5, 1.0).into()
}

impl PlotsPanel {
    /// A panel drawing `plots` from `store`.
    pub fn new(store: SharedStore, plots: Vec<PlotSpec>) -> Self {
        Self::with_stores(vec![store], plots)
    }

    /// A panel over several stores sharing one time axis (the first one's latest sample is
    /// "now"); each trace names its store by index.
    pub fn with_stores(stores: Vec<SharedStore>, plots: Vec<PlotSpec>) -> Self {
        Self {
            stores,
            plots,
            view: PlotView::default(),
            cursor_s: None,
            stats: Vec::new(),
            link_id: egui::Id::unique("rig-plots-time"),
            hidden: Default::default(),
        }
    }

    /// The latest sample time of the first store [s].
    fn latest_s(&self) -> Option<f64> {
        self.stores
            .first()
            .and_then(|s| s.read().time_range_s().map(|(_, t1)| t1))
    }

    fn earliest_s(&self) -> Option<f64> {
        self.stores
            .first()
            .and_then(|s| s.read().time_range_s().map(|(t0, _)| t0))
    }

    /// What each plot drew in the last frame.
    pub fn frame_stats(&self) -> &[PlotFrameStats] {
        &self.stats
    }

    /// The controls row: window length, follow / pause view, latest time.
    pub fn controls_ui(&mut self, ui: &mut Ui) {
        // Wrapped, so that a narrow plot column takes two lines instead of growing.
        ui.horizontal_wrapped(|ui| {
            let label = ui.label("Window");
            egui::ComboBox::from_id_salt("plot-window")
                .selected_text(window_label(self.view.window_s))
                .width(70.0)
                .show_ui(ui, |ui| {
                    for w in WINDOW_CHOICES_S {
                        ui.selectable_value(&mut self.view.window_s, w, window_label(w));
                    }
                })
                .response
                .labelled_by(label.id);
            let (label, hover) = if self.view.follow {
                (
                    "Pause view",
                    "Stop following; drag and scroll the plots freely",
                )
            } else {
                ("Follow", "Follow the latest samples again")
            };
            if ui.button(label).on_hover_text(hover).clicked() {
                self.view.follow = !self.view.follow;
            }
            if let Some(s) = self.stores.first().map(SharedStore::read)
                && let Some((_, t1)) = s.time_range_s()
            {
                ui.separator();
                ui.monospace(format!("t = {:.2} s", self.cursor_s.unwrap_or(t1)));
                ui.weak(format!("{} samples/ch", s.len()));
            }
        });
    }

    /// Controls, then the plots filling the rest of `ui`, stacked with equal heights.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.controls_ui(ui);
        let n = self.plots.len().max(1);
        let spacing = ui.spacing().item_spacing.y;
        let h = ((ui.available_height() - 14.0 - spacing * (n as f32 - 1.0)) / n as f32)
            .max(MIN_PLOT_PT);
        self.plots_ui(ui, h);
    }

    /// The plots only (no controls row), each `height` points tall.
    pub fn plots_ui(&mut self, ui: &mut Ui, height: f32) {
        self.stats
            .resize(self.plots.len(), PlotFrameStats::default());
        // While the data is shorter than the window, the window starts at the first sample (as
        // in PlotJuggler), so a fresh run fills the plot from the left.
        let latest_s = self
            .cursor_s
            .or_else(|| self.latest_s())
            .map(|t| match self.earliest_s() {
                Some(t0) => t.max(t0 + self.view.window_s),
                None => t,
            });
        let n = self.plots.len();
        for i in 0..n {
            // One time axis: its label under the last plot only (the others keep their ticks).
            let h = if i + 1 == n { height + 14.0 } else { height };
            self.stats[i] = self.plot_ui(ui, i, h, latest_s, i + 1 == n);
        }
    }

    fn plot_ui(
        &mut self,
        ui: &mut Ui,
        index: usize,
        height: f32,
        latest_s: Option<f64>,
        last: bool,
    ) -> PlotFrameStats {
        let spec = &self.plots[index];
        let stores = &self.stores;
        let view = self.view;
        let ppp = ui.ctx().pixels_per_point();

        // Names and units for the legend and the hover readout.
        let (names, units): (Vec<String>, Vec<String>) = {
            let reads: Vec<_> = stores.iter().map(SharedStore::read).collect();
            spec.traces
                .iter()
                .map(|t| {
                    let ch = reads.get(t.store).and_then(|s| s.channel(t.channel));
                    let name = t
                        .name
                        .clone()
                        .or_else(|| ch.map(|c| c.name.clone()))
                        .unwrap_or_else(|| format!("ch{}", t.channel.0));
                    (name, ch.map(|c| c.unit.clone()).unwrap_or_default())
                })
                .unzip()
        };
        let readout_names = names.clone();
        let readout_units = units.clone();
        let rails = spec.rails;
        let cursor = self.cursor_s;
        let traces = spec.traces.clone();
        let colors: Vec<Color32> = traces
            .iter()
            .enumerate()
            .map(|(i, t)| t.color.unwrap_or_else(|| auto_color(i)))
            .collect();
        // Many traces: their key above the plot, out of the data's way (it takes from the
        // plot's height, so the stack keeps its size).
        let keyed = traces.len() > KEY_ABOVE_TRACES;
        let title = spec.title.clone();
        let height = if keyed {
            let top = ui.cursor().top();
            let hidden = self.hidden.entry(title.clone()).or_default();
            key_ui(ui, &title, &names, &colors, hidden);
            (height - (ui.cursor().top() - top)).max(MIN_PLOT_AREA_PT + PLOT_CHROME_PT)
        } else {
            height
        };
        let hidden = self.hidden.get(&title).cloned().unwrap_or_default();

        // While following, the window is known before the plot is laid out: the data are read
        // first (at the plot's width of the last frame), so that the y axis can take nice limits
        // of what is drawn (data, held ends, rails) and a grid whose step is theirs: it always
        // has 3 to 5 labelled ticks.
        let followed = view.follow.then(|| {
            let end = latest_s.unwrap_or(view.window_s);
            let window = TimeWindow::ending_at(end, view.window_s);
            let prev_columns = self.stats.get(index).map_or(0, |s| s.columns);
            let columns = if prev_columns > 0 {
                prev_columns
            } else {
                ((ui.available_width() - 60.0).max(16.0) * ppp).round() as usize
            }
            .clamp(16, 8192);
            let mut lines = query(stores, &traces, window, columns);
            for i in &hidden {
                if let Some(l) = lines.get_mut(*i) {
                    l.clear();
                }
            }
            let (lo, hi) = y_extent(stores, &traces, &lines, rails);
            let axis_label_pt: f32 = if last { 14.0 } else { 0.0 };
            let area = height - PLOT_CHROME_PT - axis_label_pt;
            let y = if lo <= hi {
                nice_y_range(lo, hi, area)
            } else {
                (-1.0, 1.0, 1.0)
            };
            (window, columns, lines, y)
        });
        let y_spacer: YSpacer = match &followed {
            Some((_, _, _, (_, _, step))) => grid_with_step(*step),
            None => Box::new(grid_1_2_10()),
        };

        let mut plot = Plot::new(&title).height(height);
        if !keyed {
            plot = plot.legend(
                Legend::default()
                    .position(Corner::LeftTop)
                    .follow_insertion_order(true),
            );
        }
        let mut plot = plot
            .x_axis_label(if last { "t [s]" } else { "" })
            .custom_y_axes(vec![
                egui_plot::AxisHints::new_y()
                    .label(spec.y_label.clone())
                    .formatter(|mark, _| y_tick_label(mark))
                    .label_spacing(Y_LABEL_SPACING_PT..=Y_LABEL_SPACING_PT + 8.0),
            ])
            .x_grid_spacer(grid_1_2_10())
            .y_grid_spacer(y_spacer)
            .link_axis(self.link_id, [true, false])
            .link_cursor(self.link_id, [true, false])
            .allow_drag([!view.follow, true])
            .allow_zoom([!view.follow, true])
            .allow_scroll([!view.follow, false])
            .label_formatter(move |hover| {
                let (name, p): (&str, PlotPoint) = match hover {
                    egui_plot::HoverPosition::NearDataPoint {
                        plot_name,
                        position,
                        ..
                    } => (plot_name, *position),
                    egui_plot::HoverPosition::Elsewhere { position } => ("", *position),
                };
                let unit = readout_names
                    .iter()
                    .position(|n| n == name)
                    .and_then(|i| readout_units.get(i))
                    .map(String::as_str)
                    .unwrap_or("");
                Some(if name.is_empty() {
                    format!("t = {:.3} s", p.x)
                } else {
                    format!("{name} = {:.4} {unit}\nt = {:.3} s", p.y, p.x)
                })
            });
        if view.follow {
            plot = plot.auto_bounds([false, false]);
        }

        let response = plot.show(ui, |plot_ui| {
            let (window, columns, lines, y_range) = match followed {
                Some((w, columns, lines, (lo, hi, _))) => {
                    plot_ui.set_auto_bounds([false, false]);
                    plot_ui.set_plot_bounds_x(w.start_s..=w.end_s);
                    plot_ui.set_plot_bounds_y(lo..=hi);
                    (w, columns, lines, Some((lo, hi)))
                }
                None => {
                    let b = plot_ui.plot_bounds();
                    let w = TimeWindow::new(b.min()[0], b.max()[0]);
                    let width_px = plot_ui.transform().frame().width() * ppp;
                    let columns = (width_px.round() as usize).clamp(16, 8192);
                    (w, columns, query(stores, &traces, w, columns), None)
                }
            };
            let frame = *plot_ui.transform().frame();
            let mut max_points = 0;
            for (i, ((trace, name), pts)) in traces.iter().zip(&names).zip(lines).enumerate() {
                if hidden.contains(&i) {
                    continue;
                }
                max_points = max_points.max(pts.len());
                let line = Line::new(name.clone(), pts).width(1.5).color(colors[i]);
                plot_ui.line(line);
                if trace.hold_end
                    && let Some(last) = stores
                        .get(trace.store)
                        .and_then(|s| s.read().latest(trace.channel))
                    && last.value.is_finite()
                    && last.t_s < window.end_s
                {
                    let from = last.t_s.max(window.start_s);
                    let mut held = Line::new(
                        name.clone(),
                        vec![[from, last.value], [window.end_s, last.value]],
                    )
                    .style(LineStyle::dotted_loose())
                    .width(1.5);
                    let mut end = egui_plot::VLine::new(name.clone(), last.t_s)
                        .style(LineStyle::dotted_dense())
                        .width(1.0);
                    if let Some(c) = trace.color {
                        held = held.color(c);
                        end = end.color(c);
                    }
                    plot_ui.line(held);
                    if last.t_s >= window.start_s {
                        plot_ui.vline(end);
                    }
                }
            }
            if let Some(c) = cursor {
                plot_ui.vline(
                    egui_plot::VLine::new("", c)
                        .color(Color32::from_rgb(0xff, 0xd0, 0x4a))
                        .width(1.5),
                );
            }
            if let Some(r) = rails {
                let c = Color32::from_rgba_unmultiplied(0xe5, 0x48, 0x4d, 170);
                for y in [r, -r] {
                    plot_ui.hline(
                        HLine::new(
                            format!(
                                "rails ±{r} {}",
                                units.first().map(String::as_str).unwrap_or("")
                            ),
                            y,
                        )
                        .color(c)
                        .style(LineStyle::dashed_loose())
                        .width(1.0),
                    );
                }
            }
            PlotFrameStats {
                columns,
                max_trace_points: max_points,
                window: Some((window.start_s, window.end_s)),
                frame: Some(frame),
                y_range,
            }
        });
        // Dragging or zooming the time axis while following pauses the view, as in PlotJuggler.
        if view.follow && response.response.dragged() && response.response.drag_delta().x != 0.0 {
            self.view.follow = false;
        }
        if view.follow {
            ui.ctx().request_repaint();
        }
        response.inner
    }
}

/// A plot's key ([`KEY_ABOVE_TRACES`]): each trace's colour and name, wrapped to the width; a
/// click hides or shows the trace (dimmed while hidden).
fn key_ui(
    ui: &mut Ui,
    title: &str,
    names: &[String],
    colors: &[Color32],
    hidden: &mut std::collections::BTreeSet<usize>,
) {
    ui.horizontal_wrapped(|ui| {
        ui.spacing_mut().item_spacing.x = 4.0;
        let size = ui.text_style_height(&egui::TextStyle::Body);
        for (i, (name, color)) in names.iter().zip(colors).enumerate() {
            let shown = !hidden.contains(&i);
            let c = if shown {
                *color
            } else {
                color.gamma_multiply(0.3)
            };
            let (swatch, _) = ui.allocate_exact_size(egui::vec2(size, size), egui::Sense::hover());
            ui.painter().rect_filled(swatch.shrink(size * 0.2), 2.0, c);
            let text = egui::RichText::new(name);
            let text = if shown { text } else { text.weak() };
            let r = ui
                .add(egui::Label::new(text).sense(egui::Sense::click()))
                .on_hover_text(format!(
                    "{name} in {title}: click to {} it",
                    if shown { "hide" } else { "show" }
                ));
            if r.clicked() && !hidden.remove(&i) {
                hidden.insert(i);
            }
            ui.add_space(6.0);
        }
    });
}

/// The traces' points in `window`, decimated to `columns`: one query per store, for the traces
/// it holds, in trace order.
fn query(
    stores: &[SharedStore],
    traces: &[TraceSpec],
    window: TimeWindow,
    columns: usize,
) -> Vec<Vec<[f64; 2]>> {
    let mut lines: Vec<Vec<[f64; 2]>> = vec![Vec::new(); traces.len()];
    for (si, store) in stores.iter().enumerate() {
        let idx: Vec<usize> = (0..traces.len())
            .filter(|&i| traces[i].store == si)
            .collect();
        if idx.is_empty() {
            continue;
        }
        let chans: Vec<ChannelId> = idx.iter().map(|&i| traces[i].channel).collect();
        let got = store
            .read()
            .query_many(&chans, window, columns)
            .unwrap_or_default();
        for (i, pts) in idx.into_iter().zip(got) {
            lines[i] = pts;
        }
    }
    lines
}

/// The smallest and largest value drawn: the points, the held last values of traces that ended
/// before the window ([`TraceSpec::hold_end`]), the rails. `lo > hi` when nothing is drawn.
fn y_extent(
    stores: &[SharedStore],
    traces: &[TraceSpec],
    lines: &[Vec<[f64; 2]>],
    rails: Option<f64>,
) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in lines
        .iter()
        .flatten()
        .map(|p| p[1])
        .filter(|v| v.is_finite())
    {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    for (trace, pts) in traces.iter().zip(lines) {
        if trace.hold_end
            && pts.is_empty()
            && let Some(last) = stores
                .get(trace.store)
                .and_then(|s| s.read().latest(trace.channel))
            && last.value.is_finite()
        {
            lo = lo.min(last.value);
            hi = hi.max(last.value);
        }
    }
    if let Some(r) = rails {
        lo = lo.min(-r);
        hi = hi.max(r);
    }
    (lo, hi)
}

/// Grid levels that nest (each divides the next): from the 1-2-5 step `a`, `a`·2 then ·10 for a
/// 1 (1, 2, 10), ·5 then ·10 for a 2 (2, 10, 20), ·2 then ·10 for a 5 (5, 10, 50), so that no
/// label of one level lands beside one of another.
fn nested_levels(a: f64) -> [f64; 3] {
    let m = (a / 10f64.powf(a.log10().floor())).round() as i64;
    match m {
        2 => [a, 5.0 * a, 10.0 * a],
        5 => [a, 2.0 * a, 10.0 * a],
        _ => [a, 2.0 * a, 10.0 * a],
    }
}

/// Grid lines at 1-2-5 steps (egui_plot's default has powers of ten only, which leaves a ±9 V
/// axis with a single label at 0): nested levels ([`nested_levels`]) from the smallest 1-2-5 step
/// above egui_plot's minimum spacing.
fn grid_1_2_10() -> impl Fn(egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    egui_plot::uniform_grid_spacer(|input| {
        let base = input.base_step_size.abs().max(f64::MIN_POSITIVE);
        nested_levels(step_at_least(base))
    })
}

/// A grid spacer chosen per frame.
type YSpacer = Box<dyn Fn(egui_plot::GridInput) -> Vec<egui_plot::GridMark>>;

/// The y grid of a followed plot, whose limits are multiples of `step` ([`nice_y_range`]): the
/// level below it (a fifth or half, nested), the step itself, and ten steps; the step's labels
/// are at least a quarter of the plot apart, so they show on any plot taller than four label
/// gaps.
fn grid_with_step(step: f64) -> YSpacer {
    let m = (step / 10f64.powf(step.log10().floor())).round() as i64;
    let sub = if m == 2 { step / 2.0 } else { step / 5.0 };
    egui_plot::uniform_grid_spacer(move |_| [sub, step, 10.0 * step])
}

fn window_label(w: f64) -> String {
    if w >= 60.0 {
        format!("{:.0} min", w / 60.0)
    } else {
        format!("{w:.0} s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{ChannelSpec, StoreConfig};
    use egui_kittest::Harness;
    use egui_kittest::kittest::Queryable;

    fn demo_store(seconds: f64) -> SharedStore {
        let store = SharedStore::new(StoreConfig::new(vec![
            ChannelSpec::new("x1", "mm"),
            ChannelSpec::new("r1", "mm"),
            ChannelSpec::new("u1", "V"),
        ]));
        let mut w = store.writer();
        let n = (seconds * 400.0) as usize;
        for k in 0..n {
            let t = k as f64 / 400.0;
            let x = 2.0 * (std::f64::consts::TAU * 0.5 * t).sin()
                + 0.3 * (std::f64::consts::TAU * 7.0 * t).sin();
            let r = 2.0 * (std::f64::consts::TAU * 0.5 * t).sin().signum();
            let u = (12.0 * (std::f64::consts::TAU * 0.25 * t).sin()).clamp(-9.0, 9.0);
            w.push(t, &[x, r, u]).expect("row");
        }
        w.flush();
        store
    }

    fn panel(store: SharedStore) -> PlotsPanel {
        PlotsPanel::new(
            store,
            vec![
                PlotSpec::new("M1 position", "x [mm]")
                    .trace(ChannelId(0))
                    .trace(ChannelId(1)),
                PlotSpec::new("M1 voltage", "u [V]")
                    .trace(ChannelId(2))
                    .rails(9.0),
            ],
        )
    }

    #[test]
    fn plot_panel_snapshot() {
        let mut p = panel(demo_store(12.0));
        let mut harness = Harness::builder()
            .with_size([700.0, 420.0])
            .wgpu()
            .build_ui_state(
                |ui, p: &mut PlotsPanel| {
                    p.ui(ui);
                },
                p,
            );
        harness.run_steps(3);
        let stats = harness.state().frame_stats().to_vec();
        assert_eq!(stats.len(), 2);
        for s in &stats {
            assert!(s.columns > 300, "{s:?}");
            assert!(s.max_trace_points <= 2 * s.columns + 2, "{s:?}");
            let (t0, t1) = s.window.expect("window");
            assert!(
                (t1 - 12.0).abs() < 0.01 && (t1 - t0 - 10.0).abs() < 1e-9,
                "{s:?}"
            );
        }
        harness.snapshot("plot_panel");
        p = harness.into_state();
        assert!(p.view.follow);
    }

    #[test]
    fn an_hour_hands_no_more_points_than_pixels() {
        let mut p = panel(demo_store(3600.0));
        p.view.window_s = 3600.0;
        let mut harness = Harness::builder().with_size([900.0, 400.0]).build_ui_state(
            |ui, p: &mut PlotsPanel| {
                p.ui(ui);
            },
            p,
        );
        harness.run_steps(2);
        for s in harness.state().frame_stats() {
            assert!(s.max_trace_points <= 2 * s.columns + 2, "{s:?}");
            assert!(s.max_trace_points > s.columns / 2, "{s:?}");
        }
    }

    #[test]
    fn nice_y_ranges_hold_three_to_five_labelled_ticks_inside_the_frame() {
        for (lo, hi) in [
            (-0.034, 0.041),
            (0.3, 1.7),
            (-9.0, 9.0),
            (1.0, 1.0),
            (0.0, 0.0),
            (-2.0, 1.0),
            (1e-6, 3e-6),
            (-1234.0, 50.0),
            (0.0999, 0.1001),
        ] {
            let area = 100.0;
            let (a, b, s) = nice_y_range(lo, hi, area);
            assert!(a <= lo.min(hi) && b >= hi.max(lo), "{lo} {hi}: {a} {b}");
            // s is 1, 2 or 5 times a power of ten.
            let m = s / 10f64.powf(s.log10().floor());
            assert!(
                [1.0, 2.0, 5.0].iter().any(|x| (m - x).abs() < 1e-9),
                "{lo} {hi}: step {s}"
            );
            let (first, last) = ((a / s).ceil(), (b / s).floor());
            let ticks = (last - first) as i64 + 1;
            assert!(
                (3..=5).contains(&ticks),
                "{lo} {hi}: {ticks} ticks in {a} … {b}"
            );
            // Each tick's label (half a label gap each side) fits inside the data area, and
            // the labels are a label gap apart.
            let px = f64::from(area) / (b - a);
            let half = f64::from(Y_LABEL_SPACING_PT) / 2.0;
            assert!((first * s - a) * px >= half - 1e-6, "{lo} {hi}");
            assert!((b - last * s) * px >= half - 1e-6, "{lo} {hi}");
            assert!(
                s * px >= f64::from(Y_LABEL_SPACING_PT),
                "{lo} {hi}: {}",
                s * px
            );
        }
    }

    #[test]
    fn tick_labels_have_the_decimals_of_their_step() {
        let m = |value, step_size| y_tick_label(egui_plot::GridMark { value, step_size });
        assert_eq!(m(0.05, 0.05), "0.05");
        assert_eq!(m(-0.1, 0.05), "-0.10");
        assert_eq!(m(-0.0, 0.05), "0");
        assert_eq!(m(5.0, 5.0), "5");
        assert_eq!(m(0.2, 0.2), "0.2");
    }

    #[test]
    fn pause_button_stops_following() {
        let p = panel(demo_store(3.0));
        let mut harness = Harness::builder().with_size([700.0, 400.0]).build_ui_state(
            |ui, p: &mut PlotsPanel| {
                p.ui(ui);
            },
            p,
        );
        harness.run_steps(1);
        harness.get_by_label("Pause view").click();
        harness.run_steps(2);
        assert!(!harness.state().view.follow);
        harness.get_by_label("Follow").click();
        harness.run_steps(1);
        assert!(harness.state().view.follow);
    }
}
