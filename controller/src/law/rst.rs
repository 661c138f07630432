//! The RST control law of eq. (27), `U = S̃ R⁻¹ (Y_r − Y)`, as a state recursion, and the fixed
//! (non-adaptive) pole-placement law built on it.

use super::tunable::{Param, ParamKey, ParamValue, PolePlacementParams, Tunable, TuneError};
use super::{ControlLaw, DEFAULT_U_MAX_V, DesignStatus, LawDiagnostics, saturate};
use crate::arx::ArxModel;
use crate::design::{self, DesignError, DesignReport, DesignSpec, Designer, RstCoefficients};
use crate::io::{AXES, Axes, Command, Sample};
use nalgebra::{DMatrix, DVector};

/// Default bound on each element of the RST state v, in the model's output unit (mm): far beyond
/// anything a working loop reaches (v = A_m⁻¹ A Y_r is of the order of the reference), small enough
/// that a winding-up R⁻¹ never overflows.
pub const DEFAULT_STATE_LIMIT_MM: f64 = 1e6;

/// `U = S̃ R⁻¹ E` computed as `R v = E, U = S̃ v`:
///
/// ```text
/// v(k) = e(k) − R₁ v(k−1) − … − R_nr v(k−nr)
/// u(k) = S̃₀ v(k) + S̃₁ v(k−1) + … + S̃_ns v(k−ns)
/// ```
///
/// R⁻¹ is often unstable (det R has roots near |z| = 2 for Table 1), so while the output saturates
/// the loop is open and v grows geometrically. Two safeguards, both reported:
///
/// * **Bound** (always on): each element of v is clipped to ±`state_limit_mm`, so the state stays finite
///   even in the paper's plain law. Clipping is flagged (`state_limited`).
/// * **Conditioning** (optional, Hanus-style back-calculation): when u saturates, v(k) is recomputed
///   so that the law would have produced exactly the applied, saturated u:
///   `v(k) = S̃₀⁻¹ (u_sat − Σ_{j≥1} S̃_j v(k−j))`. The paper's law is the plain one; conditioning is
///   our option, off by default.
#[derive(Clone, Debug)]
pub struct RstController {
    m: usize,
    r: Vec<DMatrix<f64>>,
    s: Vec<DMatrix<f64>>,
    /// S̃₀⁻¹ when S̃₀ is well conditioned (`s0_inv_ok`), for conditioning.
    s0_inv: DMatrix<f64>,
    s0_inv_ok: bool,
    hist: Vec<DVector<f64>>,
    state_limit_mm: f64,
    conditioning: bool,
    /// Σ_{j≥1} S̃_j v(k−j), then scratch of the back-calculation.
    scratch: DVector<f64>,
    /// The last step's v(k), u and saturated u: the step's output, kept so that a step
    /// allocates nothing.
    v: DVector<f64>,
    u: DVector<f64>,
    sat: DVector<f64>,
}

/// The result of one RST step (borrowed from the controller, which keeps the buffers).
#[derive(Clone, Debug, PartialEq)]
pub struct RstStep<'a> {
    /// u before saturation.
    pub unsaturated: &'a DVector<f64>,
    /// u after saturation at ±u_max.
    pub saturated: &'a DVector<f64>,
    /// v was clipped at the state bound.
    pub state_limited: bool,
    /// v was back-calculated from the saturated u.
    pub conditioned: bool,
}

impl RstController {
    /// A controller at rest with the given polynomials.
    /// `state_limit_mm` bounds each element of the state, in the model's output unit (mm).
    pub fn new(coeffs: &RstCoefficients, state_limit_mm: f64, conditioning: bool) -> Self {
        let m = coeffs.r.first().map_or(1, |c| c.nrows());
        let depth = coeffs.r.len().max(coeffs.s.len()).max(1);
        let mut c = RstController {
            m,
            r: Vec::new(),
            s: Vec::new(),
            s0_inv: DMatrix::zeros(m, m),
            s0_inv_ok: false,
            hist: vec![DVector::zeros(m); depth],
            state_limit_mm,
            conditioning,
            scratch: DVector::zeros(m),
            v: DVector::zeros(m),
            u: DVector::zeros(m),
            sat: DVector::zeros(m),
        };
        c.set_coefficients(coeffs);
        c
    }

    /// Replaces R and S̃, keeping the state (the self-tuning law redesigns every tick). Coefficients
    /// of the shape already held are copied in place: no allocation.
    pub fn set_coefficients(&mut self, coeffs: &RstCoefficients) {
        copy_coeffs(&mut self.r, &coeffs.r);
        copy_coeffs(&mut self.s, &coeffs.s);
        let depth = self.r.len().max(self.s.len()).max(1);
        if self.hist.len() != depth {
            self.hist.resize(depth, DVector::zeros(self.m));
        }
        self.s0_inv_ok = match self.s.first() {
            Some(s0) if s0.is_square() => {
                if self.s0_inv.shape() != s0.shape() {
                    self.s0_inv = DMatrix::zeros(s0.nrows(), s0.ncols());
                }
                self.s0_inv.copy_from(s0);
                // Refuse a near-singular S̃₀: back-calculation through it would blow up.
                self.s0_inv.try_inverse_mut() && {
                    let cond = s0.norm() * self.s0_inv.norm();
                    cond.is_finite() && cond < 1e12
                }
            }
            _ => false,
        };
    }

    /// Turns conditioning on or off.
    pub fn set_conditioning(&mut self, on: bool) {
        self.conditioning = on;
    }

    /// Whether conditioning is on.
    pub fn conditioning(&self) -> bool {
        self.conditioning
    }

    /// The state bound [mm] (the model's output unit).
    pub fn state_limit_mm(&self) -> f64 {
        self.state_limit_mm
    }

    /// Sets the state bound [mm] (positive; non-positive values are ignored).
    pub fn set_state_limit_mm(&mut self, limit_mm: f64) {
        if limit_mm > 0.0 && limit_mm.is_finite() {
            self.state_limit_mm = limit_mm;
        }
    }

    /// The current v(k−1) … history, newest first.
    pub fn state(&self) -> &[DVector<f64>] {
        &self.hist
    }

    /// Zeroes the state.
    pub fn reset(&mut self) {
        for h in &mut self.hist {
            h.fill(0.0);
        }
    }

    /// One step with error e(k) (model unit) and rail ±u_max [V]. Allocates nothing.
    pub fn step(&mut self, e: &DVector<f64>, u_max_v: f64) -> RstStep<'_> {
        let m = self.m;
        // v(k) = e − Σ R_j v(k−j)
        let v = &mut self.v;
        v.copy_from(e);
        for (j, rj) in self.r.iter().enumerate().skip(1) {
            v.gemv(-1.0, rj, &self.hist[j - 1], 1.0);
        }
        let mut state_limited = clip(v, self.state_limit_mm);
        // Σ_{j≥1} S̃_j v(k−j)
        self.scratch.fill(0.0);
        for (j, sj) in self.s.iter().enumerate().skip(1) {
            self.scratch.gemv(1.0, sj, &self.hist[j - 1], 1.0);
        }
        let u = &mut self.u;
        u.copy_from(&self.scratch);
        if let Some(s0) = self.s.first() {
            u.gemv(1.0, s0, v, 1.0);
        }
        let sat = &mut self.sat;
        sat.copy_from(u);
        let mut any_sat = false;
        for i in 0..m {
            let x = if u[i].is_finite() { u[i] } else { 0.0 };
            sat[i] = x.clamp(-u_max_v, u_max_v);
            any_sat |= x.abs() > u_max_v || !u[i].is_finite();
        }
        let mut conditioned = false;
        if self.conditioning && any_sat && self.s0_inv_ok {
            // v(k) = S̃₀⁻¹ (u_sat − Σ_{j≥1} S̃_j v(k−j)), through the scratch; the newest history
            // slot (about to be overwritten) takes the candidate.
            for i in 0..m {
                self.scratch[i] = sat[i] - self.scratch[i];
            }
            if let Some(back) = self.hist.last_mut() {
                back.gemv(1.0, &self.s0_inv, &self.scratch, 0.0);
                if back.iter().all(|x| x.is_finite()) {
                    v.copy_from(back);
                    state_limited |= clip(v, self.state_limit_mm);
                    conditioned = true;
                }
            }
        }
        self.hist.rotate_right(1);
        self.hist[0].copy_from(v);
        RstStep {
            unsaturated: &self.u,
            saturated: &self.sat,
            state_limited,
            conditioned,
        }
    }
}

/// `dst` becomes a copy of `src`, element by element in place where the shapes agree (no
/// allocation for a redesign of the same shape).
fn copy_coeffs(dst: &mut Vec<DMatrix<f64>>, src: &[DMatrix<f64>]) {
    dst.truncate(src.len());
    for (d, s) in dst.iter_mut().zip(src) {
        if d.shape() == s.shape() {
            d.as_mut_slice().copy_from_slice(s.as_slice());
        } else {
            d.clone_from(s);
        }
    }
    for s in &src[dst.len()..] {
        dst.push(s.clone());
    }
}

/// Clips each element of v to ±`limit_mm` (non-finite ones to 0); true when any was clipped.
fn clip(v: &mut DVector<f64>, limit_mm: f64) -> bool {
    let mut hit = false;
    for x in v.iter_mut() {
        if !x.is_finite() {
            *x = 0.0;
            hit = true;
        } else if x.abs() > limit_mm {
            *x = x.signum() * limit_mm;
            hit = true;
        }
    }
    hit
}

/// Pole placement on a fixed model: the design is solved once, the law never adapts.
#[derive(Clone, Debug)]
pub struct FixedRst {
    model: ArxModel,
    spec: DesignSpec,
    rst: RstCoefficients,
    controller: RstController,
    u_max_v: f64,
    per_metre: f64,
    diag: LawDiagnostics,
    roll_off: bool,
    aux_pole: f64,
}

impl FixedRst {
    /// Designs for `model` and builds the law (±9 V rails, no conditioning, default state bound).
    pub fn new(model: ArxModel, spec: DesignSpec) -> Result<Self, DesignError> {
        Self::with_options(model, spec, false, 0.0)
    }

    /// [`FixedRst::new`] with the design options of the self-tuning law: the roll-off factor
    /// (1 + q⁻¹) in S̃ ([`Designer::with_roll_off`]) and two auxiliary poles per axis at z =
    /// `aux_pole` ([`Designer::with_aux_pole`]; 0: none).
    pub fn with_options(
        model: ArxModel,
        spec: DesignSpec,
        roll_off: bool,
        aux_pole: f64,
    ) -> Result<Self, DesignError> {
        let rst = Designer::for_model(&model, spec.clone())?
            .with_roll_off(roll_off)
            .with_aux_pole(aux_pole)
            .solve(&model)?;
        let controller = RstController::new(&rst, DEFAULT_STATE_LIMIT_MM, false);
        let diag = LawDiagnostics {
            theta: model.theta().transpose().iter().copied().collect(),
            design: Some(DesignStatus {
                condition: Some(rst.condition),
                ..Default::default()
            }),
            ..Default::default()
        };
        Ok(FixedRst {
            per_metre: model.output_unit().per_metre(),
            model,
            spec,
            rst,
            controller,
            u_max_v: DEFAULT_U_MAX_V,
            diag,
            roll_off,
            aux_pole,
        })
    }

    /// Sets the rail [V].
    #[must_use]
    pub fn with_u_max_v(mut self, u_max_v: f64) -> Self {
        self.u_max_v = u_max_v;
        self
    }

    /// Turns anti-windup conditioning on or off.
    #[must_use]
    pub fn with_conditioning(mut self, on: bool) -> Self {
        self.controller.set_conditioning(on);
        self
    }

    /// The controller polynomials.
    pub fn coefficients(&self) -> &RstCoefficients {
        &self.rst
    }

    /// The design specification.
    pub fn spec(&self) -> &DesignSpec {
        &self.spec
    }

    /// Redesigns for new desired poles or delay, keeping the controller state (the history depth
    /// follows R's degree). On an error the law keeps its current design.
    pub fn set_design(&mut self, spec: DesignSpec) -> Result<(), DesignError> {
        let rst = Designer::for_model(&self.model, spec.clone())?
            .with_roll_off(self.roll_off)
            .with_aux_pole(self.aux_pole)
            .solve(&self.model)?;
        self.controller.set_coefficients(&rst);
        if let Some(d) = self.diag.design.as_mut() {
            d.condition = Some(rst.condition);
        }
        self.rst = rst;
        self.spec = spec;
        Ok(())
    }

    /// Turns anti-windup conditioning on or off in a running law.
    pub fn set_conditioning(&mut self, on: bool) {
        self.controller.set_conditioning(on);
    }

    /// The design, the rail and anti-windup.
    pub fn config(&self) -> FixedRstConfig {
        FixedRstConfig {
            design: self.spec.clone(),
            u_max_v: self.u_max_v,
            conditioning: self.controller.conditioning(),
        }
    }
}

/// What a [`FixedRst`] is built from besides its model: the design, the rail and anti-windup.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedRstConfig {
    /// Desired poles, delay d and sample period.
    pub design: DesignSpec,
    /// Output rail [V], default 9.
    pub u_max_v: f64,
    /// Back-calculate the controller state when u saturates (default off).
    pub conditioning: bool,
}

impl FixedRstConfig {
    fn tunable(&mut self) -> PolePlacementParams<'_> {
        PolePlacementParams {
            law: "fixed_rst",
            design: &mut self.design,
            estimator: None,
            u_max_v: &mut self.u_max_v,
            conditioning: &mut self.conditioning,
        }
    }
}

impl Tunable for FixedRstConfig {
    /// ζ, ωn and d, then the rail and anti-windup.
    fn params(&self) -> Vec<Param> {
        self.clone().tunable().params()
    }

    fn set_param(&mut self, key: ParamKey, value: &ParamValue) -> Result<(), TuneError> {
        self.tunable().set_param(key, value)
    }
}

impl Tunable for FixedRst {
    fn params(&self) -> Vec<Param> {
        self.config().params()
    }

    /// A new design is solved at once (keeping the controller state); a design that fails
    /// changes nothing.
    fn set_param(&mut self, key: ParamKey, value: &ParamValue) -> Result<(), TuneError> {
        let mut c = self.config();
        c.set_param(key, value)?;
        if c.design != self.spec {
            self.set_design(c.design)?;
        }
        self.u_max_v = c.u_max_v;
        self.set_conditioning(c.conditioning);
        Ok(())
    }
}

impl ControlLaw for FixedRst {
    fn name(&self) -> &'static str {
        "fixed_rst"
    }

    fn step(&mut self, sample: &Sample, reference_m: &Axes) -> Command {
        let m = self.model.outputs().min(AXES);
        let mut e = DVector::zeros(self.model.outputs());
        for i in 0..m {
            e[i] = (reference_m[i] - sample.y_m[i]) * self.per_metre;
        }
        let out = self.controller.step(&e, self.u_max_v);
        let mut u = [0.0; AXES];
        let mut raw = [0.0; AXES];
        for i in 0..m {
            u[i] = out.saturated[i];
            raw[i] = out.unsaturated[i];
        }
        let (_, sat) = saturate(&raw, self.u_max_v);
        self.diag.unsaturated_v = raw;
        self.diag.saturated = sat;
        self.diag.state_limited = out.state_limited;
        self.diag.conditioned = out.conditioned;
        Command { volts: u }
    }

    fn diagnostics(&self) -> &LawDiagnostics {
        &self.diag
    }

    fn reset(&mut self) {
        self.controller.reset();
    }

    fn design_report(&self) -> Option<DesignReport> {
        Some(design::analyse(&self.model, &self.spec, self.rst.clone()))
    }
}
