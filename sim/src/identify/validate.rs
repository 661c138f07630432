//! Validating an identified model (MATLAB's `compare` and `resid` on data the model never saw):
//! the simulated and one-step-ahead fits on separate data (another trace, or the held-out end of
//! the same one), the residual test ([`super::resid`]), the order and delay table
//! ([`super::orders`]) and the warnings ([`super::checks`]), in one [`Analysis`].

use super::checks::{self, Warning, WarningKind};
use super::orders::{OrderTable, condition_number, order_table, regressors};
use super::resid::{ResidualTest, residual_test, residuals};
use super::rows::Rows;
use super::{
    Identified, IdentifyError, finite_fit, identify, simulated_fit, time_step, trace_ticks,
};
use crate::trace::TraceReader;
use controller::arx::ArxModel;
use controller::io::AXES;
use serde::Serialize;

/// The fits of a model on data it was not estimated from.
#[derive(Clone, Debug, Serialize)]
pub struct Validation {
    /// Where the data came from: `held-out last 30 % (rows 5601…8001)` or the trace's path.
    pub source: String,
    /// Rows of validation data.
    pub rows: usize,
    /// Simulated fit per output [%] (free run on the inputs, initial conditions from the data).
    pub fit_percent: [Option<f64>; AXES],
    /// One-step-ahead fit per output [%].
    pub prediction_fit_percent: [Option<f64>; AXES],
}

/// The fits of `model` on `rows` (`ticks` of the same trace).
pub fn validate(
    model: &ArxModel,
    rows: &Rows,
    ticks: Option<&[u64]>,
    source: String,
) -> Validation {
    let fit = simulated_fit(model, rows.y_m, rows.u_applied_v, ticks, rows.from, rows.to)
        .unwrap_or([None; AXES]);
    let res = residuals(model, rows);
    let per_m = model.output_unit().per_metre();
    let mut pred = [None; AXES];
    for i in 0..AXES {
        let (y, yh): (Vec<f64>, Vec<f64>) = (rows.from..rows.to)
            .zip(&res.y_hat[i])
            .filter(|(_, p)| p.is_finite())
            .map(|(k, p)| (rows.y_m[i][k] * per_m, *p))
            .unzip();
        pred[i] = finite_fit(&y, &yh);
    }
    Validation {
        source,
        rows: rows.len(),
        fit_percent: fit,
        prediction_fit_percent: pred,
    }
}

/// What `rig identify` is asked for beyond the orders.
#[derive(Clone, Copy, Debug, Default)]
pub struct Options<'a> {
    /// Order of A.
    pub na: usize,
    /// Order of B.
    pub nb: usize,
    /// Rows before this time [s] are not used.
    pub skip_s: f64,
    /// Hold out this last fraction of the rows (after `skip_s`) for validation, in (0, 0.9].
    pub holdout: Option<f64>,
    /// Validate on this trace (and its path, for messages) instead.
    pub validate: Option<(&'a TraceReader, &'a std::path::Path)>,
    /// Compute the order and delay table (48 fits).
    pub orders: bool,
    /// The caller corrects for the loop itself (`rig identify --closed-loop`, CLOE): the
    /// closed-loop warning then says so instead of asking for an open-loop run.
    pub closed_loop_method: bool,
}

/// Everything `rig identify` reports.
#[derive(Clone, Debug)]
pub struct Analysis {
    /// The model, estimated from the estimation rows, and its fits on them.
    pub id: Identified,
    /// Rows used for estimation, `[from, to)`.
    pub estimation_rows: (usize, usize),
    /// The fits on the validation data, if any.
    pub validation: Option<Validation>,
    /// The residual test on the validation data when there are some, else on the estimation
    /// data.
    pub residuals: ResidualTest,
    /// Which data [`Analysis::residuals`] is on.
    pub residuals_on: String,
    /// The order and delay table on the estimation rows.
    pub orders: Option<OrderTable>,
    /// Condition number of the column-normalised Φ of ARX(na, nb) on the estimation rows.
    pub condition_number: f64,
    /// Why the fit may be poor (and the time checks), each once.
    pub warnings: Vec<Warning>,
}

/// The four columns identification reads, and the ticks.
/// Per-output and per-input columns.
type Columns<'a> = ([&'a [f64]; AXES], [&'a [f64]; AXES]);

fn columns(trace: &TraceReader) -> Result<Columns<'_>, IdentifyError> {
    Ok((
        [trace.require("y1_m")?, trace.require("y2_m")?],
        [
            trace.require("u1_applied_v")?,
            trace.require("u2_applied_v")?,
        ],
    ))
}

/// Identifies ARX(na, nb) from `trace` and validates it ([`Options`]).
pub fn analyse_trace(trace: &TraceReader, opts: &Options) -> Result<Analysis, IdentifyError> {
    let t = trace.require("t_s")?;
    if t.len() < 3 {
        return Err(IdentifyError::Data(format!(
            "{} rows are too few to identify anything",
            t.len()
        )));
    }
    let (dt, time_warnings) = time_step(t, trace.column("tick"))?;
    let skip = t.partition_point(|v| *v < t[0] + opts.skip_s);
    let ticks = trace_ticks(trace);
    let (y_m, u_a) = columns(trace)?;
    let n = t.len().min(y_m[0].len());
    let split = match opts.holdout {
        Some(f) if f > 0.0 && f <= 0.9 => skip + ((1.0 - f) * (n - skip) as f64).round() as usize,
        Some(f) => {
            return Err(IdentifyError::Data(format!(
                "--holdout {f}: the held-out fraction must be in (0, 0.9]"
            )));
        }
        None => n,
    };
    let est = Rows::new(y_m, u_a, ticks.as_deref(), skip, split);
    // The excitation first: a singular Φ makes least squares fail, and the error says why.
    let eqs: Vec<usize> = (est.from..est.to)
        .filter(|&k| est.window(k, -(opts.na.max(opts.nb) as isize), 0))
        .collect();
    let (phi, _) = regressors(&est, &eqs, opts.na, opts.nb, 2);
    let cond = condition_number(&phi);
    let excitation = checks::excitation(cond, opts.na, opts.nb);
    let mut id = identify(
        [&y_m[0][..split], &y_m[1][..split]],
        [&u_a[0][..split], &u_a[1][..split]],
        ticks.as_deref().map(|t| &t[..split.min(t.len())]),
        opts.na,
        opts.nb,
        dt,
        skip,
    )
    .map_err(|e| match (e, &excitation) {
        (IdentifyError::Estimator(inner), Some(w)) => {
            IdentifyError::Data(format!("{inner}; {}", w.text))
        }
        (e, _) => e,
    })?;
    id.warnings = time_warnings.clone();
    let est_res = residual_test(&est, &residuals(&id.model, &est));
    // Validation data.
    let (validation, val_res) = if let Some((v, vpath)) = opts.validate {
        let vt = v.require("t_s")?;
        let (vdt, _) = time_step(vt, v.column("tick"))?;
        if ((vdt - dt) / dt).abs() > 0.01 {
            return Err(IdentifyError::Data(format!(
                "{}: the validation trace's step is {} ms, the estimation trace's {} ms",
                vpath.display(),
                vdt * 1e3,
                dt * 1e3
            )));
        }
        let vticks = trace_ticks(v);
        let (vy, vu) = columns(v)?;
        let rows = Rows::new(vy, vu, vticks.as_deref(), 0, vt.len());
        let val = validate(
            &id.model,
            &rows,
            vticks.as_deref(),
            vpath.display().to_string(),
        );
        let r = residual_test(&rows, &residuals(&id.model, &rows));
        (
            Some(val),
            Some((r, format!("the validation trace {}", vpath.display()))),
        )
    } else if split < n {
        let rows = Rows::new(y_m, u_a, ticks.as_deref(), split, n);
        let pct = 100.0 * (n - split) as f64 / (n - skip) as f64;
        let source = format!(
            "held-out last {pct:.0} % of the trace (rows {}…{})",
            split + 1,
            n
        );
        let val = validate(&id.model, &rows, ticks.as_deref(), source.clone());
        let r = residual_test(&rows, &residuals(&id.model, &rows));
        (Some(val), Some((r, format!("the {source}"))))
    } else {
        (None, None)
    };
    let (residuals, residuals_on) =
        val_res.unwrap_or_else(|| (est_res.clone(), "the estimation data".to_string()));
    let orders = if opts.orders { order_table(&est) } else { None };
    // Warnings.
    let mut warnings: Vec<Warning> = time_warnings
        .into_iter()
        .map(|text| Warning {
            kind: WarningKind::Data,
            text,
        })
        .collect();
    let r_cols = [trace.column("r1_m"), trace.column("r2_m")]
        .map(|c| c.map(|c| &c[skip.min(c.len())..split.min(c.len())]));
    let law = checks::law_columns(r_cols, trace.column("a11").is_some());
    warnings.extend(checks::closed_loop(&est_res, law, opts.closed_loop_method));
    warnings.extend(excitation);
    warnings.extend(checks::saturation(&est));
    let missing: u64 = ticks
        .as_deref()
        .map(|t| {
            (skip.max(1)..split.min(t.len()))
                .map(|k| t[k].saturating_sub(t[k - 1]).saturating_sub(1).min(400))
                .sum()
        })
        .unwrap_or(0);
    let link_lost = trace
        .column("link_lost_samples")
        .and_then(|c| c.iter().rev().find(|v| v.is_finite()).copied());
    warnings.extend(checks::gaps(est.gaps(), missing, link_lost, est.len()));
    Ok(Analysis {
        id,
        estimation_rows: (skip, split),
        validation,
        residuals,
        residuals_on,
        orders,
        condition_number: cond,
        warnings,
    })
}
