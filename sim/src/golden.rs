//! Golden metrics: the expected metrics of a scenario with tolerances (`assets/golden/*.toml`),
//! and the comparison that `rig regress` reports.
//!
//! ```toml
//! scenario = "scenarios/paper/02-pid-tracking.toml"   # relative to the assets directory
//! default_rel_tol = 0.05                               # |got − expected| ≤ abs + rel·|expected|
//! default_abs_tol = 1e-6
//!
//! [metrics]
//! "m1.rms_error_m" = 0.00193                           # a value: the default tolerances
//! "m1.rail_flips_per_s" = { expected = 131.0, rel_tol = 0.5 }
//! ```
//!
//! A metric fails when it leaves its band in either direction: an unexplained improvement is as
//! suspicious in a deterministic simulation as a regression. The report says which way it moved
//! and whether that is better or worse for that metric.

use crate::experiment::Metrics;
use controller::toml_pos::error_line_col;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A metric's expectation: a plain value (default tolerances) or a table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Expectation {
    /// The expected value with the file's default tolerances.
    Value(f64),
    /// The expected value with its own tolerances.
    Banded {
        /// Expected value.
        expected: f64,
        /// Relative tolerance (fraction of |expected|).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rel_tol: Option<f64>,
        /// Absolute tolerance, in the metric's unit.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        abs_tol: Option<f64>,
    },
}

impl Expectation {
    /// The expected value.
    pub fn expected(&self) -> f64 {
        match self {
            Expectation::Value(v) => *v,
            Expectation::Banded { expected, .. } => *expected,
        }
    }
}

/// A golden file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Golden {
    /// The scenario, relative to the assets directory.
    pub scenario: String,
    /// Default relative tolerance, 0.05.
    #[serde(default = "default_rel")]
    pub default_rel_tol: f64,
    /// Default absolute tolerance, 1e-6.
    #[serde(default = "default_abs")]
    pub default_abs_tol: f64,
    /// Expected metrics by name.
    pub metrics: BTreeMap<String, Expectation>,
}

fn default_rel() -> f64 {
    0.05
}
fn default_abs() -> f64 {
    1e-6
}

/// One encoder count of the paper preset [m] (2π·10 mm / 1600): the resolution of every
/// measured position, so the least absolute tolerance a position metric can honestly have.
pub const ENCODER_COUNT_M: f64 = 2.0 * std::f64::consts::PI * 0.01 / 1600.0;

/// The expectation a new metric gets: positions within one encoder count (they are quantised),
/// suppression ratios within 40 % (a ratio of amplitudes a few counts large moves by a third when
/// one amplitude moves by a count), everything else the file's defaults.
pub fn default_expectation(name: &str, v: f64) -> Expectation {
    let n = name.rsplit('.').next().unwrap_or(name);
    if n.ends_with("_m") {
        Expectation::Banded {
            expected: v,
            rel_tol: None,
            abs_tol: Some(ENCODER_COUNT_M),
        }
    } else if n == "suppression_ratio" {
        Expectation::Banded {
            expected: v,
            rel_tol: Some(0.4),
            abs_tol: None,
        }
    } else {
        Expectation::Value(v)
    }
}

/// Which way is better for a metric.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Better {
    /// Smaller is better (errors, saturation, flips).
    Lower,
    /// Larger is better (suppression, fit).
    Higher,
    /// Neither (descriptive: poles, uncontrolled amplitudes).
    Neither,
}

/// The sense of a metric, from its name.
pub fn better(name: &str) -> Better {
    let n = name.rsplit('.').next().unwrap_or(name);
    if n.contains("uncontrolled") || n.starts_with("pole_") {
        Better::Neither
    } else if n.ends_with("error_m")
        || n.contains("flips")
        || n == "saturation_fraction"
        || n == "amplitude_m"
        || n == "amplitude_deficit_m"
        || n == "overshoot_percent"
        || n == "rise_time_s"
        || n == "settling_time_s"
        || n.starts_with("itae_")
        || n.starts_with("iae_")
        || n.starts_with("ise_")
    {
        Better::Lower
    } else if n == "suppression_ratio" || n == "fit_percent" {
        Better::Higher
    } else {
        Better::Neither
    }
}

/// One metric's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// Metric name.
    pub name: String,
    /// Expected.
    pub expected: f64,
    /// Got (`None` when the run did not produce it).
    pub got: Option<f64>,
    /// Allowed |difference|.
    pub tolerance: f64,
    /// Inside the band.
    pub pass: bool,
}

impl Check {
    /// A one-line account: expected, got, change, direction.
    pub fn describe(&self) -> String {
        match self.got {
            None => format!(
                "{}: expected {:.6e}, but the run did not produce it",
                self.name, self.expected
            ),
            Some(g) => {
                let d = g - self.expected;
                let rel = if self.expected != 0.0 {
                    format!(" ({:+.2} %)", 100.0 * d / self.expected.abs())
                } else {
                    String::new()
                };
                let sense = match (better(&self.name), d.partial_cmp(&0.0)) {
                    (_, Some(std::cmp::Ordering::Equal)) => "unchanged",
                    (Better::Lower, Some(std::cmp::Ordering::Less))
                    | (Better::Higher, Some(std::cmp::Ordering::Greater)) => "better",
                    (Better::Lower, _) | (Better::Higher, _) => "worse",
                    (Better::Neither, _) => "changed",
                };
                format!(
                    "{}: expected {:.6e}, got {:.6e}, change {:+.3e}{rel}, {sense} (tolerance ±{:.3e})",
                    self.name, self.expected, g, d, self.tolerance
                )
            }
        }
    }
}

/// Errors reading golden files.
#[derive(Debug, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct GoldenError {
    /// The file.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong.
    pub message: String,
}

impl Golden {
    /// Reads a golden file.
    pub fn load(path: &Path) -> Result<Self, GoldenError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| GoldenError {
            file: file.clone(),
            line: 1,
            column: 1,
            message: format!("cannot read: {e}"),
        })?;
        toml::from_str(&text).map_err(|e| {
            let (line, column) = error_line_col(&text, &e);
            GoldenError {
                file,
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })
    }

    /// Compares a run's metrics with the expectations, in name order.
    pub fn compare(&self, got: &Metrics) -> Vec<Check> {
        self.metrics
            .iter()
            .map(|(name, exp)| {
                let (rel, abs) = match exp {
                    Expectation::Value(_) => (self.default_rel_tol, self.default_abs_tol),
                    Expectation::Banded {
                        rel_tol, abs_tol, ..
                    } => (
                        rel_tol.unwrap_or(self.default_rel_tol),
                        abs_tol.unwrap_or(self.default_abs_tol),
                    ),
                };
                let expected = exp.expected();
                let tolerance = abs + rel * expected.abs();
                let g = got.get(name).copied();
                let pass = g.is_some_and(|g| g.is_finite() && (g - expected).abs() <= tolerance);
                Check {
                    name: name.clone(),
                    expected,
                    got: g,
                    tolerance,
                    pass,
                }
            })
            .collect()
    }

    /// The same file with new expected values (tolerance overrides kept; metrics the run did not
    /// produce are dropped, new ones added with the defaults).
    #[must_use]
    pub fn updated(&self, got: &Metrics) -> Golden {
        let mut metrics = BTreeMap::new();
        for (name, v) in got {
            let e = match self.metrics.get(name) {
                Some(Expectation::Banded {
                    rel_tol, abs_tol, ..
                }) => Expectation::Banded {
                    expected: *v,
                    rel_tol: *rel_tol,
                    abs_tol: *abs_tol,
                },
                Some(Expectation::Value(_)) => Expectation::Value(*v),
                None => default_expectation(name, *v),
            };
            metrics.insert(name.clone(), e);
        }
        Golden {
            metrics,
            ..self.clone()
        }
    }

    /// The file's text.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(self).unwrap_or_default();
        format!(
            "# Expected metrics of {}, with tolerances. `rig regress` fails when a metric leaves its\n\
             # band; `rig regress --update` rewrites the values (review the diff before committing).\n{body}",
            self.scenario
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_directions_and_messages() {
        let g: Golden = toml::from_str(
            r#"scenario = "s.toml"
[metrics]
"m1.rms_error_m" = 0.002
"m1.suppression_ratio" = { expected = 6.0, rel_tol = 0.1 }
"m2.rms_error_m" = 0.001
"#,
        )
        .unwrap();
        let mut got = Metrics::new();
        got.insert("m1.rms_error_m".into(), 0.0021); // +5 %: inside 5 % + 1e-6
        got.insert("m1.suppression_ratio".into(), 5.0); // -16.7 %: outside 10 %
        let c = g.compare(&got);
        assert!(c[0].pass, "{}", c[0].describe());
        assert!(!c[1].pass);
        assert!(c[1].describe().contains("worse"), "{}", c[1].describe());
        assert!(!c[2].pass);
        assert!(c[2].describe().contains("did not produce"));
        got.insert("m1.rms_error_m".into(), 0.001);
        let c = g.compare(&got);
        assert!(!c[0].pass);
        assert!(c[0].describe().contains("better"), "{}", c[0].describe());
        let u = g.updated(&got);
        assert_eq!(u.metrics.len(), 2);
        assert_eq!(u.metrics["m1.rms_error_m"], Expectation::Value(0.001));
        got.insert("m2.amplitude_m".into(), 0.003);
        let u2 = g.updated(&got);
        assert_eq!(
            u2.metrics["m2.amplitude_m"],
            Expectation::Banded {
                expected: 0.003,
                rel_tol: None,
                abs_tol: Some(ENCODER_COUNT_M)
            }
        );
        assert_eq!(
            u.metrics["m1.suppression_ratio"],
            Expectation::Banded {
                expected: 5.0,
                rel_tol: Some(0.1),
                abs_tol: None
            }
        );
        let back: Golden = toml::from_str(&u.to_toml_string()).unwrap();
        assert_eq!(back, u);
    }
}
