//! The loop's timing as histograms, for the viewer's Timing panel (View ▸ Timing): the way
//! QUARC's and Simulink Real-Time's task execution time (TET) and cyclictest's latency histogram
//! show a real-time loop.
//!
//! Three times, each in µs:
//! * the law's compute per tick (`law_compute_s`: `ControlLaw::step` on the wall clock);
//! * the host's answer (`host_answer_s`: a sample decoded → its command handed to the port, the
//!   law included; physical rigs only);
//! * the round trip (`rtt_s`: the rig's tick → its command's arrival, as the rig measures it;
//!   physical rigs only).
//!
//! The loop thread keeps them in [`TimingHistograms`]: fixed-size [`Histogram`]s (1 µs bins to
//! 2 ms, 64 µs bins to 65.5 ms), allocated once, recorded into at each tick without allocating
//! or locking. Each is kept twice: over the whole run (since the loop's last reset) and over the
//! window since the panel's "Reset window" (a cyclictest-style restart of the statistics, so a
//! user can watch one change: close a program, move a window). At each timing window (2 Hz) the
//! loop folds them into a [`TimingView`] (display bins on a log time axis, median, p99, max and
//! the deadline misses), which the UI reads from the snapshot. A replay builds the same view
//! from the trace's columns.

pub use controller::bridge::link::Histogram;

/// Display bins per decade of the log time axis.
pub const BINS_PER_DECADE: usize = 10;
/// Decades shown: 1 µs to 100 ms.
pub const DECADES: usize = 5;
/// The display bins: one below 1 µs (`[0, 1)`), [`DECADES`] × [`BINS_PER_DECADE`] log-spaced
/// bins from 1 µs to 100 ms, one at and above 100 ms.
pub const DISPLAY_BINS: usize = DECADES * BINS_PER_DECADE + 2;

/// The display bins' edges [µs]: `[0, 1, 10^0.1, …, 10^5, ∞]` (bin k is `[edge k, edge k+1)`).
pub fn bin_edges_us() -> [f64; DISPLAY_BINS + 1] {
    let mut e = [0.0; DISPLAY_BINS + 1];
    for (k, v) in e.iter_mut().enumerate().skip(1) {
        *v = 10f64.powf((k - 1) as f64 / BINS_PER_DECADE as f64);
    }
    e[DISPLAY_BINS] = f64::INFINITY;
    e
}

/// The display bin of a value of `us` µs (whole µs, as [`Histogram`] records them).
pub fn display_bin(us: u64) -> usize {
    display_bin_in(&bin_edges_us(), us)
}

/// [`display_bin`] on edges computed once ([`bin_edges_us`]).
fn display_bin_in(edges: &[f64; DISPLAY_BINS + 1], us: u64) -> usize {
    if us == 0 {
        return 0;
    }
    // The smallest k with 10^(k/10) > us, found on the edges themselves so that a value on an
    // edge (10 µs, 100 µs) lands in the bin that starts there.
    let v = us as f64;
    edges[1..DISPLAY_BINS]
        .partition_point(|e| *e <= v)
        .min(DISPLAY_BINS - 1)
}

/// One histogram's figures [µs], for one span (the run, or the window).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStats {
    /// Values recorded.
    pub count: u64,
    /// Median [µs] (to the histogram's bin: 1 µs below 2 ms, 64 µs above).
    pub median_us: u64,
    /// 99th percentile [µs].
    pub p99_us: u64,
    /// Maximum [µs] (exact).
    pub max_us: u64,
    /// Values over the tick period (2.5 ms): deadline misses of this time.
    pub over_period: u64,
    /// Counts per display bin ([`bin_edges_us`]).
    pub bins: [u64; DISPLAY_BINS],
}

impl Default for TimeStats {
    fn default() -> Self {
        TimeStats {
            count: 0,
            median_us: 0,
            p99_us: 0,
            max_us: 0,
            over_period: 0,
            bins: [0; DISPLAY_BINS],
        }
    }
}

impl TimeStats {
    /// The figures of `h`, with the misses over `period_us` counted. Walks the histogram's
    /// 3,040 bins up to three times: once per timing window, never per tick (the six of a view
    /// took 0.09–0.11 ms on the shared 2-core build machine: `cargo bench -p render --bench
    /// store -- timing/`).
    pub fn of(h: &Histogram, period_us: u64) -> Self {
        let edges = bin_edges_us();
        let mut bins = [0u64; DISPLAY_BINS];
        let mut over_period = 0;
        // One pass for the display bins and the misses (as `Histogram::count_above_us`).
        h.for_each_bin(|lo, _, c| {
            bins[display_bin_in(&edges, lo)] += c;
            if lo > period_us {
                over_period += c;
            }
        });
        TimeStats {
            count: h.count(),
            median_us: h.quantile_us(0.5),
            p99_us: h.quantile_us(0.99),
            max_us: h.max_us(),
            over_period,
            bins,
        }
    }
}

/// One time's figures over the run and over the window since the last "Reset window" (`None`
/// in a replay, whose one span is the whole trace).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimeRow {
    /// Since the loop's last reset (a replay: the whole trace).
    pub run: TimeStats,
    /// Since the window's reset.
    pub window: Option<TimeStats>,
}

/// The deadline counters of the timing vocabulary (docs/design.md §11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeadlineCounters {
    /// `host_late_ticks`: samples the host answered after its 2 ms budget, or skipped.
    pub host_late_ticks: u64,
    /// `rig_missed_cmds`: commands the rig did not receive in time (its own count).
    pub rig_missed_cmds: u64,
    /// `rig_late_ticks`: the rig's ticks that started over half a period late.
    pub rig_late_ticks: u64,
}

impl DeadlineCounters {
    /// What grew from `base` to `self` (a counter that went back, a rig that rebooted, counts
    /// from 0).
    pub fn since(&self, base: &DeadlineCounters) -> DeadlineCounters {
        let d = |now: u64, then: u64| if now >= then { now - then } else { now };
        DeadlineCounters {
            host_late_ticks: d(self.host_late_ticks, base.host_late_ticks),
            rig_missed_cmds: d(self.rig_missed_cmds, base.rig_missed_cmds),
            rig_late_ticks: d(self.rig_late_ticks, base.rig_late_ticks),
        }
    }
}

/// What the Timing panel draws, built by the loop thread at each timing window (or from a
/// trace by a replay).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimingView {
    /// The law's compute per tick.
    pub law: TimeRow,
    /// The host's answer per answered sample (physical rigs and their traces; `None` otherwise).
    pub answer: Option<TimeRow>,
    /// The rig-measured round trip (physical rigs and their traces; `None` otherwise).
    pub rtt: Option<TimeRow>,
    /// The deadline counters over the run and over the window (physical rigs).
    pub counters: Option<(DeadlineCounters, Option<DeadlineCounters>)>,
    /// The tick period, the deadline line [µs].
    pub period_us: u64,
    /// The rig's watchdog, the other line [µs] (`None`: no rig, or not known yet).
    pub watchdog_us: Option<u64>,
    /// Session time the window started at [s].
    pub window_from_s: f64,
    /// Ticks the view covers (the run).
    pub ticks: u64,
    /// Built from a recorded trace.
    pub replay: bool,
}

/// Which of the three times.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeKind {
    /// The law's compute.
    Law,
    /// The host's answer.
    Answer,
    /// The round trip.
    RoundTrip,
}

impl TimeKind {
    /// All three, in the panel's order.
    pub const ALL: [TimeKind; 3] = [TimeKind::Law, TimeKind::Answer, TimeKind::RoundTrip];

    /// The panel's heading.
    pub fn title(self) -> &'static str {
        match self {
            TimeKind::Law => "law compute",
            TimeKind::Answer => "host answer",
            TimeKind::RoundTrip => "round trip",
        }
    }

    /// What it measures, for the tooltip.
    pub fn help(self) -> &'static str {
        match self {
            TimeKind::Law => {
                "The law's compute per tick (law_compute_s): the estimator, the redesign and the \
                 control law, on the wall clock"
            }
            TimeKind::Answer => {
                "The host's answer (host_answer_s): from a sample decoded to its command handed \
                 to the port, the law included. Over the 2 ms budget it counts in \
                 host_late_ticks; over the 2.5 ms period the command misses the rig's next tick"
            }
            TimeKind::RoundTrip => {
                "The round trip the rig measures (rtt_s): its tick (SAMPLE sent) to the CMD's \
                 arrival, the link both ways and the host's answer included. Over 2.5 ms the \
                 rig misses the command (rig_missed_cmds); for its whole watchdog it trips"
            }
        }
    }
}

impl TimingView {
    /// The row of `kind`, if this view has it.
    pub fn row(&self, kind: TimeKind) -> Option<&TimeRow> {
        match kind {
            TimeKind::Law => Some(&self.law),
            TimeKind::Answer => self.answer.as_ref(),
            TimeKind::RoundTrip => self.rtt.as_ref(),
        }
    }

    /// The view of a recorded trace's columns [s] (NaN cells skipped): `law_compute_s`,
    /// `host_answer_s` and `rtt_s` (the last two `None` in a simulated run's trace), and the
    /// deadline counters of its last sample row.
    pub fn from_columns(
        compute_s: &[f64],
        answer_s: Option<&[f64]>,
        rtt_s: Option<&[f64]>,
        counters: Option<DeadlineCounters>,
        watchdog_us: Option<u64>,
    ) -> Self {
        let period_us = tick_us();
        let hist = |v: &[f64]| {
            let mut h = Box::<Histogram>::default();
            for x in v {
                if let Some(us) = whole_us(x * 1e6) {
                    h.record(us);
                }
            }
            h
        };
        let row = |v: &[f64]| TimeRow {
            run: TimeStats::of(&hist(v), period_us),
            window: None,
        };
        TimingView {
            law: row(compute_s),
            answer: answer_s.map(row),
            rtt: rtt_s.map(row),
            counters: counters.map(|c| (c, None)),
            period_us,
            watchdog_us,
            window_from_s: 0.0,
            ticks: compute_s.iter().filter(|v| v.is_finite()).count() as u64,
            replay: true,
        }
    }
}

/// The tick period [µs] (2500).
fn tick_us() -> u64 {
    (controller::io::TICK_S * 1e6).round() as u64
}

/// A duration [µs] as the whole µs the histograms record (rounded; `None` for NaN or below 0).
fn whole_us(us: f64) -> Option<u64> {
    (us.is_finite() && us >= 0.0).then(|| us.round() as u64)
}

/// The loop thread's histograms: the three times over the run and over the window. Allocated
/// once ([`TimingHistograms::new`]); [`TimingHistograms::record`] neither allocates nor locks.
#[derive(Debug)]
pub struct TimingHistograms {
    /// Since the loop's last reset: law, answer, round trip.
    run: [Box<Histogram>; 3],
    /// Since the window's reset: law, answer, round trip.
    window: [Box<Histogram>; 3],
    /// The counters when the window was reset.
    base: DeadlineCounters,
    /// Session time of the window's reset [s].
    window_from_s: f64,
    /// Ticks recorded since the loop's reset.
    ticks: u64,
}

impl Default for TimingHistograms {
    fn default() -> Self {
        Self::new()
    }
}

impl TimingHistograms {
    /// Empty histograms (six of about 12 kB, on the heap).
    pub fn new() -> Self {
        TimingHistograms {
            run: std::array::from_fn(|_| Box::default()),
            window: std::array::from_fn(|_| Box::default()),
            base: DeadlineCounters::default(),
            window_from_s: 0.0,
            ticks: 0,
        }
    }

    /// One tick: the law's compute [µs], and on a physical rig the host's answer and the round
    /// trip the rig measured [µs], when this tick has them.
    pub fn record(&mut self, law_us: f64, answer_us: Option<u32>, rtt_us: Option<u32>) {
        self.ticks += 1;
        let values = [
            whole_us(law_us),
            answer_us.map(u64::from),
            rtt_us.map(u64::from),
        ];
        for (k, v) in values.into_iter().enumerate() {
            if let Some(us) = v {
                self.run[k].record(us);
                self.window[k].record(us);
            }
        }
    }

    /// The round trips since the loop's reset (the status line's quantiles).
    pub fn run_rtt(&self) -> &Histogram {
        &self.run[2]
    }

    /// Starts the window over at session time `t_s` [s], with the deadline counters as they are
    /// now (`counters`).
    pub fn reset_window(&mut self, t_s: f64, counters: DeadlineCounters) {
        for h in &mut self.window {
            h.clear();
        }
        self.base = counters;
        self.window_from_s = t_s;
    }

    /// Starts everything over (the loop's reset: t = 0, new counters).
    pub fn reset(&mut self) {
        for h in &mut self.run {
            h.clear();
        }
        self.ticks = 0;
        self.reset_window(0.0, DeadlineCounters::default());
    }

    /// The view now. `physical`: a rig behind a link (the answer and round-trip rows, the
    /// counters `counters`, the watchdog `watchdog_us`); otherwise the law's compute only.
    pub fn view(
        &self,
        physical: bool,
        counters: DeadlineCounters,
        watchdog_us: Option<u64>,
    ) -> TimingView {
        let period_us = tick_us();
        let row = |k: usize| TimeRow {
            run: TimeStats::of(&self.run[k], period_us),
            window: Some(TimeStats::of(&self.window[k], period_us)),
        };
        TimingView {
            law: row(0),
            answer: physical.then(|| row(1)),
            rtt: physical.then(|| row(2)),
            counters: physical.then(|| (counters, Some(counters.since(&self.base)))),
            period_us,
            watchdog_us: watchdog_us.filter(|w| *w > 0),
            window_from_s: self.window_from_s,
            ticks: self.ticks,
            replay: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn display_bins_are_log_spaced_and_a_value_on_an_edge_starts_its_bin() {
        let e = bin_edges_us();
        assert_eq!(e[0], 0.0);
        assert_eq!(e[1], 1.0);
        assert!((e[11] - 10.0).abs() < 1e-9);
        assert!(e[DISPLAY_BINS].is_infinite());
        assert_eq!(display_bin(0), 0);
        assert_eq!(display_bin(1), 1);
        assert_eq!(display_bin(10), 11);
        assert_eq!(display_bin(9), 10);
        assert_eq!(display_bin(100_000), DISPLAY_BINS - 1);
        assert_eq!(display_bin(u64::MAX), DISPLAY_BINS - 1);
        for us in [1u64, 2, 7, 99, 100, 2500, 9_999, 10_000, 65_000] {
            let k = display_bin(us);
            assert!(
                e[k] <= us as f64 && (us as f64) < e[k + 1],
                "{us} µs in bin {k}"
            );
        }
    }

    /// Against a known distribution: 100,000 draws, 98 % uniform on [100, 300) µs and 2 %
    /// uniform on [3000, 5000) µs (a tail over the period). The exact quantiles: the median
    /// 100 + 200 · 0.5/0.98 = 202.0 µs; p99 in the tail's middle, 3000 + 2000 · (0.99 −
    /// 0.98)/0.02 = 4000 µs; exactly the tail's draws over 2.5 ms. Allowed: the histogram's bin
    /// (1 µs; 64 µs above 2 ms) and the sampling error (the median's about ±0.6 µs, p99's about
    /// ±45 µs: the tail holds 2000 ± 44 draws), at three standard deviations.
    #[test]
    fn the_snapshot_quantiles_match_a_known_distribution() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
        let mut h = TimingHistograms::new();
        let mut tail = 0u64;
        let mut max = 0u32;
        for _ in 0..100_000 {
            let rtt = if rng.random::<f64>() < 0.02 {
                tail += 1;
                rng.random_range(3000..5000)
            } else {
                rng.random_range(100..300)
            };
            max = max.max(rtt);
            let law_us = rng.random_range(5.0..15.0);
            h.record(law_us, Some(rtt), Some(rtt));
        }
        let v = h.view(true, DeadlineCounters::default(), Some(10_000));
        let r = v.rtt.expect("a physical view has the round trip").run;
        assert_eq!(r.count, 100_000);
        assert!(
            (r.median_us as f64 - 202.0).abs() <= 3.0,
            "median {}",
            r.median_us
        );
        assert!(
            (r.p99_us as f64 - 4000.0).abs() <= 3.0 * 45.0 + 64.0,
            "p99 {}",
            r.p99_us
        );
        assert_eq!(r.max_us, u64::from(max));
        assert_eq!(
            r.over_period, tail,
            "every draw over 2.5 ms, and only those"
        );
        assert_eq!(r.bins.iter().sum::<u64>(), 100_000);
        // The bins hold the draws where they are: nothing below 100 µs or between 300 µs and
        // 3 ms.
        let e = bin_edges_us();
        for (k, c) in r.bins.iter().enumerate() {
            if e[k + 1] <= 100.0 || (e[k] >= 300.0 && e[k + 1] <= 3000.0) {
                assert_eq!(*c, 0, "bin {k} [{}, {}) µs", e[k], e[k + 1]);
            }
        }
        // The law's compute: uniform on [5, 15) µs, rounded to whole µs.
        assert!(
            (9..=11).contains(&v.law.run.median_us),
            "{}",
            v.law.run.median_us
        );
        assert_eq!(v.law.run.over_period, 0);
        assert_eq!(v.watchdog_us, Some(10_000));
    }

    #[test]
    fn the_window_starts_over_and_the_run_goes_on_and_a_simulated_view_has_the_law_only() {
        let mut h = TimingHistograms::new();
        for _ in 0..10 {
            h.record(20.0, Some(3000), Some(3100));
        }
        let before = DeadlineCounters {
            host_late_ticks: 10,
            rig_missed_cmds: 4,
            rig_late_ticks: 1,
        };
        h.reset_window(1.25, before);
        for _ in 0..5 {
            h.record(20.0, Some(100), Some(200));
        }
        let now = DeadlineCounters {
            host_late_ticks: 12,
            rig_missed_cmds: 4,
            rig_late_ticks: 3,
        };
        let v = h.view(true, now, None);
        let a = v.answer.expect("physical");
        assert_eq!((a.run.count, a.run.over_period), (15, 10));
        let w = a.window.expect("live views have a window");
        assert_eq!((w.count, w.over_period, w.max_us), (5, 0, 100));
        assert_eq!(v.window_from_s, 1.25);
        let (run, window) = v.counters.expect("physical");
        assert_eq!(run, now);
        assert_eq!(
            window,
            Some(DeadlineCounters {
                host_late_ticks: 2,
                rig_missed_cmds: 0,
                rig_late_ticks: 2
            })
        );
        let sim = h.view(false, DeadlineCounters::default(), Some(10_000));
        assert!(sim.answer.is_none() && sim.rtt.is_none() && sim.counters.is_none());
        assert_eq!(sim.law.run.count, 15);
        h.reset();
        let v = h.view(false, DeadlineCounters::default(), None);
        assert_eq!((v.law.run.count, v.ticks), (0, 0));
    }

    #[test]
    fn a_replay_view_reads_the_columns_in_seconds_and_skips_empty_cells() {
        let compute = [10e-6, f64::NAN, 12e-6, 11e-6];
        let answer = [100e-6, 3e-3, f64::NAN, 120e-6];
        let v = TimingView::from_columns(&compute, Some(&answer), None, None, Some(10_000));
        assert!(v.replay);
        assert_eq!((v.law.run.count, v.law.run.median_us), (3, 11));
        let a = v.answer.expect("the column is there");
        assert_eq!((a.run.count, a.run.over_period, a.run.max_us), (3, 1, 3000));
        assert!(a.window.is_none());
        assert!(v.rtt.is_none());
        assert_eq!(v.ticks, 3);
    }
}
