//! The procedure, axis by axis ([`run_procedure`]): the jogs and the direction verdict
//! ([`jog`]), the dead band ([`dead_band`]) and the static gain ([`gain`]), each with what its
//! figures mean for the person at the rig, gathered in an [`AxisReport`].

mod dead_band;
mod gain;
mod jog;

pub(super) use dead_band::DEAD_BAND_HOLD_S;
pub use dead_band::DeadBand;
pub(super) use gain::GAIN_FRACTIONS;
pub use gain::GainResult;
pub use jog::{Direction, direction};

use super::driver::{Driver, MAX_EXTRA_SETTLE_S, column};
use super::finding::{Finding, Severity, axis_name};
use super::plan::Plan;
use crate::commission::{During, Result, refused};
use controller::io::{AXES, RigIo};
use dead_band::{dead_band, dead_band_findings};
use gain::static_gain;
use jog::{direction_findings, jog};

/// An axis moved when its encoder changed by at least this many counts.
pub const MOVE_COUNTS: f64 = 2.0;
/// At rest before a dead-band search: the encoder spread over an averaging window [counts].
const STILL_REST_COUNTS: f64 = 1.0;
/// Settled at a static-gain voltage: the spread over the averaging window [counts].
const STILL_GAIN_COUNTS: f64 = 2.0;

pub use super::rest::RestBand;
use super::rest::mean;

/// Everything measured on one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisReport {
    /// The axis (0 = M1).
    pub axis: usize,
    /// The jogs' verdict.
    pub direction: Direction,
    /// +1, or −1 when +V moved the raw counts down.
    pub encoder_sign: i32,
    /// Largest displacement during the +V and −V jogs, raw encoder direction [mm].
    pub jog_mm: [f64; 2],
    /// The dead band, when measured.
    pub dead_band: DeadBand,
    /// The static gain, when measured.
    pub gain: Option<GainResult>,
    /// Lowest and highest position seen relative to the start, encoder sign applied [mm].
    pub travel_mm: [f64; 2],
    /// Peak-to-peak at 0 V before the dead-band search [counts].
    pub rest_noise_counts: f64,
    /// What was found.
    pub findings: Vec<Finding>,
}

/// The whole procedure on `io`: each axis of `plan` in turn. `say` gets progress lines; `cancel`
/// is polled every tick.
pub fn run_procedure(
    io: &mut dyn RigIo,
    plan: &Plan,
    cancel: &dyn Fn() -> bool,
    say: &mut dyn FnMut(&str),
) -> Result<Vec<AxisReport>> {
    let mut d = Driver::start(io, plan, cancel)?;
    let mut reports = Vec::new();
    for &axis in &plan.axes {
        let r = commission_axis(&mut d, axis, say).during_with(|| axis_name(axis))?;
        reports.push(r);
    }
    Ok(reports)
}

/// One axis: the jogs, then (if it moved) the dead band and the static gain.
fn commission_axis(d: &mut Driver, axis: usize, say: &mut dyn FnMut(&str)) -> Result<AxisReport> {
    let plan = d.plan;
    say(&format!("{}:", axis_name(axis)));
    d.reset_seen();
    let start = d.last.counts[axis];
    let jog = jog(d, axis, say)?;
    let verdict = direction(jog.plus, jog.minus, MOVE_COUNTS);
    let mut findings = jog.findings.clone();
    let verdict_findings = direction_findings(axis, verdict, &jog, plan);
    // Said at once: a later stop must not hide a backwards or dead axis.
    for f in &verdict_findings {
        say(&format!("  {}: {}", f.severity.label(), f.text));
    }
    findings.extend(verdict_findings);
    let sign = match verdict {
        Direction::Reversed => -1.0,
        Direction::Inconsistent if jog.minus.abs() > jog.plus.abs() => -jog.minus.signum(),
        Direction::Inconsistent => jog.plus.signum(),
        _ => 1.0,
    };
    let mut report = AxisReport {
        axis,
        direction: verdict,
        encoder_sign: if sign < 0.0 { -1 } else { 1 },
        jog_mm: [plan.mm(jog.plus), plan.mm(jog.minus)],
        dead_band: DeadBand::default(),
        gain: None,
        travel_mm: [0.0; 2],
        rest_noise_counts: 0.0,
        findings,
    };
    if verdict != Direction::NoMotion {
        let rest = d
            .still_after([0.0; AXES], axis, jog.rest.clone(), STILL_REST_COUNTS, None)
            .during("waiting for rest after the jogs")?;
        let band = RestBand::of(&column(&rest.window, axis))
            .ok_or_else(|| refused("no samples at rest before the dead-band search"))?;
        report.rest_noise_counts = band.width();
        if rest.extra_s > 0.0 {
            say(&format!(
                "  waited {:.2} s more for it to come to rest",
                rest.extra_s
            ));
        }
        if !rest.still {
            report.findings.push(Finding::new(
                Severity::Warning,
                format!(
                    "{} does not come to rest at 0 V: {} counts ({:.2} mm) peak to peak after \
                     the jogs and up to {MAX_EXTRA_SETTLE_S:.0} s of waiting. A disturbance wheel \
                     spinning, or vibration? The dead band and the gain are less certain",
                    axis_name(axis),
                    band.width(),
                    plan.mm(band.width())
                ),
            ));
        }
        let db = dead_band(d, axis, sign, &band).during("dead-band search")?;
        report.findings.extend(dead_band_findings(axis, &db, plan));
        say(&format!(
            "  dead band: {} (moved up at {}, down at {})",
            db.mean_v()
                .map_or_else(|| "not found".into(), |v| format!("{v:.3} V")),
            db.plus_v
                .map_or_else(|| "-".into(), |v| format!("{v:+.3} V")),
            db.minus_v
                .map_or_else(|| "-".into(), |v| format!("{:+.3} V", -v)),
        ));
        report.dead_band = db;
        let noise = band.width();
        let (gain, notes) = static_gain(d, axis, sign, noise, say)?;
        report.findings.extend(notes);
        report.gain = gain;
    }
    let s = sign;
    let lo = s * (d.seen[axis][0] - start);
    let hi = s * (d.seen[axis][1] - start);
    report.travel_mm = [plan.mm(lo.min(hi)), plan.mm(lo.max(hi))];
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::gain::fit_line;
    use super::*;
    use crate::commission::tests::{LSB, SpringRig, paper_compliance, plan, run};

    #[test]
    fn finds_the_gain_dead_band_and_sign_of_a_linear_spring_plant() {
        let c = paper_compliance();
        let mut rig = SpringRig::new(c, [0.3, 0.1]);
        rig.encoder_sign = [1.0, -1.0];
        let (r, lines) = run(&mut rig, &plan());
        let reports = r.unwrap();
        assert!(lines.iter().any(|l| l.contains("dead band")), "{lines:?}");
        assert_eq!(reports.len(), 2);
        let (a, b) = (&reports[0], &reports[1]);
        assert_eq!((a.direction, a.encoder_sign), (Direction::Forward, 1));
        assert_eq!((b.direction, b.encoder_sign), (Direction::Reversed, -1));
        assert!(
            b.findings
                .iter()
                .any(|f| f.severity == Severity::Problem && f.text.contains("encoder_sign[1] = -1")),
            "{:?}",
            b.findings
        );
        for (r, db) in [(a, 0.3), (b, 0.1)] {
            // The first DAC step above the dead band that moves the axis 2 counts: within one
            // step plus what 2 counts take through the gain and the lag.
            let got = r.dead_band.mean_v().unwrap();
            assert!(
                got >= db && got <= db + 3.0 * LSB,
                "axis {}: dead band {got} V, true {db} V",
                r.axis
            );
        }
        // Static gain: a dead band shifts the points by gain·db but the slope between
        // voltages above it is the compliance; the line through 0 V is flatter by the dead band.
        for (r, ci) in [(a, c[0][0]), (b, c[1][1])] {
            let g = r.gain.as_ref().unwrap();
            let inc = g.incremental_mm_per_v.unwrap();
            assert!(
                (inc - ci).abs() < 0.02 * ci,
                "axis {}: incremental gain {inc} mm/V, true {ci}",
                r.axis
            );
            assert_eq!(g.points.len(), 3);
        }
    }

    #[test]
    fn line_fit_and_rest_band() {
        let f = fit_line(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]).unwrap();
        assert!((f.slope - 2.0).abs() < 1e-12 && (f.intercept - 1.0).abs() < 1e-12);
        assert!(f.rms_residual < 1e-12);
        let f = fit_line(&[(0.0, 0.0), (1.0, 1.0), (2.0, 1.0)]).unwrap();
        assert!((f.slope - 0.5).abs() < 1e-12);
        assert!((f.rms_residual - (1.0f64 / 18.0).sqrt()).abs() < 1e-12);
        assert!(fit_line(&[(1.0, 0.0), (1.0, 2.0)]).is_none());
        assert!(fit_line(&[(1.0, 0.0)]).is_none());
        let b = RestBand::of(&[10.0, 11.0, 10.0, 11.0]).unwrap();
        assert_eq!(b.width(), 1.0);
        assert!(!b.moved(12.5, 1.0, 2.0));
        assert!(b.moved(13.0, 1.0, 2.0));
        assert!(b.moved(8.0, -1.0, 2.0));
        assert!(RestBand::of(&[]).is_none());
    }
}
