//! A bounded, in-memory time-series store with per-channel min/max pyramids.
//!
//! The loop thread appends one row per tick (a time in seconds and one value per channel); the UI
//! asks for a time window at a pixel width and gets back at most two points per pixel column: the
//! minimum and the maximum of the raw samples in that column, in time order, each a real sample
//! `[t_s, value]`. An hour at 400 Hz (1.44 M rows) costs the same per frame as ten seconds.
//!
//! # Layout
//! Rows live in chunks of [`CHUNK_ROWS`] rows. A chunk holds the shared time column and, per
//! channel, the raw values plus a pyramid of min/max buckets: level 0 aggregates
//! [`BASE_BUCKET_ROWS`] raw samples, level 1 twice that, and so on up to the whole chunk. A range
//! query is a segment-tree walk: raw samples at the ragged ends, then the coarsest buckets that fit.
//! The pyramid starts at 8× (not 2×): the 2× and 4× levels would cost as much memory as the raw
//! data again, and scanning at most 2 × 8 raw samples at each column end is cheaper than the
//! lookups it would save.
//!
//! Bounded: when the store holds more than `max_rows` rows plus one chunk, the oldest chunk is
//! dropped and its buffers are reused for the next one, so the loop thread never reallocates a
//! large array. Memory for 8 channels × 1 h at 400 Hz is about 170 MB (see [`SampleStore::memory_bytes`]).
//!
//! # Threads
//! [`SharedStore`] is an `Arc<RwLock<SampleStore>>`. The loop thread writes through a
//! [`StoreWriter`], which never blocks: it stages rows locally and moves them into the store only
//! when `try_write` succeeds, so a UI frame holding the read lock (a query takes well under a
//! millisecond) only delays rows by a tick or two, and a tick is never held up. The UI takes the
//! read lock only to copy the decimated points out, then draws without it. Compared with an
//! unbounded channel drained by the UI, this keeps memory bounded when the UI stops drawing frames
//! (minimised window) and lets headless code query the same store.
//!
//! The core ([`SampleStore`]) is plain Rust with no egui types.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, RwLock, RwLockReadGuard, RwLockWriteGuard, TryLockError};

/// Rows per chunk (2^15 = 32 768 rows, 82 s at 400 Hz).
pub const CHUNK_ROWS: usize = 1 << 15;
/// Raw samples aggregated by one bucket of the finest pyramid level.
pub const BASE_BUCKET_ROWS: usize = 8;
const BASE_LOG2: u32 = BASE_BUCKET_ROWS.trailing_zeros();
/// Number of pyramid levels: 8, 16, …, [`CHUNK_ROWS`] samples per bucket.
const LEVELS: usize = (CHUNK_ROWS.trailing_zeros() - BASE_LOG2 + 1) as usize;

/// Errors of the store.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StoreError {
    /// A row had a different number of values than the store has channels.
    #[error("row has {got} values but the store has {expected} channels")]
    WrongRowLength {
        /// Channels in the store.
        expected: usize,
        /// Values in the row.
        got: usize,
    },
    /// A row's time was before the previous row's, or not finite.
    #[error("row time {t_s} s is not finite or is before the previous row's {last_s} s")]
    TimeNotMonotonic {
        /// The rejected time [s].
        t_s: f64,
        /// The previous row's time [s].
        last_s: f64,
    },
    /// A channel id out of range.
    #[error("no channel {0}")]
    NoSuchChannel(usize),
}

/// Index of a channel in a store, in the order of [`StoreConfig::channels`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(pub usize);

/// Name and unit of a channel (the unit is shown on axes and in hover readouts).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Display name, e.g. `"x1"`.
    pub name: String,
    /// Unit, e.g. `"mm"` or `"V"`.
    pub unit: String,
}

impl ChannelSpec {
    /// A channel with a name and a unit.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// Configuration of a [`SampleStore`].
#[derive(Debug, Clone, PartialEq)]
pub struct StoreConfig {
    /// The channels, in row order.
    pub channels: Vec<ChannelSpec>,
    /// The store keeps at least the latest `max_rows` rows and at most `max_rows` + [`CHUNK_ROWS`].
    /// Default: one hour at 400 Hz (1 440 000).
    pub max_rows: usize,
}

impl StoreConfig {
    /// One hour at 400 Hz of the given channels.
    pub fn new(channels: Vec<ChannelSpec>) -> Self {
        Self {
            channels,
            max_rows: 3600 * 400,
        }
    }

    /// Keeps at least `max_rows` rows.
    #[must_use]
    pub fn with_max_rows(mut self, max_rows: usize) -> Self {
        self.max_rows = max_rows;
        self
    }
}

/// A time window `[start_s, end_s)` [s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeWindow {
    /// Start of the window [s].
    pub start_s: f64,
    /// End of the window [s].
    pub end_s: f64,
}

impl TimeWindow {
    /// The window `[start_s, end_s)`.
    pub fn new(start_s: f64, end_s: f64) -> Self {
        Self { start_s, end_s }
    }

    /// The `length_s` seconds that end at `end_s`.
    pub fn ending_at(end_s: f64, length_s: f64) -> Self {
        Self {
            start_s: end_s - length_s,
            end_s,
        }
    }

    /// Length [s].
    pub fn length_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

/// The left edges of `columns` equal pixel columns over `window`, plus the right edge of the
/// last one (`columns + 1` values [s]). Column `c` holds the samples with
/// `edges[c] <= t < edges[c + 1]`. Both the store and its tests use exactly this arithmetic.
pub fn column_edges_s(window: TimeWindow, columns: usize) -> Vec<f64> {
    let w = window.length_s();
    (0..=columns)
        .map(|c| {
            if c == columns {
                window.end_s
            } else {
                window.start_s + w * (c as f64) / (columns as f64)
            }
        })
        .collect()
}

/// One extreme sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t_s: f64,
    /// Value, in the channel's unit.
    pub value: f64,
}

/// Minimum and maximum of the samples in one pixel column. NaN values count as missing: a column
/// of only NaN has NaN extremes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnExtrema {
    /// The smallest sample (one of them if several are equal).
    pub min: Sample,
    /// The largest sample (one of them if several are equal).
    pub max: Sample,
    /// Raw samples in the column.
    pub samples: usize,
}

/// "No sample" row index of an [`Ext`].
const NONE: usize = usize::MAX;

/// Running extreme: value and row index ([`NONE`] while no non-NaN sample was seen).
#[derive(Debug, Clone, Copy)]
struct Ext {
    v: f64,
    i: usize,
}

/// Running min and max. The empty value (+∞ / −∞, no index) is the identity of [`Acc::merge`],
/// and NaN never wins a comparison, so NaN samples count as missing without extra branches. The
/// merges are written so that they compile to conditional moves: the query walks are bound by
/// memory latency, and mispredicted branches on random data would flush the loads in flight.
#[derive(Debug, Clone, Copy)]
struct Acc {
    min: Ext,
    max: Ext,
}

impl Acc {
    const EMPTY: Acc = Acc {
        min: Ext {
            v: f64::INFINITY,
            i: NONE,
        },
        max: Ext {
            v: f64::NEG_INFINITY,
            i: NONE,
        },
    };

    #[inline(always)]
    fn merge(self, o: Acc) -> Acc {
        let lt = o.min.v < self.min.v;
        let gt = o.max.v > self.max.v;
        Acc {
            min: Ext {
                v: if lt { o.min.v } else { self.min.v },
                i: if lt { o.min.i } else { self.min.i },
            },
            max: Ext {
                v: if gt { o.max.v } else { self.max.v },
                i: if gt { o.max.i } else { self.max.i },
            },
        }
    }

    #[inline(always)]
    fn add(&mut self, v: f64, i: usize) {
        let lt = v < self.min.v;
        let gt = v > self.max.v;
        self.min.v = if lt { v } else { self.min.v };
        self.min.i = if lt { i } else { self.min.i };
        self.max.v = if gt { v } else { self.max.v };
        self.max.i = if gt { i } else { self.max.i };
    }
}

/// A pyramid bucket: min and max with their row offsets in the chunk (`u32::MAX`: all NaN).
#[derive(Debug, Clone, Copy)]
struct Bucket {
    min: f64,
    max: f64,
    imin: u32,
    imax: u32,
}

impl Bucket {
    #[inline(always)]
    fn acc(&self, base: usize) -> Acc {
        let idx = |o: u32| {
            if o == u32::MAX {
                NONE
            } else {
                base + o as usize
            }
        };
        Acc {
            min: Ext {
                v: self.min,
                i: idx(self.imin),
            },
            max: Ext {
                v: self.max,
                i: idx(self.imax),
            },
        }
    }

    fn from_acc(a: Acc) -> Bucket {
        let off = |i: usize| if i == NONE { u32::MAX } else { i as u32 };
        Bucket {
            min: a.min.v,
            max: a.max.v,
            imin: off(a.min.i),
            imax: off(a.max.i),
        }
    }
}

#[derive(Debug, Default)]
struct ChannelChunk {
    values: Vec<f64>,
    /// `levels[l]` has one bucket per complete `BASE_BUCKET_ROWS << l` rows.
    levels: Vec<Vec<Bucket>>,
}

impl ChannelChunk {
    fn with_capacity() -> Self {
        Self {
            values: Vec::with_capacity(CHUNK_ROWS),
            levels: (0..LEVELS)
                .map(|l| Vec::with_capacity((CHUNK_ROWS / BASE_BUCKET_ROWS) >> l))
                .collect(),
        }
    }

    /// Writes every byte of the capacity once (then empties again), so that the pages are
    /// mapped now, by the caller, and not one page fault at a time by whoever fills them.
    fn prefault(&mut self) {
        let n = self.values.capacity();
        self.values.resize(n, 0.0);
        self.values.clear();
        let zero = Bucket {
            min: 0.0,
            max: 0.0,
            imin: 0,
            imax: 0,
        };
        for l in &mut self.levels {
            let n = l.capacity();
            l.resize(n, zero);
            l.clear();
        }
    }

    fn clear(&mut self) {
        self.values.clear();
        for l in &mut self.levels {
            l.clear();
        }
    }

    fn push(&mut self, v: f64) {
        self.values.push(v);
        let n = self.values.len();
        if !n.is_multiple_of(BASE_BUCKET_ROWS) {
            return;
        }
        let acc = scan(&self.values, n - BASE_BUCKET_ROWS, n, 0);
        self.levels[0].push(Bucket::from_acc(acc));
        let mut l = 0;
        while l + 1 < LEVELS && self.levels[l].len().is_multiple_of(2) {
            let k = self.levels[l].len();
            let a = self.levels[l][k - 2]
                .acc(0)
                .merge(self.levels[l][k - 1].acc(0));
            self.levels[l + 1].push(Bucket::from_acc(a));
            l += 1;
        }
    }

    /// Extrema of rows `[lo, hi)` of this chunk; row indices offset by `base`.
    fn range(&self, lo: usize, hi: usize, base: usize) -> Acc {
        let b = BASE_BUCKET_ROWS;
        let lo_al = lo.div_ceil(b) * b;
        let hi_al = (hi / b) * b;
        if lo_al >= hi_al {
            return scan(&self.values, lo, hi, base);
        }
        let mut acc =
            scan(&self.values, lo, lo_al, base).merge(scan(&self.values, hi_al, hi, base));
        // Buckets [bl, bh) of level l: a segment-tree walk upward.
        let (mut bl, mut bh) = (lo_al / b, hi_al / b);
        let mut l = 0;
        while bl < bh {
            let lvl = &self.levels[l];
            if l + 1 == LEVELS {
                for bk in &lvl[bl..bh] {
                    acc = acc.merge(bk.acc(base));
                }
                break;
            }
            if bl % 2 == 1 {
                acc = acc.merge(lvl[bl].acc(base));
                bl += 1;
            }
            if bh % 2 == 1 {
                acc = acc.merge(lvl[bh - 1].acc(base));
                bh -= 1;
            }
            bl /= 2;
            bh /= 2;
            l += 1;
        }
        acc
    }
}

/// Brute-force extrema of `values[lo..hi]`, row indices offset by `base`.
#[inline]
fn scan(values: &[f64], lo: usize, hi: usize, base: usize) -> Acc {
    let mut acc = Acc::EMPTY;
    for (k, &v) in values[lo..hi.max(lo)].iter().enumerate() {
        acc.add(v, base + lo + k);
    }
    acc
}

#[derive(Debug)]
struct Chunk {
    t_s: Vec<f64>,
    channels: Vec<ChannelChunk>,
}

impl Chunk {
    fn new(n_channels: usize) -> Self {
        Self {
            t_s: Vec::with_capacity(CHUNK_ROWS),
            channels: (0..n_channels)
                .map(|_| ChannelChunk::with_capacity())
                .collect(),
        }
    }

    fn clear(&mut self) {
        self.t_s.clear();
        for c in &mut self.channels {
            c.clear();
        }
    }

    /// A chunk whose memory is already mapped ([`ChannelChunk::prefault`]).
    fn prefaulted(n_channels: usize) -> Self {
        let mut c = Chunk::new(n_channels);
        let n = c.t_s.capacity();
        c.t_s.resize(n, 0.0);
        c.t_s.clear();
        for ch in &mut c.channels {
            ch.prefault();
        }
        c
    }

    fn bytes(&self) -> usize {
        let mut b = self.t_s.capacity() * 8;
        for c in &self.channels {
            b += c.values.capacity() * 8;
            b += c
                .levels
                .iter()
                .map(|l| l.capacity() * size_of::<Bucket>())
                .sum::<usize>();
        }
        b
    }
}

/// The store: see the [module docs](self).
#[derive(Debug)]
pub struct SampleStore {
    channels: Vec<ChannelSpec>,
    max_rows: usize,
    /// All chunks but the last are full.
    chunks: VecDeque<Chunk>,
    /// One dropped chunk kept for reuse.
    spare: Option<Chunk>,
    rows: usize,
    dropped_rows: u64,
}

impl SampleStore {
    /// An empty store.
    pub fn new(config: StoreConfig) -> Self {
        Self {
            channels: config.channels,
            max_rows: config.max_rows,
            chunks: VecDeque::new(),
            spare: None,
            rows: 0,
            dropped_rows: 0,
        }
    }

    /// The channels, in row order.
    pub fn channels(&self) -> &[ChannelSpec] {
        &self.channels
    }

    /// The id of the channel with this name.
    pub fn channel_id(&self, name: &str) -> Option<ChannelId> {
        self.channels
            .iter()
            .position(|c| c.name == name)
            .map(ChannelId)
    }

    /// The spec of a channel.
    pub fn channel(&self, id: ChannelId) -> Option<&ChannelSpec> {
        self.channels.get(id.0)
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// No rows held.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Rows dropped so far because the store was full.
    pub fn dropped_rows(&self) -> u64 {
        self.dropped_rows
    }

    /// Time of the first and the last row held [s].
    pub fn time_range_s(&self) -> Option<(f64, f64)> {
        let first = self.chunks.front()?.t_s.first()?;
        let last = self.chunks.back()?.t_s.last()?;
        Some((*first, *last))
    }

    /// The latest row's time [s] and the channel's value there.
    pub fn latest(&self, ch: ChannelId) -> Option<Sample> {
        let c = self.chunks.back()?;
        Some(Sample {
            t_s: *c.t_s.last()?,
            value: *c.channels.get(ch.0)?.values.last()?,
        })
    }

    /// Bytes allocated for rows and pyramids (capacity, including the spare chunk).
    pub fn memory_bytes(&self) -> usize {
        self.chunks.iter().map(Chunk::bytes).sum::<usize>()
            + self.spare.as_ref().map_or(0, Chunk::bytes)
    }

    /// Removes all rows (keeps one chunk's buffers for reuse).
    pub fn clear(&mut self) {
        while let Some(mut c) = self.chunks.pop_front() {
            if self.spare.is_none() {
                c.clear();
                self.spare = Some(c);
            }
        }
        self.rows = 0;
    }

    /// Appends a row. `t_s` must be finite and not before the previous row; `values` has one
    /// value per channel (NaN is accepted and counts as missing in extrema).
    pub fn push(&mut self, t_s: f64, values: &[f64]) -> Result<(), StoreError> {
        if values.len() != self.channels.len() {
            return Err(StoreError::WrongRowLength {
                expected: self.channels.len(),
                got: values.len(),
            });
        }
        let last_s = self.last_t_s().unwrap_or(f64::NEG_INFINITY);
        if !t_s.is_finite() || t_s < last_s {
            return Err(StoreError::TimeNotMonotonic { t_s, last_s });
        }
        self.push_unchecked(t_s, values);
        Ok(())
    }

    fn last_t_s(&self) -> Option<f64> {
        self.chunks.back().and_then(|c| c.t_s.last().copied())
    }

    fn push_unchecked(&mut self, t_s: f64, values: &[f64]) {
        let need_new = self.chunks.back().is_none_or(|c| c.t_s.len() == CHUNK_ROWS);
        if need_new {
            // Drop the oldest chunk when the rest still holds `max_rows`.
            if self.chunks.len() > 1
                && self
                    .chunks
                    .front()
                    .is_some_and(|f| self.rows - f.t_s.len() >= self.max_rows)
                && let Some(mut old) = self.chunks.pop_front()
            {
                self.rows -= old.t_s.len();
                self.dropped_rows += old.t_s.len() as u64;
                old.clear();
                self.spare = Some(old);
            }
            let n = self.channels.len();
            let chunk = self.spare.take().unwrap_or_else(|| Chunk::new(n));
            self.chunks.push_back(chunk);
        }
        if let Some(c) = self.chunks.back_mut() {
            c.t_s.push(t_s);
            for (cc, &v) in c.channels.iter_mut().zip(values) {
                cc.push(v);
            }
            self.rows += 1;
        }
    }

    #[inline]
    fn t_at(&self, i: usize) -> f64 {
        self.chunks[i / CHUNK_ROWS].t_s[i % CHUNK_ROWS]
    }

    #[inline]
    fn v_at(&self, ch: usize, i: usize) -> f64 {
        self.chunks[i / CHUNK_ROWS].channels[ch].values[i % CHUNK_ROWS]
    }

    /// [`Self::lower_bound`] of each of the sorted `edges`: the first by bisection, the others
    /// by a guess from the mean sample rate and a galloping search around it (a couple of
    /// lookups per edge for evenly sampled data, instead of ~20 cache-missing bisection steps).
    fn bounds_of(&self, edges: &[f64]) -> Vec<usize> {
        let mut out = Vec::with_capacity(edges.len());
        let Some((t0, t1)) = self.time_range_s() else {
            out.resize(edges.len(), 0);
            return out;
        };
        let rate = if t1 > t0 {
            (self.rows - 1) as f64 / (t1 - t0)
        } else {
            0.0
        };
        let mut prev: Option<(f64, usize)> = None;
        for &e in edges {
            let b = match prev {
                Some((pe, pb)) if e >= pe && rate > 0.0 => {
                    let step = ((e - pe) * rate).round();
                    let guess = if step.is_finite() && step < self.rows as f64 {
                        pb + step as usize
                    } else {
                        self.rows
                    };
                    self.lower_bound_near(e, guess.min(self.rows), pb)
                }
                _ => self.lower_bound(e),
            };
            out.push(b);
            prev = Some((e, b));
        }
        out
    }

    /// [`Self::lower_bound`] given that it is at least `floor`, searching outward from `guess`.
    fn lower_bound_near(&self, t_s: f64, guess: usize, floor: usize) -> usize {
        let before = |i: usize| self.t_at(i) < t_s;
        // Bracket the answer in [lo, hi].
        let (mut lo, mut hi);
        if guess < self.rows && before(guess) {
            lo = guess + 1;
            let mut step = 1;
            loop {
                hi = lo.saturating_add(step - 1);
                if hi >= self.rows {
                    hi = self.rows;
                    break;
                }
                if !before(hi) {
                    break;
                }
                lo = hi + 1;
                step *= 2;
            }
        } else {
            hi = guess;
            let mut step = 1;
            loop {
                if hi <= floor + step {
                    lo = floor;
                    break;
                }
                let probe = hi - step;
                if before(probe) {
                    lo = probe + 1;
                    break;
                }
                hi = probe;
                step *= 2;
            }
        }
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if before(mid) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Number of rows with time `< t_s` (rows are sorted by time).
    fn lower_bound(&self, t_s: f64) -> usize {
        // First the chunk, then the row inside it.
        let k = self
            .chunks
            .partition_point(|c| c.t_s.last().is_some_and(|&last| last < t_s));
        match self.chunks.get(k) {
            None => self.rows,
            Some(c) => k * CHUNK_ROWS + c.t_s.partition_point(|&t| t < t_s),
        }
    }

    /// Extrema of channel `ch` over rows `[lo, hi)`; `None` for no rows. A range of only NaN
    /// gives its first row (NaN) as both extremes.
    fn range(&self, ch: usize, lo: usize, hi: usize) -> Option<Acc> {
        if hi <= lo {
            return None;
        }
        let mut acc = Acc::EMPTY;
        let mut i = lo;
        while i < hi {
            let k = i / CHUNK_ROWS;
            let chunk_end = ((k + 1) * CHUNK_ROWS).min(hi);
            let base = k * CHUNK_ROWS;
            acc = acc.merge(self.chunks[k].channels[ch].range(i - base, chunk_end - base, base));
            i = chunk_end;
        }
        if acc.min.i == NONE || acc.max.i == NONE {
            let first = Ext {
                v: self.v_at(ch, lo),
                i: lo,
            };
            acc = Acc {
                min: first,
                max: first,
            };
        }
        Some(acc)
    }

    fn sample(&self, ch: usize, e: Ext) -> Sample {
        Sample {
            t_s: self.t_at(e.i),
            value: self.v_at(ch, e.i),
        }
    }

    /// Per pixel column of `window` (see [`column_edges_s`]), the extrema of the raw samples of
    /// channel `ch`, or `None` for a column without samples.
    pub fn column_extrema(
        &self,
        ch: ChannelId,
        window: TimeWindow,
        columns: usize,
    ) -> Result<Vec<Option<ColumnExtrema>>, StoreError> {
        let edges = column_edges_s(window, columns);
        let bounds = self.bounds_of(&edges);
        self.column_extrema_at(ch, &bounds)
    }

    fn column_extrema_at(
        &self,
        ch: ChannelId,
        bounds: &[usize],
    ) -> Result<Vec<Option<ColumnExtrema>>, StoreError> {
        if ch.0 >= self.channels.len() {
            return Err(StoreError::NoSuchChannel(ch.0));
        }
        Ok(bounds
            .windows(2)
            .map(|w| {
                self.range(ch.0, w[0], w[1]).map(|a| ColumnExtrema {
                    min: self.sample(ch.0, a.min),
                    max: self.sample(ch.0, a.max),
                    samples: w[1] - w[0],
                })
            })
            .collect())
    }

    /// The decimated line of channel `ch` over `window` at `columns` pixel columns: per column
    /// its min and max sample in time order (one point when they are the same sample), plus the
    /// last sample before the window and the first after it so the line reaches the plot edges.
    /// At most `2 * columns + 2` points `[t_s, value]`.
    pub fn query(
        &self,
        ch: ChannelId,
        window: TimeWindow,
        columns: usize,
    ) -> Result<Vec<[f64; 2]>, StoreError> {
        let mut out = Vec::new();
        self.query_into(ch, window, columns, &mut out)?;
        Ok(out)
    }

    /// [`Self::query`] for several channels over the same window (the column bounds are found
    /// once).
    pub fn query_many(
        &self,
        chs: &[ChannelId],
        window: TimeWindow,
        columns: usize,
    ) -> Result<Vec<Vec<[f64; 2]>>, StoreError> {
        let edges = column_edges_s(window, columns);
        let bounds = self.bounds_of(&edges);
        chs.iter()
            .map(|&ch| {
                let mut out = Vec::with_capacity(2 * columns + 2);
                self.line_from_bounds(ch, &bounds, &mut out)?;
                Ok(out)
            })
            .collect()
    }

    /// [`Self::query`] into a reused buffer (cleared first).
    pub fn query_into(
        &self,
        ch: ChannelId,
        window: TimeWindow,
        columns: usize,
        out: &mut Vec<[f64; 2]>,
    ) -> Result<(), StoreError> {
        let edges = column_edges_s(window, columns);
        let bounds = self.bounds_of(&edges);
        out.clear();
        self.line_from_bounds(ch, &bounds, out)
    }

    fn line_from_bounds(
        &self,
        ch: ChannelId,
        bounds: &[usize],
        out: &mut Vec<[f64; 2]>,
    ) -> Result<(), StoreError> {
        if ch.0 >= self.channels.len() {
            return Err(StoreError::NoSuchChannel(ch.0));
        }
        let (Some(&first), Some(&last)) = (bounds.first(), bounds.last()) else {
            return Ok(());
        };
        // First the extremes' row indices and values (pyramid walks only), then their times in
        // one tight loop: those loads miss the cache, and a loop of independent loads overlaps
        // them instead of stalling each column's walk.
        let mut picks: Vec<(usize, f64)> = Vec::with_capacity(2 * bounds.len() + 2);
        if first > 0 {
            picks.push((first - 1, self.v_at(ch.0, first - 1)));
        }
        for w in bounds.windows(2) {
            if let Some(a) = self.range(ch.0, w[0], w[1]) {
                let (e0, e1) = if a.min.i <= a.max.i {
                    (a.min, a.max)
                } else {
                    (a.max, a.min)
                };
                picks.push((e0.i, e0.v));
                if e1.i != e0.i {
                    picks.push((e1.i, e1.v));
                }
            }
        }
        if last < self.rows {
            picks.push((last, self.v_at(ch.0, last)));
        }
        out.extend(picks.iter().map(|&(i, v)| [self.t_at(i), v]));
        Ok(())
    }
}

/// A [`SampleStore`] shared between the loop thread (through a [`StoreWriter`]) and the UI.
#[derive(Debug, Clone)]
pub struct SharedStore {
    inner: Arc<RwLock<SampleStore>>,
    n_channels: usize,
    /// A chunk allocated and page-faulted by a reader ([`SharedStore::prepare_spare`]), for the
    /// writer to take when it needs a new chunk: a real-time loop thread then never allocates
    /// (about 10 MB per chunk of the diagnostics store) or takes page faults for the store.
    ready: Arc<Mutex<Option<Chunk>>>,
}

impl SharedStore {
    /// An empty shared store.
    pub fn new(config: StoreConfig) -> Self {
        let n_channels = config.channels.len();
        Self {
            inner: Arc::new(RwLock::new(SampleStore::new(config))),
            n_channels,
            ready: Arc::default(),
        }
    }

    /// Prepares the next chunk off the writer's thread (the viewer's UI thread calls it every
    /// frame; a no-op while one is ready). Allocating and touching a chunk takes milliseconds.
    pub fn prepare_spare(&self) {
        let Ok(mut slot) = self.ready.lock() else {
            return;
        };
        if slot.is_none() {
            *slot = Some(Chunk::prefaulted(self.n_channels));
        }
    }

    /// Whether a prepared chunk is waiting for the writer.
    pub fn spare_ready(&self) -> bool {
        self.ready.lock().is_ok_and(|s| s.is_some())
    }

    /// A writer for the loop thread. Use one writer per store: rows from several writers would
    /// interleave out of time order and be rejected.
    pub fn writer(&self) -> StoreWriter {
        StoreWriter {
            shared: self.clone(),
            pending: Vec::new(),
            pending_rows: 0,
            last_t_s: f64::NEG_INFINITY,
        }
    }

    /// Read access, for queries. Hold it only to copy points out. A panic in another holder
    /// (poisoning) is ignored: rows are appended whole, so the store stays consistent.
    pub fn read(&self) -> RwLockReadGuard<'_, SampleStore> {
        self.inner.read().unwrap_or_else(|e| e.into_inner())
    }

    /// Write access (blocking), e.g. to clear the store from the UI.
    pub fn write(&self) -> RwLockWriteGuard<'_, SampleStore> {
        self.inner.write().unwrap_or_else(|e| e.into_inner())
    }

    /// Channels per row.
    pub fn n_channels(&self) -> usize {
        self.n_channels
    }
}

/// The loop thread's side of a [`SharedStore`]: `push` never blocks (see the [module docs](self)).
#[derive(Debug)]
pub struct StoreWriter {
    shared: SharedStore,
    /// Staged rows, flattened `[t, v0, v1, …]`.
    pending: Vec<f64>,
    pending_rows: usize,
    last_t_s: f64,
}

impl StoreWriter {
    /// Appends a row without blocking: it is checked now and moved into the store now if the lock
    /// is free, else with a later push or [`Self::flush`].
    pub fn push(&mut self, t_s: f64, values: &[f64]) -> Result<(), StoreError> {
        let n = self.shared.n_channels;
        if values.len() != n {
            return Err(StoreError::WrongRowLength {
                expected: n,
                got: values.len(),
            });
        }
        if !t_s.is_finite() || t_s < self.last_t_s {
            return Err(StoreError::TimeNotMonotonic {
                t_s,
                last_s: self.last_t_s,
            });
        }
        self.last_t_s = t_s;
        self.pending.push(t_s);
        self.pending.extend_from_slice(values);
        self.pending_rows += 1;
        let n = self.shared.n_channels;
        match self.shared.inner.try_write() {
            Ok(mut s) => {
                // A prepared chunk goes in before it is needed (never waiting for its lock).
                if s.spare.is_none()
                    && let Ok(mut slot) = self.shared.ready.try_lock()
                    && let Some(c) = slot.take()
                {
                    s.spare = Some(c);
                }
                drain(&mut self.pending, &mut self.pending_rows, n, &mut s)
            }
            Err(TryLockError::Poisoned(e)) => {
                drain(
                    &mut self.pending,
                    &mut self.pending_rows,
                    n,
                    &mut e.into_inner(),
                );
            }
            Err(TryLockError::WouldBlock) => {}
        }
        Ok(())
    }

    /// Moves staged rows into the store, waiting for the lock.
    pub fn flush(&mut self) {
        if self.pending_rows > 0 {
            let n = self.shared.n_channels;
            let mut s = self.shared.write();
            drain(&mut self.pending, &mut self.pending_rows, n, &mut s);
        }
    }

    /// Rows staged because the UI held the lock.
    pub fn pending_rows(&self) -> usize {
        self.pending_rows
    }

    /// Empties the store and the staged rows (waits for the lock); time may start again from any
    /// value afterwards, e.g. after a rig reset.
    pub fn clear(&mut self) {
        self.pending.clear();
        self.pending_rows = 0;
        self.last_t_s = f64::NEG_INFINITY;
        self.shared.write().clear();
    }
}

/// Moves staged rows into the store. A store cleared from the UI restarts the time check from its
/// own last row, so rows older than what it now holds are skipped.
fn drain(pending: &mut Vec<f64>, pending_rows: &mut usize, n_channels: usize, s: &mut SampleStore) {
    for row in pending.chunks_exact(n_channels + 1) {
        if s.last_t_s().is_none_or(|l| row[0] >= l) {
            s.push_unchecked(row[0], &row[1..]);
        }
    }
    pending.clear();
    *pending_rows = 0;
}

impl Drop for StoreWriter {
    fn drop(&mut self) {
        self.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_writer_takes_a_chunk_the_reader_prepared() {
        let shared = SharedStore::new(StoreConfig::new(vec![ChannelSpec::new("a", "V")]));
        let mut w = shared.writer();
        assert!(!shared.spare_ready());
        shared.prepare_spare();
        assert!(shared.spare_ready());
        // The next push (lock free) moves it into the store, where the first row needs it as the
        // first chunk.
        w.push(0.0, &[1.0]).expect("push");
        assert!(!shared.spare_ready());
        assert!(shared.read().spare.is_none());
        // The next one waits as the spare for the second chunk.
        shared.prepare_spare();
        w.push(0.0025, &[1.0]).expect("push");
        assert!(!shared.spare_ready());
        assert!(shared.read().spare.is_some());
        // Rows past one chunk use it: the store allocates nothing itself.
        for k in 2..=CHUNK_ROWS {
            w.push(k as f64 * 0.0025, &[k as f64]).expect("push");
        }
        assert_eq!(shared.read().len(), CHUNK_ROWS + 1);
        assert!(
            shared.read().spare.is_none(),
            "the prepared chunk became the second chunk"
        );
        shared.prepare_spare();
        assert!(shared.spare_ready());
    }

    fn store_with(ts: &[f64], vs: &[f64]) -> SampleStore {
        let mut s = SampleStore::new(StoreConfig::new(vec![ChannelSpec::new("a", "V")]));
        for (&t, &v) in ts.iter().zip(vs) {
            s.push(t, &[v]).expect("monotonic");
        }
        s
    }

    /// Brute force: per column, min and max over the raw samples.
    fn brute(
        ts: &[f64],
        vs: &[f64],
        window: TimeWindow,
        columns: usize,
    ) -> Vec<Option<(f64, f64, usize)>> {
        let edges = column_edges_s(window, columns);
        let mut out: Vec<Option<(f64, f64, usize)>> = vec![None; columns];
        for (&t, &v) in ts.iter().zip(vs) {
            // The column c with edges[c] <= t < edges[c + 1], if any.
            let k = edges.partition_point(|&e| e <= t);
            if k == 0 || k > columns {
                continue;
            }
            let r = &mut out[k - 1];
            *r = Some(match *r {
                None => (v, v, 1),
                Some((mn, mx, n)) => (mn.min(v), mx.max(v), n + 1),
            });
        }
        out
    }

    fn check_against_brute(ts: &[f64], vs: &[f64], window: TimeWindow, columns: usize) {
        let s = store_with(ts, vs);
        let got = s
            .column_extrema(ChannelId(0), window, columns)
            .expect("channel 0");
        let want = brute(ts, vs, window, columns);
        assert_eq!(got.len(), columns);
        for (c, (g, w)) in got.iter().zip(&want).enumerate() {
            match (g, w) {
                (None, None) => {}
                (Some(g), Some((mn, mx, n))) => {
                    assert_eq!(g.min.value, *mn, "column {c} min");
                    assert_eq!(g.max.value, *mx, "column {c} max");
                    assert_eq!(g.samples, *n, "column {c} count");
                }
                _ => panic!("column {c}: got {g:?}, want {w:?}"),
            }
        }
        // The line: at most 2 points per column + 2 edge points, in time order, and within each
        // column it contains that column's min and max.
        let line = s.query(ChannelId(0), window, columns).expect("channel 0");
        assert!(line.len() <= 2 * columns + 2, "{} points", line.len());
        assert!(line.windows(2).all(|p| p[0][0] <= p[1][0]), "time order");
        let edges = column_edges_s(window, columns);
        for (c, w) in want.iter().enumerate() {
            let in_col: Vec<f64> = line
                .iter()
                .filter(|p| edges[c] <= p[0] && p[0] < edges[c + 1])
                .map(|p| p[1])
                .collect();
            match w {
                None => assert!(in_col.is_empty()),
                Some((mn, mx, _)) => {
                    assert!(in_col.len() <= 2);
                    assert_eq!(in_col.iter().copied().fold(f64::INFINITY, f64::min), *mn);
                    assert_eq!(
                        in_col.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                        *mx
                    );
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The decimation keeps every extreme: the min and max of any pixel column equal those of
        /// the raw data (random data spanning several chunks, random windows and widths).
        #[test]
        fn decimation_keeps_every_extreme(
            n in 0usize..(3 * CHUNK_ROWS + 100),
            seed in any::<u64>(),
            a in -0.2f64..1.2,
            b in -0.2f64..1.2,
            columns in 1usize..1500,
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let dt = 1.0 / 400.0;
            // Uneven time steps, with repeated times now and then.
            let mut t = 0.0f64;
            let mut ts = Vec::with_capacity(n);
            let mut vs = Vec::with_capacity(n);
            for _ in 0..n {
                ts.push(t);
                vs.push(rng.random_range(-1000..1000) as f64 / 7.0);
                if rng.random_range(0..20) != 0 { t += dt * rng.random_range(0.5..1.5); }
            }
            let span = t.max(dt);
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            let window = TimeWindow::new(lo * span, (hi * span).max(lo * span + dt * 0.3));
            check_against_brute(&ts, &vs, window, columns);
        }
    }

    #[test]
    fn empty_and_short_channels() {
        let s = store_with(&[], &[]);
        let w = TimeWindow::new(0.0, 1.0);
        assert!(s.query(ChannelId(0), w, 100).expect("ch").is_empty());
        assert!(
            s.column_extrema(ChannelId(0), w, 10)
                .expect("ch")
                .iter()
                .all(Option::is_none)
        );
        assert_eq!(s.time_range_s(), None);
        assert_eq!(s.latest(ChannelId(0)), None);
        check_against_brute(&[0.5], &[3.0], w, 10);
        check_against_brute(&[0.1, 0.2, 0.3], &[3.0, -1.0, 2.0], w, 1);
        check_against_brute(&[0.1, 0.2, 0.3], &[3.0, -1.0, 2.0], w, 1000);
        assert_eq!(
            s.query(ChannelId(1), w, 10),
            Err(StoreError::NoSuchChannel(1))
        );
    }

    #[test]
    fn window_edges_include_neighbours_outside() {
        let ts: Vec<f64> = (0..100).map(|i| i as f64).collect();
        let vs: Vec<f64> = (0..100).map(|i| (i * 10) as f64).collect();
        let s = store_with(&ts, &vs);
        // [10, 20): samples 10..=19 plus 9 before and 20 after.
        let line = s
            .query(ChannelId(0), TimeWindow::new(10.0, 20.0), 10)
            .expect("ch");
        assert_eq!(line.first(), Some(&[9.0, 90.0]));
        assert_eq!(line.last(), Some(&[20.0, 200.0]));
        assert_eq!(line.len(), 12);
        // Window entirely after the data: only the last sample, as the left neighbour.
        let line = s
            .query(ChannelId(0), TimeWindow::new(200.0, 300.0), 10)
            .expect("ch");
        assert_eq!(line, vec![[99.0, 990.0]]);
        // Window entirely before the data: only the first sample, as the right neighbour.
        let line = s
            .query(ChannelId(0), TimeWindow::new(-30.0, -20.0), 10)
            .expect("ch");
        assert_eq!(line, vec![[0.0, 0.0]]);
        // A sample exactly at the window end belongs to the next window.
        let ex = s
            .column_extrema(ChannelId(0), TimeWindow::new(0.0, 10.0), 1)
            .expect("ch");
        assert_eq!(
            ex[0].map(|e| (e.min.value, e.max.value, e.samples)),
            Some((0.0, 90.0, 10))
        );
    }

    #[test]
    fn min_before_max_in_time_order_per_column() {
        // A falling ramp: in each column the max comes first.
        let ts: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let vs: Vec<f64> = (0..1000).map(|i| -(i as f64)).collect();
        let s = store_with(&ts, &vs);
        let line = s
            .query(ChannelId(0), TimeWindow::new(0.0, 10.0), 10)
            .expect("ch");
        assert_eq!(line.len(), 20);
        assert_eq!(line[0], [0.0, 0.0]);
        assert_eq!(line[1], [0.99, -99.0]);
        assert!(line.windows(2).all(|p| p[0][1] >= p[1][1]));
    }

    #[test]
    fn rejects_bad_rows() {
        let mut s = store_with(&[1.0], &[0.0]);
        assert_eq!(
            s.push(0.5, &[1.0]),
            Err(StoreError::TimeNotMonotonic {
                t_s: 0.5,
                last_s: 1.0
            })
        );
        assert!(s.push(f64::NAN, &[1.0]).is_err());
        assert_eq!(
            s.push(2.0, &[1.0, 2.0]),
            Err(StoreError::WrongRowLength {
                expected: 1,
                got: 2
            })
        );
        assert_eq!(s.len(), 1);
    }

    #[test]
    fn nan_values_count_as_missing() {
        let s = store_with(&[0.0, 1.0, 2.0], &[f64::NAN, 5.0, -1.0]);
        let ex = s
            .column_extrema(ChannelId(0), TimeWindow::new(0.0, 3.0), 1)
            .expect("ch");
        let e = ex[0].expect("samples");
        assert_eq!((e.min.value, e.max.value), (-1.0, 5.0));
        // A column of only NaN still has a point (NaN), so gaps stay visible.
        let s = store_with(&[0.0, 1.0, 2.0, 3.0], &[1.0, f64::NAN, f64::NAN, 2.0]);
        let ex = s
            .column_extrema(ChannelId(0), TimeWindow::new(0.0, 4.0), 4)
            .expect("ch");
        let nan = ex[1].expect("a sample");
        assert!(nan.min.value.is_nan() && nan.max.value.is_nan());
        assert_eq!(ex[3].map(|e| e.max.value), Some(2.0));
    }

    #[test]
    fn bounded_drops_oldest_chunk_and_reuses_it() {
        let cfg = StoreConfig::new(vec![ChannelSpec::new("a", "")]).with_max_rows(CHUNK_ROWS);
        let mut s = SampleStore::new(cfg);
        for i in 0..(3 * CHUNK_ROWS + 5) {
            s.push(i as f64, &[i as f64]).expect("row");
        }
        assert!(s.len() >= CHUNK_ROWS && s.len() <= 2 * CHUNK_ROWS);
        assert_eq!(s.len() as u64 + s.dropped_rows(), 3 * CHUNK_ROWS as u64 + 5);
        let (t0, t1) = s.time_range_s().expect("rows");
        assert_eq!(t1, (3 * CHUNK_ROWS + 4) as f64);
        assert_eq!(t1 - t0 + 1.0, s.len() as f64);
        // Queries still agree with the raw data after dropping.
        let ex = s
            .column_extrema(ChannelId(0), TimeWindow::new(0.0, 1e9), 1)
            .expect("ch");
        let e = ex[0].expect("samples");
        assert_eq!((e.min.value, e.max.value), (t0, t1));
        let mem = s.memory_bytes();
        assert!(mem < 3 * CHUNK_ROWS * 8 * 2 + 1_000_000, "{mem}");
    }

    #[test]
    fn writer_stages_while_the_ui_reads_then_flushes() {
        let shared = SharedStore::new(StoreConfig::new(vec![
            ChannelSpec::new("a", "V"),
            ChannelSpec::new("b", "V"),
        ]));
        let mut w = shared.writer();
        {
            let guard = shared.read();
            w.push(0.0, &[1.0, 2.0]).expect("row");
            w.push(0.1, &[1.0, 2.0]).expect("row");
            assert_eq!(w.pending_rows(), 2, "staged, not blocked");
            assert_eq!(guard.len(), 0);
        }
        w.push(0.2, &[3.0, 4.0]).expect("row");
        assert_eq!(w.pending_rows(), 0);
        assert_eq!(shared.read().len(), 3);
        assert!(w.push(0.1, &[0.0, 0.0]).is_err());
        assert!(w.push(0.3, &[0.0]).is_err());
        w.clear();
        assert!(shared.read().is_empty());
        w.push(0.0, &[0.0, 0.0]).expect("time restarts after clear");
        drop(w);
        assert_eq!(shared.read().len(), 1);
    }

    #[test]
    fn loop_thread_and_reader_thread() {
        let shared = SharedStore::new(StoreConfig::new(vec![ChannelSpec::new("a", "V")]));
        let mut w = shared.writer();
        let h = std::thread::spawn(move || {
            for i in 0..50_000 {
                w.push(i as f64 * 0.0025, &[(i % 100) as f64]).expect("row");
            }
        });
        let mut reads = 0;
        loop {
            let done = h.is_finished();
            let s = shared.read();
            if let Some((_, t1)) = s.time_range_s() {
                let line = s
                    .query(ChannelId(0), TimeWindow::ending_at(t1, 10.0), 300)
                    .expect("ch");
                assert!(line.len() <= 602);
            }
            reads += 1;
            if done {
                break;
            }
        }
        h.join().expect("writer thread");
        assert_eq!(shared.read().len(), 50_000);
        assert!(reads > 0);
    }
}
