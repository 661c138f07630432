//! 0.1 s of samples with the motors disarmed, before anything moves: a latched fault (returned,
//! for the command to clear or refuse), an axis outside its soft limits (refused: the rig would
//! not arm), motion with the motors off (a warning).

use super::finding::{Finding, Severity, axis_name};
use super::measure::MOVE_COUNTS;
use super::plan::Plan;
use super::rest::RestBand;
use crate::commission::{During, Result, refused};
use controller::bridge::fault;
use controller::io::{AXES, Command, RigIo, RigIoError};

/// How long the precheck reads [s].
pub const PRECHECK_S: f64 = 0.1;

/// What the precheck saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Precheck {
    /// A fault the rig has latched (its code), if any: the procedure needs FAULT_CLEAR first.
    pub latched: Option<u8>,
    /// Warnings (an axis moving with the motors off).
    pub warnings: Vec<Finding>,
}

/// Reads [`PRECHECK_S`] of samples from `rig` at 0 V. An axis at an end stop or outside the soft
/// limits of `plan` is refused, naming the axis, its counts and the limits; a link error names
/// `port`.
pub fn precheck(rig: &mut dyn RigIo, port: &str, plan: &Plan) -> Result<Precheck> {
    let mut counts: [Vec<f64>; AXES] = Default::default();
    let dt = if rig.dt_s() > 0.0 {
        rig.dt_s()
    } else {
        controller::io::TICK_S
    };
    let n = ((PRECHECK_S / dt).round() as usize).max(1);
    for _ in 0..n {
        let s = match rig.exchange(&Command::ZERO) {
            Ok(s) => s,
            Err(RigIoError::Fault { code, .. }) => {
                return Ok(Precheck {
                    latched: Some(code),
                    ..Precheck::default()
                });
            }
            Err(e) => return Err(e).during_with(|| format!("reading the rig on {port}")),
        };
        if s.status.fault_code != fault::NONE {
            return Ok(Precheck {
                latched: Some(s.status.fault_code),
                ..Precheck::default()
            });
        }
        for (axis, seen) in counts.iter_mut().enumerate() {
            let c = (s.y_m[axis] / plan.m_per_count).round();
            seen.push(c);
            let [lo, hi] = plan.limits_counts[axis];
            if s.status.end_stop[axis] || c < lo || c > hi {
                return Err(refused(format!(
                    "{} is outside its soft limits ({c} counts, limits [{lo}, {hi}]): the rig \
                     will not arm. With the motors off, move it back by hand, or power-cycle the \
                     rig with the masses at rest (the encoders read 0 where the rig booted)",
                    axis_name(axis)
                )));
            }
        }
    }
    let mut warnings = Vec::new();
    for (axis, c) in counts.iter().enumerate() {
        if let Some(b) = RestBand::of(c)
            && b.width() > MOVE_COUNTS
        {
            warnings.push(Finding::new(
                Severity::Warning,
                format!(
                    "{} moves with the motors off ({} counts peak to peak in 0.1 s): a \
                     disturbance wheel spinning, someone touching it, or still ringing from \
                     a previous run?",
                    axis_name(axis),
                    b.width()
                ),
            ));
        }
    }
    Ok(Precheck {
        latched: None,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commission::tests::{M_PER_COUNT, SpringRig, paper_compliance, plan};

    #[test]
    fn a_rig_at_rest_passes_with_no_warning() {
        let mut rig = SpringRig::new(paper_compliance(), [0.3, 0.3]);
        let p = precheck(&mut rig, "/dev/x", &plan()).unwrap();
        assert_eq!(p, Precheck::default());
        assert_eq!(rig.tick, 40, "0.1 s at 400 Hz");
    }

    #[test]
    fn a_latched_fault_is_returned_not_raised() {
        let mut rig = SpringRig::new(paper_compliance(), [0.3, 0.3]);
        rig.fault_at = Some(0);
        let p = precheck(&mut rig, "/dev/x", &plan()).unwrap();
        assert_eq!(p.latched, Some(fault::ESTOP_BUTTON));
    }

    #[test]
    fn an_axis_outside_its_soft_limits_is_refused_with_its_counts() {
        let mut rig = SpringRig::new(paper_compliance(), [0.3, 0.3]);
        // 1300 counts up on M2, beyond the plan's ±1273, held there by friction.
        rig.x_mm[1] = 1300.0 * M_PER_COUNT * 1e3;
        rig.play_mm[1] = 100.0;
        let e = precheck(&mut rig, "/dev/x", &plan())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("axis 2 (M2) is outside its soft limits (1300 counts")
                && e.contains("[-1273, 1273]"),
            "{e}"
        );
    }

    #[test]
    fn motion_with_the_motors_off_is_a_warning() {
        let mut rig = SpringRig::new(paper_compliance(), [0.3, 0.3]);
        // M1 released 5 mm from its rest: it relaxes (30 ms lag) through ~127 counts.
        rig.x_mm[0] = 5.0;
        let p = precheck(&mut rig, "/dev/x", &plan()).unwrap();
        assert_eq!(p.latched, None);
        assert_eq!(p.warnings.len(), 1, "{:?}", p.warnings);
        assert_eq!(p.warnings[0].severity, Severity::Warning);
        assert!(
            p.warnings[0]
                .text
                .starts_with("axis 1 (M1) moves with the motors off"),
            "{}",
            p.warnings[0].text
        );
    }
}
