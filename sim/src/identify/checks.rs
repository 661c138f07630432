//! Why a fit may be poor: the warnings `rig identify` prints, each with what it saw (numbers)
//! and what to do.
//!
//! * **Closed loop.** Least squares on data where the input answers the output's noise is
//!   biased. Seen two ways: the residuals correlate with *future* inputs
//!   ([`ResidualTest::feedback_seen`]: more than ⌈1 % · 25⌉ = 1 of the lags τ = −25 … −1 of some
//!   r_εu outside the 99 % band), or the trace's law columns show a loop (a reference `r1_m`,
//!   `r2_m` that moves; estimator columns `a11` … of an adaptive law).
//! * **Too little excitation.** The condition number of the column-normalised regressor matrix
//!   Φ of the fitted ARX(na, nb) above [`MAX_CONDITION`]: the inputs do not move every parameter.
//! * **Saturation.** An input at the ±9 V rail (within 1 %, [`controller::metrics`]) in more than
//!   [`MAX_SATURATION`] of the rows.
//! * **Gaps.** Skipped ticks in the rig's tick sequence (no equation spans one) or samples the
//!   link lost (`link_lost_samples`), in more than [`MAX_GAP_SHARE`] of the rows.

use super::resid::{MAX_LAG, ResidualTest};
use super::rows::Rows;
use controller::io::AXES;
use controller::law::DEFAULT_U_MAX_V;
use controller::metrics::saturation_fraction;
use serde::Serialize;

/// Above this condition number of the column-normalised Φ the data excite the model poorly.
/// Measured for ARX(2, 2): the paper's ±5 V PRBS (01-identification, rapier rig) gives 88, the
/// closed-loop self-tuning run (04) 1.7·10³ (most of it the closeness of y(k−1) and y(k−2) at
/// 400 Hz), a constant input 10⁵⁰ (singular).
pub const MAX_CONDITION: f64 = 1e4;

/// Above this share of rows at a rail, saturation is reported.
pub const MAX_SATURATION: f64 = 0.01;

/// Above this share of rows lost (gaps), the gaps are reported.
pub const MAX_GAP_SHARE: f64 = 0.01;

/// What a warning is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// The data come from a closed loop.
    ClosedLoop,
    /// The inputs excite the model too little.
    Excitation,
    /// An input sat at a rail.
    Saturation,
    /// Samples are missing.
    Gaps,
    /// Anything else (the time checks).
    Data,
}

/// A warning: its kind and the sentence to print.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Warning {
    /// What it is about.
    pub kind: WarningKind,
    /// What was seen, with numbers, and what to do.
    pub text: String,
}

/// The closed-loop warning: from the residuals' correlation with future inputs, and `law_seen`,
/// what the trace's law columns say (from [`law_columns`]). `corrected`: the caller fits with a
/// closed-loop method (CLOE), so the advice is about the ARX fit beside it, not a new run.
pub fn closed_loop(
    test: &ResidualTest,
    law_seen: Option<String>,
    corrected: bool,
) -> Option<Warning> {
    let feedback = test.feedback_seen();
    if !feedback && law_seen.is_none() {
        return None;
    }
    let mut seen = Vec::new();
    if feedback {
        let (i, j, tau, r) = test.strongest_feedback();
        let count: usize = test.feedback_outside.iter().flatten().sum();
        seen.push(format!(
            "the residuals correlate with future inputs ({count} of {} negative lags outside \
             ±{:.4}; strongest r(ε{}, u{}) = {r:.3} at τ = {tau})",
            AXES * AXES * MAX_LAG,
            test.band,
            i + 1,
            j + 1
        ));
    }
    if let Some(s) = law_seen {
        seen.push(s);
    }
    Some(Warning {
        kind: WarningKind::ClosedLoop,
        text: if corrected {
            format!(
                "closed-loop data: {}. The input answers the output's noise, so the direct \
                 least-squares (ARX) fit is biased; the closed-loop output-error fit (CLOE, \
                 --closed-loop) corrects for the loop: read its figures, not the ARX ones",
                seen.join("; ")
            )
        } else {
            format!(
                "closed-loop data: {}. The input answers the output's noise, so least squares \
                 is biased and the fit can be poor however long the run; identify from an \
                 open-loop PRBS run (assets/scenarios/paper/01-identification.toml), add an \
                 independent excitation to the reference, or fit with --closed-loop SCENARIO \
                 (CLOE, for a fixed law)",
                seen.join("; ")
            )
        },
    })
}

/// What a trace's law columns say about a loop: a reference that moves, an adaptive law's
/// estimator columns. `r` the reference columns over the rows used, `estimator` whether `a11`
/// is there.
pub fn law_columns(r: [Option<&[f64]>; AXES], estimator: bool) -> Option<String> {
    let mut s = Vec::new();
    for (i, c) in r.iter().enumerate() {
        if let Some(c) = c {
            let (lo, hi) = c
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(*v), b.max(*v))
                });
            if hi > lo {
                s.push(format!(
                    "the reference r{}_m moves ({:.1} … {:.1} mm)",
                    i + 1,
                    lo * 1e3,
                    hi * 1e3
                ));
            }
        }
    }
    if estimator {
        s.push(
            "the trace has a model-based law's parameter columns (a11 …: a self-tuning or \
                fixed RST loop)"
                .into(),
        );
    }
    (!s.is_empty()).then(|| s.join(", "))
}

/// The excitation warning for condition number `cond` of ARX(na, nb)'s column-normalised Φ.
pub fn excitation(cond: f64, na: usize, nb: usize) -> Option<Warning> {
    (cond.is_nan() || cond > MAX_CONDITION).then(|| Warning {
        kind: WarningKind::Excitation,
        text: format!(
            "too little excitation: the regressor matrix of ARX({na}, {nb}) has condition number \
             {} (column-normalised; above {MAX_CONDITION:.0e}), so some parameters are barely \
             determined by the data; excite both inputs with a PRBS or multisine of a few volts \
             (assets/scenarios/paper/01-identification.toml) or lower the orders",
            if cond.is_finite() {
                format!("{cond:.3e}")
            } else {
                "infinite (singular)".into()
            }
        ),
    })
}

/// The saturation warning for the applied voltages of `rows`.
pub fn saturation(rows: &Rows) -> Option<Warning> {
    let mut s = Vec::new();
    for j in 0..AXES {
        let u = &rows.u_applied_v[j][rows.from..rows.to];
        if let Some(f) = saturation_fraction(u, DEFAULT_U_MAX_V).filter(|f| *f > MAX_SATURATION) {
            s.push(format!("u{} in {:.1} % of the rows", j + 1, 100.0 * f));
        }
    }
    (!s.is_empty()).then(|| Warning {
        kind: WarningKind::Saturation,
        text: format!(
            "saturation: the input sits at the ±{DEFAULT_U_MAX_V} V rail: {} (more than {:.0} %). \
             The rig is driven where the motors, the DAC and the end stops are least linear; \
             lower the excitation's amplitude (in closed loop: the reference's, or the gains)",
            s.join(", "),
            100.0 * MAX_SATURATION
        ),
    })
}

/// The gaps warning: `gaps` jumps in the tick sequence totalling `missing_ticks`, and the
/// trace's last `link_lost_samples`, over `rows` rows.
pub fn gaps(
    gaps: usize,
    missing_ticks: u64,
    link_lost: Option<f64>,
    rows: usize,
) -> Option<Warning> {
    let lost = link_lost
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(0.0);
    let share = (missing_ticks as f64).max(lost) / (rows.max(1) as f64 + missing_ticks as f64);
    ((gaps > 0 || lost > 0.0) && share > MAX_GAP_SHARE).then(|| Warning {
        kind: WarningKind::Gaps,
        text: format!(
            "gaps: {gaps} jumps in the tick sequence, {missing_ticks} ticks missing{} ({:.1} % of \
             the run); no equation spans a gap, but each costs max(na, nb) equations and the \
             simulated fit bridges it by holding the input. Record on a quieter host or link \
             (docs/design.md §11)",
            if lost > 0.0 {
                format!(", link_lost_samples = {lost}")
            } else {
                String::new()
            },
            100.0 * share
        ),
    })
}
