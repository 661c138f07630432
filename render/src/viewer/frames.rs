//! Frames the viewer actually drew: the rate and the frame-to-frame time, measured on the wall
//! clock between calls of the viewer's `ui` (eframe paints and presents once per call), not the
//! CPU time of one call.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The window of the rate figure [s].
pub const FRAME_WINDOW_S: f64 = 1.0;

/// Frame intervals longer than this are counted in the last bin of the histogram [ms].
const HIST_MAX_MS: usize = 2000;

/// Frames drawn, over the last second and over the whole run.
#[derive(Debug, Clone)]
pub struct FrameStats {
    recent: VecDeque<Instant>,
    first: Option<Instant>,
    last: Option<Instant>,
    frames: u64,
    /// Frame intervals in 1 ms bins (the last bin holds everything longer).
    hist_ms: Vec<u32>,
    max_interval_s: f64,
}

impl Default for FrameStats {
    fn default() -> Self {
        Self {
            recent: VecDeque::new(),
            first: None,
            last: None,
            frames: 0,
            hist_ms: vec![0; HIST_MAX_MS + 1],
            max_interval_s: 0.0,
        }
    }
}

/// The frame figures of a run (for `--metrics`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FrameSummary {
    /// Frames drawn.
    pub frames: u64,
    /// Wall time from the first frame to the last [s].
    pub wall_s: f64,
    /// Mean frames per second over the run [Hz].
    pub fps_mean: f64,
    /// Median frame-to-frame time [ms] (1 ms bins).
    pub frame_p50_ms: f64,
    /// 99th percentile of the frame-to-frame time [ms] (1 ms bins).
    pub frame_p99_ms: f64,
    /// Longest frame-to-frame time [ms].
    pub frame_max_ms: f64,
}

impl FrameStats {
    /// One frame drawn at `now`.
    pub fn frame(&mut self, now: Instant) {
        if let Some(prev) = self.last {
            let dt = now.saturating_duration_since(prev).as_secs_f64();
            self.max_interval_s = self.max_interval_s.max(dt);
            let bin = ((dt * 1e3) as usize).min(HIST_MAX_MS);
            self.hist_ms[bin] += 1;
        }
        self.first.get_or_insert(now);
        self.last = Some(now);
        self.frames += 1;
        self.recent.push_back(now);
        let window = Duration::from_secs_f64(FRAME_WINDOW_S);
        while self
            .recent
            .front()
            .is_some_and(|t| now.saturating_duration_since(*t) > window)
        {
            self.recent.pop_front();
        }
    }

    /// Frames counted so far (the one being drawn included).
    pub fn count(&self) -> u64 {
        self.frames
    }

    /// Frames per second over the last second [Hz] (`None` before two frames).
    pub fn fps(&self) -> Option<f64> {
        let (a, b) = (self.recent.front()?, self.recent.back()?);
        let span = b.saturating_duration_since(*a).as_secs_f64();
        (self.recent.len() >= 2 && span > 0.0).then(|| (self.recent.len() - 1) as f64 / span)
    }

    /// The longest frame-to-frame time in the last second [ms] (`None` before two frames).
    pub fn recent_max_ms(&self) -> Option<f64> {
        self.recent
            .iter()
            .zip(self.recent.iter().skip(1))
            .map(|(a, b)| b.saturating_duration_since(*a).as_secs_f64() * 1e3)
            .reduce(f64::max)
    }

    fn quantile_ms(&self, q: f64) -> f64 {
        let n: u64 = self.hist_ms.iter().map(|&c| u64::from(c)).sum();
        if n == 0 {
            return 0.0;
        }
        let rank = ((q * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (ms, &c) in self.hist_ms.iter().enumerate() {
            seen += u64::from(c);
            if seen >= rank {
                // The bin's upper edge, capped at the longest interval seen.
                return ((ms + 1) as f64).min(self.max_interval_s * 1e3);
            }
        }
        self.max_interval_s * 1e3
    }

    /// The figures of the whole run.
    pub fn summary(&self) -> FrameSummary {
        let wall_s = match (self.first, self.last) {
            (Some(a), Some(b)) => b.saturating_duration_since(a).as_secs_f64(),
            _ => 0.0,
        };
        FrameSummary {
            frames: self.frames,
            wall_s,
            fps_mean: if wall_s > 0.0 {
                (self.frames.saturating_sub(1)) as f64 / wall_s
            } else {
                0.0
            },
            frame_p50_ms: self.quantile_ms(0.5),
            frame_p99_ms: self.quantile_ms(0.99),
            frame_max_ms: self.max_interval_s * 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_counts_frames_drawn_over_the_last_second() {
        let t0 = Instant::now();
        let mut f = FrameStats::default();
        assert_eq!(f.fps(), None);
        // 2 s at 10 fps, then one 300 ms frame.
        for k in 0..=20 {
            f.frame(t0 + Duration::from_millis(100 * k));
        }
        assert!((f.fps().unwrap_or(0.0) - 10.0).abs() < 1e-9);
        f.frame(t0 + Duration::from_millis(2300));
        assert!((f.recent_max_ms().unwrap_or(0.0) - 300.0).abs() < 1e-6);
        let s = f.summary();
        assert_eq!(s.frames, 22);
        assert!((s.wall_s - 2.3).abs() < 1e-9);
        assert!((s.fps_mean - 21.0 / 2.3).abs() < 1e-9);
        // 20 intervals of 100 ms and one of 300 ms: the bins' upper edges.
        assert_eq!(s.frame_p50_ms, 100.0 + 1.0);
        assert_eq!(s.frame_p99_ms, 300.0);
        assert!((s.frame_max_ms - 300.0).abs() < 1e-6);
    }
}
