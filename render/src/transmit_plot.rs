//! `rig transmissibility`: the suppression ratio against the wheels' frequency as a PNG. Two
//! panels, M1 over M2; frequency on a log axis [Hz], the ratio (open-loop over controlled
//! amplitude) in dB. One colour per law: measured as markers and lines (a filled circle below
//! saturation, an open one where more than 1 % of the window's ticks sat at a rail), predicted by
//! the fixed design (`sim::transmissibility`, `controller::freq`) as a dashed line. The open loop
//! is the 0 dB line by definition.

use crate::report::{
    AxisTicks, BODE_LEGEND_BORDER, BodeAxes, PALETTE, PngBuffer, ReportError, bode_chart, db,
    draw_err, draw_legend, log_ticks, register_font,
};
use plotters::prelude::*;
use sim::transmissibility::{TransmitLaw, TransmitResult};
use std::path::Path;

/// The PNG's size [px].
pub const TRANSMIT_PLOT_SIZE: (u32, u32) = (1400, 1000);

/// Saturation above which a measured point is drawn open (fraction of the window's ticks).
pub const SATURATED_FRACTION: f64 = 0.01;

fn law_label(law: TransmitLaw) -> &'static str {
    match law {
        TransmitLaw::OpenLoop => "open loop (0 V)",
        TransmitLaw::Pid => "PID",
        TransmitLaw::SelfTuning => "self-tuning",
        TransmitLaw::FixedRst => "fixed RST at θ(0)",
    }
}

fn law_color(law: TransmitLaw) -> RGBColor {
    match law {
        TransmitLaw::OpenLoop => RGBColor(90, 90, 90),
        TransmitLaw::Pid => PALETTE[0],
        TransmitLaw::SelfTuning => PALETTE[1],
        TransmitLaw::FixedRst => PALETTE[2],
    }
}

/// Draws `res` to `path` under `title`.
pub fn transmissibility_plot(
    res: &TransmitResult,
    title: &str,
    path: &Path,
) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let fail = |message: &str| ReportError::Draw {
        path: path.display().to_string(),
        message: message.into(),
    };
    let mut png = PngBuffer::new(TRANSMIT_PLOT_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(64);
        top.draw(&Text::new(
            title.to_string(),
            (20, 8),
            ("sans-serif", 24).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        top.draw(&Text::new(
        "solid + markers: measured (open marker: > 1 % of ticks at the ±rail); dashed: predicted \
         by the fixed design, |Y_ol| / |S·Y_ol|"
            .to_string(),
        (20, 38),
        ("sans-serif", 17).into_font().color(&RGBColor(60, 60, 60)),
    ))
    .map_err(&err)?;
        let mut fs: Vec<f64> = res.points.iter().map(|p| p.f_hz).collect();
        fs.sort_by(f64::total_cmp);
        fs.dedup();
        let (f0, f1) = match (fs.first(), fs.last()) {
            (Some(a), Some(b)) if *a > 0.0 && b.is_finite() => (*a, *b),
            _ => return Err(fail("no positive frequency")),
        };
        // A little room either side on the log axis (more around a single frequency).
        let pad = if f1 > f0 { 1.08 } else { 1.5 };
        let (f0, f1) = (f0 / pad, f1 * pad);
        let x_ticks = log_ticks(f0, f1);
        let panels = body.split_evenly((2, 1));
        for (mass, area) in panels.iter().enumerate() {
            let vals: Vec<f64> = res
                .points
                .iter()
                .filter(|p| p.mass == mass)
                .flat_map(|p| [p.ratio, p.predicted_ratio])
                .flatten()
                .filter(|v| *v > 0.0 && v.is_finite())
                .map(db)
                .collect();
            let lo = vals.iter().copied().fold(0.0f64, f64::min).max(-60.0);
            let hi = vals.iter().copied().fold(0.0f64, f64::max).min(100.0);
            let y_axis = AxisTicks::new(lo - 2.0, hi + 2.0, 10.0, 10);
            let axes = BodeAxes {
                f_hz: (f0, f1),
                x_ticks: &x_ticks,
                y: &y_axis,
                caption: Some((
                    format!("M{}: suppression ratio y_open / y_controlled", mass + 1),
                    19,
                )),
                x_desc: Some("wheel frequency [Hz]"),
                y_desc: Some("ratio [dB]"),
                compact: false,
            };
            let mut chart = bode_chart(area, &axes, path)?;
            let clamp = |v: f64| db(v).clamp(y_axis.lo, y_axis.hi);
            for &law in &res.laws {
                let color = law_color(law);
                let pts: Vec<_> = res
                    .points
                    .iter()
                    .filter(|p| p.mass == mass && p.law == law)
                    .collect();
                let measured: Vec<(f64, f64)> = pts
                    .iter()
                    .filter_map(|p| p.ratio.map(|r| (p.f_hz, clamp(r))))
                    .collect();
                let width = if law == TransmitLaw::OpenLoop { 1 } else { 2 };
                chart
                    .draw_series(LineSeries::new(measured, color.stroke_width(width)))
                    .map_err(&err)?
                    .label(law_label(law))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
                if law == TransmitLaw::OpenLoop {
                    continue;
                }
                chart
                    .draw_series(pts.iter().filter_map(|p| {
                        let r = p.ratio?;
                        let style = if p.saturation_fraction > SATURATED_FRACTION {
                            color.stroke_width(2)
                        } else {
                            color.filled()
                        };
                        Some(Circle::new((p.f_hz, clamp(r)), 5, style))
                    }))
                    .map_err(&err)?;
                let predicted: Vec<(f64, f64)> = pts
                    .iter()
                    .filter_map(|p| p.predicted_ratio.map(|r| (p.f_hz, clamp(r))))
                    .collect();
                if !predicted.is_empty() {
                    chart
                        .draw_series(DashedLineSeries::new(
                            predicted,
                            8,
                            5,
                            color.stroke_width(2),
                        ))
                        .map_err(&err)?
                        .label(format!("{} (predicted)", law_label(law)))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 8, y)], color.stroke_width(2))
                        });
                }
            }
            draw_legend(
                &mut chart,
                SeriesLabelPosition::UpperRight,
                15,
                BODE_LEGEND_BORDER,
                path,
            )?;
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
