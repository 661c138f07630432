//! The legend box every report figure draws: the series labelled so far, in sans-serif text on a
//! translucent white box (85 % white) with a thin border. One function for the run figures, the
//! sweep plots, the Bode panels, the adaptation and the timing plots, so a change of the legend's
//! look is made once.

use super::{ReportError, draw_err};
use plotters::coord::CoordTranslate;
use plotters::prelude::*;
use std::path::Path;

/// The run figures' and sweep plots' legend border (a light grey).
pub(crate) const LEGEND_BORDER: RGBColor = RGBColor(180, 180, 180);

/// Draws the legend of the series labelled so far on `chart` at `position`, in `font_px` text,
/// with `border` around it; errors name `path`.
pub(crate) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_px: u32,
    border: impl Into<ShapeStyle>,
    path: &Path,
) -> Result<(), ReportError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(border)
        .label_font(("sans-serif", font_px))
        .position(position)
        .draw()
        .map_err(draw_err(path))
}
