//! The first check: the constants the rig reports in its HELLO_ACK against what this project's
//! controllers and scenarios expect.

use super::finding::{Finding, Severity, axis_name};
use super::plan::dac_lsb_v;
use controller::bridge::RigInfo;
use controller::io::AXES;
use std::fmt::Write as _;

/// What the project's controllers and scenarios assume of a rig.
const EXPECTED_RATE_HZ: u16 = controller::io::RATE_HZ as u16;
const EXPECTED_FULL_SCALE_MV: u16 = 9000;
const EXPECTED_WATCHDOG_TICKS: u8 = 4;
const PAPER_COUNTS_PER_REV: u32 = 1600;

/// Checks what the rig reported against what this project's controllers and scenarios expect.
/// Refusals are configurations the procedure cannot run with.
pub fn check_constants(info: &RigInfo) -> Vec<Finding> {
    use Severity::{Note, Refusal, Warning};
    let h = &info.hello;
    let (clamp_v, dac_v) = (
        f64::from(h.v_clamp_mv) * 1e-3,
        f64::from(h.dac_full_scale_mv) * 1e-3,
    );
    let mut f = Vec::new();
    if h.sample_rate_hz != EXPECTED_RATE_HZ {
        f.push(Finding::new(
            Warning,
            format!(
                "sample rate {} Hz, expected {EXPECTED_RATE_HZ} Hz: the controllers, the ARX \
                 models and the scenarios assume T = 2.5 ms",
                h.sample_rate_hz
            ),
        ));
    }
    if h.dac_full_scale_mv != EXPECTED_FULL_SCALE_MV {
        f.push(Finding::new(
            Warning,
            format!(
                "DAC range ±{dac_v:.3} V, expected ±9 V (the paper's output stage, which the \
                 scenarios' voltages assume)"
            ),
        ));
    }
    if h.counts_per_rev == 0 {
        f.push(Finding::new(
            Refusal,
            "encoder counts per revolution 0, expected > 0 (1600 on the paper rig: 400 ppr ×4): \
             positions cannot be converted to millimetres",
        ));
    } else if h.counts_per_rev != PAPER_COUNTS_PER_REV {
        f.push(Finding::new(
            Note,
            format!(
                "{} encoder counts per revolution (the paper rig has {PAPER_COUNTS_PER_REV}: \
                 400 ppr decoded ×4)",
                h.counts_per_rev
            ),
        ));
    }
    if h.um_per_rev == 0 {
        f.push(Finding::new(
            Refusal,
            "travel per pinion revolution 0 µm, expected > 0 (62 832 µm on the paper rig: \
             2π × 10 mm)",
        ));
    }
    if h.v_clamp_mv == 0 || h.dac_full_scale_mv == 0 {
        f.push(Finding::new(
            Refusal,
            format!(
                "voltage clamp ±{clamp_v:.3} V and DAC range ±{dac_v:.3} V: the rig cannot drive \
                 its motors"
            ),
        ));
    } else if h.v_clamp_mv > h.dac_full_scale_mv {
        f.push(Finding::new(
            Warning,
            format!(
                "voltage clamp ±{clamp_v:.3} V above the DAC range ±{dac_v:.3} V: the DAC \
                 saturates first"
            ),
        ));
    }
    for axis in 0..AXES {
        let (lo, hi) = (h.limit_lo_counts[axis], h.limit_hi_counts[axis]);
        if !(lo < 0 && hi > 0) {
            f.push(Finding::new(
                Refusal,
                format!(
                    "soft limits of {} are [{lo}, {hi}] counts, expected lo < 0 < hi (around the \
                     boot position, where the encoders read 0)",
                    axis_name(axis)
                ),
            ));
        } else if info.m_per_count > 0.0 {
            let room_mm =
                f64::from(lo.unsigned_abs().min(hi.unsigned_abs())) * info.m_per_count * 1e3;
            if room_mm < 5.0 {
                f.push(Finding::new(
                    Warning,
                    format!(
                        "soft limits of {} leave only {room_mm:.1} mm of travel from the boot \
                         position",
                        axis_name(axis)
                    ),
                ));
            }
        }
    }
    if h.watchdog_ticks == 0 {
        f.push(Finding::new(
            Warning,
            format!(
                "watchdog of 0 ticks, expected {EXPECTED_WATCHDOG_TICKS} (10 ms): a host that \
                 dies would not stop the rig"
            ),
        ));
    } else if h.watchdog_ticks != EXPECTED_WATCHDOG_TICKS {
        f.push(Finding::new(
            Warning,
            format!(
                "watchdog of {} ticks, expected {EXPECTED_WATCHDOG_TICKS} (10 ms at 400 Hz)",
                h.watchdog_ticks
            ),
        ));
    }
    f
}

/// The rig's constants as a few aligned lines.
pub fn constants_text(port: &str, info: &RigInfo) -> String {
    let h = &info.hello;
    let fs_v = f64::from(h.dac_full_scale_mv) * 1e-3;
    let ok = |good: bool, expected: &str| {
        if good {
            format!("expected {expected}: ok")
        } else {
            format!("expected {expected}: MISMATCH")
        }
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "rig on {port}: serial {}, protocol version {}, schema {:#010x}",
        h.rig_serial, h.protocol_version, h.schema_hash
    );
    let _ = writeln!(
        s,
        "  sample rate   {} Hz (tick {:.3} ms)   {}",
        h.sample_rate_hz,
        info.dt_s * 1e3,
        ok(h.sample_rate_hz == EXPECTED_RATE_HZ, "400 Hz")
    );
    let _ = writeln!(
        s,
        "  encoders      {} counts/rev, {} µm/rev: {:.2} µm per count",
        h.counts_per_rev,
        h.um_per_rev,
        info.m_per_count * 1e6
    );
    let dac = match dac_lsb_v(h.dac_bits, h.dac_full_scale_mv) {
        Some(lsb) => format!("{}-bit DAC ({:.1} mV per step)", h.dac_bits, lsb * 1e3),
        None => "unquantised output".to_string(),
    };
    let _ = writeln!(
        s,
        "  output        {dac} over ±{fs_v:.3} V, clamp ±{:.3} V   {}",
        info.v_clamp_v,
        ok(h.dac_full_scale_mv == EXPECTED_FULL_SCALE_MV, "±9 V")
    );
    for axis in 0..AXES {
        let [lo_m, hi_m] = info.limits_m[axis];
        let _ = writeln!(
            s,
            "  soft limits   M{} [{:+}, {:+}] counts = [{:+.2}, {:+.2}] mm",
            axis + 1,
            h.limit_lo_counts[axis],
            h.limit_hi_counts[axis],
            lo_m * 1e3,
            hi_m * 1e3
        );
    }
    let _ = write!(
        s,
        "  watchdog      {} missed commands ({:.1} ms)   {}",
        h.watchdog_ticks,
        f64::from(h.watchdog_ticks) * info.dt_s * 1e3,
        ok(h.watchdog_ticks == EXPECTED_WATCHDOG_TICKS, "4")
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commission::tests::info;

    #[test]
    fn the_reference_rig_passes_the_constants_check() {
        assert_eq!(check_constants(&info(|_| {})), vec![]);
        let text = constants_text("/dev/x", &info(|_| {}));
        assert!(
            text.contains("400 Hz") && text.contains("±9.000 V"),
            "{text}"
        );
        assert!(!text.contains("MISMATCH"), "{text}");
    }

    #[test]
    fn mismatched_constants_name_the_figure_and_the_expected_value() {
        let f = check_constants(&info(|a| {
            a.sample_rate_hz = 500;
            a.dac_full_scale_mv = 10_000;
            a.v_clamp_mv = 10_000;
            a.watchdog_ticks = 8;
        }));
        let t: Vec<&str> = f.iter().map(|f| f.text.as_str()).collect();
        assert!(
            t.iter()
                .any(|t| t.contains("500 Hz") && t.contains("expected 400 Hz"))
        );
        assert!(
            t.iter()
                .any(|t| t.contains("±10.000 V") && t.contains("expected ±9 V"))
        );
        assert!(
            t.iter()
                .any(|t| t.contains("8 ticks") && t.contains("expected 4"))
        );
        assert!(f.iter().all(|f| f.severity == Severity::Warning));
        let f = check_constants(&info(|a| {
            a.counts_per_rev = 0;
            a.limit_lo_counts = [10, -100];
        }));
        let refusals: Vec<&Finding> = f
            .iter()
            .filter(|f| f.severity == Severity::Refusal)
            .collect();
        assert_eq!(refusals.len(), 2, "{f:?}");
        assert!(refusals[0].text.contains("counts per revolution 0"));
        assert!(
            refusals[1].text.contains("axis 1 (M1)") && refusals[1].text.contains("[10, 1273]")
        );
    }
}
