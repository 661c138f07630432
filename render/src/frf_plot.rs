//! `rig frf`: the estimated 2×2 frequency response as a PNG, Bode style, one column per input and
//! two rows per output (magnitude in dB re 1 mm/V, phase in degrees), frequency on a log axis.
//! Each path shows the estimate (dots, grey where the output's coherence γ² is below 0.9), its
//! ±σ band (thin lines) and, when given, the parametric model's response (a line).

use crate::report::{
    AxisTicks, BODE_LEGEND_BORDER, BodeAxes, PALETTE, PngBuffer, ReportError, bode_chart, draw_err,
    draw_legend, log_ticks, register_font,
};
use nalgebra::Complex;
use plotters::prelude::*;
use sim::frf::Frf;
use std::path::Path;

/// The PNG's size [px].
pub const FRF_PLOT_SIZE: (u32, u32) = (1500, 1300);

/// A model's response to draw beside the estimate: label and, per frequency of the estimate,
/// G[i][j] [m/V].
pub struct ModelCurve<'a> {
    /// Legend label.
    pub label: &'a str,
    /// One 2×2 response per point of the estimate.
    pub g: Vec<[[Complex<f64>; 2]; 2]>,
}

fn db_mm(g: Complex<f64>) -> f64 {
    20.0 * (g.norm() * 1e3).max(1e-12).log10()
}

/// Draws `frf` (and `models`) to `path` under `title`.
pub fn frf_plot(
    frf: &Frf,
    models: &[ModelCurve<'_>],
    title: &str,
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new(FRF_PLOT_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            title.to_string(),
            (20, 8),
            ("sans-serif", 22).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let f: Vec<f64> = frf.points.iter().map(|p| p.f_hz).collect();
        let (f0, f1) = match (f.first(), f.last()) {
            (Some(a), Some(b)) if b > a => (*a, *b),
            _ => {
                return Err(ReportError::Draw {
                    path: path.display().to_string(),
                    message: "the estimate has fewer than two frequencies".into(),
                });
            }
        };
        let x_ticks = log_ticks(f0, f1);
        let panels = body.split_evenly((4, 2));
        for (pi, area) in panels.iter().enumerate() {
            let (i, phase, j) = (pi / 4, (pi / 2) % 2 == 1, pi % 2);
            let est: Vec<(f64, f64, f64, bool)> = frf
                .points
                .iter()
                .filter_map(|p| {
                    let g = p.g[i][j]?;
                    let s = p.sigma[i][j].unwrap_or(0.0);
                    let ok = p.coherence[i] >= 0.9;
                    Some(if phase {
                        let d = (s / g.norm().max(1e-300)).min(1.0).asin().to_degrees();
                        (p.f_hz, g.arg().to_degrees(), d, ok)
                    } else {
                        let v = db_mm(g);
                        let lo = 20.0 * ((g.norm() - s).max(g.norm() * 1e-3) * 1e3).log10();
                        (p.f_hz, v, v - lo, ok)
                    })
                })
                .collect();
            let model_vals: Vec<Vec<(f64, f64)>> = models
                .iter()
                .map(|m| {
                    f.iter()
                        .zip(&m.g)
                        .map(|(f, g)| {
                            let g = g[i][j];
                            (
                                *f,
                                if phase {
                                    g.arg().to_degrees()
                                } else {
                                    db_mm(g)
                                },
                            )
                        })
                        .collect()
                })
                .collect();
            let (lo, hi) = if phase {
                (-180.0, 180.0)
            } else {
                let all = est
                    .iter()
                    .map(|e| e.1)
                    .chain(model_vals.iter().flatten().map(|v| v.1))
                    .filter(|v| v.is_finite());
                let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
                    (a.0.min(v), a.1.max(v))
                });
                if lo.is_finite() {
                    (lo.max(hi - 100.0) - 3.0, hi + 3.0)
                } else {
                    (-60.0, 0.0)
                }
            };
            let y_axis = AxisTicks::new(lo, hi, 5.0, 6);
            let caption = format!(
                "G{}{} (u{} to y{}) {}",
                i + 1,
                j + 1,
                j + 1,
                i + 1,
                if phase {
                    "phase [°]"
                } else {
                    "|G| [dB re 1 mm/V]"
                }
            );
            let axes = BodeAxes {
                f_hz: (f0, f1),
                x_ticks: &x_ticks,
                y: &y_axis,
                caption: Some((caption, 16)),
                x_desc: None,
                y_desc: None,
                compact: true,
            };
            let mut chart = bode_chart(area, &axes, path)?;
            for (m, vals) in models.iter().zip(&model_vals) {
                let color = PALETTE[1];
                chart
                    .draw_series(LineSeries::new(
                        vals.iter()
                            .filter(|v| v.1.is_finite())
                            .map(|v| (v.0, v.1.clamp(y_axis.lo, y_axis.hi))),
                        color.stroke_width(2),
                    ))
                    .map_err(&err)?
                    .label(m.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
            let band = |sign: f64| {
                est.iter()
                    .map(move |e| (e.0, (e.1 + sign * e.2).clamp(y_axis.lo, y_axis.hi)))
                    .collect::<Vec<_>>()
            };
            chart
                .draw_series(LineSeries::new(band(1.0), PALETTE[0].mix(0.35)))
                .map_err(&err)?;
            chart
                .draw_series(LineSeries::new(band(-1.0), PALETTE[0].mix(0.35)))
                .map_err(&err)?
                .label("estimate ± σ")
                .legend(|(x, y)| Circle::new((x + 10, y), 3, PALETTE[0].filled()));
            chart
                .draw_series(est.iter().map(|e| {
                    let c = if e.3 {
                        PALETTE[0].filled()
                    } else {
                        RGBColor(170, 170, 170).filled()
                    };
                    Circle::new((e.0, e.1.clamp(y_axis.lo, y_axis.hi)), 2, c)
                }))
                .map_err(&err)?;
            if pi == 0 {
                draw_legend(
                    &mut chart,
                    SeriesLabelPosition::LowerLeft,
                    13,
                    BODE_LEGEND_BORDER,
                    path,
                )?;
            }
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
