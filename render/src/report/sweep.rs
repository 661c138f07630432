//! The plots of a parameter sweep: a metric per x as lines, or a grid as a heatmap.

use super::*;
use plotters::prelude::*;
use std::path::Path;

/// One line of a sweep's line plot: a metric's value at each x (NaN where a point has none).
#[derive(Clone, Debug)]
pub struct SweepLine {
    /// The metric's name (the legend).
    pub metric: String,
    /// Its value at each x.
    pub values: Vec<f64>,
    /// Which end is best: `Some(true)` lower, `Some(false)` higher, `None` neither. The best
    /// point is ringed and named in the legend (the lowest when neither).
    pub lower_is_better: Option<bool>,
}

/// True when `xs` (at least three, all positive) are evenly spaced in log, not in linear: a
/// `1e-4|1e-3|1e-2` grid.
pub fn is_log_spaced(xs: &[f64]) -> bool {
    if xs.len() < 3 || xs.iter().any(|x| !(*x > 0.0 && x.is_finite())) {
        return false;
    }
    let ratios: Vec<f64> = xs.windows(2).map(|w| w[1] / w[0]).collect();
    let even_log = ratios.iter().all(|r| (r / ratios[0] - 1.0).abs() < 1e-6);
    even_log && (ratios[0] - 1.0).abs() > 1e-6
}

/// A value in a heatmap cell: three significant digits, in units of 10^`exponent` when given
/// (the colour bar's).
pub(super) fn cell_label(v: f64, exponent: Option<i32>) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let s = match exponent {
        Some(x) => v / pow10(x),
        None => v,
    };
    if s == 0.0 {
        return "0".into();
    }
    let mag = s.abs().log10().floor() as i32;
    if !(-3..5).contains(&mag) {
        return format!("{s:.2e}");
    }
    let decimals = (2 - mag).max(0) as usize;
    format!("{s:.decimals$}")
}

/// A sweep over one parameter: one line per metric against `xs`, the x axis logarithmic when
/// `log_x` (all x > 0). The best point of each line is ringed and given in the legend.
pub fn sweep_lines(
    x_name: &str,
    xs: &[f64],
    lines: &[SweepLine],
    log_x: bool,
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new((1100, 800));
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let finite: Vec<f64> = lines
            .iter()
            .flat_map(|l| l.values.iter().copied())
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let log_x = log_x && xs.iter().all(|x| *x > 0.0);
        let (x0, x1) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let (x0, x1) = if x1 > x0 {
            if log_x {
                let k = (x1 / x0).powf(0.03);
                (x0 / k, x1 * k)
            } else {
                let pad = 0.03 * (x1 - x0);
                (x0 - pad, x1 + pad)
            }
        } else if log_x {
            (x0 / 2.0, x0 * 2.0)
        } else {
            (x0 - 0.5, x0 + 0.5)
        };
        let y_axis = if finite.is_empty() {
            AxisTicks::new(-1.0, 1.0, 0.0, 8)
        } else {
            AxisTicks::new(lo, hi, 0.0, 8)
        };
        let x_lin = AxisTicks::on_range(x0, x1, 10);
        let x_log = log_ticks(x0, x1);
        let metric_names: Vec<&str> = lines.iter().map(|l| l.metric.as_str()).collect();
        let caption = format!("sweep: {}", metric_names.join(", "));
        let y_desc = if lines.len() == 1 {
            format!("{}{}", metric_names[0], y_axis.title_suffix())
        } else {
            format!("value{}", y_axis.title_suffix())
        };
        let x_desc = if log_x {
            format!("{x_name} (log scale)")
        } else {
            x_name.to_string()
        };
        let widest = y_axis
            .labels()
            .iter()
            .map(|l| root.estimate_text_size(l, &TextStyle::from(("sans-serif", 16))))
            .filter_map(Result::ok)
            .map(|(w, _)| w)
            .max()
            .unwrap_or(0);
        let y_label_of = |v: &f64| y_axis.label(*v);
        let x_label_of = |v: &f64| {
            if log_x {
                log_label(*v)
            } else {
                x_lin.label(*v)
            }
        };
        let mut builder = ChartBuilder::on(&root);
        builder
            .margin(16)
            .margin_right(30)
            .caption(caption, ("sans-serif", 24))
            .x_label_area_size(56)
            .y_label_area_size(widest + 10 + 12 + 26);
        let y_range = linear_axis(y_axis.lo, y_axis.hi, &y_axis.ticks);
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .y_label_formatter(&y_label_of)
                    .x_label_formatter(&x_label_of)
                    .x_desc(x_desc.as_str())
                    .y_desc(y_desc.as_str())
                    .label_style(("sans-serif", 16))
                    .axis_desc_style(("sans-serif", 18))
                    .bold_line_style(RGBColor(225, 225, 225))
                    .light_line_style(RGBColor(242, 242, 242))
                    .draw()
                    .map_err(&err)?;
                for (k, line) in lines.iter().enumerate() {
                    let color = PALETTE[k % PALETTE.len()];
                    let pts: Vec<(f64, f64)> = xs
                        .iter()
                        .zip(&line.values)
                        .filter(|(_, v)| v.is_finite())
                        .map(|(x, v)| (*x, *v))
                        .collect();
                    let best = match line.lower_is_better {
                        Some(false) => pts.iter().max_by(|a, b| a.1.total_cmp(&b.1)),
                        _ => pts.iter().min_by(|a, b| a.1.total_cmp(&b.1)),
                    }
                    .copied();
                    let word = match line.lower_is_better {
                        Some(false) => "highest",
                        _ => "lowest",
                    };
                    let label = match best {
                        Some((x, v)) => format!(
                            "{}: {word} {} at {x_name} = {x}",
                            line.metric,
                            cell_label(v, None)
                        ),
                        None => line.metric.clone(),
                    };
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(&err)?
                        .label(label)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                        });
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))
                        .map_err(&err)?;
                    if let Some(b) = best {
                        chart
                            .draw_series(std::iter::once(Circle::new(b, 9, color.stroke_width(2))))
                            .map_err(&err)?;
                    }
                }
                draw_legend(
                    &mut chart,
                    SeriesLabelPosition::UpperMiddle,
                    16,
                    LEGEND_BORDER,
                    path,
                )?;
            }};
        }
        if log_x {
            body!(
                builder
                    .build_cartesian_2d(log_axis(x0, x1, &x_log), y_range)
                    .map_err(&err)?
            );
        } else {
            body!(
                builder
                    .build_cartesian_2d(linear_axis(x0, x1, &x_lin.ticks), y_range)
                    .map_err(&err)?
            );
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}

/// A sweep's metric over two parameters: a heatmap with each cell's value written in it (in the
/// colour bar's units, when its title gives a power of ten), or a line when `y` is `None` or
/// empty ([`sweep_lines`]). `values[i * ys.len() + j]` is the metric at `(xs[i], ys[j])`; NaN
/// cells are left grey.
pub fn sweep_plot(
    x_name: &str,
    xs: &[f64],
    y: Option<(&str, &[f64])>,
    values: &[f64],
    metric: &str,
    path: &Path,
) -> Result<(), ReportError> {
    let Some((y_name, ys)) = y.filter(|(_, ys)| !ys.is_empty()) else {
        let line = SweepLine {
            metric: metric.to_string(),
            values: values.to_vec(),
            lower_is_better: None,
        };
        return sweep_lines(x_name, xs, &[line], is_log_spaced(xs), path);
    };
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new((1100, 800));
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let (main, bar) = root.split_horizontally(940);
        let half = |v: &[f64], i: usize| {
            let d = if v.len() > 1 {
                (v[v.len() - 1] - v[0]) / (v.len() - 1) as f64
            } else {
                1.0
            };
            (v[i] - d / 2.0, v[i] + d / 2.0)
        };
        let (x0, _) = half(xs, 0);
        let (_, x1) = half(xs, xs.len() - 1);
        let (y0, _) = half(ys, 0);
        let (_, y1) = half(ys, ys.len() - 1);
        let mut chart = ChartBuilder::on(&main)
            .margin(16)
            .caption(format!("sweep: {metric}"), ("sans-serif", 24))
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(x0.min(x1)..x0.max(x1), y0.min(y1)..y0.max(y1))
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(x_name)
            .y_desc(y_name)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(&err)?;
        let shade = |v: f64| {
            if !v.is_finite() || hi.is_nan() || hi <= lo {
                return 0.5;
            }
            ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
        };
        let color = |v: f64| {
            if !v.is_finite() || hi.is_nan() || hi <= lo {
                return RGBColor(200, 200, 200);
            }
            plotters::style::colors::colormaps::ViridisRGB::get_color(shade(v))
        };
        // Colour bar, on the metric's own range (a constant metric: a sliver around it).
        let cb_axis = if hi > lo {
            AxisTicks::on_range(lo, hi, 8)
        } else {
            AxisTicks::new(lo, hi, 0.0, 8)
        };
        // The cells' text: as large as a cell allows, none when cells are too small to read.
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        let cell_w = pw as f64 / xs.len().max(1) as f64;
        let cell_h = ph as f64 / ys.len().max(1) as f64;
        let font_px = (cell_w / 5.0).min(cell_h / 2.2).min(20.0);
        for (i, _) in xs.iter().enumerate() {
            for (j, _) in ys.iter().enumerate() {
                let v = values.get(i * ys.len() + j).copied().unwrap_or(f64::NAN);
                let (a, b) = half(xs, i);
                let (c, d) = half(ys, j);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, c), (b, d)],
                        color(v).filled(),
                    )))
                    .map_err(&err)?;
                if font_px >= 9.0 {
                    // Viridis is dark below about 0.6: white text there, black above.
                    let ink = if shade(v) < 0.6 { WHITE } else { BLACK };
                    let style = ("sans-serif", font_px).into_font().color(&ink).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Center,
                        ),
                    );
                    chart
                        .draw_series(std::iter::once(Text::new(
                            cell_label(v, cb_axis.exponent),
                            (0.5 * (a + b), 0.5 * (c + d)),
                            style,
                        )))
                        .map_err(&err)?;
                }
            }
        }
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(60)
            .margin_bottom(64)
            .margin_right(70)
            .y_label_area_size(0)
            .right_y_label_area_size(60)
            .build_cartesian_2d(
                0.0..1.0,
                linear_axis(cb_axis.lo, cb_axis.hi, &cb_axis.ticks),
            )
            .map_err(&err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style(("sans-serif", 14))
            .y_label_formatter(&|v: &f64| cb_axis.label(*v))
            .y_desc(cb_axis.title_suffix().trim().to_string())
            .draw()
            .map_err(&err)?;
        let steps = 100;
        for k in 0..steps {
            let a = lo + (hi - lo) * k as f64 / steps as f64;
            let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
            cb.draw_series(std::iter::once(Rectangle::new(
                [(0.0, a), (1.0, b)],
                color(0.5 * (a + b)).filled(),
            )))
            .map_err(&err)?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}

/// One line of a [`panel_lines`] panel: a value at each x (NaN: no point there).
#[derive(Clone, Debug)]
pub struct PanelLine {
    /// The legend.
    pub label: String,
    /// The value at each x.
    pub values: Vec<f64>,
    /// Dashed, without markers (a bound, such as the encoder floor).
    pub dashed: bool,
    /// Its colour: an index into [`PALETTE`], or `None` for black.
    pub color: Option<usize>,
}

/// One panel of [`panel_lines`]: a caption, its lines and horizontal reference lines (value,
/// label; grey, dotted).
#[derive(Clone, Debug)]
pub struct LinePanel {
    /// The caption.
    pub title: String,
    /// The lines.
    pub lines: Vec<PanelLine>,
    /// Horizontal lines (a target).
    pub hlines: Vec<(f64, String)>,
}

/// Panels side by side sharing a linear x axis `xs` (`x_desc`, with its unit) and one y axis
/// description (`y_desc`, with its unit), under `title`: `rig rejection --sweep`'s attenuation
/// against wheel speed per mass, with the encoder floor dashed and the target dotted.
pub fn panel_lines(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    xs: &[f64],
    panels: &[LinePanel],
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let n = panels.len().max(1);
    let mut png = PngBuffer::new((700 * n as u32, 760));
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(44);
        top.draw(&Text::new(
            title.to_string(),
            (20, 10),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let (x0, x1) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let (x0, x1) = if x1 > x0 {
            let pad = 0.03 * (x1 - x0);
            (x0 - pad, x1 + pad)
        } else {
            (x0 - 0.5, x0 + 0.5)
        };
        // One y range for all panels, so that they compare at a glance.
        let finite: Vec<f64> = panels
            .iter()
            .flat_map(|p| {
                p.lines
                    .iter()
                    .flat_map(|l| l.values.iter().copied())
                    .chain(p.hlines.iter().map(|h| h.0))
            })
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        let y_axis = if finite.is_empty() {
            AxisTicks::new(-1.0, 1.0, 0.0, 8)
        } else {
            AxisTicks::new(lo, hi, 0.0, 8)
        };
        let x_axis = AxisTicks::on_range(x0, x1, 10);
        let y_label_of = |v: &f64| y_axis.label(*v);
        let x_label_of = |v: &f64| x_axis.label(*v);
        let y_desc = format!("{y_desc}{}", y_axis.title_suffix());
        for (panel, area) in panels.iter().zip(body.split_evenly((1, n))) {
            let mut chart = ChartBuilder::on(&area)
                .margin(14)
                .margin_right(24)
                .caption(panel.title.clone(), ("sans-serif", 20))
                .x_label_area_size(52)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    linear_axis(x0, x1, &x_axis.ticks),
                    linear_axis(y_axis.lo, y_axis.hi, &y_axis.ticks),
                )
                .map_err(&err)?;
            chart
                .configure_mesh()
                .y_label_formatter(&y_label_of)
                .x_label_formatter(&x_label_of)
                .x_desc(x_desc)
                .y_desc(y_desc.as_str())
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .bold_line_style(RGBColor(225, 225, 225))
                .light_line_style(RGBColor(242, 242, 242))
                .draw()
                .map_err(&err)?;
            let grey = RGBColor(120, 120, 120);
            for (v, label) in &panel.hlines {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x0, *v), (x1, *v)],
                        3,
                        5,
                        grey.stroke_width(2),
                    ))
                    .map_err(&err)?
                    .label(label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], grey));
            }
            for line in &panel.lines {
                let color = line.color.map_or(BLACK, |k| PALETTE[k % PALETTE.len()]);
                let pts: Vec<(f64, f64)> = xs
                    .iter()
                    .zip(&line.values)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(x, v)| (*x, v.clamp(y_axis.lo, y_axis.hi)))
                    .collect();
                if line.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(
                            pts.clone(),
                            10,
                            6,
                            color.stroke_width(2),
                        ))
                        .map_err(&err)?
                        .label(line.label.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                        });
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                        .map_err(&err)?
                        .label(line.label.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                        });
                    chart
                        .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                        .map_err(&err)?;
                }
            }
            draw_legend(
                &mut chart,
                SeriesLabelPosition::LowerMiddle,
                15,
                LEGEND_BORDER,
                path,
            )?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
