//! The jogs: ±jog_v on the driven axis, a 0 V settle after each, and what they show: the
//! direction verdict ([`direction`]: +V must give + counts) and its findings.

use super::{MOVE_COUNTS, STILL_GAIN_COUNTS};
use crate::commission::driver::{Driver, Tick, other, tripped_text, volts_on};
use crate::commission::finding::{Finding, Severity, axis_name};
use crate::commission::plan::Plan;
use crate::commission::{During, Result};
use controller::io::AXES;
use std::fmt::Write as _;

/// 0 V held before each jog, to take the start position [s].
const PRE_JOG_S: f64 = 0.1;
/// After a jog, motion in this time at 0 V still counts for its direction (the mass coasts) [s].
const COAST_S: f64 = 0.15;

/// How an axis answered the jogs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// +V gave + counts.
    Forward,
    /// +V gave − counts: encoder (or motor) wired backwards.
    Reversed,
    /// Neither jog moved it by [`MOVE_COUNTS`].
    NoMotion,
    /// Both jogs moved it the same way.
    Inconsistent,
}

/// The direction verdict from the driven axis's largest displacement [counts] during the +V
/// jog (`plus`) and the −V jog (`minus`).
pub fn direction(plus: f64, minus: f64, threshold: f64) -> Direction {
    let (p, m) = (plus.abs() >= threshold, minus.abs() >= threshold);
    match (p, m) {
        (false, false) => Direction::NoMotion,
        (true, true) if plus > 0.0 && minus < 0.0 => Direction::Forward,
        (true, true) if plus < 0.0 && minus > 0.0 => Direction::Reversed,
        (true, true) => Direction::Inconsistent,
        (true, false) if plus > 0.0 => Direction::Forward,
        (false, true) if minus < 0.0 => Direction::Forward,
        _ => Direction::Reversed,
    }
}

/// The displacement from `origin` with the largest magnitude (0 for no ticks).
fn extreme<'t>(ticks: impl IntoIterator<Item = &'t Tick>, axis: usize, origin: f64) -> f64 {
    ticks
        .into_iter()
        .map(|t| t.counts[axis] - origin)
        .fold(
            0.0,
            |best: f64, d| if d.abs() > best.abs() { d } else { best },
        )
}

/// What the jogs of one axis showed.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct JogOutcome {
    /// Largest displacement of the driven axis in the +V and the −V jog [counts, raw].
    pub(super) plus: f64,
    pub(super) minus: f64,
    /// Same for the other axis [counts, raw].
    other_plus: f64,
    other_minus: f64,
    /// Largest |applied voltage| on the driven axis during the jogs [V].
    applied_max_v: f64,
    /// The last averaging window of the final 0 V settle.
    pub(super) rest: Vec<Tick>,
    pub(super) findings: Vec<Finding>,
}

/// +jog, 0 V settle, −jog, 0 V settle.
pub(super) fn jog(d: &mut Driver, axis: usize, say: &mut dyn FnMut(&str)) -> Result<JogOutcome> {
    let plan = d.plan;
    let n_avg = d.n_avg();
    let pre = d
        .hold([0.0; AXES], d.n(PRE_JOG_S), None)
        .during("0 V before the jog")?;
    d.still_after([0.0; AXES], axis, pre.ticks, STILL_GAIN_COUNTS, None)
        .during("0 V before the jog")?;
    let mut out = JogOutcome {
        plus: 0.0,
        minus: 0.0,
        other_plus: 0.0,
        other_minus: 0.0,
        applied_max_v: 0.0,
        rest: Vec::new(),
        findings: Vec::new(),
    };
    for s in [1.0, -1.0] {
        let v = s * plan.jog_v;
        let origin = d.last.counts;
        let guard = d.guard();
        let on = d
            .hold(volts_on(axis, v), d.n(plan.jog_s), Some(&guard))
            .during_with(|| format!("jog at {v:+.2} V"))?;
        let off = d
            .hold([0.0; AXES], d.n(plan.settle_s), None)
            .during_with(|| format!("0 V settle after the {v:+.2} V jog"))?;
        let coast = &off.ticks[..off.ticks.len().min(d.n(COAST_S))];
        let moved = extreme(on.ticks.iter().chain(coast), axis, origin[axis]);
        let moved_other = extreme(
            on.ticks.iter().chain(coast),
            other(axis),
            origin[other(axis)],
        );
        let applied = on
            .ticks
            .iter()
            .map(|t| t.applied_v[axis].abs())
            .fold(0.0, f64::max);
        out.applied_max_v = out.applied_max_v.max(applied);
        let mut line = format!(
            "  jog {v:+.2} V for {:.2} s: {:+.2} mm ({:+} counts); M{} {:+.2} mm",
            on.ticks.len() as f64 * d.dt_s(),
            plan.mm(moved),
            moved,
            other(axis) + 1,
            plan.mm(moved_other)
        );
        if let Some(a) = on.tripped {
            let _ = write!(
                line,
                " (stopped early: M{} reached the travel limit)",
                a + 1
            );
            out.findings.push(Finding::new(
                Severity::Note,
                format!(
                    "{}: the {v:+.2} V jog stopped after {:.2} s: {}",
                    axis_name(axis),
                    on.ticks.len() as f64 * d.dt_s(),
                    tripped_text(plan, a)
                ),
            ));
        }
        say(&line);
        if s > 0.0 {
            (out.plus, out.other_plus) = (moved, moved_other);
        } else {
            (out.minus, out.other_minus) = (moved, moved_other);
            out.rest = off.tail(n_avg).to_vec();
        }
    }
    Ok(out)
}

/// What the jogs' verdict means for the person at the rig.
pub(super) fn direction_findings(
    axis: usize,
    v: Direction,
    jog: &JogOutcome,
    plan: &Plan,
) -> Vec<Finding> {
    let name = axis_name(axis);
    let (p_mm, m_mm) = (plan.mm(jog.plus), plan.mm(jog.minus));
    let jv = plan.jog_v;
    let mut f = Vec::new();
    match v {
        Direction::Forward => {
            if jog.plus.abs() < MOVE_COUNTS || jog.minus.abs() < MOVE_COUNTS {
                f.push(Finding::new(
                    Severity::Warning,
                    format!(
                        "{name} moved only one way: +{jv:.2} V {p_mm:+.2} mm, −{jv:.2} V \
                         {m_mm:+.2} mm (a one-sided dead band, or resting on an end stop?)"
                    ),
                ));
            }
        }
        Direction::Reversed => f.push(Finding::new(
            Severity::Problem,
            format!(
                "{name}: +{jv:.2} V moved it {p_mm:+.2} mm (and −{jv:.2} V {m_mm:+.2} mm): the \
                 encoder (or the motor) is wired backwards; swap encoder A/B of axis {n} \
                 (docs/firmware.md wiring table) or set ENCODER_SIGN[{axis}] = -1 in the \
                 firmware (firmware/src/nucleo_f446re.rs), or let the host flip it: this rig \
                 file's [serial] sets encoder_sign[{axis}] = -1; copy that section into your \
                 scenario (`rig run` and `rig view` apply it). If the mass went down on +V, the motor is backwards instead: swap its two leads (or \
                 MOTOR_SIGN[{axis}] = -1). Do not close a loop on this axis until fixed: it would \
                 be positive feedback until one of these is done",
                n = axis + 1
            ),
        )),
        Direction::NoMotion => {
            let mut text = format!(
                "{name} did not move: ±{jv:.2} V for {:.2} s changed its encoder by less than \
                 {MOVE_COUNTS} counts ({:+} / {:+}). Motor supply off? Driver not enabled? \
                 Encoder unplugged?",
                plan.jog_s, jog.plus, jog.minus
            );
            if jog.other_plus.abs() >= MOVE_COUNTS || jog.other_minus.abs() >= MOVE_COUNTS {
                let _ = write!(
                    text,
                    " The other axis's encoder moved ({:+.2} / {:+.2} mm): axis {}'s encoder \
                     unplugged, or the encoder cables of the two axes swapped?",
                    plan.mm(jog.other_plus),
                    plan.mm(jog.other_minus),
                    axis + 1
                );
            }
            if jog.applied_max_v < 0.5 * jv {
                let _ = write!(
                    text,
                    " The rig reported applying only {:.3} V (armed? its clamp?)",
                    jog.applied_max_v
                );
            }
            f.push(Finding::new(Severity::Problem, text));
        }
        Direction::Inconsistent => f.push(Finding::new(
            Severity::Problem,
            format!(
                "{name} moved the same way on both jogs: +{jv:.2} V {p_mm:+.2} mm, −{jv:.2} V \
                 {m_mm:+.2} mm. A drift, a mechanical stop or a loose coupling? Its direction is \
                 unknown"
            ),
        )),
    }
    f
}

#[cfg(test)]
mod tests {
    use super::super::DeadBand;
    use super::*;
    use crate::commission::tests::{SpringRig, paper_compliance, plan, run};

    #[test]
    fn direction_verdicts() {
        assert_eq!(direction(10.0, -9.0, 2.0), Direction::Forward);
        assert_eq!(direction(-10.0, 9.0, 2.0), Direction::Reversed);
        assert_eq!(direction(1.0, -1.0, 2.0), Direction::NoMotion);
        assert_eq!(direction(5.0, 6.0, 2.0), Direction::Inconsistent);
        assert_eq!(direction(5.0, 0.0, 2.0), Direction::Forward);
        assert_eq!(direction(0.0, 5.0, 2.0), Direction::Reversed);
    }

    #[test]
    fn an_axis_that_does_not_move_is_a_finding_not_a_panic() {
        let mut c = paper_compliance();
        c[0] = [0.0, 0.0]; // M1's encoder sees nothing
        let mut rig = SpringRig::new(c, [0.0, 0.0]);
        let (r, _) = run(&mut rig, &plan());
        let reports = r.unwrap();
        let a = &reports[0];
        assert_eq!(a.direction, Direction::NoMotion);
        assert!(a.gain.is_none() && a.dead_band == DeadBand::default());
        let f = &a.findings[0];
        assert_eq!(f.severity, Severity::Problem);
        assert!(f.text.contains("did not move") && f.text.contains("Motor supply"));
        // M2's encoder moved while M1 was driven: the hint names the swapped cables.
        assert!(f.text.contains("swapped"), "{}", f.text);
        assert_eq!(reports[1].direction, Direction::Forward);
    }

    #[test]
    fn the_jog_stops_at_the_travel_limit() {
        // 20 mm/V: 1.5 V would move 30 mm; the guard stops it at 10 mm.
        let mut rig = SpringRig::new([[20.0, 0.0], [0.0, 20.0]], [0.0, 0.0]);
        let mut p = plan();
        p.axes = vec![0];
        let (r, lines) = run(&mut rig, &p);
        let a = &r.unwrap()[0];
        assert!(
            lines.iter().any(|l| l.contains("stopped early")),
            "{lines:?}"
        );
        assert_eq!(a.direction, Direction::Forward);
        // It stops near 10 mm, not at 30: this plant moves up to 2.5 mm per tick, and the 0 V
        // answering the sample that tripped the guard acts one tick later.
        assert!(
            a.travel_mm[1] < 13.0 && a.travel_mm[0] > -13.0,
            "{:?}",
            a.travel_mm
        );
        assert!(a.jog_mm[0] > 10.0 && a.jog_mm[0] < 13.0, "{:?}", a.jog_mm);
        // The 1.5 V gain step (30 mm) is dropped; the 0.75 V one (15 mm) too: no gain.
        assert!(
            a.findings
                .iter()
                .any(|f| f.text.contains("gain step was dropped")),
            "{:?}",
            a.findings
        );
    }
}
