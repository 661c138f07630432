//! The MIMO ARX model of the paper's eq. (3)–(4), for any na, nb and number of outputs m.
//!
//! ```text
//! A(q⁻¹) Y(k) = B(q⁻¹) U(k)
//! A(q⁻¹) = I + A₁ q⁻¹ + … + A_na q⁻ⁿᵃ,    B(q⁻¹) = B₁ q⁻¹ + … + B_nb q⁻ⁿᵇ     (m×m coefficients)
//! y_i(k) = θ_i Ψ(k)
//! ```
//!
//! Layout, exactly as eq. (4) generalised: row i of θ is
//! `[a(i,1)₁ … a(i,1)_na, a(i,2)₁ … a(i,2)_na, …, b(i,1)₁ … b(i,1)_nb, b(i,2)₁ … , …]`
//! and the regressor is
//! `Ψ(k)ᵀ = [−y₁(k−1) … −y₁(k−na), −y₂(k−1) …, …, u₁(k−1) … u₁(k−nb), u₂(k−1) …, …]`.
//! For the paper's 2×2 ARX(2,2) that is θ₁ = [a11 a12 a21 a22 b11 b12 b21 b22] with
//! A(1,1) = 1 + a11 q⁻¹ + a12 q⁻², A(1,2) = a21 q⁻¹ + a22 q⁻², B(1,1) = b11 q⁻¹ + b12 q⁻², …
//!
//! Units: the outputs are in the unit the model file declares (`output_unit`, millimetres for the
//! paper's Table 1 and for every model this project writes; docs/design.md §9), the inputs in
//! volts.

use crate::file_error::FileError;
use crate::poly::{Poly, PolyMatrix};
use nalgebra::{Complex, DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The unit of the model's outputs (and of an estimator's prediction errors and δ).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutputUnit {
    /// Millimetres: the paper's Table 1 and this project's models.
    Mm,
    /// Metres.
    M,
}

impl OutputUnit {
    /// Multiply a value in metres by this to get the model's unit.
    pub fn per_metre(self) -> f64 {
        match self {
            OutputUnit::Mm => 1000.0,
            OutputUnit::M => 1.0,
        }
    }

    /// The unit's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            OutputUnit::Mm => "mm",
            OutputUnit::M => "m",
        }
    }
}

/// A MIMO ARX model. Construct with [`ArxModel::new`] (validated) or read a TOML file.
#[derive(Clone, Debug, PartialEq)]
pub struct ArxModel {
    name: String,
    description: String,
    m: usize,
    na: usize,
    nb: usize,
    output_unit: OutputUnit,
    sample_rate_hz: f64,
    theta: DMatrix<f64>,
}

/// Errors reading, writing or building an ARX model. Each names the file (when there is one) and
/// the field.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ModelError {
    /// The file could not be read or written: its path and the OS's error.
    #[error(transparent)]
    Io(#[from] FileError),
    /// A model named in a scenario is in none of the places looked at, or is not a built-in.
    #[error("{file}: {why}")]
    NotFound {
        /// The name as written (shortened when very long).
        file: String,
        /// `not found; tried A (beside the scenario), then B (…)`, or the built-ins.
        why: String,
    },
    /// The file is not valid TOML for a model (syntax, a missing or unknown key, a wrong type).
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file's path.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was expected.
        message: String,
    },
    /// A field has a value that breaks a rule.
    #[error("{file}: field `{field}`: {message}")]
    Field {
        /// The file's path, or `<model>` when built in code.
        file: String,
        /// The offending field.
        field: String,
        /// The rule it breaks.
        message: String,
    },
}

/// The TOML form of a model file. Unknown keys are errors.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    #[serde(default)]
    name: String,
    #[serde(default)]
    description: String,
    output_unit: OutputUnit,
    #[serde(default = "default_input_unit")]
    input_unit: String,
    sample_rate_hz: f64,
    outputs: usize,
    na: usize,
    nb: usize,
    theta: Vec<Vec<f64>>,
}

fn default_input_unit() -> String {
    "V".into()
}

impl ArxModel {
    /// Builds a model from θ (m rows of m·(na+nb) values, paper layout), checking every rule.
    pub fn new(
        m: usize,
        na: usize,
        nb: usize,
        theta: DMatrix<f64>,
        output_unit: OutputUnit,
        sample_rate_hz: f64,
    ) -> Result<Self, ModelError> {
        Self::validated("<model>", m, na, nb, theta, output_unit, sample_rate_hz)
    }

    fn validated(
        file: &str,
        m: usize,
        na: usize,
        nb: usize,
        theta: DMatrix<f64>,
        output_unit: OutputUnit,
        sample_rate_hz: f64,
    ) -> Result<Self, ModelError> {
        let field = |f: &str, msg: String| ModelError::Field {
            file: file.to_string(),
            field: f.to_string(),
            message: msg,
        };
        if m == 0 {
            return Err(field("outputs", "must be at least 1".into()));
        }
        if na == 0 {
            return Err(field("na", "must be at least 1".into()));
        }
        if nb == 0 {
            return Err(field("nb", "must be at least 1".into()));
        }
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(field(
                "sample_rate_hz",
                format!("must be a positive number of hertz, got {sample_rate_hz}"),
            ));
        }
        let n = m * (na + nb);
        if theta.nrows() != m {
            return Err(field(
                "theta",
                format!("expected {m} rows (one per output), got {}", theta.nrows()),
            ));
        }
        if theta.ncols() != n {
            return Err(field(
                "theta",
                format!(
                    "expected rows of {n} values (outputs·(na+nb) = {m}·({na}+{nb})), got {}",
                    theta.ncols()
                ),
            ));
        }
        if let Some((idx, v)) = theta.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            // nalgebra stores column-major.
            let (r, c) = (idx % m, idx / m);
            return Err(field(
                &format!("theta[{r}][{c}]"),
                format!("must be finite, got {v}"),
            ));
        }
        Ok(ArxModel {
            name: String::new(),
            description: String::new(),
            m,
            na,
            nb,
            output_unit,
            sample_rate_hz,
            theta,
        })
    }

    /// Sets the model's name (kept in its file).
    #[must_use]
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// Sets the model's description (kept in its file).
    #[must_use]
    pub fn with_description(mut self, d: impl Into<String>) -> Self {
        self.description = d.into();
        self
    }

    /// Builds a model from polynomial matrices A (monic, degree na) and B (B₀ = 0, degree nb).
    pub fn from_polys(
        a: &PolyMatrix,
        b: &PolyMatrix,
        output_unit: OutputUnit,
        sample_rate_hz: f64,
    ) -> Result<Self, ModelError> {
        let m = a.rows();
        let (na, nb) = (a.degree(), b.degree());
        let mut theta = DMatrix::zeros(m, m * (na + nb));
        for i in 0..m {
            for j in 0..m {
                for l in 1..=na {
                    theta[(i, j * na + l - 1)] = a.coeffs()[l][(i, j)];
                }
                for l in 1..=nb {
                    theta[(i, m * na + j * nb + l - 1)] = b.coeffs()[l][(i, j)];
                }
            }
        }
        Self::new(m, na, nb, theta, output_unit, sample_rate_hz)
    }

    /// The model's name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The model's description.
    pub fn description(&self) -> &str {
        &self.description
    }
    /// Number of outputs (= inputs) m.
    pub fn outputs(&self) -> usize {
        self.m
    }
    /// Order of A.
    pub fn na(&self) -> usize {
        self.na
    }
    /// Order of B.
    pub fn nb(&self) -> usize {
        self.nb
    }
    /// Number of parameters per output row, m·(na+nb).
    pub fn n_params(&self) -> usize {
        self.m * (self.na + self.nb)
    }
    /// The unit of the outputs.
    pub fn output_unit(&self) -> OutputUnit {
        self.output_unit
    }
    /// Sample rate [Hz].
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
    /// θ, m × m(na+nb), paper layout.
    pub fn theta(&self) -> &DMatrix<f64> {
        &self.theta
    }
    /// Row i of θ.
    pub fn theta_row(&self, i: usize) -> DVector<f64> {
        self.theta.row(i).transpose()
    }
    /// Replaces θ (same shape), rejecting non-finite values.
    pub fn set_theta(&mut self, theta: DMatrix<f64>) -> Result<(), ModelError> {
        let v = Self::new(
            self.m,
            self.na,
            self.nb,
            theta,
            self.output_unit,
            self.sample_rate_hz,
        )?;
        self.theta = v.theta;
        Ok(())
    }

    /// Writes θ from one row vector per output (as estimators hold them), without validation of
    /// finiteness: callers hold finite estimates. Panics never; mismatched lengths are ignored
    /// beyond the shorter length.
    pub fn set_rows_from(&mut self, rows: &[&DVector<f64>]) {
        for (i, r) in rows.iter().enumerate().take(self.m) {
            for (j, v) in r.iter().enumerate().take(self.n_params()) {
                self.theta[(i, j)] = *v;
            }
        }
    }

    /// A(q⁻¹), monic, degree na.
    pub fn a_poly(&self) -> PolyMatrix {
        let (m, na) = (self.m, self.na);
        let mut a = PolyMatrix::zeros(m, m, na);
        if let Some(c0) = a.coeff_mut(0) {
            c0.fill_with_identity();
        }
        for l in 1..=na {
            if let Some(c) = a.coeff_mut(l) {
                for i in 0..m {
                    for j in 0..m {
                        c[(i, j)] = self.theta[(i, j * na + l - 1)];
                    }
                }
            }
        }
        a
    }

    /// B(q⁻¹), with B₀ = 0, degree nb.
    pub fn b_poly(&self) -> PolyMatrix {
        let (m, na, nb) = (self.m, self.na, self.nb);
        let mut b = PolyMatrix::zeros(m, m, nb);
        for l in 1..=nb {
            if let Some(c) = b.coeff_mut(l) {
                for i in 0..m {
                    for j in 0..m {
                        c[(i, j)] = self.theta[(i, m * na + j * nb + l - 1)];
                    }
                }
            }
        }
        b
    }

    /// Open-loop poles (z-plane): roots of det A.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        // A is monic, so the block companion always exists.
        self.a_poly().roots().unwrap_or_default()
    }

    /// Transmission zeros (z-plane): roots of det B, after removing the one-sample delay.
    pub fn zeros(&self) -> Vec<Complex<f64>> {
        let d = self.b_poly().det().unwrap_or_else(|_| Poly::zero());
        // det B has at least m leading zero coefficients (B₀ = 0); Poly::roots drops leading
        // zeros, which removes the pure delay.
        d.roots()
    }

    /// Predicts the outputs for a regressor: ŷ = θ Ψ.
    pub fn predict(&self, psi: &DVector<f64>) -> DVector<f64> {
        &self.theta * psi
    }

    /// Simulates the model from rest (zero initial conditions) on an input sequence: `u[k]` is the
    /// input vector u(k), the result `y[k]` is y(k). Inputs shorter than m are zero-padded.
    pub fn simulate(&self, u: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let mut reg = Regressor::new(self.m, self.na, self.nb);
        let mut out = Vec::with_capacity(u.len());
        for k in 0..u.len() {
            if k > 0 {
                reg.push_u(&u[k - 1]);
            }
            let y = self.predict(reg.psi());
            let yv: Vec<f64> = y.iter().copied().collect();
            reg.push_y(&yv);
            out.push(yv);
        }
        out
    }

    /// Reads a model TOML file. Errors name the file, and the line and column or the field.
    pub fn from_toml_file(path: &Path) -> Result<Self, ModelError> {
        let file = path.display().to_string();
        let text = crate::file_error::read_to_string(path)?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses a model from TOML text; `file` names the source in errors, with the line and
    /// column of the offending value.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Self, ModelError> {
        Self::parse_toml(text, file).map_err(|e| match e {
            ModelError::Field {
                file,
                field,
                message,
            } => match crate::toml_pos::key_line_col(text, &field) {
                Some((line, column)) => ModelError::Parse {
                    file,
                    line,
                    column,
                    message: format!("{field}: {message}"),
                },
                None => ModelError::Field {
                    file,
                    field,
                    message,
                },
            },
            other => other,
        })
    }

    fn parse_toml(text: &str, file: &str) -> Result<Self, ModelError> {
        let mf: ModelFile = toml::from_str(text).map_err(|e| {
            let (line, column) = crate::toml_pos::error_line_col(text, &e);
            ModelError::Parse {
                file: file.to_string(),
                line,
                column,
                message: crate::toml_pos::short_message(e.message()),
            }
        })?;
        if mf.input_unit != "V" {
            return Err(ModelError::Field {
                file: file.into(),
                field: "input_unit".into(),
                message: format!("only \"V\" is supported, got {:?}", mf.input_unit),
            });
        }
        let n = mf.outputs * (mf.na + mf.nb);
        if mf.theta.len() != mf.outputs {
            return Err(ModelError::Field {
                file: file.into(),
                field: "theta".into(),
                message: format!(
                    "expected {} rows (one per output), got {}",
                    mf.outputs,
                    mf.theta.len()
                ),
            });
        }
        for (i, row) in mf.theta.iter().enumerate() {
            if row.len() != n {
                return Err(ModelError::Field {
                    file: file.into(),
                    field: format!("theta[{i}]"),
                    message: format!(
                        "expected {n} values (outputs·(na+nb) = {}·({}+{})), got {}",
                        mf.outputs,
                        mf.na,
                        mf.nb,
                        row.len()
                    ),
                });
            }
        }
        let flat: Vec<f64> = mf.theta.iter().flatten().copied().collect();
        let theta = if mf.outputs == 0 || n == 0 {
            DMatrix::zeros(mf.outputs, n)
        } else {
            DMatrix::from_row_slice(mf.outputs, n, &flat)
        };
        let model = Self::validated(
            file,
            mf.outputs,
            mf.na,
            mf.nb,
            theta,
            mf.output_unit,
            mf.sample_rate_hz,
        )?;
        Ok(model.with_name(mf.name).with_description(mf.description))
    }

    /// The model as TOML text, in the same form [`ArxModel::from_toml_str`] reads.
    pub fn to_toml_string(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!("name = {:?}\n", self.name));
        s.push_str(&format!("description = {:?}\n", self.description));
        s.push_str(&format!(
            "# Outputs in {}, inputs in volts (docs/design.md §9).\n",
            self.output_unit.symbol()
        ));
        s.push_str(&format!(
            "output_unit = \"{}\"\n",
            self.output_unit.symbol()
        ));
        s.push_str("input_unit = \"V\"\n");
        s.push_str(&format!("sample_rate_hz = {:?}\n", self.sample_rate_hz));
        s.push_str(&format!(
            "outputs = {}\nna = {}\nnb = {}\n",
            self.m, self.na, self.nb
        ));
        s.push_str("# One row per output, the paper's eq. (4) layout:\n");
        s.push_str("# [a(i,1) 1..na, a(i,2) 1..na, ..., b(i,1) 1..nb, b(i,2) 1..nb, ...]\n");
        s.push_str("theta = [\n");
        for i in 0..self.m {
            let row: Vec<String> = self.theta.row(i).iter().map(|v| format!("{v:?}")).collect();
            s.push_str(&format!("  [{}],\n", row.join(", ")));
        }
        s.push_str("]\n");
        s
    }

    /// Writes the model to a TOML file.
    pub fn write_toml_file(&self, path: &Path) -> Result<(), ModelError> {
        Ok(crate::file_error::write(path, self.to_toml_string())?)
    }
}

/// The regressor Ψ(k) of eq. (4), kept up to date by shifting in new samples.
///
/// Use: at tick k, [`Regressor::push_u`] the input u(k−1) applied over the last interval; now
/// [`Regressor::psi`] is Ψ(k). After using it, [`Regressor::push_y`] the output y(k), ready for
/// tick k + 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Regressor {
    m: usize,
    na: usize,
    nb: usize,
    psi: DVector<f64>,
}

impl Regressor {
    /// An all-zero regressor (the system at rest).
    pub fn new(m: usize, na: usize, nb: usize) -> Self {
        Regressor {
            m,
            na,
            nb,
            psi: DVector::zeros(m * (na + nb)),
        }
    }

    /// Ψ as it stands.
    pub fn psi(&self) -> &DVector<f64> {
        &self.psi
    }

    /// Shifts in the outputs y(k) (values beyond `y.len()` count as 0).
    pub fn push_y(&mut self, y: &[f64]) {
        let na = self.na;
        for j in 0..self.m {
            let base = j * na;
            for l in (1..na).rev() {
                self.psi[base + l] = self.psi[base + l - 1];
            }
            self.psi[base] = -y.get(j).copied().unwrap_or(0.0);
        }
    }

    /// Shifts in the inputs u(k−1), the ones applied over the interval that just ended.
    pub fn push_u(&mut self, u: &[f64]) {
        let (na, nb) = (self.na, self.nb);
        for j in 0..self.m {
            let base = self.m * na + j * nb;
            for l in (1..nb).rev() {
                self.psi[base + l] = self.psi[base + l - 1];
            }
            self.psi[base] = u.get(j).copied().unwrap_or(0.0);
        }
    }

    /// Resets to rest.
    pub fn clear(&mut self) {
        self.psi.fill(0.0);
    }
}

/// Natural frequency [Hz] and modulus of a z-plane pole at sample period `dt_s`:
/// s = ln(z)/T, ωn = |s|.
pub fn pole_frequency_hz(z: Complex<f64>, dt_s: f64) -> f64 {
    (z.ln() / dt_s).norm() / (2.0 * std::f64::consts::PI)
}

/// Decay rate [1/s] of a z-plane pole: −ln|z|/T.
pub fn pole_decay_per_s(z: Complex<f64>, dt_s: f64) -> f64 {
    -z.norm().ln() / dt_s
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const TABLE1: &str = include_str!("../../assets/models/table1.toml");

    #[test]
    fn table1_reads_in_paper_layout() {
        let m = ArxModel::from_toml_str(TABLE1, "table1.toml").unwrap();
        assert_eq!((m.outputs(), m.na(), m.nb()), (2, 2, 2));
        assert_eq!(m.output_unit(), OutputUnit::Mm);
        let a = m.a_poly();
        let b = m.b_poly();
        // A(1,1) = 1 + a11 q^-1 + a12 q^-2 with a11 = -1.9641, a12 = 0.9687.
        assert_eq!(a.entry(0, 0).0, vec![1.0, -1.9641, 0.9687]);
        // A(1,2) = a21 q^-1 + a22 q^-2 = -0.0022, 0.0020; A(2,1) = a31, a32 = -0.0020, 0.0070.
        assert_eq!(a.entry(0, 1).0, vec![0.0, -0.0022, 0.0020]);
        assert_eq!(a.entry(1, 0).0, vec![0.0, -0.0020, 0.0070]);
        assert_eq!(a.entry(1, 1).0, vec![1.0, -1.9683, 0.9812]);
        // B(1,1) = b11, b12 = 0.0134, -0.0150; B(2,2) = b41, b42 = 0.0150, -0.0127.
        assert_eq!(b.entry(0, 0).0, vec![0.0, 0.0134, -0.0150]);
        assert_eq!(b.entry(0, 1).0, vec![0.0, 0.0020, 0.0070]);
        assert_eq!(b.entry(1, 0).0, vec![0.0, 0.0008, 0.0021]);
        assert_eq!(b.entry(1, 1).0, vec![0.0, 0.0150, -0.0127]);
    }

    #[test]
    fn table1_diagonal_poles_match_design_note() {
        // docs/design.md §12: y1 4.35 Hz |z| 0.9842, y2 7.27 Hz |z| 0.9906 (diagonal polynomials).
        let m = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let a = m.a_poly();
        for (i, f_hz, modulus) in [(0, 4.35, 0.9842), (1, 7.27, 0.9906)] {
            let r = a.entry(i, i).roots();
            assert!((pole_frequency_hz(r[0], 0.0025) - f_hz).abs() < 0.01);
            assert!((r[0].norm() - modulus).abs() < 1e-4);
        }
    }

    #[test]
    fn prediction_uses_regressor_layout() {
        let m = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let mut reg = Regressor::new(2, 2, 2);
        reg.push_y(&[1.0, 2.0]); // y(k-2)
        reg.push_u(&[0.5, -0.5]); // u(k-2)
        reg.push_y(&[3.0, 4.0]); // y(k-1)
        reg.push_u(&[1.5, 2.5]); // u(k-1)
        let psi = reg.psi();
        assert_eq!(
            psi.as_slice(),
            &[-3.0, -1.0, -4.0, -2.0, 1.5, 0.5, 2.5, -0.5]
        );
        let y = m.predict(psi);
        let by_hand = 1.9641 * 3.0 - 0.9687 * 1.0 + 0.0022 * 4.0 - 0.0020 * 2.0 + 0.0134 * 1.5
            - 0.0150 * 0.5
            + 0.0020 * 2.5
            + 0.0070 * -0.5;
        assert!((y[0] - by_hand).abs() < 1e-12);
    }

    #[test]
    fn toml_round_trip() {
        let m = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let text = m.to_toml_string();
        let back = ArxModel::from_toml_str(&text, "round").unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn bad_files_name_file_and_field() {
        let wrong_len = TABLE1.replace("0.0134, -0.0150, 0.0020, 0.0070]", "0.0134]");
        let e = ArxModel::from_toml_str(&wrong_len, "bad.toml").unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("bad.toml"), "{s}");
        assert!(
            s.contains("theta[0]") && s.contains("expected 8 values"),
            "{s}"
        );

        let unknown = format!("{TABLE1}\ncolour = \"red\"\n");
        let s = ArxModel::from_toml_str(&unknown, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(s.starts_with("bad.toml:"), "{s}");
        assert!(s.contains("colour"), "{s}");

        let unit = TABLE1.replace("output_unit = \"mm\"", "output_unit = \"inch\"");
        let e = ArxModel::from_toml_str(&unit, "u.toml").unwrap_err();
        match e {
            ModelError::Parse { line, .. } => {
                let want = TABLE1
                    .lines()
                    .position(|l| l.starts_with("output_unit"))
                    .unwrap()
                    + 1;
                assert_eq!(line, want);
            }
            other => panic!("expected a parse error, got {other}"),
        }

        let rate = TABLE1.replace("sample_rate_hz = 400.0", "sample_rate_hz = -1.0");
        let s = ArxModel::from_toml_str(&rate, "r.toml")
            .unwrap_err()
            .to_string();
        assert!(s.contains("sample_rate_hz") && s.contains("r.toml"), "{s}");

        let missing = ArxModel::from_toml_file(Path::new("/nonexistent/model.toml"))
            .unwrap_err()
            .to_string();
        assert!(missing.contains("/nonexistent/model.toml"), "{missing}");
    }

    #[test]
    fn simulate_matches_recursion() {
        let m = ArxModel::from_toml_str(TABLE1, "t").unwrap();
        let u: Vec<Vec<f64>> = (0..50).map(|k| vec![(k as f64 * 0.3).sin(), 1.0]).collect();
        let y = m.simulate(&u);
        // Check eq. (3) directly at k = 10: y(k) = -A1 y(k-1) - A2 y(k-2) + B1 u(k-1) + B2 u(k-2).
        let a = m.a_poly();
        let b = m.b_poly();
        let k = 10;
        for i in 0..2 {
            let mut v = 0.0;
            for j in 0..2 {
                for l in 1..=2 {
                    v -= a.coeffs()[l][(i, j)] * y[k - l][j];
                    v += b.coeffs()[l][(i, j)] * u[k - l][j];
                }
            }
            assert!((v - y[k][i]).abs() < 1e-12);
        }
    }
}
