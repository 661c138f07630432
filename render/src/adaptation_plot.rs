//! `rig adaptation`: a self-tuning run's adaptation as one PNG of stacked panels over time
//! (`sim::adaptation_analysis`, issue 15). Top to bottom: θ per estimator row and part (a's, b's)
//! as the change from θ(0) over the row's largest |θ(0)| of that part (the normalisation of
//! `theta.max_rel_drift_a/b` in metrics.json); tr P per estimator; the dead zone's activity (the
//! fraction of the ticks in each interval between points on which it held the update); λ_min of
//! the windowed information matrix F on a log axis. Time in hours (in seconds for runs under
//! 0.2 h).

use crate::report::{
    AxisTicks, LEGEND_BORDER, PALETTE, PngBuffer, ReportError, draw_err, draw_legend, linear_axis,
    log_axis, log_label, log_ticks, register_font,
};
use plotters::prelude::*;
use sim::adaptation_analysis::AdaptationReport;
use std::path::Path;

/// The PNG's width [px]; the height is [`PANEL_PX`] per panel plus the title.
pub const ADAPTATION_PLOT_WIDTH: u32 = 1400;
/// Height of one panel [px].
pub const PANEL_PX: u32 = 230;
const TITLE_PX: u32 = 70;

/// One line: label, colour, points (x, y).
type Line = (String, RGBColor, Vec<(f64, f64)>);

/// One panel's content.
struct PanelData {
    title: String,
    y_label: String,
    lines: Vec<Line>,
    log_y: bool,
    /// The narrowest linear y range drawn.
    min_span: f64,
    /// Limits the linear y axis never passes (fractions: 0 and 1).
    bounds: Option<(f64, f64)>,
}

fn color(k: usize) -> RGBColor {
    const MORE: [RGBColor; 2] = [RGBColor(140, 86, 75), RGBColor(127, 127, 127)];
    if k < PALETTE.len() {
        PALETTE[k]
    } else {
        MORE[(k - PALETTE.len()) % MORE.len()]
    }
}

/// Draws the report to `path` under `title`.
pub fn adaptation_plot(r: &AdaptationReport, title: &str, path: &Path) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let t_end = r.points.last().map_or(1.0, |p| p.t_s);
    let (x_scale, x_desc) = if t_end >= 720.0 {
        (1.0 / 3600.0, "time [h]")
    } else {
        (1.0, "time [s]")
    };
    let xs: Vec<f64> = r.points.iter().map(|p| p.t_s * x_scale).collect();
    let x0 = r.t0_s * x_scale;
    let x1 = xs.last().copied().unwrap_or(1.0).max(x0 + 1e-9);
    let m = r.shape.m;
    let n = r.n_params();
    let mut panels: Vec<PanelData> = Vec::new();
    for row in 0..m {
        for b in [false, true] {
            let part = if b { "b" } else { "a" };
            let lines = (0..n)
                .filter(|&j| r.is_b(j) == b)
                .enumerate()
                .map(|(c, j)| {
                    let k = row * n + j;
                    let (th0, s) = (r.theta0[k], r.scale(k));
                    let pts = std::iter::once((x0, 0.0))
                        .chain(
                            xs.iter()
                                .zip(&r.points)
                                .map(|(x, p)| (*x, (p.theta[k] - th0) / s)),
                        )
                        .collect();
                    (
                        format!("{} (θ(0) = {:.4e})", r.theta_names[k], th0),
                        color(c),
                        pts,
                    )
                })
                .collect();
            panels.push(PanelData {
                title: format!(
                    "estimator {}: {part}'s, (θ − θ(0)) / max|{part}(0)| of the row",
                    row + 1
                ),
                y_label: "relative change [1]".into(),
                lines,
                log_y: false,
                min_span: 1e-3,
                bounds: None,
            });
        }
    }
    let per_estimator = |f: &dyn Fn(&sim::adaptation_analysis::Point, usize) -> f64| {
        (0..m)
            .map(|i| {
                (
                    format!("estimator {}", i + 1),
                    color(i),
                    xs.iter()
                        .zip(&r.points)
                        .map(|(x, p)| (*x, f(p, i)))
                        .collect::<Vec<_>>(),
                )
            })
            .collect::<Vec<_>>()
    };
    panels.push(PanelData {
        title: "tr P (eq. 9 rescales P to tr P = C1 + n·C2 after every update)".into(),
        y_label: "tr P [1]".into(),
        lines: per_estimator(&|p, i| p.trace_p[i]),
        log_y: false,
        min_span: 1e-6,
        bounds: None,
    });
    panels.push(PanelData {
        title: "dead zone: fraction of the ticks it held the update (per interval between points)"
            .into(),
        y_label: "fraction [1]".into(),
        lines: per_estimator(&|p, i| p.dz_fraction[i]),
        log_y: false,
        min_span: 0.1,
        bounds: Some((0.0, 1.0)),
    });
    panels.push(PanelData {
        title: format!(
            "λ_min of F(k) = (1 − 1/N) F(k−1) + Ψ(k)Ψ(k)^T, N = {} ticks (units mm², V², mm·V)",
            r.window_ticks
        ),
        y_label: "λ_min(F)".into(),
        lines: vec![(
            "λ_min".into(),
            color(0),
            xs.iter()
                .zip(&r.points)
                .map(|(x, p)| (*x, p.info.lambda_min))
                .collect(),
        )],
        log_y: true,
        min_span: 0.0,
        bounds: None,
    });

    let height = TITLE_PX + PANEL_PX * panels.len() as u32;
    let mut png = PngBuffer::new((ADAPTATION_PLOT_WIDTH, height));
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(TITLE_PX);
        top.draw(&Text::new(
            title.to_string(),
            (20, 8),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let sub = format!(
            "{} rows, one point per {:.3} s; regressor rebuilt from y and u_applied, checked against \
         the trace's e: max |Δe| = {:.1e} mm",
            r.rows,
            r.points
                .get(1)
                .zip(r.points.first())
                .map_or(0.0, |(b, a)| b.t_s - a.t_s),
            r.check.max_abs_diff
        );
        top.draw(&Text::new(
            sub,
            (20, 40),
            ("sans-serif", 16).into_font().color(&RGBColor(60, 60, 60)),
        ))
        .map_err(&err)?;
        let x_axis = AxisTicks::on_range(x0, x1, 10);
        let areas = body.split_evenly((panels.len(), 1));
        for (area, panel) in areas.iter().zip(&panels) {
            let finite: Vec<f64> = panel
                .lines
                .iter()
                .flat_map(|(_, _, p)| p.iter().map(|(_, y)| *y))
                .filter(|y| y.is_finite() && (!panel.log_y || *y > 0.0))
                .collect();
            let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mut builder = ChartBuilder::on(area);
            builder
                .margin_left(12)
                .margin_right(24)
                .margin_top(6)
                .caption(panel.title.as_str(), ("sans-serif", 18))
                .x_label_area_size(40)
                .y_label_area_size(90);
            macro_rules! body {
                ($chart:expr, $label:expr, $desc:expr, $y0:expr, $y1:expr) => {{
                    let mut chart = $chart;
                    chart
                        .configure_mesh()
                        .x_label_formatter(&|v: &f64| x_axis.label(*v))
                        .y_label_formatter($label)
                        .x_desc(x_desc)
                        .y_desc($desc)
                        .label_style(("sans-serif", 14))
                        .axis_desc_style(("sans-serif", 15))
                        .bold_line_style(RGBColor(225, 225, 225))
                        .light_line_style(RGBColor(242, 242, 242))
                        .draw()
                        .map_err(&err)?;
                    for (label, c, pts) in &panel.lines {
                        let c = *c;
                        let pts: Vec<(f64, f64)> = pts
                            .iter()
                            .filter(|(_, y)| y.is_finite() && (!panel.log_y || *y > 0.0))
                            .map(|(x, y)| (*x, y.clamp($y0, $y1)))
                            .collect();
                        chart
                            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
                            .map_err(&err)?
                            .label(label.as_str())
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                            });
                    }
                    draw_legend(
                        &mut chart,
                        SeriesLabelPosition::UpperLeft,
                        13,
                        LEGEND_BORDER,
                        path,
                    )?;
                }};
            }
            let x_range = linear_axis(x0, x1, &x_axis.ticks);
            if panel.log_y {
                let (lo, hi) = if lo.is_finite() && hi > lo {
                    (lo / 1.5, hi * 1.5)
                } else if lo.is_finite() {
                    (lo / 10.0, lo * 10.0)
                } else {
                    (1e-6, 1.0)
                };
                let ticks = log_ticks(lo, hi);
                let chart = builder
                    .build_cartesian_2d(x_range, log_axis(lo, hi, &ticks))
                    .map_err(&err)?;
                body!(
                    chart,
                    &|v: &f64| log_label(*v),
                    panel.y_label.as_str(),
                    lo,
                    hi
                );
            } else {
                let mut a = AxisTicks::new(lo, hi, panel.min_span, 6);
                if let Some((b0, b1)) = panel.bounds
                    && (a.lo < b0 || a.hi > b1)
                {
                    a = AxisTicks::on_range(a.lo.max(b0), a.hi.min(b1), 6);
                }
                let desc = format!("{}{}", panel.y_label, a.title_suffix());
                let chart = builder
                    .build_cartesian_2d(x_range, linear_axis(a.lo, a.hi, &a.ticks))
                    .map_err(&err)?;
                body!(chart, &|v: &f64| a.label(*v), desc.as_str(), a.lo, a.hi);
            }
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
