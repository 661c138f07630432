//! The figure model (a title over panels of series, min/max decimation) and its drawing.

use super::*;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

pub(crate) fn register_font() {
    FONT.call_once(|| {
        // The bytes are a valid TTF shipped with egui; failure would only lose the labels.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// One line on a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Times [s].
    pub t_s: Vec<f64>,
    /// Values, in the panel's unit.
    pub values: Vec<f64>,
    /// Colour.
    pub color: RGBColor,
    /// Dashed (references, comparisons).
    pub dashed: bool,
}

/// One panel: a y axis with a unit, its lines and horizontal markers.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// Y-axis label, with the unit (`"position [mm]"`).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Horizontal lines (value, label), e.g. the ±9 V rails.
    pub hlines: Vec<(f64, String)>,
    /// Logarithmic y axis (tr P).
    pub log_y: bool,
    /// Fit the y axis to the central share of the samples (e.g. 0.99) instead of all of them, so
    /// that a few huge excursions (a bursting estimator) do not flatten everything else; the
    /// caption then says so.
    pub robust_y: Option<f64>,
    /// The narrowest y range worth drawing, in the panel's unit (about its resolution: 0.1 mm,
    /// 0.1 V): a constant signal gets this span around its value instead of an axis of float
    /// noise. 0: only the relative floor of [`AxisTicks::new`].
    pub min_span: f64,
}

impl Panel {
    /// A linear panel with no lines yet (add them to `series`).
    pub fn new(title: impl Into<String>, y_label: impl Into<String>, min_span: f64) -> Self {
        Panel {
            title: title.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            hlines: Vec::new(),
            log_y: false,
            robust_y: None,
            min_span,
        }
    }
}

/// [`Panel::min_span`] of position panels [mm]: 0.1 mm, about 2.5 encoder counts.
pub const MIN_SPAN_MM: f64 = 0.1;
/// [`Panel::min_span`] of voltage panels [V].
pub const MIN_SPAN_V: f64 = 0.1;

/// Stacked panels sharing the time axis.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title over all panels.
    pub title: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
}

/// Colours: a qualitative palette readable on white.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

/// At most `2·columns` points keeping the min and max of each column, in time order.
pub fn decimate(t: &[f64], v: &[f64], columns: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(v.len());
    if n <= 2 * columns || columns == 0 {
        return (0..n)
            .filter(|&i| v[i].is_finite())
            .map(|i| (t[i], v[i]))
            .collect();
    }
    let mut out = Vec::with_capacity(2 * columns);
    for c in 0..columns {
        let lo = c * n / columns;
        let hi = ((c + 1) * n / columns).max(lo + 1);
        let (mut imin, mut imax) = (usize::MAX, usize::MAX);
        for i in lo..hi {
            if !v[i].is_finite() {
                continue;
            }
            if imin == usize::MAX || v[i] < v[imin] {
                imin = i;
            }
            if imax == usize::MAX || v[i] > v[imax] {
                imax = i;
            }
        }
        if imin == usize::MAX {
            continue;
        }
        let (a, b) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        out.push((t[a], v[a]));
        if b != a {
            out.push((t[b], v[b]));
        }
    }
    out
}

/// The (lo, hi) quantiles of all finite values of the panel's series.
fn quantile_range(panel: &Panel, share: f64) -> Option<(f64, f64)> {
    let mut all: Vec<f64> = panel
        .series
        .iter()
        .flat_map(|s| s.values.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    if all.is_empty() {
        return None;
    }
    all.sort_by(f64::total_cmp);
    let cut = ((1.0 - share.clamp(0.5, 1.0)) / 2.0 * all.len() as f64) as usize;
    let lo = all[cut.min(all.len() - 1)];
    let hi = all[(all.len() - 1).saturating_sub(cut)];
    let full = (all[0], all[all.len() - 1]);
    if lo <= full.0 && hi >= full.1 {
        return None;
    }
    let pad = (hi - lo).max(1e-12) * 0.25;
    Some((lo - pad, hi + pad))
}

fn finite_range(panel: &Panel) -> (f64, f64) {
    if let Some(share) = panel.robust_y
        && !panel.log_y
        && let Some(r) = quantile_range(panel, share)
    {
        return r;
    }
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &panel.series {
        for v in &s.values {
            if v.is_finite() && (!panel.log_y || *v > 0.0) {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
    }
    for (v, _) in &panel.hlines {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    if !lo.is_finite() {
        return if panel.log_y { (1e-6, 1.0) } else { (0.0, 0.0) };
    }
    if panel.log_y {
        return (lo / 2.0, hi * 2.0);
    }
    (lo, hi)
}

pub(crate) fn draw_err<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Draw {
        path: path.display().to_string(),
        message: format!("{e:?}"),
    }
}

/// Draws a figure to a PNG file.
pub fn draw_figure(fig: &Figure, path: &Path) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new(FIGURE_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(44);
        top.draw(&Text::new(
            fig.title.clone(),
            (20, 10),
            ("sans-serif", 26).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let n = fig.panels.len().max(1);
        let areas = body.split_evenly((n, 1));
        let (t0, t1) = fig
            .panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| [s.t_s.first().copied(), s.t_s.last().copied()])
            .flatten()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
                (a.min(t), b.max(t))
            });
        let (t0, t1) = if t0.is_finite() && t1 > t0 {
            (t0, t1)
        } else {
            (0.0, 1.0)
        };
        let columns = (FIGURE_SIZE.0 as usize).saturating_sub(120);
        let x_axis =
            AxisTicks::on_range(t0, t1, ((FIGURE_SIZE.0 / X_TICK_PX) as usize).clamp(4, 12));
        let label_font = ("sans-serif", LABEL_FONT_PX).into_font();
        let desc_font = ("sans-serif", DESC_FONT_PX).into_font();
        let text_size = |t: &str, f: &FontDesc<'_>| {
            root.estimate_text_size(t, &TextStyle::from(f.clone()))
                .unwrap_or((0, 0))
        };
        for (area, panel) in areas.iter().zip(&fig.panels) {
            let (d0, d1) = finite_range(panel);
            let clipped = panel.robust_y.is_some()
                && !panel.log_y
                && panel
                    .robust_y
                    .and_then(|q| quantile_range(panel, q))
                    .is_some();
            let caption = if clipped {
                format!(
                    "{} (axis fitted to the central {:.0} % of samples; excursions run off the plot)",
                    panel.title,
                    panel.robust_y.unwrap_or(1.0) * 100.0
                )
            } else {
                panel.title.clone()
            };
            let (_, h) = area.dim_in_pixel();
            // The plot's own height: the area less its caption, x labels and title.
            let max_y_ticks = ((h.saturating_sub(90) / Y_TICK_PX) as usize).clamp(3, 8);
            // The y ticks and their labels, then label areas wide enough for them and the title.
            let (y0, y1, y_ticks, y_labels, y_desc) = if panel.log_y {
                let t = log_ticks(d0, d1);
                let l: Vec<String> = t.iter().map(|v| log_label(*v)).collect();
                (d0, d1, t, l, panel.y_label.clone())
            } else {
                let a = AxisTicks::new(d0, d1, panel.min_span, max_y_ticks);
                let l = a.labels();
                let desc = format!("{}{}", panel.y_label, a.title_suffix());
                (a.lo, a.hi, a.ticks, l, desc)
            };
            let widest = y_labels
                .iter()
                .map(|l| text_size(l, &label_font).0)
                .max()
                .unwrap_or(0);
            let (_, desc_h) = text_size(&y_desc, &desc_font);
            let (_, label_h) = text_size("0123456789", &label_font);
            // Tick mark and gap (plotters: 2 × tick size), labels, a gap, the rotated title.
            let y_area = widest + 10 + 12 + desc_h.max(DESC_FONT_PX) + 4;
            let x_area = 10 + label_h.max(LABEL_FONT_PX) + 8 + desc_h.max(DESC_FONT_PX) + 4;
            let mut builder = ChartBuilder::on(area);
            builder
                .margin_left(12)
                .margin_right(24)
                .margin_top(6)
                .caption(caption, ("sans-serif", 20))
                .x_label_area_size(x_area)
                .y_label_area_size(y_area);
            let y_label_of = |v: &f64| {
                y_ticks
                    .iter()
                    .position(|t| t == v)
                    .and_then(|i| y_labels.get(i).cloned())
                    .unwrap_or_default()
            };
            let x_label_of = |v: &f64| x_axis.label(*v);
            let x_range = linear_axis(t0, t1, &x_axis.ticks);
            macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .y_label_formatter(&y_label_of)
                    .x_label_formatter(&x_label_of)
                    .x_desc("time [s]")
                    .y_desc(y_desc.as_str())
                    .label_style(label_font.clone())
                    .axis_desc_style(desc_font.clone())
                    .bold_line_style(RGBColor(225, 225, 225))
                    .light_line_style(RGBColor(242, 242, 242))
                    .draw()
                    .map_err(&err)?;
                for (v, label) in &panel.hlines {
                    chart
                        .draw_series(DashedLineSeries::new(
                            vec![(t0, *v), (t1, *v)],
                            8,
                            6,
                            RGBColor(120, 120, 120).stroke_width(1),
                        ))
                        .map_err(&err)?
                        .label(label.as_str())
                        .legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], RGBColor(120, 120, 120))
                        });
                }
                for s in &panel.series {
                    // plotters does not clip lines to the chart: clamp into the axis range.
                    let pts: Vec<(f64, f64)> = decimate(&s.t_s, &s.values, columns)
                        .into_iter()
                        .filter(|(_, v)| !panel.log_y || *v > 0.0)
                        .map(|(t, v)| (t, v.clamp(y0, y1)))
                        .collect();
                    let color = s.color;
                    // Width 1: plotters draws thick, near-vertical segments (decimated spikes) as
                    // polygons that can run across the whole image.
                    let style = color.stroke_width(1);
                    let anno = if s.dashed {
                        chart
                            .draw_series(DashedLineSeries::new(pts, 10, 6, style))
                            .map_err(&err)?
                    } else {
                        chart
                            .draw_series(LineSeries::new(pts, style))
                            .map_err(&err)?
                    };
                    // The legend's sample is dashed like the line (a reference and its measured
                    // line share a colour; the dash tells them apart).
                    let dashed = s.dashed;
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        let seg = |a: i32, b: i32| {
                            PathElement::new(vec![(a, 0), (b, 0)], color.stroke_width(2))
                        };
                        let (a, b, c) = if dashed {
                            (seg(0, 6), seg(9, 15), seg(18, 24))
                        } else {
                            (seg(0, 8), seg(8, 16), seg(16, 24))
                        };
                        EmptyElement::at((x, y)) + a + b + c
                    });
                }
                draw_legend(
                    &mut chart,
                    SeriesLabelPosition::UpperRight,
                    LABEL_FONT_PX,
                    LEGEND_BORDER,
                    path,
                )?;
            }};
        }
            if panel.log_y {
                body!(
                    builder
                        .build_cartesian_2d(x_range, log_axis(y0, y1, &y_ticks))
                        .map_err(&err)?
                );
            } else {
                body!(
                    builder
                        .build_cartesian_2d(x_range, linear_axis(y0, y1, &y_ticks))
                        .map_err(&err)?
                );
            }
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
