//! The dead band: the smallest voltages that move an axis from rest, each way ([`DeadBand`]),
//! found in DAC steps, and what they mean.

use super::{MOVE_COUNTS, RestBand, STILL_REST_COUNTS};
use crate::commission::driver::{Driver, column, volts_on};
use crate::commission::finding::{Finding, Severity, axis_name};
use crate::commission::plan::{Plan, dead_band_steps};
use crate::commission::{During, Result, refused};
use controller::io::AXES;

/// Hold time of each dead-band step [s].
pub(in crate::commission) const DEAD_BAND_HOLD_S: f64 = 0.05;

/// The smallest voltages that moved an axis, each way from rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DeadBand {
    /// Breakaway voltage upwards (+V) [V], if found up to the jog voltage.
    pub plus_v: Option<f64>,
    /// Breakaway voltage downwards (−V), as a magnitude [V], if found.
    pub minus_v: Option<f64>,
}

impl DeadBand {
    /// The mean of the two breakaways [V]. Friction leaves a spring preload s at rest, which
    /// helps one way and hinders the other: (Fc − s)/g and (Fc + s)/g average to Fc/g.
    pub fn mean_v(&self) -> Option<f64> {
        Some(0.5 * (self.plus_v? + self.minus_v?))
    }
}

/// Both breakaways: [`breakaway`] up, a settle until still, [`breakaway`] down (left applied:
/// the static gain's approach from below follows at once).
pub(super) fn dead_band(
    d: &mut Driver,
    axis: usize,
    sign: f64,
    rest: &RestBand,
) -> Result<DeadBand> {
    let plus_v = breakaway(d, axis, sign, 1.0, rest).during("upwards")?;
    let settle = d
        .settle([0.0; AXES], axis, STILL_REST_COUNTS, None)
        .during("0 V settle after the upward search")?;
    let rest = RestBand::of(&column(&settle.window, axis))
        .ok_or_else(|| refused("no samples at rest before the downward search"))?;
    let minus_v = breakaway(d, axis, sign, -1.0, &rest).during("downwards")?;
    Ok(DeadBand { plus_v, minus_v })
}

/// Steps the voltage from 0 V in the direction `dir` (+1 up, −1 down) until the axis leaves its
/// rest band by [`MOVE_COUNTS`] that way. Returns the magnitude of the voltage the rig applied
/// when it moved, if it did up to the jog voltage. Leaves the last step applied.
fn breakaway(
    d: &mut Driver,
    axis: usize,
    sign: f64,
    dir: f64,
    rest: &RestBand,
) -> Result<Option<f64>> {
    let plan = d.plan;
    let guard = d.guard();
    for v in dead_band_steps(plan.dead_band_step_v, plan.jog_v) {
        let seg = d
            .hold(volts_on(axis, dir * v), d.n(DEAD_BAND_HOLD_S), Some(&guard))
            .during_with(|| format!("step at {:+.3} V", dir * v))?;
        let hit = seg
            .ticks
            .iter()
            .find(|t| rest.moved(t.counts[axis], dir * sign, MOVE_COUNTS));
        if let Some(t) = hit {
            let applied = t.applied_v[axis].abs();
            return Ok(Some(if applied > 0.0 { applied } else { v }));
        }
        if seg.tripped.is_some() {
            return Ok(Some(v));
        }
    }
    Ok(None)
}

/// What the dead band means for the person at the rig.
pub(super) fn dead_band_findings(axis: usize, db: &DeadBand, plan: &Plan) -> Vec<Finding> {
    let mut f = Vec::new();
    for (v, way) in [(db.plus_v, "up (+V)"), (db.minus_v, "down (−V)")] {
        if v.is_none() {
            f.push(Finding::new(
                Severity::Warning,
                format!(
                    "{}: DAC steps up to {:.3} V, held {:.0} ms each, did not move it {way} by \
                     {MOVE_COUNTS} counts: its dead band that way is above that (stiction?)",
                    axis_name(axis),
                    plan.jog_v,
                    DEAD_BAND_HOLD_S * 1e3
                ),
            ));
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use crate::commission::tests::{LSB, M_PER_COUNT, SpringRig, plan, run};

    #[test]
    fn the_mean_of_both_breakaways_cancels_the_preload_friction_leaves() {
        // M1 alone on its spring, friction Fc = 2 N at g = 4 N/V: the dead band is Fc/g = 0.5 V,
        // and the play Fc/K1 = 1.22 mm.
        let c11 = 4.0 / 1640.0 * 1e3;
        let mut rig = SpringRig::new([[c11, 0.0], [0.0, c11]], [0.0, 0.0]);
        rig.play_mm = [0.5 * c11, 0.0];
        let mut p = plan();
        p.axes = vec![0];
        let (r, _) = run(&mut rig, &p);
        let report = &r.unwrap()[0];
        let db = report.dead_band;
        let (up, down) = (db.plus_v.unwrap(), db.minus_v.unwrap());
        // One way alone depends on where friction left the mass (here far apart).
        assert!((up - down).abs() > 0.3, "{db:?}");
        let mean = db.mean_v().unwrap();
        assert!(
            (0.5 - LSB..=0.5 + 2.0 * LSB).contains(&mean),
            "dead band {mean} V (up {up}, down {down}), true 0.5 V"
        );
        // Every static point approached from below carries the same friction offset (−play),
        // so the line through 0 V has the spring's slope.
        let g = report.gain.as_ref().unwrap();
        assert!(
            (g.fit.slope - c11).abs() < 0.03 * c11,
            "gain {} mm/V, true {c11}",
            g.fit.slope
        );
        assert!(g.fit.rms_residual < 2.0 * M_PER_COUNT * 1e3, "{:?}", g.fit);
        assert!(
            (g.fit.intercept + 0.5 * c11).abs() < 0.1,
            "offset −play: {:?}",
            g.fit
        );
    }
}
