//! The axes of a frequency-response panel, Bode style: frequency on a logarithmic axis labelled
//! at its decades ([`log_ticks`], [`log_label`]), a linear y axis on round ticks ([`AxisTicks`]),
//! and the mesh (the legend box is [`super::draw_legend`]'s, with [`BODE_LEGEND_BORDER`]). `rig frf`, `rig design --freq` and `rig transmissibility` draw
//! their panels on it, so the three look alike and a change of style is made once.

use super::{AxisTicks, ReportError, Ticked, draw_err, linear_axis, log_axis, log_label};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// The Bode panels' legend border.
pub(crate) const BODE_LEGEND_BORDER: RGBAColor = RGBAColor(0, 0, 0, 0.3);

/// A panel's chart: log frequency [Hz] against a linear y.
type BodeChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<Ticked<LogCoord<f64>>, Ticked<RangedCoordf64>>>;

/// 20·log10(v) [dB], with v floored at 10⁻¹² (−240 dB) so that 0 stays finite.
pub(crate) fn db(v: f64) -> f64 {
    20.0 * v.max(1e-12).log10()
}

/// How a panel is laid out and labelled.
pub(crate) struct BodeAxes<'s> {
    /// The frequency range [Hz] (0 < lo < hi).
    pub f_hz: (f64, f64),
    /// The frequency ticks ([`log_ticks`] of the range).
    pub x_ticks: &'s [f64],
    /// The y axis: range, ticks and labels.
    pub y: &'s AxisTicks,
    /// A caption above the panel and its font size [px].
    pub caption: Option<(String, u32)>,
    /// The x axis' description (`frequency [Hz]`), if any.
    pub x_desc: Option<&'s str>,
    /// The y axis' description, if any.
    pub y_desc: Option<&'s str>,
    /// Small panels (a 4×2 grid): thinner margins and label areas, 13 px labels; otherwise
    /// 15 px labels and 17 px axis descriptions.
    pub compact: bool,
}

/// Builds the panel's chart on `area` and draws its mesh; `path` names the PNG in errors.
pub(crate) fn bode_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    axes: &BodeAxes<'_>,
    path: &Path,
) -> Result<BodeChart<'a, 'b>, ReportError> {
    let err = draw_err(path);
    let (margin, x_area, y_area, label_px) = if axes.compact {
        (8, 30, 60, 13)
    } else {
        (14, 44, 70, 15)
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(margin)
        .x_label_area_size(x_area)
        .y_label_area_size(y_area);
    if let Some((text, px)) = &axes.caption {
        builder.caption(text, ("sans-serif", *px));
    }
    let (f0, f1) = axes.f_hz;
    let mut chart = builder
        .build_cartesian_2d(
            log_axis(f0, f1, axes.x_ticks),
            linear_axis(axes.y.lo, axes.y.hi, &axes.y.ticks),
        )
        .map_err(&err)?;
    let y = axes.y;
    let y_label = |v: &f64| y.label(*v);
    let x_label = |v: &f64| log_label(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .label_style(("sans-serif", label_px))
        .axis_desc_style(("sans-serif", 17));
    if let Some(d) = axes.x_desc {
        mesh.x_desc(d);
    }
    if let Some(d) = axes.y_desc {
        mesh.y_desc(d);
    }
    mesh.draw().map_err(&err)?;
    Ok(chart)
}
