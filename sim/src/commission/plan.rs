//! What the procedure applies ([`Plan`]): the arguments, checked and bounded to the rig, in the
//! rig's units, and the DAC steps of the dead-band search.

use super::finding::{Finding, Severity};
use crate::commission::{Result, refused};
use controller::bridge::RigInfo;
use controller::io::AXES;

/// Longest jog voltage accepted [V].
const MAX_JOG_V: f64 = 3.0;
/// Longest jog accepted [s].
const MAX_JOG_S: f64 = 1.0;
/// Positions are averaged over the last this-much of a settle [s] (at most half the settle).
const AVERAGE_S: f64 = 0.25;

/// One DAC step [V] of a symmetric DAC of `bits` over ±`full_scale_mv`; `None` when the rig
/// applies millivolts unquantised (0 bits) or reports a resolution that makes no sense.
pub fn dac_lsb_v(bits: u8, full_scale_mv: u16) -> Option<f64> {
    if !(2..=24).contains(&bits) || full_scale_mv == 0 {
        return None;
    }
    let levels = (1u32 << (bits - 1)) - 1;
    Some(f64::from(full_scale_mv) * 1e-3 / f64::from(levels))
}

/// The dead-band search's voltage step [V]: whole DAC steps, but no finer than 1/40 of the jog
/// voltage (a 16-bit DAC would otherwise take minutes).
pub fn dead_band_step_v(lsb_v: Option<f64>, jog_v: f64) -> f64 {
    let floor = jog_v / 40.0;
    match lsb_v {
        Some(l) if l > 0.0 => (floor / l).ceil().max(1.0) * l,
        _ => floor,
    }
}

/// The dead-band search's voltages: `step`, 2·`step`, … below `max`, then `max` itself.
pub fn dead_band_steps(step_v: f64, max_v: f64) -> Vec<f64> {
    let mut v = Vec::new();
    if !(step_v > 0.0 && max_v > 0.0) {
        return v;
    }
    let mut k = 1.0;
    while k * step_v < max_v - 1e-9 {
        v.push(k * step_v);
        k += 1.0;
    }
    v.push(max_v);
    v
}

/// What the user asks of the procedure (`rig commission`'s flags), before it is checked
/// ([`CommissionRequest::validate`]) and bounded to the rig ([`Plan::new`]). The flag names in
/// the messages are the command's.
#[derive(Clone, Debug, PartialEq)]
pub struct CommissionRequest {
    /// Jog voltage [V], in (0, 3] (`--jog-v`, default 1.5).
    pub jog_v: f64,
    /// Jog duration [s], in (0, 1] (`--jog-s`, default 0.4).
    pub jog_s: f64,
    /// Travel budget of a jog or gain step [mm], in (0, 100] (`--max-travel-mm`, default 10).
    pub max_travel_mm: f64,
    /// Hold time of each 0 V settle and static-gain voltage [s], in [0.3, 10] (`--settle-s`,
    /// default 1).
    pub settle_s: f64,
    /// One axis only (1 = M1, 2 = M2); `None` = both, M1 first (`--axis`).
    pub axis: Option<u8>,
    /// The link's stale time [ms], in [5, 500] (`--stale-ms`, default 20).
    pub stale_ms: f64,
    /// A UART's baud rate, in [230400, 12000000] (`--baud`, default 1000000).
    pub baud: u32,
}

impl Default for CommissionRequest {
    fn default() -> Self {
        CommissionRequest {
            jog_v: 1.5,
            jog_s: 0.4,
            max_travel_mm: 10.0,
            settle_s: 1.0,
            axis: None,
            stale_ms: 20.0,
            baud: 1_000_000,
        }
    }
}

/// What the procedure applies, in the rig's units (counts, volts, seconds).
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The axes to commission, in order (0 = M1).
    pub axes: Vec<usize>,
    /// Jog voltage [V] (already bounded to the rig's clamp).
    pub jog_v: f64,
    /// Jog duration [s].
    pub jog_s: f64,
    /// 0 V settles and static-gain holds [s].
    pub settle_s: f64,
    /// Travel budget from a segment's start [m].
    pub max_travel_m: f64,
    /// Dead-band search step [V].
    pub dead_band_step_v: f64,
    /// Travel per count [m].
    pub m_per_count: f64,
    /// Soft limits per axis, low then high [counts], as the rig reports them.
    pub limits_counts: [[f64; 2]; AXES],
}

impl Plan {
    /// The plan for `args` on the rig of `info`, with notes on what was bounded.
    pub fn new(args: &CommissionRequest, info: &RigInfo) -> (Plan, Vec<Finding>) {
        let mut notes = Vec::new();
        let mut jog_v = args.jog_v;
        if jog_v > info.v_clamp_v {
            notes.push(Finding::new(
                Severity::Note,
                format!(
                    "--jog-v {jog_v} V bounded to the rig's clamp ±{:.3} V",
                    info.v_clamp_v
                ),
            ));
            jog_v = info.v_clamp_v;
        }
        let h = &info.hello;
        let plan = Plan {
            axes: match args.axis {
                Some(a) => vec![usize::from(a) - 1],
                None => (0..AXES).collect(),
            },
            jog_v,
            jog_s: args.jog_s,
            settle_s: args.settle_s,
            max_travel_m: args.max_travel_mm * 1e-3,
            dead_band_step_v: dead_band_step_v(dac_lsb_v(h.dac_bits, h.dac_full_scale_mv), jog_v),
            m_per_count: info.m_per_count,
            limits_counts: [0, 1].map(|i| {
                [
                    f64::from(h.limit_lo_counts[i]),
                    f64::from(h.limit_hi_counts[i]),
                ]
            }),
        };
        (plan, notes)
    }

    /// `counts` of travel [mm].
    pub(super) fn mm(&self, counts: f64) -> f64 {
        counts * self.m_per_count * 1e3
    }

    /// The averaging window at the end of each settle [s].
    pub(super) fn average_s(&self) -> f64 {
        AVERAGE_S.min(self.settle_s * 0.5)
    }
}

impl CommissionRequest {
    /// Checks the ranges before anything is opened: the first value outside its range is
    /// refused, naming its flag, the value and the range.
    pub fn validate(&self) -> Result<()> {
        validate(self)
    }
}

fn validate(a: &CommissionRequest) -> Result<()> {
    let check = |name: &str, v: f64, ok: bool, range: &str| -> Result<()> {
        if v.is_finite() && ok {
            Ok(())
        } else {
            Err(refused(format!("{name} {v}: must be in {range}")))
        }
    };
    check(
        "--jog-v",
        a.jog_v,
        a.jog_v > 0.0 && a.jog_v <= MAX_JOG_V,
        "(0, 3] V",
    )?;
    check(
        "--jog-s",
        a.jog_s,
        a.jog_s > 0.0 && a.jog_s <= MAX_JOG_S,
        "(0, 1] s",
    )?;
    check(
        "--max-travel-mm",
        a.max_travel_mm,
        a.max_travel_mm > 0.0 && a.max_travel_mm <= 100.0,
        "(0, 100] mm",
    )?;
    check(
        "--settle-s",
        a.settle_s,
        (0.3..=10.0).contains(&a.settle_s),
        "[0.3, 10] s",
    )?;
    check(
        "--stale-ms",
        a.stale_ms,
        (crate::scenario::STALE_MS_MIN..=crate::scenario::STALE_MS_MAX).contains(&a.stale_ms),
        "[5, 500] ms (at least two 2.5 ms tick periods)",
    )?;
    if !(230_400..=12_000_000).contains(&a.baud) {
        return Err(refused(format!(
            "--baud {}: must be in [230400, 12000000]",
            a.baud
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commission::tests::info;

    #[test]
    fn dead_band_steps_are_whole_dac_steps_up_to_the_jog_voltage() {
        let lsb = dac_lsb_v(8, 9000).unwrap();
        assert!((lsb - 0.070_866).abs() < 1e-6);
        assert_eq!(dead_band_step_v(Some(lsb), 1.5), lsb);
        // A 16-bit DAC: no finer than jog/40, in whole steps.
        let l16 = dac_lsb_v(16, 9000).unwrap();
        let s = dead_band_step_v(Some(l16), 1.5);
        assert!(s >= 1.5 / 40.0 && s < 1.5 / 40.0 + l16);
        assert_eq!(dead_band_step_v(None, 2.0), 0.05);
        assert_eq!(dac_lsb_v(0, 9000), None);
        let v = dead_band_steps(lsb, 1.5);
        assert_eq!(v.len(), 22);
        assert_eq!(*v.last().unwrap(), 1.5);
        assert!(v.windows(2).all(|w| w[1] > w[0]));
        assert!(dead_band_steps(0.0, 1.5).is_empty());
    }

    #[test]
    fn the_jog_voltage_is_bounded_to_the_clamp() {
        let args = CommissionRequest {
            jog_v: 2.5,
            axis: Some(2),
            ..CommissionRequest::default()
        };
        args.validate().unwrap();
        let (p, notes) = Plan::new(&args, &info(|a| a.v_clamp_mv = 2000));
        assert_eq!(p.jog_v, 2.0);
        assert_eq!(p.axes, vec![1]);
        assert!(
            notes[0]
                .text
                .contains("bounded to the rig's clamp ±2.000 V")
        );
        let bad = CommissionRequest { jog_v: 3.5, ..args };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("--jog-v 3.5") && e.contains("(0, 3] V"), "{e}");
    }
}
