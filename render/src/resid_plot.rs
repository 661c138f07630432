//! `rig identify`'s residual plot, like MATLAB's `resid`: for each output, the auto-correlation
//! of the one-step-ahead residuals r_εε(τ), τ = 1…25, and the cross-correlation with each input
//! r_εu(τ), τ = −25…25, as stems, with the 99 % band ±2.576/√N (red). Panel titles say pass or
//! FAIL by the rule of `sim::identify::resid`.

use crate::report::{PALETTE, PngBuffer, ReportError, draw_err, register_font};
use plotters::prelude::*;
use sim::identify::resid::{MAX_LAG, ResidualTest};
use std::path::Path;

/// The PNG's size [px].
pub const RESID_PLOT_SIZE: (u32, u32) = (1500, 800);

/// Draws `test` to `path` under `title`.
pub fn resid_plot(test: &ResidualTest, path: &Path, title: &str) -> Result<(), ReportError> {
    register_font();
    let err = draw_err(path);
    let mut png = PngBuffer::new(RESID_PLOT_SIZE);
    {
        let root = png.area();
        root.fill(&WHITE).map_err(&err)?;
        let (top, body) = root.split_vertically(40);
        top.draw(&Text::new(
            format!(
                "{title} (N = {}, 99 % band ±{:.4})",
                test.samples, test.band
            ),
            (20, 8),
            ("sans-serif", 22).into_font().color(&BLACK),
        ))
        .map_err(&err)?;
        let panels = body.split_evenly((2, 3));
        let m = MAX_LAG as i32;
        for i in 0..2 {
            for c in 0..3 {
                let area = &panels[i * 3 + c];
                let (caption, lags, values, ok): (String, Vec<i32>, &Vec<f64>, bool) = if c == 0 {
                    (
                        format!(
                            "y{}: auto-correlation of ε{} ({})",
                            i + 1,
                            i + 1,
                            if test.auto_passes(i) { "pass" } else { "FAIL" }
                        ),
                        (1..=m).collect(),
                        &test.auto[i],
                        test.auto_passes(i),
                    )
                } else {
                    let j = c - 1;
                    let ok = test.cross_outside[i][j]
                        <= sim::identify::resid::allowed_outside(MAX_LAG + 1);
                    (
                        format!(
                            "y{}: cross-correlation ε{} with u{} ({} at τ ≥ 0)",
                            i + 1,
                            i + 1,
                            j + 1,
                            if ok { "pass" } else { "FAIL" }
                        ),
                        (-m..=m).collect(),
                        &test.cross[i][j],
                        ok,
                    )
                };
                let hi = values
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(test.band * 1.5, |a, v| a.max(v.abs()))
                    .min(1.0)
                    * 1.1;
                let x0 = *lags.first().unwrap_or(&0) as f64 - 0.5;
                let x1 = *lags.last().unwrap_or(&1) as f64 + 0.5;
                let mut chart = ChartBuilder::on(area)
                    .margin(10)
                    .caption(
                        caption,
                        ("sans-serif", 17)
                            .into_font()
                            .color(if ok { &BLACK } else { &PALETTE[1] }),
                    )
                    .x_label_area_size(36)
                    .y_label_area_size(56)
                    .build_cartesian_2d(x0..x1, -hi..hi)
                    .map_err(&err)?;
                chart
                    .configure_mesh()
                    .x_desc("lag τ [samples]")
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14))
                    .draw()
                    .map_err(&err)?;
                for b in [test.band, -test.band] {
                    chart
                        .draw_series(LineSeries::new(
                            [(x0, b), (x1, b)],
                            PALETTE[1].stroke_width(2),
                        ))
                        .map_err(&err)?;
                }
                chart
                    .draw_series(lags.iter().zip(values.iter()).map(|(t, r)| {
                        let color = if r.abs() > test.band {
                            PALETTE[1]
                        } else {
                            PALETTE[0]
                        };
                        PathElement::new(
                            vec![(*t as f64, 0.0), (*t as f64, r.clamp(-hi, hi))],
                            color.stroke_width(3),
                        )
                    }))
                    .map_err(&err)?;
            }
        }
        root.present().map_err(&err)?;
    }
    png.save(path)
}
