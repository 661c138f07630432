//! Step-response metrics (docs/design.md §10): overshoot, rise time, settling time, steady-state
//! error and the error integrals ITAE, IAE and ISE of each step in a reference, from plain
//! per-tick slices (times, reference, output of one mass), so they apply alike to simulated and
//! recorded runs.
//!
//! **What a step is.** A *segment* is a maximal run of ticks over which the reference holds one
//! value (within [`LEVEL_TOLERANCE_M`]). A *step* is a change of the reference at tick k such that
//! the new value holds for at least [`MIN_HOLD_TICKS`] ticks and so did the old one (or the old
//! value is the level before the slice, `before_m`: the rig starts at rest, so a reference that
//! starts away from it is a step at the first tick). A step reference has one step, a square
//! wave one per edge; a sine, a chirp or noise changes every tick and has none. The step's
//! segment runs from its instant `t₀ = t(k)` (the first tick with the new value) to the last tick
//! before the next change, or to the end of the slice.
//!
//! **Definitions**, per step of size `Δ = r_new − r_old`, with the normalised response
//! `x = (y − r_old)/Δ` (0 before, 1 on target, whatever the step's sign) and `e = r − y` [m]:
//!
//! ```text
//! overshoot_percent     = 100 · max(0, max x − 1)                              [%]
//! rise_time_s           = t(x first reaches 0.9) − t(x first reaches 0.1)      [s]
//! settling_time_s       = t(x last enters the band |x − 1| ≤ 0.02) − t₀        [s]
//! steady_state_error_m  = | mean of e over the last 10 % of the segment's ticks | [m]
//! itae_m_s2             = ∫ (t − t₀)·|e| dt                                    [m·s²]
//! iae_m_s               = ∫ |e| dt                                             [m·s]
//! ise_m2_s              = ∫ e² dt                                              [m²·s]
//! ```
//!
//! Crossing times are interpolated linearly between ticks; the integrals use the trapezoidal
//! rule over the segment's ticks (exact to O(T²), T the tick). A step that never reaches 90 % has
//! no rise time; one still outside the 2 % band at the end of its segment has no settling time.
//!
//! **Aggregate** ([`summarise`]): the mean over the steps of each metric, over the steps that
//! have it (rise and settling times); `count` and `settled_count` say how many steps there were
//! and how many settled. For a single step the aggregate is that step.

use serde::Serialize;

/// Two reference samples closer than this [m] are the same level (a picometre: far below any
/// encoder count, far above float noise on millimetre-sized values).
pub const LEVEL_TOLERANCE_M: f64 = 1e-12;

/// The least number of ticks a level must hold, before and after a change, for the change to be
/// a step (8 ticks, 20 ms at 400 Hz): a sine never holds a value for two ticks.
pub const MIN_HOLD_TICKS: usize = 8;

/// The settling band, a fraction of the step size (2 %).
pub const SETTLING_BAND: f64 = 0.02;

/// The rise-time levels, fractions of the step size (10 % and 90 %).
pub const RISE_LEVELS: (f64, f64) = (0.1, 0.9);

/// The share of a segment's last ticks the steady-state error is averaged over (10 %).
pub const STEADY_STATE_SHARE: f64 = 0.1;

/// One step of the reference and the output's response to it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepResponse {
    /// The step instant t₀ [s]: the time of the first tick with the new reference.
    pub at_s: f64,
    /// The reference before the step [m].
    pub from_m: f64,
    /// The reference after the step [m].
    pub to_m: f64,
    /// The segment's length, from t₀ to its last tick [s].
    pub duration_s: f64,
    /// Overshoot beyond the new level, a share of the step size [%] (0 when there is none).
    pub overshoot_percent: f64,
    /// Rise time from 10 % to 90 % of the step [s]; `None` when 90 % is never reached.
    pub rise_time_s: Option<f64>,
    /// Time from t₀ until the output stays within 2 % of the step size of the new level [s];
    /// `None` when it is outside the band at the segment's last tick.
    pub settling_time_s: Option<f64>,
    /// |mean(r − y)| over the last 10 % of the segment's ticks [m].
    pub steady_state_error_m: f64,
    /// ∫ (t − t₀)|e| dt over the segment [m·s²].
    pub itae_m_s2: f64,
    /// ∫ |e| dt over the segment [m·s].
    pub iae_m_s: f64,
    /// ∫ e² dt over the segment [m²·s].
    pub ise_m2_s: f64,
}

/// The aggregate of a run's steps for one mass: means over the steps (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepSummary {
    /// Number of steps.
    pub count: usize,
    /// Number of steps that settled (have a settling time).
    pub settled_count: usize,
    /// Mean overshoot [%].
    pub overshoot_percent: f64,
    /// Mean rise time over the steps that reached 90 % [s]; `None` if none did.
    pub rise_time_s: Option<f64>,
    /// Mean settling time over the steps that settled [s]; `None` if none did.
    pub settling_time_s: Option<f64>,
    /// Mean steady-state error [m].
    pub steady_state_error_m: f64,
    /// Mean ITAE [m·s²].
    pub itae_m_s2: f64,
    /// Mean IAE [m·s].
    pub iae_m_s: f64,
    /// Mean ISE [m²·s].
    pub ise_m2_s: f64,
}

/// The steps of a reference: `(first tick, end tick (exclusive), level before)` of each step's
/// segment. `before_m` is the level before the slice (`None`: the first segment is no step).
pub fn find_steps(r_m: &[f64], before_m: Option<f64>) -> Vec<(usize, usize, f64)> {
    // Segments: maximal runs of one level.
    let mut segs: Vec<(usize, usize)> = Vec::new();
    let mut start = 0;
    for k in 1..=r_m.len() {
        if k == r_m.len() || (r_m[k] - r_m[k - 1]).abs() > LEVEL_TOLERANCE_M {
            segs.push((start, k));
            start = k;
        }
    }
    let mut steps = Vec::new();
    for (j, &(a, b)) in segs.iter().enumerate() {
        if b - a < MIN_HOLD_TICKS {
            continue;
        }
        let before = if j == 0 {
            before_m.filter(|v| (r_m[a] - v).abs() > LEVEL_TOLERANCE_M)
        } else {
            let (pa, pb) = segs[j - 1];
            (pb - pa >= MIN_HOLD_TICKS).then_some(r_m[pa])
        };
        if let Some(from) = before {
            steps.push((a, b, from));
        }
    }
    steps
}

/// The time at which the sampled `x` crosses `level` between ticks `k − 1` and `k`.
fn crossing(t_s: &[f64], x: &[f64], k: usize, level: f64) -> f64 {
    if k == 0 {
        return t_s[0];
    }
    let (x0, x1) = (x[k - 1], x[k]);
    let f = if x1 != x0 {
        ((level - x0) / (x1 - x0)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    t_s[k - 1] + f * (t_s[k] - t_s[k - 1])
}

/// Trapezoidal ∫ f dt over the samples.
fn trapezoid(t_s: &[f64], f: impl Fn(usize) -> f64) -> f64 {
    (1..t_s.len())
        .map(|k| 0.5 * (f(k - 1) + f(k)) * (t_s[k] - t_s[k - 1]))
        .sum()
}

/// The response to one step over its segment: `t_s`, `r_m`, `y_m` are the segment's ticks (the
/// first is the step instant), `from_m` the level before. `None` for an empty segment or a zero
/// step.
pub fn step_response(t_s: &[f64], r_m: &[f64], y_m: &[f64], from_m: f64) -> Option<StepResponse> {
    let n = t_s.len().min(r_m.len()).min(y_m.len());
    let (t_s, r_m, y_m) = (&t_s[..n], &r_m[..n], &y_m[..n]);
    let to_m = *r_m.first()?;
    let delta = to_m - from_m;
    if delta.abs() <= LEVEL_TOLERANCE_M || !delta.is_finite() {
        return None;
    }
    let t0 = t_s[0];
    let x: Vec<f64> = y_m.iter().map(|y| (y - from_m) / delta).collect();
    let x_max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let overshoot_percent = 100.0 * (x_max - 1.0).max(0.0);
    let first_at = |level: f64| x.iter().position(|v| *v >= level);
    let rise_time_s = match (first_at(RISE_LEVELS.0), first_at(RISE_LEVELS.1)) {
        (Some(a), Some(b)) => {
            Some(crossing(t_s, &x, b, RISE_LEVELS.1) - crossing(t_s, &x, a, RISE_LEVELS.0))
        }
        _ => None,
    };
    let outside = |v: f64| (v - 1.0).abs() > SETTLING_BAND;
    let settling_time_s = match x.iter().rposition(|v| outside(*v)) {
        None => Some(0.0),
        Some(k) if k + 1 == n => None,
        Some(k) => {
            // Enters the band between ticks k and k + 1, through the edge on x(k)'s side.
            let edge = if x[k] > 1.0 {
                1.0 + SETTLING_BAND
            } else {
                1.0 - SETTLING_BAND
            };
            Some(crossing(t_s, &x, k + 1, edge) - t0)
        }
    };
    let e: Vec<f64> = r_m.iter().zip(y_m).map(|(r, y)| r - y).collect();
    let tail = ((n as f64 * STEADY_STATE_SHARE).ceil() as usize).clamp(1, n);
    let steady_state_error_m = (e[n - tail..].iter().sum::<f64>() / tail as f64).abs();
    Some(StepResponse {
        at_s: t0,
        from_m,
        to_m,
        duration_s: t_s[n - 1] - t0,
        overshoot_percent,
        rise_time_s,
        settling_time_s,
        steady_state_error_m,
        itae_m_s2: trapezoid(t_s, |k| (t_s[k] - t0) * e[k].abs()),
        iae_m_s: trapezoid(t_s, |k| e[k].abs()),
        ise_m2_s: trapezoid(t_s, |k| e[k] * e[k]),
    })
}

/// The responses to every step of `r_m` (see [`find_steps`]), in time order. `t_s`, `r_m` and
/// `y_m` are one mass's ticks; `before_m` the reference level before the first tick.
pub fn step_responses(
    t_s: &[f64],
    r_m: &[f64],
    y_m: &[f64],
    before_m: Option<f64>,
) -> Vec<StepResponse> {
    let n = t_s.len().min(r_m.len()).min(y_m.len());
    find_steps(&r_m[..n], before_m)
        .into_iter()
        .filter_map(|(a, b, from)| step_response(&t_s[a..b], &r_m[a..b], &y_m[a..b], from))
        .collect()
}

/// The aggregate of `steps` (means, see the module doc); `None` without steps.
pub fn summarise(steps: &[StepResponse]) -> Option<StepSummary> {
    if steps.is_empty() {
        return None;
    }
    let mean =
        |f: &dyn Fn(&StepResponse) -> f64| steps.iter().map(f).sum::<f64>() / steps.len() as f64;
    let mean_some = |f: &dyn Fn(&StepResponse) -> Option<f64>| {
        let v: Vec<f64> = steps.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    Some(StepSummary {
        count: steps.len(),
        settled_count: steps.iter().filter(|s| s.settling_time_s.is_some()).count(),
        overshoot_percent: mean(&|s| s.overshoot_percent),
        rise_time_s: mean_some(&|s| s.rise_time_s),
        settling_time_s: mean_some(&|s| s.settling_time_s),
        steady_state_error_m: mean(&|s| s.steady_state_error_m),
        itae_m_s2: mean(&|s| s.itae_m_s2),
        iae_m_s: mean(&|s| s.iae_m_s),
        ise_m2_s: mean(&|s| s.ise_m2_s),
    })
}

impl StepSummary {
    /// The summary as `(metric name, value)` pairs, names with units as in `metrics.json`
    /// (`step_count`, `settled_step_count`, `overshoot_percent`, `rise_time_s`,
    /// `settling_time_s`, `steady_state_error_m`, `itae_m_s2`, `iae_m_s`, `ise_m2_s`); rise and
    /// settling times are left out when no step has them.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        let mut v = vec![
            ("step_count", self.count as f64),
            ("settled_step_count", self.settled_count as f64),
            ("overshoot_percent", self.overshoot_percent),
            ("steady_state_error_m", self.steady_state_error_m),
            ("itae_m_s2", self.itae_m_s2),
            ("iae_m_s", self.iae_m_s),
            ("ise_m2_s", self.ise_m2_s),
        ];
        if let Some(r) = self.rise_time_s {
            v.push(("rise_time_s", r));
        }
        if let Some(s) = self.settling_time_s {
            v.push(("settling_time_s", s));
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The unit step response of `ωn²/(s² + 2ζωn s + ωn²)`, ζ < 1.
    fn second_order(zeta: f64, wn: f64, t: f64) -> f64 {
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        1.0 - (-zeta * wn * t).exp()
            * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
    }

    /// The root of `f` in [a, b] (f(a), f(b) of opposite signs), by bisection to 1e-15 s.
    fn bisect(f: &dyn Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
        let fa = f(a);
        for _ in 0..200 {
            let m = 0.5 * (a + b);
            if (f(m) > 0.0) == (fa > 0.0) {
                a = m;
            } else {
                b = m;
            }
        }
        0.5 * (a + b)
    }

    fn sampled(dt: f64, n: usize, f: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let y = t.iter().map(|t| f(*t)).collect();
        (t, y)
    }

    #[test]
    fn second_order_overshoot_rise_and_settling_match_the_continuous_response() {
        let (zeta, wn): (f64, f64) = (0.5, 20.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let y = |t: f64| second_order(zeta, wn, t);
        // Independent truth: the closed-form overshoot, and the crossing times by bisection on
        // the continuous response.
        let os = 100.0 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        let tp = PI / wd; // first peak
        let t10 = bisect(&|t| y(t) - 0.1, 0.0, tp);
        let t90 = bisect(&|t| y(t) - 0.9, 0.0, tp);
        // The last entry into the 2 % band: scan the extrema (k π / ωd) backwards for the last
        // one outside the band, then bisect between it and the next extremum.
        let k_last = (1..200)
            .rev()
            .find(|k| (y(*k as f64 * PI / wd) - 1.0).abs() > SETTLING_BAND)
            .unwrap();
        let (a, b) = (k_last as f64 * PI / wd, (k_last + 1) as f64 * PI / wd);
        let edge = if y(a) > 1.0 {
            1.0 + SETTLING_BAND
        } else {
            1.0 - SETTLING_BAND
        };
        let ts = bisect(&|t| y(t) - edge, a, b);

        let dt = 1e-5;
        let (t, ys) = sampled(dt, 200_000, y);
        let r = vec![1.0; t.len()];
        let s = step_response(&t, &r, &ys, 0.0).unwrap();
        assert!(
            (s.overshoot_percent - os).abs() < 1e-6,
            "{} vs {os}",
            s.overshoot_percent
        );
        let rise = s.rise_time_s.unwrap();
        assert!((rise - (t90 - t10)).abs() < 1e-8, "{rise} vs {}", t90 - t10);
        let settle = s.settling_time_s.unwrap();
        assert!((settle - ts).abs() < 1e-8, "{settle} vs {ts}");
        // Settled at 2 s (envelope e^{−ζωn t} ≈ 2e-9 over the last 10 %).
        assert!(s.steady_state_error_m < 1e-8, "{}", s.steady_state_error_m);

        // The same response to a downward step of 3 m from 5 m: the same shares and times,
        // errors scaled by 3.
        let ydown: Vec<f64> = ys.iter().map(|v| 5.0 - 3.0 * v).collect();
        let rd = vec![2.0; t.len()];
        let d = step_response(&t, &rd, &ydown, 5.0).unwrap();
        assert!((d.overshoot_percent - os).abs() < 1e-6);
        assert!((d.rise_time_s.unwrap() - rise).abs() < 1e-9);
        assert!((d.settling_time_s.unwrap() - settle).abs() < 1e-9);
        assert!((d.iae_m_s - 3.0 * s.iae_m_s).abs() < 1e-9);
        assert!((d.ise_m2_s - 9.0 * s.ise_m2_s).abs() < 1e-9);
    }

    #[test]
    fn first_order_error_integrals_have_their_closed_forms() {
        // e = e^{−t/τ}: IAE = τ, ISE = τ/2, ITAE = τ² (over 40 τ, the tail is e^{−40}).
        let tau = 0.1;
        // The rig's tick: the trapezoid's relative error is (T/τ')²/12 with τ' = τ/2 for ISE,
        // 2e-4.
        let dt = 0.0025;
        let (t, y) = sampled(dt, 1601, |t| 1.0 - (-t / tau).exp());
        let r = vec![1.0; t.len()];
        let s = step_response(&t, &r, &y, 0.0).unwrap();
        let close = |got: f64, want: f64| (got - want).abs() <= 3e-4 * want;
        assert!(close(s.iae_m_s, tau), "IAE {} vs {tau}", s.iae_m_s);
        assert!(
            close(s.ise_m2_s, tau / 2.0),
            "ISE {} vs {}",
            s.ise_m2_s,
            tau / 2.0
        );
        assert!(
            close(s.itae_m_s2, tau * tau),
            "ITAE {} vs {}",
            s.itae_m_s2,
            tau * tau
        );
        // No overshoot; rise time τ ln 9; settling τ ln 50.
        assert_eq!(s.overshoot_percent, 0.0);
        assert!((s.rise_time_s.unwrap() - tau * 9f64.ln()).abs() < 1e-3 * tau);
        assert!((s.settling_time_s.unwrap() - tau * 50f64.ln()).abs() < 1e-3 * tau);
        // A constant offset of 1 mm left in the last 10 %: the steady-state error.
        let (_, yb) = sampled(dt, 1601, |t| 0.999 * (1.0 - (-t / tau).exp()));
        let b = step_response(&t, &r, &yb, 0.0).unwrap();
        assert!((b.steady_state_error_m - 0.001).abs() < 1e-9);
    }

    #[test]
    fn the_itae_optimal_damping_of_a_second_order_loop_is_0_75() {
        // The ITAE of the unit step response of ωn²/(s² + 2ζωn s + ωn²) at fixed ωn is least at
        // ζ = 0.752 (ITAE·ωn² = 1.952; an independent golden-section search over a 5e-4/ωn
        // Riemann sum of the closed form; 1.990 at ζ = 0.7). Textbooks round it to the ITAE
        // prototype s² + 1.4 ωn s + ωn², ζ = 0.7: the paper's choice.
        let wn = 200.0;
        let dt = 1e-5;
        let itae = |zeta: f64| {
            let (t, y) = sampled(dt, 20_000, |t| second_order(zeta, wn, t));
            let r = vec![1.0; t.len()];
            step_response(&t, &r, &y, 0.0).unwrap().itae_m_s2
        };
        let zetas: Vec<f64> = (0..=40).map(|i| 0.5 + 0.01 * i as f64).collect();
        let best = zetas
            .iter()
            .copied()
            .min_by(|a, b| itae(*a).total_cmp(&itae(*b)))
            .unwrap();
        assert!((0.74..=0.76).contains(&best), "ITAE minimum at ζ = {best}");
        // Flat: 0.7 costs about 2 % more.
        let excess = itae(0.7) / itae(best) - 1.0;
        assert!((0.01..0.03).contains(&excess), "{excess}");
    }

    #[test]
    fn square_waves_have_one_step_per_edge_and_sines_none() {
        let dt = 0.0025;
        // ±1 around 0 at 2 Hz for 1 s: edges at 0 (from rest), 0.25, 0.5, 0.75.
        let t: Vec<f64> = (0..400).map(|k| k as f64 * dt).collect();
        let r: Vec<f64> = t
            .iter()
            .map(|t| if (t * 2.0).fract() < 0.5 { 1.0 } else { -1.0 })
            .collect();
        let steps = find_steps(&r, Some(0.0));
        assert_eq!(steps.len(), 4, "{steps:?}");
        assert_eq!(steps[0], (0, 100, 0.0));
        assert_eq!(steps[1], (100, 200, 1.0));
        assert_eq!(steps[3].2, 1.0);
        // Without a level before, the first segment is no step.
        assert_eq!(find_steps(&r, None).len(), 3);
        // The output follows perfectly: no overshoot, no errors; a per-step aggregate.
        let out = step_responses(&t, &r, &r, Some(0.0));
        let sum = summarise(&out).unwrap();
        assert_eq!((sum.count, sum.settled_count), (4, 4));
        assert_eq!(sum.itae_m_s2, 0.0);
        assert_eq!(sum.settling_time_s, Some(0.0));
        // A sine has no step; nor has a constant at its starting level, nor a short blip.
        let s: Vec<f64> = t.iter().map(|t| 0.015 * (PI * t).sin()).collect();
        assert!(find_steps(&s, Some(0.0)).is_empty());
        assert!(find_steps(&[0.0; 50], Some(0.0)).is_empty());
        let mut blip = vec![0.0; 50];
        blip[20..23].fill(1.0);
        assert!(find_steps(&blip, Some(0.0)).is_empty());
        assert!(summarise(&[]).is_none());
    }

    #[test]
    fn unreached_and_unsettled_steps_have_no_times() {
        let dt = 0.0025;
        let (t, y) = sampled(dt, 100, |t| 0.5 * t); // reaches 0.125 of 1 at the end
        let r = vec![1.0; t.len()];
        let s = step_response(&t, &r, &y, 0.0).unwrap();
        assert_eq!(s.rise_time_s, None);
        assert_eq!(s.settling_time_s, None);
        let sum = summarise(&[s]).unwrap();
        assert_eq!(sum.settled_count, 0);
        assert!(!sum.named().iter().any(|(n, _)| *n == "settling_time_s"));
        assert!(step_response(&t, &r, &y, 1.0).is_none(), "a zero step");
    }
}
