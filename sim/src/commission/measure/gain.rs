//! The static gain against the springs: settled (V, mm) points, every one approached from
//! below, and the line through them ([`fit_line`], [`GainResult`]), with its findings.

use super::{STILL_GAIN_COUNTS, STILL_REST_COUNTS, mean};
use crate::commission::driver::{Driver, Guard, Settled, Tick, other, tripped_text, volts_on};
use crate::commission::finding::{Finding, Severity, axis_name};
use crate::commission::plan::Plan;
use crate::commission::{During, Result};
use controller::io::AXES;

/// Voltage ramps of the static-gain steps (less overshoot, shorter settling) [s].
const RAMP_S: f64 = 0.25;
/// The static-gain voltages, as fractions of the jog voltage.
pub(in crate::commission) const GAIN_FRACTIONS: [f64; 2] = [0.5, 1.0];

/// A straight line `y = slope·x + intercept` fitted by least squares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    /// Slope.
    pub slope: f64,
    /// Value at x = 0.
    pub intercept: f64,
    /// RMS of the residuals.
    pub rms_residual: f64,
}

/// Least-squares line through `points` (x, y). `None` with fewer than two distinct x.
pub fn fit_line(points: &[(f64, f64)]) -> Option<LineFit> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 1e-12 * n || !sxx.is_finite() {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss: f64 = points
        .iter()
        .map(|p| (p.1 - slope * p.0 - intercept).powi(2))
        .sum();
    Some(LineFit {
        slope,
        intercept,
        rms_residual: (ss / n).sqrt(),
    })
}

/// One settled static-gain point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GainPoint {
    /// The voltage the rig applied, averaged [V].
    pub volts: f64,
    /// The driven axis's position, encoder sign applied [mm].
    pub driven_mm: f64,
    /// The other axis's position, raw encoder direction [mm].
    pub other_raw_mm: f64,
    /// Change of the driven axis between the two halves of the averaging window [counts].
    pub drift_counts: f64,
}

impl GainPoint {
    /// The point from the averaging window `w` of `axis`.
    fn of(w: &[Tick], axis: usize, sign: f64, plan: &Plan) -> Self {
        let col = |i: usize| w.iter().map(|t| t.counts[i]).collect::<Vec<_>>();
        let driven = col(axis);
        let half = driven.len() / 2;
        let drift = if half > 0 {
            mean(&driven[half..]) - mean(&driven[..half])
        } else {
            0.0
        };
        GainPoint {
            volts: mean(&w.iter().map(|t| t.applied_v[axis]).collect::<Vec<_>>()),
            driven_mm: sign * plan.mm(mean(&driven)),
            other_raw_mm: plan.mm(mean(&col(other(axis)))),
            drift_counts: sign * drift,
        }
    }
}

/// The static gain of one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct GainResult {
    /// The points, 0 V first.
    pub points: Vec<GainPoint>,
    /// The line through the driven axis's points [mm/V, mm].
    pub fit: LineFit,
    /// The slope between the two highest voltages only [mm/V] (approached from below, so a
    /// friction offset cancels).
    pub incremental_mm_per_v: Option<f64>,
    /// The other axis's slope, raw encoder direction [mm/V].
    pub other_raw_mm_per_v: Option<f64>,
}

/// Fits the driven and the other axis's lines through `points`.
pub fn gain_result(points: Vec<GainPoint>) -> Option<GainResult> {
    let xy = |f: fn(&GainPoint) -> f64| points.iter().map(|p| (p.volts, f(p))).collect::<Vec<_>>();
    let fit = fit_line(&xy(|p| p.driven_mm))?;
    let other_raw_mm_per_v = fit_line(&xy(|p| p.other_raw_mm)).map(|f| f.slope);
    let incremental_mm_per_v = match points.as_slice() {
        [.., a, b] if a.volts.abs() > 1e-9 && (b.volts - a.volts).abs() > 1e-9 => {
            Some((b.driven_mm - a.driven_mm) / (b.volts - a.volts))
        }
        _ => None,
    };
    Some(GainResult {
        points,
        fit,
        incremental_mm_per_v,
        other_raw_mm_per_v,
    })
}

/// The static gain's 0 V point, approached from below: a ramp to −jog_v, half a settle there, a
/// ramp back to 0 V and a settle until still. Friction leaves a mass short of its spring
/// equilibrium by up to Fc/K on the side it came from; approached from below like the points
/// above it, every point carries the same offset and the line's slope is the springs' alone.
fn approach_zero_from_below(
    d: &mut Driver,
    axis: usize,
    guard: &Guard,
    notes: &mut Vec<Finding>,
) -> Result<Vec<Tick>> {
    let plan = d.plan;
    let below = volts_on(axis, -plan.jog_v);
    let at = || format!("static gain: approach from {:+.2} V", -plan.jog_v);
    let down = d
        .ramp([0.0; AXES], below, d.n(RAMP_S), Some(guard))
        .during_with(at)?;
    let tripped = match down.tripped {
        None => {
            d.hold(below, d.n(0.5 * plan.settle_s), Some(guard))
                .during_with(at)?
                .tripped
        }
        t => t,
    };
    match tripped {
        None => {
            d.ramp(below, [0.0; AXES], d.n(RAMP_S), None)
                .during_with(at)?;
        }
        Some(a) => notes.push(Finding::new(
            Severity::Warning,
            format!(
                "{}: the approach from {:+.2} V stopped early: {}",
                axis_name(axis),
                -plan.jog_v,
                tripped_text(plan, a)
            ),
        )),
    }
    let zero = d
        .settle([0.0; AXES], axis, STILL_REST_COUNTS, None)
        .during_with(at)?;
    Ok(zero.window)
}

/// The 0 V point ([`approach_zero_from_below`]), then ramps up to each of [`GAIN_FRACTIONS`] ×
/// the jog voltage, holds it for the settle and on until still, averages the last window; then
/// back to 0 V and a settle.
pub(super) fn static_gain(
    d: &mut Driver,
    axis: usize,
    sign: f64,
    rest_noise_counts: f64,
    say: &mut dyn FnMut(&str),
) -> Result<(Option<GainResult>, Vec<Finding>)> {
    let plan = d.plan;
    let name = axis_name(axis);
    let n_avg = d.n_avg();
    let mut notes = Vec::new();
    let guard = d.guard();
    let zero = approach_zero_from_below(d, axis, &guard, &mut notes)?;
    let p0 = GainPoint::of(&zero, axis, sign, plan);
    say(&format!(
        "  static: {:+.3} V -> {:+.3} mm (M{} {:+.3} mm), approached from {:+.2} V",
        p0.volts,
        p0.driven_mm,
        other(axis) + 1,
        p0.other_raw_mm,
        -plan.jog_v
    ));
    let mut points = vec![p0];
    let mut v_prev = 0.0;
    let mut tripped = false;
    for frac in GAIN_FRACTIONS {
        let v = frac * plan.jog_v;
        let at = || format!("static gain at {v:+.2} V");
        let up = d
            .ramp(
                volts_on(axis, v_prev),
                volts_on(axis, v),
                d.n(RAMP_S),
                Some(&guard),
            )
            .during_with(at)?;
        let settled = match up.tripped {
            None => d
                .settle(volts_on(axis, v), axis, STILL_GAIN_COUNTS, Some(&guard))
                .during_with(at)?,
            Some(a) => Settled::tripped(a),
        };
        if let Some(a) = settled.tripped {
            notes.push(Finding::new(
                Severity::Warning,
                format!(
                    "{name}: the {v:+.2} V gain step was dropped: {}. Lower --jog-v or raise \
                     --max-travel-mm",
                    tripped_text(plan, a)
                ),
            ));
            tripped = true;
            break;
        }
        let p = GainPoint::of(&settled.window, axis, sign, plan);
        say(&format!(
            "  static: {:+.3} V -> {:+.3} mm (M{} {:+.3} mm)",
            p.volts,
            p.driven_mm,
            other(axis) + 1,
            p.other_raw_mm
        ));
        // A rig that shakes at rest (already reported) drifts by its shaking, not by settling.
        if p.drift_counts.abs() > 1.5 + 0.5 * rest_noise_counts {
            notes.push(Finding::new(
                Severity::Warning,
                format!(
                    "{name} had not settled at {:+.2} V after {:.1} s: it drifted {:+.3} mm \
                     within the last {:.2} s. Raise --settle-s",
                    p.volts,
                    plan.settle_s + settled.extra_s,
                    plan.mm(p.drift_counts),
                    n_avg as f64 * d.dt_s()
                ),
            ));
        }
        points.push(p);
        v_prev = v;
    }
    if !tripped {
        d.ramp(volts_on(axis, v_prev), [0.0; AXES], d.n(RAMP_S), None)
            .during("ramp back to 0 V")?;
    }
    d.hold([0.0; AXES], d.n(plan.settle_s), None)
        .during("0 V settle after the static gain")?;
    let Some(g) = gain_result(points) else {
        notes.push(Finding::new(
            Severity::Warning,
            format!("{name}: too few settled points for a static gain"),
        ));
        return Ok((None, notes));
    };
    notes.extend(gain_findings(axis, &g, plan));
    say(&format!(
        "  static gain {:.3} mm/V (line through {} points, residual {:.3} mm)",
        g.fit.slope,
        g.points.len(),
        g.fit.rms_residual
    ));
    Ok((Some(g), notes))
}

/// Linearity of the gain fit.
fn gain_findings(axis: usize, g: &GainResult, plan: &Plan) -> Vec<Finding> {
    let mut f = Vec::new();
    let span_mm = (g.fit.slope * plan.jog_v).abs();
    let count_mm = plan.mm(1.0);
    if g.fit.rms_residual > (3.0 * count_mm).max(0.05 * span_mm) {
        f.push(Finding::new(
            Severity::Warning,
            format!(
                "{}: the static points are {:.3} mm (RMS) off a straight line over a {:.2} mm \
                 span: friction, a dead band or a nonlinear spring",
                axis_name(axis),
                g.fit.rms_residual,
                span_mm
            ),
        ));
    }
    if let Some(inc) = g.incremental_mm_per_v
        && (inc - g.fit.slope).abs() > 0.1 * g.fit.slope.abs()
    {
        f.push(Finding::new(
            Severity::Note,
            format!(
                "{}: the slope between the two non-zero voltages is {inc:.3} mm/V against the \
                 line's {:.3}: the 0 V point is off the line (friction holds the rest position)",
                axis_name(axis),
                g.fit.slope
            ),
        ));
    }
    f
}

#[cfg(test)]
mod tests {
    use crate::commission::driver::other;
    use crate::commission::tests::{LSB, M_PER_COUNT, SpringRig, paper_compliance, plan, run};

    #[test]
    fn without_a_dead_band_the_line_through_zero_is_the_compliance() {
        let c = paper_compliance();
        let mut rig = SpringRig::new(c, [0.0, 0.0]);
        let (r, _) = run(&mut rig, &plan());
        let reports = r.unwrap();
        let quantum_mm = M_PER_COUNT * 1e3;
        for r in &reports {
            let g = r.gain.as_ref().unwrap();
            let truth = c[r.axis][r.axis];
            assert!(
                (g.fit.slope - truth).abs() < 0.02 * truth,
                "axis {}: {} mm/V, true {truth}",
                r.axis,
                g.fit.slope
            );
            assert!(g.fit.rms_residual < quantum_mm, "{:?}", g.fit);
            let cross = g.other_raw_mm_per_v.unwrap();
            let truth = c[other(r.axis)][r.axis];
            assert!(
                (cross - truth).abs() < 0.03 * truth,
                "cross {cross} vs {truth}"
            );
            // Without friction the first DAC step moves it (within the lag, the second).
            assert!(r.dead_band.mean_v().unwrap() <= 2.0 * LSB + 1e-9);
            assert!(r.findings.is_empty(), "{:?}", r.findings);
        }
    }
}
