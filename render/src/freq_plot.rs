//! `rig design --freq`: the designed loop in frequency as a PNG, Bode style. Top: the singular
//! values of the output sensitivity S and the complementary sensitivity T [dB]; the modulus
//! margin is marked where σ_max(S) peaks. Bottom: the singular values of S·G, a disturbance at
//! the motor inputs [V] to the outputs [mm], in dB re 1 mm/V. Frequency on a log axis [Hz] up to
//! Nyquist. The title carries the modulus margin and each loop's gain, phase and delay margins.

use crate::report::{
    AxisTicks, BODE_LEGEND_BORDER, BodeAxes, PALETTE, PngBuffer, ReportError, bode_chart, db,
    draw_err, draw_legend, log_ticks, register_font,
};
use controller::freq::LoopAnalysis;
use plotters::prelude::*;
use std::path::Path;

/// The PNG's size [px].
pub const FREQ_PLOT_SIZE: (u32, u32) = (1400, 900);

/// One curve: legend label, values [dB], colour, dashed.
type Curve<'a> = (&'a str, &'a Vec<f64>, RGBColor, bool);

/// One margin line of the title: "loop 1: GM 6.1 dB at 80 Hz, PM 41° at 31 Hz, delay 3.6 ms".
pub fn margins_text(an: &LoopAnalysis) -> Vec<String> {
    let mut out = vec![format!(
        "modulus margin {:.3} (max σ(S) {:.1} dB at {:.1} Hz)",
        an.modulus_margin,
        -db(an.modulus_margin),
        an.modulus_margin_f_hz
    )];
    for (i, l) in an.loops.iter().enumerate() {
        let gm = match (l.gain_margin_db, l.phase_crossover_hz) {
            (Some(g), Some(f)) => format!("GM {g:.1} dB at {f:.1} Hz"),
            _ => "GM ∞ (no phase crossover)".into(),
        };
        let pm = match (l.phase_margin_deg, l.gain_crossover_hz) {
            (Some(p), Some(f)) => format!("PM {p:.1}° at {f:.1} Hz"),
            _ => "PM ∞ (no gain crossover)".into(),
        };
        let dm = l.delay_margin_s.map_or("delay margin -".into(), |d| {
            format!("delay margin {:.2} ms", d * 1e3)
        });
        out.push(format!("loop {} (others closed): {gm}, {pm}, {dm}", i + 1));
    }
    out
}

/// Draws the analysis to `path` under `title`.
pub fn frequency_plot(an: &LoopAnalysis, title: &str, path: &Path) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new(FREQ_PLOT_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let lines = margins_text(an);
        let head = 34 + 22 * lines.len() as u32;
        let (top, body) = root.split_vertically(head);
        top.draw(&Text::new(
            title.to_string(),
            (20, 8),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        for (k, l) in lines.iter().enumerate() {
            top.draw(&Text::new(
                l.clone(),
                (20, 36 + 22 * k as i32),
                ("sans-serif", 18).into_font().color(&RGBColor(60, 60, 60)),
            ))
            .map_err(&err)?;
        }
        let (f0, f1) = match (an.f_hz.first(), an.f_hz.last()) {
            (Some(a), Some(b)) if b > a => (*a, *b),
            _ => {
                return Err(ReportError::Draw {
                    path: path.display().to_string(),
                    message: "the frequency grid has fewer than two points".into(),
                });
            }
        };
        let x_ticks = log_ticks(f0, f1);
        let panels = body.split_evenly((2, 1));
        let sv = |r: &controller::freq::TransferResponse| -> (Vec<f64>, Vec<f64>) {
            r.singular_values()
                .iter()
                .map(|s| {
                    (
                        db(s.first().copied().unwrap_or(0.0)),
                        db(s.last().copied().unwrap_or(0.0)),
                    )
                })
                .unzip()
        };
        let (s_max, s_min) = sv(&an.sensitivity);
        let (t_max, t_min) = sv(&an.complementary);
        let (g_max, g_min) = sv(&an.disturbance_to_output);
        let groups: [(&str, Vec<Curve<'_>>); 2] = [
            (
                "S and T [dB]",
                vec![
                    ("σmax(S)", &s_max, PALETTE[0], false),
                    ("σmin(S)", &s_min, PALETTE[0], true),
                    ("σmax(T)", &t_max, PALETTE[1], false),
                    ("σmin(T)", &t_min, PALETTE[1], true),
                ],
            ),
            (
                "S·G: motor input [V] to y [mm], dB re 1 mm/V",
                vec![
                    ("σmax(SG)", &g_max, PALETTE[2], false),
                    ("σmin(SG)", &g_min, PALETTE[2], true),
                ],
            ),
        ];
        for (area, (y_desc, series)) in panels.iter().zip(groups.iter()) {
            let all: Vec<f64> = series
                .iter()
                .flat_map(|(_, v, _, _)| v.iter().copied())
                .filter(|v| v.is_finite())
                .collect();
            let lo = all
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min)
                .max(-120.0);
            let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let y_axis = AxisTicks::new(lo.min(hi), hi.max(lo), 6.0, 8);
            let axes = BodeAxes {
                f_hz: (f0, f1),
                x_ticks: &x_ticks,
                y: &y_axis,
                caption: None,
                x_desc: Some("frequency [Hz]"),
                y_desc: Some(y_desc),
                compact: false,
            };
            let mut chart = bode_chart(area, &axes, path)?;
            for (label, values, color, dashed) in series {
                let pts: Vec<(f64, f64)> = an
                    .f_hz
                    .iter()
                    .zip(values.iter())
                    .filter(|(_, v)| v.is_finite())
                    .map(|(f, v)| (*f, v.clamp(y_axis.lo, y_axis.hi)))
                    .collect();
                let style = color.stroke_width(if *dashed { 1 } else { 2 });
                let drawn = if *dashed {
                    chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))
                } else {
                    chart.draw_series(LineSeries::new(pts, style))
                };
                drawn
                    .map_err(&err)?
                    .label(*label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], *color));
            }
            if y_desc.starts_with("S and T") {
                // The modulus margin: the peak of σmax(S).
                let peak_db = -db(an.modulus_margin);
                let f = an.modulus_margin_f_hz;
                chart
                    .draw_series(std::iter::once(Circle::new(
                        (f, peak_db.clamp(y_axis.lo, y_axis.hi)),
                        6,
                        PALETTE[3].filled(),
                    )))
                    .map_err(&err)?
                    .label(format!("max σ(S) = 1/{:.3}", an.modulus_margin))
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, PALETTE[3].filled()));
            }
            draw_legend(
                &mut chart,
                SeriesLabelPosition::UpperLeft,
                15,
                BODE_LEGEND_BORDER,
                path,
            )?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}

/// One curve of [`water_bed_plot`]: legend label, |S| per frequency [dB], colour (an index into
/// [`PALETTE`]) and dashed.
#[derive(Clone, Debug)]
pub struct SensitivityCurve {
    /// The legend.
    pub label: String,
    /// |S| at each frequency [dB].
    pub db: Vec<f64>,
    /// An index into [`PALETTE`].
    pub color: usize,
    /// Dashed (a design without its internal model).
    pub dashed: bool,
}

/// The water bed (docs/rejection.md): per panel (one per output), the sensitivity curves of
/// several designs over `f_hz` [Hz] on a log axis, the benchmark's 6 dB line dotted, and the
/// tones `tones_hz` marked by vertical dotted lines; the y axis from −60 dB (deeper notches are
/// clipped there) to the highest peak.
pub fn water_bed_plot(
    title: &str,
    f_hz: &[f64],
    panels: &[(String, Vec<SensitivityCurve>)],
    tones_hz: &[f64],
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let n = panels.len().max(1) as u32;
    let mut png = PngBuffer::new((1400, 520 * n + 50));
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(50);
        top.draw(&Text::new(
            title.to_string(),
            (20, 12),
            ("sans-serif", 22).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let f0 = f_hz.iter().copied().fold(f64::INFINITY, f64::min);
        let f1 = f_hz.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !(f0 > 0.0 && f1 > f0) {
            return Err(ReportError::Draw {
                path: path.display().to_string(),
                message: "the frequency grid needs two positive frequencies".into(),
            });
        }
        let x_ticks = log_ticks(f0, f1);
        const FLOOR_DB: f64 = -60.0;
        let hi = panels
            .iter()
            .flat_map(|(_, c)| c.iter().flat_map(|c| c.db.iter().copied()))
            .filter(|v| v.is_finite())
            .fold(6.0f64, f64::max);
        let y_axis = AxisTicks::new(FLOOR_DB, hi + 2.0, 0.0, 8);
        let grey = RGBColor(110, 110, 110);
        for ((caption, curves), area) in panels.iter().zip(body.split_evenly((n as usize, 1))) {
            let axes = BodeAxes {
                f_hz: (f0, f1),
                x_ticks: &x_ticks,
                y: &y_axis,
                caption: Some((caption.clone(), 19)),
                x_desc: Some("frequency [Hz]"),
                y_desc: Some("|S| [dB]"),
                compact: false,
            };
            let mut chart = bode_chart(&area, &axes, path)?;
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(f0, 6.0), (f1, 6.0)],
                    3,
                    5,
                    grey.stroke_width(2),
                ))
                .map_err(&err)?
                .label("6 dB: the benchmark's largest amplification")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
            for t in tones_hz {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(*t, y_axis.lo), (*t, y_axis.hi)],
                        2,
                        4,
                        grey.stroke_width(1),
                    ))
                    .map_err(&err)?;
            }
            for c in curves {
                let color = PALETTE[c.color % PALETTE.len()];
                let pts: Vec<(f64, f64)> = f_hz
                    .iter()
                    .zip(&c.db)
                    .filter(|(_, v)| v.is_finite())
                    .map(|(f, v)| (*f, v.clamp(y_axis.lo, y_axis.hi)))
                    .collect();
                let style = color.stroke_width(2);
                let drawn = if c.dashed {
                    chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))
                } else {
                    chart.draw_series(LineSeries::new(pts, style))
                };
                drawn
                    .map_err(&err)?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
            draw_legend(
                &mut chart,
                SeriesLabelPosition::LowerRight,
                15,
                BODE_LEGEND_BORDER,
                path,
            )?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
