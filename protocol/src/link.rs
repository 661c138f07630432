//! Host-side bookkeeping of the link, free of I/O: what the rig told us in HELLO_ACK, sequence and
//! time unwrapping, and the link statistics (RTT, jitter, drops, errors) that traces record.

use crate::codec::{DecodeStats, HelloAck};
use core::fmt;

/// Axes of this rig (M1, M2).
pub const AXES: usize = 2;

/// What the rig reported about itself in HELLO_ACK, in host units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigInfo {
    /// The raw HELLO_ACK.
    pub hello: HelloAck,
    /// Tick period [s] (1 / sample rate).
    pub dt_s: f64,
    /// Travel per encoder count [m].
    pub m_per_count: f64,
    /// The rig's voltage clamp [V].
    pub v_clamp_v: f64,
    /// Soft limits per axis [m], low then high.
    pub limits_m: [[f64; 2]; AXES],
}

impl RigInfo {
    /// From a HELLO_ACK. A zero sample rate is replaced by [`crate::RATE_HZ`] (400 Hz).
    pub fn from_hello_ack(a: &HelloAck) -> Self {
        let rate = if a.sample_rate_hz == 0 {
            f64::from(crate::RATE_HZ)
        } else {
            f64::from(a.sample_rate_hz)
        };
        let m_per_count = if a.counts_per_rev == 0 {
            0.0
        } else {
            f64::from(a.um_per_rev) * 1e-6 / f64::from(a.counts_per_rev)
        };
        let v_clamp_v = f64::from(a.v_clamp_mv.min(a.dac_full_scale_mv)) * 1e-3;
        let limits_m = [0, 1].map(|i| {
            [
                f64::from(a.limit_lo_counts[i]) * m_per_count,
                f64::from(a.limit_hi_counts[i]) * m_per_count,
            ]
        });
        RigInfo {
            hello: *a,
            dt_s: 1.0 / rate,
            m_per_count,
            v_clamp_v,
            limits_m,
        }
    }

    /// The rig's watchdog [s]: `watchdog_ticks` tick periods.
    pub fn watchdog_s(&self) -> f64 {
        f64::from(self.hello.watchdog_ticks) * self.dt_s
    }

    /// A command in volts as CMD millivolts: clamped to the rig's clamp (the host checks too),
    /// NaN and infinities as 0.
    pub fn command_mv(&self, volts: &[f64; AXES]) -> [i16; 2] {
        volts.map(|v| {
            let v = if v.is_finite() { v } else { 0.0 };
            let mv = libm::round(v.clamp(-self.v_clamp_v, self.v_clamp_v) * 1000.0);
            mv.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        })
    }
}

/// Unwraps a 16-bit sequence number into a 64-bit count (forward jumps < 32768).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqUnwrap {
    last: Option<u64>,
}

impl SeqUnwrap {
    /// The unwrapped value of `seq`, the nearest to the last one.
    pub fn unwrap(&mut self, seq: u16) -> u64 {
        let v = match self.last {
            None => u64::from(seq),
            Some(last) => {
                let delta = seq.wrapping_sub(last as u16) as i16;
                (last as i64 + i64::from(delta)).max(0) as u64
            }
        };
        self.last = Some(v);
        v
    }
}

/// Unwraps the rig's 32-bit microsecond clock into 64 bits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TimeUnwrap {
    last: Option<u64>,
}

impl TimeUnwrap {
    /// The unwrapped time [µs].
    pub fn unwrap(&mut self, t_us: u32) -> u64 {
        let v = match self.last {
            None => u64::from(t_us),
            Some(last) => {
                let delta = t_us.wrapping_sub(last as u32) as i32;
                (last as i64 + i64::from(delta)).max(0) as u64
            }
        };
        self.last = Some(v);
        v
    }
}

/// A histogram of durations in microseconds: 1 µs bins to 2 ms, 64 µs bins to 65.5 ms, one
/// overflow bin, plus the exact maximum. Quantiles are exact to the bin width.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    fine: [u32; FINE_US as usize],
    coarse: [u32; COARSE_BINS],
    overflow: u64,
    count: u64,
    sum_us: f64,
    sum_sq_us: f64,
    max_us: u64,
}

const FINE_US: u64 = 2048;
const COARSE_STEP_US: u64 = 64;
const COARSE_END_US: u64 = 65_536;
const COARSE_BINS: usize = ((COARSE_END_US - FINE_US) / COARSE_STEP_US) as usize;

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            fine: [0; FINE_US as usize],
            coarse: [0; COARSE_BINS],
            overflow: 0,
            count: 0,
            sum_us: 0.0,
            sum_sq_us: 0.0,
            max_us: 0,
        }
    }
}

impl Histogram {
    /// Adds one duration [µs].
    pub fn record(&mut self, us: u64) {
        self.count += 1;
        self.sum_us += us as f64;
        self.sum_sq_us += (us as f64) * (us as f64);
        self.max_us = self.max_us.max(us);
        if us < FINE_US {
            self.fine[us as usize] += 1;
        } else if us < COARSE_END_US {
            self.coarse[((us - FINE_US) / COARSE_STEP_US) as usize] += 1;
        } else {
            self.overflow += 1;
        }
    }

    /// Number of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest value [µs].
    pub fn max_us(&self) -> u64 {
        self.max_us
    }

    /// The mean [µs] (0 when empty).
    pub fn mean_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_us / self.count as f64
        }
    }

    /// The root mean square [µs] (0 when empty).
    pub fn rms_us(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            libm::sqrt(self.sum_sq_us / self.count as f64)
        }
    }

    /// The q-quantile (0 ≤ q ≤ 1) [µs]: the upper edge of the bin that holds it, capped at the
    /// maximum. 0 when empty.
    pub fn quantile_us(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = (libm::ceil(q.clamp(0.0, 1.0) * self.count as f64) as u64).max(1);
        let mut seen = 0u64;
        for (i, &c) in self.fine.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return (i as u64).min(self.max_us);
            }
        }
        for (i, &c) in self.coarse.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                return (FINE_US + (i as u64 + 1) * COARSE_STEP_US - 1).min(self.max_us);
            }
        }
        self.max_us
    }

    /// Values above `us` [µs] (exact at the fine bins' 1 µs; above 2048 µs to the 64 µs bin,
    /// a bin counted whole when its lower edge is above `us`).
    pub fn count_above_us(&self, us: u64) -> u64 {
        let mut n = 0u64;
        self.for_each_bin(|lo, _, c| {
            if lo > us {
                n += c;
            }
        });
        n
    }

    /// Calls `f(lo_us, hi_us, count)` for every non-empty bin, in order: values `lo_us ≤ v <
    /// hi_us` (the overflow bin has `hi_us` = the maximum + 1).
    pub fn for_each_bin(&self, mut f: impl FnMut(u64, u64, u64)) {
        for (i, &c) in self.fine.iter().enumerate() {
            if c > 0 {
                f(i as u64, i as u64 + 1, u64::from(c));
            }
        }
        for (i, &c) in self.coarse.iter().enumerate() {
            if c > 0 {
                let lo = FINE_US + i as u64 * COARSE_STEP_US;
                f(lo, lo + COARSE_STEP_US, u64::from(c));
            }
        }
        if self.overflow > 0 {
            f(COARSE_END_US, self.max_us + 1, self.overflow);
        }
    }

    /// Empties it (no allocation: the bins are zeroed in place).
    pub fn clear(&mut self) {
        self.fine.fill(0);
        self.coarse.fill(0);
        self.overflow = 0;
        self.count = 0;
        self.sum_us = 0.0;
        self.sum_sq_us = 0.0;
        self.max_us = 0;
    }

    /// Median, p99 and max [µs].
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            count: self.count,
            median_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: self.max_us,
            mean_us: self.mean_us(),
        }
    }
}

/// Median, p99, max and mean of a [`Histogram`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LatencySummary {
    /// Values recorded.
    pub count: u64,
    /// Median [µs].
    pub median_us: u64,
    /// 99th percentile [µs].
    pub p99_us: u64,
    /// Maximum [µs].
    pub max_us: u64,
    /// Mean [µs].
    pub mean_us: f64,
}

impl fmt::Display for LatencySummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "median {} µs, p99 {} µs, max {} µs (n = {})",
            self.median_us, self.p99_us, self.max_us, self.count
        )
    }
}

/// The link's state as the host sees it: for the viewer's link status.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LinkState {
    /// No port open (never connected, or the last one failed).
    #[default]
    Disconnected,
    /// Port open, HELLO sent, waiting for HELLO_ACK.
    Handshaking,
    /// Negotiated; samples arrive.
    Up,
    /// No sample for the stale limit (20 ms): the law must stop.
    Stale,
}

impl LinkState {
    /// A code for traces (`link_state`): 0 disconnected, 1 handshaking, 2 up, 3 stale.
    pub fn code(self) -> u8 {
        match self {
            LinkState::Disconnected => 0,
            LinkState::Handshaking => 1,
            LinkState::Up => 2,
            LinkState::Stale => 3,
        }
    }

    /// A word for the status line.
    pub fn text(self) -> &'static str {
        match self {
            LinkState::Disconnected => "disconnected",
            LinkState::Handshaking => "handshaking",
            LinkState::Up => "up",
            LinkState::Stale => "STALE",
        }
    }
}

/// Per-sample link figures: small and `Copy`, for one row of a trace.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinkTick {
    /// Rig-measured round trip of the CMD that started at this tick: its arrival at the rig minus
    /// its SAMPLE's tick [µs]; `None` when no command started at this tick. This is the figure the
    /// rig's deadline cares about (host compute included).
    pub rtt_us: Option<u32>,
    /// Host time from the previous sample's arrival to its CMD written [µs].
    pub answer_us: u32,
    /// |host arrival interval − rig tick interval| for this sample [µs]: link jitter.
    pub arrival_jitter_us: u32,
    /// |rig tick interval − nominal period| [µs]: the rig timer's own jitter.
    pub rig_jitter_us: u32,
    /// Samples lost on the link before this one (sequence gap), this tick.
    pub gap: u32,
    /// Samples skipped by the host before this one (it was late), this tick.
    pub skipped: u32,
    /// The rig counted a missed command at this tick.
    pub rig_cmd_missed: bool,
}

/// Cumulative link statistics, for the trace, the viewer and the reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkStats {
    /// SAMPLE frames received.
    pub samples: u64,
    /// CMD frames sent.
    pub commands_sent: u64,
    /// Sequence gaps seen (events).
    pub seq_gaps: u64,
    /// `link_lost_samples`: samples missing in those gaps (lost or corrupted on the link, or
    /// suppressed by a stalled link), cumulative over the session.
    pub link_lost_samples: u64,
    /// Samples never answered because a newer one was already waiting (the host was late),
    /// cumulative. Part of [`LinkStats::host_late_ticks`].
    pub host_skipped_samples: u64,
    /// Answers written later than the answer budget (2 ms) after their sample arrived,
    /// cumulative. Part of [`LinkStats::host_late_ticks`].
    pub host_late_answers: u64,
    /// SAMPLEs received with the CMD_MISSED bit set, this session (the rig's own counter is
    /// [`LinkStats::rig_missed_cmds`]; the two differ by misses in samples lost on the link and
    /// by misses before the session).
    pub rig_missed_cmds_seen: u64,
    /// `rig_missed_cmds`: the rig's cumulative count of commands that did not arrive in time, as
    /// of the last SAMPLE received (SAMPLE `missed_cmds`: counted by the rig since it booted,
    /// saturating at 65535).
    pub rig_missed_cmds: u64,
    /// `rig_late_ticks`: the rig's cumulative count of its own late ticks (processing started
    /// more than half a period after schedule), as of the last SAMPLE received (SAMPLE
    /// `late_ticks`: counted by the rig since it booted, saturating at 65535).
    pub rig_late_ticks: u64,
    /// Frames rejected by the host's decoder, by kind.
    pub decode: DecodeStats,
    /// Times the link went stale.
    pub stale_events: u64,
    /// Times the port was lost (hang-up, read or write error).
    pub disconnects: u64,
    /// Successful re-handshakes after a disconnect.
    pub reconnects: u64,
    /// Port open or handshake attempts that failed.
    pub failed_attempts: u64,
    /// Writes that timed out (the frame was dropped, the port kept).
    pub write_timeouts: u64,
    /// Rig-measured round trip (SAMPLE tick → CMD arrival) [µs].
    pub rtt: Histogram,
    /// Host answer time (SAMPLE arrival → CMD written) [µs].
    pub answer: Histogram,
    /// Arrival jitter [µs] (see [`LinkTick::arrival_jitter_us`]).
    pub arrival_jitter: Histogram,
    /// Rig timer jitter [µs].
    pub rig_jitter: Histogram,
    /// The latest per-sample figures.
    pub last: LinkTick,
}

impl LinkStats {
    /// `host_late_ticks`: ticks the host did not answer in time, cumulative over the session:
    /// answers written after the answer budget ([`LinkStats::host_late_answers`]) plus samples
    /// never answered because a newer one was waiting ([`LinkStats::host_skipped_samples`]).
    pub fn host_late_ticks(&self) -> u64 {
        self.host_late_answers + self.host_skipped_samples
    }

    /// `frame_errors`: frames the host's decoder rejected, all kinds.
    pub fn frame_errors(&self) -> u64 {
        self.decode.errors()
    }
}

/// A one-paragraph human-readable report, in the names of docs/design.md's timing vocabulary.
impl fmt::Display for LinkStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "samples {}, commands {}, host_late_ticks {} (late answers {}, skipped samples {}), \
             rig_missed_cmds {} (seen in this session's samples {}), rig_late_ticks {}, \
             link_lost_samples {} in {} gaps, frame_errors {} (crc {}, cobs {}, length {}, \
             type {}, field {}, oversize {}), stale {}, disconnects {}, reconnects {}, write \
             timeouts {}; rtt [{}]; host answer [{}]; arrival jitter [{}]; rig jitter [{}]",
            self.samples,
            self.commands_sent,
            self.host_late_ticks(),
            self.host_late_answers,
            self.host_skipped_samples,
            self.rig_missed_cmds,
            self.rig_missed_cmds_seen,
            self.rig_late_ticks,
            self.link_lost_samples,
            self.seq_gaps,
            self.decode.errors(),
            self.decode.crc_errors,
            self.decode.cobs_errors,
            self.decode.length_errors,
            self.decode.unknown_type,
            self.decode.field_errors,
            self.decode.oversize,
            self.stale_events,
            self.disconnects,
            self.reconnects,
            self.write_timeouts,
            self.rtt.summary(),
            self.answer.summary(),
            self.arrival_jitter.summary(),
            self.rig_jitter.summary(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seq_and_time_unwrap_across_the_wrap() {
        let mut s = SeqUnwrap::default();
        assert_eq!(s.unwrap(65534), 65534);
        assert_eq!(s.unwrap(65535), 65535);
        assert_eq!(s.unwrap(1), 65537);
        assert_eq!(s.unwrap(0), 65536);
        let mut t = TimeUnwrap::default();
        assert_eq!(t.unwrap(u32::MAX - 100), u64::from(u32::MAX) - 100);
        assert_eq!(t.unwrap(2400), u64::from(u32::MAX) + 2401);
    }

    #[test]
    fn histogram_quantiles() {
        let mut h = Histogram::default();
        for us in 1..=100 {
            h.record(us);
        }
        assert_eq!(h.quantile_us(0.5), 50);
        assert_eq!(h.quantile_us(0.99), 99);
        assert_eq!(h.max_us(), 100);
        h.record(10_000);
        h.record(1_000_000);
        assert_eq!(h.quantile_us(1.0), 1_000_000);
        assert_eq!(h.summary().max_us, 1_000_000);
        assert!((Histogram::default().mean_us()).abs() < 1e-12);
    }

    /// The bins a histogram reports hold every value once, each inside its bin's edges, and
    /// the count above a threshold matches the values themselves.
    #[test]
    fn histogram_bins_cover_every_value_and_count_above_a_threshold() {
        let values = [
            0u64, 3, 3, 2047, 2048, 2111, 2112, 2600, 9_999, 65_535, 65_536, 200_000,
        ];
        let mut h = Histogram::default();
        for v in values {
            h.record(v);
        }
        let mut bins = [(0u64, 0u64, 0u64); 16];
        let mut n = 0;
        h.for_each_bin(|lo, hi, c| {
            bins[n] = (lo, hi, c);
            n += 1;
        });
        let bins = &bins[..n];
        assert_eq!(bins.iter().map(|b| b.2).sum::<u64>(), values.len() as u64);
        for v in values {
            let holding: u64 = bins
                .iter()
                .filter(|(lo, hi, _)| *lo <= v && v < *hi)
                .map(|b| b.2)
                .sum();
            assert!(holding >= 1, "{v} in a bin: {bins:?}");
        }
        assert!(
            bins.windows(2).all(|w| w[0].1 <= w[1].0),
            "in order: {bins:?}"
        );
        assert_eq!(bins[1], (3, 4, 2));
        // Above the 2.5 ms tick: 2600 (its 64 µs bin starts at 2560), 9999, and the rest.
        assert_eq!(h.count_above_us(2500), 5);
        assert_eq!(h.count_above_us(0), values.len() as u64 - 1);
        h.clear();
        assert_eq!((h.count(), h.max_us(), h.count_above_us(0)), (0, 0, 0));
        assert_eq!(h, Histogram::default());
    }

    #[test]
    fn host_clamps_commands_to_the_rig_clamp() {
        let cfg = crate::rig_side::RigConfig {
            v_clamp_mv: 5000,
            ..Default::default()
        };
        let info = RigInfo::from_hello_ack(&cfg.hello_ack(1, 0, crate::codec::HelloResult::Ok));
        assert_eq!(info.command_mv(&[7.0, -1.2345]), [5000, -1235]);
        assert_eq!(info.command_mv(&[f64::NAN, f64::NEG_INFINITY]), [0, 0]);
        assert!((info.dt_s - 0.0025).abs() < 1e-12);
        assert!((info.m_per_count - 62.832e-3 / 1600.0).abs() < 1e-12);
    }
}
