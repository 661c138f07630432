//! Where an axis rests at 0 V ([`RestBand`]): what a jog's motion is judged against.

/// Where an axis rests at 0 V: its mean and its peak-to-peak band [counts].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestBand {
    /// Mean [counts].
    pub mean: f64,
    /// Lowest [counts].
    pub lo: f64,
    /// Highest [counts].
    pub hi: f64,
}

impl RestBand {
    /// The band of `counts` (one axis's readings).
    pub fn of(counts: &[f64]) -> Option<Self> {
        if counts.is_empty() {
            return None;
        }
        let (lo, hi) = counts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &c| {
                (a.min(c), b.max(c))
            });
        Some(RestBand {
            mean: mean(counts),
            lo,
            hi,
        })
    }

    /// Peak-to-peak [counts].
    pub fn width(&self) -> f64 {
        self.hi - self.lo
    }

    /// Whether `c` (raw counts) lies `threshold` counts beyond the band in the direction `sign`
    /// (+1 or −1) that +V should move the raw counts.
    pub fn moved(&self, c: f64, sign: f64, threshold: f64) -> bool {
        sign * (c - self.mean) >= threshold + 0.5 * self.width()
    }
}

/// The mean of `xs` (NaN for none).
pub(crate) fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    xs.iter().sum::<f64>() / xs.len() as f64
}
