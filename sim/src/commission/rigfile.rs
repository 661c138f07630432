//! The rig file (TOML, its keys documented in [`FILE_HEADER`]) and the summary table: what
//! commissioning learned ([`Measured`]) written down.

use super::driver::other;
use super::finding::{Finding, Severity};
use super::measure::{AxisReport, DEAD_BAND_HOLD_S, Direction, GAIN_FRACTIONS, GainResult};
use super::plan::Plan;
use crate::scenario::SerialSection;
use controller::bridge::RigInfo;
use controller::io::AXES;
use std::fmt::Write as _;

/// Seconds since 1970 as an RFC 3339 UTC date and time.
pub fn utc_rfc3339(secs: u64) -> String {
    let days = i64::try_from(secs / 86_400).unwrap_or(0);
    let rem = secs % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// A TOML float (`nan` for a value that was not measured).
fn tf(x: f64, decimals: usize) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        let s = format!("{x:.decimals$}");
        // No "-0.00".
        match s.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => s,
        }
    }
}

fn tarr<T>(v: [T; AXES], f: impl Fn(&T) -> String) -> String {
    format!("[{}, {}]", f(&v[0]), f(&v[1]))
}

fn tstr(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// Everything commissioning learned, for the file and the summary.
pub struct Measured {
    /// The rig's constants.
    pub info: RigInfo,
    /// What was applied.
    pub plan: Plan,
    /// Per commissioned axis.
    pub reports: Vec<AxisReport>,
    /// Findings before the procedure (constants, plan).
    pub findings: Vec<Finding>,
}

impl Measured {
    fn report(&self, axis: usize) -> Option<&AxisReport> {
        self.reports.iter().find(|r| r.axis == axis)
    }

    /// The other axis's gain with its encoder sign applied, when that sign is known.
    fn other_gain(&self, r: &AxisReport) -> Option<f64> {
        let raw = r.gain.as_ref()?.other_raw_mm_per_v?;
        let s = self.report(other(r.axis)).map_or(1, |o| o.encoder_sign);
        Some(raw * f64::from(s))
    }

    /// All findings, most severe first.
    pub fn all_findings(&self) -> Vec<&Finding> {
        let mut all: Vec<&Finding> = self
            .findings
            .iter()
            .chain(self.reports.iter().flat_map(|r| &r.findings))
            .collect();
        all.sort_by_key(|f| std::cmp::Reverse(f.severity));
        all
    }
}

const FILE_HEADER: &str = "\
# Rig file written by `rig commission` (open-loop bring-up of the two-mass rig).
#
# Keys. Arrays hold one value per axis: [axis 1 = M1, axis 2 = M2]; nan = not measured.
#   format                    this file's layout version
#   commissioned_at           when it was measured (UTC, the host's clock)
#   [rig]                     the constants the rig reported in its HELLO_ACK, as reported:
#     serial, protocol_version, schema_hash, sample_rate_hz, counts_per_rev, um_per_rev,
#     dac_bits, dac_full_scale_mv, v_clamp_mv, watchdog_ticks,
#     limit_lo_counts, limit_hi_counts (soft travel limits, encoder counts, raw direction);
#     m_per_count               derived: um_per_rev * 1e-6 / counts_per_rev [m]
#   [serial]                  the link, as a scenario's [serial] section takes it (copy it):
#     port, stale_ms (no sample this long stops the law), baud (ptys and USB CDC ignore it),
#     encoder_sign (as in [axes]: the host multiplies each axis's counts by it)
#   [procedure]               what was applied: jog_v [V], jog_s [s], settle_s [s],
#     max_travel_mm, dead_band_step_v [V], dead_band_hold_s [s], average_s [s] (window of
#     each settled position), gain_fractions (static-gain voltages as fractions of jog_v)
#   [axes]
#     commissioned            measured this time (--axis measures one)
#     moved                   +-jog_v moved the axis by 2 encoder counts or more
#     encoder_sign            +1: +V gave + counts (up); -1: backwards. Multiply the rig's counts
#                             of that axis by it (or swap the encoder's A/B and commission again)
#     jog_plus_mm, jog_minus_mm   largest displacement in the +jog_v and -jog_v jogs, as the
#                             encoder read it (raw direction) [mm]
#     dead_band_plus_v, dead_band_minus_v   smallest applied voltage that moved the axis 2
#                             counts beyond its rest band, up (+V) and down (-V, as a magnitude):
#                             DAC steps from 0 V, each held dead_band_hold_s [V]
#     dead_band_v             their mean: friction leaves a spring preload s at rest that helps
#                             one way and hinders the other, (Fc - s)/g and (Fc + s)/g average
#                             to Fc/g [V]
#     static_gain_mm_per_v    slope of the least-squares line through the settled (V, mm) points
#                             at 0 V and gain_fractions x jog_v (encoder_sign applied)
#     static_offset_mm        that line at 0 V [mm]
#     fit_residual_mm         RMS distance of the points from the line [mm]
#     incremental_gain_mm_per_v   slope between the two non-zero voltages only
#                             (every point is approached from below, from -jog_v up, so that
#                             friction leaves the same offset on each)
#     other_axis_gain_mm_per_v    the other axis's slope while this one was driven (its
#                             encoder_sign applied when known)
#     travel_seen_mm          [lowest, highest] position relative to the axis's start during its
#                             whole procedure (encoder_sign applied) [mm]
#     rest_noise_counts       encoder peak-to-peak at 0 V before the dead-band search
#   [[point]]                 each settled static-gain point: axis (1 or 2), volts (applied),
#                             mm (driven axis, encoder_sign applied), other_mm (raw), drift_counts
#   [[finding]]               what commissioning found: severity (note, warning, problem), text
";

/// The rig file's text.
pub fn rig_file_text(m: &Measured, serial: &SerialSection, date: &str) -> String {
    let h = &m.info.hello;
    let p = &m.plan;
    let per = |f: &dyn Fn(&AxisReport) -> String, none: &str| -> String {
        let v = [0, 1].map(|a| m.report(a).map_or_else(|| none.to_string(), f));
        format!("[{}, {}]", v[0], v[1])
    };
    let gain = |f: fn(&GainResult) -> f64| {
        move |r: &AxisReport| tf(r.gain.as_ref().map_or(f64::NAN, f), 4)
    };
    let mut s = String::from(FILE_HEADER);
    let _ = writeln!(s, "\nformat = 1\ncommissioned_at = {date}\n");
    let _ = writeln!(s, "[rig]");
    let _ = writeln!(s, "serial = {}", h.rig_serial);
    let _ = writeln!(s, "protocol_version = {}", h.protocol_version);
    let _ = writeln!(s, "schema_hash = \"{:#010x}\"", h.schema_hash);
    let _ = writeln!(s, "sample_rate_hz = {}", h.sample_rate_hz);
    let _ = writeln!(s, "counts_per_rev = {}", h.counts_per_rev);
    let _ = writeln!(s, "um_per_rev = {}", h.um_per_rev);
    let _ = writeln!(s, "m_per_count = {:e}", m.info.m_per_count);
    let _ = writeln!(s, "dac_bits = {}", h.dac_bits);
    let _ = writeln!(s, "dac_full_scale_mv = {}", h.dac_full_scale_mv);
    let _ = writeln!(s, "v_clamp_mv = {}", h.v_clamp_mv);
    let _ = writeln!(s, "watchdog_ticks = {}", h.watchdog_ticks);
    let _ = writeln!(
        s,
        "limit_lo_counts = {}",
        tarr(h.limit_lo_counts, |c| c.to_string())
    );
    let _ = writeln!(
        s,
        "limit_hi_counts = {}",
        tarr(h.limit_hi_counts, |c| c.to_string())
    );
    let _ = writeln!(s, "\n[serial]");
    let _ = writeln!(s, "port = {}", tstr(&serial.port));
    let _ = writeln!(s, "stale_ms = {}", tf(serial.stale_ms, 1));
    let _ = writeln!(s, "baud = {}", serial.baud);
    let _ = writeln!(
        s,
        "encoder_sign = {}",
        per(&|r| r.encoder_sign.to_string(), "1")
    );
    let _ = writeln!(s, "\n[procedure]");
    let _ = writeln!(s, "jog_v = {}", tf(p.jog_v, 3));
    let _ = writeln!(s, "jog_s = {}", tf(p.jog_s, 3));
    let _ = writeln!(s, "settle_s = {}", tf(p.settle_s, 3));
    let _ = writeln!(s, "max_travel_mm = {}", tf(p.max_travel_m * 1e3, 2));
    let _ = writeln!(s, "dead_band_step_v = {}", tf(p.dead_band_step_v, 4));
    let _ = writeln!(s, "dead_band_hold_s = {}", tf(DEAD_BAND_HOLD_S, 3));
    let _ = writeln!(s, "average_s = {}", tf(p.average_s(), 3));
    let _ = writeln!(
        s,
        "gain_fractions = [{}]",
        GAIN_FRACTIONS.map(|f| tf(f, 2)).join(", ")
    );
    let _ = writeln!(s, "\n[axes]");
    let _ = writeln!(s, "commissioned = {}", per(&|_| "true".into(), "false"));
    let _ = writeln!(
        s,
        "moved = {}",
        per(
            &|r| (r.direction != Direction::NoMotion).to_string(),
            "false"
        )
    );
    let _ = writeln!(
        s,
        "encoder_sign = {}",
        per(&|r| r.encoder_sign.to_string(), "1")
    );
    let _ = writeln!(s, "jog_plus_mm = {}", per(&|r| tf(r.jog_mm[0], 3), "nan"));
    let _ = writeln!(s, "jog_minus_mm = {}", per(&|r| tf(r.jog_mm[1], 3), "nan"));
    let opt = |v: Option<f64>| tf(v.unwrap_or(f64::NAN), 4);
    let _ = writeln!(
        s,
        "dead_band_v = {}",
        per(&|r| opt(r.dead_band.mean_v()), "nan")
    );
    let _ = writeln!(
        s,
        "dead_band_plus_v = {}",
        per(&|r| opt(r.dead_band.plus_v), "nan")
    );
    let _ = writeln!(
        s,
        "dead_band_minus_v = {}",
        per(&|r| opt(r.dead_band.minus_v), "nan")
    );
    let _ = writeln!(
        s,
        "static_gain_mm_per_v = {}",
        per(&gain(|g| g.fit.slope), "nan")
    );
    let _ = writeln!(
        s,
        "static_offset_mm = {}",
        per(&gain(|g| g.fit.intercept), "nan")
    );
    let _ = writeln!(
        s,
        "fit_residual_mm = {}",
        per(&gain(|g| g.fit.rms_residual), "nan")
    );
    let _ = writeln!(
        s,
        "incremental_gain_mm_per_v = {}",
        per(&gain(|g| g.incremental_mm_per_v.unwrap_or(f64::NAN)), "nan")
    );
    let _ = writeln!(
        s,
        "other_axis_gain_mm_per_v = {}",
        per(&|r| tf(m.other_gain(r).unwrap_or(f64::NAN), 4), "nan")
    );
    let _ = writeln!(
        s,
        "travel_seen_mm = {}",
        per(
            &|r| format!("[{}, {}]", tf(r.travel_mm[0], 3), tf(r.travel_mm[1], 3)),
            "[nan, nan]"
        )
    );
    let _ = writeln!(
        s,
        "rest_noise_counts = {}",
        per(&|r| tf(r.rest_noise_counts, 0), "nan")
    );
    for r in &m.reports {
        for pt in r.gain.iter().flat_map(|g| &g.points) {
            let _ = writeln!(
                s,
                "\n[[point]]\naxis = {}\nvolts = {}\nmm = {}\nother_mm = {}\ndrift_counts = {}",
                r.axis + 1,
                tf(pt.volts, 4),
                tf(pt.driven_mm, 4),
                tf(pt.other_raw_mm, 4),
                tf(pt.drift_counts, 2)
            );
        }
    }
    for f in m.all_findings() {
        let sev = match f.severity {
            Severity::Note => "note",
            Severity::Warning => "warning",
            Severity::Problem | Severity::Refusal => "problem",
        };
        let _ = writeln!(
            s,
            "\n[[finding]]\nseverity = \"{sev}\"\ntext = {}",
            tstr(&f.text)
        );
    }
    s
}

/// The summary table.
pub fn summary_text(m: &Measured) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n{:<8} {:<12} {:>16} {:>10} {:>12} {:>10} {:>12} {:>16}",
        "axis",
        "encoder",
        "jog +V/-V [mm]",
        "dead band",
        "gain [mm/V]",
        "residual",
        "other [mm/V]",
        "travel [mm]"
    );
    for r in &m.reports {
        let enc = match r.direction {
            Direction::Forward => "+1 ok".to_string(),
            Direction::Reversed => "-1 BACKWARDS".to_string(),
            Direction::NoMotion => "NO MOTION".to_string(),
            Direction::Inconsistent => format!("{:+} ?", r.encoder_sign),
        };
        let opt = |v: Option<f64>, d: usize| v.map_or_else(|| "-".to_string(), |x| tf(x, d));
        let g = r.gain.as_ref();
        let _ = writeln!(
            s,
            "{:<8} {:<12} {:>16} {:>10} {:>12} {:>10} {:>12} {:>16}",
            format!("{} (M{})", r.axis + 1, r.axis + 1),
            enc,
            format!("{:+.2} / {:+.2}", r.jog_mm[0], r.jog_mm[1]),
            opt(r.dead_band.mean_v(), 3) + " V",
            opt(g.map(|g| g.fit.slope), 3),
            opt(g.map(|g| g.fit.rms_residual), 3) + " mm",
            opt(m.other_gain(r), 3),
            format!("{:+.2} .. {:+.2}", r.travel_mm[0], r.travel_mm[1]),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commission::tests::{LSB, SpringRig, info, paper_compliance, plan, run};

    #[test]
    fn toml_floats() {
        assert_eq!(tf(-0.0001, 2), "0.00");
        assert_eq!(tf(-0.01, 2), "-0.01");
        assert_eq!(tf(f64::NAN, 2), "nan");
        assert_eq!(tf(f64::NEG_INFINITY, 2), "-inf");
        assert_eq!(tf(2.5, 0), "2");
    }

    #[test]
    fn rfc3339_dates() {
        assert_eq!(utc_rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
        assert_eq!(utc_rfc3339(4_102_444_799), "2099-12-31T23:59:59Z");
    }

    #[test]
    fn the_rig_file_parses_and_keeps_every_figure() {
        let c = paper_compliance();
        let mut rig = SpringRig::new(c, [0.2, 0.0]);
        rig.encoder_sign = [1.0, -1.0];
        let p = plan();
        let (r, _) = run(&mut rig, &p);
        let m = Measured {
            info: info(|_| {}),
            plan: p,
            reports: r.unwrap(),
            findings: vec![],
        };
        let text = rig_file_text(
            &m,
            &SerialSection::new("/dev/serial/by-id/usb-\"rig\""),
            "2026-12-16T10:00:00Z",
        );
        let t: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(t["format"].as_integer(), Some(1));
        assert!(t["commissioned_at"].as_datetime().is_some());
        assert_eq!(t["rig"]["sample_rate_hz"].as_integer(), Some(400));
        assert_eq!(
            t["serial"]["port"].as_str(),
            Some("/dev/serial/by-id/usb-\"rig\"")
        );
        // The [serial] section is a scenario's, as the header says (copy it): the host applies
        // the encoder sign it carries.
        let serial: SerialSection = t["serial"].clone().try_into().unwrap();
        assert_eq!(serial.encoder_sign, [1, -1]);
        assert_eq!(serial.port, "/dev/serial/by-id/usb-\"rig\"");
        let axes = &t["axes"];
        let ints = |k: &str| {
            axes[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_integer().unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(ints("encoder_sign"), vec![1, -1]);
        let db = axes["dead_band_v"].as_array().unwrap()[0]
            .as_float()
            .unwrap();
        assert!((db - 0.2).abs() < 3.0 * LSB, "{db}");
        let g = axes["static_gain_mm_per_v"].as_array().unwrap()[1]
            .as_float()
            .unwrap();
        assert!(g > 0.0, "the sign-corrected gain is positive: {g}");
        assert_eq!(t["point"].as_array().unwrap().len(), 6);
        assert!(
            t["finding"]
                .as_array()
                .unwrap()
                .iter()
                .any(|f| f["severity"].as_str() == Some("problem"))
        );
        // The header documents every key of [axes].
        for k in axes.as_table().unwrap().keys() {
            assert!(FILE_HEADER.contains(k.as_str()), "undocumented key {k}");
        }
    }
}
